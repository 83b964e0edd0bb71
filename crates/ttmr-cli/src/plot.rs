//! The figures of a run, in the spirit of the paper's Figs 3–8: the path with the reference and
//! vehicle outlines, the hitch angle, the swivel disturbance τ̄_d and the wheel torques.
//!
//! Everything drawn comes from the [`Record`] and from ttmr-core's geometry
//! ([`ttmr_core::sketch::Sketch`], [`ttmr_core::simulation::columns`]); nothing physical is computed here.

use nalgebra::Vector2;
use ttmr_core::simulation::trailer_column;
use ttmr_core::sketch::Sketch;
use ttmr_core::{Model, Record};

use ttmr_core::scenario::OutputSpec;
use ttmr_replay::palette::{self, DRAWBAR, OBSTACLE, REFERENCE, ROBOT, TRAILER, WHEEL};

use crate::svg::{message_figure, Dot, DotKind, Figure, Label, Line, Panel, Shape, Style};

/// At most about this many vehicle outlines are drawn along the path.
const SNAPSHOTS: f64 = 8.0;
/// Outlines are at least this many vehicle lengths of travel apart, so they do not overlap.
const SNAPSHOT_SPACING: f64 = 1.1;

/// How the figures are laid out: the `[output]` keys `figure_width` and `figure_title`.
pub struct Options {
    /// Screen or print sizes.
    pub style: Style,
    /// Whether each figure has the scenario's name as its title.
    pub titles: bool,
}

impl Options {
    /// The options a scenario's `[output]` table asks for.
    pub fn of(output: &OutputSpec) -> Options {
        Options {
            style: output.figure_width.map_or(Style::SCREEN, Style::print),
            titles: output.figure_title,
        }
    }
}

/// The SVG figures of a run as (file stem, document), in a fixed order; `obstacles` (a
/// planner's map, polygons in m) are drawn on the path.
pub fn figures(
    record: &Record,
    model: &Model,
    obstacles: &[Vec<Vector2<f64>>],
    options: &Options,
) -> Vec<(&'static str, String)> {
    let svg = |figure: Figure| figure.to_svg_with(&options.style);
    vec![
        ("path", svg(path_figure(record, model, obstacles, options))),
        ("hitch_angle", svg(hitch_angle_figure(record, options))),
        ("swivel_disturbance", svg(swivel_figure(record, options))),
        ("torques", torque_figure(record, options)),
    ]
}

fn column<'a>(record: &'a Record, name: &str) -> &'a [f64] {
    record.column(name).unwrap_or(&[])
}

fn zip(xs: &[f64], ys: &[f64], scale: f64) -> Vec<(f64, f64)> {
    xs.iter().zip(ys).map(|(&x, &y)| (x, y * scale)).collect()
}

fn line(label: &str, points: Vec<(f64, f64)>, color: &'static str) -> Line {
    Line {
        label: Some(label.to_string()),
        points,
        color,
        dashed: false,
        width: 1.6,
    }
}

fn has_data(points: &[(f64, f64)]) -> bool {
    points.iter().any(|p| p.0.is_finite() && p.1.is_finite())
}

/// A figure's title ("scenario: what"), or none when the options say so.
fn title(record: &Record, options: &Options, what: &str) -> String {
    if options.titles {
        format!("{}: {what}", record.summary.scenario)
    } else {
        String::new()
    }
}

/// Events as vertical markers on the time plots.
fn event_markers(record: &Record) -> Vec<(f64, String)> {
    record
        .summary
        .events
        .iter()
        .map(|e| (e.t, format!("{} t = {:.2} s", e.name(), e.t)))
        .collect()
}

/// Number of trailers in the record (columns x_n, x_n2, …).
fn trailer_count(record: &Record) -> usize {
    1 + (1..)
        .take_while(|&i| record.column(&trailer_column("x_n", i)).is_some())
        .count()
}

