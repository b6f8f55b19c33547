//! PPO's pieces for MAPPO (Yu et al. 2022, "The Surprising Effectiveness of PPO in
//! Cooperative Multi-Agent Games"): the `[ppo]` section, GAE(λ), the Gaussian policy's
//! log-probability, the clipped surrogate and clipped value losses with their gradients,
//! and the running value normaliser. Plain functions on numbers, so that each is tested
//! against a hand calculation; `mappo.rs` puts them together on batched worlds.

#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

/// Which police robots share one network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Share {
    /// One network for every police robot, its robot type as a one-hot input.
    #[default]
    All,
    /// One network per robot type.
    Type,
    /// One network per robot.
    None,
}

impl Share {
    /// Its name in `config.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Share::All => "all",
            Share::Type => "type",
            Share::None => "none",
        }
    }
}

/// The `[ppo]` section: MAPPO's hyper-parameters (with `maddpg.algorithm = "mappo"`;
/// `maddpg.gamma`, `maddpg.hidden` and `maddpg.action_repeat` still apply). Defaults
/// follow JaxMARL's IPPO and MAPPO's MPE scripts where they agree (shared/LEARNING.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Episodes played at once, one world each, per iteration (one update per
    /// iteration). Default 32.
    pub worlds: usize,
    /// Passes over an iteration's samples. Default 5.
    pub epochs: usize,
    /// Minibatches per pass. Default 2.
    pub minibatches: usize,
    /// Actor learning rate (Adam). Default 5e-4.
    pub lr: f64,
    /// Critic learning rate (Adam). Default 5e-4.
    pub critic_lr: f64,
    /// Ratio clip ε of the surrogate objective. Default 0.2.
    pub clip: f64,
    /// Clip of the value change per update, in normalised units. Default 0.2.
    pub value_clip: f64,
    /// GAE λ. Default 0.95.
    pub gae_lambda: f64,
    /// Entropy bonus weight. Default 0.01.
    pub entropy: f64,
    /// Largest global L2 norm of each network's gradient. Default 0.5.
    pub grad_clip: f64,
    /// Initial log standard deviation of the actions (state-independent). Default −0.5.
    pub log_std_init: f64,
    /// Learning rates fall linearly to 0 over the run. Default false.
    pub lr_anneal: bool,
    /// Parameter sharing among the police: `all` (default), `type` or `none`.
    pub share: Share,
    /// Weight of the behaviour-cloning loss −log π(a_demo) on demonstrated actions (the
    /// scripted police in `learn.demo_episodes`, the scripted criminal standing in for a
    /// learned one in the opening `learn.scripted_criminal_episodes`): PPO cannot learn
    /// from another policy's actions, cloning can.
    /// Default 1.
    pub bc_coef: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            worlds: 32,
            epochs: 5,
            minibatches: 2,
            lr: 5e-4,
            critic_lr: 5e-4,
            clip: 0.2,
            value_clip: 0.2,
            gae_lambda: 0.95,
            entropy: 0.01,
            grad_clip: 0.5,
            log_std_init: -0.5,
            lr_anneal: false,
            share: Share::All,
            bc_coef: 1.0,
        }
    }
}

impl PpoConfig {
    /// Check every value's range; on failure the key and the problem.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (k, v, max) in [
            ("worlds", self.worlds, 4096),
            ("epochs", self.epochs, 1000),
            ("minibatches", self.minibatches, 4096),
        ] {
            if v == 0 {
                return Err((k, "must be at least 1".into()));
            }
            if v > max {
                return Err((k, format!("{v} is above the limit {max}")));
            }
        }
        for (k, v) in [
            ("lr", self.lr),
            ("critic_lr", self.critic_lr),
            ("clip", self.clip),
            ("value_clip", self.value_clip),
            ("grad_clip", self.grad_clip),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((k, format!("{v} must be a finite number greater than 0")));
            }
        }
        for (k, v) in [("entropy", self.entropy), ("bc_coef", self.bc_coef)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((k, format!("{v} must be finite and at least 0")));
            }
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return Err((
                "gae_lambda",
                format!("{} is outside [0, 1]", self.gae_lambda),
            ));
        }
        if !(-10.0..=2.0).contains(&self.log_std_init) {
            return Err((
                "log_std_init",
                format!("{} is outside [-10, 2]", self.log_std_init),
            ));
        }
        Ok(())
    }
}

