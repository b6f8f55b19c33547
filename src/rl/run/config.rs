//! A run's configuration: `config.toml`'s schema (`[run]`, `[sim]`, `[maddpg]`,
//! `[learn]`, and `[ppo]` for MAPPO runs), the optional `--training FILE` of `mixrl train`,
//! their validation, and the environment pieces a configuration stands for.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::db::{DataDir, RobotTypeId};
use crate::error::{line_col, DataError, Error, Result};
use crate::rl::config::{Algorithm, MaddpgConfig};
pub use crate::rl::env::default_max_steps;
use crate::rl::env::{RewardSpec, TrainEnv};
use crate::rl::general::{GeneralConfig, TaskSet, TasksSpec};
use crate::rl::learn::LearnConfig;
use crate::rl::ppo::PpoConfig;
use crate::rl::preset::Preset;
use crate::sim::{validate_sim, Arena, SimConfig};

/// Where the assignment prior comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PriorKind {
    /// Every police robot's engagement reward has weight 1.
    None,
    /// The optimizer's best team for the map's area has weight 1, the others
    /// `maddpg.prior_other_weight`.
    Optimizer,
}

pub use crate::rl::train::CriminalKind;

/// The `[run]` section: what is trained where.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Data directory (absolute).
    pub data_dir: PathBuf,
    /// Map: bundled name or path, as given.
    pub map: String,
    /// Fleet: bundled name or path, as given.
    pub fleet: String,
    /// Police robot ids (from the fleet), in agent order.
    pub team: Vec<String>,
    /// Their robot types (a check on resume).
    pub robot_types: Vec<String>,
    /// Episodes of the whole run.
    pub episodes: u64,
    /// Run seed.
    pub seed: u64,
    /// Proficiency reward R_position on (Mix-RL) or off (plain MADDPG).
    pub proficiency: bool,
    /// Assignment prior.
    pub prior: PriorKind,
    /// With `prior = "optimizer"`: the optimizer's team (ids), with weight 1.
    pub prior_team: Vec<String>,
    /// Its f_p for the map's area (model v1), when there is a prior.
    pub prior_f_p: Option<f64>,
    /// Who controls the criminal.
    pub criminal: CriminalKind,
    /// Checkpoint every this many episodes (and at the end).
    pub checkpoint_every: u64,
    /// The preset the `[sim]`, `[maddpg]` and `[learn]` values started from (they are
    /// written in full below; a `--training` file may have changed some).
    #[serde(default)]
    pub preset: Preset,
    /// Keep the replay buffer in the final checkpoint (default false: a finished run
    /// keeps its weights, optimiser state and counters, a few MB, and drops the replay
    /// buffer, up to 1.13 GB; such a run cannot be extended exactly).
    #[serde(default)]
    pub keep_replay: bool,
    /// SHA-256 of each data file the run reads (the three capability tables, the map
    /// and the fleet), recorded at its creation: every resume and evaluation refuses a
    /// run whose data changed under it (absent in runs made before it was recorded).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub data_sha256: BTreeMap<String, String>,
}

/// [`RunSpec::data_sha256`] of `spec`'s data as the files are now: the three capability
/// tables, and the map and the fleet, or with `tasks` each of its maps (`map:NAME`).
pub fn data_digests(spec: &RunSpec, tasks: Option<&TasksSpec>) -> Result<BTreeMap<String, String>> {
    let data = DataDir::resolve(Some(&spec.data_dir))?;
    let caps = data.root().join("capabilities");
    let mut files: Vec<(String, PathBuf)> = ["terrains.csv", "robots.csv", "capabilities.csv"]
        .iter()
        .map(|f| (format!("capabilities/{f}"), caps.join(f)))
        .collect();
    match tasks {
        Some(t) => {
            for m in &t.maps {
                let path = data.map_path(m).map_err(crate::rl::general::in_maps)?;
                files.push((format!("map:{m}"), path));
            }
        }
        None => {
            files.push(("map".to_string(), data.map_path(&spec.map)?));
            files.push(("fleet".to_string(), data.fleet_path(&spec.fleet)?));
        }
    }
    files
        .into_iter()
        .map(|(k, p)| {
            Ok((
                k,
                crate::rl::checkpoint::sha256_hex(&crate::error::read_bytes(&p)?),
            ))
        })
        .collect()
}

/// A run's whole configuration: `config.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// What and where.
    pub run: RunSpec,
    /// Simulator and reward parameters (β, γ of R_position among them).
    pub sim: SimConfig,
    /// MADDPG hyper-parameters.
    pub maddpg: MaddpgConfig,
    /// Reward forms, observations, schedules (absent in runs made before it existed:
    /// the paper preset's defaults).
    #[serde(default)]
    pub learn: LearnConfig,
    /// MAPPO's hyper-parameters (runs with `maddpg.algorithm = "mappo"` only; absent
    /// from other runs' files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ppo: Option<PpoConfig>,
    /// A generalist run's task distribution (`[tasks]`; `[run]`'s map, fleet and team
    /// are not read then): every episode draws a map and a composition. Absent from
    /// single-team runs' files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tasks: Option<TasksSpec>,
}

