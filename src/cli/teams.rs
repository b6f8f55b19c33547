//! `mixrl teams`: rank the fleet's subsets for each task area by f_p.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{
    degraded, fmt_sig, parse_all, parse_size, scored_csv, table, whatif_label, write_output,
    write_plot, CommonArgs, Format, ModelChoice, ModelKind, WhatIf,
};
use super::Outcome;
use crate::analysis::{Panel, Series};
use crate::db::{Database, Fleet, Map, Sweep};
use crate::optimize::{RankRequest, RankedTeam};
use crate::query::{size_label, term_rows, AreaResult, TeamRow, TeamsJob, TeamsRequest, TermRow};

/// Arguments of `mixrl teams`.
#[derive(Debug, Args)]
pub(crate) struct TeamsArgs {
    /// Map: a bundled name or a path to a .toml file
    #[arg(long, default_value = "risman_plaza")]
    pub(crate) map: String,
    /// Task area of the map [default: every area]
    #[arg(long)]
    pub(crate) area: Option<String>,
    /// Fleet: a bundled name or a path to a .csv file
    #[arg(long, default_value = "paper")]
    pub(crate) fleet: String,
    /// Subset size N or range MIN..MAX [default: the quorum q]
    #[arg(long, value_name = "N|MIN..MAX")]
    pub(crate) size: Option<String>,
    /// Proficiency threshold ξ (overrides the config's model.xi)
    #[arg(long, value_name = "X")]
    pub(crate) xi: Option<f64>,
    /// How many subsets to list per area [default: 5]
    #[arg(long, value_name = "K")]
    pub(crate) top: Option<usize>,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    pub(crate) format: Format,
    /// Write the output to this file (atomically) instead of stdout; `-` is stdout
    #[arg(long, value_name = "PATH")]
    pub(crate) out: Option<PathBuf>,
    /// Proficiency model: v1 (analytic), calibrated (capture rates measured by `mixrl calibrate`) or fitted (v1's parameters fitted by `mixrl fit-model`)
    #[arg(long, value_enum, default_value = "v1")]
    pub(crate) model: ModelKind,
    /// Calibrated table, or with --model fitted the parameter file [default: DATA_DIR/capabilities/proficiency_table.csv, fitted_model.toml]
    #[arg(long, value_name = "PATH")]
    pub(crate) table: Option<PathBuf>,
    /// Show every terrain's w_e, s_e, o_e and f_eta for each listed team
    /// (with --format csv: one row per team and terrain)
    #[arg(long)]
    pub(crate) explain: bool,
    #[command(flatten)]
    pub(crate) common: CommonArgs,
}

impl TeamsArgs {
    /// The library's request.
    pub(crate) fn request(&self) -> anyhow::Result<TeamsRequest> {
        Ok(TeamsRequest {
            data_dir: self.common.data_dir.clone(),
            config: self.common.config.clone(),
            map: self.map.clone(),
            area: self.area.clone(),
            fleet: self.fleet.clone(),
            size: self.size.as_deref().map(parse_size).transpose()?,
            xi: self.xi,
            top: self.top.unwrap_or(5),
            model: self.model,
            table: self.table.clone(),
        })
    }

    /// The request checked against the data.
    pub(crate) fn load(
        &self,
        data: &crate::db::DataDir,
        db: &Database,
        scenario: &crate::db::Scenario,
    ) -> anyhow::Result<TeamsJob> {
        Ok(TeamsJob::load(&self.request()?, data, db, scenario)?)
    }
}

