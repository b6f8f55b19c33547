//! The training loop: roll out episodes with exploration noise, fill the replay buffer,
//! update every `update_every` steps after the warm-up. Every random draw (weights,
//! noise, replay sampling, episode seeds) comes from streams derived from the run seed.

#![forbid(unsafe_code)]

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

use super::config::MaddpgConfig;
use super::env::{RewardSpec, TrainEnv};
use super::learn::LearnConfig;
use super::maddpg::{Maddpg, UpdateStats};
use super::replay::{Batch, ReplayBuffer, Transition};
use crate::db::RobotTypeId;
use crate::sim::{episode_seed, Arena, Episode, Police, Status};

/// Who controls the criminal, in training, in evaluation and as written in
/// `config.toml`: the one type of this concept.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum CriminalKind {
    /// Learns, with the run's algorithm (MADDPG, MATD3 or MAPPO).
    #[value(alias = "agent")]
    Learned,
    /// The simulator's scripted criminal.
    Scripted,
}

/// The name training code has used for [`CriminalKind`]: the same type.
pub type CriminalMode = CriminalKind;

/// What one training episode gives.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Episode index in the run.
    pub index: u64,
    /// Its seed.
    pub seed: u64,
    /// Control steps.
    pub steps: u32,
    /// Simulator steps.
    pub sim_steps: u32,
    /// How it ended.
    pub status: Status,
    /// Capture time in seconds (captures only).
    pub capture_time_s: Option<f64>,
    /// Sum of the police's training rewards.
    pub police_reward: f64,
    /// The criminal's training reward.
    pub criminal_reward: f64,
    /// Police (team indices) within the capture radius at the capture.
    pub engaged: Vec<usize>,
    /// Curriculum phase of the episode (`main` without a curriculum).
    pub phase: &'static str,
}

impl EpisodeRecord {
    /// The record of episode `index` (seed `seed`, `steps` control steps, curriculum
    /// `phase`) that ended as `ep`, with the police's and the criminal's reward sums.
    pub(crate) fn of(
        index: u64,
        seed: u64,
        steps: u32,
        ep: &Episode,
        [police_reward, criminal_reward]: [f64; 2],
        phase: &'static str,
    ) -> Self {
        Self {
            index,
            seed,
            steps,
            sim_steps: ep.steps(),
            status: ep.status(),
            capture_time_s: (ep.status() == Status::Captured).then(|| ep.time_s()),
            police_reward,
            criminal_reward,
            engaged: ep.engaged().to_vec(),
            phase,
        }
    }
}

/// A training run in memory.
pub struct Trainer {
    /// Hyper-parameters.
    pub cfg: MaddpgConfig,
    /// Reward forms, observations, schedules.
    pub learn: LearnConfig,
    /// The networks.
    pub model: Maddpg,
    /// The replay buffer.
    pub replay: ReplayBuffer,
    env: TrainEnv,
    criminal_mode: CriminalMode,
    run_seed: u64,
    pub(crate) noise_rng: ChaCha8Rng,
    pub(crate) sample_rng: ChaCha8Rng,
    batch: Batch,
    /// Episodes finished.
    pub episodes: u64,
    /// Control steps taken in all.
    pub steps: u64,
    /// Updates done in all.
    pub updates_done: u64,
    /// Updates since the caller last drained them: (control step, statistics).
    pub pending_updates: Vec<(u64, UpdateStats)>,
    /// Set when an update gave a non-finite loss or Q value (the episode stopped there):
    /// which update, agent and tensor.
    pub diverged: Option<String>,
}

/// The first non-finite value of an update's statistics: agent and tensor (the actor
/// loss only on an update that stepped the actors).
fn non_finite(s: &UpdateStats, actor_step: bool) -> Option<String> {
    for (i, ((c, a), q)) in s
        .critic_loss
        .iter()
        .zip(&s.actor_loss)
        .zip(&s.mean_q)
        .enumerate()
    {
        for (name, v, check) in [
            ("critic loss", *c, true),
            ("mean Q", *q, true),
            ("actor loss", *a, actor_step),
        ] {
            if check && !v.is_finite() {
                return Some(format!("agent {i}'s {name} is {v}"));
            }
        }
    }
    None
}

fn stream(run_seed: u64, k: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(episode_seed(run_seed ^ 0x5EED_0000_0000_0000, k))
}

impl Trainer {
    /// A new run for `team` on `arena`.
    pub fn new(
        arena: Arc<Arena>,
        team: Vec<RobotTypeId>,
        spec: RewardSpec,
        criminal_mode: CriminalMode,
        cfg: MaddpgConfig,
        learn: LearnConfig,
        run_seed: u64,
    ) -> Self {
        let env = TrainEnv::new(
            arena,
            team,
            spec,
            cfg.action_repeat,
            episode_seed(run_seed, 0),
        )
        .with_learn(learn.clone(), cfg.gamma);
        let agents = match criminal_mode {
            CriminalMode::Learned => env.n_agents(),
            CriminalMode::Scripted => env.n_agents() - 1,
        };
        let observed = if learn.critic_state {
            env.n_agents()
        } else {
            agents
        };
        let obs_len = env.obs_len();
        let model =
            Maddpg::with_observed(agents, observed, obs_len, 2, &cfg, &mut stream(run_seed, 1));
        let replay = ReplayBuffer::with_observed(agents, observed, obs_len, 2, cfg.buffer_size);
        Self {
            model,
            replay,
            env,
            criminal_mode,
            run_seed,
            noise_rng: stream(run_seed, 2),
            sample_rng: stream(run_seed, 3),
            batch: Batch::default(),
            episodes: 0,
            steps: 0,
            updates_done: 0,
            pending_updates: Vec::new(),
            diverged: None,
            cfg,
            learn,
        }
    }

