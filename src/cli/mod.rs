//! The `mixrl` command line: clap definitions, one file per subcommand, no logic
//! beyond parsing arguments into validated requests and printing results.
//!
//! Exit status: 0 = a result (every requested area has a proficient team),
//! 1 = no result (some area has none), 2 = an error (bad input, bad arguments).

#![forbid(unsafe_code)]

mod calibrate;
mod common;
mod compare;
mod config;
mod fit;
mod plan;
mod replay;
mod reproduce;
mod show;
mod simulate;
mod sweep;
mod teams;
mod train;
mod travel;
mod validate;
mod validate_plan;

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use common::{fmt_sig, write_output};

/// Plan heterogeneous UAV/UGV robot teams with the Mix-RL proficiency model.
#[derive(Debug, Parser)]
#[command(name = "mixrl", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Rank the fleet's subsets for each task area of a map by proficiency f_p.
    Teams(teams::TeamsArgs),
    /// Split a fleet over several areas: one proficient team per area, maximising sum ln f_p (MILP).
    Plan(plan::PlanCmd),
    /// Travel times from the map's depot to every area's entry, per robot type.
    Travel(travel::TravelArgs),
    /// What if capabilities degrade or sensors fail: `teams` or `plan` beside the baseline, or a sweep.
    Whatif(WhatifCmd),
    /// Pursuit-evasion episodes in the simulator (scripted policies, or a run's learned ones with --policy): success rate, capture time, engagement.
    Simulate(simulate::SimulateArgs),
    /// Measure scripted capture rates on uniform arenas per terrain and composition (the calibrated model's table).
    Calibrate(calibrate::CalibrateArgs),
    /// Analytic f_p beside the simulated success rate of every composition on a map, with Spearman's rho.
    ValidateModel(validate::ValidateArgs),
    /// Learned versus optimized: the planner's picks (teams' best per size, plan's per area) run by a generalist policy beside every other team of their size, with the interceptor on the same episodes.
    ValidatePlan(validate_plan::ValidatePlanArgs),
    /// Fit the model's free parameters to scripted outcomes on every bundled map, judged leave-one-map-out; writes the parameter file `--model fitted` reads
    FitModel(fit::FitArgs),
    /// Train police (and criminal) policies with MADDPG / Mix-RL; a run directory with CSVs and checkpoints.
    Train(train::TrainArgs),
    /// Evaluate a run's policies without exploration noise on fresh seeds.
    Eval(train::EvalArgs),
    /// Learned versus optimized: the share of captures whose engaged police are the optimizer's best team, engagement per robot and type.
    Compare(compare::CompareArgs),
    /// The paper's experiment end to end: Mix-RL, plain MADDPG and Mix-RL with the optimizer prior over seeds, evaluated, with a results table and figures.
    Reproduce(reproduce::ReproduceArgs),
    /// Learning curves with 95% CI bands, engagement per robot type, one episode's trajectories and merged CSVs from any set of runs.
    Report(reproduce::ReportArgs),
    /// An episode replay (simulate --record) as an animated SVG or a self-contained HTML page with play/pause and a slider.
    Replay(replay::ReplayArgs),
    /// Sweeps on a cluster: plan a manifest, run one entry, emit a Slurm job array or xargs line, collect results.
    Sweep(sweep::SweepCmd),
    /// Show the database: robots x terrains, maps with their terrain shares, fleets.
    Show(show::ShowArgs),
    /// Print the scenario config (defaults, or the effective one with --config) as TOML.
    Config(config::ConfigArgs),
}

/// Arguments of `mixrl whatif`.
#[derive(Debug, clap::Args)]
struct WhatifCmd {
    #[command(subcommand)]
    target: WhatifTarget,
}

#[derive(Debug, Subcommand)]
enum WhatifTarget {
    /// `mixrl teams` with degraded capabilities, beside the baseline.
    Teams(teams::WhatifTeams),
    /// `mixrl plan` with degraded capabilities, beside the baseline.
    Plan(plan::WhatifPlan),
}

/// What a subcommand found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A result: exit 0.
    Found,
    /// No result (for example no proficient team): exit 1.
    NotFound,
}

/// Run the command line `args` (including the program name) and return the exit code.
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            // --help and --version are not errors.
            if !e.use_stderr() {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            eprintln!("mixrl: error: {}", one_line(&usage_error_line(&e)));
            return ExitCode::from(2);
        }
    };
    let result = dispatch(cli.command);
    match result {
        Ok(Outcome::Found) => ExitCode::SUCCESS,
        Ok(Outcome::NotFound) => ExitCode::from(1),
        Err(e) => {
            if is_broken_pipe(&e) {
                return ExitCode::SUCCESS;
            }
            eprintln!("mixrl: error: {}", one_line(&error_line(&e)));
            ExitCode::from(2)
        }
    }
}

/// A usage error of clap's on one line, as every other error: its first line (without
/// clap's `error: `) and where the options are listed.
fn usage_error_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let first = text.lines().next().unwrap_or("bad arguments");
    let first = first.strip_prefix("error: ").unwrap_or(first);
    // "the following required arguments were not provided:" lists them below.
    let listed: Vec<&str> = if first.ends_with(':') {
        let below = text.lines().skip(1).take_while(|l| !l.trim().is_empty());
        below.map(str::trim).collect()
    } else {
        Vec::new()
    };
    let first = if listed.is_empty() {
        first.to_string()
    } else {
        format!("{first} {}", listed.join(", "))
    };
    let tips: String = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("tip: "))
        .map(|t| format!("; {t}"))
        .collect();
    format!("{first}{tips} (see `mixrl --help` or `mixrl COMMAND --help`)")
}

fn dispatch(command: Command) -> anyhow::Result<Outcome> {
    match command {
        Command::Teams(a) => teams::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Travel(a) => travel::run(a),
        Command::Whatif(a) => match a.target {
            WhatifTarget::Teams(t) => teams::run_whatif(t),
            WhatifTarget::Plan(p) => plan::run_whatif(p),
        },
        Command::Simulate(a) => simulate::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::ValidateModel(a) => validate::run(a),
        Command::ValidatePlan(a) => validate_plan::run(a),
        Command::FitModel(a) => fit::run(a),
        Command::Train(a) => train::run_train(a),
        Command::Eval(a) => train::run_eval(a),
        Command::Compare(a) => compare::run(a),
        Command::Reproduce(a) => reproduce::run_reproduce(a),
        Command::Report(a) => reproduce::run_report(a),
        Command::Replay(a) => replay::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Show(a) => show::run(a),
        Command::Config(a) => config::run(a),
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The error and its causes on one line, each cause once: the crate's errors already
/// print their source (`file: cannot read: No such file`), context added on top does not.
/// `s` with every control character escaped (`\n`, `\u{1b}`, ...): an error is one line,
/// and a name the user gave cannot move the terminal's cursor or retitle its window.
fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

fn error_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !line.contains(&c) {
            line.push_str(": ");
            line.push_str(&c);
        }
    }
    line
}
