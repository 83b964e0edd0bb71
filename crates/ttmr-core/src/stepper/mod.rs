//! Embedding API for planners: a [`Stepper`] advances one vehicle by fixed RK4 steps with wheel
//! torques or a commanded (v_q, ω_q) through an inner loop, and rolls out piecewise-constant
//! command sequences into a [`Trajectory`] the caller owns and reuses.
//!
//! One step is exactly one control tick of [`Simulation::run`](crate::simulation::Simulation::run): the
//! velocity command is saturated by the [`Limits`], the inner loop
//! ([`InnerSettings`], reaching the command within the step for [`InnerLoop::Ideal`]) turns it
//! into torques from the model's terms at the start of the step, and one RK4 step of
//! [`Model::state_derivative`] follows. Kinematic models take the velocity as prescribed.
//!
//! Everything here is `Send + Sync` and free of global state; [`Stepper::rollout`] takes `&self`,
//! so one stepper can serve rollouts from many threads at once. Results are bit-identical for the
//! same inputs on every call and thread (no randomness, no data-dependent parallelism). See
//! docs/embedding.md.

use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use nalgebra::SVector;

use crate::control::{Command, Controller, InnerSettings, Limits, Schedule, Track};
use crate::error::{Error, Result};
use crate::footprint::{outlines, Outlines};
use crate::kanayama::KanayamaGains;
use crate::model::{Dynamics, LaneModel, Model, Swivel};
use crate::placement::{place, CasterHeadings, Placement};
use crate::reference::Reference;
use crate::scalar::Real;
use crate::state::{with_sizes, SizedCall, State};
pub use crate::tick::Input;
use crate::tick::{tick, tick_state, Drive, Plant};
pub use crate::trajectory::Trajectory;
use crate::validate::check;
use crate::vehicle::Vehicle;

mod derivatives;
mod lanes;

pub(crate) use derivatives::Rolled;
pub use derivatives::{Sensitivities, StepJacobians};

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
            inner: InnerSettings::default(),
            limits: Limits::default(),
        }
    }
}

impl StepperSettings {
    /// Checks every setting; the error names the field, the value and the rule.
    pub fn validate(&self) -> Result<()> {
        let inner = &self.inner;
        check("settings.dt", self.dt, "must be > 0 s", |v| v > 0.0)?;
        check(
            "settings.inner.bandwidth",
            inner.bandwidth,
            "must be > 0 1/s",
            |v| v > 0.0,
        )?;
        check(
            "settings.inner.kp",
            inner.kp,
            "must be ≥ 0 N·m·s/rad",
            |v| v >= 0.0,
        )?;
        check(
            "settings.inner.ki",
            inner.ki,
            "must be ≥ 0 N·m/rad",
            |v| v >= 0.0,
        )?;
        // The torque limit may be infinite (no limit: a scenario's open-loop torque schedule).
        if inner.max_torque.is_nan() || inner.max_torque <= 0.0 {
            return Err(Error::invalid(
                "settings.inner.max_torque",
                inner.max_torque,
                "must be > 0 N·m (infinity: no limit)",
            ));
        }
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

/// One piece of a piecewise-constant command sequence: `input` holds from the end of the
/// previous segment (0 for the first) until `until`, s after the start of the rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// End of the piece, s (strictly increasing along the sequence).
    pub until: f64,
    /// Input held over the piece.
    pub input: Input,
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
        Self::from_model(
            Arc::new(Model::new(vehicle, dynamics, Swivel::Modelled)?),
            settings,
        )
    }

