//! Evaluating a run's policies: loading its actors from the latest checkpoint and
//! playing deterministic (or noisy, as a diagnostic) episodes on seeds apart from training.

#![forbid(unsafe_code)]

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::config::{CriminalKind, RunConfig, RunSetup};
use crate::error::{Error, Result};
use crate::rl::checkpoint;
use crate::rl::config::Algorithm;
use crate::rl::maddpg::act_with;
use crate::rl::mappo::MappoNets;
use crate::rl::mlp::{Mlp, MlpShape};
use crate::rl::train::CriminalMode;
use crate::sim::{episode_seed, Status};

/// A run's trained policies, loaded for evaluation.
pub struct Policies {
    /// The configuration.
    pub config: RunConfig,
    /// Arena, team and reward spec.
    pub built: RunSetup,
    /// Actors of the learned agents (police, then the criminal when it learned).
    pub actor: Mlp,
    /// Episodes the checkpoint had trained.
    pub trained_episodes: u64,
}

impl Policies {
    /// Load the latest checkpoint's actors of the run in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let cfg_path = dir.join("config.toml");
        let config = RunConfig::load(&cfg_path)?;
        let built = config.build(&cfg_path)?;
        let root = dir.join("checkpoints");
        if !root.join("latest").exists() {
            return Err(Error::request(format!(
                "{}: no checkpoint yet (train it first, or resume it with `mixrl train --resume`)",
                dir.display()
            )));
        }
        // The integrity a resume checks, so that a damaged or edited run is refused here
        // too: no linked checkpoints/, the config as created, the CSVs as recorded.
        super::dir::refuse_link(&root)?;
        super::dir::check_unchanged(&root.join(super::dir::ORIGINAL_CONFIG), &cfg_path)?;
        let loaded = checkpoint::load_latest(&root)?;
        super::verify_csvs(dir)?;
        let agents = match config.run.criminal {
            CriminalKind::Learned => built.team.len() + 1,
            CriminalKind::Scripted => built.team.len(),
        };
        let shape = MlpShape {
            inp: built.obs_len(),
            hidden: config.maddpg.hidden,
            out: 2,
        };
        let actor = match (&config.ppo, config.maddpg.algorithm) {
            (Some(ppo), Algorithm::Mappo) => {
                let db = &built.arena.db;
                let template = MappoNets::new(
                    &built.team,
                    db.target(),
                    config.run.criminal == CriminalKind::Learned,
                    db.robots().len(),
                    built.obs_len(),
                    config.maddpg.hidden,
                    ppo,
                    &mut ChaCha8Rng::seed_from_u64(0),
                );
                loaded.mappo_nets(&template)?.expanded_actor()
            }
            _ => loaded.actor(agents, shape)?,
        };
        Ok(Self {
            config,
            built,
            actor,
            trained_episodes: loaded.meta.episodes,
        })
    }
}

impl Policies {
    /// Whether the run trained a criminal (the actors hold one more agent than police).
    pub fn has_learned_criminal(&self) -> bool {
        self.config.run.criminal == CriminalKind::Learned
    }
}

/// One evaluation episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalEpisode {
    /// Seed.
    pub seed: u64,
    /// How it ended.
    pub status: Status,
    /// Simulator steps.
    pub sim_steps: u32,
    /// Capture time (captures only).
    pub capture_time_s: Option<f64>,
    /// Sum of the police's training rewards.
    pub police_reward: f64,
    /// The criminal's.
    pub criminal_reward: f64,
    /// Police (team indices) within the capture radius at the capture.
    pub engaged: Vec<usize>,
    /// Positions per simulator step, when recorded.
    pub trajectory: Option<Vec<Vec<[f64; 2]>>>,
    /// What the learned agents saw, did and got per control step, when recorded.
    pub controls: Option<ControlRecord>,
}

/// The learned agents' side of an episode, per control step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ControlRecord {
    /// Their observations before each control step and once more after the last one
    /// (agents × obs_len, agent-major).
    pub observations: Vec<Vec<f32>>,
    /// Their actions (agents × 2, agent-major), as sent to the environment.
    pub actions: Vec<Vec<f32>>,
    /// Their training rewards.
    pub rewards: Vec<Vec<f64>>,
}

/// Seed of evaluation episode `k` for seed `seed`: a stream apart from the training
/// episodes' (`episode_seed(run_seed, k)`), so evaluation never replays a training episode.
pub fn eval_seed(seed: u64, k: u64) -> u64 {
    episode_seed(seed ^ 0xE7A1_0000_0000_0000, k)
}

/// Run one episode with the deterministic actors (no noise), the criminal learned or scripted.
pub fn eval_episode(
    built: &RunSetup,
    actor: &Mlp,
    criminal_mode: CriminalMode,
    action_repeat: u32,
    seed: u64,
    record: bool,
) -> EvalEpisode {
    eval_episode_noisy(
        built,
        actor,
        criminal_mode,
        action_repeat,
        seed,
        record,
        0.0,
    )
}

