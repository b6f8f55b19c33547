//! What this session's attack on the built binary found (issue 26), each now refused:
//! a `{}` in a sweep directory rerouting the shell line, a planted `checkpoints` link,
//! both config copies edited alike, a row appended to a finished run, an unbounded
//! `--top`, a run and its copy counted as two seeds, a manifest with one run directory
//! twice, and options a command would have ignored.

use std::path::Path;

use crate::util::{assert_error, mixrl, stderr, tiny_run};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The shell line appends the index (no `xargs -I{}`), so a `{}` in the sweep's
/// directory stays part of its path; `--cpus` past 1,024 is refused.
#[test]
fn a_brace_pair_in_the_sweep_directory_runs_that_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let braces = tmp.path().join("sw{}");
    let plan = |out: &Path, first: &str| {
        let args = [
            "sweep",
            "plan",
            "--conditions",
            "maddpg",
            "--seeds",
            "1",
            "--first-seed",
            first,
            "--episodes",
            "2",
            "--eval-episodes",
            "1",
            "--out",
            s(out),
        ];
        assert_eq!(mixrl(&args).status.code(), Some(0));
    };
    plan(&braces, "1");
    plan(&tmp.path().join("sw0"), "7");
    let manifest = braces.join("manifest.csv");
    let o = mixrl(&["sweep", "emit", "shell", "--manifest", s(&manifest)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let line = String::from_utf8(o.stdout).unwrap();
    let run = std::process::Command::new("bash")
        .arg("-c")
        .arg(&line)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        braces.join("runs/maddpg-s1/result.csv").exists(),
        "the braces sweep ran"
    );
    assert!(
        !tmp.path().join("sw0/runs/maddpg-s7/config.toml").exists(),
        "sw0 did not"
    );
    let cpus = mixrl(&[
        "sweep",
        "emit",
        "shell",
        "--manifest",
        s(&manifest),
        "--cpus",
        "18446744073709551615",
    ]);
    assert_error(&cpus, &["--cpus", "more than the limit 1024"]);
}

/// A planted `checkpoints` link in a new run's directory is refused before anything is
/// written, and the directory behind it keeps its files.
#[test]
fn a_new_run_never_writes_through_a_planted_checkpoints_link() {
    let tmp = tempfile::tempdir().unwrap();
    let victim = tmp.path().join("victim");
    std::fs::create_dir_all(victim.join("ep00000001")).unwrap();
    std::fs::write(victim.join("ep00000001/data.txt"), "precious").unwrap();
    std::fs::write(victim.join("latest"), "user latest").unwrap();
    let run = tmp.path().join("r");
    std::fs::create_dir(&run).unwrap();
    std::os::unix::fs::symlink(&victim, run.join("checkpoints")).unwrap();
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--episodes",
        "2",
        "--out",
        s(&run),
    ]);
    assert_error(&o, &["checkpoints", "symbolic link"]);
    assert_eq!(
        std::fs::read_to_string(victim.join("ep00000001/data.txt")).unwrap(),
        "precious"
    );
    assert_eq!(
        std::fs::read_to_string(victim.join("latest")).unwrap(),
        "user latest"
    );
    assert!(!run.join("lock").exists() && !run.join("episodes.csv").exists());
}

