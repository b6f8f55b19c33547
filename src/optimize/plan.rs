//! Multi-area fleet planning: the columns (area, composition) of the allocation
//! problem, verification of a solution, and a brute-force oracle.
//!
//! Maximise Σ_T log f_p(T, S_T) with one team per area (q ≤ |S_T| ≤ k_max), each
//! robot in at most one team, every covered area proficient (f_p > ξ), where f_p
//! includes the response factor exp(−t_(q)/τ) of the travel from the depot.

#![forbid(unsafe_code)]

use crate::db::{Database, Fleet, Map};
use crate::error::{Error, Result};
use crate::proficiency::{response_factor, AreaProfile, Composition, Model, Scorer};

use super::milp::{
    relax, solve, ColumnModel, Goal, LpRelaxation, ModelColumn, SolveStatus, SolverKind,
};
use super::rank::compositions;
use super::travel::TravelTable;

/// What to plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRequest {
    /// Map area indices to cover, in the order given.
    pub areas: Vec<usize>,
    /// Smallest team (at least q).
    pub min_size: u32,
    /// Largest team, k_max.
    pub max_size: u32,
    /// Proficiency threshold ξ.
    pub xi: f64,
    /// Capture quorum q.
    pub quorum: u32,
    /// Response time constant τ in seconds.
    pub tau_s: f64,
    /// Leave areas that cannot be covered out (covering as many as possible) instead of failing.
    pub allow_uncovered: bool,
}

impl PlanRequest {
    /// A request, checked: see [`PlanRequest::validate`].
    ///
    /// # Errors
    /// As [`PlanRequest::validate`].
    pub fn new(
        areas: Vec<usize>,
        sizes: (u32, u32),
        xi: f64,
        quorum: u32,
        tau_s: f64,
    ) -> Result<Self> {
        let r = Self {
            areas,
            min_size: sizes.0,
            max_size: sizes.1,
            xi,
            quorum,
            tau_s,
            allow_uncovered: false,
        };
        r.validate()?;
        Ok(r)
    }

    /// The same request, leaving areas that cannot be covered out instead of failing.
    pub fn allowing_uncovered(self) -> Self {
        Self {
            allow_uncovered: true,
            ..self
        }
    }

    /// Check what every plan needs: a quorum of at least 1, sizes q ≤ min ≤ max, ξ in
    /// [0, 1), τ > 0 (∞: no response factor) and no area twice.
    ///
    /// # Errors
    /// A request error naming the field that fails.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::request(format!("plan request: {m}")));
        if self.quorum == 0 {
            return bad("quorum 0: a capture needs at least one robot".into());
        }
        if self.min_size < self.quorum || self.max_size < self.min_size {
            return bad(format!(
                "team sizes {}..{} must satisfy quorum {} <= min <= max",
                self.min_size, self.max_size, self.quorum
            ));
        }
        crate::proficiency::check_xi(self.xi, "plan request: xi")?;
        if self.tau_s.is_nan() || self.tau_s <= 0.0 {
            return bad(format!("tau_s {} must be greater than 0", self.tau_s));
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(a) = self.areas.iter().find(|&&a| !seen.insert(a)) {
            return bad(format!("area {a} is listed twice"));
        }
        Ok(())
    }
}

/// One candidate (area, composition) with its score.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Index into [`PlanProblem::areas`].
    pub area: usize,
    /// The team's composition.
    pub composition: Composition,
    /// f_p of the area alone (model v1, no travel).
    pub f_p_area: f64,
    /// t_(q): the q-th smallest travel time of the team, seconds.
    pub t_q_s: f64,
    /// f_p including the response factor exp(−t_(q)/τ).
    pub f_p: f64,
    /// ln f_p, the column's objective coefficient.
    pub log_f_p: f64,
}

/// One area of the problem.
#[derive(Debug, Clone)]
pub struct PlanArea {
    /// Index into the map's areas.
    pub map_area: usize,
    /// Name.
    pub name: String,
    scorer: Scorer,
    times: Vec<f64>,
}

/// The allocation problem: areas, robots available per type, proficient columns.
#[derive(Debug, Clone)]
pub struct PlanProblem {
    /// The areas to cover.
    pub areas: Vec<PlanArea>,
    /// Robots available per robot type index.
    pub avail: Vec<u32>,
    /// Every proficient (area, composition) drawable from `avail`.
    pub columns: Vec<Column>,
    /// The request.
    pub request: PlanRequest,
    type_names: Vec<String>,
}

