//! The interceptor: a scripted police baseline that plans where to meet the criminal
//! instead of chasing it. Deterministic.
//!
//! - **Belief.** The team shares sightings. While the criminal is seen, its position and
//!   velocity are known; after it is lost from sight it is believed to follow its
//!   predicted route at its own speed (dead reckoning along the time-to-site field) for
//!   at most [`LOST_S`], then the team searches again. The police know the map's entries
//!   (criminal spawns) and sites, not where or when the criminal appears.
//! - **Prediction.** The criminal's target site is the one whose descent direction at
//!   its position best matches its heading (the nearest site in time when it stands
//!   still or was never seen); its route is the descent of that site's time field, and
//!   the time it reaches route cell k is τ_k = T_s(now) − T_s(cell k).
//! - **Interception.** Each pursuer's travel times (Dijkstra on its own terrain graph,
//!   replanned every [`REPLAN_S`]) give the first route cell it reaches at least
//!   [`MARGIN_S`] before the criminal. **Closing rule**: the q pursuers (q the capture
//!   quorum) with the earliest such cells all go to the latest of their cells, so that q
//!   of them are there together; the others take their own cell as a backup. A pursuer
//!   within [`CLOSE_M`] of the believed criminal goes straight at it (with a lead when
//!   it is seen).
//! - **Search** (before the first sighting and after a lost one): the routes are the
//!   criminal's descents from each entry to its nearest site. Drones sweep a route back
//!   and forth between the entry and the route's last exit from drone-blind ground (where
//!   no drone senses anything) before the site, and wait over that exit's cell half the
//!   time; ground robots hold the route [`HOLD_CELLS`] cells before the site (the
//!   chokepoint every criminal from that entry passes). Sensing matters: a criminal that
//!   stays on blind ground is found only by a robot that senses there.

#![forbid(unsafe_code)]

use super::scripted::{dist, norm, steer};
use super::world::{Arena, Episode};
use crate::db::{Cell, RobotKind};

/// Seconds between replanning a pursuer's travel times.
pub const REPLAN_S: f64 = 1.0;
/// A pursuer takes a route cell only if it gets there this many seconds before the criminal.
pub const MARGIN_S: f64 = 1.0;
/// Within this distance of the believed criminal a pursuer closes in directly, metres.
pub const CLOSE_M: f64 = 5.0;
/// Ground robots searching hold the route this many cells before the site.
pub const HOLD_CELLS: usize = 3;
/// Longest dead reckoning after the criminal is lost from sight, seconds.
pub const LOST_S: f64 = 10.0;

fn idx(arena: &Arena, c: Cell) -> usize {
    arena.map.grid().index(c)
}

/// The 8-neighbour of `c` with the lowest finite value in `field` below `c`'s own, if any.
fn descend(arena: &Arena, field: &[f64], c: Cell) -> Option<Cell> {
    let (w, h) = (i64::from(arena.map.width), i64::from(arena.map.height));
    let mut best = (field[idx(arena, c)], None);
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let (x, y) = (i64::from(c.x) + dx, i64::from(c.y) + dy);
            if (dx, dy) == (0, 0) || x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            let n = Cell {
                x: x as u32,
                y: y as u32,
            };
            let v = field[idx(arena, n)];
            if v < best.0 {
                best = (v, Some(n));
            }
        }
    }
    best.1
}

/// The criminal's route from cell `from` to site `site`: the descent of the site's time
/// field, with the time (s) the criminal needs from `from` to each cell. Starts with
/// `from` at 0 s; ends at the site's cell (or where the descent stops: an unreachable
/// start gives the start alone).
pub fn route(arena: &Arena, site: usize, from: Cell) -> Vec<(Cell, f64)> {
    let field = &arena.crim_site_fields[site];
    let t0 = field[idx(arena, from)];
    let mut out = vec![(from, 0.0)];
    if !t0.is_finite() {
        return out;
    }
    let mut c = from;
    while let Some(n) = descend(arena, field, c) {
        out.push((n, t0 - field[idx(arena, n)]));
        c = n;
    }
    out
}

