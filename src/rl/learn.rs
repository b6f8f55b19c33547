//! The `[learn]` section of a run: how the learner sees and is paid for the simulator's
//! raw terms (reward forms, action parameterisation, shared sightings, exploration
//! schedule, curriculum). Every default is the paper preset's, so a `config.toml`
//! written before this section existed rebuilds the same run.

#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

/// How a shaping term is paid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Shaping {
    /// Per simulator step, exactly as the paper writes it (the objective's −scale × distance
    /// every step; R_position = β·Velocity + γ·Observation every step).
    #[default]
    Paper,
    /// As a potential Φ paid as F = γΦ(s′) − Φ(s) per control step (Ng, Harada & Russell
    /// 1999), Φ = 0 at terminal states: it cannot change the optimal policy and pays
    /// nothing for a loop (no reward for shadowing).
    Potential,
}

/// What an action means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// An acceleration command in [−1, 1]² scaled by the robot's caps (the paper's).
    #[default]
    Acceleration,
    /// A velocity command in [−1, 1]² × v_max on the current terrain, tracked each
    /// simulator step by the scripted policies' own controller (`sim::steer`).
    Velocity,
}

/// The `[learn]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnConfig {
    /// Form of the distance part of the objective reward. `paper` (default): the simulator's
    /// −distance_scale × distance every step; `potential`: Φ_i = −(own_weight·d_i +
    /// quorum_weight·d_(q)) with d_(q) the q-th smallest police distance to the criminal
    /// (for the criminal Φ = −own_weight × its distance to the nearest site).
    pub objective: Shaping,
    /// Form of R_position (Mix-RL only). `paper` (default) or `potential`
    /// (Φ = sim.position_beta·Velocity + sim.position_gamma·Observation).
    pub position: Shaping,
    /// Potential objective: weight per metre of the robot's own distance. Default 0.05.
    pub own_weight: f64,
    /// Potential objective: weight per metre of the q-th nearest police distance (the one
    /// a capture needs closed). Default 0.1.
    pub quorum_weight: f64,
    /// What an action means. Default `acceleration`.
    pub action: ActionMode,
    /// Police observations carry the team's last sighting of the criminal (relative
    /// position at two scales, velocity, age), as the scripted police use. Default false.
    pub share_sightings: bool,
    /// The centralised critics see the full state whatever the actors see: with a scripted
    /// criminal (no criminal actor) its own observation (position, velocity, terrain,
    /// what it sees) joins every critic's input. With a learned criminal its observation
    /// is there already (every observation starts with the robot's absolute position and
    /// velocity), so this changes nothing. Default false.
    pub critic_state: bool,
    /// Exploration noise at the end of the schedule (linear from `maddpg.noise_std` over
    /// `noise_decay_episodes`). Default 0.1 (with `noise_decay_episodes` 0: constant).
    pub noise_final: f64,
    /// Episodes over which the noise falls to `noise_final`; 0: no schedule. Default 0.
    pub noise_decay_episodes: u64,
    /// Demonstrations: the first this many episodes the scripted police act (their
    /// actions, with the exploration noise, go into the replay as the police's) while
    /// the networks learn from the replay as usual. Default 0.
    pub demo_episodes: u64,
    /// Curriculum, with a learned criminal: the first this many episodes the criminal is
    /// the scripted one (its actions go into the replay as the criminal's); then
    /// co-training. Default 0.
    pub scripted_criminal_episodes: u64,
    /// With a learned criminal, after the scripted phase: every this many episodes
    /// (episode index divisible by it) the scripted criminal acts instead, so the police
    /// keep meeting both opponents; 0: never. Default 0.
    pub scripted_criminal_every: u64,
    /// Who demonstrates in `demo_episodes`: `chase` (default; the chasing scripted
    /// police) or `intercept` (the interceptor). Written only when not the default, so
    /// older runs' files are unchanged.
    #[serde(skip_serializing_if = "Demonstrator::is_chase")]
    pub demonstrator: Demonstrator,
}

/// The scripted police whose actions the demonstrations show.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Demonstrator {
    /// The chasing police.
    #[default]
    Chase,
    /// The interceptor.
    Intercept,
}

impl Demonstrator {
    fn is_chase(&self) -> bool {
        *self == Demonstrator::Chase
    }

    /// A fresh team of these police for one episode.
    pub fn police(self) -> crate::sim::Police {
        crate::sim::Police::new(match self {
            Demonstrator::Chase => crate::sim::PoliceScript::Chase,
            Demonstrator::Intercept => crate::sim::PoliceScript::Intercept,
        })
    }
}

impl Default for LearnConfig {
    fn default() -> Self {
        Self {
            objective: Shaping::Paper,
            position: Shaping::Paper,
            own_weight: 0.05,
            quorum_weight: 0.1,
            action: ActionMode::Acceleration,
            share_sightings: false,
            critic_state: false,
            noise_final: 0.1,
            noise_decay_episodes: 0,
            demo_episodes: 0,
            scripted_criminal_episodes: 0,
            scripted_criminal_every: 0,
            demonstrator: Demonstrator::Chase,
        }
    }
}

