//! MAPPO for the capability-conditioned police: every iteration plays `ppo.worlds`
//! episodes at once, each on a task (map and composition) drawn from its own seed, all
//! police of every team acting through one shared set-form actor and valued by one
//! set-form critic; then one PPO update on everything they saw. The criminal is the
//! scripted one (the generalist is judged against it).

#![forbid(unsafe_code)]

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::features::{append_rows, CapTable, Rows, Widths, SLOTS};
use super::setnet::{Head, SetActivations, SetBatch, SetNet, SetShape};
use super::tasks::{Task, TaskSet};
use crate::rl::env::{RewardSpec, TrainEnv};
use crate::rl::learn::LearnConfig;
use crate::rl::maddpg::UpdateStats;
use crate::rl::mappo::actor_loss_grad;
use crate::rl::mlp::Adam;
use crate::rl::ppo::{self, PpoConfig, ValueNorm};
use crate::rl::train::EpisodeRecord;
use crate::sim::{episode_seed, Arena};

/// Action dimensions.
const ACT: usize = 2;
/// Salt of each episode's task-and-action stream.
const EPISODE_STREAM: u64 = 0x6E4E_0000_0000_0000;

/// A generalist's hyper-parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralConfig {
    /// Hidden units of every part of both networks.
    pub hidden: usize,
    /// Encoding width of a teammate.
    pub embed: usize,
    /// How capabilities condition the actor's output.
    pub head: Head,
    /// Discount per control step.
    pub gamma: f64,
    /// Simulator steps per control step.
    pub action_repeat: u32,
    /// PPO's values (`share` is ignored: one network for every robot).
    pub ppo: PpoConfig,
    /// Reward forms, action meaning, observations, demonstrations.
    pub learn: LearnConfig,
    /// Zero the actor's own absolute position (`own.pos`; [`Widths::blind_position`]).
    pub blind_position: bool,
}

impl GeneralConfig {
    /// The generalist's values: the `mappo` preset's rewards, observations and PPO
    /// values, a 32-unit teammate encoding, and 1,000 episodes of the interceptor's
    /// demonstrations cloned.
    pub fn preset(head: Head) -> Self {
        let (_, maddpg, learn) = crate::rl::Preset::Mappo.values();
        Self {
            hidden: maddpg.hidden,
            embed: 32,
            head,
            gamma: maddpg.gamma,
            action_repeat: maddpg.action_repeat,
            // No entropy bonus: with it the log-std grew through long runs over many
            // maps (docs/generalist.md, "Choosing the task mix").
            ppo: PpoConfig {
                entropy: 0.0,
                ..PpoConfig::default()
            },
            learn: LearnConfig {
                demo_episodes: 1000,
                demonstrator: crate::rl::Demonstrator::Intercept,
                ..learn
            },
            blind_position: false,
        }
    }
}

/// The acting part of a generalist: what evaluation needs.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralPolicy {
    /// The actor (output: the pre-tanh action mean).
    pub actor: SetNet,
    /// Log standard deviation of the actions.
    pub log_std: [f32; ACT],
    /// Capability vectors of the database's robot types.
    pub caps: CapTable,
    /// Row widths.
    pub widths: Widths,
}

impl GeneralPolicy {
    /// The action means (tanh applied) of `rows`' police [n × 2].
    pub fn means(&self, rows: &Rows, from: usize, act: &mut SetActivations) -> Vec<f32> {
        self.actor.forward(
            batch(rows, from, rows.len() - from, self.actor.shape, false),
            act,
        );
        act.y.iter().map(|v| v.tanh()).collect()
    }

    /// The same networks for robots of `db` (a database written after training, with
    /// robot types the policy never saw): the capability vectors are read from `db`.
    /// Refused when `db`'s terrains are not the training database's (`training`), in
    /// order: they fix the observation's terrain one-hot and the capability vector.
    pub fn for_database(
        &self,
        training: &crate::db::Database,
        db: &crate::db::Database,
    ) -> Result<Self, String> {
        let names = |d: &crate::db::Database| -> Vec<String> {
            d.terrains().iter().map(|t| t.name.clone()).collect()
        };
        if names(training) != names(db) {
            return Err(format!(
                "the policy was trained on the terrains {} and cannot read a database with {}",
                names(training).join(", "),
                names(db).join(", ")
            ));
        }
        Ok(Self {
            caps: CapTable::new(db),
            ..self.clone()
        })
    }

