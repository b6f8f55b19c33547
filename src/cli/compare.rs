//! `mixrl compare`: does a learned team engage the robots the optimizer picks?

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use clap::Args;

use super::common::{csv_text, fmt_sig, opponent_mode, table, write_output, Format, OpponentArg};
use super::Outcome;
use crate::analysis::robust::Bootstrap;
use crate::analysis::{robust_csv, robust_text, run_metric, Agreement, OptimizerChoice};
use crate::experiment::{compare_run, CompareRequest};
use crate::proficiency::wilson;
use crate::rl::{condition_name, Policies};

/// Arguments of `mixrl compare`.
#[derive(Debug, Args)]
pub(crate) struct CompareArgs {
    /// Run directory (from `mixrl train`); several (`--run A B ..`) give each run's P(sum r*) and, per condition, their IQM and mean with bootstrap 95% CIs
    #[arg(long, value_name = "DIR", num_args = 1.., required = true)]
    run: Vec<PathBuf>,
    /// Evaluation episodes
    #[arg(long, default_value_t = 500)]
    episodes: u64,
    /// Evaluation seed [default: the run's seed]
    #[arg(long)]
    seed: Option<u64>,
    /// Task area [default: the map's only area]
    #[arg(long)]
    area: Option<String>,
    /// Replace the learned policies by the scripted pursuit for these police ids (the others hold still) against the scripted criminal: a check of the measure itself
    #[arg(long, value_delimiter = ',', value_name = "ID,ID,..")]
    scripted: Vec<String>,
    /// Worker threads [default: all cores]; results do not depend on it
    #[arg(long)]
    threads: Option<usize>,
    /// Criminal the learned police face: the run's own, or the named one
    #[arg(long, value_enum, default_value = "own", conflicts_with = "scripted")]
    opponent: OpponentArg,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
}

pub(crate) fn run(a: CompareArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    crate::limits::eval_episodes("--episodes", a.episodes)?;
    super::common::distinct_dirs("--run", &a.run)?;
    if a.run.len() > 1 {
        return run_many(&a);
    }
    let dir = a.run[0].clone();
    let progress = super::common::Progress::new("compare", a.episodes, "episodes");
    let (p, seed, choice, ag) = agree(&a, &dir, &progress)?;
    progress.finish();
    let text = match a.format {
        Format::Csv => compare_csv(&a, &dir, &p, &choice, &ag)?,
        Format::Table => compare_table(&a, &dir, &p, seed, &choice, &ag),
    };
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}

/// One run compared as the options ask: the library's [`compare_run`] on the `--threads`
/// pool.
fn agree(
    a: &CompareArgs,
    dir: &Path,
    progress: &super::common::Progress,
) -> anyhow::Result<(Policies, u64, OptimizerChoice, Agreement)> {
    let p = Policies::load(dir)?;
    let opponent = opponent_mode(a.opponent, &p, dir)?;
    let request = CompareRequest {
        episodes: a.episodes,
        seed: a.seed,
        area: a.area.clone(),
        scripted: a.scripted.clone(),
        opponent,
    };
    let pool = super::common::pool(a.threads)?;
    let c = pool.install(|| compare_run(dir, p, &request, &|| progress.inc()))?;
    Ok((c.policies, c.seed, c.choice, c.agreement))
}

/// Several runs: P(sum r*) per run, then per condition over its runs (runs without a
/// capture have no P(sum r*) and are left out of the summary).
fn run_many(a: &CompareArgs) -> anyhow::Result<Outcome> {
    let mut per_run = Vec::new();
    let total = a.episodes.saturating_mul(a.run.len() as u64);
    let progress = super::common::Progress::new("compare", total, "episodes");
    for dir in &a.run {
        let (p, _, _, ag) = agree(a, dir, &progress)?;
        per_run.push((
            dir.clone(),
            condition_name(&p.config),
            p.config.run.seed,
            ag,
        ));
    }
    progress.finish();
    let ids: Vec<_> = per_run
        .iter()
        .map(|(d, c, s, _)| (d.as_path(), c.clone(), *s))
        .collect();
    crate::analysis::distinct_runs(&ids)?;
    let rows: Vec<(String, u64, f64)> = per_run
        .iter()
        .map(|(_, c, s, ag)| (c.clone(), *s, ag.exact_share()))
        .collect();
    let metric = run_metric("p_sum_r_star", &rows);
    let boot = Bootstrap::default();
    let text = match a.format {
        Format::Csv => robust_csv(std::slice::from_ref(&metric), &boot),
        Format::Table => {
            let table_rows: Vec<Vec<String>> = per_run
                .iter()
                .map(|(d, c, s, ag)| {
                    vec![
                        d.display().to_string(),
                        c.clone(),
                        s.to_string(),
                        format!("{} of {}", ag.captures, ag.episodes),
                        share(ag.exact_share()),
                    ]
                })
                .collect();
            let mut s = format!(
                "P(sum r*) (captures whose engaged team is the optimizer's) of {} runs, {} episodes each\n",
                a.run.len(),
                a.episodes
            );
            s.push_str(&table(
                &["run", "condition", "seed", "captures", "P(sum r*)"],
                &table_rows,
                &[false, false, true, true, true],
                "  ",
            ));
            s.push_str(&robust_text(std::slice::from_ref(&metric), &boot));
            s
        }
    };
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}