/// Both config copies edited alike (the original's digest is in meta.toml, which
/// `latest` seals) and a row appended after a finished run's last checkpoint are refused
/// by eval and report; a run and its copy are one seed, not two.
#[test]
fn edits_a_checkpoint_cannot_see_and_copies_of_a_run_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    tiny_run(&base, 4, 1, &["--checkpoint-every", "2"]);
    let copy = |name: &str| {
        let d = tmp.path().join(name);
        crate::util::copy_dir(&base, &d);
        d
    };
    let both = copy("both");
    for f in ["config.toml", "checkpoints/config.toml"] {
        let p = both.join(f);
        let t = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, t.replacen("quorum = 2", "quorum = 1", 1)).unwrap();
    }
    let eval = |d: &Path| mixrl(&["eval", "--run", s(d), "--episodes", "2"]);
    assert_error(
        &eval(&both),
        &[
            "checkpoints/config.toml",
            "changed after the checkpoint recorded it",
        ],
    );
    let appended = copy("appended");
    let csv = appended.join("episodes.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let last = text.lines().last().unwrap().to_string();
    std::fs::write(&csv, format!("{text}{last}\n")).unwrap();
    let report = |runs: &[&Path]| {
        let mut args = vec!["report", "--out", s(tmp.path()), "--run"];
        args.extend(runs.iter().map(|r| s(r)));
        mixrl(&args)
    };
    assert_error(
        &report(&[&appended]),
        &["episodes.csv", "rows were added after its last checkpoint"],
    );
    let inside = base.join("report");
    assert_error(
        &mixrl(&["report", "--run", s(&base), "--out", s(&inside)]),
        &["--out", "is inside the run"],
    );
    let twin = copy("twin");
    assert_error(
        &report(&[&base, &twin]),
        &["both condition", "seed 1", "count once"],
    );
    let cmp = mixrl(&["compare", "--run", s(&base), s(&twin), "--episodes", "2"]);
    assert_error(&cmp, &["both condition", "seed 1"]);
    assert_eq!(
        eval(&base).status.code(),
        Some(0),
        "the intact run evaluates"
    );
}

