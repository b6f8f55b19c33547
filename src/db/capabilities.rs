//! Terrains, robot types and their per-terrain capabilities.

#![forbid(unsafe_code)]

use std::path::Path;

use serde::Deserialize;

use super::csvio::{check_name, non_negative, read_table};
use crate::error::{read_to_string, DataError, Result};

/// Index of a terrain in `terrains.csv` order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TerrainId(pub(crate) u8);

impl TerrainId {
    /// Position in the database's terrain list.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The id at position `i` (must be below the number of terrains of the database it is used with).
    pub fn from_index(i: usize) -> Self {
        Self(u8::try_from(i).expect("at most 255 terrains"))
    }
}

/// Index of a robot type in `robots.csv` order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RobotTypeId(pub(crate) u8);

impl RobotTypeId {
    /// Position in the database's robot type list.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The id at position `i` (must be below the number of robot types of the database it is used with).
    pub fn from_index(i: usize) -> Self {
        Self(u8::try_from(i).expect("at most 255 robot types"))
    }
}

/// Which layer a terrain is a solid obstacle for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solid {
    /// Passable for every robot.
    None,
    /// Solid for ground robots; drones fly over it.
    Ground,
    /// Solid for every robot.
    All,
}

impl Solid {
    /// Whether a robot of `kind` is blocked by this terrain.
    pub fn blocks(self, kind: RobotKind) -> bool {
        match self {
            Solid::None => false,
            Solid::Ground => kind == RobotKind::Ugv,
            Solid::All => true,
        }
    }

    /// The CSV spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Solid::None => "none",
            Solid::Ground => "ground",
            Solid::All => "all",
        }
    }
}

/// Aerial or ground robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotKind {
    /// Unmanned aerial vehicle (flies over `ground`-solid terrain).
    Uav,
    /// Unmanned ground vehicle.
    Ugv,
}

impl RobotKind {
    /// The CSV spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            RobotKind::Uav => "uav",
            RobotKind::Ugv => "ugv",
        }
    }
}

/// One row of `terrains.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// Name, e.g. `open`.
    pub name: String,
    /// The one-character glyph used in map grids.
    pub glyph: char,
    /// Which layer the terrain is solid for.
    pub solid_for: Solid,
    /// Free text.
    pub description: String,
}

/// One row of `robots.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotType {
    /// Name, e.g. `iris`.
    pub name: String,
    /// Aerial or ground.
    pub kind: RobotKind,
    /// Body radius in metres.
    pub body_radius_m: f64,
    /// Free text.
    pub description: String,
}

/// A robot type's capability on one terrain (`capabilities.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capability {
    /// Top speed in m/s; 0 means the robot cannot move there.
    pub v_max: f64,
    /// Acceleration cap in m/s².
    pub accel: f64,
    /// Sensing (observation) radius in m; 0 means it sees nothing there.
    pub obs_radius: f64,
}

/// The name of the target robot type that every database must define.
pub const TARGET: &str = "criminal";

