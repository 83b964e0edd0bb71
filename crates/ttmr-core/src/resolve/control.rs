//! `[control]` → [`Controller`]: the command source, its saturation and the inner loop, every
//! key checked, every default taken from the `Default` impls of [`Limits`], [`InnerSettings`]
//! and [`KanayamaGains`].

use nalgebra::Vector2;

use crate::control::{Command, Controller, InnerLoop, InnerSettings, Limits, Schedule};
use crate::error::{Error, Result};
use crate::kanayama::KanayamaGains;
use crate::scenario::{ControlKind, ControlSpec};
use crate::validate::setting;
use crate::vehicle::Robot;

use super::keys::{check_keys, serde_name, set_keys};

/// The schedule of a torque-schedule (`torque`) or velocity-schedule.
fn build_schedule(spec: &ControlSpec, torque: bool) -> Result<Schedule> {
    let (kind, key) = if torque {
        ("torque-schedule", "tau")
    } else {
        ("velocity-schedule", "v")
    };
    let segments = spec.segments.as_deref().unwrap_or(&[]);
    if segments.is_empty() {
        return Err(Error::invalid(
            "control.segments",
            "[]",
            format!("a {kind} needs at least one segment, e.g. segments = [{{ until = 3.0, {key} = [1.0, 1.0] }}]"),
        ));
    }
    let mut schedule = Schedule {
        until: vec![],
        values: vec![],
    };
    let mut previous = 0.0;
    for (i, s) in segments.iter().enumerate() {
        let field = format!("control.segments[{i}]");
        if !(s.until.is_finite() && s.until > previous) {
            return Err(Error::invalid(
                format!("{field}.until"),
                s.until,
                format!("must be finite and greater than the previous end ({previous} s)"),
            ));
        }
        let (value, other) = if torque {
            (s.tau, s.v.map(|_| "v"))
        } else {
            (s.v, s.tau.map(|_| "tau"))
        };
        if let Some(other) = other {
            return Err(Error::scenario(format!(
                "{field}.{other} does not apply to a {kind} (use {key})"
            )));
        }
        let Some(value) = value else {
            return Err(Error::scenario(format!("{field} needs {key} = [.., ..]")));
        };
        if value.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("{field}.{key}"),
                format!("{value:?}"),
                "must be finite",
            ));
        }
        schedule.until.push(s.until);
        schedule.values.push(Vector2::new(value[0], value[1]));
        previous = s.until;
    }
    Ok(schedule)
}

/// The controller of `[control]`, sampled every `dt` seconds, with the wheel geometry of
/// `believed_robot` (the nominal robot, or one with a mismatched wheel radius).
pub(crate) fn build_controller(
    spec: &ControlSpec,
    dt: f64,
    believed_robot: &Robot,
) -> Result<Controller> {
    let kind = serde_name(&spec.kind);
    let keys = set_keys(spec);
    let limits_keys = ["max_speed", "max_yaw_rate", "max_wheel_speed"];
    let inner_keys = [
        "inner",
        "bandwidth",
        "compensate_swivel",
        "kp",
        "ki",
        "max_torque",
    ];
    let allowed: Vec<&str> = match spec.kind {
        ControlKind::Kanayama => [
            &["k_x", "k_y", "k_theta", "track"][..],
            &limits_keys,
            &inner_keys,
        ]
        .concat(),
        ControlKind::VelocitySchedule => [&["segments"][..], &limits_keys, &inner_keys].concat(),
        ControlKind::TorqueSchedule => vec!["segments", "max_torque"],
    };
    check_keys("control", &kind, &keys, &allowed)?;
    let inner_kind = spec.inner.unwrap_or_default();
    let inner_name = serde_name(&inner_kind);
    let inner_only = |key: &str, applies: bool| -> Result<()> {
        if keys.iter().any(|k| k == key) && !applies {
            return Err(Error::scenario(format!(
                "control.{key} does not apply to inner = {inner_name:?}"
            )));
        }
        Ok(())
    };
    inner_only("bandwidth", inner_kind == InnerLoop::ComputedTorque)?;
    inner_only("compensate_swivel", inner_kind == InnerLoop::ComputedTorque)?;
    inner_only("kp", inner_kind == InnerLoop::Pi)?;
    inner_only("ki", inner_kind == InnerLoop::Pi)?;
    let positive = |v: f64| v > 0.0;
    let non_negative = |v: f64| v >= 0.0;
    let gains = KanayamaGains::default();
    let command = match spec.kind {
        ControlKind::TorqueSchedule => Command::Torque(build_schedule(spec, true)?),
        ControlKind::VelocitySchedule => Command::Velocity(build_schedule(spec, false)?),
        ControlKind::Kanayama => Command::Kanayama {
            gains: KanayamaGains {
                k_x: setting(
                    "control.k_x",
                    spec.k_x,
                    gains.k_x,
                    "must be ≥ 0 1/s",
                    non_negative,
                )?,
                k_y: setting(
                    "control.k_y",
                    spec.k_y,
                    gains.k_y,
                    "must be ≥ 0 1/m²",
                    non_negative,
                )?,
                k_theta: setting(
                    "control.k_theta",
                    spec.k_theta,
                    gains.k_theta,
                    "must be ≥ 0 1/m",
                    non_negative,
                )?,
            },
            track: spec.track.unwrap_or_default(),
        },
    };
    let limits = Limits::default();
    let limits = Limits {
        max_speed: setting(
            "control.max_speed",
            spec.max_speed,
            limits.max_speed,
            "must be > 0 m/s",
            positive,
        )?,
        max_yaw_rate: setting(
            "control.max_yaw_rate",
            spec.max_yaw_rate,
            limits.max_yaw_rate,
            "must be > 0 rad/s",
            positive,
        )?,
        max_wheel_speed: setting(
            "control.max_wheel_speed",
            spec.max_wheel_speed,
            limits.max_wheel_speed,
            "must be > 0 rad/s",
            positive,
        )?,
    };
    let inner = InnerSettings::default();
    let inner = InnerSettings {
        kind: inner_kind,
        bandwidth: setting(
            "control.bandwidth",
            spec.bandwidth,
            inner.bandwidth,
            "must be > 0 1/s",
            positive,
        )?,
        compensate_swivel: spec.compensate_swivel.unwrap_or(inner.compensate_swivel),
        kp: setting(
            "control.kp",
            spec.kp,
            inner.kp,
            "must be ≥ 0 N·m·s/rad",
            non_negative,
        )?,
        ki: setting(
            "control.ki",
            spec.ki,
            inner.ki,
            "must be ≥ 0 N·m/rad",
            non_negative,
        )?,
        // Open-loop torques are applied as written unless a limit is given.
        max_torque: match (spec.kind, spec.max_torque) {
            (ControlKind::TorqueSchedule, None) => f64::INFINITY,
            _ => setting(
                "control.max_torque",
                spec.max_torque,
                inner.max_torque,
                "must be > 0 N·m",
                positive,
            )?,
        },
    };
    Ok(Controller::new(command, limits, inner, dt, believed_robot))
}
