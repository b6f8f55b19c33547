//! The paper's experiment end to end: a preset's conditions × seeds trained (resuming
//! unfinished runs, skipping finished ones), evaluated against both criminals, and the
//! tables and figures written; and the report over any set of runs.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;

use super::runs::{config_for_dir, evaluate_run, train_run, RunRequest, RunResult};
use crate::analysis::robust::Bootstrap;
use crate::analysis::{
    csv_num, curves, curves_csv, curves_png, curves_svg, engagement_by_type, fmt_sig, map_png,
    map_svg, mean_ci, merged_episodes_csv, robust_files, robust_text, share_ci, table, MeanCi,
    Metric, RunData, SeedValues,
};
use crate::db::{write_atomic, write_atomic_all};
use crate::error::{DataError, Error, Result};
use crate::rl::{
    checkpoint_every_for, conditions, eval_episode, eval_seed, Condition, Policies, Preset,
    RunConfig, REPRODUCE_CHECKPOINTS,
};

/// The paper's reported figures (Mix-RL paper, 20,000 episodes, 5 runs): success rate
/// and mean training episode reward, by condition.
pub const PAPER: [(&str, &str, &str); 2] =
    [("mixrl", "89.60%", "71.29"), ("maddpg", "55.20%", "-16.33")];

/// The training config of `--quick`: small networks and batches, frequent updates.
pub const QUICK_CONFIG: &str = "# mixrl reproduce --quick: a first look, not the paper's settings\n[maddpg]\nbatch_size = 256\nwarmup = 2048\nupdate_every = 20\nhidden = 32\nbuffer_size = 100000\n";

/// The quick look's config under the matd3 preset: [`QUICK_CONFIG`] with the curriculum
/// shrunk to the 300-episode budget (demonstrations, the scripted-criminal phase and the
/// noise schedule at a tenth and a fiftieth of the preset's).
pub const QUICK_MATD3_CONFIG: &str = "# mixrl reproduce --quick --preset matd3: a first look, not the preset's settings\n[maddpg]\nbatch_size = 256\nwarmup = 2048\nupdate_every = 20\nhidden = 32\nbuffer_size = 100000\n[learn]\ndemo_episodes = 100\nscripted_criminal_episodes = 200\nnoise_decay_episodes = 100\n";
/// `reproduce --quick --preset mappo|tuned`'s config: small networks, 16 worlds an iteration,
/// 100 demonstration episodes (the preset's 1,000 would be the whole 300-episode budget)
/// and a short scripted-criminal phase.
pub const QUICK_MAPPO_CONFIG: &str = "# mixrl reproduce --quick --preset mappo: a first look, not the preset's settings\n[maddpg]\nhidden = 32\n[learn]\ndemo_episodes = 100\nscripted_criminal_episodes = 200\n[ppo]\nworlds = 16\n";

/// The options of `mixrl reproduce`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceRequest {
    /// The quick look: 2 seeds × 300 episodes, small networks, 100 evaluation episodes.
    pub quick: bool,
    /// Seeds per condition (`None`: 5, or 2 with `quick`).
    pub seeds: Option<u64>,
    /// Training episodes per run (`None`: 20,000, or 300 with `quick`).
    pub episodes: Option<u64>,
    /// Evaluation episodes per run (`None`: 500, or 100 with `quick`).
    pub eval_episodes: Option<u64>,
    /// Maps, each a single-area task (one map: its files straight in `out`; several:
    /// each map's in `out/MAP/` and the pooled tables in `out`).
    pub maps: Vec<String>,
    /// Fleet (all of it is the police team).
    pub fleet: String,
    /// Training config for every run.
    pub config: Option<PathBuf>,
    /// Preset of every run.
    pub preset: Preset,
    /// Only these of the preset's conditions (empty: all).
    pub conditions: Vec<String>,
    /// Output directory.
    pub out: PathBuf,
    /// Data directory.
    pub data_dir: Option<PathBuf>,
    /// Also write the charts and the map as PNG.
    pub png: bool,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// The preset's conditions named in `names` (all when empty).
pub fn select_conditions(preset: Preset, names: &[String]) -> Result<Vec<&'static Condition>> {
    let all = conditions(preset);
    if let Some((_, c)) = names
        .iter()
        .enumerate()
        .find(|(i, c)| names[..*i].contains(c))
    {
        return Err(Error::request(format!(
            "--conditions: '{c}' is listed twice"
        )));
    }
    if let Some(bad) = names.iter().find(|c| !all.iter().any(|x| x.name == *c)) {
        let known: Vec<&str> = all.iter().map(|c| c.name).collect();
        return Err(Error::request(format!(
            "--conditions: '{bad}' is not a condition of the {} preset ({})",
            preset.name(),
            known.join(", ")
        )));
    }
    Ok(all
        .iter()
        .filter(|c| names.is_empty() || names.iter().any(|x| x == c.name))
        .collect())
}

