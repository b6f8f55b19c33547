//! Simulator parameters.

#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

/// Episode and reward parameters. Every field has a default; units in the names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Control (and physics) step in seconds. Default 0.1.
    pub dt_s: f64,
    /// Episode cap in steps (truncation). Default 2000 (200 s): an unopposed criminal
    /// reaches a site of interest from every bundled spawn well within it (the farthest,
    /// on `campus`, needs 117 s).
    pub max_steps: u32,
    /// Capture radius in metres. Default 1.0 (the paper).
    pub capture_radius_m: f64,
    /// Police needed within the capture radius. Default 2 (the paper).
    pub quorum: u32,
    /// The criminal reaches a site when within this distance of it, metres. Default 2.0.
    pub soi_radius_m: f64,
    /// Range rays per robot (ground robots see buildings; drones only `all`-solid terrain). Default 8.
    pub n_rays: u32,
    /// Range of the rays in metres. Default 10.
    pub ray_range_m: f64,
    /// Spawn jitter (uniform, each axis) in metres. Default 1.0.
    pub spawn_jitter_m: f64,
    /// β, weight of Velocity_i in R_position. Default 0.1. (Read as `beta` too.)
    #[serde(alias = "beta")]
    pub position_beta: f64,
    /// The paper's γ, weight of Observation_i in R_position (not the discount, which is
    /// `maddpg.gamma`). Default 0.1. (Read as `gamma` too.)
    #[serde(alias = "gamma")]
    pub position_gamma: f64,
    /// Objective shaping per step: −scale × distance (police to target, target to nearest site). Default 0.01 per metre.
    pub distance_scale: f64,
    /// Terminal bonus: capture (police +, criminal −) and site reached (criminal +, police −). Default 10.
    pub terminal_bonus: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.1,
            max_steps: 2000,
            capture_radius_m: 1.0,
            quorum: 2,
            soi_radius_m: 2.0,
            n_rays: 8,
            ray_range_m: 10.0,
            spawn_jitter_m: 1.0,
            position_beta: 0.1,
            position_gamma: 0.1,
            distance_scale: 0.01,
            terminal_bonus: 10.0,
        }
    }
}
