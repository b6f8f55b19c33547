//! `mixrl calibrate` (scripted capture rates on uniform arenas, the calibrated model's
//! table) and `mixrl validate-model` (analytic f_p beside simulated success on a map).

#![forbid(unsafe_code)]

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use clap::Args;

use super::common::parse_size;
use super::common::{
    csv_text, fmt_sig, load_model, pool, table, write_output, CommonArgs, Format, ModelKind,
};
use super::Outcome;
use crate::db::Database;
use crate::error::Error;
use crate::experiment::{validate_model, validation_stats, ValidationRow, ValidationStats};
use crate::proficiency::{
    all_compositions, composition_label, wilson, AreaProfile, CalibratedTable, Scorer,
};
use crate::sim::PoliceScript;
use crate::sim::{calibrate, Arena, SimConfig};

/// Arguments of `mixrl calibrate`.
#[derive(Debug, Args)]
pub(crate) struct CalibrateArgs {
    /// Episodes per terrain and composition (1,100 gives a 95% interval of at most ±3%)
    #[arg(long, default_value_t = 1100)]
    episodes: u64,
    /// Team sizes to calibrate, N or MIN..MAX (2..4: the bundled table's)
    #[arg(
        long = "size",
        alias = "sizes",
        default_value = "2..4",
        value_name = "N|MIN..MAX"
    )]
    sizes: String,
    /// Scripted police: `intercept` (the bundled table's) or `chase`
    #[arg(long, value_enum, default_value = "intercept")]
    police: PoliceScript,
    /// Calibration arena: `spread` (four sites, entries at every distance; the bundled table's) or `centre` (one site in the centre)
    #[arg(long, value_enum, default_value = "spread")]
    arena: ArenaArg,
    /// Run seed
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Where to write the table [default: DATA_DIR/capabilities/proficiency_table.csv, only with --replace if it exists]
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Replace the data directory's table when --out is not given
    #[arg(long)]
    replace: bool,
    #[command(flatten)]
    common: CommonArgs,
}

fn sim_config(s: &crate::db::Scenario) -> SimConfig {
    SimConfig {
        capture_radius_m: s.capture.radius_m,
        quorum: s.model.quorum,
        ..SimConfig::default()
    }
}

fn sizes(spec: &str) -> anyhow::Result<(u32, u32)> {
    let (lo, hi) = parse_size(spec)?;
    if lo == 0 || hi > 6 {
        return Err(Error::request(format!("--size: {lo}..{hi} must lie within 1..=6")).into());
    }
    Ok((lo as u32, hi as u32))
}

pub(crate) fn run_calibrate(a: CalibrateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let (lo, hi) = sizes(&a.sizes)?;
    let comps = all_compositions(&db, lo, hi)?;
    let cells = db
        .terrain_ids()
        .filter(|&t| db.capability(db.target(), t).v_max > 0.0)
        .count()
        * comps.len();
    let out = super::common::data_file_output(
        "calibrate",
        a.out.as_deref(),
        data.root()
            .join("capabilities")
            .join("proficiency_table.csv"),
        a.replace,
    )?;
    let done = AtomicU64::new(0);
    let tty = std::io::stderr().is_terminal();
    let bar = tty.then(|| {
        let b = indicatif::ProgressBar::new(cells as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} (terrain, composition) {msg} eta {eta}",
            )
            .expect("valid template"),
        );
        b
    });
    let on_done = |r: &crate::sim::CalibrationRow| {
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        let msg = format!(
            "{} {}: {}/{}",
            db.terrain(r.terrain).name,
            composition_label(&db, &r.composition),
            r.captures,
            r.episodes
        );
        match &bar {
            Some(b) => {
                b.set_message(msg);
                b.inc(1);
            }
            None => eprintln!("calibrate: {k}/{cells} {msg}"),
        }
    };
    let rows = pool(a.threads)?.install(|| {
        calibrate(
            &db,
            &sim_config(&scenario),
            &crate::sim::CalibrationPlan {
                compositions: &comps,
                episodes: a.episodes,
                seed: a.seed,
                police: a.police,
                design: match a.arena {
                    ArenaArg::Centre => crate::sim::ArenaDesign::Centre,
                    ArenaArg::Spread => crate::sim::ArenaDesign::Spread,
                },
            },
            &on_done,
        )
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let mut tab = CalibratedTable::default();
    for r in &rows {
        tab.insert(r.terrain, &r.composition, r.episodes, r.captures);
    }
    write_output(Some(&out), &tab.to_csv(&db))?;
    eprintln!("calibrate: wrote {} rows to {}", rows.len(), out.display());
    Ok(Outcome::Found)
}

/// `calibrate --arena`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum ArenaArg {
    /// One site in the centre, the criminal from the four corners
    Centre,
    /// Four sites, the police from the middle, 24 entries at every distance from a site
    Spread,
}

