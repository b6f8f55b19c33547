//! Options and output helpers shared by the subcommands.

#![forbid(unsafe_code)]

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};

pub use crate::analysis::{fmt_sig, table};
use crate::analysis::{line_chart_svg, Panel};
use crate::db::{DataDir, Database, Degradation, Scenario, Sweep};
use crate::error::Error;

/// `--data-dir` and `--scenario`.
#[derive(Debug, Clone, Args)]
pub(crate) struct CommonArgs {
    /// Data directory with capabilities/, maps/, fleets/ [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Scenario config (TOML: ξ, q, τ, team sizes; see `mixrl config`) [default: built-in defaults]
    #[arg(long = "scenario", alias = "config", value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// `--data-dir` alone, for commands that use no scenario.
#[derive(Debug, Clone, Args)]
pub(crate) struct DataArgs {
    /// Data directory with capabilities/, maps/, fleets/ [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
}

impl DataArgs {
    /// The data dir and the database.
    pub fn load(&self) -> anyhow::Result<(DataDir, Database)> {
        let data = DataDir::resolve(self.data_dir.as_deref())?;
        let db = data.database()?;
        Ok((data, db))
    }
}

impl CommonArgs {
    /// The data dir, the database and the scenario.
    pub fn load(&self) -> anyhow::Result<(DataDir, Database, Scenario)> {
        let data = DataDir::resolve(self.data_dir.as_deref())?;
        let db = data.database()?;
        let scenario = match &self.config {
            Some(p) => Scenario::load(p)?,
            None => Scenario::default(),
        };
        Ok((data, db, scenario))
    }
}

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Format {
    /// Aligned text for people.
    Table,
    /// Comma-separated values with a header row.
    Csv,
}

/// Write `text` to stdout (`out` is `None` or `-`) or to the file `out`, atomically:
/// a temporary file in the same directory, then a rename, so an existing file is
/// never left half-written.
pub fn write_output(out: Option<&Path>, text: &str) -> anyhow::Result<()> {
    match out {
        None => write_stdout(text),
        Some(p) if p == Path::new("-") => write_stdout(text),
        Some(p) => {
            crate::error::refuse_input_as_output(p)?;
            Ok(crate::db::write_atomic(p, text.as_bytes())?)
        }
    }
}

/// Write a data-directory file at `out` (from [`data_file_output`]): the default file
/// (`given` is `None`: the user passed `--replace`, so replacing the file the command
/// read is what was asked), or the user's `--out`, refused like any output when it is
/// one of the command's inputs.
pub(crate) fn write_data_file(given: Option<&Path>, out: &Path, text: &str) -> anyhow::Result<()> {
    match given {
        None => Ok(crate::db::write_atomic(out, text.as_bytes())?),
        Some(_) => write_output(Some(out), text),
    }
}

/// Check every output path of a command (`None` and `-` are stdout) before it starts its
/// work: a bad path (a directory, FIFO, device or symlink; a missing directory) fails at
/// once, before any of the command's outputs is written.
pub(crate) fn preflight(paths: &[Option<&Path>]) -> anyhow::Result<()> {
    let mut seen: Vec<(PathBuf, &Path)> = Vec::new();
    for p in paths.iter().flatten() {
        if *p != Path::new("-") {
            crate::db::check_output_path(p)?;
            let id = same_file_key(p);
            if let Some((_, first)) = seen.iter().find(|(k, _)| *k == id) {
                return Err(Error::request(format!(
                    "{}: named for two outputs ({} and {}); one would overwrite the other",
                    p.display(),
                    first.display(),
                    p.display()
                ))
                .into());
            }
            seen.push((id, p));
        }
    }
    let planned: Vec<&Path> = paths
        .iter()
        .flatten()
        .copied()
        .filter(|p| *p != Path::new("-"))
        .collect();
    crate::error::plan_outputs(&planned);
    Ok(())
}

/// A path as one file: its directory resolved (it may not exist yet), then its name.
fn same_file_key(p: &Path) -> PathBuf {
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let dir = std::fs::canonicalize(&parent).unwrap_or(parent);
    dir.join(p.file_name().unwrap_or_default())
}

/// `paths` (of option `flag`) refused when one directory is named twice (the same run
/// would count twice).
pub(crate) fn distinct_dirs(flag: &str, paths: &[PathBuf]) -> anyhow::Result<()> {
    let mut seen = Vec::new();
    for d in paths {
        let c = std::fs::canonicalize(d).unwrap_or_else(|_| d.clone());
        if seen.contains(&c) {
            return Err(Error::request(format!("{flag}: {} is listed twice", d.display())).into());
        }
        seen.push(c);
    }
    Ok(())
}

/// Where a command that can rewrite a data file writes: `out` when given; otherwise
/// `default` (a file in the data directory) only with `replace`, refused before any
/// work otherwise, so that nothing is written into a data directory unasked (a run
/// with other settings never replaces a bundled file). A replacement says what it
/// replaces.
pub(crate) fn data_file_output(
    command: &str,
    out: Option<&Path>,
    default: PathBuf,
    replace: bool,
) -> anyhow::Result<PathBuf> {
    if let Some(p) = out {
        // The data directory's file by another spelling is still that file.
        let same = std::fs::canonicalize(p)
            .ok()
            .zip(std::fs::canonicalize(&default).ok());
        if same.is_some_and(|(a, b)| a == b) {
            return Err(Error::request(format!(
                "--out: {} is the data directory's file {}; replace it with --replace (and no --out)",
                p.display(),
                default.display()
            ))
            .into());
        }
        return Ok(p.to_path_buf());
    }
    let existing = crate::error::read_to_string(&default).ok();
    match (&existing, replace) {
        (Some(text), false) => {
            return Err(Error::request(format!(
                "{}: already holds a {}-line file that {command} would replace; pass --out PATH to write elsewhere, or --replace to replace it",
                default.display(),
                text.lines().count()
            ))
            .into());
        }
        (None, false) => {
            return Err(Error::request(format!(
                "{command}: give --out PATH, or --replace to write {} in the data directory (the file the commands read by default)",
                default.display()
            ))
            .into());
        }
        (Some(text), true) => eprintln!(
            "{command}: replacing {} ({} lines)",
            default.display(),
            text.lines().count()
        ),
        (None, true) => {}
    }
    crate::db::check_output_path(&default)?;
    Ok(default)
}

fn write_stdout(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("stdout")?;
    Ok(())
}

/// A CSV document from a header and rows (fields quoted where needed).
pub(crate) fn csv_text(header: &[&str], rows: &[Vec<String>]) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    // An undefined number (a rate of no captures, the log of an uncovered area's f_p)
    // is an empty field, as in every CSV of the crate; no fleet id can read as one
    // (fleet ids: `db::valid_id`).
    fn field(f: &str) -> &str {
        match f {
            "NaN" | "inf" | "-inf" => "",
            other => other,
        }
    }
    for r in rows {
        w.write_record(r.iter().map(|f| field(f)))?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

/// [`csv_text`] with the `model` and `model_file` columns after every row's: the model
/// that scored them and the file its numbers came from (empty for v1).
pub(crate) fn scored_csv(
    header: &[&str],
    rows: &[Vec<String>],
    model: &ModelChoice,
) -> anyhow::Result<String> {
    let mut h = header.to_vec();
    h.extend(["model", "model_file"]);
    let rows: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().cloned().chain(model.csv_cells()).collect())
        .collect();
    csv_text(&h, &rows)
}

/// Most worker threads a `--threads` may ask for.
pub(crate) const MAX_THREADS: usize = 1024;

/// The worker pool of a `--threads` option (all cores when `None`).
pub(crate) fn pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    if let Some(n) = threads.filter(|&n| n > MAX_THREADS) {
        return Err(crate::error::Error::request(format!(
            "--threads: {n} is more than {MAX_THREADS}"
        ))
        .into());
    }
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| crate::error::Error::request(format!("--threads: {e}")))?)
}

