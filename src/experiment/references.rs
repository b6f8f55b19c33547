//! The generalist beside its references on the same evaluation episodes: the scripted
//! interceptor (the hand-written reference) and single-team specialists (training runs
//! of one composition on one map, the upper reference), per map and composition.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;

use super::generalist::{GeneralistSetup, HELD_OUT_MAP};
use crate::db::RobotTypeId;
use crate::error::{Error, Result};
use crate::rl::general::{composition_name, evaluate_team, GeneralPolicy, Task};
use crate::rl::{eval_seed, evaluate_against, CriminalKind, Policies};
use crate::sim::{run_scripted_with, Arena, PoliceScript, Status};

/// One map and composition: captures of the generalist, the interceptor and (when a
/// run was given for it) the specialist, on the same `episodes` evaluation episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRow {
    /// Map name.
    pub map: String,
    /// The composition, `firefly+iris`.
    pub team: String,
    /// Whether the composition was held out of the generalist's training.
    pub held_out_team: bool,
    /// Whether the map was.
    pub held_out_map: bool,
    /// Episodes of each.
    pub episodes: u64,
    /// The generalist's captures.
    pub generalist: u64,
    /// The scripted interceptor's.
    pub interceptor: u64,
    /// The specialist's, with its run directory.
    pub specialist: Option<(PathBuf, u64)>,
}

/// One evaluation episode: whether it was a capture, and the police (team indices)
/// within the capture radius at its end.
pub(super) type Outcome = (bool, Vec<usize>);

/// The scripted interceptor with `team` on `arena`: `episodes` episodes from the
/// evaluation seeds of `seed` (the learned police's episodes).
pub(super) fn interceptor_outcomes(
    arena: &Arc<Arena>,
    team: &[RobotTypeId],
    episodes: u64,
    seed: u64,
) -> Vec<Outcome> {
    (0..episodes)
        .into_par_iter()
        .map(|k| {
            let s = run_scripted_with(
                arena,
                team,
                eval_seed(seed, k),
                false,
                PoliceScript::Intercept,
            );
            (s.status == Status::Captured, s.engaged)
        })
        .collect()
}

/// A specialist's deterministic police against the scripted criminal on the same
/// episodes.
pub(super) fn specialist_outcomes(p: &Policies, episodes: u64, seed: u64) -> Vec<Outcome> {
    evaluate_against(p, CriminalKind::Scripted, episodes, seed, &|| {})
        .into_iter()
        .map(|e| (e.status == Status::Captured, e.engaged))
        .collect()
}

/// A specialist run: its map, its composition (sorted as the generalist's) and actors.
struct Specialist {
    dir: PathBuf,
    map: String,
    team: String,
    policies: Policies,
}

fn specialist(dir: &Path, setup: &GeneralistSetup) -> Result<Specialist> {
    let policies = Policies::load(dir)?;
    let mut team = policies.built.team.clone();
    team.sort_by_key(|t| t.index());
    let map = policies.built.arena.map.name.clone();
    let ours = setup.all_maps.maps.iter().find(|m| m.0 == map);
    let Some((_, arena)) = ours else {
        return Err(Error::request(format!(
            "{}: a run on map '{map}', which the generalist is not evaluated on",
            dir.display()
        )));
    };
    if arena.config != policies.built.arena.config {
        return Err(Error::request(format!(
            "{}: the run's simulator settings are not the generalist's on '{map}' (train it with --preset mappo)",
            dir.display()
        )));
    }
    Ok(Specialist {
        dir: dir.to_path_buf(),
        map,
        team: composition_name(&setup.db, &team),
        policies,
    })
}

