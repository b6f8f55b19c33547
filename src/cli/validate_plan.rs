//! `mixrl validate-plan`: the planner's picks run by learned police beside every other
//! team of their size (the job is `experiment::judge_assignments`; this file parses and
//! formats).

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{csv_text, fmt_sig, pool, table, write_output, CommonArgs, Format, ModelKind};
use super::Outcome;
use crate::experiment::{judge_assignments, AssignmentCase, AssignmentRequest};

/// Arguments of `mixrl validate-plan`.
#[derive(Debug, Args)]
pub(crate) struct ValidatePlanArgs {
    /// The generalist policy that runs every team: the bundled `generalist` or a file
    #[arg(long, value_name = "FILE", default_value = "generalist")]
    policy: PathBuf,
    /// Fleet the teams are drawn from: a bundled name or a path
    #[arg(long, default_value = "campus")]
    fleet: String,
    /// Single-area maps whose best team of each size (`mixrl teams`' first row) is judged, comma-separated, or `none`
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "risman_plaza,library,student_center"
    )]
    maps: Vec<String>,
    /// Maps with a depot whose plan (`mixrl plan`) is judged area by area, each area run on the map named as the area; comma-separated, or `none`
    #[arg(long, value_delimiter = ',', default_value = "campus")]
    plan_maps: Vec<String>,
    /// Team sizes on the single-area maps, N or MIN..MAX
    #[arg(long, default_value = "2..4", value_name = "N|MIN..MAX")]
    size: String,
    /// Proficiency model that picks: v1, calibrated or fitted (as `teams --model`)
    #[arg(long, value_enum, default_value = "v1")]
    model: ModelKind,
    /// Calibrated table, or with --model fitted the parameter file [default: the data directory's]
    #[arg(long, value_name = "PATH")]
    table: Option<PathBuf>,
    /// Deterministic episodes per composition against the scripted criminal (the same episodes for every team and both police)
    #[arg(long, default_value_t = 500)]
    episodes: u64,
    /// Seed of the evaluation episodes
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Worker threads [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Also write one CSV row per case here (pick, best alternative, gap, verdict)
    #[arg(long, value_name = "FILE.csv")]
    summary: Option<PathBuf>,
    /// Also write every composition of every case here (`--format csv`'s rows)
    #[arg(long, value_name = "FILE.csv")]
    details: Option<PathBuf>,
    /// Output format: the cases as a table, or every composition of every case as CSV
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

/// `none` alone is the empty list.
fn names(v: &[String]) -> Vec<String> {
    if v.len() == 1 && v[0] == "none" {
        Vec::new()
    } else {
        v.to_vec()
    }
}

pub(crate) fn run(a: ValidatePlanArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref(), a.summary.as_deref(), a.details.as_deref()])?;
    let sizes = super::common::parse_size(&a.size)?;
    let req = AssignmentRequest {
        data_dir: a.common.data_dir.clone(),
        config: a.common.config.clone(),
        policy: a.policy.clone(),
        fleet: a.fleet.clone(),
        maps: names(&a.maps),
        plan_maps: names(&a.plan_maps),
        sizes,
        model: a.model,
        table: a.table.clone(),
        episodes: a.episodes,
        seed: a.seed,
    };
    let progress = super::common::Progress::milestones("validate-plan");
    let cases = pool(a.threads)?.install(|| judge_assignments(&req, &|c| progress.say(c)))?;
    progress.finish();
    let text = match a.format {
        Format::Table => cases_table(&cases),
        Format::Csv => candidates_csv(&cases)?,
    };
    if let Some(p) = &a.summary {
        write_output(Some(p), &cases_csv(&cases)?)?;
    }
    if let Some(p) = &a.details {
        write_output(Some(p), &candidates_csv(&cases)?)?;
    }
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}

fn pct(k: u64, n: u64) -> String {
    format!("{:.1}%", 100.0 * k as f64 / n.max(1) as f64)
}