/// The capability-and-terrain database: terrains, robot types, and one
/// [`Capability`] per robot type and terrain.
#[derive(Debug, Clone, PartialEq)]
pub struct Database {
    terrains: Vec<Terrain>,
    robots: Vec<RobotType>,
    /// Robot-major: `caps[robot * n_terrains + terrain]`.
    caps: Vec<Capability>,
    target: RobotTypeId,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerrain {
    terrain: String,
    glyph: String,
    solid_for: String,
    description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    robot: String,
    kind: String,
    body_radius: f64,
    description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCapability {
    robot: String,
    terrain: String,
    v_max: f64,
    accel: f64,
    obs_radius: f64,
}

impl Database {
    /// Build a database from validated parts; `caps` is robot-major
    /// (`caps[robot][terrain]`). Checks what [`Database::load`] checks, without line numbers.
    pub fn new(
        terrains: Vec<Terrain>,
        robots: Vec<RobotType>,
        caps: Vec<Vec<Capability>>,
    ) -> std::result::Result<Self, String> {
        if terrains.is_empty() || terrains.len() > 255 {
            return Err("need 1 to 255 terrains".into());
        }
        if robots.is_empty() || robots.len() > 255 {
            return Err("need 1 to 255 robot types".into());
        }
        let target = robots
            .iter()
            .position(|r| r.name == TARGET)
            .ok_or_else(|| format!("no '{TARGET}' robot type (the target)"))?;
        if robots[target].kind != RobotKind::Ugv {
            return Err(format!("the target '{TARGET}' must be of kind ugv"));
        }
        if caps.len() != robots.len() || caps.iter().any(|c| c.len() != terrains.len()) {
            return Err("need one capability per robot type and terrain".into());
        }
        for (r, row) in caps.iter().enumerate() {
            for (t, c) in row.iter().enumerate() {
                check_capability(&robots[r], &terrains[t], c)?;
            }
        }
        Ok(Self {
            terrains,
            robots,
            caps: caps.into_iter().flatten().collect(),
            target: RobotTypeId(target as u8),
        })
    }

    /// Load `terrains.csv`, `robots.csv` and `capabilities.csv` from `dir`
    /// (normally `data/capabilities`).
    pub fn load(dir: &Path) -> Result<Self> {
        let tp = dir.join("terrains.csv");
        let rp = dir.join("robots.csv");
        let cp = dir.join("capabilities.csv");
        Self::parse(
            (&tp, &read_to_string(&tp)?),
            (&rp, &read_to_string(&rp)?),
            (&cp, &read_to_string(&cp)?),
        )
    }

    /// Parse the three tables from strings; each comes with the path used in messages.
    pub fn parse(
        terrains: (&Path, &str),
        robots: (&Path, &str),
        capabilities: (&Path, &str),
    ) -> Result<Self> {
        let terrains = parse_terrains(terrains.0, terrains.1)?;
        let (robots, target) = parse_robots(robots.0, robots.1)?;
        let caps = parse_capabilities(capabilities.0, capabilities.1, &terrains, &robots)?;
        Ok(Self {
            terrains,
            robots,
            caps,
            target,
        })
    }

    /// All terrains, in file order.
    pub fn terrains(&self) -> &[Terrain] {
        &self.terrains
    }

    /// Terrain ids, in file order.
    pub fn terrain_ids(&self) -> impl Iterator<Item = TerrainId> + '_ {
        (0..self.terrains.len()).map(|i| TerrainId(i as u8))
    }

    /// One terrain.
    pub fn terrain(&self, id: TerrainId) -> &Terrain {
        &self.terrains[id.index()]
    }

    /// The terrain drawn with `glyph`.
    pub fn terrain_by_glyph(&self, glyph: char) -> Option<TerrainId> {
        self.terrains
            .iter()
            .position(|t| t.glyph == glyph)
            .map(|i| TerrainId(i as u8))
    }

    /// The terrain called `name`.
    pub fn terrain_by_name(&self, name: &str) -> Option<TerrainId> {
        self.terrains
            .iter()
            .position(|t| t.name == name)
            .map(|i| TerrainId(i as u8))
    }

    /// All robot types (police types and the target), in file order.
    pub fn robots(&self) -> &[RobotType] {
        &self.robots
    }

    /// Robot type ids, in file order.
    pub fn robot_ids(&self) -> impl Iterator<Item = RobotTypeId> + '_ {
        (0..self.robots.len()).map(|i| RobotTypeId(i as u8))
    }

    /// One robot type.
    pub fn robot(&self, id: RobotTypeId) -> &RobotType {
        &self.robots[id.index()]
    }

    /// The robot type called `name`.
    pub fn robot_by_name(&self, name: &str) -> Option<RobotTypeId> {
        self.robots
            .iter()
            .position(|r| r.name == name)
            .map(|i| RobotTypeId(i as u8))
    }

    /// The target robot type (`criminal`).
    pub fn target(&self) -> RobotTypeId {
        self.target
    }

    /// Capability of robot type `robot` on terrain `terrain`.
    pub fn capability(&self, robot: RobotTypeId, terrain: TerrainId) -> Capability {
        self.caps[robot.index() * self.terrains.len() + terrain.index()]
    }

    /// Append a copy of robot type `r` named `name` (same kind, body and capabilities),
    /// for a fault that turns a robot into a degraded version of its type mid-episode.
    pub fn push_variant(
        &mut self,
        r: RobotTypeId,
        name: &str,
    ) -> std::result::Result<RobotTypeId, String> {
        if self.robots.len() >= 255 {
            return Err("need 1 to 255 robot types".into());
        }
        if self.robot_by_name(name).is_some() {
            return Err(format!("a robot type '{name}' exists already"));
        }
        let mut robot = self.robot(r).clone();
        robot.name = name.to_string();
        let n = self.terrains.len();
        let row: Vec<Capability> = self.caps[r.index() * n..(r.index() + 1) * n].to_vec();
        self.robots.push(robot);
        self.caps.extend(row);
        Ok(RobotTypeId((self.robots.len() - 1) as u8))
    }

