//! Sweeps on an existing distributed engine (Slurm job arrays, or `xargs -P` on one
//! machine): a manifest with one line per run (read and written with the csv crate),
//! one entry trained, evaluated and recorded idempotently, the job script, and the
//! merge of the results (`mixrl sweep`).

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use super::runs::{config_for_dir, evaluate_run, train_run, RunRequest, RunResult};
use crate::analysis::csv_num;
use crate::db::write_atomic;
use crate::error::{DataError, Error, Result};
use crate::rl::{
    checkpoint_every_for, conditions, find_condition, CriminalKind, Preset, EXTRA_CONDITIONS,
    SWEEP_CHECKPOINTS,
};

/// The manifest's columns.
pub const MANIFEST_HEADER: [&str; 12] = [
    "index",
    "condition",
    "seed",
    "episodes",
    "eval_episodes",
    "map",
    "fleet",
    "criminal",
    "config",
    "data_dir",
    "run_dir",
    "preset",
];

/// The file a finished entry writes last into its run directory.
pub const SWEEP_RESULT: &str = "result.csv";

/// The header of an entry's [`SWEEP_RESULT`].
pub const SWEEP_RESULT_HEADER: &str = "index,condition,seed,train_episodes,eval_episodes,eval_success_rate,mean_train_episode_reward,train_success_rate,eval_success_rate_vs_scripted";

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepEntry {
    /// Its line number among the entries (the job-array index).
    pub index: usize,
    /// Condition name (of the preset's, or an extra one).
    pub condition: String,
    /// The run: the condition's reward, prior and R_position form, the map, fleet,
    /// criminal, seed, episodes, preset and (absolute) config and data paths.
    pub run: RunRequest,
    /// Evaluation episodes.
    pub eval_episodes: u64,
    /// Run directory.
    pub run_dir: PathBuf,
}

fn criminal_name(c: CriminalKind) -> String {
    crate::error::choice_name(&c)
}

