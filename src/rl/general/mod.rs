//! One police policy for every team: capability-conditioned, set-form networks trained
//! with MAPPO over a distribution of maps and team compositions (the generalist).

#![forbid(unsafe_code)]

mod features;
mod file;
mod setnet;
mod spec;
pub(crate) use spec::in_maps;
mod tasks;
mod trainer;

pub use features::{append_rows, CapTable, Rows, Widths, MAX_TEAM, SLOTS};
pub use file::{load_policy, save_policy, PolicyFile, PolicyInfo, POLICY_FORMAT};
pub use setnet::{Head, SetActivations, SetBatch, SetNet, SetShape};
pub use spec::{
    map_arena, TasksSpec, BUNDLED_WEIGHT, GENERALIST_SIZES, GENERALIST_TYPES, GENERATED_MAPS,
    HELD_OUT_FRACTION, ORIENTATIONS, SPLIT_SEED, TRAIN_MAPS,
};
pub use tasks::{
    composition_name, compositions, split, CompositionSplit, FaultDraw, Task, TaskSet,
};
pub use trainer::{
    evaluate_team, evaluate_team_outcomes, policy_episode, task_env, GeneralConfig, GeneralNets,
    GeneralPolicy, GeneralTrainer, TaskEpisode,
};
