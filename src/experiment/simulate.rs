//! `simulate` as a library call: scripted police (or a training run's learned ones)
//! against the criminal on a map, many episodes on the current rayon pool, their
//! outcome statistics, and episode 0 as trajectories and as a replay record.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::sync::Arc;

use super::runs::{outcome_stats, OutcomeStats};
use crate::db::{DataDir, RobotTypeId, Scenario};
use crate::error::{Error, Result};
use crate::rl::{eval_episode, eval_seed, evaluate, CriminalKind, EvalEpisode, Policies};
use crate::sim::{
    episode_seed, run_many_with, run_scripted_with, Arena, EpisodeSummary, PoliceScript, Replay,
    ReplayAgent, ReplayControls,
};

/// What to simulate: the options of `mixrl simulate`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Scenario config (`None`: the defaults).
    pub scenario: Option<PathBuf>,
    /// Map (scripted police only).
    pub map: String,
    /// Fleet the team's ids come from (scripted police only).
    pub fleet: String,
    /// The police team: fleet ids (scripted police only).
    pub team: Vec<String>,
    /// The scripted police.
    pub police: PoliceScript,
    /// A training run whose learned policies play instead (its map, team and criminal).
    pub run: Option<PathBuf>,
    /// A generalist policy (the bundled name or a file) that plays `team` of `fleet` on
    /// `map` instead, against the scripted criminal.
    pub policy: Option<PathBuf>,
    /// Faults striking during every episode (`eval --policy --fault`'s; not with `run`).
    pub faults: Vec<String>,
    /// Episodes.
    pub episodes: u64,
    /// Run seed (`None`: 0, or with `run` the run's seed, as `eval`).
    pub seed: Option<u64>,
    /// Keep episode 0's trajectory (and with `run` its controls) for a picture or a replay.
    pub keep_episode0: bool,
}

/// Learned police of a simulation.
#[derive(Debug, Clone, PartialEq)]
pub enum Learned {
    /// A training run's policies (its directory).
    Run(PathBuf),
    /// A generalist policy file.
    Policy(PathBuf),
}

/// The episodes a simulation ran, and what they ran on.
pub struct Simulation {
    /// The arena (map, database, simulator config).
    pub arena: Arc<Arena>,
    /// The police robot types, in agent order.
    pub team: Vec<RobotTypeId>,
    /// The police fleet ids, in agent order.
    pub ids: Vec<String>,
    /// Who played the police: `None` for the scripted police.
    pub learned: Option<Learned>,
    /// The scripted police (when `learned` is `None`).
    pub police: PoliceScript,
    /// Whether the criminal was the run's learned one.
    pub learned_criminal: bool,
    /// One summary per episode.
    pub summaries: Vec<EpisodeSummary>,
    /// Episode 0 with its trajectory, when asked for.
    pub episode0: Option<EpisodeSummary>,
    /// With a run: episode 0's observations, actions and rewards.
    pub controls: Option<ReplayControls>,
    /// The seed the episodes ran from.
    pub seed: u64,
    /// Faults that struck in every episode, as given.
    pub faults: Vec<String>,
}

/// Run `r`'s episodes on the current rayon pool; `on_done` after each.
pub fn simulate(r: &SimulateRequest, on_done: &(dyn Fn() + Sync)) -> Result<Simulation> {
    crate::limits::eval_episodes("--episodes", r.episodes)?;
    match &r.run {
        Some(_) if r.scenario.is_some() => Err(Error::request(
            "--scenario: not with --run (the run's episodes use the [sim] of its config.toml)",
        )),
        Some(_) if r.data_dir.is_some() => Err(Error::request(
            "--data-dir: not with --run (the run's episodes use the data directory its config.toml names)",
        )),
        Some(_) if r.policy.is_some() => Err(Error::request("--policy: not with --run")),
        Some(_) if !r.faults.is_empty() => Err(Error::request(
            "--fault: not with --run (a run's policies read their own robot types; give --policy or scripted police)",
        )),
        Some(dir) => simulate_learned(r, dir, on_done),
        None => match &r.policy {
            Some(_) if r.scenario.is_some() => Err(Error::request(
                "--scenario: not with --policy (the policy's episodes use the simulator settings it was trained with)",
            )),
            Some(p) => simulate_policy(r, p, on_done),
            None => simulate_scripted(r, on_done),
        },
    }
}

