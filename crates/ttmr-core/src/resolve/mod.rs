//! Resolution: a [`Scenario`] as written becomes a [`Resolved`] run — plain data, every key
//! checked, every default filled — that the run loop only reads. Nothing is validated anywhere
//! else, and nothing here runs.
//!
//! The plant carries the `[disturbance]` payload; the controller's model is the nominal vehicle
//! with the wheel radius it believes in.

mod control;
mod initial;
mod reference;
mod written;

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use nalgebra::Vector2;

use crate::control::{Command, Controller, Track};
use crate::error::{Error, Result};
use crate::model::{Dynamics, Model};
use crate::mppi::MppiSettings;
use crate::reference::Reference;
use crate::reversing::{lqr_design, LqrWeights};
use crate::scenario::{Method, Scenario};
use crate::state::State;
use crate::stepper::{Stepper, StepperSettings};
use crate::validate::{check, setting};
use crate::vehicle::Vehicle;

pub(crate) use control::{build_controller, build_planner};
pub use written::written_out;

/// How the plant is integrated between control ticks (`[integrator]`, checked).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// RK4 (fixed step) or DP5 (adaptive).
    pub method: Method,
    /// Control period, RK4 step and DP5 maximum step, s.
    pub dt: f64,
    /// DP5 relative tolerance.
    pub rtol: f64,
    /// DP5 absolute tolerance.
    pub atol: f64,
}

/// When a run stops (`[stop]`, defaults filled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopRules {
    /// End time, s.
    pub t_end: f64,
    /// |Δθ| at which a jackknife event stops the run, rad.
    pub jackknife_angle: f64,
}

impl StopRules {
    /// The default `stop.max_ticks`: 10⁸ control ticks (a day at 1 ms takes 8.6·10⁷).
    pub const DEFAULT_MAX_TICKS: u64 = 100_000_000;
    /// The default `output.max_samples`: 2·10⁶ recorded samples.
    pub const DEFAULT_MAX_SAMPLES: u64 = 2_000_000;
    /// The default `stop.jackknife_angle`: π/2 rad.
    pub const DEFAULT_JACKKNIFE_ANGLE: f64 = FRAC_PI_2;
    /// The default `stop.t_end` of a run tracking a reference (a schedule ends with its last
    /// segment), s.
    pub const DEFAULT_T_END: f64 = 20.0;
}

/// The torque disturbance of the plant (`[disturbance]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueNoise {
    /// Constant bias added to each wheel's torque, N·m.
    pub bias: Vector2<f64>,
    /// Standard deviation of the white noise added per wheel and tick, N·m.
    pub sigma: f64,
    /// Seed of the noise stream.
    pub seed: u64,
}

/// A scenario resolved into everything a run needs.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The scenario's name.
    pub name: String,
    /// The model integrated (with the `[disturbance]` payload).
    pub plant: Model,
    /// The model the controller believes in (nominal vehicle, mismatched wheel radius).
    pub controller_model: Model,
    /// The controller of `[control]`, memory at zero.
    pub controller: Controller,
    /// The reference, if any.
    pub reference: Option<Reference>,
    /// Integration settings.
    pub integrator: IntegratorSettings,
    /// Stop rules.
    pub stop: StopRules,
    /// Record a sample every this many ticks (`output.rate_hz`).
    pub record_every: u64,
    /// The state the run starts from.
    pub initial: State,
    /// The plant's torque disturbance.
    pub torque_noise: TorqueNoise,
    /// The MPPI planner's settings (`type = "mppi"`), run every `step` seconds.
    pub planner: Option<MppiSettings>,
}