/// One planned run.
struct Planned {
    name: &'static str,
    seed: u64,
    /// Index of its map in the request's.
    site: usize,
    /// Its name in progress lines and `timing.csv` (`mixrl-s1`).
    label: String,
    dir: PathBuf,
    config: Option<RunConfig>,
}

/// One map of a request and the directory its files go to.
struct Site {
    map: String,
    out: PathBuf,
}

/// The request's maps, each with its output directory; an empty or repeated list refused.
fn sites(r: &ReproduceRequest) -> Result<Vec<Site>> {
    if r.maps.is_empty() {
        return Err(Error::request("--maps: name at least one map"));
    }
    for (i, m) in r.maps.iter().enumerate() {
        if r.maps[..i].contains(m) {
            return Err(Error::request(format!("--maps: '{m}' is listed twice")));
        }
        let plain = !m.is_empty() && m.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if r.maps.len() > 1 && !plain {
            return Err(Error::request(format!(
                "--maps: '{m}' is not a bundled map's name; with several maps each gets a directory named after it (a path works alone, or as --map)"
            )));
        }
    }
    Ok(r.maps
        .iter()
        .map(|m| Site {
            map: m.clone(),
            out: if r.maps.len() == 1 {
                r.out.clone()
            } else {
                r.out.join(m)
            },
        })
        .collect())
}

/// The run counts of a request: seeds per condition, training and evaluation episodes
/// per run.
#[derive(Debug, Clone, Copy)]
struct Counts {
    seeds: u64,
    episodes: u64,
    eval_n: u64,
}

/// What training the plan left: each run's name, episodes trained by this invocation
/// and wall seconds, and the wall time of the whole training.
struct Trained {
    timings: Vec<(String, u64, f64)>,
    wall: f64,
    /// Runs trained together in `wall` (every map's).
    together: usize,
}

