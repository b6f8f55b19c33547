//! The pursuit-evasion episode: police robots and one criminal on a map.

#![forbid(unsafe_code)]

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::SimConfig;
use super::physics::{Physics, Scene};
use crate::db::{
    Capability, Cell, Database, FaultSwitch, Map, RobotKind, RobotTypeId, TerrainGraph,
};

/// Scale of relative positions in observations, metres.
pub const POS_SCALE_M: f64 = 50.0;
/// Scale of velocities in observations, m/s.
pub const VEL_SCALE: f64 = 10.0;
/// Scale of the robot's own speed cap in observations, m/s.
pub const CAP_SPEED_SCALE: f64 = 10.0;
/// Scale of the robot's own acceleration cap in observations, m/s².
pub const CAP_ACCEL_SCALE: f64 = 5.0;
/// Scale of the robot's own sensing radius in observations, metres.
pub const CAP_RADIUS_SCALE_M: f64 = 50.0;
/// Sites of interest in each observation (nearest first).
pub const OBS_SITES: usize = 2;

/// Everything about a map that episodes share: the database, the map, the static
/// scene and the criminal's time-to-site field for the scripted policy.
pub struct Arena {
    /// The database (capabilities may be degraded by the caller before building).
    pub db: Database,
    /// The map.
    pub map: Map,
    /// Simulator parameters.
    pub config: SimConfig,
    pub(crate) scene: Scene,
    /// Per cell: the criminal's shortest time to the nearest site (s), ∞ where unreachable.
    pub(crate) to_site: Vec<f64>,
    /// Per police robot type index and site: time-to-site field for ground pursuers.
    pub(crate) site_fields: Vec<Vec<Vec<f64>>>,
    /// Per site: the criminal's time-to-site field (the interceptor's route prediction).
    pub(crate) crim_site_fields: Vec<Vec<f64>>,
    /// Per robot type index: its terrain graph (the interceptor's travel times).
    pub(crate) graphs: Vec<TerrainGraph>,
    /// Per cell: every drone type senses nothing there (obs_radius 0 on its terrain).
    pub(crate) drone_blind: Vec<bool>,
    /// Per cell: blocked for ground robots, and for drones.
    blocked_ugv: Vec<bool>,
    blocked_uav: Vec<bool>,
    /// Unit directions of the range rays.
    ray_dirs: Vec<[f64; 2]>,
    /// Faults during every episode, in time order.
    faults: Vec<FaultSwitch>,
}

impl Arena {
    /// The scripted criminal's longest unopposed time to a site over the map's criminal
    /// spawns, in seconds (∞ if a spawn cannot reach any site).
    pub fn unopposed_time_s(&self) -> f64 {
        self.map
            .criminal_spawns
            .iter()
            .map(|c| self.to_site[self.map.grid().index(*c)])
            .fold(0.0, f64::max)
    }

    /// What [`Arena::new`] holds for `map`: a terrain graph per robot type (and one
    /// more while the fields are computed), the time-to-site fields, a search's working
    /// memory and the per-cell flags.
    pub fn memory(db: &Database, map: &Map) -> crate::limits::Estimate {
        let cells = u64::from(map.width) * u64::from(map.height);
        let types = db.robots().len() as u64;
        let ground = db
            .robot_ids()
            .filter(|&r| r != db.target() && db.robot(r).kind != RobotKind::Uav)
            .count() as u64;
        let fields = map.sois.len() as u64 * (1 + ground) + 1;
        crate::limits::Estimate::new(format!(
            "simulating map '{}' ({} x {} cells)",
            map.name, map.width, map.height
        ))
        .part(
            "terrain graphs",
            (types + 1) * cells,
            TerrainGraph::bytes_per_cell(),
        )
        .part("time-to-site fields", fields * cells, 8)
        .part(
            "shortest-time search",
            cells,
            crate::db::SEARCH_BYTES_PER_CELL,
        )
        .part("cell flags", 4 * cells, 1)
    }

    /// Prepare `map` for simulation.
    ///
    /// # Errors
    /// [`crate::error::Error::Request`] when [`Arena::memory`] does not fit this process
    /// (checked before any of it is allocated).
    pub fn new(db: Database, map: Map, config: SimConfig) -> crate::error::Result<Arc<Self>> {
        Self::with_faults(db, map, config, Vec::new())
    }

