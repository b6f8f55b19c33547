//! MAPPO on batched worlds: each iteration plays `ppo.worlds` whole episodes at once, one
//! world each, on the rayon pool with the policy frozen, then takes one PPO update
//! (several epochs of minibatches) on everything they saw.
//!
//! - Actors: a Gaussian policy, mean tanh(MLP(obs, robot-type one-hot)), a
//!   state-independent log-std per network; the sample is clipped to the action box by
//!   the environment and its log-probability is the unclipped Gaussian's (the clip is
//!   part of the environment, as in MAPPO's and CleanRL's continuous PPO).
//! - Critics: centralised, on the full state (every agent's observation, the scripted
//!   criminal's included) and the agent's one-hot, predicting normalised returns
//!   ([`ValueNorm`]); GAE(λ) on whole episodes, bootstrapping only on truncation.
//! - Sharing (`ppo.share`): one network for all police, one per robot type, or one per
//!   robot; a learned criminal has its own pair (self-play with the same algorithm).
//! - Demonstrated actions (the scripted police of `learn.demo_episodes`, the scripted
//!   criminal standing in for a learned one in the opening `scripted_criminal_episodes`)
//!   are cloned (−log π(a_demo)), not treated as the policy's own; in the later
//!   episodes where the scripted criminal stands in (`scripted_criminal_every`) the
//!   learned criminal's rows are left out, so that it does not learn to imitate it.
//!
//! Episodes are whole inside an iteration, so a checkpoint between iterations holds no
//! world state, and each episode draws its actions from a stream of its own seed: the
//! same run seed gives the same files at any thread count.

#![forbid(unsafe_code)]

use std::sync::Arc;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::config::MaddpgConfig;
use super::env::{RewardSpec, TrainEnv};
use super::learn::{Demonstrator, LearnConfig};
use super::maddpg::UpdateStats;
use super::mlp::{self, Activations, Adam, BackwardWants, Mlp, MlpShape, View};
use super::ppo::{self, PpoConfig, Share, ValueNorm};
use super::train::{CriminalMode, EpisodeRecord};
use crate::db::RobotTypeId;
use crate::sim::{episode_seed, Arena};

/// Action dimensions.
const ACT: usize = 2;
/// Salt of each episode's action-sampling stream.
const ACTION_STREAM: u64 = 0xAC70_0000_0000_0000;

/// MAPPO's networks, optimisers and value normalisers.
#[derive(Debug, Clone, PartialEq)]
pub struct MappoNets {
    /// Actors, one per network: (observation, robot-type one-hot) → action mean (pre-tanh).
    pub actor: Mlp,
    /// Critics, one per network: (state, agent one-hot) → normalised value.
    pub critic: Mlp,
    /// Log standard deviation of each network's actions (networks × 2).
    pub log_std: Vec<f32>,
    /// Adam of the actors.
    pub actor_opt: Adam,
    /// Adam of the critics.
    pub critic_opt: Adam,
    /// Adam of the log-stds (its step count is the actors').
    pub log_std_opt: Adam,
    /// Each network's value normaliser.
    pub norms: Vec<ValueNorm>,
    /// Learned agent → network.
    pub net_of: Vec<usize>,
    /// Learned agent → robot type index (its one-hot position).
    pub type_of: Vec<usize>,
    /// One agent's observation length.
    pub obs_len: usize,
    /// Robot types in the database (the one-hot's width).
    pub n_types: usize,
    /// Agents in the state (police and the criminal).
    pub n_all: usize,
}

/// Which network each learned agent uses under `share` (police first, then a learned
/// criminal, which always has its own) and how many there are.
pub fn networks(team: &[RobotTypeId], learned_criminal: bool, share: Share) -> (Vec<usize>, usize) {
    let mut net_of: Vec<usize> = match share {
        Share::All => vec![0; team.len()],
        Share::None => (0..team.len()).collect(),
        Share::Type => {
            let mut seen: Vec<RobotTypeId> = Vec::new();
            team.iter()
                .map(|t| {
                    seen.iter().position(|s| s == t).unwrap_or_else(|| {
                        seen.push(*t);
                        seen.len() - 1
                    })
                })
                .collect()
        }
    };
    let n = net_of.iter().max().map_or(0, |m| m + 1);
    if learned_criminal {
        net_of.push(n);
        return (net_of, n + 1);
    }
    (net_of, n)
}

