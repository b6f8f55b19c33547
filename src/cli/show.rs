//! `mixrl show`: the database as a person needs it.

#![forbid(unsafe_code)]

use clap::Args;

use super::common::{table, write_output, DataArgs};
use super::Outcome;
use crate::db::{Database, Fleet, Map};
use crate::proficiency::AreaProfile;

/// Arguments of `mixrl show`.
#[derive(Debug, Args)]
pub(crate) struct ShowArgs {
    /// Maps to show (bundled names or paths) [default: every bundled map]
    #[arg(long)]
    map: Vec<String>,
    /// Fleets to show (bundled names or paths) [default: every bundled fleet]
    #[arg(long)]
    fleet: Vec<String>,
    #[command(flatten)]
    common: DataArgs,
}

pub(crate) fn run(a: ShowArgs) -> anyhow::Result<Outcome> {
    let (data, db) = a.common.load()?;
    let maps = if a.map.is_empty() {
        data.bundled("maps", "toml")
    } else {
        a.map.clone()
    };
    let fleets = if a.fleet.is_empty() {
        data.bundled("fleets", "csv")
    } else {
        a.fleet.clone()
    };
    let mut s = capabilities(&db);
    for m in &maps {
        s.push('\n');
        s.push_str(&map_text(&data.map(m, &db)?, &db));
    }
    for f in &fleets {
        s.push('\n');
        s.push_str(&fleet_text(&data.fleet(f, &db)?, &db));
    }
    write_output(None, &s)?;
    Ok(Outcome::Found)
}

fn capabilities(db: &Database) -> String {
    let mut s = String::from("Terrains\n");
    let rows: Vec<Vec<String>> = db
        .terrains()
        .iter()
        .map(|t| {
            vec![
                t.name.clone(),
                t.glyph.to_string(),
                t.solid_for.as_str().to_string(),
                t.description.clone(),
            ]
        })
        .collect();
    s.push_str(&table(
        &["terrain", "glyph", "solid_for", "description"],
        &rows,
        &[],
        "  ",
    ));
    s.push_str("\nRobots x terrains: v_max m/s / accel m/s² / obs_radius m\n");
    let mut header: Vec<String> = vec!["robot".into(), "kind".into(), "radius m".into()];
    header.extend(db.terrains().iter().map(|t| t.name.clone()));
    let rows: Vec<Vec<String>> = db
        .robot_ids()
        .map(|r| {
            let rt = db.robot(r);
            let mut row = vec![
                rt.name.clone(),
                rt.kind.as_str().to_string(),
                format!("{}", rt.body_radius_m),
            ];
            row.extend(db.terrain_ids().map(|t| {
                let c = db.capability(r, t);
                format!("{}/{}/{}", c.v_max, c.accel, c.obs_radius)
            }));
            row
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    s.push_str(&table(&h, &rows, &[false, false, true], "  "));
    s
}

fn map_text(map: &Map, db: &Database) -> String {
    let mut s = format!(
        "Map {} ({}): {} x {} cells of {} m ({} m x {} m); depot {}\n",
        map.name,
        map.path.display(),
        map.width,
        map.height,
        map.cell_size_m,
        f64::from(map.width) * map.cell_size_m,
        f64::from(map.height) * map.cell_size_m,
        map.depot
            .map_or("none".to_string(), |d| format!("[{}, {}]", d.x, d.y))
    );
    for a in &map.areas {
        let p = AreaProfile::new(map, a, db);
        s.push_str(&format!(
            "  area {}: x {}..={}, y {}..={}, entry [{}, {}], {} cells, {} m²\n",
            a.name,
            a.x0,
            a.x1,
            a.y0,
            a.y1,
            a.entry.x,
            a.entry.y,
            a.n_cells(),
            p.total_m2()
        ));
        let rows: Vec<Vec<String>> = p
            .shares
            .iter()
            .map(|sh| {
                vec![
                    db.terrain(sh.terrain).name.clone(),
                    sh.cells.to_string(),
                    format!("{:.1}", sh.area_m2),
                    format!("{:.4}", sh.weight),
                ]
            })
            .collect();
        s.push_str(&table(
            &["terrain", "cells", "A_e m²", "w_e"],
            &rows,
            &[false, true, true, true],
            "    ",
        ));
    }
    let sites: Vec<String> = map
        .sois
        .iter()
        .map(|x| format!("{} [{}, {}]", x.name, x.cell.x, x.cell.y))
        .collect();
    s.push_str(&format!("  sites of interest: {}\n", sites.join(", ")));
    let cells = |v: &[crate::db::Cell]| {
        v.iter()
            .map(|c| format!("[{}, {}]", c.x, c.y))
            .collect::<Vec<_>>()
            .join(", ")
    };
    s.push_str(&format!("  police spawns: {}\n", cells(&map.police_spawns)));
    s.push_str(&format!(
        "  criminal spawns: {}\n",
        cells(&map.criminal_spawns)
    ));
    s
}

fn fleet_text(fleet: &Fleet, db: &Database) -> String {
    let counts = fleet.type_counts(db);
    let summary: Vec<String> = db
        .robot_ids()
        .filter(|r| counts[r.index()] > 0)
        .map(|r| format!("{} {}", counts[r.index()], db.robot(r).name))
        .collect();
    let mut s = format!(
        "Fleet {} ({}): {} robots: {}\n",
        fleet.name,
        fleet.path.display(),
        fleet.len(),
        summary.join(", ")
    );
    let rows: Vec<Vec<String>> = fleet
        .robots()
        .iter()
        .map(|r| vec![r.id.clone(), db.robot(r.robot).name.clone()])
        .collect();
    s.push_str(&table(&["id", "robot"], &rows, &[], "  "));
    s
}
