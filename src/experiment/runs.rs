//! One run: a request turned into a run configuration, trained (or resumed) to its end,
//! evaluated against the co-trained and the scripted criminal, and summarised.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use crate::analysis::{optimizer_choice, read_run, RunData};
use crate::db::{DataDir, Scenario};
use crate::error::{Error, Result};
use crate::proficiency::wilson;
use crate::rl::{
    default_max_steps, evaluate, evaluate_against, Algorithm, Condition, CriminalKind,
    CriminalMode, EpisodeRecord, EvalEpisode, LearnConfig, Policies, Preset, PriorKind, Run,
    RunConfig, RunSpec, Shaping, TrainFile,
};
use crate::sim::{Arena, Status};

/// What to train: the options of `mixrl train`, validated by [`run_config`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Map: a bundled name or a path.
    pub map: String,
    /// Fleet: a bundled name or a path.
    pub fleet: String,
    /// Police ids from the fleet, in agent order (empty: the whole fleet).
    pub team: Vec<String>,
    /// Task area for the prior (`None`: the map's only area).
    pub area: Option<String>,
    /// Training episodes.
    pub episodes: u64,
    /// Run seed.
    pub seed: u64,
    /// R_position on (Mix-RL) or off (MADDPG).
    pub proficiency: bool,
    /// Assignment prior.
    pub prior: PriorKind,
    /// Who controls the criminal.
    pub criminal: CriminalKind,
    /// A training config file whose keys override the preset's.
    pub config: Option<PathBuf>,
    /// The preset.
    pub preset: Preset,
    /// Checkpoint interval, episodes.
    pub checkpoint_every: u64,
    /// Keep the replay buffer in the final checkpoint.
    pub keep_replay: bool,
    /// R_position's form when a condition sets it (`None`: the preset's or the
    /// training config's).
    pub position: Option<Shaping>,
}

impl RunRequest {
    /// A run of experiment condition `c` (its reward switch, prior and R_position form)
    /// of the whole fleet on `map`: the run description `reproduce`, `sweep run` and
    /// the tests share.
    pub fn for_condition(c: &Condition, map: &str, fleet: &str, seed: u64, episodes: u64) -> Self {
        Self {
            data_dir: None,
            map: map.to_string(),
            fleet: fleet.to_string(),
            team: Vec::new(),
            area: None,
            episodes,
            seed,
            proficiency: c.proficiency,
            prior: c.prior,
            criminal: CriminalKind::Learned,
            config: None,
            preset: Preset::Paper,
            checkpoint_every: episodes.max(1),
            keep_replay: false,
            position: c.position,
        }
    }
}

/// A run configuration and the notes its making produced (for the user, not errors).
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedRun {
    /// The configuration, as `config.toml` will hold it.
    pub config: RunConfig,
    /// Remarks such as "no subset is proficient; the prior uses the best one".
    pub notes: Vec<String>,
}

/// The optimizer's best team of size q for the map's area among the police team (model
/// v1, the default scenario's ξ and quorum; `mixrl teams`' first row): ids, f_p and a
/// note when it is not proficient.
fn optimizer_prior(
    data: &DataDir,
    r: &RunRequest,
    ids: &[String],
) -> Result<(Vec<String>, f64, Option<String>)> {
    let db = data.database()?;
    let map = data.map(&r.map, &db)?;
    let fleet = data.fleet(&r.fleet, &db)?;
    let types = fleet.team_types(ids)?;
    let c = optimizer_choice(
        &db,
        &map,
        r.area.as_deref(),
        ids,
        &types,
        &Scenario::default(),
    )
    .map_err(|e| Error::request(format!("--prior optimizer: {e}")))?;
    let note = (!c.proficient).then(|| {
        format!(
            "no subset of the team is proficient for area '{}' (best f_p {} <= xi {}); the prior uses the best one",
            c.area,
            crate::analysis::fmt_sig(c.f_p, 4),
            c.xi
        )
    });
    Ok((c.ids, c.f_p, note))
}

