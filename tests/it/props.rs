//! Property tests over random capability tables, area profiles and fleets.

use proptest::prelude::*;

use mixrl::db::{Database, Fleet, RobotTypeId};
use mixrl::optimize::{rank, RankRequest};
use mixrl::proficiency::{AreaProfile, Composition, Scorer};

fn database() -> impl Strategy<Value = Database> {
    crate::gen::database(4, 3, 40.0)
}

/// A random area profile for `nt` terrains (at least one cell).
fn profile(nt: usize) -> impl Strategy<Value = AreaProfile> {
    (prop::collection::vec(0u64..400, nt), 0.5f64..3.0).prop_filter_map(
        "empty area",
        |(mut counts, cs)| {
            if counts.iter().all(|&c| c == 0) {
                counts[0] = 1;
            }
            Some(AreaProfile::from_counts(&counts, cs))
        },
    )
}

/// A random fleet of 1–8 robots over the police types, ids in shuffled order.
fn fleet(db: &Database) -> impl Strategy<Value = Vec<(String, RobotTypeId)>> {
    let police: Vec<RobotTypeId> = db.robot_ids().filter(|&r| r != db.target()).collect();
    prop::collection::vec(prop::sample::select(police), 1..=8)
        .prop_map(|types| {
            types
                .into_iter()
                .enumerate()
                .map(|(i, t)| (format!("p{i}"), t))
                .collect::<Vec<_>>()
        })
        .prop_shuffle()
}

/// The model written out directly from its definition (docs/model.md), one subset at a time.
fn naive_f_p(db: &Database, p: &AreaProfile, team: &[RobotTypeId], q: usize) -> f64 {
    let mut f = 1.0;
    for sh in &p.shares {
        let vc = db.capability(db.target(), sh.terrain).v_max;
        if vc == 0.0 {
            continue;
        }
        let mut v: Vec<f64> = team
            .iter()
            .map(|&r| db.capability(r, sh.terrain).v_max)
            .collect();
        v.sort_by(|a, b| b.partial_cmp(a).unwrap());
        let vq = if v.len() >= q { v[q - 1] } else { 0.0 };
        let s = vq / (vq + vc);
        let miss: f64 = team
            .iter()
            .map(|&r| {
                let rad = db.capability(r, sh.terrain).obs_radius;
                1.0 - (std::f64::consts::PI * rad * rad / sh.area_m2).min(1.0)
            })
            .product();
        f *= (s * (1.0 - miss)).powf(sh.weight);
    }
    f
}

fn case() -> impl Strategy<Value = (Database, AreaProfile, Vec<(String, RobotTypeId)>, u32)> {
    database().prop_flat_map(|db| {
        let nt = db.terrains().len();
        let fl = fleet(&db);
        (Just(db), profile(nt), fl, 1u32..=3)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn f_p_is_in_unit_interval_and_matches_the_formula((db, p, robots, q) in case()) {
        let team: Vec<RobotTypeId> = robots.iter().map(|r| r.1).collect();
        let s = Scorer::new(&db, p.clone(), q);
        let f = s.f_p(&Composition::from_types(db.robots().len(), team.iter().copied()));
        prop_assert!((0.0..=1.0).contains(&f), "f_p {}", f);
        let naive = naive_f_p(&db, &p, &team, q as usize);
        prop_assert!((f - naive).abs() <= 1e-12, "{} vs naive {}", f, naive);
    }

    #[test]
    fn adding_a_robot_never_lowers_f_p((db, p, robots, q) in case(), extra in 0usize..3) {
        let n = db.robots().len();
        let s = Scorer::new(&db, p, q);
        let team: Vec<RobotTypeId> = robots.iter().map(|r| r.1).collect();
        let police: Vec<RobotTypeId> = db.robot_ids().filter(|&r| r != db.target()).collect();
        let add = police[extra % police.len()];
        let before = s.f_p(&Composition::from_types(n, team.iter().copied()));
        let after = s.f_p(&Composition::from_types(n, team.iter().copied().chain([add])));
        prop_assert!(after >= before, "{} -> {}", before, after);
    }

    #[test]
    fn ranking_is_independent_of_fleet_order((db, p, robots, q) in case(), top in 1usize..6) {
        let s = Scorer::new(&db, p, q);
        let f1 = Fleet::new("a", &db, robots.clone()).unwrap();
        let mut rev = robots.clone();
        rev.reverse();
        let f2 = Fleet::new("b", &db, rev).unwrap();
        let req = RankRequest { min_size: 1, max_size: robots.len(), xi: 0.25, top };
        let (a, b) = (rank(&s, &f1, &req).unwrap(), rank(&s, &f2, &req).unwrap());
        prop_assert_eq!(a, b);
    }

    #[test]
    fn ranking_equals_brute_force((db, p, robots, q) in case(), lo in 1usize..4, span in 0usize..4, top in 1usize..20, xi in 0.0f64..0.6) {
        let s = Scorer::new(&db, p, q);
        let fleet = Fleet::new("f", &db, robots).unwrap();
        let n = fleet.len();
        let lo = lo.min(n);
        let hi = (lo + span).min(n);
        let req = RankRequest { min_size: lo, max_size: hi, xi, top };
        let got = rank(&s, &fleet, &req).unwrap();

        // Brute force: every subset of the fleet by bitmask.
        let mut all: Vec<(f64, usize, String, Vec<usize>)> = Vec::new();
        for mask in 1u32..(1 << n) {
            let members: Vec<usize> = (0..n).filter(|i| mask & (1 << i) != 0).collect();
            if members.len() < lo || members.len() > hi { continue; }
            let comp = Composition::from_types(db.robots().len(), members.iter().map(|&i| fleet.robots()[i].robot));
            let ids: Vec<&str> = members.iter().map(|&i| fleet.robots()[i].id.as_str()).collect();
            all.push((s.f_p(&comp), members.len(), ids.join("+"), members));
        }
        all.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        prop_assert_eq!(got.subsets.exact, Some(all.len() as u128));
        prop_assert_eq!(got.proficient_subsets.exact, Some(all.iter().filter(|x| x.0 > xi).count() as u128));
        prop_assert_eq!(got.teams.len(), top.min(all.len()));
        for (t, want) in got.teams.iter().zip(&all) {
            prop_assert_eq!(t.f_p.to_bits(), want.0.to_bits());
            prop_assert_eq!(&t.members, &want.3);
            prop_assert_eq!(t.proficient, want.0 > xi);
        }
    }
}
