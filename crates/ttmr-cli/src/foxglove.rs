//! `run.mcap` for Foxglove (docs/replay.md): `[output] mcap = true` or `ttmr run --mcap`.
//!
//! Topics (JSON messages, JSON-schema schemas, log time = simulated time):
//! - `/tf`, `foxglove.FrameTransform`: per recorded row, one transform per body:
//!   world → robot (q, θ_q), body in front → trailer i (n_i, θ_n,i), trailer → caster i j (the
//!   kingpin k, Ψ).
//! - `/scene`, `foxglove.SceneUpdate`, once at the start: the vehicle's outlines, wheels, drawbars
//!   and caster forks, each in its body's frame (`frame_locked`, so they move with `/tf`), and
//!   the reference path in `world`.
//! - `/ttmr/hitch_angle`, `/ttmr/tau_d`, `/ttmr/torques`, `/ttmr/speeds`, `/ttmr/tracking_error`:
//!   the record's columns of that name (SI units, rad), one message per row, for Plot panels.
//!
//! Everything comes from the record and the core's poses and sketch; the only arithmetic here is
//! frame algebra (a pose seen from its parent body).

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use nalgebra::Vector2;
use serde_json::{json, Value};
use ttmr_core::kinematics::poses;
use ttmr_core::simulation::trailer_column;
use ttmr_core::sketch::Sketch;
use ttmr_core::{Model, Record};
use ttmr_replay::palette::{self, DRAWBAR, REFERENCE, ROBOT, WHEEL};

/// The file `ttmr run` writes.
pub const MCAP_FILE: &str = "run.mcap";

/// The plot topics: topic, schema name, record columns (a trailer column expands to every
/// trailer's).
const PLOTS: [(&str, &str, &[&str]); 5] = [
    ("/ttmr/hitch_angle", "ttmr.HitchAngle", &["hitch_angle"]),
    (
        "/ttmr/tau_d",
        "ttmr.SwivelDisturbance",
        &["tau_d_1", "tau_d_2"],
    ),
    ("/ttmr/torques", "ttmr.WheelTorques", &["tau_1", "tau_2"]),
    ("/ttmr/speeds", "ttmr.Speeds", &["v_q", "omega_q"]),
    (
        "/ttmr/tracking_error",
        "ttmr.TrackingError",
        &["e_x", "e_y", "e_theta"],
    ),
];

/// A body's frame: its name, its world pose (x, y, heading) and its parent's name.
struct Frame {
    name: String,
    parent: String,
    position: Vector2<f64>,
    heading: f64,
}

/// The frames of every body at one state, parents first.
fn frames(model: &Model, state: &[f64]) -> Vec<Frame> {
    let vehicle = model.vehicle();
    let pose = poses(vehicle, model.layout(), state);
    let mut frames = vec![Frame {
        name: "robot".into(),
        parent: "world".into(),
        position: pose.robot.position,
        heading: pose.robot.heading,
    }];
    let mut casters = pose.kingpins.iter().zip(&pose.caster_contacts);
    for (i, (trailer, n)) in vehicle.trailers.iter().zip(&pose.trailers).enumerate() {
        let name = format!("trailer_{}", i + 1);
        frames.push(Frame {
            name: name.clone(),
            parent: if i == 0 {
                "robot".into()
            } else {
                format!("trailer_{i}")
            },
            position: n.position,
            heading: n.heading,
        });
        for (j, (kingpin, contact)) in casters
            .by_ref()
            .take(trailer.layout.caster_count())
            .enumerate()
        {
            frames.push(Frame {
                name: format!("caster_{}_{}", i + 1, j + 1),
                parent: name.clone(),
                position: *kingpin,
                heading: contact.heading,
            });
        }
    }
    frames
}

/// `point` (world) in the frame at `position` with `heading`.
fn local(point: Vector2<f64>, position: Vector2<f64>, heading: f64) -> Vector2<f64> {
    let (s, c) = heading.sin_cos();
    let d = point - position;
    Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
}

