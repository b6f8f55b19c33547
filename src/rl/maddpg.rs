//! The MADDPG update (Lowe et al. 2017) for all agents at once: per-agent deterministic
//! actors on their own observations, per-agent centralised critics on every observation
//! and action, target networks with soft updates.
//!
//! One update on a minibatch (shared by the agents):
//! - critic i: y = r_i + γ · (1 − terminated) · Q'_i(s', μ'_1(o'_1), …, μ'_N(o'_N)),
//!   loss_i = mean (Q_i(s, a) − y)²; truncated transitions bootstrap (only termination masks);
//! - actor i (after the critic step, as openai/maddpg): loss_i = −mean Q_i(s, a_1, …,
//!   μ_i(o_i), …, a_N) + 10⁻³ · mean(pre-tanh output²);
//! - both with Adam, gradients clipped per agent to `grad_clip`; then θ' ← τθ + (1 − τ)θ'.

use candle_core::{DType, Device, Result, Tensor};
use rand_chacha::ChaCha8Rng;

use super::config::MaddpgConfig;
use super::nets::{Adam, BatchedMlp};
use super::replay::Batch;

/// Losses and mean Q of one update, per agent.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateStats {
    /// Critic loss per agent (before the step).
    pub critic_loss: Vec<f32>,
    /// Actor loss per agent (before the step).
    pub actor_loss: Vec<f32>,
    /// Mean Q(s, a) over the batch per agent.
    pub mean_q: Vec<f32>,
}

/// Actors, critics, their targets and optimisers for `agents` agents.
#[derive(Debug)]
pub struct Maddpg {
    /// Agents.
    pub agents: usize,
    /// Observation length per agent.
    pub obs_len: usize,
    /// Action length per agent.
    pub act_len: usize,
    /// Actors (tanh applied to their output).
    pub actor: BatchedMlp,
    /// Centralised critics.
    pub critic: BatchedMlp,
    /// Target actors.
    pub target_actor: BatchedMlp,
    /// Target critics.
    pub target_critic: BatchedMlp,
    /// Actor optimiser.
    pub actor_opt: Adam,
    /// Critic optimiser.
    pub critic_opt: Adam,
    gamma: f64,
    tau: f64,
    /// [agents, act_len, agents·act_len]: places agent i's action in its slot of the joint action.
    selector: Tensor,
    /// [agents, 1, agents·act_len]: 1 − (agent i's slot).
    keep: Tensor,
    dev: Device,
}

impl Maddpg {
    /// Fresh networks from `rng` (targets start as copies).
    pub fn new(
        agents: usize,
        obs_len: usize,
        act_len: usize,
        cfg: &MaddpgConfig,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let dev = Device::Cpu;
        let joint = agents * (obs_len + act_len);
        let actor = BatchedMlp::new(agents, obs_len, cfg.hidden, act_len, rng, &dev)?;
        let critic = BatchedMlp::new(agents, joint, cfg.hidden, 1, rng, &dev)?;
        let target_actor = actor.copy()?;
        let target_critic = critic.copy()?;
        let actor_opt = Adam::new(&actor.vars(), cfg.lr, cfg.grad_clip)?;
        let critic_opt = Adam::new(&critic.vars(), cfg.lr, cfg.grad_clip)?;
        let w = agents * act_len;
        let mut sel = vec![0f32; agents * act_len * w];
        let mut keep = vec![1f32; agents * w];
        for i in 0..agents {
            for k in 0..act_len {
                sel[(i * act_len + k) * w + i * act_len + k] = 1.0;
                keep[i * w + i * act_len + k] = 0.0;
            }
        }
        Ok(Self {
            agents,
            obs_len,
            act_len,
            actor,
            critic,
            target_actor,
            target_critic,
            actor_opt,
            critic_opt,
            gamma: cfg.gamma,
            tau: cfg.tau,
            selector: Tensor::from_vec(sel, (agents, act_len, w), &dev)?,
            keep: Tensor::from_vec(keep, (agents, 1, w), &dev)?,
            dev,
        })
    }