/// A command's output named as one of its own inputs is refused and the input kept; a
/// named pipe as an input is refused at once (opening it waited for a writer for ever);
/// an uncovered area's undefined numbers are empty CSV fields.
#[test]
fn outputs_onto_inputs_and_pipes_as_inputs_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("lib.toml");
    std::fs::copy(crate::util::data_dir().join("maps/library.toml"), &map).unwrap();
    let before = std::fs::read(&map).unwrap();
    let args = ["simulate", "--team", "police1,police2", "--episodes", "1"];
    let o = mixrl(&[&args[..], &["--map", s(&map), "--svg", s(&map)]].concat());
    // Refused when the map is read, before a single episode runs.
    assert_error(&o, &["lib.toml: is one of this command's inputs and is named as its output too; refused before any work"]);
    assert_eq!(std::fs::read(&map).unwrap(), before);
    let m = tiny_sweep(&tmp.path().join("sw"), "1");
    let manifest = std::fs::read(&m).unwrap();
    let o = mixrl(&[
        "sweep",
        "emit",
        "shell",
        "--manifest",
        s(&m),
        "--out",
        s(&m),
    ]);
    assert_error(&o, &["manifest.csv: is one of this command's inputs"]);
    assert_eq!(std::fs::read(&m).unwrap(), manifest);
    let fifo = tmp.path().join("pipe.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    assert_error(
        &mixrl(&["teams", "--map", s(&fifo)]),
        &["pipe.toml: cannot read: a named pipe or socket"],
    );
    let o = mixrl(&[
        "plan",
        "--fleet",
        "paper",
        "--allow-uncovered",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = crate::util::stdout(&o).to_lowercase();
    assert!(!text.contains("inf") && !text.contains("nan"), "{text}");
}

/// A manifest entry whose run directory is not where `sweep plan` put it (another run,
/// a system directory) is refused before anything is created; a result whose episode
/// counts are not the entry's is not collected.
#[test]
fn sweep_entries_stay_in_their_run_directories() {
    let tmp = tempfile::tempdir().unwrap();
    let m = tiny_sweep(&tmp.path().join("sw"), "1");
    let text = std::fs::read_to_string(&m).unwrap();
    let planned = tmp.path().join("sw/runs/maddpg-s1");
    let elsewhere = tmp.path().join("victim");
    let moved = text.replace(s(&planned), s(&elsewhere));
    std::fs::write(&m, moved).unwrap();
    assert_error(
        &mixrl(&["sweep", "run", "--manifest", s(&m), "--index", "0"]),
        &[
            "manifest.csv:2: run_dir",
            "is not this entry's run directory",
        ],
    );
    assert!(!elsewhere.exists());
    std::fs::write(&m, &text).unwrap();
    let o = mixrl(&["sweep", "run", "--manifest", s(&m), "--index", "0"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let res = planned.join("result.csv");
    let good = std::fs::read_to_string(&res).unwrap();
    std::fs::write(&res, good.replace(",maddpg,1,2,1,", ",maddpg,1,5,1,")).unwrap();
    assert_error(
        &mixrl(&["sweep", "collect", "--manifest", s(&m)]),
        &[
            "result.csv:2: train_episodes",
            "the manifest's entry has '2'",
        ],
    );
}

/// Errors stay one line whatever the user typed (control characters escaped, so no
/// name can move the cursor), a missing argument is named, a simulation that can never
/// capture is refused, and a refused `--threads` leaves no run directory behind.
#[test]
fn errors_are_one_line_and_name_what_is_wrong() {
    assert_error(
        &mixrl(&["teams", "--area", "pl\naza\u{1b}[2J"]),
        &["no area 'pl\\naza\\u{1b}[2J'"],
    );
    assert_error(
        &mixrl(&["sweep", "emit", "shell"]),
        &["required arguments were not provided: --manifest <FILE>"],
    );
    assert_error(
        &mixrl(&["simulate", "--team", "police1", "--episodes", "1"]),
        &[
            "--team: 1 police, but a capture needs 2",
            "no capture is possible",
        ],
    );
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let args = [
        "train",
        "--episodes",
        "2",
        "--threads",
        "18446744073709551615",
    ];
    assert_error(
        &mixrl(&[&args[..], &["--out", s(&out)]].concat()),
        &["--threads"],
    );
    assert!(!out.exists(), "nothing created before the refusal");
}

/// A `%` in the sweep's directory would start a Slurm filename pattern on the
/// `#SBATCH --output` line: it is written `%%`, so the logs go where the path says.
#[test]
fn a_percent_in_the_sweep_directory_is_literal_in_the_slurm_script() {
    let tmp = tempfile::tempdir().unwrap();
    let m = tiny_sweep(&tmp.path().join("x%A%a"), "1");
    let script = tmp.path().join("job.sh");
    let o = mixrl(&[
        "sweep",
        "emit",
        "slurm",
        "--manifest",
        s(&m),
        "--out",
        s(&script),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&script).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("#SBATCH --output="))
        .unwrap();
    assert!(
        line.contains("/x%%A%%a/") && line.ends_with("/%A_%a.out"),
        "{line}"
    );
}

/// A finished run whose `checkpoints/latest` was rewritten to `none` (the state of a run
/// before its first checkpoint) used to be trained again from episode 0, its files cut;
/// once a checkpoint was sealed that state cannot be a kill's, so resume refuses and
/// the run's files stay as they were.
#[test]
fn latest_none_beside_sealed_checkpoints_is_refused_not_retrained() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("r");
    tiny_run(&run, 4, 1, &["--checkpoint-every", "2"]);
    let csv = std::fs::read(run.join("episodes.csv")).unwrap();
    std::fs::write(run.join("checkpoints/latest"), "none\n").unwrap();
    assert_error(
        &mixrl(&["train", "--resume", s(&run)]),
        &["checkpoints/latest: reads none, but a checkpoint of this run was sealed"],
    );
    assert_eq!(std::fs::read(run.join("episodes.csv")).unwrap(), csv);
}

/// A planned sweep in `sw` of `seeds` maddpg runs of 2 episodes (1 evaluation episode
/// each): its manifest.
fn tiny_sweep(sw: &Path, seeds: &str) -> std::path::PathBuf {
    let plan = [
        "sweep",
        "plan",
        "--conditions",
        "maddpg",
        "--seeds",
        seeds,
        "--episodes",
        "2",
        "--eval-episodes",
        "1",
        "--out",
        s(sw),
    ];
    assert_eq!(mixrl(&plan).status.code(), Some(0));
    sw.join("manifest.csv")
}

/// An unbounded `--top` and a manifest naming one run directory twice: each one line,
/// exit 2.
#[test]
fn unbounded_and_duplicated_requests_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    assert_error(
        &mixrl(&["teams", "--top", "100000000"]),
        &["--top", "more than the limit 100000"],
    );
    let sw = tmp.path().join("sw");
    let m = tiny_sweep(&sw, "2");
    let text = std::fs::read_to_string(&m).unwrap();
    let twice = text.replace(",maddpg,2,", ",maddpg,1,");
    std::fs::write(&m, twice.replace("maddpg-s2", "maddpg-s1")).unwrap();
    assert_error(
        &mixrl(&["sweep", "collect", "--manifest", s(&m)]),
        &["manifest.csv:3: run_dir", "entry 0's run directory too"],
    );
    // A seed past TOML's integers is the manifest's field, not a --seed option.
    std::fs::write(
        &m,
        text.replace("maddpg,1,", "maddpg,18446744073709551615,"),
    )
    .unwrap();
    assert_error(
        &mixrl(&["sweep", "run", "--manifest", s(&m), "--index", "0"]),
        &["manifest.csv:2: seed", "18446744073709551615 is above"],
    );
}

/// An endless special file as an input is refused before it is read (it used to be
/// read until memory ran out), as a data file and as a checkpoint or policy file: each
/// one line, exit 2.
#[test]
fn endless_input_files_are_refused_after_a_bounded_read() {
    assert_error(
        &mixrl(&["config", "--scenario", "/dev/zero"]),
        &["/dev/zero: cannot read: a device, not a file"],
    );
    assert_error(
        &mixrl(&["teams", "--map", "/dev/urandom"]),
        &["/dev/urandom: cannot read: a device"],
    );
    assert_error(
        &mixrl(&["eval", "--policy", "/dev/zero", "--team", "h1,f1"]),
        &["/dev/zero: cannot read: not a regular file"],
    );
}

/// Every field of every CSV in `dir`, read with the csv crate: (file, column, value).
fn csv_fields(dir: &Path) -> Vec<(String, String, String)> {
    let mut out = Vec::new();
    for f in std::fs::read_dir(dir).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|e| e == "csv") {
            let text = std::fs::read_to_string(&p).unwrap();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            for row in crate::util::csv_rows(&text) {
                for (k, v) in row.iter() {
                    out.push((name.clone(), k.clone(), v.clone()));
                }
            }
        }
    }
    out
}

