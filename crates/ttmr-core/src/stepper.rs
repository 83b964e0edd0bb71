//! Embedding API for planners: a [`Stepper`] advances one vehicle by fixed RK4 steps with wheel
//! torques or a commanded (v_q, ω_q) through an inner loop, and rolls out piecewise-constant
//! command sequences into a [`Trajectory`] the caller owns and reuses.
//!
//! One step is exactly one control tick of [`Simulation::run`](crate::Simulation::run): the
//! velocity command is saturated by the [`Limits`], the inner loop
//! ([`InnerSettings`], reaching the command within the step for [`InnerLoop::Ideal`]) turns it
//! into torques from the model's terms at the start of the step, and one RK4 step of
//! [`Model::state_derivative`] follows. Kinematic models take the velocity as prescribed.
//!
//! Everything here is `Send + Sync` and free of global state; [`Stepper::rollout`] takes `&self`,
//! so one stepper can serve rollouts from many threads at once. Results are bit-identical for the
//! same inputs on every call and thread (no randomness, no data-dependent parallelism). See
//! docs/embedding.md.

use std::sync::Arc;

use nalgebra::{SVector, Vector2};

use crate::control::{Command, Controller, InnerSettings, Limits, Schedule};
use crate::footprint::{outlines, Outlines};
use crate::integrate::rk4_step;
use crate::model::{Dynamics, Model};
use crate::scenario::{InnerLoop, Scenario};
use crate::simulation::Simulation;
use crate::state::{State, STATE_CAPACITY, THETA_Q, X_N, Y_N};
use crate::vehicle::Vehicle;
use crate::{Error, Result};

/// Fixed step, inner loop and command saturation of a [`Stepper`].
///
/// The defaults are those of a scenario without `[control]` and `[integrator]` keys
/// (docs/scenario.md): 1 ms steps, the ideal inner loop, |v| ≤ 1.5 m/s, |ω| ≤ 3 rad/s, wheel speeds
/// ≤ 20 rad/s, torques ≤ 30 N·m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepperSettings {
    /// Step of [`Stepper::rollout`], s; every step is also one period of the inner loop.
    pub dt: f64,
    /// Inner loop from (v_c, ω_c) to wheel torques.
    pub inner: InnerSettings,
    /// Saturation applied to every velocity command.
    pub limits: Limits,
}

impl Default for StepperSettings {
    fn default() -> Self {
        StepperSettings {
            dt: 1e-3,
            inner: InnerSettings {
                kind: InnerLoop::Ideal,
                bandwidth: 20.0,
                compensate_swivel: true,
                kp: 10.0,
                ki: 100.0,
                max_torque: 30.0,
            },
            limits: Limits {
                max_speed: 1.5,
                max_yaw_rate: 3.0,
                max_wheel_speed: 20.0,
            },
        }
    }
}

impl StepperSettings {
    /// Checks every setting; the error names the field, the value and the rule.
    pub fn validate(&self) -> Result<()> {
        let check = |field: &str, value: f64, rule: &str, ok: bool| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(Error::invalid(format!("settings.{field}"), value, rule))
            }
        };
        check("dt", self.dt, "must be > 0 s", self.dt > 0.0)?;
        let inner = &self.inner;
        check(
            "inner.bandwidth",
            inner.bandwidth,
            "must be > 0 1/s",
            inner.bandwidth > 0.0,
        )?;
        check(
            "inner.kp",
            inner.kp,
            "must be ≥ 0 N·m·s/rad",
            inner.kp >= 0.0,
        )?;
        check("inner.ki", inner.ki, "must be ≥ 0 N·m/rad", inner.ki >= 0.0)?;
        check(
            "inner.max_torque",
            inner.max_torque,
            "must be > 0 N·m",
            inner.max_torque > 0.0,
        )?;
        // Limits may be infinite (no saturation), not NaN or ≤ 0.
        for (field, value) in [
            ("limits.max_speed", self.limits.max_speed),
            ("limits.max_yaw_rate", self.limits.max_yaw_rate),
            ("limits.max_wheel_speed", self.limits.max_wheel_speed),
        ] {
            if value.is_nan() || value <= 0.0 {
                return Err(Error::invalid(
                    format!("settings.{field}"),
                    value,
                    "must be > 0 (infinity: no limit)",
                ));
            }
        }
        Ok(())
    }
}