impl MappoNets {
    /// Fresh networks for `team` (the criminal's type is `criminal`, learned or not).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        team: &[RobotTypeId],
        criminal: RobotTypeId,
        learned_criminal: bool,
        n_types: usize,
        obs_len: usize,
        hidden: usize,
        ppo: &PpoConfig,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let (net_of, nets) = networks(team, learned_criminal, ppo.share);
        let mut type_of: Vec<usize> = team.iter().map(|t| t.index()).collect();
        if learned_criminal {
            type_of.push(criminal.index());
        }
        let learned = net_of.len();
        let n_all = team.len() + 1;
        let ashape = MlpShape {
            inp: obs_len + n_types,
            hidden,
            out: ACT,
        };
        let cshape = MlpShape {
            inp: n_all * obs_len + learned,
            hidden,
            out: 1,
        };
        let mut actor = Mlp::new(nets, ashape, rng);
        // MAPPO's gain 0.01 on the policy's last layer: actions start near 0.
        let off = ashape.offsets();
        for chunk in actor.params.chunks_mut(ashape.len()) {
            chunk[off[4]..].iter_mut().for_each(|w| *w *= 0.01);
        }
        let critic = Mlp::new(nets, cshape, rng);
        Self {
            actor_opt: Adam::new(actor.params.len(), ppo.lr, ppo.grad_clip),
            critic_opt: Adam::new(critic.params.len(), ppo.critic_lr, ppo.grad_clip),
            log_std_opt: Adam::new(nets * ACT, ppo.lr, ppo.grad_clip),
            log_std: vec![ppo.log_std_init as f32; nets * ACT],
            norms: vec![ValueNorm::default(); nets],
            actor,
            critic,
            net_of,
            type_of,
            obs_len,
            n_types,
            n_all,
        }
    }

    /// Networks.
    pub fn nets(&self) -> usize {
        self.actor.agents
    }

    /// Learned agents.
    pub fn learned(&self) -> usize {
        self.net_of.len()
    }

    /// One actor per learned agent on the observation alone: the agent's network with its
    /// type one-hot folded into the first layer's bias (x·W1 with a one-hot at row k adds
    /// W1's row k). What rollouts and evaluation run ([`super::act_with`] applies tanh).
    pub fn expanded_actor(&self) -> Mlp {
        let s = self.actor.shape;
        let (len, h) = (self.obs_len, s.hidden);
        let off = s.offsets();
        let shape = MlpShape {
            inp: len,
            hidden: h,
            out: s.out,
        };
        let mut params = Vec::with_capacity(self.learned() * shape.len());
        for (i, &net) in self.net_of.iter().enumerate() {
            let p = self.actor.agent(net);
            params.extend_from_slice(&p[..len * h]);
            let row = &p[(len + self.type_of[i]) * h..(len + self.type_of[i] + 1) * h];
            params.extend(p[off[1]..off[2]].iter().zip(row).map(|(b, w)| b + w));
            params.extend_from_slice(&p[off[2]..]);
        }
        Mlp {
            agents: self.learned(),
            shape,
            params,
        }
    }

    /// Actor input of learned agent `i`: its observation and its type's one-hot.
    fn actor_input(&self, i: usize, obs: &[f32], out: &mut Vec<f32>) {
        out.extend_from_slice(obs);
        let at = out.len();
        out.resize(at + self.n_types, 0.0);
        out[at + self.type_of[i]] = 1.0;
    }

    /// Critic input of learned agent `i`: the state and the agent's one-hot.
    fn critic_input(&self, i: usize, state: &[f32], out: &mut Vec<f32>) {
        out.extend_from_slice(state);
        let at = out.len();
        out.resize(at + self.learned(), 0.0);
        out[at + i] = 1.0;
    }
}

/// One world's episode as the update needs it (per control step, learned agents inner).
#[derive(Debug, Clone, Default)]
struct Traj {
    /// Every agent's observation (steps × n_all × obs_len).
    obs: Vec<f32>,
    /// Actions taken or demonstrated (steps × learned × 2), before the clip.
    act: Vec<f32>,
    /// Their log-probabilities under the acting policy.
    logp: Vec<f32>,
    /// The critic's normalised values.
    value: Vec<f32>,
    /// Training rewards.
    reward: Vec<f64>,
    /// Whether the action was demonstrated.
    demo: Vec<bool>,
    /// Normalised value of the state after the last step (0 when the episode terminated).
    last_value: Vec<f32>,
    /// Captured or a site reached (no bootstrap).
    terminated: bool,
    /// Per learned agent: left out of the update (a learned criminal whose place the
    /// scripted one took after the opening scripted phase: neither its own actions nor
    /// ones to clone).
    skip: Vec<bool>,
}

/// What the rollout's worlds share: the frozen policy.
struct Frozen<'a> {
    nets: &'a MappoNets,
    actor: Mlp,
    mode: CriminalMode,
    demonstrator: Demonstrator,
}

/// Scratch of [`Frozen::values`].
#[derive(Default)]
struct ValueScratch {
    partial: Vec<f32>,
    done: Vec<bool>,
    tail: Vec<f32>,
    layers: Vec<f32>,
}

