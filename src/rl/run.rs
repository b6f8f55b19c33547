//! Training runs on disk: the effective configuration, the per-episode and per-update
//! CSV files, checkpoints, resuming a killed run, and evaluating a run's policies.
//!
//! A run directory holds `config.toml` (everything needed to rebuild the run),
//! `episodes.csv`, `progress.csv` and `checkpoints/`. Rows are appended as the run goes;
//! each checkpoint records the CSV files' byte lengths, and `resume` cuts them back to
//! those lengths so no episode is lost or written twice.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::checkpoint;
use super::config::MaddpgConfig;
use super::env::{RewardSpec, TrainEnv};
use super::learn::LearnConfig;
use super::maddpg::act_with;
use super::mlp::{Mlp, MlpShape};
use super::preset::Preset;
use super::train::{CriminalMode, EpisodeRecord, Trainer};
use crate::db::{write_atomic, DataDir, RobotTypeId};
use crate::error::{line_col, DataError, Error, Result};
use crate::sim::{episode_seed, Arena, SimConfig, Status};

/// Where the assignment prior comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PriorKind {
    /// Every police robot's engagement reward has weight 1.
    None,
    /// The optimizer's best team for the map's area has weight 1, the others
    /// `maddpg.prior_other_weight`.
    Optimizer,
}

/// Who controls the criminal, as written in `config.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriminalKind {
    /// Learns with MADDPG.
    Learned,
    /// The simulator's scripted criminal.
    Scripted,
}

impl From<CriminalKind> for CriminalMode {
    fn from(k: CriminalKind) -> Self {
        match k {
            CriminalKind::Learned => CriminalMode::Learned,
            CriminalKind::Scripted => CriminalMode::Scripted,
        }
    }
}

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
    /// written in full below; a `--config` file may have changed some).
    #[serde(default)]
    pub preset: Preset,
    /// Keep the replay buffer in the final checkpoint (default false: a finished run
    /// keeps its weights, optimiser state and counters, a few MB, and drops the replay
    /// buffer, up to 1.13 GB; such a run cannot be extended exactly).
    #[serde(default)]
    pub keep_replay: bool,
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
            sim,
            maddpg,
            learn,
            sets_max_steps: false,
        }
    }

    /// Read and validate a training config file (keys it does not set: the paper preset).
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_over(path, Preset::Paper)
    }

    /// Read and validate a training config file whose keys override preset `p`'s.
    pub fn load_over(path: &Path, p: Preset) -> Result<Self> {
        let text = crate::error::read_to_string(path)?;
        let raw: toml::Table = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        let base = toml::Table::try_from(Self::preset(p)).expect("presets serialize");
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
        Ok(f)
    }
}