pub(crate) fn run(a: TeamsArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    let (data, db, scenario) = a.common.load()?;
    let job = a.load(&data, &db, &scenario)?;
    let (map, fleet, req, q) = (&job.map, &job.fleet, &job.req, job.q);
    let (min_size, max_size, xi) = (req.min_size, req.max_size, req.xi);
    let results = job.rank_all(&db)?;

    let text = match (a.format, a.explain) {
        (Format::Csv, false) => ranking_csv(&job.rows(&db, &results), &job.model)?,
        (Format::Csv, true) => {
            let explain: Vec<Vec<TermRow>> = results
                .iter()
                .flat_map(|r| {
                    r.ranking
                        .teams
                        .iter()
                        .map(|t| term_rows(&db, r, t))
                        .collect::<Vec<_>>()
                })
                .collect();
            explain_csv(&job.rows(&db, &results), &explain, &job.model)?
        }
        (Format::Table, explain) => {
            render_table(&db, map, fleet, &results, req, q, explain) + &job.model.scored_by() + "\n"
        }
    };
    write_output(a.out.as_deref(), &text)?;

    let mut outcome = Outcome::Found;
    for r in &results {
        if !r.ranking.any_proficient() {
            outcome = Outcome::NotFound;
            eprintln!(
                "mixrl: {}/{}: no proficient team of size {} (best f_p {} <= xi {})",
                map.name,
                r.area.name,
                size_label(min_size, max_size),
                fmt_sig(r.ranking.best_f_p, 6),
                xi
            );
        }
    }
    Ok(outcome)
}

pub(crate) const RANK_HEADER: [&str; 8] = [
    "map",
    "area",
    "rank",
    "size",
    "robots",
    "types",
    "f_p",
    "proficient",
];

/// A row's CSV cells, in [`RANK_HEADER`]'s order.
pub(crate) fn team_cells(t: &TeamRow) -> Vec<String> {
    vec![
        t.map.clone(),
        t.area.clone(),
        t.rank.to_string(),
        t.size.to_string(),
        t.robots.join("+"),
        t.types.join("+"),
        fmt_sig(t.f_p, 15),
        t.proficient.to_string(),
    ]
}

fn ranking_csv(rows: &[TeamRow], model: &ModelChoice) -> anyhow::Result<String> {
    let cells: Vec<Vec<String>> = rows.iter().map(team_cells).collect();
    scored_csv(&RANK_HEADER, &cells, model)
}

fn explain_csv(
    rows: &[TeamRow],
    explain: &[Vec<TermRow>],
    model: &ModelChoice,
) -> anyhow::Result<String> {
    let mut header: Vec<&str> = RANK_HEADER.to_vec();
    header.extend([
        "terrain",
        "cells",
        "a_e_m2",
        "w_e",
        "s_e",
        "o_e",
        "f_eta",
        "capture_rate",
    ]);
    let opt = |x: Option<f64>| x.map_or(String::new(), |x| fmt_sig(x, 15));
    let mut cells = Vec::new();
    for (t, terms) in rows.iter().zip(explain) {
        for f in terms {
            let mut row = team_cells(t);
            row.extend([
                f.terrain.clone(),
                f.cells.to_string(),
                fmt_sig(f.a_e_m2, 15),
                fmt_sig(f.w_e, 15),
                opt(f.s_e),
                opt(f.o_e),
                fmt_sig(f.f_eta, 15),
                opt(f.capture_rate),
            ]);
            cells.push(row);
        }
    }
    scored_csv(&header, &cells, model)
}

fn render_table(
    db: &Database,
    map: &Map,
    fleet: &Fleet,
    results: &[AreaResult],
    req: &RankRequest,
    q: u32,
    explain: bool,
) -> String {
    let mut s = String::new();
    for (i, r) in results.iter().enumerate() {
        if i > 0 {
            s.push('\n');
        }
        let p = r.scorer.profile();
        s.push_str(&format!(
            "{} / {}: {} cells of {} m ({} m²); fleet {} ({} robots); size {}; q = {q}; xi = {}\n",
            map.name,
            r.area.name,
            r.area.n_cells(),
            map.cell_size_m,
            p.total_m2(),
            fleet.name,
            fleet.len(),
            size_label(req.min_size, req.max_size),
            req.xi
        ));
        let rows: Vec<Vec<String>> = r
            .ranking
            .teams
            .iter()
            .map(|t| {
                vec![
                    t.rank.to_string(),
                    t.ids(fleet).join("+"),
                    t.types(fleet, db).join("+"),
                    format!("{:.6}", t.f_p),
                    if t.proficient { "yes" } else { "no" }.to_string(),
                ]
            })
            .collect();
        s.push_str(&table(
            &["rank", "robots", "types", "f_p", "proficient"],
            &rows,
            &[true, false, false, true, false],
            "  ",
        ));
        s.push_str(&format!(
            "  {} subsets in {} compositions scored; {} proficient (f_p > {})\n",
            r.ranking.subsets, r.ranking.compositions, r.ranking.proficient_subsets, req.xi
        ));
        if explain {
            for t in &r.ranking.teams {
                s.push_str(&explain_team(db, fleet, r, t));
            }
        }
    }
    s
}

