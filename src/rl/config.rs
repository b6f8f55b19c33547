//! MADDPG and Mix-RL hyper-parameters.

#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

/// The update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// MADDPG (Lowe et al. 2017).
    #[default]
    Maddpg,
    /// MATD3 (Ackermann et al. 2019): twin critics with the smaller in the target, target
    /// policy smoothing, delayed actor and target updates.
    Matd3,
    /// MAPPO (Yu et al. 2022) on batched worlds, its hyper-parameters in `[ppo]`; of
    /// this section only `gamma`, `hidden` and `action_repeat` apply.
    Mappo,
}

/// Hyper-parameters of MADDPG training. Defaults are openai/maddpg's where it has one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaddpgConfig {
    /// Learning rate of actors and critics (Adam). Default 1e-2 (openai/maddpg).
    pub lr: f64,
    /// Discount γ per control step. Default 0.95.
    pub gamma: f64,
    /// Minibatch size. Default 1024.
    pub batch_size: usize,
    /// Hidden units per layer (two layers). Default 64.
    pub hidden: usize,
    /// Replay buffer capacity in transitions. Default 1,000,000.
    pub buffer_size: usize,
    /// Environment steps between updates. Default 100.
    pub update_every: usize,
    /// Transitions collected before the first update. Default batch_size × 25 (openai/maddpg's warm-up).
    pub warmup: usize,
    /// Soft update rate τ of the target networks. Default 0.01.
    pub tau: f64,
    /// Gradient clipping: largest global L2 norm per network. Default 0.5.
    pub grad_clip: f64,
    /// Standard deviation of the Gaussian exploration noise on actions in [−1, 1]. Default 0.1.
    pub noise_std: f64,
    /// Control period in simulator steps (each action is held this many 0.1 s steps). Default 5 (0.5 s).
    pub action_repeat: u32,
    /// Weight of the engagement (objective) reward of police robots outside the prior's
    /// team, with `--prior optimizer`; robots in the team have weight 1. Default 0.5.
    pub prior_other_weight: f64,
    /// Update rule: `maddpg` (default), `matd3` or `mappo`.
    pub algorithm: Algorithm,
    /// MATD3: actor and target updates every this many critic updates. Default 2.
    pub policy_delay: u64,
    /// MATD3: standard deviation of the target policy smoothing noise. Default 0.2.
    pub target_noise: f64,
    /// MATD3: the smoothing noise is clipped to ± this. Default 0.5.
    pub target_noise_clip: f64,
    /// Weight of the actors' pre-tanh output penalty (openai/maddpg's 1e-3). Default 0.001.
    pub actor_reg: f64,
}

impl Default for MaddpgConfig {
    fn default() -> Self {
        Self {
            lr: 1e-2,
            gamma: 0.95,
            batch_size: 1024,
            hidden: 64,
            buffer_size: 1_000_000,
            update_every: 100,
            warmup: 1024 * 25,
            tau: 0.01,
            grad_clip: 0.5,
            noise_std: 0.1,
            action_repeat: 5,
            prior_other_weight: 0.5,
            algorithm: Algorithm::Maddpg,
            policy_delay: 2,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            actor_reg: 1e-3,
        }
    }
}

impl MaddpgConfig {
    /// Check every value's range; on failure the key and the problem.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        const MAX_BATCH: usize = 1 << 16;
        const MAX_HIDDEN: usize = 4096;
        const MAX_BUFFER: usize = 10_000_000;
        const MAX_UPDATE_EVERY: usize = 1 << 30;
        const MAX_ACTION_REPEAT: usize = 10_000;
        let pos = |k: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((k, format!("{v} must be a finite number greater than 0")))
            }
        };
        pos("lr", self.lr)?;
        pos("tau", self.tau)?;
        pos("grad_clip", self.grad_clip)?;
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(("gamma", format!("{} is outside [0, 1)", self.gamma)));
        }
        if !self.tau.is_finite() || self.tau > 1.0 {
            return Err(("tau", format!("{} is above 1", self.tau)));
        }
        if !self.noise_std.is_finite() || self.noise_std < 0.0 {
            return Err((
                "noise_std",
                format!("{} must be finite and at least 0", self.noise_std),
            ));
        }
        for (k, v) in [
            ("target_noise", self.target_noise),
            ("target_noise_clip", self.target_noise_clip),
            ("actor_reg", self.actor_reg),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((k, format!("{v} must be finite and at least 0")));
            }
        }
        if self.policy_delay == 0 {
            return Err(("policy_delay", "must be at least 1".into()));
        }
        if !(0.0..=1.0).contains(&self.prior_other_weight) {
            return Err((
                "prior_other_weight",
                format!("{} is outside [0, 1]", self.prior_other_weight),
            ));
        }
        // Upper bounds keep every allocation a size this machine class can hold (a
        // 10^7-row replay of the plaza task is about 19 GB) instead of aborting.
        for (k, v, max) in [
            ("batch_size", self.batch_size, MAX_BATCH),
            ("hidden", self.hidden, MAX_HIDDEN),
            ("buffer_size", self.buffer_size, MAX_BUFFER),
            ("update_every", self.update_every, MAX_UPDATE_EVERY),
            (
                "action_repeat",
                self.action_repeat as usize,
                MAX_ACTION_REPEAT,
            ),
        ] {
            if v == 0 {
                return Err((k, "must be at least 1".into()));
            }
            if v > max {
                return Err((k, format!("{v} is above the limit {max}")));
            }
        }
        if self.batch_size > self.buffer_size {
            return Err((
                "batch_size",
                format!(
                    "{} exceeds buffer_size {}",
                    self.batch_size, self.buffer_size
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_openai_maddpg_and_round_trip_through_toml() {
        let d = MaddpgConfig::default();
        assert_eq!(
            (d.lr, d.gamma, d.batch_size, d.hidden, d.tau, d.grad_clip),
            (1e-2, 0.95, 1024, 64, 0.01, 0.5)
        );
        assert_eq!((d.buffer_size, d.update_every), (1_000_000, 100));
        d.validate().unwrap();
        let text = toml::to_string(&d).unwrap();
        assert_eq!(toml::from_str::<MaddpgConfig>(&text).unwrap(), d);
        let partial: MaddpgConfig = toml::from_str("lr = 0.001\n").unwrap();
        assert_eq!(partial.lr, 0.001);
        assert_eq!(partial.batch_size, 1024);
        assert!(toml::from_str::<MaddpgConfig>("learning_rate = 0.1\n").is_err());
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        let bad = MaddpgConfig {
            gamma: 1.0,
            ..MaddpgConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "gamma");
        let bad = MaddpgConfig {
            lr: f64::NAN,
            ..MaddpgConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "lr");
        let bad = MaddpgConfig {
            batch_size: 10,
            buffer_size: 5,
            ..MaddpgConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "batch_size");
    }
}
