//! The control tick: the one function that advances a vehicle by one control period, used by
//! [`Simulation`](crate::simulation::Simulation) runs and by [`Stepper`](crate::stepper::Stepper)
//! steps and rollouts alike.
//!
//! A tick is two stages. [`decide`] observes the plant at the start state, lets the controller
//! decide — a caller's [`Input`], or the controller's own command source (a schedule, or Kanayama
//! tracking of a reference) — saturates the velocity command, turns it into wheel torques through
//! the inner loop (from the model the controller believes in), adds the plant's torque
//! disturbance and evaluates the first integrator stage. [`advance`] then integrates one period
//! holding that input, by one RK4 step or adaptively by Dormand–Prince (restarted at the tick,
//! where the input jumps), and locates a jackknife inside the period. The input is held
//! constant over the period (zero-order hold). A run records between the two stages; a stepper
//! calls [`tick`].

use nalgebra::{SMatrix, SVector, Vector2};

use crate::control::{Command, Controller, TrackedPoses};
use crate::error::{Error, Result};
use crate::integrate::{locate_event, rk4_step, rk4_step_from, Dopri5};
use crate::kanayama::TrackingError;
use crate::model::{Dynamics, Evaluation, Model};
use crate::random::Stream;
use crate::reference::{Reference, ReferenceSample};
use crate::scalar::Real;
use crate::state::{StateLayout, THETA_Q, X_N, Y_N};

/// The input a caller holds over one step.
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

/// What decides the input of a tick.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Drive<'a, S: Real = f64> {
    /// The caller's input: torques (`torque`) or a velocity command, its two values in the
    /// scalar of the tick (dual numbers: seeded for ∂/∂u).
    Input { torque: bool, values: Vector2<S> },
    /// The controller's command source, tracking `reference` if it has one.
    Controller(Option<&'a Reference>),
}

impl<S: Real> Drive<'_, S> {
    /// A caller's input.
    pub(crate) fn input(input: Input) -> Self {
        let (torque, [a, b]) = match input {
            Input::Torque(v) => (true, v),
            Input::Velocity(v) => (false, v),
        };
        Drive::Input {
            torque,
            values: Vector2::new(S::from(a), S::from(b)),
        }
    }
}

/// The plant and the model its controller believes in.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plant<'a, P: Real = f64> {
    /// The model integrated (its constants in P: dual numbers for parameter sensitivities).
    pub model: &'a Model<P>,
    /// The model the inner loop computes torques from; `None`: the plant's own.
    pub controller_model: Option<&'a Model>,
}

/// Torque disturbance added to the commanded torques of a dynamic plant (`[disturbance]`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TorqueDisturbance {
    /// Constant bias per wheel, N·m.
    pub bias: Vector2<f64>,
    /// Standard deviation of the white noise per wheel and tick, N·m.
    pub sigma: f64,
    /// The noise stream.
    pub noise: Stream,
}

/// What the controller decided at the start of a tick, with the plant's first stage there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Decision<const U: usize, const N: usize, S: Real = f64> {
    /// The state integrated from (kinematic dynamics: the speeds set to the command).
    pub state: SVector<S, N>,
    /// The plant's input held over the tick: torques, or the velocity for kinematic dynamics.
    pub input: Vector2<S>,
    /// Wheel torques applied [τ_left, τ_right], N·m (NaN for kinematic dynamics).
    pub torque: Vector2<S>,
    /// The torques the controller commanded, before the plant's disturbance, N·m.
    pub commanded_torque: Vector2<S>,
    /// Tracking error of the tracked body (NaN without tracking).
    pub error: TrackingError,
    /// The reference at the tick, if tracking.
    pub reference: Option<ReferenceSample>,
    /// World position of q.
    pub robot_position: Vector2<S>,
    /// Generalized speeds observed at the start state.
    pub speeds: SVector<S, U>,
    /// τ̄_d of the plant at the start, with the acceleration the input produces (eqs 21–23).
    pub tau_d: SVector<S, U>,
    /// The first integrator stage, ẋ at the start state.
    pub derivative: SVector<S, N>,
}

/// The tracking error of a tick without tracking.
pub(crate) const NO_TRACKING: TrackingError = TrackingError {
    x: f64::NAN,
    y: f64::NAN,
    theta: f64::NAN,
};

