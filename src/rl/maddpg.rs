//! The MADDPG update (Lowe et al. 2017) for all agents at once, on the hand-written
//! networks of `mlp.rs`: per-agent deterministic actors on their own observations,
//! per-agent centralised critics on every observation and action, target networks with
//! soft updates.
//!
//! One update on a minibatch (shared by the agents):
//! - critic i: y = r_i + γ · (1 − terminated) · Q'_i(s', μ'_1(o'_1), …, μ'_N(o'_N)),
//!   loss_i = mean (Q_i(s, a) − y)²; truncated transitions bootstrap (only termination masks);
//! - actor i (after the critic step, as openai/maddpg): loss_i = −mean Q_i(s, a_1, …,
//!   μ_i(o_i), …, a_N) + 10⁻³ · mean(pre-tanh output²);
//! - both with Adam, gradients clipped per agent to `grad_clip`; then θ' ← τθ + (1 − τ)θ'.
//!
//! After the target actions, every agent's update touches only that agent's networks, so
//! agents run in parallel on rayon; each agent's arithmetic is sequential, so the result
//! is bit-identical for any thread count.

#![forbid(unsafe_code)]

use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::config::{Algorithm, MaddpgConfig};
use super::mlp::{
    backward, forward, soft_update, Activations, Adam, BackwardWants, Mlp, MlpShape, View,
};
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

/// One agent's scratch buffers, kept between updates.
#[derive(Debug, Clone, Default)]
struct Work {
    critic: Activations,
    actor: Activations,
    y: Vec<f32>,
    dy: Vec<f32>,
    cgrad: Vec<f32>,
    agrad: Vec<f32>,
    joint: Vec<f32>,
    dmu: Vec<f32>,
    mu: Vec<f32>,
}

/// What every agent's part of one update reads: the batch, the joint inputs, the
/// shapes, hyper-parameters and each optimiser's (lr, clip, step).
struct StepContext<'a> {
    b: &'a Batch,
    /// Joint (observations, actions) rows of the batch.
    s: &'a [f32],
    sv: View<'a>,
    /// The same on next observations and the target actors' actions.
    snv: View<'a>,
    agents: usize,
    obs_len: usize,
    act_len: usize,
    obs_row: usize,
    critic_shape: MlpShape,
    actor_shape: MlpShape,
    gamma: f32,
    tau: f32,
    actor_reg: f32,
    critic_adam: (f64, f64, u64),
    actor_adam: (f64, f64, u64),
    actor_step: bool,
}

