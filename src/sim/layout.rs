//! The observation's layout as data: every field's name, place, length and scale, in
//! the order [`Episode::observe_into`](super::Episode::observe_into) writes them.

#![forbid(unsafe_code)]

use super::world::{
    Arena, CAP_ACCEL_SCALE, CAP_RADIUS_SCALE_M, CAP_SPEED_SCALE, OBS_SITES, POS_SCALE_M, VEL_SCALE,
};

/// One field of an observation vector.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsField {
    /// Its name (`own.pos`, `criminal.rel_pos`, `teammate_1.seen`, `rays`, ...).
    pub name: String,
    /// First index.
    pub start: usize,
    /// Number of values.
    pub len: usize,
    /// What a value means: the quantity, its unit and the scale it is divided by.
    pub unit: String,
}

/// Fields in writing order, each placed after the one before.
#[derive(Default)]
struct Fields(Vec<ObsField>);

impl Fields {
    fn push(&mut self, name: impl Into<String>, len: usize, unit: impl Into<String>) {
        let start = self.0.last().map_or(0, |f| f.start + f.len);
        self.0.push(ObsField {
            name: name.into(),
            start,
            len,
            unit: unit.into(),
        });
    }

    fn other(&mut self, who: &str) {
        self.push(
            format!("{who}.seen"),
            1,
            "1 when seen this step, else 0 (and the next 4 are 0)",
        );
        self.push(
            format!("{who}.rel_pos"),
            2,
            format!("its position minus the agent's, m / {POS_SCALE_M}"),
        );
        self.push(
            format!("{who}.rel_vel"),
            2,
            format!("its velocity minus the agent's, m/s / {VEL_SCALE}"),
        );
    }
}

impl Arena {
    /// The layout of a police robot's observation (`criminal` false) or the criminal's,
    /// for a team of `n_police`: the simulator's part, [`Arena::obs_len`] values. A police
    /// robot sees the criminal first, then its teammates in team order without itself
    /// (`teammate_1`, ...); the criminal sees `police_1` ... `police_n`.
    pub fn obs_layout(&self, n_police: usize, criminal: bool) -> Vec<ObsField> {
        let mut f = Fields::default();
        f.push(
            "own.pos",
            2,
            "position / the map's extent (x, y; 0..1 on the map)",
        );
        f.push("own.vel", 2, format!("velocity, m/s / {VEL_SCALE}"));
        let caps = "on the terrain under the robot";
        f.push(
            "own.v_max",
            1,
            format!("speed cap {caps}, m/s / {CAP_SPEED_SCALE}"),
        );
        f.push(
            "own.accel",
            1,
            format!("acceleration cap {caps}, m/s² / {CAP_ACCEL_SCALE}"),
        );
        f.push(
            "own.obs_radius",
            1,
            format!("sensing radius {caps}, m / {CAP_RADIUS_SCALE_M}"),
        );
        let names: Vec<&str> = self.db.terrains().iter().map(|t| t.name.as_str()).collect();
        f.push(
            "own.terrain",
            names.len(),
            format!(
                "one-hot of the terrain under the robot: {}",
                names.join(", ")
            ),
        );
        if criminal {
            (1..=n_police).for_each(|k| f.other(&format!("police_{k}")));
        } else {
            f.other("criminal");
            (1..n_police).for_each(|k| f.other(&format!("teammate_{k}")));
        }
        for k in 1..=OBS_SITES {
            f.push(
                format!("site_{k}.rel_pos"),
                2,
                format!("the {k}. nearest site of interest minus the position, m / {POS_SCALE_M} (0 when none)"),
            );
        }
        f.push(
            "rays",
            self.config.n_rays as usize,
            format!(
                "free distance along each range ray (counter-clockwise from +x, evenly spaced) / {} m",
                self.config.ray_range_m
            ),
        );
        f.0
    }
}