/// The optional `--config FILE` of `mixrl train`: any of `[sim]` and `[maddpg]`'s keys.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainFile {
    /// Simulator overrides.
    pub sim: SimConfig,
    /// MADDPG overrides.
    pub maddpg: MaddpgConfig,
    /// Learning overrides.
    pub learn: LearnConfig,
    /// MAPPO overrides (a `[ppo]` section; its defaults where the file has none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ppo: Option<PpoConfig>,
    /// A generalist's task distribution (a `[tasks]` section; MAPPO only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tasks: Option<TasksSpec>,
    /// Whether the file set `sim.max_steps` (otherwise it follows the map).
    #[serde(skip)]
    pub sets_max_steps: bool,
}

fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let line = e.span().map(|s| line_col(text, s.start).0);
    DataError::new(path, line, "", e.message().trim().to_string()).into()
}

impl TrainFile {
    /// A preset's values, as if from a file that sets them.
    pub fn preset(p: Preset) -> Self {
        let (sim, maddpg, learn) = p.values();
        Self {
            ppo: (maddpg.algorithm == Algorithm::Mappo).then(PpoConfig::default),
            sim,
            maddpg,
            learn,
            tasks: None,
            sets_max_steps: false,
        }
    }

    /// A generalist's values: the `mappo` preset's without its entropy bonus (with it
    /// the log-std grew through long runs over many maps; docs/generalist.md) and the
    /// bundled generalist's `[tasks]`.
    pub fn generalist() -> Self {
        let mut f = Self::preset(Preset::Mappo);
        f.ppo = Some(PpoConfig {
            entropy: 0.0,
            ..PpoConfig::default()
        });
        f.tasks = Some(TasksSpec::default());
        f
    }

    /// Read and validate a training config file (keys it does not set: the paper preset).
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_over(path, Preset::Paper)
    }

    /// Read and validate a training config file whose keys override preset `p`'s.
    pub fn load_over(path: &Path, p: Preset) -> Result<Self> {
        Self::load_over_values(path, Self::preset(p))
    }

    /// Read and validate a training config file whose keys override `base`'s.
    pub fn load_over_values(path: &Path, base: Self) -> Result<Self> {
        let text = crate::error::read_to_string(path)?;
        let raw: toml::Table = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        let base = toml::Table::try_from(base).expect("presets serialize");
        let mut merged = base;
        for (section, v) in &raw {
            match (merged.get_mut(section), v) {
                (Some(toml::Value::Table(dst)), toml::Value::Table(src)) => {
                    for (k, x) in src {
                        // The old names of R_position's weights.
                        let k = match (section.as_str(), k.as_str()) {
                            ("sim", "beta") => "position_beta",
                            ("sim", "gamma") => "position_gamma",
                            _ => k.as_str(),
                        };
                        dst.insert(k.to_string(), x.clone());
                    }
                }
                _ => {
                    merged.insert(section.clone(), v.clone());
                }
            }
        }
        // Parse the file alone first so that its own errors keep their line numbers.
        toml::from_str::<TrainFile>(&text).map_err(|e| toml_error(path, &text, &e))?;
        let mut f: TrainFile = merged.try_into().map_err(|e: toml::de::Error| {
            DataError::new(path, None, "", e.message().trim().to_string())
        })?;
        f.sets_max_steps = raw
            .get("sim")
            .and_then(|s| s.as_table())
            .is_some_and(|s| s.contains_key("max_steps"));
        f.maddpg
            .validate()
            .map_err(|(k, m)| DataError::new(path, None, format!("maddpg.{k}"), m))?;
        validate_sim(&f.sim).map_err(|(k, m)| DataError::new(path, None, format!("sim.{k}"), m))?;
        f.learn
            .validate()
            .map_err(|(k, m)| DataError::new(path, None, format!("learn.{k}"), m))?;
        if f.maddpg.algorithm != Algorithm::Mappo && !raw.contains_key("ppo") {
            // The preset's [ppo], under a file that chose another algorithm.
            f.ppo = None;
        }
        if f.ppo.is_some() && f.maddpg.algorithm != Algorithm::Mappo {
            return Err(DataError::new(
                path,
                None,
                "ppo",
                "a [ppo] section is for maddpg.algorithm = \"mappo\" only",
            )
            .into());
        }
        if let Some(p) = &f.ppo {
            p.validate()
                .map_err(|(k, m)| DataError::new(path, None, format!("ppo.{k}"), m))?;
        }
        if let Some(t) = &f.tasks {
            check_tasks(t, f.maddpg.algorithm, &f.sim)
                .map_err(|(k, m)| DataError::new(path, None, k, m))?;
        }
        Ok(f)
    }
}

