//! `mixrl train` and `mixrl eval`: Mix-RL / MADDPG training runs on disk and the
//! evaluation of their policies.

#![forbid(unsafe_code)]

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use super::common::{
    csv_text, fmt_sig, opponent_mode, pool, table, write_output, Format, OpponentArg, Switch,
};
use super::Outcome;
use crate::error::Error;
use crate::experiment::{
    evaluate_policy_file, generalist_run_config, run_config, summarize, EvalSummary,
    GeneralistRunRequest, PolicyEnvRequest, PolicyEvalRequest, RunRequest,
};
use crate::rl::{
    evaluate_noisy, CriminalKind, CriminalMode, Policies, Preset, PriorKind, Run, RunConfig,
    DEFAULT_CHECKPOINT_EVERY,
};

/// Arguments of `mixrl train`.
#[derive(Debug, Args)]
pub(crate) struct TrainArgs {
    /// Continue the killed or unfinished run in DIR from its last checkpoint (every other option comes from DIR/config.toml)
    #[arg(long, value_name = "DIR", conflicts_with_all = ["map", "team", "fleet", "episodes", "seed", "proficiency", "prior", "criminal", "config", "preset", "out", "checkpoint_every", "area", "keep_replay", "data_dir", "generalist"])]
    pub(crate) resume: Option<PathBuf>,
    /// With --resume: raise the run's episode target to N (the one key of a run's config that may change; a hand-edited config.toml is refused)
    #[arg(long, value_name = "N", requires = "resume")]
    pub(crate) extend_to: Option<u64>,
    /// Map: a bundled name or a path
    #[arg(long, default_value = "risman_plaza")]
    pub(crate) map: String,
    /// Police team: fleet ids, comma-separated [default: the whole fleet]
    #[arg(long, value_delimiter = ',', value_name = "ID,ID,..")]
    pub(crate) team: Vec<String>,
    /// Fleet the police come from: a bundled name or a path
    #[arg(long, default_value = "paper")]
    pub(crate) fleet: String,
    /// Training episodes
    #[arg(long, default_value_t = 20_000)]
    pub(crate) episodes: u64,
    /// Run seed: weights, noise, replay sampling and episode seeds derive from it
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// The proficiency reward R_position: on is Mix-RL, off is plain MADDPG
    #[arg(long, value_enum, default_value = "on")]
    pub(crate) proficiency: Switch,
    /// Assignment prior: `optimizer` gives the best team of `mixrl teams` for the area full engagement weight, the others maddpg.prior_other_weight
    #[arg(long, value_enum, default_value = "none")]
    pub(crate) prior: PriorKind,
    /// Task area for the prior [default: the map's only area]
    #[arg(long)]
    pub(crate) area: Option<String>,
    /// Who controls the criminal
    #[arg(long, value_enum, default_value = "learned")]
    pub(crate) criminal: CriminalKind,
    /// Training config (TOML with optional [sim], [maddpg], [learn] and, for MAPPO, [ppo] tables; its keys override the preset's)
    #[arg(long = "training", alias = "config", value_name = "FILE")]
    pub(crate) config: Option<PathBuf>,
    /// Named training values to start from: `paper` (the formulas as written, openai/maddpg's hyper-parameters), `tuned` (the best measured, docs/training.md: now `mappo`'s values), `mappo` (MAPPO on batched worlds) or `matd3` (MATD3, `tuned` until session 20)
    #[arg(long, value_enum, default_value = "tuned")]
    pub(crate) preset: Preset,
    /// Checkpoint every N episodes (and at the end); each holds the replay buffer (up to 1.13 GB on the plaza task)
    #[arg(long, default_value_t = DEFAULT_CHECKPOINT_EVERY, value_name = "N")]
    pub(crate) checkpoint_every: u64,
    /// Run directory to create
    #[arg(long, value_name = "DIR", required_unless_present = "resume")]
    pub(crate) out: Option<PathBuf>,
    /// Worker threads for the updates [default: all cores]; results do not depend on it
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Data directory with capabilities/, maps/, fleets/ [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    pub(crate) data_dir: Option<PathBuf>,
    /// Keep the replay buffer in the final checkpoint (up to 1.13 GB on the plaza task), so
    /// that the run can later be extended exactly; by default a finished run keeps its
    /// weights and counters only
    #[arg(long)]
    pub(crate) keep_replay: bool,
    /// Train one capability-conditioned police policy for every team (the generalist): each episode draws a map and a composition from the [tasks] section (default: the bundled generalist's maps, types and sizes; a --training file may set any of its keys), MAPPO without the entropy bonus, the scripted criminal; the run writes DIR/policy.safetensors at every checkpoint, which `--policy DIR` reads
    #[arg(long, conflicts_with_all = ["map", "team", "fleet", "proficiency", "prior", "area", "criminal", "preset", "keep_replay"])]
    pub(crate) generalist: bool,
    /// Stop after this many episodes of the run as if killed (for tests of --resume)
    #[arg(long, hide = true)]
    pub(crate) stop_after: Option<u64>,
}

impl TrainArgs {
    /// The library's request for these options.
    pub(crate) fn request(&self) -> RunRequest {
        RunRequest {
            data_dir: self.data_dir.clone(),
            map: self.map.clone(),
            fleet: self.fleet.clone(),
            team: self.team.clone(),
            area: self.area.clone(),
            episodes: self.episodes,
            seed: self.seed,
            proficiency: self.proficiency == Switch::On,
            prior: self.prior,
            criminal: self.criminal,
            config: self.config.clone(),
            preset: self.preset,
            checkpoint_every: self.checkpoint_every,
            keep_replay: self.keep_replay,
            position: None,
        }
    }
}

/// The run configuration of `a`, its notes printed.
fn new_config(a: &TrainArgs) -> anyhow::Result<RunConfig> {
    if a.generalist {
        return Ok(generalist_run_config(&GeneralistRunRequest {
            data_dir: a.data_dir.clone(),
            episodes: a.episodes,
            seed: a.seed,
            config: a.config.clone(),
            checkpoint_every: a.checkpoint_every,
        })?);
    }
    let prepared = run_config(&a.request())?;
    for n in &prepared.notes {
        eprintln!("mixrl: note: {n}");
    }
    Ok(prepared.config)
}

pub(crate) fn run_train(a: TrainArgs) -> anyhow::Result<Outcome> {
    if a.extend_to.is_some() && a.resume.is_none() {
        // (clap's `requires = "resume"` alone let `--extend-to N --out DIR` through)
        return Err(Error::request(
            "--extend-to goes with --resume DIR (a new run's target is --episodes)",
        )
        .into());
    }
    // Before the run directory exists: a refused --threads leaves nothing behind.
    let pool = pool(a.threads)?;
    let mut run = match &a.resume {
        Some(dir) => Run::resume_to(dir, a.extend_to)?,
        None => {
            let cfg = new_config(&a)?;
            Run::create(a.out.as_deref().expect("clap requires --out"), cfg)?
        }
    };
    let total = run.config.run.episodes;
    let start = run.trainer.episodes();
    if run.finished() {
        eprintln!(
            "mixrl: {}: all {total} episodes are done",
            run.dir.display()
        );
        return Ok(Outcome::Found);
    }
    let tty = std::io::stderr().is_terminal();
    let bar = tty.then(|| {
        let b = indicatif::ProgressBar::new(total);
        b.set_position(start);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} episodes {per_sec} eta {eta} {msg}",
            )
            .expect("valid template"),
        );
        b
    });
    let mut progress = crate::experiment::TrainingProgress::new(100);
    let every = (total / 20).max(1);
    let t0 = std::time::Instant::now();
    let mut on_episode = |rec: &crate::rl::EpisodeRecord| {
        progress.record(rec);
        let done = rec.index + 1;
        match &bar {
            Some(b) => {
                b.set_position(done);
                b.set_message(progress.summary().text());
            }
            None if done.is_multiple_of(every) || done == total => {
                let el = t0.elapsed().as_secs_f64();
                eprintln!(
                    "train: {done}/{total} episodes, {:.1} episodes/s, {}",
                    (done - start) as f64 / el.max(1e-9),
                    progress.summary().text()
                );
            }
            None => {}
        }
    };
    pool.install(|| run.train(a.stop_after, &mut on_episode))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    report_end(&run, start, t0.elapsed().as_secs_f64(), &progress.summary());
    Ok(Outcome::Found)
}

