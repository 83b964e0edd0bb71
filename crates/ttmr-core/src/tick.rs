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

use nalgebra::{SVector, Vector2};

use crate::control::{Command, Controller, TrackedPoses};
use crate::error::{Error, Result};
use crate::integrate::{rk4_step_from, Dopri5};
use crate::kanayama::TrackingError;
use crate::model::{Dynamics, Model};
use crate::random::Stream;
use crate::reference::{Reference, ReferenceSample};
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
pub(crate) enum Drive<'a> {
    /// The caller's input.
    Input(Input),
    /// The controller's command source, tracking `reference` if it has one.
    Controller(Option<&'a Reference>),
}

/// The plant and the model its controller believes in.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plant<'a> {
    /// The model integrated.
    pub model: &'a Model,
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
pub(crate) struct Decision<const U: usize, const N: usize> {
    /// The state integrated from (kinematic dynamics: the speeds set to the command).
    pub state: SVector<f64, N>,
    /// The plant's input held over the tick: torques, or the velocity for kinematic dynamics.
    pub input: Vector2<f64>,
    /// Wheel torques applied [τ_left, τ_right], N·m (NaN for kinematic dynamics).
    pub torque: Vector2<f64>,
    /// The torques the controller commanded, before the plant's disturbance, N·m.
    pub commanded_torque: Vector2<f64>,
    /// Tracking error of the tracked body (NaN without tracking).
    pub error: TrackingError,
    /// The reference at the tick, if tracking.
    pub reference: Option<ReferenceSample>,
    /// World position of q.
    pub robot_position: Vector2<f64>,
    /// Generalized speeds observed at the start state.
    pub speeds: SVector<f64, U>,
    /// τ̄_d of the plant at the start, with the acceleration the input produces (eqs 21–23).
    pub tau_d: SVector<f64, U>,
    /// The first integrator stage, ẋ at the start state.
    pub derivative: SVector<f64, N>,
}

/// The tracking error of a tick without tracking.
pub(crate) const NO_TRACKING: TrackingError = TrackingError {
    x: f64::NAN,
    y: f64::NAN,
    theta: f64::NAN,
};

/// Stage one of a tick at time `t` and state `y`: observe, decide, apply the inner loop and the
/// disturbance, evaluate the first stage.
pub(crate) fn decide<const U: usize, const N: usize>(
    plant: Plant<'_>,
    controller: &mut Controller,
    drive: Drive<'_>,
    disturbance: Option<&mut TorqueDisturbance>,
    t: f64,
    y: &SVector<f64, N>,
) -> Decision<U, N> {
    let model = plant.model;
    let layout = model.layout();
    let kinematic = model.dynamics() == Dynamics::Kinematic;
    let observed = model.evaluate::<U, N>(y, &Vector2::zeros());
    let mut velocity = Vector2::repeat(f64::NAN);
    let mut error = NO_TRACKING;
    // A run samples its reference at every tick (recorded even under a schedule).
    let reference = match drive {
        Drive::Controller(Some(path)) => Some(path.sample(t)),
        _ => None,
    };
    // A torque to apply as is, or a saturated velocity command for the inner loop.
    let torque_input = match (drive, &controller.command) {
        (Drive::Input(Input::Torque(tau)), _) => Some(Vector2::new(tau[0], tau[1])),
        (Drive::Input(Input::Velocity(command)), _) => {
            velocity = controller.saturate(Vector2::new(command[0], command[1]));
            None
        }
        (Drive::Controller(_), Command::Torque(schedule)) => {
            let limit = controller.inner.max_torque;
            Some(schedule.at(t).map(|tau| tau.clamp(-limit, limit)))
        }
        (Drive::Controller(_), _) => {
            let poses = TrackedPoses {
                robot: [
                    observed.robot_position.x,
                    observed.robot_position.y,
                    y[THETA_Q],
                ],
                trailer: [y[X_N], y[Y_N], y[layout.theta_trailer(0)]],
            };
            let (command, e) = controller
                .velocity_command(t, reference.as_ref(), &poses, model.vehicle())
                .unwrap_or((Vector2::zeros(), error));
            velocity = command;
            error = e;
            None
        }
    };
    let commanded = match torque_input {
        Some(tau) => tau,
        None if kinematic => Vector2::repeat(f64::NAN),
        None => match plant.controller_model {
            None => controller.inner_loop::<U>(velocity, &observed.speeds, &observed.terms),
            Some(believed) => {
                let terms = believed.evaluate::<U, N>(y, &Vector2::zeros());
                controller.inner_loop::<U>(velocity, &terms.speeds, &terms.terms)
            }
        },
    };
    let torque = match disturbance {
        Some(d) if !kinematic => {
            let [a, b] = d.noise.normal_pair(d.sigma);
            commanded + d.bias + Vector2::new(a, b)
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
    // The observation is the integrator's first stage (same state; its terms do not depend on
    // the input). Kinematic: the speeds changed, so the first stage is evaluated again.
    let derivative = if kinematic {
        model.state_derivative(&state, &input)
    } else {
        model.derivative_of(&observed, &input)
    };
    let tau_d = if kinematic {
        observed.terms.swivel_bias
    } else {
        let first = layout.first_speed;
        let acceleration = SVector::<f64, U>::from_fn(|k, _| derivative[first + k]);
        observed.terms.swivel_mass * acceleration + observed.terms.swivel_bias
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
        tau_d,
        derivative,
    }
}

/// How the plant is integrated over a tick.
#[derive(Debug, Clone)]
pub(crate) enum Integrator<const N: usize> {
    /// One classic RK4 step per tick.
    Rk4,
    /// Adaptive Dormand–Prince 5(4), restarted at every tick.
    Dopri5(Box<Dopri5<N>>),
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
/// DP5 root finder on its dense output, or linearly within the RK4 step. A non-finite state is an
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
            if let Some(limit) = jackknife_angle {
                let g0 = max_abs_hitch(y, layout) - limit;
                let g1 = max_abs_hitch(&next, layout) - limit;
                if g0 < 0.0 && g1 >= 0.0 {
                    // Linear interpolation within the step: the state at the located time.
                    let fraction = g0 / (g0 - g1);
                    let t_event = t + fraction * h;
                    jackknife = Some((t_event, y + (next - y) * fraction));
                }
            }
            (next, 4)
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
    };
    if !state.as_slice()[..layout.len()]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(Error::simulation(
            t,
            "non-finite state (the dynamics blew up or the mass matrix became singular)",
        ));
    }
    Ok(Advanced {
        state,
        jackknife,
        evaluations,
    })
}

/// One whole tick of `dt` from (`t`, `y`) with RK4 and no disturbance, as a stepper takes it:
/// the decision and the state at `t + dt`.
pub(crate) fn tick<const U: usize, const N: usize>(
    plant: Plant<'_>,
    controller: &mut Controller,
    drive: Drive<'_>,
    t: f64,
    dt: f64,
    y: &SVector<f64, N>,
) -> Result<(Decision<U, N>, SVector<f64, N>)> {
    let decision = decide::<U, N>(plant, controller, drive, None, t, y);
    let advanced = advance(
        plant.model,
        &decision,
        &mut Integrator::Rk4,
        t,
        (t + dt, dt),
        None,
    )?;
    Ok((decision, advanced.state))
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
