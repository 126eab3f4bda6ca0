//! SVG line plots (plotters' SVG backend: text is written as SVG `<text>`, no font files needed).

use std::path::Path;

use crate::error::{figure, CliError};
use plotters::prelude::*;

/// One curve.
pub(crate) struct Curve {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of only a line (for short curves such as settling-vs-parameter).
    pub markers: bool,
}

/// A figure.
pub(crate) struct Figure<'a> {
    /// Title.
    pub title: &'a str,
    /// x-axis label (with unit).
    pub x_label: &'a str,
    /// y-axis label (with unit).
    pub y_label: &'a str,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Curves.
    pub curves: Vec<Curve>,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(230, 171, 2),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];

fn range(vals: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi || lo.is_nan() || hi.is_nan() {
        return None;
    }
    if hi - lo <= 1e-300 + 1e-12 * hi.abs() {
        let d = if hi == 0.0 { 1.0 } else { 0.05 * hi.abs() };
        return Some((lo - d, hi + d));
    }
    if log {
        return Some((lo / 1.2, hi * 1.2));
    }
    let pad = 0.05 * (hi - lo);
    Some((lo - pad, hi + pad))
}

/// Renders the figure as an SVG document.
pub(crate) fn render(fig: &Figure<'_>) -> Result<String, CliError> {
    let xr = range(
        fig.curves.iter().flat_map(|c| c.points.iter().map(|p| p.0)),
        fig.log_x,
    )
    .ok_or_else(|| figure(format!("figure `{}`: no finite data to plot", fig.title)))?;
    let yr = range(
        fig.curves.iter().flat_map(|c| c.points.iter().map(|p| p.1)),
        false,
    )
    .ok_or_else(|| figure(format!("figure `{}`: no finite data to plot", fig.title)))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(figure)?;
        let mut b = ChartBuilder::on(&root);
        b.caption(fig.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(90);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(fig.x_label)
                    .y_desc(fig.y_label)
                    .y_label_formatter(&|v| format_tick(*v))
                    .x_label_formatter(&|v| format_tick(*v))
                    .draw()
                    .map_err(figure)?;
                for (i, c) in fig.curves.iter().enumerate() {
                    let color = PALETTE[i % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = c
                        .points
                        .iter()
                        .copied()
                        .filter(|p| p.0.is_finite() && p.1.is_finite() && (!fig.log_x || p.0 > 0.0))
                        .collect();
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(figure)?
                        .label(c.label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    if c.markers {
                        chart
                            .draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))
                            .map_err(figure)?;
                    }
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(figure)?;
            }};
        }
        if fig.log_x {
            draw!(b
                .build_cartesian_2d((xr.0..xr.1).log_scale(), yr.0..yr.1)
                .map_err(figure)?);
        } else {
            draw!(b
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(figure)?);
        }
        root.present().map_err(figure)?;
    }
    Ok(svg)
}

/// Renders and writes atomically.
pub(crate) fn write(fig: &Figure<'_>, path: &Path) -> Result<(), CliError> {
    let svg = render(fig)?;
    Ok(phs_pipeline::io::write_atomic(path, svg.as_bytes())?)
}

/// Marker shape of a [`Scatter`] group.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    /// A filled dot.
    Dot,
    /// A cross (e.g. points without a value).
    Cross,
    /// A large ring (e.g. the best point).
    Ring,
}

/// A group of points of one style.
pub(crate) struct Group {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Marker.
    pub shape: Shape,
    /// Join the points (in the given order) by a line.
    pub line: bool,
}

/// A scatter figure: groups of markers on linear or logarithmic axes.
pub(crate) struct Scatter<'a> {
    /// Title.
    pub title: &'a str,
    /// x-axis label (with unit).
    pub x_label: &'a str,
    /// y-axis label (with unit).
    pub y_label: &'a str,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The groups, drawn in order (later on top).
    pub groups: Vec<Group>,
}

