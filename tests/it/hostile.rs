//! Hostile input: every bundled data file, a run directory's config.toml, meta.toml,
//! `latest` and CSVs (episodes.csv, progress.csv) through resume, eval and report, a
//! replay JSON and a sweep manifest, mutated by proptest (a byte flipped, the file
//! truncated, a number pushed to an extreme, two fields swapped).
//! Whatever the mutation: exit 0, 1 or 2 only, never a panic or abort; an error is one
//! line; a refused resume changes no file.

use std::path::{Path, PathBuf};
use std::process::Output;

use proptest::prelude::*;

use crate::util::{copy_dir, data_dir, files, mixrl, scratch_data};

/// One mutation of a file's bytes.
#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, byte: u8 },
    Truncate { at: usize },
    Extreme { at: usize, with: &'static str },
    SwapFields { at: usize },
}

fn mutations() -> impl Strategy<Value = Mutation> {
    let extreme = prop::sample::select(vec![
        "1e308",
        "-1e308",
        "NaN",
        "inf",
        "-0",
        "18446744073709551616",
        "-9223372036854775809",
        "0",
        "1e-320",
        "\"\"",
    ]);
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Flip { at, byte }),
        any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        (any::<usize>(), extreme).prop_map(|(at, with)| Mutation::Extreme { at, with }),
        any::<usize>().prop_map(|at| Mutation::SwapFields { at }),
    ]
}

fn apply(bytes: &[u8], m: &Mutation) -> Vec<u8> {
    let n = bytes.len().max(1);
    match *m {
        Mutation::Flip { at, byte } => {
            let mut b = bytes.to_vec();
            if !b.is_empty() {
                b[at % n] = byte;
            }
            b
        }
        Mutation::Truncate { at } => bytes[..at % n].to_vec(),
        Mutation::Extreme { at, with } => {
            // Replace the number (digits, '.', '-', 'e') around `at`, or insert there.
            let mut s = bytes.to_vec();
            let num = |c: u8| c.is_ascii_digit() || b".-+eE".contains(&c);
            let mut i = (at % n).min(s.len());
            while i < s.len() && !s[i].is_ascii_digit() {
                i += 1;
            }
            let mut j = i;
            while j < s.len() && num(s[j]) {
                j += 1;
            }
            while i > 0 && num(s[i - 1]) {
                i -= 1;
            }
            s.splice(i..j, with.bytes());
            s
        }
        Mutation::SwapFields { at } => {
            let text = String::from_utf8_lossy(bytes).to_string();
            let lines: Vec<&str> = text.split('\n').collect();
            let k = at % lines.len().max(1);
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            let sep = if lines[k].contains(',') { ',' } else { ' ' };
            let mut f: Vec<&str> = lines[k].split(sep).collect();
            if f.len() >= 2 {
                let (a, b) = (at % f.len(), (at / 7 + 1) % f.len());
                f.swap(a, b);
                out[k] = f.join(&sep.to_string());
            }
            out.join("\n").into_bytes()
        }
    }
}

/// Exit 0, 1 or 2; no panic; an exit-2 error is one line.
fn sane(o: &Output, what: &str) -> Result<(), TestCaseError> {
    let err = String::from_utf8_lossy(&o.stderr);
    prop_assert!(
        matches!(o.status.code(), Some(0..=2)),
        "{what}: exit {:?}\n{err}",
        o.status.code()
    );
    prop_assert!(!err.contains("panicked"), "{what}: panic\n{err}");
    if o.status.code() == Some(2) {
        let lines: Vec<&str> = err
            .lines()
            .filter(|l| l.starts_with("mixrl: error"))
            .collect();
        prop_assert_eq!(lines.len(), 1, "{}: not one error line\n{}", what, err);
    }
    Ok(())
}

const DATA_FILES: [&str; 9] = [
    "capabilities/terrains.csv",
    "capabilities/robots.csv",
    "capabilities/capabilities.csv",
    "capabilities/proficiency_table.csv",
    "maps/risman_plaza.toml",
    "maps/campus.toml",
    "fleets/paper.csv",
    "fleets/campus.csv",
    "maps/library.toml",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn mutated_data_files_never_crash_teams_plan_or_simulate(
        file in prop::sample::select(DATA_FILES.to_vec()),
        m in mutations(),
    ) {
        let d = scratch_data();
        let path = d.path().join("data").join(file);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, apply(&bytes, &m)).unwrap();
        let data = d.path().join("data");
        let data = data.to_str().unwrap();
        for args in [
            vec!["teams", "--data-dir", data],
            vec!["teams", "--model", "calibrated", "--data-dir", data],
            vec!["plan", "--data-dir", data],
            vec!["simulate", "--team", "police1,police2", "--episodes", "2", "--data-dir", data],
        ] {
            sane(&mixrl(&args), &format!("{file} {m:?} {args:?}"))?;
        }
    }
}

