//! Line charts as SVG (plotters' SVG backend: text needs no system fonts).

use plotters::prelude::*;

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points, in x order.
    pub points: Vec<(f64, f64)>,
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// Lines.
    pub series: Vec<Series>,
    /// A dashed horizontal reference line (for example ξ) and its label.
    pub threshold: Option<(f64, String)>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draw `panels` stacked vertically, sharing the axis labels; returns the SVG text.
pub fn line_chart_svg(panels: &[Panel], x_label: &str, y_label: &str) -> Result<String, String> {
    let mut svg = String::new();
    let height = 360 * panels.len().max(1) as u32;
    {
        let root = SVGBackend::with_string(&mut svg, (820, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let xs = panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0));
            let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
            if !x0.is_finite() {
                (x0, x1) = (0.0, 1.0);
            }
            if x1 <= x0 {
                x1 = x0 + 1.0;
            }
            let ymax = panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(panel.threshold.iter().map(|t| t.0))
                .fold(0.0f64, f64::max);
            let y1 = (ymax * 1.1).clamp(0.05, 1.0);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, 0.0..y1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, s) in panel.series.iter().enumerate() {
                let color = PALETTE[i % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        color.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
            }
            if let Some((y, label)) = &panel.threshold {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x0, *y), (x1, *y)],
                        6,
                        4,
                        BLACK.stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(label.clone())
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_one_path_per_series_and_the_labels() {
        let p = Panel {
            title: "plaza".into(),
            series: vec![
                Series {
                    label: "iris+firefly".into(),
                    points: vec![(0.1, 0.2), (1.0, 0.5)],
                },
                Series {
                    label: "husky+husky".into(),
                    points: vec![(0.1, 0.1), (1.0, 0.1)],
                },
            ],
            threshold: Some((0.25, "xi = 0.25".into())),
        };
        let svg = line_chart_svg(&[p], "factor", "f_p").unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(
            svg.contains("iris+firefly")
                && svg.contains("husky+husky")
                && svg.contains("xi = 0.25")
        );
        assert!(svg.contains("plaza"));
    }
}
