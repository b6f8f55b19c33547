//! Episode replays as JSON (`mixrl simulate --record`).

#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

/// One robot of a replay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayAgent {
    /// Fleet id (`criminal` for the target).
    pub id: String,
    /// Robot type name.
    pub robot: String,
    /// `uav` or `ugv`.
    pub kind: String,
}

/// A recorded episode: everything a viewer needs besides the map file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Replay {
    /// Format version.
    pub version: u32,
    /// Map name.
    pub map: String,
    /// Map file as given.
    pub map_path: String,
    /// Cell size in metres.
    pub cell_size_m: f64,
    /// Control step in seconds.
    pub dt_s: f64,
    /// The episode's seed.
    pub seed: u64,
    /// Police first, the criminal last.
    pub agents: Vec<ReplayAgent>,
    /// Positions (metres) per step, one `[x, y]` per agent; step 0 is the start.
    pub positions: Vec<Vec<[f64; 2]>>,
    /// `captured`, `site_reached` or `truncated`.
    pub outcome: String,
    /// Ids of the police within the capture radius at the capture.
    pub engaged: Vec<String>,
    /// With learned policies: what they saw, did and got per control step (written by
    /// `simulate --policy RUN --record`; absent for scripted police).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controls: Option<ReplayControls>,
}

/// The learned agents' side of a recorded episode. Observations and actions are the
/// policies' `f32` values written as `f64` (exact), so a reader can rebuild them bit
/// for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayControls {
    /// The agents the policies act for, in action order (police, then `criminal` when it
    /// learned).
    pub agents: Vec<String>,
    /// Simulator steps per control step.
    pub action_repeat: u32,
    /// Their observations before each control step and once more after the last one
    /// (agents × obs_len, agent-major).
    pub observations: Vec<Vec<f64>>,
    /// Their actions per control step (agents × 2, agent-major).
    pub actions: Vec<Vec<f64>>,
    /// Their training rewards per control step.
    pub rewards: Vec<Vec<f64>>,
}

impl Replay {
    /// Refuse (naming `path` and the field) a replay that is not of `map`: another cell
    /// size, or a position off the map by more than a cell (an edited or corrupted file:
    /// the simulator keeps every robot inside the map's walls).
    pub fn check_on_map(
        &self,
        map: &crate::db::Map,
        path: &std::path::Path,
    ) -> crate::error::Result<()> {
        use crate::error::DataError;
        if self.map != map.name {
            let m = format!(
                "'{}', but the map loaded for it ({}) is '{}'",
                self.map, self.map_path, map.name
            );
            return Err(DataError::new(path, None, "map", m).into());
        }
        let cell = map.cell_size_m;
        if (self.cell_size_m - cell).abs() > 1e-9 * cell {
            let m = format!(
                "{} m, but map '{}' has cells of {cell} m",
                self.cell_size_m, map.name
            );
            return Err(DataError::new(path, None, "cell_size_m", m).into());
        }
        let (w, h) = (f64::from(map.width) * cell, f64::from(map.height) * cell);
        for (k, step) in self.positions.iter().enumerate() {
            if let Some(p) = step.iter().find(|p| {
                !((-cell..=w + cell).contains(&p[0]) && (-cell..=h + cell).contains(&p[1]))
            }) {
                let num = |x: f64| {
                    if x.abs() < 1e6 {
                        format!("{x:.2}")
                    } else {
                        format!("{x:e}")
                    }
                };
                let m = format!(
                    "step {k}: [{}, {}] is off the {w} m × {h} m map '{}'",
                    num(p[0]),
                    num(p[1]),
                    map.name
                );
                return Err(DataError::new(path, None, "positions", m).into());
            }
        }
        Ok(())
    }
}
