//! A run: scenario → vehicle + model + controller + reference → integrator → [`Record`].
//!
//! The controller is sampled every `integrator.dt` (zero-order hold); between ticks the plant is
//! integrated by one RK4 step or adaptively by Dormand–Prince (restarted at each tick because the
//! input jumps there). A jackknife (|Δθ| beyond the limit) stops the run with an event located by
//! the DP5 root finder on the dense output (RK4: linear interpolation between ticks).

use std::ops::ControlFlow;
use std::time::Instant;

use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::control::{Command, Controller, InnerSettings, Limits, Schedule, TrackedPoses};
use crate::energy::kinetic_energy;
use crate::integrate::{rk4_step_from, Dopri5, Dopri5Settings};
use crate::kanayama::{KanayamaGains, TrackingError};
use crate::model::{Dynamics, Model};
use crate::reference::{Reference, ReferenceRow, SpeedProfile};
use crate::scenario::{
    ControlKind, ControlSpec, Direction, InnerLoop, Method, ReferenceKind, ReferenceSpec, Scenario,
    Track,
};
use crate::state::{State, STATE_CAPACITY, THETA_Q, X_N, Y_N};
use crate::vehicle::Vehicle;
use crate::{Error, Result};

/// Something that happened during a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// `jackknife`.
    pub kind: String,
    /// When, s.
    pub t: f64,
    /// Which trailer (1-based) and the angle.
    pub detail: String,
}

/// Metrics of a run (the CLI's summary.json). Metrics that do not apply are `None` (null).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Requested end time, s.
    pub t_end: f64,
    /// Time reached (earlier than t_end after an event), s.
    pub t_reached: f64,
    /// Wall-clock time of the simulation, s.
    pub wall_time_s: f64,
    /// Control ticks simulated.
    pub ticks: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// RMS of the tracked body's position error √(e_x² + e_y²), m.
    pub rms_tracking_error: Option<f64>,
    /// Max of the tracked body's position error, m.
    pub max_tracking_error: Option<f64>,
    /// RMS distance of q from the reference path, m.
    pub robot_path_error_rms: Option<f64>,
    /// Max distance of q from the reference path, m.
    pub robot_path_error_max: Option<f64>,
    /// RMS distance of the (first) trailer's n from the reference path, m.
    pub trailer_path_error_rms: Option<f64>,
    /// Max distance of n from the reference path, m.
    pub trailer_path_error_max: Option<f64>,
    /// Max |Δθ| over all hitches, rad.
    pub max_abs_hitch_angle: f64,
    /// Max |τ̄_d| per component [force N, moment N·m].
    pub max_abs_tau_d: [f64; 2],
    /// Peak |τ| per wheel [left, right], N·m (None for kinematic runs).
    pub peak_abs_torque: Option<[f64; 2]>,
    /// ∫ (B̄τ)·v dt: energy the motors supplied, J.
    pub energy_supplied: Option<f64>,
    /// Kinetic energy at the end, J.
    pub final_kinetic_energy: f64,
    /// Events (jackknife).
    pub events: Vec<Event>,
}

/// The recorded trajectory: named columns of equal length (the CLI's trajectory.csv).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Record {
    /// Column names, in CSV order.
    pub columns: Vec<String>,
    /// One vector per column.
    pub data: Vec<Vec<f64>>,
    /// Metrics.
    pub summary: Summary,
}

