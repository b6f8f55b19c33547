//! The built binary: exit codes, CSV output, files.

use crate::util::{assert_error, csv_rows, mixrl, scratch_data, stderr, stdout};

#[test]
fn teams_default_is_plaza_paper_fleet_size_two() {
    let o = mixrl(&["teams", "--format", "csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(
        out.lines().next(),
        Some("map,area,rank,size,robots,types,f_p,proficient,model,model_file")
    );
    let rows = csv_rows(&out);
    // 4 robots, pairs: C(4,2) = 6 subsets, top 5 listed.
    assert_eq!(rows.len(), 5);
    assert_eq!(
        ["map", "area", "rank", "size", "robots", "types"].map(|c| rows[0][c].as_str()),
        [
            "risman_plaza",
            "plaza",
            "1",
            "2",
            "police1+police2",
            "firefly+iris"
        ]
    );
    assert_eq!(rows[0]["proficient"], "true");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r["rank"], (i + 1).to_string());
        // At least 12 significant digits.
        let digits = r["f_p"]
            .chars()
            .filter(|c| c.is_ascii_digit())
            .skip_while(|&c| c == '0')
            .count();
        assert!(digits >= 12, "{}", r["f_p"]);
    }
    let fps: Vec<f64> = rows.iter().map(|r| r["f_p"].parse().unwrap()).collect();
    assert!(fps.windows(2).all(|w| w[0] >= w[1]), "{fps:?}");
}

