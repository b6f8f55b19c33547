//! `mixrl replay`: an episode replay (`simulate --record`) as an animated SVG or an HTML page.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use clap::Args;

use super::common::write_output;
use super::Outcome;
use crate::analysis::{replay_html, replay_svg};
use crate::db::DataDir;
use crate::error::{DataError, Error};
use crate::sim::Replay;

/// Arguments of `mixrl replay`.
#[derive(Debug, Args)]
pub(crate) struct ReplayArgs {
    /// A replay JSON file (from `mixrl simulate --record`)
    file: PathBuf,
    /// Output: FILE.svg (animated, SMIL) or FILE.html (play/pause and a time slider)
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Playback speed of the SVG (× real time) [default: 4; the HTML page has its own control]
    #[arg(long)]
    speed: Option<f64>,
    /// Data directory for the map and capabilities [default: ./data, else the source tree's data/]
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
}

fn load(path: &Path) -> anyhow::Result<Replay> {
    let text = crate::error::read_to_string(path)?;
    let r: Replay = serde_json::from_str(&text)
        .map_err(|e| DataError::new(path, Some(e.line()), "", e.to_string()).at_col(e.column()))?;
    let bad = |field: &str, m: String| Error::from(DataError::new(path, None, field, m));
    if r.version != 1 {
        return Err(bad(
            "version",
            format!("{} is not a replay format this mixrl reads (1)", r.version),
        )
        .into());
    }
    if !matches!(
        r.outcome.as_str(),
        "captured" | "site_reached" | "truncated"
    ) {
        let m = format!("'{}' is not captured, site_reached or truncated", r.outcome);
        return Err(bad("outcome", m).into());
    }
    for (k, a) in r.agents.iter().enumerate() {
        if r.agents[..k].iter().any(|b| b.id == a.id) {
            return Err(bad("agents", format!("id '{}' is listed twice", a.id)).into());
        }
    }
    if r.positions.is_empty() {
        return Err(bad("positions", "no steps".into()).into());
    }
    for (k, step) in r.positions.iter().enumerate() {
        if step.len() != r.agents.len() {
            return Err(bad(
                "positions",
                format!(
                    "step {k} has {} positions for {} agents",
                    step.len(),
                    r.agents.len()
                ),
            )
            .into());
        }
        if step.iter().flatten().any(|v| !v.is_finite()) {
            return Err(bad(
                "positions",
                format!("step {k} has a value that is not finite"),
            )
            .into());
        }
    }
    if !(r.dt_s.is_finite() && r.dt_s > 0.0 && r.dt_s <= 60.0) {
        return Err(bad(
            "dt_s",
            format!("{} must be a number in (0, 60] seconds", r.dt_s),
        )
        .into());
    }
    Ok(r)
}

pub(crate) fn run(a: ReplayArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[Some(&a.out)])?;
    let speed = a.speed.unwrap_or(4.0);
    if !(speed.is_finite() && (1e-3..=1e3).contains(&speed)) {
        return Err(
            Error::request(format!("--speed: {speed} must be a number in 0.001..=1000")).into(),
        );
    }
    let html = match a.out.extension().and_then(|e| e.to_str()) {
        Some("svg") => false,
        Some("html") | Some("htm") => true,
        _ => {
            return Err(Error::request(format!(
                "--out: {}: give a .svg or .html file",
                a.out.display()
            ))
            .into())
        }
    };
    if html && a.speed.is_some() {
        return Err(Error::request(
            "--speed: for the SVG only (the HTML page plays at the speed its own control sets)",
        )
        .into());
    }
    let r = load(&a.file)?;
    let data = DataDir::resolve(a.data_dir.as_deref())?;
    let db = data.database()?;
    let map = if Path::new(&r.map_path).exists() {
        data.map(&r.map_path, &db)?
    } else {
        data.map(&r.map, &db)?
    };
    r.check_on_map(&map, &a.file)?;
    for ag in &r.agents {
        if db.robot_by_name(&ag.robot).is_none() {
            return Err(DataError::new(
                &a.file,
                None,
                "agents",
                format!("robot type '{}' is not in the database", ag.robot),
            )
            .into());
        }
    }
    let text = if html {
        replay_html(&map, &db, &r)
    } else {
        replay_svg(&map, &db, &r, speed)
    };
    write_output(Some(&a.out), &text)?;
    Ok(Outcome::Found)
}
