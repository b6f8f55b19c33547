//! The replay buffer: a ring of joint transitions, struct of arrays, sampled with a
//! seeded RNG so that a run is reproducible and resumable bit for bit.

#![forbid(unsafe_code)]

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One joint transition of all agents.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition<'a> {
    /// Every agent's observation, concatenated (agents × obs_len).
    pub obs: &'a [f32],
    /// Every agent's action (agents × act_len).
    pub act: &'a [f32],
    /// Every agent's reward.
    pub rew: &'a [f32],
    /// Every agent's next observation.
    pub next_obs: &'a [f32],
    /// The episode terminated (capture or site reached) at this step: no bootstrap.
    /// Truncation (step limit) is not termination and still bootstraps.
    pub terminated: bool,
}

/// A sampled minibatch, row-major: `obs[b * agents * obs_len ..]` and so on.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Batch {
    /// Rows sampled.
    pub len: usize,
    /// Observations (len × agents × obs_len).
    pub obs: Vec<f32>,
    /// Actions (len × agents × act_len).
    pub act: Vec<f32>,
    /// Rewards (len × agents).
    pub rew: Vec<f32>,
    /// Next observations.
    pub next_obs: Vec<f32>,
    /// 1 where not terminated (the TD target's bootstrap mask), else 0.
    pub not_done: Vec<f32>,
}

