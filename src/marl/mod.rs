//! The training environment for front ends (the Python package, `python/`): a run's
//! pursuit episodes by names, stepped with flat `f32` buffers, one world ([`MultiEnv`])
//! or many in parallel ([`VecEnv`]); the planner's answers as records are in
//! [`crate::query`].
//!
//! A world is exactly the environment `mixrl train` learns in ([`crate::rl::TrainEnv`]
//! built from the same [`RunConfig`]): same observations, rewards, action meaning and
//! control period, so the same seed and actions give the same episode, bit for bit, as
//! `mixrl simulate --policy RUN --record` (tested from Python against such a record).
//! Agents are the police robots (fleet ids, in team order) and, when the criminal learns,
//! `criminal` last; a scripted criminal acts inside the world.

#![forbid(unsafe_code)]

mod vec;

use std::path::Path;
use std::sync::Arc;

pub use vec::{world_seed, StepBuffers, VecEnv, VecStep};

use crate::analysis::map_rgb;
use crate::error::{Error, Result};
use crate::experiment::{policy_run_config, run_config, PolicyEnvRequest, RunRequest};
use crate::rl::general::{GeneralPolicy, Rows};
use crate::rl::{CriminalKind, RunConfig, RunSetup, TrainEnv};
use crate::sim::{episode_seed, ObsField, Police, PoliceScript, Status};

/// Name of the criminal agent.
pub const CRIMINAL: &str = "criminal";

/// The name of an episode's status in outputs: `running`, `captured`, `site_reached`,
/// `truncated`.
pub fn outcome_name(s: Status) -> &'static str {
    s.name()
}

struct Shared {
    config: RunConfig,
    setup: RunSetup,
    /// Every agent's id: police, then the criminal.
    ids: Vec<String>,
    /// Every agent's robot type name.
    robots: Vec<String>,
    learned_criminal: bool,
    /// A generalist policy the world's police can ask ([`MultiEnv::policy_actions`]).
    policy: Option<GeneralPolicy>,
}

impl Shared {
    /// Agents a caller acts for: the police, and the criminal when it learns.
    fn n_agents(&self) -> usize {
        self.setup.team.len() + usize::from(self.learned_criminal)
    }
}

/// What every world of one environment shares: the run configuration it stands for,
/// the arena and the team. Cheap to clone.
#[derive(Clone)]
pub struct EnvTemplate {
    shared: Arc<Shared>,
}

impl EnvTemplate {
    /// The environment `mixrl train` would build for `r` (its episodes, checkpoint and
    /// prior fields matter only as they shape the rewards: the prior's weights).
    pub fn from_request(r: &RunRequest) -> Result<Self> {
        let prepared = run_config(r)?;
        let at = r
            .config
            .clone()
            .unwrap_or_else(|| "the environment's options".into());
        Self::from_config(prepared.config, &at)
    }

    /// The environment of the run in `dir` (its `config.toml`).
    pub fn from_run(dir: &Path) -> Result<Self> {
        let path = dir.join("config.toml");
        let config = RunConfig::load(&path)?;
        Self::from_config(config, &path)
    }

    /// The world a generalist policy plays for `r`'s team (`eval --policy`'s episodes:
    /// the policy's training settings, the map's own horizon, the scripted criminal),
    /// with the policy to ask for the police's actions.
    pub fn from_policy(r: &PolicyEnvRequest) -> Result<Self> {
        let (config, policy) = policy_run_config(r)?;
        let mut shared = Self::shared_of(config, &r.policy)?;
        shared.policy = Some(policy);
        Ok(Self {
            shared: Arc::new(shared),
        })
    }

    /// The same environment with `k` simulator steps per control step (1: every
    /// simulator step is a step of the caller's; the presets use 5). Refused for a
    /// policy's world, whose control period is the policy's.
    pub fn with_action_repeat(self, k: u32) -> Result<Self> {
        if self.shared.policy.is_some() {
            if k == self.shared.config.maddpg.action_repeat {
                return Ok(self);
            }
            return Err(Error::request(format!(
                "action_repeat: a policy's world keeps the period the policy was trained at ({} simulator steps)",
                self.shared.config.maddpg.action_repeat
            )));
        }
        if !(1..=1000).contains(&k) {
            return Err(Error::request(format!(
                "action_repeat: {k} is outside 1..=1000"
            )));
        }
        let mut config = self.shared.config.clone();
        config.maddpg.action_repeat = k;
        Self::from_config(config, Path::new("action_repeat"))
    }