/// The x–y paths of q and each trailer's n, the reference, start (disc) and end (square) of each
/// path, the vehicle's outlines thinned by distance travelled, each labelled with its time, and
/// the obstacles in grey.
fn path_figure(
    record: &Record,
    model: &Model,
    obstacles: &[Vec<Vector2<f64>>],
    options: &Options,
) -> Figure {
    let mut panel = Panel {
        y_label: "y [m]".into(),
        equal_aspect: true,
        height: 620.0,
        ..Default::default()
    };
    let mut bodies = vec![(
        "robot q".to_string(),
        zip(column(record, "x_q"), column(record, "y_q"), 1.0),
        ROBOT,
    )];
    let trailers = trailer_count(record);
    for i in 0..trailers {
        let label = if trailers == 1 {
            "trailer n".to_string()
        } else {
            format!("trailer {} n", i + 1)
        };
        bodies.push((
            label,
            zip(
                column(record, &trailer_column("x_n", i)),
                column(record, &trailer_column("y_n", i)),
                1.0,
            ),
            palette::trailer(i),
        ));
    }
    for (label, points, color) in &bodies {
        let finite = || points.iter().filter(|p| p.0.is_finite() && p.1.is_finite());
        if let (Some(&start), Some(&end)) = (finite().next(), finite().next_back()) {
            panel.dots.push(Dot {
                at: start,
                kind: DotKind::Circle,
                color,
            });
            panel.dots.push(Dot {
                at: end,
                kind: DotKind::Square,
                color,
            });
        }
        panel.lines.push(line(label, points.clone(), color));
    }
    // Drawn last, dashed, so that it shows even where the tracking is exact.
    let reference = zip(column(record, "x_ref"), column(record, "y_ref"), 1.0);
    if has_data(&reference) {
        panel.lines.push(Line {
            label: Some("reference".into()),
            points: reference,
            color: REFERENCE,
            dashed: true,
            width: 1.4,
        });
    }
    let paths: Vec<&[(f64, f64)]> = bodies.iter().map(|b| &b.1[..]).collect();
    let travelled = travel(&paths);
    if let Some(spacing) = snapshot_spacing(record, model, &travelled) {
        let rows = snapshot_rows(&travelled, spacing);
        let (shapes, labels) = snapshots(record, model, &rows);
        panel.shapes = shapes;
        panel.labels = labels;
        panel.note = Some(format!(
            "outline every {} m · ● start ■ end{}",
            round_spacing(spacing),
            if obstacles.is_empty() {
                ""
            } else {
                " · grey: obstacles"
            }
        ));
    }
    // Beneath the outlines.
    let obstacle_shapes = obstacles.iter().map(|polygon| Shape {
        points: polygon.iter().map(|p| (p.x, p.y)).collect(),
        color: OBSTACLE,
        closed: true,
        width: 1.2,
    });
    panel.shapes.splice(0..0, obstacle_shapes);
    Figure {
        title: title(record, options, "path"),
        x_label: "x [m]".into(),
        panels: vec![panel],
    }
}

/// The distance travelled up to each row: the sum, over rows, of the largest step any body's
/// reference point (q, each trailer's n) made; a non-finite sample adds nothing.
fn travel(paths: &[&[(f64, f64)]]) -> Vec<f64> {
    let rows = paths.iter().map(|p| p.len()).min().unwrap_or(0);
    let mut distance = Vec::with_capacity(rows);
    let mut total = 0.0;
    for row in 0..rows {
        if row > 0 {
            let step = paths
                .iter()
                .map(|p| (p[row].0 - p[row - 1].0).hypot(p[row].1 - p[row - 1].1))
                .filter(|d| d.is_finite())
                .fold(0.0, f64::max);
            total += step;
        }
        distance.push(total);
    }
    distance
}

/// The travel between two outlines: a vehicle length (times [`SNAPSHOT_SPACING`]), or more so
/// that about [`SNAPSHOTS`] outlines are drawn. None when nothing moved.
/// `travelled` is [`travel`] of the bodies' paths.
fn snapshot_spacing(record: &Record, model: &Model, travelled: &[f64]) -> Option<f64> {
    let total = *travelled.last()?;
    let length = sketch_at(record, model, 0)
        .and_then(|sketch| bounds(sketch_points(&sketch).iter().map(|p| (p.x, p.y))))
        .map_or(0.0, |[x0, y0, x1, y1]| {
            Vector2::new(x1 - x0, y1 - y0).norm()
        });
    (total > 0.0).then(|| (SNAPSHOT_SPACING * length).max(total / SNAPSHOTS))
}

/// The spacing as written in the note (two significant digits).
fn round_spacing(spacing: f64) -> String {
    let digits = (1 - spacing.log10().floor() as i32).max(0) as usize;
    format!("{spacing:.digits$}")
}

