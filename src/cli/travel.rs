//! `mixrl travel`: travel times from the depot to every area's entry, per robot type.

#![forbid(unsafe_code)]

use std::path::PathBuf;

use clap::Args;

use super::common::{csv_text, fmt_time, table, write_output, DataArgs, Format};
use super::Outcome;
use crate::optimize::TravelTable;

/// Arguments of `mixrl travel`.
#[derive(Debug, Args)]
pub(crate) struct TravelArgs {
    /// Map with a [depot]: a bundled name or a path
    #[arg(long, default_value = "campus")]
    map: String,
    /// Output format
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// Write the output to this file (atomically); `-` is stdout
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: DataArgs,
}

pub(crate) fn run(a: TravelArgs) -> anyhow::Result<Outcome> {
    super::common::preflight(&[a.out.as_deref()])?;
    let (data, db) = a.common.load()?;
    let map = data.map(&a.map, &db)?;
    let travel = TravelTable::new(&map, &db)?;
    let text = match a.format {
        Format::Csv => {
            let mut rows = Vec::new();
            for (ai, area) in map.areas.iter().enumerate() {
                for &t in &travel.types {
                    rows.push(vec![
                        map.name.clone(),
                        area.name.clone(),
                        db.robot(t).name.clone(),
                        fmt_time(travel.time(ai, t), 15),
                    ]);
                }
            }
            csv_text(&["map", "area", "robot_type", "travel_s"], &rows)?
        }
        Format::Table => {
            let mut header = vec!["area".to_string(), "entry".to_string()];
            header.extend(
                travel
                    .types
                    .iter()
                    .map(|&t| format!("{} s", db.robot(t).name)),
            );
            let rows: Vec<Vec<String>> = map
                .areas
                .iter()
                .enumerate()
                .map(|(ai, area)| {
                    let mut r = vec![
                        area.name.clone(),
                        format!("[{}, {}]", area.entry.x, area.entry.y),
                    ];
                    r.extend(
                        travel
                            .types
                            .iter()
                            .map(|&t| fmt_time(travel.time(ai, t), 4)),
                    );
                    r
                })
                .collect();
            let h: Vec<&str> = header.iter().map(String::as_str).collect();
            let right: Vec<bool> = (0..h.len()).map(|i| i >= 2).collect();
            format!(
                "{}: travel times from the depot [{}, {}] to each area's entry (8-connected grid, {} m cells)\n{}",
                map.name,
                travel.depot.x,
                travel.depot.y,
                map.cell_size_m,
                table(&h, &rows, &right, "  ")
            )
        }
    };
    write_output(a.out.as_deref(), &text)?;
    Ok(Outcome::Found)
}
