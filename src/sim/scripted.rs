//! Scripted policies: the criminal heads for the nearest site of interest along the
//! terrain graph and turns away from police it sees; a pursuer chases what the team has
//! seen (intercepting when faster), else guards a site. Deterministic.

#![forbid(unsafe_code)]

use super::world::{Arena, Episode};
use crate::db::{Cell, RobotKind};

/// The scripted criminal flees police it sees within this distance, metres.
pub const FLEE_RANGE_M: f64 = 10.0;
/// Weight of the flee direction against the way to the site, at zero distance (falls
/// linearly to 0 at [`FLEE_RANGE_M`]).
pub const FLEE_WEIGHT: f64 = 1.5;
/// Longest lead time of the scripted police's interception, seconds.
pub const MAX_LEAD_S: f64 = 3.0;

pub(crate) fn norm(v: [f64; 2]) -> [f64; 2] {
    let s = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if s > 1e-12 {
        [v[0] / s, v[1] / s]
    } else {
        [0.0; 2]
    }
}

pub(crate) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The 8-neighbour of `c` (or `c` itself) with the lowest value in `field`.
fn downhill(arena: &Arena, field: &[f64], c: Cell) -> Cell {
    let grid = arena.map.grid();
    let mut best = (field[grid.index(c)], c);
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let Some(n) = grid.at(i64::from(c.x) + dx, i64::from(c.y) + dy) else {
                continue;
            };
            let v = field[grid.index(n)];
            if v < best.0 {
                best = (v, n);
            }
        }
    }
    best.1
}

/// Turn a desired velocity into an acceleration command in [−1, 1]² for agent `i`.
pub fn steer(ep: &Episode, i: usize, desired: [f64; 2]) -> [f64; 2] {
    let a = &ep.agents()[i];
    let cap = ep.arena().capability_at(a.robot, a.pos);
    let dv = [desired[0] - a.vel[0], desired[1] - a.vel[1]];
    let k = cap.accel * ep.arena().config.dt_s;
    if k <= 0.0 {
        return [0.0; 2];
    }
    [(dv[0] / k).clamp(-1.0, 1.0), (dv[1] / k).clamp(-1.0, 1.0)]
}

/// Shared memory of the scripted police: where the criminal was last seen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScriptedPolice {
    last_seen: Option<([f64; 2], [f64; 2])>,
}

impl ScriptedPolice {
    /// Actions for every agent: scripted police and scripted criminal.
    pub fn act(&mut self, ep: &Episode) -> Vec<[f64; 2]> {
        let t = ep.target();
        if (0..t).any(|i| ep.sees(i, t)) {
            let c = &ep.agents()[t];
            self.last_seen = Some((c.pos, c.vel));
        }
        let mut out: Vec<[f64; 2]> = (0..t).map(|i| self.pursue(ep, i)).collect();
        out.push(criminal(ep));
        out
    }

    /// The velocities the scripted police want now (one per police robot), before
    /// [`steer`]; updates the shared sighting as [`ScriptedPolice::act`] does.
    pub fn wanted_velocities(&mut self, ep: &Episode) -> Vec<[f64; 2]> {
        let t = ep.target();
        if (0..t).any(|i| ep.sees(i, t)) {
            let c = &ep.agents()[t];
            self.last_seen = Some((c.pos, c.vel));
        }
        (0..t).map(|i| self.pursue_velocity(ep, i)).collect()
    }

    fn pursue(&self, ep: &Episode, i: usize) -> [f64; 2] {
        steer(ep, i, self.pursue_velocity(ep, i))
    }