/// `--explain` for one team: every terrain's share and factors.
fn explain_team(db: &Database, fleet: &Fleet, r: &AreaResult, t: &RankedTeam) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "\n  #{} {} ({}): f_p = {:.6} = {}\n",
        t.rank,
        t.ids(fleet).join("+"),
        t.types(fleet, db).join("+"),
        t.f_p,
        r.scorer.model().formula()
    ));
    let rows: Vec<Vec<String>> = r
        .scorer
        .explain(&t.composition)
        .iter()
        .map(|f| {
            let (se, oe) = match f.speed_sense() {
                Some((s, o)) => (format!("{s:.4}"), format!("{o:.4}")),
                None => ("-".into(), "-".into()),
            };
            let note = match (f.target_present(), f.rate()) {
                (false, _) => "target cannot enter".to_string(),
                (true, Some(rate)) => format!("measured capture rate {rate:.4}"),
                (true, None) => String::new(),
            };
            vec![
                db.terrain(f.share.terrain).name.clone(),
                f.share.cells.to_string(),
                format!("{:.1}", f.share.area_m2),
                format!("{:.4}", f.share.weight),
                se,
                oe,
                format!("{:.4}", f.f_eta),
                note,
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "terrain", "cells", "A_e m²", "w_e", "s_e", "o_e", "f_eta", "",
        ],
        &rows,
        &[false, true, true, true, true, true, true, false],
        "     ",
    ));
    s
}

/// Arguments of `mixrl whatif teams`.
#[derive(Debug, Args)]
pub(crate) struct WhatifTeams {
    #[command(flatten)]
    teams: TeamsArgs,
    #[command(flatten)]
    whatif: WhatIf,
}

/// `mixrl whatif teams`: the rankings with degraded capabilities beside the baseline.
pub(crate) fn run_whatif(a: WhatifTeams) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.teams.out.as_deref(), a.whatif.plot.as_deref()])?;
    let (data, db, scenario) = a.teams.common.load()?;
    let job = a.teams.load(&data, &db, &scenario)?;
    let (specs, sweep) = parse_all(&a.whatif, &db)?;
    let deg = degraded(&db, &specs)?;
    if let Some(sw) = sweep {
        if a.teams.explain || a.teams.top.is_some() {
            return Err(crate::error::Error::request(
                "--explain and --top list teams; --sweep writes the best team per area at each factor (drop them, or drop --sweep)",
            )
            .into());
        }
        return teams_sweep(&a, &job, &deg, &sw);
    }
    let w = crate::query::teams_whatif(&job, &db, &deg)?;
    let text = match a.teams.format {
        Format::Csv => {
            let mut header = vec!["scenario"];
            header.extend(RANK_HEADER);
            let rows: Vec<Vec<String>> = w
                .rows(&job, &db, &deg)
                .iter()
                .map(|(side, row)| {
                    let mut x = vec![side.name().to_string()];
                    x.extend(team_cells(row));
                    x
                })
                .collect();
            scored_csv(&header, &rows, &job.model)?
        }
        Format::Table => {
            teams_table(&a, &job, &db, &w.baseline, &w.degraded) + &job.model.scored_by() + "\n"
        }
    };
    write_output(a.teams.out.as_deref(), &text)?;
    for r in &w.degraded {
        if !r.ranking.any_proficient() {
            eprintln!(
                "mixrl: {}/{}: no proficient team when degraded (best f_p {} <= xi {})",
                job.map.name,
                r.area.name,
                fmt_sig(r.ranking.best_f_p, 6),
                job.req.xi
            );
        }
    }
    Ok(if w.degraded_proficient() {
        Outcome::Found
    } else {
        Outcome::NotFound
    })
}

