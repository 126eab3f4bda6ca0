//! SVG figures (plotters' SVG backend: text is written as SVG `<text>`, no font files needed):
//! line plots of curves and scatter plots of marker groups, on linear or logarithmic axes.

use std::path::Path;

use crate::error::{figure, CliError};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;

/// A figure: a title, two labelled axes and the series drawn on them ([`Curve`]s or
/// [`Group`]s).
pub(crate) struct Figure<'a, S> {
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
    /// The series, drawn in order (later on top).
    pub series: Vec<S>,
}

/// One curve of a line plot.
pub(crate) struct Curve {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of only a line (for short curves such as settling-vs-parameter).
    pub markers: bool,
}

/// Marker shape of a [`Group`].
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    /// A filled dot.
    Dot,
    /// A cross (e.g. points without a value).
    Cross,
    /// A large ring (e.g. the best point).
    Ring,
}

/// A group of points of one style in a scatter plot.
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

/// A kind of series ([`Curve`], [`Group`]): its points, the SVG size and ticks that suit it, and
/// the layers it is drawn as.
pub(crate) trait Series: Sized {
    /// Width and height of the SVG in pixels.
    const SIZE: (u32, u32);
    /// Labelled ticks on each axis.
    const LABELS: usize;
    /// Points (x, y).
    fn points(&self) -> &[(f64, f64)];
    /// The drawn y range for the data's range `y` on a (logarithmic if `log`) axis.
    fn y_range(y: (f64, f64), log: bool) -> (f64, f64);
    /// The layers of the figure's series, in drawing order (later on top).
    fn layers<'f>(fig: &'f Figure<'_, Self>) -> Vec<Layer<'f>>;
}

/// How a layer's points are drawn.
#[derive(Clone, Copy)]
pub(crate) enum Mark {
    /// Joined by a line of this width; its legend entry a short line.
    Line(u32),
    /// A marker at every point; its legend entry the marker.
    Marker(Shape),
}

/// Points drawn in one colour and one way, with a legend entry or none.
pub(crate) struct Layer<'f> {
    /// The points the axes can show.
    points: Vec<(f64, f64)>,
    color: RGBColor,
    mark: Mark,
    legend: Option<&'f str>,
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

impl Series for Curve {
    const SIZE: (u32, u32) = (900, 540);
    const LABELS: usize = 11;

    fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    fn y_range(y: (f64, f64), _log: bool) -> (f64, f64) {
        y
    }

    /// A line of width 2 in the palette's next colour (in the legend), dots on it if asked.
    fn layers<'f>(fig: &'f Figure<'_, Self>) -> Vec<Layer<'f>> {
        let mut layers = Vec::new();
        for (i, c) in fig.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let points = drawable(fig, &c.points);
            let dots = c.markers.then(|| Layer {
                points: points.clone(),
                color,
                mark: Mark::Marker(Shape::Dot),
                legend: None,
            });
            layers.push(Layer {
                points,
                color,
                mark: Mark::Line(2),
                legend: Some(&c.label),
            });
            layers.extend(dots);
        }
        layers
    }
}

impl Series for Group {
    const SIZE: (u32, u32) = (900, 600);
    const LABELS: usize = 8;

    fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Headroom above the data for the legend (upper right).
    fn y_range(y: (f64, f64), log: bool) -> (f64, f64) {
        if log {
            (y.0, y.1 * (y.1 / y.0).powf(0.3))
        } else {
            (y.0, y.1 + 0.3 * (y.1 - y.0))
        }
    }

    /// The markers (in the legend), joined by a line of width 1 under them if asked; a group
    /// with no point to show is left out.
    fn layers<'f>(fig: &'f Figure<'_, Self>) -> Vec<Layer<'f>> {
        let mut layers = Vec::new();
        for g in &fig.series {
            let points = drawable(fig, &g.points);
            if points.is_empty() {
                continue;
            }
            if g.line {
                layers.push(Layer {
                    points: points.clone(),
                    color: g.color,
                    mark: Mark::Line(1),
                    legend: None,
                });
            }
            layers.push(Layer {
                points,
                color: g.color,
                mark: Mark::Marker(g.shape),
                legend: Some(&g.label),
            });
        }
        layers
    }
}