/// A report of one seed whose learners never acted (every episode a demonstration):
/// the t interval of one seed and the training capture rate are undefined, and every CSV
/// says so with an empty field, never NaN or ±inf.
#[test]
fn undefined_statistics_are_empty_fields_not_nan_or_inf() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("demo.toml");
    std::fs::write(
        &cfg,
        "[learn]\ndemo_episodes = 4\ndemonstrator = \"intercept\"\n",
    )
    .unwrap();
    let run = tmp.path().join("r");
    let o = mixrl(&[
        "train",
        "--preset",
        "mappo",
        "--episodes",
        "4",
        "--training",
        s(&cfg),
        "--out",
        s(&run),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rep = tmp.path().join("rep");
    let o = mixrl(&["report", "--runs", s(&run), "--out", s(&rep)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let fields = csv_fields(&rep);
    assert!(fields.len() > 20, "{fields:?}");
    for (f, k, v) in &fields {
        let low = v.to_ascii_lowercase();
        assert!(
            !low.contains("nan") && !low.contains("inf"),
            "{f}: {k} = {v}"
        );
    }
    let get = |k: &str| {
        let hit = fields.iter().find(|(f, c, _)| f == "curves.csv" && c == k);
        hit.map(|x| x.2.as_str()).unwrap()
    };
    assert!(get("reward_mean").parse::<f64>().is_ok());
    assert_eq!((get("reward_t95_low"), get("success_t95_high")), ("", ""));
}

/// `sweep collect` merges only results that are the entries': a foreign header, NaN,
/// text, a rate past 1, another seed or a second row is refused (file, line, field),
/// and nothing is written.
#[test]
fn sweep_collect_refuses_results_that_are_not_the_entries() {
    let tmp = tempfile::tempdir().unwrap();
    let sw = tmp.path().join("sw");
    let m = tiny_sweep(&sw, "1");
    let o = mixrl(&["sweep", "run", "--manifest", s(&m), "--index", "0"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let res = sw.join("runs/maddpg-s1/result.csv");
    let good = std::fs::read_to_string(&res).unwrap();
    let merged = tmp.path().join("all.csv");
    let collect = ["sweep", "collect", "--manifest", s(&m), "--out", s(&merged)];
    let row = good.lines().nth(1).unwrap().to_string();
    let with = |k: usize, v: &str| {
        let mut rdr = csv::Reader::from_reader(good.as_bytes());
        let head = rdr.headers().unwrap().clone();
        let rec = rdr.records().next().unwrap().unwrap();
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&head).unwrap();
        let fields = rec
            .iter()
            .enumerate()
            .map(|(i, x)| if i == k { v } else { x });
        w.write_record(fields).unwrap();
        String::from_utf8(w.into_inner().unwrap()).unwrap()
    };
    let cases = [
        (
            good.replace("eval_success_rate,", "x,"),
            "result.csv:1",
            "another header",
        ),
        (
            with(5, "NaN"),
            "result.csv:2: eval_success_rate",
            "not a rate",
        ),
        (
            with(6, "abc"),
            "result.csv:2: mean_train_episode_reward",
            "not a finite",
        ),
        (
            with(8, "1.5"),
            "result.csv:2: eval_success_rate_vs_scripted",
            "[0, 1]",
        ),
        (
            with(2, "5"),
            "result.csv:2: seed",
            "the manifest's entry has '1'",
        ),
        (
            format!("{good}{row}\n"),
            "result.csv:3",
            "more than one result row",
        ),
    ];
    for (text, at, what) in cases {
        std::fs::write(&res, &text).unwrap();
        assert_error(&mixrl(&collect), &[at, what]);
        assert!(!merged.exists(), "{text}");
    }
    std::fs::write(&res, &good).unwrap();
    assert_eq!(mixrl(&collect).status.code(), Some(0));
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), good);
}

/// A results.csv whose runs were evaluated on no episode has no rate to report, and a
/// condition name with a comma or quote would break the tables' rows: `report
/// --results` refuses both naming line and field, and writes nothing.
#[test]
fn report_results_refuses_rates_of_no_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("r.csv");
    let head =
        "condition,seed,train_episodes,eval_episodes,eval_success_rate,mean_train_episode_reward\n";
    std::fs::write(&p, format!("{head}a,1,10,5,0.4,2\na,2,10,0,0.5,3\n")).unwrap();
    let out = tmp.path().join("o");
    assert_error(
        &mixrl(&["report", "--results", s(&p), "--out", s(&out)]),
        &["r.csv:3: eval_episodes", "'0' is not a whole number ≥ 1"],
    );
    assert!(!out.exists());
    std::fs::write(&p, format!("{head}\"a,b\",1,10,5,0.4,2\n")).unwrap();
    assert_error(
        &mixrl(&["report", "--results", s(&p), "--out", s(&out)]),
        &["r.csv:2: condition", "\"a,b\" is not a condition name"],
    );
    std::fs::write(&p, format!("{head}a,1,10,5,0.4,2\na,2,10,5,0.5,3\n")).unwrap();
    assert_eq!(
        mixrl(&["report", "--results", s(&p), "--out", s(&out)])
            .status
            .code(),
        Some(0)
    );
}

/// The (arguments, needles) of [`options_a_command_would_ignore_are_refused`] with the
/// run `r`.
fn ignored_option_cases(r: &str) -> Vec<(Vec<&str>, Vec<&str>)> {
    vec![
        (
            vec!["simulate", "--run", r, "--map", "library"],
            vec!["--run", "--map"],
        ),
        (
            vec!["simulate", "--run", r, "--scenario", "x.toml"],
            vec!["--scenario: not with --run"],
        ),
        (
            vec![
                "whatif",
                "teams",
                "--degrade",
                "husky.v_max=0.5",
                "--degrade",
                "husky.v_max=0.7",
            ],
            vec!["--degrade", "scale the same field; give it once"],
        ),
        (
            vec![
                "train",
                "--area",
                "plaza",
                "--episodes",
                "2",
                "--out",
                "never",
            ],
            vec!["--area", "without --prior optimizer it is not used"],
        ),
        (
            vec!["validate-model", "--all-maps", "--map", "library"],
            vec!["--all-maps", "--map"],
        ),
        (
            vec!["compare", "--run", r, "--scripted", "police1,police1"],
            vec!["--scripted", "listed twice"],
        ),
        (
            vec![
                "compare",
                "--run",
                r,
                "--scripted",
                "police1",
                "--opponent",
                "learned",
            ],
            vec!["--scripted", "--opponent"],
        ),
        (
            vec!["calibrate", "--out", "x.csv", "--replace"],
            vec!["--replace", "--out"],
        ),
        (
            vec!["report", "--results", "x.csv", "--bin", "3", "--out", "y"],
            vec!["--bin", "--results"],
        ),
    ]
}

/// Options a command would ignore with the others given: each one line, exit 2, and
/// nothing created.
#[test]
fn options_a_command_would_ignore_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("r");
    tiny_run(&run, 2, 1, &[]);
    let r = s(&run);
    for (args, needles) in ignored_option_cases(r) {
        assert_error(&mixrl(&args), &needles);
    }
    let ext = tmp.path().join("ext");
    assert_error(
        &mixrl(&[
            "train",
            "--episodes",
            "2",
            "--extend-to",
            "8",
            "--out",
            s(&ext),
        ]),
        &["--extend-to", "--resume"],
    );
    assert!(!ext.exists());
}