/// Stage one of a tick at time `t` and state `y`: observe, decide, apply the inner loop and the
/// disturbance, evaluate the first stage. In any scalar S (dual numbers carry ∂/∂x, ∂/∂u or
/// ∂/∂p through the controller and the plant; the tracking error is recorded by value).
pub(crate) fn decide<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    plant: Plant<'_, P>,
    controller: &mut Controller<S>,
    drive: Drive<'_, S>,
    disturbance: Option<&mut TorqueDisturbance>,
    t: f64,
    y: &SVector<S, N>,
) -> Decision<U, N, S> {
    let observed = plant.model.evaluate::<U, N, S>(y, &Vector2::zeros());
    decide_observed(plant, controller, drive, disturbance, t, y, &observed)
}

/// [`decide`] with the plant already evaluated at `y` (zero input): `observed` is what
/// `plant.model.evaluate` gives there, bit for bit (a lane of the lane model's evaluation, in
/// MPPI's samples).
pub(crate) fn decide_observed<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    plant: Plant<'_, P>,
    controller: &mut Controller<S>,
    drive: Drive<'_, S>,
    disturbance: Option<&mut TorqueDisturbance>,
    t: f64,
    y: &SVector<S, N>,
    observed: &Evaluation<U, S>,
) -> Decision<U, N, S> {
    let mut decision = decide_input(plant, controller, drive, disturbance, t, y, observed);
    (decision.derivative, decision.tau_d) =
        first_stage(plant.model, observed, &decision.state, &decision.input);
    decision
}

/// [`decide_observed`] but its last step: the input decided, the decision's `derivative` and
/// `tau_d` left zero for [`first_stage`] to give (lane runs compute it for all lanes at once).
/// Always inlined, so that [`decide_observed`] (the scalar tick's) stays one function, without
/// a call and a copy of the decision.
#[inline(always)]
pub(crate) fn decide_input<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    plant: Plant<'_, P>,
    controller: &mut Controller<S>,
    drive: Drive<'_, S>,
    disturbance: Option<&mut TorqueDisturbance>,
    t: f64,
    y: &SVector<S, N>,
    observed: &Evaluation<U, S>,
) -> Decision<U, N, S> {
    let model = plant.model;
    let layout = model.layout();
    let kinematic = model.dynamics() == Dynamics::Kinematic;
    let mut velocity = Vector2::repeat(S::from(f64::NAN));
    let mut error = NO_TRACKING;
    // A run samples its reference at every tick (recorded even under a schedule).
    let reference = match drive {
        Drive::Controller(Some(path)) => Some(path.sample(t)),
        _ => None,
    };
    // A torque to apply as is, or a saturated velocity command for the inner loop.
    let torque_input = match (drive, &controller.command) {
        (
            Drive::Input {
                torque: true,
                values,
            },
            _,
        ) => Some(values),
        (Drive::Input { values, .. }, _) => {
            velocity = controller.saturate(values);
            None
        }
        (Drive::Controller(_), Command::Torque(schedule)) => {
            let limit = controller.inner.max_torque;
            Some(schedule.at(t).map(|tau| S::from(tau.clamp(-limit, limit))))
        }
        (Drive::Controller(_), _) => {
            let poses = TrackedPoses {
                robot: [
                    observed.robot_position.x,
                    observed.robot_position.y,
                    y[THETA_Q],
                ],
                trailer: [y[X_N], y[Y_N], y[layout.theta_trailer(0)]],
                headings: std::array::from_fn(|i| {
                    if i < layout.trailers {
                        y[layout.theta_trailer(i)]
                    } else {
                        S::zero()
                    }
                }),
            };
            if let Some((command, e)) =
                controller.velocity_command(t, reference.as_ref(), &poses, model.vehicle())
            {
                velocity = command;
                error = e.value();
            } else {
                velocity = Vector2::zeros();
            }
            None
        }
    };
    let commanded = match torque_input {
        Some(tau) => tau,
        None if kinematic => Vector2::repeat(S::from(f64::NAN)),
        None => match plant.controller_model {
            None => controller.inner_loop::<U>(velocity, &observed.speeds, &observed.terms),
            Some(believed) => {
                let terms = believed.evaluate::<U, N, S>(y, &Vector2::zeros());
                controller.inner_loop::<U>(velocity, &terms.speeds, &terms.terms)
            }
        },
    };
    let torque = match disturbance {
        Some(d) if !kinematic => {
            let [a, b] = d.noise.normal_pair(d.sigma);
            commanded + d.bias.map(S::from) + Vector2::new(S::from(a), S::from(b))
        }
        _ => commanded,
    };
    let mut state = *y;
    let input = if kinematic {
        state[layout.v_q()] = velocity[0];
        state[layout.omega_q()] = velocity[1];
        velocity
    } else {
        torque
    };
    Decision {
        state,
        input,
        torque,
        commanded_torque: commanded,
        error,
        reference,
        robot_position: observed.robot_position,
        speeds: observed.speeds,
        tau_d: SVector::zeros(),
        derivative: SVector::zeros(),
    }
}

