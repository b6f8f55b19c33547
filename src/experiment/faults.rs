//! Faults during an episode (the paper's "in-process changes of proficiency"): a
//! degradation that strikes at a given time (`iris.v_max=0.5@20s`) changes the struck
//! robots' capabilities in the simulator and in what they observe from then on. Each
//! case runs the same evaluation episodes with and without the fault for the
//! generalist, the scripted interceptor and (when given) a specialist run that never
//! saw a fault, and counts how often the struck robots are among the police at the
//! capture.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use super::generalist::GeneralistSetup;
use super::references::{interceptor_outcomes, specialist_outcomes, Outcome};
use crate::db::{with_faults, Fault};
use crate::error::{Error, Result};
use crate::rl::general::{
    composition_name, evaluate_team_outcomes, CapTable, GeneralPolicy, Task, TaskSet,
};
use crate::rl::Policies;
use crate::sim::Arena;

/// Captures and the struck robots' share of the police at the captures.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultOutcome {
    /// Captures.
    pub captures: u64,
    /// Over the captures: struck robots at the capture / every robot at the capture
    /// (NaN without a capture).
    pub struck_share: f64,
}

/// One police team with and without one set of faults.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultRow {
    /// Map name.
    pub map: String,
    /// The composition.
    pub team: String,
    /// The faults, as given.
    pub faults: String,
    /// Episodes of each.
    pub episodes: u64,
    /// The generalist without and with the faults.
    pub generalist: [FaultOutcome; 2],
    /// The scripted interceptor without and with.
    pub interceptor: [FaultOutcome; 2],
    /// The specialist without and with, and its run directory.
    pub specialist: Option<(PathBuf, [FaultOutcome; 2])>,
}

/// One case: a map and composition (a [`Task`] of `setup.all_maps`), the faults, and
/// optionally a specialist run of that map and composition.
#[derive(Debug, Clone)]
pub struct FaultCase {
    /// Map and team.
    pub task: Task,
    /// Faults (all applied together).
    pub faults: Vec<Fault>,
    /// A single-team run of the same map and composition.
    pub specialist: Option<PathBuf>,
}

/// Captures and struck share of episodes given as (captured, engaged team indices).
fn outcome(eps: &[Outcome], struck: &[bool]) -> FaultOutcome {
    let (mut at, mut of) = (0usize, 0usize);
    for (_, engaged) in eps.iter().filter(|e| e.0) {
        at += engaged.iter().filter(|&&i| struck[i]).count();
        of += engaged.len();
    }
    FaultOutcome {
        captures: eps.iter().filter(|e| e.0).count() as u64,
        struck_share: at as f64 / of as f64,
    }
}

/// Run every case with and without its faults, `episodes` evaluation episodes from
/// `seed` each, against the scripted criminal.
pub fn fault_study(
    policy: &GeneralPolicy,
    setup: &GeneralistSetup,
    cases: &[FaultCase],
    episodes: u64,
    seed: u64,
) -> Result<Vec<FaultRow>> {
    crate::limits::eval_episodes("episodes", episodes)?;
    cases
        .iter()
        .map(|c| fault_case(policy, setup, c, episodes, seed))
        .collect()
}

fn fault_case(
    policy: &GeneralPolicy,
    setup: &GeneralistSetup,
    c: &FaultCase,
    episodes: u64,
    seed: u64,
) -> Result<FaultRow> {
    let (map, clean) = &setup.all_maps.maps[c.task.map];
    let (db, switches) = with_faults(&clean.db, &c.faults)?;
    let faulty = Arena::with_faults(
        db.clone(),
        clean.map.clone(),
        clean.config.clone(),
        switches,
    )?;
    let struck: Vec<bool> = c
        .task
        .team
        .iter()
        .map(|t| c.faults.iter().any(|f| f.degradation.robot == *t))
        .collect();
    // The policy reading the faulty database: the degraded copies' capability vectors.
    let mut aware = policy.clone();
    aware.caps = CapTable::new(&db);
    let arenas = [clean.clone(), faulty];
    let run = |i: usize| -> (FaultOutcome, FaultOutcome) {
        let one = TaskSet::new(
            vec![(map.clone(), arenas[i].clone())],
            vec![c.task.team.clone()],
        )
        .expect("one map, one team");
        let task = Task {
            map: 0,
            team: c.task.team.clone(),
        };
        let p = if i == 0 { policy } else { &aware };
        let g = evaluate_team_outcomes(p, &one, &task, &setup.cfg, episodes, seed);
        let s = interceptor_outcomes(&arenas[i], &c.task.team, episodes, seed);
        (outcome(&g, &struck), outcome(&s, &struck))
    };
    let (no, with) = (run(0), run(1));
    let specialist = match &c.specialist {
        Some(dir) => Some((
            dir.clone(),
            specialist_with_and_without(dir, &arenas, episodes, seed, &struck)?,
        )),
        None => None,
    };
    Ok(FaultRow {
        map: map.clone(),
        team: composition_name(&setup.db, &c.task.team),
        faults: c
            .faults
            .iter()
            .map(|f| f.label.as_str())
            .collect::<Vec<_>>()
            .join(" "),
        episodes,
        generalist: [no.0, with.0],
        interceptor: [no.1, with.1],
        specialist,
    })
}