/// `whatif teams --sweep`: the best team per area at every step, as CSV, and the plot.
fn teams_sweep(
    a: &WhatifTeams,
    job: &TeamsJob,
    deg: &Database,
    sw: &Sweep,
) -> anyhow::Result<Outcome> {
    let result = crate::query::teams_sweep(job, deg, sw)?;
    let rows: Vec<Vec<String>> = result
        .rows
        .iter()
        .map(|r| {
            let mut row = vec![r.factor.to_string(), r.map.clone(), r.area.clone()];
            row.extend(match &r.best {
                Some(t) => [
                    t.robots.join("+"),
                    t.types.join("+"),
                    fmt_sig(t.f_p, 15),
                    t.proficient.to_string(),
                ],
                None => [String::new(), String::new(), "0".into(), "false".into()],
            });
            row
        })
        .collect();
    let header = [
        "factor",
        "map",
        "area",
        "robots",
        "types",
        "f_p",
        "proficient",
    ];
    let text = match a.teams.format {
        Format::Csv => scored_csv(&header, &rows, &job.model)?,
        Format::Table => format!(
            "what if: {}, the best team per area at each factor\n{}{}\n",
            sw.label,
            table(
                &header,
                &rows,
                &[true, false, false, false, false, true, false],
                "  "
            ),
            job.model.scored_by()
        ),
    };
    write_output(a.teams.out.as_deref(), &text)?;
    if let Some(p) = &a.whatif.plot {
        teams_sweep_plot(p, job, sw, &result.curves)?;
    }
    Ok(Outcome::Found)
}

/// The plot of `whatif teams --sweep`: f_p of the teams that were best at some step
/// (at most six per area).
fn teams_sweep_plot(
    p: &std::path::Path,
    job: &TeamsJob,
    sw: &Sweep,
    curves: &[crate::query::SweepCurve],
) -> anyhow::Result<()> {
    let panels: Vec<Panel> = job
        .areas
        .iter()
        .map(|&mi| {
            let area = &job.map.areas[mi].name;
            let series = curves
                .iter()
                .filter(|c| &c.area == area)
                .take(6)
                .map(|c| Series {
                    label: c.label.clone(),
                    points: c.points.clone(),
                })
                .collect();
            Panel {
                title: format!(
                    "{} / {}: best teams under {} x factor",
                    job.map.name, area, sw.label
                ),
                series,
                threshold: Some((job.req.xi, format!("xi = {}", job.req.xi))),
            }
        })
        .collect();
    write_plot(p, &panels, &format!("{} factor", sw.label))?;
    Ok(())
}

/// `whatif teams`' table: baseline and degraded rankings side by side.
fn teams_table(
    a: &WhatifTeams,
    job: &TeamsJob,
    db: &Database,
    base: &[AreaResult],
    worse: &[AreaResult],
) -> String {
    let mut s = format!("what if: {}\n", whatif_label(&a.whatif.degrade));
    for (b, w) in base.iter().zip(worse) {
        s.push_str(&format!(
            "\n{} / {}: size {}, xi = {}\n",
            job.map.name,
            b.area.name,
            size_label(job.req.min_size, job.req.max_size),
            job.req.xi
        ));
        let n = b.ranking.teams.len().max(w.ranking.teams.len());
        let cell = |r: &AreaResult, i: usize| -> [String; 3] {
            r.ranking
                .teams
                .get(i)
                .map_or([String::new(), String::new(), String::new()], |t| {
                    [
                        format!(
                            "{} ({})",
                            t.ids(&job.fleet).join("+"),
                            t.types(&job.fleet, db).join("+")
                        ),
                        format!("{:.6}", t.f_p),
                        if t.proficient {
                            "yes".into()
                        } else {
                            "no".into()
                        },
                    ]
                })
        };
        let rows: Vec<Vec<String>> = (0..n)
            .map(|i| {
                let mut row = vec![(i + 1).to_string()];
                row.extend(cell(b, i));
                row.extend(cell(w, i));
                row
            })
            .collect();
        s.push_str(&table(
            &[
                "rank",
                "baseline team",
                "f_p",
                "proficient",
                "degraded team",
                "f_p",
                "proficient",
            ],
            &rows,
            &[true, false, true, false, false, true, false],
            "  ",
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_parses_single_and_ranges() {
        assert_eq!(parse_size("3").unwrap(), (3, 3));
        assert_eq!(parse_size("2..4").unwrap(), (2, 4));
        assert_eq!(parse_size("2..=4").unwrap(), (2, 4));
        assert!(parse_size("4..2").is_err());
        assert!(parse_size("x").is_err());
        assert!(parse_size("-1").is_err());
    }
}
