//! `plan` against brute force, the LP bound and duals, and the `plan`/`travel` commands.

use std::path::Path;

use proptest::prelude::*;

use mixrl::db::{DataDir, Database, Fleet, Map, RobotTypeId};
use mixrl::optimize::{
    plan, relax, Goal, PlanOutcome, PlanProblem, PlanRequest, SolverKind, TravelTable,
};

use crate::util::{assert_error, csv_rows, mixrl, stderr, stdout, without_model};

/// Database, map, fleet rows, quorum, k_max, ξ, τ, allow_uncovered.
type Instance = (
    Database,
    Map,
    Vec<(String, RobotTypeId)>,
    u32,
    u32,
    f64,
    f64,
    bool,
);

/// A random database (terrain 0 never solid) and a random map with a depot.
fn instance() -> impl Strategy<Value = Instance> {
    (crate::gen::database(3, 3, 12.0), 2u32..6, 2u32..6, 1usize..=3, any::<u64>())
        .prop_map(|(db, w, h, n_areas, seed)| {
            let terrains = db.terrains().to_vec();
            // A deterministic pseudo-random grid from the seed.
            let mut s = seed | 1;
            let mut next = move |m: u32| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % u64::from(m)) as u32
            };
            let mut grid: Vec<Vec<char>> = (0..h)
                .map(|_| (0..w).map(|_| terrains[next(terrains.len() as u32) as usize].glyph).collect())
                .collect();
            let mut areas = String::new();
            let mut special = vec![(0u32, 0u32)];
            for a in 0..n_areas {
                let (x0, y0) = (next(w), next(h));
                let (x1, y1) = (x0 + next(w - x0), y0 + next(h - y0));
                let (ex, ey) = (x0 + next(x1 - x0 + 1), y0 + next(y1 - y0 + 1));
                special.push((ex, ey));
                areas += &format!("[[areas]]\nname = \"a{a}\"\nx0 = {x0}\ny0 = {y0}\nx1 = {x1}\ny1 = {y1}\nentry = [{ex}, {ey}]\n");
            }
            let depot = (next(w), next(h));
            special.push(depot);
            for (x, y) in special {
                grid[y as usize][x as usize] = terrains[0].glyph;
            }
            let rows: Vec<String> = grid.iter().map(|r| r.iter().collect()).collect();
            let text = format!(
                "name = \"r\"\ncell_size = 1.5\ngrid = \"\"\"\n{}\n\"\"\"\n{areas}[[sois]]\nname = \"s\"\nx = 0\ny = 0\n\
                 [[police_spawns]]\nx = 0\ny = 0\n[[criminal_spawns]]\nx = 0\ny = 0\n[depot]\nx = {}\ny = {}\n",
                rows.join("\n"),
                depot.0,
                depot.1
            );
            let map = Map::parse(Path::new("r.toml"), &text, &db).unwrap();
            (db, map)
        })
        .prop_flat_map(|(db, map)| {
            let police: Vec<RobotTypeId> = db.robot_ids().filter(|&r| r != db.target()).collect();
            let fleet = prop::collection::vec(prop::sample::select(police), 1..=7)
                .prop_map(|t| t.into_iter().enumerate().map(|(i, t)| (format!("p{i}"), t)).collect::<Vec<_>>());
            (Just(db), Just(map), fleet, 1u32..=2, 2u32..=4, 0.0f64..0.4, 5.0f64..120.0, any::<bool>())
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(250))]

    #[test]
    fn plan_equals_brute_force((db, map, robots, q, kmax, xi, tau, allow) in instance()) {
        let fleet = Fleet::new("f", &db, robots).unwrap();
        let travel = TravelTable::new(&map, &db).unwrap();
        let req = PlanRequest {
            areas: (0..map.areas.len()).collect(),
            min_size: q,
            max_size: kmax.max(q),
            xi,
            quorum: q,
            tau_s: tau,
            allow_uncovered: allow,
        };
        let problem = PlanProblem::new(&db, &map, &travel, &fleet, req).unwrap();
        let brute = problem.brute_force();
        let got = plan(&problem, SolverKind::Microlp, None).unwrap();
        let n = problem.areas.len();
        match (got, brute) {
            (PlanOutcome::Infeasible(why), b) => {
                prop_assert!(!allow);
                prop_assert!(b.as_ref().is_none_or(|(c, _, _)| *c < n), "brute force covers all: {:?}", b);
                prop_assert!(!why.is_empty());
            }
            (PlanOutcome::Planned(p), Some((covered, obj, _))) => {
                prop_assert_eq!(p.chosen.iter().flatten().count(), covered);
                if !allow { prop_assert_eq!(covered, n); }
                let tol = 1e-9 * obj.abs().max(1.0);
                prop_assert!((p.objective - obj).abs() <= tol, "milp {} brute {}", p.objective, obj);
                if let Some(lp) = &p.lp {
                    prop_assert!(lp.bound >= p.objective - 1e-6 * obj.abs().max(1.0), "lp {} < milp {}", lp.bound, p.objective);
                }
            }
            (PlanOutcome::Planned(p), None) => prop_assert!(false, "planned {:?} but brute force infeasible", p.chosen),
        }
    }
}