    /// [`Arena::new`] with faults that strike during every episode on it: at
    /// [`FaultSwitch::at_s`], every agent of robot type `from` becomes type `to` (a
    /// degraded copy in `db`, [`crate::db::with_faults`]), in the simulator and in what
    /// the agent observes, from then on.
    pub fn with_faults(
        db: Database,
        map: Map,
        config: SimConfig,
        faults: Vec<FaultSwitch>,
    ) -> crate::error::Result<Arc<Self>> {
        Self::memory(&db, &map).check()?;
        let scene = Scene::new(&map, &db);
        let g = TerrainGraph::new(&map, &db, db.target());
        let mut to_site = vec![f64::INFINITY; (map.width * map.height) as usize];
        let crim_site_fields: Vec<Vec<f64>> =
            map.sois.iter().map(|s| g.times_from(s.cell)).collect();
        for f in &crim_site_fields {
            for (t, &v) in to_site.iter_mut().zip(f) {
                *t = t.min(v);
            }
        }
        let graphs = db
            .robot_ids()
            .map(|r| TerrainGraph::new(&map, &db, r))
            .collect();
        let drones: Vec<_> = db
            .robot_ids()
            .filter(|&r| db.robot(r).kind == RobotKind::Uav)
            .collect();
        let drone_blind = (0..map.height)
            .flat_map(|y| (0..map.width).map(move |x| Cell { x, y }))
            .map(|c| {
                !drones.is_empty()
                    && drones
                        .iter()
                        .all(|&r| db.capability(r, map.terrain(c)).obs_radius <= 0.0)
            })
            .collect();
        let site_fields = db
            .robot_ids()
            .map(|r| {
                if r == db.target() || db.robot(r).kind == RobotKind::Uav {
                    return Vec::new();
                }
                let g = TerrainGraph::new(&map, &db, r);
                map.sois.iter().map(|s| g.times_from(s.cell)).collect()
            })
            .collect();
        let blocked = |kind: RobotKind| -> Vec<bool> {
            (0..map.height)
                .flat_map(|y| (0..map.width).map(move |x| Cell { x, y }))
                .map(|c| db.terrain(map.terrain(c)).solid_for.blocks(kind))
                .collect()
        };
        let (blocked_ugv, blocked_uav) = (blocked(RobotKind::Ugv), blocked(RobotKind::Uav));
        let n = config.n_rays;
        let ray_dirs = (0..n)
            .map(|r| {
                let th = std::f64::consts::TAU * f64::from(r) / f64::from(n);
                [th.cos(), th.sin()]
            })
            .collect();
        Ok(Arc::new(Self {
            db,
            map,
            config,
            scene,
            to_site,
            site_fields,
            crim_site_fields,
            graphs,
            drone_blind,
            blocked_ugv,
            blocked_uav,
            ray_dirs,
            faults,
        }))
    }

    /// Whether a robot of `kind` at `a` has an unobstructed line of sight to `b`: no cell
    /// that blocks its layer in between (so buildings block ground robots; only `all`-solid
    /// terrain blocks drones).
    pub fn line_of_sight(&self, kind: RobotKind, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = dist(a, b);
        if d < 1e-9 {
            return true;
        }
        let dir = [(b[0] - a[0]) / d, (b[1] - a[1]) / d];
        self.grid_ray(kind, a, dir, d) >= d
    }

