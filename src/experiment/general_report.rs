//! `mixrl report` of generalist runs (`train --generalist`): the learners' training
//! captures per map family (each map as drawn and turned, and the generated ones) over
//! seeds, from `episodes.csv` and `tasks.csv`, as a CSV, a figure and a table that also
//! splits the last quarter of each run by team size.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::analysis::{curves, curves_csv, curves_svg_along, RunData};
use crate::error::{DataError, Error, Result};

/// A training map's family: the named map it was turned from, or `generated`.
pub fn map_family(name: &str) -> &str {
    if name.starts_with("generated-") {
        "generated"
    } else {
        name.split('@').next().unwrap_or(name)
    }
}

/// One episode's task as `tasks.csv` has it.
struct TaskRow {
    family: String,
    size: usize,
}

/// `tasks.csv` of the generalist run `r`, one row per episode of `episodes.csv`, in order.
fn read_tasks(r: &RunData) -> Result<Vec<TaskRow>> {
    let path = r.dir.join("tasks.csv");
    let mut rdr = csv::Reader::from_reader(crate::error::open_regular(&path)?);
    let mut out = Vec::new();
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let bad = |m: String| Error::from(DataError::new(&path, Some(line), "", m));
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let want = r.episodes.get(k).map(|e| e.episode);
        let got = rec.get(0).and_then(|v| v.parse::<u64>().ok());
        if want.is_none() || got != want {
            return Err(bad(format!(
                "episode {:?} where episodes.csv has {want:?}",
                rec.get(0).unwrap_or("")
            )));
        }
        let (map, team) = (rec.get(1).unwrap_or(""), rec.get(2).unwrap_or(""));
        out.push(TaskRow {
            family: map_family(map).to_string(),
            size: team.split('+').filter(|t| !t.is_empty()).count(),
        });
    }
    if out.len() != r.episodes.len() {
        return Err(DataError::new(
            &path,
            None,
            "",
            format!("{} rows for {} episodes", out.len(), r.episodes.len()),
        )
        .into());
    }
    Ok(out)
}

/// Per run, its learners' episodes (the demonstrations left out) by map family, each as a
/// run of that "condition" for the curves; the families in first-seen order.
fn by_family(runs: &[RunData], tasks: &[Vec<TaskRow>]) -> Vec<RunData> {
    let mut families: Vec<String> = Vec::new();
    for t in tasks.iter().flatten() {
        if !families.contains(&t.family) {
            families.push(t.family.clone());
        }
    }
    let mut out = Vec::new();
    for f in &families {
        for (r, t) in runs.iter().zip(tasks) {
            let episodes = r
                .episodes
                .iter()
                .zip(t)
                .filter(|(e, t)| e.phase != "demo" && &t.family == f)
                .map(|(e, _)| e.clone())
                .collect();
            out.push(RunData {
                condition: f.clone(),
                episodes,
                ..r.clone()
            });
        }
    }
    out
}

/// Per row of the table (0: a map family, 1: a team size, then its name), each seed's
/// (seed, capture rate, episodes).
type Groups = BTreeMap<(u8, String), Vec<(u64, f64, usize)>>;

/// The table: per family and per team size, each seed's capture rate over the last
/// quarter of its learners' episodes (by episode index), and their mean.
fn summary(runs: &[RunData], tasks: &[Vec<TaskRow>]) -> String {
    let mut groups: Groups = BTreeMap::new();
    for (r, t) in runs.iter().zip(tasks) {
        let total = r.episodes.iter().filter(|e| e.phase != "demo").count();
        let late: Vec<(&crate::rl::EpisodeRow, &TaskRow)> = r
            .episodes
            .iter()
            .zip(t)
            .filter(|(e, _)| e.phase != "demo")
            .skip(total - total / 4)
            .collect();
        let mut tally: BTreeMap<(u8, String), (usize, usize)> = BTreeMap::new();
        for (e, t) in &late {
            for key in [(0, t.family.clone()), (1, format!("size {}", t.size))] {
                let c = tally.entry(key).or_default();
                c.0 += usize::from(e.success());
                c.1 += 1;
            }
        }
        for (key, (caps, n)) in tally {
            let rate = caps as f64 / n as f64;
            groups
                .entry(key)
                .or_default()
                .push((r.config.run.seed, rate, n));
        }
    }
    let mut s = String::from(
        "training captures of the learners, last quarter of each run's episodes (demonstrations left out)\n",
    );
    for ((_, name), per) in &groups {
        let mean = per.iter().map(|p| p.1).sum::<f64>() / per.len() as f64;
        let seeds: Vec<String> = per
            .iter()
            .map(|(seed, rate, n)| format!("s{seed} {:.1}% of {n}", 100.0 * rate))
            .collect();
        s.push_str(&format!(
            "  {name:<16} mean {:>5.1}%  ({})\n",
            100.0 * mean,
            seeds.join(", ")
        ));
    }
    s
}

/// The report files of generalist runs `runs` (every one a `[tasks]` run), rendered:
/// `curves.csv`, `learning_curves.svg` (per map family, points of `bin` of the family's
/// own learner episodes; default a twentieth of the fewest) and `summary.txt`.
pub fn generalist_report_files(
    runs: &[RunData],
    out: &Path,
    bin: Option<u64>,
) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    if let Some(r) = runs.iter().find(|r| r.config.tasks.is_none()) {
        return Err(Error::request(format!(
            "--run: {} is a single-team run and the others are generalist runs; report them apart",
            r.dir.display()
        )));
    }
    let tasks = runs.iter().map(read_tasks).collect::<Result<Vec<_>>>()?;
    let fams = by_family(runs, &tasks);
    let fewest = fams
        .iter()
        .map(|r| r.episodes.len() as u64)
        .min()
        .unwrap_or(0);
    if fewest == 0 {
        return Err(Error::request(
            "--run: a map family has no learner episode yet (the run is still in its demonstrations)",
        ));
    }
    let bin = bin.unwrap_or((fewest / 20).max(1));
    if bin == 0 || bin > fewest {
        return Err(Error::request(format!(
            "--bin: {bin} must be in 1..={fewest} (the fewest learner episodes of a map family in a run)"
        )));
    }
    let pts = curves(&fams, bin);
    let svg = curves_svg_along(
        &pts,
        "generalist: training per map family",
        "the family's own learner episodes",
    )?;
    Ok(vec![
        (out.join("curves.csv"), curves_csv(&pts).into_bytes()),
        (out.join("learning_curves.svg"), svg.into_bytes()),
        (out.join("summary.txt"), summary(runs, &tasks).into_bytes()),
    ])
}
