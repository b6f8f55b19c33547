//! Training runs on disk: the effective configuration, the per-episode and per-update
//! CSV files, checkpoints, resuming a killed run, and evaluating a run's policies.
//!
//! A run directory holds `config.toml` (everything needed to rebuild the run),
//! `episodes.csv`, `progress.csv` and `checkpoints/`. Rows are appended as the run goes;
//! each checkpoint records the CSV files' byte lengths, and `resume` cuts them back to
//! those lengths so no episode is lost or written twice.
//!
//! The schema lives in `config.rs`, the directory's files in `dir.rs`, evaluation in
//! `eval.rs`; this file drives a run: create, resume, train, checkpoint.

#![forbid(unsafe_code)]

mod config;
mod dir;
mod episodes;
mod eval;
mod memory;

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::checkpoint;
use super::config::Algorithm;
use super::general::{composition_name, save_policy, GeneralTrainer};
use super::maddpg::UpdateStats;
use super::mappo::MappoTrainer;
use super::train::{EpisodeRecord, Trainer};
use crate::db::write_atomic;
use crate::error::{DataError, Error, Result};

pub use config::{
    checkpoint_every_for, data_digests, default_max_steps, CriminalKind, PriorKind, RunConfig,
    RunSetup, RunSpec, TrainFile, DEFAULT_CHECKPOINT_EVERY, REPRODUCE_CHECKPOINTS,
    SWEEP_CHECKPOINTS,
};
pub use dir::check_config_unchanged;
use dir::*;
pub use dir::{lock_run_dir, EXTENDING, LOCK_FILE, ORIGINAL_CONFIG};
pub use episodes::EpisodeRow;
use episodes::{EPISODES_CSV, EPISODES_HEADER};

/// No file a resume reads or replaces may be a planted link: refused before any work.
fn refuse_resume_links(dir: &Path) -> Result<()> {
    let root = dir.join("checkpoints");
    for path in [
        dir.join("config.toml"),
        dir.join(EPISODES_CSV),
        dir.join(PROGRESS_CSV),
        dir.join(TASKS_CSV),
        dir.join(POLICY_FILE),
        root.clone(),
        root.join(ORIGINAL_CONFIG),
        root.join(EXTENDING),
        root.join("latest"),
        root.join("sealed"),
    ] {
        refuse_link(&path)?;
    }
    // Nor share its inode with another name: a resume appends to and cuts these.
    for name in [EPISODES_CSV, PROGRESS_CSV, TASKS_CSV, LOCK_FILE] {
        let path = dir.join(name);
        if let Ok(m) = std::fs::symlink_metadata(&path) {
            refuse_hard_links(&path, &m)?;
        }
    }
    Ok(())
}
pub use eval::{
    eval_episode, eval_episode_noisy, eval_seed, evaluate, evaluate_against, evaluate_noisy,
    ControlRecord, EvalEpisode, Policies,
};

/// A generalist run's policy file, rewritten at every checkpoint (the latest one's
/// actor in `save_policy`'s format: `--policy DIR` reads it).
pub const POLICY_FILE: &str = "policy.safetensors";

/// The CSV files of a run with `config` and their headers: a generalist run's
/// `tasks.csv` after the two every run has.
fn csv_files(config: &RunConfig) -> Vec<(&'static str, &'static str)> {
    let mut v = vec![
        (EPISODES_CSV, EPISODES_HEADER),
        (PROGRESS_CSV, PROGRESS_HEADER),
    ];
    if config.tasks.is_some() {
        v.push((TASKS_CSV, TASKS_HEADER));
    }
    v
}

/// A training run bound to its directory.
pub struct Run {
    /// The run directory.
    pub dir: PathBuf,
    /// Its configuration.
    pub config: RunConfig,
    /// The learner.
    pub trainer: Learner,
    episodes_csv: BufWriter<File>,
    progress_csv: BufWriter<File>,
    /// A generalist run's `tasks.csv`.
    tasks_csv: Option<BufWriter<File>>,
    /// The run directory's exclusive lock, held for the run's life (the kernel releases
    /// it when the process ends, even on SIGKILL).
    _lock: File,
}

