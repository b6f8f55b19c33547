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
    /// `rho_fitted` with its bootstrap interval over the held-out map's episodes (each
    /// sample's captures redrawn as Binomial(episodes, rate), 1,000 times, seeded);
    /// NaN bounds when the map's samples differ in episodes.
    pub rho_fitted_interval: super::Interval,
    /// The noise ceiling of ρ on the held-out map ([`super::noise_ceiling`]).
    pub ceiling: super::Interval,
}

/// Resamples of the held-out intervals.
const RESAMPLES: usize = 1000;

/// Leave-one-map-out: for each map in `samples` (in first-appearance order), fit on the
/// samples of every other map and score Spearman's ρ on that map's samples.
pub fn leave_one_map_out(samples: &[Sample]) -> Vec<HeldOut> {
    leave_one_map_out_with(samples, &|_| {})
}

/// [`leave_one_map_out`], calling `on_map` with each map's name once it is held out
/// and scored (for progress).
pub fn leave_one_map_out_with(samples: &[Sample], on_map: &dyn Fn(&str)) -> Vec<HeldOut> {
    let mut maps: Vec<&str> = Vec::new();
    for s in samples {
        if !maps.contains(&s.map.as_str()) {
            maps.push(&s.map);
        }
    }
    maps.iter()
        .enumerate()
        .map(|(mi, &m)| {
            let train: Vec<Sample> = samples.iter().filter(|s| s.map != m).cloned().collect();
            let test: Vec<&Sample> = samples.iter().filter(|s| s.map == m).collect();
            let params = fit(&train);
            let (rho_fitted_interval, ceiling) = held_out_intervals(&test, &params, mi as u64);
            let succ: Vec<f64> = test
                .iter()
                .map(|s| s.captures as f64 / s.episodes as f64)
                .collect();
            let score = |p: &FittedParams| {
                let f: Vec<f64> = test.iter().map(|s| p.f_p(&s.factors)).collect();
                spearman(&f, &succ)
            };
            on_map(m);
            HeldOut {
                map: m.to_string(),
                params,
                rho_fitted: score(&params),
                rho_v1: score(&FittedParams::default()),
                rho_fitted_interval,
                ceiling,
            }
        })
        .collect()
}

/// The bootstrap interval of the fitted ρ on `test` and its noise ceiling, from `seed`.
fn held_out_intervals(
    test: &[&Sample],
    params: &FittedParams,
    seed: u64,
) -> (super::Interval, super::Interval) {
    let episodes = test.first().map_or(0, |s| s.episodes);
    if episodes == 0 || test.iter().any(|s| s.episodes != episodes) {
        let none = super::Interval {
            value: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
            defined: 0,
        };
        return (none, none);
    }
    let rows: Vec<super::ValidationRow> = test
        .iter()
        .map(|s| super::ValidationRow {
            composition: crate::proficiency::Composition::new(Vec::new()),
            f_p: params.f_p(&s.factors),
            captures: s.captures,
        })
        .collect();
    (
        super::validation_stats(&rows, episodes, RESAMPLES, seed).rho,
        super::noise_ceiling(&rows, episodes, RESAMPLES, seed),
    )
}

/// One map's simulator outcome for one composition (episodes on the whole map, as
/// `validate-model` runs them): a row of the outcomes file `fit-model` writes and reads.
#[derive(Debug, Clone, PartialEq)]
pub struct MapOutcome {
    /// The map's name.
    pub map: String,
    /// The police composition.
    pub composition: crate::proficiency::Composition,
    /// Episodes run.
    pub episodes: u64,
    /// Captures.
    pub captures: u64,
}

/// Header of the outcomes file.
pub const OUTCOMES_HEADER: [&str; 4] = ["map", "composition", "episodes", "captures"];

/// Run every composition in `comps` on `arena`'s map with the scripted `police` (the
/// episodes `validate-model --seed seed` runs), on the current rayon pool.
pub fn map_outcomes(
    arena: &std::sync::Arc<crate::sim::Arena>,
    quorum: u32,
    comps: &[crate::proficiency::Composition],
    episodes: u64,
    seed: u64,
    police: crate::sim::PoliceScript,
) -> Vec<MapOutcome> {
    use crate::proficiency::{AreaProfile, Scorer};
    let (map, db) = (&arena.map, &arena.db);
    let first = Scorer::new(db, AreaProfile::new(map, &map.areas[0], db), quorum);
    let (rows, _) = super::validate_model(arena, &first, comps, episodes, seed, police);
    rows.into_iter()
        .map(|r| MapOutcome {
            map: map.name.clone(),
            composition: r.composition,
            episodes,
            captures: r.captures,
        })
        .collect()
}

