//! A small SVG chart writer: stacked panels with axes, ticks, grid, polylines, outlines and a
//! legend. Hand-written so that it needs no font library: labels are `<text>` elements that the
//! viewer renders.

use std::fmt::Write as _;

/// Points closer than this to the last drawn point of a polyline are dropped, px.
const MIN_SEGMENT: f64 = 0.3;
/// Millimetres per metre, for the physical width of a print figure.
const MM_PER_M: f64 = 1000.0;
/// Points (1/72 in) per metre.
const PT_PER_M: f64 = 72.0 / 0.0254;

/// Sizes of a figure, in its own units (px on screen, pt in print).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Figure width.
    pub width: f64,
    /// The physical width, m, when the figure is for print (None: `width` px on screen).
    pub print_width_m: Option<f64>,
    /// Text size.
    pub font: f64,
    /// Title text size.
    pub title_font: f64,
    /// Size of texts at data points (never below 8 pt in print).
    pub label_font: f64,
    /// Left margin (y tick labels and y label).
    pub left: f64,
    /// Right margin.
    pub right: f64,
    /// Space above the first panel with a title.
    pub top: f64,
    /// Space above the first panel without a title (its legend).
    pub top_untitled: f64,
    /// Space between stacked panels (tick labels and the next legend).
    pub gap: f64,
    /// Space below the last panel (tick labels and x label).
    pub bottom: f64,
    /// Baseline of the title.
    pub title_baseline: f64,
    /// Baseline of x tick labels below the plot area.
    pub x_tick_below: f64,
    /// Baseline of the x label below the plot area.
    pub x_label_below: f64,
    /// Gap between the plot area and the y tick labels.
    pub y_tick_gap: f64,
    /// Downward shift of a y tick label from its tick (about a third of the text size).
    pub y_tick_drop: f64,
    /// x of the (rotated) y label's centre.
    pub y_label_x: f64,
    /// Ticks at least this far apart along x.
    pub x_tick_spacing: f64,
    /// Ticks at least this far apart along y.
    pub y_tick_spacing: f64,
    /// Legend entry: line sample and padding.
    pub legend_pad: f64,
    /// Panel heights are scaled by this (they are given for the screen style).
    pub height_scale: f64,
    /// Stroke widths are scaled by this.
    pub stroke: f64,
}

impl Style {
    /// The screen figure: 820 px wide, 12 px text.
    pub const SCREEN: Style = Style {
        width: 820.0,
        print_width_m: None,
        font: 12.0,
        title_font: 16.0,
        label_font: 11.0,
        left: 84.0,
        right: 24.0,
        top: 60.0,
        top_untitled: 34.0,
        gap: 56.0,
        bottom: 56.0,
        title_baseline: 26.0,
        x_tick_below: 16.0,
        x_label_below: 38.0,
        y_tick_gap: 6.0,
        y_tick_drop: 4.0,
        y_label_x: 20.0,
        x_tick_spacing: 90.0,
        y_tick_spacing: 50.0,
        legend_pad: 34.0,
        height_scale: 1.0,
        stroke: 1.0,
    };

    /// A figure for print, `width_m` wide (0.0889 m = 3.5 in, one IEEE column), laid out in pt
    /// with 8 pt text at that width.
    pub fn print(width_m: f64) -> Style {
        let width = width_m * PT_PER_M;
        let font = 8.0;
        Style {
            width,
            print_width_m: Some(width_m),
            font,
            title_font: 9.0,
            label_font: font,
            left: 5.0 * font,
            right: 1.2 * font,
            top: 3.9 * font,
            top_untitled: 2.2 * font,
            gap: 3.6 * font,
            bottom: 3.4 * font,
            title_baseline: 1.4 * font,
            x_tick_below: 1.25 * font,
            x_label_below: 2.8 * font,
            y_tick_gap: 0.4 * font,
            y_tick_drop: 0.33 * font,
            y_label_x: 1.0 * font,
            x_tick_spacing: 6.5 * font,
            y_tick_spacing: 3.6 * font,
            legend_pad: 2.6 * font,
            height_scale: 1.25 * width / Style::SCREEN.width,
            stroke: 0.6,
        }
    }
}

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
    /// Stroke width (1 on screen).
    pub width: f64,
}

