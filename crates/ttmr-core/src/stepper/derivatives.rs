//! Exact derivatives of a [`Stepper`]'s steps and rollouts (docs/derivatives.md): the step
//! Jacobians ∂x_{k+1}/∂x_k, ∂x_{k+1}/∂u_k, and trajectory sensitivities ∂x(t)/∂p with respect to
//! vehicle parameters and initial-state components, by dual numbers through the very tick and
//! rollout loop the stepper runs (their values are bit-identical to [`Stepper::step`] and
//! [`Stepper::rollout`] / [`Stepper::track`]).

use nalgebra::{DMatrix, SVector, Vector2};

use super::{
    check_commands, check_gains, check_replay, full_state, input_problem, replay, roll, Segment,
    Source, Stepper,
};
use crate::control::{Command, Controller, Track};
use crate::error::{Error, Result};
use crate::kanayama::KanayamaGains;
use crate::model::{
    input_seed, parse_parameter, seeded, state_seed, with_dual_sizes, DualSizedCall, Model,
    ParameterKey,
};
use crate::reference::Reference;
use crate::scalar::Dual;
use crate::state::{with_sizes, SizedCall, State, X_N, Y_N};
use crate::tick::{tick, Drive, Input, Plant};
use crate::validate::check;

/// The Jacobians of one step (one control tick, RK4) of a [`Stepper`].
#[derive(Debug, Clone, PartialEq)]
pub struct StepJacobians {
    /// x_{k+1}, bit-identical to the state [`Stepper::step`] reaches.
    pub state: Vec<f64>,
    /// ∂x_{k+1}/∂x_k, n × n (the inner loop's PI memory held).
    pub state_jacobian: DMatrix<f64>,
    /// ∂x_{k+1}/∂u_k, n × 2: u = the torques, or the commanded (v_q, ω_q) through the
    /// saturation and the inner loop (zero columns where saturated).
    pub input_jacobian: DMatrix<f64>,
}

/// Trajectory sensitivities of a rollout: its samples and ∂x(t_k)/∂p_j at each.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivities {
    /// The keys differentiated by, in column order.
    pub keys: Vec<String>,
    /// Sample times t_k = k·dt, s (t_0 = 0).
    pub times: Vec<f64>,
    /// State length n.
    pub dim: usize,
    /// The states, samples × n row-major, bit-identical to the rollout's.
    pub states: Vec<f64>,
    /// ∂x_i(t_k)/∂p_j at `values[(k·n + i)·p + j]` (samples × n × p, row-major).
    pub values: Vec<f64>,
}

impl Sensitivities {
    /// ∂x(t_k)/∂p (n × p) at sample `k`.
    pub fn at(&self, k: usize) -> DMatrix<f64> {
        let (n, p) = (self.dim, self.keys.len());
        DMatrix::from_row_slice(n, p, &self.values[k * n * p..(k + 1) * n * p])
    }
}

/// One step with the state and input seeded.
struct StepDerivative<'a> {
    model: &'a Model,
    controller: Controller,
    state: &'a State,
    t: f64,
    dt: f64,
    input: Input,
}

impl DualSizedCall for StepDerivative<'_> {
    type Output = Result<StepJacobians>;

    fn call<const U: usize, const N: usize, const D: usize>(self) -> Self::Output {
        let n = self.model.layout().len();
        let (torque, values) = match self.input {
            Input::Torque(v) => (true, v),
            Input::Velocity(v) => (false, v),
        };
        let (x, u) = seeded::<N, D>(&self.state.as_slice()[..n], &Vector2::from(values));
        let plant = Plant {
            model: self.model,
            controller_model: None,
        };
        let drive = Drive::Input { torque, values: u };
        let mut controller = self.controller.lift::<Dual<D>>();
        let (_, next) =
            tick::<U, N, f64, Dual<D>>(plant, &mut controller, drive, self.t, self.dt, &x)?;
        Ok(StepJacobians {
            state: (0..n).map(|i| next[i].re).collect(),
            // A step holding an input is invariant under translations: x_n, y_n pass through.
            state_jacobian: DMatrix::from_fn(n, n, |i, j| match j {
                0 | 1 => f64::from(i == j),
                _ => next[i].eps[state_seed(j)],
            }),
            input_jacobian: DMatrix::from_fn(n, 2, |i, j| next[i].eps[input_seed::<D>(j)]),
        })
    }
}

