//! Headless simulator tests on small scenes, bounded steps, invariants with the step number.

#![forbid(unsafe_code)]

use std::path::Path;
use std::sync::Arc;

use super::*;
use crate::db::{Database, Map, RobotKind, RobotTypeId};

/// Fixture: 1 m cells. Terrains open (.), covered (C), building (#, solid for ground).
/// `uav` and `ugv` see 10 m, except the uav sees nothing under cover and the ugv nothing
/// from inside a building (it cannot be there anyway).
fn fixture(grid: &str) -> (Database, Map) {
    let db = Database::parse(
        (Path::new("t.csv"), "terrain,glyph,solid_for,description\nopen,.,none,\ncovered,C,none,\nbuilding,#,ground,\n"),
        (Path::new("r.csv"), "robot,kind,body_radius,description\nuav,uav,0.3,\nugv,ugv,0.4,\ncriminal,ugv,0.3,\n"),
        (
            Path::new("c.csv"),
            "robot,terrain,v_max,accel,obs_radius\nuav,open,4,2,10\nuav,covered,4,2,0\nuav,building,4,2,10\n\
             ugv,open,1,1,10\nugv,covered,1,1,10\nugv,building,0,0,0\n\
             criminal,open,1,1,10\ncriminal,covered,1,1,10\ncriminal,building,0,0,0\n",
        ),
    )
    .unwrap();
    let w = grid.lines().next().unwrap().len();
    let h = grid.lines().count();
    let text = format!(
        "name = \"fx\"\ncell_size = 1.0\ngrid = \"\"\"\n{grid}\n\"\"\"\n[[areas]]\nname = \"a\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\nentry = [0, 0]\n\
         [[sois]]\nname = \"s\"\nx = {}\ny = 0\n[[police_spawns]]\nx = 0\ny = 0\n[[criminal_spawns]]\nx = 0\ny = {}\n",
        w - 1,
        h - 1,
        w - 1,
        h - 1
    );
    let map = Map::parse(Path::new("fx.toml"), &text, &db).unwrap();
    (db, map)
}

fn ids(db: &Database) -> (RobotTypeId, RobotTypeId) {
    (
        db.robot_by_name("uav").unwrap(),
        db.robot_by_name("ugv").unwrap(),
    )
}

#[test]
fn drones_cannot_see_under_cover_ground_robots_can() {
    // Row 0: open open open open C C ...: target at (4.5, 0.5) is under cover.
    let (db, map) = fixture("....CCCC..\n..........");
    let (uav, ugv) = ids(&db);
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let ep = Episode::from_positions(arena, &[uav, ugv], &[[1.5, 0.5], [1.5, 1.5], [4.5, 0.5]], 0);
    assert!(!ep.sees(0, 2), "the drone sees under cover");
    assert!(
        ep.sees(1, 2),
        "the ground robot does not see the target 3 m away"
    );
    // The same target moved into the open is seen by the drone.
    let (db, map) = fixture("..........\n..........");
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let ep = Episode::from_positions(arena, &[uav, ugv], &[[1.5, 0.5], [1.5, 1.5], [4.5, 0.5]], 0);
    assert!(ep.sees(0, 2));
}

#[test]
fn buildings_block_ground_sight_not_drone_sight() {
    // A building column at x = 4..5 between the robots (row 1) and the target.
    let (db, map) = fixture("....##....\n....##....\n....##....");
    let (uav, ugv) = ids(&db);
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let ep = Episode::from_positions(arena, &[uav, ugv], &[[1.5, 1.5], [1.5, 1.6], [8.5, 1.5]], 0);
    assert!(
        ep.sees(0, 2),
        "the drone flies above the building and sees the target 7 m away"
    );
    assert!(!ep.sees(1, 2), "the ground robot sees through the building");
    assert!(!ep.sees(2, 1), "sight is blocked both ways");
    // Out of range: 10 m radius, target 11 m away.
    let (db, map) = fixture("..............\n..............");
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let ep = Episode::from_positions(
        arena,
        &[uav, ugv],
        &[[0.5, 0.5], [0.5, 1.5], [11.5, 0.5]],
        0,
    );
    assert!(!ep.sees(0, 2));
}

