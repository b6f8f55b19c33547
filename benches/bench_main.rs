//! Benchmarks: scoring one team, ranking fleets, and the whole `mixrl teams` process.
//!
//! `cargo bench` measures; `cargo test` runs each benchmark once (criterion test mode).

use std::hint::black_box;
use std::process::Command;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mixrl::db::{DataDir, Database, Fleet};
use mixrl::optimize::{
    plan, rank, solve, Goal, PlanArea, PlanProblem, PlanRequest, RankRequest, SolverKind,
};
use mixrl::proficiency::{AreaProfile, Composition, Scorer};
#[cfg(feature = "candle-ref")]
use mixrl::rl::CandleMaddpg;
use mixrl::rl::{Batch, Maddpg, MaddpgConfig};
use mixrl::sim::{episode_seed, step_scripted, Arena, Episode, ScriptedPolice, SimConfig};

fn scoring(c: &mut Criterion) {
    let data = DataDir::resolve(None).unwrap();
    let db = data.database().unwrap();
    let mut g = c.benchmark_group("f_p");
    g.throughput(Throughput::Elements(1));
    for m in ["risman_plaza", "student_center"] {
        let map = data.map(m, &db).unwrap();
        let scorer = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), 2);
        let comp = Composition::from_names(&db, &["firefly", "iris", "husky"]).unwrap();
        g.bench_function(m, |b| b.iter(|| black_box(&scorer).f_p(black_box(&comp))));
    }
    g.finish();
}

fn ranking(c: &mut Criterion) {
    let data = DataDir::resolve(None).unwrap();
    let db = data.database().unwrap();
    let map = data.map("student_center", &db).unwrap();
    let scorer = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), 2);
    let big = |n_each: usize| {
        let robots = ["firefly", "iris", "husky"].iter().flat_map(|t| {
            let ty = db.robot_by_name(t).unwrap();
            (0..n_each).map(move |i| (format!("{t}{i:03}"), ty))
        });
        Fleet::new("synthetic", &db, robots.collect::<Vec<_>>()).unwrap()
    };
    let cases = [
        ("paper_size2", data.fleet("paper", &db).unwrap(), 2, 2),
        ("campus_size1-12", data.fleet("campus", &db).unwrap(), 1, 12),
        ("synthetic90_size2-6", big(30), 2, 6),
    ];
    let mut g = c.benchmark_group("rank");
    for (name, fleet, lo, hi) in &cases {
        let req = RankRequest {
            min_size: *lo,
            max_size: *hi,
            xi: 0.25,
            top: 5,
        };
        let subsets = rank(&scorer, fleet, &req)
            .expect("within the limits")
            .subsets;
        g.throughput(Throughput::Elements(
            subsets.exact.unwrap_or(u128::MAX).min(u64::MAX as u128) as u64,
        ));
        g.bench_with_input(BenchmarkId::from_parameter(name), &req, |b, req| {
            b.iter(|| rank(black_box(&scorer), black_box(fleet), black_box(req)))
        });
    }
    g.finish();

    // Baseline in the same run: score every subset one by one, then sort (what a
    // hand-written enumeration does), against the composition ranking above.
    let campus = data.fleet("campus", &db).unwrap();
    let mut g = c.benchmark_group("rank_vs_brute_force_campus_size1-12");
    let req = RankRequest {
        min_size: 1,
        max_size: 12,
        xi: 0.25,
        top: 5,
    };
    g.bench_function("compositions", |b| {
        b.iter(|| rank(black_box(&scorer), black_box(&campus), &req))
    });
    g.bench_function("brute_force", |b| {
        b.iter(|| {
            let n = campus.len();
            let mut all: Vec<(f64, usize, String)> = (1u32..(1 << n))
                .map(|mask| {
                    let members: Vec<usize> = (0..n).filter(|i| mask & (1 << i) != 0).collect();
                    let comp = Composition::from_types(
                        db.robots().len(),
                        members.iter().map(|&i| campus.robots()[i].robot),
                    );
                    let ids: Vec<&str> = members
                        .iter()
                        .map(|&i| campus.robots()[i].id.as_str())
                        .collect();
                    (scorer.f_p(&comp), members.len(), ids.join("+"))
                })
                .collect();
            all.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
            all.truncate(5);
            black_box(all)
        })
    });
    g.finish();
}

fn process(c: &mut Criterion) {
    let exe = env!("CARGO_BIN_EXE_mixrl");
    let mut g = c.benchmark_group("process");
    g.sample_size(20);
    for (name, args) in [
        ("baseline_version", vec!["--version"]),
        ("teams_default", vec!["teams"]),
        (
            "teams_campus_all_areas",
            vec![
                "teams", "--map", "campus", "--fleet", "campus", "--size", "2..4",
            ],
        ),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let out = Command::new(exe).args(&args).output().unwrap();
                assert!(
                    out.status.success(),
                    "{name}: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            })
        });
    }
    g.finish();
}

/// A synthetic planning instance: `n` areas with pseudo-random terrain shares and
/// travel times, the bundled robot types, sizes 2..4. `per_area` robots of each
/// police type per area: 1.0 is tight (some areas must give up their best team), 4 is loose.
fn synthetic_plan(db: &Database, n: usize, per_area: f64) -> PlanProblem {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let nt = db.terrains().len();
    let areas = (0..n)
        .map(|i| {
            let counts: Vec<u64> = (0..nt).map(|_| next() % 1000).collect();
            let scorer = Scorer::new(db, AreaProfile::from_counts(&counts, 2.0), 2);
            let times: Vec<f64> = db
                .robot_ids()
                .map(|_| 5.0 + (next() % 1000) as f64 / 10.0)
                .collect();
            PlanArea::new(i, format!("a{i}"), scorer, times)
        })
        .collect();
    let mut avail = vec![0u32; db.robots().len()];
    for t in db.robot_ids().filter(|&t| t != db.target()) {
        avail[t.index()] = (per_area * n as f64).ceil() as u32;
    }
    let req = PlanRequest {
        areas: (0..n).collect(),
        min_size: 2,
        max_size: 4,
        xi: 0.05,
        quorum: 2,
        tau_s: 60.0,
        allow_uncovered: false,
    };
    PlanProblem::from_areas(db, areas, avail, req).expect("within the limits")
}

