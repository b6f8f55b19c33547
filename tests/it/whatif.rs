//! `mixrl whatif`: degradations, sweeps, plots and their bad input.

use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout};

#[test]
fn husky_sensor_failure_leaves_student_center_without_a_proficient_pair() {
    // Drones cannot see under cover; with the Huskies' sensors gone nobody can.
    let o = mixrl(&[
        "whatif",
        "teams",
        "--map",
        "student_center",
        "--degrade",
        "husky.obs_radius=0",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = stdout(&o);
    let degraded: Vec<&str> = out.lines().filter(|l| l.starts_with("degraded,")).collect();
    assert!(!degraded.is_empty());
    for l in degraded {
        assert!(l.ends_with(",0,false,v1,"), "{l}");
    }
    assert!(out
        .lines()
        .any(|l| l.starts_with("baseline,") && l.ends_with(",true,v1,")));
    assert!(stderr(&o).contains("student_center/student_center"));
}

#[test]
fn per_terrain_degradation_only_touches_that_terrain() {
    // On the plaza, slowing the iris only in the forest (4 % of the area) hurts the best
    // pair less than slowing it everywhere.
    let f = |spec: &str| -> f64 {
        let o = mixrl(&[
            "whatif",
            "teams",
            "--degrade",
            spec,
            "--format",
            "csv",
            "--top",
            "1",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let out = stdout(&o);
        let rows = csv_rows(&out);
        let r = rows.iter().find(|r| r["scenario"] == "degraded").unwrap();
        r["f_p"].parse().unwrap()
    };
    let forest = f("iris.forest.v_max=0.2");
    let all = f("iris.v_max=0.2");
    let none = f("iris.v_max=1");
    assert!(
        all < forest && forest <= none,
        "all {all} forest {forest} none {none}"
    );
}

#[test]
fn sweep_writes_one_row_per_step_and_area_and_a_plot() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("sweep.svg");
    let csv = dir.path().join("sweep.csv");
    let o = mixrl(&[
        "whatif",
        "teams",
        "--sweep",
        "iris.v_max=0.1..1.0:10",
        "--format",
        "csv",
        "--plot",
        svg.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text.lines().next(),
        Some("factor,map,area,robots,types,f_p,proficient,model,model_file")
    );
    let rows = csv_rows(&text);
    assert_eq!(rows.len(), 10);
    let factors: Vec<f64> = rows.iter().map(|r| r["factor"].parse().unwrap()).collect();
    assert!((factors[0] - 0.1).abs() < 1e-12 && (factors[9] - 1.0).abs() < 1e-12);
    let fps: Vec<f64> = rows.iter().map(|r| r["f_p"].parse().unwrap()).collect();
    assert!(
        fps.windows(2).all(|w| w[1] >= w[0]),
        "best f_p falls as the iris speeds up: {fps:?}"
    );
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
    assert!(s.contains("firefly+iris"));
    // Factors as written (0, 0.5, 1; not 0.500000 / 1.00000), and a table by default.
    let o = mixrl(&[
        "whatif",
        "teams",
        "--sweep",
        "iris.v_max=0..1:3",
        "--format",
        "csv",
    ]);
    let f: Vec<String> = csv_rows(&stdout(&o))
        .iter()
        .map(|r| r["factor"].clone())
        .collect();
    assert_eq!(f, ["0", "0.5", "1"]);
    let o = mixrl(&[
        "whatif",
        "plan",
        "--sweep",
        "iris.v_max=0..1:3",
        "--format",
        "csv",
    ]);
    let f: Vec<String> = csv_rows(&stdout(&o))
        .iter()
        .map(|r| r["factor"].clone())
        .collect();
    assert_eq!(f[0], "0");
    assert!(f.contains(&"0.5".to_string()) && f.contains(&"1".to_string()));
    for cmd in ["teams", "plan"] {
        let t = stdout(&mixrl(&["whatif", cmd, "--sweep", "iris.v_max=0..1:3"]));
        assert!(t.starts_with("what if: iris.v_max, "), "{t}");
        assert!(!t.contains("\nfactor,"), "a table, not CSV: {t}");
    }
}

/// The what-if table names the robots, not only their types: two firefly+husky pairs
/// are two different teams.
#[test]
fn whatif_teams_names_the_robots() {
    let t = stdout(&mixrl(&["whatif", "teams", "--degrade", "husky.v_max=0.5"]));
    assert!(t.contains("police1+police3 (firefly+husky)"), "{t}");
    assert!(t.contains("police1+police4 (firefly+husky)"), "{t}");
}

#[test]
fn whatif_plan_side_by_side() {
    let o = mixrl(&[
        "whatif",
        "plan",
        "--degrade",
        "iris.v_max=0.8",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(
        out.lines().filter(|l| l.starts_with("baseline,")).count(),
        3
    );
    assert_eq!(
        out.lines().filter(|l| l.starts_with("degraded,")).count(),
        3
    );
}

#[test]
fn whatif_bad_input() {
    assert_error(
        &mixrl(&["whatif", "teams", "--degrade", "tank.v_max=0.5"]),
        &["--degrade", "unknown robot type 'tank'"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--degrade", "iris.lava.v_max=0.5"]),
        &["--degrade", "unknown terrain 'lava'"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--degrade", "iris.speed=0.5"]),
        &["--degrade", "unknown field 'speed'"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--degrade", "iris.v_max=NaN"]),
        &["--degrade", "NaN"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--degrade", "iris.v_max=-1"]),
        &["--degrade"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--degrade", "iris.v_max"]),
        &["--degrade"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--sweep", "iris.v_max=1..0.1"]),
        &["--sweep"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--sweep", "iris.v_max=0.1..1:0"]),
        &["--sweep"],
    );
    assert_error(
        &mixrl(&["whatif", "teams", "--sweep", "iris.v_max=a..1:5"]),
        &["--sweep"],
    );
    assert_error(&mixrl(&["whatif", "teams"]), &["--degrade"]);
    assert_error(
        &mixrl(&[
            "whatif",
            "plan",
            "--degrade",
            "iris.v_max=0.5",
            "--area",
            "gym",
        ]),
        &["--area: ", "gym"],
    );
    assert_error(
        &mixrl(&[
            "whatif",
            "plan",
            "--degrade",
            "iris.v_max=0.5",
            "--map",
            "library",
        ]),
        &["no [depot]"],
    );
    assert_error(
        &mixrl(&["whatif", "plan", "--degrade", "husky.accel=0"]),
        &["--degrade", "accel"],
    );
}

#[test]
fn sweeps_are_library_calls_with_typed_steps_and_curves() {
    use mixrl::db::{DataDir, Scenario, Sweep};
    use mixrl::query::{plan_sweep, teams_sweep, PlanQuery, TeamsJob, TeamsRequest};
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let scenario = Scenario::default();
    // Fireflies standing still leave the campus plan infeasible; at half speed and
    // full speed every area has a team, and the curves follow each area's f_p.
    let sw = Sweep::parse("firefly.v_max=0..1:3", &db).unwrap();
    let q = PlanQuery::new("campus", "campus");
    let p = plan_sweep(&q, &data, &scenario, &db, &sw).unwrap();
    assert_eq!(p.steps.len(), 3);
    assert!(!p.steps[0].planned);
    assert!(p.steps[0].rows.iter().all(|r| r.size == 0 && r.f_p == 0.0));
    assert!(p.steps[1].planned && p.steps[2].planned);
    assert_eq!(p.curves.len(), 3);
    for (ai, c) in p.curves.iter().enumerate() {
        assert_eq!(c.points.len(), 3);
        assert_eq!(c.points[0], (0.0, 0.0));
        assert_eq!(c.points[2], (1.0, p.steps[2].rows[ai].f_p));
        assert_eq!(c.area, p.steps[2].rows[ai].area);
    }
    // Slower fireflies never make the campus plaza's best team better.
    let plaza = &p.curves[0].points;
    assert!(plaza[1].1 <= plaza[2].1, "{plaza:?}");

    // The best pair on the plaza without the Iris's sensor: one row per step and area,
    // and a curve per composition that was best at some step, scored at every step.
    let sw = Sweep::parse("iris.obs_radius=0..1:5", &db).unwrap();
    let job = TeamsJob::load(
        &TeamsRequest::new("risman_plaza", "paper"),
        &data,
        &db,
        &scenario,
    )
    .unwrap();
    let t = teams_sweep(&job, &db, &sw).unwrap();
    assert_eq!(t.rows.len(), 5);
    for (row, f) in t.rows.iter().zip([0.0, 0.25, 0.5, 0.75, 1.0]) {
        assert_eq!(row.factor, f);
        let best = row.best.as_ref().unwrap();
        let curve = t
            .curves
            .iter()
            .find(|c| c.label == best.types.join("+"))
            .unwrap();
        let at = curve.points.iter().find(|p| p.0 == f).unwrap();
        assert_eq!(
            at.1, best.f_p,
            "the curve scores the best team as the ranking did"
        );
    }
}

#[test]
fn whatif_plan_answers_no_with_1_and_refuses_an_unplannable_request_with_2_as_plan_does() {
    // Degraded fireflies that cannot move leave the areas uncovered: an answer, exit 1.
    let no = mixrl(&["whatif", "plan", "--degrade", "firefly.v_max=0"]);
    assert_eq!(no.status.code(), Some(1), "{}", stderr(&no));
    assert!(stdout(&no).contains("infeasible"), "{}", stdout(&no));
    // A request plan itself refuses (xi above every library team) is refused the same
    // way before any degradation: exit 2, one line, the same reason.
    let plan = mixrl(&["plan", "--xi", "0.55"]);
    let whatif = mixrl(&[
        "whatif",
        "plan",
        "--xi",
        "0.55",
        "--degrade",
        "iris.v_max=0.5",
    ]);
    assert_error(
        &whatif,
        &[
            "library: best f_p 0.545258 <= xi 0.55",
            "before any degradation",
        ],
    );
    assert_eq!(plan.status.code(), whatif.status.code());
    assert!(
        stderr(&whatif).starts_with(stderr(&plan).trim_end()),
        "{}",
        stderr(&whatif)
    );
}

/// The side-by-side what-ifs are library calls too: `teams_whatif` and `plan_whatif`
/// return both sides as values, the rows tagged by side, the answer a boolean.
#[test]
fn side_by_side_whatifs_are_library_calls_with_typed_sides() {
    use mixrl::db::{DataDir, Degradation, Scenario};
    use mixrl::optimize::PlanOutcome;
    use mixrl::query::{plan_whatif, teams_whatif, PlanQuery, TeamsJob, TeamsRequest, WhatIfSide};
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let scenario = Scenario::default();
    let mut deg = db.clone();
    Degradation::parse("firefly.v_max=0", &db)
        .unwrap()
        .apply(&mut deg)
        .unwrap();
    // Fireflies standing still: campus has a plan before and none after.
    let q = PlanQuery::new("campus", "campus");
    let p = plan_whatif(&q, &data, &scenario, &db, &deg).unwrap();
    assert!(matches!(p.baseline.outcome, PlanOutcome::Planned(_)));
    assert!(matches!(p.degraded.outcome, PlanOutcome::Infeasible(_)));
    assert_eq!(p.baseline.rows(&db).len(), 3);
    assert!(p.degraded.rows(&deg).is_empty());
    // The plaza's ranking: the degraded side never scores a team higher.
    let job = TeamsJob::load(
        &TeamsRequest::new("risman_plaza", "paper"),
        &data,
        &db,
        &scenario,
    )
    .unwrap();
    let t = teams_whatif(&job, &db, &deg).unwrap();
    let rows = t.rows(&job, &db, &deg);
    let side = |s: WhatIfSide| rows.iter().filter(move |r| r.0 == s).map(|r| &r.1);
    assert_eq!(
        side(WhatIfSide::Baseline).count(),
        side(WhatIfSide::Degraded).count()
    );
    let best = |s| side(s).map(|r| r.f_p).fold(0.0, f64::max);
    assert!(best(WhatIfSide::Degraded) < best(WhatIfSide::Baseline));
    assert_eq!(
        t.degraded_proficient(),
        t.degraded.iter().all(|r| r.ranking.any_proficient())
    );
    assert_eq!(
        [WhatIfSide::Baseline.name(), WhatIfSide::Degraded.name()],
        ["baseline", "degraded"]
    );
}
