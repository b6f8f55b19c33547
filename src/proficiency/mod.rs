//! The proficiency model v1: f_eta per terrain, f_p per team and area, the threshold ξ.
//!
//! Uses [`crate::db`] only. For a task area T, a team S (a multiset of robot types)
//! and the target type c, with quorum q:
//!
//! - A_e = (cells of terrain e in T) × cell_size², w_e = A_e / Σ A_e, E_T = { e : A_e > 0 };
//! - if v_max(c, e) = 0 the target cannot be in e and f_eta(e, S) = 1; otherwise
//!   - s_e = v_(q) / (v_(q) + v_c^e), v_(q) the q-th largest v_max(i, e) over S (0 if |S| < q),
//!   - o_e = 1 − Π_{i∈S} (1 − min(1, π r_i² / A_e)), r_i = obs_radius(i, e),
//!   - f_eta(e, S) = (s_e · o_e)^{w_e};
//! - f_p(T, S) = Π_{e∈E_T} f_eta(e, S); S is proficient for T when f_p > ξ.
//!
//! Products run over terrains in `terrains.csv` order and over robots in
//! `robots.csv` type order, so equal compositions give bit-equal values.
//!
//! ```
//! use mixrl::db::DataDir;
//! use mixrl::proficiency::{AreaProfile, Composition, Scorer};
//! let data = DataDir::resolve(None).unwrap();
//! let db = data.database().unwrap();
//! let map = data.map("risman_plaza", &db).unwrap();
//! let scorer = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), 2);
//! let uavs = Composition::from_names(&db, &["firefly", "iris"]).unwrap();
//! let ugvs = Composition::from_names(&db, &["husky", "husky"]).unwrap();
//! assert!(scorer.f_p(&uavs) > 0.25 && scorer.f_p(&ugvs) < 0.25);
//! ```

#![forbid(unsafe_code)]

mod calibrated;
mod choice;
mod fitted;

use std::f64::consts::PI;
use std::sync::Arc;

pub use calibrated::{
    composition_from_label, composition_label, wilson, CalibratedTable, TABLE_HEADER,
};
pub use choice::{check_xi, ModelChoice, ModelKind};
#[cfg(test)]
pub(crate) use fitted::tests::synthetic as fitted_synthetic;
pub use fitted::{fit, log_likelihood, FittedParams, Sample};

use crate::db::{Area, Database, Map, RobotTypeId, TerrainId};

/// The terrain make-up of a task area.
#[derive(Debug, Clone, PartialEq)]
pub struct AreaProfile {
    /// Side of a cell in metres.
    pub cell_size_m: f64,
    /// The terrains present (A_e > 0), in database order.
    pub shares: Vec<TerrainShare>,
}

/// One terrain's share of an area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainShare {
    /// The terrain.
    pub terrain: TerrainId,
    /// Number of cells.
    pub cells: u64,
    /// A_e in m².
    pub area_m2: f64,
    /// w_e = A_e / Σ A_e.
    pub weight: f64,
}

impl AreaProfile {
    /// The profile of `area` of `map`.
    pub fn new(map: &Map, area: &Area, db: &Database) -> Self {
        Self::from_counts(
            &map.terrain_counts(area, db.terrains().len()),
            map.cell_size_m,
        )
    }

    /// The profile from cell counts per terrain (indexed by terrain id).
    pub fn from_counts(counts: &[u64], cell_size_m: f64) -> Self {
        let cell_m2 = cell_size_m * cell_size_m;
        let areas: Vec<f64> = counts.iter().map(|&n| n as f64 * cell_m2).collect();
        let total: f64 = areas.iter().sum();
        let shares = counts
            .iter()
            .zip(&areas)
            .enumerate()
            .filter(|(_, (&n, _))| n > 0)
            .map(|(i, (&n, &a))| TerrainShare {
                terrain: TerrainId(i as u8),
                cells: n,
                area_m2: a,
                weight: a / total,
            })
            .collect();
        Self {
            cell_size_m,
            shares,
        }
    }

    /// Σ A_e in m².
    pub fn total_m2(&self) -> f64 {
        self.shares.iter().map(|s| s.area_m2).sum()
    }
}

