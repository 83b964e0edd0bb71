//! `[reference]` → [`Reference`]: every key checked, every default filled.

use crate::error::{Error, Result};
use crate::reference::{Reference, ReferenceRow, SpeedProfile, Travel};
use crate::scenario::{ReferenceKind, ReferenceSpec};
use crate::validate::{required, setting};

use super::keys::{check_keys, serde_name, set_keys};

pub(crate) fn build_reference(spec: &ReferenceSpec) -> Result<Reference> {
    let kind = serde_name(&spec.kind);
    let keys = set_keys(spec);
    let motion = ["start", "heading", "speed", "accel"];
    let allowed: Vec<&str> = match spec.kind {
        ReferenceKind::Circle => [&motion[..], &["radius", "direction"]].concat(),
        ReferenceKind::FigureEight => [&motion[..], &["radius"]].concat(),
        ReferenceKind::Waypoints => vec!["points", "corner_radius", "closed", "speed", "accel"],
        ReferenceKind::LaneChange => [&motion[..], &["lead", "length", "offset"]].concat(),
        ReferenceKind::Line | ReferenceKind::ReverseLine => motion.to_vec(),
        ReferenceKind::Csv => vec!["file", "rows"],
    };
    check_keys("reference", &kind, &keys, &allowed)?;
    let [x0, y0] = spec.start.unwrap_or([0.0, 0.0]);
    if !(x0.is_finite() && y0.is_finite()) {
        return Err(Error::invalid(
            "reference.start",
            format!("[{x0}, {y0}]"),
            "must be finite",
        ));
    }
    let heading = setting(
        "reference.heading",
        spec.heading,
        0.0,
        "must be finite (rad)",
        |_| true,
    )?;
    let profile = SpeedProfile {
        speed: setting("reference.speed", spec.speed, 0.5, "must be > 0 m/s", |v| {
            v > 0.0
        })?,
        accel: setting(
            "reference.accel",
            spec.accel,
            0.0,
            "must be ≥ 0 m/s²",
            |v| v >= 0.0,
        )?,
    };
    Ok(match spec.kind {
        ReferenceKind::Circle => {
            let radius = required(
                "reference.radius",
                spec.radius,
                &kind,
                "must be > 0 m",
                |r| r > 0.0,
            )?;
            Reference::circle(
                x0,
                y0,
                heading,
                radius,
                spec.direction.unwrap_or_default(),
                profile,
            )
        }
        ReferenceKind::FigureEight => {
            let radius = required(
                "reference.radius",
                spec.radius,
                &kind,
                "must be > 0 m",
                |r| r > 0.0,
            )?;
            Reference::figure_eight(x0, y0, heading, radius, profile)
        }
        ReferenceKind::Waypoints => {
            let Some(points) = &spec.points else {
                return Err(Error::scenario(
                    "reference.points is required for type \"waypoints\"",
                ));
            };
            if points.iter().flatten().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    "reference.points",
                    format!("{points:?}"),
                    "must be finite",
                ));
            }
            let radius = setting(
                "reference.corner_radius",
                spec.corner_radius,
                0.5,
                "must be > 0 m",
                |r| r > 0.0,
            )?;
            Reference::waypoints(points, radius, spec.closed.unwrap_or(false), profile)?
        }
        ReferenceKind::LaneChange => {
            let lead = setting("reference.lead", spec.lead, 2.0, "must be ≥ 0 m", |v| {
                v >= 0.0
            })?;
            let length = setting("reference.length", spec.length, 6.0, "must be > 0 m", |v| {
                v > 0.0
            })?;
            let offset = setting(
                "reference.offset",
                spec.offset,
                1.5,
                "must be finite",
                |_| true,
            )?;
            Reference::lane_change(x0, y0, heading, lead, length, offset, profile)?
        }
        ReferenceKind::Line => Reference::line(x0, y0, heading, profile, Travel::Forward),
        ReferenceKind::ReverseLine => Reference::line(x0, y0, heading, profile, Travel::Reverse),
        ReferenceKind::Csv => {
            let Some(rows) = &spec.rows else {
                return Err(Error::scenario(
                    "reference: type = \"csv\" needs file = \"path.csv\" (loaded by the front end)",
                ));
            };
            let mut parsed = Vec::with_capacity(rows.len());
            for (i, row) in rows.iter().enumerate() {
                if row.len() < 3 || row[..3].iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid(
                        "reference.file",
                        format!("row {}: {row:?}", i + 1),
                        "t, x, y must be finite numbers",
                    ));
                }
                let opt = |j: usize| row.get(j).copied().filter(|v| v.is_finite());
                parsed.push(ReferenceRow {
                    t: row[0],
                    x: row[1],
                    y: row[2],
                    theta: opt(3),
                    v: opt(4),
                    omega: opt(5),
                });
            }
            Reference::from_rows(&parsed)?
        }
    })
}
