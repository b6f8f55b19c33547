//! The model against the simulator: every composition's analytic f_p beside the
//! scripted police's capture rate, with Spearman's ρ, Kendall's τ-b and the top-1
//! agreement, each with a bootstrap interval over episodes.

#![forbid(unsafe_code)]

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Binomial, Distribution};
use rayon::prelude::*;

use crate::analysis::{kendall_tau_b, spearman};
use crate::proficiency::{Composition, Scorer};
use crate::sim::{episode_seed, run_scripted_with, team_of, Arena, PoliceScript, Status};

/// One composition's f_p and scripted captures.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationRow {
    /// The composition.
    pub composition: Composition,
    /// Its analytic f_p (model v1) for the area.
    pub f_p: f64,
    /// Captures by the scripted police.
    pub captures: u64,
}

/// Run `episodes` episodes of the scripted police `police` per composition (composition
/// k's episodes from `episode_seed(seed, k)`) on the current rayon pool; the rows in
/// `comps`' order and Spearman's ρ between f_p and the capture rate (NaN when a column
/// is constant).
pub fn validate_model(
    arena: &std::sync::Arc<Arena>,
    scorer: &Scorer,
    comps: &[Composition],
    episodes: u64,
    seed: u64,
    police: PoliceScript,
) -> (Vec<ValidationRow>, f64) {
    let captures = scripted_captures(arena, comps, episodes, seed, police);
    rescore(scorer, comps, &captures, episodes)
}

/// The captures of each composition of `comps` run by the scripted `police` on `arena`,
/// `episodes` each (composition k's from `episode_seed(seed, k)`), on the current pool.
pub fn scripted_captures(
    arena: &std::sync::Arc<Arena>,
    comps: &[Composition],
    episodes: u64,
    seed: u64,
    police: PoliceScript,
) -> Vec<u64> {
    comps
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            let team = team_of(c);
            let run_seed = episode_seed(seed, ci as u64);
            (0..episodes)
                .into_par_iter()
                .filter(|&i| {
                    run_scripted_with(arena, &team, episode_seed(run_seed, i), false, police).status
                        == Status::Captured
                })
                .count() as u64
        })
        .collect()
}

/// Rows of already-run `captures` (one per composition of `comps`, of `episodes`) with
/// f_p from `scorer`, and Spearman's ρ: another area or model on the same episodes.
pub fn rescore(
    scorer: &Scorer,
    comps: &[Composition],
    captures: &[u64],
    episodes: u64,
) -> (Vec<ValidationRow>, f64) {
    let rows: Vec<ValidationRow> = comps
        .iter()
        .zip(captures)
        .map(|(c, &k)| ValidationRow {
            composition: c.clone(),
            f_p: scorer.f_p(c),
            captures: k,
        })
        .collect();
    let (fps, succ) = columns(&rows, episodes);
    let rho = spearman(&fps, &succ);
    (rows, rho)
}

fn columns(rows: &[ValidationRow], episodes: u64) -> (Vec<f64>, Vec<f64>) {
    (
        rows.iter().map(|r| r.f_p).collect(),
        rows.iter()
            .map(|r| r.captures as f64 / episodes as f64)
            .collect(),
    )
}

/// The model's best composition (highest f_p; among ties, the most captures, so that
/// it is the most successful one whenever [`top1_agrees`] says yes) and the most
/// successful one (most captures; among ties, the higher f_p). `None` for no rows.
pub fn best_compositions(
    rows: &[ValidationRow],
) -> (Option<&ValidationRow>, Option<&ValidationRow>) {
    (
        rows.iter()
            .max_by(|x, y| x.f_p.total_cmp(&y.f_p).then(x.captures.cmp(&y.captures))),
        rows.iter()
            .max_by(|x, y| x.captures.cmp(&y.captures).then(x.f_p.total_cmp(&y.f_p))),
    )
}

/// Whether a composition of the highest f_p has the highest success rate (ties on
/// either side count: any best-f_p composition at the top success). `None` for no rows
/// or a constant success column (every team equally good says nothing).
pub fn top1_agrees(f_p: &[f64], success: &[f64]) -> Option<bool> {
    let best_f = f_p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let best_s = success.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let worst_s = success.iter().copied().fold(f64::INFINITY, f64::min);
    if f_p.is_empty() || best_s == worst_s {
        return None;
    }
    Some(
        f_p.iter()
            .zip(success)
            .any(|(&f, &s)| f == best_f && s == best_s),
    )
}

/// A statistic with its bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The value on the measured outcomes (NaN when undefined: a constant column).
    pub value: f64,
    /// 2.5th and 97.5th percentiles over the resamples where it is defined (NaN if none).
    pub low: f64,
    /// See `low`.
    pub high: f64,
    /// Resamples where it is defined.
    pub defined: usize,
}

