//! What the fourth attack on the built binary found (issue 26; 2,986 cases, 15
//! findings), each now refused: a sweep planned again over another, a manifest run
//! directory climbing out of its sweep, shaping weights that make rewards NaN, data
//! edited under a run, hard links and symlinks where a run writes, an area entry of
//! three numbers, a replay drawn on another map, planted links found only after the
//! work, ignored options, files left by a refusal, a report into the data directory.

use std::path::Path;

use crate::util::{assert_error, copy_dir, data_dir, mixrl, stderr, tiny_run};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn plan(out: &Path, extra: &[&str]) -> std::process::Output {
    plan_seeds(out, "1", extra)
}

fn plan_seeds(out: &Path, seeds: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        "plan",
        "--out",
        s(out),
        "--seeds",
        seeds,
        "--episodes",
        "2",
        "--eval-episodes",
        "2",
        "--conditions",
        "mixrl",
        "--preset",
        "paper",
    ];
    args.extend_from_slice(extra);
    mixrl(&args)
}

/// F1, F2: a second plan over a sweep is refused, and so is an entry whose run
/// directory holds another entry's run or climbs out of the sweep.
#[test]
fn a_sweep_is_never_taken_for_another() {
    let tmp = tempfile::tempdir().unwrap();
    let sw = tmp.path().join("sw");
    assert_eq!(plan(&sw, &[]).status.code(), Some(0));
    let m = sw.join("manifest.csv");
    let run = ["sweep", "run", "--manifest", s(&m), "--index", "0"];
    assert_eq!(mixrl(&run).status.code(), Some(0));
    let before = std::fs::read(&m).unwrap();
    let o = plan(&sw, &["--map", "library"]);
    assert_error(
        &o,
        &["manifest.csv: already holds another sweep's manifest"],
    );
    assert_eq!(std::fs::read(&m).unwrap(), before);
    // The same plan again is the same manifest: accepted.
    assert_eq!(plan(&sw, &[]).status.code(), Some(0));
    let text = String::from_utf8(before).unwrap();
    std::fs::write(&m, text.replace("risman_plaza", "library")).unwrap();
    assert_error(
        &mixrl(&run),
        &["holds a run whose config.toml is not this entry's"],
    );
    let runs = format!("{}/runs/", sw.display());
    let climbs = format!("{}/runs/../../victim/runs/", sw.display());
    std::fs::write(&m, text.replace(&runs, &climbs)).unwrap();
    assert_error(&mixrl(&run), &["manifest.csv:2: run_dir"]);
    assert!(!tmp.path().join("victim").exists());
}

/// F3, F7, F10: weights that overflow the shaping, an entry of three numbers, and a
/// sweep whose ends differ by many orders of magnitude.
#[test]
fn values_that_overflow_or_do_not_fit_are_refused_or_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let w = tmp.path().join("w.toml");
    std::fs::write(
        &w,
        "[learn]\nobjective = \"potential\"\nown_weight = 1e308\n",
    )
    .unwrap();
    let args = [
        "train",
        "--preset",
        "paper",
        "--episodes",
        "3",
        "--training",
        s(&w),
    ];
    let out = tmp.path().join("r");
    assert_error(
        &mixrl(&[&args[..], &["--out", s(&out)]].concat()),
        &["own_weight", "above the limit"],
    );
    assert!(!out.exists());
    let map = std::fs::read_to_string(data_dir().join("maps/risman_plaza.toml")).unwrap();
    let bad = tmp.path().join("m.toml");
    std::fs::write(&bad, map.replace("entry = [26, 40]", "entry = [26, 40, 2]")).unwrap();
    assert_error(
        &mixrl(&["teams", "--map", s(&bad)]),
        &["areas[0].entry", "3 numbers"],
    );
    let o = mixrl(&[
        "whatif",
        "teams",
        "--sweep",
        "iris.v_max=1e16..1:2",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = crate::util::stdout(&o);
    let last = crate::util::csv_rows(&text).pop().unwrap();
    assert_eq!(last["factor"], "1", "{text}");
}

/// F4: a data file edited under a run is refused by the resume and the evaluation,
/// naming the file; the run's files are kept.
#[test]
fn data_edited_under_a_run_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dd = tmp.path().join("dd");
    copy_dir(&data_dir(), &dd);
    let r = tmp.path().join("R");
    let args = [
        "--data-dir",
        s(&dd),
        "--checkpoint-every",
        "2",
        "--stop-after",
        "2",
    ];
    let o = mixrl(
        &[
            &["train", "--preset", "paper", "--episodes", "4"][..],
            &args,
            &["--out", s(&r)],
        ]
        .concat(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let caps = dd.join("capabilities/capabilities.csv");
    let text = std::fs::read_to_string(&caps).unwrap();
    std::fs::write(
        &caps,
        text.replace("iris,open,7.0,2.0,", "iris,open,2.0,0.5,"),
    )
    .unwrap();
    let before = std::fs::read(r.join("episodes.csv")).unwrap();
    let o = mixrl(&["train", "--resume", s(&r)]);
    assert_error(
        &o,
        &[
            "run.data_sha256",
            "capabilities/capabilities.csv file has changed",
        ],
    );
    assert_eq!(std::fs::read(r.join("episodes.csv")).unwrap(), before);
    assert_error(
        &mixrl(&["eval", "--run", s(&r), "--episodes", "1"]),
        &["capabilities/capabilities.csv file has changed"],
    );
}

/// F5, F6, F9: a hard-linked lock, an output directory given as a link, and a planted
/// `checkpoints/latest` link: refused before anything is written.
#[test]
fn links_where_a_run_writes_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    tiny_run(&r, 4, 1, &["--checkpoint-every", "2", "--stop-after", "2"]);
    let victim = tmp.path().join("victim.txt");
    std::fs::write(&victim, "IMPORTANT\n").unwrap();
    std::fs::remove_file(r.join("lock")).unwrap();
    std::fs::hard_link(&victim, r.join("lock")).unwrap();
    assert_error(
        &mixrl(&["train", "--resume", s(&r)]),
        &["lock", "hard links"],
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "IMPORTANT\n");
    std::fs::remove_file(r.join("lock")).unwrap();
    let latest = r.join("checkpoints/latest");
    let copy = tmp.path().join("latest.copy");
    std::fs::copy(&latest, &copy).unwrap();
    std::fs::remove_file(&latest).unwrap();
    std::os::unix::fs::symlink(&copy, &latest).unwrap();
    let before = std::fs::read(r.join("episodes.csv")).unwrap();
    assert_error(
        &mixrl(&["train", "--resume", s(&r), "--extend-to", "6"]),
        &["checkpoints/latest", "symbolic link"],
    );
    assert_eq!(std::fs::read(r.join("episodes.csv")).unwrap(), before);
    let real = tmp.path().join("v");
    std::fs::create_dir(&real).unwrap();
    let link = tmp.path().join("link");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--episodes",
        "2",
        "--out",
        s(&link),
    ]);
    assert_error(&o, &["--out", "is a symbolic link"]);
    assert_eq!(std::fs::read_dir(&real).unwrap().count(), 0);
}