/// A run's learner in memory: MADDPG/MATD3 one episode at a time, MAPPO on batched
/// worlds, or a generalist (MAPPO over a task distribution).
pub enum Learner {
    /// MADDPG or MATD3.
    Maddpg(Box<Trainer>),
    /// MAPPO.
    Mappo(Box<MappoTrainer>),
    /// A capability-conditioned generalist.
    General(Box<GeneralTrainer>),
}

/// An iteration's episodes; a generalist's with each one's map and composition.
struct Played {
    records: Vec<EpisodeRecord>,
    tasks: Vec<(String, String)>,
}

impl Learner {
    /// The learner of `config` (its config file at `path`), refused (before any
    /// allocation) when its estimated memory does not fit this process.
    fn of(config: &RunConfig, path: &Path) -> Result<Self> {
        if config.tasks.is_some() {
            let g = config.build_general(path)?;
            memory::general_memory(config, &g).check()?;
            let t = GeneralTrainer::new(g.tasks, g.config, config.run.seed);
            return Ok(Self::General(Box::new(t)));
        }
        Self::new(config, config.build(path)?)
    }

    fn new(config: &RunConfig, built: RunSetup) -> Result<Self> {
        memory::learner_memory(config, &built).check()?;
        let (a, t, s) = (built.arena, built.team, built.spec);
        let (mode, seed) = (config.run.criminal, config.run.seed);
        let (m, l) = (config.maddpg.clone(), config.learn.clone());
        Ok(match (&config.ppo, config.maddpg.algorithm) {
            (Some(p), Algorithm::Mappo) => Self::Mappo(Box::new(MappoTrainer::new(
                a,
                t,
                s,
                mode,
                m,
                p.clone(),
                l,
                seed,
            ))),
            _ => Self::Maddpg(Box::new(Trainer::new(a, t, s, mode, m, l, seed))),
        })
    }

    /// Episodes finished.
    pub fn episodes(&self) -> u64 {
        match self {
            Self::Maddpg(t) => t.episodes,
            Self::Mappo(t) => t.episodes,
            Self::General(t) => t.episodes,
        }
    }

    /// Control steps taken.
    pub fn steps(&self) -> u64 {
        match self {
            Self::Maddpg(t) => t.steps,
            Self::Mappo(t) => t.steps,
            Self::General(t) => t.steps,
        }
    }

    /// Updates done.
    pub fn updates_done(&self) -> u64 {
        match self {
            Self::Maddpg(t) => t.updates_done,
            Self::Mappo(t) => t.updates_done,
            Self::General(t) => t.updates,
        }
    }

    /// The next episodes (one for MADDPG, an iteration's for MAPPO) of a run of `total`.
    fn play(&mut self, total: u64) -> Played {
        let records = match self {
            Self::Maddpg(t) => vec![t.episode()],
            Self::Mappo(t) => t.iteration(total),
            Self::General(t) => {
                let eps = t.iteration(total);
                let db = &t.tasks.maps[0].1.db;
                let tasks = eps
                    .iter()
                    .map(|e| {
                        let map = t.tasks.maps[e.task.map].0.clone();
                        (map, composition_name(db, &e.task.team))
                    })
                    .collect();
                let records = eps.into_iter().map(|e| e.record).collect();
                return Played { records, tasks };
            }
        };
        Played {
            records,
            tasks: Vec::new(),
        }
    }

    fn take_diverged(&mut self) -> Option<String> {
        match self {
            Self::Maddpg(t) => t.diverged.take(),
            Self::Mappo(t) => t.diverged.take(),
            Self::General(t) => t.diverged.take(),
        }
    }

    fn take_pending(&mut self) -> Vec<(u64, UpdateStats)> {
        match self {
            Self::Maddpg(t) => std::mem::take(&mut t.pending_updates),
            Self::Mappo(t) => std::mem::take(&mut t.pending_updates),
            Self::General(t) => std::mem::take(&mut t.pending_updates),
        }
    }
}

