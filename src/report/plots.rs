//! The report's figures as inline SVG, drawn with plotters' SVG backend (no fonts needed: the
//! browser lays the text out). Every function returns one `<svg class="plot" …>` element or a
//! [`PlotError`]; non-finite values are skipped, never drawn.
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::ops::Range;

use super::html::{escape, series_color, series_marker, Marker, Rgb, GREY};

/// A figure that plotters failed to draw (the message of its drawing error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("plot {title:?} could not be drawn: {message}")]
pub struct PlotError {
    pub title: String,
    pub message: String,
}

const FONT: &str = "sans-serif";

/// A linear f64 axis whose ticks (and vertical grid lines) are exactly the given values,
/// labelled through the chart's label formatter.
struct TickAxis {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl TickAxis {
    fn new(range: Range<f64>, ticks: Vec<f64>) -> TickAxis {
        TickAxis {
            inner: range.into(),
            ticks,
        }
    }
}

impl Ranged for TickAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        // Light (minor) grid lines are asked with a weight that allows them: none here.
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.inner.range()
    }
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn err<E: std::fmt::Display>(title: &str) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError {
        title: title.to_string(),
        message: e.to_string(),
    }
}

/// Lowest and highest finite value of `xs`, widened by `pad` × span on both sides (by 0.5 when
/// all values are equal); `fallback` when there is no finite value.
fn padded_range(xs: impl Iterator<Item = f64>, pad: f64, fallback: (f64, f64)) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in xs.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if lo > hi {
        return fallback;
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - pad * span, hi + pad * span)
}

/// Range of a metric axis: the data range widened by 8 % of its span (at least 0.02; 0.05 for
/// constant data), clipped to [0, 1] when all values lie in [0, 1]; [0, 1] without data.
fn metric_range(xs: impl Iterator<Item = f64>) -> (f64, f64) {
    let xs: Vec<f64> = xs.filter(|x| x.is_finite()).collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &x in &xs {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        (0.08 * span).max(0.02)
    } else {
        0.05
    };
    let (lo, hi) = (lo - pad, hi + pad);
    if xs.iter().all(|x| (0.0..=1.0).contains(x)) {
        (lo.max(0.0), hi.min(1.0))
    } else {
        (lo, hi)
    }
}

/// Marks the finished plotters document as a report plot (class, role, accessible name) and
/// appends `extra` (already-escaped SVG) before its closing tag.
fn finish(svg: String, title: &str, extra: &str) -> String {
    let label = escape(title);
    // Inline SVG in HTML needs no namespace declaration; dropping it leaves the document
    // without a single URL.
    let svg = svg.replace(" xmlns=\"http://www.w3.org/2000/svg\"", "");
    let mut out = svg.replacen(
        "<svg ",
        &format!("<svg class=\"plot\" role=\"img\" aria-label=\"{label}\" "),
        1,
    );
    if !extra.is_empty() {
        if let Some(pos) = out.rfind("</svg>") {
            out.insert_str(pos, extra);
        }
    }
    out
}

/// Precision–recall curves of the baseline and the learned space on one plot (PAPER.md §6; the
/// paper's Figs. 6–7). Points are (recall, precision), drawn in the given order.
pub fn pr_plot(baseline: &[(f64, f64)], learned: &[(f64, f64)]) -> Result<String, PlotError> {
    let title = "Precision–recall";
    let e = err(title);
    let clean = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
        v.iter()
            .copied()
            .filter(|(r, p)| r.is_finite() && p.is_finite())
            .collect()
    };
    let (base, learn) = (clean(baseline), clean(learned));
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (640, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 20))
            .margin(14)
            .x_label_area_size(48)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, 0f64..1.02f64)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("Recall")
            .y_desc("Precision")
            .axis_desc_style((FONT, 15))
            .label_style((FONT, 12))
            .max_light_lines(1)
            .light_line_style(RGBColor(242, 242, 242))
            .draw()
            .map_err(&e)?;
        let series = [
            (
                "baseline (no learning, all shapes)",
                RGBColor(90, 90, 90),
                &base,
            ),
            (
                "learned (LMNN, test shapes, mean over splits)",
                RGBColor(200, 40, 40),
                &learn,
            ),
        ];
        for (label, color, pts) in series {
            let style = color.stroke_width(2);
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .map_err(&e)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
                });
            if pts.len() <= 60 {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(&e)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(&e)?;
        root.present().map_err(&e)?;
    }
    Ok(finish(buf, title, ""))
}