/// Run the experiment on `workers` (runs in parallel, every map's at once; the updates
/// of a run share the pool) and write, per map, `results.csv`, `summary.csv`,
/// `summary.txt`, `timing.csv` and the report files, and with several maps the pooled
/// tables (`super::maps`). `progress` gets one line at a time. Returns the summary text
/// (as the top `summary.txt` holds it).
pub fn reproduce(
    r: &ReproduceRequest,
    workers: &rayon::ThreadPool,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<String> {
    crate::error::refuse_linked_dir("--out", &r.out)?;
    let counts = checked_counts(r)?;
    let conditions = select_conditions(r.preset, &r.conditions)?;
    let sites = sites(r)?;
    let fresh = std::fs::symlink_metadata(&r.out).is_err();
    let planned = plan_all(r, &sites, &conditions, counts, progress);
    if planned.is_err() && fresh {
        // Refused while planning (an unknown map, a bad fleet or training file): the
        // directory this call made goes with it, so nothing is left behind.
        let _ = std::fs::remove_dir_all(&r.out);
    }
    let plan = planned?;
    progress(&format!(
        "reproduce: {} runs ({} maps × {} conditions × {} seeds × {} episodes) into {}",
        plan.len(),
        sites.len(),
        conditions.len(),
        counts.seeds,
        counts.episodes,
        r.out.display()
    ));
    let trained = train_planned(&plan, counts.episodes, workers, progress)?;
    let mut texts = Vec::new();
    let mut per_map = Vec::new();
    for (k, site) in sites.iter().enumerate() {
        let mine: Vec<&Planned> = plan.iter().filter(|p| p.site == k).collect();
        let (rows, runs) = evaluate_planned(&mine, counts.eval_n, workers)?;
        let own = trained.of_site(&mine);
        let (files, text) = render_outputs(r, site, &conditions, counts, &rows, &runs, own)?;
        write_files(&site.out, files)?;
        texts.push(text);
        per_map.push((site.map.clone(), rows));
    }
    if sites.len() == 1 {
        return Ok(texts.remove(0));
    }
    let (files, text) = super::maps::pooled_files(&r.out, &conditions, &per_map, &texts);
    write_files(&r.out, files)?;
    Ok(text)
}

impl Trained {
    /// The timings of the runs in `mine` (named as their directories), with the wall
    /// time of the whole training.
    fn of_site(&self, mine: &[&Planned]) -> Trained {
        let short = |t: &(String, u64, f64)| {
            let p = mine.iter().find(|p| p.label == t.0)?;
            Some((format!("{}-s{}", p.name, p.seed), t.1, t.2))
        };
        Trained {
            timings: self.timings.iter().filter_map(short).collect(),
            wall: self.wall,
            together: self.together,
        }
    }
}

/// The request's counts with their defaults, each checked against its limit.
fn checked_counts(r: &ReproduceRequest) -> Result<Counts> {
    let seeds = r.seeds.unwrap_or(if r.quick { 2 } else { 5 });
    let episodes = r.episodes.unwrap_or(if r.quick { 300 } else { 20_000 });
    let eval_n = r.eval_episodes.unwrap_or(if r.quick { 100 } else { 500 });
    crate::limits::count("--seeds", seeds, crate::limits::MAX_SEEDS)?;
    crate::limits::count("--episodes", episodes, crate::limits::MAX_TOML_INT)?;
    crate::limits::eval_episodes("--eval-episodes", eval_n)?;
    Ok(Counts {
        seeds,
        episodes,
        eval_n,
    })
}

/// The training config file of every run: the request's, else (with `--quick`) the
/// preset's quick config written to `quick.toml`, else none.
fn training_config(r: &ReproduceRequest) -> Result<Option<PathBuf>> {
    Ok(match (&r.config, r.quick) {
        (Some(p), _) => Some(p.clone()),
        (None, true) => {
            let p = r.out.join("quick.toml");
            let text = match r.preset {
                Preset::Paper => QUICK_CONFIG,
                Preset::Matd3 => QUICK_MATD3_CONFIG,
                Preset::Tuned | Preset::Mappo => QUICK_MAPPO_CONFIG,
            };
            write_atomic(&p, text.as_bytes())?;
            Some(p)
        }
        (None, false) => None,
    })
}

/// Every condition × seed run, with the config of each run not yet created (built
/// first, so a bad request fails before any training).
fn plan_runs(
    r: &ReproduceRequest,
    (k, site): (usize, &Site),
    conditions: &[&'static Condition],
    counts: Counts,
    config: Option<&Path>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<Planned>> {
    let episodes = counts.episodes;
    let mut plan = Vec::new();
    for &c in conditions {
        for seed in 1..=counts.seeds {
            let dir = site.out.join("runs").join(format!("{}-s{seed}", c.name));
            // Build every config first, so a bad request fails before any training.
            let run = RunRequest {
                data_dir: r.data_dir.clone(),
                config: config.map(Path::to_path_buf),
                preset: r.preset,
                checkpoint_every: checkpoint_every_for(episodes, REPRODUCE_CHECKPOINTS),
                ..RunRequest::for_condition(c, &site.map, &r.fleet, seed, episodes)
            };
            let config = config_for_dir(&dir, &run, progress)?;
            let label = if r.maps.len() == 1 {
                format!("{}-s{seed}", c.name)
            } else {
                format!("{}/{}-s{seed}", site.map, c.name)
            };
            plan.push(Planned {
                name: c.name,
                seed,
                site: k,
                label,
                dir,
                config,
            });
        }
    }
    Ok(plan)
}

/// Train (or resume, or skip) every planned run on `workers`, reporting progress; the
/// first failed run's error, in plan order, if any failed.
fn train_planned(
    plan: &[Planned],
    episodes: u64,
    workers: &rayon::ThreadPool,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Trained> {
    let total = plan.len();
    let t0 = std::time::Instant::now();
    let finished = Mutex::new(0usize);
    let timings = Mutex::new(Vec::new());
    let results: Vec<Result<()>> = workers.install(|| {
        plan.par_iter()
            .map(|p| -> Result<()> {
                let t = std::time::Instant::now();
                let every = (episodes / 5).max(1);
                let label = &p.label;
                let trained = train_run(&p.dir, p.config.clone(), &mut |rec| {
                    let done = rec.index + 1;
                    if done.is_multiple_of(every) && done < episodes {
                        progress(&format!("reproduce: {label}: {done}/{episodes} episodes"));
                    }
                })?;
                let secs = t.elapsed().as_secs_f64();
                let mut f = finished.lock().expect("no panic holds it");
                *f += 1;
                progress(&format!(
                    "reproduce: {label} done ({trained} episodes this session, {secs:.1} s) [{}/{total}]",
                    *f
                ));
                timings
                    .lock()
                    .expect("no panic holds it")
                    .push((label.clone(), trained, secs));
                Ok(())
            })
            .collect()
    });
    for x in results {
        x?;
    }
    let wall = t0.elapsed().as_secs_f64();
    Ok(Trained {
        timings: timings.into_inner().expect("no panic holds it"),
        wall,
        together: total,
    })
}

/// Evaluate every planned run and read its training episodes.
fn evaluate_planned(
    plan: &[&Planned],
    eval_n: u64,
    workers: &rayon::ThreadPool,
) -> Result<(Vec<RunResult>, Vec<RunData>)> {
    let mut rows = Vec::new();
    let mut runs: Vec<RunData> = Vec::new();
    for p in plan {
        let (row, data) = workers.install(|| evaluate_run(&p.dir, p.name, eval_n, p.seed))?;
        rows.push(row);
        runs.push(data);
    }
    Ok((rows, runs))
}

/// Files rendered, to be written as one step: each path and its bytes.
type Rendered = Vec<(PathBuf, Vec<u8>)>;

/// Every table and figure of the experiment, rendered (written as one step by the
/// caller), and the summary text.
fn render_outputs(
    r: &ReproduceRequest,
    site: &Site,
    conditions: &[&'static Condition],
    counts: Counts,
    rows: &[RunResult],
    runs: &[RunData],
    trained: Trained,
) -> Result<(Rendered, String)> {
    let episodes = counts.episodes;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![(
        site.out.join("results.csv"),
        results_csv(rows, episodes, counts.eval_n).into_bytes(),
    )];
    let (summary, text_rows) = summary_tables(conditions, rows);
    files.push((site.out.join("summary.csv"), summary.into_bytes()));
    let names: Vec<&str> = conditions.iter().map(|c| c.name).collect();
    let metrics = seed_metrics(&names, rows);
    let boot = Bootstrap::default();
    for (name, bytes) in robust_files(&metrics, &boot, r.png, "")? {
        files.push((site.out.join(name), bytes));
    }
    let mut text = summary_table_text(r, &site.map, conditions.len(), counts, &text_rows);
    text.push_str(&wall_time_line(&trained, rows.len(), episodes));
    text.push_str(&robust_text(&metrics, &boot));
    files.push((site.out.join("summary.txt"), text.clone().into_bytes()));
    let timing = timing_csv(&site.out, trained.timings);
    files.push((site.out.join("timing.csv"), timing.into_bytes()));
    files.extend(report_files(
        runs,
        &site.out,
        (episodes / 20).max(1),
        &site.map,
        r.png,
    )?);
    Ok((files, text))
}

/// The summary text's heading line and its table, per condition.
fn summary_table_text(
    r: &ReproduceRequest,
    map: &str,
    n_conditions: usize,
    counts: Counts,
    text_rows: &[Vec<String>],
) -> String {
    let Counts {
        seeds,
        episodes,
        eval_n,
    } = counts;
    let mut text = format!(
        "{}: {} conditions × {seeds} seeds × {episodes} episodes ({} preset), {eval_n} evaluation episodes per run against the co-trained criminal and as many against the scripted one; mean and t-based 95% CI over seeds (a rate's cut to [0, 100] %)\n",
        map,
        n_conditions,
        r.preset.name()
    );
    text.push_str(&table(
        &[
            "condition",
            "success (ours)",
            "success (paper)",
            "mean training episode reward (ours)",
            "reward (paper)",
            "training captures (ours)",
            "success vs scripted criminal (ours)",
        ],
        text_rows,
        &[false, true, true, true, true, true, true],
        "  ",
    ));
    text
}

/// The summary text's training wall time line, over the `total` runs of `episodes`
/// episodes each.
fn wall_time_line(trained: &Trained, total: usize, episodes: u64) -> String {
    let train_wall = trained.wall;
    let trained_now: u64 = trained.timings.iter().map(|x| x.1).sum();
    let all = total as u64 * episodes;
    if trained.together > total {
        let n = trained.together;
        format!(
            "  training wall time {train_wall:.1} s for the {n} runs of every map, trained together ({trained_now} of this map's {all} episodes by this invocation; timing.csv per run); the paper's figures are its reported numbers, for reference only\n"
        )
    } else if trained_now == all {
        format!(
            "  training wall time {train_wall:.1} s for {total} runs; the paper's figures are its reported numbers, for reference only\n"
        )
    } else {
        // Resumed or skipped runs: the wall time covers only what this invocation trained.
        format!(
            "  training wall time {train_wall:.1} s for the {trained_now} of {all} episodes trained by this invocation (the rest by earlier ones; timing.csv per run); the paper's figures are its reported numbers, for reference only\n"
        )
    }
}

/// `timing.csv`: this invocation's rows merged into the earlier one in `out`.
fn timing_csv(out: &Path, timings: Vec<(String, u64, f64)>) -> String {
    // A run this invocation found finished keeps the row of the invocation that trained it.
    // Rows of runs this invocation did not train (finished earlier, or of conditions it
    // did not run) keep the row of the invocation that trained them.
    let earlier = crate::error::read_to_string(&out.join("timing.csv")).unwrap_or_default();
    let mut rows: std::collections::BTreeMap<String, String> = earlier
        .lines()
        .skip(1)
        .filter_map(|l| Some((l.split(',').next()?.to_string(), l.to_string())))
        .collect();
    for (run, n, s) in timings {
        if n > 0 || !rows.contains_key(&run) {
            rows.insert(run.clone(), format!("{run},{n},{s:.1}"));
        }
    }
    let mut timing = String::from("run,episodes_this_session,wall_s\n");
    for line in rows.values() {
        timing.push_str(line);
        timing.push('\n');
    }
    timing
}

fn results_csv(rows: &[RunResult], episodes: u64, eval_n: u64) -> String {
    let mut csv = String::from(
        "condition,seed,train_episodes,eval_episodes,eval_success_rate,mean_train_episode_reward,train_success_rate,eval_success_rate_vs_scripted\n",
    );
    for r in rows {
        csv.push_str(&format!(
            "{},{},{episodes},{eval_n},{},{},{},{}\n",
            r.condition,
            r.seed,
            csv_num(r.success),
            csv_num(r.train_reward),
            csv_num(r.train_success),
            csv_num(r.success_vs_scripted)
        ));
    }
    csv
}

/// The per-seed metrics of the robust tables: evaluation success against the
/// co-trained and the scripted criminal, mean training episode reward.
pub fn seed_metrics(conditions: &[&str], rows: &[RunResult]) -> Vec<Metric> {
    let metric = |name: &str, rate: bool, f: fn(&RunResult) -> f64| Metric {
        name: name.to_string(),
        rate,
        conditions: conditions
            .iter()
            .map(|&c| SeedValues {
                condition: c.to_string(),
                values: rows
                    .iter()
                    .filter(|r| r.condition == c)
                    .map(|r| (r.seed, f(r)))
                    .collect(),
            })
            .collect(),
    };
    vec![
        metric("eval_success", true, |r| r.success),
        metric("eval_success_vs_scripted", true, |r| r.success_vs_scripted),
        metric("mean_train_reward", false, |r| r.train_reward),
    ]
}

/// The per-seed training metrics of any set of runs, by condition in order of first
/// appearance: training capture rate (of the runs whose learners have acted: a run still
/// in its demonstrations has none and is left out, and so is a condition or the metric
/// left with no run) and mean training episode reward.
pub fn training_metrics(runs: &[RunData]) -> Vec<Metric> {
    let mut names: Vec<&str> = Vec::new();
    for r in runs {
        if !names.contains(&r.condition.as_str()) {
            names.push(&r.condition);
        }
    }
    let metric = |name: &str, rate: bool, f: fn(&RunData) -> f64| Metric {
        name: name.to_string(),
        rate,
        conditions: names
            .iter()
            .map(|&c| SeedValues {
                condition: c.to_string(),
                values: runs
                    .iter()
                    .filter(|r| r.condition == c)
                    .map(|r| (r.config.run.seed, f(r)))
                    .filter(|(_, v)| !v.is_nan())
                    .collect(),
            })
            .filter(|c| !c.values.is_empty())
            .collect(),
    };
    [
        metric("train_success", true, RunData::train_success_rate),
        metric("mean_train_reward", false, RunData::mean_train_reward),
    ]
    .into_iter()
    .filter(|m| !m.conditions.is_empty())
    .collect()
}

/// The per-seed metrics of a `results.csv` that `reproduce` wrote (today's or an
/// earlier one: `eval_success_rate_vs_scripted` is used when present).
pub fn results_metrics(path: &Path) -> Result<Vec<Metric>> {
    let text = crate::error::read_to_string(path)?;
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let cols = results_columns(path, &mut rdr)?;
    let mut rows: Vec<RunResult> = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| DataError::new(path, Some(line), "", e.to_string()))?;
        let row = results_row(path, line, &rec, &cols)?;
        if rows
            .iter()
            .any(|r| r.condition == row.condition && r.seed == row.seed)
        {
            let what = format!("({}, seed {}) is listed twice", row.condition, row.seed);
            return Err(DataError::new(path, Some(line), "seed", what).into());
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(DataError::new(path, None, "", "no rows").into());
    }
    Ok(metrics_of_results(&rows, cols.vs_scripted.is_some()))
}

/// The columns of a `results.csv` that [`results_metrics`] reads.
struct ResultsColumns {
    condition: usize,
    seed: usize,
    success: usize,
    reward: usize,
    /// Absent in a `results.csv` written before the scripted-criminal evaluation.
    vs_scripted: Option<usize>,
    /// Evaluation episodes per run (absent in a hand-made table).
    eval_episodes: Option<usize>,
    /// Training episodes per run (absent in a hand-made table).
    train_episodes: Option<usize>,
}

/// The columns of the header of `rdr` (the file `path`); an error names the first
/// required one missing.
fn results_columns(path: &Path, rdr: &mut csv::Reader<&[u8]>) -> Result<ResultsColumns> {
    let head = rdr
        .headers()
        .map_err(|e| DataError::new(path, Some(1), "", e.to_string()))?
        .clone();
    let col = |name: &str| head.iter().position(|h| h == name);
    let need = |name: &'static str| {
        col(name).ok_or_else(|| {
            Error::from(DataError::new(
                path,
                Some(1),
                name,
                "missing column (not a results.csv of `mixrl reproduce`?)",
            ))
        })
    };
    let (condition, seed, success, reward) = (
        need("condition")?,
        need("seed")?,
        need("eval_success_rate")?,
        need("mean_train_episode_reward")?,
    );
    Ok(ResultsColumns {
        condition,
        seed,
        success,
        reward,
        vs_scripted: col("eval_success_rate_vs_scripted"),
        eval_episodes: col("eval_episodes"),
        train_episodes: col("train_episodes"),
    })
}

/// One row of a `results.csv` (line `line` of `path`), its numbers checked.
fn results_row(
    path: &Path,
    line: usize,
    rec: &csv::StringRecord,
    cols: &ResultsColumns,
) -> Result<RunResult> {
    let num = |k: usize, field: &'static str, rate: bool| -> Result<f64> {
        let s = rec.get(k).unwrap_or("");
        let v: f64 = s.trim().parse().map_err(|_| {
            DataError::new(path, Some(line), field, format!("'{s}' is not a number"))
        })?;
        let limit = crate::analysis::AXIS_LIMIT;
        if !v.is_finite() || (rate && !(0.0..=1.0).contains(&v)) || v.abs() > limit {
            let range = if rate {
                "[0, 1]".to_string()
            } else {
                format!("±{limit:e}")
            };
            return Err(DataError::new(
                path,
                Some(line),
                field,
                format!(
                    "{} is out of range (finite, within {range})",
                    if v.abs() < 1e15 {
                        format!("{v}")
                    } else {
                        format!("{v:e}")
                    }
                ),
            )
            .into());
        }
        Ok(v)
    };
    let seed: u64 = rec
        .get(cols.seed)
        .unwrap_or("")
        .trim()
        .parse()
        .map_err(|_| DataError::new(path, Some(line), "seed", "not a non-negative integer"))?;
    for (field, k) in [
        ("eval_episodes", cols.eval_episodes),
        ("train_episodes", cols.train_episodes),
    ] {
        let s = k.map(|k| rec.get(k).unwrap_or("").trim());
        if s.is_some_and(|s| !s.parse::<u64>().is_ok_and(|n| n >= 1)) {
            let msg = format!(
                "'{}' is not a whole number ≥ 1 (a run's rates need episodes)",
                s.unwrap_or("")
            );
            return Err(DataError::new(path, Some(line), field, msg).into());
        }
    }
    let condition = rec.get(cols.condition).unwrap_or("");
    if !crate::db::valid_id(condition) {
        let msg = format!(
            "{condition:?} is not a condition name (letters, digits, '_', '-', '.'): the tables write it unquoted"
        );
        return Err(DataError::new(path, Some(line), "condition", msg).into());
    }
    Ok(RunResult {
        condition: condition.to_string(),
        seed,
        train_episodes: 0,
        success: num(cols.success, "eval_success_rate", true)?,
        success_vs_scripted: match cols.vs_scripted {
            Some(k) => num(k, "eval_success_rate_vs_scripted", true)?,
            None => f64::NAN,
        },
        train_reward: num(cols.reward, "mean_train_episode_reward", false)?,
        train_success: f64::NAN,
    })
}

/// The per-seed metrics of `rows`, by condition in order of first appearance; without
/// the scripted-criminal one unless `vs_scripted`.
fn metrics_of_results(rows: &[RunResult], vs_scripted: bool) -> Vec<Metric> {
    let mut names: Vec<String> = Vec::new();
    for r in rows {
        if !names.contains(&r.condition) {
            names.push(r.condition.clone());
        }
    }
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut metrics = seed_metrics(&refs, rows);
    if !vs_scripted {
        metrics.retain(|m| m.name != "eval_success_vs_scripted");
    }
    metrics
}

/// Write the robust tables of `results` (a `reproduce` results.csv) into `out`:
/// `robust.csv`, `improvement.csv`, `robust.txt`, `seeds.svg` and `profile.svg` (and
/// PNGs when `png`), under the default bootstrap. Returns the files written; nothing is
/// written when `results` is bad.
pub fn report_results(results: &Path, out: &Path, png: bool) -> Result<Vec<PathBuf>> {
    let boot = Bootstrap::default();
    let metrics = results_metrics(results)?;
    let mut files = robust_files(&metrics, &boot, png, "")?;
    files.push((
        "robust.txt".into(),
        robust_text(&metrics, &boot).into_bytes(),
    ));
    write_files(
        out,
        files
            .into_iter()
            .map(|(name, body)| (out.join(name), body))
            .collect(),
    )
}

/// `summary.csv` and the rows of the summary table, per condition.
fn summary_tables(conditions: &[&Condition], rows: &[RunResult]) -> (String, Vec<Vec<String>>) {
    let mut summary = String::from(
        "condition,seeds,success_mean,success_t95_low,success_t95_high,reward_mean,reward_t95_low,reward_t95_high,train_success_mean,train_success_t95_low,train_success_t95_high,paper_success,paper_reward,success_vs_scripted_mean,success_vs_scripted_t95_low,success_vs_scripted_t95_high\n",
    );
    let mut table_rows = Vec::new();
    for &c in conditions {
        let mine: Vec<_> = rows.iter().filter(|r| r.condition == c.name).collect();
        // Rates' intervals cut to [0, 1]; a run whose learners never acted has no
        // training rate and is left out of its mean.
        let values = |f: fn(&RunResult) -> f64| -> Vec<f64> {
            mine.iter().map(|r| f(r)).filter(|v| !v.is_nan()).collect()
        };
        let (s, rw, tr, vs) = (
            share_ci(&values(|r| r.success)),
            mean_ci(&values(|r| r.train_reward)),
            share_ci(&values(|r| r.train_success)),
            share_ci(&values(|r| r.success_vs_scripted)),
        );
        let paper = PAPER.iter().find(|p| p.0 == c.name);
        summary.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            c.name,
            s.n,
            csv_num(s.mean),
            csv_num(s.low()),
            csv_num(s.high()),
            csv_num(rw.mean),
            csv_num(rw.low()),
            csv_num(rw.high()),
            csv_num(tr.mean),
            csv_num(tr.low()),
            csv_num(tr.high()),
            paper.map_or("", |p| p.1),
            paper.map_or("", |p| p.2),
            csv_num(vs.mean),
            csv_num(vs.low()),
            csv_num(vs.high())
        ));
        let ci = |m: MeanCi, pct: bool| {
            let k = if pct { 100.0 } else { 1.0 };
            let unit = if pct { "%" } else { "" };
            if m.n == 0 {
                "— (no learner episodes)".to_string()
            } else if m.half_width.is_nan() {
                format!("{}{unit}", fmt_sig(k * m.mean, 4))
            } else {
                format!(
                    "{:.2}{unit} ({:.2}..{:.2})",
                    k * m.mean,
                    k * m.low(),
                    k * m.high()
                )
            }
        };
        table_rows.push(vec![
            c.name.to_string(),
            ci(s, true),
            paper.map_or("—".into(), |p| p.1.to_string()),
            ci(rw, false),
            paper.map_or("—".into(), |p| p.2.to_string()),
            ci(tr, true),
            ci(vs, true),
        ]);
    }
    (summary, table_rows)
}

