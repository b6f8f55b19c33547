//! The observation's layout as data: every field's name, place, length, scale and
//! bounds, in the order [`Episode::observe_into`](super::Episode::observe_into) writes
//! them.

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
    /// The least value it can take.
    pub low: f64,
    /// The greatest value it can take.
    pub high: f64,
}

/// Bounds of the scaled observation values on one arena: what no value of a kind can
/// exceed in magnitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObsBounds {
    /// A relative position (the map's diagonal / 50 m).
    pub rel_pos: f64,
    /// A velocity (twice the fastest speed cap in the database / 10 m/s: a collision can
    /// push a robot past its cap for a moment).
    pub vel: f64,
    /// The largest speed cap, acceleration cap and sensing radius, scaled.
    pub caps: [f64; 3],
}

/// Fields in writing order, each placed after the one before.
#[derive(Default)]
struct Fields(Vec<ObsField>);

impl Fields {
    fn push(
        &mut self,
        name: impl Into<String>,
        len: usize,
        unit: impl Into<String>,
        range: (f64, f64),
    ) {
        let start = self.0.last().map_or(0, |f| f.start + f.len);
        self.0.push(ObsField {
            name: name.into(),
            start,
            len,
            unit: unit.into(),
            low: range.0,
            high: range.1,
        });
    }

    fn other(&mut self, who: &str, b: &ObsBounds) {
        let seen = "1 when seen this step, else 0 (and the next 4 are 0)";
        self.push(format!("{who}.seen"), 1, seen, (0.0, 1.0));
        let pos = format!("its position minus the agent's, m / {POS_SCALE_M}");
        self.push(format!("{who}.rel_pos"), 2, pos, (-b.rel_pos, b.rel_pos));
        let vel = format!("its velocity minus the agent's, m/s / {VEL_SCALE}");
        self.push(
            format!("{who}.rel_vel"),
            2,
            vel,
            (-2.0 * b.vel, 2.0 * b.vel),
        );
    }
}

impl Arena {
    /// The bounds of the scaled observation values on this arena.
    pub fn obs_bounds(&self) -> ObsBounds {
        let mut caps = [0.0f64; 3];
        for r in self.db.robot_ids() {
            for t in self.db.terrain_ids() {
                let c = self.db.capability(r, t);
                caps[0] = caps[0].max(c.v_max / CAP_SPEED_SCALE);
                caps[1] = caps[1].max(c.accel / CAP_ACCEL_SCALE);
                caps[2] = caps[2].max(c.obs_radius / CAP_RADIUS_SCALE_M);
            }
        }
        let [w, h] = self.extent_m();
        ObsBounds {
            rel_pos: w.hypot(h) / POS_SCALE_M,
            vel: 2.0 * caps[0] * CAP_SPEED_SCALE / VEL_SCALE,
            caps,
        }
    }

    /// The layout of a police robot's observation (`criminal` false) or the criminal's,
    /// for a team of `n_police`: the simulator's part, [`Arena::obs_len`] values. A police
    /// robot sees the criminal first, then its teammates in team order without itself
    /// (`teammate_1`, ...); the criminal sees `police_1` ... `police_n`.
    pub fn obs_layout(&self, n_police: usize, criminal: bool) -> Vec<ObsField> {
        let b = self.obs_bounds();
        let unit = (0.0, 1.0);
        let mut f = Fields::default();
        let pos = "position / the map's extent (x, y; 0..1 on the map)";
        f.push("own.pos", 2, pos, unit);
        let vel = format!("velocity, m/s / {VEL_SCALE}");
        f.push("own.vel", 2, vel, (-b.vel, b.vel));
        let on = "on the terrain under the robot";
        let cap = |k: usize| (0.0, b.caps[k]);
        f.push(
            "own.v_max",
            1,
            format!("speed cap {on}, m/s / {CAP_SPEED_SCALE}"),
            cap(0),
        );
        f.push(
            "own.accel",
            1,
            format!("acceleration cap {on}, m/s² / {CAP_ACCEL_SCALE}"),
            cap(1),
        );
        f.push(
            "own.obs_radius",
            1,
            format!("sensing radius {on}, m / {CAP_RADIUS_SCALE_M}"),
            cap(2),
        );
        let names: Vec<&str> = self.db.terrains().iter().map(|t| t.name.as_str()).collect();
        let one_hot = format!(
            "one-hot of the terrain under the robot: {}",
            names.join(", ")
        );
        f.push("own.terrain", names.len(), one_hot, unit);
        if criminal {
            (1..=n_police).for_each(|k| f.other(&format!("police_{k}"), &b));
        } else {
            f.other("criminal", &b);
            (1..n_police).for_each(|k| f.other(&format!("teammate_{k}"), &b));
        }
        for k in 1..=OBS_SITES {
            let site = format!(
                "the {k}. nearest site of interest minus the position, m / {POS_SCALE_M} (0 when none)"
            );
            f.push(
                format!("site_{k}.rel_pos"),
                2,
                site,
                (-b.rel_pos, b.rel_pos),
            );
        }
        let rays = format!(
            "free distance along each range ray (counter-clockwise from +x, evenly spaced) / {} m",
            self.config.ray_range_m
        );
        f.push("rays", self.config.n_rays as usize, rays, unit);
        f.0
    }
}
