//! Fleets: the police robots available, one `id,robot` row each.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::capabilities::{Database, RobotTypeId};
use super::csvio::read_table;
use crate::error::{read_to_string, DataError, Error, Result};

/// One police robot of a fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FleetRobot {
    /// Unique id, e.g. `police1`.
    pub id: String,
    /// Its type.
    pub robot: RobotTypeId,
}

/// A validated fleet: robots sorted by id (ascending, byte order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fleet {
    /// Name (the file stem).
    pub name: String,
    /// The file it was read from (or a label).
    pub path: PathBuf,
    robots: Vec<FleetRobot>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFleetRow {
    id: String,
    robot: String,
}

/// Whether `id` is a valid robot id: ASCII letters, digits, `_`, `-` and `.`, and not a
/// word a number parser reads as undefined (`inf`, `NaN`: a CSV writes those as empty).
///
/// Every allowed character sorts after `+`, so sorting `+`-joined id lists as
/// strings is the same as sorting them as sequences of ids.
pub fn valid_id(id: &str) -> bool {
    !id.is_empty()
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        && !id.parse::<f64>().is_ok_and(|x| !x.is_finite())
}

impl Fleet {
    /// The robot types of the robots `ids` (a police team, in order): every id once, each
    /// in the fleet, at least one.
    pub fn team_types(&self, ids: &[String]) -> Result<Vec<RobotTypeId>> {
        let mut out = Vec::new();
        for (k, id) in ids.iter().enumerate() {
            if ids[..k].contains(id) {
                return Err(Error::request(format!("--team: '{id}' is listed twice")));
            }
            let r = self.robots().iter().find(|r| &r.id == id).ok_or_else(|| {
                Error::request(format!(
                    "--team: fleet '{}' has no robot '{id}' (ids: {})",
                    self.name,
                    self.robots()
                        .iter()
                        .map(|r| r.id.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
            out.push(r.robot);
        }
        if out.is_empty() {
            return Err(Error::request("--team: give at least one robot id"));
        }
        Ok(out)
    }

    /// Build a fleet from `(id, type)` pairs; ids must be valid and unique, and no robot
    /// may be the target type.
    pub fn new(
        name: impl Into<String>,
        db: &Database,
        robots: impl IntoIterator<Item = (String, RobotTypeId)>,
    ) -> std::result::Result<Self, String> {
        let mut out: Vec<FleetRobot> = Vec::new();
        let mut ids = std::collections::HashSet::new();
        for (id, robot) in robots {
            if !valid_id(&id) {
                return Err(format!(
                    "'{id}' is not a valid id (letters, digits, '_', '-', '.'; not inf or NaN)"
                ));
            }
            if robot == db.target() {
                return Err(format!(
                    "'{id}' is of the target type '{}'",
                    db.robot(robot).name
                ));
            }
            if !ids.insert(id.clone()) {
                return Err(format!("duplicate id '{id}'"));
            }
            out.push(FleetRobot { id, robot });
        }
        if out.is_empty() {
            return Err("empty fleet".into());
        }
        out.sort_by(|a, b| a.id.cmp(&b.id));
        Ok(Self {
            name: name.into(),
            path: PathBuf::from("<memory>"),
            robots: out,
        })
    }

    /// Load and validate a fleet CSV (`id,robot`).
    pub fn load(path: &Path, db: &Database) -> Result<Self> {
        let text = read_to_string(path)?;
        Ok(Self::parse(path, &text, db)?)
    }

    /// Parse fleet CSV text; `path` is used in messages and its stem is the name.
    pub fn parse(path: &Path, text: &str, db: &Database) -> Result<Self, DataError> {
        let rows: Vec<(usize, RawFleetRow)> = read_table(path, text, &["id", "robot"])?;
        let mut seen: std::collections::HashMap<String, usize> = Default::default();
        let mut robots = Vec::new();
        for (line, r) in rows {
            if !valid_id(&r.id) {
                return Err(DataError::new(
                    path,
                    Some(line),
                    "id",
                    format!(
                        "'{}' is not a valid id (ASCII letters, digits, '_', '-', '.'; not inf or NaN)",
                        r.id
                    ),
                ));
            }
            if let Some(first) = seen.get(&r.id) {
                return Err(DataError::new(
                    path,
                    Some(line),
                    "id",
                    format!("duplicate id '{}' (first on line {first})", r.id),
                ));
            }
            let ty = db.robot_by_name(&r.robot).ok_or_else(|| {
                DataError::new(
                    path,
                    Some(line),
                    "robot",
                    format!("unknown robot type '{}' (not in robots.csv)", r.robot),
                )
            })?;
            if ty == db.target() {
                return Err(DataError::new(
                    path,
                    Some(line),
                    "robot",
                    format!(
                        "'{}' is the target type and cannot be in a police fleet",
                        r.robot
                    ),
                ));
            }
            seen.insert(r.id.clone(), line);
            robots.push((r.id, ty));
        }
        if robots.is_empty() {
            return Err(DataError::new(path, None, "", "the fleet has no robots"));
        }
        let name = path
            .file_stem()
            .map_or_else(|| "fleet".to_string(), |s| s.to_string_lossy().into_owned());
        let mut fleet =
            Fleet::new(name, db, robots).map_err(|m| DataError::new(path, None, "id", m))?;
        fleet.path = path.to_path_buf();
        Ok(fleet)
    }

    /// The robots, sorted by id.
    pub fn robots(&self) -> &[FleetRobot] {
        &self.robots
    }

    /// Number of robots.
    pub fn len(&self) -> usize {
        self.robots.len()
    }

    /// Whether the fleet is empty (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// Number of robots of each type, indexed by [`RobotTypeId::index`].
    pub fn type_counts(&self, db: &Database) -> Vec<u32> {
        let mut counts = vec![0u32; db.robots().len()];
        for r in &self.robots {
            counts[r.robot.index()] += 1;
        }
        counts
    }
}
