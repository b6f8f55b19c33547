//! `mixrl plan`: split a fleet over several areas (MILP), with marginal values.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::common::{
    degraded, fmt_sig, fmt_time, parse_all, parse_size, scored_csv, table, whatif_label,
    write_output, write_plot, CommonArgs, Format, ModelChoice, ModelKind, WhatIf,
};
use super::Outcome;
use crate::analysis::{Panel, Series};
use crate::db::{Database, Map, Scenario, Sweep};
use crate::error::Error;
use crate::optimize::{marginals, plan, Marginal, Plan, PlanOutcome, PlanProblem, SolverKind};
use crate::proficiency::composition_label;
use crate::query::{infeasible_line, why_text, PlanJob, PlanQuery, PlanRow, WhatIfSide};

/// Arguments shared by `plan` and `whatif plan`.
#[derive(Debug, Clone, Args)]
pub(crate) struct PlanArgs {
    /// Map with a [depot]: a bundled name or a path
    #[arg(long, default_value = "campus")]
    pub map: String,
    /// Fleet: a bundled name or a path
    #[arg(long, default_value = "campus")]
    pub fleet: String,
    /// Areas to cover, comma-separated or repeated [default: every area of the map]
    #[arg(
        long = "area",
        alias = "areas",
        value_delimiter = ',',
        value_name = "A,B,.."
    )]
    pub areas: Vec<String>,
    /// Team sizes per area, N or MIN..MAX [default: max(q, team.min_size)..team.max_size, 2..4]
    #[arg(long, value_name = "N|MIN..MAX", conflicts_with = "kmax")]
    pub size: Option<String>,
    /// The largest team per area only (the old spelling of --size MIN..K)
    #[arg(long, value_name = "K", hide = true)]
    pub kmax: Option<u32>,
    /// Proficiency threshold ξ (overrides model.xi)
    #[arg(long, value_name = "X")]
    pub xi: Option<f64>,
    /// Response time constant τ in seconds (overrides model.tau_s)
    #[arg(long, value_name = "S")]
    pub tau: Option<f64>,
    /// MILP solver
    #[arg(long, value_enum, default_value = "microlp")]
    pub solver: SolverKind,
    /// Stop the MILP after this many seconds (the status then says so)
    #[arg(long, value_name = "S")]
    pub time_limit: Option<f64>,
    /// Leave areas that cannot be covered out (as many covered as possible) instead of failing
    #[arg(long)]
    pub allow_uncovered: bool,
    /// Proficiency model: v1, calibrated or fitted (as `teams --model`)
    #[arg(long, value_enum, default_value = "v1")]
    pub model: ModelKind,
    /// Calibrated table, or with --model fitted the parameter file [default: the data directory's]
    #[arg(long, value_name = "PATH")]
    pub table: Option<PathBuf>,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Arguments of `mixrl plan`.
#[derive(Debug, Args)]
pub(crate) struct PlanCmd {
    #[command(flatten)]
    plan: PlanArgs,
    /// Also report, per robot type, the optimal objective's change with one more and one
    /// fewer robot (re-solved) and the LP relaxation's dual price (with --format csv:
    /// the marginal table instead of the plan)
    #[arg(long)]
    marginal: bool,
}

impl PlanArgs {
    /// The library's request.
    pub(crate) fn query(&self) -> anyhow::Result<PlanQuery> {
        let size = match &self.size {
            Some(s) => {
                let (lo, hi) = parse_size(s)?;
                let small = |x: usize| {
                    u32::try_from(x)
                        .map_err(|_| Error::request(format!("--size: {x} is too large")))
                };
                Some((small(lo)?, small(hi)?))
            }
            None => None,
        };
        Ok(PlanQuery {
            data_dir: self.common.data_dir.clone(),
            config: self.common.config.clone(),
            map: self.map.clone(),
            fleet: self.fleet.clone(),
            areas: self.areas.clone(),
            size,
            kmax: self.kmax,
            xi: self.xi,
            tau: self.tau,
            solver: self.solver,
            time_limit: self.time_limit,
            allow_uncovered: self.allow_uncovered,
            model: self.model,
            table: self.table.clone(),
        })
    }

    /// Check the arguments against the data and build the request.
    pub fn load(
        &self,
        db: &Database,
        data: &crate::db::DataDir,
        scenario: &Scenario,
    ) -> anyhow::Result<PlanJob> {
        Ok(PlanJob::load(&self.query()?, db, data, scenario)?)
    }
}

