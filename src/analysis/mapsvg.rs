//! The map as SVG (hand-written, with tooltips) or PNG (plotters' bitmap backend):
//! terrain colours, sites, spawns, and an episode's trajectories.

#![forbid(unsafe_code)]

use std::fmt::Write;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::db::{Database, Map};

/// Fill colour of a terrain by name (unknown terrains get a neutral grey).
pub fn terrain_colour(name: &str) -> &'static str {
    match name {
        "open" => "#e8e4c9",
        "road" => "#b9b9b9",
        "forest" => "#5f9e5a",
        "covered" => "#c79a6b",
        "building" => "#6b5b53",
        "water" => "#6fa8dc",
        _ => "#d0d0d0",
    }
}

/// Colours of the agents of one figure, by place in the team (ten apart; black is the
/// criminal's): every robot of a team its own colour, whatever its type, a type a data
/// file adds included.
const PALETTE: [&str; 10] = [
    "#d62728", "#9467bd", "#1f77b4", "#2ca02c", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
    "#bcbd22", "#7f7f7f",
];

/// The colour of agent `k` of a figure (the criminal black).
pub fn agent_colour(k: usize, robot: &str) -> &'static str {
    if robot == "criminal" {
        "#000000"
    } else {
        PALETTE[k % PALETTE.len()]
    }
}

/// The terrains present on `map`, in database order: name and colour.
fn map_terrains(map: &Map, db: &Database) -> Vec<(String, &'static str)> {
    let mut present = vec![false; db.terrains().len()];
    for y in 0..map.height {
        for x in 0..map.width {
            present[map.terrain(crate::db::Cell { x, y }).index()] = true;
        }
    }
    db.terrain_ids()
        .filter(|t| present[t.index()])
        .map(|t| {
            let name = db.terrain(t).name.clone();
            let c = terrain_colour(&name);
            (name, c)
        })
        .collect()
}

/// A scale bar's length for a map `width_m` wide: 1, 2 or 5 × 10^k metres, about a
/// fifth of the width.
fn scale_bar_m(width_m: f64) -> f64 {
    let target = (width_m / 5.0).max(1e-9);
    let base = 10f64.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * base)
        .find(|&l| l <= target)
        .unwrap_or(base)
}

/// The map's layers (terrain, areas, sites, spawns, depot) at `px` pixels per cell, appended to `s`.
pub(crate) fn map_layers(s: &mut String, map: &Map, db: &Database, px: f64) {
    // Terrain: one rectangle per horizontal run of equal terrain.
    for y in 0..map.height {
        let mut x = 0;
        while x < map.width {
            let t = map.terrain(crate::db::Cell { x, y });
            let mut x1 = x;
            while x1 + 1 < map.width && map.terrain(crate::db::Cell { x: x1 + 1, y }) == t {
                x1 += 1;
            }
            let _ = write!(
                s,
                r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{}"/>"#,
                f64::from(x) * px,
                f64::from(y) * px,
                f64::from(x1 - x + 1) * px,
                px,
                terrain_colour(&db.terrain(t).name)
            );
            x = x1 + 1;
        }
    }
    for a in &map.areas {
        let _ = write!(
            s,
            r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="none" stroke="#333" stroke-dasharray="6 4"/>"##,
            f64::from(a.x0) * px,
            f64::from(a.y0) * px,
            f64::from(a.x1 - a.x0 + 1) * px,
            f64::from(a.y1 - a.y0 + 1) * px
        );
    }
    let cell_c = |c: crate::db::Cell| ((f64::from(c.x) + 0.5) * px, (f64::from(c.y) + 0.5) * px);
    for site in &map.sois {
        let (cx, cy) = cell_c(site.cell);
        let _ = write!(
            s,
            r##"<circle cx="{cx:.2}" cy="{cy:.2}" r="{:.2}" fill="#ffd700" stroke="#000"><title>site {}</title></circle>"##,
            px.max(4.0),
            xml(&site.name)
        );
    }
    for c in &map.police_spawns {
        let (cx, cy) = cell_c(*c);
        let _ = write!(
            s,
            r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="#1f77b4" opacity="0.7"><title>police spawn</title></rect>"##,
            cx - px / 2.0,
            cy - px / 2.0,
            px,
            px
        );
    }
    for c in &map.criminal_spawns {
        let (cx, cy) = cell_c(*c);
        let _ = write!(
            s,
            r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="#000" opacity="0.7"><title>criminal spawn</title></rect>"##,
            cx - px / 2.0,
            cy - px / 2.0,
            px,
            px
        );
    }
    if let Some(d) = map.depot {
        let (cx, cy) = cell_c(d);
        let _ = write!(
            s,
            r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="none" stroke="#1f77b4" stroke-width="2"><title>depot</title></rect>"##,
            cx - px,
            cy - px,
            2.0 * px,
            2.0 * px
        );
    }
}

