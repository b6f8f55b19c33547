//! Many independent episodes in parallel (rayon), bit-for-bit reproducible at any
//! thread count: each episode has its own seed and is stepped by one thread.

#![forbid(unsafe_code)]

use std::sync::Arc;

use rayon::prelude::*;

use super::intercept::Interceptor;
use super::scripted::ScriptedPolice;
use super::world::{Arena, Episode, Status};
use crate::db::RobotTypeId;

/// The seed of episode `index` of a run with seed `run_seed` (SplitMix64).
pub fn episode_seed(run_seed: u64, index: u64) -> u64 {
    let mut z = run_seed.wrapping_add(index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What one finished episode gives.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// The episode's seed.
    pub seed: u64,
    /// Steps taken.
    pub steps: u32,
    /// How it ended.
    pub status: Status,
    /// Time of capture in seconds (captures only).
    pub capture_time_s: Option<f64>,
    /// Police (team indices) within the capture radius at the capture.
    pub engaged: Vec<usize>,
    /// Sum of the police's rewards (objective + position) over the episode, per police robot.
    pub police_reward: Vec<f64>,
    /// Sum of the criminal's rewards.
    pub criminal_reward: f64,
    /// FNV-1a hash of every position and velocity bit pattern at every step.
    pub trajectory_hash: u64,
    /// Positions per step (including the start), when recorded.
    pub trajectory: Option<Vec<Vec<[f64; 2]>>>,
}

fn fnv(h: &mut u64, x: f64) {
    for b in x.to_bits().to_le_bytes() {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x0100_0000_01b3);
    }
}

/// Which scripted police drive an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PoliceScript {
    /// Chase what the team has seen, else guard the sites (every figure before the
    /// interceptor)
    #[default]
    Chase,
    /// Predict the criminal's route and meet it there in time, two together; search blind
    /// ground
    Intercept,
}

impl PoliceScript {
    /// The name used on the command line and in output files.
    pub fn name(self) -> &'static str {
        match self {
            PoliceScript::Chase => "chase",
            PoliceScript::Intercept => "intercept",
        }
    }
}

/// A scripted police team of either kind, with its state for one episode.
#[derive(Debug, Clone, PartialEq)]
pub enum Police {
    /// The chasing police.
    Chase(ScriptedPolice),
    /// The interceptor.
    Intercept(Interceptor),
}

impl Police {
    /// A fresh team of `kind` for a new episode.
    pub fn new(kind: PoliceScript) -> Self {
        match kind {
            PoliceScript::Chase => Police::Chase(ScriptedPolice::default()),
            PoliceScript::Intercept => Police::Intercept(Interceptor::default()),
        }
    }

    /// Actions for every agent: the police and the scripted criminal.
    pub fn act(&mut self, ep: &Episode) -> Vec<[f64; 2]> {
        match self {
            Police::Chase(p) => p.act(ep),
            Police::Intercept(p) => p.act(ep),
        }
    }

    /// The velocity each police robot wants now (before steering).
    pub fn wanted_velocities(&mut self, ep: &Episode) -> Vec<[f64; 2]> {
        match self {
            Police::Chase(p) => p.wanted_velocities(ep),
            Police::Intercept(p) => p.wanted_velocities(ep),
        }
    }
}

/// Run one episode with the scripted (chasing) police and criminal.
pub fn run_scripted(
    arena: &Arc<Arena>,
    team: &[RobotTypeId],
    seed: u64,
    record: bool,
) -> EpisodeSummary {
    run_scripted_with(arena, team, seed, record, PoliceScript::Chase)
}

