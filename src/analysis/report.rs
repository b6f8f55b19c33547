//! Reports over training runs: conditions, learning curves with 95% intervals over seeds,
//! merged CSVs, plots.

#![forbid(unsafe_code)]

use std::path::Path;

use super::plot::{
    band_chart_png, band_chart_svg, bar_chart_png, bar_chart_svg, BandPanel, BandSeries,
};
use super::robust::{mean_boot_ci, Bootstrap, Interval};
use super::stats::{mean_ci, share_ci, MeanCi};
use super::text::csv_num;
use crate::error::{Error, Result};
use crate::rl::{EpisodeRow, RunConfig};

/// A run read back from its directory.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Its directory.
    pub dir: std::path::PathBuf,
    /// Its configuration.
    pub config: RunConfig,
    /// Condition label (see [`condition`]).
    pub condition: String,
    /// Its training episodes so far.
    pub episodes: Vec<EpisodeRow>,
}

impl RunData {
    /// Mean over its training episodes of the police's summed episode reward (NaN with none).
    pub fn mean_train_reward(&self) -> f64 {
        self.episodes.iter().map(|e| e.police_reward).sum::<f64>() / self.episodes.len() as f64
    }

    /// Share of its training episodes in which the learners acted (every phase but the
    /// scripted demonstrations, `phase = demo`) that ended in a capture: NaN when the
    /// run has not left its demonstrations.
    pub fn train_success_rate(&self) -> f64 {
        let own: Vec<&EpisodeRow> = self.episodes.iter().filter(|e| e.phase != "demo").collect();
        own.iter().filter(|e| e.success()).count() as f64 / own.len() as f64
    }
}

/// The condition a run stands for: `mixrl` (proficiency reward on), `maddpg` (off), with
/// `_prior` when it used the optimizer's prior and `_vs_scripted` when the criminal was
/// scripted.
pub fn condition(cfg: &RunConfig) -> String {
    crate::rl::condition_name(cfg)
}

/// Refuse two runs of one condition and seed (`runs` as (directory, condition, seed)): a
/// run and its copy would count as two seeds.
pub fn distinct_runs(runs: &[(&Path, String, u64)]) -> Result<()> {
    for (k, (dir, c, seed)) in runs.iter().enumerate() {
        if let Some((first, _, _)) = runs[..k].iter().find(|r| &r.1 == c && r.2 == *seed) {
            return Err(crate::error::Error::request(format!(
                "--run: {} and {} are both condition {c}, seed {seed} (runs of one condition and seed count once: a copy, or the same seed on another map or team, is not another seed)",
                first.display(),
                dir.display()
            )));
        }
    }
    Ok(())
}

/// Read a run's `config.toml` and `episodes.csv`, the latter checked against the run's
/// newest checkpoint first (a changed row before it is refused, as on resume).
pub fn read_run(dir: &Path) -> Result<RunData> {
    let config = RunConfig::load(&dir.join("config.toml"))?;
    crate::rl::verify_csvs(dir)?;
    let episodes = EpisodeRow::read_all(&dir.join("episodes.csv"))?;
    Ok(RunData {
        dir: dir.to_path_buf(),
        condition: condition(&config),
        config,
        episodes,
    })
}

/// One point of a learning curve: a bin of episodes, over the seeds of a condition.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    /// Condition.
    pub condition: String,
    /// Last episode index of the bin (exclusive end).
    pub episode_end: u64,
    /// Per-seed mean police episode reward in the bin, then mean and t 95% CI over seeds.
    pub reward: MeanCi,
    /// Per-seed success rate in the bin, over seeds (t interval).
    pub success: MeanCi,
    /// Bootstrap 95% percentile interval of the mean reward over seeds (the bands).
    pub reward_boot: Interval,
    /// Bootstrap 95% percentile interval of the mean success rate over seeds, in [0, 1].
    pub success_boot: Interval,
}