/// Resolves a scenario whose referenced files are already loaded ([`Scenario::resolve`]); every
/// inconsistency is reported here, before anything runs.
pub fn resolve(scenario: &Scenario) -> Result<Resolved> {
    let name = scenario
        .name
        .clone()
        .unwrap_or_else(|| "scenario".to_string());
    let vehicle = scenario.vehicle.build()?;
    let model_spec = scenario.model;
    let disturbance = scenario.disturbance.unwrap_or_default();
    let spec = scenario.integrator;
    let dt = check("integrator.dt", spec.dt, "must be > 0 s", |v| v > 0.0)?;
    let rtol = check("integrator.rtol", spec.rtol, "must be > 0", |v| v > 0.0)?;
    let atol = check("integrator.atol", spec.atol, "must be > 0", |v| v > 0.0)?;
    let mismatch = check(
        "disturbance.wheel_radius_mismatch",
        disturbance.wheel_radius_mismatch,
        "must be > −1",
        |v| v > -1.0,
    )?;
    for (field, value) in [
        ("disturbance.torque_noise", disturbance.torque_noise),
        ("disturbance.payload_mass", disturbance.payload_mass),
    ] {
        check(field, value, "must be ≥ 0", |v| v >= 0.0)?;
    }
    for (field, value) in [
        ("disturbance.payload_offset", disturbance.payload_offset),
        ("disturbance.torque_bias[0]", disturbance.torque_bias[0]),
        ("disturbance.torque_bias[1]", disturbance.torque_bias[1]),
    ] {
        check(field, value, "must be finite", |_| true)?;
    }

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
    let mut controller_vehicle = vehicle;
    controller_vehicle.robot.wheel_radius *= 1.0 + mismatch;
    let swivel = model_spec.swivel_disturbance.into();
    let plant = Model::new(plant_vehicle, model_spec.dynamics, swivel)?;
    let controller = build_controller(&scenario.control, dt, &controller_vehicle.robot)?;
    let planner = build_planner(&scenario.control, dt)?;
    let controller_model = Model::new(controller_vehicle, model_spec.dynamics, swivel)?;

    let reference = scenario
        .reference
        .as_ref()
        .map(reference::build_reference)
        .transpose()?;
    match (&controller.command, &reference) {
        (Command::Kanayama { .. }, None) => {
            return Err(Error::scenario(
                "control: type = \"kanayama\" needs a [reference] (or use a torque-schedule / \
                 velocity-schedule)",
            ))
        }
        (command, None) if command.tracks_last_trailer() => {
            return Err(Error::scenario(format!(
                "control: type = \"{}\" needs a [reference] (the path of the last trailer's n)",
                control_type(command)
            )))
        }
        (Command::Torque(_), _) if model_spec.dynamics == Dynamics::Kinematic => {
            return Err(Error::scenario(
                "model.dynamics = \"kinematic\" needs a velocity command (control type kanayama or \
                 velocity-schedule), not a torque-schedule",
            ))
        }
        _ => {}
    }
    if controller.command.tracks_last_trailer() {
        if let Some(i) = plant
            .vehicle()
            .trailers
            .iter()
            .position(|t| !t.layout.constrains_lateral_slip_at_n())
        {
            return Err(Error::invalid(
                "control.type",
                format!("\"{}\"", control_type(&controller.command)),
                format!(
                    "steers the chain through eq (4), which a trailer of layout \
                     \"four-casters-free\" (trailer {}) does not obey; use \"four-casters\" or \
                     \"fixed-casters\", or type = \"kanayama\"",
                    i + 1
                ),
            ));
        }
    }
    let mut controller = controller;
    if let (Command::Lqr { weights, reverse }, Some(path)) =
        (&mut controller.command, reference.as_ref())
    {
        *reverse = path.reverses();
        check_lqr(
            weights,
            *reverse,
            path,
            plant.vehicle(),
            dt,
            scenario.stop.t_end,
        )?;
    }
    let schedule_end = match &controller.command {
        Command::Torque(s) | Command::Velocity(s) => Some(s.end()),
        Command::Kanayama { .. }
        | Command::HitchCascade(_)
        | Command::Lqr { .. }
        | Command::Planned(_) => None,
    };
    let t_end = setting(
        "stop.t_end",
        scenario.stop.t_end,
        schedule_end.unwrap_or(StopRules::DEFAULT_T_END),
        "must be > 0 s",
        |v| v > 0.0,
    )?;
    let jackknife_angle = setting(
        "stop.jackknife_angle",
        scenario.stop.jackknife_angle,
        StopRules::DEFAULT_JACKKNIFE_ANGLE,
        "must be in (0, π] rad",
        |v| v > 0.0 && v <= PI,
    )?;
    let rate = check(
        "output.rate_hz",
        scenario.output.rate_hz,
        "must be > 0 Hz",
        |v| v > 0.0,
    )?;
    if let Some(width) = scenario.output.figure_width {
        check(
            "output.figure_width",
            width,
            "must be in [0.02, 1] m (0.0889 m = 3.5 in is one IEEE column)",
            |v| (0.02..=1.0).contains(&v),
        )?;
    }
    check(
        "output.figure_dpi",
        scenario.output.figure_dpi,
        "must be in [10, 1200] dots per inch",
        |v| (10.0..=1200.0).contains(&v),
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
    let ticks = (t_end / dt).ceil();
    let max_ticks = scenario
        .stop
        .max_ticks
        .unwrap_or(StopRules::DEFAULT_MAX_TICKS);
    if ticks > max_ticks as f64 {
        return Err(Error::invalid(
            "stop.t_end",
            t_end,
            format!(
                "needs {ticks:.3e} control ticks at integrator.dt = {dt} s, more than \
                 stop.max_ticks = {max_ticks} (raise stop.max_ticks, or integrator.dt)"
            ),
        ));
    }
    let samples = (ticks / record_every).ceil() + 2.0;
    let max_samples = scenario
        .output
        .max_samples
        .unwrap_or(StopRules::DEFAULT_MAX_SAMPLES);
    if samples > max_samples as f64 {
        return Err(Error::invalid(
            "output.rate_hz",
            rate,
            format!(
                "records {samples:.3e} samples over stop.t_end = {t_end} s, more than \
                 output.max_samples = {max_samples} (lower output.rate_hz, or raise \
                 output.max_samples)"
            ),
        ));
    }
    let tracked_trailer = match &controller.command {
        Command::Kanayama {
            track: Track::Trailer,
            ..
        } => Some(0),
        command if command.tracks_last_trailer() => Some(plant.layout().trailers - 1),
        _ => None,
    };
    let initial = initial::initial_state(scenario, &plant, reference.as_ref(), tracked_trailer)?;
    initial::check_start(&plant, &initial, jackknife_angle)?;
    Ok(Resolved {
        name,
        plant,
        controller_model,
        controller,
        reference,
        integrator: IntegratorSettings {
            method: spec.method,
            dt,
            rtol,
            atol,
        },
        stop: StopRules {
            t_end,
            jackknife_angle,
        },
        record_every: record_every as u64,
        initial,
        torque_noise: TorqueNoise {
            bias: Vector2::new(disturbance.torque_bias[0], disturbance.torque_bias[1]),
            sigma: disturbance.torque_noise,
            seed: disturbance.seed,
        },
        planner,
    })
}

impl Stepper {
    /// A stepper from a scenario (no file I/O: CSV references must be resolved already): its
    /// vehicle, `[model]`, `integrator.dt`, the inner loop and limits of `[control]`, and its
    /// initial state. The scenario must be one [`resolve`] accepts (a `kanayama` controller
    /// needs a `[reference]`). Always fixed-step RK4; the command source of `[control]` is not
    /// used (the caller commands, or [`Stepper::track`]s a reference) and `[disturbance]` is
    /// ignored (the stepper predicts with the nominal vehicle).
    pub fn from_scenario(scenario: &Scenario) -> Result<Self> {
        let resolved = resolve(scenario)?;
        let model = Model::new(
            scenario.vehicle.build()?,
            scenario.model.dynamics,
            scenario.model.swivel_disturbance.into(),
        )?;
        let settings = StepperSettings {
            dt: resolved.integrator.dt,
            inner: resolved.controller.inner,
            limits: resolved.controller.limits,
        };
        let mut stepper = Stepper::from_model(Arc::new(model), settings)?;
        let layout_len = stepper.model().layout().len();
        stepper.set_state(&resolved.initial.as_slice()[..layout_len])?;
        Ok(stepper)
    }
}

/// The `type` of a reversing controller, as written.
fn control_type(command: &Command) -> &'static str {
    match command {
        Command::Lqr { .. } => "lqr",
        Command::Planned(_) => "mppi",
        _ => "hitch-cascade",
    }
}

