//! `plan`: one team per area from a fleet (the MILP of `crate::optimize`), as typed rows.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use crate::db::{DataDir, Database, Fleet, Map, Scenario};
use crate::error::{Error, Result};
use crate::optimize::{
    assign_ids, plan, Plan, PlanOutcome, PlanProblem, PlanRequest, SolverKind, TravelTable,
    Uncovered,
};
use crate::proficiency::{check_xi, ModelChoice, ModelKind};

/// What to plan: the options of `mixrl plan`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanQuery {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Scenario config (`None`: the defaults).
    pub config: Option<PathBuf>,
    /// Map with a depot: a bundled name or a path.
    pub map: String,
    /// Fleet: a bundled name or a path.
    pub fleet: String,
    /// Areas to cover (empty: every area of the map).
    pub areas: Vec<String>,
    /// Team sizes per area, (smallest, largest) (`None`: max(q, the scenario's
    /// `team.min_size`) ..= its `team.max_size`; a `kmax` alone sets the largest).
    pub size: Option<(u32, u32)>,
    /// Largest team per area, `--kmax` (the old spelling of `--size`'s upper end).
    pub kmax: Option<u32>,
    /// ξ (`None`: the scenario's).
    pub xi: Option<f64>,
    /// Response time constant τ, s (`None`: the scenario's).
    pub tau: Option<f64>,
    /// MILP solver.
    pub solver: SolverKind,
    /// Stop the MILP after this many seconds.
    pub time_limit: Option<f64>,
    /// Leave areas that cannot be covered out instead of failing.
    pub allow_uncovered: bool,
    /// The scoring model.
    pub model: ModelKind,
    /// The calibrated table or fitted parameter file (`None`: the data directory's).
    pub table: Option<PathBuf>,
}

impl PlanQuery {
    /// `mixrl plan`'s defaults on `map` with `fleet`.
    pub fn new(map: &str, fleet: &str) -> Self {
        Self {
            data_dir: None,
            config: None,
            map: map.to_string(),
            fleet: fleet.to_string(),
            areas: Vec::new(),
            size: None,
            kmax: None,
            xi: None,
            tau: None,
            solver: SolverKind::Microlp,
            time_limit: None,
            allow_uncovered: false,
            model: ModelKind::V1,
            table: None,
        }
    }

    /// The `areas` as indices into `map.areas` (every area when none is given).
    fn area_indices(&self, map: &Map) -> Result<Vec<usize>> {
        if self.areas.is_empty() {
            return Ok((0..map.areas.len()).collect());
        }
        let mut v = Vec::new();
        for name in &self.areas {
            let i = map.area_index(name, "--area")?;
            if v.contains(&i) {
                return Err(Error::request(format!("--area: '{name}' is listed twice")));
            }
            v.push(i);
        }
        Ok(v)
    }
}

/// A validated planning request with everything loaded.
pub struct PlanJob {
    /// The map.
    pub map: Map,
    /// The fleet.
    pub fleet: Fleet,
    /// Travel times from the depot.
    pub travel: TravelTable,
    /// The optimizer's request.
    pub request: PlanRequest,
    /// MILP solver.
    pub solver: SolverKind,
    /// MILP time limit, s.
    pub time_limit_s: Option<f64>,
    /// The scoring model.
    pub model: ModelChoice,
}

/// The option that set the largest team: `--size`, or its old spelling `--kmax`.
fn size_option(q: &PlanQuery) -> &'static str {
    if q.size.is_none() && q.kmax.is_some() {
        "--kmax"
    } else {
        "--size"
    }
}