/// Seeds of a dual rollout for up to this many keys, and of each chunk of many keys.
const CHUNK: usize = 8;

/// Seeds of the one dual rollout for CHUNK + 1 to WIDE keys: one pass of D = 14 costs less
/// than two of 8, which repeat the value part (a fit's parameters and segment state).
const WIDE: usize = 14;

/// What one key differentiates by.
#[derive(Debug, Clone)]
enum Seed {
    /// A vehicle parameter.
    Parameter(ParameterKey),
    /// Component i of the initial state.
    Initial(usize),
}

/// How a rollout is driven: fixed ticks from a source, or a replay of held inputs.
#[derive(Clone, Copy)]
pub(crate) enum Rolled<'a> {
    /// `steps` ticks of `dt` from `source`, sampled every `every` ticks and at the last.
    Ticks {
        source: Source<'a>,
        steps: usize,
        every: usize,
        dt: f64,
    },
    /// `inputs[k]` held from `times[k]` to `times[k + 1]` in steps of at most `max_dt`, sampled
    /// at every `times[k]` (see [`Stepper::replay`]).
    Replay {
        times: &'a [f64],
        inputs: &'a [Input],
        max_dt: f64,
    },
}

/// One dual rollout with D seeds.
struct SensitivityRoll<'a, const D: usize> {
    model: &'a Model<Dual<D>>,
    controller: Controller,
    state: &'a State,
    /// The initial-state component of each seed (None: a parameter).
    initial: [Option<usize>; D],
    rolled: Rolled<'a>,
    /// samples × n × D derivatives and samples × n values.
    out: &'a mut (Vec<[f64; D]>, Vec<f64>),
}

impl<const D: usize> SizedCall for SensitivityRoll<'_, D> {
    type Output = Result<()>;

    fn call<const U: usize, const N: usize>(self) -> Result<()> {
        let n = self.model.layout().len();
        let mut y = SVector::<Dual<D>, N>::from_fn(|i, _| Dual::constant(self.state[i]));
        for (k, component) in self.initial.iter().enumerate() {
            if let Some(i) = component {
                y[*i].eps[k] = 1.0;
            }
        }
        let out = &mut *self.out;
        let mut push = |y: &SVector<Dual<D>, N>| {
            for i in 0..n {
                out.0.push(y[i].eps);
                out.1.push(y[i].re);
            }
        };
        push(&y);
        let mut controller = self.controller.lift::<Dual<D>>();
        match self.rolled {
            Rolled::Ticks {
                source,
                steps,
                every,
                dt,
            } => {
                let mut tick = 0;
                roll::<U, N, Dual<D>, Dual<D>>(
                    self.model,
                    &mut controller,
                    source,
                    steps,
                    dt,
                    y,
                    |_, y| {
                        tick += 1;
                        if tick % every == 0 || tick == steps {
                            push(y)
                        }
                    },
                )
            }
            Rolled::Replay {
                times,
                inputs,
                max_dt,
            } => replay::<U, N, Dual<D>, Dual<D>>(
                self.model,
                &mut controller,
                times,
                inputs,
                max_dt,
                y,
                |_, y| push(y),
            ),
        }
    }
}

/// Dual rollouts of groups of keys, each group's derivatives written into `values`
/// (samples × n × keys) at the keys' columns.
struct Pass<'a, 'r> {
    model: &'a Model,
    controller: &'a Controller,
    state: &'a State,
    rolled: Rolled<'r>,
    values: &'a mut [f64],
    keys: usize,
}

