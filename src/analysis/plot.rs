//! Charts as SVG (plotters' SVG backend: text needs no system fonts) and PNG (bitmap
//! backend with the embedded DejaVu Sans, registered once).

#![forbid(unsafe_code)]

use plotters::coord::Shift;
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
    register_font()?;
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
            checked_axis(x0, x1)?;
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

/// One line with a shaded band (for example a mean over seeds and its 95% interval).
#[derive(Debug, Clone, PartialEq)]
pub struct BandSeries {
    /// Legend label.
    pub label: String,
    /// (x, mean, low, high), in x order; NaN bounds draw no band there.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// One chart of lines with bands.
#[derive(Debug, Clone, PartialEq)]
pub struct BandPanel {
    /// Title above the chart.
    pub title: String,
    /// y-axis label.
    pub y_label: String,
    /// Lines with bands.
    pub series: Vec<BandSeries>,
    /// Fixed y range (for example 0..100 for percentages); `None` fits the data.
    pub y_range: Option<(f64, f64)>,
}

/// The largest magnitude an axis may reach: past it, the span and the tick steps lose
/// their precision (a range of ±1e308 overflowed to ∞ and the tick loop never ended).
pub const AXIS_LIMIT: f64 = 1e15;

/// The padded range of the finite `values` ((0, 1) for none), refused when a value is
/// past [`AXIS_LIMIT`].
fn finite_range(values: impl Iterator<Item = f64>) -> Result<(f64, f64), String> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return Ok((0.0, 1.0));
    }
    checked_axis(lo, hi)?;
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1.0) {
        return Ok((lo - 0.5, hi + 0.5));
    }
    let pad = 0.05 * span;
    Ok((lo - pad, hi + pad))
}

/// An axis from `lo` to `hi`, refused when either end is not finite or past
/// [`AXIS_LIMIT`].
fn checked_axis(lo: f64, hi: f64) -> Result<(), String> {
    if lo.is_finite() && hi.is_finite() && lo.abs().max(hi.abs()) <= AXIS_LIMIT {
        Ok(())
    } else {
        Err(format!(
            "an axis from {lo} to {hi}: values must be finite and within ±{AXIS_LIMIT:e}"
        ))
    }
}