/// Fixed-capacity ring buffer of joint transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    agents: usize,
    observed: usize,
    obs_len: usize,
    act_len: usize,
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    not_done: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer for `agents` agents with observations of `obs_len` and actions of `act_len`.
    pub fn new(agents: usize, obs_len: usize, act_len: usize, capacity: usize) -> Self {
        Self::with_observed(agents, agents, obs_len, act_len, capacity)
    }

    /// As [`ReplayBuffer::new`], with `observed` ≥ `agents` observation slots per row
    /// (the agents', then those of robots without an actor, for the critics).
    pub fn with_observed(
        agents: usize,
        observed: usize,
        obs_len: usize,
        act_len: usize,
        capacity: usize,
    ) -> Self {
        assert!(capacity > 0, "capacity must be positive");
        assert!(observed >= agents, "every agent is observed");
        Self {
            agents,
            observed,
            obs_len,
            act_len,
            capacity,
            len: 0,
            next: 0,
            obs: Vec::new(),
            act: Vec::new(),
            rew: Vec::new(),
            next_obs: Vec::new(),
            not_done: Vec::new(),
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the buffer is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn put(dst: &mut Vec<f32>, row: usize, src: &[f32]) {
        let w = src.len();
        if dst.len() < (row + 1) * w {
            dst.resize((row + 1) * w, 0.0);
        }
        dst[row * w..(row + 1) * w].copy_from_slice(src);
    }

    /// Add a transition, overwriting the oldest when full.
    pub fn push(&mut self, t: &Transition) {
        assert_eq!(
            t.obs.len(),
            self.observed * self.obs_len,
            "observation width"
        );
        assert_eq!(
            t.next_obs.len(),
            self.observed * self.obs_len,
            "next observation width"
        );
        assert_eq!(t.act.len(), self.agents * self.act_len, "action width");
        assert_eq!(t.rew.len(), self.agents, "one reward per agent");
        let r = self.next;
        Self::put(&mut self.obs, r, t.obs);
        Self::put(&mut self.act, r, t.act);
        Self::put(&mut self.rew, r, t.rew);
        Self::put(&mut self.next_obs, r, t.next_obs);
        Self::put(
            &mut self.not_done,
            r,
            &[if t.terminated { 0.0 } else { 1.0 }],
        );
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// The ring's write position (the slot the next push overwrites).
    pub fn next_slot(&self) -> usize {
        self.next
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The filled rows of each field, in slot order: observations, actions, rewards,
    /// next observations, not-done flags (for checkpoints).
    pub fn fields(&self) -> [(&'static str, &[f32], usize); 5] {
        let (wo, wa) = (self.observed * self.obs_len, self.agents * self.act_len);
        let n = self.len;
        [
            ("replay.obs", &self.obs[..n * wo], wo),
            ("replay.act", &self.act[..n * wa], wa),
            ("replay.rew", &self.rew[..n * self.agents], self.agents),
            ("replay.next_obs", &self.next_obs[..n * wo], wo),
            ("replay.not_done", &self.not_done[..n], 1),
        ]
    }

    /// Slot of the row that follows `slot` in time, if it is in the buffer.
    fn successor(&self, slot: usize) -> Option<usize> {
        let newest = (self.next + self.capacity - 1) % self.capacity;
        (slot != newest && self.len > 0).then_some((slot + 1) % self.capacity)
    }

    /// The next observations without the redundancy a checkpoint need not store: for
    /// each filled row a link flag (1 when its next observation is, bit for bit, the
    /// observation of the row that follows it in time), and the next observations of the
    /// unlinked rows (episode ends and the newest row), in slot order.
    pub fn next_obs_compact(&self) -> (Vec<f32>, Vec<f32>) {
        let wo = self.observed * self.obs_len;
        let mut link = Vec::with_capacity(self.len);
        let mut rest = Vec::new();
        for i in 0..self.len {
            let row = &self.next_obs[i * wo..(i + 1) * wo];
            let same = self.successor(i).is_some_and(|j| {
                let succ = &self.obs[j * wo..(j + 1) * wo];
                row.iter()
                    .zip(succ)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            });
            link.push(if same { 1.0 } else { 0.0 });
            if !same {
                rest.extend_from_slice(row);
            }
        }
        (link, rest)
    }

    /// Width of an observation row (every observed slot), for checkpoints.
    pub fn obs_width(&self) -> usize {
        self.observed * self.obs_len
    }

    /// The next observations of `len` rows written up to position `next`, rebuilt from
    /// the observations and [`ReplayBuffer::next_obs_compact`]'s link flags and rest.
    /// On a mismatch (a flag that is not 0 or 1, a link with no successor, too few or too
    /// many rest rows), what is wrong.
    pub fn expand_next_obs(
        &self,
        len: usize,
        next: usize,
        obs: &[f32],
        link: &[f32],
        rest: &[f32],
    ) -> Result<Vec<f32>, String> {
        let wo = self.obs_width();
        if len > self.capacity || next >= self.capacity || obs.len() != len * wo {
            return Err(format!("{len} rows do not fit the buffer's shape"));
        }
        if link.len() != len {
            return Err(format!("{} link flags for {len} rows", link.len()));
        }
        let probe = Self {
            len,
            next,
            obs: Vec::new(),
            act: Vec::new(),
            rew: Vec::new(),
            next_obs: Vec::new(),
            not_done: Vec::new(),
            ..*self
        };
        let mut out = Vec::with_capacity(len * wo);
        let mut rest_rows = rest.chunks_exact(wo);
        if !rest.len().is_multiple_of(wo.max(1)) {
            return Err(format!(
                "{} rest values are not whole rows of {wo}",
                rest.len()
            ));
        }
        for (i, &flag) in link.iter().enumerate() {
            match (flag.to_bits(), probe.successor(i)) {
                (b, Some(j)) if b == 1.0f32.to_bits() && j < len => {
                    out.extend_from_slice(&obs[j * wo..(j + 1) * wo]);
                }
                (b, _) if b == 0.0f32.to_bits() => match rest_rows.next() {
                    Some(row) => out.extend_from_slice(row),
                    None => return Err(format!("row {i}: no next observation left in the rest")),
                },
                _ => return Err(format!("row {i}: link flag {flag} is not a valid 0 or 1")),
            }
        }
        if rest_rows.next().is_some() {
            return Err("more next observations in the rest than unlinked rows".into());
        }
        Ok(out)
    }

    /// Refill from checkpointed fields (the order of [`ReplayBuffer::fields`]) holding `len`
    /// rows, with write position `next`. On a shape mismatch, which field and why.
    pub fn restore(
        &mut self,
        len: usize,
        next: usize,
        fields: [Vec<f32>; 5],
    ) -> Result<(), String> {
        if len > self.capacity || next >= self.capacity || (len < self.capacity && next != len) {
            return Err(format!(
                "{len} rows with write position {next} do not fit a buffer of {}",
                self.capacity
            ));
        }
        let widths = self.fields().map(|f| (f.0, f.2));
        for ((name, w), f) in widths.iter().zip(&fields) {
            if f.len() != len * w {
                return Err(format!("{name}: {} values, expected {len} × {w}", f.len()));
            }
        }
        let [obs, act, rew, next_obs, not_done] = fields;
        self.obs = obs;
        self.act = act;
        self.rew = rew;
        self.next_obs = next_obs;
        self.not_done = not_done;
        self.len = len;
        self.next = next;
        Ok(())
    }

    /// Sample `n` rows uniformly with replacement using `rng` into `out`.
    pub fn sample(&self, n: usize, rng: &mut ChaCha8Rng, out: &mut Batch) {
        assert!(!self.is_empty(), "sampling an empty buffer");
        let (wo, wa, wr) = (
            self.observed * self.obs_len,
            self.agents * self.act_len,
            self.agents,
        );
        out.len = n;
        for v in [&mut out.obs, &mut out.next_obs] {
            v.clear();
            v.reserve(n * wo);
        }
        out.act.clear();
        out.rew.clear();
        out.not_done.clear();
        for _ in 0..n {
            let i = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[i * wo..(i + 1) * wo]);
            out.next_obs
                .extend_from_slice(&self.next_obs[i * wo..(i + 1) * wo]);
            out.act.extend_from_slice(&self.act[i * wa..(i + 1) * wa]);
            out.rew.extend_from_slice(&self.rew[i * wr..(i + 1) * wr]);
            out.not_done.push(self.not_done[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn tr(x: f32, terminated: bool) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>, bool) {
        (
            vec![x, x + 0.5],
            vec![-x],
            vec![x * 10.0],
            vec![x + 1.0, x + 1.5],
            terminated,
        )
    }

    #[test]
    fn ring_overwrites_oldest_and_masks_terminals() {
        let mut r = ReplayBuffer::new(1, 2, 1, 3);
        for k in 0..5 {
            let (o, a, w, n, d) = tr(k as f32, k == 4);
            r.push(&Transition {
                obs: &o,
                act: &a,
                rew: &w,
                next_obs: &n,
                terminated: d,
            });
        }
        assert_eq!(r.len(), 3);
        // Rows now hold transitions 3, 4, 2 (slots 0, 1, 2).
        let mut b = Batch::default();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        r.sample(64, &mut rng, &mut b);
        let mut seen: Vec<i64> = b.obs.chunks(2).map(|c| c[0] as i64).collect();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen, vec![2, 3, 4]);
        for (row, nd) in b.obs.chunks(2).zip(&b.not_done) {
            assert_eq!(*nd, if row[0] == 4.0 { 0.0 } else { 1.0 }, "row {row:?}");
        }
        // Rows stay aligned across fields.
        for k in 0..b.len {
            assert_eq!(b.rew[k], b.obs[2 * k] * 10.0);
            assert_eq!(b.next_obs[2 * k], b.obs[2 * k] + 1.0);
            assert_eq!(b.act[k], -b.obs[2 * k]);
        }
    }

    #[test]
    fn sampling_is_seeded() {
        let mut r = ReplayBuffer::new(1, 2, 1, 100);
        for k in 0..50 {
            let (o, a, w, n, d) = tr(k as f32, false);
            r.push(&Transition {
                obs: &o,
                act: &a,
                rew: &w,
                next_obs: &n,
                terminated: d,
            });
        }
        let draw = |seed| {
            let mut b = Batch::default();
            r.sample(32, &mut ChaCha8Rng::seed_from_u64(seed), &mut b);
            b
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
    }

    /// Pushes `n` transitions in episodes of `ep` steps, the next observation of each
    /// step the observation of the next (a fresh start after an episode end).
    fn episodes(r: &mut ReplayBuffer, n: usize, ep: usize) {
        for k in 0..n {
            let o = [k as f32, -(k as f32)];
            let end = (k + 1) % ep == 0;
            let nx = if end {
                [1e6 + k as f32, 7.0]
            } else {
                [(k + 1) as f32, -((k + 1) as f32)]
            };
            r.push(&Transition {
                obs: &o,
                act: &[0.5],
                rew: &[1.0],
                next_obs: &nx,
                terminated: end,
            });
        }
    }

    #[test]
    fn compact_next_obs_round_trips_through_the_ring() {
        // Not yet full, exactly full, and wrapped many times with the newest row mid-ring.
        for (cap, n) in [(10, 7), (10, 10), (10, 37), (1, 5)] {
            let mut r = ReplayBuffer::new(1, 2, 1, cap);
            episodes(&mut r, n, 4);
            let (link, rest) = r.next_obs_compact();
            let unlinked = link.iter().filter(|&&f| f == 0.0).count();
            // Episode ends and the newest row carry their own next observation.
            let ends = (0..r.len()).filter(|&i| r.not_done[i] == 0.0).count();
            let newest_is_end = r.not_done[(r.next + cap - 1) % cap] == 0.0;
            assert_eq!(
                unlinked,
                ends + usize::from(!newest_is_end),
                "cap {cap} n {n}"
            );
            assert_eq!(rest.len(), unlinked * 2);
            let back = r
                .expand_next_obs(r.len(), r.next_slot(), &r.obs, &link, &rest)
                .unwrap();
            assert_eq!(back, r.next_obs, "cap {cap} n {n}");
        }
    }

    #[test]
    fn damaged_compact_next_obs_is_refused() {
        let mut r = ReplayBuffer::new(1, 2, 1, 10);
        episodes(&mut r, 13, 4);
        let (link, rest) = r.next_obs_compact();
        let expand = |link: &[f32], rest: &[f32]| {
            r.expand_next_obs(r.len(), r.next_slot(), &r.obs, link, rest)
        };
        assert!(expand(&link, &rest).is_ok());
        let mut bad = link.clone();
        bad[0] = 0.5;
        assert!(expand(&bad, &rest).unwrap_err().contains("row 0"));
        // The newest row has no successor: a link there is invalid.
        let mut bad = link.clone();
        bad[(r.next_slot() + 9) % 10] = 1.0;
        assert!(expand(&bad, &rest).is_err());
        assert!(expand(&link, &rest[..rest.len() - 2]).is_err());
        let mut more = rest.clone();
        more.extend([1.0, 2.0]);
        assert!(expand(&link, &more).unwrap_err().contains("more next"));
        assert!(expand(&link[1..], &rest).is_err());
    }
}
