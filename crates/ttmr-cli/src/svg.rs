//! A small SVG chart writer: stacked panels with axes, ticks, grid, polylines, outlines and a
//! legend. Hand-written so that it needs no font library: labels are `<text>` elements that the
//! viewer renders.

use std::fmt::Write as _;

/// Figure width, px.
const WIDTH: f64 = 820.0;
/// Left margin (y tick labels and y label), px.
const LEFT: f64 = 84.0;
/// Right margin, px.
const RIGHT: f64 = 24.0;
/// Space above the first panel (title), px.
const TOP: f64 = 60.0;
/// Space between stacked panels (tick labels), px.
const GAP: f64 = 56.0;
/// Space below the last panel (tick labels and x label), px.
const BOTTOM: f64 = 56.0;
/// Points closer than this to the last drawn point of a polyline are dropped, px.
const MIN_SEGMENT: f64 = 0.3;

/// A polyline of data points; NaN points break it.
pub struct Line {
    /// Legend entry (none: not in the legend).
    pub label: Option<String>,
    /// (x, y) in data units.
    pub points: Vec<(f64, f64)>,
    /// SVG colour.
    pub color: &'static str,
    /// Dashed stroke.
    pub dashed: bool,
    /// Stroke width, px.
    pub width: f64,
}

/// A closed outline (filled lightly) or an open polyline in data units, not in the legend.
pub struct Shape {
    /// Vertices in data units.
    pub points: Vec<(f64, f64)>,
    /// SVG colour.
    pub color: &'static str,
    /// Closed and filled (an outline) or open (a bar).
    pub closed: bool,
}

/// One plot area with its own y axis.
#[derive(Default)]
pub struct Panel {
    /// Label of the y axis, with unit.
    pub y_label: String,
    /// Data lines.
    pub lines: Vec<Line>,
    /// Outlines drawn under the lines.
    pub shapes: Vec<Shape>,
    /// Vertical markers (x, label), e.g. events.
    pub markers: Vec<(f64, String)>,
    /// Same scale on both axes, ranges padded on both (a map); otherwise x is exact (time).
    pub equal_aspect: bool,
    /// Text in the top-left corner.
    pub note: Option<String>,
    /// Height of the plot area, px.
    pub height: f64,
}

/// A titled figure of panels stacked vertically, sharing the x axis.
pub struct Figure {
    /// Title above the first panel.
    pub title: String,
    /// Label of the x axis, with unit.
    pub x_label: String,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

/// An axis range with its ticks.
#[derive(Clone, Copy)]
struct Range {
    lo: f64,
    hi: f64,
}

impl Range {
    fn of(values: impl Iterator<Item = f64>) -> Option<Range> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        (lo <= hi).then_some(Range { lo, hi })
    }

    fn union(a: Option<Range>, b: Option<Range>) -> Option<Range> {
        match (a, b) {
            (Some(a), Some(b)) => Some(Range {
                lo: a.lo.min(b.lo),
                hi: a.hi.max(b.hi),
            }),
            (a, b) => a.or(b),
        }
    }

    fn span(self) -> f64 {
        self.hi - self.lo
    }

    /// Widened by `fraction` of the span on each side; a single value gets a visible span.
    fn padded(self, fraction: f64) -> Range {
        let span = self.span();
        let pad = if span > 0.0 {
            span * fraction
        } else if self.lo != 0.0 {
            self.lo.abs() * 0.1
        } else {
            1.0
        };
        Range {
            lo: self.lo - pad,
            hi: self.hi + pad,
        }
    }

    /// Grown around its centre to `span`.
    fn with_span(self, span: f64) -> Range {
        let centre = (self.lo + self.hi) / 2.0;
        Range {
            lo: centre - span / 2.0,
            hi: centre + span / 2.0,
        }
    }

    /// Tick positions at a 1–2–5 step giving about `target` ticks.
    fn ticks(self, target: f64) -> (Vec<f64>, f64) {
        let step = nice_step(self.span() / target.max(1.0));
        let first = (self.lo / step).ceil() as i64;
        let last = (self.hi / step).floor() as i64;
        let ticks = (first..=last.min(first + 100))
            .map(|k| k as f64 * step)
            .collect();
        (ticks, step)
    }
}

/// The 1, 2 or 5 × 10^k at or above `raw`.
pub fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let normalized = raw / magnitude;
    let nice = if normalized <= 1.0 {
        1.0
    } else if normalized <= 2.0 {
        2.0
    } else if normalized <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// A tick label with as many decimals as the step needs.