/// The bundled calibrated table with its first row's ci95 columns swapped (read and
/// written by name through csv), in `dir`.
fn inverted_interval_table(dir: &Path) -> std::path::PathBuf {
    let table =
        std::fs::read_to_string(crate::util::data_dir().join("capabilities/proficiency_table.csv"))
            .unwrap();
    // The first row's ci95 columns swapped, read and written by name through csv.
    let mut rdr = csv::Reader::from_reader(table.as_bytes());
    let header = rdr.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (lo_k, hi_k) = (col("ci95_low"), col("ci95_high"));
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&header).unwrap();
    for (k, rec) in rdr.records().enumerate() {
        let mut cells: Vec<String> = rec.unwrap().iter().map(String::from).collect();
        if k == 0 {
            cells.swap(lo_k, hi_k);
            let (lo, hi): (f64, f64) = (cells[lo_k].parse().unwrap(), cells[hi_k].parse().unwrap());
            assert!(lo > hi, "swapping made the interval empty: {cells:?}");
        }
        w.write_record(&cells).unwrap();
    }
    let bad = dir.join("t.csv");
    std::fs::write(&bad, w.into_inner().unwrap()).unwrap();
    bad
}

/// Inputs that could never give a sound answer: a calibrated row whose interval misses
/// its rate, a quorum larger than the team, `--table` with model v1 (which reads no
/// file), a sweep whose map does not exist (refused at plan time, not on the cluster).
#[test]
fn requests_that_could_never_run_right_are_refused_up_front() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = inverted_interval_table(tmp.path());
    let o = mixrl(&["teams", "--model", "calibrated", "--table", s(&bad)]);
    assert_error(&o, &["t.csv:2: ci95_low", "does not hold the rate"]);
    let cfg = tmp.path().join("q.toml");
    std::fs::write(&cfg, "[sim]\nquorum = 100\n").unwrap();
    let out = tmp.path().join("q");
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--training",
        s(&cfg),
        "--episodes",
        "2",
        "--out",
        s(&out),
    ]);
    assert_error(&o, &["sim.quorum", "no capture is possible"]);
    assert!(!out.exists());
    assert_error(
        &mixrl(&["teams", "--table", s(&bad)]),
        &["--table goes with --model calibrated or fitted"],
    );
    let sw = tmp.path().join("sw");
    let o = mixrl(&[
        "sweep",
        "plan",
        "--map",
        "nonexist",
        "--conditions",
        "maddpg",
        "--seeds",
        "1",
        "--out",
        s(&sw),
    ]);
    assert_error(&o, &["--map: unknown map 'nonexist'"]);
    assert!(!sw.exists(), "no manifest for a sweep that cannot run");
    // The data directory's fitted model named by another spelling is still that file.
    let scratch = crate::util::scratch_data();
    let data = scratch.path().join("data");
    let spelled = format!(
        "{}/capabilities/../capabilities/fitted_model.toml",
        data.display()
    );
    let before = std::fs::read(data.join("capabilities/fitted_model.toml")).unwrap();
    let o = mixrl(&[
        "fit-model",
        "--from-outcomes",
        "docs/validate/outcomes_intercept.csv",
        "--data-dir",
        s(&data),
        "--out",
        &spelled,
    ]);
    assert_error(&o, &["--out", "is the data directory's file", "--replace"]);
    assert_eq!(
        std::fs::read(data.join("capabilities/fitted_model.toml")).unwrap(),
        before
    );
}

