//! `mixrl reproduce` (the paper's experiment end to end) and `mixrl report` (figures and
//! merged CSVs from any set of runs).

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{pool, write_output};
use super::Outcome;
use crate::analysis::{read_run, RunData};
use crate::error::Error;
use crate::experiment::{
    report_results, reproduce, write_generalist_report, write_report, ReproduceRequest,
};
use crate::rl::Preset;

/// Arguments of `mixrl reproduce`.
#[derive(Debug, Args)]
pub(crate) struct ReproduceArgs {
    /// A first look in a few minutes: 2 seeds × 300 episodes, small networks, 100 evaluation episodes
    #[arg(long)]
    quick: bool,
    /// Seeds per condition [default: 5; 2 with --quick]
    #[arg(long)]
    seeds: Option<u64>,
    /// Training episodes per run [default: 20000; 300 with --quick]
    #[arg(long)]
    episodes: Option<u64>,
    /// Evaluation episodes per run [default: 500; 100 with --quick]
    #[arg(long)]
    eval_episodes: Option<u64>,
    /// Maps, comma-separated (each map's files in OUT/MAP/, the pooled tables in OUT); one map writes its files straight into OUT
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "MAP,..",
        default_value = "risman_plaza,library,student_center"
    )]
    maps: Vec<String>,
    /// One map (a bundled name or a path; the same as --maps MAP)
    #[arg(long, conflicts_with = "maps", value_name = "MAP")]
    map: Option<String>,
    /// Fleet (all of it is the police team)
    #[arg(long, default_value = "paper")]
    fleet: String,
    /// Training config for every run (TOML, as `train --training`) [default: the built-in defaults; the quick config with --quick]
    #[arg(long = "training", alias = "config", value_name = "FILE")]
    config: Option<PathBuf>,
    /// Training preset of every run (as `train --preset`)
    #[arg(long, value_enum, default_value = "tuned")]
    preset: Preset,
    /// Only these of the preset's conditions (comma-separated) [default: all]; to run the experiment in parts
    #[arg(long, value_delimiter = ',', value_name = "NAME,..")]
    conditions: Vec<String>,
    /// Output directory (runs/ inside it; rerunning resumes unfinished runs and skips finished ones)
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Runs trained at once [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Data directory [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
    /// Also write the charts as PNG (the map stays SVG)
    #[arg(long)]
    png: bool,
}

impl ReproduceArgs {
    fn request(&self) -> ReproduceRequest {
        ReproduceRequest {
            quick: self.quick,
            seeds: self.seeds,
            episodes: self.episodes,
            eval_episodes: self.eval_episodes,
            maps: match &self.map {
                Some(m) => vec![m.clone()],
                None => self.maps.clone(),
            },
            fleet: self.fleet.clone(),
            config: self.config.clone(),
            preset: self.preset,
            conditions: self.conditions.clone(),
            out: self.out.clone(),
            data_dir: self.data_dir.clone(),
            png: self.png,
        }
    }
}

pub(crate) fn run_reproduce(a: ReproduceArgs) -> anyhow::Result<Outcome> {
    let workers = pool(a.threads)?;
    let progress = super::common::Progress::milestones("reproduce");
    let text = reproduce(&a.request(), &workers, &|line| progress.say(line))?;
    write_output(None, &text)?;
    Ok(Outcome::Found)
}

/// Arguments of `mixrl report`.
#[derive(Debug, Args)]
pub(crate) struct ReportArgs {
    /// Run directories (from `mixrl train` or `reproduce`'s runs/)
    #[arg(long = "run", alias = "runs", num_args = 1.., required_unless_present = "results", conflicts_with = "results", value_name = "DIR")]
    runs: Vec<PathBuf>,
    /// Instead of runs: a `results.csv` of `mixrl reproduce`; writes its robust tables (robust.csv, improvement.csv, robust.txt) again from the per-seed values, no retraining or evaluation
    #[arg(long, value_name = "FILE")]
    results: Option<PathBuf>,
    /// Output directory for the CSVs and figures
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Episodes per learning-curve point [default: a twentieth of the shortest run]
    #[arg(long, conflicts_with = "results")]
    bin: Option<u64>,
    /// Also write the charts as PNG (the map stays SVG)
    #[arg(long)]
    png: bool,
}

pub(crate) fn run_report(a: ReportArgs) -> anyhow::Result<Outcome> {
    if let Some(results) = &a.results {
        let written = report_results(results, &a.out, a.png)?;
        for p in written {
            println!("{}", p.display());
        }
        return Ok(Outcome::Found);
    }
    // One run given twice would count as two seeds.
    super::common::distinct_dirs("--run", &a.runs)?;
    let runs: Vec<RunData> = a
        .runs
        .iter()
        .map(|d| read_run(d))
        .collect::<Result<_, _>>()?;
    if runs.iter().any(|r| r.config.tasks.is_some()) {
        if a.png {
            return Err(Error::request("--png: a generalist run's report is SVG only").into());
        }
        for p in write_generalist_report(&runs, &a.out, a.bin)? {
            println!("{}", p.display());
        }
        return Ok(Outcome::Found);
    }
    let shortest = runs
        .iter()
        .map(|r| r.episodes.len() as u64)
        .min()
        .unwrap_or(0);
    if shortest == 0 {
        return Err(Error::request("--run: a run has no finished episode yet").into());
    }
    let bin = a.bin.unwrap_or((shortest / 20).max(1));
    if bin == 0 || bin > shortest {
        return Err(Error::request(format!(
            "--bin: {bin} must be in 1..={shortest} (the shortest run's episodes)"
        ))
        .into());
    }
    let title = runs[0].config.run.map.clone();
    let written = write_report(&runs, &a.out, bin, &title, a.png)?;
    for p in written {
        println!("{}", p.display());
    }
    Ok(Outcome::Found)
}