fn tick_label(value: f64, step: f64) -> String {
    let value = if value.abs() < step * 1e-6 {
        0.0
    } else {
        value
    };
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{value:.decimals$}")
}

/// The power of ten factored out of an axis whose ticks would need long labels (0: none).
fn axis_exponent(range: Range, step: f64) -> i32 {
    if (1e-3..1e5).contains(&step) {
        return 0;
    }
    let largest = range.lo.abs().max(range.hi.abs()).max(step);
    largest.log10().floor() as i32
}

/// `×10⁻⁴`-style suffix of an axis label.
fn exponent_suffix(exponent: i32) -> String {
    if exponent == 0 {
        return String::new();
    }
    let digits: String = exponent
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d as usize - '0' as usize],
        })
        .collect();
    format!(" ×10{digits}")
}

/// Escapes text for an SVG element.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Where a panel's plot area sits in the figure, px.
#[derive(Clone, Copy)]
struct Area {
    index: usize,
    top: f64,
    width: f64,
    height: f64,
}

/// Maps data to pixels inside one panel.
struct Frame {
    left: f64,
    top: f64,
    width: f64,
    height: f64,
    x: Range,
    y: Range,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.lo) / self.x.span() * self.width
    }

    fn py(&self, y: f64) -> f64 {
        self.top + self.height - (y - self.y.lo) / self.y.span() * self.height
    }
}

fn svg_open(out: &mut String, height: f64) {
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{WIDTH}\" height=\"{height}\" \
         viewBox=\"0 0 {WIDTH} {height}\" font-family=\"sans-serif\" font-size=\"12\">"
    );
    let _ = writeln!(
        out,
        "<rect width=\"{WIDTH}\" height=\"{height}\" fill=\"white\"/>"
    );
}

fn title(out: &mut String, text: &str) {
    let _ = writeln!(
        out,
        "<text x=\"{}\" y=\"26\" text-anchor=\"middle\" font-size=\"16\">{}</text>",
        WIDTH / 2.0,
        escape(text)
    );
}

/// A figure that only says why there is nothing to plot.
pub fn message_figure(title_text: &str, message: &str) -> String {
    let height = 240.0;
    let mut out = String::new();
    svg_open(&mut out, height);
    title(&mut out, title_text);
    let _ = writeln!(
        out,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"14\" fill=\"#555\">{}</text>",
        WIDTH / 2.0,
        height / 2.0 + 10.0,
        escape(message)
    );
    out.push_str("</svg>\n");
    out
}

impl Figure {
    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let plot_width = WIDTH - LEFT - RIGHT;
        let heights: Vec<f64> = self
            .panels
            .iter()
            .map(|p| p.plot_height(plot_width))
            .collect();
        let total_height = TOP
            + heights.iter().sum::<f64>()
            + GAP * (self.panels.len().saturating_sub(1)) as f64
            + BOTTOM;
        let mut out = String::new();
        svg_open(&mut out, total_height);
        title(&mut out, &self.title);

        // The panels share the x range.
        let shared_x = self
            .panels
            .iter()
            .map(|p| p.x_range())
            .fold(None, Range::union);
        let mut top = TOP;
        for (index, (panel, &height)) in self.panels.iter().zip(&heights).enumerate() {
            let last = index + 1 == self.panels.len();
            let area = Area {
                index,
                top,
                width: plot_width,
                height,
            };
            panel.render(&mut out, &area, shared_x, last.then_some(&*self.x_label));
            top += height + GAP;
        }
        out.push_str("</svg>\n");
        out
    }
}

impl Panel {
    fn points(&self) -> impl Iterator<Item = &(f64, f64)> {
        self.lines
            .iter()
            .flat_map(|l| l.points.iter())
            .chain(self.shapes.iter().flat_map(|s| s.points.iter()))
    }

    fn x_range(&self) -> Option<Range> {
        Range::of(self.points().map(|p| p.0))
    }

    fn y_range(&self) -> Option<Range> {
        Range::of(self.points().map(|p| p.1))
    }

    /// Height of the plot area: `height`, or less for a map wider than tall (equal scale).
    fn plot_height(&self, width: f64) -> f64 {
        match (self.equal_aspect, self.x_range(), self.y_range()) {
            (true, Some(x), Some(y)) => {
                let (x, y) = (x.padded(0.05), y.padded(0.05));
                (width * y.span() / x.span()).clamp(0.45 * self.height, self.height)
            }
            _ => self.height,
        }
    }