#[test]
fn drones_fly_over_buildings_ground_robots_stop() {
    let (db, map) = fixture("..........\n....##....\n..........");
    let (uav, ugv) = ids(&db);
    let arena = Arena::new(
        db.clone(),
        map,
        SimConfig {
            max_steps: 400,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut ep = Episode::from_positions(
        arena.clone(),
        &[uav, ugv],
        &[[1.5, 1.5], [1.5, 1.5], [0.5, 2.5]],
        0,
    );
    for step in 0..60 {
        // Both push east at full acceleration; the criminal stands still.
        ep.step(&[[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]);
        let g = ep.agents()[1].pos;
        let cell = arena.cell_at(g);
        assert!(
            !db.terrain(arena.map.terrain(cell))
                .solid_for
                .blocks(RobotKind::Ugv),
            "step {step}: ground robot inside a building at {g:?}"
        );
        if ep.status() != Status::Running {
            break;
        }
    }
    assert!(
        ep.agents()[0].pos[0] > 6.0,
        "drone stopped at {:?}",
        ep.agents()[0].pos
    );
    assert!(
        ep.agents()[1].pos[0] < 4.0,
        "ground robot passed the building: {:?}",
        ep.agents()[1].pos
    );
}

#[test]
fn capture_needs_the_quorum_within_the_radius() {
    let (db, map) = fixture("..........\n..........\n..........");
    let (uav, ugv) = ids(&db);
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    // One police robot next to the target: no capture (q = 2).
    let mut ep = Episode::from_positions(
        arena.clone(),
        &[uav, ugv],
        &[[5.2, 1.5], [1.0, 2.5], [5.5, 1.5]],
        0,
    );
    ep.step(&[[0.0; 2]; 3]);
    assert_eq!(ep.status(), Status::Running);
    // Both within 1.0 m: capture on the first step, both engaged, police rewarded.
    let mut ep =
        Episode::from_positions(arena, &[uav, ugv], &[[5.2, 1.5], [5.5, 2.2], [5.5, 1.5]], 0);
    let r = ep.step(&[[0.0; 2]; 3]);
    assert_eq!(ep.status(), Status::Captured);
    assert!(ep.status().terminated());
    assert_eq!(ep.engaged(), &[0, 1]);
    assert!(r[0].objective > 9.0 && r[2].objective < -9.0, "{r:?}");
}

#[test]
fn truncation_is_not_termination() {
    let (db, map) = fixture("..........\n..........");
    let (uav, _) = ids(&db);
    let arena = Arena::new(
        db,
        map,
        SimConfig {
            max_steps: 5,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut ep = Episode::from_positions(arena, &[uav], &[[0.5, 1.5], [5.5, 1.5]], 0);
    for _ in 0..5 {
        ep.step(&[[0.0; 2]; 2]);
    }
    assert_eq!(ep.status(), Status::Truncated);
    assert!(!ep.status().terminated());
    assert_eq!(ep.steps(), 5);
}

#[test]
fn proficiency_reward_terms() {
    let (db, map) = fixture("..........\n..........");
    let (uav, ugv) = ids(&db);
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let mut ep =
        Episode::from_positions(arena, &[uav, ugv], &[[0.5, 0.5], [0.5, 1.5], [9.5, 1.5]], 0);
    let r = ep.step(&[[0.0; 2]; 3]);
    // uav 4 m/s vs target 1 m/s: (4 − 1) / 4; ugv 1 vs 1: 0. Both see the target (9 m < 10 m).
    assert!((r[0].velocity_term - 0.75).abs() < 1e-12);
    assert_eq!(r[1].velocity_term, 0.0);
    assert_eq!(r[0].observation_term, 1.0);
    assert!((r[0].position - (0.1 * 0.75 + 0.1)).abs() < 1e-12);
    assert_eq!(r[2].position, 0.0);
}

/// The repository's data directory.
fn bundled() -> crate::db::DataDir {
    crate::db::DataDir::resolve(Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data"))).unwrap()
}

fn plaza() -> (Arc<Arena>, Vec<RobotTypeId>) {
    let data = bundled();
    let db = data.database().unwrap();
    let map = data.map("risman_plaza", &db).unwrap();
    let team: Vec<RobotTypeId> = ["firefly", "iris", "husky", "husky"]
        .iter()
        .map(|n| db.robot_by_name(n).unwrap())
        .collect();
    (Arena::new(db, map, SimConfig::default()).unwrap(), team)
}

#[test]
fn invariants_over_bounded_steps_on_the_plaza() {
    let (arena, team) = plaza();
    let ext = arena.extent_m();
    let len = arena.obs_len(team.len());
    for seed in 0..4u64 {
        let mut ep = Episode::new(arena.clone(), &team, seed);
        let mut pol = ScriptedPolice::default();
        let mut k: u64 = seed;
        for step in 0..400 {
            // Alternate scripted and pseudo-random actions.
            let actions: Vec<[f64; 2]> = if step % 2 == 0 {
                pol.act(&ep)
            } else {
                (0..5)
                    .map(|_| {
                        k = episode_seed(k, 7);
                        [
                            ((k & 0xffff) as f64 / 32767.5) - 1.0,
                            (((k >> 16) & 0xffff) as f64 / 32767.5) - 1.0,
                        ]
                    })
                    .collect()
            };
            ep.step(&actions);
            for (i, a) in ep.agents().iter().enumerate() {
                assert!(
                    a.pos.iter().chain(&a.vel).all(|x| x.is_finite()),
                    "seed {seed} step {step}: agent {i} not finite"
                );
                assert!(
                    (0.0..ext[0]).contains(&a.pos[0]) && (0.0..ext[1]).contains(&a.pos[1]),
                    "seed {seed} step {step}: agent {i} out at {:?}",
                    a.pos
                );
                let speed = (a.vel[0].powi(2) + a.vel[1].powi(2)).sqrt();
                assert!(
                    speed <= 7.0 + 1e-3,
                    "seed {seed} step {step}: agent {i} at {speed} m/s"
                );
                if a.kind == RobotKind::Ugv {
                    let t = arena.map.terrain(arena.cell_at(a.pos));
                    assert!(
                        !arena.db.terrain(t).solid_for.blocks(RobotKind::Ugv),
                        "seed {seed} step {step}: ground robot {i} in {}",
                        arena.db.terrain(t).name
                    );
                }
                assert_eq!(ep.observe(i).len(), len, "seed {seed} step {step}");
            }
            let t = ep.target();
            let close = (0..t).filter(|&i| {
                let (p, q) = (ep.agents()[i].pos, ep.agents()[t].pos);
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() <= 1.0
            });
            let n_close = close.count();
            match ep.status() {
                Status::Captured => {
                    assert!(
                        n_close >= 2,
                        "seed {seed} step {step}: captured with {n_close} close"
                    );
                    break;
                }
                Status::Running => assert!(
                    n_close < 2,
                    "seed {seed} step {step}: {n_close} close but no capture"
                ),
                _ => break,
            }
        }
    }
}

#[test]
fn same_seed_same_trajectory_at_one_and_two_threads_and_seeds_differ() {
    let (arena, team) = plaza();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run_many(&arena, &team, 42, 8, &|| ()))
    };
    let one = run(1);
    let two = run(2);
    let h1: Vec<u64> = one.iter().map(|s| s.trajectory_hash).collect();
    let h2: Vec<u64> = two.iter().map(|s| s.trajectory_hash).collect();
    assert_eq!(h1, h2);
    let mut distinct = h1.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(
        distinct.len(),
        h1.len(),
        "different seeds gave the same trajectory"
    );
    let again = run_scripted(&arena, &team, episode_seed(42, 3), false);
    assert_eq!(again.trajectory_hash, h1[3]);
}

#[test]
fn an_unopposed_criminal_reaches_a_site_within_the_step_limit_on_every_bundled_map() {
    let data = bundled();
    let db = data.database().unwrap();
    for name in data.bundled("maps", "toml") {
        let map = data.map(&name, &db).unwrap();
        let arena = Arena::new(db.clone(), map, SimConfig::default()).unwrap();
        let cfg = &arena.config;
        for (k, &c) in arena.map.criminal_spawns.iter().enumerate() {
            let t = arena.to_site[arena.map.grid().index(c)];
            assert!(
                t * 1.25 < f64::from(cfg.max_steps) * cfg.dt_s,
                "{name}: spawn {k} needs {t} s"
            );
        }
    }
}

#[test]
fn an_unopposed_scripted_criminal_actually_gets_there() {
    let data = bundled();
    let db = data.database().unwrap();
    for name in data.bundled("maps", "toml") {
        let map = data.map(&name, &db).unwrap();
        let arena = Arena::new(db.clone(), map, SimConfig::default()).unwrap();
        for seed in 0..6 {
            let s = run_scripted(&arena, &[], seed, false);
            assert_eq!(
                s.status,
                Status::SiteReached,
                "{name} seed {seed}: {:?} after {} steps",
                s.status,
                s.steps
            );
        }
    }
}

#[test]
fn grid_rays_equal_rapier_ray_casts() {
    let (arena, team) = plaza();
    let ep = Episode::new(arena.clone(), &team, 1);
    let ext = arena.extent_m();
    let mut k: u64 = 99;
    let mut next = || {
        k = episode_seed(k, 3);
        (k >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut compared = 0;
    for _ in 0..4000 {
        let p = [next() * ext[0], next() * ext[1]];
        let th = next() * std::f64::consts::TAU;
        let dir = [th.cos(), th.sin()];
        for kind in [RobotKind::Ugv, RobotKind::Uav] {
            let t = arena.map.terrain(arena.cell_at(p));
            if arena.db.terrain(t).solid_for.blocks(kind) {
                continue;
            }
            let g = arena.grid_ray(kind, p, dir, 10.0);
            let r = ep.physics_ray(kind, p, dir, 10.0);
            assert!(
                (g - r).abs() < 2e-3,
                "{kind:?} from {p:?} dir {dir:?}: grid {g} rapier {r}"
            );
            compared += 1;
        }
    }
    assert!(compared > 7000);
}

#[test]
fn the_spread_arena_has_entries_at_many_distances_from_four_sites() {
    let data = bundled();
    let db = data.database().unwrap();
    let open = db.terrain_ids().next().unwrap();
    let m = spread_arena(&db, open).unwrap();
    assert_eq!((m.width, m.height), (SPREAD_CELLS, SPREAD_CELLS));
    assert_eq!(
        (m.sois.len(), m.police_spawns.len(), m.criminal_spawns.len()),
        (4, 4, 24)
    );
    let d = |a: crate::db::Cell, b: crate::db::Cell| {
        2.0 * ((f64::from(a.x) - f64::from(b.x)).powi(2)
            + (f64::from(a.y) - f64::from(b.y)).powi(2))
        .sqrt()
    };
    // Every police post is beside a site (4 m away).
    for p in &m.police_spawns {
        let near = m
            .sois
            .iter()
            .map(|s| d(*p, s.cell))
            .fold(f64::INFINITY, f64::min);
        assert!((near - 4.0).abs() < 1e-9, "{p:?}");
    }
    let mut dist: Vec<f64> = m
        .criminal_spawns
        .iter()
        .map(|c| {
            m.sois
                .iter()
                .map(|s| d(*c, s.cell))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    dist.sort_by(f64::total_cmp);
    dist.dedup_by(|a, b| (*a - *b).abs() < 0.5);
    assert!(
        dist[0] <= 6.0 + 1e-9 && *dist.last().unwrap() >= 28.0,
        "{dist:?}"
    );
    assert!(dist.len() >= 6, "{dist:?}");
}

#[test]
fn floor_i64_is_floor_then_cast_everywhere() {
    let mut xs = vec![
        0.0,
        -0.0,
        0.5,
        -0.5,
        1.0,
        -1.0,
        -1.000_000_1,
        2.999_999_999,
        1e18,
        -1e18,
        9.3e18,
        -9.3e18,
        f64::MAX,
        f64::MIN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        f64::EPSILON,
        -f64::EPSILON,
        f64::MIN_POSITIVE,
    ];
    xs.extend((0..2000).map(|i| (f64::from(i) - 1000.0) * 0.137));
    for x in xs {
        assert_eq!(super::world::floor_i64(x), x.floor() as i64, "{x}");
    }
}

#[test]
fn nearest_first_is_a_stable_sort_by_distance_cut_to_the_observed_sites() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for case in 0..2000 {
        let n = rng.random_range(0..7);
        // Few distinct distances, so that ties are common.
        let items: Vec<(f64, [f64; 2])> = (0..n)
            .map(|k| (f64::from(rng.random_range(0..4u8)), [f64::from(k), 0.0]))
            .collect();
        let mut sorted = items.clone();
        sorted.sort_by(|x, y| x.0.total_cmp(&y.0));
        let want: Vec<Option<(f64, [f64; 2])>> =
            (0..OBS_SITES).map(|i| sorted.get(i).copied()).collect();
        let got = super::world::nearest_first(items.iter().copied());
        assert_eq!(got.to_vec(), want, "case {case}: {items:?}");
    }
}