impl StepContext<'_> {
    /// Agent `ag.i`'s update: TD targets, a step of its critic (and twin), then, on an
    /// actor step, its actor and the soft updates of its targets; (critic loss, actor
    /// loss or NaN, mean Q).
    fn agent_update(&self, ag: AgentSlices) -> (f32, f32, f32) {
        let AgentSlices {
            i,
            mut twin,
            critic,
            cm,
            cv,
            target_critic,
            actor,
            am,
            av,
            target_actor,
            work: w,
        } = ag;
        self.td_targets(
            i,
            target_critic,
            twin.as_ref().map(|t| &*t.target_critic),
            w,
        );
        if let Some(tw) = twin.as_mut() {
            self.critic_step(tw.critic, tw.cm, tw.cv, w);
        }
        let (closs, mean_q) = self.critic_step(critic, cm, cv, w);
        if !self.actor_step {
            return (closs, f32::NAN, mean_q);
        }
        let aloss = self.actor_update(i, critic, actor, am, av, w);
        soft_update(target_actor, actor, self.tau);
        soft_update(target_critic, critic, self.tau);
        if let Some(tw) = twin {
            soft_update(tw.target_critic, tw.critic, self.tau);
        }
        (closs, aloss, mean_q)
    }

    /// y = r_i + γ·(1 − terminated)·Q′_i(s′, μ′(o′)) into `w.y`, with the smaller of the
    /// twin target critics under MATD3.
    fn td_targets(&self, i: usize, target: &[f32], twin_target: Option<&[f32]>, w: &mut Work) {
        let (cs, n) = (self.critic_shape, self.b.len);
        forward(target, cs, self.snv, &mut w.critic);
        if let Some(t2) = twin_target {
            w.mu.clear();
            w.mu.extend_from_slice(&w.critic.y);
            forward(t2, cs, self.snv, &mut w.critic);
            for (q2, q1) in w.critic.y.iter_mut().zip(&w.mu) {
                *q2 = q2.min(*q1);
            }
        }
        let (a, b, gamma) = (self.agents, self.b, self.gamma);
        w.y.clear();
        w.y.extend((0..n).map(|r| b.rew[r * a + i] + gamma * b.not_done[r] * w.critic.y[r]));
    }

    /// One Adam step of critic `p` on the mean squared error against `w.y`; its loss
    /// before the step and mean Q.
    fn critic_step(&self, p: &mut [f32], m: &mut [f32], v: &mut [f32], w: &mut Work) -> (f32, f32) {
        let (cs, n) = (self.critic_shape, self.b.len);
        forward(p, cs, self.sv, &mut w.critic);
        let q = &w.critic.y;
        let mean_q = q.iter().sum::<f32>() / n as f32;
        let closs = q
            .iter()
            .zip(&w.y)
            .map(|(q, y)| (q - y) * (q - y))
            .sum::<f32>()
            / n as f32;
        w.dy.clear();
        w.dy.extend(q.iter().zip(&w.y).map(|(q, y)| 2.0 * (q - y) / n as f32));
        w.cgrad.resize(cs.len(), 0.0);
        backward(
            p,
            cs,
            self.sv,
            &mut w.critic,
            &w.dy,
            BackwardWants {
                grad: Some(&mut w.cgrad),
                input: None,
            },
        );
        let (lr, clip, t) = self.critic_adam;
        Adam::step_agent(lr, clip, t, p, &w.cgrad, m, v);
        (closs, mean_q)
    }

    /// One Adam step of agent `i`'s actor on −Q_i(s, a_1, …, μ_i(o_i), …, a_N) plus the
    /// pre-tanh penalty (its own action from the policy, the others' from the batch);
    /// the loss before the step.
    fn actor_update(
        &self,
        i: usize,
        critic: &[f32],
        actor: &mut [f32],
        am: &mut [f32],
        av: &mut [f32],
        w: &mut Work,
    ) -> f32 {
        let (cs, ash, n) = (self.critic_shape, self.actor_shape, self.b.len);
        let (o, u, ao) = (self.obs_len, self.act_len, self.obs_row);
        let jl = self.sv.cols;
        let ov = View::rows(&self.b.obs[i * o..], n, o, ao);
        forward(actor, ash, ov, &mut w.actor);
        w.mu.clear();
        w.mu.extend(w.actor.y.iter().map(|p| p.tanh()));
        w.joint.clear();
        w.joint.extend_from_slice(self.s);
        let c0 = ao + i * u;
        for r in 0..n {
            w.joint[r * jl + c0..r * jl + c0 + u].copy_from_slice(&w.mu[r * u..(r + 1) * u]);
        }
        let jv = View::rows(&w.joint, n, jl, jl);
        forward(critic, cs, jv, &mut w.critic);
        let pre = &w.actor.y;
        let reg = pre.iter().map(|p| p * p).sum::<f32>() / (n * u) as f32;
        let aloss = -w.critic.y.iter().sum::<f32>() / n as f32 + self.actor_reg * reg;
        w.dy.clear();
        w.dy.resize(n, -1.0 / n as f32);
        w.dmu.resize(n * u, 0.0);
        let input = Some((&mut w.dmu[..], (c0, u)));
        let want = BackwardWants { grad: None, input };
        backward(critic, cs, jv, &mut w.critic, &w.dy, want);
        let scale = 2.0 * self.actor_reg / (n * u) as f32;
        for ((d, m), p) in w.dmu.iter_mut().zip(&w.mu).zip(pre) {
            *d = *d * (1.0 - m * m) + scale * p;
        }
        w.agrad.resize(ash.len(), 0.0);
        let want = BackwardWants {
            grad: Some(&mut w.agrad),
            input: None,
        };
        backward(actor, ash, ov, &mut w.actor, &w.dmu, want);
        let (lr, clip, t) = self.actor_adam;
        Adam::step_agent(lr, clip, t, actor, &w.agrad, am, av);
        aloss
    }
}

