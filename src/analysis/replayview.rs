//! Replays a person can watch: an animated SVG (SMIL) or a self-contained HTML page with
//! play/pause and a time slider. Both show the terrain, sites, robots coloured by type,
//! their sensing circles (radius on the terrain under them) and the outcome.

#![forbid(unsafe_code)]

use std::fmt::Write;

use super::mapsvg::{agent_colour, map_layers};
use crate::db::{Cell, Database, Map};
use crate::sim::Replay;

/// At most this many frames go into a viewer (longer episodes are subsampled evenly).
pub const MAX_FRAMES: usize = 600;

struct Frames {
    /// Step index of each frame.
    steps: Vec<usize>,
    /// Per frame, per agent: x, y (pixels) and sensing radius (pixels).
    xyr: Vec<Vec<[f64; 3]>>,
    px: f64,
    width: f64,
    height: f64,
}

fn frames(map: &Map, db: &Database, r: &Replay) -> Frames {
    let px = (800.0 / f64::from(map.width.max(map.height))).clamp(2.0, 16.0);
    let scale = px / map.cell_size_m;
    let n = r.positions.len();
    let every = n.div_ceil(MAX_FRAMES).max(1);
    let mut steps: Vec<usize> = (0..n).step_by(every).collect();
    if n > 0 && steps.last() != Some(&(n - 1)) {
        steps.push(n - 1);
    }
    let types: Vec<Option<crate::db::RobotTypeId>> = r
        .agents
        .iter()
        .map(|a| db.robot_by_name(&a.robot))
        .collect();
    let xyr = steps
        .iter()
        .map(|&k| {
            r.positions[k]
                .iter()
                .zip(&types)
                .map(|(p, t)| {
                    let cell = Cell {
                        x: ((p[0] / map.cell_size_m).floor().max(0.0) as u32).min(map.width - 1),
                        y: ((p[1] / map.cell_size_m).floor().max(0.0) as u32).min(map.height - 1),
                    };
                    let radius = t.map_or(0.0, |t| db.capability(t, map.terrain(cell)).obs_radius);
                    [p[0] * scale, p[1] * scale, radius * scale]
                })
                .collect()
        })
        .collect();
    Frames {
        steps,
        xyr,
        px,
        width: f64::from(map.width) * px,
        height: f64::from(map.height) * px,
    }
}

fn xml(s: &str) -> String {
    super::text::xml_text(s)
}

fn outcome_text(r: &Replay) -> String {
    let t = (r.positions.len().saturating_sub(1)) as f64 * r.dt_s;
    match r.outcome.as_str() {
        "captured" => format!("captured at {t:.1} s by {}", r.engaged.join("+")),
        "site_reached" => format!("the criminal reached a site at {t:.1} s"),
        _ => format!("no capture within {t:.1} s"),
    }
}

/// An animated SVG of `r` on `map`, played at `speed` × real time, looping.
pub fn replay_svg(map: &Map, db: &Database, r: &Replay, speed: f64) -> String {
    let f = frames(map, db, r);
    let dur = ((r.positions.len().max(2) - 1) as f64 * r.dt_s / speed).max(0.1);
    let mut s = String::new();
    let legend = 56.0;
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}" font-family="sans-serif">"#,
        w = f.width,
        h = f.height + legend
    );
    let _ = write!(
        s,
        "<title>{} seed {}: {} ({speed}× speed)</title>",
        xml(&r.map),
        r.seed,
        xml(&outcome_text(r))
    );
    map_layers(&mut s, map, db, f.px);
    let key_times: String = f
        .steps
        .iter()
        .map(|&k| format!("{:.5}", k as f64 / (r.positions.len().max(2) - 1) as f64))
        .collect::<Vec<_>>()
        .join(";");
    let anim = |attr: &str, vals: String| {
        format!(
            r#"<animate attributeName="{attr}" values="{vals}" keyTimes="{key_times}" dur="{dur:.3}s" repeatCount="indefinite" calcMode="linear"/>"#
        )
    };
    for (j, a) in r.agents.iter().enumerate() {
        let colour = agent_colour(j, &a.robot);
        let col = |c: usize| {
            f.xyr
                .iter()
                .map(|fr| format!("{:.1}", fr[j][c]))
                .collect::<Vec<_>>()
                .join(";")
        };
        let first = f.xyr.first().map_or([0.0; 3], |fr| fr[j]);
        let _ = write!(
            s,
            r#"<circle class="sense" cx="{:.1}" cy="{:.1}" r="{:.1}" fill="{colour}" fill-opacity="0.12" stroke="{colour}" stroke-opacity="0.5">{}{}{}</circle>"#,
            first[0],
            first[1],
            first[2],
            anim("cx", col(0)),
            anim("cy", col(1)),
            anim("r", col(2))
        );
        let _ = write!(
            s,
            r##"<circle class="robot" cx="{:.1}" cy="{:.1}" r="{:.1}" fill="{colour}" stroke="#000"><title>{} ({})</title>{}{}</circle>"##,
            first[0],
            first[1],
            (f.px * 0.6).max(3.0),
            xml(&a.id),
            xml(&a.robot),
            anim("cx", col(0)),
            anim("cy", col(1))
        );
    }
    let _ = write!(
        s,
        r#"<text x="8" y="{:.0}" font-size="14">{} seed {} — {speed}× speed</text>"#,
        f.height + 20.0,
        xml(&r.map),
        r.seed
    );
    let _ = write!(
        s,
        r#"<text x="8" y="{:.0}" font-size="14" font-weight="bold" opacity="0">{}<animate attributeName="opacity" values="0;0;1" keyTimes="0;0.97;1" dur="{dur:.3}s" repeatCount="indefinite"/></text>"#,
        f.height + 42.0,
        xml(&outcome_text(r))
    );
    s.push_str("</svg>\n");
    s
}