/// The input held over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// Wheel torques [τ_left, τ_right], N·m, applied as given (paper and exact dynamics only).
    Torque([f64; 2]),
    /// Commanded [v_q, ω_q] in m/s and rad/s: saturated, then through the inner loop (kinematic
    /// dynamics: prescribed as the robot's speeds).
    Velocity([f64; 2]),
}

impl Input {
    /// The zero input of the same kind (what a command sequence holds after its last segment).
    pub fn zero_like(self) -> Input {
        match self {
            Input::Torque(_) => Input::Torque([0.0; 2]),
            Input::Velocity(_) => Input::Velocity([0.0; 2]),
        }
    }
}

/// One piece of a piecewise-constant command sequence: `input` holds from the end of the
/// previous segment (0 for the first) until `until`, s after the start of the rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// End of the piece, s (strictly increasing along the sequence).
    pub until: f64,
    /// Input held over the piece.
    pub input: Input,
}

/// States at fixed times, stored flat in the layout of [`crate::state`]; the caller owns it and
/// reuses it across rollouts ([`Trajectory::clear`] keeps the buffers).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    dim: usize,
    times: Vec<f64>,
    states: Vec<f64>,
}

impl Trajectory {
    /// An empty trajectory (no allocation until the first sample).
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty trajectory with room for `samples` states of `dim` components.
    pub fn with_capacity(samples: usize, dim: usize) -> Self {
        Trajectory {
            dim,
            times: Vec::with_capacity(samples),
            states: Vec::with_capacity(samples * dim),
        }
    }

    /// Removes every sample, keeping the allocated buffers.
    pub fn clear(&mut self) {
        self.times.clear();
        self.states.clear();
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Components per state (the layout length; 0 before the first sample).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Sample times, s.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Time of sample `k`, s. Panics if `k >= len()`.
    pub fn time(&self, k: usize) -> f64 {
        self.times[k]
    }

    /// State of sample `k` (layout order). Panics if `k >= len()`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.dim..(k + 1) * self.dim]
    }

    /// Every state in time order.
    pub fn states(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        // chunks_exact(0) panics; an empty trajectory has no chunks anyway.
        self.states.chunks_exact(self.dim.max(1))
    }

    /// The last state, if any.
    pub fn last_state(&self) -> Option<&[f64]> {
        (!self.is_empty()).then(|| self.state(self.len() - 1))
    }

    /// Appends a sample; every state must have the length of the first
    /// ([`Error::StateLength`] otherwise).
    pub fn push(&mut self, t: f64, state: &[f64]) -> Result<()> {
        if self.is_empty() {
            self.dim = state.len();
        } else if state.len() != self.dim {
            return Err(Error::StateLength {
                expected: self.dim,
                got: state.len(),
                layout: format!("the {} components of the trajectory's states", self.dim),
            });
        }
        self.times.push(t);
        self.states.extend_from_slice(state);
        Ok(())
    }

    fn start(&mut self, dim: usize, samples: usize) {
        self.clear();
        self.dim = dim;
        self.times.reserve(samples);
        self.states.reserve(samples * dim);
    }

    fn push_full(&mut self, t: f64, state: &State) {
        self.times.push(t);
        self.states.extend_from_slice(&state.as_slice()[..self.dim]);
    }
}

/// One vehicle model with an inner loop, advanced by fixed RK4 steps.
///
/// The model is shared behind an [`Arc`]: cloning a stepper (one per thread, say) is cheap and
/// does not copy the model.
#[derive(Debug, Clone)]
pub struct Stepper {
    model: Arc<Model>,
    controller: Controller,
    dt: f64,
    state: State,
    time: f64,
}

