//! The rapier2d world: the only file of the crate that uses rapier.
//!
//! Coordinates are metres with x along grid columns and y along grid rows (y grows
//! downwards, like the map text). Solid terrain becomes static boxes (adjacent cells
//! merged into rectangles) in one of two collision groups: `ground` obstacles stop
//! ground robots only, `all` obstacles stop every robot. The map bounds are walls for
//! everyone. Ground robots collide with each other; drones fly over everything else.

#![forbid(unsafe_code)]

use rapier2d::prelude::*;

use crate::db::{Cell, Database, Map, RobotKind, Solid};

const G_UAV: Group = Group::GROUP_1;
const G_UGV: Group = Group::GROUP_2;
const G_GROUND_OBSTACLE: Group = Group::GROUP_3;
const G_ALL_OBSTACLE: Group = Group::GROUP_4;

fn groups_for(kind: RobotKind) -> InteractionGroups {
    match kind {
        RobotKind::Uav => InteractionGroups::new(G_UAV, G_ALL_OBSTACLE, InteractionTestMode::And),
        RobotKind::Ugv => InteractionGroups::new(
            G_UGV,
            G_UGV | G_GROUND_OBSTACLE | G_ALL_OBSTACLE,
            InteractionTestMode::And,
        ),
    }
}

/// Obstacles that block a robot of `kind` (for rays: movement and sight).
fn obstacle_filter(kind: RobotKind) -> InteractionGroups {
    let filter = match kind {
        RobotKind::Uav => G_ALL_OBSTACLE,
        RobotKind::Ugv => G_GROUND_OBSTACLE | G_ALL_OBSTACLE,
    };
    InteractionGroups::new(Group::ALL, filter, InteractionTestMode::And)
}

/// The static scene of a map: merged obstacle rectangles, ready to be instantiated.
#[derive(Clone)]
pub struct Scene {
    colliders: ColliderSet,

    width_m: f32,
    height_m: f32,
}

impl Scene {
    /// Build the obstacles of `map`.
    pub fn new(map: &Map, db: &Database) -> Self {
        let cs = map.cell_size_m as f32;
        let mut colliders = ColliderSet::new();
        for (solid, group) in [
            (Solid::Ground, G_GROUND_OBSTACLE),
            (Solid::All, G_ALL_OBSTACLE),
        ] {
            for (x0, y0, x1, y1) in
                rectangles(map, |c| db.terrain(map.terrain(c)).solid_for == solid)
            {
                let hx = (x1 - x0 + 1) as f32 * cs / 2.0;
                let hy = (y1 - y0 + 1) as f32 * cs / 2.0;
                let c = ColliderBuilder::cuboid(hx, hy)
                    .translation(Vector::new(x0 as f32 * cs + hx, y0 as f32 * cs + hy))
                    .collision_groups(InteractionGroups::new(
                        group,
                        Group::ALL,
                        InteractionTestMode::And,
                    ))
                    .friction(0.0);
                colliders.insert(c);
            }
        }
        let (w, h) = (map.width as f32 * cs, map.height as f32 * cs);
        let t = 5.0;
        for (cx, cy, hx, hy) in [
            (w / 2.0, -t, w / 2.0 + t, t),
            (w / 2.0, h + t, w / 2.0 + t, t),
            (-t, h / 2.0, t, h / 2.0 + t),
            (w + t, h / 2.0, t, h / 2.0 + t),
        ] {
            let c = ColliderBuilder::cuboid(hx, hy)
                .translation(Vector::new(cx, cy))
                .collision_groups(InteractionGroups::new(
                    G_ALL_OBSTACLE,
                    Group::ALL,
                    InteractionTestMode::And,
                ))
                .friction(0.0);
            colliders.insert(c);
        }
        Self {
            colliders,
            width_m: w,
            height_m: h,
        }
    }

    /// Number of static colliders (merged rectangles and the four walls).
    pub fn n_colliders(&self) -> usize {
        self.colliders.len()
    }
}