/// The site the criminal at `pos` moving with `vel` is heading for: the best match of
/// its heading with each site's descent direction, when it moves (faster than 0.1 m/s);
/// else the site nearest in its travel time. Unreachable sites are never predicted
/// while a reachable one exists.
pub fn predict_site(arena: &Arena, pos: [f64; 2], vel: [f64; 2]) -> usize {
    let c = arena.cell_at(pos);
    let time = |s: usize| arena.crim_site_fields[s][idx(arena, c)];
    let nearest = (0..arena.map.sois.len())
        .min_by(|&a, &b| time(a).total_cmp(&time(b)))
        .unwrap_or(0);
    let speed = (vel[0] * vel[0] + vel[1] * vel[1]).sqrt();
    if speed <= 0.1 {
        return nearest;
    }
    let heading = [vel[0] / speed, vel[1] / speed];
    let mut best = (f64::NEG_INFINITY, nearest);
    for s in 0..arena.map.sois.len() {
        if !time(s).is_finite() {
            continue;
        }
        let towards = match descend(arena, &arena.crim_site_fields[s], c) {
            Some(n) => norm([arena.centre(n)[0] - pos[0], arena.centre(n)[1] - pos[1]]),
            // In the site's cell: towards its centre.
            None => {
                let p = arena.centre(arena.map.sois[s].cell);
                norm([p[0] - pos[0], p[1] - pos[1]])
            }
        };
        let score = heading[0] * towards[0] + heading[1] * towards[1];
        // Ties (equal alignment) go to the site nearer in time.
        if score > best.0 + 1e-9 || ((score - best.0).abs() <= 1e-9 && time(s) < time(best.1)) {
            best = (score, s);
        }
    }
    best.1
}

/// The first route cell a pursuer with travel times `pursuer_s` (s, per route cell)
/// reaches at least `margin_s` before the criminal, whose times are `criminal_s`; `None`
/// when it reaches none first.
pub fn interception_index(criminal_s: &[f64], pursuer_s: &[f64], margin_s: f64) -> Option<usize> {
    criminal_s
        .iter()
        .zip(pursuer_s)
        .position(|(&c, &p)| p + margin_s <= c)
}

/// What the team believes about the criminal.
#[derive(Debug, Clone, PartialEq)]
struct Belief {
    /// Predicted route with the criminal's times from the route's start.
    path: Vec<(Cell, f64)>,
    /// Simulation time at the route's start.
    t0: f64,
    /// Last known velocity (zero when unseen at the start).
    vel: [f64; 2],
    /// Seen at this step.
    seen: bool,
    /// Position when seen (exact), else on the route.
    pos: [f64; 2],
}

/// The interceptor police (see the module documentation).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Interceptor {
    belief: Option<Belief>,
    /// Per pursuer: when its travel times were computed, and the times.
    plans: Vec<Option<(f64, Vec<f64>)>>,
    /// The search routes (one per entry) and, per pursuer, its search state.
    search: Option<Search>,
}

#[derive(Debug, Clone, PartialEq)]
struct Search {
    /// Per entry: the route from the entry to its nearest site.
    routes: Vec<Vec<(Cell, f64)>>,
    /// Per pursuer: heading for the route's entry end (true) or its exit end.
    outbound: Vec<bool>,
}

impl Search {
    fn new(arena: &Arena, n: usize) -> Self {
        let routes = arena
            .map
            .criminal_spawns
            .iter()
            .map(|&c| route(arena, predict_site(arena, arena.centre(c), [0.0; 2]), c))
            .collect();
        Self {
            routes,
            outbound: (0..n).map(|i| i % 2 == 0).collect(),
        }
    }

    /// Where pursuer `i` (the `k`-th of its kind) searches now.
    fn post(
        &mut self,
        arena: &Arena,
        i: usize,
        k: usize,
        kind: RobotKind,
        pos: [f64; 2],
    ) -> [f64; 2] {
        let r = &self.routes[k % self.routes.len()];
        if kind == RobotKind::Ugv {
            return arena.centre(r[r.len().saturating_sub(1 + HOLD_CELLS)].0);
        }
        let exit = blind_exit(arena, r).unwrap_or(r[r.len() - 1].0);
        let (entry, exit) = (arena.centre(r[0].0), arena.centre(exit));
        let goal = if self.outbound[i] { entry } else { exit };
        if dist(pos, goal) < arena.map.cell_size_m {
            self.outbound[i] = !self.outbound[i];
        }
        goal
    }
}