    /// Replace one capability (for what-if studies). Checks the same rules as loading.
    pub fn set_capability(
        &mut self,
        robot: RobotTypeId,
        terrain: TerrainId,
        cap: Capability,
    ) -> std::result::Result<(), String> {
        check_capability(self.robot(robot), self.terrain(terrain), &cap)?;
        let n = self.terrains.len();
        self.caps[robot.index() * n + terrain.index()] = cap;
        Ok(())
    }
}

fn check_capability(
    robot: &RobotType,
    terrain: &Terrain,
    c: &Capability,
) -> std::result::Result<(), String> {
    for (field, v) in [
        ("v_max", c.v_max),
        ("accel", c.accel),
        ("obs_radius", c.obs_radius),
    ] {
        if !v.is_finite() || v < 0.0 {
            return Err(format!(
                "{field} of {} on {} is {v}: must be finite and at least 0",
                robot.name, terrain.name
            ));
        }
    }
    if terrain.solid_for.blocks(robot.kind) && c.v_max != 0.0 {
        return Err(format!(
            "v_max of {} on {} must be 0: {} is solid for {} robots",
            robot.name,
            terrain.name,
            terrain.name,
            robot.kind.as_str()
        ));
    }
    if c.v_max > 0.0 && c.accel == 0.0 {
        return Err(format!(
            "accel of {} on {} is 0 while v_max is {}: the robot could never start moving",
            robot.name, terrain.name, c.v_max
        ));
    }
    Ok(())
}

fn parse_terrains(path: &Path, text: &str) -> Result<Vec<Terrain>, DataError> {
    let rows: Vec<(usize, RawTerrain)> = read_table(
        path,
        text,
        &["terrain", "glyph", "solid_for", "description"],
    )?;
    let mut out: Vec<Terrain> = Vec::new();
    let mut names = std::collections::HashSet::new();
    for (line, r) in rows {
        if out.len() == 255 {
            return Err(DataError::new(
                path,
                Some(line),
                "terrain",
                "more than 255 terrains",
            ));
        }
        check_name(path, line, "terrain", &r.terrain)?;
        if !names.insert(r.terrain.clone()) {
            return Err(DataError::new(
                path,
                Some(line),
                "terrain",
                format!("duplicate terrain '{}'", r.terrain),
            ));
        }
        let mut chars = r.glyph.chars();
        let glyph = match (chars.next(), chars.next()) {
            (Some(g), None) if !g.is_whitespace() && g != '"' && g != '\\' => g,
            _ => {
                return Err(DataError::new(
                    path,
                    Some(line),
                    "glyph",
                    format!("'{}' is not a single visible character", r.glyph),
                ))
            }
        };
        if let Some(t) = out.iter().find(|t| t.glyph == glyph) {
            return Err(DataError::new(
                path,
                Some(line),
                "glyph",
                format!("glyph '{glyph}' is already used by terrain '{}'", t.name),
            ));
        }
        let solid_for = match r.solid_for.as_str() {
            "none" => Solid::None,
            "ground" => Solid::Ground,
            "all" => Solid::All,
            other => {
                return Err(DataError::new(
                    path,
                    Some(line),
                    "solid_for",
                    format!("'{other}' is not one of none, ground, all"),
                ))
            }
        };
        out.push(Terrain {
            name: r.terrain,
            glyph,
            solid_for,
            description: r.description,
        });
    }
    if out.is_empty() {
        return Err(DataError::new(path, None, "", "no terrains"));
    }
    Ok(out)
}

fn parse_robots(path: &Path, text: &str) -> Result<(Vec<RobotType>, RobotTypeId), DataError> {
    let rows: Vec<(usize, RawRobot)> =
        read_table(path, text, &["robot", "kind", "body_radius", "description"])?;
    let mut out: Vec<RobotType> = Vec::new();
    let mut names = std::collections::HashSet::new();
    for (line, r) in rows {
        if out.len() == 255 {
            return Err(DataError::new(
                path,
                Some(line),
                "robot",
                "more than 255 robot types",
            ));
        }
        check_name(path, line, "robot", &r.robot)?;
        if !names.insert(r.robot.clone()) {
            return Err(DataError::new(
                path,
                Some(line),
                "robot",
                format!("duplicate robot type '{}'", r.robot),
            ));
        }
        let kind = match r.kind.as_str() {
            "uav" => RobotKind::Uav,
            "ugv" => RobotKind::Ugv,
            other => {
                return Err(DataError::new(
                    path,
                    Some(line),
                    "kind",
                    format!("'{other}' is not one of uav, ugv"),
                ))
            }
        };
        let body_radius_m = non_negative(path, line, "body_radius", r.body_radius)?;
        if body_radius_m == 0.0 {
            return Err(DataError::new(
                path,
                Some(line),
                "body_radius",
                "must be greater than 0",
            ));
        }
        if r.robot == TARGET && kind != RobotKind::Ugv {
            return Err(DataError::new(
                path,
                Some(line),
                "kind",
                format!("the target '{TARGET}' must be a ugv"),
            ));
        }
        out.push(RobotType {
            name: r.robot,
            kind,
            body_radius_m,
            description: r.description,
        });
    }
    let target = out.iter().position(|r| r.name == TARGET).ok_or_else(|| {
        DataError::new(
            path,
            None,
            "robot",
            format!("no '{TARGET}' row (the target robot type)"),
        )
    })?;
    Ok((out, RobotTypeId(target as u8)))
}