    /// Deterministic actions (the means) for every police robot in `env` now.
    pub fn act(&self, env: &TrainEnv, obs: &mut Vec<f32>, rows: &mut Rows) -> Vec<[f64; 2]> {
        obs.resize(env.n_agents() * env.obs_len(), 0.0);
        env.observe(obs);
        rows.clear();
        append_rows(env, obs, &self.caps, self.widths, rows);
        let mu = self.means(rows, 0, &mut SetActivations::default());
        mu.chunks(ACT)
            .map(|m| [f64::from(m[0]), f64::from(m[1])])
            .collect()
    }
}

/// Rows `from..from + n` of `rows` as a batch for a network of shape `s` (the critic's
/// columns if `critic`).
fn batch(rows: &Rows, from: usize, n: usize, s: SetShape, critic: bool) -> SetBatch<'_> {
    let (own, members) = if critic {
        (&rows.critic_own, &rows.critic_members)
    } else {
        (&rows.own, &rows.members)
    };
    SetBatch {
        n,
        slots: SLOTS,
        own: &own[from * s.own..(from + n) * s.own],
        members: &members[from * SLOTS * s.member..(from + n) * SLOTS * s.member],
        mask: &rows.mask[from * SLOTS..(from + n) * SLOTS],
        cap: &rows.cap[from * s.cap..(from + n) * s.cap],
    }
}

/// The networks, their optimisers and the value normaliser.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralNets {
    /// Actor and its log-std, with the capability table.
    pub policy: GeneralPolicy,
    /// The centralised critic (normalised values).
    pub critic: SetNet,
    /// Adam of the actor.
    pub actor_opt: Adam,
    /// Adam of the critic.
    pub critic_opt: Adam,
    /// Adam of the log-std.
    pub log_std_opt: Adam,
    /// Value normaliser.
    pub norm: ValueNorm,
}

impl GeneralNets {
    /// Fresh networks for rows of `widths`.
    pub fn new(cfg: &GeneralConfig, caps: CapTable, widths: Widths, rng: &mut ChaCha8Rng) -> Self {
        let ashape = SetShape {
            own: widths.own,
            member: widths.member,
            cap: widths.cap,
            embed: cfg.embed,
            hidden: cfg.hidden,
            out: ACT,
            head: cfg.head,
        };
        let cshape = SetShape {
            own: widths.critic_own,
            member: widths.critic_member,
            out: 1,
            head: Head::Concat,
            ..ashape
        };
        let actor = SetNet::new(ashape, 0.01, rng);
        let critic = SetNet::new(cshape, 1.0, rng);
        let p = &cfg.ppo;
        Self {
            actor_opt: Adam::new(actor.params.len(), p.lr, p.grad_clip),
            critic_opt: Adam::new(critic.params.len(), p.critic_lr, p.grad_clip),
            log_std_opt: Adam::new(ACT, p.lr, p.grad_clip),
            policy: GeneralPolicy {
                actor,
                log_std: [p.log_std_init as f32; ACT],
                caps,
                widths,
            },
            critic,
            norm: ValueNorm::default(),
        }
    }
}

/// One episode as the update needs it (per control step, police inner).
#[derive(Debug, Clone, Default)]
struct Traj {
    rows: Rows,
    /// Police in the team.
    n: usize,
    act: Vec<f32>,
    logp: Vec<f32>,
    value: Vec<f32>,
    reward: Vec<f64>,
    demo: Vec<bool>,
    /// Normalised values after the last step (0 when terminated).
    last_value: Vec<f32>,
    terminated: bool,
}

/// An episode's task and its record.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskEpisode {
    /// The task.
    pub task: Task,
    /// How it went.
    pub record: EpisodeRecord,
}

/// A generalist's training run in memory.
pub struct GeneralTrainer {
    /// Hyper-parameters.
    pub cfg: GeneralConfig,
    /// The networks.
    pub nets: GeneralNets,
    /// What episodes are drawn from.
    pub tasks: TaskSet,
    run_seed: u64,
    /// The minibatch shuffles' stream (every other draw comes from an episode's own).
    pub(crate) sample_rng: ChaCha8Rng,
    /// Episodes finished.
    pub episodes: u64,
    /// Control steps taken.
    pub steps: u64,
    /// Updates done.
    pub updates: u64,
    /// Set when an update's loss was not finite.
    pub diverged: Option<String>,
    /// Mean actor and critic loss of the last update.
    pub last_loss: (f64, f64),
    /// Updates not yet written out: (control steps then, mean losses and the mean old
    /// value, denormalised), one entry per update ([`crate::rl::Run`] drains them).
    pub pending_updates: Vec<(u64, UpdateStats)>,
    /// The update's buffers (actor's and critic's activations), kept between updates.
    buffers: (SetActivations, SetActivations),
}

