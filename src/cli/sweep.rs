//! `mixrl sweep`: many training runs on an existing distributed engine (Slurm job
//! arrays, or `xargs -P` on one machine). `plan` writes a manifest (one line per run),
//! `run` trains, evaluates and records one entry idempotently, `emit` writes the job
//! script, `collect` merges the results and lists what is missing.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};

use super::common::{pool, write_output};
use super::common::{CriminalArg, PresetArg};
use super::Outcome;
use crate::db::write_atomic;
use crate::error::{DataError, Error};
use crate::experiment::{evaluate_run, run_config, train_run, RunRequest};
use crate::rl::{
    checkpoint_every_for, conditions, find_condition, CriminalKind, Preset, EXTRA_CONDITIONS,
    SWEEP_CHECKPOINTS,
};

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
    preset: PresetArg,
    /// Conditions: mixrl (proficiency on), maddpg (off), mixrl_prior (on, optimizer prior)
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "mixrl,maddpg,mixrl_prior"
    )]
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
    criminal: CriminalArg,
    /// Training config for every run (TOML, as `train --config`)
    #[arg(long, value_name = "FILE")]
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
    /// Slurm time limit per task
    #[arg(long, default_value = "02:00:00")]
    time: String,
    /// Slurm partition [default: the cluster's]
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

const HEADER: &str =
    "index,condition,seed,episodes,eval_episodes,map,fleet,criminal,config,data_dir,run_dir,preset";
/// Manifests written before presets: every entry the paper preset.
const HEADER_V1: &str =
    "index,condition,seed,episodes,eval_episodes,map,fleet,criminal,config,data_dir,run_dir";
const RESULT: &str = "result.csv";

#[derive(Debug, Clone)]
struct Entry {
    index: usize,
    condition: String,
    seed: u64,
    episodes: u64,
    eval_episodes: u64,
    map: String,
    fleet: String,
    criminal: String,
    config: String,
    data_dir: String,
    run_dir: PathBuf,
    preset: PresetArg,
}

fn abs(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

fn read_manifest(path: &Path) -> anyhow::Result<Vec<Entry>> {
    let text = crate::error::read_to_string(path)?;
    let mut lines = text.lines();
    let fields = match lines.next() {
        Some(HEADER) => 12,
        Some(HEADER_V1) => 11,
        _ => {
            return Err(
                DataError::new(path, Some(1), "", format!("expected the header {HEADER}")).into(),
            )
        }
    };
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        let n = k + 2;
        let f: Vec<&str> = line.split(',').collect();
        let bad =
            |field: &str, m: &str| Error::from(DataError::new(path, Some(n), field, m.to_string()));
        if f.len() != fields {
            return Err(bad("", &format!("expected {fields} fields")).into());
        }
        let preset = match f.get(11) {
            None | Some(&"paper") => PresetArg::Paper,
            Some(&"tuned") => PresetArg::Tuned,
            Some(_) => return Err(bad("preset", "unknown preset (paper, tuned)").into()),
        };
        let num = |i: usize, name: &str| f[i].parse::<u64>().map_err(|_| bad(name, "not a number"));
        let e = Entry {
            index: num(0, "index")? as usize,
            condition: f[1].to_string(),
            seed: num(2, "seed")?,
            episodes: num(3, "episodes")?,
            eval_episodes: num(4, "eval_episodes")?,
            map: f[5].to_string(),
            fleet: f[6].to_string(),
            criminal: f[7].to_string(),
            config: f[8].to_string(),
            data_dir: f[9].to_string(),
            run_dir: PathBuf::from(f[10]),
            preset,
        };
        if e.episodes == 0 {
            return Err(bad("episodes", "must be at least 1").into());
        }
        if e.eval_episodes == 0 {
            return Err(bad("eval_episodes", "must be at least 1").into());
        }
        if !["learned", "scripted"].contains(&e.criminal.as_str()) {
            return Err(bad("criminal", "must be learned or scripted").into());
        }
        if e.index != k {
            return Err(bad(
                "index",
                &format!("{} is out of order (expected {k})", e.index),
            )
            .into());
        }
        if find_condition(e.preset.into(), &e.condition).is_none() {
            return Err(bad("condition", "unknown condition").into());
        }
        out.push(e);
    }
    Ok(out)
}