/// Extra observation values per agent when sightings are shared.
pub const SIGHTING_OBS: usize = 8;

impl LearnConfig {
    /// Observation length added to the simulator's.
    pub fn extra_obs(&self) -> usize {
        if self.share_sightings {
            SIGHTING_OBS
        } else {
            0
        }
    }

    /// The exploration noise's standard deviation in episode `episode`.
    pub fn noise_at(&self, start: f64, episode: u64) -> f64 {
        if self.noise_decay_episodes == 0 {
            return start;
        }
        let f = (episode as f64 / self.noise_decay_episodes as f64).min(1.0);
        start + (self.noise_final - start) * f
    }

    /// The curriculum phase of `episode`: `demo` (scripted police demonstrate),
    /// `scripted` (police against the scripted criminal) or `main`. Demonstrations
    /// always face the scripted criminal.
    pub fn phase(&self, episode: u64) -> &'static str {
        if episode < self.demo_episodes {
            "demo"
        } else if episode < self.scripted_criminal_episodes
            || (self.scripted_criminal_every > 0
                && episode.is_multiple_of(self.scripted_criminal_every))
        {
            "scripted"
        } else {
            "main"
        }
    }

    /// Check every value's range; on failure the key and the problem.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (k, v) in [
            ("own_weight", self.own_weight),
            ("quorum_weight", self.quorum_weight),
            ("noise_final", self.noise_final),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((k, format!("{v} must be finite and at least 0")));
            }
        }
        // As the [sim] reward weights: a larger one makes the shaping overflow to
        // infinity and the rewards NaN (a map is at most 4.1e7 m across).
        for (k, v) in [
            ("own_weight", self.own_weight),
            ("quorum_weight", self.quorum_weight),
        ] {
            if v > MAX_SHAPING_WEIGHT {
                return Err((
                    k,
                    format!("{v:e} is above the limit {MAX_SHAPING_WEIGHT:e}"),
                ));
            }
        }
        Ok(())
    }
}

/// Largest `own_weight` / `quorum_weight` (the [sim] reward weights' limit).
pub const MAX_SHAPING_WEIGHT: f64 = 1e6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_schedule_is_linear_then_flat() {
        let c = LearnConfig {
            noise_final: 0.1,
            noise_decay_episodes: 100,
            ..LearnConfig::default()
        };
        assert_eq!(c.noise_at(0.5, 0), 0.5);
        assert!((c.noise_at(0.5, 50) - 0.3).abs() < 1e-12);
        assert!((c.noise_at(0.5, 100) - 0.1).abs() < 1e-12);
        assert!((c.noise_at(0.5, 1000) - 0.1).abs() < 1e-12);
        assert_eq!(LearnConfig::default().noise_at(0.1, 7), 0.1);
    }

    #[test]
    fn phases_switch_at_the_stated_episode() {
        let c = LearnConfig {
            scripted_criminal_episodes: 3,
            ..LearnConfig::default()
        };
        let p: Vec<_> = (0..5).map(|e| c.phase(e)).collect();
        assert_eq!(p, ["scripted", "scripted", "scripted", "main", "main"]);
        let c = LearnConfig {
            demo_episodes: 2,
            scripted_criminal_episodes: 4,
            scripted_criminal_every: 3,
            ..c
        };
        let p: Vec<_> = (0..10).map(|e| c.phase(e)).collect();
        assert_eq!(
            p,
            [
                "demo", "demo", "scripted", "scripted", "main", "main", "scripted", "main", "main",
                "scripted"
            ]
        );
    }

    #[test]
    fn round_trips_and_rejects_unknown_keys() {
        let c = LearnConfig {
            objective: Shaping::Potential,
            action: ActionMode::Velocity,
            share_sightings: true,
            ..LearnConfig::default()
        };
        let text = toml::to_string(&c).unwrap();
        assert!(text.contains("objective = \"potential\""));
        assert_eq!(toml::from_str::<LearnConfig>(&text).unwrap(), c);
        assert!(toml::from_str::<LearnConfig>("gamma = 0.1\n").is_err());
    }

    #[test]
    fn the_demonstrator_is_written_only_when_it_is_not_the_chasing_police() {
        let text = toml::to_string(&LearnConfig::default()).unwrap();
        assert!(!text.contains("demonstrator"), "{text}");
        let c = LearnConfig {
            demonstrator: Demonstrator::Intercept,
            ..LearnConfig::default()
        };
        let text = toml::to_string(&c).unwrap();
        assert!(text.contains("demonstrator = \"intercept\""), "{text}");
        assert_eq!(toml::from_str::<LearnConfig>(&text).unwrap(), c);
        assert!(matches!(
            Demonstrator::Intercept.police(),
            crate::sim::Police::Intercept(_)
        ));
        assert!(toml::from_str::<LearnConfig>("demonstrator = \"nobody\"\n").is_err());
    }
}
