//! Generalist runs (`mixrl train --generalist`, a `[tasks]` section) on the built binary,
//! on the tiny yard with tiny networks: the same guarantees as every run (thread count,
//! a cut run and a killed one resumed byte-identical), `tasks.csv`, the policy file the
//! run writes and every `--policy`/`--run` front end on it, and the section's errors.

use std::collections::BTreeSet;
use std::path::Path;

use crate::train::{assert_killed_runs_resume_as, assert_same_files, tiny_data, write, Kills};
use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout};

/// Tiny networks, 4 worlds an iteration, 4 demonstrations; the yard as drawn and turned
/// once, one generated map; teams of 2-3 irises and fireflies, a quarter held out.
const SMALL_TASKS: &str = "[maddpg]\nhidden = 16\n\
    [ppo]\nworlds = 4\nepochs = 2\nminibatches = 2\n\
    [learn]\ndemo_episodes = 4\n\
    [tasks]\nmaps = [\"tiny\"]\norientations = 2\ngenerated_maps = 1\nbundled_weight = 1\n\
    types = [\"iris\", \"firefly\"]\nsizes = [2, 3]\nheld_out_fraction = 0.25\nembed = 8\n";

fn general_args(tmp: &Path, cfg: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let data = tmp.join("data");
    let mut a: Vec<String> = [
        "train",
        "--generalist",
        "--data-dir",
        data.to_str().unwrap(),
        "--training",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn general_ok(tmp: &Path, cfg: &Path, out: &Path, extra: &[&str]) {
    let args = general_args(tmp, cfg, out, extra);
    let o = mixrl(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

const COMMON: [&str; 6] = ["--episodes", "16", "--checkpoint-every", "8", "--seed", "4"];

#[test]
fn a_generalist_run_is_the_same_at_any_thread_count_and_a_cut_one_resumes_byte_identical() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "tasks.toml", SMALL_TASKS);
    let one = tmp.join("one");
    general_ok(
        tmp,
        &cfg,
        &one,
        &[&COMMON[..], &["--threads", "1"]].concat(),
    );
    let two = tmp.join("two");
    general_ok(
        tmp,
        &cfg,
        &two,
        &[&COMMON[..], &["--threads", "2"]].concat(),
    );
    assert_same_files(&one, &two);
    // Cut at 10: the iteration ends at 12, the checkpoint is at 8; the resume redoes 9-12.
    let cut = tmp.join("cut");
    general_ok(
        tmp,
        &cfg,
        &cut,
        &[&COMMON[..], &["--stop-after", "10"]].concat(),
    );
    let tasks = std::fs::read_to_string(cut.join("tasks.csv")).unwrap();
    assert_eq!(tasks.lines().count(), 13, "{tasks}");
    let o = mixrl(&["train", "--resume", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_same_files(&one, &cut);
    check_tasks_csv(&one);
    // One update per iteration of 4 episodes, one row each.
    let progress = csv_rows(&std::fs::read_to_string(one.join("progress.csv")).unwrap());
    assert_eq!(progress.len(), 4, "{progress:?}");
    assert!(
        progress.iter().all(|r| r["agent"] == "police"),
        "{progress:?}"
    );
}

/// Every episode's row in order, on the yard, its turned copy or the generated map, with
/// a team of 2-3 of the two types; 5 of the 7 compositions are trained on (2 held out).
fn check_tasks_csv(run: &Path) {
    let text = std::fs::read_to_string(run.join("tasks.csv")).unwrap();
    let rows = csv_rows(&text);
    assert_eq!(rows.len(), 16);
    let mut teams = BTreeSet::new();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r["episode"], k.to_string());
        assert!(
            ["tiny", "tiny@1", "generated-0000"].contains(&r["map"].as_str()),
            "{}",
            r["map"]
        );
        let members: Vec<&str> = r["team"].split('+').collect();
        assert!((2..=3).contains(&members.len()), "{}", r["team"]);
        assert!(members.iter().all(|m| ["iris", "firefly"].contains(m)));
        teams.insert(r["team"].clone());
    }
    assert!(teams.len() <= 5, "held-out compositions drawn: {teams:?}");
}

#[test]
fn a_generalist_runs_policy_plays_a_team_it_never_saw_through_every_front_end() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "tasks.toml", SMALL_TASKS);
    let run = tmp.join("g");
    general_ok(tmp, &cfg, &run, &COMMON);
    let d = tmp.join("data");
    let team = [
        "--data-dir",
        d.to_str().unwrap(),
        "--map",
        "tiny",
        "--fleet",
        "trio",
        "--team",
        "p1,p2,p3",
        "--episodes",
        "6",
        "--format",
        "csv",
    ];
    let r = run.to_str().unwrap();
    let file = run.join("policy.safetensors");
    let by_run = mixrl(&[&["eval", "--run", r][..], &team].concat());
    assert_eq!(by_run.status.code(), Some(0), "{}", stderr(&by_run));
    let by_dir = mixrl(&[&["eval", "--policy", r][..], &team].concat());
    let by_file = mixrl(&[&["eval", "--policy", file.to_str().unwrap()][..], &team].concat());
    // The same episodes whichever way the policy is named (the name column aside).
    let body = |o: &std::process::Output| {
        csv_rows(&stdout(o))
            .iter()
            .map(|r| {
                (
                    r["types"].clone(),
                    r["captures"].clone(),
                    r["success_rate"].clone(),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(body(&by_run).len(), 1, "{}", stdout(&by_run));
    assert_eq!(body(&by_run)[0].0, "iris+iris+firefly");
    assert_eq!(body(&by_run), body(&by_dir));
    assert_eq!(body(&by_run), body(&by_file));
    let o = mixrl(&[&["simulate", "--policy", r][..], &team[..10]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("(generalist policy)"), "{}", stdout(&o));
    // A single-team command refuses it, naming the way that works.
    let o = mixrl(&["compare", "--run", r, "--episodes", "2"]);
    assert_error(&o, &["a generalist run", "--policy"]);
    check_report(tmp, &run);
}

/// `report` of a generalist run: curves per map family of the learners' episodes (the
/// 4 demonstrations left out), and the last-quarter table by family and team size.
fn check_report(tmp: &Path, run: &Path) {
    let rep = tmp.join("rep");
    let (r, out) = (run.to_str().unwrap(), rep.to_str().unwrap());
    let o = mixrl(&["report", "--run", r, "--out", out, "--bin", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let tasks = csv_rows(&std::fs::read_to_string(run.join("tasks.csv")).unwrap());
    let curves = csv_rows(&std::fs::read_to_string(rep.join("curves.csv")).unwrap());
    let family = |m: &str| match m.strip_prefix("generated-") {
        Some(_) => "generated".to_string(),
        None => m.split('@').next().unwrap().to_string(),
    };
    // One point per learner episode of each family (bin 1).
    for f in ["tiny", "generated"] {
        let want = tasks
            .iter()
            .skip(4)
            .filter(|t| family(&t["map"]) == f)
            .count();
        let got = curves.iter().filter(|c| c["condition"] == f).count();
        assert_eq!(got, want, "{f}");
    }
    assert_eq!(curves.len(), 12);
    let summary = std::fs::read_to_string(rep.join("summary.txt")).unwrap();
    assert!(
        summary.contains("size 2") && summary.contains("tiny"),
        "{summary}"
    );
    assert!(rep.join("learning_curves.svg").exists());
    // Beside a single-team run, in either order: refused.
    let cfg = write(tmp, "single.toml", "[maddpg]\nhidden = 8\n");
    let single = tmp.join("single");
    crate::train::train_ok(tmp, &cfg, &single, &["--episodes", "4"]);
    let s = single.to_str().unwrap();
    for runs in [[s, r], [r, s]] {
        let o = mixrl(&["report", "--run", runs[0], runs[1], "--out", out]);
        assert_error(&o, &["single-team run", "report them apart"]);
    }
}

#[test]
fn a_killed_generalist_run_resumes_byte_identical() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "tasks.toml", SMALL_TASKS);
    let common = ["--episodes", "32", "--checkpoint-every", "4", "--seed", "6"];
    let uncut = tmp.join("uncut");
    let t0 = std::time::Instant::now();
    general_ok(tmp, &cfg, &uncut, &common);
    assert_killed_runs_resume_as(
        &uncut,
        tmp,
        &|killed| general_args(tmp, &cfg, killed, &common),
        Kills {
            kills: 3,
            checkpoints: 7,
            every: 4,
            per_checkpoint: t0.elapsed().div_f64(8.0),
            seed: 0x6E4E,
        },
    );
}

#[test]
fn a_bad_tasks_section_is_refused_with_its_key_and_nothing_is_created() {
    let data = tiny_data();
    let tmp = data.path();
    for (text, needles) in [
        ("[tasks]\nsizes = [3, 9]\n", &["tasks.sizes", "<= 6"][..]),
        ("[tasks]\norientations = 0\n", &["tasks.orientations"][..]),
        (
            "[tasks]\nmaps = [\"tiny\"]\ntypes = [\"owl\"]\n",
            &["tasks.types", "'owl'"][..],
        ),
        (
            "[tasks]\nmaps = [\"nowhere\"]\n",
            &["tasks.maps", "nowhere"][..],
        ),
        (
            "[tasks]\nmaps = [\"tiny\", \"tiny\"]\n",
            &["tasks.maps", "twice"][..],
        ),
        (
            "[tasks]\nmaps = [\"tiny\"]\nsizes = [1, 2]\n",
            &["tasks.sizes", "quorum"][..],
        ),
        (
            "[tasks]\nmaps = [\"tiny\"]\ntypes = [\"criminal_rover\"]\n",
            &["tasks.types", "criminal"][..],
        ),
        (
            "[tasks]\nheads = \"concat\"\n",
            &["tasks.toml", "heads"][..],
        ),
        ("[maddpg]\nalgorithm = \"matd3\"\n", &["tasks", "mappo"][..]),
    ] {
        let cfg = write(tmp, "tasks.toml", text);
        let out = tmp.join("bad");
        let args = general_args(tmp, &cfg, &out, &["--episodes", "8"]);
        let o = mixrl(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_error(&o, needles);
        assert!(!out.exists(), "{text}: a run directory was made");
    }
    // A [tasks] section without --generalist says how to train it.
    let cfg = write(tmp, "tasks.toml", SMALL_TASKS);
    let out = tmp.join("single");
    let o = mixrl(&[
        "train",
        "--data-dir",
        tmp.join("data").to_str().unwrap(),
        "--map",
        "tiny",
        "--fleet",
        "pair",
        "--preset",
        "mappo",
        "--training",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_error(&o, &["[tasks]", "--generalist"]);
}

#[test]
fn a_map_name_with_a_comma_is_quoted_and_a_deleted_policy_file_comes_back_on_resume() {
    let data = tiny_data();
    let tmp = data.path();
    let maps = tmp.join("data/maps");
    let text = std::fs::read_to_string(maps.join("tiny.toml")).unwrap();
    std::fs::write(
        maps.join("odd.toml"),
        text.replace("name = \"tiny\"", "name = \"yard, \\\"b\\\"\""),
    )
    .unwrap();
    let cfg = write(
        tmp,
        "tasks.toml",
        &SMALL_TASKS.replace("maps = [\"tiny\"]", "maps = [\"odd\"]"),
    );
    let run = tmp.join("g");
    general_ok(tmp, &cfg, &run, &COMMON);
    let rows = csv_rows(&std::fs::read_to_string(run.join("tasks.csv")).unwrap());
    assert_eq!(rows.len(), 16);
    assert!(
        rows.iter().any(|r| r["map"] == "yard, \"b\""),
        "{:?}",
        rows[0]
    );
    let before = std::fs::read(run.join("policy.safetensors")).unwrap();
    std::fs::remove_file(run.join("policy.safetensors")).unwrap();
    let d = tmp.join("data");
    let o = mixrl(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--data-dir",
        d.to_str().unwrap(),
        "--map",
        "tiny",
        "--fleet",
        "pair",
    ]);
    assert_error(&o, &["no policy.safetensors", "--resume"]);
    let o = mixrl(&["train", "--resume", run.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(run.join("policy.safetensors")).unwrap(),
        before
    );
}

#[test]
fn a_generalist_run_whose_map_changed_is_refused_on_resume() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "tasks.toml", SMALL_TASKS);
    let run = tmp.join("g");
    general_ok(
        tmp,
        &cfg,
        &run,
        &[&COMMON[..], &["--stop-after", "4"]].concat(),
    );
    let map = tmp.join("data/maps/tiny.toml");
    let text = std::fs::read_to_string(&map).unwrap();
    std::fs::write(&map, text.replace("x = 7\ny = 2", "x = 6\ny = 2")).unwrap();
    let before = std::fs::read(run.join("episodes.csv")).unwrap();
    let o = mixrl(&["train", "--resume", run.to_str().unwrap()]);
    assert_error(&o, &["run.data_sha256", "map:tiny"]);
    assert_eq!(std::fs::read(run.join("episodes.csv")).unwrap(), before);
}
