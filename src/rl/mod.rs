//! Mix-RL: MADDPG with the proficiency reward and assignment priors.
//!
//! Uses [`crate::db`] and [`crate::sim`]; takes an assignment prior as plain data
//! (which police robots are in the chosen team), never the optimizer. This first part
//! holds the hyper-parameters, the training environment (control period, reward
//! composition, prior weights), the seeded replay buffer, the batched MADDPG update on
//! hand-written networks (`mlp.rs`, tested against candle's autograd in `candle_ref.rs`),
//! checkpoints and the training loop. candle stays under `rl/`, behind the `candle-ref`
//! feature (tests and the benchmark's baseline).

// No `forbid(unsafe_code)` here: `kernel.rs` (the one module with `unsafe`) is a child.

#[cfg(feature = "candle-ref")]
mod candle_ref;
pub mod checkpoint;
mod condition;
mod config;
mod env;
pub mod general;
mod kernel;
mod learn;
mod maddpg;
mod mappo;
mod mlp;
#[cfg(feature = "candle-ref")]
mod nets;
mod ppo;
mod preset;
mod replay;
mod run;
mod train;

#[cfg(feature = "candle-ref")]
pub use candle_ref::CandleMaddpg;
pub use condition::{
    condition_name, conditions, find_condition, Condition, EXTRA_CONDITIONS, PAPER_CONDITIONS,
    TUNED_CONDITIONS,
};
pub use config::{Algorithm, MaddpgConfig};
pub use env::{ControlStep, RewardSpec, TrainEnv};
pub use learn::{ActionMode, Demonstrator, LearnConfig, Shaping, SIGHTING_OBS};
pub use maddpg::{act_with, Maddpg, UpdateStats};
pub use mappo::{networks, MappoNets, MappoTrainer};
pub use mlp::{Adam, Mlp, MlpShape, ADAM_BETAS};
#[cfg(feature = "candle-ref")]
pub use nets::{BatchedLinear, BatchedMlp, CandleAdam};
pub use ppo::{PpoConfig, Share, ValueNorm};
pub use preset::Preset;
pub use replay::{Batch, ReplayBuffer, Transition};
pub use run::{
    check_config_unchanged, checkpoint_every_for, data_digests, default_max_steps, eval_episode,
    eval_episode_noisy, eval_seed, evaluate, evaluate_against, evaluate_noisy, verify_csvs,
    ControlRecord, CriminalKind, EpisodeRow, EvalEpisode, Learner, Policies, PriorKind, Run,
    RunConfig, RunSetup, RunSpec, TrainFile, DEFAULT_CHECKPOINT_EVERY, POLICY_FILE,
    REPRODUCE_CHECKPOINTS, SWEEP_CHECKPOINTS,
};
pub use train::{CriminalMode, EpisodeRecord, Trainer};