/// The page [`replay_html`] fills in: each `{{name}}` is replaced by that value.
const PAGE_TEMPLATE: &str = include_str!("replay_template.html");

/// A self-contained HTML page playing `r` on `map`: play/pause, a time slider, the clock,
/// and the outcome at the end. No external file or network access.
pub fn replay_html(map: &Map, db: &Database, r: &Replay) -> String {
    let f = frames(map, db, r);
    let mut layers = String::new();
    map_layers(&mut layers, map, db, f.px);
    let json = page_data(r, &f);
    let title = xml(&format!("{} seed {}: {}", r.map, r.seed, outcome_text(r)));
    let last = f.xyr.len().saturating_sub(1).to_string();
    let (w, h) = (format!("{:.0}", f.width), format!("{:.0}", f.height));
    fill_template(
        PAGE_TEMPLATE,
        &[
            ("title", &title),
            ("last", &last),
            ("w", &w),
            ("h", &h),
            ("layers", &layers),
            ("json", &json),
        ],
    )
}

/// The replay as the page's script reads it, as JSON safe inside a `<script>` element.
fn page_data(r: &Replay, f: &Frames) -> String {
    let agents: Vec<serde_json::Value> = r
        .agents
        .iter()
        .enumerate()
        .map(|(j, a)| {
            serde_json::json!({
                "id": a.id, "robot": a.robot, "kind": a.kind, "colour": agent_colour(j, &a.robot)
            })
        })
        .collect();
    let data = serde_json::json!({
        "map": r.map, "seed": r.seed, "dt": r.dt_s, "steps": f.steps, "frames": rounded_frames(f),
        "agents": agents, "outcome": outcome_text(r), "body": (f.px * 0.6).max(3.0),
    });
    // No `<`, `>` or `&` is left in the JSON (JSON escapes stand for them inside its
    // strings, and outside them JSON has none), so neither `</script>` nor `<!--` in a
    // name can close the script or change how the HTML parser reads it.
    data.to_string()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// The frames' positions and radii rounded to a tenth of a pixel.
fn rounded_frames(f: &Frames) -> Vec<Vec<[f64; 3]>> {
    f.xyr
        .iter()
        .map(|fr| {
            fr.iter()
                .map(|v| {
                    [
                        (v[0] * 10.0).round() / 10.0,
                        (v[1] * 10.0).round() / 10.0,
                        (v[2] * 10.0).round() / 10.0,
                    ]
                })
                .collect()
        })
        .collect()
}

/// `template` with each `{{name}}` replaced by its value in `values`, in one pass (a value
/// is never searched for placeholders).
fn fill_template(template: &str, values: &[(&str, &str)]) -> String {
    let mut out =
        String::with_capacity(template.len() + values.iter().map(|v| v.1.len()).sum::<usize>());
    let mut rest = template;
    while let Some(open) = rest.find("{{") {
        out.push_str(&rest[..open]);
        let after = &rest[open + 2..];
        let close = after
            .find("}}")
            .expect("a placeholder in the template is closed");
        let name = &after[..close];
        let value = values
            .iter()
            .find(|(k, _)| *k == name)
            .unwrap_or_else(|| panic!("no value for the template's placeholder '{name}'"));
        out.push_str(value.1);
        rest = &after[close + 2..];
    }
    out.push_str(rest);
    out
}
