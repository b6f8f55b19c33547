//! `mixrl calibrate`, `teams --model calibrated` and `validate-model`.

use std::path::Path;

use mixrl::db::DataDir;
use mixrl::proficiency::CalibratedTable;

use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout, without_model};

#[test]
fn calibrate_writes_a_complete_deterministic_table_used_by_teams() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    let b = dir.path().join("b.csv");
    for (p, threads) in [(&a, "1"), (&b, "2")] {
        let o = mixrl(&[
            "calibrate",
            "--episodes",
            "4",
            "--sizes",
            "2",
            "--threads",
            threads,
            "--out",
            p.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let text = std::fs::read_to_string(&a).unwrap();
    assert_eq!(
        text,
        std::fs::read_to_string(&b).unwrap(),
        "thread count changed the table"
    );
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let tab = CalibratedTable::parse(Path::new("a.csv"), &text, &db).unwrap();
    assert_eq!(tab.sizes(), vec![2]);
    // 4 terrains the criminal can enter (open, road, forest, covered) × 6 pairs.
    assert_eq!(text.lines().count(), 1 + 4 * 6);

    let o = mixrl(&[
        "teams",
        "--model",
        "calibrated",
        "--table",
        a.to_str().unwrap(),
        "--format",
        "csv",
    ]);
    assert_eq!(
        o.status.code().map(|c| c <= 1),
        Some(true),
        "{}",
        stderr(&o)
    );
    assert!(stdout(&o).starts_with("map,area,rank"));
    let o = mixrl(&[
        "teams",
        "--model",
        "calibrated",
        "--table",
        a.to_str().unwrap(),
        "--size",
        "3",
    ]);
    assert_error(&o, &["--model calibrated", "no rate for"]);
}

#[test]
fn corrupted_table_names_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.csv");
    std::fs::write(
        &p,
        "terrain,composition,size,episodes,captures,capture_rate,ci95_low,ci95_high\nopen,iris+husky,2,10,12,1.2,0.5,1\n",
    )
    .unwrap();
    assert_error(
        &mixrl(&[
            "teams",
            "--model",
            "calibrated",
            "--table",
            p.to_str().unwrap(),
        ]),
        &["t.csv:2: captures: 12 captures of 10 episodes"],
    );
    std::fs::write(
        &p,
        "terrain,composition,size,episodes,captures,capture_rate,ci95_low,ci95_high\nopen,iris+tank,2,10,1,0.1,0,0.4\n",
    )
    .unwrap();
    assert_error(
        &mixrl(&[
            "teams",
            "--model",
            "calibrated",
            "--table",
            p.to_str().unwrap(),
        ]),
        &["t.csv:2: composition: 'tank'"],
    );
}

#[test]
fn validate_model_lists_every_composition_with_the_v1_f_p() {
    let o = mixrl(&[
        "validate-model",
        "--map",
        "risman_plaza",
        "--episodes",
        "3",
        "--sizes",
        "2",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let rows = csv_rows(&out);
    assert_eq!(rows.len(), 6);
    let fi = rows
        .iter()
        .find(|r| r["composition"] == "firefly+iris")
        .unwrap();
    // The same f_p `mixrl teams` prints for police1+police2 (firefly+iris) on the plaza.
    let teams = stdout(&mixrl(&["teams", "--format", "csv", "--top", "1"]));
    let f_teams = csv_rows(&teams)[0]["f_p"].clone();
    assert_eq!(fi["f_p"], f_teams);
    // Each row's rate is its captures over 3 episodes, and its interval is the Wilson
    // score interval of that count (z = 1.96), recomputed here.
    for r in &rows {
        let k: f64 = r["captures"].parse().unwrap();
        let n = 3.0;
        let (rate, lo, hi): (f64, f64, f64) = (
            r["success_rate"].parse().unwrap(),
            r["ci95_low"].parse().unwrap(),
            r["ci95_high"].parse().unwrap(),
        );
        assert!((rate - k / n).abs() < 1e-6, "{r:?}");
        let z = 1.959_963_984_540_054_f64;
        let p = k / n;
        let c = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
        let h = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
        assert!((lo - (c - h).max(0.0)).abs() < 1e-5, "{r:?} low {}", c - h);
        assert!((hi - (c + h).min(1.0)).abs() < 1e-5, "{r:?} high {}", c + h);
    }
}

/// The issue-15 baseline: on student_center no chasing team captures, so ρ is undefined;
/// the interceptor's run of the model's best composition (iris+iris+husky) captures.
#[test]
fn on_student_center_the_models_best_team_captures_only_with_the_interceptor() {
    let tmp = tempfile::tempdir().unwrap();
    let summary = |police: &str| {
        let p = tmp.path().join(format!("{police}.csv"));
        let o = mixrl(&[
            "validate-model",
            "--map",
            "student_center",
            "--sizes",
            "3",
            "--episodes",
            "10",
            "--resamples",
            "50",
            "--police",
            police,
            "--summary",
            p.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<String> = text.lines().map(String::from).collect();
        assert_eq!(lines.len(), 2, "{text}");
        assert!(lines[0].starts_with("map,area,police,compositions,episodes,rho,"));
        let f = csv_rows(&text).remove(0);
        assert_eq!(
            (
                f["map"].as_str(),
                f["police"].as_str(),
                f["episodes"].as_str()
            ),
            ("student_center", police, "10")
        );
        (f, stdout(&o))
    };
    let (chase, table) = summary("chase");
    assert_eq!(chase["model_best"], "iris+iris+husky");
    assert_eq!(
        chase["model_best_success"], "0",
        "the chasing police capture with the model's best team"
    );
    assert_eq!(
        chase["rho"], "",
        "rho is undefined when nothing captures: an empty field"
    );
    assert!(
        table.contains("Spearman rank correlation: undefined (constant column)"),
        "{table}"
    );
    let (icp, table) = summary("intercept");
    assert_eq!(icp["model_best"], "iris+iris+husky");
    let best: f64 = icp["model_best_success"].parse().unwrap();
    assert!(
        best > 0.0,
        "the interceptor's model-best team never captures: {icp:?}"
    );
    let rho: f64 = icp["rho"].parse().unwrap();
    assert!((-1.0..=1.0).contains(&rho), "{icp:?}");
    assert!(table.contains("top-1 agreement: "), "{table}");
    // Without options the interceptor runs: a defined rho on student_center.
    let o = mixrl(&[
        "validate-model",
        "--map",
        "student_center",
        "--episodes",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let line = stdout(&o)
        .lines()
        .find(|l| l.contains("Spearman rank correlation: "))
        .map(String::from)
        .unwrap();
    let rho: f64 = line.rsplit(' ').next().unwrap().parse().expect(&line);
    assert!((-1.0..=1.0).contains(&rho), "{line}");
}

#[test]
fn teams_with_the_fitted_model_reads_its_parameter_file() {
    let tmp = tempfile::tempdir().unwrap();
    let file = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let run = |extra: &[&str]| {
        let mut a = vec![
            "teams",
            "--map",
            "student_center",
            "--format",
            "csv",
            "--size",
            "2",
        ];
        a.extend_from_slice(extra);
        mixrl(&a)
    };
    // v1's parameters reproduce model v1 exactly.
    let v1 = crate::util::v1_params_file(tmp.path());
    let a = run(&[]);
    let b = run(&["--model", "fitted", "--table", &v1]);
    assert_eq!(b.status.code(), a.status.code(), "{}", stderr(&b));
    assert_eq!(without_model(&stdout(&a)), without_model(&stdout(&b)));
    assert!(
        stdout(&b).contains(&format!(",fitted,{v1}\n")),
        "{}",
        stdout(&b)
    );
    // A sensing floor lifts the drone pair that v1 zeroes on covered ground.
    let floor = file(
        "f.toml",
        "speed_exp = 1.0\nsense_exp = 1.0\nshare_exp = 1.0\nsense_floor = 0.5\n",
    );
    let c = stdout(&run(&[
        "--model", "fitted", "--table", &floor, "--top", "10",
    ]));
    let f_p = |out: &str, types: &str| -> f64 {
        let rows = csv_rows(out);
        let r = rows.iter().find(|r| r["types"] == types).unwrap();
        r["f_p"].parse().unwrap()
    };
    assert_eq!(f_p(&stdout(&run(&["--top", "10"])), "firefly+iris"), 0.0);
    assert!(f_p(&c, "firefly+iris") > 0.1, "{c}");
    let bad = file(
        "bad.toml",
        "speed_exp = 1.0\nsense_exp = 1.0\nshare_exp = 1.0\n",
    );
    assert_error(
        &run(&["--model", "fitted", "--table", &bad]),
        &["bad.toml", "sense_floor"],
    );
}

#[test]
fn validate_model_scores_with_the_model_it_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let v1 = crate::util::v1_params_file(tmp.path());
    let run = |extra: &[&str]| {
        let mut a = vec![
            "validate-model",
            "--map",
            "student_center",
            "--sizes",
            "2",
            "--episodes",
            "4",
            "--format",
            "csv",
        ];
        a.extend_from_slice(extra);
        let o = mixrl(&a);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        stdout(&o)
    };
    // The same episodes; v1's parameters give v1's f_p column, the bundled fitted ones another.
    let base = run(&[]);
    assert_eq!(
        without_model(&base),
        without_model(&run(&["--model", "fitted", "--table", &v1]))
    );
    let fitted = run(&["--model", "fitted"]);
    assert_ne!(base, fitted);
    let col = |t: &str, name: &str| -> Vec<String> {
        csv_rows(t).iter().map(|r| r[name].clone()).collect()
    };
    assert_eq!(
        col(&base, "captures"),
        col(&fitted, "captures"),
        "the captures do not depend on the model"
    );
    assert_ne!(col(&base, "f_p"), col(&fitted, "f_p"));
    let o = mixrl(&[
        "validate-model",
        "--map",
        "student_center",
        "--episodes",
        "2",
        "--model",
        "calibrated",
        "--sizes",
        "5",
    ]);
    crate::util::assert_error(
        &o,
        &["--model calibrated", "no rate for", "sizes [2, 3, 4]"],
    );
}

/// `fit-model --from-outcomes` on bad rows (a file written in `tmp`) names the file, line
/// and field, and leaves the parameter file `again` as it was.
fn check_bad_outcome_rows_are_refused(tmp: &Path, again: &str) {
    let p = |name: &str| tmp.join(name).to_str().unwrap().to_string();
    let before = std::fs::read(again).unwrap();
    for (body, needles) in [
        (
            "moon,firefly+iris,3,1\n",
            ["bad.csv:2", "map", "unknown map 'moon'"],
        ),
        (
            "library,firefly+criminal,3,1\n",
            ["bad.csv:2", "composition", "'criminal'"],
        ),
        (
            "library,firefly+iris,3,4\n",
            ["bad.csv:2", "captures", "4 captures of 3"],
        ),
        (
            "library,iris+firefly,3,1\nlibrary,firefly+iris,3,1\n",
            ["bad.csv:3", "composition", "second row"],
        ),
    ] {
        std::fs::write(
            p("bad.csv"),
            format!("map,composition,episodes,captures\n{body}"),
        )
        .unwrap();
        let o = mixrl(&[
            "fit-model",
            "--from-outcomes",
            &p("bad.csv"),
            "--out",
            again,
        ]);
        assert_error(&o, &needles);
    }
    assert_eq!(std::fs::read(again).unwrap(), before);
}

#[test]
fn fit_model_refits_from_the_outcomes_it_saved() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let (outcomes, first, again) = (p("outcomes.csv"), p("first.toml"), p("again.toml"));
    let o = mixrl(&[
        "fit-model",
        "--episodes",
        "3",
        "--sizes",
        "2",
        "--save-outcomes",
        &outcomes,
        "--out",
        &first,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&outcomes).unwrap();
    let rows = csv_rows(&text);
    // Every bundled map × the 6 pairs of the three police types, 3 episodes each.
    assert_eq!(
        text.lines().next(),
        Some("map,composition,episodes,captures")
    );
    assert_eq!(rows.len(), 4 * 6, "{text}");
    assert!(rows
        .iter()
        .all(|r| r["episodes"] == "3" && r["captures"].parse::<u64>().unwrap() <= 3));
    assert!(stdout(&o).contains("held-out map"), "{}", stdout(&o));
    // The printed parameters carry the names the file holds.
    let file = std::fs::read_to_string(&first).unwrap();
    for name in [
        "speed_exp",
        "sense_exp",
        "share_exp",
        "sense_floor",
        "saturation",
        "quorum_weight",
    ] {
        assert!(
            stdout(&o).contains(&format!("{name} ")) && file.contains(name),
            "{name}"
        );
    }
    assert!(!stdout(&o).contains("kappa"), "{}", stdout(&o));
    // Fitting the saved outcomes gives the same parameters as fitting the episodes.
    let o = mixrl(&["fit-model", "--from-outcomes", &outcomes, "--out", &again]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let params = |f: &str| -> Vec<String> {
        std::fs::read_to_string(f)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect()
    };
    assert_eq!(params(&first), params(&again));
    assert_eq!(params(&first).len(), 6, "{:?}", params(&first));
    // Reversed outcomes fit other parameters.
    let reversed: String = std::iter::once("map,composition,episodes,captures\n".to_string())
        .chain(rows.iter().map(|r| {
            let k: u64 = r["captures"].parse().unwrap();
            format!("{},{},3,{}\n", r["map"], r["composition"], 3 - k)
        }))
        .collect();
    std::fs::write(p("rev.csv"), reversed).unwrap();
    let o = mixrl(&[
        "fit-model",
        "--from-outcomes",
        &p("rev.csv"),
        "--out",
        &again,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_ne!(params(&first), params(&again));
    // Bad rows name the file, line and field; the parameter file is left as it was.
    check_bad_outcome_rows_are_refused(tmp.path(), &again);
}

#[test]
fn fit_samples_score_a_map_on_the_whole_map_or_on_each_area() {
    use mixrl::experiment::{map_samples, MapOutcome, SampleArea};
    use mixrl::proficiency::{AreaProfile, Composition, Scorer};
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let campus = data.map("campus", &db).unwrap();
    let library = data.map("library", &db).unwrap();
    let pair = Composition::from_names(&db, &["iris", "husky"]).unwrap();
    let outcomes: Vec<MapOutcome> = ["campus", "library"]
        .iter()
        .map(|m| MapOutcome {
            map: m.to_string(),
            composition: pair.clone(),
            episodes: 10,
            captures: 7,
        })
        .collect();
    let whole = map_samples(&campus, &db, 2, &outcomes, SampleArea::WholeMap);
    let areas = map_samples(&campus, &db, 2, &outcomes, SampleArea::EachArea);
    assert_eq!((whole.len(), areas.len()), (1, 3), "campus has three areas");
    assert!(areas
        .iter()
        .chain(&whole)
        .all(|s| s.map == "campus" && s.captures == 7));
    // The whole campus holds its areas' cells and more: its terrain shares are none of theirs.
    let shares = |s: &mixrl::proficiency::Sample| -> Vec<f64> {
        s.factors.iter().map(|f| f.share.weight).collect()
    };
    assert!(areas.iter().all(|a| shares(a) != shares(&whole[0])));
    let cells: u64 = whole[0].factors.iter().map(|f| f.share.cells).sum();
    assert_eq!(
        cells,
        u64::from(campus.width * campus.height),
        "every cell, every terrain"
    );
    // The library's one area is the whole map: both ways give v1's factors for it.
    let lib = map_samples(&library, &db, 2, &outcomes, SampleArea::WholeMap);
    let scorer = Scorer::new(&db, AreaProfile::new(&library, &library.areas[0], &db), 2);
    assert_eq!(lib.len(), 1);
    // (Compared as text: the factors hold NaN where a model leaves a term out.)
    let text = |x: &dyn std::fmt::Debug| format!("{x:?}");
    assert_eq!(text(&lib[0].factors), text(&scorer.explain(&pair)));
    let each = map_samples(&library, &db, 2, &outcomes, SampleArea::EachArea);
    assert_eq!(text(&lib), text(&each));
}

#[test]
fn calibrate_and_fit_model_replace_a_data_file_only_when_asked() {
    // A user following the calibrated model's advice with other settings once replaced
    // the bundled 124-row table with a 40-row one without a word.
    let tmp = crate::util::scratch_data();
    let data = tmp.path().join("data");
    let table = data.join("capabilities/proficiency_table.csv");
    let fitted = data.join("capabilities/fitted_model.toml");
    let (table0, fitted0) = (
        std::fs::read(&table).unwrap(),
        std::fs::read(&fitted).unwrap(),
    );
    let d = data.to_str().unwrap();
    let calibrate = [
        "calibrate",
        "--data-dir",
        d,
        "--sizes",
        "2..2",
        "--episodes",
        "3",
    ];
    let o = mixrl(&calibrate);
    assert_error(
        &o,
        &["proficiency_table.csv", "already holds a", "--replace"],
    );
    let o = mixrl(&["fit-model", "--data-dir", d, "--episodes", "3"]);
    assert_error(&o, &["fitted_model.toml", "already holds a", "--replace"]);
    assert_eq!(std::fs::read(&table).unwrap(), table0);
    assert_eq!(std::fs::read(&fitted).unwrap(), fitted0);
    // Asked: the table is replaced, and the command says what it replaced.
    let o = mixrl(&[&calibrate[..], &["--replace"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let lines = String::from_utf8(table0).unwrap().lines().count();
    assert!(
        stderr(&o).contains(&format!("replacing {} ({lines} lines)", table.display())),
        "{}",
        stderr(&o)
    );
    assert_ne!(std::fs::read(&table).unwrap().len(), 0);
    // Nothing is written into a data directory unasked, even where no table is yet.
    std::fs::remove_file(&table).unwrap();
    let o = mixrl(&calibrate);
    assert_error(
        &o,
        &["give --out PATH, or --replace", "proficiency_table.csv"],
    );
    assert!(!table.exists());
}

#[test]
fn calibrate_defaults_are_the_bundled_tables_settings() {
    let o = mixrl(&["calibrate", "--help"]);
    let help = stdout(&o);
    for d in [
        "[default: 2..4]",
        "[default: intercept]",
        "[default: spread]",
    ] {
        assert!(help.contains(d), "{d} not in {help}");
    }
}

#[test]
fn explain_shows_the_formula_and_factors_of_the_model_in_use_and_outputs_name_it() {
    // `--model fitted --explain` once printed v1's formula beside factors whose product
    // was not the f_p shown, and no output said which model scored it.
    let text = |args: &[&str]| {
        let o = mixrl(args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        stdout(&o)
    };
    let fitted = text(&["teams", "--model", "fitted", "--top", "1", "--explain"]);
    assert!(
        fitted.contains("= min(1, product of f_eta / kappa)"),
        "{fitted}"
    );
    assert!(
        fitted.contains("scored by model fitted (v1 with speed_exp "),
        "{fitted}"
    );
    assert!(!fitted.contains("(s_e * o_e)^w_e"), "{fitted}");
    let calibrated = text(&["teams", "--model", "calibrated", "--top", "1", "--explain"]);
    assert!(
        calibrated.contains("(measured capture rate on e)^w_e"),
        "{calibrated}"
    );
    assert!(
        calibrated.contains("scored by model calibrated"),
        "{calibrated}"
    );
    let v1 = text(&["teams", "--top", "1", "--explain"]);
    assert!(v1.contains("= product of f_eta = (s_e * o_e)^w_e"), "{v1}");
    assert!(v1.contains("scored by model v1"), "{v1}");
    // The f_eta column multiplies to f_p: v1 as it is, the fitted model through κ.
    let kappa: f64 = {
        let t: toml::Table =
            std::fs::read_to_string(crate::util::data_dir().join("capabilities/fitted_model.toml"))
                .unwrap()
                .parse()
                .unwrap();
        t["saturation"].as_float().unwrap()
    };
    for (model, through) in [("v1", None), ("fitted", Some(kappa))] {
        let csv = text(&["teams", "--model", model, "--explain", "--format", "csv"]);
        let rows = csv_rows(&csv);
        let mut below_one = 0;
        for rank in ["1", "2", "4"] {
            let team: Vec<_> = rows.iter().filter(|r| r["rank"] == rank).collect();
            let product: f64 = team
                .iter()
                .map(|r| r["f_eta"].parse::<f64>().unwrap())
                .product();
            let f_p: f64 = team[0]["f_p"].parse().unwrap();
            let want = through.map_or(product, |k| (product / k).min(1.0));
            assert!(
                (want - f_p).abs() < 1e-9,
                "{model} rank {rank}: {want} vs f_p {f_p}"
            );
            below_one += usize::from(f_p < 0.999);
        }
        assert!(below_one > 0, "{model}: every team at f_p 1 checks nothing");
    }
}

#[test]
fn validation_is_a_library_call_whose_areas_share_a_maps_episodes() {
    use mixrl::experiment::{validate_targets, validation_targets, ValidationPlan};
    use mixrl::proficiency::{all_compositions, ModelChoice};
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let scenario = mixrl::db::Scenario::default();
    let targets = validation_targets(&data, &db, "campus", None, false).unwrap();
    assert_eq!(
        targets[0].areas,
        vec![0],
        "no --area: the map's first area only"
    );
    let mut all = validation_targets(&data, &db, "campus", Some("library"), false).unwrap();
    assert_eq!(all[0].map.areas[all[0].areas[0]].name, "library");
    all[0].areas = (0..all[0].map.areas.len()).collect();
    let plan = ValidationPlan {
        compositions: all_compositions(&db, 2, 2).unwrap(),
        episodes: 2,
        seed: 3,
        police: mixrl::sim::PoliceScript::Intercept,
        resamples: 10,
    };
    let seen = std::sync::Mutex::new(Vec::new());
    let areas = validate_targets(
        &db,
        &scenario,
        &ModelChoice::default(),
        &all,
        &plan,
        &|m, a| seen.lock().unwrap().push(format!("{m}/{a}")),
    )
    .unwrap();
    assert_eq!(areas.len(), 3);
    assert_eq!(seen.into_inner().unwrap()[2], "campus/student_center");
    // One map, one set of episodes: every area scores the same captures with its own f_p.
    let caps = |i: usize| areas[i].rows.iter().map(|r| r.captures).collect::<Vec<_>>();
    assert_eq!(caps(0), caps(1));
    assert_eq!(caps(1), caps(2));
    let f = |i: usize| areas[i].rows.iter().map(|r| r.f_p).collect::<Vec<_>>();
    assert_ne!(f(0), f(2), "the plaza and student_center score differently");
    assert_eq!(
        areas[0].rate(&areas[0].rows[0]),
        areas[0].rows[0].captures as f64 / 2.0
    );
    // A bad plan is refused before any episode runs.
    let bad = ValidationPlan {
        resamples: 0,
        ..plan
    };
    let e = validate_targets(
        &db,
        &scenario,
        &ModelChoice::default(),
        &all,
        &bad,
        &|_, _| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("--resamples: 0"), "{e}");
}

/// Issue 23's point 4 through the command: on campus's plaza area (chasing police, 10
/// episodes, size 3) iris+iris+iris and firefly+iris+iris tie at the top f_p with 5 and 8
/// captures; the sentence names the tied one with more captures as the model's best, so a
/// "yes" never quotes two different rates, and a top-1 that is undefined in every
/// resample says so instead of "NaN%".
#[test]
fn validate_models_top1_sentence_agrees_with_itself_on_an_f_p_tie() {
    let run = |map: &str, area: &str, format: &str| {
        let o = mixrl(&[
            "validate-model",
            "--map",
            map,
            "--area",
            area,
            "--size",
            "3..3",
            "--episodes",
            "10",
            "--police",
            "chase",
            "--format",
            format,
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        stdout(&o)
    };
    let rows = csv_rows(&run("campus", "risman_plaza", "csv"));
    let f = |r: &crate::util::Row| r["f_p"].parse::<f64>().unwrap();
    let top = rows.iter().map(f).fold(0.0, f64::max);
    let tied: Vec<_> = rows.iter().filter(|r| f(r) == top).collect();
    assert_eq!(
        tied.len(),
        2,
        "two compositions tie at the top f_p: {rows:?}"
    );
    let caps = |r: &crate::util::Row| r["captures"].parse::<u64>().unwrap();
    assert_ne!(caps(tied[0]), caps(tied[1]), "with different captures");
    let best = *tied.iter().max_by_key(|r| caps(r)).unwrap();
    let pct = format!("{:.1}%", 100.0 * caps(best) as f64 / 10.0);
    let want = format!(
        "top-1 agreement: yes (the model's best, {c}, captures in {pct}; the most successful, {c}, in {pct})",
        c = best["composition"]
    );
    let text = run("campus", "risman_plaza", "table");
    assert!(text.contains(&want), "{want}\n{text}");
    let flat = run("student_center", "student_center", "table");
    assert!(
        flat.contains("top-1 agreement: undefined (constant success)"),
        "{flat}"
    );
    assert!(!flat.contains("NaN"), "{flat}");
}