    fn render(
        &self,
        out: &mut String,
        area: &Area,
        shared_x: Option<Range>,
        x_label: Option<&str>,
    ) {
        let Area {
            index,
            top,
            width,
            height,
        } = *area;
        let (mut x, mut y) = match (shared_x, self.y_range()) {
            (Some(x), Some(y)) => (x, y),
            _ => {
                axes_box(out, LEFT, top, width, height);
                let _ = writeln!(
                    out,
                    "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"#555\">no data</text>",
                    LEFT + width / 2.0,
                    top + height / 2.0
                );
                y_label(out, &self.y_label, top, height);
                return;
            }
        };
        if self.equal_aspect {
            x = x.padded(0.05);
            y = y.padded(0.05);
            let scale = (width / x.span()).min(height / y.span());
            x = x.with_span(width / scale);
            y = y.with_span(height / scale);
        } else {
            if x.span() <= 0.0 {
                x = x.padded(0.05);
            }
            y = y.padded(0.06);
        }
        let frame = Frame {
            left: LEFT,
            top,
            width,
            height,
            x,
            y,
        };

        // Grid and tick labels.
        let (x_ticks, x_step) = x.ticks(width / 90.0);
        let (y_ticks, y_step) = y.ticks(height / 50.0);
        let (x_exponent, y_exponent) = (axis_exponent(x, x_step), axis_exponent(y, y_step));
        let (x_unit, y_unit) = (10f64.powi(x_exponent), 10f64.powi(y_exponent));
        out.push_str("<g stroke=\"#e4e4e4\" stroke-width=\"1\">\n");
        for &t in &x_ticks {
            let px = frame.px(t);
            let _ = writeln!(
                out,
                "<line x1=\"{px:.2}\" y1=\"{top:.2}\" x2=\"{px:.2}\" y2=\"{:.2}\"/>",
                top + height
            );
        }
        for &t in &y_ticks {
            let py = frame.py(t);
            let _ = writeln!(
                out,
                "<line x1=\"{LEFT:.2}\" y1=\"{py:.2}\" x2=\"{:.2}\" y2=\"{py:.2}\"/>",
                LEFT + width
            );
        }
        out.push_str("</g>\n");
        axes_box(out, LEFT, top, width, height);
        out.push_str("<g fill=\"#333\">\n");
        for &t in &x_ticks {
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>",
                frame.px(t),
                top + height + 16.0,
                tick_label(t / x_unit, x_step / x_unit)
            );
        }
        for &t in &y_ticks {
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"end\">{}</text>",
                LEFT - 6.0,
                frame.py(t) + 4.0,
                tick_label(t / y_unit, y_step / y_unit)
            );
        }
        out.push_str("</g>\n");
        let y_text = format!("{}{}", self.y_label, exponent_suffix(y_exponent));
        y_label(out, &y_text, top, height);
        if let Some(label) = x_label {
            let label = format!("{label}{}", exponent_suffix(x_exponent));
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>",
                LEFT + width / 2.0,
                top + height + 38.0,
                escape(&label)
            );
        }

        // Data, clipped to the plot area.
        let _ = writeln!(
            out,
            "<clipPath id=\"plot-{index}\"><rect x=\"{LEFT}\" y=\"{top}\" width=\"{width}\" \
             height=\"{height}\"/></clipPath>\n<g clip-path=\"url(#plot-{index})\">"
        );
        for shape in &self.shapes {
            let points = pixel_points(&frame, &shape.points, 0.0).join(" ");
            if shape.closed {
                let _ = writeln!(
                    out,
                    "<polygon points=\"{points}\" fill=\"{c}\" fill-opacity=\"0.12\" stroke=\"{c}\" \
                     stroke-width=\"1\"/>",
                    c = shape.color
                );
            } else {
                let _ = writeln!(
                    out,
                    "<polyline points=\"{points}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1\"/>",
                    shape.color
                );
            }
        }
        for line in &self.lines {
            let dash = if line.dashed {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            };
            for run in line.points.split(|p| !(p.0.is_finite() && p.1.is_finite())) {
                if run.is_empty() {
                    continue;
                }
                let _ = writeln!(
                    out,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" \
                     stroke-linejoin=\"round\"{dash}/>",
                    pixel_points(&frame, run, MIN_SEGMENT).join(" "),
                    line.color,
                    line.width
                );
            }
        }
        for (at, label) in &self.markers {
            let px = frame.px(*at);
            let _ = writeln!(
                out,
                "<line x1=\"{px:.2}\" y1=\"{top:.2}\" x2=\"{px:.2}\" y2=\"{:.2}\" stroke=\"#c00\" \
                 stroke-dasharray=\"3 3\"/>\n<text x=\"{:.2}\" y=\"{:.2}\" fill=\"#c00\" \
                 text-anchor=\"end\">{}</text>",
                top + height,
                px - 4.0,
                top + 14.0,
                escape(label)
            );
        }
        out.push_str("</g>\n");
        if let Some(note) = &self.note {
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" fill=\"#555\">{}</text>",
                LEFT + 8.0,
                top + 16.0,
                escape(note)
            );
        }
        self.legend(out, top, width);
    }

    /// The legend: one row above the plot area, right-aligned, so it never hides data.
    fn legend(&self, out: &mut String, top: f64, width: f64) {
        let entries: Vec<(&str, &Line)> = self
            .lines
            .iter()
            .filter_map(|l| l.label.as_deref().map(|label| (label, l)))
            .collect();
        let entry_width = |label: &str| 34.0 + 6.5 * label.chars().count() as f64;
        let mut x = LEFT + width - entries.iter().map(|(l, _)| entry_width(l)).sum::<f64>();
        let y = top - 8.0;
        for (label, line) in entries {
            let dash = if line.dashed {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            };
            let _ = writeln!(
                out,
                "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"{}\" \
                 stroke-width=\"2\"{dash}/>\n<text x=\"{:.2}\" y=\"{y:.2}\">{}</text>",
                x,
                y - 4.0,
                x + 22.0,
                y - 4.0,
                line.color,
                x + 27.0,
                escape(label)
            );
            x += entry_width(label);
        }
    }
}