/// One point of a shape-space scatter plot.
pub struct ScatterPoint<'a> {
    pub xy: [f64; 2],
    /// Class index; `None` (or out of range) draws grey.
    pub class: Option<usize>,
    /// Hover text (shape and class name), escaped here.
    pub tip: &'a str,
    /// Shape index whose thumbnail symbol (`#th-I`, [`super::gallery::sprite`]) pops up on
    /// hover.
    pub thumb: Option<usize>,
}

/// A 2-D scatter plot of shapes coloured by class (the paper's Fig. 5), with equal scales on
/// both axes so that the projected geometry is not distorted, and a hover title per point.
/// `classes` is the number of classes (for the colour spacing).
pub fn scatter_plot(
    title: &str,
    points: &[ScatterPoint<'_>],
    classes: usize,
) -> Result<String, PlotError> {
    let e = err(title);
    let finite: Vec<&ScatterPoint<'_>> = points
        .iter()
        .filter(|p| p.xy[0].is_finite() && p.xy[1].is_finite())
        .collect();
    let (x0, x1) = padded_range(finite.iter().map(|p| p.xy[0]), 0.06, (-1.0, 1.0));
    let (y0, y1) = padded_range(finite.iter().map(|p| p.xy[1]), 0.06, (-1.0, 1.0));
    // Same half-span on both axes (the plotting area is close to square).
    let half = ((x1 - x0).max(y1 - y0)) / 2.0;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (xr, yr) = ((cx - half)..(cx + half), (cy - half)..(cy + half));
    let mut tips = String::new();
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (560, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 18))
            .margin(14)
            .x_label_area_size(48)
            .y_label_area_size(66)
            .build_cartesian_2d(xr, yr)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("principal component 1")
            .y_desc("principal component 2")
            .axis_desc_style((FONT, 14))
            .label_style((FONT, 11))
            .max_light_lines(1)
            .light_line_style(RGBColor(242, 242, 242))
            .draw()
            .map_err(&e)?;
        for p in &finite {
            let (color, marker) = match p.class.filter(|&c| c < classes) {
                Some(c) => (rgb(series_color(c, classes)), series_marker(c)),
                None => (rgb(GREY), Marker::Circle),
            };
            let at = (p.xy[0], p.xy[1]);
            let style = color.mix(0.9).filled();
            match marker {
                Marker::Circle => chart.draw_series(std::iter::once(Circle::new(at, 4, style))),
                Marker::Triangle => {
                    chart.draw_series(std::iter::once(TriangleMarker::new(at, 5, style)))
                }
                Marker::Square => chart.draw_series(std::iter::once(
                    EmptyElement::at(at) + Rectangle::new([(-4, -4), (4, 4)], style),
                )),
            }
            .map_err(&e)?;
            let (px, py) = chart.backend_coord(&at);
            let circle = format!(
                "<circle cx=\"{px}\" cy=\"{py}\" r=\"6\" fill=\"#000\" fill-opacity=\"0\"><title>{}</title></circle>",
                escape(p.tip)
            );
            match p.thumb {
                Some(i) => {
                    let _ = writeln!(
                        tips,
                        "<g class=\"pt\">{circle}{}</g>",
                        hover_picture(i, px, py)
                    );
                }
                None => {
                    let _ = writeln!(tips, "{circle}");
                }
            }
        }
        if finite.is_empty() {
            root.draw(&Text::new(
                "no finite points to draw",
                (200, 260),
                (FONT, 16),
            ))
            .map_err(&e)?;
        }
        root.present().map_err(&e)?;
    }
    let extra = if tips.is_empty() {
        String::new()
    } else {
        format!("<g class=\"tips\">\n{tips}</g>\n")
    };
    Ok(finish(buf, title, &extra))
}