/// A filled marker at a data point (start and end of a path), not in the legend.
pub struct Dot {
    /// Where, in data units.
    pub at: (f64, f64),
    /// Its shape.
    pub kind: DotKind,
    /// SVG colour.
    pub color: &'static str,
}

/// The shape of a [`Dot`].
#[derive(Clone, Copy)]
pub enum DotKind {
    /// A disc (a start).
    Circle,
    /// A square (an end).
    Square,
}

/// A text at a data point, on a white halo: beside the box of the thing it names, on the side
/// where it covers the least of the drawing ([`Placer`]).
pub struct Label {
    /// Where, in data units.
    pub at: (f64, f64),
    /// The text.
    pub text: String,
    /// The box (x_min, y_min, x_max, y_max) in data units of what the label names (a vehicle
    /// outline), which the text stays clear of; None: the point `at`.
    pub around: Option<[f64; 4]>,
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
    /// Markers at data points, drawn over the lines.
    pub dots: Vec<Dot>,
    /// Texts at data points, drawn over everything.
    pub labels: Vec<Label>,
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
    /// At least three ticks where a 1–2–5 step one or two sizes finer gives them (a short panel
    /// would otherwise have a single labelled tick).
    fn ticks(self, target: f64) -> (Vec<f64>, f64) {
        let mut step = nice_step(self.span() / target.max(1.0));
        let mut ticks = self.ticks_at(step);
        for _ in 0..2 {
            if ticks.len() >= 3 {
                break;
            }
            step = finer_step(step);
            ticks = self.ticks_at(step);
        }
        (ticks, step)
    }