/// Actors, critics, their targets and optimisers for `agents` agents.
#[derive(Debug, Clone)]
pub struct Maddpg {
    /// Agents.
    pub agents: usize,
    /// Observation slots the critics see (agents, or more: the observations of robots
    /// without an actor, such as a scripted criminal, stored after the agents').
    pub observed: usize,
    /// Observation length per agent.
    pub obs_len: usize,
    /// Action length per agent.
    pub act_len: usize,
    /// Actors (tanh applied to their output).
    pub actor: Mlp,
    /// Centralised critics.
    pub critic: Mlp,
    /// Target actors.
    pub target_actor: Mlp,
    /// Target critics.
    pub target_critic: Mlp,
    /// Actor optimiser.
    pub actor_opt: Adam,
    /// Critic optimiser.
    pub critic_opt: Adam,
    gamma: f32,
    tau: f32,
    /// MATD3: `critic` (and its target and moments) holds 2 × agents networks, agent i's
    /// twin at index agents + i.
    pub twin: bool,
    actor_reg: f32,
    target_noise: f32,
    target_noise_clip: f32,
    work: Vec<Work>,
    s: Vec<f32>,
    s_next: Vec<f32>,
}

/// One agent's twin critic (MATD3) during an update.
struct TwinSlices<'a> {
    critic: &'a mut [f32],
    cm: &'a mut [f32],
    cv: &'a mut [f32],
    target_critic: &'a mut [f32],
}

/// One agent's share of the model during an update.
struct AgentSlices<'a> {
    i: usize,
    twin: Option<TwinSlices<'a>>,
    critic: &'a mut [f32],
    cm: &'a mut [f32],
    cv: &'a mut [f32],
    target_critic: &'a mut [f32],
    actor: &'a mut [f32],
    am: &'a mut [f32],
    av: &'a mut [f32],
    target_actor: &'a mut [f32],
    work: &'a mut Work,
}

impl Maddpg {
    /// Fresh networks from `rng` (targets start as copies). Draws actor weights, then
    /// critic weights, in the order of `CandleMaddpg::new` (feature `candle-ref`).
    pub fn new(
        agents: usize,
        obs_len: usize,
        act_len: usize,
        cfg: &MaddpgConfig,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        Self::with_observed(agents, agents, obs_len, act_len, cfg, rng)
    }

    /// As [`Maddpg::new`], with critics that see `observed` ≥ `agents` observation slots:
    /// every agent's, then those of robots without an actor (a scripted criminal), so that
    /// the centralised critic sees the full state whatever the actors see.
    pub fn with_observed(
        agents: usize,
        observed: usize,
        obs_len: usize,
        act_len: usize,
        cfg: &MaddpgConfig,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        assert!(observed >= agents, "the critics see at least every agent");
        let joint = observed * obs_len + agents * act_len;
        let actor = Mlp::new(
            agents,
            MlpShape {
                inp: obs_len,
                hidden: cfg.hidden,
                out: act_len,
            },
            rng,
        );
        let twin = cfg.algorithm == Algorithm::Matd3;
        let critic = Mlp::new(
            if twin { 2 * agents } else { agents },
            MlpShape {
                inp: joint,
                hidden: cfg.hidden,
                out: 1,
            },
            rng,
        );
        Self {
            agents,
            observed,
            obs_len,
            act_len,
            actor_opt: Adam::new(actor.params.len(), cfg.lr, cfg.grad_clip),
            critic_opt: Adam::new(critic.params.len(), cfg.lr, cfg.grad_clip),
            target_actor: actor.clone(),
            target_critic: critic.clone(),
            actor,
            critic,
            gamma: cfg.gamma as f32,
            tau: cfg.tau as f32,
            twin,
            actor_reg: cfg.actor_reg as f32,
            target_noise: cfg.target_noise as f32,
            target_noise_clip: cfg.target_noise_clip as f32,
            work: vec![Work::default(); agents],
            s: Vec::new(),
            s_next: Vec::new(),
        }
    }