impl Frozen<'_> {
    /// Every learned agent's normalised value of `state`, pushed in agent order. Each
    /// agent's critic input is the state and its one-hot, so the first layer's sums over
    /// the state are made once per network and each agent goes on from them (the same
    /// bits as one forward pass per agent: `Mlp::forward_one_after`).
    fn values(&self, state: &[f32], out: &mut Vec<f32>, vs: &mut ValueScratch) {
        let (nets, l) = (self.nets, self.nets.learned());
        let h = nets.critic.shape.hidden;
        vs.partial.resize(nets.nets() * h, 0.0);
        vs.done.clear();
        vs.done.resize(nets.nets(), false);
        vs.layers.resize(2 * h, 0.0);
        for i in 0..l {
            let j = nets.net_of[i];
            let part = &mut vs.partial[j * h..(j + 1) * h];
            if !vs.done[j] {
                nets.critic.first_layer_prefix(j, state, part);
                vs.done[j] = true;
            }
            vs.tail.clear();
            vs.tail.resize(l, 0.0);
            vs.tail[i] = 1.0;
            let mut y = [0f32];
            let part = &vs.partial[j * h..(j + 1) * h];
            nets.critic
                .forward_one_after(j, part, &vs.tail, &mut y, &mut vs.layers);
            out.push(y[0]);
        }
    }

    /// Play episode `index` (seed `seed`, curriculum phase `phase`) in `env`; a scripted
    /// criminal standing in for the learned one is cloned if `clone_criminal`, else its
    /// rows are left out.
    fn play(
        &self,
        env: &mut TrainEnv,
        index: u64,
        seed: u64,
        phase: &'static str,
        clone_criminal: bool,
    ) -> (Traj, EpisodeRecord) {
        env.reset(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ACTION_STREAM);
        let (n_all, len, l) = (env.n_agents(), env.obs_len(), self.nets.learned());
        let mut demo_police = (phase == "demo").then(|| self.demonstrator.police());
        let scripted_criminal = self.mode == CriminalMode::Scripted || phase != "main";
        let h = self.actor.shape.hidden.max(self.nets.critic.shape.hidden);
        let (mut scratch, mut vs) = (vec![0f32; 2 * h], ValueScratch::default());
        let mut obs = vec![0f32; n_all * len];
        let mut t = Traj::default();
        let (mut police_reward, mut criminal_reward, mut steps) = (0.0, 0.0, 0u32);
        loop {
            env.observe(&mut obs);
            t.obs.extend_from_slice(&obs);
            let demo = demo_police.as_mut().map(|d| env.scripted_police_actions(d));
            // The scripted criminal's action only where it acts (its route search is not free).
            let crim = scripted_criminal.then(|| env.scripted_criminal_action());
            let mut actions: Vec<[f64; 2]> = Vec::with_capacity(n_all);
            for i in 0..l {
                let shown = match (i + 1 == n_all, &demo) {
                    (true, _) => crim.map(|c| c.map(|x| x.clamp(-1.0, 1.0))),
                    (false, Some(d)) => Some(d[i].map(|x| x.clamp(-1.0, 1.0))),
                    _ => None,
                };
                let a = self.act(
                    i,
                    &obs[i * len..(i + 1) * len],
                    shown,
                    &mut rng,
                    &mut scratch,
                    &mut t,
                );
                actions.push(a.map(|x| f64::from(x).clamp(-1.0, 1.0)));
            }
            self.values(&obs, &mut t.value, &mut vs);
            if let (CriminalMode::Scripted, Some(c)) = (self.mode, crim) {
                actions.push(c);
            }
            let out = env.step(&actions);
            steps += 1;
            t.reward.extend_from_slice(&out.rewards[..l]);
            police_reward += out.rewards[..n_all - 1].iter().sum::<f64>();
            criminal_reward += out.rewards[n_all - 1];
            if out.terminated || out.truncated {
                t.terminated = out.terminated;
                break;
            }
        }
        t.skip = (0..l)
            .map(|i| i + 1 == n_all && scripted_criminal && !clone_criminal)
            .collect();
        env.observe(&mut obs);
        if t.terminated {
            t.last_value = vec![0.0; l];
        } else {
            self.values(&obs, &mut t.last_value, &mut vs);
        }
        let rewards = [police_reward, criminal_reward];
        let rec = EpisodeRecord::of(index, seed, steps, env.episode(), rewards, phase);
        (t, rec)
    }

    /// Learned agent `i`'s action: the demonstrated one if `shown`, else a draw from its
    /// Gaussian; recorded in `t` with its log-probability.
    fn act(
        &self,
        i: usize,
        obs: &[f32],
        shown: Option<[f64; 2]>,
        rng: &mut ChaCha8Rng,
        scratch: &mut [f32],
        t: &mut Traj,
    ) -> [f32; 2] {
        let mut mu = [0f32; ACT];
        self.actor.forward_one(i, obs, &mut mu, scratch);
        mu.iter_mut().for_each(|m| *m = m.tanh());
        let net = self.nets.net_of[i];
        let ls = &self.nets.log_std[net * ACT..(net + 1) * ACT];
        let a = match shown {
            Some(d) => [d[0] as f32, d[1] as f32],
            None => std::array::from_fn(|d| {
                let z: f64 = StandardNormal.sample(rng);
                mu[d] + ls[d].exp() * z as f32
            }),
        };
        t.act.extend_from_slice(&a);
        t.logp.push(ppo::log_prob(&a, &mu, ls) as f32);
        t.demo.push(shown.is_some());
        a
    }
}

/// An iteration's samples, flattened (one row per learned agent and control step).
#[derive(Debug, Default)]
struct Samples {
    actor_x: Vec<f32>,
    critic_x: Vec<f32>,
    act: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    target: Vec<f32>,
    v_old: Vec<f32>,
    demo: Vec<bool>,
    /// Row indices per network.
    by_net: Vec<Vec<usize>>,
    /// Mean value (reward units) and rows per learned agent.
    agent_value: Vec<(f64, usize)>,
}