/// Arguments of `mixrl validate-model`.
#[derive(Debug, Args)]
pub(crate) struct ValidateArgs {
    /// Map: a bundled name or a path
    #[arg(long, default_value = "risman_plaza")]
    map: String,
    /// Task area whose f_p is compared [default: the map's first area]
    #[arg(long, conflicts_with = "all_maps")]
    area: Option<String>,
    /// Every bundled map and every one of its areas, one after the other (instead of --map)
    #[arg(long)]
    all_maps: bool,
    /// Scripted police: `chase` or `intercept`
    #[arg(long, value_enum, default_value = "chase")]
    police: PoliceScript,
    /// Bootstrap resamples over episodes for the intervals of rho, tau and top-1
    #[arg(long, default_value_t = 1000)]
    resamples: usize,
    /// Proficiency model whose f_p is compared: v1, calibrated or fitted (as `teams --model`)
    #[arg(long, value_enum, default_value = "v1")]
    model: ModelKind,
    /// Calibrated table, or with --model fitted the parameter file [default: the data directory's]
    #[arg(long, value_name = "PATH")]
    table: Option<PathBuf>,
    /// Also write one CSV row of statistics per area here (rho, tau, top-1, intervals)
    #[arg(long, value_name = "FILE.csv")]
    summary: Option<PathBuf>,
    /// Episodes per composition
    #[arg(long, default_value_t = 200)]
    episodes: u64,
    /// Team sizes, N or MIN..MAX
    #[arg(
        long = "size",
        alias = "sizes",
        default_value = "2..3",
        value_name = "N|MIN..MAX"
    )]
    sizes: String,
    /// Run seed
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

/// The maps and areas a `validate-model` runs: `--map`'s first area or `--area`, or with
/// `--all-maps` every area of every bundled map.
fn validation_jobs(
    a: &ValidateArgs,
    data: &crate::db::DataDir,
    db: &Database,
) -> anyhow::Result<Vec<(crate::db::Map, Vec<usize>)>> {
    let maps = if a.all_maps {
        data.bundled("maps", "toml")
    } else {
        vec![a.map.clone()]
    };
    let mut jobs = Vec::new();
    for m in &maps {
        let map = data.map(m, db)?;
        let areas: Vec<usize> = match (&a.area, a.all_maps) {
            (Some(n), _) => vec![map.area_index(n, "--area")?],
            (None, true) => (0..map.areas.len()).collect(),
            (None, false) => vec![0],
        };
        jobs.push((map, areas));
    }
    Ok(jobs)
}

pub(crate) fn run_validate(a: ValidateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.summary.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    if !(1..=100_000).contains(&a.resamples) {
        return Err(Error::request(format!(
            "--resamples: {} is outside 1..=100000",
            a.resamples
        ))
        .into());
    }
    let (lo, hi) = sizes(&a.sizes)?;
    let jobs = validation_jobs(&a, &data, &db)?;
    let comps = all_compositions(&db, lo, hi)?;
    let model = load_model(
        a.model,
        a.table.as_deref(),
        &data,
        &db,
        lo as usize,
        hi as usize,
    )?;
    let workers = pool(a.threads)?;
    let (mut text, mut csv_rows, mut summary) = (String::new(), Vec::new(), Vec::new());
    let n_areas = jobs.iter().map(|j| j.1.len() as u64).sum();
    let progress = super::common::Progress::new("validate-model", n_areas, "areas");
    for (map, areas) in jobs {
        let map_name = map.name.clone();
        let arena = Arena::new(db.clone(), map.clone(), sim_config(&scenario));
        // The episodes run on the whole map, so its areas share them: run them once and
        // score each area's f_p on the same captures.
        let mut captures: Option<Vec<u64>> = None;
        for ai in areas {
            let area = &map.areas[ai];
            let scorer = model.apply(Scorer::new(
                &db,
                AreaProfile::new(&map, area, &db),
                scenario.model.quorum,
            ));
            progress.note(&format!("{map_name} / {}", area.name));
            let (rows, rho) = match &captures {
                None => workers.install(|| {
                    validate_model(&arena, &scorer, &comps, a.episodes, a.seed, a.police)
                }),
                Some(k) => crate::experiment::rescore(&scorer, &comps, k, a.episodes),
            };
            captures.get_or_insert_with(|| rows.iter().map(|r| r.captures).collect());
            let stats = validation_stats(&rows, a.episodes, a.resamples, a.seed);
            match a.format {
                Format::Csv => {
                    csv_rows.extend(validate_csv_rows(&a, &db, &map_name, &area.name, &rows))
                }
                Format::Table => text.push_str(&validate_table(
                    &a, &db, &map_name, &area.name, &rows, rho, &stats,
                )),
            }
            summary.push(summary_row(&a, &db, &map_name, &area.name, &rows, &stats));
            progress.inc();
        }
    }
    progress.finish();
    if a.format == Format::Csv {
        text = csv_text(&VALIDATE_HEADER, &csv_rows)?;
    }
    if let Some(p) = &a.summary {
        write_output(Some(p), &csv_text(&SUMMARY_HEADER, &summary)?)?;
    }
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}

