//! A generalist run's task distribution as a run's `[tasks]` section says it: which maps
//! (and their orientations and generated companions), which robot types and team sizes,
//! the seeded split that holds compositions out, and the actor's form; and the task set
//! it stands for.

#![forbid(unsafe_code)]

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::features::MAX_TEAM;
use super::setnet::Head;
use super::tasks::{compositions, split, CompositionSplit, TaskSet};
use super::trainer::GeneralConfig;
use crate::db::{DataDir, Database, RobotTypeId};
use crate::error::{Error, Result};
use crate::rl::config::MaddpgConfig;
use crate::rl::env::default_max_steps;
use crate::rl::learn::LearnConfig;
use crate::rl::ppo::PpoConfig;
use crate::sim::{Arena, SimConfig};

/// Robot types the compositions are made of.
pub const GENERALIST_TYPES: [&str; 3] = ["firefly", "iris", "husky"];
/// Team sizes trained on.
pub const GENERALIST_SIZES: std::ops::RangeInclusive<usize> = 2..=4;
/// Maps trained on (the campus map's areas are these maps and the library's, so it is
/// left out with the library).
pub const TRAIN_MAPS: [&str; 2] = ["risman_plaza", "student_center"];
/// Orientations of each training map trained on (rotations and mirror images,
/// [`crate::db::Sketch::oriented`]; 1 is the map as drawn).
pub const ORIENTATIONS: u8 = 8;
/// Generated maps trained on ([`crate::db::generated_map`] of seeds 0..this).
pub const GENERATED_MAPS: u64 = 48;
/// How many times more often each orientation of a bundled training map is drawn than
/// a generated map (3: half the episodes on the bundled maps; docs/generalist.md).
pub const BUNDLED_WEIGHT: usize = 3;
/// Seed of the draw that holds compositions out.
pub const SPLIT_SEED: u64 = 2026;
/// Share of the compositions held out.
pub const HELD_OUT_FRACTION: f64 = 0.2;

/// Largest number of generated maps a run may train on (each arena holds its terrain
/// graphs and time fields: about 1.4 MB, so 1,000 of them about 1.4 GB).
const MAX_GENERATED: u64 = 1000;
/// Largest teammate encoding.
const MAX_EMBED: usize = 4096;

/// The `[tasks]` section: what a generalist trains on. Its defaults are the bundled
/// generalist's (docs/generalist.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TasksSpec {
    /// How capabilities condition the actor's output.
    pub head: Head,
    /// Encoding width of a teammate.
    pub embed: usize,
    /// Zero the actor's own absolute position.
    pub blind_position: bool,
    /// Maps trained on (bundled names or paths), each drawn as given and turned.
    pub maps: Vec<String>,
    /// Orientations of each map trained on (1 = as drawn; up to 8: the rotations and
    /// mirror images).
    pub orientations: u8,
    /// Generated maps trained on (seeds 0..this).
    pub generated_maps: u64,
    /// Draws of each orientation of a named map per generated map's one.
    pub bundled_weight: usize,
    /// Robot types the compositions are made of.
    pub types: Vec<String>,
    /// Smallest and largest team.
    pub sizes: [usize; 2],
    /// Share of the compositions held out (never drawn in training).
    pub held_out_fraction: f64,
    /// Seed of the draw that holds them out.
    pub split_seed: u64,
}

impl Default for TasksSpec {
    fn default() -> Self {
        Self {
            head: Head::Concat,
            embed: 32,
            blind_position: false,
            maps: TRAIN_MAPS.map(String::from).to_vec(),
            orientations: ORIENTATIONS,
            generated_maps: GENERATED_MAPS,
            bundled_weight: BUNDLED_WEIGHT,
            types: GENERALIST_TYPES.map(String::from).to_vec(),
            sizes: [*GENERALIST_SIZES.start(), *GENERALIST_SIZES.end()],
            held_out_fraction: HELD_OUT_FRACTION,
            split_seed: SPLIT_SEED,
        }
    }
}

