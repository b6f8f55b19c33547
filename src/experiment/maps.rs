//! The paper's experiment over several maps: each map's runs are a stratum (a task in
//! rliable's sense), pooled by the stratified bootstrap; P(X > Y) per map and pooled.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use super::runs::RunResult;
use crate::analysis::robust::{improvement, iqm_ci, mean, mean_boot_ci, Bootstrap, Estimate};
use crate::analysis::{csv_num, fmt_sig, table};
use crate::rl::Condition;

/// The comparisons the pooled tables give: P(first > second).
pub const POOLED_PAIRS: [(&str, &str); 2] = [("mixrl", "maddpg"), ("mixrl_prior", "mixrl")];

/// A metric's column name and the value of a run.
type MetricOf = (&'static str, fn(&RunResult) -> f64);

/// The evaluation metrics pooled over maps.
const POOLED_METRICS: [MetricOf; 2] = [
    ("eval_success", |r| r.success),
    ("eval_success_vs_scripted", |r| r.success_vs_scripted),
];

/// One condition's values of one metric, one vector per map (NaN values left out).
fn strata(
    per_map: &[(String, Vec<RunResult>)],
    condition: &str,
    f: fn(&RunResult) -> f64,
) -> Vec<Vec<f64>> {
    per_map
        .iter()
        .map(|(_, rows)| {
            rows.iter()
                .filter(|r| r.condition == condition)
                .map(f)
                .filter(|v| !v.is_nan())
                .collect()
        })
        .collect()
}

/// A metric of one condition pooled over the maps.
#[derive(Debug, Clone, PartialEq)]
pub struct Pooled {
    /// Metric name (`eval_success`, `eval_success_vs_scripted`).
    pub metric: &'static str,
    /// Condition name.
    pub condition: String,
    /// Mean over seeds on each map, in the request's map order.
    pub per_map: Vec<f64>,
    /// Runs pooled.
    pub runs: usize,
    /// IQM over every run of every map, stratified bootstrap interval.
    pub iqm: Estimate,
    /// Mean over every run of every map, stratified bootstrap interval.
    pub mean: Estimate,
}

/// P(x > y) on one map or pooled over all.
#[derive(Debug, Clone, PartialEq)]
pub struct PooledImprovement {
    /// Metric name.
    pub metric: &'static str,
    /// A map's name, or `pooled`.
    pub scope: String,
    /// The condition expected better.
    pub x: &'static str,
    /// The one it is compared with.
    pub y: &'static str,
    /// The estimate with its bootstrap interval.
    pub p: Estimate,
}

/// Every condition's pooled metrics, in condition then metric order.
pub fn pooled(
    conditions: &[&Condition],
    per_map: &[(String, Vec<RunResult>)],
    b: &Bootstrap,
) -> Vec<Pooled> {
    let mut out = Vec::new();
    for (metric, f) in POOLED_METRICS {
        for c in conditions {
            let tasks = strata(per_map, c.name, f);
            if tasks.iter().any(Vec::is_empty) {
                continue;
            }
            out.push(Pooled {
                metric,
                condition: c.name.to_string(),
                per_map: tasks.iter().map(|t| mean(t)).collect(),
                runs: tasks.iter().map(Vec::len).sum(),
                iqm: iqm_ci(&tasks, b),
                mean: mean_boot_ci(&tasks, b),
            });
        }
    }
    out
}

/// P(x > y) for [`POOLED_PAIRS`] whose conditions both ran: per map, then pooled.
pub fn pooled_improvements(
    conditions: &[&Condition],
    per_map: &[(String, Vec<RunResult>)],
    b: &Bootstrap,
) -> Vec<PooledImprovement> {
    let ran = |n: &str| conditions.iter().any(|c| c.name == n);
    let mut out = Vec::new();
    for (metric, f) in POOLED_METRICS {
        for (x, y) in POOLED_PAIRS.into_iter().filter(|p| ran(p.0) && ran(p.1)) {
            let (tx, ty) = (strata(per_map, x, f), strata(per_map, y, f));
            if tx.iter().chain(&ty).any(Vec::is_empty) {
                continue;
            }
            for (k, (map, _)) in per_map.iter().enumerate() {
                let p = improvement(&tx[k..=k], &ty[k..=k], b);
                out.push(PooledImprovement {
                    metric,
                    scope: map.clone(),
                    x,
                    y,
                    p,
                });
            }
            let p = improvement(&tx, &ty, b);
            out.push(PooledImprovement {
                metric,
                scope: "pooled".into(),
                x,
                y,
                p,
            });
        }
    }
    out
}

/// `results.csv` of a multi-map experiment: every run, its map first.
fn results_csv(per_map: &[(String, Vec<RunResult>)]) -> String {
    let mut s = String::from(
        "map,condition,seed,eval_success_rate,eval_success_rate_vs_scripted,train_success_rate,mean_train_episode_reward\n",
    );
    for (map, rows) in per_map {
        for r in rows {
            s.push_str(&format!(
                "{map},{},{},{},{},{},{}\n",
                r.condition,
                r.seed,
                csv_num(r.success),
                csv_num(r.success_vs_scripted),
                csv_num(r.train_success),
                csv_num(r.train_reward)
            ));
        }
    }
    s
}

fn pooled_csv(maps: &[String], rows: &[Pooled]) -> String {
    let mut s = String::from("metric,condition");
    for m in maps {
        s.push_str(&format!(",mean_{m}"));
    }
    s.push_str(",runs,iqm,iqm_low,iqm_high,mean,mean_low,mean_high\n");
    for p in rows {
        s.push_str(&format!("{},{}", p.metric, p.condition));
        for v in &p.per_map {
            s.push_str(&format!(",{}", csv_num(*v)));
        }
        s.push_str(&format!(
            ",{},{},{},{},{},{},{}\n",
            p.runs,
            csv_num(p.iqm.point),
            csv_num(p.iqm.ci.low),
            csv_num(p.iqm.ci.high),
            csv_num(p.mean.point),
            csv_num(p.mean.ci.low),
            csv_num(p.mean.ci.high)
        ));
    }
    s
}

fn improvement_csv(rows: &[PooledImprovement]) -> String {
    let mut s = String::from("metric,scope,x,y,p_x_better,ci_low,ci_high\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.metric,
            r.scope,
            r.x,
            r.y,
            csv_num(r.p.point),
            csv_num(r.p.ci.low),
            csv_num(r.p.ci.high)
        ));
    }
    s
}

