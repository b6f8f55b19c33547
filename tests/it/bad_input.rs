//! Bad input: one clear line naming file, line (or line:col) and field; never a panic.

use std::path::Path;

use mixrl::db::{Database, Fleet, Map};

use crate::util::{assert_error, csv_rows, data_dir, mixrl, scratch_data};

const T: &str = "terrain,glyph,solid_for,description\nopen,.,none,x\nwall,#,ground,y\n";
const R: &str =
    "robot,kind,body_radius,description\nuav,uav,0.3,\nugv,ugv,0.5,\ncriminal,ugv,0.4,\n";
const C: &str = "robot,terrain,v_max,accel,obs_radius\n\
uav,open,4,1,2\nuav,wall,4,1,2\nugv,open,1,0.1,1\nugv,wall,0,0,0\ncriminal,open,1,0.1,1\ncriminal,wall,0,0,0\n";

fn db_err(t: &str, r: &str, c: &str) -> String {
    Database::parse(
        (Path::new("t.csv"), t),
        (Path::new("r.csv"), r),
        (Path::new("c.csv"), c),
    )
    .unwrap_err()
    .to_string()
}

fn db() -> Database {
    Database::parse(
        (Path::new("t.csv"), T),
        (Path::new("r.csv"), R),
        (Path::new("c.csv"), C),
    )
    .unwrap()
}

const MAP: &str = r#"name = "m"
cell_size = 1.0
grid = """
..#.
....
"""
[[areas]]
name = "a"
x0 = 0
y0 = 0
x1 = 3
y1 = 1
entry = [0, 0]
[[sois]]
name = "s"
x = 3
y = 0
[[police_spawns]]
x = 0
y = 1
[[criminal_spawns]]
x = 3
y = 1
"#;

fn map_err(text: &str) -> String {
    Map::parse(Path::new("m.toml"), text, &db())
        .unwrap_err()
        .to_string()
}

#[test]
fn the_fixture_itself_is_valid() {
    let m = Map::parse(Path::new("m.toml"), MAP, &db()).unwrap();
    assert_eq!((m.width, m.height), (4, 2));
}

#[test]
fn unknown_glyph_names_line_and_column() {
    let e = map_err(&MAP.replace("....\n\"\"\"", "..x.\n\"\"\""));
    assert_eq!(
        e,
        "m.toml:5:3: grid: unknown glyph 'x' at cell x=2, y=1 (not in terrains.csv)"
    );
}

#[test]
fn ragged_grid_rows() {
    let e = map_err(&MAP.replace("....\n\"\"\"", "...\n\"\"\""));
    assert!(
        e.starts_with("m.toml:5:4: grid: ragged grid: row 1 has 3 cells, row 0 has 4"),
        "{e}"
    );
}

#[test]
fn missing_and_duplicate_capability_rows() {
    let e = db_err(T, R, &C.replace("ugv,wall,0,0,0\n", ""));
    assert!(
        e.starts_with("c.csv: robot: missing row for robot 'ugv' on terrain 'wall'"),
        "{e}"
    );
    let e = db_err(T, R, &format!("{C}uav,open,4,1,2\n"));
    assert!(
        e.starts_with("c.csv:8: terrain: duplicate row for uav on open (first on line 2)"),
        "{e}"
    );
}

#[test]
fn unknown_robot_or_terrain_in_capabilities() {
    let e = db_err(T, R, &C.replace("uav,open", "ufo,open"));
    assert!(
        e.starts_with("c.csv:2: robot: unknown robot type 'ufo'"),
        "{e}"
    );
    let e = db_err(T, R, &C.replace("uav,open", "uav,lava"));
    assert!(
        e.starts_with("c.csv:2: terrain: unknown terrain 'lava'"),
        "{e}"
    );
}

#[test]
fn negative_nan_infinite_and_malformed_numbers() {
    let e = db_err(T, R, &C.replace("uav,open,4,1,2", "uav,open,-4,1,2"));
    assert_eq!(e, "c.csv:2: v_max: -4 is negative");
    let e = db_err(T, R, &C.replace("uav,open,4,1,2", "uav,open,4,1,NaN"));
    assert_eq!(e, "c.csv:2: obs_radius: NaN is not a finite number");
    let e = db_err(T, R, &C.replace("uav,open,4,1,2", "uav,open,4,inf,2"));
    assert_eq!(e, "c.csv:2: accel: inf is not a finite number");
    let e = db_err(T, R, &C.replace("uav,open,4,1,2", "uav,open,fast,1,2"));
    assert!(e.starts_with("c.csv:2: v_max: "), "{e}");
    let e = db_err(T, &R.replace("ugv,ugv,0.5", "ugv,ugv,-0.5"), C);
    assert_eq!(e, "r.csv:3: body_radius: -0.5 is negative");
}