/// Run one episode with the scripted police of kind `police` and the scripted criminal.
pub fn run_scripted_with(
    arena: &Arc<Arena>,
    team: &[RobotTypeId],
    seed: u64,
    record: bool,
    police: PoliceScript,
) -> EpisodeSummary {
    let mut ep = Episode::new(arena.clone(), team, seed);
    let mut policy = Police::new(police);
    let n = ep.agents().len();
    let mut police_reward = vec![0.0; n - 1];
    let mut criminal_reward = 0.0;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let snapshot = |ep: &Episode| ep.agents().iter().map(|a| a.pos).collect::<Vec<_>>();
    let mut traj = record.then(|| vec![snapshot(&ep)]);
    while ep.status() == Status::Running {
        let actions = policy.act(&ep);
        let r = ep.step(&actions);
        for (i, x) in r.iter().enumerate() {
            if i + 1 < n {
                police_reward[i] += x.objective + x.position;
            } else {
                criminal_reward += x.objective;
            }
        }
        for a in ep.agents() {
            fnv(&mut h, a.pos[0]);
            fnv(&mut h, a.pos[1]);
            fnv(&mut h, a.vel[0]);
            fnv(&mut h, a.vel[1]);
        }
        if let Some(t) = traj.as_mut() {
            t.push(snapshot(&ep));
        }
    }
    EpisodeSummary {
        seed,
        steps: ep.steps(),
        status: ep.status(),
        capture_time_s: (ep.status() == Status::Captured).then(|| ep.time_s()),
        engaged: ep.engaged().to_vec(),
        police_reward,
        criminal_reward,
        trajectory_hash: h,
        trajectory: traj,
    }
}

/// Run episodes `0..n` of a run with seed `run_seed` in parallel on the current rayon
/// pool; results in episode order. `on_done` is called once per finished episode (from
/// any thread), for progress reporting.
pub fn run_many(
    arena: &Arc<Arena>,
    team: &[RobotTypeId],
    run_seed: u64,
    n: u64,
    on_done: &(dyn Fn() + Sync),
) -> Vec<EpisodeSummary> {
    run_many_with(arena, team, run_seed, n, PoliceScript::Chase, on_done)
}

/// [`run_many`] with the scripted police of kind `police`.
pub fn run_many_with(
    arena: &Arc<Arena>,
    team: &[RobotTypeId],
    run_seed: u64,
    n: u64,
    police: PoliceScript,
    on_done: &(dyn Fn() + Sync),
) -> Vec<EpisodeSummary> {
    (0..n)
        .into_par_iter()
        .map(|i| {
            let s = run_scripted_with(arena, team, episode_seed(run_seed, i), false, police);
            on_done();
            s
        })
        .collect()
}

/// Step every episode once with the scripted policies and write every agent's
/// observation into `obs` (episode-major, then agent, then feature) — the unit of the
/// throughput benchmark: one env-step = every agent acts once, with observations and
/// rewards computed. Finished episodes restart with the next seed from `next_seed`.
pub fn step_scripted(
    episodes: &mut [(Episode, ScriptedPolice, u64)],
    team: &[RobotTypeId],
    obs: &mut [f32],
) -> f64 {
    let per = episodes.first().map_or(0, |(e, _, _)| {
        e.agents().len() * e.arena().obs_len(e.n_police())
    });
    let one = |(ep, pol, seed): &mut (Episode, ScriptedPolice, u64), o: &mut [f32]| -> f64 {
        if ep.status() != Status::Running {
            *seed = episode_seed(*seed, 1);
            *ep = Episode::new(ep.arena().clone(), team, *seed);
            *pol = ScriptedPolice::default();
        }
        let actions = pol.act(ep);
        let r = ep.step(&actions);
        let len = ep.arena().obs_len(ep.n_police());
        for (i, chunk) in o.chunks_mut(len).enumerate() {
            ep.observe_into(i, chunk);
        }
        r.iter().map(|x| x.objective + x.position).sum::<f64>()
    };
    if episodes.len() == 1 {
        // No thread hand-off for a single world.
        return one(&mut episodes[0], obs);
    }
    episodes
        .par_iter_mut()
        .zip(obs.par_chunks_mut(per.max(1)))
        .map(|(e, o)| one(e, o))
        .sum()
}