/// The cases' cells: where, the pick, its captures, the best alternative's, the gap.
fn case_cells(c: &AssignmentCase) -> Vec<String> {
    let p = c.pick();
    let other = |learned: bool| {
        c.best_other(learned)
            .map_or("-".into(), |(t, k)| format!("{t} {}", pct(k, c.episodes)))
    };
    let gap = c.gap().map_or("-".to_string(), |(d, lo, hi)| {
        format!("{:+.1} [{:+.1}, {:+.1}]", 100.0 * d, 100.0 * lo, 100.0 * hi)
    });
    vec![
        c.source.to_string(),
        format!("{} / {}", c.map, c.area),
        c.size.to_string(),
        p.team.clone(),
        fmt_sig(p.f_p, 4),
        c.tied().to_string(),
        pct(p.learned, c.episodes),
        other(true),
        gap,
        pct(p.scripted, c.episodes),
        other(false),
        c.verdict.name().to_string(),
    ]
}

/// Where a case is: its source, map, area, the map run and the size.
fn case_key(c: &AssignmentCase) -> Vec<String> {
    vec![
        c.source.into(),
        c.map.clone(),
        c.area.clone(),
        c.run_map.clone(),
        c.size.to_string(),
    ]
}

fn cases_table(cases: &[AssignmentCase]) -> String {
    let header = [
        "from",
        "map / area",
        "size",
        "pick",
        "f_p",
        "tied",
        "learned",
        "best other (learned)",
        "gap, points",
        "scripted",
        "best other (scripted)",
        "verdict",
    ];
    let rows: Vec<Vec<String>> = cases.iter().map(case_cells).collect();
    let right = [
        false, false, true, false, true, true, true, false, false, true, false, false,
    ];
    let n = cases.first().map_or(0, |c| c.episodes);
    let count = |v: &str| cases.iter().filter(|c| c.verdict.name() == v).count();
    format!(
        "the planner's pick against every other team of its size, run by learned and scripted police, {n} episodes each\n{}  the pick captures at least as often as every other team in {} of {} cases and less often within the 95% interval of the gap in {} (verdicts holds, within-noise; else `model` when the interceptor also captures more often with another team, `policy` when it does not)\n",
        table(&header, &rows, &right, "  "),
        count("holds"),
        cases.len(),
        count("within-noise"),
    )
}

const CASE_HEADER: [&str; 16] = [
    "source",
    "map",
    "area",
    "run_map",
    "size",
    "episodes",
    "pick",
    "pick_f_p",
    "tied",
    "pick_learned",
    "best_other_learned",
    "best_other_learned_captures",
    "pick_scripted",
    "best_other_scripted",
    "best_other_scripted_captures",
    "verdict",
];

fn cases_csv(cases: &[AssignmentCase]) -> anyhow::Result<String> {
    let rows: Vec<Vec<String>> = cases
        .iter()
        .map(|c| {
            let p = c.pick();
            let other = |learned: bool| {
                c.best_other(learned)
                    .map_or([String::new(), String::new()], |(t, k)| {
                        [t.to_string(), k.to_string()]
                    })
            };
            let mut row = case_key(c);
            row.extend([
                c.episodes.to_string(),
                p.team.clone(),
                p.f_p.to_string(),
                c.tied().to_string(),
                p.learned.to_string(),
            ]);
            row.extend(other(true));
            row.push(p.scripted.to_string());
            row.extend(other(false));
            row.push(c.verdict.name().into());
            row
        })
        .collect();
    csv_text(&CASE_HEADER, &rows)
}

const CANDIDATE_HEADER: [&str; 10] = [
    "source",
    "map",
    "area",
    "run_map",
    "size",
    "team",
    "f_p",
    "pick",
    "learned_captures",
    "scripted_captures",
];

fn candidates_csv(cases: &[AssignmentCase]) -> anyhow::Result<String> {
    let rows: Vec<Vec<String>> = cases
        .iter()
        .flat_map(|c| {
            c.candidates.iter().map(move |k| {
                let mut row = case_key(c);
                row.extend([
                    k.team.clone(),
                    k.f_p.to_string(),
                    k.pick.to_string(),
                    k.learned.to_string(),
                    k.scripted.to_string(),
                ]);
                row
            })
        })
        .collect();
    csv_text(&CANDIDATE_HEADER, &rows)
}
