//! `mixrl simulate` on the built binary.

use crate::util::{assert_error, mixrl, stderr, stdout};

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
    let mut lines = one.lines();
    assert_eq!(
        lines.next(),
        Some("map,team,robot,robot_type,episodes,success_rate,site_rate,truncated_rate,mean_capture_time_s,capture_share")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        let rates: Vec<f64> = r[5..8].iter().map(|x| x.parse().unwrap()).collect();
        assert!((rates.iter().sum::<f64>() - 1.0).abs() < 1e-5, "{r:?}");
    }
}

#[test]
fn simulate_writes_svg_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("ep.svg");
    let rec = dir.path().join("ep.json");
    let o = mixrl(&[
        "simulate",
        "--map",
        "library",
        "--team",
        "police1,police3",
        "--episodes",
        "2",
        "--svg",
        svg.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>") && s.contains("police3"));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    assert_eq!(r["agents"].as_array().unwrap().len(), 3);
    let steps = r["positions"].as_array().unwrap();
    assert!(steps.len() > 1);
    assert!(steps.iter().all(|s| s.as_array().unwrap().len() == 3));
    assert!(["captured", "site_reached", "truncated"].contains(&r["outcome"].as_str().unwrap()));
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