    /// A stepper for a (possibly shared) model, at rest at the origin with the casters trailing.
    pub fn from_model(model: Arc<Model>, settings: StepperSettings) -> Result<Self> {
        settings.validate()?;
        // The command source is unused (the caller commands): an empty schedule allocates
        // nothing.
        let controller = Controller::new(
            Command::Velocity(Schedule {
                until: Vec::new(),
                values: Vec::new(),
            }),
            settings.limits,
            settings.inner,
            settings.dt,
            &model.vehicle().robot,
        );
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
    /// zero; only [`InnerLoop::Pi`](crate::control::InnerLoop::Pi) has memory).
    pub fn reset_inner_loop(&mut self) {
        self.controller.integral = nalgebra::Vector2::zeros();
    }

    /// Outline corners of the robot and every trailer at the current state.
    pub fn outlines(&self) -> Outlines {
        // The state always has the layout's length here.
        outlines(self.model.vehicle(), self.state()).unwrap_or_default()
    }

    /// Advances the state by one control tick of `dt` seconds holding `input` (one RK4 step),
    /// and returns the wheel torques applied [τ_left, τ_right] (NaN for kinematic dynamics). A
    /// non-finite result is an [`Error::Simulation`] and leaves the state as it was.
    pub fn step(&mut self, dt: f64, input: Input) -> Result<[f64; 2]> {
        check("dt", dt, "must be > 0 s", |v| v > 0.0)?;
        if let Some(rule) = input_problem(&self.model, &input) {
            return Err(Error::invalid("input", format!("{input:?}"), rule));
        }
        self.controller.period = dt;
        let (next, torque) = with_sizes(
            self.model.layout(),
            StepOnce {
                model: &self.model,
                controller: &mut self.controller,
                state: &self.state,
                t: self.time,
                dt,
                drive: Drive::input(input),
            },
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
        let state = full_state(&self.model, initial_state)?;
        let steps = self.steps(horizon)?;
        check_commands(&self.model, commands)?;
        self.roll(state, Source::Commands(commands), steps, trajectory)
    }

    /// Rolls out many candidate input sequences of `steps` steps each from one `initial_state`
    /// (what a sampling planner does every cycle): candidate c holds `inputs[c·steps + k]` over
    /// step k. Writes every candidate's initial state and its state after every step into
    /// `states`, cleared and resized to candidates × (steps + 1) × n (candidate after candidate,
    /// layout order), and returns the candidates that failed: a candidate whose state turns
    /// non-finite keeps its states up to the failure and NaN after it. After an error `states`
    /// is empty.
    ///
    /// With the `parallel` feature the candidates run on the current rayon pool. Each candidate
    /// starts from a copy of the stepper's inner-loop memory, as [`Stepper::rollout`] does, and
    /// is bit-identical to [`Stepper::step`] applied input by input from `initial_state`, on any
    /// number of threads. `cancel` is read before each candidate (or group of candidates in
    /// lanes): once it is set the call returns [`Error::Interrupted`].
    ///
    /// Torque candidates of a one-trailer vehicle (paper or exact dynamics) are rolled out in
    /// SIMD lanes ([`crate::lanes`]), with the same bits: four at a time where the CPU has AVX2
    /// (detected at run time), else two at a time on fixed casters (four casters: scalar).
    pub fn rollouts(
        &self,
        initial_state: &[f64],
        inputs: &[Input],
        steps: usize,
        cancel: &AtomicBool,
        states: &mut Vec<f64>,
    ) -> Result<Vec<usize>> {
        // The elements of an earlier call stay initialised in the buffer after `clear`.
        let written = states.len();
        states.clear();
        let state = full_state(&self.model, initial_state)?;
        if steps == 0 || inputs.is_empty() || inputs.len() % steps != 0 {
            return Err(Error::invalid(
                "inputs",
                format!("{} inputs of {steps} steps", inputs.len()),
                "steps ≥ 1 inputs per candidate, at least one candidate",
            ));
        }
        for (i, input) in inputs.iter().enumerate() {
            if let Some(rule) = input_problem(&self.model, input) {
                return Err(Error::invalid(
                    format!("inputs[{i}]"),
                    format!("{input:?}"),
                    format!("{rule} (candidate {}, step {})", i / steps, i % steps),
                ));
            }
        }
        let dim = self.model.layout().len();
        let len = inputs.len() / steps * (steps + 1) * dim;
        // A new buffer is zeroed group by group on the groups' threads (`as_rows`), not by this
        // one: a zeroing pass here (a `calloc` of reused memory is a `memset`) was the serial
        // part of a two-thread call. A buffer of an earlier call as long is not zeroed again.
        if states.capacity() < len {
            *states = Vec::with_capacity(len);
        }
        let failed = with_sizes(
            self.model.layout(),
            Candidates {
                stepper: self,
                state,
                inputs,
                steps,
                cancel,
                states: &mut states.spare_capacity_mut()[..len],
                written: written >= len,
            },
        )?;
        // SAFETY: the call succeeded, so every group ran and its rows went through `as_rows`:
        // all `len` elements are initialised (capacity ≥ len above).
        unsafe { states.set_len(len) };
        Ok(failed)
    }

    /// Rolls out closed-loop tracking of `reference` from `initial_state` for `horizon` seconds:
    /// Kanayama with `gains` on the `track`ed body, saturated by the limits and through the inner
    /// loop of the settings, exactly the ticks of a scenario run with `control.type =
    /// "kanayama"` and RK4 (without its `[disturbance]`). Steps, samples, reuse and errors as in
    /// [`Stepper::rollout`].
    pub fn track(
        &self,
        initial_state: &[f64],
        reference: &Reference,
        gains: KanayamaGains,
        track: Track,
        horizon: f64,
        trajectory: &mut Trajectory,
    ) -> Result<()> {
        let state = full_state(&self.model, initial_state)?;
        let steps = self.steps(horizon)?;
        check_gains(&gains)?;
        self.roll(
            state,
            Source::Tracking {
                reference,
                gains,
                track,
            },
            steps,
            trajectory,
        )
    }

    /// Replays a log of held inputs from `initial_state`: `inputs[k]` holds from `times[k]` to
    /// `times[k + 1]` (a zero-order hold, as a motor controller applies logged torques or wheel
    /// speeds; `inputs.len() + 1 == times.len()`, times strictly increasing, any spacing), each
    /// interval split into ⌈Δt/dt⌉ equal RK4 steps of at most [`StepperSettings::dt`]. The
    /// trajectory gets one sample at each of `times` (the initial state at `times[0]`).
    /// Steps, inner loop and errors as in [`Stepper::rollout`]; the stepper is not changed.
    pub fn replay(
        &self,
        initial_state: &[f64],
        times: &[f64],
        inputs: &[Input],
        trajectory: &mut Trajectory,
    ) -> Result<()> {
        let state = full_state(&self.model, initial_state)?;
        check_replay(&self.model, times, inputs)?;
        let dim = self.model.layout().len();
        trajectory.start(dim, times.len());
        trajectory.push_full(times[0], &state);
        with_sizes(
            self.model.layout(),
            Replay {
                model: &self.model,
                controller: self.controller.clone(),
                state,
                times,
                inputs,
                max_dt: self.dt,
                trajectory,
            },
        )
    }

    /// ⌈horizon/dt⌉ steps.
    fn steps(&self, horizon: f64) -> Result<usize> {
        check("horizon", horizon, "must be > 0 s", |v| v > 0.0)?;
        // 1e-9 keeps 10 s / 1 ms at 10 000 steps despite rounding in the division.
        Ok(((horizon / self.dt) - 1e-9).ceil().max(1.0) as usize)
    }

    fn roll(
        &self,
        state: State,
        source: Source<'_>,
        steps: usize,
        trajectory: &mut Trajectory,
    ) -> Result<()> {
        let dim = self.model.layout().len();
        trajectory.start(dim, steps + 1);
        trajectory.push_full(0.0, &state);
        let mut controller = self.controller.clone();
        if let Source::Tracking { gains, track, .. } = source {
            controller.command = Command::Kanayama { gains, track };
        }
        with_sizes(
            self.model.layout(),
            Roll {
                model: &self.model,
                controller,
                state,
                source,
                steps,
                dt: self.dt,
                trajectory,
            },
        )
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
        let layout = self.model.layout();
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
        let y = place(
            &self.model,
            &Placement {
                robot_pose: pose,
                hitch_angles,
                speeds: velocity,
                trailer_yaw_rates: &[],
                casters: CasterHeadings::Rolling {
                    backwards: velocity[0] < 0.0,
                },
            },
        );
        Ok(y.as_slice()[..layout.len()].to_vec())
    }
}

/// What commands a rollout.
#[derive(Clone, Copy)]
pub(crate) enum Source<'a> {
    /// A piecewise-constant command sequence (checked).
    Commands(&'a [Segment]),
    /// One input per step: step k holds `inputs[k]`.
    Steps(&'a [Input]),
    /// Kanayama tracking of a reference.
    Tracking {
        reference: &'a Reference,
        gains: KanayamaGains,
        track: Track,
    },
    /// The controller's own command source (a scenario's `[control]`), tracking the reference
    /// if it has one.
    Own(Option<&'a Reference>),
}

/// One tick at the layout's sizes.
struct StepOnce<'a> {
    model: &'a Model,
    controller: &'a mut Controller,
    state: &'a State,
    t: f64,
    dt: f64,
    drive: Drive<'a, f64>,
}

impl SizedCall for StepOnce<'_> {
    type Output = Result<(State, [f64; 2])>;

    fn call<const U: usize, const N: usize>(self) -> Self::Output {
        let y = SVector::<f64, N>::from_fn(|i, _| self.state[i]);
        let plant = Plant {
            model: self.model,
            controller_model: None,
        };
        let (decision, next) =
            tick::<U, N, f64, f64>(plant, self.controller, self.drive, self.t, self.dt, &y)?;
        let mut full = State::zeros();
        full.fixed_rows_mut::<N>(0).copy_from(&next);
        Ok((full, [decision.torque[0], decision.torque[1]]))
    }
}

/// A rollout at the layout's sizes.
struct Roll<'a> {
    model: &'a Model,
    controller: Controller,
    state: State,
    source: Source<'a>,
    steps: usize,
    dt: f64,
    trajectory: &'a mut Trajectory,
}

impl SizedCall for Roll<'_> {
    type Output = Result<()>;

