//! The animated replay of a run: one self-contained HTML page (no network, no external
//! scripts) that plays the vehicle's motion with a time slider, play/pause, speeds ×0.25–×8,
//! follow-vehicle and fit-all views, and small linked plots of the hitch angles, τ̄_d and the
//! wheel torques with a cursor at the current time (docs/replay.md).
//!
//! Shared by both front ends: `ttmr run` / `ttmr replay` and `ttmr.plot.replay`. Everything
//! drawn comes from the [`Record`] and from the core's [`Sketch`]: the page computes nothing
//! physical, it only scales and draws the polygons it is given.
//!
//! The page exposes `window.ttmrReplay` (`seek(t)`, `play()`, `pause()`, `setSpeed(x)`,
//! `setView("follow" | "fit")`, `state()`), which the browser test uses to compare what is drawn
//! with the CSV.

pub mod palette;

use nalgebra::Vector2;
use serde_json::{json, Value};
use ttmr_core::simulation::trailer_column;
use ttmr_core::sketch::Sketch;
use ttmr_core::{Error, Model, Record, Result};

use crate::palette::{DRAWBAR, OBSTACLE, ROBOT, TRAILER, WHEEL};

/// At most this many frames (record rows) are embedded; longer records are decimated evenly,
/// keeping the first and the last row. 2,000 frames keep the 60 s sharp-turn run near 1 MB.
pub const MAX_FRAMES: usize = 2000;

/// Coordinates and plotted values are rounded to this many decimals (0.1 mm; 1e-4 of a plotted
/// unit), which is far below a pixel and keeps the page small.
const DECIMALS: i32 = 4;

/// The HTML around the data: styles and the player script.
const TEMPLATE: &str = include_str!("page.html");
/// Where the template takes the data.
const DATA_MARK: &str = "/*TTMR_REPLAY_DATA*/";

/// The replay page of `record`, a run of `model`'s vehicle, with `obstacles` (a planner's map,
/// polygons in m; [`ttmr_core::Simulation::obstacles`]) drawn grey. Rows whose state is not
/// finite are drawn as gaps; a record without the state columns of `model`'s layout (a CSV of
/// another vehicle) is an error naming the first missing column.
pub fn page(record: &Record, model: &Model, obstacles: &[Vec<Vector2<f64>>]) -> Result<String> {
    let mut data = data(record, model)?;
    // Only a map adds the key: the data of a page without one is unchanged.
    if !obstacles.is_empty() {
        let polygons: Vec<Value> = obstacles
            .iter()
            .map(|polygon| {
                Value::Array(
                    polygon
                        .iter()
                        .flat_map(|p| [round(p.x), round(p.y)])
                        .collect(),
                )
            })
            .collect();
        data["obstacles"] = json!({"color": OBSTACLE, "polygons": polygons});
    }
    let text = serde_json::to_string(&data).map_err(|e| Error::scenario(e.to_string()))?;
    // Inside <script>, "</" could close the element: JSON allows the escaped "<\/".
    let text = text.replace("</", "<\\/");
    Ok(TEMPLATE.replacen(DATA_MARK, &text, 1))
}

fn round(value: f64) -> Value {
    if value.is_finite() {
        let scale = 10f64.powi(DECIMALS);
        json!((value * scale).round() / scale)
    } else {
        Value::Null
    }
}

/// The rows shown: all of them up to [`MAX_FRAMES`], else every k-th and the last.
fn frame_rows(rows: usize) -> Vec<usize> {
    if rows == 0 {
        return Vec::new();
    }
    let every = rows.div_ceil(MAX_FRAMES).max(1);
    let mut picked: Vec<usize> = (0..rows).step_by(every).collect();
    if picked.last() != Some(&(rows - 1)) {
        picked.push(rows - 1);
    }
    picked
}

/// One polygon or polyline of the vehicle: its style and how many points it has in a frame.
struct ShapeStyle {
    part: String,
    color: &'static str,
    closed: bool,
    width: f64,
    points: usize,
}

