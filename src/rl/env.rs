//! The training environment: a simulator episode seen at the control period, with the
//! Mix-RL reward (proficiency reward on or off) and the assignment prior's weights.

#![forbid(unsafe_code)]

use std::sync::Arc;

use super::learn::{ActionMode, LearnConfig, Shaping};
use crate::db::{FaultSwitch, RobotTypeId};
use crate::sim::{
    criminal, criminal_velocity, steer, Arena, Episode, ObsField, Police, Reward, Status,
    POS_SCALE_M, VEL_SCALE,
};

/// Scale of a sighting's age in observations, seconds.
const AGE_SCALE_S: f64 = 10.0;
/// Scale of the close-range copy of a sighting's relative position, metres (clipped to
/// ±1): the last metres before a capture, which / 50 m leaves at a few hundredths.
const NEAR_SCALE_M: f64 = 5.0;

/// How rewards are composed.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardSpec {
    /// Add the proficiency reward R_position (Mix-RL); off is plain MADDPG.
    pub proficiency: bool,
    /// Weight of each police robot's engagement (objective) reward: 1 for robots in the
    /// assignment prior's team, lower for the others; all 1 without a prior.
    pub weights: Vec<f64>,
}

impl RewardSpec {
    /// No prior: every weight 1.
    pub fn plain(n_police: usize, proficiency: bool) -> Self {
        Self {
            proficiency,
            weights: vec![1.0; n_police],
        }
    }

    /// With a prior: `chosen[i]` says whether police robot i is in the optimizer's team.
    pub fn with_prior(chosen: &[bool], other_weight: f64, proficiency: bool) -> Self {
        Self {
            proficiency,
            weights: chosen
                .iter()
                .map(|&c| if c { 1.0 } else { other_weight })
                .collect(),
        }
    }

    /// The per-simulator-step part of agent `i`'s reward (police first, the criminal
    /// last) under `learn`: in the paper forms w_i·objective + R_position (when on); a
    /// potential form leaves its term to [`RewardSpec::potential`] (only the objective's
    /// terminal part is paid per step).
    pub fn per_step(&self, learn: &LearnConfig, i: usize, r: &Reward) -> f64 {
        let [objective, position] = self.per_step_parts(learn, i, r);
        objective + position
    }

    /// [`RewardSpec::per_step`] in its two parts: the weighted objective and R_position.
    pub fn per_step_parts(&self, learn: &LearnConfig, i: usize, r: &Reward) -> [f64; 2] {
        let w = self.weights.get(i).copied().unwrap_or(1.0);
        let objective = match learn.objective {
            Shaping::Paper => r.objective,
            Shaping::Potential => r.terminal,
        };
        let position = match (self.proficiency, learn.position) {
            (true, Shaping::Paper) => r.position,
            _ => 0.0,
        };
        [w * objective, position]
    }

    /// Agent `i`'s potential Φ in a state whose raw terms are `terms` (every agent's),
    /// with `quorum` police needed; 0 for the terms in paper form.
    pub fn potential(
        &self,
        learn: &LearnConfig,
        weights: (f64, f64),
        quorum: usize,
        i: usize,
        terms: &[Reward],
    ) -> f64 {
        let w = self.weights.get(i).copied().unwrap_or(1.0);
        let n_police = terms.len() - 1;
        let mut phi = 0.0;
        if learn.objective == Shaping::Potential {
            phi += if i == n_police {
                -learn.own_weight * terms[i].distance_m
            } else {
                let mut d: Vec<f64> = terms[..n_police].iter().map(|r| r.distance_m).collect();
                d.sort_by(f64::total_cmp);
                let dq = d.get(quorum.max(1) - 1).copied().unwrap_or(0.0);
                -w * (learn.own_weight * terms[i].distance_m + learn.quorum_weight * dq)
            };
        }
        if self.proficiency && learn.position == Shaping::Potential && i < n_police {
            phi += weights.0 * terms[i].velocity_term + weights.1 * terms[i].observation_term;
        }
        phi
    }
}

