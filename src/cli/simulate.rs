//! `mixrl simulate`: scripted pursuit-evasion episodes on a map.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{csv_text, fmt_sig, table, write_output, CommonArgs, Format};
use super::Outcome;
use crate::analysis::map_svg;
use crate::sim::PoliceScript;

use crate::experiment::{outcome_stats, OutcomeStats};
use crate::rl::{eval_episode, eval_seed, evaluate, CriminalKind, EvalEpisode, Policies};
use crate::sim::{
    episode_seed, run_many_with, run_scripted_with, Arena, EpisodeSummary, Replay, ReplayAgent,
    ReplayControls, Status,
};

/// An evaluation episode in the simulator's summary form.
fn eval_summary(e: EvalEpisode) -> EpisodeSummary {
    EpisodeSummary {
        seed: e.seed,
        steps: e.sim_steps,
        status: e.status,
        capture_time_s: e.capture_time_s,
        engaged: e.engaged,
        police_reward: vec![e.police_reward],
        criminal_reward: e.criminal_reward,
        trajectory_hash: 0,
        trajectory: e.trajectory,
    }
}

/// Arguments of `mixrl simulate`.
#[derive(Debug, Args)]
pub(crate) struct SimulateArgs {
    /// Map: a bundled name or a path
    #[arg(long, default_value = "risman_plaza")]
    map: String,
    /// Police team: fleet ids, comma-separated
    #[arg(
        long,
        value_delimiter = ',',
        required_unless_present = "policy",
        conflicts_with = "policy",
        value_name = "ID,ID,.."
    )]
    team: Vec<String>,
    /// Run the learned policies of a training run (its map, team and criminal) instead of the scripted ones
    #[arg(long = "run", alias = "policy", value_name = "DIR")]
    policy: Option<PathBuf>,
    /// Fleet the ids come from: a bundled name or a path
    #[arg(long, default_value = "paper")]
    fleet: String,
    /// Scripted police (without --run): `intercept` (the stronger) or `chase` (docs/cli.md)
    #[arg(
        long,
        value_enum,
        default_value = "intercept",
        conflicts_with = "policy"
    )]
    police: PoliceScript,
    /// Episodes to run
    #[arg(long, default_value_t = 100)]
    episodes: u64,
    /// Run seed; episode i uses a seed derived from it [default: 0; with --run the run's seed, as eval]
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Draw the map and episode 0's trajectories to this SVG file
    #[arg(long, value_name = "FILE.svg")]
    svg: Option<PathBuf>,
    /// Save episode 0 as a JSON replay
    #[arg(long, value_name = "FILE.json")]
    record: Option<PathBuf>,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

/// The episodes a `simulate` ran, and what they ran on.
struct Simulated {
    arena: std::sync::Arc<Arena>,
    team: Vec<crate::db::RobotTypeId>,
    ids: Vec<String>,
    opponent: &'static str,
    summaries: Vec<EpisodeSummary>,
    /// Episode 0 with its trajectory, for `--svg` and `--record`.
    ep0: Option<EpisodeSummary>,
    /// With --run: episode 0's observations, actions and rewards, for `--record`.
    controls: Option<ReplayControls>,
    /// The seed the episodes ran from.
    seed: u64,
}

/// A learned episode's observations, actions and rewards as a replay file holds them.
fn replay_controls(p: &Policies, e: &EvalEpisode) -> Option<ReplayControls> {
    let c = e.controls.as_ref()?;
    let wide = |v: &Vec<Vec<f32>>| -> Vec<Vec<f64>> {
        v.iter()
            .map(|r| r.iter().map(|&x| f64::from(x)).collect())
            .collect()
    };
    let mut agents = p.config.run.team.clone();
    if p.has_learned_criminal() {
        agents.push("criminal".into());
    }
    Some(ReplayControls {
        agents,
        action_repeat: p.config.maddpg.action_repeat,
        observations: wide(&c.observations),
        actions: wide(&c.actions),
        rewards: c.rewards.clone(),
    })
}