impl Interceptor {
    /// Actions for every agent: the interceptor police and the scripted criminal.
    pub fn act(&mut self, ep: &Episode) -> Vec<[f64; 2]> {
        let want = self.wanted_velocities(ep);
        let mut out: Vec<[f64; 2]> = want
            .iter()
            .enumerate()
            .map(|(i, &v)| steer(ep, i, v))
            .collect();
        out.push(super::scripted::criminal(ep));
        out
    }

    /// The velocities the police want now, before [`steer`].
    pub fn wanted_velocities(&mut self, ep: &Episode) -> Vec<[f64; 2]> {
        let arena = ep.arena().clone();
        let tg = ep.target();
        let now = ep.time_s();
        self.update_belief(ep, &arena);
        // Taken out for the step (no copy of the route), put back at the end.
        let Some(b) = self.belief.take() else {
            return self.searching(ep, &arena);
        };
        // Where the believed criminal is along its route now.
        let tau_now = if b.seen { 0.0 } else { now - b.t0 };
        let k_now = b.path.iter().rposition(|&(_, t)| t <= tau_now).unwrap_or(0);
        let believed = if b.seen {
            b.pos
        } else {
            arena.centre(b.path[k_now].0)
        };
        let rest = &b.path[k_now..];
        let crim_s: Vec<f64> = rest.iter().map(|&(_, t)| t - tau_now).collect();
        // Travel times matter up to the criminal's arrival at its site (the times are
        // used for up to REPLAN_S after they are computed).
        let horizon = crim_s.last().copied().unwrap_or(0.0) + MARGIN_S + REPLAN_S;
        self.replan(ep, &arena, horizon);
        let elapsed = |i: usize| now - self.plans[i].as_ref().map_or(now, |p| p.0);
        // Each pursuer's first route cell reached in time (None: none).
        let firsts: Vec<Option<usize>> = (0..tg)
            .map(|i| {
                let field = &self.plans[i].as_ref().expect("planned").1;
                let p_s: Vec<f64> = rest
                    .iter()
                    .map(|&(c, _)| (field[idx(&arena, c)] - elapsed(i)).max(0.0))
                    .collect();
                interception_index(&crim_s, &p_s, MARGIN_S)
            })
            .collect();
        // Closing rule: the q earliest pursuers meet at the latest of their cells.
        let q = (arena.config.quorum as usize).min(tg).max(1);
        let mut order: Vec<usize> = (0..tg).filter(|&i| firsts[i].is_some()).collect();
        order.sort_by_key(|&i| (firsts[i], i));
        let group: Vec<usize> = order.iter().copied().take(q).collect();
        let meet = group.iter().filter_map(|&i| firsts[i]).max();
        let out = (0..tg)
            .map(|i| {
                let a = &ep.agents()[i];
                let goal_cell = match (group.contains(&i), meet, firsts[i]) {
                    (true, Some(m), _) => rest[m].0,
                    (false, _, Some(k)) => rest[k].0,
                    // Too slow for any route cell: the route's end (the site).
                    _ => rest.last().expect("route").0,
                };
                let mut goal = arena.centre(goal_cell);
                let mut carry = [0.0; 2];
                if dist(a.pos, believed) < CLOSE_M {
                    goal = believed;
                    if b.seen {
                        let vmax = arena.capability_at(a.robot, a.pos).v_max.max(1e-6);
                        let lead = (dist(a.pos, believed) / vmax).min(1.0);
                        goal = [goal[0] + b.vel[0] * lead, goal[1] + b.vel[1] * lead];
                        carry = b.vel;
                    }
                }
                self.velocity_to(ep, &arena, i, goal, carry)
            })
            .collect();
        self.belief = Some(b);
        out
    }

    /// Replan every pursuer's travel times that are older than [`REPLAN_S`].
    fn replan(&mut self, ep: &Episode, arena: &Arena, limit_s: f64) {
        let (tg, now) = (ep.target(), ep.time_s());
        if self.plans.len() != tg {
            self.plans = vec![None; tg];
        }
        for i in 0..tg {
            let stale = self.plans[i]
                .as_ref()
                .is_none_or(|(t, _)| now - t >= REPLAN_S - 1e-9);
            if stale {
                let a = &ep.agents()[i];
                let field = arena.graphs[a.robot.index()]
                    .times_from_grid_within(arena.cell_at(a.pos), limit_s);
                self.plans[i] = Some((now, field));
            }
        }
    }