/// F8, F11, F12: a replay drawn on a map it does not name, `--data-dir` where the run's
/// own is used, and Slurm's options on the shell line.
#[test]
fn options_and_files_that_would_be_ignored_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let json = crate::util::record_episode(tmp.path());
    let text = std::fs::read_to_string(&json).unwrap();
    std::fs::write(
        &json,
        text.replace("maps/risman_plaza.toml", "maps/library.toml"),
    )
    .unwrap();
    let svg = tmp.path().join("x.svg");
    assert_error(
        &mixrl(&["replay", s(&json), "--out", s(&svg)]),
        &[
            "map: 'risman_plaza', but the map loaded for it",
            "is 'library'",
        ],
    );
    assert!(!svg.exists());
    let r = tmp.path().join("R");
    tiny_run(&r, 2, 1, &[]);
    let dd = s(tmp.path());
    let o = mixrl(&["train", "--resume", s(&r), "--data-dir", dd]);
    assert_error(&o, &["--data-dir"]);
    let o = mixrl(&[
        "simulate",
        "--run",
        s(&r),
        "--data-dir",
        dd,
        "--episodes",
        "1",
    ]);
    assert_error(&o, &["--data-dir: not with --run"]);
    let sw = tmp.path().join("sw");
    assert_eq!(plan(&sw, &[]).status.code(), Some(0));
    let m = sw.join("manifest.csv");
    for opt in [["--time", "01:00:00"], ["--partition", "gpu"]] {
        let o = mixrl(&[&["sweep", "emit", "shell", "--manifest", s(&m)][..], &opt].concat());
        assert_error(&o, &["--time and --partition are Slurm's"]);
    }
    for extra in ["--top", "--explain"] {
        let mut args = vec![
            "whatif",
            "teams",
            "--sweep",
            "husky.v_max=0.5..1.0:3",
            extra,
        ];
        if extra == "--top" {
            args.push("3");
        }
        assert_error(&mixrl(&args), &["--explain and --top list teams; --sweep"]);
    }
    let o = mixrl(&[
        "sweep",
        "emit",
        "slurm",
        "--manifest",
        s(&m),
        "--out",
        s(&m),
    ]);
    assert_error(&o, &["manifest.csv: is one of this command's inputs"]);
    assert!(
        !sw.join("logs").exists(),
        "no log directory for a refused script"
    );
}

