//! Mix-RL: MADDPG with the proficiency reward and assignment priors.
//!
//! Uses [`crate::db`] and [`crate::sim`]; takes an assignment prior as plain data
//! (which police robots are in the chosen team), never the optimizer. This first part
//! holds the hyper-parameters, the training environment (control period, reward
//! composition, prior weights), the seeded replay buffer, and the batched MADDPG
//! networks and update on candle (every agent's network in one batched matrix product
//! per layer, our own Adam moments). Checkpoints, the training loop and the `train`
//! command come next. candle stays under `rl/`.

mod config;
mod env;
mod maddpg;
mod nets;
mod replay;
mod train;

pub use config::MaddpgConfig;
pub use env::{ControlStep, RewardSpec, TrainEnv};
pub use maddpg::{Maddpg, UpdateStats};
pub use nets::{Adam, BatchedLinear, BatchedMlp};
pub use replay::{Batch, Replay, Transition};
pub use train::{CriminalMode, EpisodeRecord, Trainer};