/// The figure's geometry for `map` with `n` trajectories in the legend: pixels per cell,
/// the map's width and height in pixels, and the legend's height below it (the title,
/// the trajectories three to a row, the terrains six to a row, the scale bar).
fn layout(map: &Map, n: usize, terrains: usize) -> (f64, f64, f64, f64) {
    let px = (800.0 / f64::from(map.width.max(map.height))).clamp(2.0, 16.0);
    let legend_h =
        40.0 + 16.0 * (n as f64 / 3.0).ceil() + 16.0 * (terrains as f64 / 6.0).ceil() + 24.0;
    (
        px,
        f64::from(map.width) * px,
        f64::from(map.height) * px,
        legend_h,
    )
}

/// Draw `map` (one pixel block of `px` per cell side) and, if given, trajectories
/// `(label, robot type name, positions in metres)`.
pub fn map_svg(
    map: &Map,
    db: &Database,
    trajectories: &[(String, String, Vec<[f64; 2]>)],
    title: &str,
) -> String {
    let terrains = map_terrains(map, db);
    let (px, w, h, legend_h) = layout(map, trajectories.len(), terrains.len());
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{:.0}" viewBox="0 0 {w:.0} {:.0}" font-family="sans-serif">"#,
        h + legend_h,
        h + legend_h
    );
    let _ = write!(s, r#"<title>{}</title>"#, xml(title));
    map_layers(&mut s, map, db, px);
    let scale = px / map.cell_size_m;
    for (k, (label, robot, pts)) in trajectories.iter().enumerate() {
        if pts.is_empty() {
            continue;
        }
        let colour = agent_colour(k, robot);
        let mut d = String::new();
        for (k, p) in pts.iter().enumerate() {
            let _ = write!(
                d,
                "{}{:.2},{:.2} ",
                if k == 0 { "M" } else { "L" },
                p[0] * scale,
                p[1] * scale
            );
        }
        let _ = write!(
            s,
            r#"<path d="{}" fill="none" stroke="{colour}" stroke-width="2" stroke-opacity="0.85"><title>{}</title></path>"#,
            d.trim_end(),
            xml(label)
        );
        let last = pts[pts.len() - 1];
        let _ = write!(
            s,
            r#"<circle cx="{:.2}" cy="{:.2}" r="4" fill="{colour}"/>"#,
            last[0] * scale,
            last[1] * scale
        );
    }
    let _ = write!(
        s,
        r#"<text x="6" y="{:.1}" font-size="14">{}</text>"#,
        h + 18.0,
        xml(title)
    );
    for (k, (label, robot, _)) in trajectories.iter().enumerate() {
        let x = 6.0 + (k % 3) as f64 * (w / 3.0);
        let y = h + 36.0 + (k / 3) as f64 * 16.0;
        let _ = write!(
            s,
            r#"<line x1="{x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="3"/><text x="{:.1}" y="{y:.1}" font-size="12">{} ({})</text>"#,
            y - 4.0,
            x + 18.0,
            y - 4.0,
            agent_colour(k, robot),
            x + 22.0,
            xml(label),
            xml(robot)
        );
    }
    let top = h + 40.0 + 16.0 * (trajectories.len() as f64 / 3.0).ceil();
    svg_terrain_legend(&mut s, &terrains, w, top);
    svg_scale_bar(
        &mut s,
        map,
        px,
        top + 16.0 * (terrains.len() as f64 / 6.0).ceil() + 8.0,
    );
    s.push_str("</svg>\n");
    s
}