fn parse_capabilities(
    path: &Path,
    text: &str,
    terrains: &[Terrain],
    robots: &[RobotType],
) -> Result<Vec<Capability>, DataError> {
    let rows: Vec<(usize, RawCapability)> = read_table(
        path,
        text,
        &["robot", "terrain", "v_max", "accel", "obs_radius"],
    )?;
    let n = terrains.len();
    let mut caps: Vec<Option<(usize, Capability)>> = vec![None; robots.len() * n];
    for (line, r) in rows {
        let (ri, ti) = capability_indices(path, line, &r, terrains, robots)?;
        let cap = capability_values(path, line, &r, &terrains[ti], &robots[ri])?;
        let slot = &mut caps[ri * n + ti];
        if let Some((first, _)) = slot {
            return Err(DataError::new(
                path,
                Some(line),
                "terrain",
                format!(
                    "duplicate row for {} on {} (first on line {first})",
                    r.robot, r.terrain
                ),
            ));
        }
        *slot = Some((line, cap));
    }
    complete_capabilities(path, caps, terrains, robots)
}

/// The positions of row `r`'s robot type and terrain in `robots` and `terrains`.
fn capability_indices(
    path: &Path,
    line: usize,
    r: &RawCapability,
    terrains: &[Terrain],
    robots: &[RobotType],
) -> Result<(usize, usize), DataError> {
    let ri = robots
        .iter()
        .position(|x| x.name == r.robot)
        .ok_or_else(|| {
            DataError::new(
                path,
                Some(line),
                "robot",
                format!("unknown robot type '{}' (not in robots.csv)", r.robot),
            )
        })?;
    let ti = terrains
        .iter()
        .position(|x| x.name == r.terrain)
        .ok_or_else(|| {
            DataError::new(
                path,
                Some(line),
                "terrain",
                format!("unknown terrain '{}' (not in terrains.csv)", r.terrain),
            )
        })?;
    Ok((ri, ti))
}

/// Row `r`'s capability: each value non-negative, and consistent with `robot` on `terrain`.
fn capability_values(
    path: &Path,
    line: usize,
    r: &RawCapability,
    terrain: &Terrain,
    robot: &RobotType,
) -> Result<Capability, DataError> {
    let v_max = non_negative(path, line, "v_max", r.v_max)?;
    let accel = non_negative(path, line, "accel", r.accel)?;
    let obs_radius = non_negative(path, line, "obs_radius", r.obs_radius)?;
    let cap = Capability {
        v_max,
        accel,
        obs_radius,
    };
    if let Err(msg) = check_capability(robot, terrain, &cap) {
        let field = if msg.starts_with("accel") {
            "accel"
        } else {
            "v_max"
        };
        return Err(DataError::new(path, Some(line), field, msg));
    }
    Ok(cap)
}

/// The table robot-major, or an error naming the first robot type and terrain without a row.
fn complete_capabilities(
    path: &Path,
    caps: Vec<Option<(usize, Capability)>>,
    terrains: &[Terrain],
    robots: &[RobotType],
) -> Result<Vec<Capability>, DataError> {
    let n = terrains.len();
    caps.into_iter()
        .enumerate()
        .map(|(i, c)| {
            c.map(|(_, c)| c).ok_or_else(|| {
                DataError::new(
                    path,
                    None,
                    "robot",
                    format!(
                        "missing row for robot '{}' on terrain '{}' (every robot needs a row for every terrain)",
                        robots[i / n].name,
                        terrains[i % n].name
                    ),
                )
            })
        })
        .collect()
}
