//! Tables over seeds for the experiments (`reproduce`, `report`): per condition and
//! metric the per-seed values, the mean with its t interval (the paper's estimator), the
//! IQM and the mean with stratified bootstrap intervals, and for every ordered pair of
//! conditions the probability of improvement P(A > B) with its bootstrap interval.

#![forbid(unsafe_code)]

use super::plot::{
    band_chart_png, band_chart_svg, dot_chart_png, dot_chart_svg, BandPanel, BandSeries, DotGroup,
    DotPanel,
};
use super::robust::{improvement, iqm_ci, mean_boot_ci, profile, Bootstrap, Estimate};
use super::stats::{mean_ci, share_ci, MeanCi};
use super::text::{csv_num, fmt_sig, table};
use crate::error::{Error, Result};

/// One metric's per-seed values of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedValues {
    /// The condition.
    pub condition: String,
    /// (seed, value) per run.
    pub values: Vec<(u64, f64)>,
}

/// One metric over the conditions: its name, whether it is a rate in [0, 1], and the
/// values.
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    /// Column name (`eval_success`, `mean_train_reward`, ...).
    pub name: String,
    /// A rate in [0, 1] (printed in %).
    pub rate: bool,
    /// Per condition.
    pub conditions: Vec<SeedValues>,
}

/// A rate metric from (condition, seed, value) rows, conditions in order of first
/// appearance; rows whose value is NaN (undefined, such as P(sum r*) without a capture)
/// are left out.
pub fn run_metric(name: &str, rows: &[(String, u64, f64)]) -> Metric {
    let mut conditions: Vec<SeedValues> = Vec::new();
    for (c, seed, v) in rows.iter().filter(|r| !r.2.is_nan()) {
        match conditions.iter_mut().find(|s| &s.condition == c) {
            Some(s) => s.values.push((*seed, *v)),
            None => conditions.push(SeedValues {
                condition: c.clone(),
                values: vec![(*seed, *v)],
            }),
        }
    }
    Metric {
        name: name.to_string(),
        rate: true,
        conditions,
    }
}

/// The estimators of one condition's metric.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedSummary {
    /// Student-t interval of the mean (the paper's estimator).
    pub t: MeanCi,
    /// Bootstrap interval of the mean.
    pub mean: Estimate,
    /// IQM with its bootstrap interval.
    pub iqm: Estimate,
}

fn vals(s: &SeedValues) -> Vec<f64> {
    s.values.iter().map(|v| v.1).collect()
}

/// The estimators of `s` under bootstrap `b` (the t-interval of a `rate` cut to [0, 1]).
pub fn summarize(s: &SeedValues, b: &Bootstrap, rate: bool) -> SeedSummary {
    let v = vals(s);
    let tasks = vec![v.clone()];
    SeedSummary {
        t: if rate { share_ci(&v) } else { mean_ci(&v) },
        mean: mean_boot_ci(&tasks, b),
        iqm: iqm_ci(&tasks, b),
    }
}

/// Header of [`robust_csv`].
pub const ROBUST_HEADER: &str = "metric,condition,seeds,per_seed,mean,mean_t95_low,mean_t95_high,mean_boot95_low,mean_boot95_high,iqm,iqm_boot95_low,iqm_boot95_high";

/// Header of [`improvement_csv`].
pub const IMPROVEMENT_HEADER: &str =
    "metric,condition_a,condition_b,p_a_beats_b,p_boot95_low,p_boot95_high";

/// `robust.csv`: a row per metric and condition; `per_seed` is `seed:value` joined by `;`.
pub fn robust_csv(metrics: &[Metric], b: &Bootstrap) -> String {
    let mut out = format!("{ROBUST_HEADER}\n");
    for m in metrics {
        for c in &m.conditions {
            let s = summarize(c, b, m.rate);
            let per: Vec<String> = c
                .values
                .iter()
                .map(|(k, v)| format!("{k}:{}", csv_num(*v)))
                .collect();
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{}\n",
                m.name,
                c.condition,
                c.values.len(),
                per.join(";"),
                csv_num(s.t.mean),
                csv_num(s.t.low()),
                csv_num(s.t.high()),
                csv_num(s.mean.ci.low),
                csv_num(s.mean.ci.high),
                csv_num(s.iqm.point),
                csv_num(s.iqm.ci.low),
                csv_num(s.iqm.ci.high)
            ));
        }
    }
    out
}

/// Up to this many conditions, every ordered pair is compared (P(A > B)); past it, each
/// condition against the first only, so the tables grow linearly with the conditions.
pub const ALL_PAIRS_UP_TO: usize = 8;

/// The conditions every condition of `m` is compared with: all of them, or past
/// [`ALL_PAIRS_UP_TO`] the first only.
fn compared_with(m: &Metric) -> &[SeedValues] {
    let n = if m.conditions.len() > ALL_PAIRS_UP_TO {
        1
    } else {
        m.conditions.len()
    };
    &m.conditions[..n]
}

