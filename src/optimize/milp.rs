//! The allocation MILP and its LP relaxation on good_lp (the only file that uses it).
//!
//! One binary column x_{T,c} per proficient (area, composition):
//! maximise Σ ln f_p(T, c) · x_{T,c}
//! subject to Σ_c x_{T,c} = 1 per area (≤ 1 when areas may stay uncovered) and
//! Σ_{T,c} c_t · x_{T,c} ≤ n_t per robot type t.

#![forbid(unsafe_code)]

use good_lp::{
    clarabel, constraint, microlp, variable, Constraint, DualValues, Expression, ProblemVariables,
    ResolutionError, Solution, SolutionStatus, SolutionWithDual, SolverModel, Variable,
    WithTimeLimit,
};

use crate::error::{Error, Result};

/// A set-packing model with one binary column per (area, team): the only thing the
/// solver sees, so this file does not depend on how a plan problem is built.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnModel {
    /// Area names (row labels for messages), one per area row.
    pub areas: Vec<String>,
    /// Capacity per resource (robots available per robot type).
    pub capacity: Vec<u32>,
    /// The columns.
    pub columns: Vec<ModelColumn>,
}

/// One column: a team for one area.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelColumn {
    /// The area row it covers.
    pub area: usize,
    /// Its objective weight (ln f_p).
    pub weight: f64,
    /// Units of each resource it uses.
    pub uses: Vec<u32>,
}

impl ColumnModel {
    fn area_columns(&self, area: usize) -> impl Iterator<Item = usize> + '_ {
        self.columns
            .iter()
            .enumerate()
            .filter(move |(_, c)| c.area == area)
            .map(|(i, _)| i)
    }
}

/// MILP solver backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SolverKind {
    /// microlp: pure Rust, the default.
    Microlp,
    /// HiGHS (cargo feature `highs`).
    Highs,
}

impl SolverKind {
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Microlp => "microlp",
            SolverKind::Highs => "highs",
        }
    }
}

/// How the solver stopped, reported honestly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    /// Proven optimal.
    Optimal,
    /// Stopped by the time limit: the best solution found, not proven optimal.
    TimeLimit,
    /// Stopped by the MIP gap: not proven optimal.
    GapLimit,
}

impl SolveStatus {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            SolveStatus::Optimal => "optimal",
            SolveStatus::TimeLimit => "time limit (not proven optimal)",
            SolveStatus::GapLimit => "gap limit (not proven optimal)",
        }
    }
}

/// Which objective to solve for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Cover every area; maximise Σ ln f_p.
    CoverAll,
    /// Maximise the number of covered areas (each at most once).
    MaxCoverage,
    /// Cover exactly `k` areas (each at most once); maximise Σ ln f_p.
    CoverExactly(usize),
}

/// A solver's answer, before verification.
#[derive(Debug, Clone, PartialEq)]
pub struct MilpSolution {
    /// Chosen column per problem area (`None` = uncovered).
    pub chosen: Vec<Option<usize>>,
    /// The solver's objective value.
    pub objective: f64,
    /// How it stopped.
    pub status: SolveStatus,
}

/// The LP relaxation's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct LpRelaxation {
    /// Its optimal objective: an upper bound on the MILP's.
    pub bound: f64,
    /// Dual price of each robot type's fleet constraint (indexed by type): the LP
    /// objective's gain per extra robot of that type, at the margin.
    pub duals: Vec<f64>,
}

struct LpModel {
    vars: ProblemVariables,
    x: Vec<Variable>,
    objective: Expression,
    constraints: Vec<Constraint>,
    fleet_rows: Vec<(usize, usize)>,
}

fn build(p: &ColumnModel, goal: Goal, integer: bool) -> LpModel {
    let mut vars = ProblemVariables::new();
    let x: Vec<Variable> = p
        .columns
        .iter()
        .map(|_| {
            let v = variable().min(0.0).max(1.0);
            vars.add(if integer { v.binary() } else { v })
        })
        .collect();
    let objective: Expression = match goal {
        Goal::MaxCoverage => x.iter().map(|&v| Expression::from(v)).sum(),
        _ => p.columns.iter().zip(&x).map(|(c, &v)| c.weight * v).sum(),
    };
    let mut constraints = Vec::new();
    for a in 0..p.areas.len() {
        let sum: Expression = p.area_columns(a).map(|i| Expression::from(x[i])).sum();
        constraints.push(match goal {
            Goal::CoverAll => constraint!(sum == 1.0),
            _ => constraint!(sum <= 1.0),
        });
    }
    if let Goal::CoverExactly(k) = goal {
        let all: Expression = x.iter().map(|&v| Expression::from(v)).sum();
        constraints.push(constraint!(all == k as f64));
    }
    let mut fleet_rows = Vec::new();
    for (t, &n) in p.capacity.iter().enumerate() {
        let used: Expression = p
            .columns
            .iter()
            .zip(&x)
            .filter(|(c, _)| c.uses[t] > 0)
            .map(|(c, &v)| f64::from(c.uses[t]) * v)
            .sum();
        if p.columns.iter().any(|c| c.uses[t] > 0) {
            fleet_rows.push((t, constraints.len()));
            constraints.push(constraint!(used <= f64::from(n)));
        }
    }
    LpModel {
        vars,
        x,
        objective,
        constraints,
        fleet_rows,
    }
}