/// A marker at `p`, in the plot or (`legend`) in the legend box, where a ring is smaller.
fn marker<'b, C: Clone + 'static>(
    shape: Shape,
    p: C,
    color: RGBColor,
    legend: bool,
) -> DynElement<'static, SVGBackend<'b>, C> {
    match shape {
        Shape::Dot => Circle::new(p, 4, color.filled()).into_dyn(),
        Shape::Cross => Cross::new(p, 5, color.stroke_width(2)).into_dyn(),
        Shape::Ring => {
            let radius = if legend { 7 } else { 10 };
            Circle::new(p, radius, color.stroke_width(3)).into_dyn()
        }
    }
}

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

/// The points of a series that the figure's axes can show: finite, and positive on a
/// logarithmic axis.
fn drawable<S>(fig: &Figure<'_, S>, points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    points
        .iter()
        .copied()
        .filter(|p| {
            p.0.is_finite()
                && p.1.is_finite()
                && (!fig.log_x || p.0 > 0.0)
                && (!fig.log_y || p.1 > 0.0)
        })
        .collect()
}

/// Renders the figure as an SVG document.
pub(crate) fn render<S: Series>(fig: &Figure<'_, S>) -> Result<String, CliError> {
    let no_data = || figure(format!("figure `{}`: no finite data to plot", fig.title));
    let all = || fig.series.iter().flat_map(|s| s.points().iter());
    let xr = range(all().map(|p| p.0), fig.log_x).ok_or_else(no_data)?;
    let yr = range(all().map(|p| p.1), fig.log_y).ok_or_else(no_data)?;
    let (x, y) = (xr.0..xr.1, S::y_range(yr, fig.log_y));
    let y = y.0..y.1;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, S::SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(figure)?;
        let mut b = ChartBuilder::on(&root);
        b.caption(fig.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(90);
        match (fig.log_x, fig.log_y) {
            (true, true) => {
                let axes = b.build_cartesian_2d(x.log_scale(), y.log_scale());
                draw(fig, axes.map_err(figure)?)
            }
            (true, false) => draw(fig, b.build_cartesian_2d(x.log_scale(), y).map_err(figure)?),
            (false, true) => draw(fig, b.build_cartesian_2d(x, y.log_scale()).map_err(figure)?),
            (false, false) => draw(fig, b.build_cartesian_2d(x, y).map_err(figure)?),
        }?;
        root.present().map_err(figure)?;
    }
    Ok(svg)
}

/// The mesh, the figure's series and the legend (upper right) on a chart with its scales.
fn draw<'a, 'b: 'a, S: Series, X, Y>(
    fig: &Figure<'_, S>,
    mut chart: ChartContext<'a, SVGBackend<'b>, Cartesian2d<X, Y>>,
) -> Result<(), CliError>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(fig.x_label)
        .y_desc(fig.y_label)
        .x_labels(S::LABELS)
        .y_labels(S::LABELS)
        .y_label_formatter(&|v| format_tick(*v))
        .x_label_formatter(&|v| format_tick(*v))
        .draw()
        .map_err(figure)?;
    for layer in S::layers(fig) {
        let Layer {
            points,
            color,
            mark,
            legend,
        } = layer;
        let series = match mark {
            Mark::Line(width) => chart
                .draw_series(LineSeries::new(points, color.stroke_width(width)))
                .map_err(figure)?,
            Mark::Marker(shape) => chart
                .draw_series(points.into_iter().map(|p| marker(shape, p, color, false)))
                .map_err(figure)?,
        };
        if let Some(label) = legend {
            series.label(label).legend(move |(x, y)| match mark {
                Mark::Line(width) => {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(width))
                        .into_dyn()
                }
                Mark::Marker(shape) => marker(shape, (x + 10, y), color, true),
            });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(figure)?;
    Ok(())
}

/// Renders and writes atomically.
pub(crate) fn write<S: Series>(fig: &Figure<'_, S>, path: &Path) -> Result<(), CliError> {
    let svg = render(fig)?;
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
            log_y: false,
            series: vec![Curve {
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
        let fig = Figure {
            title: "map",
            x_label: "x",
            y_label: "y",
            log_x: true,
            log_y: true,
            series: vec![
                group("dots", Shape::Dot, vec![(1e-3, 1.0), (1e-2, 2.0)]),
                group("failed", Shape::Cross, vec![(1e-1, 3.0)]),
                group("best", Shape::Ring, vec![(1e-3, 1.0)]),
            ],
        };
        let svg = render(&fig).unwrap();
        for l in ["dots", "failed", "best", "<circle"] {
            assert!(svg.contains(l), "{l}");
        }
    }
}
