//! # mixrl
//!
//! Proficiency-constrained heterogeneous UAV/UGV teaming after the Mix-RL paper
//! ("Proficiency Constrained Multi-Agent Reinforcement Learning for
//! Environment-Adaptive Multi UAV-UGV Teaming"). Robots' speed and sensing change with
//! terrain; a team's proficiency f_p for a task area is a product over the area's
//! terrains; a team is proficient when f_p > ξ.
//!
//! The pipeline, lower layers first (a module uses only those above it):
//!
//! | module | owns |
//! | --- | --- |
//! | [`error`] | the error type; every error names file, line and field |
//! | [`db`] | terrains, robot types, capabilities, maps, fleets, the scenario config |
//! | [`proficiency`] | the model v1: f_eta, f_p, ξ |
//! | [`optimize`] | ranking subsets for one area, travel times, the multi-area MILP |
//! | [`sim`] | the rapier2d pursuit-evasion world, scripted policies, batches, calibration (beside `optimize`, never importing it) |
//! | [`analysis`] | plots, the map SVG, statistics |
//! | [`marl`] | the training environment for front ends (the Python package): one world or a parallel batch, flat buffers |
//! | [`cli`] | the `mixrl` command line |
//!
//! ```
//! use mixrl::db::DataDir;
//! use mixrl::optimize::{rank, RankRequest};
//! use mixrl::proficiency::{AreaProfile, Scorer};
//!
//! let data = DataDir::resolve(None)?;
//! let db = data.database()?;
//! let map = data.map("student_center", &db)?;
//! let fleet = data.fleet("paper", &db)?;
//! let area = &map.areas[0];
//! let scorer = Scorer::new(&db, AreaProfile::new(&map, area, &db), 2);
//! let best = rank(&scorer, &fleet, &RankRequest { min_size: 2, max_size: 2, xi: 0.25, top: 1 })?;
//! // Covered ground blinds the drones: the best pair includes a Husky.
//! assert!(best.teams[0].types(&fleet, &db).contains(&"husky"));
//! # Ok::<(), mixrl::error::Error>(())
//! ```

#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod analysis;
pub mod cli;
pub mod db;
pub mod error;
pub mod experiment;
pub mod limits;
pub mod marl;
pub mod optimize;
pub mod proficiency;
pub mod query;
pub mod rl;
pub mod sim;

/// The README's Rust example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
