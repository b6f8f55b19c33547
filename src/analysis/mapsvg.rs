//! The map as SVG: terrain colours, sites, spawns, and an episode's trajectories.

use std::fmt::Write;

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

/// Stroke colour of a robot type by name.
pub fn robot_colour(name: &str) -> &'static str {
    match name {
        "firefly" => "#d62728",
        "iris" => "#9467bd",
        "husky" => "#1f77b4",
        "criminal" => "#000000",
        _ => "#ff7f0e",
    }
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

/// Draw `map` (one pixel block of `px` per cell side) and, if given, trajectories
/// `(label, robot type name, positions in metres)`.
pub fn map_svg(
    map: &Map,
    db: &Database,
    trajectories: &[(String, String, Vec<[f64; 2]>)],
    title: &str,
) -> String {
    let px = (800.0 / f64::from(map.width.max(map.height))).clamp(2.0, 16.0);
    let (w, h) = (f64::from(map.width) * px, f64::from(map.height) * px);
    let legend_h = 40.0 + 16.0 * (trajectories.len() as f64 / 3.0).ceil();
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
    for (label, robot, pts) in trajectories {
        if pts.is_empty() {
            continue;
        }
        let colour = robot_colour(robot);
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
            robot_colour(robot),
            x + 22.0,
            xml(label),
            xml(robot)
        );
    }
    s.push_str("</svg>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