const VALIDATE_HEADER: [&str; 10] = [
    "map",
    "area",
    "composition",
    "size",
    "f_p",
    "episodes",
    "captures",
    "success_rate",
    "ci95_low",
    "ci95_high",
];

const SUMMARY_HEADER: [&str; 17] = [
    "map",
    "area",
    "police",
    "compositions",
    "episodes",
    "rho",
    "rho_low",
    "rho_high",
    "tau_b",
    "tau_low",
    "tau_high",
    "top1",
    "top1_share",
    "model_best",
    "model_best_success",
    "sim_best",
    "sim_best_success",
];

/// The per-area statistics row of `--summary`.
fn summary_row(
    a: &ValidateArgs,
    db: &Database,
    map_name: &str,
    area: &str,
    rows: &[ValidationRow],
    st: &ValidationStats,
) -> Vec<String> {
    let rate = |r: &ValidationRow| r.captures as f64 / a.episodes as f64;
    let (best_f, best_s) = crate::experiment::best_compositions(rows);
    let g = |x: f64| fmt_sig(x, 6);
    let label = |r: Option<&ValidationRow>| {
        r.map_or(String::new(), |r| composition_label(db, &r.composition))
    };
    vec![
        map_name.to_string(),
        area.to_string(),
        a.police.name().to_string(),
        rows.len().to_string(),
        a.episodes.to_string(),
        g(st.rho.value),
        g(st.rho.low),
        g(st.rho.high),
        g(st.tau.value),
        g(st.tau.low),
        g(st.tau.high),
        g(st.top1.value),
        g(st.top1_share),
        label(best_f),
        best_f.map_or(String::new(), |r| g(rate(r))),
        label(best_s),
        best_s.map_or(String::new(), |r| g(rate(r))),
    ]
}

fn validate_csv_rows(
    a: &ValidateArgs,
    db: &Database,
    map_name: &str,
    area: &str,
    rows: &[ValidationRow],
) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| {
            let (c, f, k) = (&r.composition, &r.f_p, &r.captures);
            let (l, h) = wilson(*k, a.episodes);
            vec![
                map_name.to_string(),
                area.to_string(),
                composition_label(db, c),
                c.size().to_string(),
                fmt_sig(*f, 15),
                a.episodes.to_string(),
                k.to_string(),
                fmt_sig(*k as f64 / a.episodes as f64, 6),
                fmt_sig(l, 6),
                fmt_sig(h, 6),
            ]
        })
        .collect()
}

fn validate_table(
    a: &ValidateArgs,
    db: &Database,
    map_name: &str,
    area: &str,
    rows: &[ValidationRow],
    rho: f64,
    st: &ValidationStats,
) -> String {
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&x, &y| rows[y].f_p.total_cmp(&rows[x].f_p));
    let body: Vec<Vec<String>> = order
        .iter()
        .map(|&i| {
            let (c, f, k) = (&rows[i].composition, &rows[i].f_p, &rows[i].captures);
            let (l, h) = wilson(*k, a.episodes);
            vec![
                composition_label(db, c),
                format!("{f:.4}"),
                format!("{:.1}%", 100.0 * *k as f64 / a.episodes as f64),
                format!("{:.1}..{:.1}%", 100.0 * l, 100.0 * h),
            ]
        })
        .collect();
    let model = match a.model {
        ModelKind::V1 => "analytic f_p (model v1)",
        ModelKind::Calibrated => "f_p of the calibrated model",
        ModelKind::Fitted => "f_p of the fitted model",
    };
    format!(
        "{map_name} / {}: {model} beside scripted capture rate, {} episodes per composition\n{}  Spearman rank correlation: {}\n",
        area,
        a.episodes,
        table(&["composition", "f_p", "success", "95% CI"], &body, &[false, true, true, true], "  "),
        if rho.is_nan() { "undefined (constant column)".to_string() } else { format!("{rho:.3}") }
    ) + &stats_lines(db, rows, a.episodes, st)
}

