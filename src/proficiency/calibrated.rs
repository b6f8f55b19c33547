//! The calibrated model: f_eta(e, S) = rate(e, S)^{w_e}, with rate the capture rate of
//! composition S measured by `mixrl calibrate` on a uniform arena of terrain e
//! (`data/capabilities/proficiency_table.csv`). Terrains the target cannot enter keep
//! f_eta = 1, as in v1.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::Composition;
use crate::db::{Database, TerrainId};
use crate::error::{read_to_string, DataError, Result};

/// Header of the table file.
pub const TABLE_HEADER: [&str; 8] = [
    "terrain",
    "composition",
    "size",
    "episodes",
    "captures",
    "capture_rate",
    "ci95_low",
    "ci95_high",
];

/// Measured capture rates per (terrain, composition).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CalibratedTable {
    rates: BTreeMap<(usize, Vec<u32>), (u64, u64)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Row {
    terrain: String,
    composition: String,
    size: u32,
    episodes: u64,
    captures: u64,
    capture_rate: f64,
    ci95_low: f64,
    ci95_high: f64,
}

/// The 95% Wilson score interval of `k` successes in `n` trials.
pub fn wilson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let z = 1.96f64;
    let p = k / n;
    let c = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / (1.0 + z * z / n);
    ((c - h).max(0.0), (c + h).min(1.0))
}

/// The composition of a `firefly+iris` style label (any order, repeats count); the
/// message names the first word that is not a police robot type.
pub fn composition_from_label(
    db: &Database,
    label: &str,
) -> std::result::Result<Composition, String> {
    let mut counts = vec![0u32; db.robots().len()];
    for name in label.split('+') {
        let ty = db
            .robot_by_name(name)
            .filter(|&ty| ty != db.target())
            .ok_or_else(|| format!("'{name}' is not a police robot type"))?;
        counts[ty.index()] += 1;
    }
    Ok(Composition::new(counts))
}

/// `firefly+iris` style label of a composition (types in database order).
pub fn composition_label(db: &Database, c: &Composition) -> String {
    let mut parts = Vec::new();
    for (t, &n) in c.counts().iter().enumerate() {
        for _ in 0..n {
            parts.push(db.robots()[t].name.as_str());
        }
    }
    parts.join("+")
}

impl CalibratedTable {
    /// Add a measurement.
    pub fn insert(&mut self, terrain: TerrainId, c: &Composition, episodes: u64, captures: u64) {
        self.rates
            .insert((terrain.index(), c.counts().to_vec()), (episodes, captures));
    }

    /// The capture rate of `c` on `terrain`, if measured.
    pub fn rate(&self, terrain: TerrainId, c: &Composition) -> Option<f64> {
        self.rates
            .get(&(terrain.index(), c.counts().to_vec()))
            .map(|&(n, k)| k as f64 / n as f64)
    }

    /// Team sizes present in the table.
    pub fn sizes(&self) -> Vec<u32> {
        let mut s: Vec<u32> = self.rates.keys().map(|(_, c)| c.iter().sum()).collect();
        s.sort_unstable();
        s.dedup();
        s
    }

    /// The table as CSV text (rows sorted by terrain, then composition).
    pub fn to_csv(&self, db: &Database) -> String {
        let mut s = TABLE_HEADER.join(",");
        s.push('\n');
        for ((t, counts), &(n, k)) in &self.rates {
            let c = Composition::new(counts.clone());
            let (lo, hi) = wilson(k, n);
            s.push_str(&format!(
                "{},{},{},{n},{k},{:.6},{lo:.6},{hi:.6}\n",
                db.terrain(TerrainId::from_index(*t)).name,
                composition_label(db, &c),
                c.size(),
                k as f64 / n as f64
            ));
        }
        s
    }

    /// Load a table written by `mixrl calibrate`.
    pub fn load(path: &Path, db: &Database) -> Result<Self> {
        let text = read_to_string(path)?;
        Ok(Self::parse(path, &text, db)?)
    }

    /// Parse table text; `path` is used in messages.
    pub fn parse(path: &Path, text: &str, db: &Database) -> Result<Self, DataError> {
        let rows: Vec<(usize, Row)> = crate::db::read_csv_table(path, text, &TABLE_HEADER)?;
        let mut out = Self::default();
        for (line, r) in rows {
            let err = |field: &str, msg: String| DataError::new(path, Some(line), field, msg);
            let t = db
                .terrain_by_name(&r.terrain)
                .ok_or_else(|| err("terrain", format!("unknown terrain '{}'", r.terrain)))?;
            let c =
                composition_from_label(db, &r.composition).map_err(|m| err("composition", m))?;
            if c.size() != r.size {
                return Err(err(
                    "size",
                    format!(
                        "{} robots in '{}', size says {}",
                        c.size(),
                        r.composition,
                        r.size
                    ),
                ));
            }
            if r.episodes == 0 || r.captures > r.episodes {
                return Err(err(
                    "captures",
                    format!("{} captures of {} episodes", r.captures, r.episodes),
                ));
            }
            for (f, v) in [
                ("capture_rate", r.capture_rate),
                ("ci95_low", r.ci95_low),
                ("ci95_high", r.ci95_high),
            ] {
                if !(0.0..=1.0).contains(&v) {
                    return Err(err(f, format!("{v} is outside [0, 1]")));
                }
            }
            if (r.capture_rate - r.captures as f64 / r.episodes as f64).abs() > 1e-6 {
                return Err(err(
                    "capture_rate",
                    format!("{} is not captures / episodes", r.capture_rate),
                ));
            }
            // The interval holds the rate (to the file's six decimals).
            if r.ci95_low > r.capture_rate + 1e-6 || r.ci95_high < r.capture_rate - 1e-6 {
                return Err(err(
                    "ci95_low",
                    format!(
                        "the interval {}..{} does not hold the rate {}",
                        r.ci95_low, r.ci95_high, r.capture_rate
                    ),
                ));
            }
            if out.rates.contains_key(&(t.index(), c.counts().to_vec())) {
                return Err(err(
                    "composition",
                    format!("duplicate row for {} on {}", r.composition, r.terrain),
                ));
            }
            out.insert(t, &c, r.episodes, r.captures);
        }
        Ok(out)
    }
}