impl Record {
    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|i| self.data[i].as_slice())
    }

    /// Number of recorded samples.
    pub fn len(&self) -> usize {
        self.data.first().map(|c| c.len()).unwrap_or(0)
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A ready-to-run simulation built from a [`Scenario`].
#[derive(Debug, Clone)]
pub struct Simulation {
    name: String,
    plant: Model,
    controller_model: Model,
    controller: Controller,
    reference: Option<Reference>,
    method: Method,
    dt: f64,
    rtol: f64,
    atol: f64,
    t_end: f64,
    jackknife_angle: f64,
    record_every: u64,
    initial: State,
    torque_noise: f64,
    torque_bias: Vector2<f64>,
    noise_seed: u64,
}

fn number(
    field: &str,
    value: Option<f64>,
    default: f64,
    rule: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<f64> {
    let v = value.unwrap_or(default);
    if v.is_finite() && ok(v) {
        Ok(v)
    } else {
        Err(Error::invalid(field, v, rule))
    }
}

fn required(
    field: &str,
    value: Option<f64>,
    kind: &str,
    rule: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<f64> {
    let Some(v) = value else {
        return Err(Error::scenario(format!(
            "{field} is required for type {kind:?}"
        )));
    };
    number(field, Some(v), v, rule, ok)
}

/// Keys of a flat table that are set, for "does not apply" errors.
fn set_keys<T: Serialize>(table: &T) -> Vec<String> {
    match toml::Value::try_from(table) {
        Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

fn check_keys(section: &str, kind: &str, keys: &[String], allowed: &[&str]) -> Result<()> {
    for key in keys {
        if key != "type" && !allowed.contains(&key.as_str()) {
            return Err(Error::scenario(format!(
                "{section}.{key} does not apply to type {kind:?} (its keys: {})",
                allowed.join(", ")
            )));
        }
    }
    Ok(())
}

fn build_reference(spec: &ReferenceSpec) -> Result<Reference> {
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
    let heading = number(
        "reference.heading",
        spec.heading,
        0.0,
        "must be finite (rad)",
        |_| true,
    )?;
    let profile = SpeedProfile {
        speed: number("reference.speed", spec.speed, 0.5, "must be > 0 m/s", |v| {
            v > 0.0
        })?,
        accel: number(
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
            let left = spec.direction.unwrap_or_default() == Direction::Left;
            Reference::circle(x0, y0, heading, radius, left, profile)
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
            let radius = number(
                "reference.corner_radius",
                spec.corner_radius,
                0.5,
                "must be > 0 m",
                |r| r > 0.0,
            )?;
            Reference::waypoints(points, radius, spec.closed.unwrap_or(false), profile)?
        }
        ReferenceKind::LaneChange => {
            let lead = number("reference.lead", spec.lead, 2.0, "must be ≥ 0 m", |v| {
                v >= 0.0
            })?;
            let length = number("reference.length", spec.length, 6.0, "must be > 0 m", |v| {
                v > 0.0
            })?;
            let offset = number(
                "reference.offset",
                spec.offset,
                1.5,
                "must be finite",
                |_| true,
            )?;
            Reference::lane_change(x0, y0, heading, lead, length, offset, profile)?
        }
        ReferenceKind::Line => Reference::line(x0, y0, heading, profile, false),
        ReferenceKind::ReverseLine => Reference::line(x0, y0, heading, profile, true),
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

fn serde_name<T: Serialize>(value: &T) -> String {
    match toml::Value::try_from(value) {
        Ok(toml::Value::String(s)) => s,
        _ => String::new(),
    }
}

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

fn build_controller(
    spec: &ControlSpec,
    dt: f64,
    vehicle: &Vehicle,
    wheel_radius_factor: f64,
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
    let command = match spec.kind {
        ControlKind::TorqueSchedule => Command::Torque(build_schedule(spec, true)?),
        ControlKind::VelocitySchedule => Command::Velocity(build_schedule(spec, false)?),
        ControlKind::Kanayama => Command::Kanayama {
            gains: KanayamaGains {
                k_x: number(
                    "control.k_x",
                    spec.k_x,
                    KanayamaGains::default().k_x,
                    "must be ≥ 0 1/s",
                    |v| v >= 0.0,
                )?,
                k_y: number(
                    "control.k_y",
                    spec.k_y,
                    KanayamaGains::default().k_y,
                    "must be ≥ 0 1/m²",
                    |v| v >= 0.0,
                )?,
                k_theta: number(
                    "control.k_theta",
                    spec.k_theta,
                    KanayamaGains::default().k_theta,
                    "must be ≥ 0 1/m",
                    |v| v >= 0.0,
                )?,
            },
            track: spec.track.unwrap_or_default(),
        },
    };
    Ok(Controller {
        command,
        limits: Limits {
            max_speed: number(
                "control.max_speed",
                spec.max_speed,
                1.5,
                "must be > 0 m/s",
                positive,
            )?,
            max_yaw_rate: number(
                "control.max_yaw_rate",
                spec.max_yaw_rate,
                3.0,
                "must be > 0 rad/s",
                positive,
            )?,
            max_wheel_speed: number(
                "control.max_wheel_speed",
                spec.max_wheel_speed,
                20.0,
                "must be > 0 rad/s",
                positive,
            )?,
        },
        inner: InnerSettings {
            kind: inner_kind,
            bandwidth: number(
                "control.bandwidth",
                spec.bandwidth,
                20.0,
                "must be > 0 1/s",
                positive,
            )?,
            compensate_swivel: spec.compensate_swivel.unwrap_or(true),
            kp: number(
                "control.kp",
                spec.kp,
                10.0,
                "must be ≥ 0 N·m·s/rad",
                |v| v >= 0.0,
            )?,
            ki: number(
                "control.ki",
                spec.ki,
                100.0,
                "must be ≥ 0 N·m/rad",
                |v| v >= 0.0,
            )?,
            // Open-loop torques are applied as written unless a limit is given.
            max_torque: match (spec.kind, spec.max_torque) {
                (ControlKind::TorqueSchedule, None) => f64::INFINITY,
                _ => number(
                    "control.max_torque",
                    spec.max_torque,
                    30.0,
                    "must be > 0 N·m",
                    positive,
                )?,
            },
        },
        period: dt,
        integral: Vector2::zeros(),
        model_wheel_radius: vehicle.robot.wheel_radius * wheel_radius_factor,
        model_wheel_separation: vehicle.robot.wheel_separation,
    })
}

impl Simulation {
    /// Builds a run from a scenario whose referenced files are already loaded
    /// ([`Scenario::resolve`]); every inconsistency is reported before anything runs.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let name = scenario
            .name
            .clone()
            .unwrap_or_else(|| "scenario".to_string());
        let vehicle = scenario.vehicle.build()?;
        let model_spec = scenario.model;
        let disturbance = scenario.disturbance.unwrap_or_default();
        let integ = scenario.integrator;
        let dt = number(
            "integrator.dt",
            Some(integ.dt),
            integ.dt,
            "must be > 0 s",
            |v| v > 0.0,
        )?;
        let rtol = number(
            "integrator.rtol",
            Some(integ.rtol),
            integ.rtol,
            "must be > 0",
            |v| v > 0.0,
        )?;
        let atol = number(
            "integrator.atol",
            Some(integ.atol),
            integ.atol,
            "must be > 0",
            |v| v > 0.0,
        )?;
        let mismatch = number(
            "disturbance.wheel_radius_mismatch",
            Some(disturbance.wheel_radius_mismatch),
            0.0,
            "must be > −1",
            |v| v > -1.0,
        )?;
        for (field, value) in [
            ("disturbance.torque_noise", disturbance.torque_noise),
            ("disturbance.payload_mass", disturbance.payload_mass),
        ] {
            number(field, Some(value), value, "must be ≥ 0", |v| v >= 0.0)?;
        }
        for (field, value) in [
            ("disturbance.payload_offset", disturbance.payload_offset),
            ("disturbance.torque_bias[0]", disturbance.torque_bias[0]),
            ("disturbance.torque_bias[1]", disturbance.torque_bias[1]),
        ] {
            number(field, Some(value), value, "must be finite", |_| true)?;
        }

        // The plant carries the payload; the controller's model is the nominal vehicle with the
        // wheel radius it believes in.
        let mut plant_vehicle = vehicle.clone();
        if disturbance.payload_mass > 0.0 {
            let t = &mut plant_vehicle.trailers[0];
            let (m0, m1) = (t.body_mass, disturbance.payload_mass);
            let com = (m0 * t.com_offset + m1 * disturbance.payload_offset) / (m0 + m1);
            t.body_inertia +=
                m0 * (t.com_offset - com).powi(2) + m1 * (disturbance.payload_offset - com).powi(2);
            t.body_mass = m0 + m1;
            t.com_offset = com;
        }
        let mut controller_vehicle = vehicle.clone();
        controller_vehicle.robot.wheel_radius *= 1.0 + mismatch;
        let plant = Model::new(
            plant_vehicle,
            model_spec.dynamics,
            model_spec.swivel_disturbance,
        )?;
        let controller_model = Model::new(
            controller_vehicle,
            model_spec.dynamics,
            model_spec.swivel_disturbance,
        )?;

        let reference = scenario
            .reference
            .as_ref()
            .map(build_reference)
            .transpose()?;
        let controller = build_controller(&scenario.control, dt, &vehicle, 1.0 + mismatch)?;
        match (&controller.command, &reference) {
            (Command::Kanayama { .. }, None) => {
                return Err(Error::scenario(
                    "control: type = \"kanayama\" needs a [reference] (or use a torque-schedule / velocity-schedule)",
                ))
            }
            (Command::Torque(_), _) if model_spec.dynamics == Dynamics::Kinematic => {
                return Err(Error::scenario(
                    "model.dynamics = \"kinematic\" needs a velocity command (control type kanayama or \
                     velocity-schedule), not a torque-schedule",
                ))
            }
            _ => {}
        }
        let schedule_end = match &controller.command {
            Command::Torque(s) | Command::Velocity(s) => Some(s.end()),
            Command::Kanayama { .. } => None,
        };
        let t_end = number(
            "stop.t_end",
            scenario.stop.t_end,
            schedule_end.unwrap_or(20.0),
            "must be > 0 s",
            |v| v > 0.0,
        )?;
        let jackknife_angle = number(
            "stop.jackknife_angle",
            scenario.stop.jackknife_angle,
            std::f64::consts::FRAC_PI_2,
            "must be in (0, π] rad",
            |v| v > 0.0 && v <= std::f64::consts::PI,
        )?;
        let rate = number(
            "output.rate_hz",
            Some(scenario.output.rate_hz),
            50.0,
            "must be > 0 Hz",
            |v| v > 0.0,
        )?;
        let ticks_per_sample = 1.0 / (rate * dt);
        let record_every = ticks_per_sample.round().max(1.0);
        if (ticks_per_sample - record_every).abs() > 1e-6 * ticks_per_sample {
            return Err(Error::invalid(
                "output.rate_hz",
                rate,
                format!("1/rate_hz must be a whole multiple of integrator.dt = {dt} s"),
            ));
        }
        let track = match &controller.command {
            Command::Kanayama { track, .. } => *track,
            _ => Track::Robot,
        };
        let initial = initial_state(scenario, &plant, reference.as_ref(), track)?;
        Ok(Simulation {
            name,
            plant,
            controller_model,
            controller,
            reference,
            method: integ.method,
            dt,
            rtol,
            atol,
            t_end,
            jackknife_angle,
            record_every: record_every as u64,
            initial,
            torque_noise: disturbance.torque_noise,
            torque_bias: Vector2::new(disturbance.torque_bias[0], disturbance.torque_bias[1]),
            noise_seed: disturbance.seed,
        })
    }

    /// The plant model.
    pub fn model(&self) -> &Model {
        &self.plant
    }

    /// The initial state (layout order).
    pub fn initial_state(&self) -> &[f64] {
        &self.initial.as_slice()[..self.plant.layout().len()]
    }

    /// End time, s.
    pub fn t_end(&self) -> f64 {
        self.t_end
    }

    /// The command saturation in force (`[control]` limits with their defaults filled).
    pub fn limits(&self) -> &Limits {
        &self.controller.limits
    }

    /// The inner-loop settings in force (`[control]` with its defaults filled).
    pub fn inner_settings(&self) -> &InnerSettings {
        &self.controller.inner
    }

    /// |Δθ| that stops the run with a jackknife event, rad.
    pub fn jackknife_angle(&self) -> f64 {
        self.jackknife_angle
    }

    /// The reference, if any.
    pub fn reference(&self) -> Option<&Reference> {
        self.reference.as_ref()
    }

    /// The controller as built from `[control]` (for the embedding stepper).
    pub(crate) fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Runs to the end (or an event).
    pub fn run(&self) -> Result<Record> {
        self.run_with_progress(&mut |_| ControlFlow::Continue(()))
    }

    /// Runs, calling `progress(t)` after every control tick; a `ControlFlow::Break` from it stops
    /// the run with [`Error::Interrupted`] (how Ctrl-C reaches a run).
    pub fn run_with_progress(
        &self,
        progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
    ) -> Result<Record> {
        // The state vector sized to the layout for the one-trailer layouts (8, 10 and 11
        // components: the integrators' vector arithmetic is a third of the 29-slot capacity's).
        let layout = self.plant.layout();
        match (layout.speeds, layout.len()) {
            (2, 8) => self.run_u::<2, 8>(progress),
            (2, 10) => self.run_u::<2, 10>(progress),
            (3, 11) => self.run_u::<3, 11>(progress),
            (2, _) => self.run_u::<2, STATE_CAPACITY>(progress),
            (3, _) => self.run_u::<3, STATE_CAPACITY>(progress),
            (4, _) => self.run_u::<4, STATE_CAPACITY>(progress),
            (5, _) => self.run_u::<5, STATE_CAPACITY>(progress),
            _ => self.run_u::<6, STATE_CAPACITY>(progress),
        }
    }

    fn columns(&self) -> Vec<String> {
        let layout = self.plant.layout();
        let mut c: Vec<String> = [
            "t",
            "x_q",
            "y_q",
            "theta_q",
            "x_n",
            "y_n",
            "theta_n",
            "hitch_angle",
        ]
        .map(String::from)
        .to_vec();
        for i in 2..=layout.trailers {
            c.extend([
                format!("x_n{i}"),
                format!("y_n{i}"),
                format!("theta_n{i}"),
                format!("hitch_angle_{i}"),
            ]);
        }
        for j in 1..=layout.casters {
            c.push(format!("psi_{j}"));
        }
        c.extend(["v_q", "omega_q"].map(String::from));
        for i in 0..layout.trailers {
            if layout.free_yaw[i] {
                c.push(if layout.trailers == 1 {
                    "omega_n".into()
                } else {
                    format!("omega_n{}", i + 1)
                });
            }
        }
        c.extend(
            [
                "tau_1",
                "tau_2",
                "tau_d_1",
                "tau_d_2",
                "x_ref",
                "y_ref",
                "theta_ref",
                "e_x",
                "e_y",
                "e_theta",
                "kinetic_energy",
            ]
            .map(String::from),
        );
        c
    }

    fn run_u<const U: usize, const N: usize>(
        &self,
        progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
    ) -> Result<Record> {
        let wall = Instant::now();
        let layout = self.plant.layout().clone();
        let dim = layout.len();
        let kinematic = self.plant.dynamics() == Dynamics::Kinematic;
        let columns = self.columns();
        let expected_rows = (self.t_end / (self.dt * self.record_every as f64)).ceil() as usize + 2;
        let mut data: Vec<Vec<f64>> = columns
            .iter()
            .map(|_| Vec::with_capacity(expected_rows))
            .collect();
        let mut controller = self.controller.clone();
        let mut stats = Stats::default();
        let mut noise = Noise::new(self.noise_seed);
        let mut dopri = match self.method {
            Method::Dopri5 => Some(Dopri5::<N>::new(Dopri5Settings {
                rtol: self.rtol,
                atol: self.atol,
                h_max: self.dt,
                dim,
                ..Default::default()
            })?),
            Method::Rk4 => None,
        };
        let mut y = SVector::<f64, N>::from_fn(|i, _| self.initial[i]);
        let mut t = 0.0;
        let mut tick: u64 = 0;
        let mut evaluations: u64 = 0;
        let mut events = Vec::new();
        let same_models = self.disturbance_free();
        loop {
            let h = (self.t_end - t).min(self.dt);
            let last = h <= self.dt * 1e-9;
            // Observe.
            let plant_eval = self.plant.evaluate::<U, N>(&y, &Vector2::zeros());
            let reference = self.reference.as_ref().map(|r| r.sample(t));
            let poses = TrackedPoses {
                robot: [
                    plant_eval.robot_position.x,
                    plant_eval.robot_position.y,
                    y[THETA_Q],
                ],
                trailer: [y[X_N], y[Y_N], y[layout.theta_trailer(0)]],
            };
            // Decide.
            let mut velocity = Vector2::repeat(f64::NAN);
            let mut error = TrackingError {
                x: f64::NAN,
                y: f64::NAN,
                theta: f64::NAN,
            };
            let commanded_torque = match &controller.command {
                Command::Torque(schedule) => {
                    let limit = controller.inner.max_torque;
                    schedule.at(t).map(|tau| tau.clamp(-limit, limit))
                }
                _ => {
                    let (command, e) = controller
                        .velocity_command(t, reference.as_ref(), &poses, self.plant.vehicle())
                        .unwrap_or((Vector2::zeros(), error));
                    velocity = command;
                    error = e;
                    if kinematic {
                        Vector2::repeat(f64::NAN)
                    } else if same_models {
                        controller.inner_loop::<U>(command, &plant_eval.speeds, &plant_eval.terms)
                    } else {
                        let model_eval = self
                            .controller_model
                            .evaluate::<U, N>(&y, &Vector2::zeros());
                        controller.inner_loop::<U>(command, &model_eval.speeds, &model_eval.terms)
                    }
                }
            };
            let torque = if kinematic {
                commanded_torque
            } else {
                commanded_torque + self.torque_bias + noise.pair(self.torque_noise)
            };
            let input = if kinematic { velocity } else { torque };
            if kinematic {
                y[layout.v_q()] = velocity[0];
                y[layout.omega_q()] = velocity[1];
            }
            // The observation at the tick start is the integrator's first stage (same state;
            // its terms do not depend on the input).
            let k1 = if kinematic {
                self.plant.state_derivative(&y, &input)
            } else {
                self.plant.derivative_of(&plant_eval, &input)
            };
            // τ̄_d of the plant at this tick, with the acceleration the torque produces (k1's).
            let tau_d = if kinematic {
                plant_eval.terms.swivel_bias
            } else {
                let first = layout.first_speed;
                let acceleration = SVector::<f64, U>::from_fn(|k, _| k1[first + k]);
                plant_eval.terms.swivel_mass * acceleration + plant_eval.terms.swivel_bias
            };
            let power = {
                let robot = &self.plant.vehicle().robot;
                let half = robot.wheel_separation / 2.0;
                let (v, w) = (plant_eval.speeds[0], plant_eval.speeds[1]);
                (torque[0] * (v - half * w) + torque[1] * (v + half * w)) / robot.wheel_radius
            };
            stats.observe(
                &y, &layout, &torque, &tau_d, &error, power, self.dt, last, kinematic,
            );
            if tick % self.record_every == 0 || last {
                self.push_row(
                    &mut data,
                    t,
                    &y,
                    &plant_eval.robot_position,
                    &torque,
                    &tau_d,
                    reference.as_ref(),
                    &error,
                );
            }
            if last {
                break;
            }
            // Integrate one control period.
            let plant = &self.plant;
            let mut rhs = |_: f64, s: &SVector<f64, N>| plant.state_derivative(s, &input);
            let t_next = if tick + 1 == (self.t_end / self.dt).ceil() as u64 {
                self.t_end
            } else {
                t + h
            };
            let mut event: Option<(f64, SVector<f64, N>)> = None;
            match &mut dopri {
                None => {
                    let y_next = rk4_step_from(&mut rhs, t, &y, &k1, t_next - t);
                    evaluations += 4;
                    if let Some(fraction) = self.crossing(&y, &y_next, &layout) {
                        // Linear interpolation within the step: the state at the located time.
                        let t_event = t + fraction * (t_next - t);
                        event = Some((t_event, y + (y_next - y) * fraction));
                    }
                    y = y_next;
                }
                Some(stepper) => {
                    // A new input: restart with the first stage known and the step size the
                    // controller last proposed.
                    stepper.restart(&mut rhs, t, &y, &k1)?;
                    evaluations += 1;
                    while stepper.t() < t_next {
                        stepper.step(&mut rhs, t_next)?;
                        let limit = self.jackknife_angle;
                        let layout_ref = &layout;
                        if let Some(t_event) =
                            stepper.find_event(|_, s| max_abs_hitch(s, layout_ref) - limit)
                        {
                            event = Some((t_event, stepper.dense(t_event)));
                            break;
                        }
                    }
                    evaluations += stepper.stats().fevals;
                    y = *stepper.y();
                }
            }
            if !y.as_slice()[..dim].iter().all(|v| v.is_finite()) {
                return Err(Error::simulation(
                    t,
                    "non-finite state (the dynamics blew up or the mass matrix became singular)",
                ));
            }
            tick += 1;
            t = if t_next >= self.t_end {
                self.t_end
            } else {
                tick as f64 * self.dt
            };
            if progress(t).is_break() {
                return Err(Error::Interrupted { t });
            }
            if let Some((t_event, y_event)) = event {
                let (trailer, angle) = worst_hitch(&y_event, &layout);
                events.push(Event {
                    kind: "jackknife".into(),
                    t: t_event,
                    detail: format!("trailer {trailer}: |hitch angle| = {:.4} rad", angle.abs()),
                });
                y = y_event;
                t = t_event;
                let eval = self.plant.evaluate::<U, N>(&y, &Vector2::zeros());
                let reference = self.reference.as_ref().map(|r| r.sample(t));
                stats.max_hitch = stats.max_hitch.max(max_abs_hitch(&y, &layout));
                self.push_row(
                    &mut data,
                    t,
                    &y,
                    &eval.robot_position,
                    &torque,
                    &tau_d,
                    reference.as_ref(),
                    &error,
                );
                break;
            }
        }
        let mut record = Record {
            columns,
            data,
            summary: Summary::default(),
        };
        let final_state = &y.as_slice()[..dim];
        record.summary = stats.finish(
            &self.name,
            self.t_end,
            t,
            tick,
            evaluations,
            kinetic_energy(&self.plant, final_state),
            events,
            kinematic,
            self.reference.as_ref(),
            &record,
        );
        record.summary.wall_time_s = wall.elapsed().as_secs_f64();
        Ok(record)
    }

    fn disturbance_free(&self) -> bool {
        self.plant.vehicle() == self.controller_model.vehicle()
    }

    /// Fraction of the step at which max |Δθ| crosses the jackknife limit (linear), if it does.
    fn crossing<const N: usize>(
        &self,
        before: &SVector<f64, N>,
        after: &SVector<f64, N>,
        layout: &crate::StateLayout,
    ) -> Option<f64> {
        let g0 = max_abs_hitch(before, layout) - self.jackknife_angle;
        let g1 = max_abs_hitch(after, layout) - self.jackknife_angle;
        (g0 < 0.0 && g1 >= 0.0).then(|| g0 / (g0 - g1))
    }

    #[allow(clippy::too_many_arguments)]
    fn push_row<const U: usize, const N: usize>(
        &self,
        data: &mut [Vec<f64>],
        t: f64,
        y: &SVector<f64, N>,
        robot_position: &Vector2<f64>,
        torque: &Vector2<f64>,
        tau_d: &SVector<f64, U>,
        reference: Option<&crate::reference::ReferenceSample>,
        error: &TrackingError,
    ) {
        let layout = self.plant.layout();
        let mut column = 0;
        let mut push = |value: f64| {
            data[column].push(value);
            column += 1;
        };
        push(t);
        push(robot_position.x);
        push(robot_position.y);
        push(y[THETA_Q]);
        let poses =
            crate::kinematics::poses(self.plant.vehicle(), layout, &y.as_slice()[..layout.len()]);
        let mut previous_heading = y[THETA_Q];
        for (i, pose) in poses.trailers.iter().enumerate() {
            push(pose.position.x);
            push(pose.position.y);
            push(pose.heading);
            push(pose.heading - previous_heading);
            previous_heading = pose.heading;
            let _ = i;
        }
        for j in 0..layout.casters {
            push(y[layout.first_psi + j]);
        }
        for k in 0..layout.speeds {
            push(y[layout.first_speed + k]);
        }
        push(torque[0]);
        push(torque[1]);
        push(tau_d[0]);
        push(tau_d[1]);
        match reference {
            Some(r) => {
                push(r.x);
                push(r.y);
                push(r.theta);
            }
            None => {
                push(f64::NAN);
                push(f64::NAN);
                push(f64::NAN);
            }
        }
        push(error.x);
        push(error.y);
        push(error.theta);
        push(kinetic_energy(&self.plant, &y.as_slice()[..layout.len()]));
    }
}

/// Largest |hitch angle| over the chain.
fn max_abs_hitch<const N: usize>(y: &SVector<f64, N>, layout: &crate::StateLayout) -> f64 {
    worst_hitch(y, layout).1.abs()
}

/// (1-based trailer index, hitch angle) of the largest |hitch angle|.
fn worst_hitch<const N: usize>(y: &SVector<f64, N>, layout: &crate::StateLayout) -> (usize, f64) {
    let mut previous = y[THETA_Q];
    let mut worst = (1, 0.0_f64);
    for i in 0..layout.trailers {
        let theta = y[layout.theta_trailer(i)];
        let angle = theta - previous;
        if angle.abs() > worst.1.abs() {
            worst = (i + 1, angle);
        }
        previous = theta;
    }
    worst
}

/// Counter-based Gaussian noise (SplitMix64 + Box–Muller): the same seed gives the same stream
/// on every machine and thread.
struct Noise {
    counter: u64,
    seed: u64,
}

impl Noise {
    fn new(seed: u64) -> Self {
        Noise { counter: 0, seed }
    }

    fn next_uniform(&mut self) -> f64 {
        self.counter += 1;
        let mut z = self
            .seed
            .wrapping_add(self.counter.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn pair(&mut self, sigma: f64) -> Vector2<f64> {
        if sigma == 0.0 {
            return Vector2::zeros();
        }
        let (u1, u2) = (self.next_uniform(), self.next_uniform());
        let r = (-2.0 * u1.ln()).sqrt() * sigma;
        let angle = 2.0 * std::f64::consts::PI * u2;
        Vector2::new(r * angle.cos(), r * angle.sin())
    }
}

/// Running metrics over the control ticks.
#[derive(Debug, Default)]
struct Stats {
    ticks: u64,
    tracking_sq: f64,
    tracking_max: f64,
    tracked: u64,
    max_hitch: f64,
    max_tau_d: [f64; 2],
    peak_torque: [f64; 2],
    energy: f64,
}

impl Stats {
    #[allow(clippy::too_many_arguments)]
    fn observe<const U: usize, const N: usize>(
        &mut self,
        y: &SVector<f64, N>,
        layout: &crate::StateLayout,
        torque: &Vector2<f64>,
        tau_d: &SVector<f64, U>,
        error: &TrackingError,
        power: f64,
        dt: f64,
        last: bool,
        kinematic: bool,
    ) {
        self.ticks += 1;
        if error.x.is_finite() {
            let e = error.x.hypot(error.y);
            self.tracking_sq += e * e;
            self.tracking_max = self.tracking_max.max(e);
            self.tracked += 1;
        }
        self.max_hitch = self.max_hitch.max(max_abs_hitch(y, layout));
        for k in 0..2 {
            self.max_tau_d[k] = self.max_tau_d[k].max(tau_d[k].abs());
            if !kinematic {
                self.peak_torque[k] = self.peak_torque[k].max(torque[k].abs());
            }
        }
        if !kinematic && !last {
            self.energy += power * dt;
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn finish(
        &self,
        name: &str,
        t_end: f64,
        t_reached: f64,
        ticks: u64,
        evaluations: u64,
        final_energy: f64,
        events: Vec<Event>,
        kinematic: bool,
        reference: Option<&Reference>,
        record: &Record,
    ) -> Summary {
        let tracked = self.tracked > 0;
        let (robot_path, trailer_path) = match reference {
            Some(r) => (
                path_errors(r, record, "x_q", "y_q", t_reached),
                path_errors(r, record, "x_n", "y_n", t_reached),
            ),
            None => (None, None),
        };
        Summary {
            scenario: name.to_string(),
            t_end,
            t_reached,
            wall_time_s: 0.0,
            ticks,
            rhs_evaluations: evaluations,
            rms_tracking_error: tracked.then(|| (self.tracking_sq / self.tracked as f64).sqrt()),
            max_tracking_error: tracked.then_some(self.tracking_max),
            robot_path_error_rms: robot_path.map(|p| p.0),
            robot_path_error_max: robot_path.map(|p| p.1),
            trailer_path_error_rms: trailer_path.map(|p| p.0),
            trailer_path_error_max: trailer_path.map(|p| p.1),
            max_abs_hitch_angle: self.max_hitch,
            max_abs_tau_d: self.max_tau_d,
            peak_abs_torque: (!kinematic).then_some(self.peak_torque),
            energy_supplied: (!kinematic).then_some(self.energy),
            final_kinetic_energy: final_energy,
            events,
        }
    }
}

/// RMS and max distance of the recorded point (columns x, y) from the reference path. The path
/// is sampled every 0.05 s of reference time from 10 s before the start; each sample is compared
/// with the nearest path segment found by a local descent from the previous sample's nearest
/// segment (the first sample scans ±10 s), so paths that revisit places are followed, not
/// confused.
fn path_errors(
    reference: &Reference,
    record: &Record,
    x: &str,
    y: &str,
    t_reached: f64,
) -> Option<(f64, f64)> {
    let (xs, ys, ts) = (record.column(x)?, record.column(y)?, record.column("t")?);
    if xs.is_empty() {
        return None;
    }
    const SPACING: f64 = 0.05;
    const WINDOW: f64 = 10.0;
    let count = ((t_reached + 2.0 * WINDOW) / SPACING).ceil() as usize + 2;
    let path: Vec<(f64, f64)> = (0..count)
        .map(|i| {
            let s = reference.sample(i as f64 * SPACING - WINDOW);
            (s.x, s.y)
        })
        .collect();
    let segments = path.len() - 1;
    let distance_sq =
        |k: usize, i: usize| point_segment_distance_sq((xs[k], ys[k]), path[i], path[i + 1]);
    let window = |k: usize| {
        let lo = ((ts[k] / SPACING).floor().max(0.0)) as usize;
        let hi = (((ts[k] + 2.0 * WINDOW) / SPACING).ceil() as usize).min(segments - 1);
        (lo.min(hi), hi)
    };
    let (lo, hi) = window(0);
    let mut best = (lo..=hi)
        .min_by(|&a, &b| distance_sq(0, a).total_cmp(&distance_sq(0, b)))
        .unwrap_or(lo);
    let mut sum_sq = 0.0;
    let mut max: f64 = 0.0;
    for k in 0..xs.len() {
        let (lo, hi) = window(k);
        best = best.clamp(lo, hi);
        let mut d = distance_sq(k, best);
        loop {
            let forward = (best < hi).then(|| distance_sq(k, best + 1));
            let backward = (best > lo).then(|| distance_sq(k, best - 1));
            match (forward, backward) {
                (Some(f), _) if f < d => {
                    best += 1;
                    d = f;
                }
                (_, Some(b)) if b < d => {
                    best -= 1;
                    d = b;
                }
                _ => break,
            }
        }
        sum_sq += d;
        max = max.max(d);
    }
    Some(((sum_sq / xs.len() as f64).sqrt(), max.sqrt()))
}

fn point_segment_distance_sq(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let length_sq = dx * dx + dy * dy;
    let w = if length_sq > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / length_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (p.0 - a.0 - w * dx, p.1 - a.1 - w * dy);
    ex * ex + ey * ey
}

/// The initial state: the tracked body on the reference at rest unless `[initial]` says
/// otherwise; casters aligned with their rolling direction.
fn initial_state(
    scenario: &Scenario,
    model: &Model,
    reference: Option<&Reference>,
    track: Track,
) -> Result<State> {
    let init = &scenario.initial;
    let vehicle = model.vehicle();
    let layout = model.layout();
    let finite = |field: &str, v: Option<f64>| -> Result<Option<f64>> {
        match v {
            Some(x) if !x.is_finite() => Err(Error::invalid(
                format!("initial.{field}"),
                x,
                "must be finite",
            )),
            other => Ok(other),
        }
    };
    let hitch_angles: Vec<f64> = match (&init.hitch_angle, &init.hitch_angles) {
        (Some(_), Some(_)) => {
            return Err(Error::scenario(
                "initial: give hitch_angle (one trailer) or hitch_angles (a chain), not both",
            ))
        }
        (Some(a), None) => vec![*a],
        (None, Some(list)) => list.clone(),
        (None, None) => vec![],
    };
    if hitch_angles.len() > layout.trailers {
        return Err(Error::invalid(
            "initial.hitch_angles",
            format!("{hitch_angles:?}"),
            format!("at most one angle per trailer ({})", layout.trailers),
        ));
    }
    if hitch_angles.iter().any(|a| !a.is_finite()) {
        return Err(Error::invalid(
            "initial.hitch_angles",
            format!("{hitch_angles:?}"),
            "must be finite",
        ));
    }
    let hitch = |i: usize| hitch_angles.get(i).copied().unwrap_or(0.0);
    let start = reference.map(|r| r.sample(0.0));
    let (x_q, y_q, theta_q);
    let trailer_first = track == Track::Trailer
        && init.x_q.is_none()
        && init.y_q.is_none()
        && init.theta_q.is_none();
    if let (true, Some(s)) = (trailer_first, start) {
        // Trailer n on the reference: θ_n = θ_r, robot ahead of it.
        let theta_n = s.theta;
        theta_q = theta_n - hitch(0);
        let r_pn = vehicle.trailers[0].hitch_to_axle;
        let r_qp = vehicle.robot.hitch_offset;
        x_q = s.x + r_pn * theta_n.cos() + r_qp * theta_q.cos();
        y_q = s.y + r_pn * theta_n.sin() + r_qp * theta_q.sin();
    } else {
        let s = start.unwrap_or_default();
        x_q = finite("x_q", init.x_q)?.unwrap_or(s.x);
        y_q = finite("y_q", init.y_q)?.unwrap_or(s.y);
        theta_q = finite("theta_q", init.theta_q)?.unwrap_or(s.theta);
    }
    let v_q = finite("v_q", init.v_q)?.unwrap_or(0.0);
    let omega_q = finite("omega_q", init.omega_q)?.unwrap_or(0.0);
    let mut y = State::zeros();
    y[THETA_Q] = theta_q;
    let mut heading = theta_q;
    for i in 0..layout.trailers {
        heading += hitch(i);
        y[layout.theta_trailer(i)] = heading;
    }
    // n of the first trailer from q: n = q − r_qp e_q − r_pn e_n.
    let theta_n = y[layout.theta_trailer(0)];
    let r_qp = vehicle.robot.hitch_offset;
    let r_pn = vehicle.trailers[0].hitch_to_axle;
    y[X_N] = x_q - r_qp * theta_q.cos() - r_pn * theta_n.cos();
    y[Y_N] = y_q - r_qp * theta_q.sin() - r_pn * theta_n.sin();
    y[layout.v_q()] = v_q;
    y[layout.omega_q()] = omega_q;
    // Free trailers: ω_n as if n did not slip, unless given.
    let given_omega_n = init.omega_n.clone().unwrap_or_default();
    let free_count = layout.free_yaw.iter().filter(|f| **f).count();
    if given_omega_n.len() > free_count {
        return Err(Error::invalid(
            "initial.omega_n",
            format!("{given_omega_n:?}"),
            format!("the vehicle has {free_count} free-yaw trailer(s)"),
        ));
    }
    let natural = model.no_slip_trailer_rates(&y);
    let mut free_index = 0;
    for (i, rate) in natural.iter().enumerate().take(layout.trailers) {
        if let Some(column) = layout.free_yaw_column(i) {
            y[layout.first_speed + column] =
                given_omega_n.get(free_index).copied().unwrap_or(*rate);
            free_index += 1;
        }
    }
    // Casters.
    match &init.psi {
        Some(psi) => {
            if psi.len() != layout.casters {
                return Err(Error::invalid(
                    "initial.psi",
                    format!("{psi:?}"),
                    format!("needs one heading per caster ({})", layout.casters),
                ));
            }
            if psi.iter().any(|p| !p.is_finite()) {
                return Err(Error::invalid(
                    "initial.psi",
                    format!("{psi:?}"),
                    "must be finite",
                ));
            }
            y.as_mut_slice()[layout.first_psi..layout.first_psi + layout.casters]
                .copy_from_slice(psi);
        }
        None => {
            let backwards =
                v_q < 0.0 || (v_q == 0.0 && start.map(|s| s.speed < 0.0).unwrap_or(false));
            let headings = model.rolling_directions(&y, backwards);
            y.as_mut_slice()[layout.first_psi..layout.first_psi + layout.casters]
                .copy_from_slice(&headings[..layout.casters]);
        }
    }
    Ok(y)
}
