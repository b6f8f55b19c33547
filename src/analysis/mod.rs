//! Analysis: reports and plots (plotters stays in `plot.rs`).
//!
//! Uses the layers below it; for now it draws the what-if sweeps of the optimizer.
//! Learning curves and engagement statistics come with the training issues.

mod mapsvg;
mod plot;
mod stats;

pub use mapsvg::{map_svg, robot_colour, terrain_colour};
pub use plot::{line_chart_svg, Panel, Series};
pub use stats::{mean_ci, pearson, ranks, spearman, t975, MeanCi};