/// A team's composition: how many robots of each type (indexed by [`RobotTypeId::index`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Composition {
    counts: Vec<u32>,
}

impl Composition {
    /// From counts per robot type; `counts.len()` must equal the number of robot types.
    pub fn new(counts: Vec<u32>) -> Self {
        Self { counts }
    }

    /// From a list of robot type names (repeats count).
    pub fn from_names(db: &Database, names: &[&str]) -> Option<Self> {
        let mut counts = vec![0; db.robots().len()];
        for n in names {
            counts[db.robot_by_name(n)?.index()] += 1;
        }
        Some(Self { counts })
    }

    /// From robot types (repeats count).
    pub fn from_types(n_types: usize, types: impl IntoIterator<Item = RobotTypeId>) -> Self {
        let mut counts = vec![0; n_types];
        for t in types {
            counts[t.index()] += 1;
        }
        Self { counts }
    }

    /// Count of each type.
    pub fn counts(&self) -> &[u32] {
        &self.counts
    }

    /// Team size |S|.
    pub fn size(&self) -> u32 {
        self.counts.iter().sum()
    }
}

/// Every composition of police robot types (all types but the target) with size in
/// `min..=max`, in a fixed order (lexicographic in the counts, last type fastest).
///
/// # Errors
/// More than [`crate::limits::MAX_COMPOSITIONS`] of them (checked before any is built).
pub fn all_compositions(
    db: &Database,
    min: u32,
    max: u32,
) -> crate::error::Result<Vec<Composition>> {
    let n = db.robots().len();
    let police: Vec<usize> = db
        .robot_ids()
        .filter(|&r| r != db.target())
        .map(|r| r.index())
        .collect();
    crate::limits::compositions(
        "compositions",
        &vec![max; police.len()],
        min as usize,
        max as usize,
    )?;
    let mut out = Vec::new();
    let mut counts = vec![0u32; n];
    fn go(
        police: &[usize],
        k: usize,
        left: u32,
        min: u32,
        max: u32,
        counts: &mut Vec<u32>,
        out: &mut Vec<Composition>,
    ) {
        if k == police.len() {
            let size = max - left;
            if size >= min {
                out.push(Composition::new(counts.clone()));
            }
            return;
        }
        for c in 0..=left {
            counts[police[k]] = c;
            go(police, k + 1, left - c, min, max, counts, out);
        }
        counts[police[k]] = 0;
    }
    go(&police, 0, max, min, max, &mut counts, &mut out);
    Ok(out)
}

/// One terrain's factors for a team: what `--explain` prints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainFactor {
    /// The terrain and its share.
    pub share: TerrainShare,
    /// What the factor is made of, by model.
    pub terms: FactorTerms,
    /// f_eta(e, S).
    pub f_eta: f64,
}

/// The terms of one terrain's factor: none where the target cannot go, v1's speed and
/// sensing factors (which the fitted model reshapes), or the calibrated model's measured
/// rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FactorTerms {
    /// v_max(target, e) = 0: the target cannot be there, f_eta = 1.
    Absent,
    /// v1's factors (the fitted model's too, which reshapes them).
    Modelled {
        /// Speed factor s_e = v_(q) / (v_(q) + v_max(c, e)).
        s: f64,
        /// The same ratio for the team's fastest robot, v_(1) / (v_(1) + v_max(c, e))
        /// (the fitted model's quorum weight blends it in).
        s_lead: f64,
        /// Sensing factor o_e.
        o: f64,
    },
    /// The calibrated model: the measured capture rate (`None`: the table has no row for
    /// this terrain and composition, so f_eta is undefined).
    Measured {
        /// The measured rate.
        rate: Option<f64>,
    },
}

impl TerrainFactor {
    /// Whether the target can enter the terrain.
    pub fn target_present(&self) -> bool {
        !matches!(self.terms, FactorTerms::Absent)
    }

    /// v1's (s_e, o_e), where the model has them.
    pub fn speed_sense(&self) -> Option<(f64, f64)> {
        match self.terms {
            FactorTerms::Modelled { s, o, .. } => Some((s, o)),
            _ => None,
        }
    }