/// The agreement of the model with the simulator on one area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidationStats {
    /// Spearman's ρ between f_p and the success rate.
    pub rho: Interval,
    /// Kendall's τ-b.
    pub tau: Interval,
    /// Top-1 agreement: `value` 1 or 0, `low`..`high` its percentile interval, and
    /// `share` the fraction of resamples in which it holds.
    pub top1: Interval,
    /// Fraction of resamples with top-1 agreement, among those where it is defined.
    pub top1_share: f64,
    /// Resamples drawn.
    pub resamples: usize,
}

/// Linear-interpolated percentile `q` in [0, 1] of sorted `v` (numpy's default).
fn percentile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let h = q * (v.len() - 1) as f64;
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 < v.len() {
        v[i] + f * (v[i + 1] - v[i])
    } else {
        v[i]
    }
}

fn interval(value: f64, mut draws: Vec<f64>) -> Interval {
    draws.retain(|x| x.is_finite());
    draws.sort_by(f64::total_cmp);
    Interval {
        value,
        low: percentile(&draws, 0.025),
        high: percentile(&draws, 0.975),
        defined: draws.len(),
    }
}

/// Every rate of `succ` redrawn as Binomial(episodes, rate) / episodes.
fn redraw(succ: &[f64], episodes: u64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    succ.iter()
        .map(|&p| {
            let b = Binomial::new(episodes, p.clamp(0.0, 1.0)).expect("p in [0, 1]");
            b.sample(rng) as f64 / episodes as f64
        })
        .collect()
}

/// ρ, τ-b and top-1 agreement of `rows` (each composition's captures of `episodes`),
/// with a parametric bootstrap over episodes: each resample redraws every composition's
/// captures as Binomial(episodes, captures / episodes), `resamples` times, from `seed`.
pub fn validation_stats(
    rows: &[ValidationRow],
    episodes: u64,
    resamples: usize,
    seed: u64,
) -> ValidationStats {
    let (fps, succ) = columns(rows, episodes);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut rhos, mut taus, mut tops) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..resamples {
        let s = redraw(&succ, episodes, &mut rng);
        rhos.push(spearman(&fps, &s));
        taus.push(kendall_tau_b(&fps, &s));
        tops.push(top1_agrees(&fps, &s).map_or(f64::NAN, |t| f64::from(u8::from(t))));
    }
    let top = top1_agrees(&fps, &succ).map_or(f64::NAN, |t| f64::from(u8::from(t)));
    let defined: Vec<f64> = tops.iter().copied().filter(|x| x.is_finite()).collect();
    let share = if defined.is_empty() {
        f64::NAN
    } else {
        defined.iter().sum::<f64>() / defined.len() as f64
    };
    ValidationStats {
        rho: interval(spearman(&fps, &succ), rhos),
        tau: interval(kendall_tau_b(&fps, &succ), taus),
        top1: interval(top, tops),
        top1_share: share,
        resamples,
    }
}

