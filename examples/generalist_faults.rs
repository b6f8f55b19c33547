//! Faults during an episode: a saved generalist, the scripted interceptor and (given)
//! fault-blind specialists, each on the same evaluation episodes with and without a
//! fault that strikes mid-episode. CSV on stdout.
//!
//! `cargo run --release --example generalist_faults -- POLICY EPISODES SEED TEAM FAULT[,FAULT..] [MAP=RUN_DIR ...]`
//! e.g. `... gen.safetensors 500 3 firefly+iris+iris firefly.v_max=0.5@5s,firefly.obs_radius=0@5s risman_plaza=/runs/p`
//! (each fault on its own; TEAM as robot types; every map of the generalist's setup).

use mixrl::db::Fault;
use mixrl::experiment::{fault_study, generalist_setup, FaultCase, FaultOutcome};
use mixrl::rl::general::{load_policy, Head, Task};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 6 {
        return Err(
            "usage: generalist_faults POLICY EPISODES SEED TEAM FAULT[,FAULT..] [MAP=RUN_DIR ...]"
                .into(),
        );
    }
    let (episodes, seed): (u64, u64) = (args[2].parse()?, args[3].parse()?);
    let mut setup = generalist_setup(None, Head::Concat)?;
    let file = load_policy(std::path::Path::new(&args[1]), &setup.db)?;
    setup.cfg = file.info.config();
    let db = &setup.db;
    let mut team = args[4]
        .split('+')
        .map(|n| db.robot_by_name(n).ok_or(format!("no robot type '{n}'")))
        .collect::<Result<Vec<_>, _>>()?;
    team.sort_by_key(|t| t.index());
    let faults = args[5]
        .split(',')
        .map(|f| Fault::parse(f, db))
        .collect::<Result<Vec<_>, _>>()?;
    let runs: Vec<(String, std::path::PathBuf)> = args[6..]
        .iter()
        .filter_map(|a| a.split_once('=').map(|(m, d)| (m.to_string(), d.into())))
        .collect();
    let mut cases = Vec::new();
    for (map, (name, _)) in setup.all_maps.maps.iter().enumerate() {
        for f in &faults {
            cases.push(FaultCase {
                task: Task {
                    map,
                    team: team.clone(),
                },
                faults: vec![f.clone()],
                specialist: runs.iter().find(|r| r.0 == *name).map(|r| r.1.clone()),
            });
        }
    }
    let rows = fault_study(&file.policy, &setup, &cases, episodes, seed)?;
    println!("map,team,fault,episodes,police,captures_without,captures_with,struck_share_without,struck_share_with");
    let share = |x: f64| {
        if x.is_finite() {
            format!("{x:.3}")
        } else {
            String::new()
        }
    };
    for r in &rows {
        let mut who: Vec<(&str, [FaultOutcome; 2])> =
            vec![("generalist", r.generalist), ("interceptor", r.interceptor)];
        if let Some((_, s)) = &r.specialist {
            who.push(("specialist", *s));
        }
        for (name, [a, b]) in who {
            println!(
                "{},{},{},{},{name},{},{},{},{}",
                r.map,
                r.team,
                r.faults,
                r.episodes,
                a.captures,
                b.captures,
                share(a.struck_share),
                share(b.struck_share)
            );
        }
    }
    Ok(())
}
