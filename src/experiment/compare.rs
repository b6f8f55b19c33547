//! Learned against optimized for one run: evaluate its policies (or the scripted pursuit
//! of some of its robots) and compare the police engaged in each capture with the
//! optimizer's best team (`mixrl compare`).

#![forbid(unsafe_code)]

use std::path::Path;

use rayon::prelude::*;

use crate::analysis::{
    agreement, optimizer_choice, scripted_subset_episode, Agreement, OptimizerChoice,
};
use crate::db::Scenario;
use crate::error::{Error, Result};
use crate::rl::{eval_seed, evaluate_against, CriminalMode, Policies};

/// What to compare in one run.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRequest {
    /// Evaluation episodes.
    pub episodes: u64,
    /// Evaluation seed (`None`: the run's).
    pub seed: Option<u64>,
    /// Task area (`None`: the map's only one).
    pub area: Option<String>,
    /// Police ids whose scripted pursuit replaces the learned policies (the others hold
    /// still) against the scripted criminal; empty: the learned policies.
    pub scripted: Vec<String>,
    /// The criminal the learned police face.
    pub opponent: CriminalMode,
}

/// One run compared: its policies, the evaluation seed used, the optimizer's choice and
/// the agreement over the captures.
pub struct RunComparison {
    /// The run's policies and config.
    pub policies: Policies,
    /// Evaluation seed.
    pub seed: u64,
    /// The optimizer's best team among the run's police.
    pub choice: OptimizerChoice,
    /// Engaged police against that choice.
    pub agreement: Agreement,
}

/// Compare the run in `dir` as `r` asks, on the current rayon pool. Use
/// [`Policies::load`]'s policies when they are already loaded: `policies`. `on_done` is
/// called once per finished episode (from any thread).
pub fn compare_run(
    dir: &Path,
    policies: Policies,
    r: &CompareRequest,
    on_done: &(dyn Fn() + Sync),
) -> Result<RunComparison> {
    let p = policies;
    let run = &p.config.run;
    let seed = r.seed.unwrap_or(run.seed);
    let arena = &p.built.arena;
    let db = &arena.db;
    let choice = optimizer_choice(
        db,
        &arena.map,
        r.area.as_deref(),
        &run.team,
        &p.built.team,
        &Scenario::default(),
    )?;
    for (k, id) in r.scripted.iter().enumerate() {
        if r.scripted[..k].contains(id) {
            return Err(Error::request(format!(
                "--scripted: '{id}' is listed twice"
            )));
        }
        if !run.team.contains(id) {
            return Err(Error::request(format!(
                "--scripted: '{id}' is not in the team of {} ({})",
                dir.display(),
                run.team.join(", ")
            )));
        }
    }
    let episodes: Vec<_> = if r.scripted.is_empty() {
        evaluate_against(&p, r.opponent, r.episodes, seed, on_done)
            .into_iter()
            .map(|e| (e.status, e.engaged))
            .collect()
    } else {
        let active: Vec<bool> = run.team.iter().map(|id| r.scripted.contains(id)).collect();
        (0..r.episodes)
            .into_par_iter()
            .map(|k| {
                let e = scripted_subset_episode(arena, &p.built.team, &active, eval_seed(seed, k));
                on_done();
                e
            })
            .collect()
    };
    let ag = agreement(&episodes, &choice, &p.built.team, db);
    Ok(RunComparison {
        policies: p,
        seed,
        choice,
        agreement: ag,
    })
}
