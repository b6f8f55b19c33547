//! Which scoring model a request asked for (v1, calibrated, fitted), loaded and checked.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{all_compositions, composition_label, CalibratedTable, FittedParams, Model, Scorer};
use crate::db::{DataDir, Database};
use crate::error::{Error, Result};

/// A proficiency model by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ModelKind {
    /// The analytic model v1 (docs/model.md).
    #[default]
    V1,
    /// f_eta replaced by scripted capture rates measured on uniform arenas.
    Calibrated,
    /// Model v1 with its free parameters fitted to simulator outcomes.
    Fitted,
}

impl ModelKind {
    /// The name used on the command line (`v1`, `calibrated`, `fitted`).
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::V1 => "v1",
            ModelKind::Calibrated => "calibrated",
            ModelKind::Fitted => "fitted",
        }
    }

    /// The model of `name`, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        [ModelKind::V1, ModelKind::Calibrated, ModelKind::Fitted]
            .into_iter()
            .find(|k| k.name() == name)
    }
}

/// The scoring model a request asked for, loaded and checked.
#[derive(Debug, Clone, Default)]
pub struct ModelChoice {
    model: Model,
    kind: ModelKind,
    /// The file its numbers were read from (`None` for v1).
    source: Option<PathBuf>,
}

impl ModelChoice {
    /// `scorer` scored with this model (v1 unchanged).
    pub fn apply(&self, scorer: Scorer) -> Scorer {
        scorer.with_model(self.model.clone())
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Which model it is.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// The file its numbers were read from (`None` for v1, which has none).
    pub fn source(&self) -> Option<&Path> {
        self.source.as_deref()
    }

    /// The `model` and `model_file` cells every CSV output carries: the model's name
    /// and the file its numbers came from (empty for v1).
    pub fn csv_cells(&self) -> [String; 2] {
        [
            self.kind.name().to_string(),
            self.source
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string()),
        ]
    }

    /// Its name, what it is and the file its numbers were read from: what every
    /// output it scored names.
    pub fn description(&self) -> String {
        match &self.source {
            Some(p) => format!("{}, read from {}", self.model.description(), p.display()),
            None => self.model.description(),
        }
    }

    /// The line table outputs end with: `scored by model ` and [`Self::description`].
    pub fn scored_by(&self) -> String {
        format!("scored by model {}", self.description())
    }

    /// Load the calibrated table or the fitted parameters `kind` asks for (from `table`,
    /// else the data directory's file), checking a calibrated table covers sizes
    /// `min_size..=max_size`.
    pub fn load(
        kind: ModelKind,
        table: Option<&Path>,
        data: &DataDir,
        db: &Database,
        min_size: usize,
        max_size: usize,
    ) -> Result<Self> {
        let file = |name: &str| {
            table.map_or_else(
                || data.root().join("capabilities").join(name),
                Path::to_path_buf,
            )
        };
        Ok(match kind {
            ModelKind::V1 if table.is_some() => {
                return Err(Error::request(
                    "--table goes with --model calibrated or fitted (model v1 reads no file)",
                ))
            }
            ModelKind::V1 => ModelChoice::default(),
            ModelKind::Fitted => {
                let path = file("fitted_model.toml");
                ModelChoice {
                    model: Model::Fitted(FittedParams::load(&path)?),
                    kind,
                    source: Some(path),
                }
            }
            ModelKind::Calibrated => {
                let path = file("proficiency_table.csv");
                let tab = CalibratedTable::load(&path, db)?;
                for size in min_size..=max_size {
                    for c in all_compositions(db, size as u32, size as u32)? {
                        for t in db
                            .terrain_ids()
                            .filter(|&t| db.capability(db.target(), t).v_max > 0.0)
                        {
                            if tab.rate(t, &c).is_none() {
                                return Err(Error::request(format!(
                                    "--model calibrated: {} has no rate for {} on {} (calibrated sizes {:?}; run `mixrl calibrate --size {min_size}..{max_size} --out FILE` and give `--table FILE`)",
                                    path.display(),
                                    composition_label(db, &c),
                                    db.terrain(t).name,
                                    tab.sizes()
                                )));
                            }
                        }
                    }
                }
                ModelChoice {
                    model: Model::Calibrated(Arc::new(tab)),
                    kind,
                    source: Some(path),
                }
            }
        })
    }
}

/// `xi` if it is a usable threshold ξ (finite, in [0, 1)), else an error naming `option`.
pub fn check_xi(xi: f64, option: &str) -> Result<f64> {
    if xi.is_finite() && (0.0..1.0).contains(&xi) {
        Ok(xi)
    } else {
        Err(Error::request(format!("{option}: {xi} is outside [0, 1)")))
    }
}