pub(crate) fn run(a: PlanCmd) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.plan.out.as_deref()])?;
    let (data, db, scenario) = a.plan.common.load()?;
    let l = a.plan.load(&db, &data, &scenario)?;
    let problem = l.problem(&db)?;
    let t0 = Instant::now();
    let outcome = plan(&problem, l.solver, l.time_limit_s)?;
    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
    match outcome {
        // An infeasible request is an error (exit 2), on one line with every reason.
        PlanOutcome::Infeasible(why) => {
            Err(Error::request(infeasible_line(&l.map, &problem, &why)).into())
        }
        PlanOutcome::Planned(p) => {
            let text = if a.marginal {
                let police: Vec<usize> = db
                    .robot_ids()
                    .filter(|&r| r != db.target())
                    .map(|r| r.index())
                    .collect();
                let m = marginals(&problem, &p, &police, l.solver, l.time_limit_s)?;
                match a.plan.format {
                    Format::Csv => marginal_csv(&problem, &m, &l.model)?,
                    Format::Table => format!(
                        "{}\n{}",
                        plan_table(&db, &l, &problem, &p, solve_ms),
                        marginal_table(&problem, &m)
                    ),
                }
            } else {
                match a.plan.format {
                    Format::Csv => plan_csv(&db, &l, &problem, &p)?,
                    Format::Table => plan_table(&db, &l, &problem, &p, solve_ms),
                }
            };
            write_output(a.plan.out.as_deref(), &text)?;
            for u in &p.uncovered {
                eprintln!(
                    "mixrl: {}/{}: left uncovered: {}",
                    l.map.name,
                    problem.areas[u.area].name,
                    why_text(&problem, u)
                );
            }
            Ok(Outcome::Found)
        }
    }
}

pub(crate) fn report_infeasible(
    map: &Map,
    problem: &PlanProblem,
    why: &[crate::optimize::Uncovered],
) {
    let names: Vec<&str> = why
        .iter()
        .map(|u| problem.areas[u.area].name.as_str())
        .collect();
    eprintln!(
        "mixrl: {}: cannot cover every area ({} cannot be covered; --allow-uncovered leaves them out)",
        map.name,
        names.join(", ")
    );
    for u in why {
        eprintln!(
            "mixrl: {}/{}: {}",
            map.name,
            problem.areas[u.area].name,
            why_text(problem, u)
        );
    }
}

/// One row per area as text: map, area, size, robots, types, f_p, log_f_p, t_q_s, the
/// numbers to `sig` significant digits.
pub(crate) fn plan_rows(
    db: &Database,
    l: &PlanJob,
    problem: &PlanProblem,
    p: &Plan,
    sig: usize,
) -> Vec<Vec<String>> {
    l.rows(db, problem, p)
        .iter()
        .map(|r| plan_cells(r, sig))
        .collect()
}

/// A plan row's cells, the numbers to `sig` significant digits.
pub(crate) fn plan_cells(r: &PlanRow, sig: usize) -> Vec<String> {
    let log = if r.log_f_p == f64::NEG_INFINITY {
        "-inf".to_string()
    } else {
        fmt_sig(r.log_f_p, sig)
    };
    let f_p = if r.size == 0 {
        "0".to_string()
    } else {
        fmt_sig(r.f_p, sig)
    };
    vec![
        r.map.clone(),
        r.area.clone(),
        r.size.to_string(),
        r.robots.join("+"),
        r.types.join("+"),
        f_p,
        log,
        fmt_time(r.t_q_s, sig),
    ]
}

fn plan_csv(db: &Database, l: &PlanJob, problem: &PlanProblem, p: &Plan) -> anyhow::Result<String> {
    scored_csv(
        &[
            "map", "area", "size", "robots", "types", "f_p", "log_f_p", "t_q_s",
        ],
        &plan_rows(db, l, problem, p, 15),
        &l.model,
    )
}

/// The first line of `plan`'s table: the problem and the fleet.
fn plan_header(db: &Database, l: &PlanJob, problem: &PlanProblem) -> String {
    let r = &problem.request;
    let counts = l.fleet.type_counts(db);
    let fleet_summary: Vec<String> = db
        .robot_ids()
        .filter(|t| counts[t.index()] > 0)
        .map(|t| format!("{} {}", counts[t.index()], db.robot(t).name))
        .collect();
    format!(
        "{}: {} areas; fleet {} ({}); q = {}, team size {}..{}, xi = {}, tau = {} s; depot [{}, {}]\n",
        l.map.name,
        problem.areas.len(),
        l.fleet.name,
        fleet_summary.join(", "),
        r.quorum,
        r.min_size,
        r.max_size,
        r.xi,
        r.tau_s,
        l.travel.depot.x,
        l.travel.depot.y
    )
}

