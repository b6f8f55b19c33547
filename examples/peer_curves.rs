//! The side-by-side figure of docs/benchmarks.md: deterministic evaluation capture rate
//! against training wall-clock (and against control steps) for each learning-curve CSV
//! given (`frames,wall_s,eval_capture` columns, as `examples/learning_curve.rs`, the
//! TorchRL peer and `python/examples/ppo_numpy.py --eval-every` write them), with the
//! 90 % target dashed; and a table of the first wall time and frame count at which each
//! reached 90 %.
//!
//! `cargo run --release --example peer_curves -- OUT.svg LABEL=FILE.csv [LABEL=FILE.csv ..]`

use mixrl::analysis::{line_chart_svg, Panel, Series};

/// One evaluation: (frames, wall_s, eval_capture).
type Row = (f64, f64, f64);

/// The rows of a curve file.
fn read_curve(path: &str) -> Vec<Row> {
    let mut rdr = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let h = rdr.headers().expect("header").clone();
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("{path}: no column {name}"))
    };
    let (f, w, e) = (col("frames"), col("wall_s"), col("eval_capture"));
    rdr.records()
        .map(|r| {
            let r = r.expect("row");
            let num = |i: usize| r[i].parse::<f64>().expect("a number");
            (num(f), num(w), num(e))
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (out, specs) = args.split_first().expect("OUT.svg LABEL=FILE.csv ..");
    let curves: Vec<(String, Vec<Row>)> = specs
        .iter()
        .map(|s| {
            let (label, file) = s.split_once('=').expect("LABEL=FILE.csv");
            (label.to_string(), read_curve(file))
        })
        .collect();
    // Capture as a fraction (the chart's axis is 0..1); `upto` keeps the points with x
    // at most that, so a zoomed panel shows the fast learners' rise.
    let panel = |title: String, x: fn(&Row) -> f64, upto: f64| Panel {
        title,
        series: curves
            .iter()
            .map(|(label, rows)| Series {
                label: label.clone(),
                points: rows
                    .iter()
                    .filter(|r| x(r) <= upto)
                    .map(|r| (x(r), r.2))
                    .collect(),
            })
            .collect(),
        threshold: Some((0.9, "90 % target".into())),
    };
    let title = "deterministic capture rate (plaza, scripted criminal)";
    let wall = |r: &Row| r.1;
    let frames = |r: &Row| r.0;
    let by_wall = [
        panel(format!("{title}: the first 130 s of training"), wall, 130.0),
        panel(format!("{title}: every evaluation"), wall, f64::INFINITY),
    ];
    let svg = line_chart_svg(&by_wall, "training wall-clock, s", "capture rate").expect("chart");
    std::fs::write(out, svg).expect("write the figure");
    let by_frames = [panel(
        format!("{title}, against control steps trained"),
        frames,
        f64::INFINITY,
    )];
    let frames_out = out.replace(".svg", "_frames.svg");
    let svg = line_chart_svg(&by_frames, "control steps", "capture rate").expect("chart");
    std::fs::write(&frames_out, svg).expect("write the figure");
    println!("curve,first_wall_s_at_90,first_frames_at_90,best_capture");
    for (label, rows) in &curves {
        let first = rows.iter().find(|r| r.2 >= 0.9);
        let best = rows.iter().map(|r| r.2).fold(0.0, f64::max);
        match first {
            Some(r) => println!("{label},{:.1},{:.0},{best:.3}", r.1, r.0),
            None => println!("{label},not reached,not reached,{best:.3}"),
        }
    }
}