/// What one control step gives.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlStep {
    /// Training reward per agent, summed over the simulator steps of the control period.
    pub rewards: Vec<f64>,
    /// Captured or site reached (no bootstrap).
    pub terminated: bool,
    /// Step limit reached (bootstrap).
    pub truncated: bool,
    /// Each agent's reward by part, summed over the period: the weighted objective paid
    /// per step, R_position paid per step, and the potential-form shaping γΦ(s′) − Φ(s)
    /// (0 without potential forms). `rewards` is their sum up to rounding.
    pub parts: Vec<[f64; 3]>,
}

/// A simulator episode stepped at the control period.
pub struct TrainEnv {
    arena: Arc<Arena>,
    team: Vec<RobotTypeId>,
    spec: RewardSpec,
    action_repeat: u32,
    episode: Episode,
    trajectory: Option<Vec<Vec<[f64; 2]>>>,
    learn: LearnConfig,
    /// Discount per control step (for potential-form shaping).
    discount: f64,
    /// Potential of every agent in the current state.
    phi: Vec<f64>,
    /// The team's last sighting of the criminal: position, velocity, simulator step.
    last_seen: Option<([f64; 2], [f64; 2], u32)>,
    /// Faults of every episode in place of the arena's ([`TrainEnv::with_faults`]).
    faults: Option<Vec<FaultSwitch>>,
}

impl TrainEnv {
    /// A new environment for `team` on `arena`, first episode from `seed`.
    pub fn new(
        arena: Arc<Arena>,
        team: Vec<RobotTypeId>,
        spec: RewardSpec,
        action_repeat: u32,
        seed: u64,
    ) -> Self {
        assert!(action_repeat >= 1, "action_repeat must be at least 1");
        assert_eq!(
            spec.weights.len(),
            team.len(),
            "one weight per police robot"
        );
        let episode = Episode::new(arena.clone(), &team, seed);
        let mut env = Self {
            arena,
            team,
            spec,
            action_repeat,
            episode,
            trajectory: None,
            learn: LearnConfig::default(),
            discount: 0.95,
            phi: Vec::new(),
            last_seen: None,
            faults: None,
        };
        env.start();
        env
    }

    /// Faults that strike in this environment's episodes in place of the arena's (a
    /// generalist's per-episode draw), from the current episode on.
    pub fn with_faults(mut self, faults: Vec<FaultSwitch>) -> Self {
        self.episode.set_faults(faults.clone());
        self.faults = Some(faults);
        self
    }

    /// Use `learn`'s reward forms, action meaning and observations, with the learner's
    /// discount per control step `discount`; takes effect from the next reset.
    pub fn with_learn(mut self, learn: LearnConfig, discount: f64) -> Self {
        self.learn = learn;
        self.discount = discount;
        self.start();
        self
    }

    fn potentials(&self) -> Vec<f64> {
        let terms = self.episode.terms();
        let cfg = &self.arena.config;
        (0..self.n_agents())
            .map(|i| {
                self.spec.potential(
                    &self.learn,
                    (cfg.position_beta, cfg.position_gamma),
                    cfg.quorum as usize,
                    i,
                    &terms,
                )
            })
            .collect()
    }

    fn start(&mut self) {
        self.last_seen = None;
        self.note_sighting();
        self.phi = self.potentials();
    }

    fn note_sighting(&mut self) {
        let ep = &self.episode;
        let t = ep.target();
        if (0..t).any(|i| ep.sees(i, t)) {
            let c = &ep.agents()[t];
            self.last_seen = Some((c.pos, c.vel, ep.steps()));
        }
    }

    /// Record every agent's position at every simulator step from the next reset on.
    pub fn record_trajectories(&mut self, on: bool) {
        self.trajectory = on.then(Vec::new);
    }

