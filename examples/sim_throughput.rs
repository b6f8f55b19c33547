//! Simulator throughput without criterion: env-steps per second (every agent of one world
//! acts once, scripted policies, observations and rewards computed) on the plaza with
//! 4 police and the criminal. `cargo run --release --example sim_throughput -- [worlds] [threads] [seconds]`.

use std::time::Instant;

use mixrl::db::DataDir;
use mixrl::sim::{episode_seed, step_scripted, Arena, Episode, ScriptedPolice, SimConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let worlds: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(64);
    let threads: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let seconds: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let data = DataDir::resolve(None).expect("data dir");
    let db = data.database().expect("database");
    let map = data.map("risman_plaza", &db).expect("map");
    let team: Vec<_> = ["firefly", "iris", "husky", "husky"]
        .iter()
        .map(|n| db.robot_by_name(n).unwrap())
        .collect();
    let arena = Arena::new(db, map, SimConfig::default()).unwrap();
    let per = arena.obs_len(team.len()) * (team.len() + 1);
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let t0 = Instant::now();
    let mut rounds = 0u64;
    while t0.elapsed().as_secs_f64() < seconds {
        if worlds == 1 {
            step_scripted(&mut eps, &team, &mut obs);
        } else {
            pool.install(|| step_scripted(&mut eps, &team, &mut obs));
        }
        rounds += 1;
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "worlds {worlds} threads {threads}: {:.0} env-steps/s ({rounds} rounds in {dt:.2} s)",
        rounds as f64 * worlds as f64 / dt
    );
}