fn validate_sim(s: &SimConfig) -> std::result::Result<(), (&'static str, String)> {
    for (k, v) in [
        ("dt_s", s.dt_s),
        ("capture_radius_m", s.capture_radius_m),
        ("soi_radius_m", s.soi_radius_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err((k, format!("{v} must be a finite number greater than 0")));
        }
    }
    for (k, v) in [
        ("ray_range_m", s.ray_range_m),
        ("spawn_jitter_m", s.spawn_jitter_m),
        ("position_beta", s.position_beta),
        ("position_gamma", s.position_gamma),
        ("distance_scale", s.distance_scale),
        ("terminal_bonus", s.terminal_bonus),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err((k, format!("{v} must be finite and at least 0")));
        }
    }
    if s.max_steps == 0 {
        return Err(("max_steps", "must be at least 1".into()));
    }
    // Bounds that keep an episode and an observation a size the machine can hold.
    if s.n_rays > 360 {
        return Err(("n_rays", format!("{} is above the limit 360", s.n_rays)));
    }
    if !(1e-4..=1.0).contains(&s.dt_s) {
        return Err(("dt_s", format!("{:?} is outside [0.0001, 1] s", s.dt_s)));
    }
    if s.max_steps > 10_000_000 {
        return Err((
            "max_steps",
            format!("{} is above the limit 10000000", s.max_steps),
        ));
    }
    if s.quorum == 0 {
        return Err(("quorum", "must be at least 1".into()));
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

/// The default episode cap for `arena`: 1.25 × the scripted criminal's longest unopposed
/// time to a site, rounded up to whole control periods, so an unopposed criminal always
/// has time to get there (the margin of the simulator's own test of its step limit).
pub fn default_max_steps(arena: &Arena, action_repeat: u32) -> u32 {
    let t = arena.unopposed_time_s();
    let steps = (1.25 * t / arena.config.dt_s).ceil();
    let steps = if steps.is_finite() {
        steps as u32
    } else {
        arena.config.max_steps
    };
    steps.div_ceil(action_repeat) * action_repeat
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
    /// Rebuild the arena, team and reward spec, checking the config against the data.
    pub fn build(&self, config_path: &Path) -> Result<RunSetup> {
        let bad = |field: &str, m: String| Error::from(DataError::new(config_path, None, field, m));
        self.maddpg
            .validate()
            .map_err(|(k, m)| bad(&format!("maddpg.{k}"), m))?;
        validate_sim(&self.sim).map_err(|(k, m)| bad(&format!("sim.{k}"), m))?;
        self.learn
            .validate()
            .map_err(|(k, m)| bad(&format!("learn.{k}"), m))?;
        if self.run.episodes == 0 {
            return Err(bad("run.episodes", "must be at least 1".into()));
        }
        if self.run.checkpoint_every == 0 {
            return Err(bad("run.checkpoint_every", "must be at least 1".into()));
        }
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
        let arena = Arena::new(db, map, self.sim.clone());
        Ok(RunSetup {
            arena,
            team,
            spec,
            learn: self.learn.clone(),
            discount: self.maddpg.gamma,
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

const EPISODES_CSV: &str = "episodes.csv";
const PROGRESS_CSV: &str = "progress.csv";
const EPISODES_HEADER: &str =
    "episode,seed,steps,sim_steps,outcome,success,capture_time_s,police_reward,criminal_reward,engaged,phase\n";
const PROGRESS_HEADER: &str = "update,episode,step,agent,critic_loss,actor_loss,mean_q\n";

/// A training run bound to its directory.
pub struct Run {
    /// The run directory.
    pub dir: PathBuf,
    /// Its configuration.
    pub config: RunConfig,
    /// The trainer.
    pub trainer: Trainer,
    episodes_csv: BufWriter<File>,
    progress_csv: BufWriter<File>,
    /// The run directory's exclusive lock, held for the run's life (the kernel releases
    /// it when the process ends, even on SIGKILL).
    _lock: File,
}

/// The lock file of a run directory.
pub const LOCK_FILE: &str = "lock";

/// The run's `config.toml` as it was created (or last extended), under `checkpoints/`:
/// a resume compares the two.
pub const ORIGINAL_CONFIG: &str = "config.toml";

/// Refuse a `config.toml` that differs from the copy the run wrote at its creation,
/// naming the first changed key (a run made before the copy existed is not checked).
fn check_unchanged(original: &Path, current: &Path) -> Result<()> {
    let Ok(orig) = std::fs::read_to_string(original) else {
        return Ok(());
    };
    let now = std::fs::read_to_string(current).map_err(|source| Error::Read {
        path: current.to_path_buf(),
        source,
    })?;
    if orig == now {
        return Ok(());
    }
    let parse = |t: &str| t.parse::<toml::Table>().unwrap_or_default();
    let (a, b) = (parse(&orig), parse(&now));
    let key = first_difference(&a, &b, "").unwrap_or_else(|| "(formatting)".into());
    Err(DataError::new(
        current,
        None,
        &key,
        "changed since the run was created (checkpoints/config.toml has the original); a resumed run must keep its config, except the episode target: `mixrl train --resume DIR --extend-to N`",
    )
    .into())
}

/// The first key (dotted) whose value differs between two TOML tables.
fn first_difference(a: &toml::Table, b: &toml::Table, prefix: &str) -> Option<String> {
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (a.get(k), b.get(k)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                if let Some(d) = first_difference(x, y, &name) {
                    return Some(d);
                }
            }
            (x, y) if x != y => return Some(name),
            _ => {}
        }
    }
    None
}

/// Remove the temporary files (`.mixrl-*`) a killed writer left in a run directory and
/// its checkpoints; only names of that pattern are touched.
fn remove_stray_temporaries(dir: &Path) {
    let root = dir.join("checkpoints");
    let mut dirs = vec![dir.to_path_buf(), root.clone()];
    dirs.extend(
        checkpoint::checkpoint_names(&root)
            .into_iter()
            .map(|n| root.join(n)),
    );
    for d in dirs {
        if let Ok(entries) = std::fs::read_dir(&d) {
            for e in entries.flatten() {
                let is_temp = e
                    .file_name()
                    .to_str()
                    .is_some_and(|n| n.starts_with(".mixrl-"));
                if is_temp && e.path().is_file() {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// Take `dir`'s exclusive writer lock (creating `dir/lock`), or fail at once naming the
/// process that holds it. The lock file holds the holder's process id.
pub fn lock_run_dir(dir: &Path) -> Result<File> {
    let path = dir.join(LOCK_FILE);
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io_write(&path))?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            let holder = holder.trim();
            return Err(Error::request(format!(
                "{}: another mixrl process is writing this run{} (it holds {}); wait for it or stop it",
                dir.display(),
                if holder.is_empty() {
                    String::new()
                } else {
                    format!(", pid {holder}")
                },
                path.display()
            )));
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(io_write(&path)(e)),
    }
    f.set_len(0).map_err(io_write(&path))?;
    writeln!(f, "{}", std::process::id()).map_err(io_write(&path))?;
    f.flush().map_err(io_write(&path))?;
    Ok(f)
}

fn io_write(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

fn open_append(path: &Path) -> Result<BufWriter<File>> {
    let f = OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(io_write(path))?;
    Ok(BufWriter::new(f))
}

fn outcome(s: Status) -> &'static str {
    match s {
        Status::Captured => "captured",
        Status::SiteReached => "site_reached",
        Status::Truncated => "truncated",
        Status::Running => "running",
    }
}

impl Run {
    fn new_trainer(config: &RunConfig, built: RunSetup) -> Trainer {
        Trainer::new(
            built.arena,
            built.team,
            built.spec,
            config.run.criminal.into(),
            config.maddpg.clone(),
            config.learn.clone(),
            config.run.seed,
        )
    }

    /// Start a new run in `dir` (created if needed; refused if it already holds a run).
    pub fn create(dir: &Path, config: RunConfig) -> Result<Self> {
        let cfg_path = dir.join("config.toml");
        if cfg_path.exists() {
            return Err(Error::request(format!(
                "{}: already holds a run; continue it with `mixrl train --resume {}` or choose another --out",
                dir.display(),
                dir.display()
            )));
        }
        std::fs::create_dir_all(dir.join("checkpoints")).map_err(io_write(dir))?;
        let lock = lock_run_dir(dir)?;
        if cfg_path.exists() {
            return Err(Error::request(format!(
                "{}: another process created a run here just now",
                dir.display()
            )));
        }
        let built = config.build(&cfg_path)?;
        let trainer = Self::new_trainer(&config, built);
        write_atomic(&dir.join(EPISODES_CSV), EPISODES_HEADER.as_bytes())?;
        write_atomic(&dir.join(PROGRESS_CSV), PROGRESS_HEADER.as_bytes())?;
        let text = toml::to_string(&config).expect("config serializes");
        write_atomic(
            &dir.join("checkpoints").join(ORIGINAL_CONFIG),
            text.as_bytes(),
        )?;
        write_atomic(&cfg_path, text.as_bytes())?;
        Ok(Self {
            dir: dir.to_path_buf(),
            episodes_csv: open_append(&dir.join(EPISODES_CSV))?,
            progress_csv: open_append(&dir.join(PROGRESS_CSV))?,
            config,
            trainer,
            _lock: lock,
        })
    }

    /// Reopen the run in `dir` at its last checkpoint (or at the start if it was killed
    /// before its first one), cutting the CSV files back to that point. Nothing on disk
    /// changes if the checkpoint is damaged.
    pub fn resume(dir: &Path) -> Result<Self> {
        Self::resume_to(dir, None)
    }

    /// As [`Run::resume`]; with `extend_to`, the run's episode target becomes that many
    /// (at least the episodes done), written into `config.toml` once every check passed.
    /// A `config.toml` edited since the run was created is refused, naming the key.
    pub fn resume_to(dir: &Path, extend_to: Option<u64>) -> Result<Self> {
        let cfg_path = dir.join("config.toml");
        // A directory with neither a config nor a lock holds no run: the config's read
        // error says so, and no lock file is left there. Otherwise the lock first (a run
        // being created holds it before its config.toml exists).
        if !cfg_path.exists() && !dir.join(LOCK_FILE).exists() {
            RunConfig::load(&cfg_path)?;
        }
        let lock = lock_run_dir(dir)?;
        let mut config = RunConfig::load(&cfg_path)?;
        let root = dir.join("checkpoints");
        check_unchanged(&root.join(ORIGINAL_CONFIG), &cfg_path)?;
        let built = config.build(&cfg_path)?;
        let mut trainer = Self::new_trainer(&config, built);
        let newest = checkpoint::load_newest(&root)?;
        if let Some(n) = extend_to {
            let done = newest.as_ref().map_or(0, |l| l.meta.episodes);
            if n < done {
                return Err(Error::request(format!(
                    "--extend-to: {n} is below the {done} episodes the run has done"
                )));
            }
            config.run.episodes = n;
        }
        let cut: BTreeMap<String, u64> = if let Some(loaded) = newest {
            if !loaded.has_replay() && loaded.meta.episodes < config.run.episodes {
                return Err(Error::request(format!(
                    "{}: its last checkpoint (episode {}) kept no replay buffer (the run finished without keep_replay), so it cannot continue exactly to episode {}; start a new run (train --keep-replay keeps the buffer for runs you mean to extend)",
                    dir.display(),
                    loaded.meta.episodes,
                    config.run.episodes
                )));
            }
            loaded.restore(&mut trainer)?;
            loaded.meta.csv_bytes.clone()
        } else {
            BTreeMap::from([
                (EPISODES_CSV.to_string(), EPISODES_HEADER.len() as u64),
                (PROGRESS_CSV.to_string(), PROGRESS_HEADER.len() as u64),
            ])
        };
        for name in [EPISODES_CSV, PROGRESS_CSV] {
            let path = dir.join(name);
            let want = *cut.get(name).ok_or_else(|| {
                Error::from(DataError::new(
                    root.join("latest"),
                    None,
                    "csv_bytes",
                    format!("no length for {name}"),
                ))
            })?;
            let have = std::fs::metadata(&path)
                .map_err(|source| Error::Read {
                    path: path.clone(),
                    source,
                })?
                .len();
            if have < want {
                return Err(DataError::new(
                    &path,
                    None,
                    "",
                    format!("{have} bytes, shorter than the {want} the checkpoint recorded"),
                )
                .into());
            }
        }
        // Every check passed: from here on files change.
        remove_stray_temporaries(dir);
        if extend_to.is_some() {
            let text = toml::to_string(&config).expect("config serializes");
            write_atomic(&cfg_path, text.as_bytes())?;
            write_atomic(&root.join(ORIGINAL_CONFIG), text.as_bytes())?;
        }
        for name in [EPISODES_CSV, PROGRESS_CSV] {
            let path = dir.join(name);
            let f = OpenOptions::new()
                .write(true)
                .open(&path)
                .map_err(io_write(&path))?;
            f.set_len(cut[name]).map_err(io_write(&path))?;
            f.sync_all().map_err(io_write(&path))?;
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            episodes_csv: open_append(&dir.join(EPISODES_CSV))?,
            progress_csv: open_append(&dir.join(PROGRESS_CSV))?,
            config,
            trainer,
            _lock: lock,
        })
    }

    /// Whether every episode of the run is done.
    pub fn finished(&self) -> bool {
        self.trainer.episodes >= self.config.run.episodes
    }

    fn agent_name(&self, i: usize) -> &str {
        self.config
            .run
            .team
            .get(i)
            .map_or("criminal", |s| s.as_str())
    }

    fn write_rows(&mut self, rec: &EpisodeRecord) -> Result<()> {
        let engaged: Vec<&str> = rec.engaged.iter().map(|&i| self.agent_name(i)).collect();
        let line = format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            rec.index,
            rec.seed,
            rec.steps,
            rec.sim_steps,
            outcome(rec.status),
            u8::from(rec.status == Status::Captured),
            rec.capture_time_s.map_or(String::new(), |t| format!("{t}")),
            rec.police_reward,
            rec.criminal_reward,
            engaged.join("+"),
            rec.phase,
        );
        let epath = self.dir.join(EPISODES_CSV);
        self.episodes_csv
            .write_all(line.as_bytes())
            .map_err(io_write(&epath))?;
        let pending = std::mem::take(&mut self.trainer.pending_updates);
        let first = self.trainer.updates_done - pending.len() as u64;
        let mut text = String::new();
        for (k, (step, s)) in pending.iter().enumerate() {
            for i in 0..s.critic_loss.len() {
                text.push_str(&format!(
                    "{},{},{},{},{},{},{}\n",
                    first + k as u64 + 1,
                    rec.index,
                    step,
                    self.agent_name(i),
                    s.critic_loss[i],
                    s.actor_loss[i],
                    s.mean_q[i]
                ));
            }
        }
        let ppath = self.dir.join(PROGRESS_CSV);
        self.progress_csv
            .write_all(text.as_bytes())
            .map_err(io_write(&ppath))?;
        Ok(())
    }

    /// Flush the CSV files and write a checkpoint.
    pub fn checkpoint(&mut self) -> Result<PathBuf> {
        let mut lens = BTreeMap::new();
        for (name, w) in [
            (EPISODES_CSV, &mut self.episodes_csv),
            (PROGRESS_CSV, &mut self.progress_csv),
        ] {
            let path = self.dir.join(name);
            w.flush().map_err(io_write(&path))?;
            w.get_ref().sync_data().map_err(io_write(&path))?;
            let len = w.get_ref().metadata().map_err(io_write(&path))?.len();
            lens.insert(name.to_string(), len);
        }
        let with_replay = self.config.run.keep_replay || !self.finished();
        checkpoint::save(
            &self.trainer,
            &self.dir.join("checkpoints"),
            lens,
            with_replay,
        )
    }

    /// Train until the run's episode count, or until `stop_after` episodes of the whole
    /// run are done (for tests that cut a run as a kill would). `on_episode` sees every
    /// finished episode.
    pub fn train(
        &mut self,
        stop_after: Option<u64>,
        on_episode: &mut dyn FnMut(&EpisodeRecord),
    ) -> Result<()> {
        let end = self.config.run.episodes.min(stop_after.unwrap_or(u64::MAX));
        let every = self.config.run.checkpoint_every;
        while self.trainer.episodes < end {
            let rec = self.trainer.episode();
            if let Some(why) = self.trainer.diverged.take() {
                let last = checkpoint::load_newest(&self.dir.join("checkpoints"))
                    .ok()
                    .flatten()
                    .map_or("none yet".to_string(), |l| {
                        format!("episode {}", l.meta.episodes)
                    });
                return Err(Error::request(format!(
                    "{}: training diverged at {why}; the run stops here (no checkpoint written; checkpoints/latest still names the last good one: {last}); a smaller maddpg.lr or grad_clip may help",
                    self.dir.display()
                )));
            }
            self.write_rows(&rec)?;
            on_episode(&rec);
            let done = self.trainer.episodes;
            if done.is_multiple_of(every) || done == self.config.run.episodes {
                self.checkpoint()?;
            }
        }
        for (name, w) in [
            (EPISODES_CSV, &mut self.episodes_csv),
            (PROGRESS_CSV, &mut self.progress_csv),
        ] {
            w.flush().map_err(io_write(&self.dir.join(name)))?;
        }
        Ok(())
    }
}

/// A run's trained policies, loaded for evaluation.
pub struct Policies {
    /// The configuration.
    pub config: RunConfig,
    /// Arena, team and reward spec.
    pub built: RunSetup,
    /// Actors of the learned agents (police, then the criminal when it learned).
    pub actor: Mlp,
    /// Episodes the checkpoint had trained.
    pub trained_episodes: u64,
}

impl Policies {
    /// Load the latest checkpoint's actors of the run in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let cfg_path = dir.join("config.toml");
        let config = RunConfig::load(&cfg_path)?;
        let built = config.build(&cfg_path)?;
        let root = dir.join("checkpoints");
        if !root.join("latest").exists() {
            return Err(Error::request(format!(
                "{}: no checkpoint yet (train it first, or resume it with `mixrl train --resume`)",
                dir.display()
            )));
        }
        let loaded = checkpoint::load_latest(&root)?;
        let agents = match config.run.criminal {
            CriminalKind::Learned => built.team.len() + 1,
            CriminalKind::Scripted => built.team.len(),
        };
        let shape = MlpShape {
            inp: built.obs_len(),
            hidden: config.maddpg.hidden,
            out: 2,
        };
        let actor = loaded.actor(agents, shape)?;
        Ok(Self {
            config,
            built,
            actor,
            trained_episodes: loaded.meta.episodes,
        })
    }
}

impl Policies {
    /// Whether the run trained a criminal (the actors hold one more agent than police).
    pub fn has_learned_criminal(&self) -> bool {
        self.config.run.criminal == CriminalKind::Learned
    }
}

/// One evaluation episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalEpisode {
    /// Seed.
    pub seed: u64,
    /// How it ended.
    pub status: Status,
    /// Simulator steps.
    pub sim_steps: u32,
    /// Capture time (captures only).
    pub capture_time_s: Option<f64>,
    /// Sum of the police's training rewards.
    pub police_reward: f64,
    /// The criminal's.
    pub criminal_reward: f64,
    /// Police (team indices) within the capture radius at the capture.
    pub engaged: Vec<usize>,
    /// Positions per simulator step, when recorded.
    pub trajectory: Option<Vec<Vec<[f64; 2]>>>,
    /// What the learned agents saw, did and got per control step, when recorded.
    pub controls: Option<ControlRecord>,
}

/// The learned agents' side of an episode, per control step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ControlRecord {
    /// Their observations before each control step and once more after the last one
    /// (agents × obs_len, agent-major).
    pub observations: Vec<Vec<f32>>,
    /// Their actions (agents × 2, agent-major), as sent to the environment.
    pub actions: Vec<Vec<f32>>,
    /// Their training rewards.
    pub rewards: Vec<Vec<f64>>,
}

/// Seed of evaluation episode `k` for seed `seed`: a stream apart from the training
/// episodes' (`episode_seed(run_seed, k)`), so evaluation never replays a training episode.
pub fn eval_seed(seed: u64, k: u64) -> u64 {
    episode_seed(seed ^ 0xE7A1_0000_0000_0000, k)
}

/// Run one episode with the deterministic actors (no noise), the criminal learned or scripted.
pub fn eval_episode(
    built: &RunSetup,
    actor: &Mlp,
    criminal_mode: CriminalMode,
    action_repeat: u32,
    seed: u64,
    record: bool,
) -> EvalEpisode {
    eval_episode_noisy(
        built,
        actor,
        criminal_mode,
        action_repeat,
        seed,
        record,
        0.0,
    )
}

/// As [`eval_episode`], with Gaussian noise of standard deviation `noise_std` on the
/// learned agents' actions (clipped to [−1, 1]), drawn from a stream of `seed`: a
/// diagnostic of how much a policy relies on exploration noise. 0 is [`eval_episode`].
pub fn eval_episode_noisy(
    built: &RunSetup,
    actor: &Mlp,
    criminal_mode: CriminalMode,
    action_repeat: u32,
    seed: u64,
    record: bool,
    noise_std: f64,
) -> EvalEpisode {
    let mut noise_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0015_E000_0000_0000);
    let noise = Normal::new(0.0, noise_std.max(1e-12)).expect("finite std");
    let mut env = built.env(action_repeat, seed);
    env.record_trajectories(record);
    env.reset(seed);
    let n_all = env.n_agents();
    let len = env.obs_len();
    let mut obs = vec![0f32; n_all * len];
    let mut act = vec![0f32; actor.agents * 2];
    let mut scratch = vec![0f32; 2 * actor.shape.hidden];
    let (mut police_reward, mut criminal_reward) = (0.0, 0.0);
    let mut controls = record.then(ControlRecord::default);
    loop {
        env.observe(&mut obs);
        act_with(actor, &obs[..actor.agents * len], &mut act, &mut scratch);
        if noise_std > 0.0 {
            for a in act.iter_mut() {
                *a = (*a + noise.sample(&mut noise_rng) as f32).clamp(-1.0, 1.0);
            }
        }
        if let Some(c) = controls.as_mut() {
            c.observations.push(obs[..actor.agents * len].to_vec());
            c.actions.push(act.clone());
        }
        let mut actions: Vec<[f64; 2]> = act
            .chunks(2)
            .take(n_all - 1)
            .map(|c| [f64::from(c[0]), f64::from(c[1])])
            .collect();
        actions.push(if criminal_mode == CriminalMode::Scripted {
            env.scripted_criminal_action()
        } else {
            [
                f64::from(act[2 * (n_all - 1)]),
                f64::from(act[2 * (n_all - 1) + 1]),
            ]
        });
        let out = env.step(&actions);
        police_reward += out.rewards[..n_all - 1].iter().sum::<f64>();
        criminal_reward += out.rewards[n_all - 1];
        if let Some(c) = controls.as_mut() {
            c.rewards.push(out.rewards[..actor.agents].to_vec());
        }
        if out.terminated || out.truncated {
            break;
        }
    }
    if let Some(c) = controls.as_mut() {
        env.observe(&mut obs);
        c.observations.push(obs[..actor.agents * len].to_vec());
    }
    let ep = env.episode();
    EvalEpisode {
        seed,
        status: ep.status(),
        sim_steps: ep.steps(),
        capture_time_s: (ep.status() == Status::Captured).then(|| ep.time_s()),
        police_reward,
        criminal_reward,
        engaged: ep.engaged().to_vec(),
        trajectory: env.trajectory().map(<[_]>::to_vec),
        controls,
    }
}

