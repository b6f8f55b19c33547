//! Presets: named sets of `[sim]`, `[maddpg]` and `[learn]` values a training config
//! starts from; any key of a `--training` file still overrides them.

#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

use super::config::{Algorithm, MaddpgConfig};
use super::learn::{ActionMode, Demonstrator, LearnConfig, Shaping};
use crate::sim::SimConfig;

/// A named set of training values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The paper's formulas as written and openai/maddpg's hyper-parameters: the runs of
    /// docs/reproduce, value for value. The `Default` only for reading a `config.toml`
    /// written before presets existed (no `[run] preset`); the CLI's default is `Tuned`.
    #[default]
    Paper,
    /// Chosen by measurement on tuning seeds (docs/training.md): MATD3, 1,000 episodes
    /// of scripted demonstrations, velocity actions, shared sightings, R_position in
    /// potential form, a small distance scale, a longer horizon, more and smaller
    /// updates, an annealed noise, and 10,000 episodes against the scripted criminal
    /// before co-training, which meets the scripted criminal in every other episode.
    Tuned,
    /// MAPPO on batched worlds (`[ppo]` at its defaults) with the tuned preset's
    /// observations and R_position, the engagement reward in potential form (each robot's
    /// and the q-th nearest robot's distance), 1,000 episodes of the interceptor's
    /// demonstrations (cloned), 8,000 episodes against the scripted criminal before
    /// co-training (docs/training.md, "MAPPO").
    Mappo,
}

impl Preset {
    /// Its name in `config.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Tuned => "tuned",
            Preset::Mappo => "mappo",
        }
    }

    /// The preset's values.
    pub fn values(self) -> (SimConfig, MaddpgConfig, LearnConfig) {
        match self {
            Preset::Paper => Default::default(),
            Preset::Mappo => {
                let (sim, maddpg, learn) = Preset::Tuned.values();
                (
                    sim,
                    MaddpgConfig {
                        algorithm: Algorithm::Mappo,
                        ..maddpg
                    },
                    LearnConfig {
                        objective: Shaping::Potential,
                        demo_episodes: 1000,
                        demonstrator: Demonstrator::Intercept,
                        scripted_criminal_episodes: 8000,
                        ..learn
                    },
                )
            }
            Preset::Tuned => (
                SimConfig {
                    distance_scale: 0.001,
                    ..SimConfig::default()
                },
                MaddpgConfig {
                    algorithm: Algorithm::Matd3,
                    lr: 1e-3,
                    gamma: 0.99,
                    batch_size: 256,
                    update_every: 20,
                    warmup: 5000,
                    noise_std: 0.3,
                    ..MaddpgConfig::default()
                },
                LearnConfig {
                    objective: Shaping::Paper,
                    position: Shaping::Potential,
                    action: ActionMode::Velocity,
                    share_sightings: true,
                    critic_state: true,
                    noise_final: 0.05,
                    noise_decay_episodes: 5000,
                    demo_episodes: 1000,
                    scripted_criminal_episodes: 10_000,
                    scripted_criminal_every: 2,
                    ..LearnConfig::default()
                },
            ),
        }
    }
}

#[cfg(test)]
mod choice_tests {
    use crate::error::{choice_name, parse_choice};
    use crate::rl::{CriminalKind, Preset, PriorKind};

    #[test]
    fn choices_read_and_write_the_clis_names() {
        assert_eq!(
            parse_choice::<CriminalKind>("criminal", "agent").unwrap(),
            CriminalKind::Learned
        );
        assert_eq!(
            parse_choice::<Preset>("preset", "mappo").unwrap(),
            Preset::Mappo
        );
        let e = parse_choice::<PriorKind>("prior", "best")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "prior: 'best' is not one of 'none', 'optimizer'");
        assert_eq!(choice_name(&CriminalKind::Scripted), "scripted");
        for p in [Preset::Paper, Preset::Tuned, Preset::Mappo] {
            assert_eq!(choice_name(&p), p.name());
            assert_eq!(parse_choice::<Preset>("preset", p.name()).unwrap(), p);
        }
    }
}