    /// The measured capture rate, with the calibrated model.
    pub fn rate(&self) -> Option<f64> {
        match self.terms {
            FactorTerms::Measured { rate } => rate,
            _ => None,
        }
    }
}

#[derive(Debug, Clone)]
struct TerrainTerms {
    share: TerrainShare,
    /// v_max of the target on this terrain.
    v_target: f64,
    /// Per robot type: v_max on this terrain.
    v: Vec<f64>,
    /// Per robot type: 1 − min(1, π r² / A_e).
    miss: Vec<f64>,
}

/// Scores teams for one area: the per-terrain terms are computed once.
#[derive(Debug, Clone)]
pub struct Scorer {
    profile: AreaProfile,
    terms: Vec<TerrainTerms>,
    quorum: u32,
    n_types: usize,
    model: Model,
}

/// The model a [`Scorer`] scores with.
#[derive(Debug, Clone, Default)]
pub enum Model {
    /// The analytic model v1.
    #[default]
    V1,
    /// f_eta(e, S) = rate(e, S)^{w_e}, the rates measured by `mixrl calibrate`.
    Calibrated(Arc<CalibratedTable>),
    /// v1's factors with fitted parameters ([`FittedParams::f_p`]).
    Fitted(FittedParams),
}

impl Model {
    /// Which model it is.
    pub fn kind(&self) -> ModelKind {
        match self {
            Model::V1 => ModelKind::V1,
            Model::Calibrated(_) => ModelKind::Calibrated,
            Model::Fitted(_) => ModelKind::Fitted,
        }
    }

    /// Its name and where its numbers come from, for the outputs it scored.
    pub fn description(&self) -> String {
        match self {
            Model::V1 => "v1 (analytic, docs/model.md)".into(),
            Model::Calibrated(_) => "calibrated (capture rates measured by `mixrl calibrate`)".into(),
            Model::Fitted(p) => format!(
                "fitted (v1 with speed_exp {:.3}, sense_exp {:.3}, share_exp {:.3}, sense_floor {:.3}, saturation {:.3}, quorum_weight {:.3}, from `mixrl fit-model`)",
                p.speed_exp, p.sense_exp, p.share_exp, p.sense_floor, p.saturation, p.quorum_weight
            ),
        }
    }

    /// Its formula for f_p, as `--explain` prints it.
    pub fn formula(&self) -> String {
        match self {
            Model::V1 => "product of f_eta = (s_e * o_e)^w_e".into(),
            Model::Calibrated(_) => {
                "product of f_eta = (measured capture rate on e)^w_e (calibrated)".into()
            }
            Model::Fitted(p) => format!(
                "min(1, product of f_eta / kappa), f_eta = (sigma_e^a * (eps + (1 - eps) * o_e)^b)^(w_e^c), sigma_e = s_(1)^(1 - omega) * s_e^omega (fitted: a {:.3}, b {:.3}, c {:.3}, eps {:.3}, kappa {:.3}, omega {:.3})",
                p.speed_exp, p.sense_exp, p.share_exp, p.sense_floor, p.saturation, p.quorum_weight
            ),
        }
    }
}

impl Scorer {
    /// A scorer for `profile` with capture quorum `quorum` (q ≥ 1).
    pub fn new(db: &Database, profile: AreaProfile, quorum: u32) -> Self {
        assert!(quorum >= 1, "quorum must be at least 1");
        let terms = profile
            .shares
            .iter()
            .map(|sh| {
                let v = db
                    .robot_ids()
                    .map(|r| db.capability(r, sh.terrain).v_max)
                    .collect();
                let miss = db
                    .robot_ids()
                    .map(|r| {
                        let rad = db.capability(r, sh.terrain).obs_radius;
                        1.0 - (PI * rad * rad / sh.area_m2).min(1.0)
                    })
                    .collect();
                TerrainTerms {
                    share: *sh,
                    v_target: db.capability(db.target(), sh.terrain).v_max,
                    v,
                    miss,
                }
            })
            .collect();
        Self {
            profile,
            terms,
            quorum,
            n_types: db.robots().len(),
            model: Model::V1,
        }
    }

    /// The same area scored with `model`.
    pub fn with_model(mut self, model: Model) -> Self {
        self.model = model;
        self
    }