fn simulate_scripted(r: &SimulateRequest, on_done: &(dyn Fn() + Sync)) -> Result<Simulation> {
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let db = data.database()?;
    let scenario = match &r.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    let map = data.map(&r.map, &db)?;
    let team = data.fleet(&r.fleet, &db)?.team_types(&r.team)?;
    let q = scenario.model.quorum as usize;
    if q > team.len() {
        return Err(Error::request(format!(
            "--team: {} police, but a capture needs {q} of them (the scenario's quorum): no capture is possible",
            team.len()
        )));
    }
    let faults = r
        .faults
        .iter()
        .map(|f| crate::db::Fault::parse(f, &db))
        .collect::<Result<Vec<_>>>()?;
    let (db, switches) = crate::db::with_faults(&db, &faults)?;
    let arena = Arena::with_faults(db, map, super::scenario_sim_config(&scenario), switches)?;
    let seed = r.seed.unwrap_or(0);
    let summaries = run_many_with(&arena, &team, seed, r.episodes, r.police, on_done);
    let episode0 = r
        .keep_episode0
        .then(|| run_scripted_with(&arena, &team, episode_seed(seed, 0), true, r.police));
    Ok(Simulation {
        arena,
        team,
        ids: r.team.clone(),
        learned: None,
        police: r.police,
        learned_criminal: false,
        summaries,
        episode0,
        controls: None,
        seed,
        faults: r.faults.clone(),
    })
}

fn simulate_learned(
    r: &SimulateRequest,
    dir: &std::path::Path,
    on_done: &(dyn Fn() + Sync),
) -> Result<Simulation> {
    let p = Policies::load(dir)?;
    let seed = r.seed.unwrap_or(p.config.run.seed);
    let summaries = evaluate(&p, r.episodes, seed, on_done)
        .into_iter()
        .map(eval_summary)
        .collect();
    let e0 = r.keep_episode0.then(|| {
        eval_episode(
            &p.built,
            &p.actor,
            p.config.run.criminal,
            p.config.maddpg.action_repeat,
            eval_seed(seed, 0),
            true,
        )
    });
    let controls = e0.as_ref().and_then(|e| replay_controls(&p, e));
    Ok(Simulation {
        ids: p.config.run.team.clone(),
        learned: Some(Learned::Run(dir.to_path_buf())),
        police: r.police,
        learned_criminal: p.config.run.criminal == CriminalKind::Learned,
        episode0: e0.map(eval_summary),
        controls,
        arena: p.built.arena,
        team: p.built.team,
        summaries,
        seed,
        faults: Vec::new(),
    })
}

/// A generalist policy file with `r.team` of `r.fleet` (the whole fleet when empty) on
/// `r.map`: deterministic actions, the scripted criminal, the evaluation seeds of
/// `eval --policy` (episode k from `eval_seed(seed, k)`).
fn simulate_policy(
    r: &SimulateRequest,
    path: &std::path::Path,
    on_done: &(dyn Fn() + Sync),
) -> Result<Simulation> {
    use crate::rl::general::policy_episode;
    use rayon::prelude::*;
    let w = super::generalist::policy_world(&super::generalist::PolicyWorldRequest {
        data_dir: r.data_dir.as_deref(),
        policy: path,
        map: &r.map,
        fleet: &r.fleet,
        team: &r.team,
        faults: &r.faults,
    })?;
    let seed = r.seed.unwrap_or(0);
    let play = |k: u64, keep: bool| {
        policy_episode(
            &w.file.policy,
            &w.tasks,
            &w.task,
            &w.cfg,
            eval_seed(seed, k),
            keep,
        )
    };
    let summaries = (0..r.episodes)
        .into_par_iter()
        .map(|k| {
            let s = play(k, false);
            on_done();
            s
        })
        .collect();
    Ok(Simulation {
        arena: w.tasks.maps[0].1.clone(),
        team: w.task.team.clone(),
        ids: w.ids.clone(),
        learned: Some(Learned::Policy(w.path.clone())),
        police: r.police,
        learned_criminal: false,
        summaries,
        episode0: r.keep_episode0.then(|| play(0, true)),
        controls: None,
        seed,
        faults: r.faults.clone(),
    })
}