impl PlanArea {
    /// An area scored by `scorer`, with `times[t]` the travel time of robot type index
    /// `t` from the depot (∞ when unreachable). `map_area` is only carried along.
    pub fn new(map_area: usize, name: impl Into<String>, scorer: Scorer, times: Vec<f64>) -> Self {
        Self {
            map_area,
            name: name.into(),
            scorer,
            times,
        }
    }
}

impl PlanProblem {
    /// A problem from prepared areas and robots available per type index.
    pub fn from_areas(
        db: &Database,
        areas: Vec<PlanArea>,
        avail: Vec<u32>,
        request: PlanRequest,
    ) -> crate::error::Result<Self> {
        let type_names = db.robots().iter().map(|r| r.name.clone()).collect();
        Self::from_parts(areas, avail, request, type_names)
    }

    /// Build the problem for `fleet` on `map`.
    ///
    /// # Errors
    /// More compositions per area than [`crate::limits::MAX_COMPOSITIONS`].
    pub fn new(
        db: &Database,
        map: &Map,
        travel: &TravelTable,
        fleet: &Fleet,
        request: PlanRequest,
    ) -> crate::error::Result<Self> {
        Self::new_with_model(db, map, travel, fleet, request, &Model::V1)
    }

    /// [`PlanProblem::new`] with every area scored by `model` (the calibrated or the
    /// fitted model instead of v1).
    ///
    /// # Errors
    /// As [`PlanProblem::new`], and an area index outside the map's.
    pub fn new_with_model(
        db: &Database,
        map: &Map,
        travel: &TravelTable,
        fleet: &Fleet,
        request: PlanRequest,
        model: &Model,
    ) -> Result<Self> {
        if let Some(&ai) = request.areas.iter().find(|&&ai| ai >= map.areas.len()) {
            return Err(Error::request(format!(
                "plan request: area {ai} is outside map '{}' ({} areas)",
                map.name,
                map.areas.len()
            )));
        }
        let areas = request
            .areas
            .iter()
            .map(|&ai| {
                let a = &map.areas[ai];
                let scorer = Scorer::new(db, AreaProfile::new(map, a, db), request.quorum);
                PlanArea {
                    map_area: ai,
                    name: a.name.clone(),
                    scorer: scorer.with_model(model.clone()),
                    times: travel.area_times(ai).to_vec(),
                }
            })
            .collect();
        let type_names = db.robots().iter().map(|r| r.name.clone()).collect();
        Self::from_parts(areas, fleet.type_counts(db), request, type_names)
    }

    fn from_parts(
        areas: Vec<PlanArea>,
        avail: Vec<u32>,
        request: PlanRequest,
        type_names: Vec<String>,
    ) -> crate::error::Result<Self> {
        request.validate()?;
        let per_area = crate::limits::composition_count(
            &avail,
            request.min_size as usize,
            request.max_size as usize,
        );
        let all = per_area.saturating_mul(areas.len() as u128);
        if all > crate::limits::MAX_COMPOSITIONS {
            return Err(crate::error::Error::request(format!(
                "plan: {} areas × {per_area} compositions of sizes {}..={} is more than the limit {} (narrow --kmax, the areas or the fleet)",
                areas.len(),
                request.min_size,
                request.max_size,
                crate::limits::MAX_COMPOSITIONS
            )));
        }
        let mut p = Self {
            areas,
            avail,
            columns: Vec::new(),
            request,
            type_names,
        };
        p.columns = p.generate_columns(&p.avail.clone(), true);
        if p.columns.len() > crate::limits::MAX_PLAN_COLUMNS {
            return Err(crate::error::Error::request(format!(
                "plan: {} proficient columns, more than the limit {} (raise --xi, narrow --kmax, the areas or the fleet)",
                p.columns.len(),
                crate::limits::MAX_PLAN_COLUMNS
            )));
        }
        Ok(p)
    }

    /// The same problem with `avail` robots per type (for marginal values).
    pub fn with_avail(&self, avail: Vec<u32>) -> crate::error::Result<Self> {
        Self::from_parts(
            self.areas.clone(),
            avail,
            self.request.clone(),
            self.type_names.clone(),
        )
    }

    /// Name of robot type index `t`.
    pub fn type_name(&self, t: usize) -> &str {
        &self.type_names[t]
    }