/// The end of a `train` session: a note when the learners never acted, then the totals.
fn report_end(run: &Run, start: u64, secs: f64, s: &crate::experiment::ProgressSummary) {
    if s.episodes > 0 && s.demonstrations == s.episodes {
        eprintln!(
            "mixrl: note: every episode of this session was a scripted demonstration (learn.demo_episodes); the learned police have not acted yet, so `mixrl eval` measures untrained actors"
        );
    }
    eprintln!(
        "mixrl: {}: {} episodes ({} this session) in {:.1} s, {} updates; {}",
        run.dir.display(),
        run.trainer.episodes(),
        run.trainer.episodes() - start,
        secs,
        run.trainer.updates_done(),
        if run.finished() {
            "done".to_string()
        } else {
            format!(
                "stopped; continue with `mixrl train --resume {}`",
                run.dir.display()
            )
        }
    );
}

/// Arguments of `mixrl eval`.
#[derive(Debug, Args)]
pub(crate) struct EvalArgs {
    /// Run directory (from `mixrl train`); a generalist run's (`train --generalist`) is its policy file, as --policy
    #[arg(long, value_name = "DIR", required_unless_present = "policy")]
    run: Option<PathBuf>,
    /// A generalist policy: the bundled `generalist`, a policy file (capability-conditioned, for any team; docs/generalist.md) or a generalist run's directory, to run instead of a run's policies, on --map with --team from --fleet, against the scripted criminal
    #[arg(long, value_name = "FILE", conflicts_with_all = ["run", "opponent", "noise"])]
    policy: Option<PathBuf>,
    /// With --policy: the map, a bundled name or a path [default: risman_plaza]
    #[arg(long)]
    map: Option<String>,
    /// With --policy: the fleet, a bundled name or a path [default: paper]
    #[arg(long)]
    fleet: Option<String>,
    /// With --policy: police ids from the fleet, comma-separated [default: the whole fleet]
    #[arg(long, value_delimiter = ',')]
    team: Vec<String>,
    /// With --policy: data directory [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
    /// With --policy: a fault during every episode, `robot[.terrain].field=factor@Ts` (whatif's syntax with a time: `iris.v_max=0.5@20s`, `firefly.obs_radius=0@10s`); from then on that type's robots run degraded, in the simulator and in the policy's capability input; repeatable
    #[arg(long, value_name = "SPEC")]
    fault: Vec<String>,
    /// Evaluation episodes
    #[arg(long, default_value_t = 500)]
    episodes: u64,
    /// Evaluation seed [default: the run's seed]; episodes use a seed stream apart from training's
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads [default: all cores]; results do not depend on it
    #[arg(long)]
    threads: Option<usize>,
    /// Criminal to evaluate against: the run's own (`trained` when it learned one, else `scripted`), or the named one
    #[arg(long, value_enum, default_value = "own")]
    opponent: OpponentArg,
    /// Gaussian noise of this standard deviation on the actors' actions (a diagnostic: how much the policy relies on exploration noise) [default: 0, deterministic]
    #[arg(long, default_value_t = 0.0, value_name = "SIGMA")]
    noise: f64,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
}