    fn joint_len(&self) -> usize {
        self.obs_row() + self.agents * self.act_len
    }

    /// Width of one replay row of observations (every observed slot).
    fn obs_row(&self) -> usize {
        self.observed * self.obs_len
    }

    /// Rows [every observed slot's obs, actions of every agent] into `dst`.
    fn fill_joint(dst: &mut Vec<f32>, n: usize, obs: &[f32], act: &[f32], ao: usize, au: usize) {
        dst.clear();
        for r in 0..n {
            dst.extend_from_slice(&obs[r * ao..(r + 1) * ao]);
            dst.extend_from_slice(&act[r * au..(r + 1) * au]);
        }
    }

    /// Agent j's observation rows inside a [n × observed·obs_len] block.
    fn obs_view<'a>(&self, obs: &'a [f32], n: usize, j: usize) -> View<'a> {
        let ao = self.obs_row();
        View::rows(&obs[j * self.obs_len..], n, self.obs_len, ao)
    }

    /// The target actors' actions on `next_obs`, [n × agents·act_len], in [−1, 1]; with
    /// `noise` (MATD3's target policy smoothing, standard normal draws in the same
    /// layout) each action moves by clip(target_noise · z, ±target_noise_clip), then is
    /// clipped to [−1, 1].
    fn smoothed_target_actions(
        &mut self,
        next_obs: &[f32],
        n: usize,
        noise: Option<&[f32]>,
    ) -> Vec<f32> {
        let mut out = self.target_actions(next_obs, n);
        if let Some(z) = noise {
            let (sd, c) = (self.target_noise, self.target_noise_clip);
            for (x, z) in out.iter_mut().zip(z) {
                *x = (*x + (sd * z).clamp(-c, c)).clamp(-1.0, 1.0);
            }
        }
        out
    }

    /// The target actors' actions on `next_obs`, [n × agents·act_len], in [−1, 1].
    fn target_actions(&mut self, next_obs: &[f32], n: usize) -> Vec<f32> {
        let (a, u) = (self.agents, self.act_len);
        let views: Vec<View> = (0..a).map(|j| self.obs_view(next_obs, n, j)).collect();
        let shape = self.target_actor.shape;
        let ta = &self.target_actor;
        self.work
            .par_iter_mut()
            .zip(views)
            .enumerate()
            .for_each(|(j, (w, x))| {
                forward(ta.agent(j), shape, x, &mut w.actor);
                w.actor.y.iter_mut().for_each(|v| *v = v.tanh());
            });
        let mut out = vec![0f32; n * a * u];
        for (j, w) in self.work.iter().enumerate() {
            for r in 0..n {
                out[r * a * u + j * u..r * a * u + (j + 1) * u]
                    .copy_from_slice(&w.actor.y[r * u..(r + 1) * u]);
            }
        }
        out
    }

    /// The TD targets y, [agents × n] (agent-major), for `b` (MATD3: the smaller of the
    /// twin target critics, on target actions smoothed with `noise`).
    pub fn td_target(&mut self, b: &Batch, noise: Option<&[f32]>) -> Vec<f32> {
        let n = b.len;
        let na = self.smoothed_target_actions(&b.next_obs, n, noise);
        let (ao, au, jl) = (self.obs_row(), self.agents * self.act_len, self.joint_len());
        let mut s_next = Vec::new();
        Self::fill_joint(&mut s_next, n, &b.next_obs, &na, ao, au);
        let mut out = Vec::with_capacity(self.agents * n);
        let mut act = Activations::default();
        for i in 0..self.agents {
            forward(
                self.target_critic.agent(i),
                self.target_critic.shape,
                View::rows(&s_next, n, jl, jl),
                &mut act,
            );
            let mut q = act.y.clone();
            if self.twin {
                forward(
                    self.target_critic.agent(self.agents + i),
                    self.target_critic.shape,
                    View::rows(&s_next, n, jl, jl),
                    &mut act,
                );
                for (a, b) in q.iter_mut().zip(&act.y) {
                    *a = a.min(*b);
                }
            }
            for (r, q) in q.iter().enumerate() {
                out.push(b.rew[r * self.agents + i] + self.gamma * b.not_done[r] * q);
            }
        }
        out
    }

    /// Q_i(s, a) of the current critics on the batch's own actions, [agents × n].
    pub fn q_values(&self, b: &Batch) -> Vec<f32> {
        let n = b.len;
        let (ao, au, jl) = (self.obs_row(), self.agents * self.act_len, self.joint_len());
        let mut s = Vec::new();
        Self::fill_joint(&mut s, n, &b.obs, &b.act, ao, au);
        let mut act = Activations::default();
        let mut out = Vec::with_capacity(self.agents * n);
        for i in 0..self.agents {
            forward(
                self.critic.agent(i),
                self.critic.shape,
                View::rows(&s, n, jl, jl),
                &mut act,
            );
            out.extend_from_slice(&act.y);
        }
        out
    }

    /// One MADDPG update of every agent on `b`.
    pub fn update(&mut self, b: &Batch) -> UpdateStats {
        self.update_with(b, None, true)
    }

    /// One update of every agent on `b`. MATD3 (with twin critics): both critics regress
    /// on r + γ·min(Q′₁, Q′₂)(s′, μ′(o′) smoothed with `noise`); the actor (on Q₁) and every
    /// target network step only when `actor_step` (the policy delay).
    pub fn update_with(
        &mut self,
        b: &Batch,
        noise: Option<&[f32]>,
        actor_step: bool,
    ) -> UpdateStats {
        let n = b.len;
        let (ao, au) = (self.obs_row(), self.agents * self.act_len);
        let na = self.smoothed_target_actions(&b.next_obs, n, noise);
        let mut s = std::mem::take(&mut self.s);
        let mut s_next = std::mem::take(&mut self.s_next);
        Self::fill_joint(&mut s, n, &b.obs, &b.act, ao, au);
        Self::fill_joint(&mut s_next, n, &b.next_obs, &na, ao, au);
        self.critic_opt.t += 1;
        if actor_step {
            self.actor_opt.t += 1;
        }
        let jl = self.joint_len();
        let ctx = StepContext {
            b,
            s: &s,
            sv: View::rows(&s, n, jl, jl),
            snv: View::rows(&s_next, n, jl, jl),
            agents: self.agents,
            obs_len: self.obs_len,
            act_len: self.act_len,
            obs_row: ao,
            critic_shape: self.critic.shape,
            actor_shape: self.actor.shape,
            gamma: self.gamma,
            tau: self.tau,
            actor_reg: self.actor_reg,
            critic_adam: (self.critic_opt.lr, self.critic_opt.clip, self.critic_opt.t),
            actor_adam: (self.actor_opt.lr, self.actor_opt.clip, self.actor_opt.t),
            actor_step,
        };
        let stats: Vec<(f32, f32, f32)> = self
            .agent_slices()
            .into_par_iter()
            .map(|ag| ctx.agent_update(ag))
            .collect();
        self.s = s;
        self.s_next = s_next;
        UpdateStats {
            critic_loss: stats.iter().map(|s| s.0).collect(),
            actor_loss: stats.iter().map(|s| s.1).collect(),
            mean_q: stats.iter().map(|s| s.2).collect(),
        }
    }

    /// Every agent's share of the parameters, moments, targets and scratch buffers, as
    /// disjoint slices (its twin critic's too under MATD3).
    fn agent_slices(&mut self) -> Vec<AgentSlices<'_>> {
        let a = self.agents;
        let (pc, pa) = (self.critic.shape.len(), self.actor.shape.len());
        let split = a * pc;
        let (c1, c2) = self.critic.params.split_at_mut(split);
        let (m1, m2) = self.critic_opt.m.split_at_mut(split);
        let (v1, v2) = self.critic_opt.v.split_at_mut(split);
        let (t1, t2) = self.target_critic.params.split_at_mut(split);
        let mut twins: Vec<Option<TwinSlices>> = if self.twin {
            c2.chunks_mut(pc)
                .zip(m2.chunks_mut(pc))
                .zip(v2.chunks_mut(pc))
                .zip(t2.chunks_mut(pc))
                .map(|(((critic, cm), cv), target_critic)| {
                    Some(TwinSlices {
                        critic,
                        cm,
                        cv,
                        target_critic,
                    })
                })
                .collect()
        } else {
            (0..a).map(|_| None).collect()
        };
        c1.chunks_mut(pc)
            .zip(m1.chunks_mut(pc))
            .zip(v1.chunks_mut(pc))
            .zip(t1.chunks_mut(pc))
            .zip(self.actor.params.chunks_mut(pa))
            .zip(self.actor_opt.m.chunks_mut(pa))
            .zip(self.actor_opt.v.chunks_mut(pa))
            .zip(self.target_actor.params.chunks_mut(pa))
            .zip(self.work.iter_mut())
            .enumerate()
            .map(
                |(
                    i,
                    (
                        (((((((critic, cm), cv), target_critic), actor), am), av), target_actor),
                        work,
                    ),
                )| AgentSlices {
                    i,
                    twin: twins[i].take(),
                    critic,
                    cm,
                    cv,
                    target_critic,
                    actor,
                    am,
                    av,
                    target_actor,
                    work,
                },
            )
            .collect()
    }

    /// The actors' deterministic actions for one observation per agent ([agents × obs_len]
    /// in, [agents × act_len] out), in [−1, 1].
    pub fn act(&self, obs: &[f32]) -> Vec<f32> {
        let mut out = vec![0f32; self.agents * self.act_len];
        let mut scratch = vec![0f32; 2 * self.actor.shape.hidden];
        act_with(&self.actor, obs, &mut out, &mut scratch);
        out
    }
}