    /// Free distance (m) from `from` along unit direction `dir` to the first cell that
    /// blocks a robot of `kind` (or the map bound), at most `max_m`: an exact grid walk
    /// (Amanatides–Woo) over the same solid cells that are the physics' obstacles, so it
    /// equals the rapier ray cast against them (up to rapier's f32 precision).
    pub fn grid_ray(&self, kind: RobotKind, from: [f64; 2], dir: [f64; 2], max_m: f64) -> f64 {
        let blocked = match kind {
            RobotKind::Ugv => &self.blocked_ugv,
            RobotKind::Uav => &self.blocked_uav,
        };
        let cs = self.map.cell_size_m;
        let grid = self.map.grid();
        let (mut cx, mut cy) = (floor_i64(from[0] / cs), floor_i64(from[1] / cs));
        let is_blocked = |x: i64, y: i64| grid.at(x, y).is_none_or(|c| blocked[grid.index(c)]);
        if is_blocked(cx, cy) {
            return 0.0;
        }
        let axis = |p: f64, d: f64, c: i64| -> (i64, f64, f64) {
            if d > 0.0 {
                (1, ((c + 1) as f64 * cs - p) / d, cs / d)
            } else if d < 0.0 {
                (-1, (c as f64 * cs - p) / d, -cs / d)
            } else {
                (0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (sx, mut tx, dx) = axis(from[0], dir[0], cx);
        let (sy, mut ty, dy) = axis(from[1], dir[1], cy);
        loop {
            let t = if tx < ty {
                cx += sx;
                let t = tx;
                tx += dx;
                t
            } else {
                cy += sy;
                let t = ty;
                ty += dy;
                t
            };
            if t >= max_m {
                return max_m;
            }
            if is_blocked(cx, cy) {
                return t.max(0.0);
            }
        }
    }

    /// Map width and height in metres.
    pub fn extent_m(&self) -> [f64; 2] {
        let cs = self.map.cell_size_m;
        [
            f64::from(self.map.width) * cs,
            f64::from(self.map.height) * cs,
        ]
    }

    /// The cell under position `p` (metres).
    pub fn cell_at(&self, p: [f64; 2]) -> Cell {
        let cs = self.map.cell_size_m;
        Cell {
            x: floor_i64(p[0] / cs).clamp(0, i64::from(self.map.width) - 1) as u32,
            y: floor_i64(p[1] / cs).clamp(0, i64::from(self.map.height) - 1) as u32,
        }
    }

    /// Centre of cell `c` in metres.
    pub fn centre(&self, c: Cell) -> [f64; 2] {
        let cs = self.map.cell_size_m;
        [(f64::from(c.x) + 0.5) * cs, (f64::from(c.y) + 0.5) * cs]
    }

    /// Capability of robot type `r` at position `p`.
    pub fn capability_at(&self, r: RobotTypeId, p: [f64; 2]) -> Capability {
        self.db.capability(r, self.map.terrain(self.cell_at(p)))
    }

    /// Length of each agent's observation vector for a team of `n_police`.
    pub fn obs_len(&self, n_police: usize) -> usize {
        7 + self.db.terrains().len() + 5 * n_police + 2 * OBS_SITES + self.config.n_rays as usize
    }
}

/// How an episode ended (or not yet).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Still running.
    Running,
    /// Terminated: at least q police within the capture radius (police success).
    Captured,
    /// Terminated: the criminal reached a site of interest.
    SiteReached,
    /// Truncated at the step limit (police failure, but not a terminal state).
    Truncated,
}

impl Status {
    /// Its name in every output: `running`, `captured`, `site_reached`, `truncated`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Captured => "captured",
            Status::SiteReached => "site_reached",
            Status::Truncated => "truncated",
        }
    }

    /// The status of `name` (as [`Status::name`] writes it).
    pub fn from_name(name: &str) -> Option<Self> {
        [
            Status::Running,
            Status::Captured,
            Status::SiteReached,
            Status::Truncated,
        ]
        .into_iter()
        .find(|s| s.name() == name)
    }

    /// Terminated (capture or site) as opposed to truncated or running.
    pub fn terminated(self) -> bool {
        matches!(self, Status::Captured | Status::SiteReached)
    }
}

/// Rewards of one agent for one step, by part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reward {
    /// Distance shaping and terminal bonuses.
    pub objective: f64,
    /// The proficiency reward R_position = β·Velocity_i + γ·Observation_i (police only; 0 for the criminal).
    pub position: f64,
    /// Velocity_i: (v_i − v_c) / max(v_i, v_c) with the speed caps on the current terrains (negative where slower).
    pub velocity_term: f64,
    /// Observation_i: 1 when the robot sees the target, else 0.
    pub observation_term: f64,
    /// The terminal part of `objective`: +bonus for the police at a capture, −bonus at a
    /// site (the criminal's the opposite), else 0.
    pub terminal: f64,
    /// The distance in `objective`'s shaping: police to the criminal; for the criminal, to
    /// the nearest site. Metres.
    pub distance_m: f64,
}