/// The distinct conditions of `runs`, in first-seen order.
pub fn conditions(runs: &[RunData]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in runs {
        if !out.contains(&r.condition) {
            out.push(r.condition.clone());
        }
    }
    out
}

/// Learning curves in bins of `bin` episodes (bins every run of a condition has
/// finished).
pub fn curves(runs: &[RunData], bin: u64) -> Vec<CurvePoint> {
    let bin = bin.max(1);
    let mut out = Vec::new();
    for c in conditions(runs) {
        let group: Vec<&RunData> = runs.iter().filter(|r| r.condition == c).collect();
        let shortest = group
            .iter()
            .map(|r| r.episodes.len() as u64)
            .min()
            .unwrap_or(0);
        let mut start = 0;
        while start + bin <= shortest {
            let (mut rew, mut suc) = (Vec::new(), Vec::new());
            for r in &group {
                let eps = &r.episodes[start as usize..(start + bin) as usize];
                rew.push(eps.iter().map(|e| e.police_reward).sum::<f64>() / bin as f64);
                suc.push(eps.iter().filter(|e| e.success()).count() as f64 / bin as f64);
            }
            // One resampling stream per bin (seeded by the bin), so a curve is the same
            // whatever other conditions are in the report.
            let b = Bootstrap {
                seed: start,
                ..Bootstrap::default()
            };
            out.push(CurvePoint {
                condition: c.clone(),
                episode_end: start + bin,
                reward: mean_ci(&rew),
                success: share_ci(&suc),
                reward_boot: mean_boot_ci(&[rew], &b).ci,
                success_boot: mean_boot_ci(&[suc], &b).ci,
            });
            start += bin;
        }
    }
    out
}

/// `curves.csv`.
pub fn curves_csv(points: &[CurvePoint]) -> String {
    let mut s = String::from(
        "condition,episode_end,seeds,reward_mean,reward_t95_low,reward_t95_high,success_mean,success_t95_low,success_t95_high,reward_boot95_low,reward_boot95_high,success_boot95_low,success_boot95_high\n",
    );
    for p in points {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.condition,
            p.episode_end,
            p.reward.n,
            csv_num(p.reward.mean),
            csv_num(p.reward.low()),
            csv_num(p.reward.high()),
            csv_num(p.success.mean),
            csv_num(p.success.low()),
            csv_num(p.success.high()),
            csv_num(p.reward_boot.low),
            csv_num(p.reward_boot.high),
            csv_num(p.success_boot.low),
            csv_num(p.success_boot.high)
        ));
    }
    s
}

/// The learning-curve figure: mean police episode reward and success rate per
/// condition, with 95% CI bands over seeds.
pub fn curves_svg(points: &[CurvePoint], title: &str) -> Result<String> {
    curves_svg_along(points, title, "training episode")
}

/// [`curves_svg`] with another x axis label (a generalist's curves count each map
/// family's own episodes).
pub fn curves_svg_along(points: &[CurvePoint], title: &str, x_label: &str) -> Result<String> {
    band_chart_svg(&curve_panels(points, title), x_label)
        .map_err(|e| Error::request(format!("plot: {e}")))
}

/// [`curves_svg`] as a PNG.
pub fn curves_png(points: &[CurvePoint], title: &str) -> Result<Vec<u8>> {
    band_chart_png(&curve_panels(points, title), "training episode")
        .map_err(|e| Error::request(format!("plot: {e}")))
}