/// A fresh environment for `task` of `tasks`, first episode from `seed`.
pub fn task_env(tasks: &TaskSet, task: &Task, cfg: &GeneralConfig, seed: u64) -> TrainEnv {
    let arena: std::sync::Arc<Arena> = tasks.maps[task.map].1.clone();
    let spec = RewardSpec::plain(task.team.len(), true);
    TrainEnv::new(arena, task.team.clone(), spec, cfg.action_repeat, seed)
        .with_learn(cfg.learn.clone(), cfg.gamma)
}

impl GeneralTrainer {
    /// A new run on `tasks` from `run_seed`.
    pub fn new(tasks: TaskSet, cfg: GeneralConfig, run_seed: u64) -> Self {
        let db = &tasks.maps[0].1.db;
        let caps = CapTable::new(db);
        let probe = Task {
            map: 0,
            team: tasks.teams[0].clone(),
        };
        let env = task_env(&tasks, &probe, &cfg, 0);
        let widths = Widths::of(&env, &caps);
        let widths = if cfg.blind_position {
            widths.blind_position(&env)
        } else {
            widths
        };
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed(run_seed ^ EPISODE_STREAM, 1 << 40));
        let nets = GeneralNets::new(&cfg, caps, widths, &mut rng);
        Self {
            cfg,
            nets,
            tasks,
            run_seed,
            sample_rng: rng,
            episodes: 0,
            steps: 0,
            updates: 0,
            diverged: None,
            buffers: Default::default(),
            last_loss: (0.0, 0.0),
            pending_updates: Vec::new(),
        }
    }

    /// The stream of episode `index`: its task, start and action noise.
    fn stream(&self, index: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(episode_seed(self.run_seed ^ EPISODE_STREAM, index))
    }

    /// Play the next `ppo.worlds` episodes (fewer at the end of a run of `total`) and
    /// update once; their tasks and records in episode order.
    pub fn iteration(&mut self, total: u64) -> Vec<TaskEpisode> {
        let first = self.episodes;
        let n = total.saturating_sub(first).min(self.cfg.ppo.worlds as u64);
        let streams: Vec<(u64, ChaCha8Rng)> =
            (first..first + n).map(|k| (k, self.stream(k))).collect();
        let this = &*self;
        let played: Vec<(Traj, TaskEpisode)> = streams
            .into_par_iter()
            .map(|(k, mut rng)| this.play(k, &mut rng))
            .collect();
        let (trajs, eps): (Vec<Traj>, Vec<TaskEpisode>) = played.into_iter().unzip();
        self.episodes += n;
        self.steps += eps.iter().map(|e| u64::from(e.record.steps)).sum::<u64>();
        self.update(&trajs);
        eps
    }

    /// Play episode `index` with the frozen networks, drawing from `rng`.
    fn play(&self, index: u64, rng: &mut ChaCha8Rng) -> (Traj, TaskEpisode) {
        let task = self.tasks.draw(rng);
        let faults = self.tasks.draw_faults(&task.team, rng);
        let seed = episode_seed(self.run_seed, index);
        let mut env = task_env(&self.tasks, &task, &self.cfg, seed);
        if !faults.is_empty() {
            env = env.with_faults(faults);
        }
        let phase = self.cfg.learn.phase(index);
        let mut demo = (phase == "demo").then(|| self.cfg.learn.demonstrator.police());
        let n = task.team.len();
        let mut t = Traj {
            n,
            ..Traj::default()
        };
        let (mut obs, mut act) = (
            vec![0f32; env.n_agents() * env.obs_len()],
            SetActivations::default(),
        );
        let (mut police_reward, mut criminal_reward, mut steps) = (0.0, 0.0, 0u32);
        loop {
            let shown = demo.as_mut().map(|d| env.scripted_police_actions(d));
            let mut actions = self.step_policy(&env, &mut obs, &mut t, shown, rng, &mut act);
            actions.push(env.scripted_criminal_action());
            let out = env.step(&actions);
            steps += 1;
            t.reward.extend_from_slice(&out.rewards[..n]);
            police_reward += out.rewards[..n].iter().sum::<f64>();
            criminal_reward += out.rewards[n];
            if out.terminated || out.truncated {
                t.terminated = out.terminated;
                break;
            }
        }
        t.last_value = if t.terminated {
            vec![0.0; n]
        } else {
            env.observe(&mut obs);
            let mut tail = Rows::default();
            let p = &self.nets.policy;
            append_rows(&env, &obs, &p.caps, p.widths, &mut tail);
            self.values(&tail, 0, &mut act)
        };
        let rewards = [police_reward, criminal_reward];
        let record = EpisodeRecord::of(index, seed, steps, env.episode(), rewards, phase);
        (t, TaskEpisode { task, record })
    }

    /// The critic's normalised values of rows `from..` of `rows`.
    fn values(&self, rows: &Rows, from: usize, act: &mut SetActivations) -> Vec<f32> {
        let s = self.nets.critic.shape;
        self.nets
            .critic
            .forward(batch(rows, from, rows.len() - from, s, true), act);
        act.y.clone()
    }

    /// Observe, record every police robot's rows, value and action (the demonstrated one
    /// if `shown`, else a draw from the Gaussian), and return the actions clipped.
    fn step_policy(
        &self,
        env: &TrainEnv,
        obs: &mut [f32],
        t: &mut Traj,
        shown: Option<Vec<[f64; 2]>>,
        rng: &mut ChaCha8Rng,
        act: &mut SetActivations,
    ) -> Vec<[f64; 2]> {
        env.observe(obs);
        let from = t.rows.len();
        let p = &self.nets.policy;
        append_rows(env, obs, &p.caps, p.widths, &mut t.rows);
        let values = self.values(&t.rows, from, act);
        t.value.extend_from_slice(&values);
        let policy = &self.nets.policy;
        let mu = policy.means(&t.rows, from, act);
        let ls = &policy.log_std;
        let mut actions = Vec::with_capacity(t.n + 1);
        for i in 0..t.n {
            let m = &mu[i * ACT..(i + 1) * ACT];
            let a: [f32; ACT] = match &shown {
                Some(d) => d[i].map(|x| x.clamp(-1.0, 1.0) as f32),
                None => std::array::from_fn(|d| {
                    let z: f64 = StandardNormal.sample(rng);
                    m[d] + ls[d].exp() * z as f32
                }),
            };
            t.act.extend_from_slice(&a);
            t.logp.push(ppo::log_prob(&a, m, ls) as f32);
            t.demo.push(shown.is_some());
            actions.push(a.map(|x| f64::from(x).clamp(-1.0, 1.0)));
        }
        actions
    }
}

