//! `mixrl calibrate`: scripted capture rates on uniform arenas, the calibrated model's
//! table.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{CommonArgs, ScriptedEpisodesArgs};
use super::Outcome;
use crate::proficiency::{composition_label, CalibratedTable};
use crate::sim::calibrate;

/// Arguments of `mixrl calibrate`.
#[derive(Debug, Args)]
pub(crate) struct CalibrateArgs {
    /// Episodes per terrain and composition (1,100 gives a 95% interval of at most ±3%)
    #[arg(long, default_value_t = 1100)]
    episodes: u64,
    #[command(flatten)]
    batch: ScriptedEpisodesArgs,
    /// Calibration arena: `spread` (four sites, entries at every distance; the bundled table's) or `centre` (one site in the centre)
    #[arg(long, value_enum, default_value = "spread")]
    arena: crate::sim::ArenaDesign,
    /// Where to write the table [default: DATA_DIR/capabilities/proficiency_table.csv, only with --replace if it exists]
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Replace the data directory's table when --out is not given
    #[arg(long, conflicts_with = "out")]
    replace: bool,
    #[command(flatten)]
    common: CommonArgs,
}

pub(crate) fn run(a: CalibrateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let comps = a.batch.compositions(&db)?;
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
    let progress =
        super::common::Progress::new("calibrate", cells as u64, "(terrain, composition) cells");
    let on_done = |r: &crate::sim::CalibrationRow| {
        progress.inc();
        progress.bar_note(|| {
            format!(
                "{} {}: {}/{}",
                db.terrain(r.terrain).name,
                composition_label(&db, &r.composition),
                r.captures,
                r.episodes
            )
        });
    };
    let rows = a.batch.pool()?.install(|| {
        calibrate(
            &db,
            &crate::experiment::scenario_sim_config(&scenario),
            &crate::sim::CalibrationPlan {
                compositions: &comps,
                episodes: a.episodes,
                seed: a.batch.seed,
                police: a.batch.police,
                design: a.arena,
            },
            &on_done,
        )
    })?;
    progress.finish();
    let mut tab = CalibratedTable::default();
    for r in &rows {
        tab.insert(r.terrain, &r.composition, r.episodes, r.captures);
    }
    super::common::write_data_file(a.out.as_deref(), &out, &tab.to_csv(&db))?;
    eprintln!("calibrate: wrote {} rows to {}", rows.len(), out.display());
    Ok(Outcome::Found)
}