fn curve_panels(points: &[CurvePoint], title: &str) -> Vec<BandPanel> {
    let mut conds: Vec<String> = Vec::new();
    for p in points {
        if !conds.contains(&p.condition) {
            conds.push(p.condition.clone());
        }
    }
    let series = |f: &dyn Fn(&CurvePoint) -> (f64, Interval), scale: f64| -> Vec<BandSeries> {
        conds
            .iter()
            .map(|c| BandSeries {
                label: c.clone(),
                points: points
                    .iter()
                    .filter(|p| &p.condition == c)
                    .map(|p| {
                        let (m, ci) = f(p);
                        (
                            p.episode_end as f64,
                            scale * m,
                            scale * ci.low,
                            scale * ci.high,
                        )
                    })
                    .collect(),
            })
            .collect()
    };
    vec![
        BandPanel {
            title: format!(
                "{title}: mean episode reward of the police (bootstrap 95% CI over seeds)"
            ),
            y_label: "episode reward".into(),
            series: series(&|p| (p.reward.mean, p.reward_boot), 1.0),
            y_range: None,
        },
        BandPanel {
            title: format!("{title}: training success rate (bootstrap 95% CI over seeds)"),
            y_label: "success %".into(),
            series: series(&|p| (p.success.mean, p.success_boot), 100.0),
            y_range: Some((0.0, 100.0)),
        },
    ]
}

/// One row of `engagement.csv`: condition, robot type, engaged robots of that type per
/// capture and robot of that type, captures counted.
pub type EngagementRow = (String, String, f64, usize);

/// Engagement by robot type per condition, among the training captures. Returns the SVG,
/// the PNG when `png`, and the rows.
pub fn engagement_by_type(
    runs: &[RunData],
    png: bool,
) -> Result<(String, Option<Vec<u8>>, Vec<EngagementRow>)> {
    let mut types: Vec<String> = Vec::new();
    for r in runs {
        for t in &r.config.run.robot_types {
            if !types.contains(t) {
                types.push(t.clone());
            }
        }
    }
    let mut rows = Vec::new();
    let mut series = Vec::new();
    for c in conditions(runs) {
        let mut vals = Vec::new();
        for t in &types {
            let (mut engaged, mut slots, mut caps) = (0usize, 0usize, 0usize);
            for r in runs.iter().filter(|r| r.condition == c) {
                let spec = &r.config.run;
                let count = spec.robot_types.iter().filter(|x| *x == t).count();
                for e in r.episodes.iter().filter(|e| e.success()) {
                    caps += 1;
                    slots += count;
                    engaged += e
                        .engaged
                        .iter()
                        .filter(|id| {
                            spec.team
                                .iter()
                                .position(|x| x == *id)
                                .is_some_and(|i| &spec.robot_types[i] == t)
                        })
                        .count();
                }
            }
            let share = engaged as f64 / slots as f64;
            rows.push((c.clone(), t.clone(), share, caps));
            vals.push(share);
        }
        series.push((c, vals));
    }
    let title = if rows.iter().all(|r| r.3 == 0) {
        "engagement per robot type in training captures (no captures yet)"
    } else {
        "engagement per robot type in training captures"
    };
    let y = "engaged (% of captures per robot)";
    let plot_err = |e: String| Error::request(format!("plot: {e}"));
    let svg = bar_chart_svg(title, &types, &series, y).map_err(plot_err)?;
    let png = if png {
        Some(bar_chart_png(title, &types, &series, y).map_err(plot_err)?)
    } else {
        None
    };
    Ok((svg, png, rows))
}

