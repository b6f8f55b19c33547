//! The pursuit-evasion simulator on rapier2d: bodies, terrain effects, sensing,
//! capture, scripted policies and batched stepping.
//!
//! Uses [`crate::db`] only (maps, capabilities, the terrain graph); rapier stays in
//! `physics.rs`. A police team of drones and ground robots chases a criminal ground
//! robot that heads for a site of interest. Solid terrain blocks its layer (buildings
//! and water stop ground robots; drones fly over), the terrain under a robot sets its
//! speed and acceleration caps and its sensing radius, and capture needs q police within
//! the capture radius. Same seed, same episode, bit for bit.

#![forbid(unsafe_code)]

mod batch;
mod calibrate;
mod config;
mod intercept;
mod layout;
mod physics;
mod replay;
mod scripted;
mod world;

pub use batch::{
    episode_seed, run_many, run_many_with, run_scripted, run_scripted_with, step_scripted,
    EpisodeSummary, Police, PoliceScript,
};
pub use calibrate::{
    calibrate, spread_arena, team_of, uniform_arena, ArenaDesign, CalibrationPlan, CalibrationRow,
    ARENA_CELLS, SPREAD_CELLS,
};
pub use config::{validate_sim, SimConfig};
pub use intercept::{interception_index, predict_site, route, Interceptor};
pub use layout::{ObsBounds, ObsField};
pub use physics::Scene;
pub use replay::{Replay, ReplayAgent, ReplayControls};
pub use scripted::{criminal, criminal_velocity, steer, ScriptedPolice};
pub use world::{
    Agent, Arena, Episode, Reward, Status, CAP_ACCEL_SCALE, CAP_RADIUS_SCALE_M, CAP_SPEED_SCALE,
    OBS_SITES, POS_SCALE_M, VEL_SCALE,
};

#[cfg(test)]
mod tests;