/// An iteration's samples: every row with its action, old log-probability, advantage,
/// value target and old value.
#[derive(Debug, Default)]
struct Samples {
    rows: Rows,
    act: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    target: Vec<f32>,
    v_old: Vec<f32>,
    demo: Vec<bool>,
}

impl GeneralTrainer {
    /// GAE per police robot and episode, the value normaliser updated, rows flattened.
    fn samples(&mut self, trajs: &[Traj]) -> Samples {
        let (gamma, lambda) = (self.cfg.gamma, self.cfg.ppo.gae_lambda);
        let norm = self.nets.norm;
        let mut per: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = Vec::new();
        for t in trajs {
            let steps = t.reward.len() / t.n;
            for i in 0..t.n {
                let r: Vec<f64> = (0..steps).map(|k| t.reward[k * t.n + i]).collect();
                let v: Vec<f64> = (0..steps)
                    .map(|k| norm.denormalize(f64::from(t.value[k * t.n + i])))
                    .collect();
                let last = norm.denormalize(f64::from(t.last_value[i]));
                let (adv, ret) = ppo::gae(&r, &v, last, t.terminated, gamma, lambda);
                per.push((adv, ret, v));
            }
        }
        let all: Vec<f64> = per.iter().flat_map(|p| p.1.iter().copied()).collect();
        self.nets.norm.update(&all);
        let norm = self.nets.norm;
        let w = self.nets.policy.widths;
        let mut s = Samples::default();
        let mut k = 0;
        for t in trajs {
            let first = k;
            k += t.n;
            for row in 0..t.rows.len() {
                let (step, i) = (row / t.n, row % t.n);
                let (adv, ret, v) = &per[first + i];
                s.rows.push_row(&t.rows, row, w);
                s.act.extend_from_slice(&t.act[row * ACT..(row + 1) * ACT]);
                s.logp.push(t.logp[row]);
                s.adv.push(adv[step] as f32);
                s.target.push(norm.normalize(ret[step]) as f32);
                s.v_old.push(norm.normalize(v[step]) as f32);
                s.demo.push(t.demo[row]);
            }
        }
        normalize_advantages(&mut s);
        s
    }