/// The scripted-police episodes of the model commands (calibrate, validate-model,
/// fit-model): who polices, which team sizes, the seed and the worker threads, the same
/// options with the same defaults in all three (episodes stay per command: their
/// defaults differ).
#[derive(Debug, Clone, Args)]
pub(crate) struct ScriptedEpisodesArgs {
    /// Scripted police: `intercept` (the stronger; the bundled table's and fitted model's) or `chase`
    #[arg(long, value_enum, default_value = "intercept")]
    pub police: crate::sim::PoliceScript,
    /// Team sizes, N or MIN..MAX (2..4: the bundled table's and fitted model's)
    #[arg(
        long = "size",
        alias = "sizes",
        default_value = "2..4",
        value_name = "N|MIN..MAX"
    )]
    pub sizes: String,
    /// Run seed (the same seed gives the same episodes in all three commands)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
}

impl ScriptedEpisodesArgs {
    /// The `--size` range.
    pub fn sizes(&self) -> anyhow::Result<(u32, u32)> {
        model_sizes(&self.sizes)
    }

    /// Every composition of the database's robot types at the `--size` sizes.
    pub fn compositions(
        &self,
        db: &Database,
    ) -> anyhow::Result<Vec<crate::proficiency::Composition>> {
        let (lo, hi) = model_sizes(&self.sizes)?;
        Ok(crate::proficiency::all_compositions(db, lo, hi)?)
    }

