//! One run between its ticks ([`RunState`]): everything the tick loop carries from one control
//! tick to the next, and what it does around the tick's two stages
//! ([`crate::tick::decide`], [`crate::tick::advance`]), which
//! [`super::Simulation::run_with_progress`] drives, and each lane of a lane run
//! ([`super::run_all`]).

use std::ops::ControlFlow;
use std::time::Instant;

use nalgebra::{SVector, Vector2};

use crate::control::{Command, Controller, Schedule};
use crate::energy::kinetic_energy;
use crate::error::{Error, Result};
use crate::integrate::{Dopri5, Dopri5Settings};
use crate::model::{Dynamics, Evaluation};
use crate::mppi::Planner;
use crate::random::Stream;
use crate::resolve::Resolved;
use crate::scenario::Method;
use crate::tick::{
    decide_input, first_stage, worst_hitch, Advanced, Decision, Drive, Held, Integrator, Plant,
    TorqueDisturbance,
};

use super::events::{Event, EventKind};
use super::metrics::{Ending, Stats};
use super::record::{Observed, Record};
use super::{next_change, DP5_STEPS_PER_TICK};

/// A run in progress at the sizes of its layout.
pub(super) struct RunState<'a, const U: usize, const N: usize> {
    resolved: &'a Resolved,
    /// The plant and the model its inner loop believes in.
    pub plant: Plant<'a>,
    controller: Controller,
    disturbance: TorqueDisturbance,
    /// How the plant is integrated over a tick.
    pub integrator: Integrator<N>,
    /// A noise-free open-loop torque schedule (DP5 carried from change to change).
    schedule: Option<&'a Schedule>,
    /// MPPI and its planning period in ticks.
    planner: Option<(Planner, u64)>,
    stats: Stats,
    record: Record,
    /// The state at `t`.
    pub y: SVector<f64, N>,
    /// The time of the next tick, s.
    pub t: f64,
    tick: u64,
    last_tick: u64,
    evaluations: u64,
    events: Vec<Event>,
    wall: Instant,
}

impl<'a, const U: usize, const N: usize> RunState<'a, U, N> {
    /// The run of `resolved` at t = 0.
    pub fn new(resolved: &'a Resolved) -> Result<Self> {
        let wall = Instant::now();
        let model = &resolved.plant;
        let layout = model.layout();
        let kinematic = model.dynamics() == Dynamics::Kinematic;
        let (dt, t_end) = (resolved.integrator.dt, resolved.stop.t_end);
        let plant = Plant {
            model,
            controller_model: (model.vehicle() != resolved.controller_model.vehicle())
                .then_some(&resolved.controller_model),
        };
        let last_tick = (t_end / dt).ceil() as u64;
        // Every `record_every`-th tick, the last one and an event's row.
        let samples = (last_tick / resolved.record_every).saturating_add(3);
        let record = Record::for_layout(layout, samples.min(1 << 16) as usize);
        let controller = resolved.controller.clone();
        let disturbance = TorqueDisturbance {
            bias: resolved.torque_noise.bias,
            sigma: resolved.torque_noise.sigma,
            noise: Stream::new(resolved.torque_noise.seed),
        };
        // Open-loop torques without noise: the input is a function of time, piecewise
        // constant, so DP5 needs no restart where it does not change.
        let schedule = match &resolved.controller.command {
            Command::Torque(schedule) if !kinematic && disturbance.sigma == 0.0 => Some(schedule),
            _ => None,
        };
        let integrator = match resolved.integrator.method {
            Method::Dopri5 => {
                let stepper = Dopri5::<N>::new(Dopri5Settings {
                    rtol: resolved.integrator.rtol,
                    atol: resolved.integrator.atol,
                    h_max: if schedule.is_some() {
                        f64::INFINITY
                    } else {
                        dt
                    },
                    dim: layout.len(),
                    // A budget per integration (a tick, or a held input's stretch), so
                    // dynamics too stiff for DP5 fail in a second instead of taking hours.
                    max_steps: DP5_STEPS_PER_TICK,
                    ..Default::default()
                })?;
                match schedule {
                    Some(_) => Integrator::Held(Box::new(Held::new(stepper))),
                    None => Integrator::Dopri5(Box::new(stepper)),
                }
            }
            Method::Rk4 => Integrator::Rk4,
        };
        // MPPI plans between ticks, every `step` seconds, from the state at the tick.
        let planner = match (&resolved.planner, &resolved.reference) {
            (Some(settings), Some(reference)) => {
                let every = (settings.step / dt).round().max(1.0) as u64;
                let planner = Planner::new(
                    resolved.controller_model.clone(),
                    &resolved.controller,
                    reference.clone(),
                    settings.clone(),
                )?;
                Some((planner, every))
            }
            _ => None,
        };
        Ok(RunState {
            resolved,
            plant,
            stats: Stats::new(dt, kinematic, controller.inner.max_torque),
            controller,
            disturbance,
            integrator,
            schedule,
            planner,
            record,
            y: SVector::<f64, N>::from_fn(|i, _| resolved.initial[i]),
            t: 0.0,
            tick: 0,
            last_tick,
            evaluations: 0,
            events: Vec::new(),
            wall,
        })
    }

    /// |Δθ| that stops the run with a jackknife event, rad.
    pub fn jackknife_angle(&self) -> f64 {
        self.resolved.stop.jackknife_angle
    }

    /// The length of the coming tick, s (the rest of the run at its end).
    fn period(&self) -> f64 {
        (self.resolved.stop.t_end - self.t).min(self.resolved.integrator.dt)
    }

