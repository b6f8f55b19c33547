//! `mixrl calibrate` (scripted capture rates on uniform arenas, the calibrated model's
//! table) and `mixrl validate-model` (analytic f_p beside simulated success on a map).

#![forbid(unsafe_code)]

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use clap::Args;

use super::common::parse_size;
use super::common::{csv_text, fmt_sig, pool, table, write_output, CommonArgs, Format};
use super::Outcome;
use crate::db::Database;
use crate::error::Error;
use crate::experiment::{validate_model, ValidationRow};
use crate::proficiency::{
    all_compositions, composition_label, wilson, AreaProfile, CalibratedTable, Scorer,
};
use crate::sim::{calibrate, Arena, SimConfig};

/// Arguments of `mixrl calibrate`.
#[derive(Debug, Args)]
pub(crate) struct CalibrateArgs {
    /// Episodes per terrain and composition (1,100 gives a 95% interval of at most ±3%)
    #[arg(long, default_value_t = 1100)]
    episodes: u64,
    /// Team sizes to calibrate, N or MIN..MAX
    #[arg(long, default_value = "2..3", value_name = "N|MIN..MAX")]
    sizes: String,
    /// Run seed
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Where to write the table [default: DATA_DIR/capabilities/proficiency_table.csv]
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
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
    let (lo, hi) =
        parse_size(spec).map_err(|e| Error::request(e.to_string().replace("--size", "--sizes")))?;
    if lo == 0 || hi > 6 {
        return Err(Error::request(format!("--sizes: {lo}..{hi} must lie within 1..=6")).into());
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
    let out = a.out.clone().unwrap_or_else(|| {
        data.root()
            .join("capabilities")
            .join("proficiency_table.csv")
    });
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
            &comps,
            a.episodes,
            a.seed,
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

/// Arguments of `mixrl validate-model`.
#[derive(Debug, Args)]
pub(crate) struct ValidateArgs {
    /// Map: a bundled name or a path
    #[arg(long, default_value = "risman_plaza")]
    map: String,
    /// Task area whose f_p is compared [default: the map's first area]
    #[arg(long)]
    area: Option<String>,
    /// Episodes per composition
    #[arg(long, default_value_t = 200)]
    episodes: u64,
    /// Team sizes, N or MIN..MAX
    #[arg(long, default_value = "2..3", value_name = "N|MIN..MAX")]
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

pub(crate) fn run_validate(a: ValidateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    let map = data.map(&a.map, &db)?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let (lo, hi) = sizes(&a.sizes)?;
    let area = match &a.area {
        Some(n) => map.areas[map.area_index(n, "--area")?].clone(),
        None => map.areas[0].clone(),
    };
    let scorer = Scorer::new(
        &db,
        AreaProfile::new(&map, &area, &db),
        scenario.model.quorum,
    );
    let comps = all_compositions(&db, lo, hi)?;
    let map_name = map.name.clone();
    let arena = Arena::new(db.clone(), map, sim_config(&scenario));
    let (rows, rho) =
        pool(a.threads)?.install(|| validate_model(&arena, &scorer, &comps, a.episodes, a.seed));
    let text = match a.format {
        Format::Csv => validate_csv(&a, &db, &map_name, &area.name, &rows)?,
        Format::Table => validate_table(&a, &db, &map_name, &area.name, &rows, rho),
    };
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}

fn validate_csv(
    a: &ValidateArgs,
    db: &Database,
    map_name: &str,
    area: &str,
    rows: &[ValidationRow],
) -> anyhow::Result<String> {
    let body: Vec<Vec<String>> = rows
        .iter()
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
        .collect();
    csv_text(
        &[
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
        ],
        &body,
    )
}

fn validate_table(
    a: &ValidateArgs,
    db: &Database,
    map_name: &str,
    area: &str,
    rows: &[ValidationRow],
    rho: f64,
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
    format!(
        "{map_name} / {}: analytic f_p (model v1) beside scripted capture rate, {} episodes per composition\n{}  Spearman rank correlation: {}\n",
        area,
        a.episodes,
        table(&["composition", "f_p", "success", "95% CI"], &body, &[false, true, true, true], "  "),
        if rho.is_nan() { "undefined (constant column)".to_string() } else { format!("{rho:.3}") }
    )
}