    /// Score composition `comp` for problem area `area`.
    pub fn score(&self, area: usize, comp: &Composition) -> Column {
        let a = &self.areas[area];
        let f_p_area = a.scorer.f_p(comp);
        let team_times: Vec<f64> = comp
            .counts()
            .iter()
            .enumerate()
            .flat_map(|(t, &n)| std::iter::repeat_n(a.times[t], n as usize))
            .collect();
        let mut sorted = team_times.clone();
        sorted.sort_by(|x, y| x.total_cmp(y));
        let q = self.request.quorum as usize;
        let t_q_s = sorted.get(q - 1).copied().unwrap_or(f64::INFINITY);
        let f_p = f_p_area * response_factor(&team_times, self.request.quorum, self.request.tau_s);
        Column {
            area,
            composition: comp.clone(),
            f_p_area,
            t_q_s,
            f_p,
            log_f_p: f_p.ln(),
        }
    }

    fn generate_columns(&self, avail: &[u32], proficient_only: bool) -> Vec<Column> {
        let comps = compositions(
            avail,
            self.request.min_size as usize,
            self.request.max_size as usize,
        );
        let mut out = Vec::new();
        for area in 0..self.areas.len() {
            for c in &comps {
                let col = self.score(area, c);
                if !proficient_only || col.f_p > self.request.xi {
                    out.push(col);
                }
            }
        }
        out
    }

    /// The best team for problem area `area` drawable from `avail` robots (proficient
    /// or not), or `None` when no team of an allowed size can be formed.
    pub fn best_with(&self, area: usize, avail: &[u32]) -> Option<Column> {
        let comps = compositions(
            avail,
            self.request.min_size as usize,
            self.request.max_size as usize,
        );
        comps.iter().map(|c| self.score(area, c)).max_by(|a, b| {
            a.f_p
                .total_cmp(&b.f_p)
                .then(b.composition.size().cmp(&a.composition.size()))
        })
    }

    /// The problem as the solver's plain column model.
    pub fn column_model(&self) -> ColumnModel {
        ColumnModel {
            areas: self.areas.iter().map(|a| a.name.clone()).collect(),
            capacity: self.avail.clone(),
            columns: self
                .columns
                .iter()
                .map(|c| ModelColumn {
                    area: c.area,
                    weight: c.log_f_p,
                    uses: c.composition.counts().to_vec(),
                })
                .collect(),
        }
    }

    /// Indices of the columns of problem area `area`.
    pub fn area_columns(&self, area: usize) -> impl Iterator<Item = usize> + '_ {
        self.columns
            .iter()
            .enumerate()
            .filter(move |(_, c)| c.area == area)
            .map(|(i, _)| i)
    }

    /// Robots left per type after the teams `chosen` (column per area, `None` = uncovered).
    pub fn left_after(&self, chosen: &[Option<usize>]) -> Vec<u32> {
        let mut left = self.avail.clone();
        for c in chosen.iter().flatten() {
            for (t, &n) in self.columns[*c].composition.counts().iter().enumerate() {
                left[t] = left[t].saturating_sub(n);
            }
        }
        left
    }

    /// Check a solution independently of the solver: one proficient column of the right
    /// area and size per covered area, the fleet respected, and the objective
    /// recomputed from the model. Returns the recomputed objective Σ ln f_p.
    pub fn verify(&self, chosen: &[Option<usize>], claimed: f64) -> Result<f64, String> {
        if chosen.len() != self.areas.len() {
            return Err(format!(
                "{} choices for {} areas",
                chosen.len(),
                self.areas.len()
            ));
        }
        let mut used = vec![0u32; self.avail.len()];
        let mut objective = 0.0;
        for (ai, c) in chosen.iter().enumerate() {
            let Some(ci) = *c else {
                if self.request.allow_uncovered {
                    continue;
                }
                return Err(format!("area {} is not covered", self.areas[ai].name));
            };
            let col = self
                .columns
                .get(ci)
                .ok_or_else(|| format!("no column {ci}"))?;
            if col.area != ai {
                return Err(format!(
                    "column {ci} belongs to another area than {}",
                    self.areas[ai].name
                ));
            }
            let size = col.composition.size();
            if size < self.request.min_size || size > self.request.max_size {
                return Err(format!(
                    "team of {size} for {} outside the size bounds",
                    self.areas[ai].name
                ));
            }
            let fresh = self.score(ai, &col.composition);
            if fresh.f_p.is_nan() || fresh.f_p <= self.request.xi {
                return Err(format!(
                    "team for {} has f_p {} <= xi",
                    self.areas[ai].name, fresh.f_p
                ));
            }
            for (t, &n) in col.composition.counts().iter().enumerate() {
                used[t] += n;
            }
            objective += fresh.log_f_p;
        }
        for (t, (&u, &a)) in used.iter().zip(&self.avail).enumerate() {
            if u > a {
                return Err(format!("{u} {} used, {a} available", self.type_names[t]));
            }
        }
        let tol = 1e-7 * objective.abs().max(1.0);
        if (objective - claimed).abs() > tol {
            return Err(format!(
                "objective {claimed} reported, {objective} recomputed"
            ));
        }
        Ok(objective)
    }

    /// Exact optimum by enumerating every assignment (for small instances and tests):
    /// `(areas covered, Σ ln f_p, choice per area)`, most areas covered first (only all
    /// of them unless `allow_uncovered`), then the largest objective. `None` when
    /// infeasible.
    pub fn brute_force(&self) -> Option<(usize, f64, Vec<Option<usize>>)> {
        let per_area: Vec<Vec<usize>> = (0..self.areas.len())
            .map(|a| self.area_columns(a).collect())
            .collect();
        let mut best: Option<(usize, f64, Vec<Option<usize>>)> = None;
        let mut cur = Vec::new();
        let mut left = self.avail.clone();
        self.bf(0, &per_area, &mut left, &mut cur, 0, 0.0, &mut best);
        best
    }

    #[allow(clippy::too_many_arguments)]
    fn bf(
        &self,
        a: usize,
        per_area: &[Vec<usize>],
        left: &mut Vec<u32>,
        cur: &mut Vec<Option<usize>>,
        covered: usize,
        obj: f64,
        best: &mut Option<(usize, f64, Vec<Option<usize>>)>,
    ) {
        if a == per_area.len() {
            let better = match best {
                None => true,
                Some((bc, bo, _)) => covered > *bc || (covered == *bc && obj > *bo),
            };
            if better {
                *best = Some((covered, obj, cur.clone()));
            }
            return;
        }
        for &ci in &per_area[a] {
            let counts = self.columns[ci].composition.counts();
            if counts.iter().zip(left.iter()).all(|(n, l)| n <= l) {
                for (t, &n) in counts.iter().enumerate() {
                    left[t] -= n;
                }
                cur.push(Some(ci));
                self.bf(
                    a + 1,
                    per_area,
                    left,
                    cur,
                    covered + 1,
                    obj + self.columns[ci].log_f_p,
                    best,
                );
                cur.pop();
                for (t, &n) in counts.iter().enumerate() {
                    left[t] += n;
                }
            }
        }
        if self.request.allow_uncovered {
            cur.push(None);
            self.bf(a + 1, per_area, left, cur, covered, obj, best);
            cur.pop();
        }
    }
}