/// `improvement.csv`: a row per metric and ordered pair of distinct conditions (past
/// [`ALL_PAIRS_UP_TO`] conditions, each against the first).
pub fn improvement_csv(metrics: &[Metric], b: &Bootstrap) -> String {
    let mut out = format!("{IMPROVEMENT_HEADER}\n");
    for m in metrics {
        for a in &m.conditions {
            for c in compared_with(m)
                .iter()
                .filter(|c| c.condition != a.condition)
            {
                let e = improvement(&[vals(a)], &[vals(c)], b);
                out.push_str(&format!(
                    "{},{},{},{},{},{}\n",
                    m.name,
                    a.condition,
                    c.condition,
                    csv_num(e.point),
                    csv_num(e.ci.low),
                    csv_num(e.ci.high)
                ));
            }
        }
    }
    out
}

fn show(x: f64, rate: bool) -> String {
    if rate {
        format!("{:.1}%", 100.0 * x)
    } else {
        fmt_sig(x, 5)
    }
}

/// The text tables: per metric, a row per condition (per-seed values, IQM [95 % CI],
/// mean [bootstrap 95 % CI], mean ± t half-width), then P(A > B) for every ordered pair.
pub fn robust_text(metrics: &[Metric], b: &Bootstrap) -> String {
    let mut text = format!(
        "  per seed, IQM and mean with stratified bootstrap 95% CIs ({} resamples, seed {}), and the t interval the paper used:\n",
        b.reps, b.seed
    );
    for m in metrics {
        let rows: Vec<Vec<String>> = m
            .conditions
            .iter()
            .map(|c| {
                let s = summarize(c, b, m.rate);
                let per: Vec<String> = c.values.iter().map(|v| show(v.1, m.rate)).collect();
                let t = if s.t.half_width.is_nan() {
                    "—".into()
                } else {
                    format!(
                        "{} ± {}",
                        show(s.t.mean, m.rate),
                        show(s.t.half_width, m.rate)
                    )
                };
                vec![
                    c.condition.clone(),
                    per.join(" "),
                    format!(
                        "{} [{}, {}]",
                        show(s.iqm.point, m.rate),
                        show(s.iqm.ci.low, m.rate),
                        show(s.iqm.ci.high, m.rate)
                    ),
                    format!(
                        "{} [{}, {}]",
                        show(s.mean.point, m.rate),
                        show(s.mean.ci.low, m.rate),
                        show(s.mean.ci.high, m.rate)
                    ),
                    t,
                ]
            })
            .collect();
        text.push_str(&format!("  {}\n", m.name));
        text.push_str(&table(
            &[
                "condition",
                "per seed",
                "IQM [boot 95% CI]",
                "mean [boot 95% CI]",
                "mean ± t 95%",
            ],
            &rows,
            &[false, false, true, true, true],
            "    ",
        ));
        if m.conditions.len() > 1 {
            text.push_str(&pair_matrix(m, b));
        }
    }
    text
}

/// The P(row > column) matrix of `m` with its intervals (the columns: every condition,
/// or past [`ALL_PAIRS_UP_TO`] the first).
fn pair_matrix(m: &Metric, b: &Bootstrap) -> String {
    let mut text = String::new();
    let columns = compared_with(m);
    if columns.len() < m.conditions.len() {
        text.push_str(&format!(
            "    (more than {ALL_PAIRS_UP_TO} conditions: each against the first, {}, only)\n",
            columns[0].condition
        ));
    }
    let mut head = vec![format!("P(row > column) {}", m.name)];
    head.extend(columns.iter().map(|c| c.condition.clone()));
    let rows: Vec<Vec<String>> = m
        .conditions
        .iter()
        .map(|a| {
            let mut row = vec![a.condition.clone()];
            row.extend(columns.iter().map(|c| {
                if c.condition == a.condition {
                    "—".to_string()
                } else {
                    let e = improvement(&[vals(a)], &[vals(c)], b);
                    format!("{:.2} [{:.2}, {:.2}]", e.point, e.ci.low, e.ci.high)
                }
            }));
            row
        })
        .collect();
    let heads: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut right = vec![false];
    right.extend(columns.iter().map(|_| true));
    text.push_str(&table(&heads, &rows, &right, "    "));
    text
}

/// A metric's name in words for a figure (its column id when it has none).
pub fn metric_title(name: &str) -> String {
    match name {
        "eval_success" => "evaluation captures vs the co-trained criminal",
        "eval_success_vs_scripted" => "evaluation captures vs the scripted criminal",
        "train_success" => "training captures",
        "mean_train_reward" => "mean training episode reward",
        _ => name,
    }
    .to_string()
}

