//! Every command's output byte-identical to the binary before the architecture move
//! (issue 11): `tests/golden/commands/` holds its stdout, stderr and exit status for the
//! commands of `cases.tsv` and for `config`, `eval` and `compare` of one small run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::util::{data_dir, mixrl, stderr};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/commands")
}

fn read(name: &str) -> String {
    std::fs::read_to_string(golden().join(name)).unwrap()
}

/// `text` with every solver wall time (`solve 0.8 ms`) replaced by `solve T ms`.
fn mask_solve_time(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(k) = rest.find("solve ") {
        let (head, tail) = rest.split_at(k + "solve ".len());
        out.push_str(head);
        let digits = tail
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(tail.len());
        if digits > 0 && tail[digits..].starts_with(" ms") {
            out.push('T');
            rest = &tail[digits..];
        } else {
            rest = tail;
        }
    }
    out.push_str(rest);
    out
}

/// Deliberate additions since the goldens were made: the command's output is the golden
/// followed by lines that start with these prefixes, in this order (session 6, issue 15:
/// validate-model adds Kendall's τ-b, bootstrap intervals and the top-1 agreement after
/// Spearman's ρ).
const APPENDED: [(&str, &[&str]); 7] = [
    (
        "validate",
        &["  Kendall tau-b: ", "  top-1 agreement: ", V1],
    ),
    // The model that scored a ranking or a plan, named since issue 23.
    ("teams", &[V1]),
    ("teams_campus_size3", &[V1]),
    (
        "teams_calibrated",
        &["scored by model calibrated (capture rates measured by `mixrl calibrate`), read from tests/golden/commands/proficiency_table_centre.csv"],
    ),
    ("plan", &[V1]),
    ("whatif_teams", &[V1]),
    ("whatif_plan", &[V1]),
];

/// The line a table scored by model v1 ends with.
const V1: &str = "scored by model v1 (analytic, docs/model.md)";

fn same(name: &str, o: &Output) {
    let got = mask_solve_time(&String::from_utf8_lossy(&o.stdout));
    let want = mask_solve_time(&read(&format!("{name}.out")));
    match APPENDED.iter().find(|(n, _)| *n == name) {
        Some((_, prefixes)) => {
            let tail = got
                .strip_prefix(want.as_str())
                .unwrap_or_else(|| panic!("{name}: stdout does not start with the golden\n{got}"));
            let lines: Vec<&str> = tail.lines().collect();
            assert_eq!(
                lines.len(),
                prefixes.len(),
                "{name}: appended lines {lines:?}"
            );
            for (l, p) in lines.iter().zip(prefixes.iter()) {
                assert!(l.starts_with(p), "{name}: {l:?} does not start with {p:?}");
            }
        }
        None => assert_eq!(got, want, "{name}: stdout"),
    }
}

#[test]
fn the_mask_hides_solver_times_only() {
    assert_eq!(
        mask_solve_time("columns; solve 0.8 ms; re-verified, solve 12 ms, solve x ms"),
        "columns; solve T ms; re-verified, solve T ms, solve x ms"
    );
}

#[test]
fn commands_print_what_they_printed_before_the_move() {
    // `mixrl` runs from the repository root; the relative data dir keeps paths out of
    // the goldens.
    let cases = read("cases.tsv");
    let mut n = 0;
    for line in cases.lines().filter(|l| !l.trim().is_empty()) {
        let (name, args) = line.split_once('\t').unwrap();
        let mut argv: Vec<&str> = args.split(' ').collect();
        argv.extend(["--data-dir", "data"]);
        // The bundled calibrated table was regenerated on the spread arena (session 6,
        // issue 15); the golden was made with the centre arena's table, kept here.
        if name == "teams_calibrated" {
            argv.extend([
                "--table",
                "tests/golden/commands/proficiency_table_centre.csv",
            ]);
        }
        let o = mixrl(&argv);
        same(name, &o);
        assert_eq!(stderr(&o), read(&format!("{name}.err")), "{name}: stderr");
        let code: i32 = read(&format!("{name}.code")).trim().parse().unwrap();
        assert_eq!(o.status.code(), Some(code), "{name}: exit status");
        n += 1;
    }
    assert!(n >= 15, "{n} cases");
    same("config", &mixrl(&["config"]));
}

#[test]
fn eval_and_compare_of_a_paper_run_print_what_they_printed_before_the_move() {
    let tmp = tempfile::tempdir().unwrap();
    let data = data_dir();
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/paper_preset/tiny.toml");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_mixrl"))
            .args(args)
            .current_dir(tmp.path())
            .env_remove("MIXRL_DATA_DIR")
            .output()
            .unwrap()
    };
    let o = run(&[
        "train",
        "--preset",
        "paper",
        "--data-dir",
        data.to_str().unwrap(),
        "--map",
        "risman_plaza",
        "--episodes",
        "40",
        "--threads",
        "1",
        "--seed",
        "3",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        "run",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    same("eval", &run(&["eval", "--run", "run", "--episodes", "20"]));
    same(
        "compare",
        &run(&["compare", "--run", "run", "--episodes", "20"]),
    );
}