fn campus() -> (Database, Map, Fleet) {
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let map = data.map("campus", &db).unwrap();
    let fleet = data.fleet("campus", &db).unwrap();
    (db, map, fleet)
}

fn campus_problem(kmax: u32, xi: f64) -> (Database, PlanProblem) {
    let (db, map, fleet) = campus();
    let travel = TravelTable::new(&map, &db).unwrap();
    let req = PlanRequest {
        areas: vec![0, 1, 2],
        min_size: 2,
        max_size: kmax,
        xi,
        quorum: 2,
        tau_s: 60.0,
        allow_uncovered: false,
    };
    let p = PlanProblem::new(&db, &map, &travel, &fleet, req).unwrap();
    (db, p)
}

#[test]
fn campus_plan_equals_brute_force() {
    for (kmax, xi) in [(4, 0.25), (3, 0.25), (2, 0.1), (4, 0.4)] {
        let (_, p) = campus_problem(kmax, xi);
        let brute = p.brute_force();
        match plan(&p, SolverKind::Microlp, None).unwrap() {
            PlanOutcome::Planned(pl) => {
                let (c, obj, _) = brute.unwrap();
                assert_eq!(c, 3);
                assert!(
                    (pl.objective - obj).abs() <= 1e-9 * obj.abs().max(1.0),
                    "kmax {kmax}: {} vs {obj}",
                    pl.objective
                );
            }
            PlanOutcome::Infeasible(_) => {
                assert!(brute.is_none_or(|b| b.0 < 3), "kmax {kmax} xi {xi}")
            }
        }
    }
}

#[test]
fn lp_duals_match_the_lp_objective_slope() {
    // The dual price of a type's fleet row is the LP objective's slope in that row's
    // right-hand side: compare it with a one-robot finite difference of the LP, which
    // bounds it from above for a concave piecewise-linear value function.
    let (db, p) = campus_problem(4, 0.25);
    let lp = relax(&p.column_model(), Goal::CoverAll).unwrap();
    for t in db.robot_ids().filter(|&t| t != db.target()) {
        let mut more = p.avail.clone();
        more[t.index()] += 1;
        let lp_more = relax(&p.with_avail(more).unwrap().column_model(), Goal::CoverAll).unwrap();
        let gain = lp_more.bound - lp.bound;
        let dual = lp.duals[t.index()];
        assert!(dual >= -1e-6, "{}: dual {dual}", db.robot(t).name);
        assert!(
            gain <= dual + 1e-5,
            "{}: finite gain {gain} above the dual {dual}",
            db.robot(t).name
        );
    }
}