    fn pursue_velocity(&self, ep: &Episode, i: usize) -> [f64; 2] {
        let arena = ep.arena();
        let a = &ep.agents()[i];
        let vmax = arena.capability_at(a.robot, a.pos).v_max;
        let goal = match self.last_seen {
            Some((p, v)) => {
                let t = ep.target();
                let seen_now = (0..t).any(|j| ep.sees(j, t));
                let vc = arena.capability_at(ep.agents()[t].robot, p).v_max;
                if seen_now && vmax > vc {
                    // Intercept: aim where the target will be when we could get there.
                    let lead = (dist(a.pos, p) / vmax.max(1e-6)).min(MAX_LEAD_S);
                    [p[0] + v[0] * lead, p[1] + v[1] * lead]
                } else {
                    p
                }
            }
            None => {
                // Search: guard the sites of interest, spread over the team.
                let s = &arena.map.sois[i % arena.map.sois.len()];
                arena.centre(s.cell)
            }
        };
        let clear = a.kind == RobotKind::Uav || ep.line_clear(i, goal);
        let dir = if !clear {
            // Around obstacles: follow the time-to-site field of the site nearest the goal.
            let fields = &arena.site_fields[a.robot.index()];
            if fields.is_empty() {
                norm([goal[0] - a.pos[0], goal[1] - a.pos[1]])
            } else {
                let (si, _) = arena
                    .map
                    .sois
                    .iter()
                    .enumerate()
                    .map(|(k, s)| (k, dist(arena.centre(s.cell), goal)))
                    .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
                let next = downhill(arena, &fields[si], arena.cell_at(a.pos));
                let c = arena.centre(next);
                norm([c[0] - a.pos[0], c[1] - a.pos[1]])
            }
        } else {
            norm([goal[0] - a.pos[0], goal[1] - a.pos[1]])
        };
        // Arrive rather than overshoot: no faster than the robot can brake over the
        // remaining distance, plus the target's own velocity when chasing it.
        let cap = arena.capability_at(a.robot, a.pos);
        let d = dist(a.pos, goal);
        let speed = vmax.min((2.0 * cap.accel * d).sqrt());
        let carry = match self.last_seen {
            Some((_, v)) if clear => v,
            _ => [0.0; 2],
        };
        let mut want = [carry[0] + dir[0] * speed, carry[1] + dir[1] * speed];
        let s = (want[0] * want[0] + want[1] * want[1]).sqrt();
        if s > vmax && s > 0.0 {
            want = [want[0] * vmax / s, want[1] * vmax / s];
        }
        want
    }
}

/// The scripted criminal: down the time-to-site field, away from police it sees.
pub fn criminal(ep: &Episode) -> [f64; 2] {
    steer(ep, ep.target(), criminal_velocity(ep))
}

/// The velocity the scripted criminal wants (full speed on its terrain), before
/// [`steer`] turns it into an acceleration command.
pub fn criminal_velocity(ep: &Episode) -> [f64; 2] {
    let arena = ep.arena();
    let t = ep.target();
    let c = &ep.agents()[t];
    let here = arena.cell_at(c.pos);
    let next = downhill(arena, &arena.to_site, here);
    let mut dir = if next == here {
        // In the site's cell (or stuck): head for the nearest site directly.
        let s = arena
            .map
            .sois
            .iter()
            .map(|s| arena.centre(s.cell))
            .fold(None, |b: Option<[f64; 2]>, p| match b {
                Some(q) if dist(q, c.pos) <= dist(p, c.pos) => Some(q),
                _ => Some(p),
            })
            .unwrap_or(c.pos);
        norm([s[0] - c.pos[0], s[1] - c.pos[1]])
    } else {
        let p = arena.centre(next);
        norm([p[0] - c.pos[0], p[1] - c.pos[1]])
    };
    // Flee: push away from every police robot seen within FLEE_RANGE_M, harder when closer.
    for i in 0..t {
        if ep.sees(t, i) {
            let p = ep.agents()[i].pos;
            let d = dist(p, c.pos);
            if d < FLEE_RANGE_M {
                let away = norm([c.pos[0] - p[0], c.pos[1] - p[1]]);
                let w = FLEE_WEIGHT * (1.0 - d / FLEE_RANGE_M);
                dir = [dir[0] + w * away[0], dir[1] + w * away[1]];
            }
        }
    }
    let dir = norm(dir);
    let vmax = arena.capability_at(c.robot, c.pos).v_max;
    [dir[0] * vmax, dir[1] * vmax]
}