/// Which area a map's outcomes are scored on (`fit-model --score-on map|areas`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SampleArea {
    /// The whole map, where the episodes run: one sample per outcome.
    #[value(name = "map")]
    WholeMap,
    /// Each of the map's task areas, as `validate-model --all-maps` scores them: one
    /// sample per area and outcome, the areas sharing the map's captures.
    #[value(name = "areas")]
    EachArea,
}

/// Fitting samples of `outcomes` on `map` (the outcomes of other maps are skipped).
pub fn map_samples(
    map: &crate::db::Map,
    db: &crate::db::Database,
    quorum: u32,
    outcomes: &[MapOutcome],
    unit: SampleArea,
) -> Vec<Sample> {
    use crate::proficiency::{AreaProfile, Scorer};
    let whole = [crate::db::Area {
        name: map.name.clone(),
        x0: 0,
        y0: 0,
        x1: map.width - 1,
        y1: map.height - 1,
        entry: crate::db::Cell {
            x: (map.width - 1) / 2,
            y: (map.height - 1) / 2,
        },
    }];
    let areas = match unit {
        SampleArea::WholeMap => &whole[..],
        SampleArea::EachArea => &map.areas[..],
    };
    let mut out = Vec::new();
    for area in areas {
        let scorer = Scorer::new(db, AreaProfile::new(map, area, db), quorum);
        for o in outcomes.iter().filter(|o| o.map == map.name) {
            out.push(Sample {
                map: map.name.clone(),
                factors: scorer.explain(&o.composition),
                episodes: o.episodes,
                captures: o.captures,
            });
        }
    }
    out
}

/// The outcomes as CSV text (the header, then one row per outcome in order).
pub fn outcomes_to_csv(db: &crate::db::Database, outcomes: &[MapOutcome]) -> String {
    let mut out = OUTCOMES_HEADER.join(",") + "\n";
    for o in outcomes {
        out.push_str(&format!(
            "{},{},{},{}\n",
            o.map,
            crate::proficiency::composition_label(db, &o.composition),
            o.episodes,
            o.captures
        ));
    }
    out
}

/// Parse an outcomes file (as [`outcomes_to_csv`] writes) whose maps are among `maps`;
/// errors name the file, line and field (an unknown map or robot type, captures above
/// episodes, a repeated row).
pub fn parse_outcomes(
    path: &std::path::Path,
    text: &str,
    db: &crate::db::Database,
    maps: &[&str],
) -> Result<Vec<MapOutcome>, crate::error::DataError> {
    use crate::error::DataError;
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Row {
        map: String,
        composition: String,
        episodes: u64,
        captures: u64,
    }
    let rows: Vec<(usize, Row)> = crate::db::read_csv_table(path, text, &OUTCOMES_HEADER)?;
    let mut out: Vec<MapOutcome> = Vec::with_capacity(rows.len());
    let mut seen = std::collections::HashSet::new();
    for (line, r) in rows {
        let err = |field: &str, msg: String| DataError::new(path, Some(line), field, msg);
        if !maps.contains(&r.map.as_str()) {
            return Err(err(
                "map",
                format!("unknown map '{}' (known: {})", r.map, maps.join(", ")),
            ));
        }
        let composition = crate::proficiency::composition_from_label(db, &r.composition)
            .map_err(|m| err("composition", m))?;
        if r.episodes == 0 || r.captures > r.episodes {
            return Err(err(
                "captures",
                format!("{} captures of {} episodes", r.captures, r.episodes),
            ));
        }
        if !seen.insert((r.map.clone(), composition.clone())) {
            return Err(err(
                "composition",
                format!("a second row for {} on {}", r.composition, r.map),
            ));
        }
        out.push(MapOutcome {
            map: r.map,
            composition,
            episodes: r.episodes,
            captures: r.captures,
        });
    }
    if out.is_empty() {
        return Err(DataError::new(path, None, "", "no outcomes"));
    }
    Ok(out)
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
            quorum_weight: 1.0,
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
