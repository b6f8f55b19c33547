//! The fitted model: model v1's free choices as parameters, fitted to simulator
//! outcomes by maximum likelihood and judged on maps it has not seen.
//!
//! f_eta(e, S) = ( σ_e^a · (ε + (1 − ε) · o_e)^b )^(w_e^c) and
//! f_p = min(1, Π_e f_eta(e, S) / κ), with o_e and w_e model v1's sensing factor and
//! terrain share ([`crate::proficiency::Scorer::explain`]) and
//! σ_e = s_(1)^(1 − ω) · s_e^ω, s_e v1's speed factor of the q-th fastest robot and s_(1)
//! the same ratio for the fastest (σ_e = 0 when s_e = 0: fewer than q robots move there).
//! a = b = c = κ = ω = 1, ε = 0 is model v1 exactly.
//! ε > 0 keeps a terrain where the team senses nothing from zeroing f_p (a team may find
//! the target elsewhere first); a and b weigh speed against sensing; c flattens (c < 1)
//! or sharpens the terrain shares; κ < 1 lets the capture probability saturate (every
//! team whose product reaches κ captures for sure, and ranks level with the others that
//! do, as the simulator's 100 % teams do); ω < 1 lets the fastest robot count beside the
//! q-th fastest (v1 says a quorum closes only as fast as its q-th member; the simulator's
//! police let one fast drone herd the target towards slower ones).
//!
//! A fit maximises the binomial log-likelihood of each (area, composition)'s captures
//! with f_p as the capture probability, by a deterministic coarse-to-fine grid search.

#![forbid(unsafe_code)]

use super::{FactorTerms, TerrainFactor};

/// The parameters of the fitted model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FittedParams {
    /// Exponent a of the speed factor.
    pub speed_exp: f64,
    /// Exponent b of the sensing factor.
    pub sense_exp: f64,
    /// Exponent c of the terrain share.
    pub share_exp: f64,
    /// Sensing floor ε in [0, 1).
    pub sense_floor: f64,
    /// Saturation κ in [0.05, 1]: f_p = min(1, product / κ).
    pub saturation: f64,
    /// Quorum weight ω in [0, 1]: the q-th fastest robot's share of the speed term.
    pub quorum_weight: f64,
}

impl Default for FittedParams {
    /// Model v1.
    fn default() -> Self {
        Self {
            speed_exp: 1.0,
            sense_exp: 1.0,
            share_exp: 1.0,
            sense_floor: 0.0,
            saturation: 1.0,
            quorum_weight: 1.0,
        }
    }
}

impl FittedParams {
    /// The fitted f_eta of one terrain from v1's factors (1 where the target cannot go).
    pub fn f_eta(&self, f: &TerrainFactor) -> f64 {
        let FactorTerms::Modelled { s, s_lead, o } = f.terms else {
            return 1.0;
        };
        let o = self.sense_floor + (1.0 - self.sense_floor) * o;
        let s = if self.quorum_weight < 1.0 && s > 0.0 {
            s_lead.powf(1.0 - self.quorum_weight) * s.powf(self.quorum_weight)
        } else {
            s
        };
        let base = s.powf(self.speed_exp) * o.powf(self.sense_exp);
        base.powf(f.share.weight.powf(self.share_exp))
    }

    /// f_p of a composition from its per-terrain factors (v1's `explain`).
    pub fn f_p(&self, factors: &[TerrainFactor]) -> f64 {
        let product: f64 = factors
            .iter()
            .filter(|f| f.target_present())
            .map(|f| self.f_eta(f))
            .product();
        if self.saturation < 1.0 {
            (product / self.saturation).min(1.0)
        } else {
            product
        }
    }
}

const KEYS: [&str; 6] = [
    "speed_exp",
    "sense_exp",
    "share_exp",
    "sense_floor",
    "saturation",
    "quorum_weight",
];

impl FittedParams {
    /// The parameters as a TOML file, with `comment` lines (each prefixed `# `) first.
    pub fn to_toml(&self, comment: &str) -> String {
        let mut out: String = comment.lines().map(|l| format!("# {l}\n")).collect();
        for (k, v) in KEYS.iter().zip(self.values()) {
            out.push_str(&format!("{k} = {v:?}\n"));
        }
        out
    }

    fn values(&self) -> [f64; 6] {
        [
            self.speed_exp,
            self.sense_exp,
            self.share_exp,
            self.sense_floor,
            self.saturation,
            self.quorum_weight,
        ]
    }

