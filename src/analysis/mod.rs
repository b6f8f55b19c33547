//! Analysis: reports and plots (plotters stays in `plot.rs`).
//!
//! Uses the layers below it: the optimizer's what-if sweeps, learned-versus-optimized
//! agreement, statistics over seeds, plots.

#![forbid(unsafe_code)]

mod compare;
mod mapsvg;
mod plot;
mod replayview;
mod report;
pub mod robust;
mod seeds;
mod stats;
mod text;

pub use compare::{
    agreement, optimizer_choice, scripted_subset_episode, Agreement, OptimizerChoice,
};
pub use mapsvg::{agent_colour, map_png, map_rgb, map_svg, terrain_colour};
pub use plot::{
    band_chart_png, band_chart_svg, bar_chart_png, bar_chart_svg, dot_chart_png, dot_chart_svg,
    line_chart_svg, BandPanel, BandSeries, DotGroup, DotPanel, Panel, Series, AXIS_LIMIT,
};
pub use replayview::{replay_html, replay_svg, MAX_FRAMES};
pub use report::{
    condition, conditions, curves, curves_csv, curves_png, curves_svg, curves_svg_along,
    distinct_runs, engagement_by_type, merged_episodes_csv, read_run, CurvePoint, RunData,
};
pub use seeds::{
    improvement_csv, profile_panels, robust_csv, robust_files, robust_text, run_metric,
    seed_figures, seed_panels, summarize as summarize_seeds, Metric, SeedSummary, SeedValues,
    IMPROVEMENT_HEADER, ROBUST_HEADER,
};
pub use stats::{kendall_tau_b, mean_ci, pearson, ranks, share_ci, spearman, t975, MeanCi};
pub use text::{csv_num, fmt_sig, table};