/// Greedy merge of the cells where `solid` holds into inclusive rectangles.
fn rectangles(map: &Map, solid: impl Fn(Cell) -> bool) -> Vec<(u32, u32, u32, u32)> {
    let grid = map.grid();
    let (w, h) = (map.width, map.height);
    let mut used = vec![false; grid.len()];
    let free = |used: &[bool], c: Cell| !used[grid.index(c)] && solid(c);
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if !free(&used, Cell { x, y }) {
                continue;
            }
            let mut x1 = x;
            while x1 + 1 < w && free(&used, Cell { x: x1 + 1, y }) {
                x1 += 1;
            }
            let mut y1 = y;
            'grow: while y1 + 1 < h {
                for xx in x..=x1 {
                    if !free(&used, Cell { x: xx, y: y1 + 1 }) {
                        break 'grow;
                    }
                }
                y1 += 1;
            }
            for yy in y..=y1 {
                for xx in x..=x1 {
                    used[grid.index(Cell { x: xx, y: yy })] = true;
                }
            }
            out.push((x, y, x1, y1));
        }
    }
    out
}

/// One episode's physics: the scene plus one ball per robot.
pub struct Physics {
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    width_m: f32,
    height_m: f32,
}

impl Physics {
    /// Instantiate `scene` with robots `(kind, body radius m, x m, y m)`; control step `dt_s`.
    pub fn new(scene: &Scene, robots: &[(RobotKind, f64, f64, f64)], dt_s: f64) -> Self {
        let mut world = PhysicsWorld {
            colliders: scene.colliders.clone(),
            gravity: Vector::ZERO,
            ..PhysicsWorld::default()
        };
        world.integration_parameters.dt = dt_s as f32;
        let mut bodies = Vec::new();
        for &(kind, r, x, y) in robots {
            let (h, _) = world.insert(
                RigidBodyBuilder::dynamic()
                    .translation(Vector::new(x as f32, y as f32))
                    .lock_rotations()
                    .can_sleep(false),
                ColliderBuilder::ball(r as f32)
                    .collision_groups(groups_for(kind))
                    .friction(0.0)
                    .restitution(0.0),
            );
            bodies.push(h);
        }
        // Build the broad phase now, so scene queries (sight, rays) work before the first step.
        world.detect_collisions(&(), &());
        Self {
            world,
            bodies,
            width_m: scene.width_m,
            height_m: scene.height_m,
        }
    }

    /// Set robot `i`'s velocity (m/s) for the next step.
    pub fn set_velocity(&mut self, i: usize, v: [f64; 2]) {
        self.world.bodies[self.bodies[i]].set_linvel(Vector::new(v[0] as f32, v[1] as f32), true);
    }

    /// Advance by one control step.
    pub fn step(&mut self) {
        self.world.step();
    }

    /// Robot `i`'s position in metres, clamped into the map.
    pub fn position(&self, i: usize) -> [f64; 2] {
        let t = self.world.bodies[self.bodies[i]].translation();
        [
            f64::from(t.x.clamp(0.0, self.width_m - 1e-3)),
            f64::from(t.y.clamp(0.0, self.height_m - 1e-3)),
        ]
    }

    /// Robot `i`'s velocity in m/s.
    pub fn velocity(&self, i: usize) -> [f64; 2] {
        let v = self.world.bodies[self.bodies[i]].linvel();
        [f64::from(v.x), f64::from(v.y)]
    }

    /// Distance (m) from `from` along unit direction `dir` to the first obstacle that blocks
    /// a robot of `kind`, at most `max_m`.
    pub fn ray(&self, kind: RobotKind, from: [f64; 2], dir: [f64; 2], max_m: f64) -> f64 {
        let ray = Ray::new(
            Vector::new(from[0] as f32, from[1] as f32),
            Vector::new(dir[0] as f32, dir[1] as f32),
        );
        let filter = QueryFilter::exclude_dynamic().groups(obstacle_filter(kind));
        self.world
            .cast_ray(&ray, max_m as f32, true, filter)
            .map_or(max_m, |(_, toi)| f64::from(toi))
    }
}
