//! The reference MADDPG update on candle's autograd, which the hand-written update in
//! [`super::Maddpg`] is tested against. The update (Lowe et al. 2017) for all agents at once: per-agent deterministic
//! actors on their own observations, per-agent centralised critics on every observation
//! and action, target networks with soft updates.
//!
//! One update on a minibatch (shared by the agents):
//! - critic i: y = r_i + γ · (1 − terminated) · Q'_i(s', μ'_1(o'_1), …, μ'_N(o'_N)),
//!   loss_i = mean (Q_i(s, a) − y)²; truncated transitions bootstrap (only termination masks);
//! - actor i (after the critic step, as openai/maddpg): loss_i = −mean Q_i(s, a_1, …,
//!   μ_i(o_i), …, a_N) + 10⁻³ · mean(pre-tanh output²);
//! - both with Adam, gradients clipped per agent to `grad_clip`; then θ' ← τθ + (1 − τ)θ'.

#![forbid(unsafe_code)]

use candle_core::{DType, Device, Result, Tensor};
use rand_chacha::ChaCha8Rng;

use super::config::MaddpgConfig;
use super::maddpg::UpdateStats;
use super::nets::{BatchedMlp, CandleAdam};
use super::replay::Batch;

/// Actors, critics, their targets and optimisers for `agents` agents.
#[derive(Debug)]
pub struct CandleMaddpg {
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
    pub actor_opt: CandleAdam,
    /// Critic optimiser.
    pub critic_opt: CandleAdam,
    gamma: f64,
    tau: f64,
    /// [agents, act_len, agents·act_len]: places agent i's action in its slot of the joint action.
    selector: Tensor,
    /// [agents, 1, agents·act_len]: 1 − (agent i's slot).
    keep: Tensor,
    dev: Device,
}

impl CandleMaddpg {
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
        let actor_opt = CandleAdam::new(&actor.vars(), cfg.lr, cfg.grad_clip)?;
        let critic_opt = CandleAdam::new(&critic.vars(), cfg.lr, cfg.grad_clip)?;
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