impl TasksSpec {
    /// Every value in range: the key and what is wrong.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        if self.maps.is_empty() {
            return Err(("maps", "name at least one map".into()));
        }
        let mut named = std::collections::BTreeSet::new();
        if let Some(m) = self.maps.iter().find(|m| !named.insert(m.as_str())) {
            return Err((
                "maps",
                format!("'{m}' is named twice (bundled_weight weighs maps)"),
            ));
        }
        if !(1..=8).contains(&self.orientations) {
            return Err((
                "orientations",
                format!("{} is outside 1..=8", self.orientations),
            ));
        }
        if self.generated_maps > MAX_GENERATED {
            return Err((
                "generated_maps",
                format!("{} is above the limit {MAX_GENERATED}", self.generated_maps),
            ));
        }
        if !(1..=1000).contains(&self.bundled_weight) {
            return Err((
                "bundled_weight",
                format!("{} is outside 1..=1000", self.bundled_weight),
            ));
        }
        if !(1..=MAX_EMBED).contains(&self.embed) {
            return Err((
                "embed",
                format!("{} is outside 1..={MAX_EMBED}", self.embed),
            ));
        }
        let [lo, hi] = self.sizes;
        if !(1 <= lo && lo <= hi && hi <= MAX_TEAM) {
            return Err((
                "sizes",
                format!("[{lo}, {hi}]: give 1 <= smallest <= largest <= {MAX_TEAM}"),
            ));
        }
        if !(0.0..1.0).contains(&self.held_out_fraction) {
            return Err((
                "held_out_fraction",
                format!("{} is outside [0, 1)", self.held_out_fraction),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        match self.types.iter().find(|t| !seen.insert(t.as_str())) {
            _ if self.types.is_empty() => Err(("types", "name at least one robot type".into())),
            Some(t) => Err(("types", format!("'{t}' is named twice"))),
            None => Ok(()),
        }
    }

    /// The robot types named, in `db`.
    pub fn type_ids(&self, db: &Database) -> Result<Vec<RobotTypeId>> {
        self.types
            .iter()
            .map(|n| match db.robot_by_name(n) {
                None => Err(Error::request(format!(
                    "tasks.types: the database has no robot type '{n}'"
                ))),
                Some(t) if t == db.target() => Err(Error::request(format!(
                    "tasks.types: '{n}' is the criminal's type, not a police robot"
                ))),
                Some(t) => Ok(t),
            })
            .collect()
    }

    /// The compositions, split into trained and held out.
    pub fn split(&self, db: &Database) -> Result<CompositionSplit> {
        let all = compositions(&self.type_ids(db)?, self.sizes[0]..=self.sizes[1]);
        Ok(split(&all, self.held_out_fraction, self.split_seed))
    }

    /// The generalist's hyper-parameters: this section's actor form with the run's
    /// `[maddpg]` widths and discount, `[ppo]` and `[learn]`.
    pub fn config(
        &self,
        maddpg: &MaddpgConfig,
        ppo: &PpoConfig,
        learn: &LearnConfig,
    ) -> GeneralConfig {
        GeneralConfig {
            hidden: maddpg.hidden,
            embed: self.embed,
            head: self.head,
            gamma: maddpg.gamma,
            action_repeat: maddpg.action_repeat,
            ppo: ppo.clone(),
            learn: learn.clone(),
            blind_position: self.blind_position,
        }
    }

    /// The training task set on `data`'s maps with `db` (which may hold more robot types
    /// than the data files: training variants), every arena with `sim` and its own
    /// horizon; and the split.
    pub fn task_set(
        &self,
        data: &DataDir,
        db: &Database,
        sim: &SimConfig,
        action_repeat: u32,
    ) -> Result<(TaskSet, CompositionSplit)> {
        let made = |m: crate::db::Map| map_arena(db, m, sim, action_repeat);
        let named: Vec<crate::db::Map> = self
            .maps
            .iter()
            .map(|n| data.map(n, db).map_err(in_maps))
            .collect::<Result<_>>()?;
        let mut maps = named
            .iter()
            .map(|m| made(m.clone()))
            .collect::<Result<Vec<_>>>()?;
        for (name, m) in self.maps.iter().zip(&named) {
            let sketch = crate::db::Sketch::of_map(m, db);
            for k in 1..self.orientations {
                maps.push(made(
                    sketch.oriented(k, &format!("{name}@{k}")).to_map(db)?,
                )?);
            }
        }
        let once = maps.clone();
        for _ in 1..self.bundled_weight {
            maps.extend(once.iter().cloned());
        }
        for seed in 0..self.generated_maps {
            let name = format!("generated-{seed:04}");
            maps.push(made(crate::db::generated_map(db, seed, &name)?)?);
        }
        let split = self.split(db)?;
        let set = TaskSet::new(maps, split.train.clone())
            .map_err(|e| Error::request(format!("tasks: {e}")))?;
        Ok((set, split))
    }
}

/// A map's error as `[tasks] maps`' (the data directory says `--map`).
pub(crate) fn in_maps(e: Error) -> Error {
    let m = e.to_string();
    Error::request(format!(
        "tasks.maps: {}",
        m.strip_prefix("--map: ").unwrap_or(&m)
    ))
}

/// The arena of `map` with `sim` and the map's own horizon (1.25 × its unopposed
/// criminal's time, as `train` sets it).
pub fn map_arena(
    db: &Database,
    map: crate::db::Map,
    sim: &SimConfig,
    action_repeat: u32,
) -> Result<(String, Arc<Arena>)> {
    let probe = Arena::new(db.clone(), map.clone(), sim.clone())?;
    let mut sim = sim.clone();
    sim.max_steps = default_max_steps(&probe, action_repeat);
    Ok((map.name.clone(), Arena::new(db.clone(), map, sim)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_sections_name_their_key() {
        let bad = |f: &dyn Fn(&mut TasksSpec)| {
            let mut s = TasksSpec::default();
            f(&mut s);
            s.validate().unwrap_err().0
        };
        assert!(TasksSpec::default().validate().is_ok());
        assert_eq!(bad(&|s| s.maps.clear()), "maps");
        assert_eq!(bad(&|s| s.orientations = 9), "orientations");
        assert_eq!(bad(&|s| s.sizes = [3, 2]), "sizes");
        assert_eq!(bad(&|s| s.sizes = [1, 7]), "sizes");
        assert_eq!(bad(&|s| s.held_out_fraction = 1.0), "held_out_fraction");
        assert_eq!(
            bad(&|s| s.held_out_fraction = f64::NAN),
            "held_out_fraction"
        );
        assert_eq!(bad(&|s| s.types.push("iris".into())), "types");
        assert_eq!(bad(&|s| s.types.clear()), "types");
        assert_eq!(bad(&|s| s.embed = 0), "embed");
        assert_eq!(bad(&|s| s.maps.push("risman_plaza".into())), "maps");
        assert_eq!(bad(&|s| s.generated_maps = 1001), "generated_maps");
    }
}