/// An LQR needs a stabilizing gain all along its reference: checked every 0.25 s of reference
/// time over the run (`t_end`, or the default end; at most 20,000 samples, spread evenly over a
/// longer run), each distinct (v_r, ω_r) once, so a run never meets a reference sample without
/// one.
fn check_lqr(
    weights: &LqrWeights,
    reverse: bool,
    reference: &Reference,
    vehicle: &Vehicle,
    dt: f64,
    t_end: Option<f64>,
) -> Result<()> {
    const SAMPLES: f64 = 20_000.0;
    let end = t_end
        .filter(|t| t.is_finite() && *t > 0.0)
        .unwrap_or(StopRules::DEFAULT_T_END);
    let spacing = (end / SAMPLES).max(0.25);
    let mut checked = std::collections::HashSet::new();
    for k in 0..=(end / spacing).ceil() as usize {
        let t = (k as f64 * spacing).min(end);
        let s = reference.sample(t);
        if !checked.insert((s.speed.to_bits(), s.yaw_rate.to_bits())) {
            continue;
        }
        if lqr_design(weights, (s.speed, s.yaw_rate), reverse, vehicle, dt).is_none() {
            return Err(Error::scenario(format!(
                "control: type = \"lqr\" finds no stabilizing gain about the reference at t = \
                 {t} s (v_r = {} m/s, ω_r = {} rad/s): its curvature may exceed what \
                 control.max_hitch_angle = {} rad lets the chain hold, or the weights are \
                 degenerate",
                s.speed, s.yaw_rate, weights.max_hitch_angle
            )));
        }
    }
    Ok(())
}