/// The numbers and options of `r` that need no data: counts in range, `--area` only
/// with the prior that uses it.
fn check_request(r: &RunRequest) -> Result<()> {
    if r.episodes == 0 {
        return Err(Error::request("--episodes: must be at least 1"));
    }
    // config.toml stores integers as TOML's signed 64-bit numbers.
    for (k, v) in [
        ("--episodes", r.episodes),
        ("--seed", r.seed),
        ("--checkpoint-every", r.checkpoint_every),
    ] {
        crate::limits::toml_int(k, v)?;
    }
    if r.checkpoint_every == 0 {
        return Err(Error::request("--checkpoint-every: must be at least 1"));
    }
    if r.area.is_some() && r.prior == PriorKind::None {
        return Err(Error::request(
            "--area: the task area of the optimizer's prior; without --prior optimizer it is not used",
        ));
    }
    Ok(())
}

/// The run configuration `r` stands for, checked against the data.
pub fn run_config(r: &RunRequest) -> Result<PreparedRun> {
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let db = data.database()?;
    let map = data.map(&r.map, &db)?;
    let fleet = data.fleet(&r.fleet, &db)?;
    let ids: Vec<String> = if r.team.is_empty() {
        fleet.robots().iter().map(|x| x.id.clone()).collect()
    } else {
        r.team.clone()
    };
    let types = fleet.team_types(&ids)?;
    check_request(r)?;
    let file = match &r.config {
        Some(p) => TrainFile::load_over(p, r.preset)?,
        None => TrainFile::preset(r.preset),
    };
    if let (Some(p), Some(_)) = (&r.config, &file.tasks) {
        return Err(Error::request(format!(
            "{}: a [tasks] section trains a generalist: give `mixrl train --generalist --training {}` (without --map, --fleet, --team)",
            p.display(),
            p.display()
        )));
    }
    let mut sim = file.sim.clone();
    if !file.sets_max_steps {
        let probe = Arena::new(db.clone(), map, sim.clone())?;
        sim.max_steps = default_max_steps(&probe, file.maddpg.action_repeat);
    }
    let mut notes = Vec::new();
    let (prior_team, prior_f_p) = match r.prior {
        PriorKind::None => (Vec::new(), None),
        PriorKind::Optimizer => {
            let (t, f, note) = optimizer_prior(&data, r, &ids)?;
            notes.extend(note);
            (t, Some(f))
        }
    };
    let data_dir = std::fs::canonicalize(data.root()).unwrap_or_else(|_| data.root().to_path_buf());
    let mut config = RunConfig {
        run: RunSpec {
            data_dir,
            map: r.map.clone(),
            fleet: r.fleet.clone(),
            robot_types: types.iter().map(|&t| db.robot(t).name.clone()).collect(),
            team: ids,
            episodes: r.episodes,
            seed: r.seed,
            proficiency: r.proficiency,
            prior: r.prior,
            prior_team,
            prior_f_p,
            criminal: r.criminal,
            checkpoint_every: r.checkpoint_every,
            preset: r.preset,
            keep_replay: r.keep_replay,
            data_sha256: Default::default(),
        },
        sim,
        ppo: match file.maddpg.algorithm {
            Algorithm::Mappo => Some(file.ppo.clone().unwrap_or_default()),
            _ => None,
        },
        maddpg: file.maddpg,
        learn: LearnConfig {
            position: r.position.unwrap_or(file.learn.position),
            ..file.learn
        },
        tasks: None,
    };
    config.run.data_sha256 = crate::rl::data_digests(&config.run, None)?;
    Ok(PreparedRun { config, notes })
}

/// What `mixrl train --generalist` trains: a capability-conditioned generalist over the
/// task distribution of the training file's `[tasks]` (default: the bundled generalist's).
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralistRunRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Training episodes.
    pub episodes: u64,
    /// Run seed.
    pub seed: u64,
    /// A training config file whose keys override the generalist's values.
    pub config: Option<PathBuf>,
    /// Checkpoint interval, episodes.
    pub checkpoint_every: u64,
}