/// τ, k_max and the time limit of `q`, checked; returns (τ, k_max, min size).
fn checked_sizes(q: &PlanQuery, scenario: &Scenario) -> Result<(f64, u32, u32)> {
    let quorum = scenario.model.quorum;
    let tau_s = match q.tau {
        Some(t) if t.is_nan() || t <= 0.0 => {
            return Err(Error::request(format!("--tau: {t} must be greater than 0")))
        }
        Some(t) => t,
        None => scenario.model.tau_s,
    };
    let opt = size_option(q);
    let kmax = q
        .size
        .map(|s| s.1)
        .or(q.kmax)
        .unwrap_or(scenario.team.max_size);
    if kmax < quorum {
        return Err(Error::request(format!(
            "{opt}: {kmax} is smaller than the quorum q = {quorum}"
        )));
    }
    let min_size = match q.size {
        Some((lo, _)) if lo < quorum => {
            return Err(Error::request(format!(
                "--size: {lo} is smaller than the quorum q = {quorum} (no smaller team can capture)"
            )))
        }
        Some((lo, hi)) if lo > hi => {
            return Err(Error::request(format!(
                "--size: {lo}..{hi} is an empty range"
            )))
        }
        Some((lo, _)) => lo,
        None => scenario.team.min_size.max(quorum),
    };
    if kmax < min_size {
        return Err(Error::request(format!(
            "{opt}: {kmax} is smaller than team.min_size {min_size}"
        )));
    }
    if let Some(t) = q.time_limit {
        if !t.is_finite() || t <= 0.0 || t > crate::limits::MAX_TIME_LIMIT_S {
            return Err(Error::request(format!(
                "--time-limit: {t} must be a positive number of seconds up to {}",
                crate::limits::MAX_TIME_LIMIT_S
            )));
        }
    }
    Ok((tau_s, kmax, min_size))
}

impl PlanJob {
    /// Check `q` against the data (errors name the CLI's options, which are also the
    /// Python keywords) and load what the plan needs.
    pub fn load(q: &PlanQuery, db: &Database, data: &DataDir, scenario: &Scenario) -> Result<Self> {
        let map = data.map(&q.map, db)?;
        let fleet = data.fleet(&q.fleet, db)?;
        let xi =
            q.xi.map_or(Ok(scenario.model.xi), |x| check_xi(x, "--xi"))?;
        let (tau_s, kmax, min_size) = checked_sizes(q, scenario)?;
        if (q.kmax.is_some() || q.size.is_some()) && kmax as usize > fleet.len() {
            return Err(Error::request(format!(
                "{}: {kmax} is more than fleet '{}' has robots ({})",
                size_option(q),
                fleet.name,
                fleet.len()
            )));
        }
        let areas = q.area_indices(&map)?;
        let travel = TravelTable::new(&map, db)?;
        let model = ModelChoice::load(
            q.model,
            q.table.as_deref(),
            data,
            db,
            min_size as usize,
            kmax as usize,
        )?;
        // The options were checked above with their own names; the request checks again.
        let request = PlanRequest::new(areas, (min_size, kmax), xi, scenario.model.quorum, tau_s)?;
        Ok(PlanJob {
            model,
            request: if q.allow_uncovered {
                request.allowing_uncovered()
            } else {
                request
            },
            map,
            fleet,
            travel,
            solver: q.solver,
            time_limit_s: q.time_limit,
        })
    }

    /// The planning problem on database `db`, scored by the job's model.
    pub fn problem(&self, db: &Database) -> Result<PlanProblem> {
        PlanProblem::new_with_model(
            db,
            &self.map,
            &self.travel,
            &self.fleet,
            self.request.clone(),
            self.model.model(),
        )
    }

    /// The problem on `db` and the solver's outcome.
    pub fn solve(&self, db: &Database) -> Result<(PlanProblem, PlanOutcome)> {
        let p = self.problem(db)?;
        let o = plan(&p, self.solver, self.time_limit_s)?;
        Ok((p, o))
    }

    /// One row per area of `problem` under plan `p` (ranked with `db`).
    pub fn rows(&self, db: &Database, problem: &PlanProblem, p: &Plan) -> Vec<PlanRow> {
        let members = assign_ids(problem, &self.fleet, &p.chosen);
        let robots = self.fleet.robots();
        problem
            .areas
            .iter()
            .enumerate()
            .map(|(ai, area)| match p.chosen[ai] {
                Some(ci) => {
                    let c = &problem.columns[ci];
                    PlanRow {
                        map: self.map.name.clone(),
                        area: area.name.clone(),
                        size: c.composition.size() as usize,
                        robots: members[ai].iter().map(|&i| robots[i].id.clone()).collect(),
                        types: members[ai]
                            .iter()
                            .map(|&i| db.robot(robots[i].robot).name.clone())
                            .collect(),
                        f_p: c.f_p,
                        log_f_p: c.log_f_p,
                        t_q_s: c.t_q_s,
                        f_p_area: Some(c.f_p_area),
                    }
                }
                None => PlanRow::uncovered(&self.map.name, &area.name),
            })
            .collect()
    }
}