#[test]
fn malformed_csv_structure() {
    let e = db_err(T, R, &C.replace("uav,open,4,1,2", "uav,open,4,1"));
    assert!(
        e.starts_with("c.csv:2: row has 4 fields, the header has 5"),
        "{e}"
    );
    let e = db_err(T, R, &C.replace("v_max", "vmax"));
    assert!(e.starts_with("c.csv:1: vmax: header is"), "{e}");
    let e = db_err(&T.replace("open,.,none", "open,..,none"), R, C);
    assert!(e.starts_with("t.csv:2: glyph:"), "{e}");
    let e = db_err(&T.replace("wall,#,ground", "wall,#,sometimes"), R, C);
    assert!(e.starts_with("t.csv:3: solid_for: 'sometimes'"), "{e}");
    let e = db_err(T, &R.replace("criminal,ugv,0.4,\n", ""), C);
    assert!(e.starts_with("r.csv: robot: no 'criminal' row"), "{e}");
    let e = db_err(T, R, &C.replace("ugv,wall,0,0,0", "ugv,wall,1,0.1,0"));
    assert!(
        e.starts_with("c.csv:5: v_max: v_max of ugv on wall must be 0"),
        "{e}"
    );
}

#[test]
fn area_out_of_bounds_or_empty() {
    let e = map_err(&MAP.replace("x1 = 3", "x1 = 4"));
    assert!(
        e.starts_with("m.toml:7: areas[0].x1: 4 is outside the grid"),
        "{e}"
    );
    let e = map_err(&MAP.replace("x0 = 0", "x0 = 2").replace("x1 = 3", "x1 = 1"));
    assert!(
        e.starts_with("m.toml:7: areas[0].x1: area 'a' is empty"),
        "{e}"
    );
    let e = map_err(&MAP.replace("y0 = 0\nx1", "y0 = -1\nx1"));
    assert!(e.contains("areas[0].y0: -1 is outside the grid"), "{e}");
}

#[test]
fn soi_or_spawn_on_solid_terrain() {
    let e = map_err(&MAP.replace("x = 3\ny = 0", "x = 2\ny = 0"));
    assert!(
        e.starts_with("m.toml:14: sois[0]: cell [2, 0] is on solid terrain 'wall'"),
        "{e}"
    );
    let e = map_err(&MAP.replace(
        "[[police_spawns]]\nx = 0\ny = 1",
        "[[police_spawns]]\nx = 2\ny = 0",
    ));
    assert!(
        e.starts_with("m.toml:18: police_spawns[0]: cell [2, 0] is on solid terrain"),
        "{e}"
    );
}

#[test]
fn unknown_and_missing_map_keys() {
    let e = map_err(&MAP.replace("cell_size = 1.0", "cell_size = 1.0\nsize = 3"));
    assert!(
        e.starts_with("m.toml:3:") && e.contains("unknown field `size`"),
        "{e}"
    );
    let e = map_err(&MAP.replace("cell_size = 1.0\n", ""));
    assert!(e.contains("missing field `cell_size`"), "{e}");
    let e = map_err(&MAP.replace("cell_size = 1.0", "cell_size = nan"));
    assert!(e.starts_with("m.toml:2: cell_size:"), "{e}");
}

#[test]
fn more_than_255_terrains_or_robot_types_names_the_first_line_past_the_limit() {
    let mut t = "terrain,glyph,solid_for,description\n".to_string();
    for i in 0..300u32 {
        t += &format!("t{i},{},none,x\n", char::from_u32(0x4e00 + i).unwrap());
    }
    assert_eq!(
        db_err(&t, R, C),
        "t.csv:257: terrain: more than 255 terrains"
    );
    let mut r = R.to_string();
    for i in 0..300 {
        r += &format!("u{i},uav,0.3,x\n");
    }
    assert_eq!(
        db_err(T, &r, C),
        "r.csv:257: robot: more than 255 robot types"
    );
}

