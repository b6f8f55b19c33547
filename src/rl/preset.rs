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
    /// The best measured: since session 20 the `mappo` preset's values under this name
    /// (MAPPO met the plaza's targets on every held-out seed in a fifth of MATD3's
    /// wall time, where MATD3 missed the scripted target on seed 1; docs/training.md).
    /// Runs made before keep `preset = "tuned"` in their `config.toml` with MATD3's
    /// values written in full, which is what they resume and evaluate with.
    Tuned,
    /// MAPPO on batched worlds (`[ppo]` at its defaults) with MATD3's observations and
    /// R_position, the engagement reward in potential form (each robot's and the q-th
    /// nearest robot's distance), 1,000 episodes of the interceptor's demonstrations
    /// (cloned), 8,000 episodes against the scripted criminal before co-training
    /// (docs/training.md, "MAPPO").
    Mappo,
    /// The tuned preset until session 20, chosen by measurement on tuning seeds
    /// (docs/training.md): MATD3, 1,000 episodes of scripted demonstrations, velocity
    /// actions, shared sightings, R_position in potential form, a small distance scale, a
    /// longer horizon, more and smaller updates, an annealed noise, and 10,000 episodes
    /// against the scripted criminal before co-training, which meets the scripted
    /// criminal in every other episode.
    Matd3,
}

impl Preset {
    /// Its name in `config.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Tuned => "tuned",
            Preset::Mappo => "mappo",
            Preset::Matd3 => "matd3",
        }
    }

    /// The preset's values.
    pub fn values(self) -> (SimConfig, MaddpgConfig, LearnConfig) {
        match self {
            Preset::Paper => Default::default(),
            Preset::Tuned | Preset::Mappo => {
                let (sim, maddpg, learn) = Preset::Matd3.values();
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
            Preset::Matd3 => (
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
        for p in [Preset::Paper, Preset::Tuned, Preset::Mappo, Preset::Matd3] {
            assert_eq!(choice_name(&p), p.name());
            assert_eq!(parse_choice::<Preset>("preset", p.name()).unwrap(), p);
        }
    }

    #[test]
    fn tuned_is_mappos_values_and_matd3_keeps_the_old_tuned_ones() {
        use crate::rl::config::Algorithm;
        let debug = |p: Preset| format!("{:?}", p.values());
        assert_eq!(debug(Preset::Tuned), debug(Preset::Mappo));
        assert_ne!(debug(Preset::Tuned), debug(Preset::Matd3));
        let (sim, maddpg, learn) = Preset::Matd3.values();
        assert_eq!(maddpg.algorithm, Algorithm::Matd3);
        assert_eq!((maddpg.batch_size, maddpg.update_every), (256, 20));
        assert_eq!(learn.scripted_criminal_episodes, 10_000);
        assert_eq!(sim.distance_scale, 0.001);
        // MAPPO's differ from MATD3's only where the mappo preset says.
        let (msim, mmaddpg, mlearn) = Preset::Mappo.values();
        assert_eq!(msim.distance_scale, sim.distance_scale);
        assert_eq!(mmaddpg.algorithm, Algorithm::Mappo);
        assert_eq!(mlearn.scripted_criminal_episodes, 8000);
    }
}
