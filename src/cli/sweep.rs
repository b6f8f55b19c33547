//! `mixrl sweep`: many training runs on an existing distributed engine (Slurm job
//! arrays, or `xargs -P` on one machine). `plan` writes a manifest (one line per run),
//! `run` trains, evaluates and records one entry idempotently, `emit` writes the job
//! script, `collect` merges the results and lists what is missing.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};

use super::common::{pool, write_output};
use super::Outcome;
use crate::error::Error;
use crate::experiment::{
    collect_results, plan_sweep, read_manifest, run_sweep_entry, shell_line, slurm_script,
    EntryOutcome, SlurmOptions, SweepPlan,
};
use crate::rl::{CriminalKind, Preset};

/// `mixrl sweep ...`.
#[derive(Debug, Args)]
pub(crate) struct SweepCmd {
    #[command(subcommand)]
    cmd: SweepSub,
}

#[derive(Debug, Subcommand)]
enum SweepSub {
    /// Write DIR/manifest.csv: one line per (condition, seed) run
    Plan(PlanArgs),
    /// Train, evaluate and record one manifest entry; skips a finished run, resumes a partial one
    Run(RunArgs),
    /// Write a Slurm job-array script or an xargs -P command line for the manifest
    Emit(EmitArgs),
    /// Merge the entries' results into one CSV; missing indices on stderr (exit 1 if any)
    Collect(CollectArgs),
}

#[derive(Debug, Args)]
struct PlanArgs {
    /// Sweep directory (manifest.csv and runs/ inside)
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Seeds per condition (FIRST..FIRST+N-1)
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    /// First seed (tuning seeds apart from the held-out 1..=5, e.g. 101)
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Training preset of every run (as `train --preset`)
    #[arg(long, value_enum, default_value = "tuned")]
    preset: Preset,
    /// Conditions, comma-separated [default: the preset's, as `reproduce` runs them: maddpg, mixrl_paper, mixrl, mixrl_prior under tuned, mappo and matd3; mixrl, maddpg, mixrl_prior under paper]
    #[arg(long, value_delimiter = ',', value_name = "NAME,..")]
    conditions: Vec<String>,
    /// Training episodes per run
    #[arg(long, default_value_t = 20_000)]
    episodes: u64,
    /// Evaluation episodes per run
    #[arg(long, default_value_t = 500)]
    eval_episodes: u64,
    /// Map
    #[arg(long, default_value = "risman_plaza")]
    map: String,
    /// Fleet (all of it is the police team)
    #[arg(long, default_value = "paper")]
    fleet: String,
    /// Who controls the criminal
    #[arg(long, value_enum, default_value = "learned")]
    criminal: CriminalKind,
    /// Training config for every run (TOML, as `train --training`)
    #[arg(long = "training", alias = "config", value_name = "FILE")]
    config: Option<PathBuf>,
    /// Data directory
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The manifest (from `sweep plan`)
    #[arg(long, value_name = "FILE")]
    manifest: PathBuf,
    /// Entry index (0-based; Slurm's $SLURM_ARRAY_TASK_ID)
    #[arg(long)]
    index: usize,
    /// Threads for the updates and the evaluation [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Engine {
    Slurm,
    Shell,
}

#[derive(Debug, Args)]
struct EmitArgs {
    /// slurm: a job-array script for sbatch; shell: an xargs -P command line
    engine: Engine,
    /// The manifest
    #[arg(long, value_name = "FILE")]
    manifest: PathBuf,
    /// Write the script here (atomically) [default: stdout]
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// CPUs per task (Slurm) / parallel runs (shell)
    #[arg(long, default_value_t = 2)]
    cpus: usize,
    /// Slurm time limit per task [default: 02:00:00] (slurm only)
    #[arg(long)]
    time: Option<String>,
    /// Slurm partition [default: the cluster's] (slurm only)
    #[arg(long)]
    partition: Option<String>,
}