    fn from_config(config: RunConfig, path: &Path) -> Result<Self> {
        Ok(Self {
            shared: Arc::new(Self::shared_of(config, path)?),
        })
    }

    fn shared_of(config: RunConfig, path: &Path) -> Result<Shared> {
        let setup = config.build(path)?;
        let db = &setup.arena.db;
        let mut ids = config.run.team.clone();
        ids.push(CRIMINAL.into());
        let mut robots: Vec<String> = setup
            .team
            .iter()
            .map(|&t| db.robot(t).name.clone())
            .collect();
        robots.push(db.robot(db.target()).name.clone());
        let learned_criminal = config.run.criminal == CriminalKind::Learned;
        Ok(Shared {
            config,
            setup,
            ids,
            robots,
            learned_criminal,
            policy: None,
        })
    }

    /// The run configuration the worlds follow.
    pub fn config(&self) -> &RunConfig {
        &self.shared.config
    }

    /// The agents a caller acts for, in action order: the police, then `criminal` when
    /// it learns.
    pub fn agents(&self) -> &[String] {
        &self.shared.ids[..self.n_agents()]
    }

    /// Robot type names of [`EnvTemplate::agents`].
    pub fn robot_types(&self) -> &[String] {
        &self.shared.robots[..self.n_agents()]
    }

    /// Number of agents a caller acts for.
    pub fn n_agents(&self) -> usize {
        self.shared.n_agents()
    }

    /// Length of one agent's observation.
    pub fn obs_len(&self) -> usize {
        self.shared.setup.obs_len()
    }

    /// Length of the state (every agent's observation, the criminal's included).
    pub fn state_len(&self) -> usize {
        (self.shared.setup.team.len() + 1) * self.obs_len()
    }

    /// Simulator steps per control step.
    pub fn action_repeat(&self) -> u32 {
        self.shared.config.maddpg.action_repeat
    }

    /// The most control steps an episode can take before it is truncated.
    pub fn max_control_steps(&self) -> u32 {
        self.shared
            .config
            .sim
            .max_steps
            .div_ceil(self.action_repeat())
    }

    /// The seed of episode `k` of a world whose stream is `seed` (SplitMix64, as every
    /// batch of episodes): what [`MultiEnv::reset_next`] uses.
    pub fn episode_seed(seed: u64, k: u64) -> u64 {
        episode_seed(seed, k)
    }

    /// A world on its first episode from `seed`.
    pub fn make(&self, seed: u64) -> MultiEnv {
        let s = &self.shared;
        let env = s.setup.env(s.config.maddpg.action_repeat, seed);
        let n_all = s.ids.len();
        MultiEnv {
            shared: self.shared.clone(),
            env,
            seed,
            control_steps: 0,
            actions: vec![[0.0; 2]; n_all],
            record: false,
            scripted: None,
        }
    }
}

/// What one control step of a world gives, per agent a caller acts for.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Training reward per agent, summed over the control period.
    pub rewards: Vec<f64>,
    /// Each agent's reward by part: objective, R_position, potential shaping.
    pub parts: Vec<[f64; 3]>,
    /// Captured or site reached.
    pub terminated: bool,
    /// The step limit reached.
    pub truncated: bool,
}

/// One world: a training environment at its control period.
pub struct MultiEnv {
    shared: Arc<Shared>,
    env: TrainEnv,
    seed: u64,
    control_steps: u32,
    actions: Vec<[f64; 2]>,
    record: bool,
    /// The scripted police [`MultiEnv::scripted_actions`] asks, with their state in
    /// this episode.
    scripted: Option<(PoliceScript, Police)>,
}