/// The per-seed dot panels: one per metric, every seed a dot, the IQM with its bootstrap
/// interval beside them.
pub fn seed_panels(metrics: &[Metric], b: &Bootstrap) -> Vec<DotPanel> {
    metrics
        .iter()
        .map(|m| {
            let k = if m.rate { 100.0 } else { 1.0 };
            DotPanel {
                title: format!("{}: every seed, IQM with 95% CI", metric_title(&m.name)),
                y_label: if m.rate {
                    "capture rate, %".into()
                } else {
                    "reward".into()
                },
                groups: m
                    .conditions
                    .iter()
                    .map(|c| {
                        let s = summarize(c, b, m.rate);
                        DotGroup {
                            label: c.condition.clone(),
                            values: c.values.iter().map(|v| k * v.1).collect(),
                            summary: Some((k * s.iqm.point, k * s.iqm.ci.low, k * s.iqm.ci.high)),
                        }
                    })
                    .collect(),
                y_range: m.rate.then_some((-3.0, 103.0)),
            }
        })
        .collect()
}

/// Performance profiles of the rate metrics: the share of runs whose value exceeds τ,
/// for τ from 0 to 100 %, with stratified bootstrap bands.
pub fn profile_panels(metrics: &[Metric], b: &Bootstrap) -> Vec<BandPanel> {
    let taus: Vec<f64> = (0..=100).map(|t| f64::from(t) / 100.0).collect();
    metrics
        .iter()
        .filter(|m| m.rate)
        .map(|m| BandPanel {
            title: format!("{}: share of runs above τ, 95% CI", metric_title(&m.name)),
            y_label: "runs above τ, %".into(),
            series: m
                .conditions
                .iter()
                .map(|c| BandSeries {
                    label: c.condition.clone(),
                    points: profile(&[vals(c)], &taus, b)
                        .iter()
                        .zip(&taus)
                        .map(|(e, t)| {
                            (
                                100.0 * t,
                                100.0 * e.point,
                                100.0 * e.ci.low,
                                100.0 * e.ci.high,
                            )
                        })
                        .collect(),
                })
                .collect(),
            // Headroom above 100 % for the legend, which then hides no curve.
            y_range: Some((0.0, 100.0 + 12.0 * (m.conditions.len() as f64 + 1.0))),
        })
        .collect()
}

/// `{prefix}seeds.svg` and `{prefix}profile.svg` (and their PNGs when `png`): the
/// figures of the robust tables, as (file name, bytes).
pub fn seed_figures(
    metrics: &[Metric],
    b: &Bootstrap,
    png: bool,
    prefix: &str,
) -> Result<Vec<(String, Vec<u8>)>> {
    let plot = |e: String| Error::request(format!("plot: {e}"));
    let dots = seed_panels(metrics, b);
    let prof = profile_panels(metrics, b);
    let mut out = vec![
        (
            format!("{prefix}seeds.svg"),
            dot_chart_svg(&dots).map_err(plot)?.into_bytes(),
        ),
        (
            format!("{prefix}profile.svg"),
            band_chart_svg(&prof, "τ %").map_err(plot)?.into_bytes(),
        ),
    ];
    if png {
        out.push((
            format!("{prefix}seeds.png"),
            dot_chart_png(&dots).map_err(plot)?,
        ));
        out.push((
            format!("{prefix}profile.png"),
            band_chart_png(&prof, "τ %").map_err(plot)?,
        ));
    }
    Ok(out)
}

/// Every file of the robust tables, as (file name, bytes): `{prefix}robust.csv`,
/// `{prefix}improvement.csv` and the figures of [`seed_figures`].
pub fn robust_files(
    metrics: &[Metric],
    b: &Bootstrap,
    png: bool,
    prefix: &str,
) -> Result<Vec<(String, Vec<u8>)>> {
    let mut out = vec![
        (
            format!("{prefix}robust.csv"),
            robust_csv(metrics, b).into_bytes(),
        ),
        (
            format!("{prefix}improvement.csv"),
            improvement_csv(metrics, b).into_bytes(),
        ),
    ];
    out.extend(seed_figures(metrics, b, png, prefix)?);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metric(name: &str) -> Metric {
        run_metric(
            name,
            &[
                ("a".into(), 1, 0.2),
                ("a".into(), 2, 1.0),
                ("b".into(), 1, 1.0),
            ],
        )
    }

    /// Figures name their metric in words, and the performance profile keeps headroom
    /// above 100 % for its legend (where no curve can pass).
    #[test]
    fn figures_are_titled_in_words_and_the_profile_legend_hides_no_curve() {
        let b = Bootstrap {
            reps: 50,
            ..Bootstrap::default()
        };
        let m = [metric("eval_success")];
        let seeds = seed_panels(&m, &b);
        assert!(seeds[0]
            .title
            .starts_with("evaluation captures vs the co-trained criminal"));
        assert_eq!(seeds[0].y_label, "capture rate, %");
        let prof = profile_panels(&m, &b);
        assert!(prof[0]
            .title
            .starts_with("evaluation captures vs the co-trained criminal"));
        let top = prof[0].y_range.unwrap().1;
        let highest = prof[0]
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1.max(p.3)))
            .fold(0.0, f64::max);
        assert!(highest <= 100.0 && top >= 100.0 + 12.0 * 2.0, "{top}");
        assert_eq!(metric_title("some_new_metric"), "some_new_metric");
    }
}