impl Run {
    /// Start a new run in `dir` (created if needed; refused if it already holds a run).
    pub fn create(dir: &Path, config: RunConfig) -> Result<Self> {
        crate::error::refuse_linked_dir("--out", dir)?;
        let cfg_path = dir.join("config.toml");
        if cfg_path.exists() {
            return Err(Error::request(format!(
                "{}: already holds a run; continue it with `mixrl train --resume {}` or choose another --out",
                dir.display(),
                dir.display()
            )));
        }
        // Everything that can refuse the run first: nothing is created before it passed.
        let trainer = Learner::of(&config, &cfg_path)?;
        // No file of the run may be a planted link: checked before anything is created.
        for name in [
            "checkpoints",
            LOCK_FILE,
            EPISODES_CSV,
            PROGRESS_CSV,
            TASKS_CSV,
            POLICY_FILE,
            "config.toml",
        ] {
            refuse_link(&dir.join(name))?;
        }
        std::fs::create_dir_all(dir.join("checkpoints")).map_err(io_write(dir))?;
        let lock = lock_run_dir(dir)?;
        if cfg_path.exists() {
            return Err(Error::request(format!(
                "{}: another process created a run here just now",
                dir.display()
            )));
        }
        checkpoint::seal_empty(&dir.join("checkpoints"))?;
        for (name, header) in csv_files(&config) {
            write_atomic(&dir.join(name), header.as_bytes())?;
        }
        let text = toml::to_string(&config).expect("config serializes");
        write_atomic(
            &dir.join("checkpoints").join(ORIGINAL_CONFIG),
            text.as_bytes(),
        )?;
        write_atomic(&cfg_path, text.as_bytes())?;
        Self::open(dir, config, trainer, lock)
    }