/// As [`eval_episode`], with Gaussian noise of standard deviation `noise_std` on the
/// learned agents' actions (clipped to [−1, 1]), drawn from a stream of `seed`: a
/// diagnostic of how much a policy relies on exploration noise. 0 is [`eval_episode`].
pub fn eval_episode_noisy(
    built: &RunSetup,
    actor: &Mlp,
    criminal_mode: CriminalMode,
    action_repeat: u32,
    seed: u64,
    record: bool,
    noise_std: f64,
) -> EvalEpisode {
    let mut noise_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0015_E000_0000_0000);
    let noise = Normal::new(0.0, noise_std.max(1e-12)).expect("finite std");
    let mut env = built.env(action_repeat, seed);
    env.record_trajectories(record);
    env.reset(seed);
    let n_all = env.n_agents();
    let len = env.obs_len();
    let mut obs = vec![0f32; n_all * len];
    let mut act = vec![0f32; actor.agents * 2];
    let mut scratch = vec![0f32; 2 * actor.shape.hidden];
    let (mut police_reward, mut criminal_reward) = (0.0, 0.0);
    let mut controls = record.then(ControlRecord::default);
    loop {
        env.observe(&mut obs);
        act_with(actor, &obs[..actor.agents * len], &mut act, &mut scratch);
        if noise_std > 0.0 {
            for a in act.iter_mut() {
                *a = (*a + noise.sample(&mut noise_rng) as f32).clamp(-1.0, 1.0);
            }
        }
        if let Some(c) = controls.as_mut() {
            c.observations.push(obs[..actor.agents * len].to_vec());
            c.actions.push(act.clone());
        }
        let mut actions: Vec<[f64; 2]> = act
            .chunks(2)
            .take(n_all - 1)
            .map(|c| [f64::from(c[0]), f64::from(c[1])])
            .collect();
        actions.push(if criminal_mode == CriminalMode::Scripted {
            env.scripted_criminal_action()
        } else {
            [
                f64::from(act[2 * (n_all - 1)]),
                f64::from(act[2 * (n_all - 1) + 1]),
            ]
        });
        let out = env.step(&actions);
        police_reward += out.rewards[..n_all - 1].iter().sum::<f64>();
        criminal_reward += out.rewards[n_all - 1];
        if let Some(c) = controls.as_mut() {
            c.rewards.push(out.rewards[..actor.agents].to_vec());
        }
        if out.terminated || out.truncated {
            break;
        }
    }
    if let Some(c) = controls.as_mut() {
        env.observe(&mut obs);
        c.observations.push(obs[..actor.agents * len].to_vec());
    }
    let ep = env.episode();
    EvalEpisode {
        seed,
        status: ep.status(),
        sim_steps: ep.steps(),
        capture_time_s: (ep.status() == Status::Captured).then(|| ep.time_s()),
        police_reward,
        criminal_reward,
        engaged: ep.engaged().to_vec(),
        trajectory: env.trajectory().map(<[_]>::to_vec),
        controls,
    }
}

/// Evaluate `p` on episodes `0..n` of seed `seed` in parallel on the current rayon pool,
/// against the criminal it trained with; results in episode order, identical for any
/// thread count.
pub fn evaluate(p: &Policies, n: u64, seed: u64, on_done: &(dyn Fn() + Sync)) -> Vec<EvalEpisode> {
    evaluate_against(p, p.config.run.criminal, n, seed, on_done)
}

/// As [`evaluate`], against `opponent`: the scripted criminal, or the co-trained one
/// (callers check that the run has one: [`Policies::has_learned_criminal`]).
pub fn evaluate_against(
    p: &Policies,
    opponent: CriminalMode,
    n: u64,
    seed: u64,
    on_done: &(dyn Fn() + Sync),
) -> Vec<EvalEpisode> {
    evaluate_noisy(p, opponent, n, seed, 0.0, on_done)
}

/// As [`evaluate_against`], with action noise of standard deviation `noise_std` (see
/// [`eval_episode_noisy`]).
pub fn evaluate_noisy(
    p: &Policies,
    opponent: CriminalMode,
    n: u64,
    seed: u64,
    noise_std: f64,
    on_done: &(dyn Fn() + Sync),
) -> Vec<EvalEpisode> {
    assert!(
        opponent == CriminalMode::Scripted || p.has_learned_criminal(),
        "no co-trained criminal in this run"
    );
    (0..n)
        .into_par_iter()
        .map(|k| {
            let e = eval_episode_noisy(
                &p.built,
                &p.actor,
                opponent,
                p.config.maddpg.action_repeat,
                eval_seed(seed, k),
                false,
                noise_std,
            );
            on_done();
            e
        })
        .collect()
}
