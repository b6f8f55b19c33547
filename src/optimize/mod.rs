//! The optimizer: ranking robot subsets for one area ([`rank`]), travel times from
//! the depot ([`TravelTable`]), and splitting a fleet over several areas with a MILP
//! ([`plan`]), its LP relaxation and marginal values.
//!
//! Uses [`crate::db`] and [`crate::proficiency`]. Ranking is exhaustive over type
//! compositions (robots of one type are interchangeable for the model), then each
//! composition is expanded to concrete robot ids only as far as the requested
//! top-K needs, so the cost is the number of compositions, not of subsets.
//! good_lp stays in `milp.rs`.
//!
//! ```
//! use mixrl::db::DataDir;
//! use mixrl::optimize::{rank, RankRequest};
//! use mixrl::proficiency::{AreaProfile, Scorer};
//! let data = DataDir::resolve(None).unwrap();
//! let db = data.database().unwrap();
//! let map = data.map("risman_plaza", &db).unwrap();
//! let fleet = data.fleet("paper", &db).unwrap();
//! let scorer = Scorer::new(&db, AreaProfile::new(&map, &map.areas[0], &db), 2);
//! let r = rank(&scorer, &fleet, &RankRequest { min_size: 2, max_size: 2, xi: 0.25, top: 1 }).unwrap();
//! assert_eq!(r.teams[0].ids(&fleet), vec!["police1", "police2"]); // firefly + iris
//! ```

#![forbid(unsafe_code)]

mod milp;
mod plan;
mod rank;
mod travel;

pub use milp::{
    relax, solve, ColumnModel, Goal, LpRelaxation, MilpSolution, ModelColumn, SolveStatus,
    SolverKind,
};
pub use plan::{
    assign_ids, marginals, plan, Column, Marginal, Plan, PlanArea, PlanOutcome, PlanProblem,
    PlanRequest, Uncovered,
};
pub(crate) use rank::compositions;
pub use rank::{rank, RankRequest, RankedTeam, Ranking, SubsetCount};
pub use travel::TravelTable;