#[test]
fn fleet_unknown_robot_and_duplicate_id() {
    let db = db();
    let e = Fleet::parse(Path::new("f.csv"), "id,robot\np1,uav\np2,tank\n", &db).unwrap_err();
    assert_eq!(
        e.to_string(),
        "f.csv:3: robot: unknown robot type 'tank' (not in robots.csv)"
    );
    let e = Fleet::parse(Path::new("f.csv"), "id,robot\np1,uav\np1,ugv\n", &db).unwrap_err();
    assert_eq!(
        e.to_string(),
        "f.csv:3: id: duplicate id 'p1' (first on line 2)"
    );
    // A 100,000-robot fleet (the duplicate check is a hash set, not a scan per row) with
    // its one duplicate at the end, named with the first line.
    let mut big = "id,robot\n".to_string();
    for i in 0..100_000 {
        big += &format!("p{i},uav\n");
    }
    big += "p77,ugv\n";
    let e = Fleet::parse(Path::new("f.csv"), &big, &db).unwrap_err();
    assert_eq!(
        e.to_string(),
        "f.csv:100002: id: duplicate id 'p77' (first on line 79)"
    );
    let e = Fleet::parse(Path::new("f.csv"), "id,robot\np 1,uav\n", &db).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("f.csv:2: id: 'p 1' is not a valid id"),
        "{e}"
    );
    let e = Fleet::parse(Path::new("f.csv"), "id,robot\np1,criminal\n", &db).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("f.csv:2: robot: 'criminal' is the target type"),
        "{e}"
    );
}

#[test]
fn bad_bundled_files_through_the_cli() {
    let d = scratch_data();
    let data = d.path().join("data");
    let ds = data.to_str().unwrap();
    let caps = data.join("capabilities/capabilities.csv");
    let orig = std::fs::read_to_string(&caps).unwrap();
    std::fs::write(
        &caps,
        orig.replace("iris,open,7.0,2.0,30", "iris,open,7.0,2.0,NaN"),
    )
    .unwrap();
    assert_error(
        &mixrl(&["teams", "--data-dir", ds]),
        &["capabilities.csv:8: obs_radius: NaN"],
    );
    std::fs::write(&caps, &orig).unwrap();

    let plaza = data.join("maps/risman_plaza.toml");
    let text = std::fs::read_to_string(&plaza).unwrap();
    std::fs::write(&plaza, text.replacen("====", "==x=", 1)).unwrap();
    assert_error(
        &mixrl(&["teams", "--data-dir", ds]),
        &["risman_plaza.toml:7:3: grid: unknown glyph 'x'"],
    );

    let fleet = data.join("fleets/paper.csv");
    std::fs::write(&fleet, "id,robot\npolice1,firefly\npolice1,iris\n").unwrap();
    assert_error(
        &mixrl(&["teams", "--data-dir", ds, "--map", "library"]),
        &["paper.csv:3: id: duplicate id"],
    );
    // The user's file was not touched by the failed run.
    assert_eq!(
        std::fs::read_to_string(&fleet).unwrap(),
        "id,robot\npolice1,firefly\npolice1,iris\n"
    );
}

#[test]
fn unknown_map_name_lists_bundled_maps() {
    assert_error(
        &mixrl(&["teams", "--map", "mars"]),
        &["--map: unknown map 'mars'", "risman_plaza"],
    );
    assert_error(
        &mixrl(&["teams", "--fleet", "navy"]),
        &["--fleet: unknown fleet 'navy'", "paper"],
    );
    let _ = data_dir();
}