/// Renders a scatter figure as an SVG document.
pub(crate) fn render_scatter(fig: &Scatter<'_>) -> Result<String, CliError> {
    let no_data = || figure(format!("figure `{}`: no finite data to plot", fig.title));
    let all = || fig.groups.iter().flat_map(|g| g.points.iter());
    let xr = range(all().map(|p| p.0), fig.log_x).ok_or_else(no_data)?;
    let yr = range(all().map(|p| p.1), fig.log_y).ok_or_else(no_data)?;
    // Headroom above the data for the legend (upper right).
    let yr = if fig.log_y {
        (yr.0, yr.1 * (yr.1 / yr.0).powf(0.3))
    } else {
        (yr.0, yr.1 + 0.3 * (yr.1 - yr.0))
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(figure)?;
        let mut b = ChartBuilder::on(&root);
        b.caption(fig.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(90);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(fig.x_label)
                    .y_desc(fig.y_label)
                    .x_labels(8)
                    .y_labels(8)
                    .y_label_formatter(&|v| format_tick(*v))
                    .x_label_formatter(&|v| format_tick(*v))
                    .draw()
                    .map_err(figure)?;
                for g in &fig.groups {
                    let color = g.color;
                    let pts: Vec<(f64, f64)> = g
                        .points
                        .iter()
                        .copied()
                        .filter(|p| {
                            p.0.is_finite()
                                && p.1.is_finite()
                                && (!fig.log_x || p.0 > 0.0)
                                && (!fig.log_y || p.1 > 0.0)
                        })
                        .collect();
                    if pts.is_empty() {
                        continue;
                    }
                    if g.line {
                        chart
                            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(1)))
                            .map_err(figure)?;
                    }
                    let shape = g.shape;
                    let series = chart
                        .draw_series(pts.iter().map(
                            |&p| -> DynElement<'static, SVGBackend, (f64, f64)> {
                                match shape {
                                    Shape::Dot => Circle::new(p, 4, color.filled()).into_dyn(),
                                    Shape::Cross => {
                                        Cross::new(p, 5, color.stroke_width(2)).into_dyn()
                                    }
                                    Shape::Ring => {
                                        Circle::new(p, 10, color.stroke_width(3)).into_dyn()
                                    }
                                }
                            },
                        ))
                        .map_err(figure)?;
                    series.label(g.label.clone()).legend(
                        move |(x, y)| -> DynElement<'static, SVGBackend, (i32, i32)> {
                            match shape {
                                Shape::Dot => {
                                    Circle::new((x + 10, y), 4, color.filled()).into_dyn()
                                }
                                Shape::Cross => {
                                    Cross::new((x + 10, y), 5, color.stroke_width(2)).into_dyn()
                                }
                                Shape::Ring => {
                                    Circle::new((x + 10, y), 7, color.stroke_width(3)).into_dyn()
                                }
                            }
                        },
                    );
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(figure)?;
            }};
        }
        match (fig.log_x, fig.log_y) {
            (true, true) => draw!(b
                .build_cartesian_2d((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale())
                .map_err(figure)?),
            (true, false) => draw!(b
                .build_cartesian_2d((xr.0..xr.1).log_scale(), yr.0..yr.1)
                .map_err(figure)?),
            (false, true) => draw!(b
                .build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
                .map_err(figure)?),
            (false, false) => draw!(b
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(figure)?),
        }
        root.present().map_err(figure)?;
    }
    Ok(svg)
}

/// Renders a scatter figure and writes it atomically.
pub(crate) fn write_scatter(fig: &Scatter<'_>, path: &Path) -> Result<(), CliError> {
    let svg = render_scatter(fig)?;
    Ok(phs_pipeline::io::write_atomic(path, svg.as_bytes())?)
}

fn format_tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_text_without_font_files() {
        let fig = Figure {
            title: "test",
            x_label: "t [s]",
            y_label: "w [m]",
            log_x: false,
            curves: vec![Curve {
                label: "a curve".into(),
                points: (0..50)
                    .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin()))
                    .collect(),
                markers: false,
            }],
        };
        let svg = render(&fig).unwrap();
        assert!(svg.contains("<svg") && svg.contains("a curve") && svg.contains("t [s]"));
        assert!(svg.contains("<polyline") || svg.contains("<path"));
    }

    #[test]
    fn scatter_draws_every_shape_on_log_axes() {
        let group = |label: &str, shape, points| Group {
            label: label.into(),
            points,
            color: PALETTE[0],
            shape,
            line: false,
        };
        let fig = Scatter {
            title: "map",
            x_label: "x",
            y_label: "y",
            log_x: true,
            log_y: true,
            groups: vec![
                group("dots", Shape::Dot, vec![(1e-3, 1.0), (1e-2, 2.0)]),
                group("failed", Shape::Cross, vec![(1e-1, 3.0)]),
                group("best", Shape::Ring, vec![(1e-3, 1.0)]),
            ],
        };
        let svg = render_scatter(&fig).unwrap();
        for l in ["dots", "failed", "best", "<circle"] {
            assert!(svg.contains(l), "{l}");
        }
    }
}