fn pct(e: &Estimate) -> String {
    format!(
        "{:.1}% [{:.1}, {:.1}]",
        100.0 * e.point,
        100.0 * e.ci.low,
        100.0 * e.ci.high
    )
}

/// The pooled section of `summary.txt`.
fn pooled_text(
    maps: &[String],
    rows: &[Pooled],
    imp: &[PooledImprovement],
    b: &Bootstrap,
) -> String {
    let mut s = format!(
        "pooled over {} maps (each map a stratum of the stratified bootstrap, {} resamples, seed {}): mean over seeds per map, and IQM and mean over every run with 95% CIs\n",
        maps.len(),
        b.reps,
        b.seed
    );
    for (metric, _) in POOLED_METRICS {
        let mine: Vec<&Pooled> = rows.iter().filter(|p| p.metric == metric).collect();
        if mine.is_empty() {
            continue;
        }
        s.push_str(&format!("  {metric}:\n"));
        let mut header = vec!["condition".to_string()];
        header.extend(maps.iter().cloned());
        header.extend(["IQM".to_string(), "mean".to_string()]);
        let cells: Vec<Vec<String>> = mine
            .iter()
            .map(|p| {
                let mut row = vec![p.condition.clone()];
                row.extend(
                    p.per_map
                        .iter()
                        .map(|v| format!("{}%", fmt_sig(100.0 * v, 4))),
                );
                row.extend([pct(&p.iqm), pct(&p.mean)]);
                row
            })
            .collect();
        let head: Vec<&str> = header.iter().map(String::as_str).collect();
        let mut right = vec![true; head.len()];
        right[0] = false;
        s.push_str(&table(&head, &cells, &right, "    "));
    }
    for r in imp {
        s.push_str(&format!(
            "  P({} > {}) on {}, {}: {:.3} [{:.3}, {:.3}]\n",
            r.x, r.y, r.metric, r.scope, r.p.point, r.p.ci.low, r.p.ci.high
        ));
    }
    s
}