    /// Read a parameter file (as [`FittedParams::to_toml`] writes): every key required,
    /// exponents in 0.05..=20, the floor in 0..1, the saturation in 0.05..=1 and the quorum
    /// weight in 0..=1 (these two optional, default 1: files written before they existed);
    /// errors name the file, line and key.
    pub fn load(path: &std::path::Path) -> crate::error::Result<Self> {
        use crate::error::DataError;
        let text = crate::error::read_to_string(path)?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| crate::error::line_col(&text, s.start).0);
            DataError::new(path, line, "", e.message().trim().to_string())
        })?;
        let mut v = [0.0; 6];
        for (slot, k) in v.iter_mut().zip(KEYS) {
            let x = match table.get(k) {
                None if k == "saturation" || k == "quorum_weight" => 1.0,
                x => x
                    .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
                    .ok_or_else(|| DataError::new(path, None, k, "missing or not a number"))?,
            };
            let ok = match k {
                "sense_floor" => (0.0..1.0).contains(&x),
                "saturation" => (SATURATION_RANGE.0..=SATURATION_RANGE.1).contains(&x),
                "quorum_weight" => (QUORUM_WEIGHT_RANGE.0..=QUORUM_WEIGHT_RANGE.1).contains(&x),
                _ => (EXP_RANGE.0..=EXP_RANGE.1).contains(&x),
            };
            if !ok {
                return Err(DataError::new(path, None, k, format!("{x} is out of range")).into());
            }
            *slot = x;
        }
        if let Some(k) = table.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(DataError::new(path, None, k, "unknown key").into());
        }
        Ok(Self::from_values(v))
    }

    /// The parameters from their values in file order ([`KEYS`]).
    fn from_values(v: [f64; 6]) -> Self {
        Self {
            speed_exp: v[0],
            sense_exp: v[1],
            share_exp: v[2],
            sense_floor: v[3],
            saturation: v[4],
            quorum_weight: v[5],
        }
    }
}

/// One (area, composition) outcome: v1's factors and the simulator's captures.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The map the episodes ran on (the unit of leave-one-map-out).
    pub map: String,
    /// Model v1's per-terrain factors for the composition on the area.
    pub factors: Vec<TerrainFactor>,
    /// Episodes run.
    pub episodes: u64,
    /// Captures.
    pub captures: u64,
}

/// The binomial log-likelihood of `samples` under `p` (probabilities clamped to
/// [1e-6, 1 − 1e-6]; the binomial coefficient omitted).
pub fn log_likelihood(samples: &[Sample], p: &FittedParams) -> f64 {
    samples
        .iter()
        .map(|s| {
            let q = p.f_p(&s.factors).clamp(1e-6, 1.0 - 1e-6);
            let (k, n) = (s.captures as f64, s.episodes as f64);
            k * q.ln() + (n - k) * (1.0 - q).ln()
        })
        .sum()
}