/// The vehicle's shapes at one state, in a fixed order, flattened as x0, y0, x1, y1, ….
fn sketch_shapes(sketch: &Sketch) -> Vec<(ShapeStyle, Vec<f64>)> {
    let mut shapes = Vec::new();
    let mut push = |part: String, color, closed, width, points: &[Vector2<f64>]| {
        let flat = points.iter().flat_map(|p| [p.x, p.y]).collect();
        shapes.push((
            ShapeStyle {
                part,
                color,
                closed,
                width,
                points: points.len(),
            },
            flat,
        ));
    };
    push("robot".into(), ROBOT, true, 1.5, &sketch.robot);
    for (side, wheel) in ["left", "right"].iter().zip(&sketch.driving_wheels) {
        push(format!("robot {side} wheel"), WHEEL, false, 4.0, wheel);
    }
    for (i, trailer) in sketch.trailers.iter().enumerate() {
        let color = palette::trailer(i);
        let name = format!("trailer {}", i + 1);
        push(
            format!("{name} drawbar"),
            DRAWBAR,
            false,
            2.0,
            &trailer.drawbar,
        );
        push(name.clone(), color, true, 1.5, &trailer.outline);
        for (w, wheel) in trailer.fixed_wheels.iter().enumerate() {
            push(
                format!("{name} fixed wheel {}", w + 1),
                WHEEL,
                false,
                4.0,
                wheel,
            );
        }
        for (c, caster) in trailer.casters.iter().enumerate() {
            push(
                format!("{name} caster {} fork", c + 1),
                DRAWBAR,
                false,
                1.5,
                &[caster.kingpin, caster.contact],
            );
            push(
                format!("{name} caster {} wheel", c + 1),
                WHEEL,
                false,
                3.0,
                &caster.wheel,
            );
        }
    }
    shapes
}

fn column<'a>(record: &'a Record, name: &str) -> Option<&'a [f64]> {
    record.column(name)
}

fn sampled(values: Option<&[f64]>, rows: &[usize]) -> Value {
    match values {
        Some(values) => Value::Array(
            rows.iter()
                .map(|&r| round(values.get(r).copied().unwrap_or(f64::NAN)))
                .collect(),
        ),
        None => Value::Null,
    }
}

