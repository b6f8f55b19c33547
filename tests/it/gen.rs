//! Random databases for the property tests.

use proptest::prelude::*;

use mixrl::db::{Capability, Database, RobotKind, RobotType, Solid, Terrain};

/// A random database: 1..=`max_terrains` terrains (the first never solid, so maps always
/// have ground to stand on), 1..=`max_police` police types plus the target, speeds 0 or
/// 0.1–8 m/s (0 where the terrain is solid for the robot), sensing radii 0..`max_obs` m.
pub fn database(
    max_terrains: usize,
    max_police: usize,
    max_obs: f64,
) -> impl Strategy<Value = Database> {
    (1usize..=max_terrains, 1usize..=max_police)
        .prop_flat_map(move |(nt, np)| {
            let solids = prop::collection::vec(
                prop_oneof![Just(Solid::None), Just(Solid::None), Just(Solid::Ground)],
                nt,
            );
            let kinds =
                prop::collection::vec(prop_oneof![Just(RobotKind::Uav), Just(RobotKind::Ugv)], np);
            let caps = prop::collection::vec(
                prop::collection::vec((prop_oneof![Just(0.0), 0.1f64..8.0], 0.0f64..max_obs), nt),
                np + 1,
            );
            (solids, kinds, caps)
        })
        .prop_map(|(solids, kinds, caps)| {
            let terrains: Vec<Terrain> = solids
                .iter()
                .enumerate()
                .map(|(i, &s)| Terrain {
                    name: format!("t{i}"),
                    glyph: (b'a' + i as u8) as char,
                    solid_for: if i == 0 { Solid::None } else { s },
                    description: String::new(),
                })
                .collect();
            let mut robots: Vec<RobotType> = kinds
                .iter()
                .enumerate()
                .map(|(i, &k)| RobotType {
                    name: format!("r{i}"),
                    kind: k,
                    body_radius_m: 0.3,
                    description: String::new(),
                })
                .collect();
            robots.push(RobotType {
                name: "criminal".into(),
                kind: RobotKind::Ugv,
                body_radius_m: 0.4,
                description: String::new(),
            });
            let caps = caps
                .iter()
                .enumerate()
                .map(|(r, row)| {
                    row.iter()
                        .enumerate()
                        .map(|(t, &(v, obs))| {
                            let v = if terrains[t].solid_for.blocks(robots[r].kind) {
                                0.0
                            } else {
                                v
                            };
                            Capability {
                                v_max: v,
                                accel: 1.0,
                                obs_radius: obs,
                            }
                        })
                        .collect()
                })
                .collect();
            Database::new(terrains, robots, caps).unwrap()
        })
}