impl MultiEnv {
    /// Start a new episode from `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.control_steps = 0;
        self.scripted = None;
        self.env.record_trajectories(self.record);
        self.env.reset(seed);
    }

    /// Keep every agent's positions from the next reset on, for [`MultiEnv::render_rgb`]
    /// to draw trails.
    pub fn set_recording(&mut self, on: bool) {
        self.record = on;
    }

    /// The current episode's seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Control steps taken in this episode.
    pub fn control_steps(&self) -> u32 {
        self.control_steps
    }

    /// How the episode stands.
    pub fn status(&self) -> Status {
        self.env.episode().status()
    }

    /// Whether the episode has ended (captured, site reached or truncated).
    pub fn ended(&self) -> bool {
        self.status() != Status::Running
    }

    /// Ids of the police within the capture radius at the capture.
    pub fn engaged(&self) -> Vec<String> {
        self.env
            .episode()
            .engaged()
            .iter()
            .map(|&i| self.shared.ids[i].clone())
            .collect()
    }

    /// What the scripted police of `kind` would do now, in the learners' action space
    /// (n_police × 2, police order): the actions demonstrations use (`learn.demonstrator`).
    /// The police keep their state (the interceptor's belief) over the episode's calls;
    /// they decide once per control period, where `mixrl simulate` has them decide every
    /// simulator step.
    pub fn scripted_actions(&mut self, kind: PoliceScript) -> Vec<f32> {
        if !matches!(&self.scripted, Some((k, _)) if *k == kind) {
            self.scripted = Some((kind, Police::new(kind)));
        }
        let Some((_, police)) = self.scripted.as_mut() else {
            return Vec::new();
        };
        self.env
            .scripted_police_actions(police)
            .iter()
            .flat_map(|a| a.map(|x| x as f32))
            .collect()
    }

    /// The generalist policy's deterministic actions for the police now (n_police × 2,
    /// police order): the actions `eval --policy` takes in this world. Refused for a
    /// world made without a policy.
    pub fn policy_actions(&self) -> Result<Vec<f32>> {
        let Some(p) = &self.shared.policy else {
            return Err(Error::request(
                "policy_actions: this world has no policy (make it with a policy: parallel_env(policy=...))",
            ));
        };
        let (mut obs, mut rows) = (Vec::new(), Rows::default());
        Ok(p.act(&self.env, &mut obs, &mut rows)
            .iter()
            .flat_map(|a| a.map(|x| x as f32))
            .collect())
    }

    /// The layout of agent `i`'s observation (`i` in agent order).
    pub fn obs_layout(&self, i: usize) -> Vec<ObsField> {
        self.env.obs_layout(i)
    }

    /// The map's extent (x, y) in metres and its cell size in metres.
    pub fn map_geometry(&self) -> ([f64; 2], f64) {
        let arena = self.env.episode().arena();
        (arena.extent_m(), arena.map.cell_size_m)
    }

    /// Simulator time in seconds.
    pub fn time_s(&self) -> f64 {
        self.env.episode().time_s()
    }

    fn n_agents(&self) -> usize {
        self.shared.n_agents()
    }

    /// The observations of the agents a caller acts for, concatenated, into `out`
    /// (n_agents × obs_len).
    pub fn observe(&self, out: &mut [f32]) {
        // TrainEnv::observe fills as many agents as `out` holds, in agent order: the
        // scripted criminal's observation (last) is not computed.
        let len = self.shared.setup.obs_len();
        self.env.observe(&mut out[..self.n_agents() * len]);
    }

    /// The state for centralised critics: every agent's observation, the criminal's last
    /// (n_police + 1) × obs_len.
    pub fn state(&self, out: &mut [f32]) {
        self.env.observe(out);
    }

    /// Check `actions` (n_agents × 2, in agent order) before a step: the length, and a
    /// finite number everywhere (values outside [−1, 1] are clipped, as in training).
    pub fn check_actions(&self, actions: &[f32]) -> Result<()> {
        check_actions(&self.shared, actions, None)
    }

    /// Hold `actions` for one control period (the scripted criminal, when it does not
    /// learn, acts as in training). Refused after the episode's end.
    pub fn step(&mut self, actions: &[f32]) -> Result<Step> {
        if self.ended() {
            return Err(Error::request(format!(
                "step: the episode has ended ({}); reset first",
                outcome_name(self.status())
            )));
        }
        self.check_actions(actions)?;
        Ok(self.step_unchecked(actions))
    }

    /// [`MultiEnv::step`] on actions already checked, on a running episode.
    fn step_unchecked(&mut self, actions: &[f32]) -> Step {
        let n = self.n_agents();
        for (a, c) in self.actions.iter_mut().zip(actions.chunks_exact(2)) {
            *a = [
                f64::from(c[0].clamp(-1.0, 1.0)),
                f64::from(c[1].clamp(-1.0, 1.0)),
            ];
        }
        if !self.shared.learned_criminal {
            let last = self.actions.len() - 1;
            self.actions[last] = self.env.scripted_criminal_action();
        }
        let mut out = self.env.step(&self.actions);
        self.control_steps += 1;
        out.rewards.truncate(n);
        out.parts.truncate(n);
        Step {
            rewards: out.rewards,
            parts: out.parts,
            terminated: out.terminated,
            truncated: out.truncated,
        }
    }

    /// The map with every agent's trail (since the last reset, when recording) and
    /// position as an RGB picture: bytes row by row, width, height.
    pub fn render_rgb(&self) -> Result<(Vec<u8>, u32, u32)> {
        let ep = self.env.episode();
        let s = &self.shared;
        let trails: Vec<(String, String, Vec<[f64; 2]>)> = (0..s.ids.len())
            .map(|k| {
                let mut pts: Vec<[f64; 2]> = self
                    .env
                    .trajectory()
                    .map(|t| t.iter().map(|p| p[k]).collect())
                    .unwrap_or_default();
                if pts.last() != Some(&ep.agents()[k].pos) {
                    pts.push(ep.agents()[k].pos);
                }
                (s.ids[k].clone(), s.robots[k].clone(), pts)
            })
            .collect();
        let title = format!(
            "{}: seed {}, {:.1} s, {}",
            s.setup.arena.map.name,
            self.seed,
            ep.time_s(),
            outcome_name(ep.status())
        );
        map_rgb(&s.setup.arena.map, &s.setup.arena.db, &trails, &title)
            .map_err(|e| Error::request(format!("render: {e}")))
    }
}

