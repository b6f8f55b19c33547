//! What-if sweeps as typed values: the best team per area (`whatif teams --sweep`) and
//! every area's planned team (`whatif plan --sweep`) at each factor of a sweep, with the
//! curves their plots draw.

#![forbid(unsafe_code)]

use super::plan::{PlanJob, PlanQuery, PlanRow};
use super::teams::{TeamRow, TeamsJob};
use crate::db::{DataDir, Database, Scenario, Sweep};
use crate::error::Result;
use crate::optimize::PlanOutcome;
use crate::proficiency::{composition_label, Composition};

/// One area's best team at one factor of a `whatif teams --sweep`.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamsSweepRow {
    /// The sweep's factor at this step.
    pub factor: f64,
    /// Map name.
    pub map: String,
    /// Area name.
    pub area: String,
    /// The best team (`None`: no team of the requested sizes).
    pub best: Option<TeamRow>,
}

/// A curve of f_p against the sweep's factor.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepCurve {
    /// Area name.
    pub area: String,
    /// What the curve follows: a composition's label, or the area's name.
    pub label: String,
    /// (factor, f_p) at every step.
    pub points: Vec<(f64, f64)>,
}

/// `whatif teams --sweep` as values.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamsSweep {
    /// Per step, per area: the best team.
    pub rows: Vec<TeamsSweepRow>,
    /// Per area, the f_p at every step of each composition best at some step (in the
    /// order they first became best).
    pub curves: Vec<SweepCurve>,
}

/// The best team per area of `job` at every factor of `sweep`, applied on top of `base`
/// (the database with any fixed degradations).
pub fn teams_sweep(job: &TeamsJob, base: &Database, sweep: &Sweep) -> Result<TeamsSweep> {
    let mut rows = Vec::new();
    let mut best: Vec<Vec<Composition>> = vec![Vec::new(); job.areas.len()];
    let mut scorers: Vec<Vec<crate::proficiency::Scorer>> = Vec::new();
    for (i, &factor) in sweep.factors.iter().enumerate() {
        let mut d = base.clone();
        sweep.at(i).apply(&mut d)?;
        let results = job.rank_all(&d)?;
        for (ai, r) in results.iter().enumerate() {
            let top = r.ranking.teams.first();
            if let Some(t) = top {
                if !best[ai].contains(&t.composition) {
                    best[ai].push(t.composition.clone());
                }
            }
            rows.push(TeamsSweepRow {
                factor,
                map: job.map.name.clone(),
                area: r.area.name.clone(),
                best: top.map(|t| job.row(&d, r, t)),
            });
        }
        scorers.push(results.iter().map(|r| r.scorer.clone()).collect());
    }
    let mut curves = Vec::new();
    for (ai, &mi) in job.areas.iter().enumerate() {
        for comp in &best[ai] {
            curves.push(SweepCurve {
                area: job.map.areas[mi].name.clone(),
                label: composition_label(base, comp),
                points: scorers
                    .iter()
                    .zip(&sweep.factors)
                    .map(|(sc, &f)| (f, sc[ai].f_p(comp)))
                    .collect(),
            });
        }
    }
    Ok(TeamsSweep { rows, curves })
}

/// One step of a `whatif plan --sweep`: the plan at the factor, or that none exists.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSweepStep {
    /// The sweep's factor at this step.
    pub factor: f64,
    /// Whether a plan exists at this step.
    pub planned: bool,
    /// One row per area (uncovered rows when no plan exists).
    pub rows: Vec<PlanRow>,
}

/// `whatif plan --sweep` as values.
#[derive(Debug, Clone)]
pub struct PlanSweep {
    /// The model that scored every step.
    pub model: crate::proficiency::ModelChoice,
    /// Every step.
    pub steps: Vec<PlanSweepStep>,
    /// Per area, its team's f_p at every step (0 when uncovered or infeasible).
    pub curves: Vec<SweepCurve>,
}

/// The plan of `q` at every factor of `sweep`, applied on top of `base`.
pub fn plan_sweep(
    q: &PlanQuery,
    data: &DataDir,
    scenario: &Scenario,
    base: &Database,
    sweep: &Sweep,
) -> Result<PlanSweep> {
    let mut steps = Vec::new();
    let mut curves: Vec<SweepCurve> = Vec::new();
    let mut model = None;
    for (i, &factor) in sweep.factors.iter().enumerate() {
        let mut d = base.clone();
        sweep.at(i).apply(&mut d)?;
        let job = PlanJob::load(q, &d, data, scenario)?;
        model.get_or_insert_with(|| job.model.clone());
        let (problem, outcome) = job.solve(&d)?;
        if curves.is_empty() {
            curves = problem
                .areas
                .iter()
                .map(|a| SweepCurve {
                    area: a.name.clone(),
                    label: a.name.clone(),
                    points: Vec::new(),
                })
                .collect();
        }
        let (planned, rows) = match &outcome {
            PlanOutcome::Planned(p) => (true, job.rows(&d, &problem, p)),
            PlanOutcome::Infeasible(_) => (
                false,
                problem
                    .areas
                    .iter()
                    .map(|a| PlanRow::uncovered(&job.map.name, &a.name))
                    .collect(),
            ),
        };
        for (c, r) in curves.iter_mut().zip(&rows) {
            c.points.push((factor, r.f_p));
        }
        steps.push(PlanSweepStep {
            factor,
            planned,
            rows,
        });
    }
    Ok(PlanSweep {
        model: model.unwrap_or_default(),
        steps,
        curves,
    })
}