pub(crate) fn run_eval(a: EvalArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let with_policy =
        a.map.is_some() || a.fleet.is_some() || !a.team.is_empty() || !a.fault.is_empty();
    // A generalist run's directory is its policy file: `--run R` is `--policy R`.
    let general = a
        .run
        .as_ref()
        .filter(|r| {
            r.join(crate::rl::POLICY_FILE).is_file()
                || RunConfig::load(&r.join("config.toml")).is_ok_and(|c| c.tasks.is_some())
        })
        .cloned();
    if let Some(r) = general {
        return eval_policy_file(&a, &r);
    }
    if a.policy.is_none() && (with_policy || a.data_dir.is_some()) {
        return Err(Error::request(
            "--map, --fleet, --team, --fault and --data-dir go with --policy or a generalist run (a single-team run's map, team and data are its own)",
        )
        .into());
    }
    let run = match (&a.run, &a.policy) {
        (_, Some(policy)) => return eval_policy_file(&a, policy),
        (Some(run), None) => run.clone(),
        (None, None) => return Err(Error::request("eval: give --run or --policy").into()),
    };
    let p = Policies::load(&run)?;
    let seed = a.seed.unwrap_or(p.config.run.seed);
    let progress = super::common::Progress::new("eval", a.episodes, "episodes");
    let on_done = || progress.inc();
    let opponent = opponent_mode(a.opponent, &p, &run)?;
    if !(a.noise.is_finite() && a.noise >= 0.0) {
        return Err(Error::request(format!(
            "--noise: {} must be finite and at least 0",
            a.noise
        ))
        .into());
    }
    let eps = pool(a.threads)?
        .install(|| evaluate_noisy(&p, opponent, a.episodes, seed, a.noise, &on_done));
    progress.finish();
    let s = summarize(&eps, p.config.run.team.len());
    let text = match a.format {
        Format::Csv => eval_csv(&run, &p, seed, &s)?,
        Format::Table => eval_table(&a, &run, &p, seed, &s, opponent),
    };
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}