/// Counts past their documented limit (src/limits.rs) are refused at once with exit 2:
/// before the limits, these panicked (a Duration from 1e308 s, a summary vector of 2^64
/// episodes) or ran for ever (2^64 seeds or episodes per composition), and a map with
/// a 1e-320 m cell panicked in the physics.
#[test]
fn counts_past_their_limits_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path().to_str().unwrap();
    let max = "18446744073709551615";
    let out = |n: &str| format!("{t}/{n}");
    for (args, needles) in [
        (
            vec!["plan", "--time-limit", "1e308"],
            vec!["--time-limit", "up to 31536000"],
        ),
        (
            vec!["simulate", "--team", "police1,police2", "--episodes", max],
            vec!["--episodes", "more than the limit 10000000"],
        ),
        (
            vec!["validate-model", "--episodes", max],
            vec!["--episodes", "limit"],
        ),
        (
            vec!["calibrate", "--episodes", max, "--out", &out("c.csv")],
            vec!["--episodes", "limit"],
        ),
        (
            vec!["sweep", "plan", "--seeds", max, "--out", &out("s")],
            vec!["--seeds", "more than the limit 10000"],
        ),
        (
            vec!["reproduce", "--quick", "--seeds", max, "--out", &out("r")],
            vec!["--seeds", "limit"],
        ),
        (
            vec![
                "reproduce",
                "--quick",
                "--eval-episodes",
                "10000001",
                "--out",
                &out("r2"),
            ],
            vec!["--eval-episodes", "limit"],
        ),
    ] {
        assert_error(&mixrl(&args), &needles);
    }
    // Nothing was created for the refused requests.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);
    let d = scratch_data();
    let m = d.path().join("data/maps/risman_plaza.toml");
    let text = std::fs::read_to_string(&m).unwrap();
    let tiny = text.replace("cell_size = 2.0", "cell_size = 1e-320");
    assert_ne!(tiny, text);
    std::fs::write(&m, tiny).unwrap();
    let data = d.path().join("data");
    let o = mixrl(&[
        "simulate",
        "--team",
        "police1,police2",
        "--episodes",
        "1",
        "--data-dir",
        data.to_str().unwrap(),
    ]);
    assert_error(&o, &["risman_plaza.toml:5", "cell_size", "0.01..=10000"]);
}

/// A fleet of 60 robot types: before the composition limit, `teams --size 1..8` and
/// `plan` grew to the machine's 24 GB and were killed; now they are refused at once with
/// the count, and a request within the limit still counts exactly.
#[test]
fn many_robot_types_are_refused_past_the_composition_limit_not_run_out_of_memory() {
    let d = scratch_data();
    let data = d.path().join("data");
    let caps = data.join("capabilities");
    let terrains: Vec<String> =
        csv_rows(&std::fs::read_to_string(caps.join("terrains.csv")).unwrap())
            .iter()
            .map(|r| r["terrain"].clone())
            .collect();
    let (mut robots, mut cap, mut fleet) = (String::new(), String::new(), "id,robot\n".to_string());
    for i in 0..60 {
        robots += &format!("r{i},uav,0.3,x\n");
        for t in &terrains {
            cap += &format!("r{i},{t},{},1.0,{}\n", 1 + i % 5, 10 + i);
        }
        fleet += &format!("p{i},r{i}\n");
    }
    let append = |f: &str, s: &str| {
        let p = caps.join(f);
        let old = std::fs::read_to_string(&p).unwrap();
        std::fs::write(p, old + s).unwrap();
    };
    append("robots.csv", &robots);
    append("capabilities.csv", &cap);
    std::fs::write(data.join("fleets/big.csv"), fleet).unwrap();
    let dd = data.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut a = extra.to_vec();
        a.extend(["--data-dir", dd, "--fleet", "big"]);
        mixrl(&a)
    };
    assert_error(
        &run(&["teams", "--size", "1..8"]),
        &[
            "teams: sizes 1..=8 of 60 robot types give 3.001e9 compositions",
            "limit 5000000",
        ],
    );
    assert_error(&run(&["plan"]), &["plan:", "more than the limit"]);
    let o = run(&["teams", "--size", "1..3", "--top", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::util::stderr(&o));
    // C(60,1) + C(60,2) + C(60,3) single robots of distinct types.
    assert!(crate::util::stdout(&o).contains("36050 subsets in 36050 compositions"));
}

/// A bad `MIXRL_DATA_DIR` is named as the variable, not as an option the user never gave.
#[test]
fn a_bad_data_dir_variable_is_named_as_the_variable() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_mixrl"))
        .args(["teams"])
        .env("MIXRL_DATA_DIR", "/nonexistent/mixrl-data")
        .output()
        .unwrap();
    assert_error(
        &o,
        &["MIXRL_DATA_DIR: /nonexistent/mixrl-data is not a directory"],
    );
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(!e.contains("--data-dir"), "{e}");
}

/// With a real run and a recording (made in `tmp`): the run listed twice to compare,
/// --bin 0 or past its episodes to report, and a replay speed out of range are refused.
fn check_refusals_on_a_real_run_and_recording(tmp: &Path) {
    let p = |n: &str| tmp.join(n).to_str().unwrap().to_string();
    // A real run: listed twice, and --bin 0 / past its episodes.
    let run = p("run");
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--episodes",
        "3",
        "--seed",
        "1",
        "--out",
        &run,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::util::stderr(&o));
    assert_error(
        &mixrl(&["compare", "--run", &run, &run, "--episodes", "2"]),
        &["--run", "listed twice"],
    );
    for bin in ["0", "4"] {
        assert_error(
            &mixrl(&["report", "--runs", &run, "--bin", bin, "--out", &p("rep")]),
            &["--bin", "1..=3"],
        );
    }
    let rec = p("rec.json");
    let o = mixrl(&[
        "simulate",
        "--team",
        "police1,police2",
        "--episodes",
        "1",
        "--record",
        &rec,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::util::stderr(&o));
    assert_error(
        &mixrl(&["replay", &rec, "--speed", "1e-320", "--out", &p("r.svg")]),
        &["--speed", "0.001..=1000"],
    );
}

