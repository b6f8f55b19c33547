//! Learned versus optimized: which police a policy engages in its captures, against the
//! team the optimizer picks for the same map, area and robots.
//!
//! "Engaged" (as in the simulator): the police within the capture radius at the moment
//! of capture. Agreement is the share of captures whose engaged set is exactly the
//! optimizer's best team (the paper's P(Σ r*)), and the share whose engaged set
//! contains it.

#![forbid(unsafe_code)]

use std::sync::Arc;

use crate::db::{Database, Fleet, Map, RobotTypeId, Scenario};
use crate::error::{Error, Result};
use crate::optimize::{rank, RankRequest};
use crate::proficiency::{AreaProfile, Composition, Scorer};
use crate::sim::{Arena, Episode, ScriptedPolice, Status};

/// The optimizer's best team for an area among a given police team (model v1).
#[derive(Debug, Clone)]
pub struct OptimizerChoice {
    /// The area's name.
    pub area: String,
    /// Team indices of the chosen robots, ascending.
    pub members: Vec<usize>,
    /// Their ids.
    pub ids: Vec<String>,
    /// Its f_p.
    pub f_p: f64,
    /// f_p > ξ.
    pub proficient: bool,
    /// ξ used.
    pub xi: f64,
    /// The area's scorer (to score the teams a policy used).
    pub scorer: Scorer,
}