/// The rows at which outlines are drawn: the first, each row `spacing` of travel past the one
/// before, and the last (the one before it dropped if they would be closer than half a spacing).
fn snapshot_rows(travel: &[f64], spacing: f64) -> Vec<usize> {
    let Some(&total) = travel.last() else {
        return Vec::new();
    };
    let mut rows = vec![0];
    let mut next = spacing;
    for (row, &s) in travel.iter().enumerate() {
        if s >= next && s <= total - spacing / 2.0 {
            rows.push(row);
            next = s + spacing;
        }
    }
    rows.push(travel.len() - 1);
    rows.dedup();
    rows
}

/// The vehicle's [`Sketch`] at a recorded row (None where its state is not all finite).
fn sketch_at(record: &Record, model: &Model, row: usize) -> Option<Sketch> {
    let state: Option<Vec<f64>> = model
        .layout()
        .names()
        .iter()
        .map(|name| record.column(name).and_then(|c| c.get(row).copied()))
        .collect();
    let state = state.filter(|s| s.iter().all(|v| v.is_finite()))?;
    Sketch::at(model.vehicle(), &state).ok()
}

/// The bounding box (x_min, y_min, x_max, y_max) of `points`; None without points.
fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<[f64; 4]> {
    points.fold(None, |bounds, (x, y)| {
        let [x0, y0, x1, y1] = bounds.unwrap_or([x, y, x, y]);
        Some([x0.min(x), y0.min(y), x1.max(x), y1.max(y)])
    })
}

/// Every vertex of a sketch.
fn sketch_points(sketch: &Sketch) -> Vec<Vector2<f64>> {
    let mut points = sketch.robot.to_vec();
    points.extend(sketch.driving_wheels.iter().flatten());
    for trailer in &sketch.trailers {
        points.extend(&trailer.outline);
        points.extend(&trailer.drawbar);
        points.extend(trailer.fixed_wheels.iter().flatten());
        for caster in &trailer.casters {
            points.extend(&caster.wheel);
        }
    }
    points
}

/// The vehicle's [`Sketch`] (outlines, wheels, drawbars, casters) at each of `rows`, and a time
/// label beside the whole sketch at each.
fn snapshots(record: &Record, model: &Model, rows: &[usize]) -> (Vec<Shape>, Vec<Label>) {
    let t = column(record, "t");
    let (x_q, y_q) = (column(record, "x_q"), column(record, "y_q"));
    let mut shapes = Vec::new();
    let mut labels = Vec::new();
    let polyline = |points: &[Vector2<f64>], color, closed, width| Shape {
        points: points.iter().map(|c| (c.x, c.y)).collect(),
        color,
        closed,
        width,
    };
    for &row in rows {
        let Some(sketch) = sketch_at(record, model, row) else {
            continue;
        };
        let first_shape = shapes.len();
        shapes.push(polyline(&sketch.robot, ROBOT, true, 1.0));
        for wheel in &sketch.driving_wheels {
            shapes.push(polyline(wheel, WHEEL, false, 1.6));
        }
        for (i, trailer) in sketch.trailers.iter().enumerate() {
            shapes.push(polyline(&trailer.outline, palette::trailer(i), true, 1.0));
            shapes.push(polyline(&trailer.drawbar, DRAWBAR, false, 2.0));
            for wheel in &trailer.fixed_wheels {
                shapes.push(polyline(wheel, WHEEL, false, 1.6));
            }
            for caster in &trailer.casters {
                shapes.push(polyline(
                    &[caster.kingpin, caster.contact],
                    DRAWBAR,
                    false,
                    1.0,
                ));
                shapes.push(polyline(&caster.wheel, WHEEL, false, 1.6));
            }
        }
        if let (Some(&t), Some(&x), Some(&y)) = (t.get(row), x_q.get(row), y_q.get(row)) {
            let around = bounds(
                shapes[first_shape..]
                    .iter()
                    .flat_map(|shape| shape.points.iter().copied()),
            );
            labels.push(Label {
                at: (x, y),
                text: format!("{} s", time_label(t)),
                around,
            });
        }
    }
    (shapes, labels)
}

/// A time for a label: whole seconds as such, else one decimal.
fn time_label(t: f64) -> String {
    if (t - t.round()).abs() < 0.05 {
        format!("{:.0}", t.round())
    } else {
        format!("{t:.1}")
    }
}