/// A `[tasks]` section's values, the learner it needs and teams that can capture under
/// `sim`'s quorum: the key and what is wrong.
fn check_tasks(
    t: &TasksSpec,
    algorithm: Algorithm,
    sim: &SimConfig,
) -> std::result::Result<(), (String, String)> {
    if algorithm != Algorithm::Mappo {
        return Err((
            "tasks".into(),
            format!(
                "a [tasks] section trains a generalist (`mixrl train --generalist`) with maddpg.algorithm = \"mappo\", not \"{}\"",
                format!("{algorithm:?}").to_lowercase()
            ),
        ));
    }
    t.validate().map_err(|(k, m)| (format!("tasks.{k}"), m))?;
    if sim.quorum as usize > t.sizes[0] {
        return Err((
            "tasks.sizes".into(),
            format!(
                "teams of {} cannot capture: sim.quorum = {} police must meet the criminal",
                t.sizes[0], sim.quorum
            ),
        ));
    }
    Ok(())
}

/// Default checkpoint interval of `mixrl train`, episodes (each checkpoint holds the
/// replay buffer).
pub const DEFAULT_CHECKPOINT_EVERY: u64 = 5000;
/// `reproduce` checkpoints each run this many times (and at the end).
pub const REPRODUCE_CHECKPOINTS: u64 = 4;
/// `sweep run` checkpoints each run this many times (and at the end): often enough that
/// a requeued cluster task loses little.
pub const SWEEP_CHECKPOINTS: u64 = 10;

/// The checkpoint interval that gives `n` checkpoints over a run of `episodes`.
pub fn checkpoint_every_for(episodes: u64, n: u64) -> u64 {
    (episodes / n.max(1)).max(1)
}

/// The refusal of a single-team command given a generalist run (config at `path`).
fn not_single_team(path: &Path) -> Error {
    let dir = path.parent().unwrap_or(Path::new(".")).display();
    Error::request(format!(
        "{dir}: a generalist run (a [tasks] section) has no one map and team; run its policy on one with `--policy {dir} --map M --fleet F --team IDS` (eval, simulate) or `validate-model`/`validate-plan --policy {dir}`"
    ))
}

/// What a generalist run's config stands for.
pub struct GeneralSetup {
    /// The training task set.
    pub tasks: TaskSet,
    /// The generalist's hyper-parameters.
    pub config: GeneralConfig,
    /// The database its arenas share.
    pub db: crate::db::Database,
}

/// The environment pieces a config stands for.
pub struct RunSetup {
    /// The arena.
    pub arena: Arc<Arena>,
    /// Police robot types in agent order.
    pub team: Vec<RobotTypeId>,
    /// Reward composition (proficiency switch, prior weights).
    pub spec: RewardSpec,
    /// Reward forms, observations, schedules.
    pub learn: LearnConfig,
    /// The discount per control step.
    pub discount: f64,
}

impl RunSetup {
    /// A training environment for this run, first episode from `seed`.
    pub fn env(&self, action_repeat: u32, seed: u64) -> TrainEnv {
        TrainEnv::new(
            self.arena.clone(),
            self.team.clone(),
            self.spec.clone(),
            action_repeat,
            seed,
        )
        .with_learn(self.learn.clone(), self.discount)
    }

    /// Length of each agent's observation.
    pub fn obs_len(&self) -> usize {
        self.arena.obs_len(self.team.len()) + self.learn.extra_obs()
    }
}

impl RunConfig {
    /// Every section's value ranges, and the `[ppo]` section present exactly for MAPPO.
    fn check_values(&self, config_path: &Path) -> Result<()> {
        let bad = |field: &str, m: String| Error::from(DataError::new(config_path, None, field, m));
        self.maddpg
            .validate()
            .map_err(|(k, m)| bad(&format!("maddpg.{k}"), m))?;
        validate_sim(&self.sim).map_err(|(k, m)| bad(&format!("sim.{k}"), m))?;
        self.learn
            .validate()
            .map_err(|(k, m)| bad(&format!("learn.{k}"), m))?;
        match (&self.ppo, self.maddpg.algorithm) {
            (Some(p), Algorithm::Mappo) => {
                p.validate().map_err(|(k, m)| bad(&format!("ppo.{k}"), m))?
            }
            (None, Algorithm::Mappo) => {
                return Err(bad("ppo", "a MAPPO run needs its [ppo] section".into()))
            }
            (Some(_), _) => {
                return Err(bad(
                    "ppo",
                    "a [ppo] section is for maddpg.algorithm = \"mappo\" only".into(),
                ))
            }
            (None, _) => {}
        }
        if let Some(t) = &self.tasks {
            check_tasks(t, self.maddpg.algorithm, &self.sim).map_err(|(k, m)| bad(&k, m))?;
        }
        if self.run.episodes == 0 {
            return Err(bad("run.episodes", "must be at least 1".into()));
        }
        if self.run.checkpoint_every == 0 {
            return Err(bad("run.checkpoint_every", "must be at least 1".into()));
        }
        Ok(())
    }