fn status_of(s: SolutionStatus) -> SolveStatus {
    match s {
        SolutionStatus::Optimal => SolveStatus::Optimal,
        SolutionStatus::TimeLimit => SolveStatus::TimeLimit,
        SolutionStatus::GapLimit => SolveStatus::GapLimit,
    }
}

fn read_solution(
    p: &ColumnModel,
    x: &[Variable],
    sol: &impl Solution,
) -> Result<Vec<Option<usize>>> {
    let mut chosen = vec![None; p.areas.len()];
    for (i, &v) in x.iter().enumerate() {
        let val = sol.value(v);
        if (val - val.round()).abs() > 1e-6 {
            return Err(Error::request(format!(
                "solver returned a fractional value {val} for a binary column"
            )));
        }
        if val.round() == 1.0 {
            let a = p.columns[i].area;
            if chosen[a].is_some() {
                return Err(Error::request(format!(
                    "solver chose two teams for area {}",
                    p.areas[a]
                )));
            }
            chosen[a] = Some(i);
        }
    }
    Ok(chosen)
}

/// Solve the MILP for `goal`. `Ok(None)` when infeasible.
pub fn solve(
    p: &ColumnModel,
    goal: Goal,
    solver: SolverKind,
    time_limit_s: Option<f64>,
) -> Result<Option<MilpSolution>> {
    if p.columns.is_empty() {
        return Ok(match goal {
            Goal::CoverAll if !p.areas.is_empty() => None,
            Goal::CoverExactly(k) if k > 0 => None,
            _ => Some(MilpSolution {
                chosen: vec![None; p.areas.len()],
                objective: 0.0,
                status: SolveStatus::Optimal,
            }),
        });
    }
    let b = build(p, goal, true);
    let objective = b.objective.clone();
    let unsolved = b.vars.maximise(b.objective);
    let result = match solver {
        SolverKind::Microlp => {
            let mut m = unsolved.using(microlp);
            if let Some(t) = time_limit_s {
                m = m.with_time_limit(t);
            }
            for c in b.constraints {
                m.add_constraint(c);
            }
            m.solve().map(|s| {
                (
                    read_solution(p, &b.x, &s),
                    s.eval(&objective),
                    status_of(s.status()),
                )
            })
        }
        SolverKind::Highs => {
            solve_highs(p, unsolved, b.constraints, &b.x, &objective, time_limit_s)?
        }
    };
    match result {
        Ok((chosen, obj, status)) => Ok(Some(MilpSolution {
            chosen: chosen?,
            objective: obj,
            status,
        })),
        Err(ResolutionError::Infeasible) => Ok(None),
        Err(e) => Err(Error::request(format!("--solver {}: {e}", solver.name()))),
    }
}

type SolveResult =
    std::result::Result<(Result<Vec<Option<usize>>>, f64, SolveStatus), ResolutionError>;

#[cfg(feature = "highs")]
fn solve_highs(
    p: &ColumnModel,
    unsolved: good_lp::variable::UnsolvedProblem,
    constraints: Vec<Constraint>,
    x: &[Variable],
    objective: &Expression,
    time_limit_s: Option<f64>,
) -> Result<SolveResult> {
    let mut m = unsolved.using(good_lp::highs);
    m.set_verbose(false);
    // HiGHS stops at a 1e-4 relative gap by default: ask for a proven optimum.
    let mut m = m
        .set_mip_rel_gap(0.0)
        .map_err(|e| Error::request(format!("--solver highs: {e}")))?
        .set_mip_abs_gap(0.0)
        .map_err(|e| Error::request(format!("--solver highs: {e}")))?
        .set_threads(1);
    if let Some(t) = time_limit_s {
        m = m.set_time_limit(t);
    }
    for c in constraints {
        m.add_constraint(c);
    }
    Ok(m.solve().map(|s| {
        (
            read_solution(p, x, &s),
            s.eval(objective),
            status_of(s.status()),
        )
    }))
}

#[cfg(not(feature = "highs"))]
fn solve_highs(
    _p: &ColumnModel,
    _unsolved: good_lp::variable::UnsolvedProblem,
    _constraints: Vec<Constraint>,
    _x: &[Variable],
    _objective: &Expression,
    _time_limit_s: Option<f64>,
) -> Result<SolveResult> {
    Err(Error::request(
        "--solver highs: this binary was built without the `highs` feature \
         (cargo build --release --features highs; needs cmake and libclang-dev)",
    ))
}

/// The LP relaxation (x in [0, 1]) of `goal`, solved with clarabel, with the dual
/// prices of the fleet constraints. `None` when infeasible or when clarabel fails.
pub fn relax(p: &ColumnModel, goal: Goal) -> Option<LpRelaxation> {
    if p.columns.is_empty() {
        return None;
    }
    let b = build(p, goal, false);
    let objective = b.objective.clone();
    let mut m = b.vars.maximise(b.objective).using(clarabel);
    let refs: Vec<_> = b
        .constraints
        .into_iter()
        .map(|c| m.add_constraint(c))
        .collect();
    let mut sol = m.solve().ok()?;
    let bound = sol.eval(&objective);
    let dual = sol.compute_dual();
    let mut duals = vec![0.0; p.capacity.len()];
    for (t, row) in &b.fleet_rows {
        duals[*t] = dual.dual(refs[*row].clone());
    }
    Some(LpRelaxation { bound, duals })
}
