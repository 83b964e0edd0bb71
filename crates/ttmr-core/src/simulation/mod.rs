//! A run: scenario → [`resolve`](crate::resolve) → tick loop → [`Record`] with its [`Summary`].
//!
//! The controller is sampled every `integrator.dt` (zero-order hold); each period is one
//! [control tick](crate::tick): decide at the tick start, record, integrate by one RK4 step or
//! adaptively by Dormand–Prince (under a noise-free torque schedule, DP5 is restarted only at
//! the ticks where the schedule changes: its steps pass the ticks between, which read its
//! dense output). A jackknife (|Δθ| beyond the limit) stops the run with an event
//! located on the integrator's dense output (RK4: the step's cubic Hermite interpolant).

mod events;
mod metrics;
mod record;
mod sensitivity;

use std::ops::ControlFlow;
use std::time::Instant;

use nalgebra::{SVector, Vector2};

use crate::control::{Command, InnerSettings, Limits, Schedule};
use crate::energy::kinetic_energy;
use crate::error::{Error, Result};
use crate::integrate::{Dopri5, Dopri5Settings};
use crate::model::{Dynamics, Model};
use crate::mppi::Planner;
use crate::random::Stream;
use crate::reference::Reference;
use crate::resolve::{resolve, Resolved};
use crate::scenario::{Method, Scenario};
use crate::state::{with_sizes, SizedCall};
use crate::tick::{
    advance, decide, worst_hitch, Drive, Held, Integrator, Plant, TorqueDisturbance,
};

pub use events::{Event, EventKind};
pub use metrics::Summary;
pub use record::{columns, trailer_column, Record};

use metrics::{Ending, Stats};
use record::Observed;

/// Reads a scenario the way every front end does: parses `text` (read from `source`, used in
/// error locations as `source:line:column`), names it `default_name` unless it has a name, sets
/// the `overrides` (dotted keys, as `--set` gives them), loads what it references through
/// `loader` (paths as written; the front end resolves them relative to the file) and builds the
/// [`Simulation`], every error located in the text or at the override.
pub fn load_with(
    text: &str,
    source: &str,
    default_name: &str,
    loader: &dyn Fn(&str) -> std::io::Result<String>,
    overrides: &[(String, toml::Value)],
) -> Result<(Scenario, Simulation)> {
    let mut scenario = Scenario::from_toml_str(text).map_err(|e| e.locate(text, source))?;
    if scenario.name.is_none() {
        scenario.name = Some(default_name.to_string());
    }
    if !overrides.is_empty() {
        scenario = scenario.with_values(overrides)?;
    }
    scenario
        .resolve(loader)
        .map_err(|e| e.locate(text, source))?;
    let simulation =
        Simulation::new(&scenario).map_err(|e| locate_run_error(e, text, source, overrides))?;
    Ok((scenario, simulation))
}

/// [`load_with`] without overrides.
pub fn load(
    text: &str,
    source: &str,
    default_name: &str,
    loader: &dyn Fn(&str) -> std::io::Result<String>,
) -> Result<(Scenario, Simulation)> {
    load_with(text, source, default_name, loader, &[])
}

/// An error of a scenario's values: at the `--set` that gave the key, if one did, else in the
/// text.
fn locate_run_error(
    error: Error,
    text: &str,
    source: &str,
    overrides: &[(String, toml::Value)],
) -> Error {
    if let Error::InvalidParameter {
        location: None,
        field,
        value,
        rule,
    } = &error
    {
        if let Some((key, given)) = overrides.iter().find(|(key, _)| key == field) {
            return Error::InvalidParameter {
                location: Some(format!("--set {key}={given}")),
                field: field.clone(),
                value: value.clone(),
                rule: rule.clone(),
            };
        }
    }
    error.locate(text, source)
}

/// Most DP5 steps (accepted or rejected) within one integration: a control tick, or the
/// stretch of ticks over which a torque schedule holds its input.
pub const DP5_STEPS_PER_TICK: u64 = 100_000;

