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

/// An `n` × `n` grid of `terrain`'s glyph, as a map's `grid` text.
fn uniform_grid(db: &Database, terrain: TerrainId, n: u32) -> String {
    let row: String = std::iter::repeat_n(db.terrain(terrain).glyph, n as usize).collect();
    vec![row; n as usize].join("\n")
}

/// A uniform square arena of `terrain`: one site in the centre, the criminal spawning in
/// the four corners, the police at the middle of the four edges.
pub fn uniform_arena(db: &Database, terrain: TerrainId) -> Result<Map> {
    let n = ARENA_CELLS;
    let grid = uniform_grid(db, terrain, n);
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

/// Side of the spread calibration arena in cells (2 m cells: 120 m × 120 m).
pub const SPREAD_CELLS: u32 = 60;

/// The spread calibration arena of `terrain` (`calibrate --arena spread`): four sites at
/// the quadrant centres, the police posted beside the sites, and the criminal from 24
/// entries at many distances from its nearest site (6 m to 33 m), so
/// that a team's capture rate is the share of entries it gets ahead of, not 0 % or 100 %
/// for a whole class of teams (the centre arena's one site and four far corners make
/// outcomes all-or-nothing).
pub fn spread_arena(db: &Database, terrain: TerrainId) -> Result<Map> {
    let n = SPREAD_CELLS;
    let grid = uniform_grid(db, terrain, n);
    let (a, b) = (n / 4, 3 * n / 4);
    let mut text = format!(
        "name = \"spread_{}\"\ncell_size = 2.0\ngrid = \"\"\"\n{grid}\n\"\"\"\n\
         [[areas]]\nname = \"arena\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\n",
        db.terrain(terrain).name,
        n - 1,
        n - 1,
    );
    // The police start beside the sites (robot k beside site k + a random offset), the
    // way a patrol would be posted: a team covers as many sites as it has robots.
    for (k, (x, y)) in [(a, a), (b, a), (a, b), (b, b)].iter().enumerate() {
        text += &format!("[[sois]]\nname = \"site{k}\"\nx = {x}\ny = {y}\n");
        text += &format!("[[police_spawns]]\nx = {}\ny = {}\n", x + 2, y);
    }
    // Entries: around each site at 3, 6, 9, 12, 15 and 21 cells, alternating directions
    // (outwards along the diagonal, and along each axis).
    let dirs: [(i64, i64); 6] = [(-1, 0), (0, -1), (-1, -1), (1, 0), (0, 1), (-1, 1)];
    let dists: [i64; 6] = [3, 6, 9, 12, 15, 21];
    for (si, &(sx, sy)) in [(a, a), (b, a), (a, b), (b, b)].iter().enumerate() {
        let flip = |d: (i64, i64)| match si {
            0 => d,
            1 => (-d.0, d.1),
            2 => (d.0, -d.1),
            _ => (-d.0, -d.1),
        };
        for (k, &dist) in dists.iter().enumerate() {
            let (dx, dy) = flip(dirs[k]);
            let x = (i64::from(sx) + dx * dist).clamp(1, i64::from(n) - 2);
            let y = (i64::from(sy) + dy * dist).clamp(1, i64::from(n) - 2);
            text += &format!("[[criminal_spawns]]\nx = {x}\ny = {y}\n");
        }
    }
    Ok(Map::parse(
        Path::new(&format!("<spread {}>", db.terrain(terrain).name)),
        &text,
        db,
    )?)
}

/// What a calibration runs: every composition on every terrain's arena.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationPlan<'a> {
    /// The compositions.
    pub compositions: &'a [Composition],
    /// Episodes per (terrain, composition).
    pub episodes: u64,
    /// Run seed.
    pub seed: u64,
    /// Scripted police.
    pub police: PoliceScript,
    /// Arena design.
    pub design: ArenaDesign,
}

/// Which calibration arena `calibrate` uses (`calibrate --arena`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ArenaDesign {
    /// One site in the centre, the criminal from the four corners
    #[default]
    Centre,
    /// Four sites, the police from the middle, 24 entries at every distance from a site
    Spread,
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
    plan: &CalibrationPlan,
    on_done: &(dyn Fn(&CalibrationRow) + Sync),
) -> Result<Vec<CalibrationRow>> {
    let CalibrationPlan {
        compositions,
        episodes,
        seed,
        police,
        design,
    } = *plan;
    let mut out = Vec::new();
    for t in db.terrain_ids() {
        if db.capability(db.target(), t).v_max == 0.0 {
            continue;
        }
        let map = match design {
            ArenaDesign::Centre => uniform_arena(db, t)?,
            ArenaDesign::Spread => spread_arena(db, t)?,
        };
        let arena: Arc<Arena> = Arena::new(db.clone(), map, config.clone())?;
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