/// Candidate values of each parameter around `centre` with `step` (multiplicative for
/// the exponents, additive for ε), clipped to their ranges.
fn axis(centre: f64, step: f64, log: bool, range: (f64, f64)) -> Vec<f64> {
    let mut v: Vec<f64> = (-3..=3)
        .map(|k| {
            let x = if log {
                centre * step.powi(k)
            } else {
                centre + step * f64::from(k)
            };
            x.clamp(range.0, range.1)
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Ranges searched: exponents 0.05..20, ε 0..0.95, κ 0.05..1, ω 0..1.
const EXP_RANGE: (f64, f64) = (0.05, 20.0);
const FLOOR_RANGE: (f64, f64) = (0.0, 0.95);
const SATURATION_RANGE: (f64, f64) = (0.05, 1.0);
const QUORUM_WEIGHT_RANGE: (f64, f64) = (0.0, 1.0);

/// The maximum-likelihood parameters for `samples`: a coarse grid around model v1, then
/// finer grids around the best point (deterministic whatever the thread count: every
/// candidate is scored, on rayon's pool, then the best is taken in grid order, ties
/// keeping the earlier candidate).
pub fn fit(samples: &[Sample]) -> FittedParams {
    use rayon::prelude::*;
    let mut best = FittedParams::default();
    let mut best_ll = log_likelihood(samples, &best);
    let (mut exp_step, mut floor_step, mut sat_step) = (2.0f64, 0.15f64, 0.1f64);
    for _round in 0..6 {
        let axes = [
            axis(best.speed_exp, exp_step, true, EXP_RANGE),
            axis(best.sense_exp, exp_step, true, EXP_RANGE),
            axis(best.share_exp, exp_step, true, EXP_RANGE),
            axis(best.sense_floor, floor_step, false, FLOOR_RANGE),
            axis(best.saturation, sat_step, false, SATURATION_RANGE),
            axis(best.quorum_weight, floor_step, false, QUORUM_WEIGHT_RANGE),
        ];
        let total: usize = axes.iter().map(Vec::len).product();
        let candidate = |mut i: usize| {
            let mut v = [0.0; 6];
            for (slot, ax) in v.iter_mut().zip(&axes).rev() {
                *slot = ax[i % ax.len()];
                i /= ax.len();
            }
            FittedParams::from_values(v)
        };
        let scores: Vec<f64> = (0..total)
            .into_par_iter()
            .map(|i| log_likelihood(samples, &candidate(i)))
            .collect();
        let centre = best;
        for (i, &ll) in scores.iter().enumerate() {
            if ll > best_ll + 1e-12 {
                (best, best_ll) = (candidate(i), ll);
            }
        }
        // Shrink the grid once the centre holds.
        if best == centre {
            exp_step = exp_step.sqrt();
            floor_step /= 2.0;
            sat_step /= 2.0;
        }
    }
    best
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::db::TerrainId;
    use crate::proficiency::TerrainShare;

    /// `f` with its fastest robot's speed ratio set to `lead`.
    pub(crate) fn with_lead(f: TerrainFactor, lead: f64) -> TerrainFactor {
        let FactorTerms::Modelled { s, o, .. } = f.terms else {
            unreachable!("built by factor()")
        };
        TerrainFactor {
            terms: FactorTerms::Modelled { s, s_lead: lead, o },
            ..f
        }
    }

    pub(crate) fn factor(weight: f64, s: f64, o: f64) -> TerrainFactor {
        TerrainFactor {
            share: TerrainShare {
                terrain: TerrainId::from_index(0),
                cells: 1,
                area_m2: 1.0,
                weight,
            },
            terms: FactorTerms::Modelled { s, s_lead: s, o },
            f_eta: (s * o).powf(weight),
        }
    }

    /// A spread of synthetic compositions on two terrains, on `maps` maps.
    pub(crate) fn synthetic(truth: &FittedParams, maps: usize) -> Vec<Sample> {
        let mut out = Vec::new();
        for m in 0..maps {
            for i in 0..12 {
                let s = 0.2 + 0.06 * i as f64;
                let o = [0.0, 0.3, 0.9][(i + m) % 3];
                let w = 0.3 + 0.2 * (m % 3) as f64;
                // The fastest robot is faster than the q-th by a varying margin.
                let mut first = factor(w, s, o);
                let lead = (s + 0.1 + 0.05 * ((i * 7 + m) % 5) as f64).min(0.97);
                first.terms = FactorTerms::Modelled { s, s_lead: lead, o };
                let factors = vec![first, factor(1.0 - w, 0.9 - 0.05 * i as f64, 0.95)];
                let episodes = 100_000;
                let p = truth.f_p(&factors);
                out.push(Sample {
                    map: format!("m{m}"),
                    factors,
                    episodes,
                    captures: (p * episodes as f64).round() as u64,
                });
            }
        }
        out
    }

    #[test]
    fn a_parameter_file_round_trips_and_bad_ones_name_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.toml");
        let x = FittedParams {
            speed_exp: 1.7,
            sense_exp: 0.31,
            share_exp: 1.0,
            sense_floor: 0.45,
            saturation: 0.8,
            quorum_weight: 0.6,
        };
        std::fs::write(&p, x.to_toml("made by a test")).unwrap();
        assert_eq!(FittedParams::load(&p).unwrap(), x);
        // A file from before the saturation and the quorum weight existed loads as
        // κ = ω = 1 (model v1's saturation and speed term).
        std::fs::write(
            &p,
            "speed_exp = 1.7\nsense_exp = 0.31\nshare_exp = 1\nsense_floor = 0.45\n",
        )
        .unwrap();
        assert_eq!(
            FittedParams::load(&p).unwrap(),
            FittedParams {
                saturation: 1.0,
                quorum_weight: 1.0,
                ..x
            }
        );
        for (text, needle) in [
            (
                "speed_exp = 1\nsense_exp = 1\nshare_exp = 1\n",
                "sense_floor",
            ),
            (
                "speed_exp = 1\nsense_exp = 1\nshare_exp = 1\nsense_floor = 1.5\n",
                "sense_floor: 1.5 is out of range",
            ),
            (
                "speed_exp = nan\nsense_exp = 1\nshare_exp = 1\nsense_floor = 0\n",
                "speed_exp",
            ),
            (
                "speed_exp = 1\nsense_exp = 1\nshare_exp = 1\nsense_floor = 0\nsaturation = 0\n",
                "saturation: 0 is out of range",
            ),
            (
                "speed_exp = 1\nsense_exp = 1\nshare_exp = 1\nsense_floor = 0\nquorum_weight = 1.5\n",
                "quorum_weight: 1.5 is out of range",
            ),
            (
                "speed_exp = 1\nsense_exp = 1\nshare_exp = 1\nsense_floor = 0\nwhat = 2\n",
                "what: unknown key",
            ),
            ("speed_exp = [\n", "f.toml:"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = FittedParams::load(&p).unwrap_err().to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn v1_parameters_give_v1_f_p() {
        let f = [factor(0.4, 0.5, 0.8), factor(0.6, 0.7, 0.2)];
        let v1: f64 = f.iter().map(|x| x.f_eta).product();
        assert!((FittedParams::default().f_p(&f) - v1).abs() < 1e-15);
        // Terrains the target cannot enter count 1.
        let mut absent = factor(0.5, 0.5, 0.5);
        absent.terms = FactorTerms::Absent;
        assert_eq!(FittedParams::default().f_p(&[absent]), 1.0);
    }

    #[test]
    fn the_fit_recovers_the_parameters_that_made_the_outcomes() {
        for (saturation, quorum_weight) in [(1.0, 1.0), (0.3, 0.4)] {
            let truth = FittedParams {
                speed_exp: 2.0,
                sense_exp: 0.5,
                share_exp: 1.0,
                sense_floor: 0.3,
                saturation,
                quorum_weight,
            };
            let samples = synthetic(&truth, 3);
            let capped = samples.iter().filter(|s| s.captures == s.episodes).count();
            assert_eq!(capped > 0, saturation < 1.0, "some outcomes saturate");
            let got = fit(&samples);
            assert!((got.speed_exp - 2.0).abs() < 0.1, "{got:?}");
            assert!((got.sense_exp - 0.5).abs() < 0.05, "{got:?}");
            assert!((got.share_exp - 1.0).abs() < 0.1, "{got:?}");
            assert!((got.sense_floor - 0.3).abs() < 0.03, "{got:?}");
            assert!((got.saturation - saturation).abs() < 0.02, "{got:?}");
            assert!((got.quorum_weight - quorum_weight).abs() < 0.03, "{got:?}");
            assert!(
                log_likelihood(&samples, &got) > log_likelihood(&samples, &FittedParams::default())
            );
        }
    }

    #[test]
    fn saturation_caps_f_p_at_one_and_levels_the_teams_above_it() {
        let f = [factor(0.4, 0.5, 0.8), factor(0.6, 0.7, 0.2)];
        let v1 = FittedParams::default().f_p(&f);
        let half = FittedParams {
            saturation: 0.5,
            ..FittedParams::default()
        };
        assert!((half.f_p(&f) - (v1 / 0.5).min(1.0)).abs() < 1e-15);
        let strong = [factor(1.0, 0.9, 0.9)];
        let stronger = [factor(1.0, 0.95, 0.95)];
        assert_eq!(half.f_p(&strong), 1.0);
        assert_eq!(half.f_p(&stronger), 1.0);
        assert!(FittedParams::default().f_p(&strong) < FittedParams::default().f_p(&stronger));
    }

    #[test]
    fn the_quorum_weight_blends_the_fastest_robot_into_the_speed_term() {
        let f = with_lead(factor(1.0, 0.4, 1.0), 0.9);
        let with = |w: f64| FittedParams {
            quorum_weight: w,
            ..FittedParams::default()
        };
        assert_eq!(with(1.0).f_p(&[f]), 0.4, "ω = 1: v1's q-th fastest");
        assert!(
            (with(0.0).f_p(&[f]) - 0.9).abs() < 1e-15,
            "ω = 0: the fastest"
        );
        assert!((with(0.5).f_p(&[f]) - (0.4f64 * 0.9).sqrt()).abs() < 1e-15);
        // Fewer than q robots can move there: no capture, whatever the fastest does.
        let alone = with_lead(factor(1.0, 0.0, 1.0), 0.9);
        assert_eq!(with(0.0).f_p(&[alone]), 0.0);
    }
}
