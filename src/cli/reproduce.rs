//! `mixrl reproduce` (the paper's experiment end to end) and `mixrl report` (figures and
//! merged CSVs from any set of runs).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use clap::Args;
use rayon::prelude::*;

use super::common::{fmt_sig, pool, table, write_output};
use super::train::{new_config, summarize, CriminalArg, PresetArg, PriorArg, Switch, TrainArgs};
use super::Outcome;
use crate::analysis::{
    curves, curves_csv, curves_png, curves_svg, engagement_by_type, map_png, map_svg, mean_ci,
    merged_episodes_csv, read_run, RunData,
};
use crate::error::Error;
use crate::rl::{
    checkpoint_every_for, eval_episode, eval_seed, evaluate, evaluate_against, CriminalMode,
    Policies, Preset, Run, Shaping, REPRODUCE_CHECKPOINTS,
};

/// The paper's reported figures (Mix-RL paper, 20,000 episodes, 5 runs): success rate
/// and mean training episode reward, by condition.
const PAPER: [(&str, &str, &str); 2] =
    [("mixrl", "89.60%", "71.29"), ("maddpg", "55.20%", "-16.33")];

/// The training config of `--quick`: small networks and batches, frequent updates.
const QUICK_CONFIG: &str = "# mixrl reproduce --quick: a first look, not the paper's settings\n[maddpg]\nbatch_size = 256\nwarmup = 2048\nupdate_every = 20\nhidden = 32\nbuffer_size = 100000\n";