/// One swatch and name per terrain on the map, six to a row from `top`.
fn svg_terrain_legend(s: &mut String, terrains: &[(String, &str)], w: f64, top: f64) {
    for (k, (name, colour)) in terrains.iter().enumerate() {
        let x = 6.0 + (k % 6) as f64 * (w / 6.0);
        let y = top + (k / 6) as f64 * 16.0;
        let _ = write!(
            s,
            r##"<g class="terrain-legend"><rect x="{x:.1}" y="{:.1}" width="14" height="10" fill="{colour}" stroke="#555"/><text x="{:.1}" y="{y:.1}" font-size="12">{}</text></g>"##,
            y - 9.0,
            x + 18.0,
            xml(name)
        );
    }
}

/// A scale bar (1, 2 or 5 × 10^k m) with its length in words, at `y`.
fn svg_scale_bar(s: &mut String, map: &Map, px: f64, y: f64) {
    let m = scale_bar_m(f64::from(map.width) * map.cell_size_m);
    let len = m / map.cell_size_m * px;
    let _ = write!(
        s,
        r##"<g class="scale-bar"><line x1="6" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#000" stroke-width="3"/><text x="{:.1}" y="{:.1}" font-size="12">{} m</text></g>"##,
        6.0 + len,
        12.0 + len,
        y + 4.0,
        m
    );
}

/// [`map_svg`] as a PNG: the same layout, colours and legend, drawn with plotters' bitmap
/// backend (text from the embedded DejaVu Sans, no system fonts).
pub fn map_png(
    map: &Map,
    db: &Database,
    trajectories: &[(String, String, Vec<[f64; 2]>)],
    title: &str,
) -> Result<Vec<u8>, String> {
    let (buf, wi, hi) = map_rgb(map, db, trajectories, title)?;
    super::plot::encode_png(buf, wi, hi)
}