    /// The TD targets y [agents, batch, 1] for `b` (no gradient).
    pub fn td_target(&self, b: &Batch) -> Result<Tensor> {
        let (n, a, o, u) = (b.len, self.agents, self.obs_len, self.act_len);
        let next = Tensor::from_slice(&b.next_obs, (n, a, o), &self.dev)?;
        let next_a = next.transpose(0, 1)?.contiguous()?;
        let na = self.target_actor.forward(&next_a)?.tanh()?;
        let na_joint = na.transpose(0, 1)?.contiguous()?.reshape((n, a * u))?;
        let s_next = Tensor::cat(&[next.reshape((n, a * o))?, na_joint], 1)?;
        let q_next = self.target_critic.forward_shared(&s_next)?;
        let rew = Tensor::from_slice(&b.rew, (n, a), &self.dev)?
            .t()?
            .contiguous()?
            .reshape((a, n, 1))?;
        let not_done = Tensor::from_slice(&b.not_done, (1, n, 1), &self.dev)?;
        Ok((rew + (q_next.broadcast_mul(&not_done)? * self.gamma)?)?.detach())
    }

    /// Every agent's joint state-action input [agents, batch, agents·(obs + act)] for `b`.
    fn joint_input(&self, b: &Batch) -> Result<Tensor> {
        let (n, a, o, u) = (b.len, self.agents, self.obs_len, self.act_len);
        let obs = Tensor::from_slice(&b.obs, (n, a * o), &self.dev)?;
        let act = Tensor::from_slice(&b.act, (n, a * u), &self.dev)?;
        Tensor::cat(&[obs, act], 1)?
            .unsqueeze(0)?
            .broadcast_as((a, n, a * (o + u)))?
            .contiguous()
    }

    /// Q_i(s, a) [agents, batch, 1] of the current critics on the batch's own actions.
    pub fn q_values(&self, b: &Batch) -> Result<Tensor> {
        self.critic.forward(&self.joint_input(b)?)
    }

    /// One MADDPG update of every agent on `b`.
    pub fn update(&mut self, b: &Batch) -> Result<UpdateStats> {
        let (n, a, o, u) = (b.len, self.agents, self.obs_len, self.act_len);
        let y = self.td_target(b)?;
        let q = self.q_values(b)?;
        let critic_loss = (&q - &y)?.sqr()?.mean(1)?.reshape(a)?;
        let mean_q = q.mean(1)?.reshape(a)?.to_vec1::<f32>()?;
        let grads = critic_loss.sum_all()?.backward()?;
        let cv = self.critic.vars();
        let g: Vec<Option<Tensor>> = cv
            .iter()
            .map(|v| grads.get(v.as_tensor()).cloned())
            .collect();
        self.critic_opt.step(&cv, &g)?;

        let obs = Tensor::from_slice(&b.obs, (n, a, o), &self.dev)?;
        let obs_a = obs.transpose(0, 1)?.contiguous()?;
        let pre = self.actor.forward(&obs_a)?;
        let mu = pre.tanh()?;
        let placed = mu.matmul(&self.selector)?;
        let act = Tensor::from_slice(&b.act, (n, a * u), &self.dev)?;
        let joint = (act
            .unsqueeze(0)?
            .broadcast_as((a, n, a * u))?
            .broadcast_mul(&self.keep)?
            + placed)?;
        let obs_flat = obs
            .reshape((n, a * o))?
            .unsqueeze(0)?
            .broadcast_as((a, n, a * o))?;
        let s_pi = Tensor::cat(&[&obs_flat.contiguous()?, &joint], 2)?;
        let q_pi = self.critic.forward(&s_pi)?;
        let actor_loss =
            ((q_pi.mean(1)?.reshape(a)?.neg()?) + (pre.sqr()?.flatten_from(1)?.mean(1)? * 1e-3)?)?;
        let grads = actor_loss.sum_all()?.backward()?;
        let av = self.actor.vars();
        let g: Vec<Option<Tensor>> = av
            .iter()
            .map(|v| grads.get(v.as_tensor()).cloned())
            .collect();
        self.actor_opt.step(&av, &g)?;

        self.target_actor.soft_update(&self.actor, self.tau)?;
        self.target_critic.soft_update(&self.critic, self.tau)?;
        Ok(UpdateStats {
            critic_loss: critic_loss.to_vec1::<f32>()?,
            actor_loss: actor_loss.to_vec1::<f32>()?,
            mean_q,
        })
    }

