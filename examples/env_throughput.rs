//! The front ends' environment (`mixrl::marl`, what the Python package steps) without
//! Python: control steps per second of one world and of a batch, random actions drawn
//! beforehand, on `risman_plaza` with the paper fleet (4 police) and the scripted
//! criminal, tuned preset.
//! `cargo run --release --example env_throughput -- [worlds] [threads] [action_repeat] [seconds]`.

use std::time::Instant;

use mixrl::experiment::RunRequest;
use mixrl::marl::{EnvTemplate, VecEnv};
use mixrl::rl::{CriminalKind, Preset, PriorKind};
use rand::{Rng, SeedableRng};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: f64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (worlds, threads) = (arg(1, 1.0) as usize, arg(2, 1.0) as usize);
    let (repeat, seconds) = (arg(3, 1.0) as u32, arg(4, 3.0));
    let req = RunRequest {
        data_dir: None,
        map: "risman_plaza".into(),
        fleet: "paper".into(),
        team: Vec::new(),
        area: None,
        episodes: 1,
        seed: 0,
        proficiency: true,
        prior: PriorKind::None,
        criminal: CriminalKind::Scripted,
        config: None,
        preset: Preset::Matd3,
        checkpoint_every: 1,
        keep_replay: false,
        position: None,
    };
    let t = EnvTemplate::from_request(&req)
        .and_then(|t| t.with_action_repeat(repeat))
        .expect("environment");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let per = t.n_agents() * 2;
    let pool: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            (0..per * worlds)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    let (mut steps, t0) = (0u64, Instant::now());
    if worlds == 1 {
        let mut w = t.make(0);
        let mut obs = vec![0f32; t.n_agents() * t.obs_len()];
        let mut k = 0;
        while t0.elapsed().as_secs_f64() < seconds {
            let s = w.step(&pool[steps as usize % 64]).expect("step");
            w.observe(&mut obs);
            if s.terminated || s.truncated {
                k += 1;
                w.reset(EnvTemplate::episode_seed(0, k));
            }
            steps += 1;
        }
    } else {
        let mut v = VecEnv::new(&t, worlds, 0, threads).expect("batch");
        while t0.elapsed().as_secs_f64() < seconds {
            v.step(&pool[steps as usize % 64]).expect("step");
            steps += 1;
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    let per_s = steps as f64 * worlds as f64 / dt;
    println!(
        "worlds {worlds} threads {threads} action_repeat {repeat}: {per_s:.0} control steps/s = {:.0} simulator steps/s",
        per_s * f64::from(repeat)
    );
}
