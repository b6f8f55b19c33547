//! The two model-against-simulator jobs as library calls with typed results:
//! `validate-model` (each area's f_p beside the scripted capture rates, with ρ, τ-b and
//! top-1 and their intervals) and `fit-model` (the fitted model on every map, judged
//! leave-one-map-out). The CLI parses options into these requests and formats what
//! comes back.

#![forbid(unsafe_code)]

use super::fit::{leave_one_map_out_with, map_outcomes, map_samples, HeldOut, MapOutcome};
use super::validate::{
    rescore, scripted_captures, validation_stats, ValidationRow, ValidationStats,
};
use crate::db::{DataDir, Database, Map, Scenario};
use crate::error::{Error, Result};
use crate::proficiency::{AreaProfile, Composition, FittedParams, ModelChoice, Scorer};
use crate::sim::{Arena, PoliceScript, SimConfig};

/// A map and the indices of the task areas a validation scores on it.
#[derive(Debug, Clone)]
pub struct ValidationTarget {
    /// The map (its episodes run on the whole map).
    pub map: Map,
    /// Indices into `map.areas`.
    pub areas: Vec<usize>,
}

/// The maps and areas `validate-model` runs: `map`'s first area or the one named
/// `area`, or with `all_maps` every area of every bundled map.
pub fn validation_targets(
    data: &DataDir,
    db: &Database,
    map: &str,
    area: Option<&str>,
    all_maps: bool,
) -> Result<Vec<ValidationTarget>> {
    let maps = if all_maps {
        data.bundled("maps", "toml")
    } else {
        vec![map.to_string()]
    };
    let mut out = Vec::new();
    for m in &maps {
        let map = data.map(m, db)?;
        let areas: Vec<usize> = match (area, all_maps) {
            (Some(n), _) => vec![map.area_index(n, "--area")?],
            (None, true) => (0..map.areas.len()).collect(),
            (None, false) => vec![0],
        };
        out.push(ValidationTarget { map, areas });
    }
    Ok(out)
}

/// What every area of a validation shares: the compositions, the episodes each runs,
/// the seed, the scripted police and the bootstrap resamples.
#[derive(Debug, Clone)]
pub struct ValidationPlan {
    /// The compositions compared.
    pub compositions: Vec<Composition>,
    /// Episodes per composition.
    pub episodes: u64,
    /// Run seed (composition k's episodes from `episode_seed(seed, k)`).
    pub seed: u64,
    /// The scripted police.
    pub police: PoliceScript,
    /// Bootstrap resamples over episodes for the intervals.
    pub resamples: usize,
}

impl ValidationPlan {
    /// Refuse an episode count or a resample count outside the documented limits.
    pub fn check(&self) -> Result<()> {
        crate::limits::eval_episodes("--episodes", self.episodes)?;
        if !(1..=100_000).contains(&self.resamples) {
            return Err(Error::request(format!(
                "--resamples: {} is outside 1..=100000",
                self.resamples
            )));
        }
        Ok(())
    }
}

/// Who ran a validation's episodes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ValidationPolice {
    /// The scripted police.
    Scripted(PoliceScript),
    /// A generalist policy file (`mixrl eval --policy`'s), acting deterministically.
    Learned(std::path::PathBuf),
}

impl ValidationPolice {
    /// Its name in outputs: the script's, or `learned`.
    pub fn name(&self) -> &'static str {
        match self {
            ValidationPolice::Scripted(p) => p.name(),
            ValidationPolice::Learned(_) => "learned",
        }
    }
}

/// One area's validation: every composition's f_p and captures, ρ, and the statistics.
#[derive(Debug, Clone)]
pub struct AreaValidation {
    /// The map's name.
    pub map: String,
    /// The area's name.
    pub area: String,
    /// The police that ran the episodes.
    pub police: ValidationPolice,
    /// Episodes per composition.
    pub episodes: u64,
    /// One row per composition, in the plan's order.
    pub rows: Vec<ValidationRow>,
    /// Spearman's ρ on the measured rates (NaN when a column is constant).
    pub rho: f64,
    /// τ-b, top-1 and the bootstrap intervals.
    pub stats: ValidationStats,
}

impl AreaValidation {
    /// A composition's measured capture rate.
    pub fn rate(&self, row: &ValidationRow) -> f64 {
        row.captures as f64 / self.episodes as f64
    }
}

/// The simulator configuration of a scenario: its capture radius and quorum, every
/// other value the simulator's default.
pub fn scenario_sim_config(s: &Scenario) -> SimConfig {
    SimConfig {
        capture_radius_m: s.capture.radius_m,
        quorum: s.model.quorum,
        ..SimConfig::default()
    }
}