/// An evaluation episode in the simulator's summary form.
fn eval_summary(e: EvalEpisode) -> EpisodeSummary {
    EpisodeSummary {
        seed: e.seed,
        steps: e.sim_steps,
        status: e.status,
        capture_time_s: e.capture_time_s,
        engaged: e.engaged,
        police_reward: vec![e.police_reward],
        criminal_reward: e.criminal_reward,
        trajectory_hash: 0,
        trajectory: e.trajectory,
    }
}

/// A learned episode's observations, actions and rewards as a replay file holds them.
fn replay_controls(p: &Policies, e: &EvalEpisode) -> Option<ReplayControls> {
    let c = e.controls.as_ref()?;
    let wide = |v: &Vec<Vec<f32>>| -> Vec<Vec<f64>> {
        v.iter()
            .map(|r| r.iter().map(|&x| f64::from(x)).collect())
            .collect()
    };
    let mut agents = p.config.run.team.clone();
    if p.has_learned_criminal() {
        agents.push("criminal".into());
    }
    Some(ReplayControls {
        agents,
        action_repeat: p.config.maddpg.action_repeat,
        observations: wide(&c.observations),
        actions: wide(&c.actions),
        rewards: c.rewards.clone(),
    })
}

impl Simulation {
    /// Capture, site and truncation rates with their intervals, and each robot's share.
    pub fn stats(&self) -> OutcomeStats {
        outcome_stats(
            self.summaries
                .iter()
                .map(|s| (s.status, s.capture_time_s, s.engaged.as_slice())),
            self.team.len(),
        )
    }

    /// The agents of a replay: the police by fleet id, then the criminal.
    pub fn agents(&self) -> Vec<ReplayAgent> {
        let db = &self.arena.db;
        let mut agents: Vec<ReplayAgent> = self
            .team
            .iter()
            .zip(&self.ids)
            .map(|(&t, id)| ReplayAgent {
                id: id.clone(),
                robot: db.robot(t).name.clone(),
                kind: db.robot(t).kind.as_str().into(),
            })
            .collect();
        agents.push(ReplayAgent {
            id: "criminal".into(),
            robot: db.robot(db.target()).name.clone(),
            kind: "ugv".into(),
        });
        agents
    }

    /// Each agent's track in episode `ep` (which kept its trajectory): id, robot type
    /// and positions, as the map picture draws them.
    pub fn tracks(&self, ep: &EpisodeSummary) -> Vec<(String, String, Vec<[f64; 2]>)> {
        let traj = ep.trajectory.as_deref().unwrap_or_default();
        self.agents()
            .into_iter()
            .enumerate()
            .map(|(k, a)| (a.id, a.robot, traj.iter().map(|s| s[k]).collect()))
            .collect()
    }

    /// Episode `ep` (which kept its trajectory) as a replay record.
    pub fn replay(&self, ep: &EpisodeSummary) -> Replay {
        let map = &self.arena.map;
        Replay {
            version: 1,
            map: map.name.clone(),
            map_path: map.path.display().to_string(),
            cell_size_m: map.cell_size_m,
            dt_s: self.arena.config.dt_s,
            seed: ep.seed,
            engaged: ep.engaged.iter().map(|&i| self.ids[i].clone()).collect(),
            agents: self.agents(),
            positions: ep.trajectory.clone().unwrap_or_default(),
            outcome: ep.status.name().into(),
            controls: self.controls.clone(),
        }
    }
}