/// Fleet robots for each chosen team: per area in order, the lowest ids of each type
/// not yet used. Returns indices into [`Fleet::robots`], ascending per team.
pub fn assign_ids(
    problem: &PlanProblem,
    fleet: &Fleet,
    chosen: &[Option<usize>],
) -> Vec<Vec<usize>> {
    let mut used = vec![false; fleet.len()];
    chosen
        .iter()
        .map(|c| {
            let Some(ci) = c else { return Vec::new() };
            let mut members = Vec::new();
            for (t, &n) in problem.columns[*ci].composition.counts().iter().enumerate() {
                let mut need = n;
                for (i, r) in fleet.robots().iter().enumerate() {
                    if need == 0 {
                        break;
                    }
                    if !used[i] && r.robot.index() == t {
                        used[i] = true;
                        members.push(i);
                        need -= 1;
                    }
                }
            }
            members.sort_unstable();
            members
        })
        .collect()
}

/// An area that cannot be covered, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Uncovered {
    /// Index into [`PlanProblem::areas`].
    pub area: usize,
    /// The best f_p of any allowed team drawn from the whole fleet.
    pub best_alone: f64,
    /// Whether that team is proficient (then the area fails only together with the others).
    pub proficient_alone: bool,
    /// Robots left per type after the covered areas' teams.
    pub left: Vec<u32>,
    /// The best f_p of a team drawn from `left` (`None`: no team of an allowed size).
    pub best_left: Option<f64>,
}

/// A verified plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Chosen column per problem area (`None` = left uncovered).
    pub chosen: Vec<Option<usize>>,
    /// Σ ln f_p over covered areas, recomputed from the model.
    pub objective: f64,
    /// How the solver stopped.
    pub status: SolveStatus,
    /// Areas left out (only with `allow_uncovered`).
    pub uncovered: Vec<Uncovered>,
    /// The LP relaxation of the final model (covered areas fixed), when clarabel solved it.
    pub lp: Option<LpRelaxation>,
}

/// The answer of [`plan`].
#[derive(Debug, Clone, PartialEq)]
pub enum PlanOutcome {
    /// A verified plan.
    Planned(Plan),
    /// Not every area can be covered (and `allow_uncovered` is off).
    Infeasible(Vec<Uncovered>),
}