fn compare_csv(
    a: &CompareArgs,
    dir: &Path,
    p: &Policies,
    choice: &OptimizerChoice,
    ag: &Agreement,
) -> anyhow::Result<String> {
    let run = &p.config.run;
    // The optimizer's choice is scored by model v1 (as the table's header says).
    let [model, model_file] = crate::proficiency::ModelChoice::default().csv_cells();
    let rows: Vec<Vec<String>> = run
        .team
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let ty = &run.robot_types[i];
            let type_share = ag
                .per_type
                .iter()
                .find(|t| &t.0 == ty)
                .map_or(f64::NAN, |t| t.1);
            vec![
                run.map.clone(),
                choice.area.clone(),
                dir.display().to_string(),
                if a.scripted.is_empty() {
                    "learned".into()
                } else {
                    format!("scripted:{}", a.scripted.join("+"))
                },
                ag.episodes.to_string(),
                ag.captures.to_string(),
                choice.ids.join("+"),
                fmt_sig(choice.f_p, 6),
                model.clone(),
                model_file.clone(),
                fmt_sig(ag.exact_share(), 6),
                fmt_sig(ag.includes_share(), 6),
                fmt_sig(ag.mean_used_f_p, 6),
                id.clone(),
                ty.clone(),
                fmt_sig(ag.per_robot[i], 6),
                fmt_sig(type_share, 6),
            ]
        })
        .collect();
    csv_text(
        &[
            "map",
            "area",
            "run",
            "policies",
            "episodes",
            "captures",
            "optimum",
            "optimum_f_p",
            "model",
            "model_file",
            "exact_share",
            "includes_share",
            "mean_used_f_p",
            "robot",
            "robot_type",
            "engagement",
            "type_engagement",
        ],
        &rows,
    )
}

fn compare_table(
    a: &CompareArgs,
    dir: &Path,
    p: &Policies,
    seed: u64,
    choice: &OptimizerChoice,
    ag: &Agreement,
) -> String {
    let run = &p.config.run;
    let label = |team: &[usize]| {
        team.iter()
            .map(|&i| run.team[i].as_str())
            .collect::<Vec<_>>()
            .join("+")
    };
    let policies = policies_label(a, p);
    let mut s = compare_header(dir, p, seed, choice, ag, &policies);
    let rows: Vec<Vec<String>> = run
        .team
        .iter()
        .enumerate()
        .map(|(i, id)| {
            vec![
                id.clone(),
                run.robot_types[i].clone(),
                share(ag.per_robot[i]),
                if choice.members.contains(&i) {
                    "yes".into()
                } else {
                    String::new()
                },
            ]
        })
        .collect();
    s.push_str(&table(
        &["robot", "type", "in captures", "in optimum"],
        &rows,
        &[false, false, true, false],
        "  ",
    ));
    let rows: Vec<Vec<String>> = ag
        .per_type
        .iter()
        .map(|(t, x)| vec![t.clone(), share(*x)])
        .collect();
    s.push_str(&table(
        &["type", "engagement per robot"],
        &rows,
        &[false, true],
        "  ",
    ));
    if !ag.teams.is_empty() {
        let rows: Vec<Vec<String>> = ag
            .teams
            .iter()
            .take(5)
            .map(|(t, c)| vec![label(t), c.to_string()])
            .collect();
        s.push_str(&table(
            &["engaged team", "captures"],
            &rows,
            &[false, true],
            "  ",
        ));
    }
    s
}

/// The first lines of `compare`'s table: the optimum, captures and agreement.
fn compare_header(
    dir: &Path,
    p: &Policies,
    seed: u64,
    choice: &OptimizerChoice,
    ag: &Agreement,
    policies: &str,
) -> String {
    let run = &p.config.run;
    let (lo, hi) = wilson(ag.exact as u64, ag.captures as u64);
    format!(
        "{}/{}: {} of {}, {} episodes, seed {seed}\n  optimizer's best team: {} ({}), f_p {} (model v1, xi {}{})\n  captures: {} of {} ({})\n  engaged team = optimum (P(sum r*)): {} ({}){}\n  engaged team includes the optimum: {}\n  mean f_p of the engaged teams: {} (optimum {})\n",
        run.map,
        choice.area,
        policies,
        dir.display(),
        ag.episodes,
        choice.ids.join("+"),
        choice
            .members
            .iter()
            .map(|&i| run.robot_types[i].as_str())
            .collect::<Vec<_>>()
            .join("+"),
        fmt_sig(choice.f_p, 4),
        choice.xi,
        if choice.proficient { "" } else { ", not proficient" },
        ag.captures,
        ag.episodes,
        share(ag.captures as f64 / ag.episodes as f64),
        share(ag.exact_share()),
        format_args!("{} of {}", ag.exact, ag.captures),
        if ag.captures > 0 {
            format!(", 95% CI {:.1}..{:.1}%", 100.0 * lo, 100.0 * hi)
        } else {
            String::new()
        },
        share(ag.includes_share()),
        if ag.mean_used_f_p.is_nan() { "-".into() } else { fmt_sig(ag.mean_used_f_p, 4) },
        fmt_sig(choice.f_p, 4),
    )
}

/// Which police acted, against which criminal, as the table names them.
fn policies_label(a: &CompareArgs, p: &Policies) -> String {
    let policies = if a.scripted.is_empty() {
        format!(
            "learned policies ({} training episodes)",
            p.trained_episodes
        )
    } else {
        format!("scripted pursuit by {} only", a.scripted.join("+"))
    };
    match a.opponent {
        OpponentArg::Scripted if a.scripted.is_empty() => {
            format!("{policies} against the scripted criminal")
        }
        OpponentArg::Learned if a.scripted.is_empty() => {
            format!("{policies} against the co-trained criminal")
        }
        _ => policies,
    }
}

/// A share as a percentage, `-` when undefined.
fn share(x: f64) -> String {
    if x.is_nan() {
        "-".to_string()
    } else {
        format!("{:.1}%", 100.0 * x)
    }
}