fn time(t: f64) -> Value {
    let nanos = (t * 1e9).round().max(0.0) as u64;
    json!({"sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000})
}

fn yaw(heading: f64) -> Value {
    let (s, c) = (heading / 2.0).sin_cos();
    json!({"x": 0.0, "y": 0.0, "z": s, "w": c})
}

fn color(hex: &str, alpha: f64) -> Value {
    let value = u32::from_str_radix(hex.trim_start_matches('#'), 16).unwrap_or(0);
    let channel = |shift: u32| f64::from((value >> shift) & 0xff) / 255.0;
    json!({"r": channel(16), "g": channel(8), "b": channel(0), "a": alpha})
}

/// A line strip (or loop) in a body frame.
fn line(points: &[Vector2<f64>], closed: bool, thickness: f64, hex: &str) -> Value {
    json!({
        "type": if closed { 1 } else { 0 },
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": yaw(0.0)},
        "thickness": thickness,
        "scale_invariant": false,
        "points": points.iter().map(|p| json!({"x": p.x, "y": p.y, "z": 0.0})).collect::<Vec<_>>(),
        "color": color(hex, 1.0),
        "colors": [],
        "indices": [],
    })
}

fn entity(id: &str, frame: &str, t0: f64, lines: Vec<Value>) -> Value {
    json!({
        "timestamp": time(t0),
        "frame_id": frame,
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame != "world",
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": lines,
        "triangles": [], "texts": [], "models": [],
    })
}

/// The scene at the first drawable row: every shape of the sketch in its body's frame.
fn scene(record: &Record, model: &Model, state: &[f64], t0: f64) -> Option<Value> {
    let sketch = Sketch::at(model.vehicle(), state).ok()?;
    let frames = frames(model, state);
    let at = |name: &str| frames.iter().find(|f| f.name == name);
    let in_frame = |name: &str, points: &[Vector2<f64>]| -> Vec<Vector2<f64>> {
        // `frames` names every body of this sketch; a name it lacks draws nothing.
        let Some(f) = at(name) else {
            return Vec::new();
        };
        points
            .iter()
            .map(|&p| local(p, f.position, f.heading))
            .collect()
    };
    let mut entities = Vec::new();
    let mut robot = vec![line(&in_frame("robot", &sketch.robot), true, 0.02, ROBOT)];
    for wheel in &sketch.driving_wheels {
        robot.push(line(&in_frame("robot", wheel), false, 0.05, WHEEL));
    }
    entities.push(entity("robot", "robot", t0, robot));
    for (i, trailer) in sketch.trailers.iter().enumerate() {
        let name = format!("trailer_{}", i + 1);
        let front = if i == 0 {
            "robot".to_string()
        } else {
            format!("trailer_{i}")
        };
        let mut lines = vec![
            line(
                &in_frame(&name, &trailer.outline),
                true,
                0.02,
                palette::trailer(i),
            ),
            // The drawbar: p → n is rigid in the trailer, the body in front → p in that body.
            line(
                &in_frame(&name, &trailer.drawbar[1..]),
                false,
                0.03,
                DRAWBAR,
            ),
        ];
        for wheel in &trailer.fixed_wheels {
            lines.push(line(&in_frame(&name, wheel), false, 0.05, WHEEL));
        }
        entities.push(entity(&name, &name, t0, lines));
        entities.push(entity(
            &format!("{name}_hitch_arm"),
            &front,
            t0,
            vec![line(
                &in_frame(&front, &trailer.drawbar[..2]),
                false,
                0.03,
                DRAWBAR,
            )],
        ));
        for (j, caster) in trailer.casters.iter().enumerate() {
            let frame = format!("caster_{}_{}", i + 1, j + 1);
            entities.push(entity(
                &frame,
                &frame,
                t0,
                vec![
                    line(
                        &in_frame(&frame, &[caster.kingpin, caster.contact]),
                        false,
                        0.015,
                        DRAWBAR,
                    ),
                    line(&in_frame(&frame, &caster.wheel), false, 0.04, WHEEL),
                ],
            ));
        }
    }
    if let (Some(xs), Some(ys)) = (record.column("x_ref"), record.column("y_ref")) {
        let points: Vec<Vector2<f64>> = xs
            .iter()
            .zip(ys)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(&x, &y)| Vector2::new(x, y))
            .collect();
        if !points.is_empty() {
            entities.push(entity(
                "reference",
                "world",
                t0,
                vec![line(&points, false, 0.015, REFERENCE)],
            ));
        }
    }
    Some(json!({"deletions": [], "entities": entities}))
}

const FRAME_TRANSFORM_SCHEMA: &str = r#"{"title":"foxglove.FrameTransform","description":"A transform between two reference frames in 3D space","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}"#;

const SCENE_UPDATE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","description":"An update to the entities displayed in a 3D scene (ttmr writes line primitives only)","type":"object","properties":{"deletions":{"type":"array","items":{"type":"object"}},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"arrows":{"type":"array"},"cubes":{"type":"array"},"spheres":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array","items":{"type":"object","properties":{"type":{"type":"integer","description":"0 line strip, 1 line loop, 2 line list"},"pose":{"type":"object"},"thickness":{"type":"number"},"scale_invariant":{"type":"boolean"},"points":{"type":"array","items":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}},"color":{"type":"object"},"colors":{"type":"array"},"indices":{"type":"array"}}}},"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

