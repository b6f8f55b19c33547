//! `mixrl simulate`: pursuit-evasion episodes on a map (the job is
//! `experiment::simulate`; this file parses and formats).

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{csv_text, fmt_sig, table, write_output, CommonArgs, Format};
use super::Outcome;
use crate::analysis::map_svg;
use crate::experiment::{simulate, OutcomeStats, SimulateRequest, Simulation};
use crate::sim::{EpisodeSummary, PoliceScript};

/// Arguments of `mixrl simulate`.
#[derive(Debug, Args)]
pub(crate) struct SimulateArgs {
    /// Map: a bundled name or a path (not with --run: the run's own)
    #[arg(long, default_value = "risman_plaza", conflicts_with = "policy")]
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
    /// Fleet the ids come from: a bundled name or a path (not with --run)
    #[arg(long, default_value = "paper", conflicts_with = "policy")]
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

impl SimulateArgs {
    /// The library's request.
    fn request(&self) -> SimulateRequest {
        SimulateRequest {
            data_dir: self.common.data_dir.clone(),
            scenario: self.common.config.clone(),
            map: self.map.clone(),
            fleet: self.fleet.clone(),
            team: self.team.clone(),
            police: self.police,
            run: self.policy.clone(),
            episodes: self.episodes,
            seed: self.seed,
            keep_episode0: self.svg.is_some() || self.record.is_some(),
        }
    }
}

pub(crate) fn run(a: SimulateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.svg.as_deref(), a.record.as_deref()])?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let progress = super::common::Progress::new("simulate", a.episodes, "episodes");
    let on_done = || progress.inc();
    let request = a.request();
    let sim = super::common::pool(a.threads)?.install(|| simulate(&request, &on_done))?;
    progress.finish();
    let stats = sim.stats();
    let text = match a.format {
        Format::Csv => simulate_csv(&sim, &stats)?,
        Format::Table => simulate_table(&sim, &stats),
    };
    write_output(a.out.as_deref(), &text)?;
    if let Some(ep) = &sim.episode0 {
        write_episode0(&a, &sim, ep)?;
    }
    Ok(Outcome::Found)
}

fn simulate_csv(sim: &Simulation, st: &OutcomeStats) -> anyhow::Result<String> {
    let db = &sim.arena.db;
    let team_label = sim.ids.join("+");
    let rows: Vec<Vec<String>> = (0..sim.team.len())
        .map(|i| {
            vec![
                sim.arena.map.name.clone(),
                team_label.clone(),
                sim.ids[i].clone(),
                db.robot(sim.team[i]).name.clone(),
                sim.summaries.len().to_string(),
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

fn simulate_table(sim: &Simulation, st: &OutcomeStats) -> String {
    let db = &sim.arena.db;
    let mut s = format!(
        "{}: team {}{} vs {}, {} episodes, seed {}\n  success (capture) {:.1}% (95% CI {:.1}..{:.1}%), site reached {:.1}%, truncated {:.1}%, mean capture time {}\n",
        sim.arena.map.name,
        sim.ids.join("+"),
        match (sim.learned.is_some(), sim.police) {
            (true, _) => " (learned policies)",
            (false, PoliceScript::Intercept) => " (intercept police)",
            (false, PoliceScript::Chase) => "",
        },
        if sim.learned_criminal {
            "the learned criminal"
        } else {
            "the scripted criminal"
        },
        sim.summaries.len(),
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
fn write_episode0(a: &SimulateArgs, sim: &Simulation, ep: &EpisodeSummary) -> anyhow::Result<()> {
    let arena = &sim.arena;
    if let Some(p) = &a.svg {
        let title = format!(
            "{}: episode 0 (seed {}), {} after {:.1} s",
            arena.map.name,
            ep.seed,
            ep.status.name(),
            f64::from(ep.steps) * arena.config.dt_s
        );
        write_output(
            Some(p),
            &map_svg(&arena.map, &arena.db, &sim.tracks(ep), &title),
        )?;
    }
    if let Some(p) = &a.record {
        write_output(Some(p), &serde_json::to_string(&sim.replay(ep))?)?;
    }
    Ok(())
}