    /// The worker pool of `--threads`.
    pub fn pool(&self) -> anyhow::Result<rayon::ThreadPool> {
        pool(self.threads)
    }
}

/// `--size` of the model commands (calibrate, validate-model, fit-model): N or
/// MIN..MAX within 1..=6.
pub(crate) fn model_sizes(spec: &str) -> anyhow::Result<(u32, u32)> {
    let (lo, hi) = parse_size(spec)?;
    if lo == 0 || hi > 6 {
        return Err(Error::request(format!("--size: {lo}..{hi} must lie within 1..=6")).into());
    }
    Ok((lo as u32, hi as u32))
}

pub(crate) fn parse_size(s: &str) -> Result<(usize, usize), Error> {
    let bad = || Error::request(format!("--size: '{s}' is not N or MIN..MAX"));
    let num = |t: &str| t.trim().parse::<usize>().map_err(|_| bad());
    match s.split_once("..") {
        Some((a, b)) => {
            let (lo, hi) = (num(a)?, num(b.strip_prefix('=').unwrap_or(b))?);
            if lo > hi {
                return Err(Error::request(format!(
                    "--size: {lo}..{hi} is an empty range"
                )));
            }
            Ok((lo, hi))
        }
        None => {
            let n = num(s)?;
            Ok((n, n))
        }
    }
}