/// Arguments of `mixrl reproduce`.
#[derive(Debug, Args)]
pub(crate) struct ReproduceArgs {
    /// A first look in a few minutes: 2 seeds × 300 episodes, small networks, 100 evaluation episodes
    #[arg(long)]
    quick: bool,
    /// Seeds per condition [default: 5; 2 with --quick]
    #[arg(long)]
    seeds: Option<u64>,
    /// Training episodes per run [default: 20000; 300 with --quick]
    #[arg(long)]
    episodes: Option<u64>,
    /// Evaluation episodes per run [default: 500; 100 with --quick]
    #[arg(long)]
    eval_episodes: Option<u64>,
    /// Map
    #[arg(long, default_value = "risman_plaza")]
    map: String,
    /// Fleet (all of it is the police team)
    #[arg(long, default_value = "paper")]
    fleet: String,
    /// Training config for every run (TOML, as `train --config`) [default: the built-in defaults; the quick config with --quick]
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Training preset of every run (as `train --preset`)
    #[arg(long, value_enum, default_value = "paper")]
    preset: PresetArg,
    /// Only these of the preset's conditions (comma-separated) [default: all]; to run the experiment in parts
    #[arg(long, value_delimiter = ',', value_name = "NAME,..")]
    conditions: Vec<String>,
    /// Output directory (runs/ inside it; rerunning resumes unfinished runs and skips finished ones)
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Runs trained at once [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Data directory [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
    /// Also write the charts as PNG (the map stays SVG)
    #[arg(long)]
    png: bool,
}

struct Condition {
    name: &'static str,
    proficiency: Switch,
    prior: PriorArg,
    /// R_position's form, when the condition sets it (else the preset's).
    position: Option<Shaping>,
}

/// The paper preset's conditions: Mix-RL, MADDPG, Mix-RL with the prior.
const PAPER_CONDITIONS: [Condition; 3] = [
    Condition {
        name: "mixrl",
        proficiency: Switch::On,
        prior: PriorArg::None,
        position: None,
    },
    Condition {
        name: "maddpg",
        proficiency: Switch::Off,
        prior: PriorArg::None,
        position: None,
    },
    Condition {
        name: "mixrl_prior",
        proficiency: Switch::On,
        prior: PriorArg::Optimizer,
        position: None,
    },
];

/// The tuned preset's conditions: MADDPG, Mix-RL with R_position as the paper writes it,
/// Mix-RL with its potential form, and that with the prior.
const TUNED_CONDITIONS: [Condition; 4] = [
    Condition {
        name: "maddpg",
        proficiency: Switch::Off,
        prior: PriorArg::None,
        position: None,
    },
    Condition {
        name: "mixrl_paper",
        proficiency: Switch::On,
        prior: PriorArg::None,
        position: Some(Shaping::Paper),
    },
    Condition {
        name: "mixrl",
        proficiency: Switch::On,
        prior: PriorArg::None,
        position: Some(Shaping::Potential),
    },
    Condition {
        name: "mixrl_prior",
        proficiency: Switch::On,
        prior: PriorArg::Optimizer,
        position: Some(Shaping::Potential),
    },
];

/// One run's figures in `results.csv`.
struct RunRow {
    condition: String,
    seed: u64,
    success: f64,
    success_vs_scripted: f64,
    train_reward: f64,
    train_success: f64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

pub(crate) fn run_reproduce(a: ReproduceArgs) -> anyhow::Result<Outcome> {
    let seeds = a.seeds.unwrap_or(if a.quick { 2 } else { 5 });
    let episodes = a.episodes.unwrap_or(if a.quick { 300 } else { 20_000 });
    let eval_n = a.eval_episodes.unwrap_or(if a.quick { 100 } else { 500 });
    for (k, v) in [
        ("--seeds", seeds),
        ("--episodes", episodes),
        ("--eval-episodes", eval_n),
    ] {
        if v == 0 {
            return Err(Error::request(format!("{k}: must be at least 1")).into());
        }
    }
    std::fs::create_dir_all(a.out.join("runs")).map_err(io(&a.out))?;
    let config = match (&a.config, a.quick) {
        (Some(p), _) => Some(p.clone()),
        (None, true) => {
            let p = a.out.join("quick.toml");
            crate::db::write_atomic(&p, QUICK_CONFIG.as_bytes())?;
            Some(p)
        }
        (None, false) => None,
    };
    let all: &[Condition] = match a.preset {
        PresetArg::Paper => &PAPER_CONDITIONS,
        PresetArg::Tuned => &TUNED_CONDITIONS,
    };
    if let Some(bad) = a
        .conditions
        .iter()
        .find(|c| !all.iter().any(|x| x.name == *c))
    {
        let names: Vec<&str> = all.iter().map(|c| c.name).collect();
        return Err(Error::request(format!(
            "--conditions: '{bad}' is not a condition of the {} preset ({})",
            Preset::from(a.preset).name(),
            names.join(", ")
        ))
        .into());
    }
    let conditions: Vec<&Condition> = all
        .iter()
        .filter(|c| a.conditions.is_empty() || a.conditions.iter().any(|x| x == c.name))
        .collect();
    let mut plan = Vec::new();
    for &c in &conditions {
        for seed in 1..=seeds {
            let dir = a.out.join("runs").join(format!("{}-s{seed}", c.name));
            let args = TrainArgs {
                resume: None,
                map: a.map.clone(),
                team: Vec::new(),
                fleet: a.fleet.clone(),
                episodes,
                seed,
                proficiency: c.proficiency,
                prior: c.prior,
                area: None,
                criminal: CriminalArg::Learned,
                config: config.clone(),
                preset: a.preset,
                checkpoint_every: checkpoint_every_for(episodes, REPRODUCE_CHECKPOINTS),
                out: Some(dir.clone()),
                threads: None,
                data_dir: a.data_dir.clone(),
                stop_after: None,
            };
            // Build every config first, so a bad request fails before any training.
            let cfg = if dir.join("config.toml").exists() {
                None
            } else {
                let mut cfg = new_config(&args)?;
                if let Some(f) = c.position {
                    cfg.learn.position = f;
                }
                Some(cfg)
            };
            plan.push((c.name, seed, dir, cfg));
        }
    }
    let total = plan.len();
    eprintln!(
        "reproduce: {total} runs ({} conditions × {seeds} seeds × {episodes} episodes) into {}",
        conditions.len(),
        a.out.display()
    );
    let t0 = std::time::Instant::now();
    let finished = Mutex::new(0usize);
    let timings = Mutex::new(Vec::new());
    let workers = pool(a.threads)?;
    let results: Vec<anyhow::Result<()>> = workers.install(|| {
        plan.par_iter()
            .map(|(name, seed, dir, cfg)| -> anyhow::Result<()> {
                let t = std::time::Instant::now();
                let mut run = match cfg {
                    Some(c) => Run::create(dir, c.clone())?,
                    None => Run::resume(dir)?,
                };
                let start = run.trainer.episodes;
                let every = (episodes / 5).max(1);
                run.train(None, &mut |rec| {
                    let done = rec.index + 1;
                    if done.is_multiple_of(every) && done < episodes {
                        eprintln!("reproduce: {name}-s{seed}: {done}/{episodes} episodes");
                    }
                })?;
                let secs = t.elapsed().as_secs_f64();
                let mut f = finished.lock().expect("no panic holds it");
                *f += 1;
                eprintln!(
                    "reproduce: {name}-s{seed} done ({} episodes this session, {secs:.1} s) [{}/{total}]",
                    run.trainer.episodes - start,
                    *f
                );
                timings
                    .lock()
                    .expect("no panic holds it")
                    .push((format!("{name}-s{seed}"), run.trainer.episodes - start, secs));
                Ok(())
            })
            .collect()
    });
    for r in results {
        r?;
    }
    let train_wall = t0.elapsed().as_secs_f64();

    // Evaluate every run and read its training episodes.
    let mut rows = Vec::new();
    let mut runs: Vec<RunData> = Vec::new();
    for (name, seed, dir, _) in &plan {
        let p = Policies::load(dir)?;
        let eps = workers.install(|| evaluate(&p, eval_n, *seed, &|| {}));
        let s = summarize(&eps, p.config.run.team.len());
        let vs =
            workers.install(|| evaluate_against(&p, CriminalMode::Scripted, eval_n, *seed, &|| {}));
        let data = read_run(dir)?;
        rows.push(RunRow {
            condition: name.to_string(),
            seed: *seed,
            success: s.success,
            success_vs_scripted: summarize(&vs, p.config.run.team.len()).success,
            train_reward: data.mean_train_reward(),
            train_success: data.train_success_rate(),
        });
        runs.push(data);
    }
    let mut csv = String::from(
        "condition,seed,train_episodes,eval_episodes,eval_success_rate,mean_train_episode_reward,train_success_rate,eval_success_rate_vs_scripted\n",
    );
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{episodes},{eval_n},{},{},{},{}\n",
            r.condition, r.seed, r.success, r.train_reward, r.train_success, r.success_vs_scripted
        ));
    }
    write_output(Some(&a.out.join("results.csv")), &csv)?;