    fn update(&mut self, trajs: &[Traj]) {
        let s = self.samples(trajs);
        let n = s.logp.len();
        let mut order: Vec<usize> = (0..n).collect();
        let (mut actor_loss, mut critic_loss, mut count) = (0.0, 0.0, 0usize);
        for _ in 0..self.cfg.ppo.epochs {
            order.shuffle(&mut self.sample_rng);
            let k = self.cfg.ppo.minibatches;
            for mb in 0..k {
                let rows = &order[mb * n / k..(mb + 1) * n / k];
                if rows.is_empty() {
                    continue;
                }
                let (a, c) = self.step(&s, rows);
                actor_loss += a;
                critic_loss += c;
                count += 1;
            }
        }
        self.updates += 1;
        self.last_loss = (
            actor_loss / count.max(1) as f64,
            critic_loss / count.max(1) as f64,
        );
        let norm = self.nets.norm;
        let value: f64 = s
            .v_old
            .iter()
            .map(|&v| norm.denormalize(f64::from(v)))
            .sum();
        self.pending_updates.push((
            self.steps,
            UpdateStats {
                critic_loss: vec![self.last_loss.1 as f32],
                actor_loss: vec![self.last_loss.0 as f32],
                mean_q: vec![(value / n.max(1) as f64) as f32],
            },
        ));
        if !(f64::is_finite(actor_loss) && f64::is_finite(critic_loss)) {
            self.diverged = Some(format!(
                "update {} (episode {}): the loss is not finite",
                self.updates, self.episodes
            ));
        }
    }

    /// One minibatch step of the actor and the critic (on two threads).
    fn step(&mut self, s: &Samples, rows: &[usize]) -> (f64, f64) {
        let w = self.nets.policy.widths;
        let mut mb = Rows::default();
        for &r in rows {
            mb.push_row(&s.rows, r, w);
        }
        let pick = |v: &[f32], k: usize| -> Vec<f32> {
            rows.iter()
                .flat_map(|&r| v[r * k..(r + 1) * k].iter().copied())
                .collect()
        };
        let mb_s = MiniBatch {
            rows: &mb,
            act: pick(&s.act, ACT),
            logp: pick(&s.logp, 1),
            adv: pick(&s.adv, 1),
            target: pick(&s.target, 1),
            v_old: pick(&s.v_old, 1),
            demo: rows.iter().map(|&r| s.demo[r]).collect(),
        };
        let nets = &mut self.nets;
        nets.actor_opt.t += 1;
        nets.critic_opt.t += 1;
        nets.log_std_opt.t = nets.actor_opt.t;
        let ppo = &self.cfg.ppo;
        let GeneralNets {
            policy,
            critic,
            actor_opt,
            critic_opt,
            log_std_opt,
            ..
        } = nets;
        let (aa, ca) = &mut self.buffers;
        rayon::join(
            || actor_step(policy, actor_opt, log_std_opt, &mb_s, ppo, aa),
            || critic_step(critic, critic_opt, &mb_s, ppo, ca),
        )
    }
}

/// A minibatch gathered.
struct MiniBatch<'a> {
    rows: &'a Rows,
    act: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    target: Vec<f32>,
    v_old: Vec<f32>,
    demo: Vec<bool>,
}