/// The picture shown while the pointer is on a point at (px, py): shape `i`'s thumbnail
/// symbol on a white card, right of the point (left of it near the right edge), kept inside
/// the 560 × 540 plot.
fn hover_picture(i: usize, px: i32, py: i32) -> String {
    let side = super::gallery::THUMB_PX as i32;
    let x = if px + 10 + side <= 560 {
        px + 10
    } else {
        px - 10 - side
    };
    let y = (py - side / 2).clamp(0, 540 - side);
    format!(
        "<g class=\"pop\"><rect x=\"{x}\" y=\"{y}\" width=\"{side}\" height=\"{side}\" fill=\"#fff\" stroke=\"#888\"/><use href=\"#{}\" x=\"{x}\" y=\"{y}\" width=\"{side}\" height=\"{side}\"/></g>",
        super::gallery::symbol_id(i)
    )
}

/// One curve of a metric-versus-parameter plot: (x, mean, std) points, sorted by x here.
pub struct Curve {
    pub color: Rgb,
    pub points: Vec<(f64, f64, f64)>,
    /// Baseline values (x, value), drawn dashed in the curve's colour; may be empty.
    pub baseline: Vec<(f64, f64)>,
}

/// A metric against a swept parameter: each curve as a line with markers and ± std error bars,
/// its baseline dashed. `ticks` are the swept values (axis position, label); the x axis shows
/// exactly those ticks. `x_desc` names the axis (e.g. the key, or "log10(key)").
pub fn metric_plot(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    ticks: &[(f64, String)],
    curves: &[Curve],
) -> Result<String, PlotError> {
    let e = err(title);
    let xs = ticks.iter().map(|t| t.0);
    let (x0, x1) = padded_range(xs, 0.06, (0.0, 1.0));
    let ys = curves.iter().flat_map(|c| {
        let pts = c.points.iter().flat_map(|&(_, m, s)| {
            let s = if s.is_finite() { s } else { 0.0 };
            [m - s, m + s]
        });
        pts.chain(c.baseline.iter().map(|b| b.1))
            .collect::<Vec<_>>()
    });
    let (y0, y1) = metric_range(ys);
    let tick_pos: Vec<f64> = ticks
        .iter()
        .map(|t| t.0)
        .filter(|x| x.is_finite())
        .collect();
    let formatter = |v: &f64| -> String {
        ticks
            .iter()
            .filter(|t| t.0.is_finite())
            .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
            .map(|t| t.1.clone())
            .unwrap_or_default()
    };
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (440, 330)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 16))
            .margin(10)
            .x_label_area_size(42)
            .y_label_area_size(58)
            .build_cartesian_2d(TickAxis::new(x0..x1, tick_pos), y0..y1)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_label_formatter(&formatter)
            .y_labels(6)
            .axis_desc_style((FONT, 13))
            .label_style((FONT, 11))
            .max_light_lines(1)
            .light_line_style(RGBColor(242, 242, 242))
            .draw()
            .map_err(&e)?;
        for c in curves {
            let color = rgb(c.color);
            let mut pts: Vec<(f64, f64, f64)> = c
                .points
                .iter()
                .copied()
                .filter(|(x, m, _)| x.is_finite() && m.is_finite())
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut base: Vec<(f64, f64)> = c
                .baseline
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            base.sort_by(|a, b| a.0.total_cmp(&b.0));
            if base.len() > 1 {
                chart
                    .draw_series(DashedLineSeries::new(
                        base.iter().copied(),
                        6,
                        4,
                        color.mix(0.7).stroke_width(1),
                    ))
                    .map_err(&e)?;
            }
            chart
                .draw_series(base.iter().map(|&b| {
                    EmptyElement::at(b) + Cross::new((0, 0), 3, color.mix(0.7).stroke_width(1))
                }))
                .map_err(&e)?;
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(&e)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|p| Circle::new((p.0, p.1), 3, color.filled())),
                )
                .map_err(&e)?;
            for &(x, m, s) in pts.iter().filter(|p| p.2.is_finite() && p.2 > 0.0) {
                let style = color.stroke_width(1);
                chart
                    .draw_series([PathElement::new(vec![(x, m - s), (x, m + s)], style)])
                    .map_err(&e)?;
                chart
                    .draw_series([(x, m - s), (x, m + s)].map(|at| {
                        EmptyElement::at(at) + PathElement::new(vec![(-4, 0), (4, 0)], style)
                    }))
                    .map_err(&e)?;
            }
        }
        root.present().map_err(&e)?;
    }
    Ok(finish(buf, title, ""))
}

