//! A trained generalist in one file (`*.safetensors`): the actor's parameters and
//! log-std as tensors and, under the metadata key `mixrl`, a TOML document with the
//! format, the network's widths, the terrains its inputs are laid out for, the simulator,
//! observation and control settings it was trained with, and its provenance. It loads for
//! any database with the same terrains: the capability vectors are read from that
//! database, so a robot type added after training runs.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use super::features::{CapTable, Widths};
use super::setnet::{SetNet, SetShape};
use super::trainer::{GeneralConfig, GeneralPolicy};
use crate::db::Database;
use crate::error::{DataError, Error, Result};
use crate::rl::learn::LearnConfig;
use crate::sim::SimConfig;

/// The file format this build writes and reads.
pub const POLICY_FORMAT: u32 = 1;

/// What a policy file says about itself (its `mixrl` metadata).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyInfo {
    /// [`POLICY_FORMAT`] when written.
    pub format: u32,
    /// Discount per control step it was trained with.
    pub gamma: f64,
    /// Simulator steps per control step.
    pub action_repeat: u32,
    /// The terrains of the training database, in order (they fix the observation's
    /// terrain one-hot and the capability vector's layout).
    pub terrains: Vec<String>,
    /// The training database's robot types (for the record: any type runs).
    pub robot_types: Vec<String>,
    /// The actor's widths.
    pub shape: SetShape,
    /// The row widths.
    pub widths: Widths,
    /// The simulator settings of training (each map's horizon is set from its own
    /// unopposed criminal, as in training).
    pub sim: SimConfig,
    /// Observations, action meaning and reward forms of training.
    pub learn: LearnConfig,
    /// Where it came from: command, seed, episodes, commit (as the trainer says).
    pub provenance: BTreeMap<String, String>,
}

impl PolicyInfo {
    /// The config that rebuilds its training worlds (PPO's values at their defaults:
    /// they do not act).
    pub fn config(&self) -> GeneralConfig {
        GeneralConfig {
            hidden: self.shape.hidden,
            embed: self.shape.embed,
            head: self.shape.head,
            gamma: self.gamma,
            action_repeat: self.action_repeat,
            ppo: Default::default(),
            learn: self.learn.clone(),
            // Read from the widths: whether the actor sees its position is theirs.
            blind_position: self.widths.blind_pos.is_some(),
        }
    }
}

fn terrain_names(db: &Database) -> Vec<String> {
    db.terrains().iter().map(|t| t.name.clone()).collect()
}

/// Write `policy` (trained with `cfg` and `sim` on `db`) to `path` atomically.
pub fn save_policy(
    path: &Path,
    policy: &GeneralPolicy,
    cfg: &GeneralConfig,
    sim: &SimConfig,
    db: &Database,
    provenance: BTreeMap<String, String>,
) -> Result<()> {
    let info = PolicyInfo {
        format: POLICY_FORMAT,
        gamma: cfg.gamma,
        action_repeat: cfg.action_repeat,
        terrains: terrain_names(db),
        robot_types: db.robots().iter().map(|r| r.name.clone()).collect(),
        shape: policy.actor.shape,
        widths: policy.widths,
        sim: sim.clone(),
        learn: cfg.learn.clone(),
        provenance,
    };
    let text = toml::to_string(&info).map_err(|e| Error::request(format!("policy info: {e}")))?;
    let tensors = [
        ("actor", &policy.actor.params[..]),
        ("log_std", &policy.log_std[..]),
    ];
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(name, data)| {
            let v = TensorView::new(Dtype::F32, vec![data.len()], bytemuck::cast_slice(data))
                .expect("shape matches the data");
            (name.to_string(), v)
        })
        .collect();
    let meta = std::collections::HashMap::from([("mixrl".to_string(), text)]);
    let bytes = safetensors::serialize(views, Some(meta))
        .map_err(|e| Error::request(format!("safetensors: {e}")))?;
    crate::db::write_atomic(path, &bytes)
}