/// The headings θ_q and θ_n of each trailer, and below them each hitch angle Δθ in its own
/// panel (the paper's Figs 4 and 7), in degrees against t; events marked.
fn hitch_angle_figure(record: &Record, options: &Options) -> Figure {
    let t = column(record, "t");
    let degrees = 180.0 / std::f64::consts::PI;
    let trailers = trailer_count(record);
    let markers = event_markers(record);
    let mut headings = Panel {
        y_label: "heading [deg]".into(),
        markers: markers.clone(),
        height: 240.0,
        ..Default::default()
    };
    headings.lines.push(line(
        "θ_q (robot)",
        zip(t, column(record, "theta_q"), degrees),
        ROBOT,
    ));
    let mut panels = Vec::new();
    for i in 0..trailers {
        let color = palette::trailer(i);
        let (heading, hitch, y_label) = if trailers == 1 {
            (
                "θ_n (trailer)".to_string(),
                "Δθ = θ_n − θ_q".to_string(),
                "hitch angle Δθ [deg]".to_string(),
            )
        } else {
            let front = if i == 0 {
                "θ_q".to_string()
            } else {
                format!("θ_n{i}")
            };
            (
                format!("θ_n{} (trailer {})", i + 1, i + 1),
                format!("Δθ_{} = θ_n{} − {front}", i + 1, i + 1),
                format!("Δθ_{} [deg]", i + 1),
            )
        };
        headings.lines.push(line(
            &heading,
            zip(t, column(record, &trailer_column("theta_n", i)), degrees),
            color,
        ));
        panels.push(Panel {
            y_label,
            lines: vec![line(
                &hitch,
                zip(
                    t,
                    column(record, &trailer_column("hitch_angle", i)),
                    degrees,
                ),
                color,
            )],
            markers: markers.clone(),
            height: 240.0,
            ..Default::default()
        });
    }
    panels.insert(0, headings);
    Figure {
        title: title(record, options, "headings and hitch angle"),
        x_label: "t [s]".into(),
        panels,
    }
}

fn swivel_figure(record: &Record, options: &Options) -> Figure {
    let t = column(record, "t");
    let markers = event_markers(record);
    let panel = |label: &str, y_label: &str, name: &str, color| Panel {
        y_label: y_label.into(),
        lines: vec![line(label, zip(t, column(record, name), 1.0), color)],
        markers: markers.clone(),
        height: 240.0,
        ..Default::default()
    };
    Figure {
        title: title(record, options, "caster swivel disturbance τ̄_d"),
        x_label: "t [s]".into(),
        panels: vec![
            panel("τ̄_d,1 (along v_q)", "τ̄_d,1 [N]", "tau_d_1", ROBOT),
            panel("τ̄_d,2 (along ω_q)", "τ̄_d,2 [N·m]", "tau_d_2", TRAILER),
        ],
    }
}

fn torque_figure(record: &Record, options: &Options) -> String {
    let t = column(record, "t");
    let left = zip(t, column(record, "tau_1"), 1.0);
    let right = zip(t, column(record, "tau_2"), 1.0);
    if !has_data(&left) && !has_data(&right) {
        return message_figure(
            &options.style,
            &title(record, options, "wheel torques"),
            "no torques (kinematic): the speeds are prescribed",
        );
    }
    Figure {
        title: title(record, options, "wheel torques"),
        x_label: "t [s]".into(),
        panels: vec![Panel {
            y_label: "τ [N·m]".into(),
            lines: vec![
                line("τ_1 (left)", left, ROBOT),
                line("τ_2 (right)", right, TRAILER),
            ],
            markers: event_markers(record),
            height: 320.0,
            ..Default::default()
        }],
    }
    .to_svg_with(&options.style)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outlines_are_a_spacing_of_travel_apart_and_the_last_is_kept() {
        let travel: Vec<f64> = (0..=10).map(f64::from).collect();
        // 9 would be closer than half a spacing to the end (10): dropped, the end kept.
        assert_eq!(snapshot_rows(&travel, 3.0), [0, 3, 6, 10]);
        assert_eq!(snapshot_rows(&travel, 20.0), [0, 10]);
        // Standing still (a turn on the spot adds no travel) adds no outline.
        let paused = [0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 3.0];
        assert_eq!(snapshot_rows(&paused, 1.0), [0, 1, 5, 6]);
    }

    #[test]
    fn travel_is_the_largest_step_of_any_body() {
        let q = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)];
        let n = [(0.0, 0.0), (0.0, 0.5), (0.0, 2.5)];
        assert_eq!(travel(&[&q, &n]), [0.0, 1.0, 3.0]);
    }
}