/// The first integrator stage ẋ of a decision at `state` under `input`, and τ̄_d there with the
/// acceleration it gives (eqs 19, 21–23), from the plant's observation at the tick's state
/// (`observed`; its terms do not depend on the input). Kinematic dynamics: the speeds of
/// `state` were set to the command, so the stage is evaluated again. Always inlined, so that
/// the lane kernels compile it with their instruction sets.
#[inline(always)]
pub(crate) fn first_stage<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    model: &Model<P>,
    observed: &Evaluation<U, S>,
    state: &SVector<S, N>,
    input: &Vector2<S>,
) -> (SVector<S, N>, SVector<S, U>) {
    if model.dynamics() == Dynamics::Kinematic {
        return (
            model.state_derivative(state, input),
            observed.terms.swivel_bias,
        );
    }
    let derivative = model.derivative_of(observed, input);
    let first = model.layout().first_speed;
    let acceleration = SVector::<S, U>::from_fn(|k, _| derivative[first + k]);
    let terms = &observed.terms;
    let mut tau_d = terms.swivel_bias;
    for (row, tau) in tau_d.iter_mut().enumerate() {
        *tau = product_row(&terms.swivel_mass, row, &acceleration) + *tau;
    }
    (derivative, tau_d)
}

/// Row `row` of M v as nalgebra's `M * v` computes it (column by column, each term
/// `(1·M_ij)·v_j + 1·sum`), so the same bits in every scalar, dual numbers included. Always
/// inlined: nalgebra's product stays a call to its gemv inside the lane kernels, compiled for
/// the baseline instruction set.
#[inline(always)]
fn product_row<S: Real, const U: usize>(
    matrix: &SMatrix<S, U, U>,
    row: usize,
    vector: &SVector<S, U>,
) -> S {
    let one = S::one();
    let mut sum = one * matrix[(row, 0)] * vector[0];
    for column in 1..U {
        sum = one * matrix[(row, column)] * vector[column] + one * sum;
    }
    sum
}

/// How the plant is integrated over a tick.
#[derive(Debug, Clone)]
pub(crate) enum Integrator<const N: usize> {
    /// One classic RK4 step per tick.
    Rk4,
    /// Adaptive Dormand–Prince 5(4), restarted at every tick.
    Dopri5(Box<Dopri5<N>>),
    /// Dormand–Prince 5(4) carried across the ticks of an open-loop schedule.
    Held(Box<Held<N>>),
}

/// Dormand–Prince 5(4) for an input that only an open-loop schedule sets: restarted only at a
/// tick where the input changes, its steps pass the ticks in between (each tick's state is its
/// dense output there) and end at the next change, [`Held::until`].
#[derive(Debug, Clone)]
pub(crate) struct Held<const N: usize> {
    stepper: Dopri5<N>,
    /// The input the stepper integrates with, once started.
    input: Option<Vector2<f64>>,
    /// The next tick at which the schedule's input changes (or t_end), s: no step passes it.
    pub until: f64,
    /// A jackknife located in the last step, past the tick that took it.
    pending: Option<(f64, SVector<f64, N>)>,
}

impl<const N: usize> Held<N> {
    /// A carried integration with `stepper`, its first restart at the first tick.
    pub(crate) fn new(stepper: Dopri5<N>) -> Self {
        Held {
            stepper,
            input: None,
            until: f64::NAN,
            pending: None,
        }
    }
}

/// The end of a tick.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Advanced<const N: usize> {
    /// The state at the end of the period (or where the integrator stopped at an event).
    pub state: SVector<f64, N>,
    /// A jackknife inside the period: its time and state.
    pub jackknife: Option<(f64, SVector<f64, N>)>,
    /// Right-hand-side evaluations spent.
    pub evaluations: u64,
}