    /// Positions per simulator step since the last reset (including the start), when
    /// recording.
    pub fn trajectory(&self) -> Option<&[Vec<[f64; 2]>]> {
        self.trajectory.as_deref()
    }

    fn snapshot(&mut self) {
        if let Some(t) = self.trajectory.as_mut() {
            t.push(self.episode.agents().iter().map(|a| a.pos).collect());
        }
    }

    /// Start a new episode from `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.episode = Episode::new(self.arena.clone(), &self.team, seed);
        if let Some(f) = &self.faults {
            self.episode.set_faults(f.clone());
        }
        self.start();
        if let Some(t) = self.trajectory.as_mut() {
            t.clear();
        }
        self.snapshot();
    }

    /// The current episode.
    pub fn episode(&self) -> &Episode {
        &self.episode
    }

    /// Number of agents (police and the criminal).
    pub fn n_agents(&self) -> usize {
        self.team.len() + 1
    }

    /// Length of one agent's observation.
    pub fn obs_len(&self) -> usize {
        self.arena.obs_len(self.team.len()) + self.learn.extra_obs()
    }

    /// The layout of agent `i`'s observation ([`TrainEnv::obs_len`] values): the
    /// simulator's fields, then with shared sightings the team's last sighting (police;
    /// zeros for the criminal).
    pub fn obs_layout(&self, i: usize) -> Vec<ObsField> {
        let n = self.team.len();
        let mut f = self.arena.obs_layout(n, i == n);
        if self.learn.share_sightings {
            let b = self.arena.obs_bounds();
            let cfg = &self.arena.config;
            let age = f64::from(cfg.max_steps) * cfg.dt_s / AGE_SCALE_S;
            let mut at = self.arena.obs_len(n);
            let mut put = |name: &str, len: usize, unit: String, (low, high): (f64, f64)| {
                f.push(ObsField {
                    name: name.into(),
                    start: at,
                    len,
                    unit,
                    low,
                    high,
                });
                at += len;
            };
            let of = "of the team's last sighting of the criminal";
            let known = "1 once the team has seen the criminal (0 for the criminal; the next 7 are 0 until then)";
            put("sighting.known", 1, known.to_string(), (0.0, 1.0));
            let pos = format!("position {of} minus the robot's, m / {POS_SCALE_M}");
            put("sighting.rel_pos", 2, pos, (-b.rel_pos, b.rel_pos));
            let vel = format!("velocity {of}, m/s / {VEL_SCALE}");
            put("sighting.vel", 2, vel, (-b.vel, b.vel));
            put(
                "sighting.age",
                1,
                format!("age {of}, s / {AGE_SCALE_S}"),
                (0.0, age),
            );
            let near =
                format!("position {of} minus the robot's, m / {NEAR_SCALE_M}, clipped to ±1");
            put("sighting.near_rel_pos", 2, near, (-1.0, 1.0));
        }
        f
    }

    /// Every agent's observation, concatenated, into `out` (n_agents × obs_len; a shorter
    /// `out` gets the first agents' only): the simulator's, then with shared sightings (police only; zeros for the criminal) the
    /// team's last sighting: known flag, relative position / 50 m, velocity / 10 m/s, age
    /// / 10 s, relative position / 5 m clipped to ±1.
    pub fn observe(&self, out: &mut [f32]) {
        let len = self.obs_len();
        let base = self.arena.obs_len(self.team.len());
        let t = self.episode.target();
        for (i, chunk) in out.chunks_mut(len).enumerate() {
            self.episode.observe_into(i, &mut chunk[..base]);
            if self.learn.share_sightings {
                let extra = &mut chunk[base..];
                extra.fill(0.0);
                if let (true, Some((p, v, at))) = (i < t, self.last_seen) {
                    let a = &self.episode.agents()[i];
                    let age = f64::from(self.episode.steps() - at) * self.arena.config.dt_s;
                    let vals = [
                        1.0,
                        (p[0] - a.pos[0]) / POS_SCALE_M,
                        (p[1] - a.pos[1]) / POS_SCALE_M,
                        v[0] / VEL_SCALE,
                        v[1] / VEL_SCALE,
                        age / AGE_SCALE_S,
                        ((p[0] - a.pos[0]) / NEAR_SCALE_M).clamp(-1.0, 1.0),
                        ((p[1] - a.pos[1]) / NEAR_SCALE_M).clamp(-1.0, 1.0),
                    ];
                    for (x, y) in extra.iter_mut().zip(vals) {
                        *x = y as f32;
                    }
                }
            }
        }
    }

    /// The scripted criminal's action now, in the learner's action space (an acceleration
    /// command, or its wanted velocity over v_max).
    pub fn scripted_criminal_action(&self) -> [f64; 2] {
        match self.learn.action {
            ActionMode::Acceleration => criminal(&self.episode),
            ActionMode::Velocity => {
                let c = &self.episode.agents()[self.episode.target()];
                let vmax = self.arena.capability_at(c.robot, c.pos).v_max;
                let v = criminal_velocity(&self.episode);
                if vmax > 0.0 {
                    [v[0] / vmax, v[1] / vmax]
                } else {
                    [0.0; 2]
                }
            }
        }
    }

    /// The scripted police's actions now (one per police robot), in the learner's action
    /// space: for demonstrations.
    pub fn scripted_police_actions(&self, police: &mut Police) -> Vec<[f64; 2]> {
        let want = police.wanted_velocities(&self.episode);
        want.iter()
            .enumerate()
            .map(|(i, v)| match self.learn.action {
                ActionMode::Acceleration => steer(&self.episode, i, *v),
                ActionMode::Velocity => {
                    let a = &self.episode.agents()[i];
                    let vmax = self.arena.capability_at(a.robot, a.pos).v_max;
                    if vmax > 0.0 {
                        [v[0] / vmax, v[1] / vmax]
                    } else {
                        [0.0; 2]
                    }
                }
            })
            .collect()
    }

    /// The simulator's acceleration commands for velocity actions `actions`, into `out`.
    fn velocity_commands(&self, actions: &[[f64; 2]], out: &mut Vec<[f64; 2]>) {
        out.clear();
        out.extend(actions.iter().enumerate().map(|(i, a)| {
            let ag = &self.episode.agents()[i];
            let vmax = self.arena.capability_at(ag.robot, ag.pos).v_max;
            let a = a.map(|x| {
                if x.is_finite() {
                    x.clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            });
            let n = (a[0] * a[0] + a[1] * a[1]).sqrt().max(1.0);
            steer(&self.episode, i, [a[0] / n * vmax, a[1] / n * vmax])
        }));
    }

    /// Hold `actions` for one control period (`action_repeat` simulator steps, fewer if
    /// the episode ends). An action mode other than acceleration is applied anew at every
    /// simulator step; potential-form shaping is paid once per control period.
    pub fn step(&mut self, actions: &[[f64; 2]]) -> ControlStep {
        let mut rewards = vec![0.0; self.n_agents()];
        let mut parts = vec![[0.0; 3]; self.n_agents()];
        let shaped =
            self.learn.objective == Shaping::Potential || self.learn.position == Shaping::Potential;
        let mut cmd = Vec::new();
        for _ in 0..self.action_repeat {
            if self.episode.status() != Status::Running {
                break;
            }
            let r = match self.learn.action {
                // Acceleration commands go to the simulator as they are (no copy per step).
                ActionMode::Acceleration => self.episode.step(actions),
                ActionMode::Velocity => {
                    self.velocity_commands(actions, &mut cmd);
                    self.episode.step(&cmd)
                }
            };
            for (i, x) in r.iter().enumerate() {
                let [o, p] = self.spec.per_step_parts(&self.learn, i, x);
                rewards[i] += o + p;
                parts[i][0] += o;
                parts[i][1] += p;
            }
            self.note_sighting();
            self.snapshot();
        }
        let s = self.episode.status();
        if shaped {
            let next = if s.terminated() {
                vec![0.0; self.n_agents()]
            } else {
                self.potentials()
            };
            for (i, r) in rewards.iter_mut().enumerate() {
                let f = self.discount * next[i] - self.phi[i];
                *r += f;
                parts[i][2] = f;
            }
            self.phi = next;
        }
        ControlStep {
            rewards,
            terminated: s.terminated(),
            truncated: s == Status::Truncated,
            parts,
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The plaza's arena and a team of the named robot types.
    fn plaza(types: &[&str]) -> (Arc<Arena>, Vec<RobotTypeId>) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let data = crate::db::DataDir::resolve(Some(&root)).unwrap();
        let db = data.database().unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let team = types.iter().map(|t| db.robot_by_name(t).unwrap()).collect();
        (
            Arena::new(db, map, crate::sim::SimConfig::default()).unwrap(),
            team,
        )
    }

    #[test]
    fn proficiency_switch_and_prior_weights() {
        let r = Reward {
            objective: -2.0,
            position: 0.3,
            velocity_term: 1.0,
            observation_term: 1.0,
            terminal: 0.0,
            distance_m: 200.0,
        };
        let l = LearnConfig::default();
        let off = RewardSpec::plain(2, false);
        let on = RewardSpec::plain(2, true);
        assert_eq!(off.per_step(&l, 0, &r), -2.0);
        assert_eq!(on.per_step(&l, 0, &r), -2.0 + 0.3);
        let prior = RewardSpec::with_prior(&[true, false], 0.5, true);
        assert_eq!(prior.per_step(&l, 0, &r), -2.0 + 0.3);
        assert_eq!(prior.per_step(&l, 1, &r), -1.0 + 0.3);
        // The criminal (index 2) keeps weight 1.
        assert_eq!(prior.per_step(&l, 2, &r), -2.0 + 0.3);
        // Potential form: only the terminal part is paid per step.
        let pot = LearnConfig {
            objective: Shaping::Potential,
            position: Shaping::Potential,
            ..LearnConfig::default()
        };
        let r = Reward {
            terminal: 10.0,
            ..r
        };
        assert_eq!(prior.per_step(&pot, 1, &r), 5.0);
    }

    fn terms(d: [f64; 3], seen: [bool; 2]) -> Vec<Reward> {
        let mut v: Vec<Reward> = (0..2)
            .map(|i| Reward {
                distance_m: d[i],
                velocity_term: 0.5,
                observation_term: if seen[i] { 1.0 } else { 0.0 },
                ..Reward::default()
            })
            .collect();
        v.push(Reward {
            distance_m: d[2],
            ..Reward::default()
        });
        v
    }

    #[test]
    fn potential_position_pays_the_same_on_paths_between_the_same_states() {
        // Two paths of four control steps from state A to state B: one keeps the target in
        // sight (shadowing), the other does not. The paper form pays for every step seen;
        // the potential form's discounted total is γ⁴Φ(B) − Φ(A) on both.
        let spec = RewardSpec::plain(2, true);
        let w = (0.1, 0.1);
        let g = 0.99;
        let a = terms([20.0, 30.0, 40.0], [false, false]);
        let b = terms([10.0, 12.0, 35.0], [true, false]);
        let shadow = [
            a.clone(),
            terms([15.0, 30.0, 39.0], [true, false]),
            terms([15.0, 25.0, 38.0], [true, true]),
            terms([12.0, 20.0, 37.0], [true, true]),
            b.clone(),
        ];
        let hidden = [
            a.clone(),
            terms([25.0, 35.0, 39.0], [false, false]),
            terms([22.0, 30.0, 38.0], [false, false]),
            terms([11.0, 14.0, 36.0], [false, false]),
            b.clone(),
        ];
        let total = |path: &[Vec<Reward>], learn: &LearnConfig| -> f64 {
            let mut sum = 0.0;
            for t in 0..path.len() - 1 {
                let phi = |s: &[Reward]| spec.potential(learn, w, 2, 0, s);
                let step = spec.per_step(learn, 0, &path[t + 1][0]);
                let paper_pos = if learn.position == Shaping::Paper {
                    w.0 * path[t + 1][0].velocity_term + w.1 * path[t + 1][0].observation_term
                } else {
                    0.0
                };
                let f = g * phi(&path[t + 1]) - phi(&path[t]);
                sum += g.powi(t as i32) * (step + paper_pos + f);
            }
            sum
        };
        let pot = LearnConfig {
            objective: Shaping::Potential,
            position: Shaping::Potential,
            ..LearnConfig::default()
        };
        let (x, y) = (total(&shadow, &pot), total(&hidden, &pot));
        assert!((x - y).abs() < 1e-12, "potential form: {x} vs {y}");
        let phi = |s: &[Reward]| spec.potential(&pot, w, 2, 0, s);
        assert!((x - (g.powi(4) * phi(&b) - phi(&a))).abs() < 1e-12);
        // Φ of police 0: −(0.05·d_0 + 0.1·d_(2)) + 0.1·0.5 + 0.1·seen.
        assert!((phi(&a) - (-(0.05 * 20.0 + 0.1 * 30.0) + 0.05)).abs() < 1e-12);
        let paper = LearnConfig {
            objective: Shaping::Potential,
            ..LearnConfig::default()
        };
        let (x, y) = (total(&shadow, &paper), total(&hidden, &paper));
        assert!(x > y + 0.25, "paper form pays for shadowing: {x} vs {y}");
    }

    #[test]
    fn potential_shaping_in_the_env_telescopes_to_the_end_states() {
        let (arena, team) = plaza(&["iris", "firefly"]);
        let learn = LearnConfig {
            objective: Shaping::Potential,
            position: Shaping::Potential,
            action: ActionMode::Velocity,
            share_sightings: true,
            ..LearnConfig::default()
        };
        let g = 0.99;
        let mut env =
            TrainEnv::new(arena, team, RewardSpec::plain(2, true), 5, 7).with_learn(learn, g);
        env.reset(7);
        let phi0 = env.phi.clone();
        let mut disc = [0.0; 3];
        let mut k = 0;
        loop {
            let c = env.step(&[[1.0, 0.0], [0.0, -1.0], env.scripted_criminal_action()]);
            for (d, r) in disc.iter_mut().zip(&c.rewards) {
                *d += g.powi(k) * r;
            }
            k += 1;
            if c.terminated || c.truncated {
                assert!(c.terminated, "the lone chase ends at a site");
                break;
            }
        }
        // Terminal: Φ = 0, so the discounted sum is −Φ(s₀) plus the discounted terminal
        // bonus (−10 for the police, +10 for the criminal at a site).
        let bonus = g.powi(k - 1) * 10.0;
        for i in 0..2 {
            assert!((disc[i] - (-phi0[i] - bonus)).abs() < 1e-9, "police {i}");
        }
        assert!((disc[2] - (-phi0[2] + bonus)).abs() < 1e-9, "criminal");
        let mut obs = vec![0.0; 3 * env.obs_len()];
        env.observe(&mut obs);
        assert_eq!(
            env.obs_len(),
            env.arena.obs_len(2) + super::super::learn::SIGHTING_OBS
        );
    }

    /// The layout covers the observation field after field, and its named fields hold
    /// what they say: the own position, the speed cap, the terrain one-hot, a seen agent.
    #[test]
    fn the_observation_layout_names_every_value() {
        let (arena, team) = plaza(&["iris", "husky"]);
        let learn = LearnConfig {
            share_sightings: true,
            ..LearnConfig::default()
        };
        let env = TrainEnv::new(arena.clone(), team, RewardSpec::plain(2, true), 5, 3)
            .with_learn(learn, 0.99);
        let mut obs = vec![0.0; env.n_agents() * env.obs_len()];
        env.observe(&mut obs);
        for i in 0..env.n_agents() {
            let layout = env.obs_layout(i);
            let mut at = 0;
            for f in &layout {
                assert_eq!(f.start, at, "{}", f.name);
                at += f.len;
            }
            assert_eq!(at, env.obs_len());
            let o = &obs[i * env.obs_len()..][..env.obs_len()];
            let field = |name: &str| {
                let f = layout
                    .iter()
                    .find(|f| f.name == name)
                    .unwrap_or_else(|| panic!("{name}"));
                &o[f.start..f.start + f.len]
            };
            let a = &env.episode().agents()[i];
            let ext = arena.extent_m();
            assert!((f64::from(field("own.pos")[0]) * ext[0] - a.pos[0]).abs() < 1e-3);
            let cap = arena.capability_at(a.robot, a.pos);
            assert!((f64::from(field("own.v_max")[0]) * 10.0 - cap.v_max).abs() < 1e-5);
            assert_eq!(field("own.terrain").iter().sum::<f32>(), 1.0);
            for f in &layout {
                assert!(
                    f.low <= f.high && f.low.is_finite() && f.high.is_finite(),
                    "{}",
                    f.name
                );
            }
        }
        // Every value of a whole episode lies within its field's bounds.
        let mut env = env;
        let mut steps = 0;
        loop {
            let mut o = vec![0.0; env.n_agents() * env.obs_len()];
            env.observe(&mut o);
            for (i, chunk) in o.chunks(env.obs_len()).enumerate() {
                for f in env.obs_layout(i) {
                    for &x in &chunk[f.start..f.start + f.len] {
                        let x = f64::from(x);
                        let inside = x >= f.low - 1e-6 && x <= f.high + 1e-6;
                        assert!(inside, "{} = {x} at step {steps}", f.name);
                    }
                }
            }
            let a = crate::sim::criminal(env.episode());
            let c = env.step(&[[1.0, 0.3], [-0.5, 1.0], a]);
            steps += 1;
            if c.terminated || c.truncated {
                break;
            }
        }
        let names: Vec<String> = env.obs_layout(0).into_iter().map(|f| f.name).collect();
        assert!(
            names.contains(&"criminal.seen".to_string())
                && names.contains(&"teammate_1.rel_pos".to_string())
        );
        assert!(names.contains(&"sighting.age".to_string()));
        let crim: Vec<String> = env.obs_layout(2).into_iter().map(|f| f.name).collect();
        assert!(
            crim.contains(&"police_2.rel_vel".to_string())
                && !crim.contains(&"criminal.seen".to_string())
        );
    }

    #[test]
    fn control_step_holds_the_action_for_the_repeat() {
        let (arena, team) = plaza(&["iris"]);
        let mut env = TrainEnv::new(arena, team, RewardSpec::plain(1, true), 5, 3);
        let c = env.step(&[[1.0, 0.0], [0.0, 0.0]]);
        assert_eq!(env.episode().steps(), 5);
        assert!(!c.terminated && !c.truncated);
        let mut obs = vec![0.0; env.n_agents() * env.obs_len()];
        env.observe(&mut obs);
        assert!(obs.iter().all(|x| x.is_finite()));
        // Run to the end with the scripted criminal: the lone iris cannot capture (q = 2),
        // so the criminal gets to a site.
        let mut last = c;
        while !(last.terminated || last.truncated) {
            let a = crate::sim::criminal(env.episode());
            last = env.step(&[[0.0, 0.0], a]);
        }
        assert!(last.terminated);
        assert_eq!(env.episode().status(), Status::SiteReached);
    }
}
