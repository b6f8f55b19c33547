//! Analysis: reports and plots (plotters stays in `plot.rs`).
//!
//! Uses the layers below it: the optimizer's what-if sweeps, learned-versus-optimized
//! agreement, statistics over seeds, plots.

mod compare;
mod mapsvg;
mod plot;
mod stats;

pub use compare::{
    agreement, optimizer_choice, scripted_subset_episode, Agreement, OptimizerChoice,
};
pub use mapsvg::{map_svg, robot_colour, terrain_colour};
pub use plot::{line_chart_svg, Panel, Series};
pub use stats::{mean_ci, pearson, ranks, spearman, t975, MeanCi};
