//! The bundled data tells the paper's story, through the model (nothing special-cased).

use mixrl::db::DataDir;
use mixrl::optimize::{rank, RankRequest, Ranking};
use mixrl::proficiency::{AreaProfile, Composition, Scorer};

fn ranking(
    map: &str,
    fleet: &str,
    size: usize,
) -> (mixrl::db::Database, mixrl::db::Fleet, Ranking) {
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let map = data.map(map, &db).unwrap();
    let fleet = data.fleet(fleet, &db).unwrap();
    let scorer = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), 2);
    let r = rank(
        &scorer,
        &fleet,
        &RankRequest {
            min_size: size,
            max_size: size,
            xi: 0.25,
            top: 10_000,
        },
    )
    .unwrap();
    (db, fleet, r)
}

#[test]
fn plaza_best_pair_is_the_two_uavs_and_the_huskies_are_not_proficient() {
    let (db, fleet, r) = ranking("risman_plaza", "paper", 2);
    let best = &r.teams[0];
    let mut types = best.types(&fleet, &db);
    types.sort();
    assert_eq!(types, ["firefly", "iris"]);
    assert!(best.proficient);
    let huskies = r
        .teams
        .iter()
        .find(|t| t.types(&fleet, &db) == ["husky", "husky"])
        .unwrap();
    assert!(!huskies.proficient, "husky pair f_p {}", huskies.f_p);
    // Default ξ from the config is the one used here.
    assert_eq!(mixrl::db::Scenario::default().model.xi, 0.25);
}

#[test]
fn student_center_best_teams_of_two_and_three_include_a_husky() {
    for fleet in ["paper", "campus"] {
        for size in [2, 3] {
            let (db, fl, r) = ranking("student_center", fleet, size);
            let best = r.best_f_p;
            let tied: Vec<_> = r.teams.iter().filter(|t| t.f_p == best).collect();
            assert!(!tied.is_empty());
            for t in tied {
                assert!(
                    t.types(&fl, &db).contains(&"husky"),
                    "{fleet} size {size}: {:?} f_p {}",
                    t.ids(&fl),
                    t.f_p
                );
            }
        }
    }
}

#[test]
fn drones_alone_are_blind_under_cover() {
    let data = DataDir::resolve(Some(&crate::util::data_dir())).unwrap();
    let db = data.database().unwrap();
    let map = data.map("student_center", &db).unwrap();
    let s = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), 2);
    let uavs = Composition::from_names(&db, &["iris", "iris", "firefly"]).unwrap();
    assert_eq!(s.f_p(&uavs), 0.0);
}
