//! `[control]` → [`Controller`]: the command source, its saturation and the inner loop, every
//! key checked, every default taken from the `Default` impls of [`Limits`], [`InnerSettings`]
//! and [`KanayamaGains`]. Keys that do not apply to the `type` never get here: the parser
//! rejects them ([`ControlSpec`] has one variant per type).

use std::f64::consts::FRAC_PI_2;

use nalgebra::Vector2;

use crate::control::{Command, Controller, InnerSettings, Limits, Schedule};
use crate::error::{Error, Result};
use crate::kanayama::KanayamaGains;
use crate::mppi::MppiSettings;
use crate::reversing::{CascadeGains, LqrWeights};
use crate::scenario::{ControlSpec, LoopSpec, ScheduleSegment};
use crate::validate::setting;
use crate::vehicle::Robot;

/// The schedule of a torque-schedule (`torque`) or velocity-schedule.
fn build_schedule(segments: &[ScheduleSegment], torque: bool) -> Result<Schedule> {
    let (kind, key) = if torque {
        ("torque-schedule", "tau")
    } else {
        ("velocity-schedule", "v")
    };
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
        // Named only in an error: a schedule of many segments costs no strings.
        let field = || format!("control.segments[{i}]");
        if !(s.until.is_finite() && s.until > previous) {
            return Err(Error::invalid(
                format!("{}.until", field()),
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
                "{}.{other} does not apply to a {kind} (use {key})",
                field()
            )));
        }
        let Some(value) = value else {
            return Err(Error::scenario(format!(
                "{} needs {key} = [.., ..]",
                field()
            )));
        };
        if value.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("{}.{key}", field()),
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
    let positive = |v: f64| v > 0.0;
    let non_negative = |v: f64| v >= 0.0;
    let command = match spec {
        ControlSpec::TorqueSchedule { segments, .. } => {
            Command::Torque(build_schedule(segments, true)?)
        }
        ControlSpec::VelocitySchedule { segments, .. } => {
            Command::Velocity(build_schedule(segments, false)?)
        }
        ControlSpec::Kanayama {
            k_x,
            k_y,
            k_theta,
            track,
            ..
        } => Command::Kanayama {
            gains: kanayama_gains(*k_x, *k_y, *k_theta)?,
            track: track.unwrap_or_default(),
        },
        ControlSpec::HitchCascade {
            k_x,
            k_y,
            k_theta,
            hitch_gain,
            max_hitch_angle,
            ..
        } => {
            let defaults = CascadeGains::default();
            Command::HitchCascade(CascadeGains {
                path: kanayama_gains(*k_x, *k_y, *k_theta)?,
                hitch_gain: setting(
                    "control.hitch_gain",
                    *hitch_gain,
                    defaults.hitch_gain,
                    "must be > 0 1/s",
                    positive,
                )?,
                max_hitch_angle: hitch_limit(*max_hitch_angle, defaults.max_hitch_angle)?,
            })
        }
        ControlSpec::Lqr {
            q_position,
            q_heading,
            q_hitch,
            r_speed,
            r_yaw_rate,
            max_hitch_angle,
            ..
        } => {
            let defaults = LqrWeights::default();
            Command::Lqr {
                weights: LqrWeights {
                    position: setting(
                        "control.q_position",
                        *q_position,
                        defaults.position,
                        "must be > 0 1/m²",
                        positive,
                    )?,
                    heading: setting(
                        "control.q_heading",
                        *q_heading,
                        defaults.heading,
                        "must be ≥ 0 1/rad²",
                        non_negative,
                    )?,
                    hitch: setting(
                        "control.q_hitch",
                        *q_hitch,
                        defaults.hitch,
                        "must be ≥ 0 1/rad²",
                        non_negative,
                    )?,
                    speed: setting(
                        "control.r_speed",
                        *r_speed,
                        defaults.speed,
                        "must be > 0 s²/m²",
                        positive,
                    )?,
                    yaw_rate: setting(
                        "control.r_yaw_rate",
                        *r_yaw_rate,
                        defaults.yaw_rate,
                        "must be > 0 s²/rad²",
                        positive,
                    )?,
                    max_hitch_angle: hitch_limit(*max_hitch_angle, defaults.max_hitch_angle)?,
                },
                reverse: false, // set from the reference when the scenario is resolved
            }
        }
        // The planner sets the command at every planning step.
        ControlSpec::Mppi { .. } => Command::Planned(Vector2::zeros()),
    };
    let (limits, inner) = match spec {
        ControlSpec::Kanayama { control_loop, .. }
        | ControlSpec::VelocitySchedule { control_loop, .. }
        | ControlSpec::HitchCascade { control_loop, .. }
        | ControlSpec::Lqr { control_loop, .. }
        | ControlSpec::Mppi { control_loop, .. } => {
            (limits(control_loop)?, inner_loop(control_loop)?)
        }
        // Open-loop torques are applied as written unless a limit is given.
        ControlSpec::TorqueSchedule { max_torque, .. } => (
            Limits::default(),
            InnerSettings {
                max_torque: match max_torque {
                    None => f64::INFINITY,
                    Some(limit) => setting(
                        "control.max_torque",
                        Some(*limit),
                        *limit,
                        "must be > 0 N·m",
                        positive,
                    )?,
                },
                ..InnerSettings::default()
            },
        ),
    };
    Ok(Controller::new(command, limits, inner, dt, believed_robot))
}