fn actor_step(
    policy: &mut GeneralPolicy,
    opt: &mut Adam,
    ls_opt: &mut Adam,
    mb: &MiniBatch,
    ppo: &PpoConfig,
    act: &mut SetActivations,
) -> f64 {
    let n = mb.logp.len();
    let shape = policy.actor.shape;
    policy
        .actor
        .forward(batch(mb.rows, 0, n, shape, false), act);
    let (loss, dy, dls) = actor_loss_grad(
        &act.y,
        &policy.log_std,
        &mb.act,
        &mb.logp,
        &mb.adv,
        &mb.demo,
        ppo,
    );
    let g = policy
        .actor
        .backward(batch(mb.rows, 0, n, shape, false), act, &dy);
    let t = opt.t;
    Adam::step_agent(
        opt.lr,
        opt.clip,
        t,
        &mut policy.actor.params,
        &g,
        &mut opt.m,
        &mut opt.v,
    );
    let (m, v) = (&mut ls_opt.m, &mut ls_opt.v);
    Adam::step_agent(ls_opt.lr, ls_opt.clip, t, &mut policy.log_std, &dls, m, v);
    loss
}

fn critic_step(
    critic: &mut SetNet,
    opt: &mut Adam,
    mb: &MiniBatch,
    ppo: &PpoConfig,
    act: &mut SetActivations,
) -> f64 {
    let n = mb.logp.len();
    let shape = critic.shape;
    critic.forward(batch(mb.rows, 0, n, shape, true), act);
    let inv = 1.0 / n as f64;
    let mut loss = 0.0;
    let dy: Vec<f32> = (0..n)
        .map(|r| {
            let (l, g) = ppo::value_loss(
                f64::from(act.y[r]),
                f64::from(mb.v_old[r]),
                f64::from(mb.target[r]),
                ppo.value_clip,
            );
            loss += l * inv;
            (g * inv) as f32
        })
        .collect();
    let g = critic.backward(batch(mb.rows, 0, n, shape, true), act, &dy);
    let t = opt.t;
    Adam::step_agent(
        opt.lr,
        opt.clip,
        t,
        &mut critic.params,
        &g,
        &mut opt.m,
        &mut opt.v,
    );
    loss
}

/// Advantages to mean 0 and standard deviation 1 over the policy's own rows.
fn normalize_advantages(s: &mut Samples) {
    let own: Vec<usize> = (0..s.adv.len()).filter(|&r| !s.demo[r]).collect();
    ppo::normalize_advantages(&mut s.adv, &own);
}

/// Deterministic evaluation of `policy` on `team` in `arena` against the scripted
/// criminal: the capture count of `episodes` episodes from the evaluation seeds of
/// `seed` (the same episodes for every policy and team of a comparison).
pub fn evaluate_team(
    policy: &GeneralPolicy,
    tasks: &TaskSet,
    task: &Task,
    cfg: &GeneralConfig,
    episodes: u64,
    seed: u64,
) -> u64 {
    evaluate_team_outcomes(policy, tasks, task, cfg, episodes, seed)
        .iter()
        .filter(|o| o.0)
        .count() as u64
}

/// [`evaluate_team`] per episode: whether it was a capture, and the police (team
/// indices) within the capture radius at the end.
pub fn evaluate_team_outcomes(
    policy: &GeneralPolicy,
    tasks: &TaskSet,
    task: &Task,
    cfg: &GeneralConfig,
    episodes: u64,
    seed: u64,
) -> Vec<(bool, Vec<usize>)> {
    (0..episodes)
        .into_par_iter()
        .map(|k| {
            let s = policy_episode(
                policy,
                tasks,
                task,
                cfg,
                crate::rl::eval_seed(seed, k),
                false,
            );
            (s.status == crate::sim::Status::Captured, s.engaged)
        })
        .collect()
}