#[test]
fn plan_cli_csv_rows_and_verification() {
    let o = mixrl(&["plan", "--format", "csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(
        out.lines().next(),
        Some("map,area,size,robots,types,f_p,log_f_p,t_q_s,model,model_file")
    );
    let rows = csv_rows(&out);
    assert_eq!(rows.len(), 3);
    let mut seen = std::collections::BTreeSet::new();
    for r in &rows {
        let f: f64 = r["f_p"].parse().unwrap();
        let lf: f64 = r["log_f_p"].parse().unwrap();
        assert!(f > 0.25 && (f.ln() - lf).abs() < 1e-12, "{r:?}");
        for id in r["robots"].split('+') {
            assert!(seen.insert(id.to_string()), "{id} in two teams");
        }
        assert_eq!(r["robots"].split('+').count().to_string(), r["size"]);
    }
}

#[test]
fn plan_infeasible_is_a_one_line_error_naming_areas() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan.csv");
    std::fs::write(&out, "kept\n").unwrap();
    let o = mixrl(&["plan", "--xi", "0.5", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("mixrl: error: campus: cannot cover every area (library cannot be covered"),
        "{err}"
    );
    assert!(
        err.contains("library: proficient alone") && err.contains("<= xi 0.5"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "kept\n",
        "the user's file is untouched"
    );
    let o = mixrl(&[
        "plan",
        "--xi",
        "0.5",
        "--allow-uncovered",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("campus,library,0,,,0,,,v1,"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn plan_bad_arguments() {
    assert_error(
        &mixrl(&["plan", "--area", "library,gym"]),
        &["--area: ", "gym"],
    );
    assert_error(&mixrl(&["plan", "--kmax", "1"]), &["--kmax", "quorum"]);
    assert_error(
        &mixrl(&["plan", "--size", "1..4"]),
        &["--size: 1", "quorum"],
    );
    assert_error(&mixrl(&["plan", "--size", "3..2"]), &["--size"]);
    assert_error(
        &mixrl(&["plan", "--size", "2..13"]),
        &["--size: 13", "(12)"],
    );
    assert_error(
        &mixrl(&["plan", "--map", "library"]),
        &["library.toml", "no [depot]"],
    );
    assert_error(&mixrl(&["plan", "--tau", "nan"]), &["--tau"]);
    assert_error(&mixrl(&["plan", "--xi=-0.1"]), &["--xi"]);
    assert_error(&mixrl(&["plan", "--area", "library,library"]), &["twice"]);
}

#[test]
fn plan_takes_size_and_area_as_teams_does_and_the_old_spellings_still_work() {
    let csv = |a: &[&str]| {
        let mut args = vec!["plan", "--format", "csv"];
        args.extend_from_slice(a);
        let o = mixrl(&args);
        assert_eq!(o.status.code(), Some(0), "{a:?}: {}", stderr(&o));
        stdout(&o)
    };
    // --size N plans teams of exactly N; MIN..K as --kmax K did.
    let threes = csv(&["--size", "3"]);
    let rows = csv_rows(&threes);
    assert!(rows.iter().all(|r| r["size"] == "3"), "{threes}");
    assert_eq!(csv(&["--size", "2..3"]), csv(&["--kmax", "3"]));
    let twos = csv(&["--size", "2", "--area", "risman_plaza,library"]);
    assert!(csv_rows(&twos).iter().all(|r| r["size"] == "2"), "{twos}");
    // One area, repeated or comma-separated, under --area or the old --areas.
    let one = csv(&["--area", "library"]);
    assert_eq!(csv_rows(&one).len(), 1);
    assert_eq!(one, csv(&["--areas", "library"]));
    assert_eq!(
        csv(&["--area", "library", "--area", "student_center"]),
        csv(&["--area", "library,student_center"])
    );
    assert_error(
        &mixrl(&["plan", "--size", "3", "--kmax", "4"]),
        &["--size", "--kmax"],
    );
}

#[test]
fn plan_marginal_reports_every_police_type() {
    let o = mixrl(&["plan", "--marginal", "--format", "csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let rows = csv_rows(&out);
    let types: Vec<&str> = rows.iter().map(|r| r["robot_type"].as_str()).collect();
    assert_eq!(types, ["firefly", "iris", "husky"]);
    // One more robot never lowers the optimum.
    for r in &rows {
        let plus: f64 = r["delta_objective_plus_one"].parse().unwrap();
        assert!(plus >= -1e-9, "{r:?}");
    }
}

#[test]
fn travel_cli_lists_every_type_and_area() {
    let o = mixrl(&["travel", "--map", "campus", "--format", "csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(out.lines().next(), Some("map,area,robot_type,travel_s"));
    assert_eq!(out.lines().count(), 1 + 3 * 3);
    for r in csv_rows(&out) {
        let t: f64 = r["travel_s"].parse().unwrap();
        assert!(t > 0.0 && t.is_finite(), "{r:?}");
    }
}

#[test]
fn plan_and_whatif_plan_take_the_calibrated_and_the_fitted_model() {
    let tmp = tempfile::tempdir().unwrap();
    let v1 = crate::util::v1_params_file(tmp.path());
    let csv = |extra: &[&str]| {
        let mut a = vec!["plan", "--format", "csv"];
        a.extend_from_slice(extra);
        let o = mixrl(&a);
        assert_eq!(o.status.code(), Some(0), "{extra:?}: {}", stderr(&o));
        stdout(&o)
    };
    // v1's parameters plan exactly as model v1.
    assert_eq!(
        without_model(&csv(&[])),
        without_model(&csv(&["--model", "fitted", "--table", &v1]))
    );
    // The bundled fitted parameters and the calibrated table change the plan's f_p.
    assert_ne!(csv(&[]), csv(&["--model", "fitted"]));
    assert_ne!(
        csv(&["--kmax", "3"]),
        csv(&["--kmax", "3", "--model", "calibrated"])
    );
    // The bundled table covers sizes 2 to 4, the default k_max.
    assert_ne!(csv(&[]), csv(&["--model", "calibrated"]));
    // A table of sizes 2 and 3 only: k_max 4 is refused, naming the gap.
    let bundled = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("data/capabilities/proficiency_table.csv"),
    )
    .unwrap();
    // The header and every line whose size column is not 4 (a line per row: no quoted
    // line breaks in the table).
    let rows = csv_rows(&bundled);
    assert_eq!(bundled.lines().count(), 1 + rows.len());
    let small: String = bundled
        .lines()
        .take(1)
        .chain(
            bundled
                .lines()
                .skip(1)
                .zip(&rows)
                .filter(|(_, r)| r["size"] != "4")
                .map(|(l, _)| l),
        )
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(small.len() < bundled.len(), "the bundled table has size 4");
    let table = tmp.path().join("sizes23.csv");
    std::fs::write(&table, small).unwrap();
    let o = mixrl(&[
        "plan",
        "--model",
        "calibrated",
        "--table",
        table.to_str().unwrap(),
    ]);
    crate::util::assert_error(&o, &["--model calibrated", "calibrate --size 2..4"]);
    let o = mixrl(&[
        "whatif",
        "plan",
        "--degrade",
        "iris.v_max=0.5",
        "--model",
        "fitted",
    ]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("objective sum ln f_p: baseline"),
        "{}",
        stdout(&o)
    );
}

/// `PlanRequest` checks itself (issue 23): the constructor and the problem refuse each
/// bad field by name, and an area past the map's is an error, not an index panic.
#[test]
fn a_plan_request_validates_itself() {
    let err = |r: mixrl::error::Result<PlanRequest>| r.unwrap_err().to_string();
    assert!(PlanRequest::new(vec![0], (2, 3), 0.1, 2, 60.0).is_ok());
    assert!(err(PlanRequest::new(vec![0], (2, 3), 0.1, 0, 60.0)).contains("quorum 0"));
    assert!(err(PlanRequest::new(vec![0], (1, 3), 0.1, 2, 60.0)).contains("sizes 1..3"));
    assert!(err(PlanRequest::new(vec![0], (3, 2), 0.1, 2, 60.0)).contains("sizes 3..2"));
    assert!(
        err(PlanRequest::new(vec![0], (2, 3), 1.0, 2, 60.0)).contains("xi: 1 is outside [0, 1)")
    );
    assert!(err(PlanRequest::new(vec![0], (2, 3), f64::NAN, 2, 60.0)).contains("xi"));
    assert!(err(PlanRequest::new(vec![0], (2, 3), 0.1, 2, 0.0)).contains("tau_s 0"));
    assert!(err(PlanRequest::new(vec![0], (2, 3), 0.1, 2, f64::NAN)).contains("tau_s NaN"));
    assert!(err(PlanRequest::new(vec![1, 0, 1], (2, 3), 0.1, 2, 60.0))
        .contains("area 1 is listed twice"));
    assert!(
        PlanRequest::new(vec![0], (2, 3), 0.1, 2, f64::INFINITY).is_ok(),
        "τ = ∞: no response factor"
    );
    let (db, map, fleet) = campus();
    let travel = TravelTable::new(&map, &db).unwrap();
    let good = PlanRequest::new(vec![0, 1], (2, 3), 0.1, 2, 60.0).unwrap();
    let hand_built = PlanRequest {
        min_size: 4,
        ..good.clone()
    };
    let e = PlanProblem::new(&db, &map, &travel, &fleet, hand_built).unwrap_err();
    assert!(e.to_string().contains("sizes 4..3"), "{e}");
    let past = PlanRequest {
        areas: vec![0, 7],
        ..good
    };
    let e = PlanProblem::new(&db, &map, &travel, &fleet, past).unwrap_err();
    assert_eq!(
        e.to_string(),
        "plan request: area 7 is outside map 'campus' (3 areas)"
    );
}