/// Write `episodes_all.csv`, `curves.csv`, `engagement.csv`, `learning_curves.svg`,
/// `engagement.svg` and `trajectory.svg` (evaluation episode 0 of the first run) to `out`,
/// and the charts and the map as PNG too when `png`. Returns the files written.
pub fn write_report(
    runs: &[RunData],
    out: &Path,
    bin: u64,
    title: &str,
    png: bool,
) -> Result<Vec<PathBuf>> {
    check_report_out(runs, out)?;
    write_files(out, report_files(runs, out, bin, title, png)?)
}

/// A report's `out`: not a link, not inside one of `runs` nor inside their data
/// directories.
fn check_report_out(runs: &[RunData], out: &Path) -> Result<()> {
    crate::error::refuse_linked_dir("--out", out)?;
    // The report's files would land among a run's own (its checkpoints, its CSVs).
    // The nearest ancestor that exists, resolved, with the rest of the path after it.
    let resolved = out.ancestors().find_map(|a| {
        let base = if a.as_os_str().is_empty() {
            Path::new(".")
        } else {
            a
        };
        let rest = out.strip_prefix(a).ok()?;
        base.canonicalize().ok().map(|b| b.join(rest))
    });
    if let Some(o) = resolved {
        for r in runs {
            if r.dir.canonicalize().is_ok_and(|d| o.starts_with(&d)) {
                return Err(Error::request(format!(
                    "--out: {} is inside the run {}; write the report elsewhere",
                    out.display(),
                    r.dir.display()
                )));
            }
            // Nor among the data files the runs read (maps, fleets, capabilities).
            let data = &r.config.run.data_dir;
            if data.canonicalize().is_ok_and(|d| o.starts_with(&d)) {
                return Err(Error::request(format!(
                    "--out: {} is inside the data directory {} of run {}; write the report elsewhere",
                    out.display(),
                    data.display(),
                    r.dir.display()
                )));
            }
        }
    }
    Ok(())
}