    /// Run one episode with exploration noise, learning as it goes.
    pub fn episode(&mut self) -> EpisodeRecord {
        let index = self.episodes;
        let seed = episode_seed(self.run_seed, index);
        self.env.reset(seed);
        let n_all = self.env.n_agents();
        let learned = self.model.agents;
        let observed = self.model.observed;
        let len = self.env.obs_len();
        let mut obs = vec![0f32; n_all * len];
        let mut next = vec![0f32; n_all * len];
        self.env.observe(&mut obs);
        let sigma = self.learn.noise_at(self.cfg.noise_std, index);
        let noise = Normal::new(0.0, sigma.max(1e-12)).expect("finite std");
        let phase = self.learn.phase(index);
        let scripted_criminal = self.criminal_mode == CriminalMode::Scripted || phase != "main";
        let mut demo = (phase == "demo").then(|| self.learn.demonstrator.police());
        let (mut police_reward, mut criminal_reward, mut steps) = (0.0, 0.0, 0u32);
        loop {
            let (mut act, actions) = self.actions(
                &obs[..learned * len],
                demo.as_mut(),
                &noise,
                sigma,
                scripted_criminal,
            );
            let out = self.env.step(&actions);
            steps += 1;
            self.steps += 1;
            self.env.observe(&mut next);
            let rew: Vec<f32> = out.rewards[..learned].iter().map(|&r| r as f32).collect();
            police_reward += out.rewards[..n_all - 1].iter().sum::<f64>();
            criminal_reward += out.rewards[n_all - 1];
            act.truncate(learned * 2);
            self.replay.push(&Transition {
                obs: &obs[..observed * len],
                act: &act,
                rew: &rew,
                next_obs: &next[..observed * len],
                terminated: out.terminated,
            });
            if self.update_due() && self.update(index) {
                break;
            }
            std::mem::swap(&mut obs, &mut next);
            if out.terminated || out.truncated {
                break;
            }
        }
        self.episodes += 1;
        let rewards = [police_reward, criminal_reward];
        EpisodeRecord::of(index, seed, steps, self.env.episode(), rewards, phase)
    }

    /// The actions of one control step: the actors' (or the demonstrating scripted
    /// police's) plus exploration noise, clipped, and the criminal's (scripted when the
    /// run or the curriculum says so); the learned agents' as the replay records them,
    /// and every agent's as the environment takes them.
    fn actions(
        &mut self,
        obs: &[f32],
        demo: Option<&mut Police>,
        noise: &Normal<f64>,
        sigma: f64,
        scripted_criminal: bool,
    ) -> (Vec<f32>, Vec<[f64; 2]>) {
        let mut mu = self.model.act(obs);
        if let Some(d) = demo {
            for (i, a) in self.env.scripted_police_actions(d).iter().enumerate() {
                mu[2 * i] = a[0].clamp(-1.0, 1.0) as f32;
                mu[2 * i + 1] = a[1].clamp(-1.0, 1.0) as f32;
            }
        }
        let mut act: Vec<f32> = mu
            .iter()
            .map(|&a| {
                let e = if sigma > 0.0 {
                    noise.sample(&mut self.noise_rng) as f32
                } else {
                    0.0
                };
                (a + e).clamp(-1.0, 1.0)
            })
            .collect();
        let mut actions: Vec<[f64; 2]> = act
            .chunks(2)
            .map(|c| [f64::from(c[0]), f64::from(c[1])])
            .collect();
        if self.criminal_mode == CriminalMode::Scripted {
            actions.push(self.env.scripted_criminal_action());
        } else if scripted_criminal {
            // Curriculum: the scripted criminal acts; the replay records its action.
            let c = self
                .env
                .scripted_criminal_action()
                .map(|x| x.clamp(-1.0, 1.0));
            let last = actions.len() - 1;
            actions[last] = c;
            act[2 * last] = c[0] as f32;
            act[2 * last + 1] = c[1] as f32;
        }
        (act, actions)
    }

    /// Whether an update is due after this control step (every `update_every` steps once
    /// the replay holds the warm-up).
    fn update_due(&self) -> bool {
        self.steps.is_multiple_of(self.cfg.update_every as u64)
            && self.replay.len() >= self.cfg.warmup.max(self.cfg.batch_size)
    }

