//! The hostile suite's sweep of numeric options (issue 26): every numeric option of
//! every command, found in the clap definition itself (so a new option is covered the
//! day it is added), given each of nine extreme values on top of a tiny valid
//! invocation, under an address-space limit of 6 GB and a time limit. Whatever the
//! value: exit 0, 1 or 2, never a panic, an abort or a hang.

use std::any::TypeId;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use clap::CommandFactory;

use crate::util::data_dir;

/// The nine extremes of the attack: zero, negative, past i64, u64's end and past it,
/// NaN, infinity, the largest and a subnormal double.
const EXTREMES: [&str; 9] = [
    "0",
    "-1",
    "9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "NaN",
    "inf",
    "1e308",
    "1e-320",
];

/// Every leaf command (its path of subcommand names) with its numeric options' long names.
fn numeric_options() -> Vec<(Vec<String>, Vec<String>)> {
    fn walk(c: &clap::Command, path: Vec<String>, out: &mut Vec<(Vec<String>, Vec<String>)>) {
        if c.get_subcommands().next().is_none() {
            let numeric = [
                TypeId::of::<u64>(),
                TypeId::of::<u32>(),
                TypeId::of::<usize>(),
                TypeId::of::<u16>(),
                TypeId::of::<u8>(),
                TypeId::of::<i64>(),
                TypeId::of::<f64>(),
                TypeId::of::<f32>(),
            ];
            let opts: Vec<String> = c
                .get_arguments()
                .filter(|a| numeric.iter().any(|t| a.get_value_parser().type_id() == *t))
                .map(|a| {
                    a.get_long()
                        .expect("numeric options are long options")
                        .to_string()
                })
                .collect();
            out.push((path, opts));
            return;
        }
        for s in c.get_subcommands() {
            let mut p = path.clone();
            p.push(s.get_name().to_string());
            walk(s, p, out);
        }
    }
    let mut out = Vec::new();
    walk(&mixrl::cli::Cli::command(), Vec::new(), &mut out);
    out
}

/// What the tiny valid invocations read: a finished run, a recording, a sweep manifest
/// and a small outcomes file, made once in `dir`.
#[derive(Default)]
struct Inputs {
    run: String,
    record: String,
    manifest: String,
    outcomes: String,
}

fn inputs(dir: &Path) -> Inputs {
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    crate::util::tiny_run(&dir.join("run"), 4, 1, &[]);
    let ok = |args: &[&str]| {
        let o = crate::util::mixrl(args);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{args:?}: {}",
            crate::util::stderr(&o)
        );
    };
    let rec = p("rec.json");
    ok(&[
        "simulate",
        "--team",
        "police1,police2",
        "--episodes",
        "1",
        "--record",
        &rec,
    ]);
    let sweep = p("sweep");
    let plan = base("sweep plan", &Inputs::default(), &sweep).unwrap();
    ok(&plan.iter().map(String::as_str).collect::<Vec<_>>());
    let text = std::fs::read_to_string(data_dir().join("../docs/validate/outcomes_intercept.csv"))
        .unwrap();
    let mut lines = text.lines();
    let mut small = format!("{}\n", lines.next().unwrap());
    for l in lines.filter(|l| l.contains('+')).step_by(10) {
        small.push_str(&format!("{l}\n"));
    }
    std::fs::write(dir.join("outcomes.csv"), small).unwrap();
    Inputs {
        run: p("run"),
        record: rec,
        manifest: format!("{sweep}/manifest.csv"),
        outcomes: p("outcomes.csv"),
    }
}

/// A tiny valid invocation of `command` writing under `out` (`None`: a command with no
/// numeric option, not swept).
fn base(command: &str, i: &Inputs, out: &str) -> Option<Vec<String>> {
    let v: Vec<&str> = match command {
        "teams" => vec!["teams"],
        "plan" => vec!["plan"],
        "whatif teams" => vec!["whatif", "teams", "--degrade", "iris.v_max=0.5"],
        "whatif plan" => vec!["whatif", "plan", "--degrade", "iris.v_max=0.5"],
        "simulate" => vec!["simulate", "--team", "police1,police2", "--episodes", "2"],
        "train" => vec![
            "train",
            "--preset",
            "paper",
            "--episodes",
            "2",
            "--out",
            out,
        ],
        "eval" => vec!["eval", "--run", &i.run, "--episodes", "2"],
        "compare" => vec!["compare", "--run", &i.run, "--episodes", "2"],
        "reproduce" => vec![
            "reproduce",
            "--quick",
            "--map",
            "risman_plaza",
            "--conditions",
            "maddpg",
            "--seeds",
            "1",
            "--episodes",
            "2",
            "--eval-episodes",
            "1",
            "--out",
            out,
        ],
        "report" => vec!["report", "--run", &i.run, "--out", out],
        "replay" => vec!["replay", &i.record, "--out", out],
        "sweep plan" => vec![
            "sweep",
            "plan",
            "--conditions",
            "maddpg",
            "--seeds",
            "1",
            "--episodes",
            "2",
            "--eval-episodes",
            "1",
            "--out",
            out,
        ],
        "sweep run" => vec!["sweep", "run", "--manifest", &i.manifest, "--index", "0"],
        "sweep emit" => vec!["sweep", "emit", "shell", "--manifest", &i.manifest],
        _ => return model_base(command, i, out),
    };
    Some(v.into_iter().map(String::from).collect())
}

