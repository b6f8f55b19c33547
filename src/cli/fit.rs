//! `mixrl fit-model`: the fitted proficiency model on every bundled map, judged
//! leave-one-map-out (the jobs are `experiment::simulate_map_outcomes` and
//! `experiment::fit_on_maps`; this file parses and formats).

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{table, write_output, CommonArgs, ScriptedEpisodesArgs};
use super::Outcome;
use crate::db::Database;
use crate::error::Error;
use crate::experiment::{MapOutcome, ValidationPlan};

/// Arguments of `mixrl fit-model`.
#[derive(Debug, Args)]
pub(crate) struct FitArgs {
    /// Episodes per composition and map
    #[arg(long, default_value_t = 200)]
    episodes: u64,
    #[command(flatten)]
    batch: ScriptedEpisodesArgs,
    /// Where to write the parameters fitted on every map [default: DATA_DIR/capabilities/fitted_model.toml, only with --replace if it exists]
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Replace the data directory's fitted model when --out is not given
    #[arg(long, conflicts_with = "out")]
    replace: bool,
    /// Also write the simulator outcomes (map,composition,episodes,captures) to PATH
    #[arg(long, value_name = "PATH")]
    save_outcomes: Option<PathBuf>,
    /// Fit to the outcomes in PATH (as --save-outcomes writes them) instead of running episodes
    #[arg(long, value_name = "PATH", conflicts_with_all = ["police", "episodes", "sizes", "seed", "save_outcomes"])]
    from_outcomes: Option<PathBuf>,
    /// Score a map's outcomes on the whole map, where its episodes run (`map`), or on each of its task areas, as validate-model does (`areas`)
    #[arg(long, value_enum, default_value = "map")]
    score_on: crate::experiment::SampleArea,
    #[command(flatten)]
    common: CommonArgs,
}

/// The outcomes `fit-model` fits (read from `--from-outcomes` or simulated) and a line
/// saying where they came from.
fn outcomes(
    a: &FitArgs,
    db: &Database,
    maps: &[crate::db::Map],
    scenario: &crate::db::Scenario,
    workers: &rayon::ThreadPool,
) -> anyhow::Result<(Vec<MapOutcome>, String)> {
    if let Some(p) = &a.from_outcomes {
        let text = crate::error::read_to_string(p)?;
        let names: Vec<&str> = maps.iter().map(|m| m.name.as_str()).collect();
        let o = crate::experiment::parse_outcomes(p, &text, db, &names).map_err(Error::from)?;
        return Ok((o, format!("fitted to the outcomes in {}", p.display())));
    }
    let plan = ValidationPlan {
        compositions: a.batch.compositions(db)?,
        episodes: a.episodes,
        seed: a.batch.seed,
        police: a.batch.police,
        resamples: 1,
    };
    let n = plan.compositions.len();
    let o = workers.install(|| {
        crate::experiment::simulate_map_outcomes(db, scenario, maps, &plan, &|m| {
            eprintln!("fit-model: {m} ({n} compositions)")
        })
    })?;
    let source = format!(
        "written by `mixrl fit-model --police {} --episodes {} --size {} --seed {}`",
        a.batch.police.name(),
        a.episodes,
        a.batch.sizes,
        a.batch.seed
    );
    Ok((o, source))
}

pub(crate) fn run(a: FitArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.save_outcomes.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    let out = super::common::data_file_output(
        "fit-model",
        a.out.as_deref(),
        data.root().join("capabilities").join("fitted_model.toml"),
        a.replace,
    )?;
    let workers = a.batch.pool()?;
    let maps = data
        .bundled("maps", "toml")
        .iter()
        .map(|m| data.map(m, &db))
        .collect::<crate::error::Result<Vec<_>>>()?;
    let (outcomes, source) = outcomes(&a, &db, &maps, &scenario, &workers)?;
    if let Some(p) = &a.save_outcomes {
        write_output(Some(p), &crate::experiment::outcomes_to_csv(&db, &outcomes))?;
    }
    let unit = a.score_on;
    let progress = super::common::Progress::new("fit-model", maps.len() as u64 + 1, "fits");
    let fit = workers.install(|| {
        crate::experiment::fit_on_maps(&db, scenario.model.quorum, &maps, &outcomes, unit, &|m| {
            progress.note(m);
            progress.inc();
        })
    });
    progress.finish();
    let rows: Vec<Vec<String>> = fit.held_out.iter().map(held_out_row).collect();
    let comment = format!(
        "The fitted proficiency model (docs/model.md): {source}\non every bundled map ({} samples); leave-one-map-out rho in docs/model.md.",
        fit.samples
    );
    super::common::write_data_file(a.out.as_deref(), &out, &fit.all.to_toml(&comment))?;
    let text = format!(
        "fit-model: {source}; Spearman rho on each map held out of the fit, its bootstrap 95% interval over episodes, and the noise ceiling (the measured rates against redrawn episodes: median and 95% interval)\n{}  fitted on every map: {} (written to {})\n",
        table(&["held-out map", "rho v1", "rho fitted", "95% CI", "noise ceiling", "parameters fitted without it"], &rows, &[false, true, true, true, true, false], "  "),
        fitted_params(&fit.all),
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