/// The run configuration of a generalist run `r`, checked against the data: the
/// `mappo` preset's values without the entropy bonus, the default `[tasks]`, and the
/// training file's keys over both; the scripted criminal, R_position on.
pub fn generalist_run_config(r: &GeneralistRunRequest) -> Result<RunConfig> {
    for (k, v) in [
        ("--episodes", r.episodes),
        ("--seed", r.seed),
        ("--checkpoint-every", r.checkpoint_every),
    ] {
        crate::limits::toml_int(k, v)?;
        if v == 0 && k != "--seed" {
            return Err(Error::request(format!("{k}: must be at least 1")));
        }
    }
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let file = match &r.config {
        Some(p) => TrainFile::load_over_values(p, TrainFile::generalist())?,
        None => TrainFile::generalist(),
    };
    let data_dir = std::fs::canonicalize(data.root()).unwrap_or_else(|_| data.root().to_path_buf());
    // Map paths absolute, so that a resume from elsewhere reads the same files.
    let tasks = file.tasks.clone().map(|mut t| {
        for m in &mut t.maps {
            if Path::new(m.as_str()).is_file() {
                if let Ok(abs) = std::fs::canonicalize(m.as_str()) {
                    *m = abs.to_string_lossy().into_owned();
                }
            }
        }
        t
    });
    let mut config = RunConfig {
        run: RunSpec {
            data_dir,
            map: "(tasks)".into(),
            fleet: "(tasks)".into(),
            team: Vec::new(),
            robot_types: Vec::new(),
            episodes: r.episodes,
            seed: r.seed,
            proficiency: true,
            prior: PriorKind::None,
            prior_team: Vec::new(),
            prior_f_p: None,
            criminal: CriminalKind::Scripted,
            checkpoint_every: r.checkpoint_every,
            preset: Preset::Mappo,
            keep_replay: false,
            data_sha256: Default::default(),
        },
        sim: file.sim,
        maddpg: file.maddpg,
        learn: file.learn,
        ppo: file.ppo,
        tasks,
    };
    config.run.data_sha256 = crate::rl::data_digests(&config.run, config.tasks.as_ref())?;
    Ok(config)
}

/// The configuration to train `r` in `dir` with: `None` when `dir` holds one already
/// (a resume continues under its own), else [`run_config`]'s, its notes passed to
/// `note` as `mixrl: note: …` lines.
pub fn config_for_dir(
    dir: &Path,
    r: &RunRequest,
    note: &dyn Fn(&str),
) -> Result<Option<RunConfig>> {
    if dir.join("config.toml").exists() {
        return Ok(None);
    }
    let prepared = run_config(r)?;
    for n in &prepared.notes {
        note(&format!("mixrl: note: {n}"));
    }
    Ok(Some(prepared.config))
}

/// What an evaluation of deterministic police reports.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalSummary {
    /// Episodes evaluated.
    pub episodes: u64,
    /// Capture rate.
    pub success: f64,
    /// Its Wilson 95 % interval.
    pub ci: (f64, f64),
    /// Mean capture time over the captures, seconds.
    pub mean_capture_s: Option<f64>,
    /// Mean police episode reward.
    pub police_reward: f64,
    /// Mean criminal episode reward.
    pub criminal_reward: f64,
    /// Per police robot: share of captures it engaged in.
    pub engagement: Vec<f64>,
}

/// How a set of episodes ended, counted once for every command that shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct OutcomeStats {
    /// Episodes.
    pub episodes: u64,
    /// Capture rate.
    pub success: f64,
    /// Its Wilson 95 % interval.
    pub ci: (f64, f64),
    /// Share of episodes in which the criminal reached a site.
    pub site_rate: f64,
    /// Share of episodes truncated at the step limit.
    pub truncated_rate: f64,
    /// Mean capture time over the captures, seconds.
    pub mean_capture_s: Option<f64>,
    /// Per police robot: share of captures it engaged in.
    pub engagement: Vec<f64>,
}