/// The pooled files of a multi-map experiment, rendered, to go into `out`
/// (`results.csv`, `pooled.csv`, `pooled_improvement.csv`, `summary.txt`: every map's
/// summary, then the pooled tables), and the summary text.
pub(super) fn pooled_files(
    out: &Path,
    conditions: &[&Condition],
    per_map: &[(String, Vec<RunResult>)],
    texts: &[String],
) -> (Vec<(PathBuf, Vec<u8>)>, String) {
    let b = Bootstrap::default();
    let maps: Vec<String> = per_map.iter().map(|m| m.0.clone()).collect();
    let rows = pooled(conditions, per_map, &b);
    let imp = pooled_improvements(conditions, per_map, &b);
    let mut text = texts.join("\n");
    text.push('\n');
    text.push_str(&pooled_text(&maps, &rows, &imp, &b));
    let files = vec![
        (out.join("results.csv"), results_csv(per_map).into_bytes()),
        (
            out.join("pooled.csv"),
            pooled_csv(&maps, &rows).into_bytes(),
        ),
        (
            out.join("pooled_improvement.csv"),
            improvement_csv(&imp).into_bytes(),
        ),
        (out.join("summary.txt"), text.clone().into_bytes()),
    ];
    (files, text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::TUNED_CONDITIONS;

    fn run(condition: &str, seed: u64, success: f64) -> RunResult {
        RunResult {
            condition: condition.into(),
            seed,
            train_episodes: 0,
            success,
            success_vs_scripted: f64::NAN,
            train_reward: 0.0,
            train_success: 0.0,
        }
    }

    /// Two maps: on the first mixrl beats maddpg on every seed, on the second it loses on
    /// every seed; pooled P(mixrl > maddpg) is their average, ½, and the per-map means are
    /// the seeds' means.
    #[test]
    fn maps_are_strata_of_the_pooled_tables() {
        let a = vec![
            run("maddpg", 1, 0.2),
            run("maddpg", 2, 0.4),
            run("mixrl", 1, 0.9),
            run("mixrl", 2, 0.7),
        ];
        let b = vec![
            run("maddpg", 1, 1.0),
            run("maddpg", 2, 0.8),
            run("mixrl", 1, 0.1),
            run("mixrl", 2, 0.3),
        ];
        let per_map = vec![("a".to_string(), a), ("b".to_string(), b)];
        let conds: Vec<&Condition> = TUNED_CONDITIONS
            .iter()
            .filter(|c| c.name == "mixrl" || c.name == "maddpg")
            .collect();
        let boot = Bootstrap {
            reps: 200,
            ..Bootstrap::default()
        };
        let rows = pooled(&conds, &per_map, &boot);
        // No scripted values: only eval_success rows, maddpg first (condition order).
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].condition, "maddpg");
        assert!(
            (rows[0].per_map[0] - 0.3).abs() < 1e-12 && (rows[0].per_map[1] - 0.9).abs() < 1e-12
        );
        assert!((rows[1].mean.point - 0.5).abs() < 1e-12);
        assert_eq!(rows[1].runs, 4);
        let imp = pooled_improvements(&conds, &per_map, &boot);
        let scopes: Vec<(&str, f64)> = imp.iter().map(|r| (r.scope.as_str(), r.p.point)).collect();
        assert_eq!(scopes, vec![("a", 1.0), ("b", 0.0), ("pooled", 0.5)]);
        // Every resample keeps each map's runs in their map: 1 on a, 0 on b, so the pooled
        // interval is the point (a bootstrap over the runs of both maps mixed would not be).
        assert_eq!((imp[2].p.ci.low, imp[2].p.ci.high), (0.5, 0.5));
    }
}