impl Pass<'_, '_> {
    /// One rollout with D ≥ group.len() seeds (column, seed): parameters take the first
    /// seeds, initial-state components the next ones. Returns the states (samples × n).
    fn run<const D: usize>(&mut self, group: &[(usize, &Seed)]) -> Result<Vec<f64>> {
        let parameters: Vec<ParameterKey> = group
            .iter()
            .filter_map(|(_, s)| match s {
                Seed::Parameter(key) => Some(key.clone()),
                Seed::Initial(_) => None,
            })
            .collect();
        let mut slots = Vec::with_capacity(group.len());
        let mut initial = [None; D];
        let mut next_parameter = 0;
        let mut next_initial = parameters.len();
        for (column, seed) in group {
            match seed {
                Seed::Parameter(_) => {
                    slots.push((*column, next_parameter));
                    next_parameter += 1;
                }
                Seed::Initial(i) => {
                    initial[next_initial] = Some(*i);
                    slots.push((*column, next_initial));
                    next_initial += 1;
                }
            }
        }
        let model = self.model.with_parameters::<D>(&parameters)?;
        let layout = self.model.layout();
        let samples_n = self.values.len() / self.keys.max(1);
        let mut out = (Vec::with_capacity(samples_n), Vec::with_capacity(samples_n));
        with_sizes(
            layout,
            SensitivityRoll::<D> {
                model: &model,
                controller: self.controller.clone(),
                state: self.state,
                initial,
                rolled: self.rolled,
                out: &mut out,
            },
        )?;
        for (row, eps) in out.0.iter().enumerate() {
            for &(column, slot) in &slots {
                self.values[row * self.keys + column] = eps[slot];
            }
        }
        Ok(out.1)
    }
}

impl Rolled<'_> {
    /// Whether nothing in the rollout depends on x_n, y_n (its inputs are given, not fed back
    /// from the pose): it is invariant under translations.
    fn translation_invariant(&self) -> bool {
        matches!(
            self,
            Rolled::Replay { .. }
                | Rolled::Ticks {
                    source: Source::Commands(_),
                    ..
                }
        )
    }
}

impl Stepper {
    /// The Jacobians of one step of `dt` holding `input` from the current state and time
    /// (what [`Stepper::step`] would do; the stepper is not changed): ∂x_{k+1}/∂x_k and
    /// ∂x_{k+1}/∂u_k, u the torques or the commanded (v_q, ω_q) through saturation and the
    /// inner loop. Exact to rounding (dual numbers through the tick).
    pub fn step_jacobians(&self, dt: f64, input: Input) -> Result<StepJacobians> {
        check("dt", dt, "must be > 0 s", |v| v > 0.0)?;
        if let Some(rule) = input_problem(&self.model, &input) {
            return Err(Error::invalid("input", format!("{input:?}"), rule));
        }
        let mut controller = self.controller.clone();
        controller.period = dt;
        with_dual_sizes(
            self.model.layout(),
            StepDerivative {
                model: &self.model,
                controller,
                state: &self.state,
                t: self.time,
                dt,
                input,
            },
        )
    }

    /// Trajectory sensitivities of [`Stepper::rollout`] (same arguments and samples): ∂x(t_k)/∂p
    /// for each of `keys` — a vehicle parameter by its scenario key (`vehicle.trailer.body_mass`,
    /// see [`crate::model::parameter_keys`]; the plant's, the controller's wheel geometry held)
    /// or `initial.NAME` for a component of the initial state (NAME as in
    /// [`crate::state::StateLayout::names`]).
    pub fn sensitivities(
        &self,
        initial_state: &[f64],
        commands: &[Segment],
        horizon: f64,
        keys: &[&str],
    ) -> Result<Sensitivities> {
        check_commands(&self.model, commands)?;
        self.sensitivities_of(initial_state, Source::Commands(commands), horizon, keys)
    }

    /// Trajectory sensitivities of [`Stepper::track`] (closed-loop Kanayama tracking; same
    /// arguments and samples); keys as in [`Stepper::sensitivities`] (the controller's gains
    /// and geometry held).
    #[allow(clippy::too_many_arguments)]
    pub fn tracking_sensitivities(
        &self,
        initial_state: &[f64],
        reference: &Reference,
        gains: KanayamaGains,
        track: Track,
        horizon: f64,
        keys: &[&str],
    ) -> Result<Sensitivities> {
        check_gains(&gains)?;
        let source = Source::Tracking {
            reference,
            gains,
            track,
        };
        self.sensitivities_of(initial_state, source, horizon, keys)
    }