    fn call<const U: usize, const N: usize>(self) -> Result<()> {
        let Roll {
            model,
            mut controller,
            state,
            source,
            steps,
            dt,
            trajectory,
        } = self;
        let dim = model.layout().len();
        let y = SVector::<f64, N>::from_fn(|i, _| state[i]);
        roll::<U, N, f64, f64>(model, &mut controller, source, steps, dt, y, |t, y| {
            trajectory.push_slice(t, &y.as_slice()[..dim])
        })
    }
}

/// Batch rollouts at the layout's sizes ([`Stepper::rollouts`]).
struct Candidates<'a> {
    stepper: &'a Stepper,
    state: State,
    inputs: &'a [Input],
    steps: usize,
    cancel: &'a AtomicBool,
    states: &'a mut [MaybeUninit<f64>],
    /// Every element of `states` holds an earlier call's value (see `as_rows`).
    written: bool,
}

impl SizedCall for Candidates<'_> {
    type Output = Result<Vec<usize>>;

    fn call<const U: usize, const N: usize>(self) -> Result<Vec<usize>> {
        let Candidates {
            stepper,
            state,
            inputs,
            steps,
            cancel,
            states,
            written,
        } = self;
        let dim = stepper.model.layout().len();
        let y = SVector::<f64, N>::from_fn(|i, _| state[i]);
        // Candidate c into its rows: Ok(true) if it failed.
        let one = |(inputs, rows): (&[Input], &mut [f64])| -> Result<bool> {
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Interrupted { t: 0.0 });
            }
            rows[..dim].copy_from_slice(&y.as_slice()[..dim]);
            let mut controller = stepper.controller.clone();
            let mut k = 0;
            let rolled = roll::<U, N, f64, f64>(
                &stepper.model,
                &mut controller,
                Source::Steps(inputs),
                steps,
                stepper.dt,
                y,
                |_, y| {
                    k += 1;
                    rows[k * dim..(k + 1) * dim].copy_from_slice(&y.as_slice()[..dim]);
                },
            );
            match rolled {
                Ok(()) => Ok(false),
                Err(Error::Simulation { .. }) => {
                    // NaN from the failed step on.
                    rows[(k + 1) * dim..].fill(f64::NAN);
                    Ok(true)
                }
                Err(e) => Err(e),
            }
        };
        let rows = (steps + 1) * dim;
        // Torques on a dynamic model need no controller: a group of candidates at a time goes
        // through the model in lanes, each lane its candidate's scalar rollout bit for bit —
        // where lanes pay, as wide as the CPU's registers (`LaneModel`).
        let lanes = LaneModel::for_model(&stepper.model);
        let width = lanes.as_ref().map_or(1, LaneModel::width);
        let group = |(inputs, rows_of): (&[Input], &mut [MaybeUninit<f64>])| -> Result<Vec<bool>> {
            let rows_of = as_rows(rows_of, written);
            let torques = inputs.iter().all(|i| matches!(i, Input::Torque(_)));
            match &lanes {
                Some(lanes) if torques && inputs.len() == width * steps => {
                    if cancel.load(Ordering::Relaxed) {
                        return Err(Error::Interrupted { t: 0.0 });
                    }
                    Ok(lanes.roll::<N>(&y, inputs, steps, stepper.dt, rows_of))
                }
                _ => inputs
                    .chunks(steps)
                    .zip(rows_of.chunks_mut(rows))
                    .map(one)
                    .collect(),
            }
        };
        let (inputs_per_group, rows_per_group) = (width * steps, width * rows);
        #[cfg(feature = "parallel")]
        let failed: Vec<bool> = {
            use rayon::prelude::*;
            inputs
                .par_chunks(inputs_per_group)
                .zip(states.par_chunks_mut(rows_per_group))
                .map(group)
                .collect::<Result<Vec<Vec<bool>>>>()?
                .concat()
        };
        #[cfg(not(feature = "parallel"))]
        let failed: Vec<bool> = inputs
            .chunks(inputs_per_group)
            .zip(states.chunks_mut(rows_per_group))
            .map(group)
            .collect::<Result<Vec<Vec<bool>>>>()?
            .concat();
        Ok(failed
            .iter()
            .enumerate()
            .filter_map(|(c, &f)| f.then_some(c))
            .collect())
    }
}