/// A ready-to-run simulation built from a [`Scenario`].
#[derive(Debug, Clone)]
pub struct Simulation {
    resolved: Resolved,
}

impl Simulation {
    /// Builds a run from a scenario whose referenced files are already loaded
    /// ([`Scenario::resolve`]); every inconsistency is reported before anything runs.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        Ok(Simulation {
            resolved: resolve(scenario)?,
        })
    }

    /// Everything the run uses, resolved from the scenario.
    pub fn resolved(&self) -> &Resolved {
        &self.resolved
    }

    /// The plant model.
    pub fn model(&self) -> &Model {
        &self.resolved.plant
    }

    /// The initial state (layout order).
    pub fn initial_state(&self) -> &[f64] {
        &self.resolved.initial.as_slice()[..self.resolved.plant.layout().len()]
    }

    /// End time, s.
    pub fn t_end(&self) -> f64 {
        self.resolved.stop.t_end
    }

    /// The command saturation in force (`[control]` limits with their defaults filled).
    pub fn limits(&self) -> &Limits {
        &self.resolved.controller.limits
    }

    /// The inner-loop settings in force (`[control]` with its defaults filled).
    pub fn inner_settings(&self) -> &InnerSettings {
        &self.resolved.controller.inner
    }

    /// |Δθ| that stops the run with a jackknife event, rad.
    pub fn jackknife_angle(&self) -> f64 {
        self.resolved.stop.jackknife_angle
    }

    /// The obstacles of the planner's map (`control.obstacles` of `type = "mppi"`; empty for
    /// every other controller), polygons in m.
    pub fn obstacles(&self) -> &[Vec<Vector2<f64>>] {
        self.resolved
            .planner
            .as_ref()
            .map_or(&[], |planner| &planner.obstacles)
    }

    /// The reference, if any.
    pub fn reference(&self) -> Option<&Reference> {
        self.resolved.reference.as_ref()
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
        with_sizes(
            self.resolved.plant.layout(),
            Run {
                resolved: &self.resolved,
                progress,
            },
        )
    }
}

/// The first tick after `tick` at which `schedule` holds a different value than at `tick`
/// (`last_tick` if none does), the ticks at the times `at(k)`: where a held input ends.
fn next_change(schedule: &Schedule, tick: u64, last_tick: u64, at: impl Fn(u64) -> f64) -> u64 {
    let value = schedule.at(at(tick));
    (tick + 1..last_tick)
        .find(|&k| schedule.at(at(k)) != value)
        .unwrap_or(last_tick)
}

/// The tick loop at the sizes of the plant's layout.
struct Run<'a, 'p> {
    resolved: &'a Resolved,
    progress: &'p mut dyn FnMut(f64) -> ControlFlow<()>,
}

impl SizedCall for Run<'_, '_> {
    type Output = Result<Record>;