/// Which side of a what-if comparison a result is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhatIfSide {
    /// The data as given.
    Baseline,
    /// With the requested degradations.
    Degraded,
}

impl WhatIfSide {
    /// Both sides, in output order.
    pub const BOTH: [WhatIfSide; 2] = [WhatIfSide::Baseline, WhatIfSide::Degraded];

    /// Its name in outputs (the `scenario` column).
    pub fn name(self) -> &'static str {
        match self {
            WhatIfSide::Baseline => "baseline",
            WhatIfSide::Degraded => "degraded",
        }
    }
}

/// `whatif teams` without a sweep: every area's ranking before and after the degradation.
pub struct TeamsWhatIf<'a> {
    /// The rankings on the data as given.
    pub baseline: Vec<super::AreaResult<'a>>,
    /// The rankings with the degradations.
    pub degraded: Vec<super::AreaResult<'a>>,
}

impl TeamsWhatIf<'_> {
    /// The rankings of one side.
    pub fn side(&self, side: WhatIfSide) -> &[super::AreaResult<'_>] {
        match side {
            WhatIfSide::Baseline => &self.baseline,
            WhatIfSide::Degraded => &self.degraded,
        }
    }

    /// Every ranked team of both sides as rows (baseline first), each scored on its
    /// side's database.
    pub fn rows(
        &self,
        job: &TeamsJob,
        base: &Database,
        degraded: &Database,
    ) -> Vec<(WhatIfSide, TeamRow)> {
        WhatIfSide::BOTH
            .iter()
            .flat_map(|&side| {
                let d = if side == WhatIfSide::Baseline {
                    base
                } else {
                    degraded
                };
                job.rows(d, self.side(side))
                    .into_iter()
                    .map(move |r| (side, r))
            })
            .collect()
    }

    /// Whether every area keeps a proficient team when degraded (the command's answer).
    pub fn degraded_proficient(&self) -> bool {
        self.degraded.iter().all(|x| x.ranking.any_proficient())
    }
}

/// The rankings of `job` on `base` and on `degraded`.
pub fn teams_whatif<'a>(
    job: &'a TeamsJob,
    base: &Database,
    degraded: &Database,
) -> Result<TeamsWhatIf<'a>> {
    Ok(TeamsWhatIf {
        baseline: job.rank_all(base)?,
        degraded: job.rank_all(degraded)?,
    })
}

/// One plan solved: the job (its request and model), its problem and the outcome.
pub struct SolvedPlan {
    /// The checked request and what it loaded.
    pub job: PlanJob,
    /// The problem the solver saw.
    pub problem: crate::optimize::PlanProblem,
    /// The solver's outcome.
    pub outcome: PlanOutcome,
}

impl SolvedPlan {
    /// The plan of `q` on `db`.
    pub fn solve(
        q: &PlanQuery,
        db: &Database,
        data: &DataDir,
        scenario: &Scenario,
    ) -> Result<Self> {
        let job = PlanJob::load(q, db, data, scenario)?;
        let (problem, outcome) = job.solve(db)?;
        Ok(Self {
            job,
            problem,
            outcome,
        })
    }

    /// One row per area of the plan (none when infeasible), scored on `db`.
    pub fn rows(&self, db: &Database) -> Vec<PlanRow> {
        match &self.outcome {
            PlanOutcome::Planned(p) => self.job.rows(db, &self.problem, p),
            PlanOutcome::Infeasible(_) => Vec::new(),
        }
    }
}

/// `whatif plan` without a sweep: the plan before and after the degradation.
pub struct PlanWhatIf {
    /// The plan on the data as given.
    pub baseline: SolvedPlan,
    /// The plan with the degradations.
    pub degraded: SolvedPlan,
}

/// The plan of `q` on `base` and on `degraded`. A baseline that cannot be planned is the
/// caller's to refuse (bad input) before reading the degraded side.
pub fn plan_whatif(
    q: &PlanQuery,
    data: &DataDir,
    scenario: &Scenario,
    base: &Database,
    degraded: &Database,
) -> Result<PlanWhatIf> {
    Ok(PlanWhatIf {
        baseline: SolvedPlan::solve(q, base, data, scenario)?,
        degraded: SolvedPlan::solve(q, degraded, data, scenario)?,
    })
}