    let mut summary = String::from(
        "condition,seeds,success_mean,success_ci_low,success_ci_high,reward_mean,reward_ci_low,reward_ci_high,train_success_mean,train_success_ci_low,train_success_ci_high,paper_success,paper_reward,success_vs_scripted_mean,success_vs_scripted_ci_low,success_vs_scripted_ci_high\n",
    );
    let mut table_rows = Vec::new();
    for &c in &conditions {
        let mine: Vec<_> = rows.iter().filter(|r| r.condition == c.name).collect();
        let over_seeds =
            |f: fn(&RunRow) -> f64| mean_ci(&mine.iter().map(|r| f(r)).collect::<Vec<f64>>());
        let (s, r, tr, vs) = (
            over_seeds(|r| r.success),
            over_seeds(|r| r.train_reward),
            over_seeds(|r| r.train_success),
            over_seeds(|r| r.success_vs_scripted),
        );
        let paper = PAPER.iter().find(|p| p.0 == c.name);
        summary.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            c.name,
            s.n,
            s.mean,
            s.low(),
            s.high(),
            r.mean,
            r.low(),
            r.high(),
            tr.mean,
            tr.low(),
            tr.high(),
            paper.map_or("", |p| p.1),
            paper.map_or("", |p| p.2),
            vs.mean,
            vs.low(),
            vs.high()
        ));
        let ci = |m: crate::analysis::MeanCi, pct: bool| {
            let k = if pct { 100.0 } else { 1.0 };
            let unit = if pct { "%" } else { "" };
            if m.half_width.is_nan() {
                format!("{}{unit}", fmt_sig(k * m.mean, 4))
            } else {
                format!(
                    "{:.2}{unit} ± {:.2} ({:.2}..{:.2})",
                    k * m.mean,
                    k * m.half_width,
                    k * m.low(),
                    k * m.high()
                )
            }
        };
        table_rows.push(vec![
            c.name.to_string(),
            ci(s, true),
            paper.map_or("—".into(), |p| p.1.to_string()),
            ci(r, false),
            paper.map_or("—".into(), |p| p.2.to_string()),
            ci(tr, true),
            ci(vs, true),
        ]);
    }
    write_output(Some(&a.out.join("summary.csv")), &summary)?;
    let mut text = format!(
        "{}: {} conditions × {seeds} seeds × {episodes} episodes ({} preset), {eval_n} evaluation episodes per run against the co-trained criminal and as many against the scripted one; mean and t-based 95% CI over seeds\n",
        a.map,
        conditions.len(),
        Preset::from(a.preset).name()
    );
    text.push_str(&table(
        &[
            "condition",
            "success (ours)",
            "success (paper)",
            "mean training episode reward (ours)",
            "reward (paper)",
            "training captures (ours)",
            "success vs scripted criminal (ours)",
        ],
        &table_rows,
        &[false, true, true, true, true, true, true],
        "  ",
    ));
    let mut t = timings.into_inner().expect("no panic holds it");
    let trained_now: u64 = t.iter().map(|x| x.1).sum();
    let all = total as u64 * episodes;
    if trained_now == all {
        text.push_str(&format!(
            "  training wall time {train_wall:.1} s for {total} runs; the paper's figures are its reported numbers, for reference only\n"
        ));
    } else {
        // Resumed or skipped runs: the wall time covers only what this invocation trained.
        text.push_str(&format!(
            "  training wall time {train_wall:.1} s for the {trained_now} of {all} episodes trained by this invocation (the rest by earlier ones; timing.csv per run); the paper's figures are its reported numbers, for reference only\n"
        ));
    }
    write_output(Some(&a.out.join("summary.txt")), &text)?;
    // A run this invocation found finished keeps the row of the invocation that trained it.
    let earlier = std::fs::read_to_string(a.out.join("timing.csv")).unwrap_or_default();
    let mut timing = String::from("run,episodes_this_session,wall_s\n");
    t.sort_by(|x, y| x.0.cmp(&y.0));
    for (run, n, s) in t {
        let kept = (n == 0)
            .then(|| {
                earlier
                    .lines()
                    .skip(1)
                    .find(|l| l.split(',').next() == Some(run.as_str()))
            })
            .flatten();
        match kept {
            Some(line) => timing.push_str(&format!("{line}\n")),
            None => timing.push_str(&format!("{run},{n},{s:.1}\n")),
        }
    }
    write_output(Some(&a.out.join("timing.csv")), &timing)?;
    write_report(&runs, &a.out, (episodes / 20).max(1), &a.map, a.png)?;
    write_output(None, &text)?;
    Ok(Outcome::Found)
}