/// A time in seconds, `inf` when unreachable.
pub(crate) fn fmt_time(t: f64, sig: usize) -> String {
    if t.is_finite() {
        fmt_sig(t, sig)
    } else {
        "inf".to_string()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Switch {
    On,
    Off,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum OpponentArg {
    /// The run's own criminal (learned or scripted, as it trained)
    Own,
    /// The co-trained (learned) criminal of the run
    #[value(alias = "trained")]
    Learned,
    /// The simulator's scripted criminal
    Scripted,
}

/// The criminal an `--opponent` names for the run `p` (in directory `dir`).
pub(crate) fn opponent_mode(
    o: OpponentArg,
    p: &crate::rl::Policies,
    dir: &Path,
) -> anyhow::Result<crate::rl::CriminalMode> {
    use crate::rl::CriminalMode;
    Ok(match o {
        OpponentArg::Own => p.config.run.criminal,
        OpponentArg::Scripted => CriminalMode::Scripted,
        OpponentArg::Learned if p.has_learned_criminal() => CriminalMode::Learned,
        OpponentArg::Learned => {
            return Err(Error::request(format!(
                "--opponent learned: {} trained against the scripted criminal; it has no co-trained one",
                dir.display()
            ))
            .into())
        }
    })
}

/// Degradations and sweeps.
#[derive(Debug, Clone, Args)]
pub(crate) struct WhatIf {
    /// Scale a capability: robot.field=FACTOR or robot.terrain.field=FACTOR, field one of
    /// v_max, accel, obs_radius (husky.obs_radius=0 is a sensor failure); repeatable
    #[arg(long, value_name = "SPEC")]
    pub degrade: Vec<String>,
    /// Sweep one factor, on top of --degrade: robot[.terrain].field=A..B:N (N steps);
    /// writes one CSV row per step and area
    #[arg(long, value_name = "SPEC")]
    pub sweep: Option<String>,
    /// With --sweep: also draw f_p against the factor as an SVG file
    #[arg(long, value_name = "FILE.svg", requires = "sweep")]
    pub plot: Option<PathBuf>,
}

/// The database with the degradations applied.
pub(crate) fn degraded(db: &Database, specs: &[Degradation]) -> anyhow::Result<Database> {
    let mut d = db.clone();
    for s in specs {
        s.apply(&mut d)?;
    }
    Ok(d)
}

/// The `--degrade` and `--sweep` specs, at least one given.
pub(crate) fn parse_all(
    w: &WhatIf,
    db: &Database,
) -> anyhow::Result<(Vec<Degradation>, Option<Sweep>)> {
    let specs = w
        .degrade
        .iter()
        .map(|s| Degradation::parse(s, db))
        .collect::<Result<Vec<_>, _>>()?;
    for (k, d) in specs.iter().enumerate() {
        let same =
            |e: &&Degradation| (e.robot, e.terrain, e.field) == (d.robot, d.terrain, d.field);
        if let Some(j) = specs[..k].iter().position(|e| same(&e)) {
            return Err(Error::request(format!(
                "--degrade: '{}' and '{}' scale the same field; give it once",
                w.degrade[j], w.degrade[k]
            ))
            .into());
        }
    }
    let sweep = w
        .sweep
        .as_deref()
        .map(|s| Sweep::parse(s, db))
        .transpose()?;
    if specs.is_empty() && sweep.is_none() {
        return Err(Error::request("whatif: give at least one --degrade or a --sweep").into());
    }
    Ok((specs, sweep))
}

/// The degradations as printed (`none` without any).
pub(crate) fn whatif_label(specs: &[String]) -> String {
    if specs.is_empty() {
        "none".into()
    } else {
        specs.join(", ")
    }
}

/// Write a sweep's line chart to `path` (SVG).
pub(crate) fn write_plot(
    path: &std::path::Path,
    panels: &[Panel],
    x_label: &str,
) -> anyhow::Result<()> {
    let svg = line_chart_svg(panels, x_label, "f_p")
        .map_err(|e| Error::request(format!("--plot: {e}")))?;
    write_output(Some(path), &svg)
}

pub(crate) use crate::proficiency::{ModelChoice, ModelKind};

/// Load the calibrated table or the fitted parameters `model` asks for (from `table`,
/// else the data directory's file), checking a calibrated table covers sizes
/// `min_size..=max_size`.
pub(crate) fn load_model(
    model: ModelKind,
    table: Option<&Path>,
    data: &crate::db::DataDir,
    db: &crate::db::Database,
    min_size: usize,
    max_size: usize,
) -> anyhow::Result<ModelChoice> {
    Ok(ModelChoice::load(
        model, table, data, db, min_size, max_size,
    )?)
}

// Progress of long commands on stderr, one helper for all: a bar on a terminal, else,
// once the job has run 2 s, a line every tenth of the work (so logs of batch jobs show
// where a long run stands, and short jobs stay quiet).

/// Counts finished items of one job.
pub(crate) struct Progress {
    label: &'static str,
    unit: &'static str,
    total: u64,
    done: std::sync::Mutex<u64>,
    bar: Option<indicatif::ProgressBar>,
    start: std::time::Instant,
    quiet_s: f64,
}

/// How long a job runs before its lines start, off a terminal, unless the environment
/// variable `MIXRL_PROGRESS_AFTER_S` says otherwise.
const QUIET_S: f64 = 2.0;

impl Progress {
    /// `total` items of `unit` for the command `label`: a bar when stderr is a terminal.
    pub(crate) fn new(label: &'static str, total: u64, unit: &'static str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "{{bar:40}} {{pos}}/{{len}} {unit} {{per_sec}} eta {{eta}} {{msg}}"
                ))
                .expect("valid template"),
            );
            b
        });
        Self {
            label,
            unit,
            total,
            done: std::sync::Mutex::new(0),
            bar,
            start: std::time::Instant::now(),
            quiet_s: std::env::var("MIXRL_PROGRESS_AFTER_S")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .unwrap_or(QUIET_S),
        }
    }

    /// A job whose progress is its milestone lines (`reproduce`'s runs, `sweep run`'s
    /// entries, each minutes long): no bar and no count, every line shown.
    pub(crate) fn milestones(label: &'static str) -> Self {
        Self {
            label,
            unit: "",
            total: 0,
            done: std::sync::Mutex::new(0),
            bar: None,
            start: std::time::Instant::now(),
            quiet_s: 0.0,
        }
    }

    /// A line always shown (above the bar on a terminal), from any thread.
    pub(crate) fn say(&self, msg: &str) {
        let _order = self.done.lock().unwrap_or_else(|e| e.into_inner());
        match &self.bar {
            Some(b) => b.println(msg),
            None => eprintln!("{msg}"),
        }
    }

    /// One more item done (from any thread).
    pub(crate) fn inc(&self) {
        // Counted and printed under one lock, so the lines come in order.
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        *done += 1;
        let k = *done;
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let every = (self.total / 10).max(1);
                let mark = k.is_multiple_of(every) || k == self.total;
                if mark && self.long() {
                    eprintln!("{}: {k}/{} {}", self.label, self.total, self.unit);
                }
            }
        }
    }

    /// A note on what the job is doing now (the bar's message, or a line).
    pub(crate) fn note(&self, msg: &str) {
        match &self.bar {
            Some(b) => b.set_message(msg.to_string()),
            None if self.long() => eprintln!("{}: {msg}", self.label),
            None => {}
        }
    }

    /// A note for the bar only (nothing off a terminal, where the tenths suffice).
    pub(crate) fn bar_note(&self, msg: impl FnOnce() -> String) {
        if let Some(b) = &self.bar {
            b.set_message(msg());
        }
    }

    fn long(&self) -> bool {
        self.start.elapsed().as_secs_f64() >= self.quiet_s
    }

    /// Remove the bar.
    pub(crate) fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmt_sig_keeps_at_least_the_requested_digits() {
        assert_eq!(fmt_sig(0.5512345678901234, 15), "0.551234567890123");
        assert_eq!(fmt_sig(1.0, 15), "1.00000000000000");
        assert_eq!(fmt_sig(0.000123456789012345, 12), "0.000123456789012");
        assert_eq!(fmt_sig(1.5e-7, 12), "1.50000000000e-7");
        assert_eq!(fmt_sig(0.0, 12), "0");
        let x = 0.123_456_789_012_345_68;
        let back: f64 = fmt_sig(x, 15).parse().unwrap();
        assert!((back - x).abs() < 1e-15);
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        std::fs::write(&p, "old").unwrap();
        write_output(Some(&p), "new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
