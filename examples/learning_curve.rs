//! Time to learn: train one run and, every `--every` episodes, stop the training clock
//! and evaluate the deterministic police (no exploration noise) on `--eval-episodes`
//! episodes against the scripted criminal. One CSV row per evaluation on stdout:
//! `episodes,frames,wall_s,eval_capture` (frames = control steps of the training
//! episodes so far, summed over the batched worlds; wall_s = training time only). The same columns as the
//! TorchRL peer (`benches/peers/learn_torchrl_mappo.py`) and the numpy IPPO example
//! (`python/examples/ppo_numpy.py --eval-every`), for the side-by-side in
//! docs/benchmarks.md.
//!
//! `cargo run --release --example learning_curve -- [preset] [map] [episodes] [every] [eval_episodes] [seed] [threads] [criminal]`
//! (defaults: mappo risman_plaza 8000 400 100 1 2 scripted).

use std::time::Instant;

use mixrl::experiment::{run_config, RunRequest};
use mixrl::rl::{evaluate, CriminalKind, Policies, Preset, PriorKind, Run};
use mixrl::sim::Status;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let num = |i: usize, d: &str| -> u64 { arg(i, d).parse().expect("a number") };
    let preset = match arg(1, "mappo").as_str() {
        "paper" => Preset::Paper,
        "tuned" => Preset::Tuned,
        "matd3" => Preset::Matd3,
        _ => Preset::Mappo,
    };
    let (episodes, every, eval_n, seed) =
        (num(3, "8000"), num(4, "400"), num(5, "100"), num(6, "1"));
    let threads = num(7, "2") as usize;
    let criminal = match arg(8, "scripted").as_str() {
        "learned" => CriminalKind::Learned,
        _ => CriminalKind::Scripted,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let dir = tempfile::tempdir().expect("temporary directory");
    let run_dir = dir.path().join("run");
    let req = RunRequest {
        data_dir: None,
        map: arg(2, "risman_plaza"),
        fleet: "paper".into(),
        team: Vec::new(),
        area: None,
        episodes,
        seed,
        proficiency: true,
        prior: PriorKind::None,
        criminal,
        config: None,
        preset,
        checkpoint_every: every,
        keep_replay: false,
        position: None,
    };
    let config = run_config(&req).expect("run config").config;
    let mut run = Run::create(&run_dir, config).expect("run");
    let (mut frames, mut wall) = (0u64, 0.0f64);
    println!("episodes,frames,wall_s,eval_capture");
    while run.trainer.episodes() < episodes {
        let stop = (run.trainer.episodes() + every).min(episodes);
        let t0 = Instant::now();
        pool.install(|| run.train(Some(stop), &mut |r| frames += u64::from(r.steps)))
            .expect("training");
        wall += t0.elapsed().as_secs_f64();
        let p = Policies::load(&run_dir).expect("policies");
        let eps = pool.install(|| evaluate(&p, eval_n, seed, &|| {}));
        let captures = eps.iter().filter(|e| e.status == Status::Captured).count();
        println!(
            "{},{frames},{wall:.2},{:.4}",
            run.trainer.episodes(),
            captures as f64 / eval_n as f64
        );
    }
}