/// Write `episodes_all.csv`, `curves.csv`, `engagement.csv`, `learning_curves.svg`,
/// `engagement.svg` and `trajectory.svg` (evaluation episode 0 of the first run) to `out`,
/// and the charts and the map as PNG too when `png`.
fn write_report(
    runs: &[RunData],
    out: &Path,
    bin: u64,
    title: &str,
    png: bool,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut written = Vec::new();
    let mut put_bytes = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
        let p = out.join(name);
        crate::db::write_atomic(&p, bytes)?;
        written.push(p);
        Ok(())
    };
    put_bytes("episodes_all.csv", merged_episodes_csv(runs).as_bytes())?;
    let pts = curves(runs, bin);
    put_bytes("curves.csv", curves_csv(&pts).as_bytes())?;
    put_bytes("learning_curves.svg", curves_svg(&pts, title)?.as_bytes())?;
    if png {
        put_bytes("learning_curves.png", &curves_png(&pts, title)?)?;
    }
    let (svg, png_bytes, rows) = engagement_by_type(runs, png)?;
    if let Some(b) = png_bytes {
        put_bytes("engagement.png", &b)?;
    }
    let mut csv = String::from("condition,robot_type,engagement,captures\n");
    for (c, t, s, n) in rows {
        csv.push_str(&format!("{c},{t},{s},{n}\n"));
    }
    put_bytes("engagement.csv", csv.as_bytes())?;
    put_bytes("engagement.svg", svg.as_bytes())?;
    if let Some(first) = runs.first() {
        let p = Policies::load(&first.dir)?;
        let e = eval_episode(
            &p.built,
            &p.actor,
            p.config.run.criminal.into(),
            p.config.maddpg.action_repeat,
            eval_seed(p.config.run.seed, 0),
            true,
        );
        let traj = e.trajectory.unwrap_or_default();
        let db = &p.built.arena.db;
        let mut agents: Vec<(String, String)> = p
            .config
            .run
            .team
            .iter()
            .zip(&p.config.run.robot_types)
            .map(|(i, t)| (i.clone(), t.clone()))
            .collect();
        agents.push(("criminal".into(), db.robot(db.target()).name.clone()));
        let per: Vec<(String, String, Vec<[f64; 2]>)> = agents
            .into_iter()
            .enumerate()
            .map(|(k, (id, ty))| (id, ty, traj.iter().map(|s| s[k]).collect()))
            .collect();
        let title = format!(
            "{}: {} evaluation episode 0, {:?} after {:.1} s",
            p.built.arena.map.name,
            first.condition,
            e.status,
            f64::from(e.sim_steps) * p.built.arena.config.dt_s
        );
        put_bytes(
            "trajectory.svg",
            map_svg(&p.built.arena.map, db, &per, &title).as_bytes(),
        )?;
        if png {
            put_bytes(
                "trajectory.png",
                &map_png(&p.built.arena.map, db, &per, &title)
                    .map_err(|e| Error::request(format!("plot: {e}")))?,
            )?;
        }
    }
    Ok(written)
}

