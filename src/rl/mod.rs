//! Mix-RL: MADDPG with the proficiency reward and assignment priors.
//!
//! Uses [`crate::db`] and [`crate::sim`]; takes an assignment prior as plain data
//! (which police robots are in the chosen team), never the optimizer. This first part
//! holds the framework-independent pieces: the hyper-parameters, the training
//! environment (control period, reward composition, prior weights) and the seeded
//! replay buffer. The networks, updates, checkpoints and the `train` command come next.

mod config;
mod env;
mod replay;

pub use config::MaddpgConfig;
pub use env::{ControlStep, RewardSpec, TrainEnv};
pub use replay::{Batch, Replay, Transition};