/// [`map_png`]'s picture before encoding: RGB bytes row by row, with its width and height.
pub fn map_rgb(
    map: &Map,
    db: &Database,
    trajectories: &[(String, String, Vec<[f64; 2]>)],
    title: &str,
) -> Result<(Vec<u8>, u32, u32), String> {
    let terrains = map_terrains(map, db);
    let (px, w, h, legend_h) = layout(map, trajectories.len(), terrains.len());
    let (wi, hi) = (w.ceil() as u32, (h + legend_h).ceil() as u32);
    let mut buf = vec![0u8; (wi * hi * 3) as usize];
    super::plot::register_font()?;
    {
        let root = BitMapBackend::with_buffer(&mut buf, (wi, hi)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw_terrain(&root, map, db, px)?;
        draw_areas(&root, map, px)?;
        draw_markers(&root, map, px)?;
        draw_trajectories(&root, map, trajectories, px)?;
        draw_legend(&root, trajectories, title, w, h)?;
        let top = h + 40.0 + 16.0 * (trajectories.len() as f64 / 3.0).ceil();
        draw_terrain_legend(&root, &terrains, w, top)?;
        let bar_y = top + 16.0 * (terrains.len() as f64 / 6.0).ceil() + 8.0;
        draw_scale_bar(&root, map, px, bar_y)?;
        root.present().map_err(draw_err)?;
    }
    Ok((buf, wi, hi))
}

/// The bitmap [`map_rgb`] draws on.
type Canvas<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A drawing error as text.
fn draw_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// A point in pixels, rounded to the bitmap's integer coordinates.
fn pixel(x: f64, y: f64) -> (i32, i32) {
    (x.round() as i32, y.round() as i32)
}

/// The centre of cell `c` in pixels, at `px` pixels per cell.
fn cell_centre(c: crate::db::Cell, px: f64) -> (f64, f64) {
    ((f64::from(c.x) + 0.5) * px, (f64::from(c.y) + 0.5) * px)
}

/// Every cell filled with its terrain's colour.
fn draw_terrain(root: &Canvas, map: &Map, db: &Database, px: f64) -> Result<(), String> {
    for y in 0..map.height {
        for x in 0..map.width {
            let t = map.terrain(crate::db::Cell { x, y });
            let (x0, y0) = (f64::from(x) * px, f64::from(y) * px);
            root.draw(&Rectangle::new(
                [pixel(x0, y0), pixel(x0 + px, y0 + px)],
                rgb(terrain_colour(&db.terrain(t).name)).filled(),
            ))
            .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// Each task area's outline, dashed.
fn draw_areas(root: &Canvas, map: &Map, px: f64) -> Result<(), String> {
    for a in &map.areas {
        let (x0, y0) = (f64::from(a.x0) * px, f64::from(a.y0) * px);
        let (x1, y1) = (f64::from(a.x1 + 1) * px, f64::from(a.y1 + 1) * px);
        let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)];
        for side in corners.windows(2) {
            // Dashes 6 on, 4 off, as in the SVG.
            let (a0, a1) = (side[0], side[1]);
            let len = (a1.0 - a0.0).hypot(a1.1 - a0.1);
            let mut d = 0.0;
            while d < len {
                let f0 = d / len;
                let f1 = ((d + 6.0) / len).min(1.0);
                let at = |f: f64| pixel(a0.0 + f * (a1.0 - a0.0), a0.1 + f * (a1.1 - a0.1));
                root.draw(&PathElement::new(vec![at(f0), at(f1)], rgb("#333333")))
                    .map_err(draw_err)?;
                d += 10.0;
            }
        }
    }
    Ok(())
}

/// The sites, the spawns of both sides and the depot.
fn draw_markers(root: &Canvas, map: &Map, px: f64) -> Result<(), String> {
    for site in &map.sois {
        let (cx, cy) = cell_centre(site.cell, px);
        let r = px.max(4.0).round() as i32;
        root.draw(&Circle::new(pixel(cx, cy), r, rgb("#ffd700").filled()))
            .map_err(draw_err)?;
        root.draw(&Circle::new(pixel(cx, cy), r, BLACK))
            .map_err(draw_err)?;
    }
    for (cells, colour) in [
        (&map.police_spawns, rgb("#1f77b4")),
        (&map.criminal_spawns, BLACK),
    ] {
        for c in cells {
            let (cx, cy) = cell_centre(*c, px);
            root.draw(&Rectangle::new(
                [
                    pixel(cx - px / 2.0, cy - px / 2.0),
                    pixel(cx + px / 2.0, cy + px / 2.0),
                ],
                colour.mix(0.7).filled(),
            ))
            .map_err(draw_err)?;
        }
    }
    if let Some(d) = map.depot {
        let (cx, cy) = cell_centre(d, px);
        root.draw(&Rectangle::new(
            [pixel(cx - px, cy - px), pixel(cx + px, cy + px)],
            rgb("#1f77b4").stroke_width(2),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// Each trajectory's path and a dot where it ends.
fn draw_trajectories(
    root: &Canvas,
    map: &Map,
    trajectories: &[(String, String, Vec<[f64; 2]>)],
    px: f64,
) -> Result<(), String> {
    let scale = px / map.cell_size_m;
    for (k, (_, robot, pts)) in trajectories.iter().enumerate() {
        let Some(last) = pts.last() else { continue };
        let colour = rgb(agent_colour(k, robot));
        root.draw(&PathElement::new(
            pts.iter()
                .map(|q| pixel(q[0] * scale, q[1] * scale))
                .collect::<Vec<_>>(),
            colour.mix(0.85).stroke_width(2),
        ))
        .map_err(draw_err)?;
        root.draw(&Circle::new(
            pixel(last[0] * scale, last[1] * scale),
            4,
            colour.filled(),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// The title and one swatch per trajectory, three to a row, below the map (`w` by `h` pixels).
fn draw_legend(
    root: &Canvas,
    trajectories: &[(String, String, Vec<[f64; 2]>)],
    title: &str,
    w: f64,
    h: f64,
) -> Result<(), String> {
    root.draw(&Text::new(
        title.to_string(),
        pixel(6.0, h + 4.0),
        ("sans-serif", 14).into_font().color(&BLACK),
    ))
    .map_err(draw_err)?;
    for (k, (label, robot, _)) in trajectories.iter().enumerate() {
        let x = 6.0 + (k % 3) as f64 * (w / 3.0);
        let y = h + 36.0 + (k / 3) as f64 * 16.0;
        root.draw(&PathElement::new(
            vec![pixel(x, y - 4.0), pixel(x + 18.0, y - 4.0)],
            rgb(agent_colour(k, robot)).stroke_width(3),
        ))
        .map_err(draw_err)?;
        root.draw(&Text::new(
            format!("{label} ({robot})"),
            pixel(x + 22.0, y - 12.0),
            ("sans-serif", 12).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// [`svg_terrain_legend`] on the bitmap.
fn draw_terrain_legend(
    root: &Canvas,
    terrains: &[(String, &str)],
    w: f64,
    top: f64,
) -> Result<(), String> {
    for (k, (name, colour)) in terrains.iter().enumerate() {
        let x = 6.0 + (k % 6) as f64 * (w / 6.0);
        let y = top + (k / 6) as f64 * 16.0;
        root.draw(&Rectangle::new(
            [pixel(x, y - 9.0), pixel(x + 14.0, y + 1.0)],
            rgb(colour).filled(),
        ))
        .map_err(draw_err)?;
        root.draw(&Text::new(
            name.clone(),
            pixel(x + 18.0, y - 10.0),
            ("sans-serif", 12).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// [`svg_scale_bar`] on the bitmap.
fn draw_scale_bar(root: &Canvas, map: &Map, px: f64, y: f64) -> Result<(), String> {
    let m = scale_bar_m(f64::from(map.width) * map.cell_size_m);
    let len = m / map.cell_size_m * px;
    root.draw(&PathElement::new(
        vec![pixel(6.0, y), pixel(6.0 + len, y)],
        BLACK.stroke_width(3),
    ))
    .map_err(draw_err)?;
    root.draw(&Text::new(
        format!("{m} m"),
        pixel(12.0 + len, y - 8.0),
        ("sans-serif", 12).into_font().color(&BLACK),
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// `#rrggbb` as a plotters colour (grey for anything else).
fn rgb(hex: &str) -> plotters::style::RGBColor {
    let c = |i: usize| {
        hex.get(i..i + 2)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .unwrap_or(0xd0)
    };
    if hex.len() == 7 && hex.starts_with('#') {
        plotters::style::RGBColor(c(1), c(3), c(5))
    } else {
        plotters::style::RGBColor(0xd0, 0xd0, 0xd0)
    }
}

fn xml(s: &str) -> String {
    super::text::xml_text(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 23's point 10, read from the SVG: a terrain legend entry per terrain on the
    /// map, a scale bar in metres, every robot of a team in its own colour (two of one
    /// type included, and a type no colour was chosen for), each in the legend.
    #[test]
    fn the_map_svg_has_a_terrain_legend_a_scale_bar_and_a_colour_per_robot() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let data = crate::db::DataDir::resolve(Some(&root)).unwrap();
        let db = data.database().unwrap();
        let map = data.map("student_center", &db).unwrap();
        let tr = |id: &str, ty: &str, x: f64| {
            (
                id.to_string(),
                ty.to_string(),
                vec![[x, 5.0], [x + 3.0, 9.0]],
            )
        };
        let trajectories = vec![
            tr("police1", "husky", 10.0),
            tr("police2", "husky", 20.0),
            tr("police3", "newbot", 30.0),
            tr("criminal", "criminal", 40.0),
        ];
        let svg = map_svg(&map, &db, &trajectories, "t");
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let texts: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text().map(String::from))
            .collect();
        for t in ["open", "road", "covered", "building", "forest"] {
            assert!(
                texts.iter().any(|x| x == t),
                "terrain legend lacks {t}: {texts:?}"
            );
        }
        assert!(
            !texts.iter().any(|x| x == "water"),
            "water is not on this map"
        );
        let bar = doc
            .descendants()
            .find(|n| n.attribute("class") == Some("scale-bar"))
            .unwrap();
        let label = bar
            .descendants()
            .find(|n| n.has_tag_name("text"))
            .unwrap()
            .text()
            .unwrap();
        assert_eq!(
            label, "20 m",
            "a fifth of the 100 m map, rounded down to 1-2-5"
        );
        let strokes: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("path"))
            .filter_map(|n| n.attribute("stroke"))
            .collect();
        assert_eq!(strokes.len(), 4);
        let mut distinct = strokes.clone();
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), 4, "one colour per robot: {strokes:?}");
        assert_eq!(strokes[3], "#000000");
        for id in ["police1 (husky)", "police2 (husky)", "police3 (newbot)"] {
            assert!(texts.iter().any(|x| x == id), "legend lacks {id}");
        }
        assert!(map_png(&map, &db, &trajectories, "t").is_ok());
    }

    #[test]
    fn scale_bars_are_one_two_or_five_times_a_power_of_ten() {
        assert_eq!(scale_bar_m(100.0), 20.0);
        assert_eq!(scale_bar_m(30.0), 5.0);
        assert_eq!(scale_bar_m(9.0), 1.0);
        assert_eq!(scale_bar_m(4000.0), 500.0);
    }

    #[test]
    fn the_png_map_has_each_cells_terrain_colour_and_the_trajectory_on_top() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
        let data = crate::db::DataDir::resolve(Some(&root)).unwrap();
        let db = data.database().unwrap();
        let map = data.map("risman_plaza", &db).unwrap();
        let (px, ..) = layout(&map, 1, map_terrains(&map, &db).len());
        // A straight trajectory along the middle of row 3, in metres.
        let y_m = 3.5 * map.cell_size_m;
        let x_end = f64::from(map.width) * map.cell_size_m * 0.5;
        let traj = vec![(
            "police1".to_string(),
            "firefly".to_string(),
            vec![[0.0, y_m], [x_end, y_m]],
        )];
        let png = map_png(&map, &db, &traj, "test").unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.width(), (f64::from(map.width) * px).ceil() as u32);
        assert!(img.height() > (f64::from(map.height) * px) as u32);
        let special: Vec<crate::db::Cell> = map
            .police_spawns
            .iter()
            .chain(&map.criminal_spawns)
            .chain(map.sois.iter().map(|s| &s.cell))
            .copied()
            .collect();
        let near = |c: crate::db::Cell, o: &crate::db::Cell| {
            c.x.abs_diff(o.x) <= 2 && c.y.abs_diff(o.y) <= 2
        };
        let mut checked = 0;
        for y in (0..map.height).step_by(7) {
            for x in (0..map.width).step_by(5) {
                let c = crate::db::Cell { x, y };
                let on_area_edge = map.areas.iter().any(|a| {
                    (x == a.x0 || x == a.x1 || y == a.y0 || y == a.y1)
                        && (a.x0..=a.x1).contains(&x)
                        && (a.y0..=a.y1).contains(&y)
                });
                if y == 3 || on_area_edge || special.iter().any(|o| near(c, o)) {
                    continue;
                }
                let centre = (
                    ((f64::from(x) + 0.5) * px) as u32,
                    ((f64::from(y) + 0.5) * px) as u32,
                );
                let want = rgb(terrain_colour(&db.terrain(map.terrain(c)).name));
                let got = img.get_pixel(centre.0, centre.1).0;
                assert_eq!(got, [want.0, want.1, want.2], "cell ({x}, {y})");
                checked += 1;
            }
        }
        assert!(checked > 20, "{checked}");
        // The firefly's red line crosses cell (5, 3): its colour dominates there.
        let q = img
            .get_pixel((5.5 * px) as u32, (3.5 * px) as u32)
            .0
            .map(i32::from);
        assert!(q[0] > 150 && q[1] < 120 && q[2] < 120, "{q:?}");
    }
}