/// A finished 4-episode run of the paper preset on the plaza (small networks), made once.
fn small_run() -> &'static Path {
    static RUN: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    &RUN.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let cfg = tmp.path().join("small.toml");
        std::fs::write(
            &cfg,
            "[maddpg]\nbatch_size = 32\nwarmup = 64\nupdate_every = 10\nhidden = 16\nbuffer_size = 5000\n[sim]\nmax_steps = 200\n",
        )
        .unwrap();
        let run = tmp.path().join("run");
        let o = mixrl(&[
            "train",
            "--preset",
            "paper",
            "--data-dir",
            data_dir().to_str().unwrap(),
            "--episodes",
            "4",
            "--checkpoint-every",
            "2",
            "--keep-replay",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (tmp, run)
    })
    .1
}

const RUN_FILES: [&str; 6] = [
    "progress.csv",
    "config.toml",
    "checkpoints/config.toml",
    "checkpoints/ep00000004/meta.toml",
    "checkpoints/latest",
    "episodes.csv",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn mutated_run_files_never_crash_and_a_refused_resume_changes_nothing(
        file in prop::sample::select(RUN_FILES.to_vec()),
        m in mutations(),
        extend in any::<bool>(),
    ) {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        copy_dir(small_run(), &run);
        let path = run.join(file);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, apply(&bytes, &m)).unwrap();
        let before = files(&run);
        let r = run.to_str().unwrap();
        let mut args = vec!["train", "--resume", r];
        if extend {
            args.extend(["--extend-to", "5"]);
        }
        let o = mixrl(&args);
        sane(&o, &format!("{file} {m:?} resume"))?;
        if o.status.code() == Some(2) {
            prop_assert!(files(&run) == before, "{file} {m:?}: a refused resume changed files");
        }
        sane(&mixrl(&["eval", "--run", r, "--episodes", "2"]), &format!("{file} {m:?} eval"))?;
        let rep = tmp.path().join("rep");
        sane(
            &mixrl(&["report", "--runs", r, "--out", rep.to_str().unwrap()]),
            &format!("{file} {m:?} report"),
        )?;
    }

    #[test]
    fn mutated_replays_and_manifests_never_crash(m in mutations(), which in 0usize..2) {
        let tmp = tempfile::tempdir().unwrap();
        let (file, args): (PathBuf, Vec<String>) = if which == 0 {
            let rec = tmp.path().join("ep.json");
            let o = mixrl(&[
                "simulate", "--team", "police1,police2", "--episodes", "1",
                "--record", rec.to_str().unwrap(),
            ]);
            prop_assert!(o.status.success());
            let out = tmp.path().join("ep.svg");
            (rec.clone(), vec!["replay".into(), rec.display().to_string(), "--out".into(), out.display().to_string()])
        } else {
            let sweep = tmp.path().join("s");
            let o = mixrl(&["sweep", "plan", "--out", sweep.to_str().unwrap(), "--seeds", "2"]);
            prop_assert!(o.status.success());
            let man = sweep.join("manifest.csv");
            (man.clone(), vec!["sweep".into(), "emit".into(), "shell".into(), "--manifest".into(), man.display().to_string()])
        };
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, apply(&bytes, &m)).unwrap();
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        sane(&mixrl(&argv), &format!("{m:?} {args:?}"))?;
    }
}

/// `report` renders every file before it writes any: one target that cannot be replaced
/// (a directory where curves.csv goes) fails with exit 2 and leaves the earlier report's
/// files as they were.
#[test]
fn a_report_with_one_bad_target_changes_none_of_its_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rep");
    std::fs::create_dir_all(out.join("curves.csv")).unwrap();
    std::fs::write(out.join("episodes_all.csv"), "old").unwrap();
    let before = files(&out);
    let report = || {
        mixrl(&[
            "report",
            "--runs",
            small_run().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    crate::util::assert_error(&report(), &["curves.csv", "not a regular file"]);
    assert!(files(&out) == before, "a refused report changed files");
    std::fs::remove_dir(out.join("curves.csv")).unwrap();
    let o = report();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_ne!(
        std::fs::read_to_string(out.join("episodes_all.csv")).unwrap(),
        "old"
    );
}
