//! The task distribution a generalist trains on: maps and team compositions, and the
//! seeded split that holds compositions out.

#![forbid(unsafe_code)]

use std::sync::Arc;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::features::MAX_TEAM;
use crate::db::{Database, FaultSwitch, RobotTypeId};
use crate::sim::Arena;

/// Every multiset of `types` with a size in `sizes` (each sorted by type index; sizes
/// ascending, then lexicographic).
pub fn compositions(
    types: &[RobotTypeId],
    sizes: std::ops::RangeInclusive<usize>,
) -> Vec<Vec<RobotTypeId>> {
    let mut types = types.to_vec();
    types.sort_by_key(|t| t.index());
    types.dedup();
    let mut out = Vec::new();
    for size in sizes {
        let mut cur = Vec::with_capacity(size);
        multisets(&types, 0, size, &mut cur, &mut out);
    }
    out
}

fn multisets(
    types: &[RobotTypeId],
    from: usize,
    left: usize,
    cur: &mut Vec<RobotTypeId>,
    out: &mut Vec<Vec<RobotTypeId>>,
) {
    if left == 0 {
        out.push(cur.clone());
        return;
    }
    for k in from..types.len() {
        cur.push(types[k]);
        multisets(types, k, left - 1, cur, out);
        cur.pop();
    }
}

/// Compositions split into the ones trained on and the ones held out.
#[derive(Debug, Clone, PartialEq)]
pub struct CompositionSplit {
    /// Trained on.
    pub train: Vec<Vec<RobotTypeId>>,
    /// Held out (never drawn in training).
    pub held_out: Vec<Vec<RobotTypeId>>,
}

/// Hold out `fraction` of `all` (rounded, at least one), drawn from `seed`; every team
/// size keeps at least one training composition. Both lists keep `all`'s order.
pub fn split(all: &[Vec<RobotTypeId>], fraction: f64, seed: u64) -> CompositionSplit {
    let want = ((all.len() as f64 * fraction).round() as usize).clamp(1, all.len());
    let mut order: Vec<usize> = (0..all.len()).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let mut out = vec![false; all.len()];
    let mut held = 0;
    for k in order {
        if held == want {
            break;
        }
        let size = all[k].len();
        let left = (0..all.len())
            .filter(|&j| !out[j] && j != k && all[j].len() == size)
            .count();
        if left > 0 {
            out[k] = true;
            held += 1;
        }
    }
    let pick = |held: bool| -> Vec<Vec<RobotTypeId>> {
        all.iter()
            .zip(&out)
            .filter(|(_, &o)| o == held)
            .map(|(c, _)| c.clone())
            .collect()
    };
    CompositionSplit {
        train: pick(false),
        held_out: pick(true),
    }
}

/// A composition written with the database's names, `firefly+iris+iris`.
pub fn composition_name(db: &Database, team: &[RobotTypeId]) -> String {
    let names: Vec<&str> = team.iter().map(|t| db.robot(*t).name.as_str()).collect();
    names.join("+")
}

/// One episode's task.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Index into [`TaskSet::maps`].
    pub map: usize,
    /// The police team's robot types.
    pub team: Vec<RobotTypeId>,
}

/// Faults drawn for training episodes: in each episode, with probability `prob`, the
/// robots of one type of the team (drawn uniformly from its members) become one of that
/// type's variants (degraded copies in the arenas' database, [`crate::db::with_faults`])
/// at a time uniform in [0, `latest_s`].
#[derive(Debug, Clone, PartialEq)]
pub struct FaultDraw {
    /// Per robot type index, its variants (empty: the type is never struck).
    pub variants: Vec<Vec<RobotTypeId>>,
    /// Share of the episodes with a fault.
    pub prob: f64,
    /// Latest time a fault strikes, s.
    pub latest_s: f64,
}

/// Maps (arenas sharing one database) and compositions to draw episodes from.
#[derive(Clone)]
pub struct TaskSet {
    /// Map names and their arenas.
    pub maps: Vec<(String, Arc<Arena>)>,
    /// Compositions drawn from.
    pub teams: Vec<Vec<RobotTypeId>>,
    /// Faults drawn per episode (`None`: no faults, and nothing drawn).
    pub faults: Option<FaultDraw>,
}