/// The specialist run in `dir` on the clean and the faulty arena (its own simulator
/// settings must be the arenas').
fn specialist_with_and_without(
    dir: &std::path::Path,
    arenas: &[std::sync::Arc<Arena>; 2],
    episodes: u64,
    seed: u64,
    struck: &[bool],
) -> Result<[FaultOutcome; 2]> {
    let mut p = Policies::load(dir)?;
    let mut team = p.built.team.clone();
    team.sort_by_key(|t| t.index());
    let same = p.built.arena.map.name == arenas[0].map.name
        && p.built.arena.config == arenas[0].config
        && p.built.team == team
        && team.len() == struck.len();
    if !same {
        return Err(Error::request(format!(
            "{}: not a run of this map and composition under the generalist's simulator settings (its team sorted by type, --preset mappo)",
            dir.display()
        )));
    }
    let mut out = [FaultOutcome::default(); 2];
    for (i, arena) in arenas.iter().enumerate() {
        p.built.arena = arena.clone();
        out[i] = outcome(&specialist_outcomes(&p, episodes, seed), struck);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::{DataDir, Field};
    use crate::sim::{Episode, Police, PoliceScript, Status};

    #[test]
    fn a_fault_strikes_at_its_time_and_only_its_type() {
        let data = DataDir::resolve(None).unwrap();
        let db = data.database().unwrap();
        for bad in [
            "iris.v_max=0.5",
            "iris.v_max=0.5@-1s",
            "criminal.v_max=0.5@1s",
            "iris.v_max=x@1s",
        ] {
            assert!(Fault::parse(bad, &db).is_err(), "{bad}");
        }
        let f = Fault::parse("iris.v_max=0@2s", &db).unwrap();
        assert_eq!((f.at_s, f.degradation.field), (2.0, Field::VMax));
        // Two faults on one type add up; the copies keep the other fields.
        let half = Fault::parse("iris.v_max=0.5@1", &db).unwrap();
        let (d2, sw) = with_faults(&db, &[f.clone(), half]).unwrap();
        let iris = db.robot_by_name("iris").unwrap();
        let open = db.terrain_by_name("open").unwrap();
        assert_eq!(sw.len(), 2);
        assert_eq!((sw[0].at_s, sw[0].from), (1.0, iris));
        assert_eq!(sw[1].from, sw[0].to);
        assert_eq!(d2.capability(sw[0].to, open).v_max, 3.5);
        assert_eq!(d2.capability(sw[1].to, open).v_max, 0.0);
        assert_eq!(
            d2.capability(sw[1].to, open).accel,
            db.capability(iris, open).accel
        );
        let (db1, sw1) = with_faults(&db, &[f]).unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let arena = Arena::with_faults(db1, map, Default::default(), sw1.clone()).unwrap();
        let firefly = db.robot_by_name("firefly").unwrap();
        let mut ep = Episode::new(arena, &[firefly, iris], 3);
        let mut police = Police::new(PoliceScript::Intercept);
        let dt = ep.arena().config.dt_s;
        let mut speeds = Vec::new();
        while ep.status() == Status::Running && f64::from(speeds.len() as u32) * dt < 4.0 {
            let a = police.act(&ep);
            ep.step(&a);
            let v = ep.agents()[1].vel;
            speeds.push((ep.agents()[1].robot, v[0].hypot(v[1])));
        }
        let before = (1.9 / dt) as usize;
        assert_eq!(speeds[before].0, iris);
        assert!(
            speeds[before].1 > 0.5,
            "the iris moves before the fault: {:?}",
            speeds[before]
        );
        let after = (2.5 / dt) as usize;
        assert_eq!(speeds[after], (sw1[0].to, 0.0), "stopped after it");
        assert_eq!(ep.agents()[0].robot, firefly);
    }
}