/// Every run's episodes in one CSV with the condition and seed in front.
pub fn merged_episodes_csv(runs: &[RunData]) -> String {
    let mut s = String::from("condition,seed,run,episode,success,police_reward,engaged\n");
    for r in runs {
        for e in &r.episodes {
            s.push_str(&format!(
                "{},{},{},{},{},{},{}\n",
                r.condition,
                r.config.run.seed,
                r.dir.display(),
                e.episode,
                u8::from(e.success()),
                csv_num(e.police_reward),
                e.engaged.join("+")
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Status;

    fn run(cond: &str, seed: u64, rewards: &[f64], success: &[bool]) -> RunData {
        let text = format!(
            "[run]\ndata_dir = \"data\"\nmap = \"m\"\nfleet = \"f\"\nteam = [\"a\", \"b\"]\nrobot_types = [\"iris\", \"husky\"]\nepisodes = 4\nseed = {seed}\nproficiency = {}\nprior = \"none\"\nprior_team = []\ncriminal = \"learned\"\ncheckpoint_every = 2\n[sim]\n[maddpg]\n",
            cond == "mixrl"
        );
        let config: RunConfig = toml::from_str(&text).unwrap();
        RunData {
            dir: "x".into(),
            condition: condition(&config),
            config,
            episodes: rewards
                .iter()
                .zip(success)
                .enumerate()
                .map(|(k, (r, s))| EpisodeRow {
                    episode: k as u64,
                    seed: k as u64,
                    steps: 10,
                    sim_steps: 50,
                    status: if *s {
                        Status::Captured
                    } else {
                        Status::Truncated
                    },
                    capture_time_s: s.then_some(5.0),
                    police_reward: *r,
                    criminal_reward: -*r,
                    engaged: if *s { vec!["a".into()] } else { vec![] },
                    phase: "main".into(),
                })
                .collect(),
        }
    }

    #[test]
    fn curves_average_bins_per_seed_then_over_seeds() {
        let runs = vec![
            run(
                "mixrl",
                1,
                &[1.0, 3.0, 5.0, 7.0],
                &[true, false, true, true],
            ),
            run(
                "mixrl",
                2,
                &[3.0, 5.0, 7.0, 9.0],
                &[false, false, true, false],
            ),
            run("maddpg", 1, &[0.0, 0.0, 0.0, 0.0], &[false; 4]),
        ];
        assert_eq!(runs[0].mean_train_reward(), 4.0);
        assert_eq!(runs[0].train_success_rate(), 0.75);
        // The scripted demonstrations are not the learners' captures.
        let mut demo = runs[0].clone();
        demo.episodes[0].phase = "demo".into();
        assert_eq!(demo.train_success_rate(), 2.0 / 3.0);
        demo.episodes
            .iter_mut()
            .for_each(|e| e.phase = "demo".into());
        assert!(demo.train_success_rate().is_nan());
        let c = curves(&runs, 2);
        assert_eq!(c.len(), 4);
        // mixrl bin 1: seed means 2 and 4 → mean 3, sd √2, half-width t(1)·√2/√2 = 12.706…
        assert_eq!((c[0].condition.as_str(), c[0].episode_end), ("mixrl", 2));
        assert!((c[0].reward.mean - 3.0).abs() < 1e-12);
        assert!((c[0].reward.half_width - 12.706204736174694).abs() < 1e-9);
        // success: 0.5 and 0 → 0.25
        assert!((c[0].success.mean - 0.25).abs() < 1e-12);
        assert_eq!(c[1].episode_end, 4);
        assert!((c[1].success.mean - 0.75).abs() < 1e-12);
        // Bootstrap band of two seeds' success 0.5 and 0: resample means 0, 0.25, 0.5, so
        // the band is inside [0, 0.5] and reaches both ends; t's would reach below zero
        // and is cut at it (a rate's interval stays in [0, 1]).
        assert_eq!((c[0].success_boot.low, c[0].success_boot.high), (0.0, 0.5));
        assert!(c[0].success.mean - c[0].success.half_width < 0.0);
        assert_eq!(c[0].success.low(), 0.0);
        assert_eq!(c[2].condition, "maddpg");
        let csv = curves_csv(&c);
        assert_eq!(csv.lines().count(), 5);
        let svg = curves_svg(&c, "t").unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("mixrl") && svg.contains("maddpg"));
        let (svg, png, rows) = engagement_by_type(&runs, true).unwrap();
        assert!(svg.starts_with("<svg"));
        assert_eq!(&png.unwrap()[1..4], b"PNG");
        let png = curves_png(&c, "t").unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(png.len() > 5_000, "{} bytes", png.len());
        // mixrl: 4 captures, robot a (iris) engaged in each: iris share 1, husky 0.
        assert_eq!(rows[0], ("mixrl".into(), "iris".into(), 1.0, 4));
        assert_eq!(rows[1].2, 0.0);
    }
}