fn plot_schema(name: &str, fields: &[String]) -> String {
    let mut properties = serde_json::Map::new();
    properties.insert(
        "timestamp".into(),
        json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}),
    );
    properties.insert(
        "t".into(),
        json!({"type": "number", "description": "simulated time, s"}),
    );
    for field in fields {
        properties.insert(field.clone(), json!({"type": ["number", "null"]}));
    }
    json!({"title": name, "type": "object", "properties": properties}).to_string()
}

/// Writes the run as MCAP into `out` (a file opened for writing, or any seekable buffer).
pub fn write<W: Write + Seek>(
    record: &Record,
    model: &Model,
    out: W,
) -> Result<(), mcap::McapError> {
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(format!("ttmr {}", env!("CARGO_PKG_VERSION")));
    let mut writer = options.create(out)?;
    let metadata = BTreeMap::new();
    let tf_schema = writer.add_schema(
        "foxglove.FrameTransform",
        "jsonschema",
        FRAME_TRANSFORM_SCHEMA.as_bytes(),
    )?;
    let tf = writer.add_channel(tf_schema, "/tf", "json", &metadata)?;
    let scene_schema = writer.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        SCENE_UPDATE_SCHEMA.as_bytes(),
    )?;
    let scene_channel = writer.add_channel(scene_schema, "/scene", "json", &metadata)?;

    let trailers = model.vehicle().trailers.len();
    let mut plots = Vec::new();
    for (topic, schema, columns) in PLOTS {
        let names: Vec<String> = columns
            .iter()
            .flat_map(|c| {
                if *c == "hitch_angle" {
                    (0..trailers)
                        .map(|i| trailer_column(c, i))
                        .collect::<Vec<_>>()
                } else {
                    vec![c.to_string()]
                }
            })
            .filter(|name| record.column(name).is_some())
            .collect();
        if names.is_empty() {
            continue;
        }
        let id = writer.add_schema(schema, "jsonschema", plot_schema(schema, &names).as_bytes())?;
        let channel = writer.add_channel(id, topic, "json", &metadata)?;
        plots.push((channel, names));
    }

    let names = model.layout().names();
    let states: Option<Vec<&[f64]>> = names.iter().map(|n| record.column(n)).collect();
    let (Some(states), Some(t)) = (states, record.column("t")) else {
        writer.finish()?;
        return Ok(());
    };
    let mut sequence = 0u32;
    let mut message = |writer: &mut mcap::Writer<W>, channel: u16, t: f64, data: &Value| {
        sequence = sequence.wrapping_add(1);
        let nanos = (t * 1e9).round().max(0.0) as u64;
        writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence,
                log_time: nanos,
                publish_time: nanos,
            },
            data.to_string().as_bytes(),
        )
    };
    let mut state = vec![0.0; names.len()];
    let mut scene_written = false;
    for (row, &t_row) in t.iter().enumerate() {
        for (value, column) in state.iter_mut().zip(&states) {
            *value = column[row];
        }
        if state.iter().all(|v| v.is_finite()) {
            if !scene_written {
                if let Some(scene) = scene(record, model, &state, t_row) {
                    message(&mut writer, scene_channel, t_row, &scene)?;
                    scene_written = true;
                }
            }
            let frames = frames(model, &state);
            for frame in &frames {
                let (position, heading) = match frames.iter().find(|f| f.name == frame.parent) {
                    Some(parent) => (
                        local(frame.position, parent.position, parent.heading),
                        frame.heading - parent.heading,
                    ),
                    None => (frame.position, frame.heading),
                };
                let transform = json!({
                    "timestamp": time(t_row),
                    "parent_frame_id": frame.parent,
                    "child_frame_id": frame.name,
                    "translation": {"x": position.x, "y": position.y, "z": 0.0},
                    "rotation": yaw(heading),
                });
                message(&mut writer, tf, t_row, &transform)?;
            }
        }
        for (channel, columns) in &plots {
            let mut fields = serde_json::Map::new();
            fields.insert("timestamp".into(), time(t_row));
            fields.insert("t".into(), json!(t_row));
            for name in columns {
                let value = record.column(name).and_then(|c| c.get(row)).copied();
                fields.insert(name.clone(), json!(value.filter(|v| v.is_finite())));
            }
            message(&mut writer, *channel, t_row, &Value::Object(fields))?;
        }
    }
    writer.finish()?;
    Ok(())
}
