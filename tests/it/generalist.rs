//! `mixrl eval --policy`: a generalist policy file run by a team it never saw.

use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout, Row};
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

/// The model judged by learned police (issue 25's point 5): `validate-model --policy`
/// runs every composition with the policy file; each composition's captures are those
/// `eval --policy` gives a team of those types on the same episodes (composition k's
/// seed is `episode_seed(seed, k)`), and the table names the learned police.
#[test]
fn validate_model_judges_the_model_by_a_policy_file() {
    let tmp = tempfile::tempdir().unwrap();
    let p = policy_file(tmp.path());
    let p = p.to_str().unwrap();
    let base = [
        "validate-model",
        "--policy",
        p,
        "--map",
        "risman_plaza",
        "--size",
        "2..2",
        "--episodes",
        "3",
    ];
    let o = mixrl(&[&base[..], &["--format", "csv"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = csv_rows(&stdout(&o));
    // The paper fleet's robots of each type, for the teams eval runs.
    let ids = |types: &str| -> Option<&str> {
        Some(match types {
            "firefly+iris" => "police1,police2",
            "firefly+husky" => "police1,police3",
            "iris+husky" => "police2,police3",
            "husky+husky" => "police3,police4",
            _ => return None,
        })
    };
    let mut checked = 0;
    for (k, r) in rows.iter().enumerate() {
        let Some(team) = ids(&r["composition"]) else {
            continue;
        };
        let seed = mixrl::sim::episode_seed(0, k as u64).to_string();
        let e = mixrl(&[
            "eval",
            "--policy",
            p,
            "--map",
            "risman_plaza",
            "--team",
            team,
            "--episodes",
            "3",
            "--seed",
            &seed,
            "--format",
            "csv",
        ]);
        assert_eq!(e.status.code(), Some(0), "{}", stderr(&e));
        assert_eq!(
            csv_rows(&stdout(&e))[0]["captures"],
            r["captures"],
            "{}",
            r["composition"]
        );
        checked += 1;
    }
    assert_eq!(checked, 4, "{rows:?}");
    let t = mixrl(&base);
    assert!(
        stdout(&t).contains(&format!(
            "beside learned (policy {p}) capture rate, 3 episodes"
        )),
        "{}",
        stdout(&t)
    );
    let both = mixrl(&[&base[..], &["--police", "chase"]].concat());
    assert_error(&both, &["--policy", "--police"]);
}

/// The bundled generalist, by name, on a map and a fleet written after it was trained:
/// a layout made by code and a robot type `owl` (a slow drone with a long sight) added
/// to the data files; its capture rate is reported and it is the file's.
#[test]
fn the_bundled_generalist_runs_a_user_map_and_a_new_robot_type() {
    let tmp = crate::util::scratch_data();
    let data = tmp.path().join("data");
    let caps = data.join("capabilities");
    let append = |f: &str, text: &str| {
        let old = std::fs::read_to_string(caps.join(f)).unwrap();
        std::fs::write(caps.join(f), old + text).unwrap();
    };
    append("robots.csv", "owl,uav,0.4,a slow drone with a long sight\n");
    let rows: String = ["open", "road", "forest", "covered", "building", "water"]
        .iter()
        .map(|t| format!("owl,{t},1.5,0.5,{}\n", if *t == "covered" { 0 } else { 60 }))
        .collect();
    append("capabilities.csv", &rows);
    std::fs::write(
        data.join("fleets/mine.csv"),
        "id,robot\nhawk,owl\np2,iris\n",
    )
    .unwrap();
    let db = mixrl::db::DataDir::resolve(Some(&data))
        .unwrap()
        .database()
        .unwrap();
    let map = mixrl::db::generated_map(&db, 9_001, "mine").unwrap();
    let text = mixrl::db::Sketch::of_map(&map, &db).to_toml();
    std::fs::write(data.join("maps/mine.toml"), text).unwrap();
    let d = data.to_str().unwrap();
    let eval = |policy: &str| {
        let team = ["--map", "mine", "--fleet", "mine", "--team", "hawk,p2"];
        let rest = ["--episodes", "20", "--format", "csv"];
        mixrl(
            &[
                &["eval", "--policy", policy, "--data-dir", d][..],
                &team,
                &rest,
            ]
            .concat(),
        )
    };
    let o = eval("generalist");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r = &csv_rows(&stdout(&o))[0];
    assert_eq!(
        (r["map"].as_str(), r["types"].as_str()),
        ("mine", "owl+iris")
    );
    let rate: f64 = r["success_rate"].parse().unwrap();
    let captures: f64 = r["captures"].parse().unwrap();
    assert_eq!(rate, captures / 20.0);
    // The name is the bundled file: the same episodes by its path give the same captures.
    let file = data.join("policies/generalist.safetensors");
    let by_path = eval(file.to_str().unwrap());
    assert_eq!(csv_rows(&stdout(&by_path))[0]["captures"], r["captures"]);
    assert_error(
        &mixrl(&["eval", "--policy", "nobody", "--episodes", "2"]),
        &["--policy: unknown policy 'nobody'", "generalist"],
    );
}

/// `eval --policy --fault`: a fault reaches the simulator (every police robot stopped
/// from the start captures nothing, where the same team without it captures), a late
/// fault changes fewer episodes than an early one, and a bad spec is refused naming it.
#[test]
fn eval_with_a_fault_runs_the_struck_robots_degraded() {
    let run = |faults: &[&str]| {
        let mut args = vec![
            "eval",
            "--policy",
            "generalist",
            "--map",
            "risman_plaza",
            "--fleet",
            "paper",
            "--team",
            "police1,police2",
            "--episodes",
            "12",
            "--format",
            "csv",
        ];
        for f in faults {
            args.extend(["--fault", f]);
        }
        let o = mixrl(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let r = csv_rows(&stdout(&o)).remove(0);
        (r["captures"].parse::<u64>().unwrap(), r["faults"].clone())
    };
    let (clean, none) = run(&[]);
    assert!(
        clean >= 6,
        "the bundled generalist with firefly+iris on the plaza: {clean}/12"
    );
    assert_eq!(none, "");
    let stopped = ["firefly.v_max=0@0s", "iris.v_max=0@0s"];
    let (frozen, label) = run(&stopped);
    assert_eq!(frozen, 0);
    assert_eq!(label, "firefly.v_max=0@0s;iris.v_max=0@0s");
    // A fault after every episode has ended is no fault.
    let (late, _) = run(&["firefly.v_max=0@9999s", "iris.v_max=0@9999s"]);
    assert_eq!(late, clean);
    assert_error(
        &mixrl(&[
            "eval",
            "--policy",
            "generalist",
            "--fault",
            "iris.speed=0.5@2s",
        ]),
        &["--fault", "speed"],
    );
    assert_error(
        &mixrl(&["eval", "--run", "nowhere", "--fault", "iris.v_max=0.5@2s"]),
        &["--fault", "--policy"],
    );
}

/// `validate-plan` (issue 25's point 6): every case lists every composition of its
/// size the fleet can field, once, with the planner's pick flagged and the model's
/// order; a plan case's pick is `plan`'s team for the area; the verdict follows the
/// captures.
#[test]
fn validate_plan_judges_the_planners_pick_against_every_other_team() {
    let tmp = tempfile::tempdir().unwrap();
    let summary = tmp.path().join("cases.csv");
    let o = mixrl(&[
        "validate-plan",
        "--maps",
        "library",
        "--size",
        "2",
        "--episodes",
        "6",
        "--format",
        "csv",
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = csv_rows(&stdout(&o));
    let teams: Vec<&Row> = rows.iter().filter(|r| r["source"] == "teams").collect();
    // The campus fleet (3 fireflies, 3 irises, 6 huskies) fields all 6 pairs.
    assert_eq!(teams.len(), 6);
    assert_eq!(teams.iter().filter(|r| r["pick"] == "true").count(), 1);
    let f_p: Vec<f64> = teams.iter().map(|r| r["f_p"].parse().unwrap()).collect();
    assert!(
        f_p.windows(2).all(|w| w[0] >= w[1]),
        "f_p descending: {f_p:?}"
    );
    let picked = teams.iter().find(|r| r["pick"] == "true").unwrap();
    assert_eq!(picked["f_p"].parse::<f64>().unwrap(), f_p[0]);
    // The campus plan: one case per area, its pick the plan's composition.
    let plan = mixrl(&[
        "plan", "--map", "campus", "--fleet", "campus", "--format", "csv",
    ]);
    let planned = csv_rows(&stdout(&plan));
    let cases = csv_rows(&std::fs::read_to_string(&summary).unwrap());
    let plan_cases: Vec<&Row> = cases.iter().filter(|r| r["source"] == "plan").collect();
    assert_eq!(plan_cases.len(), planned.len());
    for (c, p) in plan_cases.iter().zip(&planned) {
        assert_eq!(c["area"], p["area"]);
        assert_eq!(c["run_map"], p["area"]);
        let mut a: Vec<&str> = c["pick"].split('+').collect();
        let mut b: Vec<&str> = p["types"].split('+').collect();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
    }
    for c in &cases {
        let (pick, best): (u64, Option<u64>) = (
            c["pick_learned"].parse().unwrap(),
            c["best_other_learned_captures"].parse().ok(),
        );
        let holds = best.is_none_or(|b| pick >= b);
        assert_eq!(
            c["verdict"] == "holds",
            holds && c["verdict"] != "no-capture",
            "{c:?}"
        );
    }
    assert_error(
        &mixrl(&["validate-plan", "--maps", "library", "--size", "7"]),
        &["--size", "1 to 6"],
    );
}

/// The held-out robot type's data directory (docs/generalist/owl) is the bundled data
/// plus the `owl` type: its maps and every bundled row are the bundled files', so its
/// specialists and the generalist's owl teams run on the bundled maps and robots.
#[test]
fn the_owl_data_directory_is_the_bundled_data_plus_one_type() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let (owl, data) = (root.join("docs/generalist/owl"), root.join("data"));
    let read = |p: std::path::PathBuf| std::fs::read_to_string(&p).unwrap();
    for m in ["risman_plaza", "student_center", "library"] {
        let f = format!("maps/{m}.toml");
        assert_eq!(read(owl.join(&f)), read(data.join(&f)), "{f}");
    }
    for f in ["terrains.csv", "fitted_model.toml"] {
        let f = format!("capabilities/{f}");
        assert_eq!(read(owl.join(&f)), read(data.join(&f)), "{f}");
    }
    for f in ["robots.csv", "capabilities.csv"] {
        let f = format!("capabilities/{f}");
        let (mine, bundled) = (read(owl.join(&f)), read(data.join(&f)));
        let extra = mine.strip_prefix(bundled.as_str()).expect(&f);
        assert!(extra.lines().all(|l| l.starts_with("owl,")), "{f}: {extra}");
        assert!(!extra.is_empty(), "{f}");
    }
    let db = mixrl::db::DataDir::resolve(Some(&owl))
        .unwrap()
        .database()
        .unwrap();
    assert!(db.robot_by_name("owl").is_some());
}

/// `simulate --policy` (issue 25's point 8): the bundled generalist plays a team of a
/// fleet on a map on `eval --policy`'s episodes (the same captures), episode 0 records
/// a replay `mixrl replay` reads, and a run directory given as `--policy` is still
/// `--run`, refused with a map of its own.
#[test]
fn simulate_runs_the_generalist_and_records_a_replay() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("g.json");
    let team = [
        "--map",
        "student_center",
        "--team",
        "police1,police2",
        "--episodes",
        "8",
    ];
    let sim = mixrl(
        &[
            &["simulate", "--policy", "generalist", "--format", "csv"][..],
            &team,
            &["--record", rec.to_str().unwrap()],
        ]
        .concat(),
    );
    assert_eq!(sim.status.code(), Some(0), "{}", stderr(&sim));
    let rows = csv_rows(&stdout(&sim));
    let eval = mixrl(
        &[
            &["eval", "--policy", "generalist", "--format", "csv"][..],
            &team,
        ]
        .concat(),
    );
    let e = &csv_rows(&stdout(&eval))[0];
    let rate: f64 = rows[0]["success_rate"].parse().unwrap();
    assert_eq!(rate * 8.0, e["captures"].parse::<f64>().unwrap());
    assert_eq!(rows.len(), 2);
    let replay: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    assert_eq!(replay["map"], "student_center");
    assert_eq!(replay["agents"][1]["robot"], "iris");
    let html = tmp.path().join("g.html");
    let o = mixrl(&[
        "replay",
        rec.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let run = tmp.path().join("r");
    crate::util::tiny_run(&run, 2, 4, &[]);
    let r = run.to_str().unwrap();
    assert_error(
        &mixrl(&["simulate", "--policy", r, "--map", "library"]),
        &["--map", "not with --run", "run directory"],
    );
    assert_error(
        &mixrl(&[
            "simulate",
            "--policy",
            "generalist",
            "--scenario",
            "x.toml",
            "--team",
            "police1,police2",
        ]),
        &["--scenario", "not with --policy"],
    );
    assert_error(
        &mixrl(&["simulate", "--run", r, "--fault", "iris.v_max=0.5@1s"]),
        &["--fault", "--run"],
    );
}

/// `simulate --fault` reaches the simulator for the scripted police and the generalist
/// alike: every police robot stopped from the start captures nothing, where the same
/// team without the faults captures.
#[test]
fn simulate_with_faults_stops_the_struck_robots() {
    let frozen = |who: &[&str], faults: bool| {
        let mut args = vec!["simulate", "--team", "police1,police2", "--episodes", "6"];
        args.extend(who);
        if faults {
            args.extend([
                "--fault",
                "firefly.v_max=0@0s",
                "--fault",
                "iris.v_max=0@0s",
            ]);
        }
        let o = mixrl(&[&args[..], &["--format", "csv"]].concat());
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        csv_rows(&stdout(&o))[0]["success_rate"]
            .parse::<f64>()
            .unwrap()
    };
    for who in [&[][..], &["--policy", "generalist"][..]] {
        assert!(
            frozen(who, false) > 0.0,
            "{who:?} captures without the faults"
        );
        assert_eq!(frozen(who, true), 0.0, "{who:?} with every robot stopped");
    }
}
