//! The training environment: a simulator episode seen at the control period, with the
//! Mix-RL reward (proficiency reward on or off) and the assignment prior's weights.

use std::sync::Arc;

use crate::db::RobotTypeId;
use crate::sim::{Arena, Episode, Reward, Status};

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

    /// The training reward of agent `i` (police first, the criminal last) for one step.
    pub fn compose(&self, i: usize, r: &Reward) -> f64 {
        let w = self.weights.get(i).copied().unwrap_or(1.0);
        w * r.objective + if self.proficiency { r.position } else { 0.0 }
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
}

/// A simulator episode stepped at the control period.
pub struct TrainEnv {
    arena: Arc<Arena>,
    team: Vec<RobotTypeId>,
    spec: RewardSpec,
    action_repeat: u32,
    episode: Episode,
    trajectory: Option<Vec<Vec<[f64; 2]>>>,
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
        Self {
            arena,
            team,
            spec,
            action_repeat,
            episode,
            trajectory: None,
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
        self.arena.obs_len(self.team.len())
    }

    /// Every agent's observation, concatenated, into `out` (n_agents × obs_len).
    pub fn observe(&self, out: &mut [f32]) {
        let len = self.obs_len();
        for (i, chunk) in out.chunks_mut(len).enumerate() {
            self.episode.observe_into(i, chunk);
        }
    }

    /// Hold `actions` for one control period (`action_repeat` simulator steps, fewer if
    /// the episode ends).
    pub fn step(&mut self, actions: &[[f64; 2]]) -> ControlStep {
        let mut rewards = vec![0.0; self.n_agents()];
        for _ in 0..self.action_repeat {
            if self.episode.status() != Status::Running {
                break;
            }
            let r = self.episode.step(actions);
            for (i, x) in r.iter().enumerate() {
                rewards[i] += self.spec.compose(i, x);
            }
            self.snapshot();
        }
        let s = self.episode.status();
        ControlStep {
            rewards,
            terminated: s.terminated(),
            truncated: s == Status::Truncated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proficiency_switch_and_prior_weights() {
        let r = Reward {
            objective: -2.0,
            position: 0.3,
            velocity_term: 1.0,
            observation_term: 1.0,
        };
        let off = RewardSpec::plain(2, false);
        let on = RewardSpec::plain(2, true);
        assert_eq!(off.compose(0, &r), -2.0);
        assert_eq!(on.compose(0, &r), -2.0 + 0.3);
        let prior = RewardSpec::with_prior(&[true, false], 0.5, true);
        assert_eq!(prior.compose(0, &r), -2.0 + 0.3);
        assert_eq!(prior.compose(1, &r), -1.0 + 0.3);
        // The criminal (index 2) keeps weight 1.
        assert_eq!(prior.compose(2, &r), -2.0 + 0.3);
    }

    #[test]
    fn control_step_holds_the_action_for_the_repeat() {
        let data = crate::db::DataDir::resolve(Some(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data"),
        ))
        .unwrap();
        let db = data.database().unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let team = vec![db.robot_by_name("iris").unwrap()];
        let arena = Arena::new(db, map, crate::sim::SimConfig::default());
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
