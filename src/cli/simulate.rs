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
    /// Map: a bundled name or a path (not with --run: the run's own) [default: risman_plaza]
    #[arg(long, conflicts_with = "run")]
    map: Option<String>,
    /// Police team: fleet ids, comma-separated (with --policy: default the whole fleet)
    #[arg(
        long,
        value_delimiter = ',',
        required_unless_present_any = ["run", "policy"],
        conflicts_with = "run",
        value_name = "ID,ID,.."
    )]
    team: Vec<String>,
    /// Run the learned policies of a training run (its map, team and criminal) instead of the scripted ones
    #[arg(long = "run", value_name = "DIR")]
    run: Option<PathBuf>,
    /// A generalist policy (the bundled `generalist` or a policy file, docs/generalist.md) plays --team of --fleet on --map against the scripted criminal; a run directory here is --run (the old spelling)
    #[arg(long, value_name = "FILE|DIR", conflicts_with = "run")]
    policy: Option<PathBuf>,
    /// A fault during every episode, `robot[.terrain].field=factor@Ts` (as `eval --policy --fault`): the scripted police or the generalist play on with the struck robots degraded (not with --run); repeatable
    #[arg(long, value_name = "SPEC", conflicts_with = "run")]
    fault: Vec<String>,
    /// Fleet the ids come from: a bundled name or a path (not with --run) [default: paper]
    #[arg(long, conflicts_with = "run")]
    fleet: Option<String>,
    /// Scripted police (without --run or --policy): `intercept` (the stronger) or `chase` (docs/cli.md)
    #[arg(
        long,
        value_enum,
        default_value = "intercept",
        conflicts_with_all = ["run", "policy"]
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
    /// The library's request: `--policy DIR` of a run directory is `--run DIR` (unless
    /// it is a generalist run's, whose policy file it reads), refused with the options a
    /// run has of its own.
    fn request(&self) -> anyhow::Result<SimulateRequest> {
        let (run, policy) = match &self.policy {
            // A generalist run's directory is its policy file (`DataDir::policy_path`).
            Some(p)
                if p.join("config.toml").is_file() && !p.join(crate::rl::POLICY_FILE).is_file() =>
            {
                let given = [
                    ("--map", self.map.is_some()),
                    ("--fleet", self.fleet.is_some()),
                    ("--team", !self.team.is_empty()),
                ];
                if let Some((flag, _)) = given.iter().find(|g| g.1) {
                    return Err(crate::error::Error::request(format!(
                        "{flag}: not with --run (--policy {} is a run directory, and a run's map, team and fleet are its own)",
                        p.display()
                    ))
                    .into());
                }
                (Some(p.clone()), None)
            }
            Some(p) => (None, Some(p.clone())),
            None => (self.run.clone(), None),
        };
        Ok(SimulateRequest {
            data_dir: self.common.data_dir.clone(),
            scenario: self.common.config.clone(),
            map: self.map.clone().unwrap_or_else(|| "risman_plaza".into()),
            fleet: self.fleet.clone().unwrap_or_else(|| "paper".into()),
            team: self.team.clone(),
            police: self.police,
            run,
            policy,
            faults: self.fault.clone(),
            episodes: self.episodes,
            seed: self.seed,
            keep_episode0: self.svg.is_some() || self.record.is_some(),
        })
    }
}

pub(crate) fn run(a: SimulateArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.svg.as_deref(), a.record.as_deref()])?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    let progress = super::common::Progress::new("simulate", a.episodes, "episodes");
    let on_done = || progress.inc();
    let request = a.request()?;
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
        "{}: team {}{}{} vs {}, {} episodes, seed {}\n  success (capture) {:.1}% (95% CI {:.1}..{:.1}%), site reached {:.1}%, truncated {:.1}%, mean capture time {}\n",
        sim.arena.map.name,
        sim.ids.join("+"),
        match (&sim.learned, sim.police) {
            (Some(crate::experiment::Learned::Policy(_)), _) => " (generalist policy)",
            (Some(_), _) => " (learned policies)",
            (None, PoliceScript::Intercept) => " (intercept police)",
            (None, PoliceScript::Chase) => "",
        },
        if sim.faults.is_empty() {
            String::new()
        } else {
            format!(" with faults {}", sim.faults.join(", "))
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