/// The noise ceiling of Spearman's ρ for `rows`: ρ between the measured success rates
/// and the rates of `resamples` redraws of every composition's captures as
/// Binomial(episodes, captures / episodes), from `seed` — what a model that knew the
/// measured rates exactly would score against episodes run again. `value` is the
/// median over the redraws where ρ is defined (1 when no rate can move: all at 0 or 1).
pub fn noise_ceiling(
    rows: &[ValidationRow],
    episodes: u64,
    resamples: usize,
    seed: u64,
) -> Interval {
    let (_, succ) = columns(rows, episodes);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let draws: Vec<f64> = (0..resamples)
        .map(|_| spearman(&succ, &redraw(&succ, episodes, &mut rng)))
        .collect();
    let mut defined: Vec<f64> = draws.into_iter().filter(|x| x.is_finite()).collect();
    defined.sort_by(f64::total_cmp);
    Interval {
        value: percentile(&defined, 0.5),
        ..interval(f64::NAN, defined)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(f: &[f64], k: &[u64]) -> Vec<ValidationRow> {
        f.iter()
            .zip(k)
            .map(|(&f_p, &captures)| ValidationRow {
                composition: Composition::new(vec![1]),
                f_p,
                captures,
            })
            .collect()
    }

    #[test]
    fn the_models_best_among_tied_f_p_is_the_one_with_more_captures() {
        // validate-model once printed "the model's best ... captures in 80.0%; the most
        // successful ... in 90.0%" for two compositions of equal f_p.
        let r = rows(&[0.7, 0.9, 0.9, 0.2], &[5, 8, 9, 9]);
        let (best_f, best_s) = best_compositions(&r);
        assert_eq!(best_f.map(|x| (x.f_p, x.captures)), Some((0.9, 9)));
        // Most captures, ties to the higher f_p: the same row, as top1_agrees says.
        assert_eq!(best_s.map(|x| (x.f_p, x.captures)), Some((0.9, 9)));
        let f: Vec<f64> = r.iter().map(|x| x.f_p).collect();
        let k: Vec<f64> = r.iter().map(|x| x.captures as f64).collect();
        assert_eq!(top1_agrees(&f, &k), Some(true));
        assert_eq!(best_compositions(&[]), (None, None));
    }

    #[test]
    fn top1_agreement_counts_ties_on_either_side() {
        assert_eq!(top1_agrees(&[0.9, 0.5, 0.1], &[0.8, 0.9, 0.0]), Some(false));
        assert_eq!(top1_agrees(&[0.9, 0.5, 0.1], &[0.9, 0.9, 0.0]), Some(true));
        assert_eq!(top1_agrees(&[0.9, 0.9, 0.1], &[0.2, 0.7, 0.7]), Some(true));
        assert_eq!(top1_agrees(&[], &[]), None);
        assert_eq!(
            top1_agrees(&[0.9, 0.1], &[0.0, 0.0]),
            None,
            "constant success"
        );
    }

    #[test]
    fn the_noise_ceiling_is_one_for_certain_outcomes_and_falls_with_close_rates() {
        // Rates at 0 or 1 never move: every redraw ranks them as measured.
        let certain = rows(&[0.0; 4], &[0, 0, 100, 100]);
        let c = noise_ceiling(&certain, 100, 200, 1);
        assert_eq!(c.defined, 200);
        assert!(
            [c.value, c.low, c.high]
                .iter()
                .all(|x| (x - 1.0).abs() < 1e-12),
            "{c:?}"
        );
        // Far-apart rates keep their order; close ones swap often.
        let far = noise_ceiling(&rows(&[0.0; 4], &[5, 35, 65, 95]), 100, 200, 1);
        let close = noise_ceiling(&rows(&[0.0; 4], &[48, 50, 52, 54]), 100, 200, 1);
        assert!((far.value - 1.0).abs() < 1e-12, "{far:?}");
        assert!(close.value < 0.9 && close.low < 0.0, "{close:?}");
        assert_eq!(
            close,
            noise_ceiling(&rows(&[0.0; 4], &[48, 50, 52, 54]), 100, 200, 1)
        );
        // A constant rate column has no ρ in any redraw that stays constant.
        let flat = noise_ceiling(&rows(&[0.0; 3], &[0, 0, 0]), 100, 50, 1);
        assert_eq!(flat.defined, 0);
        assert!(flat.value.is_nan());
    }

    #[test]
    fn the_bootstrap_is_seeded_and_brackets_the_measured_value() {
        // Close rates (10 % .. 18 % of 100): resamples often swap neighbours.
        let r = rows(&[0.1, 0.3, 0.5, 0.7, 0.9], &[10, 12, 14, 16, 18]);
        let a = validation_stats(&r, 100, 400, 7);
        assert_eq!(a, validation_stats(&r, 100, 400, 7));
        assert_ne!(a, validation_stats(&r, 100, 400, 8));
        assert_eq!(a.rho.value, 1.0);
        assert_eq!(a.tau.value, 1.0);
        assert_eq!(a.top1.value, 1.0);
        assert!(a.rho.low < 0.5 && a.rho.high == 1.0, "{a:?}");
        assert!(a.tau.low < a.tau.high && a.tau.high == 1.0, "{a:?}");
        assert!(a.top1_share > 0.2 && a.top1_share < 0.9, "{a:?}");
        // Saturated outcomes never vary: 0 % and 100 % resample to themselves.
        let s = validation_stats(&rows(&[0.2, 0.8], &[0, 100]), 100, 50, 1);
        assert_eq!((s.rho.low, s.rho.high, s.top1_share), (1.0, 1.0, 1.0));
        // A constant success column: ρ and τ undefined in every resample.
        let c = validation_stats(&rows(&[0.2, 0.8], &[0, 0]), 100, 50, 1);
        assert!(c.rho.value.is_nan() && c.rho.defined == 0 && c.rho.low.is_nan());
        assert!(c.top1.value.is_nan() && c.top1_share.is_nan());
    }

    #[test]
    fn percentiles_interpolate_like_numpy() {
        // numpy.percentile([1, 2, 3, 4], [2.5, 97.5]) = [1.075, 3.925].
        let v = [1.0, 2.0, 3.0, 4.0];
        assert!((percentile(&v, 0.025) - 1.075).abs() < 1e-12);
        assert!((percentile(&v, 0.975) - 3.925).abs() < 1e-12);
    }
}