fn data(record: &Record, model: &Model) -> Result<Value> {
    let layout = model.layout();
    let vehicle = model.vehicle();
    let names = layout.names();
    let mut state_columns = Vec::with_capacity(names.len());
    for name in &names {
        match record.column(name) {
            Some(c) => state_columns.push(c),
            None => {
                return Err(Error::scenario(format!(
                    "the record has no column `{name}`, a state of this vehicle: is it a run of \
                     another scenario?"
                )))
            }
        }
    }
    let t = record
        .column("t")
        .ok_or_else(|| Error::scenario("the record has no column `t`"))?;
    let rows = frame_rows(t.len());

    let mut styles: Option<Vec<ShapeStyle>> = None;
    let mut frames = Vec::with_capacity(rows.len());
    let mut state = vec![0.0; names.len()];
    for &row in &rows {
        for (value, column) in state.iter_mut().zip(&state_columns) {
            *value = column.get(row).copied().unwrap_or(f64::NAN);
        }
        let sketch = state
            .iter()
            .all(|v| v.is_finite())
            .then(|| Sketch::at(vehicle, &state).ok())
            .flatten();
        match sketch {
            Some(sketch) => {
                let shapes = sketch_shapes(&sketch);
                let flat: Vec<Value> = shapes
                    .iter()
                    .flat_map(|(_, p)| p.iter().map(|&v| round(v)))
                    .collect();
                if styles.is_none() {
                    styles = Some(shapes.into_iter().map(|(s, _)| s).collect());
                }
                frames.push(Value::Array(flat));
            }
            None => frames.push(Value::Null),
        }
    }
    let styles: Vec<Value> = styles
        .unwrap_or_default()
        .into_iter()
        .map(|s| {
            json!({"part": s.part, "color": s.color, "closed": s.closed, "width": s.width,
                   "points": s.points})
        })
        .collect();

    let trailers = vehicle.trailers.len();
    let mut traces = vec![json!({
        "label": "robot q", "color": ROBOT,
        "x": sampled(column(record, "x_q"), &rows), "y": sampled(column(record, "y_q"), &rows),
    })];
    for i in 0..trailers {
        let label = if trailers == 1 {
            "trailer n".to_string()
        } else {
            format!("trailer {} n", i + 1)
        };
        traces.push(json!({
            "label": label, "color": palette::trailer(i),
            "x": sampled(column(record, &trailer_column("x_n", i)), &rows),
            "y": sampled(column(record, &trailer_column("y_n", i)), &rows),
        }));
    }
    let reference = json!({
        "x": sampled(column(record, "x_ref"), &rows),
        "y": sampled(column(record, "y_ref"), &rows),
    });

    let degrees = 180.0 / std::f64::consts::PI;
    let scaled = |name: &str, scale: f64| -> Value {
        match column(record, name) {
            Some(values) => Value::Array(
                rows.iter()
                    .map(|&r| round(values.get(r).copied().unwrap_or(f64::NAN) * scale))
                    .collect(),
            ),
            None => Value::Null,
        }
    };
    let hitch_lines: Vec<Value> = (0..trailers)
        .map(|i| {
            let label = if trailers == 1 {
                "Δθ".to_string()
            } else {
                format!("Δθ_{}", i + 1)
            };
            json!({"label": label, "color": palette::trailer(i),
                   "y": scaled(&trailer_column("hitch_angle", i), degrees)})
        })
        .collect();
    let plots = json!([
        {"title": "hitch angle [deg]", "lines": hitch_lines},
        {"title": "swivel disturbance τ̄_d [N, N·m]", "lines": [
            {"label": "τ̄_d,1", "color": ROBOT, "y": scaled("tau_d_1", 1.0)},
            {"label": "τ̄_d,2", "color": TRAILER, "y": scaled("tau_d_2", 1.0)},
        ]},
        {"title": "wheel torques τ [N·m]", "lines": [
            {"label": "τ_1 left", "color": ROBOT, "y": scaled("tau_1", 1.0)},
            {"label": "τ_2 right", "color": TRAILER, "y": scaled("tau_2", 1.0)},
        ]},
    ]);
    let events: Vec<Value> = record
        .summary
        .events
        .iter()
        .map(|e| json!({"t": e.t, "name": e.name(), "detail": e.detail()}))
        .collect();
    let title = if record.summary.scenario.is_empty() {
        "ttmr run".to_string()
    } else {
        record.summary.scenario.clone()
    };
    Ok(json!({
        "title": title,
        "version": env!("CARGO_PKG_VERSION"),
        "t": rows.iter().map(|&r| json!(t[r])).collect::<Vec<_>>(),
        "rows": rows,
        "pose": {"x_q": sampled(column(record, "x_q"), &rows), "y_q": sampled(column(record, "y_q"), &rows),
                 "theta_q": sampled(column(record, "theta_q"), &rows)},
        "shapes": styles,
        "frames": frames,
        "traces": traces,
        "reference": reference,
        "plots": plots,
        "events": events,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_keep_first_and_last_and_stay_under_the_cap() {
        assert_eq!(frame_rows(0), Vec::<usize>::new());
        assert_eq!(frame_rows(3), vec![0, 1, 2]);
        let rows = frame_rows(3001);
        assert_eq!(rows.len(), 1501);
        assert_eq!(rows[..3], [0, 2, 4]);
        assert_eq!(*rows.last().unwrap(), 3000);
        let rows = frame_rows(10_000);
        assert!(rows.len() <= MAX_FRAMES + 1);
        assert_eq!(*rows.last().unwrap(), 9999);
    }

    #[test]
    fn values_are_rounded_and_gaps_are_null() {
        assert_eq!(round(1.234_567_89), json!(1.2346));
        assert_eq!(round(f64::NAN), Value::Null);
        assert_eq!(round(f64::INFINITY), Value::Null);
    }
}