fn plan(a: PlanArgs) -> anyhow::Result<Outcome> {
    if a.seeds == 0 || a.episodes == 0 || a.eval_episodes == 0 {
        return Err(
            Error::request("--seeds, --episodes, --eval-episodes: must be at least 1").into(),
        );
    }
    let preset = Preset::from(a.preset);
    for c in &a.conditions {
        if find_condition(preset, c).is_none() {
            let known: Vec<&str> = conditions(preset)
                .iter()
                .chain(&EXTRA_CONDITIONS)
                .map(|c| c.name)
                .collect();
            return Err(Error::request(format!(
                "--conditions: unknown '{c}' ({})",
                known.join(", ")
            ))
            .into());
        }
    }
    for v in [&a.map, &a.fleet] {
        if v.contains(',') {
            return Err(
                Error::request(format!("'{v}': commas are not allowed in a manifest")).into(),
            );
        }
    }
    std::fs::create_dir_all(a.out.join("runs")).map_err(|source| Error::Write {
        path: a.out.clone(),
        source,
    })?;
    let root = abs(&a.out);
    let config = a.config.as_deref().map(abs);
    let data_dir = a.data_dir.as_deref().map(abs);
    let criminal = match a.criminal {
        CriminalArg::Learned => "learned",
        CriminalArg::Scripted => "scripted",
    };
    let mut text = format!("{HEADER}\n");
    let mut k = 0;
    let preset = preset.name();
    let last = a
        .first_seed
        .checked_add(a.seeds - 1)
        .ok_or_else(|| Error::request("--first-seed: the seeds run past 2^64"))?;
    for c in &a.conditions {
        for seed in a.first_seed..=last {
            text.push_str(&format!(
                "{k},{c},{seed},{},{},{},{},{criminal},{},{},{},{preset}\n",
                a.episodes,
                a.eval_episodes,
                a.map,
                a.fleet,
                config
                    .as_ref()
                    .map_or(String::new(), |p| p.display().to_string()),
                data_dir
                    .as_ref()
                    .map_or(String::new(), |p| p.display().to_string()),
                root.join("runs").join(format!("{c}-s{seed}")).display()
            ));
            k += 1;
        }
    }
    let manifest = a.out.join("manifest.csv");
    write_atomic(&manifest, text.as_bytes())?;
    println!("{} ({k} runs)", manifest.display());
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
    let label = format!("{}-s{}", e.condition, e.seed);
    if e.run_dir.join(RESULT).exists() {
        eprintln!("sweep: [{}] {label}: finished, skipped", e.index);
        return Ok(Outcome::Found);
    }
    let c = find_condition(e.preset.into(), &e.condition).expect("checked");
    let config = if e.run_dir.join("config.toml").exists() {
        None
    } else {
        let mut prepared = run_config(&RunRequest {
            data_dir: (!e.data_dir.is_empty()).then(|| PathBuf::from(&e.data_dir)),
            map: e.map.clone(),
            fleet: e.fleet.clone(),
            team: Vec::new(),
            area: None,
            episodes: e.episodes,
            seed: e.seed,
            proficiency: c.proficiency,
            prior: c.prior,
            criminal: if e.criminal == "scripted" {
                CriminalKind::Scripted
            } else {
                CriminalKind::Learned
            },
            config: (!e.config.is_empty()).then(|| PathBuf::from(&e.config)),
            preset: e.preset.into(),
            checkpoint_every: checkpoint_every_for(e.episodes, SWEEP_CHECKPOINTS),
            keep_replay: false,
        })?;
        for n in &prepared.notes {
            eprintln!("mixrl: note: {n}");
        }
        if let Some(f) = c.position {
            prepared.config.learn.position = f;
        }
        Some(prepared.config)
    };
    let p = pool(a.threads)?;
    let trained = p.install(|| train_run(&e.run_dir, config, &mut |_| {}))?;
    eprintln!(
        "sweep: [{}] {label}: trained ({trained} episodes this session)",
        e.index
    );
    let (r, _) = p.install(|| evaluate_run(&e.run_dir, &e.condition, e.eval_episodes, e.seed))?;
    let text = format!(
        "index,condition,seed,train_episodes,eval_episodes,eval_success_rate,mean_train_episode_reward,train_success_rate,eval_success_rate_vs_scripted\n{},{},{},{},{},{},{},{},{}\n",
        e.index, e.condition, e.seed, r.train_episodes, e.eval_episodes, r.success, r.train_reward, r.train_success, r.success_vs_scripted
    );
    // Written last: its presence marks the entry finished.
    write_atomic(&e.run_dir.join(RESULT), text.as_bytes())?;
    eprintln!(
        "sweep: [{}] {label}: evaluated, success {:.1}%",
        e.index,
        100.0 * r.success
    );
    Ok(Outcome::Found)
}

fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn emit(a: EmitArgs) -> anyhow::Result<Outcome> {
    let entries = read_manifest(&a.manifest)?;
    if entries.is_empty() {
        return Err(Error::request(format!("{}: no entries", a.manifest.display())).into());
    }
    if a.cpus == 0 {
        return Err(Error::request("--cpus: must be at least 1").into());
    }
    let exe = std::env::current_exe()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|_| "mixrl".into());
    let manifest = abs(&a.manifest).display().to_string();
    let dir = abs(&a.manifest)
        .parent()
        .map_or(PathBuf::from("."), Path::to_path_buf);
    let last = entries.len() - 1;
    let text = match a.engine {
        Engine::Slurm => {
            let logs = dir.join("logs");
            std::fs::create_dir_all(&logs).map_err(|source| Error::Write {
                path: logs.clone(),
                source,
            })?;
            let mut s = String::from("#!/bin/bash\n");
            s.push_str("#SBATCH --job-name=mixrl-sweep\n");
            s.push_str(&format!("#SBATCH --array=0-{last}\n"));
            s.push_str(&format!("#SBATCH --cpus-per-task={}\n", a.cpus));
            s.push_str(&format!("#SBATCH --time={}\n", a.time));
            s.push_str("#SBATCH --requeue\n");
            // A requeued task appends to its log instead of replacing the first attempt's.
            s.push_str("#SBATCH --open-mode=append\n");
            s.push_str(&format!("#SBATCH --output={}/%A_%a.out\n", logs.display()));
            if let Some(p) = &a.partition {
                s.push_str(&format!("#SBATCH --partition={p}\n"));
            }
            s.push_str(
                "# Each task trains one manifest entry; a requeued or repeated task resumes\n# from the run's last checkpoint or skips a finished run.\nset -euo pipefail\n",
            );
            s.push_str(&format!(
                "srun {} sweep run --manifest {} --index \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
                sh_quote(&exe),
                sh_quote(&manifest)
            ));
            s
        }
        Engine::Shell => format!(
            "seq 0 {last} | xargs -P {} -I{{}} {} sweep run --manifest {} --index {{}} --threads 1\n",
            a.cpus,
            sh_quote(&exe),
            sh_quote(&manifest)
        ),
    };
    write_output(a.out.as_deref(), &text)?;
    #[cfg(unix)]
    if let Some(p) = &a.out {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755));
    }
    Ok(Outcome::Found)
}

fn collect(a: CollectArgs) -> anyhow::Result<Outcome> {
    let entries = read_manifest(&a.manifest)?;
    let mut out = String::new();
    let mut missing = Vec::new();
    for e in &entries {
        let p = e.run_dir.join(RESULT);
        match std::fs::read_to_string(&p) {
            Ok(text) => {
                let mut lines = text.lines();
                let header = lines.next().unwrap_or("");
                if out.is_empty() {
                    out.push_str(header);
                    out.push('\n');
                }
                for l in lines {
                    out.push_str(l);
                    out.push('\n');
                }
            }
            Err(_) => missing.push(e.index),
        }
    }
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