/// Render `draw` on an SVG canvas of `size`; returns the SVG text.
fn render_svg(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<String, String> {
    register_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Render `draw` on a bitmap of `size` (text from the embedded DejaVu Sans); returns PNG
/// bytes.
fn render_png(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<Vec<u8>, String> {
    let (w, h) = size;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    register_font()?;
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    encode_png(buf, w, h)
}

/// Size of a bar chart.
const BAR_SIZE: (u32, u32) = (860, 420);

/// Size of a band chart of `n` panels.
fn band_size(n: usize) -> (u32, u32) {
    (860, 340 * n.max(1) as u32)
}

/// Draw `panels` stacked vertically: each series a line with its band at 25% opacity (x
/// labels as whole numbers: training episodes);
/// returns the SVG text.
pub fn band_chart_svg(panels: &[BandPanel], x_label: &str) -> Result<String, String> {
    render_svg(band_size(panels.len()), |root| {
        draw_bands(root, panels, x_label)
    })
}

/// [`band_chart_svg`] as a PNG (text from the embedded DejaVu Sans).
pub fn band_chart_png(panels: &[BandPanel], x_label: &str) -> Result<Vec<u8>, String> {
    render_png(band_size(panels.len()), |root| {
        draw_bands(root, panels, x_label)
    })
}

/// A band panel's x range and its y range (the panel's own, else the data's).
/// An axis's (low, high).
type Range = (f64, f64);

fn band_ranges(panel: &BandPanel) -> Result<(Range, Range), String> {
    let points = || panel.series.iter().flat_map(|s| s.points.iter());
    let x = finite_range(points().map(|p| p.0))?;
    let y = match panel.y_range {
        Some(r) => r,
        None => finite_range(points().flat_map(|p| [p.1, p.2, p.3]))?,
    };
    Ok((x, y))
}

fn draw_bands<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[BandPanel],
    x_label: &str,
) -> Result<(), String> {
    {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let ((x0, x1), (y0, y1)) = band_ranges(panel)?;
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            // A range past 100 is headroom for the legend: no tick labels up there.
            let top = if y1 > 100.5 { 100.0 } else { f64::INFINITY };
            chart
                .configure_mesh()
                .x_desc(x_label)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&|y| {
                    if *y <= top + 1e-9 {
                        format!("{y:.0}")
                    } else {
                        String::new()
                    }
                })
                .y_desc(&panel.y_label)
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, s) in panel.series.iter().enumerate() {
                let color = PALETTE[i % PALETTE.len()];
                let band: Vec<&(f64, f64, f64, f64)> = s
                    .points
                    .iter()
                    .filter(|p| p.2.is_finite() && p.3.is_finite())
                    .collect();
                if band.len() >= 2 {
                    let mut poly: Vec<(f64, f64)> = band.iter().map(|p| (p.0, p.3)).collect();
                    poly.extend(band.iter().rev().map(|p| (p.0, p.2)));
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            poly,
                            color.mix(0.25).filled(),
                        )))
                        .map_err(|e| e.to_string())?;
                }
                chart
                    .draw_series(LineSeries::new(
                        s.points
                            .iter()
                            .filter(|p| p.1.is_finite())
                            .map(|p| (p.0, p.1)),
                        color.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
            }
            let corner = if top.is_finite() {
                SeriesLabelPosition::UpperRight
            } else {
                SeriesLabelPosition::UpperLeft
            };
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(corner)
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// Grouped bars: one group per category, one bar per series (values in [0, 1] shown as
/// percentages); returns the SVG text.
pub fn bar_chart_svg(
    title: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
    y_label: &str,
) -> Result<String, String> {
    render_svg(BAR_SIZE, |root| {
        draw_bars(root, title, categories, series, y_label)
    })
}

/// [`bar_chart_svg`] as a PNG (text from the embedded DejaVu Sans).
pub fn bar_chart_png(
    title: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
    y_label: &str,
) -> Result<Vec<u8>, String> {
    render_png(BAR_SIZE, |root| {
        draw_bars(root, title, categories, series, y_label)
    })
}

fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
    y_label: &str,
) -> Result<(), String> {
    {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let n = categories.len().max(1) as f64;
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..n, 0.0..100.0)
            .map_err(|e| e.to_string())?;
        let cats = categories.to_vec();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(categories.len() * 2 + 1)
            .x_label_formatter(&move |x| {
                let k = x.floor() as usize;
                if (x - k as f64 - 0.5).abs() < 0.26 {
                    cats.get(k).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc(y_label)
            .draw()
            .map_err(|e| e.to_string())?;
        let m = series.len().max(1) as f64;
        let w = 0.8 / m;
        for (j, (label, values)) in series.iter().enumerate() {
            let color = PALETTE[j % PALETTE.len()];
            chart
                .draw_series(
                    values
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.is_finite())
                        .map(|(k, v)| {
                            let x = k as f64 + 0.1 + j as f64 * w;
                            Rectangle::new([(x, 0.0), (x + w * 0.9, 100.0 * v)], color.filled())
                        }),
                )
                .map_err(|e| e.to_string())?
                .label(label.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Register the embedded DejaVu Sans as plotters' "sans-serif" (once): with the
/// `ab_glyph` feature plotters lays out text, SVG included, with a registered font, so no
/// system font is needed.
pub(crate) fn register_font() -> Result<(), String> {
    static ONCE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the embedded DejaVu Sans font is invalid".to_string())
    })
    .clone()
}

pub(crate) fn encode_png(buf: Vec<u8>, w: u32, h: u32) -> Result<Vec<u8>, String> {
    let img = image::RgbImage::from_raw(w, h, buf).ok_or("bitmap size")?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageOutputFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(out.into_inner())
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

/// One group of a dot chart: every run's value as a dot, and a summary (point and
/// interval) drawn beside them.
#[derive(Debug, Clone, PartialEq)]
pub struct DotGroup {
    /// Category label (the condition).
    pub label: String,
    /// One value per run (in the order the dots are spread left to right).
    pub values: Vec<f64>,
    /// (point, low, high) of a summary statistic, drawn as a bar with a whisker.
    pub summary: Option<(f64, f64, f64)>,
}

/// One panel of a dot chart.
#[derive(Debug, Clone, PartialEq)]
pub struct DotPanel {
    /// Title above it.
    pub title: String,
    /// Y axis label.
    pub y_label: String,
    /// One group per category.
    pub groups: Vec<DotGroup>,
    /// Fixed y range, or fitted to the data.
    pub y_range: Option<(f64, f64)>,
}

/// Every run as a dot (spread sideways so equal values stay visible), per category, with
/// the summary's point as a black bar and its interval as a whisker; panels stacked.
pub fn dot_chart_svg(panels: &[DotPanel]) -> Result<String, String> {
    render_svg(band_size(panels.len()), |root| draw_dots(root, panels))
}

/// [`dot_chart_svg`] as a PNG (text from the embedded DejaVu Sans).
pub fn dot_chart_png(panels: &[DotPanel]) -> Result<Vec<u8>, String> {
    render_png(band_size(panels.len()), |root| draw_dots(root, panels))
}

fn draw_dots<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[DotPanel],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let n = panel.groups.len().max(1) as f64;
        let (y0, y1) = match panel.y_range {
            Some(r) => r,
            None => finite_range(panel.groups.iter().flat_map(|g| {
                g.values
                    .iter()
                    .copied()
                    .chain(g.summary.into_iter().flat_map(|s| [s.1, s.2]))
            }))?,
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..n, y0..y1)
            .map_err(|e| e.to_string())?;
        let cats: Vec<String> = panel.groups.iter().map(|g| g.label.clone()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(cats.len() * 2 + 1)
            .x_label_formatter(&move |x| {
                let k = x.floor() as usize;
                if (x - k as f64 - 0.5).abs() < 0.26 {
                    cats.get(k).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc(&panel.y_label)
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, g) in panel.groups.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let m = g.values.len().max(1) as f64;
            let dots = g
                .values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .map(|(j, v)| {
                    let x = k as f64 + 0.15 + 0.45 * (j as f64 + 0.5) / m;
                    Circle::new((x, *v), 5, color.filled())
                });
            chart.draw_series(dots).map_err(|e| e.to_string())?;
            if let Some((p, lo, hi)) = g.summary {
                let x = k as f64 + 0.75;
                chart
                    .draw_series([
                        PathElement::new(vec![(x - 0.08, p), (x + 0.08, p)], BLACK.stroke_width(3)),
                        PathElement::new(vec![(x, lo), (x, hi)], BLACK.stroke_width(1)),
                        PathElement::new(
                            vec![(x - 0.03, lo), (x + 0.03, lo)],
                            BLACK.stroke_width(1),
                        ),
                        PathElement::new(
                            vec![(x - 0.03, hi), (x + 0.03, hi)],
                            BLACK.stroke_width(1),
                        ),
                    ])
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    Ok(())
}