/// Evaluate `p` on episodes `0..n` of seed `seed` in parallel on the current rayon pool,
/// against the criminal it trained with; results in episode order, identical for any
/// thread count.
pub fn evaluate(p: &Policies, n: u64, seed: u64, on_done: &(dyn Fn() + Sync)) -> Vec<EvalEpisode> {
    evaluate_against(p, p.config.run.criminal.into(), n, seed, on_done)
}

/// As [`evaluate`], against `opponent`: the scripted criminal, or the co-trained one
/// (callers check that the run has one: [`Policies::has_learned_criminal`]).
pub fn evaluate_against(
    p: &Policies,
    opponent: CriminalMode,
    n: u64,
    seed: u64,
    on_done: &(dyn Fn() + Sync),
) -> Vec<EvalEpisode> {
    evaluate_noisy(p, opponent, n, seed, 0.0, on_done)
}

/// As [`evaluate_against`], with action noise of standard deviation `noise_std` (see
/// [`eval_episode_noisy`]).
pub fn evaluate_noisy(
    p: &Policies,
    opponent: CriminalMode,
    n: u64,
    seed: u64,
    noise_std: f64,
    on_done: &(dyn Fn() + Sync),
) -> Vec<EvalEpisode> {
    assert!(
        opponent == CriminalMode::Scripted || p.has_learned_criminal(),
        "no co-trained criminal in this run"
    );
    (0..n)
        .into_par_iter()
        .map(|k| {
            let e = eval_episode_noisy(
                &p.built,
                &p.actor,
                opponent,
                p.config.maddpg.action_repeat,
                eval_seed(seed, k),
                false,
                noise_std,
            );
            on_done();
            e
        })
        .collect()
}