/// Arguments of `mixrl report`.
#[derive(Debug, Args)]
pub(crate) struct ReportArgs {
    /// Run directories (from `mixrl train` or `reproduce`'s runs/)
    #[arg(long, num_args = 1.., required = true, value_name = "DIR")]
    runs: Vec<PathBuf>,
    /// Output directory for the CSVs and figures
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Episodes per learning-curve point [default: a twentieth of the shortest run]
    #[arg(long)]
    bin: Option<u64>,
    /// Also write the charts as PNG (the map stays SVG)
    #[arg(long)]
    png: bool,
}

pub(crate) fn run_report(a: ReportArgs) -> anyhow::Result<Outcome> {
    let runs: Vec<RunData> = a
        .runs
        .iter()
        .map(|d| read_run(d))
        .collect::<Result<_, _>>()?;
    let shortest = runs
        .iter()
        .map(|r| r.episodes.len() as u64)
        .min()
        .unwrap_or(0);
    if shortest == 0 {
        return Err(Error::request("--runs: a run has no finished episode yet").into());
    }
    let bin = a.bin.unwrap_or((shortest / 20).max(1));
    let title = runs[0].config.run.map.clone();
    let written = write_report(&runs, &a.out, bin, &title, a.png)?;
    for p in written {
        println!("{}", p.display());
    }
    Ok(Outcome::Found)
}