    /// Velocities while searching (no sighting, or a lost one reckoned out).
    fn searching(&mut self, ep: &Episode, arena: &Arena) -> Vec<[f64; 2]> {
        let tg = ep.target();
        let mut search = self.search.take().unwrap_or_else(|| Search::new(arena, tg));
        let mut seen_kind = [0usize; 2];
        let out = (0..tg)
            .map(|i| {
                let a = &ep.agents()[i];
                let slot = &mut seen_kind[usize::from(a.kind == RobotKind::Uav)];
                let goal = search.post(arena, i, *slot, a.kind, a.pos);
                *slot += 1;
                self.velocity_to(ep, arena, i, goal, [0.0; 2])
            })
            .collect();
        self.search = Some(search);
        out
    }

    fn update_belief(&mut self, ep: &Episode, arena: &Arena) {
        let tg = ep.target();
        let now = ep.time_s();
        if (0..tg).any(|i| ep.sees(i, tg)) {
            let c = &ep.agents()[tg];
            let s = predict_site(arena, c.pos, c.vel);
            self.belief = Some(Belief {
                path: route(arena, s, arena.cell_at(c.pos)),
                t0: now,
                vel: c.vel,
                seen: true,
                pos: c.pos,
            });
            return;
        }
        if let Some(b) = self.belief.as_mut() {
            if b.seen {
                // Lost from sight: dead reckoning along the route from now on.
                b.seen = false;
                b.t0 = now;
            }
            let reckoned_out =
                now - b.t0 > LOST_S || now - b.t0 >= b.path.last().map_or(0.0, |p| p.1);
            if reckoned_out {
                self.belief = None;
            }
        }
    }

    /// A velocity towards `goal`: straight when the way is clear (always for drones),
    /// else along the pursuer's planned times back from the goal's cell; arriving rather
    /// than overshooting, plus `carry` (the criminal's velocity when chasing it).
    fn velocity_to(
        &self,
        ep: &Episode,
        arena: &Arena,
        i: usize,
        goal: [f64; 2],
        carry: [f64; 2],
    ) -> [f64; 2] {
        let a = &ep.agents()[i];
        let cap = arena.capability_at(a.robot, a.pos);
        let clear = a.kind == RobotKind::Uav || ep.line_clear(i, goal);
        let field = self.plans.get(i).and_then(|p| p.as_ref()).map(|p| &p.1);
        let goal_c = arena.cell_at(goal);
        let dir = match field {
            _ if clear => norm([goal[0] - a.pos[0], goal[1] - a.pos[1]]),
            Some(field) if field[idx(arena, goal_c)].is_finite() => {
                let here = field[idx(arena, arena.cell_at(a.pos))];
                // Walk back from the goal towards the pursuer; the last cell above
                // `here` is the next step.
                let mut c = goal_c;
                let mut next = c;
                while let Some(n) = descend(arena, field, c) {
                    if field[idx(arena, n)] <= here {
                        break;
                    }
                    next = n;
                    c = n;
                }
                let p = arena.centre(next);
                norm([p[0] - a.pos[0], p[1] - a.pos[1]])
            }
            // No plan reaching the goal: down the time field of the site nearest the goal.
            _ => {
                let fields = &arena.site_fields[a.robot.index()];
                let site = (0..arena.map.sois.len())
                    .min_by(|&x, &y| {
                        let d = |k: usize| dist(arena.centre(arena.map.sois[k].cell), goal);
                        d(x).total_cmp(&d(y))
                    })
                    .unwrap_or(0);
                match fields
                    .get(site)
                    .and_then(|f| descend(arena, f, arena.cell_at(a.pos)))
                {
                    Some(n) => {
                        let p = arena.centre(n);
                        norm([p[0] - a.pos[0], p[1] - a.pos[1]])
                    }
                    None => norm([goal[0] - a.pos[0], goal[1] - a.pos[1]]),
                }
            }
        };
        let d = dist(a.pos, goal);
        let speed = cap.v_max.min((2.0 * cap.accel * d).sqrt());
        let mut want = [carry[0] + dir[0] * speed, carry[1] + dir[1] * speed];
        let s = (want[0] * want[0] + want[1] * want[1]).sqrt();
        if s > cap.v_max && s > 0.0 {
            want = [want[0] * cap.v_max / s, want[1] * cap.v_max / s];
        }
        want
    }
}