/// Every agent's deterministic action from `actor` for one observation each, into `out`.
pub fn act_with(actor: &Mlp, obs: &[f32], out: &mut [f32], scratch: &mut [f32]) {
    let (o, u) = (actor.shape.inp, actor.shape.out);
    for j in 0..actor.agents {
        let y = &mut out[j * u..(j + 1) * u];
        actor.forward_one(j, &obs[j * o..(j + 1) * o], y, scratch);
        y.iter_mut().for_each(|v| *v = v.tanh());
    }
}

#[cfg(test)]
mod tests {
    #[cfg(feature = "candle-ref")]
    use candle_core::Tensor;
    use rand::{Rng, SeedableRng};

    #[cfg(feature = "candle-ref")]
    use super::super::CandleMaddpg;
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
            not_done: (0..n)
                .map(|r| if terminal || r % 3 == 0 { 0.0 } else { 1.0 })
                .collect(),
        }
    }

    fn cfg() -> MaddpgConfig {
        MaddpgConfig {
            hidden: 8,
            ..MaddpgConfig::default()
        }
    }

    fn model(a: usize, o: usize, u: usize, seed: u64) -> Maddpg {
        Maddpg::new(a, o, u, &cfg(), &mut ChaCha8Rng::seed_from_u64(seed))
    }

    #[test]
    fn matd3_target_uses_the_smaller_twin_and_the_smoothed_target_action() {
        let (a, o, u, n) = (2, 3, 2, 5);
        let c = MaddpgConfig {
            hidden: 8,
            algorithm: Algorithm::Matd3,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            ..MaddpgConfig::default()
        };
        let mut m = Maddpg::new(a, o, u, &c, &mut ChaCha8Rng::seed_from_u64(4));
        assert_eq!(m.critic.agents, 2 * a);
        let b = batch(n, a, o, u, false, 8);
        // Large draws hit the clip (±0.5 after × 0.2 needs |z| > 2.5), small ones do not.
        let z: Vec<f32> = (0..n * a * u)
            .map(|k| [3.0, -0.4, 1.0, -4.0, 0.0][k % 5])
            .collect();
        let y = m.td_target(&b, Some(&z));
        // By hand, one row and one agent at a time, with the batch-1 forward.
        let mut scratch = vec![0f32; 64];
        let mut twins_differ = 0;
        for r in 0..n {
            let mut na = vec![0f32; a * u];
            for j in 0..a {
                let mut mu = [0f32; 2];
                let x = &b.next_obs[(r * a + j) * o..(r * a + j + 1) * o];
                m.target_actor.forward_one(j, x, &mut mu, &mut scratch);
                for k in 0..u {
                    let e = (0.2f32 * z[r * a * u + j * u + k]).clamp(-0.5, 0.5);
                    na[j * u + k] = (mu[k].tanh() + e).clamp(-1.0, 1.0);
                }
            }
            let mut joint = b.next_obs[r * a * o..(r + 1) * a * o].to_vec();
            joint.extend_from_slice(&na);
            for i in 0..a {
                let (mut q1, mut q2) = ([0f32], [0f32]);
                m.target_critic
                    .forward_one(i, &joint, &mut q1, &mut scratch);
                m.target_critic
                    .forward_one(a + i, &joint, &mut q2, &mut scratch);
                twins_differ += usize::from(q1[0] != q2[0]);
                let want = b.rew[r * a + i] + 0.95 * b.not_done[r] * q1[0].min(q2[0]);
                let got = y[i * n + r];
                assert!(
                    (got - want).abs() < 1e-5,
                    "agent {i} row {r}: {got} vs {want}"
                );
            }
        }
        assert_eq!(twins_differ, n * a, "the twins must be different networks");
        // Without the noise the target differs (the smoothing is applied).
        let y0 = m.td_target(&b, None);
        assert!(y.iter().zip(&y0).any(|(p, q)| (p - q).abs() > 1e-4));
    }

    #[test]
    fn matd3_delays_the_actor_and_the_targets() {
        let c = MaddpgConfig {
            hidden: 8,
            algorithm: Algorithm::Matd3,
            ..MaddpgConfig::default()
        };
        let mut m = Maddpg::new(2, 3, 2, &c, &mut ChaCha8Rng::seed_from_u64(4));
        let b = batch(6, 2, 3, 2, false, 8);
        let z = vec![0.1f32; 6 * 2 * 2];
        let (actor, critic, target) = (
            m.actor.params.clone(),
            m.critic.params.clone(),
            m.target_critic.params.clone(),
        );
        let s = m.update_with(&b, Some(&z), false);
        assert_eq!(m.actor.params, actor, "no actor step on a delayed update");
        assert_eq!(
            m.target_critic.params, target,
            "no target step on a delayed update"
        );
        assert_ne!(
            m.critic.params[..critic.len() / 2],
            critic[..critic.len() / 2]
        );
        assert_ne!(
            m.critic.params[critic.len() / 2..],
            critic[critic.len() / 2..]
        );
        assert!(s.actor_loss.iter().all(|x| x.is_nan()));
        m.update_with(&b, Some(&z), true);
        assert_ne!(m.actor.params, actor);
        assert_ne!(m.target_critic.params, target);
        assert_eq!((m.critic_opt.t, m.actor_opt.t), (2, 1));
    }

    #[test]
    fn soft_update_with_tau_one_copies() {
        let mut m = model(2, 3, 2, 1);
        let other = model(2, 3, 2, 2);
        assert_ne!(m.target_actor.params, other.actor.params);
        m.target_actor.soft_update(&other.actor, 1.0);
        assert_eq!(m.target_actor.params, other.actor.params);
    }

    #[test]
    fn td_target_masks_terminated_transitions_only() {
        let mut m = model(2, 3, 2, 1);
        let done = batch(4, 2, 3, 2, true, 5);
        let y = m.td_target(&done, None);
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
        let y2 = m.td_target(&open, None);
        assert!(
            y.iter().zip(&y2).all(|(a, b)| (a - b).abs() > 1e-7),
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
        let q = m.q_values(&b);
        let y = m.td_target(&b, None);
        let pc = m.critic.shape.len();
        let before: Vec<f32> = (0..3).map(|i| m.critic.params[i * pc + pc - 1]).collect();
        let lr = m.critic_opt.lr as f32;
        m.update(&b);
        for ag in 0..3 {
            let g: f32 = 2.0
                * (0..16)
                    .map(|r| q[ag * 16 + r] - y[ag * 16 + r])
                    .sum::<f32>()
                / 16.0;
            let want = before[ag] - lr * g.signum();
            let after = m.critic.params[ag * pc + pc - 1];
            assert!(
                (after - want).abs() < 1e-5,
                "agent {ag}: {} -> {after} (g {g})",
                before[ag],
            );
        }
    }

    #[cfg(feature = "candle-ref")]
    fn flat(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    }

    /// The candle model's parameters in our layout (per agent W1 b1 W2 b2 W3 b3).
    #[cfg(feature = "candle-ref")]
    fn candle_params(m: &super::super::BatchedMlp) -> Vec<f32> {
        let agents = m.layers[0].w.as_tensor().dims()[0];
        let layers: Vec<(Vec<f32>, Vec<f32>)> = m
            .layers
            .iter()
            .map(|l| (flat(l.w.as_tensor()), flat(l.b.as_tensor())))
            .collect();
        let mut out = Vec::new();
        for a in 0..agents {
            for (w, b) in &layers {
                let (wl, bl) = (w.len() / agents, b.len() / agents);
                out.extend_from_slice(&w[a * wl..(a + 1) * wl]);
                out.extend_from_slice(&b[a * bl..(a + 1) * bl]);
            }
        }
        out
    }

    #[cfg(feature = "candle-ref")]
    fn close(a: &[f32], b: &[f32], tol: f32, what: &str) {
        assert_eq!(a.len(), b.len(), "{what}");
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tol, "{what}[{k}]: {x} vs {y}");
        }
    }

    #[test]
    #[cfg(feature = "candle-ref")]
    fn three_updates_equal_candles_autograd_reference() {
        let (a, o, u) = (3, 5, 2);
        let cfg = MaddpgConfig {
            hidden: 16,
            lr: 1e-3,
            tau: 0.1,
            ..MaddpgConfig::default()
        };
        let mut ours = Maddpg::new(a, o, u, &cfg, &mut ChaCha8Rng::seed_from_u64(4));
        let mut theirs =
            CandleMaddpg::new(a, o, u, &cfg, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
        close(
            &ours.actor.params,
            &candle_params(&theirs.actor),
            0.0,
            "init actor",
        );
        close(
            &ours.critic.params,
            &candle_params(&theirs.critic),
            0.0,
            "init critic",
        );
        for step in 0..3 {
            let b = batch(64, a, o, u, false, 20 + step);
            let s1 = ours.update(&b);
            let s2 = theirs.update(&b).unwrap();
            close(&s1.critic_loss, &s2.critic_loss, 1e-4, "critic loss");
            close(&s1.actor_loss, &s2.actor_loss, 1e-4, "actor loss");
            close(&s1.mean_q, &s2.mean_q, 1e-4, "mean q");
            // Adam normalises the step, so parameters agree to a small fraction of lr.
            close(
                &ours.critic.params,
                &candle_params(&theirs.critic),
                2e-5,
                "critic",
            );
            close(
                &ours.actor.params,
                &candle_params(&theirs.actor),
                2e-5,
                "actor",
            );
            close(
                &ours.target_critic.params,
                &candle_params(&theirs.target_critic),
                2e-5,
                "target critic",
            );
        }
        let obs: Vec<f32> = (0..a * o).map(|k| (k as f32 * 0.3).cos()).collect();
        close(&ours.act(&obs), &theirs.act(&obs).unwrap(), 1e-5, "act");
    }

    #[test]
    fn updates_are_identical_on_one_and_two_threads() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut m = model(3, 4, 2, 4);
                let stats: Vec<UpdateStats> = (0..3)
                    .map(|k| m.update(&batch(32, 3, 4, 2, false, k)))
                    .collect();
                (stats, m.actor.params, m.critic.params, m.critic_opt.v)
            })
        };
        assert_eq!(run(1), run(2));
    }
}