/// The planner of `[control] type = "mppi"` (None for every other type), its planning step a
/// whole multiple of the control tick `dt`.
pub(crate) fn build_planner(spec: &ControlSpec, dt: f64) -> Result<Option<MppiSettings>> {
    let ControlSpec::Mppi {
        samples,
        horizon,
        step,
        temperature,
        noise,
        noise_correlation,
        seed,
        q_position,
        q_heading,
        q_hitch,
        collision_cost,
        terminal_weight,
        smoothing,
        max_hitch_angle,
        obstacles,
        ..
    } = spec
    else {
        return Ok(None);
    };
    let defaults = MppiSettings::default();
    let settings = MppiSettings {
        samples: match samples {
            None => defaults.samples,
            Some(n) => usize::try_from(*n).unwrap_or(usize::MAX),
        },
        horizon: horizon.unwrap_or(defaults.horizon),
        step: step.unwrap_or(defaults.step),
        temperature: temperature.unwrap_or(defaults.temperature),
        noise: noise.unwrap_or(defaults.noise),
        correlation: noise_correlation.unwrap_or(defaults.correlation),
        seed: seed.unwrap_or(defaults.seed),
        position: q_position.unwrap_or(defaults.position),
        heading: q_heading.unwrap_or(defaults.heading),
        hitch: q_hitch.unwrap_or(defaults.hitch),
        collision: collision_cost.unwrap_or(defaults.collision),
        terminal: terminal_weight.unwrap_or(defaults.terminal),
        smoothing: smoothing.unwrap_or(defaults.smoothing),
        max_hitch_angle: max_hitch_angle.unwrap_or(defaults.max_hitch_angle),
        obstacles: obstacles
            .iter()
            .flatten()
            .map(|polygon| polygon.iter().map(|&[x, y]| Vector2::new(x, y)).collect())
            .collect(),
    };
    settings.validate()?;
    let ticks = settings.step / dt;
    if (ticks - ticks.round()).abs() > 1e-6 * ticks || ticks.round() < 1.0 {
        return Err(Error::invalid(
            "control.step",
            settings.step,
            format!("must be a whole multiple of integrator.dt = {dt} s"),
        ));
    }
    Ok(Some(settings))
}

/// The Kanayama gains of `[control]` (kanayama, and the outer loop of hitch-cascade).
fn kanayama_gains(
    k_x: Option<f64>,
    k_y: Option<f64>,
    k_theta: Option<f64>,
) -> Result<KanayamaGains> {
    let non_negative = |v: f64| v >= 0.0;
    let gains = KanayamaGains::default();
    Ok(KanayamaGains {
        k_x: setting(
            "control.k_x",
            k_x,
            gains.k_x,
            "must be ≥ 0 1/s",
            non_negative,
        )?,
        k_y: setting(
            "control.k_y",
            k_y,
            gains.k_y,
            "must be ≥ 0 1/m²",
            non_negative,
        )?,
        k_theta: setting(
            "control.k_theta",
            k_theta,
            gains.k_theta,
            "must be ≥ 0 1/m",
            non_negative,
        )?,
    })
}

/// `control.max_hitch_angle`: in (0, π/2] rad.
fn hitch_limit(value: Option<f64>, default: f64) -> Result<f64> {
    setting(
        "control.max_hitch_angle",
        value,
        default,
        "must be in (0, π/2] rad",
        |v| v > 0.0 && v <= FRAC_PI_2,
    )
}

/// The command saturation of `[control]`.
fn limits(spec: &LoopSpec) -> Result<Limits> {
    let positive = |v: f64| v > 0.0;
    let defaults = Limits::default();
    Ok(Limits {
        max_speed: setting(
            "control.max_speed",
            spec.max_speed,
            defaults.max_speed,
            "must be > 0 m/s",
            positive,
        )?,
        max_yaw_rate: setting(
            "control.max_yaw_rate",
            spec.max_yaw_rate,
            defaults.max_yaw_rate,
            "must be > 0 rad/s",
            positive,
        )?,
        max_wheel_speed: setting(
            "control.max_wheel_speed",
            spec.max_wheel_speed,
            defaults.max_wheel_speed,
            "must be > 0 rad/s",
            positive,
        )?,
    })
}

/// The inner loop of `[control]`.
fn inner_loop(spec: &LoopSpec) -> Result<InnerSettings> {
    let positive = |v: f64| v > 0.0;
    let non_negative = |v: f64| v >= 0.0;
    let defaults = InnerSettings::default();
    Ok(InnerSettings {
        kind: spec.inner.unwrap_or_default(),
        bandwidth: setting(
            "control.bandwidth",
            spec.bandwidth,
            defaults.bandwidth,
            "must be > 0 1/s",
            positive,
        )?,
        compensate_swivel: spec.compensate_swivel.unwrap_or(defaults.compensate_swivel),
        kp: setting(
            "control.kp",
            spec.kp,
            defaults.kp,
            "must be ≥ 0 N·m·s/rad",
            non_negative,
        )?,
        ki: setting(
            "control.ki",
            spec.ki,
            defaults.ki,
            "must be ≥ 0 N·m/rad",
            non_negative,
        )?,
        max_torque: setting(
            "control.max_torque",
            spec.max_torque,
            defaults.max_torque,
            "must be > 0 N·m",
            positive,
        )?,
    })
}