fn axes_box(out: &mut String, left: f64, top: f64, width: f64, height: f64) {
    let _ = writeln!(
        out,
        "<rect x=\"{left:.2}\" y=\"{top:.2}\" width=\"{width:.2}\" height=\"{height:.2}\" \
         fill=\"none\" stroke=\"#333\"/>"
    );
}

fn y_label(out: &mut String, text: &str, top: f64, height: f64) {
    let (x, y) = (20.0, top + height / 2.0);
    let _ = writeln!(
        out,
        "<text x=\"{x}\" y=\"{y:.2}\" text-anchor=\"middle\" transform=\"rotate(-90 {x} {y:.2})\">{}</text>",
        escape(text)
    );
}

/// Pixel coordinates `x,y` of data points, dropping those within `min_step` px of the last kept
/// one (the final point is always kept).
fn pixel_points(frame: &Frame, points: &[(f64, f64)], min_step: f64) -> Vec<String> {
    let mut kept: Vec<(f64, f64)> = Vec::with_capacity(points.len().min(4096));
    for (i, &(x, y)) in points.iter().enumerate() {
        let p = (frame.px(x), frame.py(y));
        let is_last = i + 1 == points.len();
        match kept.last() {
            Some(q) if !is_last && (p.0 - q.0).hypot(p.1 - q.1) < min_step => {}
            _ => kept.push(p),
        }
    }
    kept.iter().map(|(x, y)| format!("{x:.2},{y:.2}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_one_two_five() {
        assert_eq!(nice_step(0.7), 1.0);
        assert_eq!(nice_step(1.3), 2.0);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(7.0), 10.0);
        assert!((nice_step(0.013) - 0.02).abs() < 1e-15);
    }

    #[test]
    fn tick_labels_have_the_decimals_of_the_step() {
        assert_eq!(tick_label(20.0, 10.0), "20");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(-1e-17, 0.1), "0.0");
        let tiny = Range {
            lo: 0.0,
            hi: 1.8e-4,
        };
        assert_eq!(axis_exponent(tiny, 5e-5), -4);
        assert_eq!(exponent_suffix(-4), " ×10⁻⁴");
        assert_eq!(axis_exponent(tiny, 0.5), 0);
    }

    #[test]
    fn empty_panel_says_no_data() {
        let figure = Figure {
            title: "t <&>".into(),
            x_label: "t [s]".into(),
            panels: vec![Panel {
                y_label: "y".into(),
                height: 200.0,
                ..Default::default()
            }],
        };
        let svg = figure.to_svg();
        assert!(svg.contains("no data") && svg.contains("t &lt;&amp;&gt;"));
    }
}
