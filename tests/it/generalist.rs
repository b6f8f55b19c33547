//! `mixrl eval --policy`: a generalist policy file run by a team it never saw.

use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout};
use mixrl::experiment::generalist_setup;
use mixrl::rl::general::{save_policy, GeneralTrainer, Head};

/// An untrained generalist (its initial networks), written as a policy file.
fn policy_file(dir: &std::path::Path) -> std::path::PathBuf {
    let setup = generalist_setup(None, Head::Concat).unwrap();
    let t = GeneralTrainer::new(setup.train.clone(), setup.cfg.clone(), 3);
    let path = dir.join("g.safetensors");
    let sim = setup.train.maps[0].1.config.clone();
    save_policy(
        &path,
        &t.nets.policy,
        &setup.cfg,
        &sim,
        &setup.db,
        Default::default(),
    )
    .unwrap();
    path
}

#[test]
fn eval_runs_a_policy_file_on_any_team_and_map() {
    let tmp = tempfile::tempdir().unwrap();
    let p = policy_file(tmp.path());
    let p = p.to_str().unwrap();
    let args = [
        "eval",
        "--policy",
        p,
        "--map",
        "library",
        "--team",
        "police3,police1",
    ];
    let o = mixrl(&[&args[..], &["--episodes", "4", "--format", "csv"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = csv_rows(&stdout(&o));
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(
        (r["map"].as_str(), r["team"].as_str()),
        ("library", "police3+police1")
    );
    assert_eq!(
        (r["types"].as_str(), r["episodes"].as_str()),
        ("husky+firefly", "4")
    );
    let captures: u64 = r["captures"].parse().unwrap();
    let rate: f64 = r["success_rate"].parse().unwrap();
    assert_eq!(rate, captures as f64 / 4.0);
    // The table says the same; the same seed gives the same episodes.
    let t = mixrl(&[&args[..], &["--episodes", "4"]].concat());
    assert!(
        stdout(&t).contains(&format!("{captures} of 4")),
        "{}",
        stdout(&t)
    );
    // What is refused, on one line.
    let bad = |extra: &[&str], needles: &[&str]| {
        assert_error(&mixrl(&[&args[..], extra].concat()), needles)
    };
    bad(&["--team", "police9"], &["police9"]);
    bad(&["--opponent", "scripted"], &["--opponent", "--policy"]);
    let o = mixrl(&[
        "eval",
        "--policy",
        "/nonexistent.safetensors",
        "--episodes",
        "2",
    ]);
    assert_error(&o, &["/nonexistent.safetensors"]);
    let o = mixrl(&[
        "eval",
        "--run",
        tmp.path().to_str().unwrap(),
        "--map",
        "library",
    ]);
    assert_error(&o, &["--map", "go with --policy"]);
}