    /// The multiples of `step` in the range (at most 101).
    fn ticks_at(self, step: f64) -> Vec<f64> {
        let first = (self.lo / step).ceil() as i64;
        let last = (self.hi / step).floor() as i64;
        (first..=last.min(first + 100))
            .map(|k| k as f64 * step)
            .collect()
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

/// The 1–2–5 step below `step` (itself 1, 2 or 5 × 10^k): 5 → 2, 2 → 1, 1 → 0.5.
fn finer_step(step: f64) -> f64 {
    let magnitude = 10f64.powf(step.log10().floor());
    let leading = (step / magnitude).round();
    if leading >= 5.0 {
        2.0 * magnitude
    } else if leading >= 2.0 {
        magnitude
    } else {
        0.5 * magnitude
    }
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

fn svg_open(out: &mut String, style: &Style, height: f64) {
    let (width, font) = (style.width, style.font);
    let size = match style.print_width_m {
        // Physical size for print: the viewBox is in pt, so font-size 8 is 8 pt.
        Some(width_m) => format!(
            "width=\"{:.2}mm\" height=\"{:.2}mm\"",
            width_m * MM_PER_M,
            height / width * width_m * MM_PER_M
        ),
        None => format!("width=\"{width}\" height=\"{height}\""),
    };
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" {size} \
         viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\" font-size=\"{font}\">"
    );
    let _ = writeln!(
        out,
        "<rect width=\"{width}\" height=\"{height}\" fill=\"white\"/>"
    );
}

fn title(out: &mut String, style: &Style, text: &str) {
    let _ = writeln!(
        out,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{}\">{}</text>",
        style.width / 2.0,
        style.title_baseline,
        style.title_font,
        escape(text)
    );
}

/// A figure that only says why there is nothing to plot, in `style` (no title when
/// `title_text` is empty).
pub fn message_figure(style: &Style, title_text: &str, message: &str) -> String {
    let height = 240.0 * style.height_scale;
    let mut out = String::new();
    svg_open(&mut out, style, height);
    if !title_text.is_empty() {
        title(&mut out, style, title_text);
    }
    let _ = writeln!(
        out,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"{}\" fill=\"#555\">{}</text>",
        style.width / 2.0,
        height / 2.0 + 10.0 * style.height_scale,
        style.font * 14.0 / 12.0,
        escape(message)
    );
    out.push_str("</svg>\n");
    out
}

impl Figure {
    /// The figure as an SVG document in `style`; an empty title is left out (and its space).
    pub fn to_svg_with(&self, style: &Style) -> String {
        let plot_width = style.width - style.left - style.right;
        let heights: Vec<f64> = self
            .panels
            .iter()
            .map(|p| p.plot_height(plot_width, style))
            .collect();
        let top_margin = if self.title.is_empty() {
            style.top_untitled
        } else {
            style.top
        };
        let total_height = top_margin
            + heights.iter().sum::<f64>()
            + style.gap * (self.panels.len().saturating_sub(1)) as f64
            + style.bottom;
        let mut out = String::new();
        svg_open(&mut out, style, total_height);
        if !self.title.is_empty() {
            title(&mut out, style, &self.title);
        }

        // The panels share the x range.
        let shared_x = self
            .panels
            .iter()
            .map(|p| p.x_range())
            .fold(None, Range::union);
        let mut top = top_margin;
        for (index, (panel, &height)) in self.panels.iter().zip(&heights).enumerate() {
            let last = index + 1 == self.panels.len();
            let area = Area {
                index,
                top,
                width: plot_width,
                height,
            };
            panel.render(
                &mut out,
                style,
                &area,
                shared_x,
                last.then_some(&*self.x_label),
            );
            top += height + style.gap;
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

    /// Height of the plot area: `height` (scaled), or less for a map wider than tall (equal
    /// scale; with the band for its note).
    fn plot_height(&self, width: f64, style: &Style) -> f64 {
        let height = self.height * style.height_scale;
        match (self.equal_aspect, self.x_range(), self.y_range()) {
            (true, Some(x), Some(y)) => {
                let (x, y) = (x.padded(0.05), y.padded(0.05));
                let band = self.note_band(style);
                (width * y.span() / x.span() + band).clamp(0.45 * height, height)
            }
            _ => height,
        }
    }

    /// A strip along the top of a map kept free of data for its note, px (0 without a note or
    /// for a time plot, whose note stays in the corner).
    fn note_band(&self, style: &Style) -> f64 {
        if self.equal_aspect && self.note.is_some() {
            style.x_tick_below + 0.6 * style.font
        } else {
            0.0
        }
    }

    fn render(
        &self,
        out: &mut String,
        style: &Style,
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
        let left = style.left;
        let (mut x, mut y) = match (shared_x, self.y_range()) {
            (Some(x), Some(y)) => (x, y),
            _ => {
                axes_box(out, left, top, width, height);
                let _ = writeln!(
                    out,
                    "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"#555\">no data</text>",
                    left + width / 2.0,
                    top + height / 2.0
                );
                y_label(out, style, &self.y_label, top, height);
                return;
            }
        };
        if self.equal_aspect {
            x = x.padded(0.05);
            y = y.padded(0.05);
            let band = self.note_band(style).min(0.5 * height);
            let scale = (width / x.span()).min((height - band) / y.span());
            x = x.with_span(width / scale);
            y = y.with_span((height - band) / scale);
            y.hi += band / scale;
        } else {
            if x.span() <= 0.0 {
                x = x.padded(0.05);
            }
            y = y.padded(0.06);
        }
        let frame = Frame {
            left,
            top,
            width,
            height,
            x,
            y,
        };

        // Grid and tick labels.
        let (x_ticks, x_step) = x.ticks(width / style.x_tick_spacing);
        let (y_ticks, y_step) = y.ticks(height / style.y_tick_spacing);
        let (x_exponent, y_exponent) = (axis_exponent(x, x_step), axis_exponent(y, y_step));
        let (x_unit, y_unit) = (10f64.powi(x_exponent), 10f64.powi(y_exponent));
        let _ = writeln!(
            out,
            "<g stroke=\"#e4e4e4\" stroke-width=\"{}\">",
            style.stroke
        );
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
                "<line x1=\"{left:.2}\" y1=\"{py:.2}\" x2=\"{:.2}\" y2=\"{py:.2}\"/>",
                left + width
            );
        }
        out.push_str("</g>\n");
        axes_box(out, left, top, width, height);
        out.push_str("<g fill=\"#333\">\n");
        for &t in &x_ticks {
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>",
                frame.px(t),
                top + height + style.x_tick_below,
                tick_label(t / x_unit, x_step / x_unit)
            );
        }
        for &t in &y_ticks {
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"end\">{}</text>",
                left - style.y_tick_gap,
                frame.py(t) + style.y_tick_drop,
                tick_label(t / y_unit, y_step / y_unit)
            );
        }
        out.push_str("</g>\n");
        let y_text = format!("{}{}", self.y_label, exponent_suffix(y_exponent));
        y_label(out, style, &y_text, top, height);
        if let Some(label) = x_label {
            let label = format!("{label}{}", exponent_suffix(x_exponent));
            let _ = writeln!(
                out,
                "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>",
                left + width / 2.0,
                top + height + style.x_label_below,
                escape(&label)
            );
        }

        // Data, clipped to the plot area.
        let _ = writeln!(
            out,
            "<clipPath id=\"plot-{index}\"><rect x=\"{left}\" y=\"{top}\" width=\"{width}\" \
             height=\"{height}\"/></clipPath>\n<g clip-path=\"url(#plot-{index})\">"
        );
        for shape in &self.shapes {
            let points = pixel_points(&frame, &shape.points, 0.0).join(" ");
            let stroke = shape.width * style.stroke;
            if shape.closed {
                let _ = writeln!(
                    out,
                    "<polygon points=\"{points}\" fill=\"{c}\" fill-opacity=\"0.12\" stroke=\"{c}\" \
                     stroke-width=\"{stroke}\"/>",
                    c = shape.color
                );
            } else {
                let _ = writeln!(
                    out,
                    "<polyline points=\"{points}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{stroke}\"/>",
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
                    line.width * style.stroke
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
                px - style.y_tick_drop,
                top + style.x_tick_below - 2.0 * style.stroke,
                escape(label)
            );
        }
        for dot in &self.dots {
            let (px, py) = (frame.px(dot.at.0), frame.py(dot.at.1));
            let r = 0.4 * style.font;
            let body = match dot.kind {
                DotKind::Circle => format!("<circle cx=\"{px:.2}\" cy=\"{py:.2}\" r=\"{r:.2}\""),
                DotKind::Square => format!(
                    "<rect x=\"{:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{:.2}\"",
                    px - r,
                    py - r,
                    2.0 * r,
                    2.0 * r
                ),
            };
            let _ = writeln!(
                out,
                "{body} fill=\"{}\" stroke=\"white\" stroke-width=\"{}\"/>",
                dot.color, style.stroke
            );
        }
        out.push_str("</g>\n");
        // The note in the corner of the plot area with the least drawing under it, then each label
        // on the side of its box with the least drawing (and no earlier text) under it.
        let mut placer = Placer::new(&frame, self);
        if let Some(note) = &self.note {
            let pad = style.y_tick_gap + 2.0 * style.stroke;
            let text_width = text_width(note, style.font);
            let (x_left, x_right) = (left + pad, left + width - pad - text_width);
            let (y_top, y_bottom) = (
                top + style.x_tick_below,
                top + height - pad - 0.3 * style.font,
            );
            let corners = [
                (x_left, y_top),
                (x_right, y_top),
                (x_left, y_bottom),
                (x_right, y_bottom),
            ];
            let (x, y) = placer.place(&corners, text_width, style.font);
            let _ = writeln!(
                out,
                "<text x=\"{x:.2}\" y=\"{y:.2}\" fill=\"#555\">{}</text>",
                escape(note)
            );
        }
        for label in &self.labels {
            let text_width = text_width(&label.text, style.label_font);
            let [x0, y0, x1, y1] = label
                .around
                .unwrap_or([label.at.0, label.at.1, label.at.0, label.at.1]);
            // In pixels: left, right, top, bottom of the box, and the gap kept from it.
            let (bl, br) = (frame.px(x0), frame.px(x1));
            let (bt, bb) = (frame.py(y1), frame.py(y0));
            let gap = 0.35 * style.label_font;
            let (ascent, descent) = (0.76 * style.label_font, 0.24 * style.label_font);
            let centre_x = 0.5 * (bl + br) - 0.5 * text_width;
            let middle_y = 0.5 * (bt + bb) + 0.5 * (ascent - descent);
            // Baseline-left corners: above, below, right of, left of the box.
            let candidates = [
                (centre_x, bt - gap - descent),
                (centre_x, bb + gap + ascent),
                (br + gap, middle_y),
                (bl - gap - text_width, middle_y),
            ];
            let (x, y) = placer.place(&candidates, text_width, style.label_font);
            let _ = writeln!(
                out,
                "<text x=\"{x:.2}\" y=\"{y:.2}\" font-size=\"{}\" \
                 fill=\"#222\" stroke=\"white\" stroke-width=\"{}\" paint-order=\"stroke\">{}</text>",
                style.label_font,
                2.5 * style.stroke,
                escape(&label.text)
            );
        }
        self.legend(out, style, top, width);
    }

    /// The legend: one row above the plot area, right-aligned, so it never hides data.
    fn legend(&self, out: &mut String, style: &Style, top: f64, width: f64) {
        let entries: Vec<(&str, &Line)> = self
            .lines
            .iter()
            .filter_map(|l| l.label.as_deref().map(|label| (label, l)))
            .collect();
        let entry_width = |label: &str| style.legend_pad + text_width(label, style.font);
        let mut x = style.left + width - entries.iter().map(|(l, _)| entry_width(l)).sum::<f64>();
        let y = top - 2.0 * style.y_tick_drop;
        let sample = style.legend_pad - 12.0 * style.font / Style::SCREEN.font;
        for (label, line) in entries {
            let dash = if line.dashed {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            };
            let _ = writeln!(
                out,
                "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"{}\" \
                 stroke-width=\"{}\"{dash}/>\n<text x=\"{:.2}\" y=\"{y:.2}\">{}</text>",
                x,
                y - style.y_tick_drop,
                x + sample,
                y - style.y_tick_drop,
                line.color,
                2.0 * style.stroke,
                x + sample + style.y_tick_gap - style.stroke,
                escape(label)
            );
            x += entry_width(label);
        }
    }
}

/// Advance widths of DejaVu Sans for U+0020–U+007E, 1/2048 em (tools/fonts/widths.py).
const ADVANCE: [u16; 95] = [
    651, 821, 942, 1716, 1303, 1946, 1597, 563, 799, 799, 1024, 1716, 651, 739, 651, 690, 1303,
    1303, 1303, 1303, 1303, 1303, 1303, 1303, 1303, 1303, 690, 690, 1716, 1716, 1716, 1087, 2048,
    1401, 1405, 1430, 1577, 1294, 1178, 1587, 1540, 604, 604, 1343, 1141, 1767, 1532, 1612, 1235,
    1612, 1423, 1300, 1251, 1499, 1401, 2025, 1403, 1251, 1403, 799, 690, 799, 1716, 1024, 1024,
    1255, 1300, 1126, 1300, 1260, 721, 1300, 1298, 569, 569, 1186, 569, 1995, 1298, 1253, 1300,
    1300, 842, 1067, 803, 1298, 1212, 1675, 1212, 1212, 1075, 1303, 690, 1303, 1716,
];

/// Advance widths of the other characters the figures use, 1/2048 em.
const WIDE: [(char, u16); 25] = [
    ('·', 651),
    ('×', 1716),
    ('Δ', 1401),
    ('θ', 1253),
    ('τ', 1233),
    ('ψ', 1351),
    ('ω', 1715),
    ('σ', 1298),
    ('±', 1716),
    ('°', 1024),
    ('−', 1716),
    ('■', 1935),
    ('●', 1787),
    ('✕', 1716),
    ('⁰', 821),
    ('¹', 821),
    ('²', 821),
    ('³', 821),
    ('⁴', 821),
    ('⁵', 821),
    ('⁶', 821),
    ('⁷', 821),
    ('⁸', 821),
    ('⁹', 821),
    ('⁻', 1081),
];

/// The width of `text` at `font_size`, px, in DejaVu Sans: the font of the PDF and PNG figures,
/// and wider than Helvetica and Arial, so text laid out by it fits in those too. A character
/// not in the tables counts 0.6 em, a combining mark nothing.
pub fn text_width(text: &str, font_size: f64) -> f64 {
    let units: u32 = text
        .chars()
        .map(|c| {
            let code = c as u32;
            if (0x20..0x7F).contains(&code) {
                u32::from(ADVANCE[(code - 0x20) as usize])
            } else if (0x300..0x370).contains(&code) {
                0
            } else {
                WIDE.iter()
                    .find(|(wide, _)| *wide == c)
                    .map_or(1229, |&(_, w)| u32::from(w))
            }
        })
        .sum();
    f64::from(units) / 2048.0 * font_size
}

/// Chooses where texts go in a plot area: of a few candidate positions, the one whose box covers
/// the fewest points of the drawing (outlines, lines, dots, sampled every [`Placer::SAMPLE`] px)
/// and overlaps no text placed before; never outside the plot area if a candidate is inside.
struct Placer {
    /// Points of the drawing, px.
    ink: Vec<(f64, f64)>,
    /// Boxes (left, top, right, bottom) of the texts placed so far, px.
    taken: Vec<[f64; 4]>,
    /// The plot area (left, top, right, bottom), px.
    area: [f64; 4],
}

impl Placer {
    /// Spacing of the points sampled along each drawn segment, px.
    const SAMPLE: f64 = 2.0;