/// Run the episodes: the learned policies of `--run`, else the scripted police.
fn simulate(a: &SimulateArgs, on_done: &(dyn Fn() + Sync)) -> anyhow::Result<Simulated> {
    let pool = super::common::pool(a.threads)?;
    let want_ep0 = a.svg.is_some() || a.record.is_some();
    Ok(match &a.policy {
        Some(dir) => {
            let p = Policies::load(dir)?;
            let seed = a.seed.unwrap_or(p.config.run.seed);
            let summaries: Vec<EpisodeSummary> = pool
                .install(|| evaluate(&p, a.episodes, seed, on_done))
                .into_iter()
                .map(eval_summary)
                .collect();
            let e0 = want_ep0.then(|| {
                eval_episode(
                    &p.built,
                    &p.actor,
                    p.config.run.criminal.into(),
                    p.config.maddpg.action_repeat,
                    eval_seed(seed, 0),
                    true,
                )
            });
            let controls = e0.as_ref().and_then(|e| replay_controls(&p, e));
            let ep0 = e0.map(eval_summary);
            let opponent = match p.config.run.criminal {
                CriminalKind::Learned => "the learned criminal",
                CriminalKind::Scripted => "the scripted criminal",
            };
            Simulated {
                ids: p.config.run.team.clone(),
                arena: p.built.arena,
                team: p.built.team,
                opponent,
                summaries,
                ep0,
                controls,
                seed,
            }
        }
        None => {
            let seed = a.seed.unwrap_or(0);
            let (data, db, scenario) = a.common.load()?;
            let map = data.map(&a.map, &db)?;
            let fleet = data.fleet(&a.fleet, &db)?;
            let team = fleet.team_types(&a.team)?;
            let arena = Arena::new(db, map, crate::experiment::scenario_sim_config(&scenario));
            let police = a.police;
            let summaries =
                pool.install(|| run_many_with(&arena, &team, seed, a.episodes, police, on_done));
            let ep0 = want_ep0
                .then(|| run_scripted_with(&arena, &team, episode_seed(seed, 0), true, police));
            Simulated {
                arena,
                team,
                ids: a.team.clone(),
                opponent: "the scripted criminal",
                summaries,
                ep0,
                controls: None,
                seed,
            }
        }
    })
}

pub(crate) fn run(a: SimulateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.svg.as_deref(), a.record.as_deref()])?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let progress = super::common::Progress::new("simulate", a.episodes, "episodes");
    let on_done = || progress.inc();
    let sim = simulate(&a, &on_done)?;
    progress.finish();
    let stats = outcome_stats(
        sim.summaries
            .iter()
            .map(|s| (s.status, s.capture_time_s, s.engaged.as_slice())),
        sim.team.len(),
    );
    let text = match a.format {
        Format::Csv => simulate_csv(&a, &sim, &stats)?,
        Format::Table => simulate_table(&a, &sim, &stats),
    };
    write_output(a.out.as_deref(), &text)?;
    if let Some(ep) = &sim.ep0 {
        write_episode0(&a, &sim, ep)?;
    }
    Ok(Outcome::Found)
}

fn simulate_csv(a: &SimulateArgs, sim: &Simulated, st: &OutcomeStats) -> anyhow::Result<String> {
    let db = &sim.arena.db;
    let team_label = sim.ids.join("+");
    let rows: Vec<Vec<String>> = (0..sim.team.len())
        .map(|i| {
            vec![
                sim.arena.map.name.clone(),
                team_label.clone(),
                sim.ids[i].clone(),
                db.robot(sim.team[i]).name.clone(),
                a.episodes.to_string(),
                fmt_sig(st.success, 6),
                fmt_sig(st.site_rate, 6),
                fmt_sig(st.truncated_rate, 6),
                st.mean_capture_s.map_or(String::new(), |t| fmt_sig(t, 6)),
                fmt_sig(st.engagement[i], 6),
            ]
        })
        .collect();
    csv_text(
        &[
            "map",
            "team",
            "robot",
            "robot_type",
            "episodes",
            "success_rate",
            "site_rate",
            "truncated_rate",
            "mean_capture_time_s",
            "capture_share",
        ],
        &rows,
    )
}