/// `rows` as the `f64`s they hold, set to zero first unless they were `written` by an earlier
/// call: the thread that rolls out a group of candidates initialises the group's rows just
/// before it writes them (in its cache).
fn as_rows(rows: &mut [MaybeUninit<f64>], written: bool) -> &mut [f64] {
    if !written {
        rows.fill(MaybeUninit::new(0.0));
    }
    // SAFETY: every element is initialised (just now, or by the earlier call whose values the
    // cleared buffer still holds), and `MaybeUninit<f64>` has the layout of `f64`.
    unsafe { &mut *(rows as *mut [MaybeUninit<f64>] as *mut [f64]) }
}

/// A replay at the layout's sizes.
struct Replay<'a> {
    model: &'a Model,
    controller: Controller,
    state: State,
    times: &'a [f64],
    inputs: &'a [Input],
    max_dt: f64,
    trajectory: &'a mut Trajectory,
}

impl SizedCall for Replay<'_> {
    type Output = Result<()>;

    fn call<const U: usize, const N: usize>(self) -> Result<()> {
        let Replay {
            model,
            mut controller,
            state,
            times,
            inputs,
            max_dt,
            trajectory,
        } = self;
        let dim = model.layout().len();
        let y = SVector::<f64, N>::from_fn(|i, _| state[i]);
        replay::<U, N, f64, f64>(model, &mut controller, times, inputs, max_dt, y, |t, y| {
            trajectory.push_slice(t, &y.as_slice()[..dim])
        })
    }
}

