//! The experiment's conditions, defined once: each is a set of run-config choices
//! (proficiency reward, assignment prior, R_position's form) under a preset. `reproduce`
//! trains them, `report` groups runs by them.

#![forbid(unsafe_code)]

use super::learn::Shaping;
use super::preset::Preset;
use super::run::{CriminalKind, PriorKind, RunConfig};

/// One condition of an experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Condition {
    /// Its name in tables, run directories and CSV files.
    pub name: &'static str,
    /// The proficiency reward R_position on (Mix-RL) or off (MADDPG).
    pub proficiency: bool,
    /// The assignment prior.
    pub prior: PriorKind,
    /// R_position's form when the condition sets it (else the preset's).
    pub position: Option<Shaping>,
}

/// The paper preset's conditions: Mix-RL, MADDPG, Mix-RL with the prior.
pub const PAPER_CONDITIONS: [Condition; 3] = [
    Condition {
        name: "mixrl",
        proficiency: true,
        prior: PriorKind::None,
        position: None,
    },
    Condition {
        name: "maddpg",
        proficiency: false,
        prior: PriorKind::None,
        position: None,
    },
    Condition {
        name: "mixrl_prior",
        proficiency: true,
        prior: PriorKind::Optimizer,
        position: None,
    },
];

/// The tuned preset's conditions: MADDPG, Mix-RL with R_position as the paper writes it,
/// Mix-RL with its potential form, and that with the prior.
pub const TUNED_CONDITIONS: [Condition; 4] = [
    Condition {
        name: "maddpg",
        proficiency: false,
        prior: PriorKind::None,
        position: None,
    },
    Condition {
        name: "mixrl_paper",
        proficiency: true,
        prior: PriorKind::None,
        position: Some(Shaping::Paper),
    },
    Condition {
        name: "mixrl",
        proficiency: true,
        prior: PriorKind::None,
        position: Some(Shaping::Potential),
    },
    Condition {
        name: "mixrl_prior",
        proficiency: true,
        prior: PriorKind::Optimizer,
        position: Some(Shaping::Potential),
    },
];

/// Conditions a sweep may name besides its preset's: MADDPG with the prior.
pub const EXTRA_CONDITIONS: [Condition; 1] = [Condition {
    name: "maddpg_prior",
    proficiency: false,
    prior: PriorKind::Optimizer,
    position: None,
}];

/// The condition called `name` under `preset` (its experiment's, then the extras).
pub fn find_condition(preset: Preset, name: &str) -> Option<Condition> {
    conditions(preset)
        .iter()
        .chain(&EXTRA_CONDITIONS)
        .find(|c| c.name == name)
        .copied()
}

/// The conditions of `preset`'s experiment.
pub fn conditions(preset: Preset) -> &'static [Condition] {
    match preset {
        Preset::Paper => &PAPER_CONDITIONS,
        Preset::Tuned | Preset::Mappo | Preset::Matd3 => &TUNED_CONDITIONS,
    }
}

impl Condition {
    /// Whether run config `cfg` is this condition.
    pub fn matches(&self, cfg: &RunConfig) -> bool {
        cfg.run.proficiency == self.proficiency
            && cfg.run.prior == self.prior
            && self.position.is_none_or(|p| p == cfg.learn.position)
    }
}

/// The condition name of a run: its preset's condition it matches, else built from its
/// switches (`mixrl`/`maddpg`, `_prior`); `_vs_scripted` when its criminal was scripted.
pub fn condition_name(cfg: &RunConfig) -> String {
    let mut s = match conditions(cfg.run.preset).iter().find(|c| c.matches(cfg)) {
        Some(c) => c.name.to_string(),
        None => {
            let mut s = String::from(if cfg.run.proficiency {
                "mixrl"
            } else {
                "maddpg"
            });
            if cfg.run.prior == PriorKind::Optimizer {
                s.push_str("_prior");
            }
            s
        }
    };
    if cfg.run.criminal == CriminalKind::Scripted {
        s.push_str("_vs_scripted");
    }
    s
}
