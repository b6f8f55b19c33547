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

/// Largest length in `[sim]` (radii, ray range, spawn jitter), metres.
const MAX_LENGTH_M: f64 = 1e8;
/// Largest reward weight in `[sim]`.
const MAX_REWARD_WEIGHT: f64 = 1e6;

/// `[sim]`'s value ranges: the key and what is wrong (a run's `config.toml`, a training
/// file and a policy file's stored settings are all checked by it).
pub fn validate_sim(s: &SimConfig) -> std::result::Result<(), (&'static str, String)> {
    for (k, v) in [
        ("dt_s", s.dt_s),
        ("capture_radius_m", s.capture_radius_m),
        ("soi_radius_m", s.soi_radius_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err((k, format!("{v} must be a finite number greater than 0")));
        }
    }
    for (k, v) in [
        ("ray_range_m", s.ray_range_m),
        ("spawn_jitter_m", s.spawn_jitter_m),
        ("position_beta", s.position_beta),
        ("position_gamma", s.position_gamma),
        ("distance_scale", s.distance_scale),
        ("terminal_bonus", s.terminal_bonus),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err((k, format!("{v} must be finite and at least 0")));
        }
    }
    if s.max_steps == 0 {
        return Err(("max_steps", "must be at least 1".into()));
    }
    // Lengths and reward weights beyond these make spawn draws and rewards overflow to
    // infinity (a map is at most 4,096 cells of 10 km: 4.1e7 m across).
    for (k, v, limit) in [
        ("capture_radius_m", s.capture_radius_m, MAX_LENGTH_M),
        ("soi_radius_m", s.soi_radius_m, MAX_LENGTH_M),
        ("ray_range_m", s.ray_range_m, MAX_LENGTH_M),
        ("spawn_jitter_m", s.spawn_jitter_m, MAX_LENGTH_M),
        ("position_beta", s.position_beta, MAX_REWARD_WEIGHT),
        ("position_gamma", s.position_gamma, MAX_REWARD_WEIGHT),
        ("distance_scale", s.distance_scale, MAX_REWARD_WEIGHT),
        ("terminal_bonus", s.terminal_bonus, MAX_REWARD_WEIGHT),
    ] {
        if v > limit {
            return Err((k, format!("{v:e} is above the limit {limit:e}")));
        }
    }
    // Bounds that keep an episode and an observation a size the machine can hold.
    if s.n_rays > 360 {
        return Err(("n_rays", format!("{} is above the limit 360", s.n_rays)));
    }
    if !(1e-4..=1.0).contains(&s.dt_s) {
        return Err(("dt_s", format!("{:?} is outside [0.0001, 1] s", s.dt_s)));
    }
    if s.max_steps > 10_000_000 {
        return Err((
            "max_steps",
            format!("{} is above the limit 10000000", s.max_steps),
        ));
    }
    if s.quorum == 0 {
        return Err(("quorum", "must be at least 1".into()));
    }
    Ok(())
}
