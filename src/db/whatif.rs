//! Capability degradation for what-if studies: `robot.field=factor` or
//! `robot.terrain.field=factor` multiplies a capability (a factor of 0 on
//! `obs_radius` is a sensor failure).

#![forbid(unsafe_code)]

use super::capabilities::{Capability, Database, RobotTypeId, TerrainId};
use crate::error::{Error, Result};

/// Which capability field to scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// Top speed.
    VMax,
    /// Acceleration cap.
    Accel,
    /// Sensing radius.
    ObsRadius,
}

impl Field {
    fn parse(s: &str) -> Option<Self> {
        match s {
            "v_max" => Some(Field::VMax),
            "accel" => Some(Field::Accel),
            "obs_radius" => Some(Field::ObsRadius),
            _ => None,
        }
    }

    /// The CSV spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Field::VMax => "v_max",
            Field::Accel => "accel",
            Field::ObsRadius => "obs_radius",
        }
    }
}

/// One degradation: scale `field` of `robot` (on one terrain, or all) by `factor`.
#[derive(Debug, Clone, PartialEq)]
pub struct Degradation {
    /// The robot type.
    pub robot: RobotTypeId,
    /// One terrain, or every terrain when `None`.
    pub terrain: Option<TerrainId>,
    /// The field.
    pub field: Field,
    /// The factor, finite and at least 0.
    pub factor: f64,
}

/// Parse the target of a spec, `robot.field` or `robot.terrain.field`.
pub fn parse_target(
    spec: &str,
    db: &Database,
    opt: &str,
) -> Result<(RobotTypeId, Option<TerrainId>, Field)> {
    let parts: Vec<&str> = spec.split('.').collect();
    let (robot, terrain, field) = match parts.as_slice() {
        [r, f] => (*r, None, *f),
        [r, t, f] => (*r, Some(*t), *f),
        _ => {
            return Err(Error::request(format!(
                "{opt}: '{spec}' is not robot.field or robot.terrain.field"
            )))
        }
    };
    let names = |v: Vec<&str>| v.join(", ");
    let r = db.robot_by_name(robot).ok_or_else(|| {
        Error::request(format!(
            "{opt}: unknown robot type '{robot}' (known: {})",
            names(db.robots().iter().map(|r| r.name.as_str()).collect())
        ))
    })?;
    let t = match terrain {
        None => None,
        Some(t) => Some(db.terrain_by_name(t).ok_or_else(|| {
            Error::request(format!(
                "{opt}: unknown terrain '{t}' (known: {})",
                names(db.terrains().iter().map(|t| t.name.as_str()).collect())
            ))
        })?),
    };
    let f = Field::parse(field).ok_or_else(|| {
        Error::request(format!(
            "{opt}: unknown field '{field}' (known: v_max, accel, obs_radius)"
        ))
    })?;
    Ok((r, t, f))
}

/// Parse a factor: finite and at least 0.
pub fn parse_factor(s: &str, opt: &str) -> Result<f64> {
    let f: f64 = s
        .trim()
        .parse()
        .map_err(|_| Error::request(format!("{opt}: '{s}' is not a number")))?;
    if !f.is_finite() || f < 0.0 {
        return Err(Error::request(format!(
            "{opt}: factor {s} must be a finite number at least 0"
        )));
    }
    Ok(f)
}

impl Degradation {
    /// Parse `robot.field=factor` or `robot.terrain.field=factor`.
    pub fn parse(spec: &str, db: &Database) -> Result<Self> {
        let (target, factor) = spec.split_once('=').ok_or_else(|| {
            Error::request(format!(
                "--degrade: '{spec}' is not robot[.terrain].field=factor"
            ))
        })?;
        let (robot, terrain, field) = parse_target(target, db, "--degrade")?;
        let factor = parse_factor(factor, "--degrade")?;
        Ok(Self {
            robot,
            terrain,
            field,
            factor,
        })
    }

    /// Apply to `db` (in place).
    pub fn apply(&self, db: &mut Database) -> Result<()> {
        let terrains: Vec<TerrainId> = match self.terrain {
            Some(t) => vec![t],
            None => db.terrain_ids().collect(),
        };
        for t in terrains {
            let c = db.capability(self.robot, t);
            let mut n: Capability = c;
            match self.field {
                Field::VMax => n.v_max *= self.factor,
                Field::Accel => n.accel *= self.factor,
                Field::ObsRadius => n.obs_radius *= self.factor,
            }
            db.set_capability(self.robot, t, n)
                .map_err(|m| Error::request(format!("--degrade: {m}")))?;
        }
        Ok(())
    }
}

/// A degradation that strikes during an episode: `robot[.terrain].field=factor@Ts`
/// (`iris.v_max=0.5@20s` halves every iris's speed 20 s into the episode;
/// `firefly.obs_radius=0@10s` is a firefly's sensor lost at 10 s).
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// What changes, as in `--degrade`.
    pub degradation: Degradation,
    /// When, in seconds from the episode's start (finite, at least 0).
    pub at_s: f64,
    /// The spec as given, for labels.
    pub label: String,
}

