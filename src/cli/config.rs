//! `mixrl config`: print the scenario config as commented TOML.

#![forbid(unsafe_code)]

use clap::Args;

use super::common::write_output;
use super::Outcome;
use crate::db::Scenario;

/// Arguments of `mixrl config`.
#[derive(Debug, Args)]
pub(crate) struct ConfigArgs {
    /// Print this config (validated) with the defaults filled in, instead of the defaults
    #[arg(long, value_name = "FILE")]
    config: Option<std::path::PathBuf>,
}

pub(crate) fn run(a: ConfigArgs) -> anyhow::Result<Outcome> {
    let s = match &a.config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    write_output(None, &s.to_commented_toml())?;
    Ok(Outcome::Found)
}