/// The lines after Spearman's ρ: τ-b, the bootstrap intervals and the top-1 agreement.
fn stats_lines(
    db: &Database,
    rows: &[ValidationRow],
    episodes: u64,
    st: &ValidationStats,
) -> String {
    let num = |x: f64| {
        if x.is_nan() {
            "undefined".to_string()
        } else {
            format!("{x:.3}")
        }
    };
    let iv = |i: &crate::experiment::Interval| {
        if i.defined == 0 {
            "undefined".to_string()
        } else {
            format!("{:.3}..{:.3}", i.low, i.high)
        }
    };
    let rate = |r: &ValidationRow| 100.0 * r.captures as f64 / episodes as f64;
    let (best_f, best_s) = crate::experiment::best_compositions(rows);
    let top = match (best_f, best_s) {
        (Some(f), Some(s)) => format!(
            "{} (the model's best, {}, captures in {:.1}%; the most successful, {}, in {:.1}%); holds in {:.1}% of resamples",
            match st.top1.value {
                v if v.is_nan() => "undefined (constant success)",
                1.0 => "yes",
                _ => "no",
            },
            composition_label(db, &f.composition),
            rate(f),
            composition_label(db, &s.composition),
            rate(s),
            100.0 * st.top1_share
        ),
        _ => "undefined".to_string(),
    };
    format!(
        "  Kendall tau-b: {}; bootstrap 95% intervals over episodes ({} resamples): rho {}, tau-b {}\n  top-1 agreement: {top}\n",
        num(st.tau.value),
        st.resamples,
        iv(&st.rho),
        iv(&st.tau),
    )
}

/// Arguments of `mixrl fit-model`.
#[derive(Debug, Args)]
pub(crate) struct FitArgs {
    /// Scripted police whose outcomes the model is fitted to
    #[arg(long, value_enum, default_value = "intercept")]
    police: PoliceScript,
    /// Episodes per composition and map
    #[arg(long, default_value_t = 200)]
    episodes: u64,
    /// Team sizes, N or MIN..MAX
    #[arg(
        long = "size",
        alias = "sizes",
        default_value = "2..4",
        value_name = "N|MIN..MAX"
    )]
    sizes: String,
    /// Run seed (as validate-model's: the same seed gives its episodes)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Where to write the parameters fitted on every map [default: DATA_DIR/capabilities/fitted_model.toml, only with --replace if it exists]
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Replace the data directory's fitted model when --out is not given
    #[arg(long)]
    replace: bool,
    /// Also write the simulator outcomes (map,composition,episodes,captures) to PATH
    #[arg(long, value_name = "PATH")]
    save_outcomes: Option<PathBuf>,
    /// Fit to the outcomes in PATH (as --save-outcomes writes them) instead of running episodes
    #[arg(long, value_name = "PATH", conflicts_with_all = ["police", "episodes", "sizes", "seed", "save_outcomes"])]
    from_outcomes: Option<PathBuf>,
    /// Score a map's outcomes on the whole map, where its episodes run (`map`), or on each of its task areas, as validate-model does (`areas`)
    #[arg(long, value_enum, default_value = "map")]
    score_on: ScoreOn,
    #[command(flatten)]
    common: CommonArgs,
}

/// Where `fit-model` scores a map's outcomes.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ScoreOn {
    Map,
    Areas,
}

/// Every bundled map's outcomes, simulated as `validate-model --all-maps` runs them.
fn simulate_outcomes(
    a: &FitArgs,
    db: &Database,
    maps: &[crate::db::Map],
    scenario: &crate::db::Scenario,
    workers: &rayon::ThreadPool,
) -> anyhow::Result<Vec<crate::experiment::MapOutcome>> {
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let (lo, hi) = sizes(&a.sizes)?;
    let comps = all_compositions(db, lo, hi)?;
    let mut out = Vec::new();
    for map in maps {
        eprintln!("fit-model: {} ({} compositions)", map.name, comps.len());
        let arena = Arena::new(db.clone(), map.clone(), sim_config(scenario));
        out.extend(workers.install(|| {
            crate::experiment::map_outcomes(
                &arena,
                scenario.model.quorum,
                &comps,
                a.episodes,
                a.seed,
                a.police,
            )
        }));
    }
    Ok(out)
}

