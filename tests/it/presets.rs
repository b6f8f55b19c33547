//! Presets: `--preset paper` gives the runs of the binary before presets existed, value
//! for value (goldens made by that binary, commit 1fb8c36, on the bundled plaza; remade
//! 2026-12-18 with gemm's AVX2 kernels everywhere, see tests/golden/commands/README.md),
//! and every preset round-trips through `config.toml`.

use std::path::{Path, PathBuf};

use crate::util::{csv_rows, data_dir, mixrl, stderr, stdout};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/paper_preset")
}

/// Every row of the CSV `text`: its fields of the columns `names`, by name.
fn columns(text: &str, names: &[&str]) -> Vec<Vec<String>> {
    csv_rows(text)
        .iter()
        .map(|r| names.iter().map(|&n| r[n].clone()).collect())
        .collect()
}

fn train(out: &Path, extra: &[&str]) {
    let cfg = golden().join("tiny.toml");
    let data = data_dir();
    let mut args = vec![
        "train",
        "--data-dir",
        data.to_str().unwrap(),
        "--map",
        "risman_plaza",
        "--episodes",
        "40",
        "--threads",
        "1",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = mixrl(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn check(out: &Path, name: &str) {
    for (file, cols) in [("episodes", 10), ("progress", 7)] {
        let want = std::fs::read_to_string(golden().join(format!("{name}_{file}.csv"))).unwrap();
        let got = std::fs::read_to_string(out.join(format!("{file}.csv"))).unwrap();
        // Every column of the golden file, compared by name.
        let want_rows = csv_rows(&want);
        let names: Vec<&str> = want_rows[0].keys().map(String::as_str).collect();
        assert_eq!(names.len(), cols, "{name}_{file}.csv: {names:?}");
        assert_eq!(
            columns(&got, &names),
            columns(&want, &names),
            "{name}: {file}.csv differs from the pre-preset binary's"
        );
    }
}

#[test]
fn the_paper_preset_reproduces_the_runs_made_before_presets() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    train(&a, &["--seed", "3", "--preset", "paper"]);
    check(&a, "learned");
    let b = dir.path().join("b");
    train(
        &b,
        &[
            "--seed",
            "4",
            "--preset",
            "paper",
            "--proficiency",
            "off",
            "--prior",
            "optimizer",
            "--criminal",
            "scripted",
        ],
    );
    check(&b, "prior");
    let eps = std::fs::read_to_string(a.join("episodes.csv")).unwrap();
    assert!(eps.lines().next().unwrap().ends_with(",phase"));
    assert!(eps.lines().skip(1).all(|l| l.ends_with(",main")));
    // Both opponents: the learned-criminal run against the scripted one; the run trained
    // against the scripted criminal has no co-trained one to face.
    let (ra, rb) = (a.to_str().unwrap(), b.to_str().unwrap());
    let o = mixrl(&[
        "eval",
        "--run",
        ra,
        "--episodes",
        "4",
        "--opponent",
        "scripted",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("(against the scripted criminal, not the co-trained one)"));
    let own = mixrl(&["eval", "--run", ra, "--episodes", "4"]);
    assert!(!stdout(&own).contains("against the scripted criminal"));
    let o = mixrl(&[
        "compare",
        "--run",
        ra,
        "--episodes",
        "4",
        "--opponent",
        "scripted",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("against the scripted criminal"),
        "{}",
        stdout(&o)
    );
    let o = mixrl(&[
        "eval",
        "--run",
        rb,
        "--episodes",
        "4",
        "--opponent",
        "trained",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--opponent learned: ") && stderr(&o).contains("no co-trained one"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn presets_round_trip_through_config_toml_and_a_file_overrides_them() {
    let dir = tempfile::tempdir().unwrap();
    let over = dir.path().join("over.toml");
    std::fs::write(
        &over,
        "[maddpg]\nbatch_size = 32\nwarmup = 64\nhidden = 16\nbuffer_size = 10000\n\
         [learn]\ndemo_episodes = 2\n[sim]\nmax_steps = 100\nbeta = 0.02\n",
    )
    .unwrap();
    let t = dir.path().join("t");
    let data = data_dir();
    let o = mixrl(&[
        "train",
        "--data-dir",
        data.to_str().unwrap(),
        "--episodes",
        "3",
        "--preset",
        "matd3",
        "--config",
        over.to_str().unwrap(),
        "--out",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg: toml::Table = std::fs::read_to_string(t.join("config.toml"))
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(cfg["run"]["preset"].as_str(), Some("matd3"));
    // The preset's values, except where the file overrides them (old key names too).
    assert_eq!(cfg["maddpg"]["gamma"].as_float(), Some(0.99));
    assert_eq!(cfg["maddpg"]["batch_size"].as_integer(), Some(32));
    assert_eq!(cfg["learn"]["position"].as_str(), Some("potential"));
    assert_eq!(cfg["maddpg"]["algorithm"].as_str(), Some("matd3"));
    assert_eq!(cfg["learn"]["action"].as_str(), Some("velocity"));
    assert_eq!(cfg["learn"]["demo_episodes"].as_integer(), Some(2));
    assert_eq!(cfg["sim"]["position_beta"].as_float(), Some(0.02));
    // The phases as configured: 2 demonstration episodes, then the scripted-criminal phase.
    let eps = std::fs::read_to_string(t.join("episodes.csv")).unwrap();
    let phases: Vec<String> = csv_rows(&eps).iter().map(|r| r["phase"].clone()).collect();
    assert_eq!(phases, ["demo", "demo", "scripted"]);
    // The written config.toml rebuilds the same run: resuming the finished run is a no-op.
    let o = mixrl(&["train", "--resume", t.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn config_prints_every_training_key_of_a_preset_and_the_file_rebuilds_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = mixrl(&["config", "--preset", "tuned"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed = dir.path().join("tuned.toml");
    std::fs::write(&printed, stdout(&o)).unwrap();
    let data = data_dir();
    let run = |name: &str, extra: &[&str]| -> toml::Table {
        let out = dir.path().join(name);
        let mut args = vec![
            "train",
            "--data-dir",
            data.to_str().unwrap(),
            "--episodes",
            "1",
            "--stop-after",
            "0",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = mixrl(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out.join("config.toml"))
            .unwrap()
            .parse()
            .unwrap()
    };
    let from_file = run(
        "file",
        &["--preset", "paper", "--config", printed.to_str().unwrap()],
    );
    let preset = run("preset", &["--preset", "tuned"]);
    // `tuned` is MAPPO's values now (its [ppo] printed too).
    assert_eq!(preset["maddpg"]["algorithm"].as_str(), Some("mappo"));
    for section in ["maddpg", "learn", "ppo"] {
        assert_eq!(from_file[section], preset[section], "[{section}]");
    }
    let (mut a, mut b) = (
        from_file["sim"].as_table().unwrap().clone(),
        preset["sim"].as_table().unwrap().clone(),
    );
    // The printed file sets max_steps (2000); the preset alone follows the map.
    assert_eq!(a.remove("max_steps").unwrap().as_integer(), Some(2000));
    b.remove("max_steps");
    assert_eq!(a, b);
}