pub(crate) fn plan_table(
    db: &Database,
    l: &PlanJob,
    problem: &PlanProblem,
    p: &Plan,
    solve_ms: f64,
) -> String {
    let mut s = plan_header(db, l, problem);
    let rows: Vec<Vec<String>> = l
        .rows(db, problem, p)
        .into_iter()
        .zip(&p.chosen)
        .map(|(row, c)| {
            let f_area = c.map_or("-".to_string(), |ci| {
                format!("{:.4}", problem.columns[ci].f_p_area)
            });
            let resp = c.map_or("-".to_string(), |ci| {
                format!(
                    "{:.4}",
                    problem.columns[ci].f_p / problem.columns[ci].f_p_area
                )
            });
            let f = c.map_or("uncovered".to_string(), |ci| {
                format!("{:.4}", problem.columns[ci].f_p)
            });
            vec![
                row.area,
                row.size.to_string(),
                row.robots.join("+"),
                row.types.join("+"),
                f_area,
                fmt_time(row.t_q_s, 4),
                resp,
                f,
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "area",
            "size",
            "robots",
            "types",
            "f_p area",
            "t_q s",
            "exp(-t_q/tau)",
            "f_p",
        ],
        &rows,
        &[false, true, false, false, true, true, true, true],
        "  ",
    ));
    let lp =
        p.lp.as_ref()
            .map_or("not available".to_string(), |lp| format!("{:.6}", lp.bound));
    s.push_str(&format!(
        "  objective sum ln f_p = {:.6} (product of f_p {:.6}); status {} ({}); LP relaxation bound {lp} (clarabel)\n",
        p.objective,
        p.objective.exp(),
        p.status.name(),
        l.solver.name(),
    ));
    s.push_str(&format!(
        "  {} proficient (area, composition) columns; solve {:.1} ms; solution re-verified against the model\n",
        problem.columns.len(),
        solve_ms
    ));
    s + &l.model.scored_by() + "\n"
}

fn fmt_delta(d: Option<(i64, f64)>, allow_uncovered: bool) -> String {
    match d {
        None => "infeasible".into(),
        Some((dc, dv)) if allow_uncovered && dc != 0 => format!("{dc:+} areas, {dv:+.6}"),
        Some((_, dv)) => format!("{dv:+.6} (x{:.4})", dv.exp()),
    }
}

fn marginal_table(problem: &PlanProblem, m: &[Marginal]) -> String {
    let au = problem.request.allow_uncovered;
    let rows: Vec<Vec<String>> = m
        .iter()
        .map(|x| {
            vec![
                problem.type_name(x.robot_type).to_string(),
                x.count.to_string(),
                fmt_delta(x.plus, au),
                if x.count == 0 {
                    "-".into()
                } else {
                    fmt_delta(x.minus, au)
                },
                x.dual.map_or("-".into(), |d| format!("{d:.6}")),
            ]
        })
        .collect();
    format!(
        "Marginal values: change of the optimal sum ln f_p (and the factor on the product of f_p)\n{}",
        table(
            &["robot type", "in fleet", "one more", "one fewer", "LP dual"],
            &rows,
            &[false, true, true, true, true],
            "  ",
        )
    )
}

fn marginal_csv(
    problem: &PlanProblem,
    m: &[Marginal],
    model: &ModelChoice,
) -> anyhow::Result<String> {
    let opt = |d: Option<(i64, f64)>, i: usize| match d {
        None => String::new(),
        Some((c, v)) => {
            if i == 0 {
                fmt_sig(v, 15)
            } else {
                c.to_string()
            }
        }
    };
    let rows: Vec<Vec<String>> = m
        .iter()
        .map(|x| {
            vec![
                problem.type_name(x.robot_type).to_string(),
                x.count.to_string(),
                opt(x.plus, 0),
                opt(x.plus, 1),
                opt(x.minus, 0),
                opt(x.minus, 1),
                x.dual.map_or(String::new(), |d| fmt_sig(d, 15)),
            ]
        })
        .collect();
    scored_csv(
        &[
            "robot_type",
            "count",
            "delta_objective_plus_one",
            "delta_covered_plus_one",
            "delta_objective_minus_one",
            "delta_covered_minus_one",
            "lp_dual",
        ],
        &rows,
        model,
    )
}
/// Arguments of `mixrl whatif plan`.
#[derive(Debug, Args)]
pub(crate) struct WhatifPlan {
    #[command(flatten)]
    plan: PlanArgs,
    #[command(flatten)]
    whatif: WhatIf,
}