/// One bar series of a grouped bar chart: one (mean, std) per group.
pub struct Bars {
    pub color: Rgb,
    pub values: Vec<(f64, f64)>,
}

/// A grouped bar chart: groups on the x axis (named by `groups`), one bar per series in each,
/// with ± std whiskers.
pub fn bar_plot(
    title: &str,
    y_desc: &str,
    groups: &[String],
    series: &[Bars],
) -> Result<String, PlotError> {
    let e = err(title);
    let ng = groups.len().max(1);
    let ys = series.iter().flat_map(|b| {
        b.values
            .iter()
            .flat_map(|&(m, s)| {
                let s = if s.is_finite() { s } else { 0.0 };
                [m - s, m + s]
            })
            .collect::<Vec<_>>()
    });
    let (_, y1) = metric_range(ys.chain([0.0]));
    let centres: Vec<f64> = (0..groups.len()).map(|g| g as f64 + 1.0).collect();
    let formatter = |v: &f64| -> String {
        let g = (v.round() as i64 - 1).clamp(0, ng as i64 - 1) as usize;
        groups.get(g).cloned().unwrap_or_default()
    };
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (640, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(58)
            .build_cartesian_2d(TickAxis::new(0.5..ng as f64 + 0.5, centres), 0f64..y1)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("metric")
            .y_desc(y_desc)
            .x_label_formatter(&formatter)
            .axis_desc_style((FONT, 13))
            .label_style((FONT, 12))
            .max_light_lines(1)
            .light_line_style(RGBColor(242, 242, 242))
            .draw()
            .map_err(&e)?;
        let nb = series.len().max(1) as f64;
        let width = 0.8 / nb;
        for (b, s) in series.iter().enumerate() {
            let color = rgb(s.color);
            for (g, &(m, sd)) in s.values.iter().enumerate().take(groups.len()) {
                if !m.is_finite() {
                    continue;
                }
                let left = g as f64 + 1.0 - 0.4 + b as f64 * width;
                let mid = left + width / 2.0;
                chart
                    .draw_series([Rectangle::new(
                        [(left, 0.0), (left + width * 0.92, m)],
                        color.filled(),
                    )])
                    .map_err(&e)?;
                if sd.is_finite() && sd > 0.0 {
                    let style = BLACK.stroke_width(1);
                    chart
                        .draw_series([PathElement::new(vec![(mid, m - sd), (mid, m + sd)], style)])
                        .map_err(&e)?;
                    chart
                        .draw_series([(mid, m - sd), (mid, m + sd)].map(|at| {
                            EmptyElement::at(at) + PathElement::new(vec![(-3, 0), (3, 0)], style)
                        }))
                        .map_err(&e)?;
                }
            }
        }
        root.present().map_err(&e)?;
    }
    Ok(finish(buf, title, ""))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_pad_and_fall_back() {
        assert_eq!(
            padded_range([1.0, 3.0].into_iter(), 0.5, (0.0, 1.0)),
            (0.0, 4.0)
        );
        assert_eq!(
            padded_range([2.0, 2.0].into_iter(), 0.5, (0.0, 1.0)),
            (1.5, 2.5)
        );
        assert_eq!(
            padded_range([f64::NAN].into_iter(), 0.5, (-1.0, 1.0)),
            (-1.0, 1.0)
        );
        let (lo, hi) = metric_range([0.9, 1.0].into_iter());
        assert!((lo - 0.88).abs() < 1e-12 && hi == 1.0);
        assert_eq!(metric_range([0.0, 0.0].into_iter()), (0.0, 0.05));
        assert_eq!(metric_range(std::iter::empty()), (0.0, 1.0));
        assert_eq!(metric_range([1.0, 1.0].into_iter()), (0.95, 1.0));
    }

    #[test]
    fn finish_marks_the_svg_and_appends_before_the_end() {
        let s = finish("<svg width=\"1\">\n</svg>\n".to_string(), "a<b", "<g/>");
        assert_eq!(
            s,
            "<svg class=\"plot\" role=\"img\" aria-label=\"a&lt;b\" width=\"1\">\n<g/></svg>\n"
        );
    }
}
