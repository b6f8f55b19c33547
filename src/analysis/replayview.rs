//! Replays a person can watch: an animated SVG (SMIL) or a self-contained HTML page with
//! play/pause and a time slider. Both show the terrain, sites, robots coloured by type,
//! their sensing circles (radius on the terrain under them) and the outcome.

#![forbid(unsafe_code)]

use std::fmt::Write;

use super::mapsvg::{map_layers, robot_colour};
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
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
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
        let colour = robot_colour(&a.robot);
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

/// A self-contained HTML page playing `r` on `map`: play/pause, a time slider, the clock,
/// and the outcome at the end. No external file or network access.
pub fn replay_html(map: &Map, db: &Database, r: &Replay) -> String {
    let f = frames(map, db, r);
    let mut layers = String::new();
    map_layers(&mut layers, map, db, f.px);
    let agents: Vec<serde_json::Value> = r
        .agents
        .iter()
        .map(|a| {
            serde_json::json!({
                "id": a.id, "robot": a.robot, "kind": a.kind, "colour": robot_colour(&a.robot)
            })
        })
        .collect();
    let frames: Vec<Vec<[f64; 3]>> = f
        .xyr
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
        .collect();
    let data = serde_json::json!({
        "map": r.map, "seed": r.seed, "dt": r.dt_s, "steps": f.steps, "frames": frames,
        "agents": agents, "outcome": outcome_text(r), "body": (f.px * 0.6).max(3.0),
    });
    // `</` cannot appear in the JSON's strings after this, so it cannot close the script.
    let json = data.to_string().replace("</", "<\\/");
    format!(
        r##"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 12px; }}
#controls {{ display: flex; gap: 12px; align-items: center; margin-bottom: 8px; }}
#t {{ width: 420px; }}
#outcome {{ font-weight: bold; visibility: hidden; }}
.legend span {{ display: inline-block; margin-right: 14px; }}
.legend i {{ display: inline-block; width: 10px; height: 10px; border-radius: 5px; margin-right: 4px; }}
</style></head>
<body>
<script>window.onerror = function (m) {{ document.body.dataset.error = String(m); }};</script>
<h3>{title}</h3>
<div id="controls"><button id="play">pause</button><input id="t" type="range" min="0" max="{last}" value="0"><span id="clock">0.0 s</span><span id="outcome"></span></div>
<svg id="map" xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}">{layers}<g id="agents"></g></svg>
<div class="legend" id="legend"></div>
<script>
const R = {json};
const NS = "http://www.w3.org/2000/svg";
const g = document.getElementById("agents");
const sense = [], dots = [];
for (const a of R.agents) {{
  const c = document.createElementNS(NS, "circle");
  c.setAttribute("fill", a.colour); c.setAttribute("fill-opacity", "0.12");
  c.setAttribute("stroke", a.colour); c.setAttribute("stroke-opacity", "0.5");
  g.appendChild(c); sense.push(c);
}}
for (const a of R.agents) {{
  const c = document.createElementNS(NS, "circle");
  c.setAttribute("fill", a.colour); c.setAttribute("stroke", "#000"); c.setAttribute("r", R.body);
  const t = document.createElementNS(NS, "title"); t.textContent = a.id + " (" + a.robot + ")";
  c.appendChild(t); g.appendChild(c); dots.push(c);
  const l = document.createElement("span");
  const swatch = document.createElement("i"); swatch.style.background = a.colour;
  l.appendChild(swatch); l.appendChild(document.createTextNode(a.id + " " + a.robot));
  document.getElementById("legend").appendChild(l);
}}
const slider = document.getElementById("t"), clock = document.getElementById("clock");
const outcome = document.getElementById("outcome"), button = document.getElementById("play");
function show(k) {{
  const fr = R.frames[k];
  for (let j = 0; j < fr.length; j++) {{
    sense[j].setAttribute("cx", fr[j][0]); sense[j].setAttribute("cy", fr[j][1]); sense[j].setAttribute("r", fr[j][2]);
    dots[j].setAttribute("cx", fr[j][0]); dots[j].setAttribute("cy", fr[j][1]);
  }}
  clock.textContent = (R.steps[k] * R.dt).toFixed(1) + " s";
  outcome.textContent = R.outcome;
  outcome.style.visibility = k === R.frames.length - 1 ? "visible" : "hidden";
  slider.value = k;
}}
let k = 0, playing = true, last = null;
function tick(ts) {{
  if (playing) {{
    if (last === null || ts - last > 1000 * R.dt * (R.steps[1] || 1) / 4) {{
      last = ts; k = (k + 1) % R.frames.length; show(k);
    }}
  }}
  requestAnimationFrame(tick);
}}
button.onclick = function () {{ playing = !playing; button.textContent = playing ? "pause" : "play"; }};
slider.oninput = function () {{ playing = false; button.textContent = "play"; k = Number(slider.value); show(k); }};
show(0);
requestAnimationFrame(tick);
document.body.dataset.ready = "1";
</script>
</body></html>
"##,
        title = xml(&format!("{} seed {}: {}", r.map, r.seed, outcome_text(r))),
        last = f.xyr.len().saturating_sub(1),
        w = f.width,
        h = f.height,
    )
}