/// What one iteration's update reports per network.
#[derive(Debug, Clone, Copy, Default)]
struct NetLoss {
    actor: f64,
    critic: f64,
    steps: usize,
}

/// A MAPPO training run in memory (the counterpart of [`super::Trainer`]).
pub struct MappoTrainer {
    /// General hyper-parameters (γ, hidden width, control period).
    pub cfg: MaddpgConfig,
    /// PPO's.
    pub ppo: PpoConfig,
    /// Reward forms, observations, schedules.
    pub learn: LearnConfig,
    /// The networks.
    pub nets: MappoNets,
    envs: Vec<TrainEnv>,
    criminal_mode: CriminalMode,
    run_seed: u64,
    /// A stream kept for the checkpoint format's `noise_rng` (each episode samples from a
    /// stream of its own seed instead).
    pub(crate) noise_rng: ChaCha8Rng,
    /// Minibatch shuffling.
    pub(crate) sample_rng: ChaCha8Rng,
    /// Episodes finished.
    pub episodes: u64,
    /// Control steps taken in all.
    pub steps: u64,
    /// Updates (iterations) done.
    pub updates_done: u64,
    /// Updates since the caller last drained them: (control step, statistics).
    pub pending_updates: Vec<(u64, UpdateStats)>,
    /// Set when an update gave a non-finite loss: which iteration and network.
    pub diverged: Option<String>,
}

fn stream(run_seed: u64, k: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(episode_seed(run_seed ^ 0x5EED_0000_0000_0000, k))
}