/// [`base`] of the model commands (calibrate, validate-model, validate-plan, fit-model).
fn model_base(command: &str, i: &Inputs, out: &str) -> Option<Vec<String>> {
    let v: Vec<&str> = match command {
        "calibrate" => vec![
            "calibrate",
            "--size",
            "2..2",
            "--episodes",
            "1",
            "--out",
            out,
        ],
        "validate-model" => vec![
            "validate-model",
            "--size",
            "2..2",
            "--episodes",
            "2",
            "--resamples",
            "10",
        ],
        "validate-plan" => vec![
            "validate-plan",
            "--maps",
            "library",
            "--plan-maps",
            "none",
            "--size",
            "2",
            "--episodes",
            "2",
        ],
        "fit-model" => vec!["fit-model", "--from-outcomes", &i.outcomes, "--out", out],
        _ => return None,
    };
    Some(v.into_iter().map(String::from).collect())
}

/// `args` with `--opt value`: the base's own value replaced, else the option added.
fn with_value(mut args: Vec<String>, opt: &str, value: &str) -> Vec<String> {
    let flag = format!("--{opt}");
    match args.iter().position(|a| *a == flag) {
        Some(k) => args[k + 1] = value.to_string(),
        None => args.extend([flag, value.to_string()]),
    }
    args
}

/// What went wrong with one case, if anything: an exit outside 0..=2 (a signal: abort,
/// out of memory), a panic, or no end within `limit`.
fn run_case(args: &[String], limit: Duration) -> Option<String> {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 6000000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_mixrl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("MIXRL_DATA_DIR")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Some(format!("still running after {limit:?}"));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    match o.status.code() {
        Some(0..=2) if !err.contains("panicked") => None,
        code => Some(format!(
            "exit {code:?}: {}",
            err.lines().take(3).collect::<Vec<_>>().join(" | ")
        )),
    }
}

/// A case's output path under `dir` (an SVG for `replay`, which names its format so).
fn out_path(dir: &Path, command: &str, case: &str) -> PathBuf {
    let out = dir.join(format!("out-{}-{case}", command.replace(' ', "-")));
    if command == "replay" {
        out.with_extension("svg")
    } else {
        out
    }
}

/// The tiny invocation of `command` is itself valid (exit 0 or 1), so that each case
/// tests its one extreme value and not a broken base.
fn base_succeeds(command: &str, i: &Inputs, dir: &Path) {
    let out = out_path(dir, command, "base");
    let args = base(command, i, out.to_str().unwrap()).unwrap();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = crate::util::mixrl(&args);
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "{args:?}: {}",
        crate::util::stderr(&o)
    );
}

/// Every numeric option of every command with each of the nine extremes: exit 0, 1 or 2,
/// no panic, no abort, within 120 s and 6 GB of address space. (A value a command
/// accepts runs its tiny job: `--seed 0` trains two episodes.)
#[test]
fn every_numeric_option_of_every_command_takes_the_nine_extremes() {
    let tmp = tempfile::tempdir().unwrap();
    let i = inputs(tmp.path());
    let mut cases: Vec<Vec<String>> = Vec::new();
    for (path, opts) in numeric_options() {
        let command = path.join(" ");
        if opts.is_empty() {
            continue;
        }
        base_succeeds(&command, &i, tmp.path());
        for opt in &opts {
            for (k, v) in EXTREMES.iter().enumerate() {
                let out = out_path(tmp.path(), &command, &format!("{opt}-{k}"));
                let b = base(&command, &i, out.to_str().unwrap()).unwrap_or_else(|| {
                    panic!("no tiny invocation of `{command}` for its numeric option --{opt}")
                });
                cases.push(with_value(b, opt, v));
            }
        }
    }
    assert!(
        cases.len() >= 9 * 50,
        "{} cases: the walk found too few options",
        cases.len()
    );
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(args) = cases.get(k) else { break };
                if let Some(why) = run_case(args, Duration::from_secs(120)) {
                    failures
                        .lock()
                        .unwrap()
                        .push(format!("mixrl {}: {why}", args.join(" ")));
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