/// The outcome statistics of episodes given as (status, capture time, engaged police).
pub fn outcome_stats<'a>(
    eps: impl IntoIterator<Item = (Status, Option<f64>, &'a [usize])>,
    n_police: usize,
) -> OutcomeStats {
    let eps: Vec<_> = eps.into_iter().collect();
    let n = eps.len() as f64;
    let caps: Vec<_> = eps.iter().filter(|e| e.0 == Status::Captured).collect();
    let count = |s: Status| eps.iter().filter(|e| e.0 == s).count() as f64;
    OutcomeStats {
        episodes: eps.len() as u64,
        success: caps.len() as f64 / n,
        ci: wilson(caps.len() as u64, eps.len() as u64),
        site_rate: count(Status::SiteReached) / n,
        truncated_rate: count(Status::Truncated) / n,
        mean_capture_s: (!caps.is_empty())
            .then(|| caps.iter().filter_map(|e| e.1).sum::<f64>() / caps.len() as f64),
        engagement: (0..n_police)
            .map(|i| {
                if caps.is_empty() {
                    0.0
                } else {
                    caps.iter().filter(|e| e.2.contains(&i)).count() as f64 / caps.len() as f64
                }
            })
            .collect(),
    }
}

/// The summary of evaluation episodes `eps` of a team of `n_police`.
pub fn summarize(eps: &[EvalEpisode], n_police: usize) -> EvalSummary {
    let n = eps.len() as f64;
    let o = outcome_stats(
        eps.iter()
            .map(|e| (e.status, e.capture_time_s, e.engaged.as_slice())),
        n_police,
    );
    let mean = |f: &dyn Fn(&EvalEpisode) -> f64| eps.iter().map(f).sum::<f64>() / n;
    EvalSummary {
        episodes: o.episodes,
        success: o.success,
        ci: o.ci,
        mean_capture_s: o.mean_capture_s,
        police_reward: mean(&|e| e.police_reward),
        criminal_reward: mean(&|e| e.criminal_reward),
        engagement: o.engagement,
    }
}

/// Create the run in `dir` from `config` (or resume it when `config` is `None`) and train
/// it to its end on the current rayon pool; `on_episode` sees every finished episode.
/// Returns the episodes this call trained.
pub fn train_run(
    dir: &Path,
    config: Option<RunConfig>,
    on_episode: &mut dyn FnMut(&EpisodeRecord),
) -> Result<u64> {
    let mut run = match config {
        Some(c) => Run::create(dir, c)?,
        None => Run::resume(dir)?,
    };
    let start = run.trainer.episodes();
    run.train(None, on_episode)?;
    Ok(run.trainer.episodes() - start)
}

/// A finished run's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// Its condition name.
    pub condition: String,
    /// Its seed.
    pub seed: u64,
    /// Training episodes.
    pub train_episodes: u64,
    /// Evaluation success against the criminal it trained with.
    pub success: f64,
    /// Evaluation success against the scripted criminal.
    pub success_vs_scripted: f64,
    /// Mean police training episode reward.
    pub train_reward: f64,
    /// Training capture rate.
    pub train_success: f64,
}

/// Evaluate the run in `dir` on `n` episodes of seed `seed` (the current rayon pool),
/// against its own criminal and against the scripted one, and read its training record.
pub fn evaluate_run(
    dir: &Path,
    condition: &str,
    n: u64,
    seed: u64,
) -> Result<(RunResult, RunData)> {
    let p = Policies::load(dir)?;
    let n_police = p.config.run.team.len();
    let own = summarize(&evaluate(&p, n, seed, &|| {}), n_police);
    let vs = summarize(
        &evaluate_against(&p, CriminalMode::Scripted, n, seed, &|| {}),
        n_police,
    );
    let data = read_run(dir)?;
    Ok((
        RunResult {
            condition: condition.to_string(),
            seed,
            train_episodes: data.episodes.len() as u64,
            success: own.success,
            success_vs_scripted: vs.success,
            train_reward: data.mean_train_reward(),
            train_success: data.train_success_rate(),
        },
        data,
    ))
}
