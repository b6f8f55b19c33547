//! `mixrl simulate` on the built binary.

use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout};

#[test]
fn simulate_csv_is_deterministic_across_thread_counts() {
    let run = |threads: &str| {
        let o = mixrl(&[
            "simulate",
            "--team",
            "police1,police2",
            "--episodes",
            "12",
            "--seed",
            "5",
            "--threads",
            threads,
            "--format",
            "csv",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        stdout(&o)
    };
    let one = run("1");
    assert_eq!(one, run("2"));
    assert_eq!(
        one.lines().next(),
        Some("map,team,robot,robot_type,episodes,success_rate,site_rate,truncated_rate,mean_capture_time_s,capture_share")
    );
    let rows = csv_rows(&one);
    assert_eq!(rows.len(), 2);
    for r in &rows {
        let rates: Vec<f64> = ["success_rate", "site_rate", "truncated_rate"]
            .iter()
            .map(|&c| r[c].parse().unwrap())
            .collect();
        assert!((rates.iter().sum::<f64>() - 1.0).abs() < 1e-5, "{r:?}");
    }
}

#[test]
fn simulate_writes_svg_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("ep.svg");
    let rec = dir.path().join("ep.json");
    // One episode per team: the replay's outcome must be the one the CSV counts. The
    // Huskies lose the plaza to the criminal, the two drones capture it (the scripted
    // baselines of `simulate`, README).
    for (team, outcome) in [
        ("police1,police2", "captured"),
        ("police3,police4", "site_reached"),
    ] {
        let o = mixrl(&[
            "simulate",
            "--team",
            team,
            "--episodes",
            "1",
            "--format",
            "csv",
            "--svg",
            svg.to_str().unwrap(),
            "--record",
            rec.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let out = stdout(&o);
        let row = csv_rows(&out).remove(0);
        let s = std::fs::read_to_string(&svg).unwrap();
        // The last robot id of the --team value given above (not CLI output).
        let last = team.rsplit_once(',').map_or(team, |(_, id)| id);
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>") && s.contains(last));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
        assert_eq!(r["agents"].as_array().unwrap().len(), 3);
        let steps = r["positions"].as_array().unwrap();
        assert!(steps.iter().all(|s| s.as_array().unwrap().len() == 3));
        assert_eq!(r["outcome"].as_str().unwrap(), outcome, "{team}");
        // success_rate, site_rate: the one episode's outcome.
        let (success, site): (f64, f64) = (
            row["success_rate"].parse().unwrap(),
            row["site_rate"].parse().unwrap(),
        );
        assert_eq!(
            (success, site),
            if outcome == "captured" {
                (1.0, 0.0)
            } else {
                (0.0, 1.0)
            }
        );
        if outcome == "captured" {
            // The capture time is the recorded episode's length (one position per dt_s step).
            let t: f64 = row["mean_capture_time_s"].parse().unwrap();
            let dt = r["dt_s"].as_f64().unwrap();
            let frames = steps.len() as f64;
            assert!(
                (t - (frames - 1.0) * dt).abs() <= dt + 1e-9,
                "t {t}, {frames} frames"
            );
        }
    }
}

#[test]
fn simulate_bad_input() {
    assert_error(
        &mixrl(&["simulate", "--team", "police1,police9"]),
        &["--team", "police9"],
    );
    assert_error(
        &mixrl(&["simulate", "--team", "police1,police1"]),
        &["--team", "twice"],
    );
    assert_error(
        &mixrl(&["simulate", "--team", "police1", "--episodes", "0"]),
        &["--episodes"],
    );
    assert_error(
        &mixrl(&["simulate", "--team", "police1", "--map", "nowhere"]),
        &["--map"],
    );
}

#[test]
fn the_grid_dijkstra_gives_the_graph_dijkstras_times_on_every_bundled_map() {
    use mixrl::db::{Cell, DataDir, TerrainGraph};
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let mut compared = 0;
    for name in data.bundled("maps", "toml") {
        let map = data.map(&name, &db).unwrap();
        for r in db.robot_ids() {
            let g = TerrainGraph::new(&map, &db, r);
            for from in [map.sois[0].cell, map.police_spawns[0], Cell { x: 0, y: 0 }] {
                let (a, b) = (g.times_from(from), g.times_from_grid(from));
                for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        x == y || (x - y).abs() <= 1e-9 * x.abs(),
                        "{name} robot {r:?} from {from:?}, cell {i}: {x} vs {y}"
                    );
                }
                compared += a.iter().filter(|t| t.is_finite()).count();
                // Within a limit: the same times up to it, ∞ beyond.
                let limit = 30.0;
                for (x, y) in a.iter().zip(g.times_from_grid_within(from, limit)) {
                    if *x <= limit * (1.0 - 1e-9) {
                        assert!((x - y).abs() <= 1e-9 * x.abs(), "{name}: {x} vs {y} within");
                    } else if *x > limit * (1.0 + 1e-9) {
                        assert!(y.is_infinite(), "{name}: {x} beyond the limit gave {y}");
                    }
                }
            }
        }
    }
    assert!(compared > 100_000, "{compared}");
}