    /// The run's data files as recorded at its creation ([`RunSpec::data_sha256`]).
    fn check_data_unchanged(&self, config_path: &Path) -> Result<()> {
        if self.run.data_sha256.is_empty() {
            return Ok(());
        }
        let now = data_digests(&self.run, self.tasks.as_ref())?;
        let changed = self
            .run
            .data_sha256
            .iter()
            .find(|(k, v)| now.get(*k) != Some(*v));
        match changed {
            Some((k, _)) => Err(DataError::new(
                config_path,
                None,
                "run.data_sha256",
                format!("the run's {k} file has changed since the run was created (its SHA-256 is not the one recorded); its episodes would mix two datasets: restore the file, or train a new run"),
            )
            .into()),
            None => Ok(()),
        }
    }

    /// Rebuild the arena, team and reward spec, checking the config against the data.
    pub fn build(&self, config_path: &Path) -> Result<RunSetup> {
        let bad = |field: &str, m: String| Error::from(DataError::new(config_path, None, field, m));
        self.check_values(config_path)?;
        if self.tasks.is_some() {
            return Err(not_single_team(config_path));
        }
        self.check_data_unchanged(config_path)?;
        let data = DataDir::resolve(Some(&self.run.data_dir))?;
        let db = data.database()?;
        let map = data.map(&self.run.map, &db)?;
        let fleet = data.fleet(&self.run.fleet, &db)?;
        let mut team = Vec::new();
        for (k, id) in self.run.team.iter().enumerate() {
            let r = fleet.robots().iter().find(|r| &r.id == id).ok_or_else(|| {
                bad(
                    "run.team",
                    format!("fleet '{}' has no robot '{id}'", fleet.name),
                )
            })?;
            let name = &db.robot(r.robot).name;
            if self.run.robot_types.get(k) != Some(name) {
                return Err(bad(
                    "run.robot_types",
                    format!("robot '{id}' is a {name} in the fleet now"),
                ));
            }
            team.push(r.robot);
        }
        if team.is_empty() || self.run.robot_types.len() != team.len() {
            return Err(bad(
                "run.team",
                "give one robot type per police robot".into(),
            ));
        }
        if self.sim.quorum as usize > team.len() {
            return Err(bad(
                "sim.quorum",
                format!(
                    "{} police must meet the criminal, but the team has {}: no capture is possible",
                    self.sim.quorum,
                    team.len()
                ),
            ));
        }
        let spec = match self.run.prior {
            PriorKind::None => RewardSpec::plain(team.len(), self.run.proficiency),
            PriorKind::Optimizer => {
                if let Some(id) = self
                    .run
                    .prior_team
                    .iter()
                    .find(|id| !self.run.team.contains(id))
                {
                    return Err(bad("run.prior_team", format!("'{id}' is not in run.team")));
                }
                let chosen: Vec<bool> = self
                    .run
                    .team
                    .iter()
                    .map(|id| self.run.prior_team.contains(id))
                    .collect();
                RewardSpec::with_prior(
                    &chosen,
                    self.maddpg.prior_other_weight,
                    self.run.proficiency,
                )
            }
        };
        let arena = Arena::new(db, map, self.sim.clone())?;
        Ok(RunSetup {
            arena,
            team,
            spec,
            learn: self.learn.clone(),
            discount: self.maddpg.gamma,
        })
    }

    /// A generalist run's task set and hyper-parameters, checking the config against the
    /// data (refused for a single-team run).
    pub fn build_general(&self, config_path: &Path) -> Result<GeneralSetup> {
        self.check_values(config_path)?;
        self.check_data_unchanged(config_path)?;
        let (Some(tasks), Some(ppo)) = (&self.tasks, &self.ppo) else {
            return Err(Error::request(format!(
                "{}: not a generalist run (no [tasks] section)",
                config_path.display()
            )));
        };
        let data = DataDir::resolve(Some(&self.run.data_dir))?;
        let db = data.database()?;
        let (set, _) = tasks.task_set(&data, &db, &self.sim, self.maddpg.action_repeat)?;
        Ok(GeneralSetup {
            tasks: set,
            config: tasks.config(&self.maddpg, ppo, &self.learn),
            db,
        })
    }

    /// The configuration as `config.toml` holds it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serializes")
    }

    /// Read `config.toml` of a run directory.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::error::read_to_string(path)?;
        toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))
    }
}
