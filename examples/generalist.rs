//! Train a capability-conditioned generalist on the training maps and compositions,
//! printing the training captures per map as it goes, then evaluate it on held-out
//! compositions, training compositions and the held-out map (deterministic police,
//! scripted criminal). CSV on stdout: `map,team,held_out_team,held_out_map,episodes,capture`.
//!
//! `cargo run --release --example generalist -- [episodes] [concat|hyper] [seed] [eval_episodes] [policy.safetensors]`
//! (defaults: 20000 concat 1 100, no file). With a file name, the trained policy is
//! written there (`rl::general::save_policy`, with the command, seed, episodes and the
//! checkout's commit as provenance) for `mixrl eval-policy`.

use std::time::Instant;

use mixrl::experiment::{
    evaluate_generalist, generalist_setup_with, GeneralistSetup, SetupOptions, TrainingFaults,
};
use mixrl::rl::general::{save_policy, GeneralTrainer, Head, Task};
use mixrl::sim::Status;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let num = |i: usize, d: &str| -> u64 { arg(i, d).parse().expect("a number") };
    let (episodes, seed, eval_n) = (num(1, "20000"), num(3, "1"), num(4, "100"));
    let head = if arg(2, "concat") == "hyper" {
        Head::Hyper
    } else {
        Head::Concat
    };
    let faults = std::env::var("GENERALIST_FAULTS")
        .ok()
        .map(|p| TrainingFaults {
            variants: 6,
            prob: p.parse().expect("GENERALIST_FAULTS"),
            latest_s: 30.0,
        });
    // GENERALIST_GENERATED=n trains on n generated maps, the bundled ones still drawn in
    // half the episodes (each orientation n/16 times).
    let mut opts = SetupOptions {
        faults,
        ..SetupOptions::default()
    };
    if let Ok(n) = std::env::var("GENERALIST_GENERATED") {
        opts.generated_maps = n.parse().expect("GENERALIST_GENERATED");
        opts.bundled_weight = (opts.generated_maps as usize / 16).max(1);
    }
    let mut setup = generalist_setup_with(None, head, opts).expect("setup");
    apply_knobs(&mut setup);
    let trainer = train(&setup, episodes, seed);
    if let Some(path) = args.get(5) {
        let sim = setup.train.maps[0].1.config.clone();
        let provenance = [
            ("command".to_string(), args[1..].join(" ")),
            ("seed".to_string(), seed.to_string()),
            ("episodes".to_string(), trainer.episodes.to_string()),
            ("commit".to_string(), commit()),
        ]
        .into();
        save_policy(
            std::path::Path::new(path),
            &trainer.nets.policy,
            &setup.cfg,
            &sim,
            &setup.db,
            provenance,
        )
        .expect("writing the policy");
        eprintln!("policy written to {path}");
    }
    let rows = evaluate_generalist(&trainer.nets.policy, &setup, &eval_cases(&setup), eval_n, 7);
    println!("map,team,held_out_team,held_out_map,episodes,capture");
    for r in rows {
        println!(
            "{},{},{},{},{},{:.3}",
            r.map,
            r.team,
            r.held_out_team,
            r.held_out_map,
            r.episodes,
            r.rate()
        );
    }
}

