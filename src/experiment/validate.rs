//! The model against the simulator: every composition's analytic f_p beside the
//! scripted police's capture rate, and their rank correlation.

#![forbid(unsafe_code)]

use rayon::prelude::*;

use crate::analysis::spearman;
use crate::proficiency::{Composition, Scorer};
use crate::sim::{episode_seed, run_scripted, team_of, Arena, Status};

/// One composition's f_p and scripted captures.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationRow {
    /// The composition.
    pub composition: Composition,
    /// Its analytic f_p (model v1) for the area.
    pub f_p: f64,
    /// Captures by the scripted police.
    pub captures: u64,
}

/// Run `episodes` scripted episodes per composition (composition k's episodes from
/// `episode_seed(seed, k)`) on the current rayon pool; the rows in `comps`' order and
/// Spearman's ρ between f_p and the capture rate (NaN when a column is constant).
pub fn validate_model(
    arena: &std::sync::Arc<Arena>,
    scorer: &Scorer,
    comps: &[Composition],
    episodes: u64,
    seed: u64,
) -> (Vec<ValidationRow>, f64) {
    let rows: Vec<ValidationRow> = comps
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            let team = team_of(c);
            let run_seed = episode_seed(seed, ci as u64);
            let captures = (0..episodes)
                .into_par_iter()
                .filter(|&i| {
                    run_scripted(arena, &team, episode_seed(run_seed, i), false).status
                        == Status::Captured
                })
                .count() as u64;
            ValidationRow {
                composition: c.clone(),
                f_p: scorer.f_p(c),
                captures,
            }
        })
        .collect();
    let fps: Vec<f64> = rows.iter().map(|r| r.f_p).collect();
    let succ: Vec<f64> = rows
        .iter()
        .map(|r| r.captures as f64 / episodes as f64)
        .collect();
    let rho = spearman(&fps, &succ);
    (rows, rho)
}
