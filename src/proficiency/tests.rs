//! Golden values worked by hand on a tiny fixture.
//!
//! Fixture: terrains `open` (.) and `wall` (#, solid for ground); cell 1 m; grid
//! `..#.` / `....`: 7 open cells (A_open = 7 m², w_open = 7/8) and 1 wall cell.
//! Robots: `uav` v 4, r 2 everywhere; `ugv` v 1, r 1 on open, 0 on wall;
//! `criminal` v 1 on open, 0 on wall (so f_eta(wall) = 1 for every team).

#![forbid(unsafe_code)]

use std::path::Path;

use super::*;
use crate::db::{Database, Map};

pub(crate) fn fixture() -> (Database, Map) {
    let db = Database::parse(
        (
            Path::new("t.csv"),
            "terrain,glyph,solid_for,description\nopen,.,none,\nwall,#,ground,\n",
        ),
        (
            Path::new("r.csv"),
            "robot,kind,body_radius,description\nuav,uav,0.3,\nugv,ugv,0.5,\ncriminal,ugv,0.4,\n",
        ),
        (
            Path::new("c.csv"),
            "robot,terrain,v_max,accel,obs_radius\n\
             uav,open,4,1,2\nuav,wall,4,1,2\n\
             ugv,open,1,0.1,1\nugv,wall,0,0,0\n\
             criminal,open,1,0.1,1\ncriminal,wall,0,0,0\n",
        ),
    )
    .unwrap();
    let map = Map::parse(
        Path::new("m.toml"),
        "name = \"tiny\"\ncell_size = 1.0\ngrid = \"\"\"\n..#.\n....\n\"\"\"\n\
         [[areas]]\nname = \"all\"\nx0 = 0\ny0 = 0\nx1 = 3\ny1 = 1\nentry = [0, 0]\n\
         [[sois]]\nname = \"s\"\nx = 3\ny = 0\n[[police_spawns]]\nx = 0\ny = 0\n\
         [[criminal_spawns]]\nx = 3\ny = 1\n",
        &db,
    )
    .unwrap();
    (db, map)
}

fn scorer(q: u32) -> (Database, Scorer) {
    let (db, map) = fixture();
    let s = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), q);
    (db, s)
}

#[test]
fn shares_are_cell_counts_times_cell_area() {
    let (_, s) = scorer(2);
    let p = s.profile();
    assert_eq!(p.shares.len(), 2);
    assert_eq!(p.shares[0].cells, 7);
    assert_eq!(p.shares[0].area_m2, 7.0);
    assert_eq!(p.shares[0].weight, 0.875);
    assert_eq!(p.shares[1].weight, 0.125);
}

#[test]
fn uav_plus_ugv_golden() {
    // v_(2) = min(4, 1) = 1, s = 1 / (1 + 1) = 0.5; the uav's π·2²/7 > 1 so o = 1;
    // f_eta(open) = 0.5^0.875 = 0.5452538663326288 (Python: 0.5**0.875); f_eta(wall) = 1.
    let (db, s) = scorer(2);
    let c = Composition::from_names(&db, &["uav", "ugv"]).unwrap();
    assert_eq!(s.f_p(&c), 0.5452538663326288);
    let ex = s.explain(&c);
    assert_eq!(ex[0].speed_sense(), Some((0.5, 1.0)));
    assert!(!ex[1].target_present());
    assert_eq!(ex[1].f_eta, 1.0);
}

#[test]
fn two_ugvs_golden() {
    // s = 0.5; each ugv misses with 1 − π/7; o = 1 − (1 − π/7)²;
    // f_eta = (0.5·o)^0.875 = 0.39717205690557206 (Python, same formula).
    let (db, s) = scorer(2);
    let c = Composition::from_names(&db, &["ugv", "ugv"]).unwrap();
    assert!((s.f_p(&c) - 0.39717205690557206).abs() < 1e-15);
}

#[test]
fn fewer_than_quorum_scores_zero_and_quorum_one_uses_the_fastest() {
    let (db, s2) = scorer(2);
    let one = Composition::from_names(&db, &["uav"]).unwrap();
    assert_eq!(s2.f_p(&one), 0.0);
    // q = 1, team {ugv}: v_(1) = 1, s = 0.5, o = π/7: (0.5·π/7)^0.875 = 0.27048557391652206.
    let (_, s1) = scorer(1);
    let ugv = Composition::from_names(&db, &["ugv"]).unwrap();
    assert!((s1.f_p(&ugv) - 0.27048557391652206).abs() < 1e-15);
}

#[test]
fn explain_multiplies_to_f_p_bit_for_bit() {
    let (db, s) = scorer(2);
    let c = Composition::from_names(&db, &["ugv", "uav", "ugv"]).unwrap();
    let prod: f64 = s.explain(&c).iter().map(|f| f.f_eta).product();
    assert_eq!(prod.to_bits(), s.f_p(&c).to_bits());
}

#[test]
fn response_factor_uses_qth_fastest_arrival() {
    assert_eq!(
        response_factor(&[10.0, 60.0, 5.0], 2, 60.0),
        (-10.0f64 / 60.0).exp()
    );
    assert_eq!(response_factor(&[10.0, f64::INFINITY], 2, 60.0), 0.0);
    assert_eq!(response_factor(&[10.0], 2, 60.0), 0.0);
}