/// `mixrl report` of generalist runs: [`super::generalist_report_files`] written to `out`
/// (with the checks of [`write_report`]).
pub fn write_generalist_report(
    runs: &[RunData],
    out: &Path,
    bin: Option<u64>,
) -> Result<Vec<PathBuf>> {
    check_report_out(runs, out)?;
    write_files(out, super::generalist_report_files(runs, out, bin)?)
}

/// `r.out` with its quick config and every site's runs/ made, and every run planned.
fn plan_all(
    r: &ReproduceRequest,
    sites: &[Site],
    conditions: &[&'static Condition],
    counts: Counts,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<Planned>> {
    std::fs::create_dir_all(&r.out).map_err(io(&r.out))?;
    let config = training_config(r)?;
    let mut plan = Vec::new();
    for (k, site) in sites.iter().enumerate() {
        std::fs::create_dir_all(site.out.join("runs")).map_err(io(&site.out))?;
        plan.extend(plan_runs(
            r,
            (k, site),
            conditions,
            counts,
            config.as_deref(),
            progress,
        )?);
    }
    Ok(plan)
}

/// The files of [`write_report`], rendered, not written.
fn report_files(
    runs: &[RunData],
    out: &Path,
    bin: u64,
    title: &str,
    png: bool,
) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let ids: Vec<_> = runs
        .iter()
        .map(|r| (r.dir.as_path(), r.condition.clone(), r.config.run.seed))
        .collect();
    crate::analysis::distinct_runs(&ids)?;
    // Everything is rendered first and written as one step (write_atomic_all): a bad
    // output file or a failed render leaves the previous report whole.
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut put_bytes = |name: &str, bytes: &[u8]| -> Result<()> {
        files.push((out.join(name), bytes.to_vec()));
        Ok(())
    };
    put_bytes("episodes_all.csv", merged_episodes_csv(runs).as_bytes())?;
    let training = training_metrics(runs);
    let boot = Bootstrap::default();
    for (name, bytes) in robust_files(&training, &boot, png, "training_")? {
        put_bytes(&name, &bytes)?;
    }
    let pts = curves(runs, bin);
    put_bytes("curves.csv", curves_csv(&pts).as_bytes())?;
    put_bytes("learning_curves.svg", curves_svg(&pts, title)?.as_bytes())?;
    if png {
        put_bytes("learning_curves.png", &curves_png(&pts, title)?)?;
    }
    let (svg, png_bytes, rows) = engagement_by_type(runs, png)?;
    if let Some(b) = png_bytes {
        put_bytes("engagement.png", &b)?;
    }
    let mut csv = String::from("condition,robot_type,engagement,captures\n");
    for (c, t, s, n) in rows {
        csv.push_str(&format!("{c},{t},{},{n}\n", csv_num(s)));
    }
    put_bytes("engagement.csv", csv.as_bytes())?;
    put_bytes("engagement.svg", svg.as_bytes())?;
    if let Some(first) = runs.first() {
        for (name, bytes) in trajectory_files(first, png)? {
            put_bytes(name, &bytes)?;
        }
    }
    Ok(files)
}

/// `trajectory.svg` (and `trajectory.png` when `png`): evaluation episode 0 of the run
/// `first`, every agent's track on its map.
fn trajectory_files(first: &RunData, png: bool) -> Result<Vec<(&'static str, Vec<u8>)>> {
    let p = Policies::load(&first.dir)?;
    let e = eval_episode(
        &p.built,
        &p.actor,
        p.config.run.criminal,
        p.config.maddpg.action_repeat,
        eval_seed(p.config.run.seed, 0),
        true,
    );
    let traj = e.trajectory.unwrap_or_default();
    let db = &p.built.arena.db;
    let mut agents: Vec<(String, String)> = p
        .config
        .run
        .team
        .iter()
        .zip(&p.config.run.robot_types)
        .map(|(i, t)| (i.clone(), t.clone()))
        .collect();
    agents.push(("criminal".into(), db.robot(db.target()).name.clone()));
    let per: Vec<(String, String, Vec<[f64; 2]>)> = agents
        .into_iter()
        .enumerate()
        .map(|(k, (id, ty))| (id, ty, traj.iter().map(|s| s[k]).collect()))
        .collect();
    let title = format!(
        "{}: {} evaluation episode 0, {:?} after {:.1} s",
        p.built.arena.map.name,
        first.condition,
        e.status,
        f64::from(e.sim_steps) * p.built.arena.config.dt_s
    );
    let mut files = vec![(
        "trajectory.svg",
        map_svg(&p.built.arena.map, db, &per, &title).into_bytes(),
    )];
    if png {
        files.push((
            "trajectory.png",
            map_png(&p.built.arena.map, db, &per, &title)
                .map_err(|e| Error::request(format!("plot: {e}")))?,
        ));
    }
    Ok(files)
}

/// Create `out` and write `files` into it as one step; returns their paths.
fn write_files(out: &Path, files: Vec<(PathBuf, Vec<u8>)>) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let refs: Vec<(&Path, &[u8])> = files
        .iter()
        .map(|(p, b)| (p.as_path(), b.as_slice()))
        .collect();
    write_atomic_all(&refs)?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}