/// A policy read from its file, set up for `db`'s robot types.
#[derive(Debug, Clone)]
pub struct PolicyFile {
    /// The policy, its capability vectors read from `db`.
    pub policy: GeneralPolicy,
    /// What the file says about it.
    pub info: PolicyInfo,
}

fn bad(path: &Path, field: &str, msg: impl Into<String>) -> Error {
    DataError::new(path, None, field, msg.into()).into()
}

/// The finite f32 values of 1-D tensor `name`.
fn floats(st: &SafeTensors, path: &Path, name: &str) -> Result<Vec<f32>> {
    let v = st
        .tensor(name)
        .map_err(|e| bad(path, name, format!("missing tensor: {e}")))?;
    if v.dtype() != Dtype::F32 || v.shape().len() != 1 {
        return Err(bad(path, name, "not a one-dimensional f32 tensor"));
    }
    let x: Vec<f32> = v
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    match x.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(bad(path, name, format!("value {k} is {}", x[k]))),
        None => Ok(x),
    }
}

/// The stored settings a policy's worlds are built from, in range: the key and what is
/// wrong.
fn check_settings(info: &PolicyInfo) -> std::result::Result<(), (String, String)> {
    // The training config's own ranges for the two `[maddpg]` values a policy keeps.
    crate::rl::config::MaddpgConfig {
        gamma: info.gamma,
        action_repeat: info.action_repeat,
        ..Default::default()
    }
    .validate()
    .map_err(|(k, m)| (k.to_string(), m))?;
    crate::sim::validate_sim(&info.sim).map_err(|(k, m)| (format!("sim.{k}"), m))?;
    info.learn
        .validate()
        .map_err(|(k, m)| (format!("learn.{k}"), m))
}

/// Read the policy file at `path` for the robots of `db`. Refused, with the file and
/// field named: not a policy file, another format, widths that disagree with the
/// tensors, a non-finite value, or a database whose terrains are not the training one's.
pub fn load_policy(path: &Path, db: &Database) -> Result<PolicyFile> {
    let bytes = crate::error::read_regular(path)?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| bad(path, "", format!("not a policy file ({e})")))?;
    let text = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("mixrl"))
        .ok_or_else(|| bad(path, "mixrl", "no mixrl metadata: not a mixrl policy file"))?;
    let info: PolicyInfo =
        toml::from_str(text).map_err(|e| bad(path, "mixrl", e.message().to_string()))?;
    if info.format != POLICY_FORMAT {
        return Err(bad(
            path,
            "format",
            format!("{} (this build reads format {POLICY_FORMAT})", info.format),
        ));
    }
    check_settings(&info).map_err(|(k, m)| bad(path, &k, m))?;
    let st = SafeTensors::deserialize(&bytes)
        .map_err(|e| bad(path, "", format!("not a policy file ({e})")))?;
    let params = floats(&st, path, "actor")?;
    if params.len() != info.shape.len() {
        return Err(bad(
            path,
            "actor",
            format!(
                "{} values, the widths need {}",
                params.len(),
                info.shape.len()
            ),
        ));
    }
    if let Some(k) = info
        .widths
        .blind_pos
        .filter(|k| k.saturating_add(2) > info.widths.mate_at)
    {
        return Err(bad(
            path,
            "widths.blind_pos",
            format!(
                "{k}: own.pos must lie before the teammates (at {})",
                info.widths.mate_at
            ),
        ));
    }
    let log_std: [f32; 2] = floats(&st, path, "log_std")?
        .try_into()
        .map_err(|_| bad(path, "log_std", "not two values"))?;
    if terrain_names(db) != info.terrains {
        return Err(bad(
            path,
            "terrains",
            format!(
                "the policy reads the terrains {} and the data directory has {}",
                info.terrains.join(", "),
                terrain_names(db).join(", ")
            ),
        ));
    }
    let policy = GeneralPolicy {
        actor: SetNet {
            shape: info.shape,
            params,
        },
        log_std,
        caps: CapTable::new(db),
        widths: info.widths,
    };
    Ok(PolicyFile { policy, info })
}