/// Check one world's actions; `world` names it in a batch.
fn check_actions(s: &Shared, actions: &[f32], world: Option<usize>) -> Result<()> {
    let n = s.n_agents();
    let at = world.map_or(String::new(), |w| format!("world {w}, "));
    if actions.len() != n * 2 {
        return Err(Error::request(format!(
            "actions: {at}{} values, expected {} ({n} agents x 2)",
            actions.len(),
            n * 2
        )));
    }
    if let Some(k) = actions.iter().position(|x| !x.is_finite()) {
        return Err(Error::request(format!(
            "actions: {at}agent '{}' component {}: {} is not a finite number",
            s.ids[k / 2],
            k % 2,
            actions[k]
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::{Preset, PriorKind};

    fn request(criminal: CriminalKind) -> RunRequest {
        RunRequest {
            data_dir: Some(Path::new(env!("CARGO_MANIFEST_DIR")).join("data")),
            map: "risman_plaza".into(),
            fleet: "paper".into(),
            team: vec!["police1".into(), "police3".into()],
            area: None,
            episodes: 1,
            seed: 0,
            proficiency: true,
            prior: PriorKind::None,
            criminal,
            config: None,
            preset: Preset::Matd3,
            checkpoint_every: 1,
            keep_replay: false,
            position: None,
        }
    }

    #[test]
    fn a_world_is_the_training_env_and_refuses_bad_actions() {
        let t = EnvTemplate::from_request(&request(CriminalKind::Scripted)).unwrap();
        assert_eq!(t.agents(), ["police1", "police3"]);
        assert_eq!(t.robot_types(), ["firefly", "husky"]);
        let mut w = t.make(5);
        let mut env = t.shared.setup.env(t.action_repeat(), 5);
        let (mut a, mut b) = (vec![0f32; 2 * t.obs_len()], vec![0f32; 2 * t.obs_len()]);
        for k in 0..30 {
            let act = [0.3, -0.2 * k as f32 / 30.0, 1.0, 0.5];
            let s = w.step(&act).unwrap();
            let mut full = vec![[0.3, f64::from(act[1])], [1.0, 0.5], [0.0; 2]];
            full[2] = env.scripted_criminal_action();
            let e = env.step(&full);
            assert_eq!(s.rewards, e.rewards[..2]);
            w.observe(&mut a);
            env.observe(&mut b);
            assert_eq!(a, b);
        }
        let e = w.step(&[0.0, f32::NAN, 0.0, 0.0]).unwrap_err().to_string();
        assert!(e.contains("agent 'police1' component 1: NaN"), "{e}");
        let e = w.step(&[0.0; 3]).unwrap_err().to_string();
        assert!(e.contains("3 values, expected 4"), "{e}");
        while !w.ended() {
            w.step(&[0.0; 4]).unwrap();
        }
        let e = w.step(&[0.0; 4]).unwrap_err().to_string();
        assert!(e.contains("the episode has ended"), "{e}");
    }

    /// A policy's world plays, with the policy's actions, the episode `eval --policy`
    /// plays on the same seed (`rl::general::policy_episode`); a world without a policy
    /// refuses to give them, and a policy's world keeps its control period.
    #[test]
    fn a_policy_world_plays_the_policys_episodes() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let r = PolicyEnvRequest {
            data_dir: Some(data.clone()),
            policy: "generalist".into(),
            map: "student_center".into(),
            fleet: "paper".into(),
            team: vec!["police1".into(), "police2".into()],
        };
        let t = EnvTemplate::from_policy(&r).unwrap();
        assert_eq!(t.robot_types()[..2], ["firefly", "iris"]);
        let dd = crate::db::DataDir::resolve(Some(&data)).unwrap();
        let db = dd.database().unwrap();
        let file =
            crate::rl::general::load_policy(&dd.policy_path(Path::new("generalist")).unwrap(), &db)
                .unwrap();
        let cfg = file.info.config();
        let map = dd.map("student_center", &db).unwrap();
        let arena =
            crate::rl::general::map_arena(&db, map, &file.info.sim, cfg.action_repeat).unwrap();
        let team = t.shared.setup.team.clone();
        let tasks = crate::rl::general::TaskSet::new(vec![arena], vec![team.clone()]).unwrap();
        let task = crate::rl::general::Task { map: 0, team };
        for seed in [3, 11] {
            let want =
                crate::rl::general::policy_episode(&file.policy, &tasks, &task, &cfg, seed, false);
            let mut w = t.make(seed);
            while !w.ended() {
                let a = w.policy_actions().unwrap();
                w.step(&a).unwrap();
            }
            assert_eq!(w.status(), want.status, "seed {seed}");
            assert_eq!(w.env.episode().steps(), want.steps, "seed {seed}");
        }
        let plain = EnvTemplate::from_request(&request(CriminalKind::Scripted)).unwrap();
        let e = plain.make(0).policy_actions().unwrap_err().to_string();
        assert!(e.contains("no policy"), "{e}");
        let ar = t.action_repeat();
        assert!(t.clone().with_action_repeat(ar).is_ok());
        let e = t.with_action_repeat(ar + 1).err().unwrap().to_string();
        assert!(e.contains("trained at"), "{e}");
    }

    /// A step result of zeros: `worlds` worlds, the given lengths of observations,
    /// rewards and final observations.
    fn zeroed(worlds: usize, obs: usize, rewards: usize, final_obs: usize) -> VecStep {
        VecStep {
            obs: vec![0.0; obs],
            rewards: vec![0.0; rewards],
            terminated: vec![false; worlds],
            truncated: vec![false; worlds],
            final_obs: vec![0.0; final_obs],
            outcome: vec![0; worlds],
            episode_length: vec![0; worlds],
            episode_seed: vec![0; worlds],
        }
    }

    /// `b`'s vectors as the buffers `step_into` writes.
    fn buffers(b: &mut VecStep) -> StepBuffers<'_> {
        StepBuffers {
            obs: &mut b.obs,
            rewards: &mut b.rewards,
            terminated: &mut b.terminated,
            truncated: &mut b.truncated,
            final_obs: &mut b.final_obs,
            outcome: &mut b.outcome,
            episode_length: &mut b.episode_length,
            episode_seed: &mut b.episode_seed,
        }
    }

    /// Streams given per world: world w plays episode k of its own stream, so a world
    /// given world 2's default stream plays world 2's episodes; a wrong count refused.
    #[test]
    fn worlds_reset_on_streams_of_their_own() {
        let t = EnvTemplate::from_request(&request(CriminalKind::Scripted)).unwrap();
        let mut v = VecEnv::new(&t, 3, 9, 1).unwrap();
        let default = v.last().obs.clone();
        let s2 = episode_seed(9, 2);
        v.reset_streams(&[s2, episode_seed(9, 1), 77]).unwrap();
        let l = t.n_agents() * t.obs_len();
        let obs = v.last().obs.clone();
        assert_eq!(obs[..l], default[2 * l..]);
        assert_eq!(obs[l..2 * l], default[l..2 * l]);
        assert_ne!(obs[2 * l..], default[2 * l..]);
        // Episodes after the first follow the given stream.
        let zero = vec![0.0f32; 3 * t.n_agents() * 2];
        let mut seen = None;
        for _ in 0..2000 {
            let s = v.step(&zero).unwrap();
            if s.terminated[2] || s.truncated[2] {
                seen = Some(s.episode_seed[2]);
                break;
            }
        }
        assert_eq!(seen, Some(episode_seed(77, 0)));
        let e = v.reset_streams(&[1, 2]).unwrap_err().to_string();
        assert!(e.contains("2 seeds for 3 worlds"), "{e}");
        v.reset(9);
        assert_eq!(v.last().obs, default);
    }

    #[test]
    fn a_batch_is_the_same_at_any_thread_count_and_resets_worlds_that_end() {
        let t = EnvTemplate::from_request(&request(CriminalKind::Learned))
            .and_then(|t| t.with_action_repeat(2))
            .unwrap();
        assert_eq!(t.agents(), ["police1", "police3", "criminal"]);
        let mut one = VecEnv::new(&t, 5, 3, 1).unwrap();
        let mut two = VecEnv::new(&t, 5, 3, 2).unwrap();
        let mut into = VecEnv::new(&t, 5, 3, 2).unwrap();
        assert_eq!(one.last().obs, two.last().obs);
        let mut ended = [0u64; 5];
        for k in 0..400 {
            let act: Vec<f32> = (0..30)
                .map(|i| ((i * 7 + k * 3) % 11) as f32 / 5.0 - 1.0)
                .collect();
            let a = one.step(&act).unwrap().clone();
            assert_eq!(&a, two.step(&act).unwrap());
            // Into fresh zeroed buffers (as the binding's numpy arrays): the same values.
            let mut b = zeroed(5, a.obs.len(), a.rewards.len(), a.final_obs.len());
            into.step_into(&act, buffers(&mut b)).unwrap();
            assert_eq!(a, b, "step_into = step at control step {k}");
            for (w, count) in ended.iter_mut().enumerate() {
                if a.terminated[w] || a.truncated[w] {
                    assert_eq!(a.episode_seed[w], world_seed(3, w, *count));
                    *count += 1;
                    assert!(a.final_obs[w * 3 * t.obs_len()..][..3 * t.obs_len()]
                        .iter()
                        .any(|&x| x != 0.0));
                }
            }
        }
        assert!(
            ended.iter().all(|&e| e > 0),
            "criminals that run to a site end episodes"
        );
        assert!(VecEnv::new(&t, 0, 0, 1).is_err());
        let mut short = zeroed(5, 3, 15, 15 * t.obs_len());
        let e = into
            .step_into(&[0.0; 30], buffers(&mut short))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!(
                "obs: a buffer of 3 values, expected {}",
                15 * t.obs_len()
            )),
            "{e}"
        );
        let e = one.step(&[0.0; 29]).err().unwrap().to_string();
        assert!(
            e.contains("29 values, expected 30 (5 worlds x 3 agents x 2)"),
            "{e}"
        );
    }
}