fn simulate_table(a: &SimulateArgs, sim: &Simulated, st: &OutcomeStats) -> String {
    let db = &sim.arena.db;
    let mut s = format!(
        "{}: team {}{} vs {}, {} episodes, seed {}\n  success (capture) {:.1}% (95% CI {:.1}..{:.1}%), site reached {:.1}%, truncated {:.1}%, mean capture time {}\n",
        sim.arena.map.name,
        sim.ids.join("+"),
        match (a.policy.is_some(), a.police) {
            (true, _) => " (learned policies)",
            (false, PoliceScript::Intercept) => " (intercept police)",
            (false, PoliceScript::Chase) => "",
        },
        sim.opponent,
        a.episodes,
        sim.seed,
        100.0 * st.success,
        100.0 * st.ci.0,
        100.0 * st.ci.1,
        100.0 * st.site_rate,
        100.0 * st.truncated_rate,
        st.mean_capture_s.map_or("-".to_string(), |t| format!("{t:.1} s"))
    );
    let rows: Vec<Vec<String>> = (0..sim.team.len())
        .map(|i| {
            vec![
                sim.ids[i].clone(),
                db.robot(sim.team[i]).name.clone(),
                format!("{:.1}%", 100.0 * st.engagement[i]),
            ]
        })
        .collect();
    s.push_str(&table(
        &["robot", "type", "in captures"],
        &rows,
        &[false, false, true],
        "  ",
    ));
    s
}

/// `--svg` and `--record`: episode 0 as a map with trajectories and as a replay file.
fn write_episode0(a: &SimulateArgs, sim: &Simulated, ep: &EpisodeSummary) -> anyhow::Result<()> {
    let (arena, db) = (&sim.arena, &sim.arena.db);
    let map_name = arena.map.name.clone();
    let seed0 = ep.seed;
    let traj = ep.trajectory.clone().unwrap_or_default();
    let mut agents: Vec<ReplayAgent> = (0..sim.team.len())
        .map(|i| ReplayAgent {
            id: sim.ids[i].clone(),
            robot: db.robot(sim.team[i]).name.clone(),
            kind: db.robot(sim.team[i]).kind.as_str().into(),
        })
        .collect();
    agents.push(ReplayAgent {
        id: "criminal".into(),
        robot: db.robot(db.target()).name.clone(),
        kind: "ugv".into(),
    });
    let outcome = match ep.status {
        Status::Captured => "captured",
        Status::SiteReached => "site_reached",
        _ => "truncated",
    };
    if let Some(p) = &a.svg {
        let per_agent: Vec<(String, String, Vec<[f64; 2]>)> = agents
            .iter()
            .enumerate()
            .map(|(k, ag)| {
                (
                    ag.id.clone(),
                    ag.robot.clone(),
                    traj.iter().map(|s| s[k]).collect(),
                )
            })
            .collect();
        let title = format!(
            "{map_name}: episode 0 (seed {seed0}), {outcome} after {:.1} s",
            f64::from(ep.steps) * arena.config.dt_s
        );
        write_output(Some(p), &map_svg(&arena.map, &arena.db, &per_agent, &title))?;
    }
    if let Some(p) = &a.record {
        let replay = Replay {
            version: 1,
            map: map_name,
            map_path: arena.map.path.display().to_string(),
            cell_size_m: arena.map.cell_size_m,
            dt_s: arena.config.dt_s,
            seed: seed0,
            engaged: ep.engaged.iter().map(|&i| sim.ids[i].clone()).collect(),
            agents,
            positions: traj,
            outcome: outcome.into(),
            controls: sim.controls.clone(),
        };
        write_output(Some(p), &serde_json::to_string(&replay)?)?;
    }
    Ok(())
}