    fn new(frame: &Frame, panel: &Panel) -> Placer {
        let mut ink = Vec::new();
        let mut trace = |points: &[(f64, f64)]| {
            for pair in points.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                    continue;
                }
                let (ax, ay, bx, by) = (frame.px(a.0), frame.py(a.1), frame.px(b.0), frame.py(b.1));
                let steps = ((bx - ax).hypot(by - ay) / Placer::SAMPLE)
                    .ceil()
                    .min(10_000.0);
                for k in 0..=steps as usize {
                    let f = if steps > 0.0 { k as f64 / steps } else { 0.0 };
                    ink.push((ax + f * (bx - ax), ay + f * (by - ay)));
                }
            }
        };
        for shape in &panel.shapes {
            trace(&shape.points);
            if shape.closed {
                if let (Some(&first), Some(&last)) = (shape.points.first(), shape.points.last()) {
                    trace(&[last, first]);
                }
            }
        }
        for line in &panel.lines {
            trace(&line.points);
        }
        for dot in &panel.dots {
            ink.push((frame.px(dot.at.0), frame.py(dot.at.1)));
        }
        Placer {
            ink,
            taken: Vec::new(),
            area: [
                frame.left,
                frame.top,
                frame.left + frame.width,
                frame.top + frame.height,
            ],
        }
    }

    /// The best of `candidates` (baseline-left corners of a text `width` wide in `font_size`),
    /// which is then taken; the first of equals.
    fn place(&mut self, candidates: &[(f64, f64)], width: f64, font_size: f64) -> (f64, f64) {
        let boxed =
            |&(x, y): &(f64, f64)| [x, y - 0.76 * font_size, x + width, y + 0.24 * font_size];
        let cost = |b: &[f64; 4]| {
            let [l, t, r, bottom] = self.area;
            let outside = b[0] < l || b[1] < t || b[2] > r || b[3] > bottom;
            let covered = self
                .ink
                .iter()
                .filter(|p| p.0 >= b[0] && p.0 <= b[2] && p.1 >= b[1] && p.1 <= b[3])
                .count();
            let overlaps = self
                .taken
                .iter()
                .filter(|o| o[0] < b[2] && b[0] < o[2] && o[1] < b[3] && b[1] < o[3])
                .count();
            (outside, overlaps, covered)
        };
        let best = candidates
            .iter()
            .min_by_key(|c| cost(&boxed(c)))
            .copied()
            .unwrap_or((self.area[0], self.area[1]));
        self.taken.push(boxed(&best));
        best
    }
}

