//! The planner's answers as typed values, for every front end (the CLI formats them, the
//! Python package returns them): one team's proficiency per area ([`team_proficiency`]),
//! the ranking of a fleet's subsets ([`teams`]), one team per area ([`plan_areas`]).

#![forbid(unsafe_code)]

mod plan;
mod score;
mod teams;
mod whatif;

pub use plan::{infeasible_line, plan_areas, why_text, PlanAnswer, PlanJob, PlanQuery, PlanRow};

pub use score::{team_proficiency, TeamScore, TeamScoreRequest};
pub use teams::{
    size_label, teams, term_rows, AreaResult, TeamRow, TeamsAnswer, TeamsJob, TeamsRequest, TermRow,
};
pub use whatif::{
    plan_sweep, plan_whatif, teams_sweep, teams_whatif, PlanSweep, PlanSweepStep, PlanWhatIf,
    SolvedPlan, SweepCurve, TeamsSweep, TeamsSweepRow, TeamsWhatIf, WhatIfSide,
};