/// Stage two of a tick: integrates from `decision.state` at `t` over `h` seconds (to
/// `t_next`; RK4 takes the step `h` as given, DP5 integrates to `t_next`) holding the decided
/// input, and locates the first time max |Δθ| reaches `jackknife_angle` (if given): by the
/// DP5 root finder on its dense output, or on the RK4 step's cubic Hermite interpolant. A non-finite state is an
/// [`Error::Simulation`].
pub(crate) fn advance<const U: usize, const N: usize>(
    model: &Model,
    decision: &Decision<U, N>,
    integrator: &mut Integrator<N>,
    t: f64,
    (t_next, h): (f64, f64),
    jackknife_angle: Option<f64>,
) -> Result<Advanced<N>> {
    let layout = model.layout();
    let input = decision.input;
    let y = &decision.state;
    let mut rhs = |_: f64, s: &SVector<f64, N>| model.state_derivative(s, &input);
    let mut jackknife = None;
    let (state, evaluations) = match integrator {
        Integrator::Rk4 => {
            let next = rk4_step_from(&mut rhs, t, y, &decision.derivative, h);
            return rk4_advanced(model, decision, next, t, h, jackknife_angle);
        }
        Integrator::Dopri5(stepper) => {
            // A new input: restart with the first stage known and the step size the controller
            // last proposed.
            stepper.restart(&mut rhs, t, y, &decision.derivative)?;
            while stepper.t() < t_next {
                stepper.step(&mut rhs, t_next)?;
                if let Some(limit) = jackknife_angle {
                    if let Some(t_event) =
                        stepper.find_event(|_, s| max_abs_hitch(s, layout) - limit)
                    {
                        jackknife = Some((t_event, stepper.dense(t_event)));
                        break;
                    }
                }
            }
            (*stepper.y(), 1 + stepper.stats().fevals)
        }
        Integrator::Held(held) => {
            // The same input as the last tick: the integration goes on where it is.
            let spent = if held.input == Some(input) {
                held.stepper.stats().fevals
            } else {
                held.stepper.restart(&mut rhs, t, y, &decision.derivative)?;
                held.input = Some(input);
                held.pending = None;
                0
            };
            let stepper = &mut held.stepper;
            while stepper.t() < t_next && held.pending.is_none() {
                stepper.step(&mut rhs, held.until)?;
                if let Some(limit) = jackknife_angle {
                    if let Some(t_event) =
                        stepper.find_event(|_, s| max_abs_hitch(s, layout) - limit)
                    {
                        held.pending = Some((t_event, stepper.dense(t_event)));
                    }
                }
            }
            jackknife = held.pending.filter(|&(t_event, _)| t_event <= t_next);
            // t_next lies in the last step (dense() returns its ends as stored).
            let state = match jackknife {
                Some((_, event)) => event,
                None => stepper.dense(t_next),
            };
            (state, 1 + stepper.stats().fevals - spent)
        }
    };
    finite(layout, state, jackknife, evaluations, t)
}

/// The end of an RK4 tick of `h` from `decision.state` at `t` that reached `next`: the
/// jackknife, if max |Δθ| reaches `jackknife_angle` inside the step, located on the step's
/// cubic Hermite interpolant; a non-finite `next` is an [`Error::Simulation`]. [`advance`]'s
/// RK4 branch, and lane runs' per lane.
pub(crate) fn rk4_advanced<const U: usize, const N: usize>(
    model: &Model,
    decision: &Decision<U, N>,
    next: SVector<f64, N>,
    t: f64,
    h: f64,
    jackknife_angle: Option<f64>,
) -> Result<Advanced<N>> {
    let layout = model.layout();
    let y = &decision.state;
    let mut evaluations = 4;
    let mut jackknife = None;
    if let Some(limit) = jackknife_angle {
        let g0 = max_abs_hitch(y, layout) - limit;
        let g1 = max_abs_hitch(&next, layout) - limit;
        if g0 < 0.0 && g1 >= 0.0 {
            // The step's cubic Hermite interpolant (values and slopes at both ends, third
            // order: ~h⁴ within a step), its root located to 1e-12 s.
            let slope = model.state_derivative(&next, &decision.input);
            evaluations += 1;
            let at = |s: f64| hermite(y, &decision.derivative, &next, &slope, (s - t) / h, h);
            let g = |s: f64| max_abs_hitch(&at(s), layout) - limit;
            let t_event = locate_event(g, t, t + h, g0, g1, EVENT_TOLERANCE);
            jackknife = Some((t_event, at(t_event)));
        }
    }
    finite(layout, next, jackknife, evaluations, t)
}