fn axes_box(out: &mut String, left: f64, top: f64, width: f64, height: f64) {
    let _ = writeln!(
        out,
        "<rect x=\"{left:.2}\" y=\"{top:.2}\" width=\"{width:.2}\" height=\"{height:.2}\" \
         fill=\"none\" stroke=\"#333\"/>"
    );
}

fn y_label(out: &mut String, style: &Style, text: &str, top: f64, height: f64) {
    let (x, y) = (style.y_label_x, top + height / 2.0);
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
    fn a_short_axis_gets_at_least_three_ticks() {
        // ±44 over three tick spacings: a step of 50 would label 0 alone.
        let (ticks, step) = Range {
            lo: -44.0,
            hi: 44.0,
        }
        .ticks(2.9);
        assert_eq!(step, 20.0);
        assert_eq!(ticks, vec![-40.0, -20.0, 0.0, 20.0, 40.0]);
        for (step, finer) in [(0.05, 0.02), (2e-3, 1e-3), (10.0, 5.0)] {
            assert!((finer_step(step) - finer).abs() < 1e-12 * finer, "{step}");
        }
        // Enough ticks already: the step stays.
        assert_eq!(Range { lo: 0.0, hi: 100.0 }.ticks(5.0).1, 20.0);
    }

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
        let svg = figure.to_svg_with(&Style::SCREEN);
        assert!(svg.contains("no data") && svg.contains("t &lt;&amp;&gt;"));
    }
}