/// The route cell where the route last leaves drone-blind ground (a terrain on which
/// every drone type senses nothing) before its end: the first seeing cell after the
/// last blind one. `None` when the route crosses no blind ground.
fn blind_exit(arena: &Arena, path: &[(Cell, f64)]) -> Option<Cell> {
    let blind = |c: Cell| arena.drone_blind[idx(arena, c)];
    let last_blind = path.iter().rposition(|&(c, _)| blind(c))?;
    Some(path.get(last_blind + 1).unwrap_or(&path[last_blind]).0)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::db::{Database, Map};
    use crate::sim::SimConfig;

    /// 1 m cells; open (.) and building (#, solid for ground robots); a drone (4 m/s,
    /// sees 10 m), a ground robot (1 m/s) and the criminal (1 m/s). `sites` as (x, y).
    fn arena(grid: &str, sites: &[(u32, u32)], spawn: (u32, u32)) -> std::sync::Arc<Arena> {
        let db = Database::parse(
            (Path::new("t.csv"), "terrain,glyph,solid_for,description\nopen,.,none,\nbuilding,#,ground,\n"),
            (Path::new("r.csv"), "robot,kind,body_radius,description\nuav,uav,0.3,\nugv,ugv,0.4,\ncriminal,ugv,0.3,\n"),
            (
                Path::new("c.csv"),
                "robot,terrain,v_max,accel,obs_radius\nuav,open,4,2,10\nuav,building,4,2,10\n\
                 ugv,open,1,1,10\nugv,building,0,0,0\ncriminal,open,1,1,10\ncriminal,building,0,0,0\n",
            ),
        )
        .unwrap();
        let w = grid.lines().next().unwrap().len();
        let h = grid.lines().count();
        let mut text = format!(
            "name = \"fx\"\ncell_size = 1.0\ngrid = \"\"\"\n{grid}\n\"\"\"\n[[areas]]\nname = \"a\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\nentry = [{}, {}]\n\
             [[police_spawns]]\nx = {}\ny = {}\n[[criminal_spawns]]\nx = {}\ny = {}\n",
            w - 1, h - 1, spawn.0, spawn.1, spawn.0, spawn.1, spawn.0, spawn.1
        );
        for (k, (x, y)) in sites.iter().enumerate() {
            text += &format!("[[sois]]\nname = \"s{k}\"\nx = {x}\ny = {y}\n");
        }
        let map = Map::parse(Path::new("fx.toml"), &text, &db).unwrap();
        Arena::new(db, map, SimConfig::default()).unwrap()
    }

    const CORRIDOR: &str = "####################\n....................\n####################";

    #[test]
    fn the_route_down_a_corridor_takes_one_second_per_cell() {
        let a = arena(CORRIDOR, &[(19, 1)], (0, 1));
        let r = route(&a, 0, Cell { x: 0, y: 1 });
        assert_eq!(r.len(), 20);
        for (k, &(c, t)) in r.iter().enumerate() {
            assert_eq!(c, Cell { x: k as u32, y: 1 });
            assert!((t - k as f64).abs() < 1e-9, "cell {k}: {t} s");
        }
    }

    #[test]
    fn a_drone_beside_the_corridor_intercepts_at_the_first_cell_it_reaches_in_time() {
        // Drone at cell (15, 0) (over the wall), 4 m/s: to cell (k, 1), k ≤ 14, it needs
        // (14 − k)/4 + √2/4 s. With a 1 s margin the first cell with time + 1 ≤ k is
        // k = 4 (2.854 + 1 ≤ 4), not k = 3 (3.104 + 1 > 3).
        let a = arena(CORRIDOR, &[(19, 1)], (0, 1));
        let r = route(&a, 0, Cell { x: 0, y: 1 });
        let uav = a.db.robot_by_name("uav").unwrap();
        let field = a.graphs[uav.index()].times_from(Cell { x: 15, y: 0 });
        let crim: Vec<f64> = r.iter().map(|p| p.1).collect();
        let pursuer: Vec<f64> = r.iter().map(|p| field[a.map.grid().index(p.0)]).collect();
        let want = (14.0 - 4.0) / 4.0 + std::f64::consts::SQRT_2 / 4.0;
        assert!((pursuer[4] - want).abs() < 1e-9, "{} vs {want}", pursuer[4]);
        assert_eq!(interception_index(&crim, &pursuer, MARGIN_S), Some(4));
        // A 3 s margin: k = 6 (2.354 + 3 ≤ 6), not k = 5 (2.604 + 3 > 5).
        assert_eq!(interception_index(&crim, &pursuer, 3.0), Some(6));
        // A ground robot behind the criminal (cell 0 is its own, the walls stop it from
        // going round) never gets ahead of an equally fast criminal.
        let ugv = a.db.robot_by_name("ugv").unwrap();
        let behind = a.graphs[ugv.index()].times_from(Cell { x: 0, y: 1 });
        let p: Vec<f64> = r.iter().map(|p| behind[a.map.grid().index(p.0)]).collect();
        assert_eq!(interception_index(&crim, &p, MARGIN_S), None);
    }

    #[test]
    fn the_predicted_site_follows_the_heading_then_the_nearest_in_time() {
        let grid = ".....................\n.....................\n.....................";
        let a = arena(grid, &[(0, 1), (20, 1)], (10, 1));
        let at = |x: f64| [x, 1.5];
        assert_eq!(predict_site(&a, at(10.5), [1.0, 0.0]), 1, "heading right");
        assert_eq!(predict_site(&a, at(10.5), [-1.0, 0.2]), 0, "heading left");
        // Standing still: the nearer site in time.
        assert_eq!(predict_site(&a, at(13.5), [0.0, 0.0]), 1);
        assert_eq!(
            predict_site(&a, at(7.5), [0.05, 0.0]),
            0,
            "too slow to have a heading"
        );
        // Heading right from left of centre still predicts the right site.
        assert_eq!(predict_site(&a, at(6.5), [1.0, 0.0]), 1);
    }

    #[test]
    fn the_two_earliest_pursuers_meet_at_the_later_of_their_cells() {
        // Open 30 × 3: the criminal at cell (0, 1) is seen by drone A at (6.5, 2.5) (6 m
        // away, beyond CLOSE_M); A's first cell in time is k = 3, drone B's at
        // (20.5, 2.5) is k = 5. The closing rule sends both to cell (5, 1).
        let grid = "..............................\n..............................\n..............................";
        let a = arena(grid, &[(29, 1)], (0, 1));
        let uav = a.db.robot_by_name("uav").unwrap();
        let ep = Episode::from_positions(
            a.clone(),
            &[uav, uav],
            &[[6.5, 2.5], [20.5, 2.5], [0.5, 1.5]],
            0,
        );
        assert!(ep.sees(0, 2));
        let mut pol = Interceptor::default();
        let v = pol.wanted_velocities(&ep);
        let meet = a.centre(Cell { x: 5, y: 1 });
        for (i, p) in [[6.5, 2.5], [20.5, 2.5]].iter().enumerate() {
            let d = norm([meet[0] - p[0], meet[1] - p[1]]);
            let u = norm(v[i]);
            assert!(
                d[0] * u[0] + d[1] * u[1] > 0.999,
                "pursuer {i}: {:?} not towards {meet:?}",
                v[i]
            );
        }
        // With a quorum of 1 each goes to its own first cell: A to (3, 1).
        let cfg = SimConfig {
            quorum: 1,
            ..SimConfig::default()
        };
        let a1 = Arena::new(a.db.clone(), a.map.clone(), cfg).unwrap();
        let ep = Episode::from_positions(
            a1.clone(),
            &[uav, uav],
            &[[6.5, 2.5], [20.5, 2.5], [0.5, 1.5]],
            0,
        );
        let v = Interceptor::default().wanted_velocities(&ep);
        let own = a1.centre(Cell { x: 3, y: 1 });
        let d = norm([own[0] - 6.5, own[1] - 2.5]);
        let u = norm(v[0]);
        assert!(d[0] * u[0] + d[1] * u[1] > 0.999, "{:?}", v[0]);
    }
}