    fn sensitivities_of(
        &self,
        initial_state: &[f64],
        source: Source<'_>,
        horizon: f64,
        keys: &[&str],
    ) -> Result<Sensitivities> {
        let state = full_state(&self.model, initial_state)?;
        let steps = self.steps(horizon)?;
        let mut controller = self.controller.clone();
        if let Source::Tracking { gains, track, .. } = source {
            controller.command = Command::Kanayama { gains, track };
        }
        let rolled = Rolled::Ticks {
            source,
            steps,
            every: 1,
            dt: self.dt,
        };
        let times = (0..=steps).map(|k| k as f64 * self.dt).collect();
        self.sensitivities_with(&state, controller, rolled, times, keys)
    }

    /// Trajectory sensitivities of [`Stepper::replay`] (same arguments and samples: one at each
    /// of `times`); keys as in [`Stepper::sensitivities`]. The derivatives a fit to a logged
    /// run needs (docs/fit.md).
    pub fn replay_sensitivities(
        &self,
        initial_state: &[f64],
        times: &[f64],
        inputs: &[Input],
        keys: &[&str],
    ) -> Result<Sensitivities> {
        let state = full_state(&self.model, initial_state)?;
        check_replay(&self.model, times, inputs)?;
        let rolled = Rolled::Replay {
            times,
            inputs,
            max_dt: self.dt,
        };
        self.sensitivities_with(
            &state,
            self.controller.clone(),
            rolled,
            times.to_vec(),
            keys,
        )
    }

    /// Sensitivities of the rollout `rolled` from `state` under `controller`, sampled at
    /// `times` (the sample times that rollout produces, t = 0 first).
    pub(crate) fn sensitivities_with(
        &self,
        state: &State,
        controller: Controller,
        rolled: Rolled<'_>,
        times: Vec<f64>,
        keys: &[&str],
    ) -> Result<Sensitivities> {
        let layout = self.model.layout();
        let names = layout.names();
        let seeds = keys
            .iter()
            .map(|key| match key.strip_prefix("initial.") {
                Some(name) => match names.iter().position(|n| n == name) {
                    Some(i) => Ok(Seed::Initial(i)),
                    None => Err(Error::invalid(
                        "key",
                        format!("\"{key}\""),
                        format!("names no state component; they are {}", names.join(", ")),
                    )),
                },
                None => parse_parameter(self.model.vehicle(), key).map(Seed::Parameter),
            })
            .collect::<Result<Vec<_>>>()?;
        if seeds.is_empty() {
            return Err(Error::invalid("keys", "[]", "name at least one parameter"));
        }
        let n = layout.len();
        let (samples, p) = (times.len(), keys.len());
        let mut values = vec![0.0; samples * n * p];
        // Under translations ∂x(t)/∂x_n(0) and ∂x(t)/∂y_n(0) are the unit vectors, bit for bit
        // what dual numbers would carry; only the other keys are seeded.
        let mut dual = Vec::with_capacity(p);
        for (column, seed) in seeds.iter().enumerate() {
            match seed {
                Seed::Initial(i) if (*i == X_N || *i == Y_N) && rolled.translation_invariant() => {
                    for row in 0..samples {
                        values[(row * n + i) * p + column] = 1.0;
                    }
                }
                _ => dual.push((column, seed)),
            }
        }
        let mut pass = Pass {
            model: &self.model,
            controller: &controller,
            state,
            rolled,
            values: &mut values,
            keys: p,
        };
        let states = if dual.len() <= CHUNK {
            pass.run::<CHUNK>(&dual)?
        } else if dual.len() <= WIDE {
            pass.run::<WIDE>(&dual)?
        } else {
            let mut states = Vec::new();
            for group in dual.chunks(CHUNK) {
                states = pass.run::<CHUNK>(group)?;
            }
            states
        };
        Ok(Sensitivities {
            keys: keys.iter().map(|k| k.to_string()).collect(),
            times,
            dim: n,
            states,
            values,
        })
    }
}