impl Stepper {
    /// A stepper for `vehicle` with the given dynamics (swivel disturbance τ̄_d modelled) and
    /// settings, at rest at the origin (see [`Stepper::state_from_pose`] to place it).
    pub fn new(vehicle: Vehicle, dynamics: Dynamics, settings: StepperSettings) -> Result<Self> {
        Self::from_model(Arc::new(Model::new(vehicle, dynamics, true)?), settings)
    }

    /// A stepper for a (possibly shared) model, at rest at the origin with the casters trailing.
    pub fn from_model(model: Arc<Model>, settings: StepperSettings) -> Result<Self> {
        settings.validate()?;
        let vehicle = model.vehicle();
        let controller = Controller {
            // Unused: the caller gives the command; an empty schedule allocates nothing.
            command: Command::Velocity(Schedule {
                until: Vec::new(),
                values: Vec::new(),
            }),
            limits: settings.limits,
            inner: settings.inner,
            period: settings.dt,
            integral: Vector2::zeros(),
            model_wheel_radius: vehicle.robot.wheel_radius,
            model_wheel_separation: vehicle.robot.wheel_separation,
        };
        let mut stepper = Stepper {
            model,
            controller,
            dt: settings.dt,
            state: State::zeros(),
            time: 0.0,
        };
        let rest = stepper.state_from_pose([0.0, 0.0, 0.0], &[], [0.0, 0.0])?;
        stepper.set_state(&rest)?;
        Ok(stepper)
    }

    /// A stepper from a scenario (no file I/O: CSV references must be resolved already): its
    /// vehicle, `[model]`, `integrator.dt`, the inner loop and limits of `[control]`, and its
    /// initial state. The scenario must be one [`Simulation::new`] accepts (a `kanayama`
    /// controller needs a `[reference]`). Always fixed-step RK4; the command source of
    /// `[control]` is not used (the caller commands) and `[disturbance]` is ignored (the stepper
    /// predicts with the nominal vehicle).
    pub fn from_scenario(scenario: &Scenario) -> Result<Self> {
        // Simulation::new validates the whole scenario and resolves every default.
        let simulation = Simulation::new(scenario)?;
        let model = Model::new(
            scenario.vehicle.build()?,
            scenario.model.dynamics,
            scenario.model.swivel_disturbance,
        )?;
        let controller = simulation.controller();
        let settings = StepperSettings {
            dt: scenario.integrator.dt,
            inner: controller.inner,
            limits: controller.limits,
        };
        let mut stepper = Self::from_model(Arc::new(model), settings)?;
        stepper.set_state(simulation.initial_state())?;
        Ok(stepper)
    }

    /// The model (vehicle, layout, dynamics).
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The settings the stepper was built with.
    pub fn settings(&self) -> StepperSettings {
        StepperSettings {
            dt: self.dt,
            inner: self.controller.inner,
            limits: self.controller.limits,
        }
    }

    /// The current state, in the layout of [`crate::state`] ([`Model::layout`]).
    pub fn state(&self) -> &[f64] {
        &self.state.as_slice()[..self.model.layout().len()]
    }

    /// Replaces the state (wrong length: [`Error::StateLength`]); the inner loop's memory (PI
    /// integrators) and the time are kept.
    pub fn set_state(&mut self, state: &[f64]) -> Result<()> {
        self.state = full_state(&self.model, state)?;
        Ok(())
    }

    /// Sum of the steps taken, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Sets the PI integrators of the inner loop back to zero (a fresh stepper has them at
    /// zero; only [`InnerLoop::Pi`] has memory).
    pub fn reset_inner_loop(&mut self) {
        self.controller.integral = Vector2::zeros();
    }

    /// Outline corners of the robot and every trailer at the current state.
    pub fn outlines(&self) -> Outlines {
        // The state always has the layout's length here.
        outlines(self.model.vehicle(), self.state()).unwrap_or_default()
    }