impl MappoTrainer {
    /// A new run for `team` on `arena`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        arena: Arc<Arena>,
        team: Vec<RobotTypeId>,
        spec: RewardSpec,
        criminal_mode: CriminalMode,
        cfg: MaddpgConfig,
        ppo: PpoConfig,
        learn: LearnConfig,
        run_seed: u64,
    ) -> Self {
        let envs: Vec<TrainEnv> = (0..ppo.worlds)
            .map(|w| {
                TrainEnv::new(
                    arena.clone(),
                    team.clone(),
                    spec.clone(),
                    cfg.action_repeat,
                    episode_seed(run_seed, w as u64),
                )
                .with_learn(learn.clone(), cfg.gamma)
            })
            .collect();
        let nets = MappoNets::new(
            &team,
            arena.db.target(),
            criminal_mode == CriminalMode::Learned,
            arena.db.robots().len(),
            envs[0].obs_len(),
            cfg.hidden,
            &ppo,
            &mut stream(run_seed, 1),
        );
        Self {
            nets,
            envs,
            criminal_mode,
            run_seed,
            noise_rng: stream(run_seed, 2),
            sample_rng: stream(run_seed, 3),
            episodes: 0,
            steps: 0,
            updates_done: 0,
            pending_updates: Vec::new(),
            diverged: None,
            cfg,
            ppo,
            learn,
        }
    }

    /// Play the next iteration's episodes (`ppo.worlds` of them, fewer at the end of a
    /// run of `total` episodes) and update once; their records in episode order.
    pub fn iteration(&mut self, total: u64) -> Vec<EpisodeRecord> {
        let first = self.episodes;
        let n = (total.saturating_sub(first)).min(self.ppo.worlds as u64) as usize;
        let frozen = Frozen {
            nets: &self.nets,
            actor: self.nets.expanded_actor(),
            mode: self.criminal_mode,
            demonstrator: self.learn.demonstrator,
        };
        let (run_seed, learn) = (self.run_seed, &self.learn);
        // The scripted criminal is cloned in the opening phases only: later it meets the
        // police in every k-th episode while the learned criminal learns on its own.
        let opening = learn.scripted_criminal_episodes.max(learn.demo_episodes);
        let played: Vec<(Traj, EpisodeRecord)> = self.envs[..n]
            .par_iter_mut()
            .enumerate()
            .map(|(w, env)| {
                let index = first + w as u64;
                frozen.play(
                    env,
                    index,
                    episode_seed(run_seed, index),
                    learn.phase(index),
                    index < opening,
                )
            })
            .collect();
        let (trajs, records): (Vec<Traj>, Vec<EpisodeRecord>) = played.into_iter().unzip();
        self.episodes += n as u64;
        self.steps += records.iter().map(|r| u64::from(r.steps)).sum::<u64>();
        let iterations = total.div_ceil(self.ppo.worlds as u64).max(1);
        self.update(&trajs, iterations);
        records
    }

    /// The learning rate factor of this iteration (linear annealing to 0, or 1).
    fn lr_factor(&self, iterations: u64) -> f64 {
        if self.ppo.lr_anneal {
            1.0 - self.updates_done.min(iterations) as f64 / iterations as f64
        } else {
            1.0
        }
    }

    fn update(&mut self, trajs: &[Traj], iterations: u64) {
        let s = self.samples(trajs);
        let frac = self.lr_factor(iterations);
        let mut loss = vec![NetLoss::default(); self.nets.nets()];
        for _ in 0..self.ppo.epochs {
            let mut perms = s.by_net.clone();
            for p in perms.iter_mut() {
                p.shuffle(&mut self.sample_rng);
            }
            for mb in 0..self.ppo.minibatches {
                self.nets.actor_opt.t += 1;
                self.nets.critic_opt.t += 1;
                self.nets.log_std_opt.t = self.nets.actor_opt.t;
                for (j, p) in perms.iter().enumerate() {
                    let k = self.ppo.minibatches;
                    let rows = &p[mb * p.len() / k..(mb + 1) * p.len() / k];
                    if !rows.is_empty() {
                        let (a, c) = self.step_net(j, &s, rows, frac);
                        loss[j].actor += a;
                        loss[j].critic += c;
                        loss[j].steps += 1;
                    }
                }
            }
        }
        self.record_update(&s, &loss);
    }

    /// Statistics of the update per learned agent (its network's losses, its own mean
    /// value), and the divergence check.
    fn record_update(&mut self, s: &Samples, loss: &[NetLoss]) {
        let mean = |x: f64, n: usize| if n == 0 { 0.0 } else { x / n as f64 };
        let per_agent = |f: &dyn Fn(&NetLoss) -> f64| -> Vec<f32> {
            self.nets
                .net_of
                .iter()
                .map(|&j| mean(f(&loss[j]), loss[j].steps) as f32)
                .collect()
        };
        let stats = UpdateStats {
            critic_loss: per_agent(&|l| l.critic),
            actor_loss: per_agent(&|l| l.actor),
            mean_q: s
                .agent_value
                .iter()
                .map(|&(v, n)| mean(v, n) as f32)
                .collect(),
        };
        let bad = stats
            .critic_loss
            .iter()
            .zip(&stats.actor_loss)
            .position(|(c, a)| !(c.is_finite() && a.is_finite()));
        if let Some(i) = bad {
            self.diverged = Some(format!(
                "update {} (episode {}): agent {i}'s loss is not finite",
                self.updates_done, self.episodes
            ));
        }
        self.updates_done += 1;
        self.pending_updates.push((self.steps, stats));
    }

    /// One minibatch step of network `j`'s actor and critic (on two threads when there
    /// are two); their mean losses.
    fn step_net(&mut self, j: usize, s: &Samples, rows: &[usize], frac: f64) -> (f64, f64) {
        let nets = &mut self.nets;
        let (pa, pc) = (nets.actor.shape.len(), nets.critic.shape.len());
        let (ashape, cshape) = (nets.actor.shape, nets.critic.shape);
        let ppo = &self.ppo;
        let actor = ActorSlices {
            p: &mut nets.actor.params[j * pa..(j + 1) * pa],
            m: &mut nets.actor_opt.m[j * pa..(j + 1) * pa],
            v: &mut nets.actor_opt.v[j * pa..(j + 1) * pa],
            ls: &mut nets.log_std[j * ACT..(j + 1) * ACT],
            lsm: &mut nets.log_std_opt.m[j * ACT..(j + 1) * ACT],
            lsv: &mut nets.log_std_opt.v[j * ACT..(j + 1) * ACT],
        };
        let critic = (
            &mut nets.critic.params[j * pc..(j + 1) * pc],
            &mut nets.critic_opt.m[j * pc..(j + 1) * pc],
            &mut nets.critic_opt.v[j * pc..(j + 1) * pc],
        );
        let (at, ct) = (nets.actor_opt.t, nets.critic_opt.t);
        rayon::join(
            || actor_step(actor, ashape, s, rows, ppo, ppo.lr * frac, at),
            || {
                let (p, m, v) = critic;
                critic_step(p, m, v, cshape, s, rows, ppo, ppo.critic_lr * frac, ct)
            },
        )
    }

    /// GAE per agent and episode, the value normalisers updated with the new targets, and
    /// every row's inputs.
    fn samples(&mut self, trajs: &[Traj]) -> Samples {
        let nets = &self.nets;
        let (l, len, n_all) = (nets.learned(), nets.obs_len, nets.n_all);
        let (gamma, lambda) = (self.cfg.gamma, self.ppo.gae_lambda);
        // Returns and advantages in reward units, per (trajectory, agent).
        let mut per: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = Vec::new();
        let mut targets: Vec<Vec<f64>> = vec![Vec::new(); nets.nets()];
        for t in trajs {
            let steps = t.reward.len() / l;
            for i in 0..l {
                if t.skip[i] {
                    per.push(Default::default());
                    continue;
                }
                let norm = nets.norms[nets.net_of[i]];
                let r: Vec<f64> = (0..steps).map(|k| t.reward[k * l + i]).collect();
                let v: Vec<f64> = (0..steps)
                    .map(|k| norm.denormalize(f64::from(t.value[k * l + i])))
                    .collect();
                let last = norm.denormalize(f64::from(t.last_value[i]));
                let (adv, ret) = ppo::gae(&r, &v, last, t.terminated, gamma, lambda);
                targets[nets.net_of[i]].extend_from_slice(&ret);
                per.push((adv, ret, v));
            }
        }
        for (norm, ts) in self.nets.norms.iter_mut().zip(&targets) {
            norm.update(ts);
        }
        let nets = &self.nets;
        let mut s = Samples {
            by_net: vec![Vec::new(); nets.nets()],
            agent_value: vec![(0.0, 0); l],
            ..Samples::default()
        };
        let mut k = 0;
        for t in trajs {
            let steps = t.reward.len() / l;
            for i in 0..l {
                let (adv, ret, v) = &per[k];
                k += 1;
                if t.skip[i] {
                    continue;
                }
                let (net, norm) = (nets.net_of[i], nets.norms[nets.net_of[i]]);
                for step in 0..steps {
                    let row = step * l + i;
                    let state = &t.obs[step * n_all * len..(step + 1) * n_all * len];
                    s.by_net[net].push(s.logp.len());
                    nets.actor_input(i, &state[i * len..(i + 1) * len], &mut s.actor_x);
                    nets.critic_input(i, state, &mut s.critic_x);
                    s.act.extend_from_slice(&t.act[row * ACT..(row + 1) * ACT]);
                    s.logp.push(t.logp[row]);
                    s.adv.push(adv[step] as f32);
                    s.target.push(norm.normalize(ret[step]) as f32);
                    s.v_old.push(norm.normalize(v[step]) as f32);
                    s.demo.push(t.demo[row]);
                    s.agent_value[i].0 += v[step];
                    s.agent_value[i].1 += 1;
                }
            }
        }
        normalize_advantages(&mut s);
        s
    }
}