/// The ticks of a replay (see [`Stepper::replay`]) in any scalar, `sample`d at each of
/// `times[1..]`: the one loop of [`Stepper::replay`] and its sensitivities.
pub(crate) fn replay<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    model: &Model<P>,
    controller: &mut Controller<S>,
    times: &[f64],
    inputs: &[Input],
    max_dt: f64,
    mut y: SVector<S, N>,
    mut sample: impl FnMut(f64, &SVector<S, N>),
) -> Result<()> {
    let plant = Plant {
        model,
        controller_model: None,
    };
    for (k, input) in inputs.iter().enumerate() {
        let (start, span) = (times[k], times[k + 1] - times[k]);
        // 1e-9 keeps 10 ms / 1 ms at 10 steps despite rounding in the division.
        let steps = ((span / max_dt) - 1e-9).ceil().max(1.0) as usize;
        let h = span / steps as f64;
        controller.period = h;
        for j in 0..steps {
            let t = start + j as f64 * h;
            let next = tick_state::<U, N, P, S>(plant, controller, Drive::input(*input), t, h, &y)?;
            y = next;
        }
        sample(times[k + 1], &y);
    }
    Ok(())
}

/// The ticks of a rollout from `y` in any scalar (dual numbers: sensitivities), `sample`d
/// after every step with its time. The one loop of [`Stepper::rollout`], [`Stepper::track`]
/// and their sensitivities.
#[allow(clippy::too_many_arguments)]
fn roll<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    model: &Model<P>,
    controller: &mut Controller<S>,
    source: Source<'_>,
    steps: usize,
    dt: f64,
    mut y: SVector<S, N>,
    mut sample: impl FnMut(f64, &SVector<S, N>),
) -> Result<()> {
    controller.period = dt;
    let plant = Plant {
        model,
        controller_model: None,
    };
    let mut segment = 0;
    for k in 0..steps {
        let t = k as f64 * dt;
        let drive = match source {
            Source::Commands(commands) => {
                while segment < commands.len() && commands[segment].until <= t {
                    segment += 1;
                }
                let after_last = commands[commands.len() - 1].input.zero_like();
                Drive::input(commands.get(segment).map_or(after_last, |s| s.input))
            }
            Source::Steps(inputs) => Drive::input(inputs[k]),
            Source::Tracking { reference, .. } => Drive::Controller(Some(reference)),
            Source::Own(reference) => Drive::Controller(reference),
        };
        let next = tick_state::<U, N, P, S>(plant, controller, drive, t, dt, &y)?;
        y = next;
        sample((k + 1) as f64 * dt, &y);
    }
    Ok(())
}