    /// Advances the state by one RK4 step of `dt` seconds holding `input`, and returns the wheel
    /// torques applied [τ_left, τ_right] (NaN for kinematic dynamics). A non-finite result is an
    /// [`Error::Simulation`] and leaves the state as it was.
    pub fn step(&mut self, dt: f64, input: Input) -> Result<[f64; 2]> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::invalid("dt", dt, "must be > 0 s"));
        }
        if let Some(rule) = input_problem(&self.model, &input) {
            return Err(Error::invalid("input", format!("{input:?}"), rule));
        }
        let (next, torque) = advance(
            &self.model,
            &mut self.controller,
            &self.state,
            dt,
            input,
            self.time,
        )?;
        self.state = next;
        self.time += dt;
        Ok(torque)
    }

    /// Rolls out `commands` from `initial_state` for `horizon` seconds in steps of exactly
    /// [`StepperSettings::dt`] (⌈horizon/dt⌉ steps, the last sample at that multiple of dt, so
    /// at or up to one step past the horizon), writing the initial state and the state after
    /// every step into `trajectory` (cleared first; its buffers are reused, so no allocation
    /// after the first call of a given length).
    ///
    /// The input of step k is the segment holding at t_k = k·dt (a segment ends at its
    /// `until`); past the last segment the zero input of its kind holds, as in a scenario
    /// schedule. The stepper is not changed: the rollout starts from a copy of its inner loop's
    /// memory and leaves its state and time alone. The same arguments always give a
    /// bit-identical trajectory, equal to [`Stepper::step`] applied step by step.
    ///
    /// On a non-finite state the trajectory keeps the samples up to the failure and an
    /// [`Error::Simulation`] is returned.
    pub fn rollout(
        &self,
        initial_state: &[f64],
        commands: &[Segment],
        horizon: f64,
        trajectory: &mut Trajectory,
    ) -> Result<()> {
        let mut state = full_state(&self.model, initial_state)?;
        if !(horizon.is_finite() && horizon > 0.0) {
            return Err(Error::invalid("horizon", horizon, "must be > 0 s"));
        }
        check_commands(&self.model, commands)?;
        let dt = self.dt;
        // 1e-9 keeps 10 s / 1 ms at 10 000 steps despite rounding in the division.
        let steps = ((horizon / dt) - 1e-9).ceil().max(1.0) as usize;
        let dim = self.model.layout().len();
        trajectory.start(dim, steps + 1);
        trajectory.push_full(0.0, &state);
        let mut controller = self.controller.clone();
        let mut segment = 0;
        let after_last = commands[commands.len() - 1].input.zero_like();
        for k in 0..steps {
            let t = k as f64 * dt;
            while segment < commands.len() && commands[segment].until <= t {
                segment += 1;
            }
            let input = commands.get(segment).map_or(after_last, |s| s.input);
            let (next, _) = advance(&self.model, &mut controller, &state, dt, input, t)?;
            state = next;
            trajectory.push_full((k + 1) as f64 * dt, &state);
        }
        Ok(())
    }

    /// A state with q at `pose` = [x_q, y_q, θ_q], the hitch angles Δθ_i = θ_n,i − θ_(i−1) of
    /// the chain (missing ones are 0), the robot speeds `velocity` = [v_q, ω_q], free trailers'
    /// yaw rates as if n did not slip, and every caster aligned with its kingpin's velocity (or
    /// trailing, reversed when `v_q < 0`, at rest).
    pub fn state_from_pose(
        &self,
        pose: [f64; 3],
        hitch_angles: &[f64],
        velocity: [f64; 2],
    ) -> Result<Vec<f64>> {
        let model = &self.model;
        let layout = model.layout();
        let vehicle = model.vehicle();
        if hitch_angles.len() > layout.trailers {
            return Err(Error::invalid(
                "hitch_angles",
                format!("{hitch_angles:?}"),
                format!("at most one angle per trailer ({})", layout.trailers),
            ));
        }
        let values = pose.iter().chain(hitch_angles).chain(&velocity);
        if let Some(bad) = values.copied().find(|v| !v.is_finite()) {
            return Err(Error::invalid("pose", bad, "must be finite"));
        }
        let [x_q, y_q, theta_q] = pose;
        let mut y = State::zeros();
        y[THETA_Q] = theta_q;
        let mut heading = theta_q;
        for i in 0..layout.trailers {
            heading += hitch_angles.get(i).copied().unwrap_or(0.0);
            y[layout.theta_trailer(i)] = heading;
        }
        // n = q − r_qp e_q − r_pn e_n.
        let theta_n = y[layout.theta_trailer(0)];
        let (r_qp, r_pn) = (
            vehicle.robot.hitch_offset,
            vehicle.trailers[0].hitch_to_axle,
        );
        y[X_N] = x_q - r_qp * theta_q.cos() - r_pn * theta_n.cos();
        y[Y_N] = y_q - r_qp * theta_q.sin() - r_pn * theta_n.sin();
        y[layout.v_q()] = velocity[0];
        y[layout.omega_q()] = velocity[1];
        let natural = model.no_slip_trailer_rates(&y);
        for (i, rate) in natural.iter().enumerate().take(layout.trailers) {
            if let Some(column) = layout.free_yaw_column(i) {
                y[layout.first_speed + column] = *rate;
            }
        }
        let headings = model.rolling_directions(&y, velocity[0] < 0.0);
        y.as_mut_slice()[layout.first_psi..layout.first_psi + layout.casters]
            .copy_from_slice(&headings[..layout.casters]);
        Ok(y.as_slice()[..layout.len()].to_vec())
    }
}

