//! `mixrl whatif teams|plan`: capability degradation and sensor failure, side by side
//! with the baseline, and sweeps of one factor.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::common::{csv_text, fmt_sig, table, write_output, Format};
use super::plan::{plan_rows, report_infeasible, uncovered_row, PlanArgs};
use super::teams::{team_cells, AreaResult, TeamsArgs, TeamsJob, RANK_HEADER};
use super::Outcome;
use crate::analysis::{line_chart_svg, Panel, Series};
use crate::db::{Database, Degradation, Sweep};
use crate::error::Error;
use crate::optimize::{plan, PlanOutcome, PlanProblem};
use crate::proficiency::{composition_label, Composition};

/// Arguments of `mixrl whatif`.
#[derive(Debug, Args)]
pub(crate) struct WhatifCmd {
    #[command(subcommand)]
    target: Target,
}

#[derive(Debug, Subcommand)]
enum Target {
    /// `mixrl teams` with degraded capabilities, beside the baseline.
    Teams(WhatifTeams),
    /// `mixrl plan` with degraded capabilities, beside the baseline.
    Plan(WhatifPlan),
}

/// Degradations and sweeps.
#[derive(Debug, Clone, Args)]
struct WhatIf {
    /// Scale a capability: robot.field=FACTOR or robot.terrain.field=FACTOR, field one of
    /// v_max, accel, obs_radius (husky.obs_radius=0 is a sensor failure); repeatable
    #[arg(long, value_name = "SPEC")]
    degrade: Vec<String>,
    /// Sweep one factor, on top of --degrade: robot[.terrain].field=A..B:N (N steps);
    /// writes one CSV row per step and area
    #[arg(long, value_name = "SPEC")]
    sweep: Option<String>,
    /// With --sweep: also draw f_p against the factor as an SVG file
    #[arg(long, value_name = "FILE.svg", requires = "sweep")]
    plot: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct WhatifTeams {
    #[command(flatten)]
    teams: TeamsArgs,
    #[command(flatten)]
    whatif: WhatIf,
}

#[derive(Debug, Args)]
struct WhatifPlan {
    #[command(flatten)]
    plan: PlanArgs,
    #[command(flatten)]
    whatif: WhatIf,
}

pub(crate) fn run(a: WhatifCmd) -> anyhow::Result<Outcome> {
    match a.target {
        Target::Teams(t) => teams(t),
        Target::Plan(p) => plan_cmd(p),
    }
}

fn degraded(db: &Database, specs: &[Degradation]) -> anyhow::Result<Database> {
    let mut d = db.clone();
    for s in specs {
        s.apply(&mut d)?;
    }
    Ok(d)
}

fn parse_all(w: &WhatIf, db: &Database) -> anyhow::Result<(Vec<Degradation>, Option<Sweep>)> {
    let specs = w
        .degrade
        .iter()
        .map(|s| Degradation::parse(s, db))
        .collect::<Result<Vec<_>, _>>()?;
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

fn label(specs: &[String]) -> String {
    if specs.is_empty() {
        "none".into()
    } else {
        specs.join(", ")
    }
}

fn write_plot(path: &std::path::Path, panels: &[Panel], x_label: &str) -> anyhow::Result<()> {
    let svg = line_chart_svg(panels, x_label, "f_p")
        .map_err(|e| Error::request(format!("--plot: {e}")))?;
    write_output(Some(path), &svg)
}

fn teams(a: WhatifTeams) -> anyhow::Result<Outcome> {
    let (data, db, scenario) = a.teams.common.load()?;
    let job = a.teams.load(&data, &db, &scenario)?;
    let (specs, sweep) = parse_all(&a.whatif, &db)?;
    let deg = degraded(&db, &specs)?;
    let proficient_all = |r: &[AreaResult]| r.iter().all(|x| x.ranking.any_proficient());

    if let Some(sw) = sweep {
        return teams_sweep(&a, &job, &db, &deg, &sw);
    }

    let base = job.rank_all(&db);
    let worse = job.rank_all(&deg);
    let text = match a.teams.format {
        Format::Csv => {
            let mut header = vec!["scenario"];
            header.extend(RANK_HEADER);
            let mut rows = Vec::new();
            for (name, rs, d) in [("baseline", &base, &db), ("degraded", &worse, &deg)] {
                for r in rs.iter() {
                    for t in &r.ranking.teams {
                        let mut row = vec![name.to_string()];
                        row.extend(team_cells(d, &job.map, &job.fleet, r, t));
                        rows.push(row);
                    }
                }
            }
            csv_text(&header, &rows)?
        }
        Format::Table => teams_table(&a, &job, &db, &base, &worse),
    };
    write_output(a.teams.out.as_deref(), &text)?;
    for r in &worse {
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
    Ok(if proficient_all(&worse) {
        Outcome::Found
    } else {
        Outcome::NotFound
    })
}

/// `whatif teams --sweep`: the best team per area at every step, as CSV, and the plot.
fn teams_sweep(
    a: &WhatifTeams,
    job: &TeamsJob,
    db: &Database,
    deg: &Database,
    sw: &Sweep,
) -> anyhow::Result<Outcome> {
    let mut rows = Vec::new();
    // Per area: (composition, f_p at each step) for the compositions that were best at some step.
    let mut best_by_area: Vec<Vec<Composition>> = vec![Vec::new(); job.areas.len()];
    // Per step, the area scorers the ranking used: the plot re-scores the best teams with them.
    let mut scorers: Vec<Vec<crate::proficiency::Scorer>> = Vec::new();
    for i in 0..sw.factors.len() {
        let mut d = deg.clone();
        sw.at(i).apply(&mut d)?;
        let results = job.rank_all(&d);
        for (ai, r) in results.iter().enumerate() {
            let f = fmt_sig(sw.factors[i], 6);
            match r.ranking.teams.first() {
                Some(t) => {
                    let c = team_cells(&d, &job.map, &job.fleet, r, t);
                    rows.push(vec![
                        f,
                        c[0].clone(),
                        c[1].clone(),
                        c[4].clone(),
                        c[5].clone(),
                        c[6].clone(),
                        c[7].clone(),
                    ]);
                    if !best_by_area[ai].contains(&t.composition) {
                        best_by_area[ai].push(t.composition.clone());
                    }
                }
                None => rows.push(vec![
                    f,
                    job.map.name.clone(),
                    r.area.name.clone(),
                    String::new(),
                    String::new(),
                    "0".into(),
                    "false".into(),
                ]),
            }
        }
        scorers.push(results.iter().map(|r| r.scorer.clone()).collect());
    }
    let text = csv_text(
        &[
            "factor",
            "map",
            "area",
            "robots",
            "types",
            "f_p",
            "proficient",
        ],
        &rows,
    )?;
    write_output(a.teams.out.as_deref(), &text)?;
    if let Some(p) = &a.whatif.plot {
        teams_sweep_plot(p, job, db, sw, &best_by_area, &scorers)?;
    }
    Ok(Outcome::Found)
}

/// The plot of `whatif teams --sweep`: f_p of the teams that were best at some step.
fn teams_sweep_plot(
    p: &std::path::Path,
    job: &TeamsJob,
    db: &Database,
    sw: &Sweep,
    best_by_area: &[Vec<Composition>],
    scorers: &[Vec<crate::proficiency::Scorer>],
) -> anyhow::Result<()> {
    let panels: Vec<Panel> = job
        .areas
        .iter()
        .enumerate()
        .map(|(ai, &mi)| {
            let series = best_by_area[ai]
                .iter()
                .take(6)
                .map(|comp| {
                    let points = scorers
                        .iter()
                        .zip(&sw.factors)
                        .map(|(sc, &f)| (f, sc[ai].f_p(comp)))
                        .collect();
                    Series {
                        label: composition_label(db, comp),
                        points,
                    }
                })
                .collect();
            Panel {
                title: format!(
                    "{} / {}: best teams under {} x factor",
                    job.map.name, job.map.areas[mi].name, sw.label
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
    let mut s = format!("what if: {}\n", label(&a.whatif.degrade));
    for (b, w) in base.iter().zip(worse) {
        s.push_str(&format!(
            "\n{} / {}: size {}, xi = {}\n",
            job.map.name,
            b.area.name,
            super::teams::size_label(job.req.min_size, job.req.max_size),
            job.req.xi
        ));
        let n = b.ranking.teams.len().max(w.ranking.teams.len());
        let cell = |r: &AreaResult, i: usize| -> [String; 3] {
            r.ranking
                .teams
                .get(i)
                .map_or([String::new(), String::new(), String::new()], |t| {
                    [
                        t.types(&job.fleet, db).join("+"),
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

fn plan_cmd(a: WhatifPlan) -> anyhow::Result<Outcome> {
    let (data, db, scenario) = a.plan.common.load()?;
    let (specs, sweep) = parse_all(&a.whatif, &db)?;
    let deg = degraded(&db, &specs)?;
    let solve = |d: &Database| solve_plan(&a, d, &data, &scenario);

    if let Some(sw) = sweep {
        return plan_sweep(&a, &deg, &sw, &solve, scenario.model.xi);
    }

    let (lb, pb, ob) = solve(&db)?;
    let (lw, pw, ow) = solve(&deg)?;
    let rows_of = |d: &Database,
                   l: &super::plan::Loaded,
                   p: &PlanProblem,
                   o: &PlanOutcome|
     -> Vec<Vec<String>> {
        match o {
            PlanOutcome::Planned(pl) => plan_rows(d, l, p, pl, 15),
            PlanOutcome::Infeasible(_) => Vec::new(),
        }
    };
    let text = match a.plan.format {
        Format::Csv => {
            let mut rows = Vec::new();
            for (name, r) in [
                ("baseline", rows_of(&db, &lb, &pb, &ob)),
                ("degraded", rows_of(&deg, &lw, &pw, &ow)),
            ] {
                for row in r {
                    let mut x = vec![name.to_string()];
                    x.extend(row);
                    rows.push(x);
                }
            }
            csv_text(
                &[
                    "scenario", "map", "area", "size", "robots", "types", "f_p", "log_f_p", "t_q_s",
                ],
                &rows,
            )?
        }
        Format::Table => plan_table(&a, &db, (&pb, &ob), (&pw, &ow)),
    };
    write_output(a.plan.out.as_deref(), &text)?;
    Ok(match ow {
        PlanOutcome::Planned(_) => Outcome::Found,
        PlanOutcome::Infeasible(why) => {
            report_infeasible(&lw.map, &pw, &why);
            Outcome::NotFound
        }
    })
}

/// One plan for database `d` under `a`'s options.
fn solve_plan(
    a: &WhatifPlan,
    d: &Database,
    data: &crate::db::DataDir,
    scenario: &crate::db::Scenario,
) -> anyhow::Result<(super::plan::Loaded, PlanProblem, PlanOutcome)> {
    let l = a.plan.load(d, data, scenario)?;
    let p = PlanProblem::new(d, &l.map, &l.travel, &l.fleet, l.request.clone());
    let o = plan(&p, l.solver, l.time_limit_s)?;
    Ok((l, p, o))
}

type Solved = (super::plan::Loaded, PlanProblem, PlanOutcome);

/// `whatif plan --sweep`: every area's team at every step, as CSV, and the plot.
fn plan_sweep(
    a: &WhatifPlan,
    deg: &Database,
    sw: &Sweep,
    solve: &dyn Fn(&Database) -> anyhow::Result<Solved>,
    default_xi: f64,
) -> anyhow::Result<Outcome> {
    let mut rows = Vec::new();
    let mut per_area: Vec<Series> = Vec::new();
    for i in 0..sw.factors.len() {
        let mut d = deg.clone();
        sw.at(i).apply(&mut d)?;
        let (l, p, o) = solve(&d)?;
        let f = fmt_sig(sw.factors[i], 6);
        if per_area.is_empty() {
            per_area = p
                .areas
                .iter()
                .map(|a| Series {
                    label: a.name.clone(),
                    points: Vec::new(),
                })
                .collect();
        }
        match &o {
            PlanOutcome::Planned(pl) => {
                for (ai, row) in plan_rows(&d, &l, &p, pl, 15).into_iter().enumerate() {
                    let fp = pl.chosen[ai].map_or(0.0, |c| p.columns[c].f_p);
                    per_area[ai].points.push((sw.factors[i], fp));
                    let mut r = vec![f.clone(), "planned".into()];
                    r.extend(row);
                    rows.push(r);
                }
            }
            PlanOutcome::Infeasible(_) => {
                for (ai, area) in p.areas.iter().enumerate() {
                    per_area[ai].points.push((sw.factors[i], 0.0));
                    let mut r = vec![f.clone(), "infeasible".into()];
                    r.extend(uncovered_row(&l.map.name, &area.name));
                    rows.push(r);
                }
            }
        }
    }
    let text = csv_text(
        &[
            "factor", "status", "map", "area", "size", "robots", "types", "f_p", "log_f_p", "t_q_s",
        ],
        &rows,
    )?;
    write_output(a.plan.out.as_deref(), &text)?;
    if let Some(path) = &a.whatif.plot {
        let xi = a.plan.xi.unwrap_or(default_xi);
        let panel = Panel {
            title: format!(
                "plan: f_p of each area's team under {} x factor (0 = uncovered)",
                sw.label
            ),
            series: per_area,
            threshold: Some((xi, format!("xi = {xi}"))),
        };
        write_plot(path, &[panel], &format!("{} factor", sw.label))?;
    }
    Ok(Outcome::Found)
}

/// `whatif plan`'s table: baseline and degraded teams per area side by side.
fn plan_table(
    a: &WhatifPlan,
    db: &Database,
    (pb, ob): (&PlanProblem, &PlanOutcome),
    (pw, ow): (&PlanProblem, &PlanOutcome),
) -> String {
    let obj = |o: &PlanOutcome| match o {
        PlanOutcome::Planned(p) => format!("{:.6}", p.objective),
        PlanOutcome::Infeasible(_) => "infeasible".into(),
    };
    let team = |p: &PlanProblem, o: &PlanOutcome, ai: usize| -> [String; 2] {
        match o {
            PlanOutcome::Planned(pl) => {
                pl.chosen[ai].map_or(["uncovered".into(), "-".into()], |c| {
                    [
                        composition_label(db, &p.columns[c].composition),
                        format!("{:.4}", p.columns[c].f_p),
                    ]
                })
            }
            PlanOutcome::Infeasible(_) => ["infeasible".into(), "-".into()],
        }
    };
    let rows: Vec<Vec<String>> = pb
        .areas
        .iter()
        .enumerate()
        .map(|(ai, area)| {
            let mut r = vec![area.name.clone()];
            r.extend(team(pb, ob, ai));
            r.extend(team(pw, ow, ai));
            r
        })
        .collect();
    format!(
        "what if: {}\n{}  objective sum ln f_p: baseline {}, degraded {}\n",
        label(&a.whatif.degrade),
        table(
            &["area", "baseline team", "f_p", "degraded team", "f_p"],
            &rows,
            &[false, false, true, false, true],
            "  "
        ),
        obj(ob),
        obj(ow)
    )
}