/// Kanayama gains of a tracking rollout: each ≥ 0.
fn check_gains(gains: &KanayamaGains) -> Result<()> {
    for (field, gain) in [
        ("gains.k_x", gains.k_x),
        ("gains.k_y", gains.k_y),
        ("gains.k_theta", gains.k_theta),
    ] {
        check(field, gain, "must be ≥ 0", |v| v >= 0.0)?;
    }
    Ok(())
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

/// The times and inputs of a replay: at least two finite, strictly increasing times and one
/// input fewer, each one the model can take.
fn check_replay(model: &Model, times: &[f64], inputs: &[Input]) -> Result<()> {
    if times.len() < 2 || inputs.len() + 1 != times.len() {
        return Err(Error::invalid(
            "inputs",
            format!("{} inputs for {} times", inputs.len(), times.len()),
            "one input per interval: at least two times and one input fewer",
        ));
    }
    for (i, pair) in times.windows(2).enumerate() {
        if !(pair[0].is_finite() && pair[1].is_finite() && pair[1] > pair[0]) {
            return Err(Error::invalid(
                format!("times[{}]", i + 1),
                pair[1],
                format!(
                    "must be finite and greater than the time before ({} s)",
                    pair[0]
                ),
            ));
        }
    }
    for (i, input) in inputs.iter().enumerate() {
        if let Some(rule) = input_problem(model, input) {
            return Err(Error::invalid(
                format!("inputs[{i}]"),
                format!("{input:?}"),
                rule,
            ));
        }
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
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