/// Debugging knobs: GENERALIST_MAPS=k keeps the first k training maps (the two bundled
/// ones first, then their orientations, then the generated ones), GENERALIST_TEAMS=k
/// the first k training compositions, GENERALIST_TEAM=a+b one composition,
/// GENERALIST_DEMOS=n episodes of demonstrations, GENERALIST_ENTROPY=x the entropy
/// coefficient; GENERALIST_FAULTS=p draws a fault in a p share of the training
/// episodes (6 degraded copies per robot type, struck within the first 30 s);
/// GENERALIST_BLIND=1 zeroes the actor's own absolute position.
fn apply_knobs(setup: &mut GeneralistSetup) {
    let knob = |k: &str| std::env::var(k).ok().map(|v| v.parse::<usize>().expect(k));
    if let Some(k) = knob("GENERALIST_MAPS") {
        setup.train.maps.truncate(k);
    }
    if let Some(k) = knob("GENERALIST_TEAMS") {
        setup.train.teams.truncate(k);
    }
    if let Ok(name) = std::env::var("GENERALIST_TEAM") {
        let db = &setup.db;
        setup.train.teams = vec![name
            .split('+')
            .map(|t| db.robot_by_name(t).expect(t))
            .collect()];
    }
    if let Some(n) = knob("GENERALIST_DEMOS") {
        setup.cfg.learn.demo_episodes = n as u64;
    }
    if std::env::var("GENERALIST_BLIND").is_ok_and(|v| v == "1") {
        setup.cfg.blind_position = true;
    }
    if let Ok(e) = std::env::var("GENERALIST_ENTROPY") {
        setup.cfg.ppo.entropy = e.parse().expect("GENERALIST_ENTROPY");
    }
}

/// A training map's family: the bundled map it was turned from, or `generated`.
fn family(name: &str) -> &str {
    if name.starts_with("generated-") {
        "generated"
    } else {
        name.split('@').next().unwrap_or(name)
    }
}

/// Train for `episodes`, printing the training captures per map family, the reward per
/// robot, the log-std and the losses every 25 updates.
fn train(setup: &GeneralistSetup, episodes: u64, seed: u64) -> GeneralTrainer {
    let mut trainer = GeneralTrainer::new(setup.train.clone(), setup.cfg.clone(), seed);
    let mut families: Vec<&str> = Vec::new();
    let of: Vec<usize> = setup
        .train
        .maps
        .iter()
        .map(|m| {
            let f = family(&m.0);
            families.iter().position(|x| *x == f).unwrap_or_else(|| {
                families.push(f);
                families.len() - 1
            })
        })
        .collect();
    let (start, mut window) = (Instant::now(), vec![(0u64, 0u64); families.len()]);
    let mut reward = (0.0f64, 0u64);
    while trainer.episodes < episodes {
        for e in trainer.iteration(episodes) {
            let w = &mut window[of[e.task.map]];
            w.0 += 1;
            w.1 += u64::from(e.record.status == Status::Captured);
            reward.0 += e.record.police_reward / e.task.team.len() as f64;
            reward.1 += 1;
        }
        if trainer.updates.is_multiple_of(25) || trainer.episodes >= episodes {
            let rates: Vec<String> = window
                .iter()
                .zip(&families)
                .map(|((n, c), f)| format!("{f} {:.0}%", 100.0 * *c as f64 / (*n).max(1) as f64))
                .collect();
            eprintln!(
                "{:>6} episodes {:>7.1} s  training captures: {}; reward per robot {:.2}, log-std {:?}, losses {:.3?}",
                trainer.episodes,
                start.elapsed().as_secs_f64(),
                rates.join(", "),
                reward.0 / reward.1.max(1) as f64,
                trainer.nets.policy.log_std,
                trainer.last_loss
            );
            reward = (0.0, 0);
            window.iter_mut().for_each(|w| *w = (0, 0));
        }
        if let Some(d) = &trainer.diverged {
            panic!("diverged: {d}");
        }
    }
    trainer
}

/// Every map with the held-out compositions and every sixth training one.
fn eval_cases(setup: &GeneralistSetup) -> Vec<Task> {
    let mut cases = Vec::new();
    for map in 0..setup.all_maps.maps.len() {
        for team in setup
            .split
            .held_out
            .iter()
            .chain(setup.split.train.iter().step_by(6))
        {
            cases.push(Task {
                map,
                team: team.clone(),
            });
        }
    }
    cases
}

/// The checkout's commit (`git rev-parse HEAD`), or `unknown`.
fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or("unknown".into(), |o| {
            String::from_utf8_lossy(&o.stdout).trim().to_string()
        })
}
