//! Calibration: scripted capture rates on uniform arenas, one per terrain and
//! composition, for the calibrated proficiency model.

#![forbid(unsafe_code)]

use std::path::Path;
use std::sync::Arc;

use rayon::prelude::*;

use super::batch::{episode_seed, run_scripted_with, PoliceScript};
use super::config::SimConfig;
use super::world::{Arena, Status};
use crate::db::{Database, Map, RobotTypeId, TerrainId};
use crate::error::Result;
use crate::proficiency::Composition;

/// Side of the uniform arena in cells (2 m cells: 80 m × 80 m).
pub const ARENA_CELLS: u32 = 40;

/// A uniform square arena of `terrain`: one site in the centre, the criminal spawning in
/// the four corners, the police at the middle of the four edges.
pub fn uniform_arena(db: &Database, terrain: TerrainId) -> Result<Map> {
    let n = ARENA_CELLS;
    let g = db.terrain(terrain).glyph;
    let row: String = std::iter::repeat_n(g, n as usize).collect();
    let grid = vec![row; n as usize].join("\n");
    let (lo, mid, hi) = (2, n / 2, n - 3);
    let text = format!(
        "name = \"uniform_{}\"\ncell_size = 2.0\ngrid = \"\"\"\n{grid}\n\"\"\"\n\
         [[areas]]\nname = \"arena\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\n\
         [[sois]]\nname = \"centre\"\nx = {mid}\ny = {mid}\n\
         [[police_spawns]]\nx = {mid}\ny = {lo}\n[[police_spawns]]\nx = {hi}\ny = {mid}\n\
         [[police_spawns]]\nx = {mid}\ny = {hi}\n[[police_spawns]]\nx = {lo}\ny = {mid}\n\
         [[criminal_spawns]]\nx = {lo}\ny = {lo}\n[[criminal_spawns]]\nx = {hi}\ny = {lo}\n\
         [[criminal_spawns]]\nx = {lo}\ny = {hi}\n[[criminal_spawns]]\nx = {hi}\ny = {hi}\n",
        db.terrain(terrain).name,
        n - 1,
        n - 1
    );
    Ok(Map::parse(
        Path::new(&format!("<uniform {}>", db.terrain(terrain).name)),
        &text,
        db,
    )?)
}

/// One calibrated (terrain, composition) cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRow {
    /// The terrain.
    pub terrain: TerrainId,
    /// The team composition.
    pub composition: Composition,
    /// Episodes run.
    pub episodes: u64,
    /// Of which captures.
    pub captures: u64,
}

/// The team for a composition, types in database order.
pub fn team_of(c: &Composition) -> Vec<RobotTypeId> {
    c.counts()
        .iter()
        .enumerate()
        .flat_map(|(t, &n)| std::iter::repeat_n(RobotTypeId::from_index(t), n as usize))
        .collect()
}

/// Run `episodes` episodes of the scripted police `police` for every terrain the target
/// can enter and every composition in `compositions`, on the current rayon pool.
/// `on_done` is called per finished (terrain, composition).
pub fn calibrate(
    db: &Database,
    config: &SimConfig,
    compositions: &[Composition],
    episodes: u64,
    seed: u64,
    police: PoliceScript,
    on_done: &(dyn Fn(&CalibrationRow) + Sync),
) -> Result<Vec<CalibrationRow>> {
    let mut out = Vec::new();
    for t in db.terrain_ids() {
        if db.capability(db.target(), t).v_max == 0.0 {
            continue;
        }
        let arena: Arc<Arena> = Arena::new(db.clone(), uniform_arena(db, t)?, config.clone());
        for (ci, c) in compositions.iter().enumerate() {
            let team = team_of(c);
            let run_seed = episode_seed(seed, (t.index() as u64) << 32 | ci as u64);
            let captures = (0..episodes)
                .into_par_iter()
                .filter(|&i| {
                    run_scripted_with(&arena, &team, episode_seed(run_seed, i), false, police)
                        .status
                        == Status::Captured
                })
                .count() as u64;
            let row = CalibrationRow {
                terrain: t,
                composition: c.clone(),
                episodes,
                captures,
            };
            on_done(&row);
            out.push(row);
        }
    }
    Ok(out)
}