/// Read a manifest (today's 12 columns, or the 11 of one written before presets: read
/// as the paper preset), checking every field; errors name the file, line and field.
pub fn read_manifest(path: &Path) -> Result<Vec<SweepEntry>> {
    let text = crate::error::read_to_string(path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = rdr.records();
    let fields = manifest_fields(path, records.next())?;
    let mut out = Vec::new();
    for (k, rec) in records.enumerate() {
        let n = k + 2;
        let bad = |field: &str, m: &str| Error::from(DataError::new(path, Some(n), field, m));
        let f = rec.map_err(|e| bad("", &e.to_string()))?;
        let e = manifest_entry(&f, fields, &bad)?;
        check_entry(&e, k, &bad)?;
        check_run_dir(&e, path, &bad)?;
        if let Some(o) = out.iter().find(|o: &&SweepEntry| o.run_dir == e.run_dir) {
            let m = format!(
                "{} is entry {}'s run directory too",
                e.run_dir.display(),
                o.index
            );
            return Err(bad("run_dir", &m));
        }
        out.push(e);
    }
    Ok(out)
}

/// The number of fields per line the manifest's header line `header` announces: 12, or
/// 11 for a manifest written before presets.
fn manifest_fields(path: &Path, header: Option<csv::Result<csv::StringRecord>>) -> Result<usize> {
    let header = match header {
        Some(Ok(h)) => h,
        _ => {
            return Err(DataError::new(
                path,
                Some(1),
                "",
                format!("expected the header {}", MANIFEST_HEADER.join(",")),
            )
            .into())
        }
    };
    if header.iter().eq(MANIFEST_HEADER) {
        Ok(12)
    } else if header.iter().eq(MANIFEST_HEADER[..11].iter().copied()) {
        Ok(11)
    } else {
        Err(DataError::new(
            path,
            Some(1),
            "",
            format!("expected the header {}", MANIFEST_HEADER.join(",")),
        )
        .into())
    }
}

/// One manifest line's entry, its fields parsed (`bad` makes the line's error for a
/// field).
fn manifest_entry(
    f: &csv::StringRecord,
    fields: usize,
    bad: &dyn Fn(&str, &str) -> Error,
) -> Result<SweepEntry> {
    if f.len() != fields {
        return Err(bad("", &format!("expected {fields} fields")));
    }
    let preset = match f.get(11) {
        None => Preset::Paper,
        Some(name) => crate::error::parse_choice::<Preset>("preset", name)
            .map_err(|_| bad("preset", "unknown preset (paper, tuned, mappo)"))?,
    };
    let num = |i: usize, name: &str| f[i].parse::<u64>().map_err(|_| bad(name, "not a number"));
    let path_or_none = |s: &str| (!s.is_empty()).then(|| PathBuf::from(s));
    let criminal = crate::error::parse_choice::<CriminalKind>("criminal", &f[7])
        .map_err(|_| bad("criminal", "must be learned or scripted"))?;
    let (index, seed, episodes) = (num(0, "index")?, num(2, "seed")?, num(3, "episodes")?);
    let eval_episodes = num(4, "eval_episodes")?;
    let c = find_condition(preset, &f[1]).ok_or_else(|| bad("condition", "unknown condition"))?;
    Ok(SweepEntry {
        index: index as usize,
        condition: f[1].to_string(),
        run: RunRequest {
            data_dir: path_or_none(&f[9]),
            criminal,
            config: path_or_none(&f[8]),
            preset,
            checkpoint_every: checkpoint_every_for(episodes, SWEEP_CHECKPOINTS),
            ..RunRequest::for_condition(&c, &f[5], &f[6], seed, episodes)
        },
        eval_episodes,
        run_dir: PathBuf::from(&f[10]),
    })
}

/// Check the entry of the `k`-th manifest line: its counts in range, its index `k`, its
/// condition one of its preset's (`bad` makes the line's error for a field).
fn check_entry(e: &SweepEntry, k: usize, bad: &dyn Fn(&str, &str) -> Error) -> Result<()> {
    if e.run.episodes == 0 {
        return Err(bad("episodes", "must be at least 1"));
    }
    let max = crate::limits::MAX_TOML_INT;
    for (field, n) in [("episodes", e.run.episodes), ("seed", e.run.seed)] {
        if n > max {
            let msg =
                format!("{n} is above {max} (a run's config.toml stores 64-bit signed integers)");
            return Err(bad(field, &msg));
        }
    }
    if e.eval_episodes == 0 || e.eval_episodes > crate::limits::MAX_EVAL_EPISODES {
        return Err(bad(
            "eval_episodes",
            &format!("must lie in 1..={}", crate::limits::MAX_EVAL_EPISODES),
        ));
    }
    if e.index != k {
        return Err(bad(
            "index",
            &format!("{} is out of order (expected {k})", e.index),
        ));
    }
    Ok(())
}

/// An entry's run directory is where `sweep plan` puts it: the absolute path
/// `MANIFEST_DIR/runs/CONDITION-sSEED`, with no `.` or `..` in it. Anything else
/// (another run, a system directory, a path relative to wherever `sweep run` is
/// started, a path that climbs out of the sweep) is refused before anything is created.
fn check_run_dir(e: &SweepEntry, manifest: &Path, bad: &dyn Fn(&str, &str) -> Error) -> Result<()> {
    let want = format!("{}-s{}", e.condition, e.run.seed);
    let d = &e.run_dir;
    let dir = manifest.parent().filter(|p| !p.as_os_str().is_empty());
    let dir = dir.unwrap_or(Path::new("."));
    let roots = [
        std::path::absolute(dir).ok(),
        std::fs::canonicalize(dir).ok(),
    ];
    let plain = d.components().all(|c| {
        matches!(
            c,
            std::path::Component::RootDir | std::path::Component::Normal(_)
        )
    });
    let home = d.parent().and_then(Path::parent);
    if !plain || !roots.iter().flatten().any(|r| Some(r.as_path()) == home) {
        let msg = format!(
            "'{}' is not this entry's run directory ({}/runs/{want}, as `sweep plan` writes it)",
            d.display(),
            dir.display()
        );
        return Err(bad("run_dir", &msg));
    }
    let name = d.file_name().and_then(|n| n.to_str());
    let parent = d
        .parent()
        .and_then(|p| p.file_name())
        .and_then(|n| n.to_str());
    if !d.is_absolute() || name != Some(want.as_str()) || parent != Some("runs") {
        let msg = format!(
            "'{}' is not this entry's run directory (an absolute path ending in runs/{want}, as `sweep plan` writes it)",
            d.display()
        );
        return Err(bad("run_dir", &msg));
    }
    Ok(())
}

/// What `sweep plan` asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPlan {
    /// Sweep directory (manifest.csv and runs/ inside).
    pub out: PathBuf,
    /// Seeds per condition.
    pub seeds: u64,
    /// First seed.
    pub first_seed: u64,
    /// Preset of every run.
    pub preset: Preset,
    /// Conditions (empty: the preset's, as `reproduce` runs them).
    pub conditions: Vec<String>,
    /// Training episodes per run.
    pub episodes: u64,
    /// Evaluation episodes per run.
    pub eval_episodes: u64,
    /// Map.
    pub map: String,
    /// Fleet.
    pub fleet: String,
    /// Who controls the criminal.
    pub criminal: CriminalKind,
    /// Training config file.
    pub config: Option<PathBuf>,
    /// Data directory.
    pub data_dir: Option<PathBuf>,
}