/// A replay of another format version, an outcome no episode has, or one agent id twice
/// is refused by `replay`, naming the field (they rendered as a wrong picture).
#[test]
fn a_replay_from_another_format_or_with_a_made_up_outcome_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = crate::util::record_episode(tmp.path());
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    let svg = tmp.path().join("r.svg");
    let replay = |v: &serde_json::Value| {
        std::fs::write(&rec, v.to_string()).unwrap();
        mixrl(&["replay", s(&rec), "--out", s(&svg)])
    };
    assert_eq!(replay(&good).status.code(), Some(0));
    let mut v = good.clone();
    v["version"] = 99.into();
    assert_error(&replay(&v), &["version: 99 is not a replay format"]);
    let mut v = good.clone();
    v["outcome"] = "won".into();
    assert_error(
        &replay(&v),
        &["outcome: 'won' is not captured, site_reached or truncated"],
    );
    let mut v = good.clone();
    let first = v["agents"][0]["id"].clone();
    v["agents"][1]["id"] = first;
    assert_error(&replay(&v), &["agents", "listed twice"]);
    let mut v = good.clone();
    v["positions"][1][0][0] = 1e308.into();
    assert_error(
        &replay(&v),
        &["positions: step 1: [1e308", "off the 100 m × 100 m map"],
    );
    let mut v = good.clone();
    v["cell_size_m"] = 0.25.into();
    assert_error(&replay(&v), &["cell_size_m: 0.25 m, but map"]);
    std::fs::write(&rec, good.to_string()).unwrap();
    let html = tmp.path().join("r.html");
    assert_error(
        &mixrl(&["replay", s(&rec), "--out", s(&html), "--speed", "2"]),
        &["--speed: for the SVG only"],
    );
    assert!(!html.exists());
}