impl TaskSet {
    /// A set of `maps` and `teams`; refuses an empty list and a team larger than the
    /// networks take.
    pub fn new(
        maps: Vec<(String, Arc<Arena>)>,
        teams: Vec<Vec<RobotTypeId>>,
    ) -> Result<Self, String> {
        if maps.is_empty() || teams.is_empty() {
            return Err("a task set needs at least one map and one composition".into());
        }
        if let Some(t) = teams.iter().find(|t| t.is_empty() || t.len() > MAX_TEAM) {
            return Err(format!(
                "a team of {} robots: the networks take 1 to {MAX_TEAM}",
                t.len()
            ));
        }
        Ok(Self {
            maps,
            teams,
            faults: None,
        })
    }

    /// The faults of the episode whose stream is `rng`, after [`TaskSet::draw`] drew
    /// `team` (no draw at all without [`TaskSet::faults`]).
    pub fn draw_faults(&self, team: &[RobotTypeId], rng: &mut ChaCha8Rng) -> Vec<FaultSwitch> {
        let Some(f) = &self.faults else {
            return Vec::new();
        };
        if team.is_empty() || rng.random::<f64>() >= f.prob {
            return Vec::new();
        }
        let from = team[rng.random_range(0..team.len())];
        let at_s = rng.random::<f64>() * f.latest_s;
        match f.variants.get(from.index()).filter(|v| !v.is_empty()) {
            Some(v) => vec![FaultSwitch {
                at_s,
                from,
                to: v[rng.random_range(0..v.len())],
            }],
            None => Vec::new(),
        }
    }

    /// The task of the episode whose stream is `rng`: a map and a composition, each
    /// uniform.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> Task {
        let map = rng.random_range(0..self.maps.len());
        let team = self.teams[rng.random_range(0..self.teams.len())].clone();
        Task { map, team }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(k: usize) -> Vec<RobotTypeId> {
        (0..k).map(RobotTypeId::from_index).collect()
    }

    /// Training faults: none drawn (and no draw taken) without a [`FaultDraw`]; with one,
    /// a struck type is the team's and becomes one of its own variants, in time.
    #[test]
    fn training_faults_strike_a_team_type_with_one_of_its_variants() {
        let db = crate::db::DataDir::resolve(Some(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data"),
        ))
        .unwrap()
        .database()
        .unwrap();
        let map = crate::db::generated_map(&db, 1, "g").unwrap();
        let arena = Arena::new(db, map, Default::default()).unwrap();
        let team = ids(2);
        let mut set = TaskSet::new(vec![("g".into(), arena)], vec![team.clone()]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let before = rng.clone();
        assert!(set.draw_faults(&team, &mut rng).is_empty());
        assert_eq!(rng, before, "no draw without faults");
        let variants = vec![
            vec![RobotTypeId::from_index(7)],
            vec![RobotTypeId::from_index(8)],
        ];
        set.faults = Some(FaultDraw {
            variants,
            prob: 1.0,
            latest_s: 30.0,
        });
        let mut struck = [0; 2];
        for _ in 0..200 {
            let f = set.draw_faults(&team, &mut rng);
            assert_eq!(f.len(), 1);
            let k = f[0].from.index();
            assert_eq!(f[0].to.index(), 7 + k);
            assert!((0.0..=30.0).contains(&f[0].at_s));
            struck[k] += 1;
        }
        assert!(
            struck.iter().all(|&n| n > 50),
            "both types struck: {struck:?}"
        );
        set.faults.as_mut().unwrap().prob = 0.0;
        assert!(set.draw_faults(&team, &mut rng).is_empty());
    }

    #[test]
    fn compositions_are_the_multisets_and_the_split_keeps_every_size() {
        let all = compositions(&ids(3), 2..=4);
        // C(3+k-1, k): 6 pairs, 10 triples, 15 quadruples.
        assert_eq!(all.len(), 31);
        assert_eq!(all.iter().filter(|c| c.len() == 3).count(), 10);
        let mut dedup = all.clone();
        dedup.dedup();
        assert_eq!(dedup.len(), 31);
        assert!(all
            .iter()
            .all(|c| c.windows(2).all(|w| w[0].index() <= w[1].index())));
        let s = split(&all, 0.2, 7);
        assert_eq!(s.held_out.len(), 6);
        assert_eq!(s.train.len() + s.held_out.len(), 31);
        assert!(s.held_out.iter().all(|c| !s.train.contains(c)));
        for size in 2..=4 {
            assert!(s.train.iter().any(|c| c.len() == size));
        }
        assert_eq!(s, split(&all, 0.2, 7));
        assert_ne!(s.held_out, split(&all, 0.2, 8).held_out);
        // Pairs of two types: one of three pairs may go, never the last of a size.
        let pairs = compositions(&ids(2), 2..=2);
        let s = split(&pairs, 0.9, 1);
        assert_eq!((s.train.len(), s.held_out.len()), (1, 2));
    }
}