/// GAE(λ) of one agent's whole episode (Schulman et al. 2016): advantages and returns
/// (advantage + value) per step. `values[t]` = V(s_t); after the last step the episode
/// either `terminated` (V = 0: no bootstrap) or was truncated (V(s_T) = `last_value`).
///
/// δ_t = r_t + γ V(s_{t+1}) − V(s_t), A_t = δ_t + γλ A_{t+1}.
pub fn gae(
    rewards: &[f64],
    values: &[f64],
    last_value: f64,
    terminated: bool,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = rewards.len();
    let mut adv = vec![0.0; n];
    let mut next_v = if terminated { 0.0 } else { last_value };
    let mut next_a = 0.0;
    for t in (0..n).rev() {
        let delta = rewards[t] + gamma * next_v - values[t];
        next_a = delta + gamma * lambda * next_a;
        adv[t] = next_a;
        next_v = values[t];
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// The advantages at `rows` of `adv` to mean 0 and standard deviation 1 (+1e-8); the
/// other rows unchanged.
pub fn normalize_advantages(adv: &mut [f32], rows: &[usize]) {
    if rows.is_empty() {
        return;
    }
    let n = rows.len() as f64;
    let mean = rows.iter().map(|&r| f64::from(adv[r])).sum::<f64>() / n;
    let var = rows
        .iter()
        .map(|&r| (f64::from(adv[r]) - mean).powi(2))
        .sum::<f64>()
        / n;
    let sd = var.sqrt() + 1e-8;
    for &r in rows {
        adv[r] = ((f64::from(adv[r]) - mean) / sd) as f32;
    }
}

/// ln √(2π).
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// log N(a; μ, diag σ²) with σ = exp(`log_std`), summed over the action's dimensions.
pub fn log_prob(a: &[f32], mu: &[f32], log_std: &[f32]) -> f64 {
    a.iter()
        .zip(mu)
        .zip(log_std)
        .map(|((&a, &m), &ls)| {
            let z = (f64::from(a) - f64::from(m)) / f64::from(ls).exp();
            -0.5 * z * z - f64::from(ls) - HALF_LN_2PI
        })
        .sum()
}

/// Entropy of the Gaussian, summed over dimensions: Σ (log σ + ½ ln(2πe)).
pub fn entropy(log_std: &[f32]) -> f64 {
    log_std
        .iter()
        .map(|&ls| f64::from(ls) + HALF_LN_2PI + 0.5)
        .sum()
}

/// The clipped surrogate loss of one sample, −min(r·A, clip(r, 1 − ε, 1 + ε)·A) with
/// r = exp(logp − logp_old), and its derivative with respect to logp (0 where the
/// clipped term is the smaller, as autograd gives it).
pub fn surrogate(logp: f64, logp_old: f64, adv: f64, eps: f64) -> (f64, f64) {
    let r = (logp - logp_old).exp();
    let s1 = r * adv;
    let s2 = r.clamp(1.0 - eps, 1.0 + eps) * adv;
    if s1 <= s2 {
        (-s1, -s1)
    } else {
        (-s2, 0.0)
    }
}

/// The clipped value loss of one sample (normalised units), ½·max((v − R)², (v_c − R)²)
/// with v_c = v_old + clip(v − v_old, ±ε), and its derivative with respect to v.
pub fn value_loss(v: f64, v_old: f64, target: f64, eps: f64) -> (f64, f64) {
    let d = v - v_old;
    let vc = v_old + d.clamp(-eps, eps);
    let (l1, l2) = ((v - target).powi(2), (vc - target).powi(2));
    if l1 >= l2 {
        (0.5 * l1, v - target)
    } else if d.abs() < eps {
        (0.5 * l2, vc - target)
    } else {
        (0.5 * l2, 0.0)
    }
}

/// Running mean and variance of the value targets (Chan et al.'s parallel update over
/// each iteration's targets): the critic learns (R − mean)/std, GAE uses its output
/// scaled back. The variance is floored at 0.01, as MAPPO's `ValueNorm` clamps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValueNorm {
    /// Targets seen.
    pub count: f64,
    /// Their mean.
    pub mean: f64,
    /// Sum of squared deviations from the mean.
    pub m2: f64,
}

impl Default for ValueNorm {
    fn default() -> Self {
        Self {
            count: 0.0,
            mean: 0.0,
            m2: 0.0,
        }
    }
}

impl ValueNorm {
    /// Fold a batch of targets in.
    pub fn update(&mut self, xs: &[f64]) {
        if xs.is_empty() {
            return;
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let m2 = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        let total = self.count + n;
        let delta = mean - self.mean;
        self.mean += delta * n / total;
        self.m2 += m2 + delta * delta * self.count * n / total;
        self.count = total;
    }

    /// Standard deviation (1 before any target).
    pub fn std(&self) -> f64 {
        if self.count == 0.0 {
            1.0
        } else {
            (self.m2 / self.count).max(0.01).sqrt()
        }
    }

    /// A target in the critic's units.
    pub fn normalize(&self, x: f64) -> f64 {
        (x - self.mean) / self.std()
    }

    /// The critic's output in reward units.
    pub fn denormalize(&self, y: f64) -> f64 {
        y * self.std() + self.mean
    }

    /// As three numbers (count, mean, m2), for a checkpoint.
    pub fn to_array(self) -> [f64; 3] {
        [self.count, self.mean, self.m2]
    }

    /// From [`ValueNorm::to_array`]'s numbers.
    pub fn from_array(a: [f64; 3]) -> Self {
        Self {
            count: a[0],
            mean: a[1],
            m2: a[2],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_equals_a_hand_calculation_with_a_truncation_and_a_termination() {
        // γ = 0.9, λ = 0.8, rewards 1, 0, 2, values 0.5, 0.4, 0.3.
        let (g, l) = (0.9, 0.8);
        // Truncated with V(s_3) = 1.0:
        // δ2 = 2 + 0.9·1.0 − 0.3 = 2.6; A2 = 2.6
        // δ1 = 0 + 0.9·0.3 − 0.4 = −0.13; A1 = −0.13 + 0.72·2.6 = 1.742
        // δ0 = 1 + 0.9·0.4 − 0.5 = 0.86; A0 = 0.86 + 0.72·1.742 = 2.11424
        let (a, r) = gae(&[1.0, 0.0, 2.0], &[0.5, 0.4, 0.3], 1.0, false, g, l);
        for (x, y) in a.iter().zip([2.11424, 1.742, 2.6]) {
            assert!((x - y).abs() < 1e-12, "{a:?}");
        }
        assert!((r[0] - 2.61424).abs() < 1e-12 && (r[2] - 2.9).abs() < 1e-12);
        // Terminated: the last value is ignored. δ2 = 2 − 0.3 = 1.7, A1 = −0.13 + 0.72·1.7
        let (a, _) = gae(&[1.0, 0.0, 2.0], &[0.5, 0.4, 0.3], 1.0, true, g, l);
        assert!((a[2] - 1.7).abs() < 1e-12);
        assert!((a[1] - (-0.13 + 0.72 * 1.7)).abs() < 1e-12);
        assert!((a[0] - (0.86 + 0.72 * (-0.13 + 0.72 * 1.7))).abs() < 1e-12);
    }

    #[test]
    fn log_prob_and_entropy_are_the_gaussians() {
        // One dimension, σ = 1: log N(1; 0, 1) = −½ − ln √(2π).
        let lp = log_prob(&[1.0], &[0.0], &[0.0]);
        assert!((lp - (-0.5 - HALF_LN_2PI)).abs() < 1e-12);
        // σ = e: z = 1/e, log N = −z²/2 − 1 − ln √(2π).
        let lp = log_prob(&[1.0], &[0.0], &[1.0]);
        let z = (-1.0f64).exp();
        assert!((lp - (-0.5 * z * z - 1.0 - HALF_LN_2PI)).abs() < 1e-9);
        // Entropy of N(0, 1) is ½ ln(2πe) ≈ 1.4189385.
        assert!((entropy(&[0.0]) - 1.418_938_533_204_672_7).abs() < 1e-12);
    }

    #[test]
    fn the_surrogate_gradient_vanishes_only_where_the_clip_binds() {
        let eps = 0.2;
        // r = e^0.5 ≈ 1.65 > 1.2 with A > 0: clipped, no gradient.
        assert_eq!(surrogate(0.5, 0.0, 1.0, eps), (-1.2, 0.0));
        // The same ratio with A < 0: the unclipped term is the min, gradient −r·A.
        let (l, g) = surrogate(0.5, 0.0, -1.0, eps);
        assert!((l - 0.5f64.exp()).abs() < 1e-12 && (g - 0.5f64.exp()).abs() < 1e-12);
        // r = 1: −A both ways.
        assert_eq!(surrogate(0.3, 0.3, 2.0, eps), (-2.0, -2.0));
        // The derivative against a finite difference inside the band.
        let (lp, old, a) = (0.05, 0.0, 0.7);
        let h = 1e-6;
        let fd = (surrogate(lp + h, old, a, eps).0 - surrogate(lp - h, old, a, eps).0) / (2.0 * h);
        assert!((fd - surrogate(lp, old, a, eps).1).abs() < 1e-6);
    }

    #[test]
    fn the_value_loss_follows_the_larger_branch() {
        // Inside the clip: plain squared error.
        let (l, g) = value_loss(1.1, 1.0, 2.0, 0.2);
        assert!((l - 0.5 * 0.81).abs() < 1e-12 && (g - (1.1 - 2.0)).abs() < 1e-12);
        // v = 1.5 moved past the clip (v_c = 1.2) towards a target of 3: the clipped
        // branch is the larger ((1.2 − 3)² = 3.24 > (1.5 − 3)² = 2.25), no gradient.
        let (l, g) = value_loss(1.5, 1.0, 3.0, 0.2);
        assert!((l - 0.5 * 3.24).abs() < 1e-12 && g == 0.0);
        // Moved past the clip towards the target beyond it: the unclipped branch.
        let (l, g) = value_loss(1.5, 1.0, 0.0, 0.2);
        assert!((l - 0.5 * 2.25).abs() < 1e-12 && (g - 1.5).abs() < 1e-12);
    }

    #[test]
    fn the_value_normaliser_matches_the_batch_statistics() {
        let xs: Vec<f64> = (0..10).map(|i| f64::from(i) * 1.5 - 3.0).collect();
        let mut n = ValueNorm::default();
        n.update(&xs[..3]);
        n.update(&xs[3..]);
        let mean = xs.iter().sum::<f64>() / 10.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 10.0;
        assert!((n.mean - mean).abs() < 1e-12);
        assert!((n.std() - var.sqrt()).abs() < 1e-12);
        assert!((n.denormalize(n.normalize(7.0)) - 7.0).abs() < 1e-12);
        assert_eq!(ValueNorm::default().std(), 1.0);
    }

    #[test]
    fn defaults_validate_and_bad_values_name_the_key() {
        PpoConfig::default().validate().unwrap();
        let bad = PpoConfig {
            gae_lambda: 1.5,
            ..PpoConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "gae_lambda");
        let bad = PpoConfig {
            worlds: 0,
            ..PpoConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "worlds");
    }
}
