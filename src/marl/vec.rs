//! Many worlds stepped in parallel on a rayon pool of their own, with automatic reset.

#![forbid(unsafe_code)]

use rayon::prelude::*;

use super::{check_actions, EnvTemplate, MultiEnv};
use crate::error::{Error, Result};
use crate::sim::{episode_seed, Status};

/// What a [`VecEnv`] step writes, world-major (world w's agent i at `w * n_agents + i`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VecStep {
    /// Observations after the step: worlds × agents × obs_len; a world that ended holds
    /// its next episode's first observation.
    pub obs: Vec<f32>,
    /// Rewards: worlds × agents.
    pub rewards: Vec<f32>,
    /// Per world: captured or site reached in this step.
    pub terminated: Vec<bool>,
    /// Per world: the step limit reached in this step.
    pub truncated: Vec<bool>,
    /// Per world that ended in this step, its last observation (zeros elsewhere).
    pub final_obs: Vec<f32>,
    /// Per world: how its episode ended in this step (0 running, 1 captured, 2 site
    /// reached, 3 truncated).
    pub outcome: Vec<u8>,
    /// Per world: the length in control steps of the episode that ended (0 elsewhere).
    pub episode_length: Vec<u32>,
    /// Per world: the seed of the episode that ended (0 elsewhere).
    pub episode_seed: Vec<u64>,
}

/// Caller-owned buffers a [`VecEnv::step_into`] writes, world-major as in [`VecStep`]
/// (the Python binding passes the numpy arrays it returns, so nothing is copied after the
/// step and every world writes its own rows on the pool's threads).
pub struct StepBuffers<'a> {
    /// Worlds × agents × obs_len.
    pub obs: &'a mut [f32],
    /// Worlds × agents.
    pub rewards: &'a mut [f32],
    /// Per world.
    pub terminated: &'a mut [bool],
    /// Per world.
    pub truncated: &'a mut [bool],
    /// Worlds × agents × obs_len: only the rows of worlds that ended are written, the
    /// others are left as they are (pass zeros).
    pub final_obs: &'a mut [f32],
    /// Per world.
    pub outcome: &'a mut [u8],
    /// Per world.
    pub episode_length: &'a mut [u32],
    /// Per world.
    pub episode_seed: &'a mut [u64],
}

fn outcome_code(s: Status) -> u8 {
    match s {
        Status::Running => 0,
        Status::Captured => 1,
        Status::SiteReached => 2,
        Status::Truncated => 3,
    }
}

/// `n` worlds of one environment. World w's k-th episode has seed
/// `episode_seed(stream_w, k)`, the same for any thread count, where stream_w is
/// `episode_seed(seed, w)` for a batch made or reset from one seed, or the stream
/// [`VecEnv::reset_streams`] gave it.
pub struct VecEnv {
    template: EnvTemplate,
    worlds: Vec<MultiEnv>,
    episodes: Vec<u64>,
    streams: Vec<u64>,
    pool: rayon::ThreadPool,
    out: VecStep,
}