fn planning(c: &mut Criterion) {
    let data = DataDir::resolve(None).unwrap();
    let db = data.database().unwrap();
    let mut solvers = vec![SolverKind::Microlp];
    if cfg!(feature = "highs") {
        solvers.push(SolverKind::Highs);
    }
    let mut g = c.benchmark_group("plan");
    g.sample_size(10);
    for n in [10usize, 100, 1000] {
        for (fleet, per_area) in [("loose", 4.0), ("tight", 1.0)] {
            let p = synthetic_plan(&db, n, per_area);
            for &solver in &solvers {
                let id = BenchmarkId::new(format!("{}_{fleet}", solver.name()), n);
                let model = p.column_model();
                g.bench_with_input(id, &model, |b, m| {
                    b.iter(|| {
                        solve(black_box(m), Goal::CoverAll, solver, None)
                            .unwrap()
                            .expect("feasible")
                    })
                });
            }
            // The whole `plan`: MILP, verification and the clarabel LP relaxation.
            let id = BenchmarkId::new(format!("plan_with_lp_{fleet}"), n);
            g.bench_with_input(id, &p, |b, p| {
                b.iter(|| plan(black_box(p), SolverKind::Microlp, None).unwrap())
            });
        }
    }
    g.finish();
}

/// Env-steps per second: one env-step = every agent of one world acts once (scripted
/// policies), physics, sensing, rewards and every agent's observation computed.
fn simulator(c: &mut Criterion) {
    let data = DataDir::resolve(None).unwrap();
    let db = data.database().unwrap();
    let map = data.map("risman_plaza", &db).unwrap();
    let team: Vec<_> = ["firefly", "iris", "husky", "husky"]
        .iter()
        .map(|n| db.robot_by_name(n).unwrap())
        .collect();
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let per = arena.obs_len(team.len()) * (team.len() + 1);
    let mut g = c.benchmark_group("sim_env_steps");
    g.sample_size(10);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        for worlds in [1usize, 64, 1024] {
            let mut eps: Vec<(Episode, ScriptedPolice, u64)> = (0..worlds as u64)
                .map(|i| {
                    let s = episode_seed(7, i);
                    (
                        Episode::new(arena.clone(), &team, s),
                        ScriptedPolice::default(),
                        s,
                    )
                })
                .collect();
            let mut obs = vec![0f32; per * worlds];
            g.throughput(Throughput::Elements(worlds as u64));
            g.bench_function(BenchmarkId::new(format!("threads{threads}"), worlds), |b| {
                b.iter(|| {
                    if worlds == 1 {
                        step_scripted(black_box(&mut eps), &team, &mut obs)
                    } else {
                        pool.install(|| step_scripted(black_box(&mut eps), &team, &mut obs))
                    }
                })
            });
        }
    }
    g.finish();
}

/// One MADDPG update = critic and actor step of every agent plus the soft updates, at
/// the PyTorch reference's shapes (the PyTorch MADDPG of the README's benchmarks: 5 agents,
/// actor 20-64-64-2, critic 110-64-64-1, batch 1024) and at the simulator's (obs 36):
/// the hand-written update on 1 and 2 threads beside candle's autograd reference.
fn maddpg_update(c: &mut Criterion) {
    use rand::{Rng, SeedableRng};
    let mut g = c.benchmark_group("maddpg_update");
    g.sample_size(10);
    for obs_len in [20usize, 36] {
        let (agents, act, n) = (5usize, 2usize, 1024usize);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let cfg = MaddpgConfig::default();
        let mut m = Maddpg::new(agents, obs_len, act, &cfg, &mut rng);
        #[cfg(feature = "candle-ref")]
        let mut reference = CandleMaddpg::new(agents, obs_len, act, &cfg, &mut rng).unwrap();
        let mut f = |k: usize| {
            (0..k)
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect::<Vec<f32>>()
        };
        let b = Batch {
            len: n,
            obs: f(n * agents * obs_len),
            act: f(n * agents * act),
            rew: f(n * agents),
            next_obs: f(n * agents * obs_len),
            not_done: vec![1.0; n],
        };
        g.throughput(Throughput::Elements(1));
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            g.bench_function(
                BenchmarkId::new(format!("mixrl_threads{threads}"), obs_len),
                |bch| bch.iter(|| pool.install(|| m.update(black_box(&b)))),
            );
        }
        #[cfg(feature = "candle-ref")]
        g.bench_function(BenchmarkId::new("candle_reference", obs_len), |bch| {
            bch.iter(|| reference.update(black_box(&b)).unwrap())
        });
        let obs = f(agents * obs_len);
        g.bench_function(BenchmarkId::new("act_batch1_mixrl", obs_len), |bch| {
            bch.iter(|| m.act(black_box(&obs)))
        });
        #[cfg(feature = "candle-ref")]
        g.bench_function(BenchmarkId::new("act_batch1_candle", obs_len), |bch| {
            bch.iter(|| reference.act(black_box(&obs)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    scoring,
    ranking,
    planning,
    simulator,
    maddpg_update,
    process
);
criterion_main!(benches);