    /// The same area scored with the fitted model ([`FittedParams::f_p`] of v1's factors).
    pub fn fitted(self, params: FittedParams) -> Self {
        self.with_model(Model::Fitted(params))
    }

    /// The same area scored with the calibrated model: f_eta(e, S) = rate(e, S)^{w_e}.
    /// A composition missing from the table scores NaN; check coverage first
    /// ([`CalibratedTable::sizes`]).
    pub fn calibrated(self, table: Arc<CalibratedTable>) -> Self {
        self.with_model(Model::Calibrated(table))
    }

    /// The model it scores with.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The area profile.
    pub fn profile(&self) -> &AreaProfile {
        &self.profile
    }

    /// Number of robot types in the database (the length of a [`Composition`]).
    pub fn n_types(&self) -> usize {
        self.n_types
    }

    /// The quorum q.
    pub fn quorum(&self) -> u32 {
        self.quorum
    }

    fn factor(&self, t: &TerrainTerms, comp: &Composition, speeds: &mut Vec<f64>) -> TerrainFactor {
        if t.v_target == 0.0 {
            return TerrainFactor {
                share: t.share,
                terms: FactorTerms::Absent,
                f_eta: 1.0,
            };
        }
        if let Model::Calibrated(tab) = &self.model {
            let rate = tab.rate(t.share.terrain, comp);
            return TerrainFactor {
                share: t.share,
                terms: FactorTerms::Measured { rate },
                f_eta: rate.map_or(f64::NAN, |r| r.powf(t.share.weight)),
            };
        }
        speeds.clear();
        let mut miss = 1.0;
        for (ty, &n) in comp.counts.iter().enumerate() {
            for _ in 0..n {
                speeds.push(t.v[ty]);
                miss *= t.miss[ty];
            }
        }
        speeds.sort_by(|a, b| b.total_cmp(a));
        let vq = speeds.get(self.quorum as usize - 1).copied().unwrap_or(0.0);
        let s = vq / (vq + t.v_target);
        let v1 = speeds.first().copied().unwrap_or(0.0);
        let s_lead = v1 / (v1 + t.v_target);
        let o = 1.0 - miss;
        TerrainFactor {
            share: t.share,
            terms: FactorTerms::Modelled { s, s_lead, o },
            f_eta: (s * o).powf(t.share.weight),
        }
    }

    /// f_p(T, S) for composition `comp`.
    pub fn f_p(&self, comp: &Composition) -> f64 {
        if let Model::Fitted(p) = &self.model {
            let mut speeds = Vec::new();
            let v1: Vec<TerrainFactor> = self
                .terms
                .iter()
                .map(|t| self.factor(t, comp, &mut speeds))
                .collect();
            return p.f_p(&v1);
        }
        let mut speeds = Vec::with_capacity(comp.size() as usize);
        self.terms
            .iter()
            .map(|t| self.factor(t, comp, &mut speeds).f_eta)
            .product()
    }

    /// Every terrain's factors for `comp`: v1's s_e, o_e and w_e, and the model's f_eta,
    /// which multiply, in order, to [`Scorer::f_p`] (for the fitted model, to the product
    /// before its saturation κ: f_p = min(1, product / κ)).
    pub fn explain(&self, comp: &Composition) -> Vec<TerrainFactor> {
        let mut speeds = Vec::new();
        let mut out: Vec<TerrainFactor> = self
            .terms
            .iter()
            .map(|t| self.factor(t, comp, &mut speeds))
            .collect();
        if let Model::Fitted(p) = &self.model {
            for f in out.iter_mut() {
                f.f_eta = p.f_eta(f);
            }
        }
        out
    }
}

/// exp(−t_(q) / τ): the response factor of multi-area planning, with `times_s` the
/// travel times of the team's robots (∞ where unreachable). 0 when fewer than q can arrive.
pub fn response_factor(times_s: &[f64], quorum: u32, tau_s: f64) -> f64 {
    let mut t: Vec<f64> = times_s.to_vec();
    t.sort_by(|a, b| a.total_cmp(b));
    match t.get(quorum as usize - 1) {
        Some(&tq) if tq.is_finite() => (-tq / tau_s).exp(),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests;