/// `mixrl whatif plan`: the plan with degraded capabilities beside the baseline.
pub(crate) fn run_whatif(a: WhatifPlan) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.plan.out.as_deref(), a.whatif.plot.as_deref()])?;
    let (data, db, scenario) = a.plan.common.load()?;
    let (specs, sweep) = parse_all(&a.whatif, &db)?;
    let deg = degraded(&db, &specs)?;
    if let Some(sw) = sweep {
        return plan_sweep(&a, &data, &scenario, &deg, &sw);
    }
    let w = crate::query::plan_whatif(&a.plan.query()?, &data, &scenario, &db, &deg)?;
    let (b, d) = (&w.baseline, &w.degraded);
    // A request that cannot be planned at all is bad input, as for `plan` (exit 2); a
    // degraded fleet that cannot cover the areas is an answer ("no", exit 1).
    if let PlanOutcome::Infeasible(why) = &b.outcome {
        return Err(Error::request(format!(
            "{} (before any degradation)",
            infeasible_line(&b.job.map, &b.problem, why)
        ))
        .into());
    }
    let text = match a.plan.format {
        Format::Csv => {
            let rows: Vec<Vec<String>> = [
                (WhatIfSide::Baseline, b, &db),
                (WhatIfSide::Degraded, d, &deg),
            ]
            .iter()
            .flat_map(|(side, solved, data)| {
                solved.rows(data).into_iter().map(move |r| {
                    let mut x = vec![side.name().to_string()];
                    x.extend(plan_cells(&r, 15));
                    x
                })
            })
            .collect();
            scored_csv(
                &[
                    "scenario", "map", "area", "size", "robots", "types", "f_p", "log_f_p", "t_q_s",
                ],
                &rows,
                &b.job.model,
            )?
        }
        Format::Table => {
            whatif_table(&a, &db, (&b.problem, &b.outcome), (&d.problem, &d.outcome))
                + &b.job.model.scored_by()
                + "\n"
        }
    };
    write_output(a.plan.out.as_deref(), &text)?;
    Ok(match &d.outcome {
        PlanOutcome::Planned(_) => Outcome::Found,
        PlanOutcome::Infeasible(why) => {
            report_infeasible(&d.job.map, &d.problem, why);
            Outcome::NotFound
        }
    })
}

/// `whatif plan --sweep`: every area's team at every step, as CSV, and the plot.
fn plan_sweep(
    a: &WhatifPlan,
    data: &crate::db::DataDir,
    scenario: &crate::db::Scenario,
    deg: &Database,
    sw: &Sweep,
) -> anyhow::Result<Outcome> {
    let result = crate::query::plan_sweep(&a.plan.query()?, data, scenario, deg, sw)?;
    let mut rows = Vec::new();
    for step in &result.steps {
        for row in &step.rows {
            let status = if step.planned {
                "planned"
            } else {
                "infeasible"
            };
            let mut r = vec![step.factor.to_string(), status.to_string()];
            r.extend(plan_cells(row, 15));
            rows.push(r);
        }
    }
    let header = [
        "factor", "status", "map", "area", "size", "robots", "types", "f_p", "log_f_p", "t_q_s",
    ];
    let text = match a.plan.format {
        Format::Csv => scored_csv(&header, &rows, &result.model)?,
        Format::Table => format!(
            "what if: {}, every area's team at each factor\n{}{}\n",
            sw.label,
            table(
                &header,
                &rows,
                &[true, false, false, false, true, false, false, true, true, true],
                "  "
            ),
            result.model.scored_by()
        ),
    };
    write_output(a.plan.out.as_deref(), &text)?;
    if let Some(path) = &a.whatif.plot {
        let xi = a.plan.xi.unwrap_or(scenario.model.xi);
        let series = result
            .curves
            .into_iter()
            .map(|c| Series {
                label: c.label,
                points: c.points,
            })
            .collect();
        let panel = Panel {
            title: format!(
                "plan: f_p of each area's team under {} x factor (0 = uncovered)",
                sw.label
            ),
            series,
            threshold: Some((xi, format!("xi = {xi}"))),
        };
        write_plot(path, &[panel], &format!("{} factor", sw.label))?;
    }
    Ok(Outcome::Found)
}

/// `whatif plan`'s table: baseline and degraded teams per area side by side.
fn whatif_table(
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
        whatif_label(&a.whatif.degrade),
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