/// One agent of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    /// Robot type.
    pub robot: RobotTypeId,
    /// Aerial or ground.
    pub kind: RobotKind,
    /// Position in metres.
    pub pos: [f64; 2],
    /// Velocity in m/s.
    pub vel: [f64; 2],
}

/// A running episode. Agents `0..n_police` are the police team, the last one is the criminal.
pub struct Episode {
    arena: Arc<Arena>,
    physics: Physics,
    agents: Vec<Agent>,
    step: u32,
    status: Status,
    /// `seen[i][j]`: agent i sees agent j this step.
    seen: Vec<Vec<bool>>,
    engaged: Vec<usize>,
    rng: ChaCha8Rng,
    /// Faults during this episode (the arena's, unless [`Episode::set_faults`]).
    faults: Vec<FaultSwitch>,
}

/// `x.floor() as i64` for every x (NaN gives 0, out-of-range values saturate) without
/// the libm call `floor` compiles to on a baseline x86-64 target: the simulator's
/// sensing walks call it for every ray.
#[inline]
pub(super) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The [`OBS_SITES`] items of smallest key, smallest first, ties in input order: the first
/// entries of a stable sort by key, without sorting or allocating.
pub(super) fn nearest_first(
    items: impl Iterator<Item = (f64, [f64; 2])>,
) -> [Option<(f64, [f64; 2])>; OBS_SITES] {
    let mut near = [None; OBS_SITES];
    for x in items {
        let before = |y: &Option<(f64, [f64; 2])>| {
            y.is_none_or(|y| x.0.total_cmp(&y.0) == std::cmp::Ordering::Less)
        };
        if let Some(p) = near.iter().position(before) {
            near[p..].rotate_right(1);
            near[p] = Some(x);
        }
    }
    near
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl Episode {
    /// Start an episode of `team` (police robot types) on `arena`, spawns drawn from `seed`.
    pub fn new(arena: Arc<Arena>, team: &[RobotTypeId], seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let jitter = arena.config.spawn_jitter_m;
        let map = &arena.map;
        let spawn = |base: Cell, r: RobotTypeId, rng: &mut ChaCha8Rng| -> [f64; 2] {
            let c = arena.centre(base);
            let p = [
                c[0] + rng.random_range(-jitter..=jitter),
                c[1] + rng.random_range(-jitter..=jitter),
            ];
            let kind = arena.db.robot(r).kind;
            let cell = arena.cell_at(p);
            if arena.db.terrain(map.terrain(cell)).solid_for.blocks(kind) {
                c
            } else {
                p
            }
        };
        let mut agents = Vec::new();
        let offset = rng.random_range(0..map.police_spawns.len());
        for (i, &r) in team.iter().enumerate() {
            let base = map.police_spawns[(offset + i) % map.police_spawns.len()];
            let pos = spawn(base, r, &mut rng);
            agents.push(Agent {
                robot: r,
                kind: arena.db.robot(r).kind,
                pos,
                vel: [0.0; 2],
            });
        }
        let c = arena.db.target();
        let base = map.criminal_spawns[rng.random_range(0..map.criminal_spawns.len())];
        let pos = spawn(base, c, &mut rng);
        agents.push(Agent {
            robot: c,
            kind: RobotKind::Ugv,
            pos,
            vel: [0.0; 2],
        });
        Self::build(arena, agents, rng)
    }

    /// Replace the faults that strike during this episode (the arena's by default): a
    /// training run's per-episode draw. A switch whose time has passed applies at the
    /// next step.
    pub fn set_faults(&mut self, faults: Vec<FaultSwitch>) {
        self.faults = faults;
    }

    /// Start an episode with the agents at given positions (metres), police first and
    /// the criminal last: for tests and uniform-arena experiments.
    pub fn from_positions(
        arena: Arc<Arena>,
        team: &[RobotTypeId],
        positions: &[[f64; 2]],
        seed: u64,
    ) -> Self {
        assert_eq!(
            positions.len(),
            team.len() + 1,
            "one position per police robot and the criminal"
        );
        let mut agents: Vec<Agent> = team
            .iter()
            .zip(positions)
            .map(|(&r, &pos)| Agent {
                robot: r,
                kind: arena.db.robot(r).kind,
                pos,
                vel: [0.0; 2],
            })
            .collect();
        agents.push(Agent {
            robot: arena.db.target(),
            kind: RobotKind::Ugv,
            pos: positions[team.len()],
            vel: [0.0; 2],
        });
        Self::build(arena, agents, ChaCha8Rng::seed_from_u64(seed))
    }

    fn build(arena: Arc<Arena>, agents: Vec<Agent>, rng: ChaCha8Rng) -> Self {
        let bodies: Vec<(RobotKind, f64, f64, f64)> = agents
            .iter()
            .map(|a| {
                (
                    a.kind,
                    arena.db.robot(a.robot).body_radius_m,
                    a.pos[0],
                    a.pos[1],
                )
            })
            .collect();
        let physics = Physics::new(&arena.scene, &bodies, arena.config.dt_s);
        let n = agents.len();
        let arena_faults = arena.faults.clone();
        let mut ep = Self {
            arena,
            physics,
            agents,
            step: 0,
            status: Status::Running,
            seen: vec![vec![false; n]; n],
            engaged: Vec::new(),
            rng,
            faults: arena_faults,
        };
        ep.update_sight();
        ep
    }

    /// The arena.
    pub fn arena(&self) -> &Arc<Arena> {
        &self.arena
    }

    /// The agents (police first, the criminal last).
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Number of police.
    pub fn n_police(&self) -> usize {
        self.agents.len() - 1
    }

    /// Index of the criminal.
    pub fn target(&self) -> usize {
        self.agents.len() - 1
    }

    /// Steps taken.
    pub fn steps(&self) -> u32 {
        self.step
    }

    /// Elapsed time in seconds.
    pub fn time_s(&self) -> f64 {
        f64::from(self.step) * self.arena.config.dt_s
    }

    /// How the episode stands.
    pub fn status(&self) -> Status {
        self.status
    }

    /// Whether agent `i` sees agent `j` now.
    pub fn sees(&self, i: usize, j: usize) -> bool {
        self.seen[i][j]
    }

    /// Police within the capture radius at the capture (empty before a capture).
    pub fn engaged(&self) -> &[usize] {
        &self.engaged
    }

    /// The episode's own RNG stream (for scripted policies that need randomness).
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Effective sensing radius of agent `i` towards a target at `p`: its radius on its own
    /// terrain, but no more than its radius on the target's terrain (0 under cover for a drone,
    /// the canopy limit in forest).
    pub fn sensing_radius(&self, i: usize, p: [f64; 2]) -> f64 {
        let a = &self.agents[i];
        let own = self.arena.capability_at(a.robot, a.pos).obs_radius;
        let there = self.arena.capability_at(a.robot, p).obs_radius;
        own.min(there)
    }

    fn update_sight(&mut self) {
        let n = self.agents.len();
        for i in 0..n {
            self.seen[i][i] = false;
            for j in i + 1..n {
                let (a, b) = (&self.agents[i], &self.agents[j]);
                let d = dist(a.pos, b.pos);
                let ij = d <= self.sensing_radius(i, b.pos);
                let ji = d <= self.sensing_radius(j, a.pos);
                // Sight is symmetric for robots of one layer: one ray cast serves both ways.
                let (sij, sji) = if a.kind == b.kind {
                    let clear = (ij || ji) && self.arena.line_of_sight(a.kind, a.pos, b.pos);
                    (ij && clear, ji && clear)
                } else {
                    (
                        ij && self.arena.line_of_sight(a.kind, a.pos, b.pos),
                        ji && self.arena.line_of_sight(b.kind, b.pos, a.pos),
                    )
                };
                self.seen[i][j] = sij;
                self.seen[j][i] = sji;
            }
        }
    }

    /// Apply one action per agent (2-D acceleration commands in [−1, 1]², scaled by the
    /// robot's caps on its current terrain; speed clipped to v_max there), step the
    /// physics, and return the rewards. Does nothing once the episode has ended.
    pub fn step(&mut self, actions: &[[f64; 2]]) -> Vec<Reward> {
        assert_eq!(actions.len(), self.agents.len(), "one action per agent");
        let n = self.agents.len();
        if self.status != Status::Running {
            return vec![Reward::default(); n];
        }
        let dt = self.arena.config.dt_s;
        let now = f64::from(self.step) * dt;
        for f in self.faults.iter().filter(|f| now >= f.at_s) {
            for a in self.agents.iter_mut().filter(|a| a.robot == f.from) {
                a.robot = f.to;
            }
        }
        for (i, a) in self.agents.iter().enumerate() {
            let cap = self.arena.capability_at(a.robot, a.pos);
            let act = actions[i].map(|x| {
                if x.is_finite() {
                    x.clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            });
            let mut v = [
                a.vel[0] + act[0] * cap.accel * dt,
                a.vel[1] + act[1] * cap.accel * dt,
            ];
            let s = (v[0] * v[0] + v[1] * v[1]).sqrt();
            if s > cap.v_max {
                let k = if s > 0.0 { cap.v_max / s } else { 0.0 };
                v = [v[0] * k, v[1] * k];
            }
            self.physics.set_velocity(i, v);
        }
        self.physics.step();
        for (i, a) in self.agents.iter_mut().enumerate() {
            a.pos = self.physics.position(i);
            let v = self.physics.velocity(i);
            a.vel = if v[0].is_finite() && v[1].is_finite() {
                v
            } else {
                [0.0; 2]
            };
        }
        self.step += 1;
        self.update_sight();

        let cfg = &self.arena.config;
        let t = self.target();
        let tpos = self.agents[t].pos;
        let is_close = |a: &Agent| dist(a.pos, tpos) <= cfg.capture_radius_m;
        let n_close = self.agents[..t].iter().filter(|a| is_close(a)).count();
        let site_d = self.site_distance();
        if n_close >= cfg.quorum as usize {
            self.status = Status::Captured;
            self.engaged = (0..t).filter(|&i| is_close(&self.agents[i])).collect();
        } else if site_d <= cfg.soi_radius_m {
            self.status = Status::SiteReached;
        } else if self.step >= cfg.max_steps {
            self.status = Status::Truncated;
        }
        self.rewards(site_d)
    }

    fn rewards(&self, site_d: f64) -> Vec<Reward> {
        let cfg = &self.arena.config;
        let t = self.target();
        let tpos = self.agents[t].pos;
        let vc = self.arena.capability_at(self.agents[t].robot, tpos).v_max;
        let bonus = match self.status {
            Status::Captured => cfg.terminal_bonus,
            Status::SiteReached => -cfg.terminal_bonus,
            _ => 0.0,
        };
        let mut out: Vec<Reward> = Vec::with_capacity(t + 1);
        out.extend((0..t).map(|i| {
            let a = &self.agents[i];
            let vi = self.arena.capability_at(a.robot, a.pos).v_max;
            let m = vi.max(vc);
            let velocity_term = if m > 0.0 { (vi - vc) / m } else { 0.0 };
            let observation_term = if self.seen[i][t] { 1.0 } else { 0.0 };
            let d = dist(a.pos, tpos);
            Reward {
                objective: -cfg.distance_scale * d + bonus,
                position: cfg.position_beta * velocity_term + cfg.position_gamma * observation_term,
                velocity_term,
                observation_term,
                terminal: bonus,
                distance_m: d,
            }
        }));
        out.push(Reward {
            objective: -cfg.distance_scale * site_d - bonus,
            terminal: -bonus,
            distance_m: site_d,
            ..Reward::default()
        });
        out
    }

    /// The raw reward terms of the current state (what [`Episode::step`] returned for the
    /// step that led here; at the start, with no terminal part).
    pub fn terms(&self) -> Vec<Reward> {
        self.rewards(self.site_distance())
    }

    /// The criminal's distance to the nearest site of interest, metres.
    fn site_distance(&self) -> f64 {
        let tpos = self.agents[self.target()].pos;
        self.arena
            .map
            .sois
            .iter()
            .map(|s| dist(self.arena.centre(s.cell), tpos))
            .fold(f64::INFINITY, f64::min)
    }

    /// Agent `i`'s observation, written into `out` (length [`Arena::obs_len`]).
    ///
    /// Layout: own position / map extent (2), own velocity / 10 m/s (2), own caps on the
    /// current terrain: v_max / 10, accel / 5, obs_radius / 50 (3), terrain one-hot (one per
    /// terrain), then for every other agent (the criminal first for police, then police in
    /// order): seen flag, relative position / 50 m, relative velocity / 10 m/s (5 each,
    /// zeros when not seen), the two nearest sites' relative positions / 50 m (4), and the
    /// range rays' free distance / ray range (`n_rays`, counter-clockwise from +x).
    pub fn observe_into(&self, i: usize, out: &mut [f32]) {
        let a = &self.agents[i];
        let ar = &self.arena;
        let ext = ar.extent_m();
        let cap = ar.capability_at(a.robot, a.pos);
        let mut k = 0;
        let mut put = |x: f64, out: &mut [f32]| {
            out[k] = x as f32;
            k += 1;
        };
        put(a.pos[0] / ext[0], out);
        put(a.pos[1] / ext[1], out);
        put(a.vel[0] / VEL_SCALE, out);
        put(a.vel[1] / VEL_SCALE, out);
        put(cap.v_max / CAP_SPEED_SCALE, out);
        put(cap.accel / CAP_ACCEL_SCALE, out);
        put(cap.obs_radius / CAP_RADIUS_SCALE_M, out);
        let here = ar.map.terrain(ar.cell_at(a.pos));
        for t in ar.db.terrain_ids() {
            put(if t == here { 1.0 } else { 0.0 }, out);
        }
        let t = self.target();
        let mut other = |j: usize, out: &mut [f32]| {
            let b = &self.agents[j];
            if self.seen[i][j] {
                put(1.0, out);
                put((b.pos[0] - a.pos[0]) / POS_SCALE_M, out);
                put((b.pos[1] - a.pos[1]) / POS_SCALE_M, out);
                put((b.vel[0] - a.vel[0]) / VEL_SCALE, out);
                put((b.vel[1] - a.vel[1]) / VEL_SCALE, out);
            } else {
                for _ in 0..5 {
                    put(0.0, out);
                }
            }
        };
        if i == t {
            (0..t).for_each(|j| other(j, out));
        } else {
            other(t, out);
            (0..t).filter(|&j| j != i).for_each(|j| other(j, out));
        }
        let near = nearest_first(ar.map.sois.iter().map(|s| {
            let c = ar.centre(s.cell);
            (dist(c, a.pos), [c[0] - a.pos[0], c[1] - a.pos[1]])
        }));
        for s in near {
            let d = s.map_or([0.0; 2], |x| x.1);
            put(d[0] / POS_SCALE_M, out);
            put(d[1] / POS_SCALE_M, out);
        }
        for dir in &ar.ray_dirs {
            let d = ar.grid_ray(a.kind, a.pos, *dir, ar.config.ray_range_m);
            put(d / ar.config.ray_range_m, out);
        }
        debug_assert_eq!(k, out.len());
    }

    /// The rapier ray cast the grid walk of [`Arena::grid_ray`] stands for (for tests).
    pub fn physics_ray(&self, kind: RobotKind, from: [f64; 2], dir: [f64; 2], max_m: f64) -> f64 {
        self.physics.ray(kind, from, dir, max_m)
    }

    /// Whether agent `i` could move straight to `p` (no obstacle of its layer in between).
    pub fn line_clear(&self, i: usize, p: [f64; 2]) -> bool {
        let a = &self.agents[i];
        self.arena.line_of_sight(a.kind, a.pos, p)
    }

    /// Agent `i`'s observation as a new vector.
    pub fn observe(&self, i: usize) -> Vec<f32> {
        let mut v = vec![0.0; self.arena.obs_len(self.n_police())];
        self.observe_into(i, &mut v);
        v
    }
}