/// One deterministic episode of `policy` on `task` against the scripted criminal from
/// episode seed `seed` (an evaluation seed), summarised as the simulator summarises a
/// scripted one (rewards summed over the team; every position per step if `record`).
pub fn policy_episode(
    policy: &GeneralPolicy,
    tasks: &TaskSet,
    task: &Task,
    cfg: &GeneralConfig,
    seed: u64,
    record: bool,
) -> crate::sim::EpisodeSummary {
    let mut env = task_env(tasks, task, cfg, seed);
    if record {
        env.record_trajectories(true);
        env.reset(seed);
    }
    let (mut obs, mut rows) = (Vec::new(), Rows::default());
    let n = task.team.len();
    let (mut police, mut criminal) = (0.0, 0.0);
    loop {
        let mut a = policy.act(&env, &mut obs, &mut rows);
        a.push(env.scripted_criminal_action());
        let out = env.step(&a);
        police += out.rewards[..n].iter().sum::<f64>();
        criminal += out.rewards[n];
        if out.terminated || out.truncated {
            break;
        }
    }
    let ep = env.episode();
    let captured = ep.status() == crate::sim::Status::Captured;
    crate::sim::EpisodeSummary {
        seed,
        steps: ep.steps(),
        status: ep.status(),
        capture_time_s: captured.then(|| ep.time_s()),
        engaged: ep.engaged().to_vec(),
        police_reward: vec![police],
        criminal_reward: criminal,
        trajectory_hash: 0,
        trajectory: env.trajectory().map(<[_]>::to_vec),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-world trainer on the plaza for `teams`.
    fn trainer(teams: &[&[&str]], head: Head) -> GeneralTrainer {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let data = crate::db::DataDir::resolve(Some(&root)).unwrap();
        let db = data.database().unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let teams = teams
            .iter()
            .map(|t| t.iter().map(|n| db.robot_by_name(n).unwrap()).collect())
            .collect();
        let sim = crate::rl::Preset::Mappo.values().0;
        let arena = Arena::new(db, map, sim).unwrap();
        let tasks = TaskSet::new(vec![("risman_plaza".into(), arena)], teams).unwrap();
        let mut cfg = GeneralConfig::preset(head);
        cfg.ppo.worlds = 2;
        cfg.learn.demo_episodes = 0;
        GeneralTrainer::new(tasks, cfg, 5)
    }

    /// With `blind_position` the actor's rows hold zeros where `own.pos` is, and only
    /// there: the critic's rows and every other actor input are the sighted run's.
    #[test]
    fn a_blind_actor_reads_no_position_and_everything_else() {
        let sighted = trainer(&[&["firefly", "iris"]], Head::Concat);
        let mut blind_cfg = sighted.cfg.clone();
        blind_cfg.blind_position = true;
        let blind = GeneralTrainer::new(sighted.tasks.clone(), blind_cfg, 5);
        let at = blind.nets.policy.widths.blind_pos.expect("blind widths");
        let rows = |t: &GeneralTrainer| {
            let task = t.tasks.draw(&mut t.stream(0));
            let env = task_env(&t.tasks, &task, &t.cfg, 9);
            let (mut obs, mut rows) = (Vec::new(), Rows::default());
            t.nets.policy.act(&env, &mut obs, &mut rows);
            rows
        };
        let (a, b) = (rows(&sighted), rows(&blind));
        let w = sighted.nets.policy.widths.own;
        assert_eq!(a.critic_own, b.critic_own);
        for r in 0..a.len() {
            for k in 0..w {
                let (x, y) = (a.own[r * w + k], b.own[r * w + k]);
                if k == at || k == at + 1 {
                    assert_eq!(y, 0.0);
                    assert_ne!(x, 0.0, "a spawn off the map's corner has a position");
                } else {
                    assert_eq!(x, y, "input {k}");
                }
            }
        }
    }

    /// Before the update steps, the networks give every stored row the log-probability
    /// and value the rollout recorded: rows, actions and episodes line up.
    #[test]
    fn the_update_sees_the_rows_the_rollout_acted_on() {
        for head in [Head::Concat, Head::Hyper] {
            let t = trainer(&[&["firefly", "iris", "husky"], &["iris", "husky"]], head);
            let mut rngs: Vec<ChaCha8Rng> = (0..2).map(|k| t.stream(k)).collect();
            let trajs: Vec<Traj> = (0..2).map(|k| t.play(k, &mut rngs[k as usize]).0).collect();
            let mut t = t;
            let s = t.samples(&trajs);
            let n = s.logp.len();
            assert_eq!(n, trajs.iter().map(|t| t.rows.len()).sum::<usize>());
            let p = &t.nets.policy;
            let mut act = SetActivations::default();
            p.actor
                .forward(batch(&s.rows, 0, n, p.actor.shape, false), &mut act);
            for r in 0..n {
                let mu: Vec<f32> = act.y[r * ACT..(r + 1) * ACT]
                    .iter()
                    .map(|v| v.tanh())
                    .collect();
                let lp = ppo::log_prob(&s.act[r * ACT..(r + 1) * ACT], &mu, &p.log_std);
                assert!(
                    (lp - f64::from(s.logp[r])).abs() < 1e-4,
                    "{head:?} row {r}: {lp} vs {}",
                    s.logp[r]
                );
            }
            let c = &t.nets.critic;
            c.forward(batch(&s.rows, 0, n, c.shape, true), &mut act);
            let norm = t.nets.norm;
            let first = &trajs[0];
            for r in 0..first.value.len() {
                let v = norm.normalize(ValueNorm::default().denormalize(f64::from(first.value[r])));
                assert!((v - f64::from(s.v_old[r])).abs() < 1e-4, "value row {r}");
                assert!((act.y[r] - first.value[r]).abs() < 1e-5, "critic row {r}");
            }
        }
    }

    /// One policy acts for a lone robot and for a team of six (two of each type) on the
    /// plaza: finite actions in the box for every robot at every step of an episode.
    #[test]
    fn the_policy_runs_teams_of_one_and_six() {
        for head in [Head::Concat, Head::Hyper] {
            let t = trainer(
                &[
                    &["iris"],
                    &["firefly", "firefly", "iris", "iris", "husky", "husky"],
                ],
                head,
            );
            for task in [0, 1] {
                let task = Task {
                    map: 0,
                    team: t.tasks.teams[task].clone(),
                };
                let mut env = task_env(&t.tasks, &task, &t.cfg, 3);
                let (mut obs, mut rows) = (Vec::new(), Rows::default());
                for _ in 0..20 {
                    let mut a = t.nets.policy.act(&env, &mut obs, &mut rows);
                    assert_eq!(a.len(), task.team.len());
                    assert!(a.iter().flatten().all(|x| x.is_finite() && x.abs() <= 1.0));
                    a.push(env.scripted_criminal_action());
                    let out = env.step(&a);
                    if out.terminated || out.truncated {
                        break;
                    }
                }
            }
        }
    }

    /// A database written after training with a new robot type (a slow drone that sees
    /// farther than any bundled one): the policy runs a team with it; a database with
    /// other terrains is refused.
    #[test]
    fn the_policy_runs_a_robot_type_added_after_training() {
        let t = trainer(&[&["firefly", "iris"]], Head::Hyper);
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let read = |f: &str| std::fs::read_to_string(root.join("capabilities").join(f)).unwrap();
        let robots = read("robots.csv") + "owl,uav,0.4,a slow drone with a long sight\n";
        let mut caps = read("capabilities.csv");
        for (terrain, v, r) in [
            ("open", 2.5, 45),
            ("road", 2.5, 45),
            ("forest", 1.5, 12),
            ("covered", 2.5, 0),
            ("building", 2.5, 45),
            ("water", 2.5, 45),
        ] {
            caps += &format!("owl,{terrain},{v},0.5,{r}\n");
        }
        let p = std::path::Path::new("x.csv");
        let db = crate::db::Database::parse((p, &read("terrains.csv")), (p, &robots), (p, &caps))
            .unwrap();
        let training = t.tasks.maps[0].1.db.clone();
        let policy = t.nets.policy.for_database(&training, &db).unwrap();
        let data = crate::db::DataDir::resolve(Some(&root)).unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let arena = Arena::new(db.clone(), map, t.tasks.maps[0].1.config.clone()).unwrap();
        let owl = db.robot_by_name("owl").unwrap();
        let team = vec![owl, db.robot_by_name("iris").unwrap()];
        let tasks = TaskSet::new(vec![("risman_plaza".into(), arena)], vec![team.clone()]).unwrap();
        let mut env = task_env(&tasks, &Task { map: 0, team }, &t.cfg, 4);
        let (mut obs, mut rows) = (Vec::new(), Rows::default());
        let mut a = policy.act(&env, &mut obs, &mut rows);
        assert!(a.iter().flatten().all(|x| x.is_finite()));
        assert_eq!(&rows.cap[..policy.caps.len()], policy.caps.of(owl));
        a.push(env.scripted_criminal_action());
        env.step(&a);
        // The capability vector keeps its length: the networks read it unchanged.
        assert!(t.nets.policy.caps.len() == policy.caps.len());
        let terrains = read("terrains.csv").replace("water,~", "lava,~");
        let caps2 = caps.replace(",water,", ",lava,");
        let other = crate::db::Database::parse((p, &terrains), (p, &robots), (p, &caps2)).unwrap();
        let err = t.nets.policy.for_database(&training, &other).unwrap_err();
        assert!(err.contains("lava"), "{err}");
    }
}