    /// One update on a sampled minibatch during episode `index`, its statistics queued;
    /// whether it diverged (the episode stops there).
    fn update(&mut self, index: u64) -> bool {
        self.replay
            .sample(self.cfg.batch_size, &mut self.sample_rng, &mut self.batch);
        let s = if self.model.twin {
            let k = self.batch.len * self.model.agents * self.model.act_len;
            let z: Vec<f32> = (0..k)
                .map(|_| StandardNormal.sample(&mut self.sample_rng))
                .collect();
            let actor_step = self.updates_done.is_multiple_of(self.cfg.policy_delay);
            self.model.update_with(&self.batch, Some(&z), actor_step)
        } else {
            self.model.update(&self.batch)
        };
        let actor_step =
            !self.model.twin || self.updates_done.is_multiple_of(self.cfg.policy_delay);
        if let Some(bad) = non_finite(&s, actor_step) {
            self.diverged = Some(format!(
                "update {} (control step {}, episode {}): {bad}",
                self.updates_done, self.steps, index
            ));
        }
        self.updates_done += 1;
        self.pending_updates.push((self.steps, s));
        self.diverged.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SimConfig;

    fn trainer(seed: u64) -> Trainer {
        trainer_with(seed, CriminalMode::Scripted, LearnConfig::default())
    }

    fn trainer_with(seed: u64, mode: CriminalMode, learn: LearnConfig) -> Trainer {
        let data = crate::db::DataDir::resolve(Some(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data"),
        ))
        .unwrap();
        let db = data.database().unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let team: Vec<_> = ["firefly", "iris"]
            .iter()
            .map(|n| db.robot_by_name(n).unwrap())
            .collect();
        let arena = Arena::new(
            db,
            map,
            SimConfig {
                max_steps: 200,
                ..SimConfig::default()
            },
        )
        .unwrap();
        let cfg = MaddpgConfig {
            batch_size: 32,
            warmup: 64,
            update_every: 10,
            hidden: 16,
            buffer_size: 10_000,
            ..MaddpgConfig::default()
        };
        Trainer::new(
            arena,
            team,
            RewardSpec::plain(2, true),
            mode,
            cfg,
            learn,
            seed,
        )
    }

    #[test]
    fn the_critic_sees_the_scripted_criminals_observation_with_critic_state() {
        let full = LearnConfig {
            critic_state: true,
            ..LearnConfig::default()
        };
        let mut t = trainer_with(3, CriminalMode::Scripted, full.clone());
        let o = t.env.obs_len();
        // Two police actors; three observation slots for the critics.
        assert_eq!((t.model.agents, t.model.observed), (2, 3));
        assert_eq!(t.model.actor.shape.inp, o);
        assert_eq!(t.model.critic.shape.inp, 3 * o + 2 * 2);
        let mut start = vec![0f32; 3 * o];
        t.env.observe(&mut start);
        t.episode();
        // The first transition holds every robot's observation at the start, the
        // criminal's (its absolute position first) last.
        let first = &t.replay.fields()[0].1[..3 * o];
        assert_eq!(first, &start[..]);
        assert!(first[2 * o..].iter().any(|&x| x != 0.0));
        // Without it the critics see the police only.
        let plain = trainer_with(3, CriminalMode::Scripted, LearnConfig::default());
        assert_eq!(plain.model.observed, 2);
        assert_eq!(plain.model.critic.shape.inp, 2 * o + 2 * 2);
        // With a learned criminal its observation is in the critics' input already:
        // the option changes nothing.
        let run = |learn: LearnConfig| {
            let mut t = trainer_with(4, CriminalMode::Learned, learn);
            let recs: Vec<EpisodeRecord> = (0..8).map(|_| t.episode()).collect();
            (
                t.model.observed,
                recs,
                t.pending_updates.clone(),
                t.model.critic.params.clone(),
            )
        };
        let (a, b) = (run(full), run(LearnConfig::default()));
        assert_eq!(a.0, 3);
        assert!(!a.2.is_empty(), "some updates happened");
        assert_eq!(a, b);
    }

    #[test]
    fn episodes_fill_the_replay_and_update_after_the_warm_up() {
        let mut t = trainer(1);
        let mut total = 0u64;
        for _ in 0..4 {
            let r = t.episode();
            assert!(r.steps >= 1 && r.steps <= 40, "steps {}", r.steps);
            total += u64::from(r.steps);
        }
        assert_eq!(t.replay.len() as u64, total);
        assert_eq!(t.steps, total);
        let expected = (1..=total).filter(|s| s % 10 == 0 && *s >= 64).count();
        assert_eq!(t.updates_done as usize, expected);
        assert_eq!(t.pending_updates.len(), expected);
        assert!(t
            .pending_updates
            .iter()
            .all(|(step, u)| step % 10 == 0 && u.critic_loss.iter().all(|x| x.is_finite())));
    }

    #[test]
    fn same_seed_same_run() {
        let run = |seed| {
            let mut t = trainer(seed);
            let recs: Vec<EpisodeRecord> = (0..3).map(|_| t.episode()).collect();
            (recs, t.pending_updates.clone())
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5).0, run(6).0);
    }
}