fn explain_uncovered(p: &PlanProblem, chosen: &[Option<usize>]) -> Vec<Uncovered> {
    let left = p.left_after(chosen);
    chosen
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_none())
        .map(|(a, _)| {
            let alone = p.best_with(a, &p.avail).map_or(0.0, |c| c.f_p);
            Uncovered {
                area: a,
                best_alone: alone,
                proficient_alone: alone > p.request.xi,
                best_left: p.best_with(a, &left).map(|c| c.f_p),
                left: left.clone(),
            }
        })
        .collect()
}

/// Solve `problem`, verify the answer independently and explain what cannot be covered.
///
/// # Errors
/// A solver failure, or a solution that fails verification.
pub fn plan(
    problem: &PlanProblem,
    solver: SolverKind,
    time_limit_s: Option<f64>,
) -> crate::error::Result<PlanOutcome> {
    let model = problem.column_model();
    let (sol, goal) = if problem.request.allow_uncovered {
        let cover = solve(&model, Goal::MaxCoverage, solver, time_limit_s)?
            .expect("covering nothing is always feasible");
        let k = cover.chosen.iter().flatten().count();
        let goal = Goal::CoverExactly(k);
        let mut best =
            solve(&model, goal, solver, time_limit_s)?.expect("a cover of k areas exists");
        if cover.status != SolveStatus::Optimal {
            best.status = cover.status;
        }
        (best, goal)
    } else {
        match solve(&model, Goal::CoverAll, solver, time_limit_s)? {
            Some(s) => (s, Goal::CoverAll),
            None => {
                let cover = solve(&model, Goal::MaxCoverage, solver, time_limit_s)?
                    .expect("covering nothing is always feasible");
                let k = cover.chosen.iter().flatten().count();
                let best = solve(&model, Goal::CoverExactly(k), solver, time_limit_s)?
                    .expect("a cover of k areas exists");
                return Ok(PlanOutcome::Infeasible(explain_uncovered(
                    problem,
                    &best.chosen,
                )));
            }
        }
    };
    let objective = problem.verify(&sol.chosen, sol.objective).map_err(|e| {
        crate::error::Error::request(format!("--solver {}: invalid solution: {e}", solver.name()))
    })?;
    let lp = relax(&model, goal);
    Ok(PlanOutcome::Planned(Plan {
        uncovered: explain_uncovered(problem, &sol.chosen),
        chosen: sol.chosen,
        objective,
        status: sol.status,
        lp,
    }))
}

/// What one robot more or fewer of a type is worth.
#[derive(Debug, Clone, PartialEq)]
pub struct Marginal {
    /// Robot type index.
    pub robot_type: usize,
    /// Robots of that type in the fleet.
    pub count: u32,
    /// Change of the optimal objective Σ ln f_p with one more (`None`: infeasible).
    /// With `allow_uncovered`, also the change in covered areas.
    pub plus: Option<(i64, f64)>,
    /// The same with one fewer (`None`: infeasible or no robot to remove).
    pub minus: Option<(i64, f64)>,
    /// The LP relaxation's dual price on the type's fleet constraint.
    pub dual: Option<f64>,
}

/// Marginal values of every police robot type by re-solving with one more and one fewer.
pub fn marginals(
    problem: &PlanProblem,
    base: &Plan,
    police_types: &[usize],
    solver: SolverKind,
    time_limit_s: Option<f64>,
) -> crate::error::Result<Vec<Marginal>> {
    let covered = |p: &Plan| p.chosen.iter().flatten().count() as i64;
    let mut out = Vec::new();
    for &t in police_types {
        let delta = |d: i64| -> crate::error::Result<Option<(i64, f64)>> {
            let n = i64::from(problem.avail[t]) + d;
            if n < 0 {
                return Ok(None);
            }
            let mut avail = problem.avail.clone();
            avail[t] = n as u32;
            let p2 = problem.with_avail(avail)?;
            Ok(match plan(&p2, solver, time_limit_s)? {
                PlanOutcome::Planned(pl) => {
                    Some((covered(&pl) - covered(base), pl.objective - base.objective))
                }
                PlanOutcome::Infeasible(_) => None,
            })
        };
        let plus = delta(1)?;
        let minus = delta(-1)?;
        out.push(Marginal {
            robot_type: t,
            count: problem.avail[t],
            plus,
            minus,
            dual: base.lp.as_ref().map(|lp| lp.duals[t]),
        });
    }
    Ok(out)
}