/// Validate `model` on every target: each map's episodes run once by the scripted police
/// of `plan` (on the current rayon pool), every area scored on them; `on_area(map, area)`
/// after each area.
pub fn validate_targets(
    db: &Database,
    scenario: &Scenario,
    model: &ModelChoice,
    targets: &[ValidationTarget],
    plan: &ValidationPlan,
    on_area: &dyn Fn(&str, &str),
) -> Result<Vec<AreaValidation>> {
    plan.check()?;
    let mut out = Vec::new();
    for t in targets {
        let arena = Arena::new(db.clone(), t.map.clone(), scenario_sim_config(scenario))?;
        let captures = scripted_captures(
            &arena,
            &plan.compositions,
            plan.episodes,
            plan.seed,
            plan.police,
        );
        let police = ValidationPolice::Scripted(plan.police);
        let scored = ScoredTarget {
            target: t,
            police,
            captures: &captures,
        };
        out.extend(score_areas(
            db,
            scenario.model.quorum,
            model,
            &scored,
            plan,
            on_area,
        ));
    }
    Ok(out)
}

/// One target's measured captures (per composition of the plan) and who ran them.
pub(crate) struct ScoredTarget<'a> {
    pub(crate) target: &'a ValidationTarget,
    pub(crate) police: ValidationPolice,
    pub(crate) captures: &'a [u64],
}

/// Every area of a target scored by `model` on the same captures.
pub(crate) fn score_areas(
    db: &Database,
    quorum: u32,
    model: &ModelChoice,
    s: &ScoredTarget,
    plan: &ValidationPlan,
    on_area: &dyn Fn(&str, &str),
) -> Vec<AreaValidation> {
    let map = &s.target.map;
    s.target
        .areas
        .iter()
        .map(|&ai| {
            let area = &map.areas[ai];
            let scorer = model.apply(Scorer::new(db, AreaProfile::new(map, area, db), quorum));
            let (rows, rho) = rescore(&scorer, &plan.compositions, s.captures, plan.episodes);
            let stats = validation_stats(&rows, plan.episodes, plan.resamples, plan.seed);
            on_area(&map.name, &area.name);
            AreaValidation {
                map: map.name.clone(),
                area: area.name.clone(),
                police: s.police.clone(),
                episodes: plan.episodes,
                rows,
                rho,
                stats,
            }
        })
        .collect()
}

/// Every map's outcomes, simulated as `validate-model --all-maps` runs them (the same
/// seed gives its episodes), on the current rayon pool; `on_map(name)` before each map.
pub fn simulate_map_outcomes(
    db: &Database,
    scenario: &Scenario,
    maps: &[Map],
    plan: &ValidationPlan,
    on_map: &dyn Fn(&str),
) -> Result<Vec<MapOutcome>> {
    crate::limits::eval_episodes("--episodes", plan.episodes)?;
    let mut out = Vec::new();
    for map in maps {
        on_map(&map.name);
        let arena = Arena::new(db.clone(), map.clone(), scenario_sim_config(scenario))?;
        out.extend(map_outcomes(
            &arena,
            scenario.model.quorum,
            &plan.compositions,
            plan.episodes,
            plan.seed,
            plan.police,
        ));
    }
    Ok(out)
}

/// The fitted model judged leave-one-map-out, and fitted on every map.
#[derive(Debug, Clone)]
pub struct ModelFit {
    /// Each map held out of the fit and scored.
    pub held_out: Vec<HeldOut>,
    /// The parameters fitted on every map.
    pub all: FittedParams,
    /// Fitting samples used (outcomes × scored areas).
    pub samples: usize,
}

/// Fit the model to `outcomes` on `maps` (scored on each map whole or on each of its
/// areas), leave-one-map-out and on every map, on the current rayon pool;
/// `on_fit(what)` as each fit is done ("MAP held out and scored", then "fitting on
/// every map").
pub fn fit_on_maps(
    db: &Database,
    quorum: u32,
    maps: &[Map],
    outcomes: &[MapOutcome],
    unit: super::fit::SampleArea,
    on_fit: &dyn Fn(&str),
) -> ModelFit {
    let samples: Vec<_> = maps
        .iter()
        .flat_map(|m| map_samples(m, db, quorum, outcomes, unit))
        .collect();
    let held_out =
        leave_one_map_out_with(&samples, &|m| on_fit(&format!("{m} held out and scored")));
    let all = crate::proficiency::fit(&samples);
    on_fit("fitted on every map");
    ModelFit {
        held_out,
        all,
        samples: samples.len(),
    }
}