/// F13, F14, F15: a refused reproduce leaves nothing, a report into the data
/// directory, a condition twice, a results row of no training episodes.
#[test]
fn refusals_leave_nothing_and_reports_stay_out_of_the_data() {
    let tmp = tempfile::tempdir().unwrap();
    let o = tmp.path().join("o");
    let args = ["reproduce", "--quick", "--maps", "nowhere", "--out", s(&o)];
    assert_eq!(mixrl(&args).status.code(), Some(2));
    assert!(!o.exists(), "a refused reproduce leaves no directory");
    let dup = [
        "reproduce",
        "--quick",
        "--conditions",
        "mixrl,mixrl",
        "--out",
        s(&o),
    ];
    assert_error(&mixrl(&dup), &["--conditions: 'mixrl' is listed twice"]);
    let dd = tmp.path().join("dd");
    copy_dir(&data_dir(), &dd);
    let r = tmp.path().join("R");
    tiny_run(&r, 2, 1, &["--data-dir", s(&dd)]);
    let into = dd.join("capabilities");
    let o = mixrl(&["report", "--run", s(&r), "--out", s(&into)]);
    assert_error(&o, &["is inside the data directory"]);
    let results = tmp.path().join("results.csv");
    std::fs::write(
        &results,
        "condition,seed,train_episodes,eval_episodes,eval_success_rate,mean_train_episode_reward\nmixrl,1,0,10,0.5,1.0\n",
    )
    .unwrap();
    let o = mixrl(&[
        "report",
        "--results",
        s(&results),
        "--out",
        s(&tmp.path().join("rep")),
    ]);
    assert_error(&o, &["results.csv:2: train_episodes"]);
}

/// The reruns' findings on sweeps: a run made before data digests (in both config
/// copies) still skips, digests cut from one copy are an edit, a changed data file is
/// named, and entries trained on different data are not merged.
#[test]
fn the_reruns_findings_are_refused_or_accepted_as_they_should() {
    let tmp = tempfile::tempdir().unwrap();
    let dd = tmp.path().join("dd");
    copy_dir(&data_dir(), &dd);
    let sw = tmp.path().join("sw");
    let o = plan_seeds(&sw, "2", &["--data-dir", s(&dd)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m = sw.join("manifest.csv");
    let run = |i: &str| mixrl(&["sweep", "run", "--manifest", s(&m), "--index", i]);
    assert_eq!(run("0").status.code(), Some(0));
    // An entry whose run has no digests (made before they were recorded: in both copies
    // of its config) still skips; digests cut from config.toml alone are an edit.
    let cfg = sw.join("runs/mixrl-s1/config.toml");
    let orig = sw.join("runs/mixrl-s1/checkpoints/config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let cut = text.find("[run.data_sha256]").expect("digests recorded");
    let end = text[cut..].find("\n\n").map_or(text.len(), |k| cut + k + 1);
    let old_style = format!("{}{}", &text[..cut], &text[end..]);
    std::fs::write(&cfg, &old_style).unwrap();
    assert_error(&run("0"), &["checkpoints/config.toml"]);
    std::fs::write(&orig, &old_style).unwrap();
    let o = run("0");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("skipped"), "{}", stderr(&o));
    std::fs::write(&cfg, &text).unwrap();
    std::fs::write(&orig, &text).unwrap();
    let caps = dd.join("capabilities/capabilities.csv");
    let t = std::fs::read_to_string(&caps).unwrap();
    std::fs::write(&caps, t.replace("firefly,open,5.0", "firefly,open,1.0")).unwrap();
    assert_error(
        &run("0"),
        &["capabilities/capabilities.csv file has changed"],
    );
    assert_eq!(run("1").status.code(), Some(0));
    assert_error(
        &mixrl(&["sweep", "collect", "--manifest", s(&m)]),
        &["entries 0 and 1 were trained on different versions of their capabilities/capabilities.csv"],
    );
}

/// The rerun's findings on one run: an extension refused for a hard link changes
/// nothing, `LINK/` and `missing/../LINK` are links, a report path under a directory not
/// made yet is still checked, a directory in place of a run file is not a hard link.
#[test]
fn the_reruns_paths_and_links_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("R");
    tiny_run(&r, 4, 2, &["--checkpoint-every", "2", "--keep-replay"]);
    std::fs::hard_link(r.join("episodes.csv"), tmp.path().join("x")).unwrap();
    let before = std::fs::read(r.join("config.toml")).unwrap();
    let o = mixrl(&["train", "--resume", s(&r), "--extend-to", "8"]);
    assert_error(&o, &["episodes.csv", "hard links"]);
    assert_eq!(std::fs::read(r.join("config.toml")).unwrap(), before);
    let real = tmp.path().join("v");
    std::fs::create_dir(&real).unwrap();
    let link = tmp.path().join("L");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let climb = tmp.path().join("nx/../L");
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--episodes",
        "2",
        "--out",
        s(&climb),
    ]);
    assert_error(&o, &["climbs out of", "does not exist yet"]);
    assert!(!tmp.path().join("nx").exists());
    let slash = format!("{}/", link.display());
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--episodes",
        "2",
        "--out",
        &slash,
    ]);
    assert_error(&o, &["is a symbolic link"]);
    assert_eq!(std::fs::read_dir(&real).unwrap().count(), 0);
    let deep = r.join("checkpoints/a/b");
    let o = mixrl(&["report", "--run", s(&r), "--out", s(&deep)]);
    assert_error(&o, &["is inside the run"]);
    assert!(!r.join("checkpoints/a").exists());
    // A directory in its place is not "hard links" (its link count is its own).
    std::fs::remove_file(r.join("episodes.csv")).unwrap();
    std::fs::create_dir(r.join("episodes.csv")).unwrap();
    let o = mixrl(&["train", "--resume", s(&r)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!stderr(&o).contains("hard links"), "{}", stderr(&o));
}