    fn call<const U: usize, const N: usize>(self) -> Result<Record> {
        let Run { resolved, progress } = self;
        let wall = Instant::now();
        let model = &resolved.plant;
        let layout = model.layout();
        let dim = layout.len();
        let kinematic = model.dynamics() == Dynamics::Kinematic;
        let (dt, t_end) = (resolved.integrator.dt, resolved.stop.t_end);
        let jackknife_angle = resolved.stop.jackknife_angle;
        let plant = Plant {
            model,
            controller_model: (model.vehicle() != resolved.controller_model.vehicle())
                .then_some(&resolved.controller_model),
        };
        let last_tick = (t_end / dt).ceil() as u64;
        // Every `record_every`-th tick, the last one and an event's row.
        let samples = (last_tick / resolved.record_every).saturating_add(3);
        let mut record = Record::for_layout(layout, samples.min(1 << 16) as usize);
        let mut controller = resolved.controller.clone();
        let mut disturbance = TorqueDisturbance {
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
        let mut integrator = match resolved.integrator.method {
            Method::Dopri5 => {
                let stepper = Dopri5::<N>::new(Dopri5Settings {
                    rtol: resolved.integrator.rtol,
                    atol: resolved.integrator.atol,
                    h_max: if schedule.is_some() {
                        f64::INFINITY
                    } else {
                        dt
                    },
                    dim,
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
        let drive = Drive::Controller(resolved.reference.as_ref());
        // MPPI plans between ticks, every `step` seconds, from the state at the tick.
        let mut planner = match (&resolved.planner, &resolved.reference) {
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
        let mut stats = Stats::new(dt, kinematic, controller.inner.max_torque);
        let mut y = SVector::<f64, N>::from_fn(|i, _| resolved.initial[i]);
        let mut t = 0.0;
        let mut tick: u64 = 0;
        let mut evaluations: u64 = 0;
        let mut events = Vec::new();
        loop {
            let h = (t_end - t).min(dt);
            let last = h <= dt * 1e-9;
            if let Some((planner, every)) = planner.as_mut() {
                if tick % *every == 0 && !last {
                    let command = planner.plan(t, &y.as_slice()[..dim])?;
                    controller.command = Command::Planned(command);
                }
            }
            let decision = decide::<U, N, f64, f64>(
                plant,
                &mut controller,
                drive,
                Some(&mut disturbance),
                t,
                &y,
            );
            let power = {
                let robot = &model.vehicle().robot;
                let half = robot.wheel_separation / 2.0;
                let (v, w) = (decision.speeds[0], decision.speeds[1]);
                let torque = decision.torque;
                (torque[0] * (v - half * w) + torque[1] * (v + half * w)) / robot.wheel_radius
            };
            stats.observe(&decision, layout, power, last);
            if tick % resolved.record_every == 0 || last {
                record.push(model, t, &decision);
            }
            if last {
                break;
            }
            let t_next = if tick + 1 == last_tick { t_end } else { t + h };
            let t_next = match (&mut integrator, schedule) {
                (Integrator::Held(held), Some(schedule)) => {
                    // Ticks at their times on the grid: the held input ends at one of them.
                    let at = |k: u64| if k >= last_tick { t_end } else { k as f64 * dt };
                    if held.until.is_nan() || held.until <= t {
                        held.until = at(next_change(schedule, tick, last_tick, at));
                    }
                    at(tick + 1)
                }
                _ => t_next,
            };
            let advanced = advance(
                model,
                &decision,
                &mut integrator,
                t,
                (t_next, t_next - t),
                Some(jackknife_angle),
            )?;
            evaluations += advanced.evaluations;
            y = advanced.state;
            tick += 1;
            t = if t_next >= t_end {
                t_end
            } else {
                tick as f64 * dt
            };
            if progress(t).is_break() {
                return Err(Error::Interrupted { t });
            }
            if let Some((t_event, y_event)) = advanced.jackknife {
                let (trailer, hitch_angle) = worst_hitch(&y_event, layout);
                events.push(Event {
                    kind: EventKind::Jackknife {
                        trailer,
                        hitch_angle,
                    },
                    t: t_event,
                });
                y = y_event;
                t = t_event;
                let observed = Observed {
                    state: &y,
                    robot_position: model
                        .evaluate::<U, N, f64>(&y, &Vector2::zeros())
                        .robot_position,
                    reference: resolved.reference.as_ref().map(|r| r.sample(t)),
                };
                stats.max_hitch = stats.max_hitch.max(hitch_angle.abs());
                record.push_state(model, t, &observed, &decision);
                break;
            }
        }
        let final_state = &y.as_slice()[..dim];
        let ending = Ending {
            name: &resolved.name,
            t_end,
            t_reached: t,
            ticks: tick,
            evaluations,
            final_kinetic_energy: kinetic_energy(model, final_state),
            events,
            kinematic,
            reference: resolved.reference.as_ref(),
            jackknife_angle,
        };
        record.summary = stats.finish(ending, &record, layout.trailers);
        record.summary.wall_time_s = wall.elapsed().as_secs_f64();
        Ok(record)
    }
}