/// Advantages to mean 0 and standard deviation 1 per network, over the policy's own rows.
fn normalize_advantages(s: &mut Samples) {
    for rows in &s.by_net {
        let own: Vec<usize> = rows.iter().copied().filter(|&r| !s.demo[r]).collect();
        ppo::normalize_advantages(&mut s.adv, &own);
    }
}

/// One network's actor parameters, log-std and their Adam moments.
struct ActorSlices<'a> {
    p: &'a mut [f32],
    m: &'a mut [f32],
    v: &'a mut [f32],
    ls: &'a mut [f32],
    lsm: &'a mut [f32],
    lsv: &'a mut [f32],
}

/// Rows `rows` of `x` (width `w`), gathered.
fn gather(x: &[f32], w: usize, rows: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows.len() * w);
    for &r in rows {
        out.extend_from_slice(&x[r * w..(r + 1) * w]);
    }
    out
}

/// The actor loss of a minibatch (clipped surrogate, or cloning for demonstrated rows,
/// minus the entropy bonus) and its gradient with respect to the network's pre-tanh
/// outputs `y` (rows × 2) and to the log-std.
pub(crate) fn actor_loss_grad(
    y: &[f32],
    ls: &[f32],
    act: &[f32],
    logp_old: &[f32],
    adv: &[f32],
    demo: &[bool],
    ppo: &PpoConfig,
) -> (f64, Vec<f32>, [f32; ACT]) {
    let n = logp_old.len();
    let inv = 1.0 / n as f64;
    let mut dy = vec![0f32; n * ACT];
    let mut dls = [0f64; ACT];
    let mut loss = 0.0;
    for r in 0..n {
        let mu: [f32; ACT] = std::array::from_fn(|d| y[r * ACT + d].tanh());
        let a = &act[r * ACT..(r + 1) * ACT];
        let lp = ppo::log_prob(a, &mu, ls);
        let (l, g) = if demo[r] {
            (-ppo.bc_coef * lp, -ppo.bc_coef)
        } else {
            ppo::surrogate(lp, f64::from(logp_old[r]), f64::from(adv[r]), ppo.clip)
        };
        loss += l * inv;
        for d in 0..ACT {
            let sd = f64::from(ls[d]).exp();
            let z = (f64::from(a[d]) - f64::from(mu[d])) / sd;
            let dmu = g * z / sd;
            dy[r * ACT + d] = (dmu * (1.0 - f64::from(mu[d]).powi(2)) * inv) as f32;
            dls[d] += g * (z * z - 1.0) * inv;
        }
    }
    loss -= ppo.entropy * ppo::entropy(ls);
    (loss, dy, dls.map(|g| (g - ppo.entropy) as f32))
}

fn actor_step(
    a: ActorSlices,
    shape: MlpShape,
    s: &Samples,
    rows: &[usize],
    ppo: &PpoConfig,
    lr: f64,
    t: u64,
) -> f64 {
    let x = gather(&s.actor_x, shape.inp, rows);
    let x = View::rows(&x, rows.len(), shape.inp, shape.inp);
    let mut act = Activations::default();
    mlp::forward(a.p, shape, x, &mut act);
    let pick = |v: &[f32]| rows.iter().map(|&r| v[r]).collect::<Vec<f32>>();
    let demo: Vec<bool> = rows.iter().map(|&r| s.demo[r]).collect();
    let acts = gather(&s.act, ACT, rows);
    let (loss, dy, dls) = actor_loss_grad(
        &act.y,
        a.ls,
        &acts,
        &pick(&s.logp),
        &pick(&s.adv),
        &demo,
        ppo,
    );
    let mut g = vec![0f32; shape.len()];
    mlp::backward(
        a.p,
        shape,
        x,
        &mut act,
        &dy,
        BackwardWants {
            grad: Some(&mut g),
            input: None,
        },
    );
    Adam::step_agent(lr, ppo.grad_clip, t, a.p, &g, a.m, a.v);
    Adam::step_agent(lr, ppo.grad_clip, t, a.ls, &dls, a.lsm, a.lsv);
    loss
}

