//! Leave-one-map-out judgement of the fitted model (`crate::proficiency::fit`): fit on
//! every map but one, score Spearman's ρ on the one left out, beside model v1.

#![forbid(unsafe_code)]

use crate::analysis::spearman;
use crate::proficiency::{fit, FittedParams, Sample};

/// One held-out map of a leave-one-map-out evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOut {
    /// The map left out of the fit.
    pub map: String,
    /// The parameters fitted on every other map.
    pub params: FittedParams,
    /// Spearman's ρ between the fitted f_p and the success rate on the held-out map.
    pub rho_fitted: f64,
    /// The same for model v1.
    pub rho_v1: f64,
}

/// Leave-one-map-out: for each map in `samples` (in first-appearance order), fit on the
/// samples of every other map and score Spearman's ρ on that map's samples.
pub fn leave_one_map_out(samples: &[Sample]) -> Vec<HeldOut> {
    let mut maps: Vec<&str> = Vec::new();
    for s in samples {
        if !maps.contains(&s.map.as_str()) {
            maps.push(&s.map);
        }
    }
    maps.iter()
        .map(|&m| {
            let train: Vec<Sample> = samples.iter().filter(|s| s.map != m).cloned().collect();
            let test: Vec<&Sample> = samples.iter().filter(|s| s.map == m).collect();
            let params = fit(&train);
            let succ: Vec<f64> = test
                .iter()
                .map(|s| s.captures as f64 / s.episodes as f64)
                .collect();
            let score = |p: &FittedParams| {
                let f: Vec<f64> = test.iter().map(|s| p.f_p(&s.factors)).collect();
                spearman(&f, &succ)
            };
            HeldOut {
                map: m.to_string(),
                params,
                rho_fitted: score(&params),
                rho_v1: score(&FittedParams::default()),
            }
        })
        .collect()
}

/// The simulator outcomes of every composition in `comps` on `map` (episodes on the whole
/// map, as `validate-model` runs them), as fitting samples for each of the map's areas.
pub fn map_samples(
    arena: &std::sync::Arc<crate::sim::Arena>,
    quorum: u32,
    comps: &[crate::proficiency::Composition],
    episodes: u64,
    seed: u64,
    police: crate::sim::PoliceScript,
) -> Vec<Sample> {
    use crate::proficiency::{AreaProfile, Scorer};
    let (map, db) = (&arena.map, &arena.db);
    let first = Scorer::new(db, AreaProfile::new(map, &map.areas[0], db), quorum);
    let (rows, _) = super::validate_model(arena, &first, comps, episodes, seed, police);
    let mut out = Vec::new();
    for area in &map.areas {
        let scorer = Scorer::new(db, AreaProfile::new(map, area, db), quorum);
        for r in &rows {
            out.push(Sample {
                map: map.name.clone(),
                factors: scorer.explain(&r.composition),
                episodes,
                captures: r.captures,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proficiency::fitted_synthetic as synthetic;

    #[test]
    fn leave_one_map_out_never_fits_on_the_map_it_scores() {
        let truth = FittedParams {
            speed_exp: 2.0,
            sense_exp: 0.5,
            share_exp: 1.0,
            sense_floor: 0.3,
            saturation: 1.0,
        };
        let mut samples = synthetic(&truth, 3);
        // Map m2's outcomes are reversed: a fit that saw them would move away from the truth.
        for s in samples.iter_mut().filter(|s| s.map == "m2") {
            s.captures = s.episodes - s.captures;
        }
        let held = leave_one_map_out(&samples);
        assert_eq!(
            held.iter().map(|h| h.map.as_str()).collect::<Vec<_>>(),
            ["m0", "m1", "m2"]
        );
        let others: Vec<Sample> = samples.iter().filter(|s| s.map != "m2").cloned().collect();
        assert_eq!(
            held[2].params,
            fit(&others),
            "m2's parameters come from m0 and m1 alone"
        );
        assert!(
            (held[2].params.sense_floor - 0.3).abs() < 0.03,
            "{:?}",
            held[2].params
        );
        assert!(
            held[2].rho_fitted < 0.0,
            "reversed outcomes score negatively: {:?}",
            held[2]
        );
        // The others did see m2's reversed outcomes and fit worse than the truth.
        assert_ne!(held[0].params, held[2].params);
    }
}