/// `eval --format csv`: one row per police robot.
fn eval_csv(
    dir: &std::path::Path,
    p: &Policies,
    seed: u64,
    s: &EvalSummary,
) -> anyhow::Result<String> {
    let run = &p.config.run;
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| fmt_sig(v, 6));
    let rows: Vec<Vec<String>> = run
        .team
        .iter()
        .enumerate()
        .map(|(i, id)| {
            vec![
                run.map.clone(),
                dir.display().to_string(),
                p.trained_episodes.to_string(),
                s.episodes.to_string(),
                seed.to_string(),
                fmt_sig(s.success, 6),
                fmt_sig(s.ci.0, 6),
                fmt_sig(s.ci.1, 6),
                opt(s.mean_capture_s),
                fmt_sig(s.police_reward, 6),
                fmt_sig(s.criminal_reward, 6),
                id.clone(),
                run.robot_types[i].clone(),
                fmt_sig(s.engagement[i], 6),
            ]
        })
        .collect();
    csv_text(
        &[
            "map",
            "run",
            "trained_episodes",
            "episodes",
            "seed",
            "success_rate",
            "ci_low",
            "ci_high",
            "mean_capture_time_s",
            "police_reward",
            "criminal_reward",
            "robot",
            "robot_type",
            "engagement",
        ],
        &rows,
    )
}

/// `eval`'s table.
fn eval_table(
    a: &EvalArgs,
    dir: &std::path::Path,
    p: &Policies,
    seed: u64,
    s: &EvalSummary,
    opponent: CriminalMode,
) -> String {
    let run = &p.config.run;
    let mut out = format!(
        "{}: {} (trained {} episodes, proficiency {}, prior {}, criminal {}), {} evaluation episodes, seed {seed}\n  success (capture) {:.1}% (95% CI {:.1}..{:.1}%), mean capture time {}, mean episode reward: police {}, criminal {}\n",
        run.map,
        dir.display(),
        p.trained_episodes,
        if run.proficiency { "on" } else { "off" },
        match run.prior {
            PriorKind::None => "none".to_string(),
            PriorKind::Optimizer => run.prior_team.join("+"),
        },
        crate::error::choice_name(&run.criminal),
        s.episodes,
        100.0 * s.success,
        100.0 * s.ci.0,
        100.0 * s.ci.1,
        s.mean_capture_s.map_or("-".into(), |t| format!("{t:.1} s")),
        fmt_sig(s.police_reward, 4),
        fmt_sig(s.criminal_reward, 4),
    );
    if opponent != CriminalMode::from(run.criminal) {
        out.push_str("  (against the scripted criminal, not the co-trained one)\n");
    }
    if a.noise > 0.0 {
        out.push_str(&format!(
            "  (with action noise sigma {}, not the deterministic policy)\n",
            a.noise
        ));
    }
    let rows: Vec<Vec<String>> = run
        .team
        .iter()
        .enumerate()
        .map(|(i, id)| {
            vec![
                id.clone(),
                run.robot_types[i].clone(),
                format!("{:.1}%", 100.0 * s.engagement[i]),
            ]
        })
        .collect();
    out.push_str(&table(
        &["robot", "type", "in captures"],
        &rows,
        &[false, false, true],
        "  ",
    ));
    out
}

/// `eval --policy`: a generalist policy file on a team of any fleet, any map.
fn eval_policy_file(a: &EvalArgs, policy: &std::path::Path) -> anyhow::Result<Outcome> {
    let r = PolicyEvalRequest {
        world: PolicyEnvRequest {
            data_dir: a.data_dir.clone(),
            policy: policy.to_path_buf(),
            map: a.map.clone().unwrap_or_else(|| "risman_plaza".into()),
            fleet: a.fleet.clone().unwrap_or_else(|| "paper".into()),
            team: a.team.clone(),
        },
        episodes: a.episodes,
        seed: a.seed.unwrap_or(0),
        faults: a.fault.clone(),
    };
    let e = pool(a.threads)?.install(|| evaluate_policy_file(&r))?;
    let c = &e.capture;
    let (lo, hi) = crate::proficiency::wilson(c.captures, c.episodes);
    let text = match a.format {
        Format::Csv => csv_text(
            &["map", "policy", "team", "types", "episodes", "seed", "captures", "success_rate", "ci_low", "ci_high", "faults"],
            &[vec![
                e.map.clone(),
                policy.display().to_string(),
                e.team.join("+"),
                e.types.join("+"),
                c.episodes.to_string(),
                r.seed.to_string(),
                c.captures.to_string(),
                fmt_sig(c.rate(), 6),
                fmt_sig(lo, 6),
                fmt_sig(hi, 6),
                r.faults.join(";"),
            ]],
        )?,
        Format::Table => format!(
            "{}: generalist {} with {} ({}){}, {} deterministic episodes against the scripted criminal, seed {}\n  success (capture) {:.1}% (95% CI {:.1}..{:.1}%, Wilson), {} of {}\n",
            e.map,
            policy.display(),
            e.team.join("+"),
            e.types.join("+"),
            if r.faults.is_empty() {
                String::new()
            } else {
                format!(", faults {}", r.faults.join(", "))
            },
            c.episodes,
            r.seed,
            100.0 * c.rate(),
            100.0 * lo,
            100.0 * hi,
            c.captures,
            c.episodes,
        ),
    };
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}