/// Rank the subsets of the police team `ids` (types `types`) of size q (the scenario's
/// quorum, as `mixrl teams` ranks by default; f_p never falls when a robot is added, so
/// ranking larger sizes too would always pick the largest team) for `area` of `map` (the
/// map's only area when `None`) with the scenario's ξ, and return the best, as
/// `mixrl teams` lists it first.
pub fn optimizer_choice(
    db: &Database,
    map: &Map,
    area: Option<&str>,
    ids: &[String],
    types: &[RobotTypeId],
    sc: &Scenario,
) -> Result<OptimizerChoice> {
    let area = match area {
        Some(name) => map.areas.iter().find(|x| x.name == name).ok_or_else(|| {
            Error::request(format!(
                "--area: map '{}' has no area '{name}' (areas: {})",
                map.name,
                map.areas
                    .iter()
                    .map(|x| x.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?,
        None if map.areas.len() == 1 => &map.areas[0],
        None => {
            return Err(Error::request(format!(
                "map '{}' has {} areas; choose one with --area",
                map.name,
                map.areas.len()
            )))
        }
    };
    let fleet = Fleet::new("team", db, ids.iter().cloned().zip(types.iter().copied()))
        .map_err(|e| Error::request(format!("team: {e}")))?;
    let scorer = Scorer::new(db, AreaProfile::new(map, area, db), sc.model.quorum);
    let max = (sc.model.quorum as usize).min(fleet.len());
    let min = max;
    let r = rank(
        &scorer,
        &fleet,
        &RankRequest {
            min_size: min,
            max_size: max,
            xi: sc.model.xi,
            top: 1,
        },
    )?;
    let best = r
        .teams
        .first()
        .ok_or_else(|| Error::request("the team has no subset to rank"))?;
    let chosen: Vec<String> = best.ids(&fleet).into_iter().map(String::from).collect();
    let mut members: Vec<usize> = chosen
        .iter()
        .map(|id| ids.iter().position(|x| x == id).expect("id from the team"))
        .collect();
    members.sort_unstable();
    Ok(OptimizerChoice {
        area: area.name.clone(),
        ids: members.iter().map(|&i| ids[i].clone()).collect(),
        members,
        f_p: best.f_p,
        proficient: best.proficient,
        xi: sc.model.xi,
        scorer,
    })
}

/// How a set of episodes engaged the police, against the optimizer's choice.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    /// Episodes.
    pub episodes: usize,
    /// Captures among them.
    pub captures: usize,
    /// Captures whose engaged police are exactly the optimizer's team.
    pub exact: usize,
    /// Captures whose engaged police include the optimizer's team.
    pub includes: usize,
    /// Per police robot: the share of captures it engaged in.
    pub per_robot: Vec<f64>,
    /// Per robot type present in the team (name): engaged robots of that type per capture
    /// and robot of that type.
    pub per_type: Vec<(String, f64)>,
    /// Mean f_p (model v1) of the engaged teams over the captures (NaN without captures).
    pub mean_used_f_p: f64,
    /// Engaged teams (team indices) with their capture counts, most frequent first.
    pub teams: Vec<(Vec<usize>, usize)>,
}

impl Agreement {
    /// P(Σ r*): exact agreements per capture (NaN without captures).
    pub fn exact_share(&self) -> f64 {
        self.exact as f64 / self.captures as f64
    }

    /// Captures including the optimum, per capture (NaN without captures).
    pub fn includes_share(&self) -> f64 {
        self.includes as f64 / self.captures as f64
    }
}

/// Agreement of `episodes` (status and engaged team indices) with `choice`, for a team
/// of robot types `types`.
pub fn agreement(
    episodes: &[(Status, Vec<usize>)],
    choice: &OptimizerChoice,
    types: &[RobotTypeId],
    db: &Database,
) -> Agreement {
    let caps: Vec<Vec<usize>> = episodes
        .iter()
        .filter(|e| e.0 == Status::Captured)
        .map(|e| {
            let mut v = e.1.clone();
            v.sort_unstable();
            v
        })
        .collect();
    let n = caps.len();
    let exact = caps.iter().filter(|t| **t == choice.members).count();
    let includes = caps
        .iter()
        .filter(|t| choice.members.iter().all(|m| t.contains(m)))
        .count();
    let per_robot: Vec<f64> = (0..types.len())
        .map(|i| caps.iter().filter(|t| t.contains(&i)).count() as f64 / n as f64)
        .collect();
    let mut type_order: Vec<RobotTypeId> = Vec::new();
    for t in types {
        if !type_order.contains(t) {
            type_order.push(*t);
        }
    }
    let per_type = type_order
        .iter()
        .map(|&t| {
            let count = types.iter().filter(|&&x| x == t).count() as f64;
            let engaged: usize = caps
                .iter()
                .map(|team| team.iter().filter(|&&i| types[i] == t).count())
                .sum();
            (
                db.robot(t).name.clone(),
                engaged as f64 / (n as f64 * count),
            )
        })
        .collect();
    let n_types = choice.scorer.n_types();
    let mean_used_f_p = caps
        .iter()
        .map(|team| {
            choice.scorer.f_p(&Composition::from_types(
                n_types,
                team.iter().map(|&i| types[i]),
            ))
        })
        .sum::<f64>()
        / n as f64;
    let mut teams: Vec<(Vec<usize>, usize)> = Vec::new();
    for t in &caps {
        match teams.iter_mut().find(|x| &x.0 == t) {
            Some(x) => x.1 += 1,
            None => teams.push((t.clone(), 1)),
        }
    }
    teams.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    Agreement {
        episodes: episodes.len(),
        captures: n,
        exact,
        includes,
        per_robot,
        per_type,
        mean_used_f_p,
        teams,
    }
}

/// One episode in which only the `active` police follow the scripted pursuit (the others
/// hold still) against the scripted criminal: status and engaged team indices. A
/// stand-in for learned policies that picked exactly the active robots.
pub fn scripted_subset_episode(
    arena: &Arc<Arena>,
    team: &[RobotTypeId],
    active: &[bool],
    seed: u64,
) -> (Status, Vec<usize>) {
    let mut ep = Episode::new(arena.clone(), team, seed);
    let mut policy = ScriptedPolice::default();
    while ep.status() == Status::Running {
        let mut actions = policy.act(&ep);
        for (a, on) in actions.iter_mut().zip(active) {
            if !on {
                *a = [0.0, 0.0];
            }
        }
        ep.step(&actions);
    }
    (ep.status(), ep.engaged().to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (Database, Map) {
        let data = crate::db::DataDir::resolve(Some(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data"),
        ))
        .unwrap();
        let db = data.database().unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        (db, map)
    }

    #[test]
    fn agreement_counts_exact_and_including_captures() {
        let (db, map) = setup();
        let names = ["firefly", "iris", "husky", "husky"];
        let types: Vec<RobotTypeId> = names.iter().map(|n| db.robot_by_name(n).unwrap()).collect();
        let ids: Vec<String> = (1..=4).map(|k| format!("police{k}")).collect();
        let choice = optimizer_choice(&db, &map, None, &ids, &types, &Scenario::default()).unwrap();
        // The plaza's best team of the paper fleet is Firefly + Iris (README, teams).
        assert_eq!(choice.members, vec![0, 1]);
        let eps = vec![
            (Status::Captured, vec![1, 0]),
            (Status::Captured, vec![0, 1, 2]),
            (Status::Captured, vec![2, 3]),
            (Status::SiteReached, vec![]),
        ];
        let a = agreement(&eps, &choice, &types, &db);
        assert_eq!((a.episodes, a.captures, a.exact, a.includes), (4, 3, 1, 2));
        assert_eq!(
            a.per_robot,
            vec![2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0]
        );
        // Husky: 3 engaged husky-slots over 3 captures × 2 huskies.
        assert_eq!(a.per_type[2], ("husky".to_string(), 0.5));
        let fp = |team: &[usize]| {
            choice.scorer.f_p(&Composition::from_types(
                choice.scorer.n_types(),
                team.iter().map(|&i| types[i]),
            ))
        };
        let want = (fp(&[0, 1]) + fp(&[0, 1, 2]) + fp(&[2, 3])) / 3.0;
        assert!((a.mean_used_f_p - want).abs() < 1e-12);
        assert!((fp(&[0, 1]) - choice.f_p).abs() < 1e-12);
        assert_eq!(a.teams[0].1, 1);
    }
}