/// A state slice copied into the fixed-size vector, checked against the layout.
fn full_state(model: &Model, state: &[f64]) -> Result<State> {
    model.check_state_length(state.len())?;
    let mut full = State::zeros();
    full.as_mut_slice()[..state.len()].copy_from_slice(state);
    Ok(full)
}

/// Why `input` cannot drive `model`, if it cannot (the rule for the error message).
fn input_problem(model: &Model, input: &Input) -> Option<&'static str> {
    let values = match input {
        Input::Torque(v) | Input::Velocity(v) => v,
    };
    if values.iter().any(|v| !v.is_finite()) {
        Some("must be finite")
    } else if model.dynamics() == Dynamics::Kinematic && matches!(input, Input::Torque(_)) {
        Some("kinematic dynamics takes a velocity input (Input::Velocity)")
    } else {
        None
    }
}

fn check_commands(model: &Model, commands: &[Segment]) -> Result<()> {
    if commands.is_empty() {
        return Err(Error::invalid(
            "commands",
            "[]",
            "needs at least one segment, e.g. [Segment { until: 3.0, input: Input::Velocity([0.5, 0.0]) }]",
        ));
    }
    let mut previous = 0.0;
    for (i, segment) in commands.iter().enumerate() {
        if !(segment.until.is_finite() && segment.until > previous) {
            return Err(Error::invalid(
                format!("commands[{i}].until"),
                segment.until,
                format!("must be finite and greater than the previous end ({previous} s)"),
            ));
        }
        if let Some(rule) = input_problem(model, &segment.input) {
            return Err(Error::invalid(
                format!("commands[{i}].input"),
                format!("{:?}", segment.input),
                rule,
            ));
        }
        previous = segment.until;
    }
    Ok(())
}