    /// The actors' deterministic actions for one observation per agent ([agents × obs_len]
    /// in, [agents × act_len] out), in [−1, 1].
    pub fn act(&self, obs: &[f32]) -> Result<Vec<f32>> {
        let x = Tensor::from_slice(obs, (self.agents, 1, self.obs_len), &self.dev)?;
        self.actor
            .forward(&x)?
            .tanh()?
            .flatten_all()?
            .to_vec1::<f32>()
    }

    /// The float type used throughout.
    pub fn dtype(&self) -> DType {
        DType::F32
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;

    fn batch(n: usize, a: usize, o: usize, u: usize, terminal: bool, seed: u64) -> Batch {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut f = |k: usize, lo: f32, hi: f32| {
            (0..k)
                .map(|_| rng.random_range(lo..hi))
                .collect::<Vec<f32>>()
        };
        Batch {
            len: n,
            obs: f(n * a * o, -1.0, 1.0),
            act: f(n * a * u, -1.0, 1.0),
            rew: f(n * a, -1.0, 1.0),
            next_obs: f(n * a * o, -1.0, 1.0),
            not_done: vec![if terminal { 0.0 } else { 1.0 }; n],
        }
    }

    fn model(a: usize, o: usize, u: usize, seed: u64) -> Maddpg {
        let cfg = MaddpgConfig {
            hidden: 8,
            ..MaddpgConfig::default()
        };
        Maddpg::new(a, o, u, &cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }

    #[test]
    fn soft_update_with_tau_one_copies() {
        let m = model(2, 3, 2, 1);
        let other = model(2, 3, 2, 2);
        m.target_actor.soft_update(&other.actor, 1.0).unwrap();
        for (t, s) in m.target_actor.vars().iter().zip(other.actor.vars()) {
            let d = (t.as_tensor() - s.as_tensor())
                .unwrap()
                .abs()
                .unwrap()
                .max_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert_eq!(d, 0.0);
        }
    }

    #[test]
    fn td_target_masks_terminated_transitions_only() {
        let m = model(2, 3, 2, 1);
        let done = batch(4, 2, 3, 2, true, 5);
        let y = m
            .td_target(&done)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        // y[agent][row] = r[row][agent] when terminated.
        for ag in 0..2 {
            for row in 0..4 {
                assert_eq!(y[ag * 4 + row], done.rew[row * 2 + ag]);
            }
        }
        let open = Batch {
            not_done: vec![1.0; 4],
            ..done.clone()
        };
        let y2 = m
            .td_target(&open)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!(
            y.iter().zip(&y2).any(|(a, b)| (a - b).abs() > 1e-6),
            "bootstrap missing"
        );
    }

    #[test]
    fn first_adam_step_moves_the_critic_output_bias_by_lr_against_the_gradient() {
        // Reference computation: loss_i = mean_b (q_ib − y_ib)², q = h·W3 + b3, so
        // ∂loss_i/∂b3_i = 2 · mean_b (q_ib − y_ib). Adam's first step is
        // lr · m̂/(√v̂ + ε) = lr · g/(|g| + ε): the bias moves by lr against sign(g)
        // (gradient clipping only rescales g, which does not change the step).
        let mut m = model(3, 4, 2, 9);
        let b = batch(16, 3, 4, 2, false, 11);
        let q = m
            .q_values(&b)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let y = m
            .td_target(&b)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let before = m.critic.layers[2]
            .b
            .as_tensor()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let lr = m.critic_opt.lr as f32;
        m.update(&b).unwrap();
        let after = m.critic.layers[2]
            .b
            .as_tensor()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        for ag in 0..3 {
            let g: f32 = 2.0
                * (0..16)
                    .map(|r| q[ag * 16 + r] - y[ag * 16 + r])
                    .sum::<f32>()
                / 16.0;
            let want = before[ag] - lr * g.signum();
            assert!(
                (after[ag] - want).abs() < 1e-5,
                "agent {ag}: {} -> {} (g {g})",
                before[ag],
                after[ag]
            );
        }
    }

    #[test]
    fn same_seed_same_update() {
        let run = || {
            let mut m = model(2, 3, 2, 4);
            let b = batch(32, 2, 3, 2, false, 6);
            let s = m.update(&b).unwrap();
            (s, m.act(&b.obs[..6]).unwrap())
        };
        assert_eq!(run(), run());
    }
}