/// `policy`, the interceptor and the specialist runs in `specialists` (matched to the
/// cases by map and composition; a run matching none is refused) on every case of
/// `cases` (indices into `setup.all_maps`), `episodes` episodes from the evaluation
/// seeds of `seed` against the scripted criminal, deterministic actions.
pub fn generalist_references(
    policy: &GeneralPolicy,
    setup: &GeneralistSetup,
    cases: &[Task],
    specialists: &[PathBuf],
    episodes: u64,
    seed: u64,
) -> Result<Vec<ReferenceRow>> {
    crate::limits::eval_episodes("episodes", episodes)?;
    let runs = specialists
        .iter()
        .map(|d| specialist(d, setup))
        .collect::<Result<Vec<_>>>()?;
    let tasks = &setup.all_maps;
    let rows: Vec<ReferenceRow> = cases
        .par_iter()
        .map(|task| {
            let (map, arena) = &tasks.maps[task.map];
            let team = composition_name(&setup.db, &task.team);
            let captures = |o: Vec<Outcome>| o.iter().filter(|e| e.0).count() as u64;
            let interceptor = captures(interceptor_outcomes(arena, &task.team, episodes, seed));
            let specialist = runs
                .iter()
                .find(|r| r.map == *map && r.team == team)
                .map(|r| {
                    let eps = specialist_outcomes(&r.policies, episodes, seed);
                    (r.dir.clone(), captures(eps))
                });
            ReferenceRow {
                held_out_map: map == HELD_OUT_MAP,
                map: map.clone(),
                held_out_team: setup.split.held_out.contains(&task.team),
                team,
                episodes,
                generalist: evaluate_team(policy, tasks, task, &setup.cfg, episodes, seed),
                interceptor,
                specialist,
            }
        })
        .collect();
    if let Some(r) = runs
        .iter()
        .find(|r| !rows.iter().any(|x| x.map == r.map && x.team == r.team))
    {
        return Err(Error::request(format!(
            "{}: its map and composition ({} on {}) are not among the cases evaluated",
            r.dir.display(),
            r.team,
            r.map
        )));
    }
    Ok(rows)
}

/// The ratios over rows with a specialist, where the generalist or the
/// specialist captures at least once (rows where neither does are left out and counted).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSummary {
    /// Held-out compositions on training maps: the generalist's mean capture rate over
    /// the specialists' mean (`None` without such rows).
    pub held_out_teams_ratio: Option<f64>,
    /// The smallest per-row ratio generalist / specialist among those rows, with its
    /// map and composition.
    pub held_out_teams_worst: Option<(String, String, f64)>,
    /// The held-out map: the generalist's mean over the specialists' mean.
    pub held_out_map_ratio: Option<f64>,
    /// Rows with a specialist where neither captures (not counted above).
    pub neither: usize,
}

/// [`ReferenceSummary`] of `rows`.
pub fn summarize_references(rows: &[ReferenceRow]) -> ReferenceSummary {
    let rate = |c: u64, r: &ReferenceRow| c as f64 / r.episodes.max(1) as f64;
    let counted: Vec<(&ReferenceRow, f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            r.specialist
                .as_ref()
                .map(|s| (r, rate(r.generalist, r), rate(s.1, r)))
        })
        .filter(|(_, g, s)| *g > 0.0 || *s > 0.0)
        .collect();
    let ratio = |keep: &dyn Fn(&ReferenceRow) -> bool| {
        let pick: Vec<_> = counted.iter().filter(|(r, _, _)| keep(r)).collect();
        let (g, s) = pick
            .iter()
            .fold((0.0, 0.0), |a, (_, g, s)| (a.0 + g, a.1 + s));
        (!pick.is_empty() && s > 0.0).then(|| g / s)
    };
    let teams = |r: &ReferenceRow| r.held_out_team && !r.held_out_map;
    let worst = counted
        .iter()
        .filter(|(r, _, _)| teams(r))
        .map(|(r, g, s)| {
            let q = if *s > 0.0 { g / s } else { f64::INFINITY };
            (r.map.clone(), r.team.clone(), q)
        })
        .min_by(|a, b| a.2.total_cmp(&b.2));
    ReferenceSummary {
        held_out_teams_ratio: ratio(&teams),
        held_out_teams_worst: worst,
        held_out_map_ratio: ratio(&|r: &ReferenceRow| r.held_out_map),
        neither: rows.iter().filter(|r| r.specialist.is_some()).count() - counted.len(),
    }
}