    /// Whether the coming tick is the last (only recorded, not integrated); MPPI plans first if
    /// its planning step has come.
    pub fn begin(&mut self) -> Result<bool> {
        let last = self.period() <= self.resolved.integrator.dt * 1e-9;
        if let Some((planner, every)) = self.planner.as_mut() {
            if self.tick % *every == 0 && !last {
                let dim = self.plant.model.layout().len();
                let command = planner.plan(self.t, &self.y.as_slice()[..dim])?;
                self.controller.command = Command::Planned(command);
            }
        }
        Ok(last)
    }

    /// The tick's decision at (`t`, `y`), evaluating the plant there: [`Self::decide_input`],
    /// then its first stage ẋ and τ̄_d (eqs 19, 21–23), as `tick::decide_observed` does.
    pub fn decide(&mut self) -> Decision<U, N> {
        let observed = self
            .plant
            .model
            .evaluate::<U, N, f64>(&self.y, &Vector2::zeros());
        let mut decision = self.decide_input(&observed);
        (decision.derivative, decision.tau_d) = first_stage(
            self.plant.model,
            &observed,
            &decision.state,
            &decision.input,
        );
        decision
    }

    /// The tick's decision at (`t`, `y`) from the plant evaluated there (`observed`), but its
    /// first stage and τ̄_d ([`decide_input`]): a lane run computes them in lanes.
    pub fn decide_input(&mut self, observed: &Evaluation<U>) -> Decision<U, N> {
        decide_input(
            self.plant,
            &mut self.controller,
            Drive::Controller(self.resolved.reference.as_ref()),
            Some(&mut self.disturbance),
            self.t,
            &self.y,
            observed,
        )
    }

    /// Gathers the tick's metrics and records it (every `record_every`-th tick and the last).
    pub fn decided(&mut self, decision: &Decision<U, N>, last: bool) {
        let power = {
            let robot = &self.plant.model.vehicle().robot;
            let half = robot.wheel_separation / 2.0;
            let (v, w) = (decision.speeds[0], decision.speeds[1]);
            let torque = decision.torque;
            (torque[0] * (v - half * w) + torque[1] * (v + half * w)) / robot.wheel_radius
        };
        let layout = self.plant.model.layout();
        self.stats.observe(decision, layout, power, last);
        if self.tick % self.resolved.record_every == 0 || last {
            self.record.push(self.plant.model, self.t, decision);
        }
    }

    /// The time the coming tick integrates to, s: the next tick's, or t_end at the last.
    pub fn next_time(&mut self) -> f64 {
        let (dt, t_end) = (self.resolved.integrator.dt, self.resolved.stop.t_end);
        let (tick, last_tick) = (self.tick, self.last_tick);
        let t_next = if tick + 1 == last_tick {
            t_end
        } else {
            self.t + self.period()
        };
        match (&mut self.integrator, self.schedule) {
            (Integrator::Held(held), Some(schedule)) => {
                // Ticks at their times on the grid: the held input ends at one of them.
                let at = |k: u64| if k >= last_tick { t_end } else { k as f64 * dt };
                if held.until.is_nan() || held.until <= self.t {
                    held.until = at(next_change(schedule, tick, last_tick, at));
                }
                at(tick + 1)
            }
            _ => t_next,
        }
    }

    /// Takes the end of the tick that `decision` began and that integrated to `t_next`, calls
    /// `progress` (a `Break` is [`Error::Interrupted`]) and returns whether the run stopped at
    /// a jackknife.
    pub fn advanced(
        &mut self,
        decision: &Decision<U, N>,
        advanced: Advanced<N>,
        t_next: f64,
        progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
    ) -> Result<bool> {
        let t_end = self.resolved.stop.t_end;
        self.evaluations += advanced.evaluations;
        self.y = advanced.state;
        self.tick += 1;
        self.t = if t_next >= t_end {
            t_end
        } else {
            self.tick as f64 * self.resolved.integrator.dt
        };
        if progress(self.t).is_break() {
            return Err(Error::Interrupted { t: self.t });
        }
        let Some((t_event, y_event)) = advanced.jackknife else {
            return Ok(false);
        };
        let model = self.plant.model;
        let (trailer, hitch_angle) = worst_hitch(&y_event, model.layout());
        self.events.push(Event {
            kind: EventKind::Jackknife {
                trailer,
                hitch_angle,
            },
            t: t_event,
        });
        self.y = y_event;
        self.t = t_event;
        let observed = Observed {
            state: &self.y,
            robot_position: model
                .evaluate::<U, N, f64>(&self.y, &Vector2::zeros())
                .robot_position,
            reference: self.resolved.reference.as_ref().map(|r| r.sample(t_event)),
        };
        self.stats.max_hitch = self.stats.max_hitch.max(hitch_angle.abs());
        self.record.push_state(model, t_event, &observed, decision);
        Ok(true)
    }

    /// The run's record and summary.
    pub fn finish(self) -> Record {
        let resolved = self.resolved;
        let model = self.plant.model;
        let layout = model.layout();
        let final_state = &self.y.as_slice()[..layout.len()];
        let ending = Ending {
            name: &resolved.name,
            t_end: resolved.stop.t_end,
            t_reached: self.t,
            ticks: self.tick,
            evaluations: self.evaluations,
            final_kinetic_energy: kinetic_energy(model, final_state),
            events: self.events,
            kinematic: model.dynamics() == Dynamics::Kinematic,
            reference: resolved.reference.as_ref(),
            jackknife_angle: resolved.stop.jackknife_angle,
        };
        let mut record = self.record;
        record.summary = self.stats.finish(ending, &record, layout.trailers);
        record.summary.wall_time_s = self.wall.elapsed().as_secs_f64();
        record
    }
}