    /// The run in `dir` with its CSV files opened for appending.
    fn open(dir: &Path, config: RunConfig, trainer: Learner, lock: File) -> Result<Self> {
        let tasks_csv = match config.tasks {
            Some(_) => Some(open_append(&dir.join(TASKS_CSV))?),
            None => None,
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            episodes_csv: open_append(&dir.join(EPISODES_CSV))?,
            progress_csv: open_append(&dir.join(PROGRESS_CSV))?,
            tasks_csv,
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
        refuse_resume_links(dir)?;
        let root = dir.join("checkpoints");
        let lock = lock_run_dir(dir)?;
        let mut config = RunConfig::load(&cfg_path)?;
        let finishing = check_unchanged(&root.join(ORIGINAL_CONFIG), &cfg_path)?;
        if let Some(target) = finishing {
            // An `--extend-to` killed between its two writes: finish it.
            config.run.episodes = target;
        }
        let mut trainer = Learner::of(&config, &cfg_path)?;
        let newest = checkpoint::load_newest(&root)?;
        if let Some(n) = extend_to {
            crate::limits::toml_int("--extend-to", n)?;
            let done = newest.as_ref().map_or(0, |l| l.meta.episodes);
            if n < done {
                return Err(Error::request(format!(
                    "--extend-to: {n} is below the {done} episodes the run has done"
                )));
            }
            if n < config.run.episodes {
                return Err(Error::request(format!(
                    "--extend-to: {n} is below the run's target of {} episodes (it raises the target, never lowers it)",
                    config.run.episodes
                )));
            }
            config.run.episodes = n;
        }
        let csv_sha = newest
            .as_ref()
            .map(|l| l.meta.csv_sha256.clone())
            .unwrap_or_default();
        let names = csv_files(&config);
        let cut = restore_from(newest, &mut trainer, dir, &config)?;
        check_csvs(dir, &names, &cut, &csv_sha)?;
        // Every check passed: from here on files change.
        remove_stray_temporaries(dir);
        if extend_to.is_some() || finishing.is_some() {
            // The original first: a kill between the two writes leaves a run whose next
            // resume finishes the extension (`check_unchanged`).
            // The marker before both: only with it is a differing target an extension's.
            let text = toml::to_string(&config).expect("config serializes");
            let marker = root.join(EXTENDING);
            write_atomic(&marker, format!("{}\n", config.run.episodes).as_bytes())?;
            write_atomic(&root.join(ORIGINAL_CONFIG), text.as_bytes())?;
            write_atomic(&cfg_path, text.as_bytes())?;
            std::fs::remove_file(&marker).map_err(io_write(&marker))?;
        }
        for (name, _) in names {
            let path = dir.join(name);
            let f = open_own(OpenOptions::new().write(true), &path)?;
            f.set_len(cut[name]).map_err(io_write(&path))?;
            f.sync_all().map_err(io_write(&path))?;
        }
        let run = Self::open(dir, config, trainer, lock)?;
        // A generalist's policy file again from the checkpoint (a kill between the two,
        // or a deleted file): the same bytes the checkpoint's writing gave.
        if let Learner::General(t) = &run.trainer {
            if t.episodes > 0 {
                run.write_policy(t)?;
            }
        }
        Ok(run)
    }

    /// Whether every episode of the run is done.
    pub fn finished(&self) -> bool {
        self.trainer.episodes() >= self.config.run.episodes
    }

    /// Team member i's name in the CSV files: its fleet id, or in a generalist run (whose
    /// team changes by episode; `tasks.csv` has it) `police1`, `police2`, ...
    fn agent_name(&self, i: usize) -> String {
        if self.config.tasks.is_some() {
            return format!("police{}", i + 1);
        }
        self.config
            .run
            .team
            .get(i)
            .map_or("criminal".to_string(), |s| s.clone())
    }

    fn write_episode(&mut self, rec: &EpisodeRecord) -> Result<()> {
        let names: Vec<String> = rec.engaged.iter().map(|&i| self.agent_name(i)).collect();
        let mut row = EpisodeRow::of(rec, |_| "");
        row.engaged = names;
        let line = row.line();
        let epath = self.dir.join(EPISODES_CSV);
        self.episodes_csv
            .write_all(line.as_bytes())
            .map_err(io_write(&epath))
    }

    /// The updates since the last call, as progress.csv rows, after episode `episode`.
    fn write_updates(&mut self, episode: u64) -> Result<()> {
        let pending = self.trainer.take_pending();
        let first = self.trainer.updates_done() - pending.len() as u64;
        let mut text = String::new();
        for (k, (step, s)) in pending.iter().enumerate() {
            for i in 0..s.critic_loss.len() {
                text.push_str(&format!(
                    "{},{},{},{},{},{},{}\n",
                    first + k as u64 + 1,
                    episode,
                    step,
                    if self.config.tasks.is_some() {
                        "police".to_string()
                    } else {
                        self.agent_name(i)
                    },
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
        let mut files = vec![
            (EPISODES_CSV, &mut self.episodes_csv),
            (PROGRESS_CSV, &mut self.progress_csv),
        ];
        if let Some(w) = self.tasks_csv.as_mut() {
            files.push((TASKS_CSV, w));
        }
        for (name, w) in files {
            let path = self.dir.join(name);
            w.flush().map_err(io_write(&path))?;
            w.get_ref().sync_data().map_err(io_write(&path))?;
            let len = w.get_ref().metadata().map_err(io_write(&path))?.len();
            lens.insert(name.to_string(), len);
        }
        let with_replay = self.config.run.keep_replay || !self.finished();
        let root = self.dir.join("checkpoints");
        match &self.trainer {
            Learner::Maddpg(t) => checkpoint::save(t, &root, lens, with_replay),
            Learner::Mappo(t) => checkpoint::save_mappo(t, &root, lens),
            Learner::General(t) => {
                let made = checkpoint::save_general(t, &root, lens)?;
                self.write_policy(t)?;
                Ok(made)
            }
        }
    }

    /// The generalist's actor as a policy file in the run directory (after its
    /// checkpoint: a kill between the two leaves the previous checkpoint's, which the
    /// resume rewrites), with the run's seed and episodes as its provenance.
    fn write_policy(&self, t: &GeneralTrainer) -> Result<()> {
        let provenance = [
            (
                "command".to_string(),
                "mixrl train --generalist (the run's config.toml)".to_string(),
            ),
            ("seed".to_string(), self.config.run.seed.to_string()),
            ("episodes".to_string(), t.episodes.to_string()),
            ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ]
        .into();
        let sim = &t.tasks.maps[0].1.config;
        let db = &t.tasks.maps[0].1.db;
        save_policy(
            &self.dir.join(POLICY_FILE),
            &t.nets.policy,
            &t.cfg,
            sim,
            db,
            provenance,
        )
    }

    /// Train until the run's episode count, or until `stop_after` episodes of the whole
    /// run are done (for tests that cut a run as a kill would; a MAPPO run stops at the
    /// end of the iteration that reaches it). `on_episode` sees every
    /// finished episode.
    pub fn train(
        &mut self,
        stop_after: Option<u64>,
        on_episode: &mut dyn FnMut(&EpisodeRecord),
    ) -> Result<()> {
        let end = self.config.run.episodes.min(stop_after.unwrap_or(u64::MAX));
        let every = self.config.run.checkpoint_every;
        let total = self.config.run.episodes;
        while self.trainer.episodes() < end {
            let before = self.trainer.episodes();
            let played = self.trainer.play(total);
            let recs = played.records;
            if let Some(why) = self.trainer.take_diverged() {
                let hint = match self.trainer {
                    Learner::Maddpg(_) => "a smaller maddpg.lr or grad_clip",
                    Learner::Mappo(_) | Learner::General(_) => "a smaller ppo.lr or grad_clip",
                };
                let last = checkpoint::load_newest(&self.dir.join("checkpoints"))
                    .ok()
                    .flatten()
                    .map_or("none yet".to_string(), |l| {
                        format!("episode {}", l.meta.episodes)
                    });
                return Err(Error::request(format!(
                    "{}: training diverged at {why}; the run stops here (no checkpoint written; checkpoints/latest still names the last good one: {last}); {hint} may help",
                    self.dir.display()
                )));
            }
            for rec in &recs {
                self.write_episode(rec)?;
                on_episode(rec);
            }
            self.write_tasks(&recs, &played.tasks)?;
            if let Some(last) = recs.last() {
                self.write_updates(last.index)?;
            }
            let done = self.trainer.episodes();
            if done / every != before / every || done == total {
                self.checkpoint()?;
            }
        }
        for (name, w) in [
            (EPISODES_CSV, &mut self.episodes_csv),
            (PROGRESS_CSV, &mut self.progress_csv),
        ] {
            w.flush().map_err(io_write(&self.dir.join(name)))?;
        }
        if let Some(w) = self.tasks_csv.as_mut() {
            w.flush().map_err(io_write(&self.dir.join(TASKS_CSV)))?;
        }
        Ok(())
    }

    /// A generalist run's `tasks.csv` rows of episodes `recs`.
    fn write_tasks(&mut self, recs: &[EpisodeRecord], tasks: &[(String, String)]) -> Result<()> {
        let Some(w) = self.tasks_csv.as_mut() else {
            return Ok(());
        };
        // Quoted where a map's name needs it (a comma, a quote, a line break).
        let mut csv = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        for (rec, (map, team)) in recs.iter().zip(tasks) {
            csv.write_record([rec.index.to_string().as_str(), map, team])
                .expect("writing to memory");
        }
        let bytes = csv.into_inner().expect("writing to memory");
        w.write_all(&bytes)
            .map_err(io_write(&self.dir.join(TASKS_CSV)))
    }
}

/// Check the run in `dir`'s CSV files against its newest checkpoint, as a resume does:
/// each at least as long as the checkpoint recorded and its first bytes with the recorded
/// SHA-256 (`report` reads them; a run without a checkpoint yet has nothing to check).
pub fn verify_csvs(dir: &Path) -> Result<()> {
    match checkpoint::load_newest(&dir.join("checkpoints"))? {
        Some(l) => {
            let config = RunConfig::load(&dir.join("config.toml"))?;
            check_csvs(
                dir,
                &csv_files(&config),
                &l.meta.csv_bytes,
                &l.meta.csv_sha256,
            )?;
            // A finished run's last checkpoint covers every row: none may follow it.
            if l.meta.episodes >= config.run.episodes {
                check_no_rows_after(dir, &l.meta.csv_bytes)?;
            }
            Ok(())
        }
        None => Ok(()),
    }
}

/// The length of the file at `path`, in bytes.
fn file_len(path: &Path) -> Result<u64> {
    Ok(std::fs::metadata(path)
        .map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?
        .len())
}

/// A finished run's CSV files end where its last checkpoint recorded them.
fn check_no_rows_after(dir: &Path, cut: &BTreeMap<String, u64>) -> Result<()> {
    for (name, &want) in cut {
        let path = dir.join(name);
        let have = file_len(&path)?;
        if have != want {
            return Err(DataError::new(
                &path,
                None,
                "",
                format!("{have} bytes, but the run finished at {want}: rows were added after its last checkpoint"),
            )
            .into());
        }
    }
    Ok(())
}

/// The run's CSV files against what the checkpoint recorded: each at least `cut` bytes
/// long (lengths by file name) and, where the checkpoint holds one, its first bytes
/// with the recorded SHA-256.
fn check_csvs(
    dir: &Path,
    names: &[(&str, &str)],
    cut: &BTreeMap<String, u64>,
    csv_sha: &BTreeMap<String, String>,
) -> Result<()> {
    let root = dir.join("checkpoints");
    for &(name, _) in names {
        let path = dir.join(name);
        refuse_link(&path)?;
        let want = *cut.get(name).ok_or_else(|| {
            Error::from(DataError::new(
                root.join("latest"),
                None,
                "csv_bytes",
                format!("no length for {name}"),
            ))
        })?;
        let have = file_len(&path)?;
        if have < want {
            return Err(DataError::new(
                &path,
                None,
                "",
                format!("{have} bytes, shorter than the {want} the checkpoint recorded"),
            )
            .into());
        }
        if let Some(digest) = csv_sha.get(name) {
            if &checkpoint::prefix_sha256(&path, want)? != digest {
                return Err(DataError::new(
                    &path,
                    None,
                    "sha256",
                    format!("its first {want} bytes changed after the checkpoint recorded them"),
                )
                .into());
            }
        }
    }
    Ok(())
}

/// Put checkpoint `newest` (if any) into `trainer` of the run in `dir` (its config
/// `config`); the CSV lengths the run's files are cut back to.
fn restore_from(
    newest: Option<checkpoint::Loaded>,
    trainer: &mut Learner,
    dir: &Path,
    config: &RunConfig,
) -> Result<BTreeMap<String, u64>> {
    let episodes = config.run.episodes;
    let Some(loaded) = newest else {
        return Ok(csv_files(config)
            .into_iter()
            .map(|(name, header)| (name.to_string(), header.len() as u64))
            .collect());
    };
    let maddpg = matches!(trainer, Learner::Maddpg(_));
    if maddpg && !loaded.has_replay() && loaded.meta.episodes < episodes {
        return Err(Error::request(format!(
            "{}: its last checkpoint (episode {}) kept no replay buffer (the run finished without keep_replay), so it cannot continue exactly to episode {}; start a new run (train --keep-replay keeps the buffer for runs you mean to extend)",
            dir.display(),
            loaded.meta.episodes,
            episodes
        )));
    }
    match trainer {
        Learner::Maddpg(t) => loaded.restore(t)?,
        Learner::Mappo(t) => loaded.restore_mappo(t)?,
        Learner::General(t) => loaded.restore_general(t)?,
    }
    Ok(loaded.meta.csv_bytes.clone())
}