#[allow(clippy::too_many_arguments)]
fn critic_step(
    p: &mut [f32],
    m: &mut [f32],
    v: &mut [f32],
    shape: MlpShape,
    s: &Samples,
    rows: &[usize],
    ppo: &PpoConfig,
    lr: f64,
    t: u64,
) -> f64 {
    let x = gather(&s.critic_x, shape.inp, rows);
    let x = View::rows(&x, rows.len(), shape.inp, shape.inp);
    let mut act = Activations::default();
    mlp::forward(p, shape, x, &mut act);
    let inv = 1.0 / rows.len() as f64;
    let mut loss = 0.0;
    let dy: Vec<f32> = rows
        .iter()
        .zip(&act.y)
        .map(|(&r, &y)| {
            let (l, g) = ppo::value_loss(
                f64::from(y),
                f64::from(s.v_old[r]),
                f64::from(s.target[r]),
                ppo.value_clip,
            );
            loss += l * inv;
            (g * inv) as f32
        })
        .collect();
    let mut g = vec![0f32; shape.len()];
    mlp::backward(
        p,
        shape,
        x,
        &mut act,
        &dy,
        BackwardWants {
            grad: Some(&mut g),
            input: None,
        },
    );
    Adam::step_agent(lr, ppo.grad_clip, t, p, &g, m, v);
    loss
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sharing_maps_agents_to_networks() {
        let (f, i) = (RobotTypeId::from_index(0), RobotTypeId::from_index(1));
        let team = [f, i, i];
        assert_eq!(networks(&team, false, Share::All), (vec![0, 0, 0], 1));
        assert_eq!(networks(&team, true, Share::All), (vec![0, 0, 0, 1], 2));
        assert_eq!(networks(&team, false, Share::Type), (vec![0, 1, 1], 2));
        assert_eq!(networks(&team, true, Share::None), (vec![0, 1, 2, 3], 4));
    }

    fn nets(share: Share) -> MappoNets {
        let team = [1, 2, 2].map(RobotTypeId::from_index);
        let ppo = PpoConfig {
            share,
            ..PpoConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut n = MappoNets::new(
            &team,
            RobotTypeId::from_index(0),
            false,
            4,
            5,
            8,
            &ppo,
            &mut rng,
        );
        // Weights of the usual size everywhere, so that the one-hot rows matter.
        let mut r2 = ChaCha8Rng::seed_from_u64(8);
        n.actor = Mlp::new(n.nets(), n.actor.shape, &mut r2);
        n
    }

    #[test]
    fn the_expanded_actor_is_the_shared_network_with_its_one_hot() {
        let n = nets(Share::All);
        let e = n.expanded_actor();
        let obs = [0.3f32, -0.2, 0.9, 0.0, 1.5];
        let mut scratch = vec![0f32; 16];
        for i in 0..3 {
            let mut x = Vec::new();
            n.actor_input(i, &obs, &mut x);
            let (mut full, mut folded) = ([0f32; 2], [0f32; 2]);
            n.actor.forward_one(0, &x, &mut full, &mut scratch);
            e.forward_one(i, &obs, &mut folded, &mut scratch);
            for d in 0..2 {
                assert!(
                    (full[d] - folded[d]).abs() < 1e-5,
                    "agent {i}: {full:?} vs {folded:?}"
                );
            }
        }
        // Shared parameters: the two robots of one type act alike on the same input, the
        // robot of the other type differently.
        let (mut a1, mut a2, mut a0) = ([0f32; 2], [0f32; 2], [0f32; 2]);
        e.forward_one(1, &obs, &mut a1, &mut scratch);
        e.forward_one(2, &obs, &mut a2, &mut scratch);
        e.forward_one(0, &obs, &mut a0, &mut scratch);
        assert_eq!(a1, a2);
        assert_ne!(a0, a1);
    }

    /// The actor loss of [`actor_loss_grad`] written with candle's tensors, and its
    /// gradients by autograd (f64): rows with the ratio clipped, inside the band, with a
    /// negative advantage, and a demonstrated row.
    #[cfg(feature = "candle-ref")]
    #[test]
    fn the_clipped_objectives_gradient_equals_candles_autograd() -> candle_core::Result<()> {
        use candle_core::{Device, Tensor, Var};
        let dev = Device::Cpu;
        let ppo = PpoConfig::default();
        let y = [0.3f32, -0.4, 1.2, 0.1, -0.7, 0.5, 0.05, -0.9];
        let ls = [-0.5f32, -0.2];
        let act = [0.4f32, -0.1, 0.9, 0.3, -0.2, 0.6, 0.1, -0.5];
        let adv = [0.8f32, -1.1, 0.4, 1.3];
        let demo = [false, false, false, true];
        // Old log-probabilities 0.5 below the current one (ratio e^0.5: clipped for A > 0,
        // not for A < 0) and 0.05 above (inside the band).
        let now: Vec<f64> = (0..4)
            .map(|r| {
                let mu: Vec<f32> = y[2 * r..2 * r + 2].iter().map(|v| v.tanh()).collect();
                ppo::log_prob(&act[2 * r..2 * r + 2], &mu, &ls)
            })
            .collect();
        let logp_old: Vec<f32> = now
            .iter()
            .zip([-0.5, -0.5, 0.05, 0.0])
            .map(|(l, d)| (l + d) as f32)
            .collect();
        let (_, dy, dls) = actor_loss_grad(&y, &ls, &act, &logp_old, &adv, &demo, &ppo);

        let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let yv = Var::from_tensor(&Tensor::from_vec(f64s(&y), (4, 2), &dev)?)?;
        let lsv = Var::from_tensor(&Tensor::from_vec(f64s(&ls), (1, 2), &dev)?)?;
        let a = Tensor::from_vec(f64s(&act), (4, 2), &dev)?;
        let mu = yv.as_tensor().tanh()?;
        let z = a.sub(&mu)?.broadcast_div(&lsv.as_tensor().exp()?)?;
        let logp = z
            .sqr()?
            .affine(-0.5, -HALF_LN_2PI_TEST)?
            .broadcast_sub(lsv.as_tensor())?
            .sum(1)?;
        let old = Tensor::from_vec(f64s(&logp_old), 4, &dev)?;
        let advt = Tensor::from_vec(f64s(&adv), 4, &dev)?;
        let r = logp.sub(&old)?.exp()?;
        let s1 = r.mul(&advt)?;
        let s2 = r.clamp(1.0 - ppo.clip, 1.0 + ppo.clip)?.mul(&advt)?;
        let surr = s1.minimum(&s2)?.neg()?;
        let own = Tensor::from_vec(demo.map(|d| if d { 0.0 } else { 1.0 }).to_vec(), 4, &dev)?;
        let cloned = own.affine(-1.0, 1.0)?;
        let per = surr
            .mul(&own)?
            .add(&logp.affine(-ppo.bc_coef, 0.0)?.mul(&cloned)?)?;
        let ent = lsv
            .as_tensor()
            .affine(1.0, HALF_LN_2PI_TEST + 0.5)?
            .sum_all()?;
        let loss = per.mean_all()?.sub(&ent.affine(ppo.entropy, 0.0)?)?;
        let grads = loss.backward()?;
        let gy = grads
            .get(yv.as_tensor())
            .unwrap()
            .flatten_all()?
            .to_vec1::<f64>()?;
        let gls = grads
            .get(lsv.as_tensor())
            .unwrap()
            .flatten_all()?
            .to_vec1::<f64>()?;
        for (k, (mine, theirs)) in dy.iter().zip(&gy).enumerate() {
            assert!(
                (f64::from(*mine) - theirs).abs() < 1e-6,
                "y[{k}]: {mine} vs {theirs}"
            );
        }
        for (k, (mine, theirs)) in dls.iter().zip(&gls).enumerate() {
            assert!(
                (f64::from(*mine) - theirs).abs() < 1e-6,
                "ls[{k}]: {mine} vs {theirs}"
            );
        }
        // The clipped row (0) has no surrogate gradient, the unclipped ones do.
        assert!(gy[0] == 0.0 && gy[1] == 0.0 && gy[2] != 0.0 && gy[4] != 0.0);
        Ok(())
    }

    /// ln √(2π), for the candle test.
    #[cfg(feature = "candle-ref")]
    const HALF_LN_2PI_TEST: f64 = 0.918_938_533_204_672_8;

    #[test]
    fn the_actor_gradient_matches_finite_differences() {
        let ppo = PpoConfig::default();
        let y = [0.3f32, -0.4, 1.2, 0.1, -0.7, 0.5];
        let ls = [-0.5f32, -0.2];
        let act = [0.4f32, -0.1, 0.9, 0.3, -0.2, 0.6];
        let logp_old = [-1.0f32, -1.4, -0.9];
        let adv = [0.8f32, -1.1, 0.4];
        let demo = [false, false, true];
        let (_, dy, dls) = actor_loss_grad(&y, &ls, &act, &logp_old, &adv, &demo, &ppo);
        let f =
            |y: &[f32], ls: &[f32]| actor_loss_grad(y, ls, &act, &logp_old, &adv, &demo, &ppo).0;
        let h = 1e-3f32;
        for k in 0..y.len() {
            let (mut p, mut q) = (y, y);
            p[k] += h;
            q[k] -= h;
            let fd = (f(&p, &ls) - f(&q, &ls)) / (2.0 * f64::from(h));
            assert!(
                (fd - f64::from(dy[k])).abs() < 2e-3,
                "y[{k}]: {fd} vs {}",
                dy[k]
            );
        }
        for d in 0..2 {
            let (mut p, mut q) = (ls, ls);
            p[d] += h;
            q[d] -= h;
            let fd = (f(&y, &p) - f(&y, &q)) / (2.0 * f64::from(h));
            assert!(
                (fd - f64::from(dls[d])).abs() < 2e-3,
                "ls[{d}]: {fd} vs {}",
                dls[d]
            );
        }
    }
}
