//! What the capability-conditioned police read: per police robot its own observation
//! without the teammate fields, its capability vector and the team's size; its
//! teammates as a set of rows (relative state when seen, capability vector always: a
//! team knows its roster). The centralised critic reads MAPPO's global state instead:
//! every agent's observation, teammate blocks padded with zeros to a team of
//! [`MAX_TEAM`] (police slots, then the criminal), and the agent's slot one-hot; its set
//! rows hold the teammates' capability vectors only. A critic given the agent's own
//! features and the criminal's state aligned with them fits the potential-form shaping
//! exactly (value loss ≈ 0.001), which leaves the advantages only the sparse terminal
//! signal: with it the generalist did not learn at all (docs/generalist.md).
//!
//! A capability vector is read from the database for a robot type: per terrain (in the
//! database's order) its speed cap, acceleration cap and sensing radius, scaled as in
//! the observation, then 1 for a drone (it moves and sees over what stops a ground
//! robot) and its body radius. A type added to the data files after training gets its
//! vector the same way.

#![forbid(unsafe_code)]

use crate::db::{Database, RobotKind, RobotTypeId};
use crate::rl::env::TrainEnv;
use crate::sim::{CAP_ACCEL_SCALE, CAP_RADIUS_SCALE_M, CAP_SPEED_SCALE};

/// The largest team the networks take (teammate slots are one fewer).
pub const MAX_TEAM: usize = 6;
/// Teammate slots per row.
pub const SLOTS: usize = MAX_TEAM - 1;
/// Values of a teammate's observed state (seen flag, relative position and velocity).
const MATE_OBS: usize = 5;

/// Capability vector of every robot type of a database.
#[derive(Debug, Clone, PartialEq)]
pub struct CapTable {
    vecs: Vec<Vec<f32>>,
}

impl CapTable {
    /// The vectors of `db`'s robot types.
    pub fn new(db: &Database) -> Self {
        let vecs = db
            .robot_ids()
            .map(|r| {
                let mut v: Vec<f32> = db
                    .terrain_ids()
                    .flat_map(|t| {
                        let c = db.capability(r, t);
                        [
                            c.v_max / CAP_SPEED_SCALE,
                            c.accel / CAP_ACCEL_SCALE,
                            c.obs_radius / CAP_RADIUS_SCALE_M,
                        ]
                    })
                    .map(|x| x as f32)
                    .collect();
                let robot = db.robot(r);
                v.push(if robot.kind == RobotKind::Uav {
                    1.0
                } else {
                    0.0
                });
                v.push(robot.body_radius_m as f32);
                v
            })
            .collect();
        Self { vecs }
    }

    /// Length of one vector (3 per terrain, plus 2).
    pub fn len(&self) -> usize {
        self.vecs.first().map_or(0, Vec::len)
    }

    /// Never empty for a loaded database.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Robot type `r`'s vector.
    pub fn of(&self, r: RobotTypeId) -> &[f32] {
        &self.vecs[r.index()]
    }
}

/// Widths of the rows, fixed by the database and the observation settings, whatever the
/// team.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Widths {
    /// Actor's own features.
    pub own: usize,
    /// Actor's teammate row.
    pub member: usize,
    /// Capability vector.
    pub cap: usize,
    /// Critic's global state (padded) and agent one-hot.
    pub critic_own: usize,
    /// Critic's teammate row (capabilities).
    pub critic_member: usize,
    /// Where a police observation's teammate blocks start (after its own fields and the
    /// criminal's block; the same for every team).
    pub mate_at: usize,
    /// Where `own.pos` sits in the actor's own row, when the actor is not told where on
    /// the map it is (zeros in its place; [`Widths::blind_position`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blind_pos: Option<usize>,
}

impl Widths {
    /// The widths for `env`'s observations (any team) and `caps`.
    pub fn of(env: &TrainEnv, caps: &CapTable) -> Self {
        let n = env.n_agents() - 1;
        let own = env.obs_len() - MATE_OBS * (n - 1) + caps.len() + 1;
        let layout = env.obs_layout(0);
        let mate_at = layout
            .iter()
            .find(|f| f.name == "teammate_1.seen")
            .or_else(|| layout.iter().find(|f| f.name.starts_with("site_")))
            .map_or(0, |f| f.start);
        Self {
            own,
            member: MATE_OBS + caps.len(),
            cap: caps.len(),
            critic_own: (MAX_TEAM + 1) * (env.obs_len() + MATE_OBS * (MAX_TEAM - n)) + MAX_TEAM,
            critic_member: caps.len(),
            mate_at,
            blind_pos: None,
        }
    }

    /// These widths with the actor's `own.pos` zeroed (the critic still reads it): a
    /// policy that cannot learn a map's layout by its absolute positions.
    pub fn blind_position(self, env: &TrainEnv) -> Self {
        let at = env
            .obs_layout(0)
            .iter()
            .find(|f| f.name == "own.pos")
            .map(|f| f.start);
        assert!(
            at.is_some_and(|k| k + 2 <= self.mate_at),
            "own.pos before the teammates"
        );
        Self {
            blind_pos: at,
            ..self
        }
    }
}

