//! `mixrl validate-model`: analytic f_p beside simulated success on a map's areas
//! (the job is `experiment::validate_targets`; this file parses and formats).

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{
    fmt_sig, load_model, scored_csv, table, write_output, CommonArgs, Format, ModelKind,
    ScriptedEpisodesArgs,
};
use super::Outcome;
use crate::db::Database;
use crate::experiment::{
    validate_targets, validate_with_policy, validation_targets, AreaValidation, PolicyValidation,
    ValidationPlan, ValidationPolice, ValidationRow, ValidationStats,
};
use crate::proficiency::{composition_label, wilson};

/// Arguments of `mixrl validate-model`.
#[derive(Debug, Args)]
pub(crate) struct ValidateArgs {
    /// Map: a bundled name or a path
    #[arg(long, default_value = "risman_plaza", conflicts_with = "all_maps")]
    map: String,
    /// Task area whose f_p is compared [default: the map's first area]
    #[arg(long, conflicts_with = "all_maps")]
    area: Option<String>,
    /// Every bundled map and every one of its areas, one after the other (instead of --map)
    #[arg(long)]
    all_maps: bool,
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
    /// Learned police instead of scripted ones: a generalist policy (`eval --policy`'s: the bundled `generalist` or a file) runs every composition (the model judged by learned police)
    #[arg(long, value_name = "FILE", conflicts_with = "police")]
    policy: Option<PathBuf>,
    #[command(flatten)]
    batch: ScriptedEpisodesArgs,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

pub(crate) fn run(a: ValidateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.summary.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    let plan = ValidationPlan {
        compositions: a.batch.compositions(&db)?,
        episodes: a.episodes,
        seed: a.batch.seed,
        police: a.batch.police,
        resamples: a.resamples,
    };
    plan.check()?;
    let (lo, hi) = a.batch.sizes()?;
    let targets = validation_targets(&data, &db, &a.map, a.area.as_deref(), a.all_maps)?;
    let model = load_model(
        a.model,
        a.table.as_deref(),
        &data,
        &db,
        lo as usize,
        hi as usize,
    )?;
    let n_areas = targets.iter().map(|t| t.areas.len() as u64).sum();
    let progress = super::common::Progress::new("validate-model", n_areas, "areas");
    let on_area = |m: &str, area: &str| {
        progress.note(&format!("{m} / {area}"));
        progress.inc();
    };
    let policy = a
        .policy
        .as_deref()
        .map(|p| data.policy_path(p))
        .transpose()?;
    let areas = a.batch.pool()?.install(|| match &policy {
        Some(policy) => {
            let v = PolicyValidation {
                policy,
                model: &model,
                quorum: scenario.model.quorum,
                targets: &targets,
                plan: &plan,
            };
            validate_with_policy(&db, &v, &on_area)
        }
        None => validate_targets(&db, &scenario, &model, &targets, &plan, &on_area),
    })?;
    progress.finish();
    let text = match a.format {
        Format::Csv => {
            let rows: Vec<Vec<String>> = areas
                .iter()
                .flat_map(|v| validate_csv_rows(&db, v))
                .collect();
            scored_csv(&VALIDATE_HEADER, &rows, &model)?
        }
        Format::Table => {
            let tables: String = areas
                .iter()
                .map(|v| validate_table(a.model, &db, v))
                .collect();
            tables + &model.scored_by() + "\n"
        }
    };
    if let Some(p) = &a.summary {
        let rows: Vec<Vec<String>> = areas.iter().map(|v| summary_row(&db, v)).collect();
        write_output(Some(p), &scored_csv(&SUMMARY_HEADER, &rows, &model)?)?;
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
fn summary_row(db: &Database, v: &AreaValidation) -> Vec<String> {
    let (rows, st) = (&v.rows, &v.stats);
    let rate = |r: &ValidationRow| v.rate(r);
    let (best_f, best_s) = crate::experiment::best_compositions(rows);
    // An undefined statistic (a constant column) is an empty field, never NaN.
    let g = |x: f64| {
        if x.is_finite() {
            fmt_sig(x, 6)
        } else {
            String::new()
        }
    };
    let label = |r: Option<&ValidationRow>| {
        r.map_or(String::new(), |r| composition_label(db, &r.composition))
    };
    vec![
        v.map.clone(),
        v.area.clone(),
        v.police.name().to_string(),
        rows.len().to_string(),
        v.episodes.to_string(),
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

fn validate_csv_rows(db: &Database, v: &AreaValidation) -> Vec<Vec<String>> {
    v.rows
        .iter()
        .map(|r| {
            let (c, f, k) = (&r.composition, &r.f_p, &r.captures);
            let (l, h) = wilson(*k, v.episodes);
            vec![
                v.map.clone(),
                v.area.clone(),
                composition_label(db, c),
                c.size().to_string(),
                fmt_sig(*f, 15),
                v.episodes.to_string(),
                k.to_string(),
                fmt_sig(v.rate(r), 6),
                fmt_sig(l, 6),
                fmt_sig(h, 6),
            ]
        })
        .collect()
}

fn validate_table(model: ModelKind, db: &Database, v: &AreaValidation) -> String {
    let (rows, rho, st) = (&v.rows, v.rho, &v.stats);
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&x, &y| rows[y].f_p.total_cmp(&rows[x].f_p));
    let body: Vec<Vec<String>> = order
        .iter()
        .map(|&i| {
            let (c, f, k) = (&rows[i].composition, &rows[i].f_p, &rows[i].captures);
            let (l, h) = wilson(*k, v.episodes);
            vec![
                composition_label(db, c),
                format!("{f:.4}"),
                format!("{:.1}%", 100.0 * v.rate(&rows[i])),
                format!("{:.1}..{:.1}%", 100.0 * l, 100.0 * h),
            ]
        })
        .collect();
    let model = match model {
        ModelKind::V1 => "analytic f_p (model v1)",
        ModelKind::Calibrated => "f_p of the calibrated model",
        ModelKind::Fitted => "f_p of the fitted model",
    };
    format!(
        "{} / {}: {model} beside {} capture rate, {} episodes per composition\n{}  Spearman rank correlation: {}\n",
        v.map,
        v.area,
        match &v.police {
            ValidationPolice::Scripted(_) => "scripted".to_string(),
            ValidationPolice::Learned(p) => format!("learned (policy {})", p.display()),
        },
        v.episodes,
        table(&["composition", "f_p", "success", "95% CI"], &body, &[false, true, true, true], "  "),
        if rho.is_nan() { "undefined (constant column)".to_string() } else { format!("{rho:.3}") }
    ) + &stats_lines(db, rows, v.episodes, st)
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
            "{} (the model's best, {}, captures in {:.1}%; the most successful, {}, in {:.1}%); {}",
            match st.top1.value {
                v if v.is_nan() => "undefined (constant success)",
                1.0 => "yes",
                _ => "no",
            },
            composition_label(db, &f.composition),
            rate(f),
            composition_label(db, &s.composition),
            rate(s),
            if st.top1_share.is_nan() {
                "undefined in every resample".to_string()
            } else {
                format!("holds in {:.1}% of resamples", 100.0 * st.top1_share)
            }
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