impl VecEnv {
    /// `n` worlds (1 ..= 65,536) stepped on `threads` threads (0: one per core).
    pub fn new(template: &EnvTemplate, n: usize, seed: u64, threads: usize) -> Result<Self> {
        if !(1..=65_536).contains(&n) {
            return Err(Error::request(format!(
                "num_envs: {n} is outside 1..=65536"
            )));
        }
        if threads > 1024 {
            return Err(Error::request(format!(
                "threads: {threads} is above the limit 1024"
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::request(format!("threads: {e}")))?;
        let worlds = (0..n)
            .map(|w| template.make(world_seed(seed, w, 0)))
            .collect();
        let (a, l) = (template.n_agents(), template.obs_len());
        let out = VecStep {
            obs: vec![0.0; n * a * l],
            rewards: vec![0.0; n * a],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![0.0; n * a * l],
            outcome: vec![0; n],
            episode_length: vec![0; n],
            episode_seed: vec![0; n],
        };
        let mut v = Self {
            template: template.clone(),
            worlds,
            episodes: vec![0; n],
            streams: (0..n).map(|w| episode_seed(seed, w as u64)).collect(),
            pool,
            out,
        };
        // The worlds start on episode 0 already: only their first observations are due.
        for (w, o) in v.worlds.iter().zip(v.out.obs.chunks_mut(a * l)) {
            w.observe(o);
        }
        Ok(v)
    }

    /// The environment every world follows.
    pub fn template(&self) -> &EnvTemplate {
        &self.template
    }

    /// Number of worlds.
    pub fn len(&self) -> usize {
        self.worlds.len()
    }

    /// Always false: a batch has at least one world.
    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }

    /// Threads of the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Restart every world on episode 0 of stream `seed` (world w's stream is
    /// `episode_seed(seed, w)`); the first observations are in [`VecEnv::last`]`.obs`.
    pub fn reset(&mut self, seed: u64) {
        let streams: Vec<u64> = (0..self.worlds.len())
            .map(|w| episode_seed(seed, w as u64))
            .collect();
        self.restart(streams);
    }

    /// Restart world w on episode 0 of stream `streams[w]` (one per world).
    pub fn reset_streams(&mut self, streams: &[u64]) -> Result<()> {
        if streams.len() != self.worlds.len() {
            return Err(Error::request(format!(
                "seed: {} seeds for {} worlds",
                streams.len(),
                self.worlds.len()
            )));
        }
        self.restart(streams.to_vec());
        Ok(())
    }

    fn restart(&mut self, streams: Vec<u64>) {
        let len = self.template.n_agents() * self.template.obs_len();
        let worlds = &mut self.worlds;
        let obs = &mut self.out.obs;
        self.pool.install(|| {
            worlds
                .par_iter_mut()
                .zip(obs.par_chunks_mut(len))
                .zip(&streams)
                .for_each(|((world, o), &stream)| {
                    world.reset(episode_seed(stream, 0));
                    world.observe(o);
                });
        });
        self.streams = streams;
        self.episodes.fill(0);
        self.out.final_obs.fill(0.0);
        self.out.rewards.fill(0.0);
        self.out.terminated.fill(false);
        self.out.truncated.fill(false);
        self.out.outcome.fill(0);
        self.out.episode_length.fill(0);
        self.out.episode_seed.fill(0);
    }

    /// What the last step (or reset) wrote.
    pub fn last(&self) -> &VecStep {
        &self.out
    }

    /// Step every world with `actions` (worlds × agents × 2), all checked before any
    /// world moves; a world whose episode ends starts its next one at once.
    pub fn step(&mut self, actions: &[f32]) -> Result<&VecStep> {
        self.check(actions)?;
        let o = &mut self.out;
        let bufs = StepBuffers {
            obs: &mut o.obs,
            rewards: &mut o.rewards,
            terminated: &mut o.terminated,
            truncated: &mut o.truncated,
            final_obs: &mut o.final_obs,
            outcome: &mut o.outcome,
            episode_length: &mut o.episode_length,
            episode_seed: &mut o.episode_seed,
        };
        step_worlds(
            &self.pool,
            &mut self.worlds,
            &mut self.episodes,
            &self.streams,
            actions,
            bufs,
            true,
        );
        Ok(&self.out)
    }

    /// [`VecEnv::step`] writing into the caller's buffers instead of [`VecEnv::last`]
    /// (which keeps what the last `step` or `reset` wrote); `final_obs` rows of worlds
    /// that did not end are not touched. The same worlds, episodes and values as `step`.
    pub fn step_into(&mut self, actions: &[f32], bufs: StepBuffers<'_>) -> Result<()> {
        self.check(actions)?;
        let (n, a, l) = (
            self.worlds.len(),
            self.template.n_agents(),
            self.template.obs_len(),
        );
        for (name, len, want) in [
            ("obs", bufs.obs.len(), n * a * l),
            ("rewards", bufs.rewards.len(), n * a),
            ("terminated", bufs.terminated.len(), n),
            ("truncated", bufs.truncated.len(), n),
            ("final_obs", bufs.final_obs.len(), n * a * l),
            ("outcome", bufs.outcome.len(), n),
            ("episode_length", bufs.episode_length.len(), n),
            ("episode_seed", bufs.episode_seed.len(), n),
        ] {
            if len != want {
                return Err(Error::request(format!(
                    "{name}: a buffer of {len} values, expected {want}"
                )));
            }
        }
        step_worlds(
            &self.pool,
            &mut self.worlds,
            &mut self.episodes,
            &self.streams,
            actions,
            bufs,
            false,
        );
        Ok(())
    }

    fn check(&self, actions: &[f32]) -> Result<()> {
        let a = self.template.n_agents();
        let n = self.worlds.len();
        if actions.len() != n * a * 2 {
            return Err(Error::request(format!(
                "actions: {} values, expected {} ({n} worlds x {a} agents x 2)",
                actions.len(),
                n * a * 2
            )));
        }
        for (w, chunk) in actions.chunks_exact(a * 2).enumerate() {
            check_actions(&self.template.shared, chunk, Some(w))?;
        }
        Ok(())
    }
}

/// One step of every world on `pool` (actions checked), results into `out`; the
/// `final_obs` rows of worlds that did not end are zeroed when `zero_final` is set.
fn step_worlds(
    pool: &rayon::ThreadPool,
    worlds: &mut [MultiEnv],
    episodes: &mut [u64],
    streams: &[u64],
    actions: &[f32],
    out: StepBuffers<'_>,
    zero_final: bool,
) {
    let a = actions.len() / (2 * worlds.len());
    let l = out.obs.len() / (a * worlds.len());
    pool.install(|| {
        worlds
            .par_iter_mut()
            .zip(episodes.par_iter_mut())
            .zip(actions.par_chunks(a * 2))
            .zip(out.obs.par_chunks_mut(a * l))
            .zip(out.final_obs.par_chunks_mut(a * l))
            .zip(out.rewards.par_chunks_mut(a))
            .zip(out.terminated.par_iter_mut())
            .zip(out.truncated.par_iter_mut())
            .zip(out.outcome.par_iter_mut())
            .zip(out.episode_length.par_iter_mut())
            .zip(out.episode_seed.par_iter_mut())
            .enumerate()
            .for_each(
                |(w, ((((((((((world, k), act), o), fin), r), te), tr), oc), len), sd))| {
                    let s = world.step_unchecked(act);
                    for (x, y) in r.iter_mut().zip(&s.rewards) {
                        *x = *y as f32;
                    }
                    (*te, *tr) = (s.terminated, s.truncated);
                    *oc = outcome_code(world.status());
                    if s.terminated || s.truncated {
                        world.observe(fin);
                        (*len, *sd) = (world.control_steps(), world.seed());
                        *k += 1;
                        world.reset(episode_seed(streams[w], *k));
                    } else {
                        if zero_final {
                            fin.fill(0.0);
                        }
                        (*len, *sd) = (0, 0);
                    }
                    world.observe(o);
                },
            );
    });
}

/// The seed of world `w`'s episode `k` in stream `seed`.
pub fn world_seed(seed: u64, w: usize, k: u64) -> u64 {
    episode_seed(episode_seed(seed, w as u64), k)
}
