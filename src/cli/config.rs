//! `mixrl config`: print the scenario config as commented TOML.

#![forbid(unsafe_code)]

use clap::Args;

use super::common::write_output;
use super::Outcome;
use crate::db::Scenario;
use crate::rl::{Preset, TrainFile};

/// Arguments of `mixrl config`.
#[derive(Debug, Args)]
pub(crate) struct ConfigArgs {
    /// Print this scenario config (validated) with the defaults filled in, instead of the defaults
    #[arg(long = "scenario", alias = "config", value_name = "FILE")]
    config: Option<std::path::PathBuf>,
    /// Print instead the training config ([sim], [maddpg], [learn], [ppo]) of this preset: every key `train --training` takes, with its value
    #[arg(
        long = "preset",
        alias = "training",
        value_enum,
        value_name = "PRESET",
        conflicts_with = "config"
    )]
    training: Option<Preset>,
}

pub(crate) fn run(a: ConfigArgs) -> anyhow::Result<Outcome> {
    if let Some(p) = a.training {
        let text = format!(
            "# The training config of the `{}` preset: every key `mixrl train --training FILE` takes\n# (a file sets only the keys it changes). sim.max_steps follows the map (1.25 x the\n# scripted criminal's longest unopposed time) unless a file sets it.\n{}",
            p.name(),
            toml::to_string(&TrainFile::preset(p)).expect("presets serialize")
        );
        write_output(None, &text)?;
        return Ok(Outcome::Found);
    }
    let s = match &a.config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    write_output(None, &s.to_commented_toml())?;
    Ok(Outcome::Found)
}