impl Fault {
    /// Parse `robot[.terrain].field=factor@Ts` (the trailing `s` optional).
    pub fn parse(spec: &str, db: &Database) -> Result<Self> {
        let bad = || {
            Error::request(format!(
                "--fault: '{spec}' is not robot[.terrain].field=factor@Ts (e.g. iris.v_max=0.5@20s)"
            ))
        };
        let (what, at) = spec.rsplit_once('@').ok_or_else(bad)?;
        let at = at.strip_suffix('s').unwrap_or(at);
        let at_s: f64 = at.trim().parse().map_err(|_| bad())?;
        if !at_s.is_finite() || at_s < 0.0 {
            return Err(Error::request(format!(
                "--fault: '{spec}': the time must be a finite number of seconds at least 0"
            )));
        }
        let degradation = Degradation::parse(what, db)
            .map_err(|e| Error::request(e.to_string().replace("--degrade", "--fault")))?;
        if degradation.robot == db.target() {
            return Err(Error::request(format!(
                "--fault: '{spec}' strikes the criminal; faults are the police's"
            )));
        }
        Ok(Self {
            degradation,
            at_s,
            label: spec.to_string(),
        })
    }
}

/// At `at_s`, every agent of robot type `from` becomes type `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSwitch {
    /// Seconds from the episode's start.
    pub at_s: f64,
    /// The type struck.
    pub from: RobotTypeId,
    /// Its degraded copy.
    pub to: RobotTypeId,
}

/// `db` with one degraded copy of a robot type per fault (named `type~fault1`, ...),
/// and the switches that turn robots into them, in time order. Faults on one type
/// add up: a later one degrades the copy an earlier one made.
pub fn with_faults(db: &Database, faults: &[Fault]) -> Result<(Database, Vec<FaultSwitch>)> {
    let mut order: Vec<&Fault> = faults.iter().collect();
    order.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let mut out = db.clone();
    let mut now: Vec<RobotTypeId> = db.robot_ids().collect();
    let mut switches = Vec::new();
    for (k, f) in order.iter().enumerate() {
        let base = f.degradation.robot;
        let from = now[base.index()];
        let name = format!("{}~fault{}", db.robot(base).name, k + 1);
        let to = out
            .push_variant(from, &name)
            .map_err(|m| Error::request(format!("--fault: {m}")))?;
        Degradation {
            robot: to,
            ..f.degradation.clone()
        }
        .apply(&mut out)
        .map_err(|e| Error::request(e.to_string().replace("--degrade", "--fault")))?;
        now[base.index()] = to;
        switches.push(FaultSwitch {
            at_s: f.at_s,
            from,
            to,
        });
    }
    Ok((out, switches))
}

/// A sweep `robot[.terrain].field=a..b:n`: n factors evenly spaced from a to b.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The robot type.
    pub robot: RobotTypeId,
    /// One terrain, or all.
    pub terrain: Option<TerrainId>,
    /// The field.
    pub field: Field,
    /// The factors, in order.
    pub factors: Vec<f64>,
    /// The spec as given, for labels.
    pub label: String,
}

impl Sweep {
    /// Parse `robot[.terrain].field=a..b:n` (n ≥ 2, or n = 1 with a = b).
    pub fn parse(spec: &str, db: &Database) -> Result<Self> {
        let bad = || {
            Error::request(format!(
                "--sweep: '{spec}' is not robot[.terrain].field=A..B:N"
            ))
        };
        let (target, range) = spec.split_once('=').ok_or_else(bad)?;
        let (robot, terrain, field) = parse_target(target, db, "--sweep")?;
        let (ab, n) = range.split_once(':').ok_or_else(bad)?;
        let (a, b) = ab.split_once("..").ok_or_else(bad)?;
        let (a, b) = (parse_factor(a, "--sweep")?, parse_factor(b, "--sweep")?);
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || (n == 1 && a != b) || n > 10_000 {
            return Err(Error::request(format!(
                "--sweep: {n} steps from {a} to {b}: need 2..=10000 steps (or 1 with A = B)"
            )));
        }
        let factors = (0..n)
            .map(|i| {
                if n == 1 {
                    a
                } else {
                    // A(1 − t) + Bt: exact at both ends whatever their sizes (A + (B − A)t
                    // loses B when A is much larger).
                    let t = i as f64 / (n - 1) as f64;
                    a * (1.0 - t) + b * t
                }
            })
            .collect();
        Ok(Self {
            robot,
            terrain,
            field,
            factors,
            label: target.to_string(),
        })
    }

    /// The degradation at step `i`.
    pub fn at(&self, i: usize) -> Degradation {
        Degradation {
            robot: self.robot,
            terrain: self.terrain,
            field: self.field,
            factor: self.factors[i],
        }
    }
}