fn abs(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Write `p.out/manifest.csv` (and create `runs/`); returns its path and the number of
/// entries. Nothing is written for a bad request.
pub fn plan_sweep(p: &SweepPlan) -> Result<(PathBuf, usize)> {
    crate::error::refuse_linked_dir("--out", &p.out)?;
    // No conditions named: the preset's, as `reproduce` runs them.
    let all: Vec<String> = conditions(p.preset)
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    let names = if p.conditions.is_empty() {
        &all
    } else {
        &p.conditions
    };
    crate::limits::count("--seeds", p.seeds, crate::limits::MAX_SEEDS)?;
    crate::limits::count("--episodes", p.episodes, crate::limits::MAX_TOML_INT)?;
    crate::limits::eval_episodes("--eval-episodes", p.eval_episodes)?;
    check_conditions(p.preset, names)?;
    let last = p
        .first_seed
        .checked_add(p.seeds - 1)
        .ok_or_else(|| Error::request("--first-seed: the seeds run past 2^64"))?;
    crate::limits::toml_int("--first-seed (its last seed)", last)?;
    check_runs_configure(p, names)?;
    std::fs::create_dir_all(p.out.join("runs")).map_err(|source| Error::Write {
        path: p.out.clone(),
        source,
    })?;
    let root = abs(&p.out);
    let config = p.config.as_deref().map(abs);
    let data_dir = p.data_dir.as_deref().map(abs);
    let show = |x: &Option<PathBuf>| {
        x.as_ref()
            .map_or(String::new(), |p| p.display().to_string())
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    let csv_err = |e: csv::Error| Error::request(format!("manifest: {e}"));
    w.write_record(MANIFEST_HEADER).map_err(csv_err)?;
    let mut k = 0usize;
    for c in names {
        for seed in p.first_seed..=last {
            let run_dir = root.join("runs").join(format!("{c}-s{seed}"));
            w.write_record([
                k.to_string(),
                c.clone(),
                seed.to_string(),
                p.episodes.to_string(),
                p.eval_episodes.to_string(),
                p.map.clone(),
                p.fleet.clone(),
                criminal_name(p.criminal).to_string(),
                show(&config),
                show(&data_dir),
                run_dir.display().to_string(),
                p.preset.name().to_string(),
            ])
            .map_err(csv_err)?;
            k += 1;
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::request(format!("manifest: {e}")))?;
    let manifest = p.out.join("manifest.csv");
    let old = std::fs::symlink_metadata(&manifest).is_ok();
    if old && crate::error::read_bytes(&manifest).ok().as_deref() != Some(&bytes[..]) {
        return Err(Error::request(format!(
            "{}: already holds another sweep's manifest (its runs would be taken for this one's); plan into a new directory",
            manifest.display()
        )));
    }
    write_atomic(&manifest, &bytes)?;
    Ok((manifest, k))
}

/// Every named condition known to `preset`'s sweeps, none twice.
fn check_conditions(preset: Preset, names: &[String]) -> Result<()> {
    for (i, c) in names.iter().enumerate() {
        if names[..i].contains(c) {
            return Err(Error::request(format!(
                "--conditions: '{c}' is listed twice (its runs would share one directory)"
            )));
        }
        if find_condition(preset, c).is_none() {
            let known: Vec<&str> = conditions(preset)
                .iter()
                .chain(&EXTRA_CONDITIONS)
                .map(|c| c.name)
                .collect();
            return Err(Error::request(format!(
                "--conditions: unknown '{c}' ({})",
                known.join(", ")
            )));
        }
    }
    Ok(())
}

/// Each condition's first run configured as `sweep run` will (map, fleet, team, training
/// file), so that a bad request fails at plan time and not on the cluster.
fn check_runs_configure(p: &SweepPlan, names: &[String]) -> Result<()> {
    for c in names {
        let cond = find_condition(p.preset, c).expect("checked before");
        super::runs::run_config(&RunRequest {
            data_dir: p.data_dir.clone(),
            criminal: p.criminal,
            config: p.config.clone(),
            preset: p.preset,
            ..RunRequest::for_condition(&cond, &p.map, &p.fleet, p.first_seed, p.episodes)
        })?;
    }
    Ok(())
}

/// How one entry went.
#[derive(Debug, Clone, PartialEq)]
pub enum EntryOutcome {
    /// Its result file existed: nothing done.
    Skipped,
    /// Trained (this many episodes in this call) and evaluated.
    Done {
        /// Episodes trained by this call (0 when the run had finished training).
        trained: u64,
        /// Its evaluation.
        result: RunResult,
    },
}

/// Train, evaluate and record `e` on the current rayon pool, resuming a partial run;
/// its `result.csv` is written last, so a finished entry is skipped next time. Notes
/// go to `note`.
pub fn run_sweep_entry(e: &SweepEntry, note: &dyn Fn(&str)) -> Result<EntryOutcome> {
    check_existing_run(e)?;
    if e.run_dir.join(SWEEP_RESULT).exists() {
        return Ok(EntryOutcome::Skipped);
    }
    let config = config_for_dir(&e.run_dir, &e.run, note)?;
    let trained = train_run(&e.run_dir, config, &mut |_| {})?;
    let (r, _) = evaluate_run(&e.run_dir, &e.condition, e.eval_episodes, e.run.seed)?;
    let text = format!(
        "{SWEEP_RESULT_HEADER}\n{},{},{},{},{},{},{},{},{}\n",
        e.index,
        e.condition,
        e.run.seed,
        r.train_episodes,
        e.eval_episodes,
        csv_num(r.success),
        csv_num(r.train_reward),
        csv_num(r.train_success),
        csv_num(r.success_vs_scripted)
    );
    // Written last: its presence marks the entry finished.
    write_atomic(&e.run_dir.join(SWEEP_RESULT), text.as_bytes())?;
    Ok(EntryOutcome::Done { trained, result: r })
}

/// A run already in `e`'s directory must be the run `e` describes (a manifest planned
/// again over an older sweep would otherwise report the old runs as its own).
fn check_existing_run(e: &SweepEntry) -> Result<()> {
    let path = e.run_dir.join("config.toml");
    if std::fs::symlink_metadata(&path).is_err() {
        return Ok(());
    }
    // config.toml as the run wrote it (digests included): an edit is refused here too.
    crate::rl::check_config_unchanged(&e.run_dir)?;
    let have = crate::rl::RunConfig::load(&path)?;
    let want = super::runs::run_config(&e.run)?.config;
    // The settings first (a run made before data digests were recorded has none), then
    // the data files the same settings read.
    let settings = |c: &crate::rl::RunConfig| {
        let mut c = c.clone();
        c.run.data_sha256.clear();
        c
    };
    let changed = want
        .run
        .data_sha256
        .iter()
        .find(|(k, v)| have.run.data_sha256.get(*k).is_some_and(|h| h != *v));
    let same_settings = settings(&have) == settings(&want);
    if let (true, Some((k, _))) = (same_settings, changed) {
        return Err(Error::request(format!(
            "{}: the run's {k} file has changed since the run was made (run.data_sha256); restore it, or plan a new sweep",
            e.run_dir.display()
        )));
    }
    if !same_settings {
        return Err(Error::request(format!(
            "{}: holds a run whose config.toml is not this entry's (map, fleet, criminal, preset or training settings differ); plan the sweep into a new directory",
            e.run_dir.display()
        )));
    }
    Ok(())
}

fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// Settings of a Slurm job array.
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmOptions {
    /// CPUs per task.
    pub cpus: usize,
    /// Time limit per task (Slurm's format).
    pub time: String,
    /// Partition, or the cluster's default.
    pub partition: Option<String>,
}

/// Refuse any value that would be more than data on an `#SBATCH` line (which Slurm reads
/// unquoted, and where a newline would start a shell command): the time limit in
/// Slurm's formats, the partition as a name, the log directory without white space or
/// control characters.
fn check_slurm_values(o: &SlurmOptions, logs: &Path) -> Result<()> {
    let time_ok = !o.time.is_empty()
        && o.time.len() <= 32
        && o.time
            .chars()
            .all(|c| c.is_ascii_digit() || c == ':' || c == '-');
    if !time_ok {
        return Err(Error::request(format!(
            "--time: {:?} is not a Slurm time limit (digits, ':' and '-' only, e.g. 02:00:00 or 1-12:00:00)",
            o.time
        )));
    }
    if let Some(p) = &o.partition {
        let ok = !p.is_empty()
            && p.len() <= 64
            && p.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | ','));
        if !ok {
            return Err(Error::request(format!(
                "--partition: {p:?} may hold only letters, digits, '_', '-', '.' and ','"
            )));
        }
    }
    let text = logs.display().to_string();
    if text.chars().any(|c| c.is_control() || c.is_whitespace()) {
        return Err(Error::request(format!(
            "{text:?}: the sweep's log directory goes on an #SBATCH line, which cannot hold white space or control characters; plan the sweep into another directory"
        )));
    }
    Ok(())
}

/// A Slurm job-array script that runs every entry of `manifest` (`n` entries) with the
/// binary `exe`, logs appended under `logs`; refused when a value would be more than
/// data in it.
pub fn slurm_script(
    exe: &str,
    manifest: &Path,
    n: usize,
    o: &SlurmOptions,
    logs: &Path,
) -> Result<String> {
    check_slurm_values(o, logs)?;
    let mut s = String::from("#!/bin/bash\n");
    s.push_str("#SBATCH --job-name=mixrl-sweep\n");
    s.push_str(&format!("#SBATCH --array=0-{}\n", n.saturating_sub(1)));
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", o.cpus));
    s.push_str(&format!("#SBATCH --time={}\n", o.time));
    s.push_str("#SBATCH --requeue\n");
    // A requeued task appends to its log instead of replacing the first attempt's.
    s.push_str("#SBATCH --open-mode=append\n");
    // `%` starts a Slurm filename pattern (%A, %a, ...): a literal one in the directory
    // is written `%%`.
    let dir = logs.display().to_string().replace('%', "%%");
    s.push_str(&format!("#SBATCH --output={dir}/%A_%a.out\n"));
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    s.push_str(
        "# Each task trains one manifest entry; a requeued or repeated task resumes\n# from the run's last checkpoint or skips a finished run.\nset -euo pipefail\n",
    );
    s.push_str(&format!(
        "srun {} sweep run --manifest {} --index \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
        sh_quote(exe),
        sh_quote(&manifest.display().to_string())
    ));
    Ok(s)
}

/// An `xargs -P` line that runs every entry on this machine, `cpus` at a time.
pub fn shell_line(exe: &str, manifest: &Path, n: usize, cpus: usize) -> String {
    format!(
        "seq 0 {} | xargs -P {cpus} -n 1 {} sweep run --manifest {} --threads 1 --index\n",
        n.saturating_sub(1),
        sh_quote(exe),
        sh_quote(&manifest.display().to_string())
    )
}

/// The merged results of `entries` (one header, then every finished entry's row) and
/// the indices of the entries without a result. A result that is there but is not the
/// entry's (another header, index, condition or seed, a second row, a field that is not
/// a number in range) is refused with its file, line and field: nothing is merged.
pub fn collect_results(entries: &[SweepEntry]) -> Result<(String, Vec<usize>)> {
    let mut out = format!("{SWEEP_RESULT_HEADER}\n");
    let mut missing = Vec::new();
    let mut data: Vec<(&SweepEntry, crate::rl::RunSpec)> = Vec::new();
    for e in entries {
        let path = e.run_dir.join(SWEEP_RESULT);
        if std::fs::symlink_metadata(&path).is_err() {
            missing.push(e.index);
            continue;
        }
        let text = crate::error::read_to_string(&path)?;
        out.push_str(&checked_result_row(e, &path, &text)?);
        out.push('\n');
        crate::rl::check_config_unchanged(&e.run_dir)?;
        let spec = crate::rl::RunConfig::load(&e.run_dir.join("config.toml"))?.run;
        same_data(&data, e, &spec)?;
        data.push((e, spec));
    }
    Ok((out, missing))
}

/// Entries of one map, fleet and data directory were trained on the same data files
/// (their recorded digests agree), or their results are not merged.
fn same_data(
    seen: &[(&SweepEntry, crate::rl::RunSpec)],
    e: &SweepEntry,
    spec: &crate::rl::RunSpec,
) -> Result<()> {
    let key = |s: &crate::rl::RunSpec| (s.data_dir.clone(), s.map.clone(), s.fleet.clone());
    for (o, other) in seen.iter().filter(|(_, o)| key(o) == key(spec)) {
        let differs = spec
            .data_sha256
            .iter()
            .find(|(k, v)| other.data_sha256.get(*k).is_some_and(|w| w != *v));
        if let Some((k, _)) = differs {
            return Err(Error::request(format!(
                "entries {} and {} were trained on different versions of their {k} file (run.data_sha256 of {} and {}): their results are not one experiment",
                o.index,
                e.index,
                o.run_dir.display(),
                e.run_dir.display()
            )));
        }
    }
    Ok(())
}

/// The one data row of entry `e`'s result file `text` (at `path`), checked field by
/// field against the entry.
fn checked_result_row(e: &SweepEntry, path: &Path, text: &str) -> Result<String> {
    let bad = |line: usize, field: &str, msg: String| -> Error {
        DataError::new(path, Some(line), field, msg).into()
    };
    let mut lines = text.lines();
    if lines.next() != Some(SWEEP_RESULT_HEADER) {
        return Err(bad(
            1,
            "",
            "not a sweep entry's result (another header)".into(),
        ));
    }
    let row = lines
        .next()
        .ok_or_else(|| bad(2, "", "no result row".into()))?;
    if lines.next().is_some() {
        return Err(bad(3, "", "more than one result row".into()));
    }
    let fields: Vec<&str> = row.split(',').collect();
    let names: Vec<&str> = SWEEP_RESULT_HEADER.split(',').collect();
    if fields.len() != names.len() {
        let msg = format!("{} fields, not {}", fields.len(), names.len());
        return Err(bad(2, "", msg));
    }
    let want = [
        e.index.to_string(),
        e.condition.clone(),
        e.run.seed.to_string(),
        e.run.episodes.to_string(),
        e.eval_episodes.to_string(),
    ];
    for (k, w) in want.iter().enumerate() {
        if fields[k] != w {
            let msg = format!("'{}', but the manifest's entry has '{w}'", fields[k]);
            return Err(bad(2, names[k], msg));
        }
    }
    for k in want.len()..names.len() {
        check_result_field(names[k], fields[k]).map_err(|m| bad(2, names[k], m))?;
    }
    Ok(row.to_string())
}

/// A result field after index, condition and seed: counts are integers; rates are in
/// [0, 1] (the training rate may be empty: no learner episodes); the reward is finite.
fn check_result_field(name: &str, v: &str) -> std::result::Result<(), String> {
    let rate = name.ends_with("_rate") || name.ends_with("_vs_scripted");
    if name.ends_with("_episodes") {
        return v
            .parse::<u64>()
            .map(|_| ())
            .map_err(|_| format!("'{v}' is not a whole number"));
    }
    if v.is_empty() && name == "train_success_rate" {
        return Ok(());
    }
    match v.parse::<f64>() {
        Ok(x) if x.is_finite() && (!rate || (0.0..=1.0).contains(&x)) => Ok(()),
        _ if rate => Err(format!("'{v}' is not a rate in [0, 1]")),
        _ => Err(format!("'{v}' is not a finite number")),
    }
}