/// Every police robot's rows at one moment, appended to growing buffers (one row per
/// police robot, SLOTS teammate rows each).
#[derive(Debug, Clone, Default)]
pub struct Rows {
    /// Actor own features.
    pub own: Vec<f32>,
    /// Actor teammate rows.
    pub members: Vec<f32>,
    /// Teammate presence.
    pub mask: Vec<f32>,
    /// Capability vectors.
    pub cap: Vec<f32>,
    /// Critic own features.
    pub critic_own: Vec<f32>,
    /// Critic teammate rows.
    pub critic_members: Vec<f32>,
}

impl Rows {
    /// Rows held.
    pub fn len(&self) -> usize {
        self.mask.len() / SLOTS
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.mask.is_empty()
    }

    /// Empty every buffer (keeping their memory).
    pub fn clear(&mut self) {
        for v in [
            &mut self.own,
            &mut self.members,
            &mut self.mask,
            &mut self.cap,
            &mut self.critic_own,
            &mut self.critic_members,
        ] {
            v.clear();
        }
    }

    /// Append `other`'s row `r` (widths `w`).
    pub fn push_row(&mut self, other: &Rows, r: usize, w: Widths) {
        let copy = |dst: &mut Vec<f32>, src: &[f32], k: usize| {
            dst.extend_from_slice(&src[r * k..(r + 1) * k]);
        };
        copy(&mut self.own, &other.own, w.own);
        copy(&mut self.members, &other.members, SLOTS * w.member);
        copy(&mut self.mask, &other.mask, SLOTS);
        copy(&mut self.cap, &other.cap, w.cap);
        copy(&mut self.critic_own, &other.critic_own, w.critic_own);
        copy(
            &mut self.critic_members,
            &other.critic_members,
            SLOTS * w.critic_member,
        );
    }
}

/// Every agent's observation (`obs`, `n` police of observation length `len` and the
/// criminal) with the teammate (police) blocks padded with zeros to a team of
/// [`MAX_TEAM`], in slots: police 0..n, empty slots, the criminal last. A police
/// observation's teammate blocks start at `mate_at`, the criminal's police blocks one
/// block earlier.
fn padded_state(obs: &[f32], n: usize, len: usize, mate_at: usize) -> Vec<f32> {
    let pad = MATE_OBS * (MAX_TEAM - n);
    let slot = len + pad;
    let mut out = Vec::with_capacity((MAX_TEAM + 1) * slot);
    let mut put = |o: &[f32], blocks_end: usize| {
        out.extend_from_slice(&o[..blocks_end]);
        out.resize(out.len() + pad, 0.0);
        out.extend_from_slice(&o[blocks_end..]);
    };
    for i in 0..n {
        put(&obs[i * len..(i + 1) * len], mate_at + MATE_OBS * (n - 1));
    }
    let empty = (MAX_TEAM - n) * slot;
    // The criminal's slot last, after the empty police slots.
    let crim = &obs[n * len..(n + 1) * len];
    let mut tail = Vec::with_capacity(slot);
    tail.extend_from_slice(&crim[..mate_at - MATE_OBS + MATE_OBS * n]);
    tail.resize(tail.len() + pad, 0.0);
    tail.extend_from_slice(&crim[mate_at - MATE_OBS + MATE_OBS * n..]);
    out.resize(out.len() + empty, 0.0);
    out.extend_from_slice(&tail);
    out
}

/// Append every police robot's rows (widths `w`) for `env`'s current state, whose
/// observations (every agent's, [`TrainEnv::observe`]) are `obs`.
pub fn append_rows(env: &TrainEnv, obs: &[f32], caps: &CapTable, w: Widths, out: &mut Rows) {
    let ep = env.episode();
    let n = ep.n_police();
    assert!(n <= MAX_TEAM, "a team of {n} is more than {MAX_TEAM}");
    let len = env.obs_len();
    let mate_at = w.mate_at;
    let mates_end = mate_at + MATE_OBS * (n - 1);
    let agents = ep.agents();
    let team: Vec<RobotTypeId> = agents[..n].iter().map(|a| a.robot).collect();
    let state = padded_state(obs, n, len, mate_at);
    for i in 0..n {
        let o = &obs[i * len..(i + 1) * len];
        let start = out.own.len();
        out.own.extend_from_slice(&o[..mate_at]);
        if let Some(k) = w.blind_pos {
            out.own[start + k..start + k + 2].fill(0.0);
        }
        out.own.extend_from_slice(&o[mates_end..]);
        out.own.extend_from_slice(caps.of(team[i]));
        out.own.push(n as f32 / MAX_TEAM as f32);
        out.cap.extend_from_slice(caps.of(team[i]));
        out.critic_own.extend_from_slice(&state);
        let at = out.critic_own.len();
        out.critic_own.resize(at + MAX_TEAM, 0.0);
        out.critic_own[at + i] = 1.0;
        let mates = (0..n).filter(|&j| j != i);
        for (k, j) in mates.enumerate() {
            let m = &o[mate_at + k * MATE_OBS..mate_at + (k + 1) * MATE_OBS];
            out.members.extend_from_slice(m);
            out.members.extend_from_slice(caps.of(team[j]));
            out.critic_members.extend_from_slice(caps.of(team[j]));
        }
        let empty = SLOTS - (n - 1);
        out.members
            .resize(out.members.len() + empty * w.member, 0.0);
        out.critic_members
            .resize(out.critic_members.len() + empty * w.critic_member, 0.0);
        out.mask
            .extend((0..SLOTS).map(|k| if k < n - 1 { 1.0 } else { 0.0 }));
    }
}