/// Issue 26's duplicates and ignored values, each refused with exit 2 and the option
/// named, before anything is written: one output path for two outputs, a run listed
/// twice, a repeated condition, a repeated (condition, seed) in results.csv, zero
/// resamples, --bin outside the runs, --kmax above the fleet, an absurd replay speed.
#[test]
fn duplicates_and_out_of_range_values_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n).to_str().unwrap().to_string();
    let (svg, sw) = (p("x.svg"), p("sw"));
    assert_error(
        &mixrl(&[
            "simulate",
            "--team",
            "police1,police2",
            "--episodes",
            "1",
            "--svg",
            &svg,
            "--record",
            &svg,
        ]),
        &["x.svg", "named for two outputs"],
    );
    assert_error(
        &mixrl(&["sweep", "plan", "--conditions", "mixrl,mixrl", "--out", &sw]),
        &["--conditions", "'mixrl' is listed twice"],
    );
    assert_error(
        &mixrl(&[
            "validate-model",
            "--map",
            "risman_plaza",
            "--resamples",
            "0",
        ]),
        &["--resamples", "outside 1..=100000"],
    );
    assert_error(&mixrl(&["plan", "--kmax", "13"]), &["--kmax", "13", "(12)"]);
    let results = p("results.csv");
    std::fs::write(
        &results,
        "condition,seed,eval_success_rate,mean_train_episode_reward\nmixrl,1,0.5,1\nmixrl,1,0.7,2\n",
    )
    .unwrap();
    assert_error(
        &mixrl(&["report", "--results", &results, "--out", &p("rep")]),
        &["results.csv:3: seed: (mixrl, seed 1) is listed twice"],
    );
    check_refusals_on_a_real_run_and_recording(tmp.path());
    for made in ["x.svg", "sw", "rep", "r.svg"] {
        assert!(!tmp.path().join(made).exists(), "{made} was created");
    }
}

/// Integers config.toml cannot hold are refused with exit 2, not a panic: `--extend-to`
/// above 2^63 − 1, and a sweep whose seeds pass it.
#[test]
fn integers_past_what_config_toml_holds_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("r");
    let r = run.to_str().unwrap();
    crate::util::tiny_run(std::path::Path::new(r), 2, 1, &["--keep-replay"]);
    assert_error(
        &mixrl(&["train", "--resume", r, "--extend-to", "9223372036854775808"]),
        &["--extend-to", "above 9223372036854775807"],
    );
    let sw = tmp.path().join("sw");
    assert_error(
        &mixrl(&[
            "sweep",
            "plan",
            "--first-seed",
            "9223372036854775807",
            "--seeds",
            "2",
            "--out",
            sw.to_str().unwrap(),
        ]),
        &["--first-seed", "above 9223372036854775807"],
    );
    assert!(!sw.exists());
}

/// `mixrl ARGS` under an address-space limit of `kib` KiB (`ulimit -v`).
fn mixrl_limited(kib: u64, args: &[&str]) -> std::process::Output {
    std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_mixrl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("MIXRL_DATA_DIR")
        .output()
        .unwrap()
}