/// One area's team in a plan: the columns of `mixrl plan --format csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRow {
    /// Map name.
    pub map: String,
    /// Area name.
    pub area: String,
    /// Team size (0: left uncovered).
    pub size: usize,
    /// Robot ids (fleet ids).
    pub robots: Vec<String>,
    /// Their type names, in the order of `robots`.
    pub types: Vec<String>,
    /// f_p with the response factor (0 when uncovered).
    pub f_p: f64,
    /// ln f_p (−∞ when uncovered).
    pub log_f_p: f64,
    /// Time until q of the team reach the area, s (∞ when uncovered).
    pub t_q_s: f64,
    /// The area's f_p without the response factor (`None` when uncovered).
    pub f_p_area: Option<f64>,
}

impl PlanRow {
    /// The row of an area without a team.
    pub fn uncovered(map: &str, area: &str) -> Self {
        Self {
            map: map.to_string(),
            area: area.to_string(),
            size: 0,
            robots: Vec::new(),
            types: Vec::new(),
            f_p: 0.0,
            log_f_p: f64::NEG_INFINITY,
            t_q_s: f64::INFINITY,
            f_p_area: None,
        }
    }
}

/// The answer of [`plan_areas`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlanAnswer {
    /// The model that scored every team, and where its parameters came from.
    pub model: String,
    /// One row per requested area.
    pub rows: Vec<PlanRow>,
    /// The objective, Σ ln f_p over covered areas.
    pub objective: f64,
    /// The solver's status name.
    pub status: &'static str,
    /// Areas left uncovered (with `allow_uncovered`) and why.
    pub uncovered: Vec<(String, String)>,
}

/// Plan `q`; a request that cannot cover every area (without `allow_uncovered`) is an
/// error naming every area and its reason.
pub fn plan_areas(q: &PlanQuery) -> Result<PlanAnswer> {
    let data = DataDir::resolve(q.data_dir.as_deref())?;
    let db = data.database()?;
    let scenario = match &q.config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    let job = PlanJob::load(q, &db, &data, &scenario)?;
    let (problem, outcome) = job.solve(&db)?;
    match outcome {
        PlanOutcome::Infeasible(why) => {
            Err(Error::request(infeasible_line(&job.map, &problem, &why)))
        }
        PlanOutcome::Planned(p) => Ok(PlanAnswer {
            model: job.model.description(),
            rows: job.rows(&db, &problem, &p),
            objective: p.objective,
            status: p.status.name(),
            uncovered: p
                .uncovered
                .iter()
                .map(|u| (problem.areas[u.area].name.clone(), why_text(&problem, u)))
                .collect(),
        }),
    }
}

fn sig6(x: f64) -> String {
    crate::analysis::fmt_sig(x, 6)
}

/// Why area `u` is left uncovered, in words.
pub fn why_text(problem: &PlanProblem, u: &Uncovered) -> String {
    let xi = problem.request.xi;
    if !u.proficient_alone {
        return format!(
            "best f_p {} <= xi {xi} even with the whole fleet",
            sig6(u.best_alone)
        );
    }
    let left: Vec<String> = u
        .left
        .iter()
        .enumerate()
        .filter(|&(t, &n)| n > 0 || problem.avail[t] > 0)
        .map(|(t, &n)| format!("{n} {}", problem.type_name(t)))
        .collect();
    let then = match u.best_left {
        Some(f) => format!("best f_p {} <= xi {xi} with the robots left", sig6(f)),
        None => format!(
            "no team of {}..{} can be formed from the robots left",
            problem.request.min_size, problem.request.max_size
        ),
    };
    format!(
        "proficient alone (best f_p {}), but the covered areas' teams leave {}: {then}",
        sig6(u.best_alone),
        left.join(", ")
    )
}

/// Why `plan` cannot cover every area, as one line: the areas, then each one's reason.
pub fn infeasible_line(map: &Map, problem: &PlanProblem, why: &[Uncovered]) -> String {
    let names: Vec<&str> = why
        .iter()
        .map(|u| problem.areas[u.area].name.as_str())
        .collect();
    let reasons: Vec<String> = why
        .iter()
        .map(|u| format!("{}: {}", problem.areas[u.area].name, why_text(problem, u)))
        .collect();
    format!(
        "{}: cannot cover every area ({} cannot be covered; --allow-uncovered leaves them out): {}",
        map.name,
        names.join(", "),
        reasons.join("; ")
    )
}
