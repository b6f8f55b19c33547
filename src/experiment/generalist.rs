//! The generalist's experiment: which maps and compositions it trains on, which are held
//! out (fixed by a seeded draw, written in docs/generalist.md before any training run),
//! and its evaluation per map and composition.

#![forbid(unsafe_code)]

use std::path::Path;
use std::sync::Arc;

use rayon::prelude::*;

use crate::db::{DataDir, Database, RobotTypeId};
use crate::error::{Error, Result};
use crate::rl::general::{
    composition_name, compositions, evaluate_team, split, CompositionSplit, GeneralConfig,
    GeneralPolicy, Head, Task, TaskSet,
};
use crate::rl::{default_max_steps, Preset};
use crate::sim::Arena;

/// Robot types the compositions are made of.
pub const GENERALIST_TYPES: [&str; 3] = ["firefly", "iris", "husky"];
/// Team sizes trained on.
pub const GENERALIST_SIZES: std::ops::RangeInclusive<usize> = 2..=4;
/// Maps trained on (the campus map's areas are these maps and the library's, so it is
/// left out with the library).
pub const TRAIN_MAPS: [&str; 2] = ["risman_plaza", "student_center"];
/// The map held out entirely.
pub const HELD_OUT_MAP: &str = "library";
/// Seed of the draw that holds compositions out.
pub const SPLIT_SEED: u64 = 2026;
/// Share of the compositions held out.
pub const HELD_OUT_FRACTION: f64 = 0.2;

/// Everything a generalist run and its evaluation read.
#[derive(Clone)]
pub struct GeneralistSetup {
    /// The database.
    pub db: Database,
    /// Compositions trained on and held out.
    pub split: CompositionSplit,
    /// Training maps with the training compositions.
    pub train: TaskSet,
    /// Every map (training maps, then the held-out one) for evaluation.
    pub all_maps: TaskSet,
    /// Hyper-parameters.
    pub cfg: GeneralConfig,
}

/// Robot type ids of [`GENERALIST_TYPES`] in `db`.
fn types(db: &Database) -> Result<Vec<RobotTypeId>> {
    GENERALIST_TYPES
        .iter()
        .map(|n| {
            db.robot_by_name(n)
                .ok_or_else(|| Error::request(format!("the database has no robot type '{n}'")))
        })
        .collect()
}

/// Load the bundled (or `data_dir`'s) database and maps and split the compositions.
pub fn generalist_setup(data_dir: Option<&Path>, head: Head) -> Result<GeneralistSetup> {
    let data = DataDir::resolve(data_dir)?;
    let db = data.database()?;
    let (sim, maddpg, _) = Preset::Mappo.values();
    // Each map's horizon as a training run's: 1.25 × the unopposed criminal's time.
    let arena = |name: &str| -> Result<(String, Arc<Arena>)> {
        let map = data.map(name, &db)?;
        let probe = Arena::new(db.clone(), map.clone(), sim.clone());
        let mut sim = sim.clone();
        sim.max_steps = default_max_steps(&probe, maddpg.action_repeat);
        Ok((name.to_string(), Arena::new(db.clone(), map, sim)))
    };
    let train_maps = TRAIN_MAPS
        .iter()
        .map(|m| arena(m))
        .collect::<Result<Vec<_>>>()?;
    let mut every = train_maps.clone();
    every.push(arena(HELD_OUT_MAP)?);
    let all = compositions(&types(&db)?, GENERALIST_SIZES);
    let split = split(&all, HELD_OUT_FRACTION, SPLIT_SEED);
    let train = TaskSet::new(train_maps, split.train.clone()).map_err(Error::request)?;
    let all_maps = TaskSet::new(every, all).map_err(Error::request)?;
    Ok(GeneralistSetup {
        db,
        split,
        train,
        all_maps,
        cfg: GeneralConfig::preset(head),
    })
}

/// One map and composition's evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct CompositionCapture {
    /// Map name.
    pub map: String,
    /// The composition, `firefly+iris`.
    pub team: String,
    /// Whether the composition was held out of training.
    pub held_out_team: bool,
    /// Whether the map was held out of training.
    pub held_out_map: bool,
    /// Episodes.
    pub episodes: u64,
    /// Captures.
    pub captures: u64,
}

impl CompositionCapture {
    /// Capture rate.
    pub fn rate(&self) -> f64 {
        self.captures as f64 / self.episodes.max(1) as f64
    }
}

/// `policy` on every (map, composition) of `cases` (indices into `setup.all_maps`),
/// `episodes` deterministic episodes each against the scripted criminal.
pub fn evaluate_generalist(
    policy: &GeneralPolicy,
    setup: &GeneralistSetup,
    cases: &[Task],
    episodes: u64,
    seed: u64,
) -> Vec<CompositionCapture> {
    let tasks = &setup.all_maps;
    cases
        .par_iter()
        .map(|task| {
            let captures = evaluate_team(policy, tasks, task, &setup.cfg, episodes, seed);
            let map = tasks.maps[task.map].0.clone();
            CompositionCapture {
                held_out_map: map == HELD_OUT_MAP,
                map,
                team: composition_name(&setup.db, &task.team),
                held_out_team: setup.split.held_out.contains(&task.team),
                episodes,
                captures,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/generalist.md lists the held-out compositions the code holds out.
    #[test]
    fn the_documented_split_is_the_codes() {
        let setup = generalist_setup(None, Head::Concat).unwrap();
        let mut names: Vec<String> = setup
            .split
            .held_out
            .iter()
            .map(|t| composition_name(&setup.db, t))
            .collect();
        names.sort();
        let doc = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/generalist.md"),
        )
        .unwrap();
        let line = format!("- Held-out compositions: {}", names.join(", "));
        assert!(doc.contains(&line), "docs/generalist.md lacks: {line}");
        assert_eq!(setup.split.train.len(), 25);
        assert!(setup.all_maps.maps.iter().any(|m| m.0 == HELD_OUT_MAP));
        assert!(setup.train.maps.iter().all(|m| m.0 != HELD_OUT_MAP));
    }
}