/// Issue 26: under a 6 GB limit, a 4096 × 4096 map (inside the map size limit) and a
/// paper-task run with hidden = 4096 (inside the width limit) aborted on allocation; now
/// each is refused before allocating, exit 2, with the estimate and the limit, and the
/// run's directory is never created.
#[test]
fn jobs_too_large_for_the_memory_limit_are_refused_with_the_estimate() {
    let tmp = tempfile::tempdir().unwrap();
    let plaza = std::fs::read_to_string(data_dir().join("maps/risman_plaza.toml")).unwrap();
    let (head, rest) = plaza.split_once("grid = \"\"\"\n").unwrap();
    let tail = rest.split_once("\"\"\"").unwrap().1;
    let row = ".".repeat(4096) + "\n";
    let grid = row.repeat(4096);
    let map = tmp.path().join("big.toml");
    let text = format!(
        "{}grid = \"\"\"\n{grid}\"\"\"{}",
        head.replace("risman_plaza", "big"),
        tail
    );
    std::fs::write(&map, text).unwrap();
    let limit = 6_000_000;
    let o = mixrl_limited(
        limit,
        &[
            "simulate",
            "--map",
            map.to_str().unwrap(),
            "--team",
            "police1,police2",
            "--episodes",
            "1",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("mixrl: error: simulating map 'big' (4096 x 4096 cells) needs about "),
        "{err}"
    );
    assert!(
        err.contains("terrain graphs")
            && err.contains("ulimit -v")
            && err.contains("refused before allocating"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    let cfg = tmp.path().join("wide.toml");
    std::fs::write(&cfg, "[maddpg]\nhidden = 4096\nbuffer_size = 10000000\n").unwrap();
    let out = tmp.path().join("run");
    let train = |episodes: &'static str| {
        let (cfg, out) = (
            cfg.to_str().unwrap().to_string(),
            out.to_str().unwrap().to_string(),
        );
        let args = [
            "train",
            "--preset",
            "paper",
            "--training",
            &cfg,
            "--episodes",
            episodes,
            "--out",
            &out,
        ];
        mixrl_limited(limit, &args)
    };
    let o = train("2000");
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("training 5 agents with hidden = 4096 needs about")
            && err.contains("networks"),
        "{err}"
    );
    assert!(!out.exists(), "nothing created before the refusal");
    // The same run with the paper's width fits and trains.
    std::fs::write(&cfg, "[maddpg]\nhidden = 64\n").unwrap();
    let o = train("2");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Issue 26: `report --results` with rewards of ±1e308 hung in the plot's axis loop (and
/// wrote inf/NaN into the tables); 300 conditions took minutes (every ordered pair).
/// Now a reward past ±1e15 is refused naming file, line and field; ±1e14 plots with
/// finite tables; past 8 conditions each is compared with the first only, so the
/// comparison rows grow linearly.
#[test]
fn report_results_refuses_extreme_values_and_stays_linear_in_conditions() {
    let tmp = tempfile::tempdir().unwrap();
    let head = "condition,seed,eval_success_rate,mean_train_episode_reward\n";
    let file = |name: &str, body: String| {
        let p = tmp.path().join(name);
        std::fs::write(&p, format!("{head}{body}")).unwrap();
        p.to_str().unwrap().to_string()
    };
    let out = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let extreme = file("x.csv", "a,1,0.5,1e308\na,2,0.6,-1e308\n".into());
    assert_error(
        &mixrl(&["report", "--results", &extreme, "--out", &out("x")]),
        &[
            "x.csv:2: mean_train_episode_reward",
            "1e308 is out of range (finite, within ±1e15)",
        ],
    );
    let big = file(
        "b.csv",
        "a,1,0.5,1e14\na,2,0.6,-1e14\nb,1,0.2,3\nb,2,0.9,-2\n".into(),
    );
    let o = mixrl(&["report", "--results", &big, "--out", &out("b")]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::util::stderr(&o));
    for f in ["robust.csv", "improvement.csv", "robust.txt"] {
        let text = std::fs::read_to_string(tmp.path().join("b").join(f))
            .unwrap()
            .to_lowercase();
        assert!(
            !text.contains("inf") && !text.contains("nan"),
            "{f}: {text}"
        );
    }
    let n = 20;
    let rows: String = (0..n)
        .flat_map(|c| {
            (1..=3).map(move |s| format!("c{c},{s},0.{},{}\n", (c * 3 + s) % 10, -(c as i64)))
        })
        .collect();
    let many = file("m.csv", rows);
    let o = mixrl(&["report", "--results", &many, "--out", &out("m")]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::util::stderr(&o));
    let improvement = std::fs::read_to_string(tmp.path().join("m/improvement.csv")).unwrap();
    let pairs = csv_rows(&improvement);
    // Two metrics (success, reward), each condition but the first against the first.
    assert_eq!(pairs.len(), 2 * (n - 1), "{improvement}");
    assert!(pairs.iter().all(|r| r["condition_b"] == "c0"));
    let text = std::fs::read_to_string(tmp.path().join("m/robust.txt")).unwrap();
    assert!(
        text.contains("(more than 8 conditions: each against the first, c0, only)"),
        "{text}"
    );
}
