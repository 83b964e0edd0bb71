//! The figures of a run, in the spirit of the paper's Figs 3–8: the path with the reference and
//! vehicle outlines, the hitch angle, the swivel disturbance τ̄_d and the wheel torques.
//!
//! Everything drawn comes from the [`Record`] and from ttmr-core's geometry
//! ([`ttmr_core::sketch::Sketch`], [`ttmr_core::simulation::columns`]); nothing physical is computed here.

use nalgebra::Vector2;
use ttmr_core::simulation::trailer_column;
use ttmr_core::sketch::Sketch;
use ttmr_core::{Model, Record};

use crate::svg::{message_figure, nice_step, Figure, Line, Panel, Shape};

const ROBOT: &str = "#1f5fbf";
const TRAILER: &str = "#d9731a";
const REFERENCE: &str = "#777";
const SECOND: &str = "#2a9d3c";
const WHEEL: &str = "#111";
const PALETTE: [&str; 4] = [TRAILER, SECOND, "#8e44ad", "#c0392b"];
/// About this many vehicle outlines are drawn along the path.
const SNAPSHOTS: f64 = 8.0;

/// The SVG figures of a run as (file name, document), in a fixed order.
pub fn figures(record: &Record, model: &Model) -> Vec<(&'static str, String)> {
    vec![
        ("path.svg", path_figure(record, model)),
        ("hitch_angle.svg", hitch_angle_figure(record)),
        ("swivel_disturbance.svg", swivel_figure(record)),
        ("torques.svg", torque_figure(record)),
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

fn title(record: &Record, what: &str) -> String {
    format!("{}: {what}", record.summary.scenario)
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

fn path_figure(record: &Record, model: &Model) -> String {
    let mut panel = Panel {
        y_label: "y [m]".into(),
        equal_aspect: true,
        height: 620.0,
        ..Default::default()
    };
    panel.lines.push(line(
        "robot q",
        zip(column(record, "x_q"), column(record, "y_q"), 1.0),
        ROBOT,
    ));
    let trailers = trailer_count(record);
    for i in 0..trailers {
        let label = if trailers == 1 {
            "trailer n".to_string()
        } else {
            format!("trailer {} n", i + 1)
        };
        panel.lines.push(line(
            &label,
            zip(
                column(record, &trailer_column("x_n", i)),
                column(record, &trailer_column("y_n", i)),
                1.0,
            ),
            PALETTE[i % PALETTE.len()],
        ));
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
    let every = snapshot_interval(record);
    if let Some(every) = every {
        panel.shapes = snapshots(record, model, every);
        panel.note = Some(format!("outlines every {every} s"));
    }
    Figure {
        title: title(record, "path"),
        x_label: "x [m]".into(),
        panels: vec![panel],
    }
    .to_svg()
}

/// A 1–2–5 interval giving about [`SNAPSHOTS`] outlines over the run.
fn snapshot_interval(record: &Record) -> Option<f64> {
    let t = column(record, "t");
    let t_last = *t.last()?;
    (t_last > 0.0).then(|| nice_step(t_last / SNAPSHOTS))
}

/// The vehicle's [`Sketch`] (outlines, wheels, drawbars, casters) at t = 0, every, 2·every, …
/// and at the last sample.
fn snapshots(record: &Record, model: &Model, every: f64) -> Vec<Shape> {
    let t = column(record, "t");
    let layout = model.layout();
    let vehicle = model.vehicle();
    let state_columns: Option<Vec<&[f64]>> = layout
        .names()
        .iter()
        .map(|name| record.column(name))
        .collect();
    let Some(state_columns) = state_columns else {
        return Vec::new();
    };
    let Some(&t_last) = t.last() else {
        return Vec::new();
    };
    let mut rows: Vec<usize> = (0..)
        .map(|k| k as f64 * every)
        .take_while(|&target| target <= t_last + 1e-9)
        .map(|target| t.partition_point(|&s| s < target - 1e-9).min(t.len() - 1))
        .collect();
    rows.push(t.len() - 1);
    rows.dedup();

    let mut shapes = Vec::new();
    let polyline = |points: &[Vector2<f64>], color, closed| Shape {
        points: points.iter().map(|c| (c.x, c.y)).collect(),
        color,
        closed,
    };
    for row in rows {
        let state: Option<Vec<f64>> = state_columns.iter().map(|c| c.get(row).copied()).collect();
        let Some(state) = state.filter(|s| s.iter().all(|v| v.is_finite())) else {
            continue;
        };
        let Ok(sketch) = Sketch::at(vehicle, &state) else {
            continue;
        };
        shapes.push(polyline(&sketch.robot, ROBOT, true));
        for wheel in &sketch.driving_wheels {
            shapes.push(polyline(wheel, WHEEL, false));
        }
        for (i, trailer) in sketch.trailers.iter().enumerate() {
            shapes.push(polyline(&trailer.outline, PALETTE[i % PALETTE.len()], true));
            shapes.push(polyline(&trailer.drawbar, "#444", false));
            for wheel in &trailer.fixed_wheels {
                shapes.push(polyline(wheel, WHEEL, false));
            }
            for caster in &trailer.casters {
                shapes.push(polyline(&[caster.kingpin, caster.contact], "#222", false));
                shapes.push(polyline(&caster.wheel, WHEEL, false));
            }
        }
    }
    shapes
}

fn hitch_angle_figure(record: &Record) -> String {
    let t = column(record, "t");
    let trailers = trailer_count(record);
    let mut panel = Panel {
        y_label: "hitch angle Δθ = θ_n − θ_q [deg]".into(),
        markers: event_markers(record),
        height: 320.0,
        ..Default::default()
    };
    for i in 0..trailers {
        let label = if trailers == 1 {
            "Δθ".to_string()
        } else {
            format!("Δθ_{} (trailer {} − body in front)", i + 1, i + 1)
        };
        panel.lines.push(line(
            &label,
            zip(
                t,
                column(record, &trailer_column("hitch_angle", i)),
                180.0 / std::f64::consts::PI,
            ),
            PALETTE[i % PALETTE.len()],
        ));
    }
    Figure {
        title: title(record, "hitch angle"),
        x_label: "t [s]".into(),
        panels: vec![panel],
    }
    .to_svg()
}

fn swivel_figure(record: &Record) -> String {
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
        title: title(record, "caster swivel disturbance τ̄_d"),
        x_label: "t [s]".into(),
        panels: vec![
            panel("τ̄_d,1 (along v_q)", "τ̄_d,1 [N]", "tau_d_1", ROBOT),
            panel("τ̄_d,2 (along ω_q)", "τ̄_d,2 [N·m]", "tau_d_2", TRAILER),
        ],
    }
    .to_svg()
}

fn torque_figure(record: &Record) -> String {
    let t = column(record, "t");
    let left = zip(t, column(record, "tau_1"), 1.0);
    let right = zip(t, column(record, "tau_2"), 1.0);
    if !has_data(&left) && !has_data(&right) {
        return message_figure(
            &title(record, "wheel torques"),
            "no torques (kinematic): the speeds are prescribed",
        );
    }
    Figure {
        title: title(record, "wheel torques"),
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
    .to_svg()
}
