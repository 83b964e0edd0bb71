//! A run: scenario → [`resolve`](crate::resolve) → tick loop → [`Record`] with its [`Summary`].
//!
//! The controller is sampled every `integrator.dt` (zero-order hold); each period is one
//! [control tick](crate::tick): decide at the tick start, record, integrate by one RK4 step or
//! adaptively by Dormand–Prince (under a noise-free torque schedule, DP5 is restarted only at
//! the ticks where the schedule changes: its steps pass the ticks between, which read its
//! dense output). A jackknife (|Δθ| beyond the limit) stops the run with an event
//! located on the integrator's dense output (RK4: the step's cubic Hermite interpolant).

mod events;
mod lanes;
mod metrics;
mod record;
mod sensitivity;
mod state;

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Vector2;

use crate::control::{InnerSettings, Limits, Schedule};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::reference::Reference;
use crate::resolve::{resolve, Resolved};
use crate::scenario::Scenario;
use crate::state::{with_sizes, SizedCall};
use crate::tick::advance;

pub use events::{Event, EventKind};
pub use lanes::{lane_width, lanes_pay, run_all};
pub use metrics::Summary;
pub use record::{columns, trailer_column, Record};

use state::RunState;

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

    /// Runs until the end, an event or a front end's `cancel` flag (Ctrl-C): not started if
    /// `cancel` is already set, else stopped with [`Error::Interrupted`] after the first tick
    /// that sees it set ([`stop_once`]).
    pub fn run_until(&self, cancel: &AtomicBool) -> Result<Record> {
        if cancel.load(Ordering::Relaxed) {
            return Err(Error::Interrupted { t: 0.0 });
        }
        self.run_with_progress(&mut stop_once(cancel))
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

/// A progress callback for [`Simulation::run_with_progress`] and [`run_all`] that stops the run
/// once `cancel` is set (a front end's flag: Ctrl-C, a cancelled batch).
pub fn stop_once(cancel: &AtomicBool) -> impl FnMut(f64) -> ControlFlow<()> + '_ {
    move |_| {
        if cancel.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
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
        let mut run = RunState::<U, N>::new(resolved)?;
        let jackknife_angle = run.jackknife_angle();
        loop {
            let last = run.begin()?;
            let decision = run.decide();
            run.decided(&decision, last);
            if last {
                break;
            }
            let t_next = run.next_time();
            let advanced = advance(
                run.plant.model,
                &decision,
                &mut run.integrator,
                run.t,
                (t_next, t_next - run.t),
                Some(jackknife_angle),
            )?;
            if run.advanced(&decision, advanced, t_next, progress)? {
                break;
            }
        }
        Ok(run.finish())
    }
}
