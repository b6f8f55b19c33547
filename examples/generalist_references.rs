//! A saved generalist beside the scripted interceptor and single-team specialists, on
//! the same evaluation episodes (scripted criminal, deterministic actions): every map
//! with every composition, the specialists matched by map and composition. CSV on
//! stdout; the ratios on stderr.
//!
//! `cargo run --release --example generalist_references -- POLICY EPISODES SEED [RUN_DIR ...]`
//! (specialists: `mixrl train --preset mappo --criminal scripted --map M --fleet F --team IDS`).
//! REFERENCES_DATA=DIR reads that data directory; REFERENCES_TEAMS=a+b,c+d evaluates
//! those compositions instead of the held-out ones (REFERENCES_ALL=1: and the training
//! ones).

use mixrl::experiment::{generalist_references, generalist_setup, summarize_references};
use mixrl::rl::general::{load_policy, Head, Task};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: generalist_references POLICY EPISODES SEED [RUN_DIR ...]".into());
    }
    let (episodes, seed): (u64, u64) = (args[2].parse()?, args[3].parse()?);
    let data = std::env::var("REFERENCES_DATA")
        .ok()
        .map(std::path::PathBuf::from);
    let mut setup = generalist_setup(data.as_deref(), Head::Concat)?;
    let file = load_policy(std::path::Path::new(&args[1]), &setup.db)?;
    setup.cfg = file.info.config();
    let runs: Vec<std::path::PathBuf> = args[4..].iter().map(Into::into).collect();
    // The held-out compositions on every map; with REFERENCES_ALL=1 the training ones too.
    let all = std::env::var("REFERENCES_ALL").is_ok_and(|v| v == "1");
    // With REFERENCES_TEAMS=a+b,c+d+e those compositions instead (a robot type added to
    // the data files, with REFERENCES_DATA=DIR).
    let train: &[Vec<_>] = if all { &setup.split.train } else { &[] };
    let mut teams: Vec<Vec<_>> = setup.split.held_out.iter().chain(train).cloned().collect();
    if let Ok(list) = std::env::var("REFERENCES_TEAMS") {
        teams = list
            .split(',')
            .map(|c| {
                let mut t: Vec<_> = c.split('+').map(|n| setup.db.robot_by_name(n)).collect();
                t.sort_by_key(|r| r.map(|r| r.index()));
                t.into_iter()
                    .collect::<Option<Vec<_>>>()
                    .ok_or(c.to_string())
            })
            .collect::<Result<_, _>>()?;
    }
    let cases: Vec<Task> = (0..setup.all_maps.maps.len())
        .flat_map(|map| {
            teams.iter().map(move |team| Task {
                map,
                team: team.clone(),
            })
        })
        .collect();
    let rows = generalist_references(&file.policy, &setup, &cases, &runs, episodes, seed)?;
    println!("map,team,held_out_team,held_out_map,episodes,generalist,interceptor,specialist,specialist_run");
    for r in &rows {
        let (run, spec) = r
            .specialist
            .as_ref()
            .map_or((String::new(), String::new()), |s| {
                (s.0.display().to_string(), s.1.to_string())
            });
        println!(
            "{},{},{},{},{},{},{},{},{}",
            r.map,
            r.team,
            r.held_out_team,
            r.held_out_map,
            r.episodes,
            r.generalist,
            r.interceptor,
            spec,
            run
        );
    }
    let s = summarize_references(&rows);
    eprintln!(
        "held-out compositions on training maps: generalist / specialists {:?} (worst {:?}); held-out map: {:?}; {} rows where neither captures",
        s.held_out_teams_ratio, s.held_out_teams_worst, s.held_out_map_ratio, s.neither
    );
    Ok(())
}