/// The outcomes `fit-model` fits (read from `--from-outcomes` or simulated) and a line
/// saying where they came from.
fn outcomes(
    a: &FitArgs,
    db: &Database,
    maps: &[crate::db::Map],
    scenario: &crate::db::Scenario,
    workers: &rayon::ThreadPool,
) -> anyhow::Result<(Vec<crate::experiment::MapOutcome>, String)> {
    Ok(match &a.from_outcomes {
        Some(p) => {
            let text = crate::error::read_to_string(p)?;
            let names: Vec<&str> = maps.iter().map(|m| m.name.as_str()).collect();
            let o = crate::experiment::parse_outcomes(p, &text, db, &names).map_err(Error::from)?;
            (o, format!("fitted to the outcomes in {}", p.display()))
        }
        None => (
            simulate_outcomes(a, db, maps, scenario, workers)?,
            format!(
                "written by `mixrl fit-model --police {} --episodes {} --size {} --seed {}`",
                a.police.name(),
                a.episodes,
                a.sizes,
                a.seed
            ),
        ),
    })
}

pub(crate) fn run_fit(a: FitArgs) -> anyhow::Result<Outcome> {
    use crate::experiment::{map_samples, outcomes_to_csv};
    super::common::preflight(&[a.out.as_deref(), a.save_outcomes.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    let out = super::common::data_file_output(
        "fit-model",
        a.out.as_deref(),
        data.root().join("capabilities").join("fitted_model.toml"),
        a.replace,
    )?;
    let workers = pool(a.threads)?;
    let maps = data
        .bundled("maps", "toml")
        .iter()
        .map(|m| data.map(m, &db))
        .collect::<crate::error::Result<Vec<_>>>()?;
    let (outcomes, source) = outcomes(&a, &db, &maps, &scenario, &workers)?;
    if let Some(p) = &a.save_outcomes {
        write_output(Some(p), &outcomes_to_csv(&db, &outcomes))?;
    }
    let unit = match a.score_on {
        ScoreOn::Map => crate::experiment::SampleArea::WholeMap,
        ScoreOn::Areas => crate::experiment::SampleArea::EachArea,
    };
    let samples: Vec<_> = maps
        .iter()
        .flat_map(|m| map_samples(m, &db, scenario.model.quorum, &outcomes, unit))
        .collect();
    let progress = super::common::Progress::new("fit-model", maps.len() as u64 + 1, "fits");
    let (held, all) = workers.install(|| {
        let held = crate::experiment::leave_one_map_out_with(&samples, &|m| {
            progress.note(&format!("{m} held out and scored"));
            progress.inc();
        });
        progress.note("fitting on every map");
        let all = crate::proficiency::fit(&samples);
        progress.inc();
        (held, all)
    });
    progress.finish();
    let rows: Vec<Vec<String>> = held.iter().map(held_out_row).collect();
    let comment = format!(
        "The fitted proficiency model (docs/model.md): {source}\non every bundled map ({} samples); leave-one-map-out rho in docs/model.md.",
        samples.len()
    );
    write_output(Some(&out), &all.to_toml(&comment))?;
    let text = format!(
        "fit-model: {source}; Spearman rho on each map held out of the fit, its bootstrap 95% interval over episodes, and the noise ceiling (the measured rates against redrawn episodes: median and 95% interval)\n{}  fitted on every map: {} (written to {})\n",
        table(&["held-out map", "rho v1", "rho fitted", "95% CI", "noise ceiling", "parameters fitted without it"], &rows, &[false, true, true, true, true, false], "  "),
        fitted_params(&all),
        out.display()
    );
    write_output(None, &text)?;
    Ok(Outcome::Found)
}

/// One held-out map's row of the `fit-model` table.
fn held_out_row(h: &crate::experiment::HeldOut) -> Vec<String> {
    let num = |x: f64| {
        if x.is_nan() {
            "undefined".into()
        } else {
            format!("{x:.3}")
        }
    };
    let iv = |i: &crate::experiment::Interval| format!("{}..{}", num(i.low), num(i.high));
    vec![
        h.map.clone(),
        num(h.rho_v1),
        num(h.rho_fitted),
        iv(&h.rho_fitted_interval),
        format!("{} ({})", num(h.ceiling.value), iv(&h.ceiling)),
        fitted_params(&h.params),
    ]
}

/// `a 0.841, b 0.841, ...`: the fitted parameters in one line.
fn fitted_params(p: &crate::proficiency::FittedParams) -> String {
    format!(
        "speed_exp {:.3}, sense_exp {:.3}, share_exp {:.3}, sense_floor {:.3}, saturation {:.3}, quorum_weight {:.3}",
        p.speed_exp, p.sense_exp, p.share_exp, p.sense_floor, p.saturation, p.quorum_weight
    )
}