#[derive(Debug, Args)]
struct CollectArgs {
    /// The manifest
    #[arg(long, value_name = "FILE")]
    manifest: PathBuf,
    /// Write the merged CSV here (atomically) [default: stdout]
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

fn plan(a: PlanArgs) -> anyhow::Result<Outcome> {
    let (manifest, n) = plan_sweep(&SweepPlan {
        out: a.out.clone(),
        seeds: a.seeds,
        first_seed: a.first_seed,
        preset: a.preset,
        conditions: a.conditions.clone(),
        episodes: a.episodes,
        eval_episodes: a.eval_episodes,
        map: a.map.clone(),
        fleet: a.fleet.clone(),
        criminal: a.criminal,
        config: a.config.clone(),
        data_dir: a.data_dir.clone(),
    })?;
    println!("{} ({n} runs)", manifest.display());
    Ok(Outcome::Found)
}

fn run_entry(a: RunArgs) -> anyhow::Result<Outcome> {
    let entries = read_manifest(&a.manifest)?;
    let e = entries.get(a.index).ok_or_else(|| {
        Error::request(format!(
            "--index: {} is outside 0..{} ({})",
            a.index,
            entries.len(),
            a.manifest.display()
        ))
    })?;
    let label = format!("{}-s{}", e.condition, e.run.seed);
    let p = pool(a.threads)?;
    let progress = super::common::Progress::milestones("sweep");
    match p.install(|| run_sweep_entry(e, &|n| progress.say(n)))? {
        EntryOutcome::Skipped => {
            progress.say(&format!("sweep: [{}] {label}: finished, skipped", e.index))
        }
        EntryOutcome::Done { trained, result } => {
            progress.say(&format!(
                "sweep: [{}] {label}: trained ({trained} episodes this session)",
                e.index
            ));
            progress.say(&format!(
                "sweep: [{}] {label}: evaluated, success {:.1}%",
                e.index,
                100.0 * result.success
            ));
        }
    }
    Ok(Outcome::Found)
}

fn emit(a: EmitArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    if matches!(a.engine, Engine::Shell) && (a.time.is_some() || a.partition.is_some()) {
        return Err(Error::request(
            "--time and --partition are Slurm's; `sweep emit shell` runs the entries with xargs (drop them, or emit slurm)",
        )
        .into());
    }
    let entries = read_manifest(&a.manifest)?;
    if entries.is_empty() {
        return Err(Error::request(format!("{}: no entries", a.manifest.display())).into());
    }
    // xargs -P and Slurm's --cpus-per-task take an int; 1,024 as --threads.
    crate::limits::count("--cpus", a.cpus as u64, 1024)?;
    let exe = std::env::current_exe()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|_| "mixrl".into());
    let manifest = std::fs::canonicalize(&a.manifest).unwrap_or_else(|_| a.manifest.clone());
    let dir = manifest
        .parent()
        .map_or(PathBuf::from("."), Path::to_path_buf);
    let text = match a.engine {
        Engine::Slurm => {
            let o = SlurmOptions {
                cpus: a.cpus,
                time: a.time.clone().unwrap_or_else(|| "02:00:00".into()),
                partition: a.partition.clone(),
            };
            slurm_script(&exe, &manifest, entries.len(), &o, &dir.join("logs"))?
        }
        Engine::Shell => shell_line(&exe, &manifest, entries.len(), a.cpus),
    };
    write_output(a.out.as_deref(), &text)?;
    // The script written (every value checked, the output accepted), the log directory
    // its tasks append to.
    if matches!(a.engine, Engine::Slurm) {
        let logs = dir.join("logs");
        std::fs::create_dir_all(&logs).map_err(|source| Error::Write {
            path: logs.clone(),
            source,
        })?;
    }
    #[cfg(unix)]
    if let Some(p) = &a.out {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755));
    }
    Ok(Outcome::Found)
}

fn collect(a: CollectArgs) -> anyhow::Result<Outcome> {
    let entries = read_manifest(&a.manifest)?;
    let (out, missing) = collect_results(&entries)?;
    write_output(a.out.as_deref(), &out)?;
    if missing.is_empty() {
        eprintln!("sweep: all {} entries collected", entries.len());
        Ok(Outcome::Found)
    } else {
        eprintln!(
            "sweep: {} of {} entries missing: {}",
            missing.len(),
            entries.len(),
            missing
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(",")
        );
        Ok(Outcome::NotFound)
    }
}

pub(crate) fn run(c: SweepCmd) -> anyhow::Result<Outcome> {
    match c.cmd {
        SweepSub::Plan(a) => plan(a),
        SweepSub::Run(a) => run_entry(a),
        SweepSub::Emit(a) => emit(a),
        SweepSub::Collect(a) => collect(a),
    }
}