#[test]
fn no_proficient_team_exits_one_and_names_area_best_and_xi() {
    let o = mixrl(&["teams", "--xi", "0.9"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("risman_plaza/plaza"), "{err}");
    assert!(err.contains("best f_p 0.55"), "{err}");
    assert!(err.contains("xi 0.9"), "{err}");
    // The ranking is still printed.
    assert!(stdout(&o).contains("police1+police2"));
}

#[test]
fn campus_every_area_and_size_range() {
    let o = mixrl(&[
        "teams", "--map", "campus", "--fleet", "campus", "--size", "2..3", "--top", "2",
        "--format", "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let areas: Vec<String> = csv_rows(&out).iter().map(|r| r["area"].clone()).collect();
    assert_eq!(
        areas,
        [
            "risman_plaza",
            "risman_plaza",
            "library",
            "library",
            "student_center",
            "student_center"
        ]
    );
}

#[test]
fn single_area_selection_and_unknown_area() {
    let o = mixrl(&[
        "teams", "--map", "campus", "--area", "library", "--format", "csv",
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o)
        .lines()
        .skip(1)
        .all(|l| l.starts_with("campus,library,")));
    let o = mixrl(&["teams", "--map", "campus", "--area", "gym"]);
    assert_error(
        &o,
        &["--area", "gym", "risman_plaza, library, student_center"],
    );
}

#[test]
fn explain_csv_factors_multiply_to_f_p() {
    let o = mixrl(&[
        "teams",
        "--map",
        "library",
        "--explain",
        "--format",
        "csv",
        "--top",
        "3",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let mut rdr = csv::Reader::from_reader(out.as_bytes());
    let h = rdr.headers().unwrap().clone();
    assert_eq!(&h[8], "terrain");
    let mut prod = std::collections::BTreeMap::<String, (f64, f64)>::new();
    for r in rdr.records() {
        let r = r.unwrap();
        let e = prod
            .entry(r[2].to_string())
            .or_insert((1.0, r[6].parse().unwrap()));
        e.0 *= r[14].parse::<f64>().unwrap();
    }
    assert_eq!(prod.len(), 3);
    for (rank, (p, f)) in prod {
        assert!((p - f).abs() < 1e-12, "rank {rank}: {p} vs {f}");
    }
}

#[test]
fn out_writes_file_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("teams.csv");
    std::fs::write(&path, "previous").unwrap();
    let o = mixrl(&["teams", "--format", "csv", "--out", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).is_empty());
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("map,area,rank"));
    // A failing run leaves the old file untouched.
    let o = mixrl(&["teams", "--map", "nowhere", "--out", path.to_str().unwrap()]);
    assert_error(&o, &["--map", "nowhere"]);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn size_outside_fleet_is_an_error() {
    assert_error(&mixrl(&["teams", "--size", "5"]), &["--size", "1..=4"]);
    assert_error(&mixrl(&["teams", "--size", "0"]), &["--size"]);
    assert_error(&mixrl(&["teams", "--size", "3..2"]), &["--size", "empty"]);
    assert_error(&mixrl(&["teams", "--size", "two"]), &["--size"]);
}

#[test]
fn bad_xi_and_top() {
    assert_error(&mixrl(&["teams", "--xi", "NaN"]), &["--xi"]);
    assert_error(&mixrl(&["teams", "--xi", "1.5"]), &["--xi"]);
    assert_error(&mixrl(&["teams", "--top", "0"]), &["--top"]);
}

#[test]
fn map_and_fleet_by_path() {
    let o = mixrl(&[
        "teams",
        "--map",
        "data/maps/student_center.toml",
        "--fleet",
        "data/fleets/campus.csv",
        "--format",
        "csv",
        "--top",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("student_center,student_center,1,2,"));
}

#[test]
fn unreadable_file_names_the_path() {
    let d = scratch_data();
    let data = d.path().join("data");
    std::fs::remove_file(data.join("capabilities/robots.csv")).unwrap();
    let o = mixrl(&["teams", "--data-dir", data.to_str().unwrap()]);
    assert_error(&o, &["robots.csv", "cannot read"]);
    let o = mixrl(&["teams", "--fleet", "does/not/exist.csv"]);
    assert_error(&o, &["does/not/exist.csv", "cannot read"]);
}

#[test]
fn config_prints_defaults_and_is_used() {
    let o = mixrl(&["config"]);
    assert_eq!(o.status.code(), Some(0));
    let text = stdout(&o);
    assert!(text.contains("[model]") && text.contains("xi = 0.25") && text.contains("quorum = 2"));
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.toml");
    std::fs::write(&p, "[model]\nxi = 0.6\n").unwrap();
    // Plaza's best pair is 0.55 < 0.6: exit 1.
    let o = mixrl(&["teams", "--config", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    std::fs::write(&p, "[model]\nxi = 0.6\nquorum = 0\n").unwrap();
    assert_error(
        &mixrl(&["teams", "--config", p.to_str().unwrap()]),
        &["c.toml:3", "model.quorum"],
    );
}

#[test]
fn show_lists_capabilities_areas_and_fleets() {
    let o = mixrl(&["show", "--map", "student_center", "--fleet", "paper"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("7/2/30"), "iris open row: {s}");
    assert!(s.contains("area student_center"));
    assert!(s.contains("covered"));
    assert!(s.contains("police4  husky"));
}

#[test]
fn usage_errors_exit_two() {
    let o = mixrl(&["teams", "--bogus"]);
    assert_eq!(o.status.code(), Some(2));
    let o = mixrl(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn out_refuses_to_replace_anything_but_a_regular_file() {
    let tmp = tempfile::tempdir().unwrap();
    let target = tmp.path().join("precious.txt");
    std::fs::write(&target, "mine").unwrap();
    let link = tmp.path().join("link.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let fifo = tmp.path().join("fifo");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let dir = tmp.path().join("a_dir");
    std::fs::create_dir(&dir).unwrap();
    for p in [&link, &fifo, &dir] {
        let o = mixrl(&["teams", "--format", "csv", "--out", p.to_str().unwrap()]);
        assert_error(&o, &["cannot write", "not a regular file"]);
    }
    // The symlink, the FIFO and what the link points to are intact.
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "mine");
    assert!(!std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_file());
    // A regular file is still replaced.
    let o = mixrl(&[
        "teams",
        "--format",
        "csv",
        "--out",
        target.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&target)
        .unwrap()
        .starts_with("map,area,rank"));
}

#[test]
fn subset_counts_past_u128_are_printed_approximately_not_wrapped() {
    // 130 robots, every size: 2^130 − 1 ≈ 1.361e39 subsets, above u128::MAX ≈ 3.4e38.
    let d = scratch_data();
    let rows: Vec<String> = (0..130)
        .map(|i| format!("r{i},{}", ["firefly", "iris", "husky"][i % 3]))
        .collect();
    std::fs::write(
        d.path().join("data/fleets/big.csv"),
        format!("id,robot\n{}\n", rows.join("\n")),
    )
    .unwrap();
    let data = d.path().join("data");
    let o = mixrl(&[
        "teams",
        "--data-dir",
        data.to_str().unwrap(),
        "--fleet",
        "big",
        "--size",
        "1..130",
        "--top",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("≈1.361e39 subsets in 87119 compositions"),
        "{out}"
    );
    // Small fleets still count exactly.
    let o = mixrl(&["teams"]);
    assert!(stdout(&o).contains("  6 subsets in 4 compositions"));
}

#[test]
fn every_output_path_is_checked_before_any_output_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("a.csv");
    std::fs::write(&out, "old").unwrap();
    let svg = tmp.path().join("ep.svg");
    let dir = tmp.path().join("a_dir");
    std::fs::create_dir(&dir).unwrap();
    let p = |x: &std::path::Path| x.to_str().unwrap().to_string();
    // simulate: --out and --svg are fine, --record is a directory.
    let o = mixrl(&[
        "simulate",
        "--team",
        "police1,police2",
        "--episodes",
        "2",
        "--format",
        "csv",
        "--out",
        &p(&out),
        "--svg",
        &p(&svg),
        "--record",
        &p(&dir),
    ]);
    assert_error(&o, &["a_dir", "not a regular file"]);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
    assert!(!svg.exists());
    // whatif: the CSV is fine, the plot's directory does not exist.
    let whatif = |plot: &std::path::Path| {
        mixrl(&[
            "whatif",
            "teams",
            "--sweep",
            "iris.v_max=0.5..1:3",
            "--format",
            "csv",
            "--out",
            &p(&out),
            "--plot",
            &p(plot),
        ])
    };
    assert_error(
        &whatif(&tmp.path().join("nowhere/p.svg")),
        &["p.svg", "no directory"],
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
    // Both fine: both written.
    let plot = tmp.path().join("p.svg");
    let o = whatif(&plot);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_ne!(std::fs::read_to_string(&out).unwrap(), "old");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
}

/// One schema per flag name: `--scenario` (the scenario config) where a command uses
/// one, `--training` for train/reproduce/sweep, `--config` an alias of either for a
/// release; commands that use neither refuse it.
#[test]
fn config_flags_name_their_schema() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("s.toml");
    std::fs::write(&scenario, "[model]\nxi = 0.5\n").unwrap();
    let s = scenario.to_str().unwrap();
    let with_scenario = stdout(&mixrl(&["teams", "--scenario", s]));
    assert!(with_scenario.contains("xi = 0.5"), "{with_scenario}");
    assert_eq!(stdout(&mixrl(&["teams", "--config", s])), with_scenario);
    for cmd in [&["show"][..], &["travel", "--map", "campus"][..]] {
        let mut args = cmd.to_vec();
        args.extend(["--config", s]);
        let o = mixrl(&args);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}");
        assert!(stderr(&o).contains("--config"), "{cmd:?}");
    }
    // A scenario file given to train under the training flag's name: refused by name.
    let o = mixrl(&[
        "train",
        "--scenario",
        s,
        "--episodes",
        "1",
        "--out",
        dir.path().join("r").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--scenario"));
}

/// Long commands report progress off a terminal through one helper: a line every tenth
/// of the work once the job has run `MIXRL_PROGRESS_AFTER_S` seconds (2 by default, so
/// short jobs stay quiet); validate-model names each area and fit-model each held-out map.
#[test]
fn long_commands_report_progress_through_one_helper() {
    let run = progress_lines;
    let sim = [
        "simulate",
        "--team",
        "police1,police2",
        "--episodes",
        "20",
        "--seed",
        "1",
    ];
    let lines = run(&sim, Some("0"));
    let want: Vec<String> = (1..=10)
        .map(|k| format!("simulate: {}/20 episodes", 2 * k))
        .collect();
    assert_eq!(lines.lines().collect::<Vec<_>>(), want);
    assert_eq!(run(&sim, None), "", "a short job is quiet");
    let v = run(
        &[
            "validate-model",
            "--map",
            "risman_plaza",
            "--episodes",
            "2",
            "--sizes",
            "2..2",
        ],
        Some("0"),
    );
    assert!(
        v.contains("validate-model: risman_plaza / plaza\nvalidate-model: 1/1 areas"),
        "{v}"
    );
    // calibrate through the same helper: the tenths once it has run long, else quiet.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t.csv");
    let cal = [
        "calibrate",
        "--size",
        "2..2",
        "--episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    let wrote = format!("calibrate: wrote 24 rows to {}", out.display());
    let mut want: Vec<String> = (1..=12)
        .map(|k| format!("calibrate: {}/24 (terrain, composition) cells", 2 * k))
        .collect();
    want.push(wrote.clone());
    assert_eq!(run(&cal, Some("0")).lines().collect::<Vec<_>>(), want);
    assert_eq!(
        run(&cal, None).trim_end(),
        wrote,
        "a short calibration is quiet"
    );
}

/// The stderr of a command that succeeds, its progress lines starting after `after`
/// seconds (`None`: the default).
fn progress_lines(args: &[&str], after: Option<&str>) -> String {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_mixrl"));
    c.args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("MIXRL_DATA_DIR");
    match after {
        Some(v) => c.env("MIXRL_PROGRESS_AFTER_S", v),
        None => c.env_remove("MIXRL_PROGRESS_AFTER_S"),
    };
    let o = c.output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    stderr(&o)
}

/// fit-model and compare through the same helper as simulate: a line per fit (what was
/// fitted, then the count) and the tenths of compare's episodes, once past the quiet time.
#[test]
fn fit_model_and_compare_report_progress_through_the_helper() {
    let tmp = tempfile::tempdir().unwrap();
    // One composition in ten of the bundled outcomes: a fit of seconds, every map.
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("docs/validate/outcomes_intercept.csv"),
    )
    .unwrap();
    let mut lines = text.lines();
    let mut small = format!("{}\n", lines.next().unwrap());
    for l in lines.filter(|l| l.contains('+')).step_by(10) {
        small.push_str(&format!("{l}\n"));
    }
    let outcomes = tmp.path().join("o.csv");
    std::fs::write(&outcomes, small).unwrap();
    let out = tmp.path().join("fm.toml");
    let args = [
        "fit-model",
        "--from-outcomes",
        outcomes.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let got = progress_lines(&args, Some("0"));
    let mut want = Vec::new();
    for (k, m) in ["campus", "library", "risman_plaza", "student_center"]
        .iter()
        .enumerate()
    {
        want.push(format!("fit-model: {m} held out and scored"));
        want.push(format!("fit-model: {}/5 fits", k + 1));
    }
    want.push("fit-model: fitted on every map".into());
    want.push("fit-model: 5/5 fits".into());
    assert_eq!(got.lines().collect::<Vec<_>>(), want);
    let run = tmp.path().join("r");
    crate::util::tiny_run(&run, 4, 1, &[]);
    let cmp = [
        "compare",
        "--run",
        run.to_str().unwrap(),
        "--episodes",
        "20",
    ];
    let want: Vec<String> = (1..=10)
        .map(|k| format!("compare: {}/20 episodes", 2 * k))
        .collect();
    assert_eq!(
        progress_lines(&cmp, Some("0")).lines().collect::<Vec<_>>(),
        want
    );
    assert_eq!(
        progress_lines(&cmp, None),
        "",
        "a short comparison is quiet"
    );
}

/// One vocabulary (issue 23's point 8): `--run` for a run directory everywhere
/// (`simulate --run`, `report --run`), `--size` for team sizes everywhere, `learned` for
/// the co-trained criminal; the old spellings still give the same output.
#[test]
fn one_name_per_thing_with_the_old_spellings_as_aliases() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("r");
    let r = run.to_str().unwrap();
    crate::util::tiny_run(std::path::Path::new(r), 2, 4, &[]);
    let same = |new: &[&str], old: &[&str]| {
        let (a, b) = (mixrl(new), mixrl(old));
        assert_eq!(a.status.code(), Some(0), "{}", stderr(&a));
        assert_eq!(stdout(&a), stdout(&b), "{new:?} vs {old:?}");
    };
    same(
        &["simulate", "--run", r, "--episodes", "2"],
        &["simulate", "--policy", r, "--episodes", "2"],
    );
    same(
        &[
            "eval",
            "--run",
            r,
            "--episodes",
            "2",
            "--opponent",
            "learned",
        ],
        &[
            "eval",
            "--run",
            r,
            "--episodes",
            "2",
            "--opponent",
            "trained",
        ],
    );
    let v = ["validate-model", "--map", "risman_plaza", "--episodes", "2"];
    same(
        &[&v[..], &["--size", "2..2"]].concat(),
        &[&v[..], &["--sizes", "2..2"]].concat(),
    );
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (flag, out) in [("--run", &a), ("--runs", &b)] {
        let o = mixrl(&["report", flag, r, "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    assert_eq!(
        std::fs::read(a.join("curves.csv")).unwrap(),
        std::fs::read(b.join("curves.csv")).unwrap()
    );
}