/// One control tick as in `Simulation::run`: saturate, inner loop at the start state, one RK4
/// step. Returns the new state and the torques (NaN when kinematic).
fn advance(
    model: &Model,
    controller: &mut Controller,
    state: &State,
    dt: f64,
    input: Input,
    t: f64,
) -> Result<(State, [f64; 2])> {
    let kinematic = model.dynamics() == Dynamics::Kinematic;
    let mut start = *state;
    let (plant_input, torque) = match input {
        Input::Torque(tau) => {
            let tau = Vector2::new(tau[0], tau[1]);
            (tau, tau)
        }
        Input::Velocity(command) => {
            let command = controller.limits.apply(
                Vector2::new(command[0], command[1]),
                controller.model_wheel_radius,
                controller.model_wheel_separation,
            );
            if kinematic {
                let layout = model.layout();
                start[layout.v_q()] = command[0];
                start[layout.omega_q()] = command[1];
                (command, Vector2::repeat(f64::NAN))
            } else {
                controller.period = dt;
                let tau = inner_loop_torque(model, controller, &start, command);
                (tau, tau)
            }
        }
    };
    let next = match model.layout().len() {
        8 => rk4_sized::<8>(model, &plant_input, t, &start, dt),
        10 => rk4_sized::<10>(model, &plant_input, t, &start, dt),
        11 => rk4_sized::<11>(model, &plant_input, t, &start, dt),
        _ => rk4_sized::<STATE_CAPACITY>(model, &plant_input, t, &start, dt),
    };
    let dim = model.layout().len();
    if !next.as_slice()[..dim].iter().all(|v| v.is_finite()) {
        return Err(Error::simulation(
            t,
            "non-finite state (the dynamics blew up or the mass matrix became singular)",
        ));
    }
    Ok((next, [torque[0], torque[1]]))
}

/// One RK4 step with the state vector sized to the layout (N ≥ its length; the one-trailer
/// layouts' 8, 10 and 11 instead of the 29-slot capacity: the same values, less arithmetic).
fn rk4_sized<const N: usize>(
    model: &Model,
    input: &Vector2<f64>,
    t: f64,
    start: &State,
    dt: f64,
) -> State {
    let y = SVector::<f64, N>::from_fn(|i, _| start[i]);
    let mut rhs = |_: f64, s: &SVector<f64, N>| model.state_derivative(s, input);
    let next = rk4_step(&mut rhs, t, &y, dt);
    let mut full = State::zeros();
    full.fixed_rows_mut::<N>(0).copy_from(&next);
    full
}

fn inner_loop_torque(
    model: &Model,
    controller: &mut Controller,
    state: &State,
    command: Vector2<f64>,
) -> Vector2<f64> {
    match model.layout().speeds {
        2 => inner_loop_torque_u::<2>(model, controller, state, command),
        3 => inner_loop_torque_u::<3>(model, controller, state, command),
        4 => inner_loop_torque_u::<4>(model, controller, state, command),
        5 => inner_loop_torque_u::<5>(model, controller, state, command),
        _ => inner_loop_torque_u::<6>(model, controller, state, command),
    }
}

fn inner_loop_torque_u<const U: usize>(
    model: &Model,
    controller: &mut Controller,
    state: &State,
    command: Vector2<f64>,
) -> Vector2<f64> {
    let eval = model.evaluate::<U, STATE_CAPACITY>(state, &Vector2::zeros());
    controller.inner_loop::<U>(command, &eval.speeds, &eval.terms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Layout;

    #[test]
    fn defaults_match_a_scenario_velocity_schedule() {
        let text = "[control]\ntype = \"velocity-schedule\"\nsegments = [{ until = 1.0, v = [0.5, 0.0] }]\n";
        let scenario: Scenario = toml::from_str(text).unwrap();
        let stepper = Stepper::from_scenario(&scenario).unwrap();
        assert_eq!(stepper.settings(), StepperSettings::default());
    }

    #[test]
    fn torque_input_is_refused_by_kinematic_dynamics() {
        let mut stepper = Stepper::new(
            Vehicle::paper(Layout::FixedCasters),
            Dynamics::Kinematic,
            StepperSettings::default(),
        )
        .unwrap();
        let e = stepper.step(1e-3, Input::Torque([1.0, 1.0])).unwrap_err();
        assert!(e.to_string().contains("velocity input"), "{e}");
    }
}