/// The end of a tick, unless its state is non-finite ([`Error::Simulation`] at `t`).
fn finite<const N: usize>(
    layout: &StateLayout,
    state: SVector<f64, N>,
    jackknife: Option<(f64, SVector<f64, N>)>,
    evaluations: u64,
    t: f64,
) -> Result<Advanced<N>> {
    if !state.as_slice()[..layout.len()]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(non_finite(t));
    }
    Ok(Advanced {
        state,
        jackknife,
        evaluations,
    })
}

/// Tolerance of the jackknife time within an RK4 step, s.
const EVENT_TOLERANCE: f64 = 1e-12;

/// The cubic Hermite interpolant of one step of `h` at fraction `theta` ∈ [0, 1] from the values
/// `y0`, `y1` and slopes `f0`, `f1` at its ends.
fn hermite<const N: usize>(
    y0: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    f1: &SVector<f64, N>,
    theta: f64,
    h: f64,
) -> SVector<f64, N> {
    let (t2, t3) = (theta * theta, theta * theta * theta);
    let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    let h10 = t3 - 2.0 * t2 + theta;
    let h01 = -2.0 * t3 + 3.0 * t2;
    let h11 = t3 - t2;
    y0 * h00 + f0 * (h10 * h) + y1 * h01 + f1 * (h11 * h)
}

/// One whole tick of `dt` from (`t`, `y`) with RK4 and no disturbance, as a stepper takes it:
/// the decision and the state at `t + dt`. In any scalar: the f64 tick is the value part of
/// the dual one (step Jacobians and sensitivities, docs/derivatives.md). A non-finite state is
/// an [`Error::Simulation`].
pub(crate) fn tick<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    plant: Plant<'_, P>,
    controller: &mut Controller<S>,
    drive: Drive<'_, S>,
    t: f64,
    dt: f64,
    y: &SVector<S, N>,
) -> Result<(Decision<U, N, S>, SVector<S, N>)> {
    let decision = decide::<U, N, P, S>(plant, controller, drive, None, t, y);
    let input = decision.input;
    let model = plant.model;
    let mut rhs = |_: f64, s: &SVector<S, N>| model.state_derivative(s, &input);
    let state = rk4_step_from(&mut rhs, t, &decision.state, &decision.derivative, dt);
    all_finite(model.layout(), &state, t)?;
    Ok((decision, state))
}

/// [`tick`]'s end state alone, as rollouts and replays keep it. A caller's torques on a
/// dynamic plant need no observation: the input is applied as given, the state is integrated
/// from as it is, and the first RK4 stage is the right-hand side there — the value [`decide`]
/// derives from its observation, bit for bit — so the decision is not made.
pub(crate) fn tick_state<const U: usize, const N: usize, P: Real, S: Real + From<P>>(
    plant: Plant<'_, P>,
    controller: &mut Controller<S>,
    drive: Drive<'_, S>,
    t: f64,
    dt: f64,
    y: &SVector<S, N>,
) -> Result<SVector<S, N>> {
    let model = plant.model;
    match drive {
        Drive::Input {
            torque: true,
            values,
        } if model.dynamics() != Dynamics::Kinematic => {
            let mut rhs = |_: f64, s: &SVector<S, N>| model.state_derivative(s, &values);
            let state = rk4_step(&mut rhs, t, y, dt);
            all_finite(model.layout(), &state, t)?;
            Ok(state)
        }
        _ => tick::<U, N, P, S>(plant, controller, drive, t, dt, y).map(|(_, state)| state),
    }
}

/// An [`Error::Simulation`] at `t` unless every component of `state` the layout has is finite
/// (dual numbers: their values).
fn all_finite<const N: usize, S: Real>(
    layout: &StateLayout,
    state: &SVector<S, N>,
    t: f64,
) -> Result<()> {
    if state.as_slice()[..layout.len()]
        .iter()
        .all(|v| v.re().is_finite())
    {
        Ok(())
    } else {
        Err(non_finite(t))
    }
}

/// The error of a tick that left the state non-finite.
fn non_finite(t: f64) -> Error {
    Error::simulation(
        t,
        "non-finite state (the dynamics blew up or the mass matrix became singular)",
    )
}

/// Largest |hitch angle| over the chain, rad.
pub(crate) fn max_abs_hitch<const N: usize>(y: &SVector<f64, N>, layout: &StateLayout) -> f64 {
    worst_hitch(y, layout).1.abs()
}

/// (1-based trailer index, hitch angle Δθ_i = θ_n,i − θ_(i−1)) of the largest |hitch angle|.
pub(crate) fn worst_hitch<const N: usize>(
    y: &SVector<f64, N>,
    layout: &StateLayout,
) -> (usize, f64) {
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
