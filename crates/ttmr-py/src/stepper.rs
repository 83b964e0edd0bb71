//! `ttmr.Stepper` (ttmr-core's `Stepper`: steps, rollouts and their exact derivatives, NumPy in
//! and out) and `ttmr.sensitivity` (trajectory sensitivities of a scenario run).

use std::mem::MaybeUninit;

use numpy::{PyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use ttmr_core::stepper::{Input, Segment, Sensitivities, Stepper, Trajectory};
use ttmr_core::Simulation;

use crate::convert::{array, floats, matrix, type_name, vector};
use crate::error::{core, guarded};
use crate::interrupt::interruptible;
use crate::pool::thread_pool;
use crate::scenario::PyScenario;

/// One vehicle advanced by fixed RK4 steps (the scenario's `integrator.dt`, inner loop and
/// limits), as a planner or estimator drives it: `Stepper(scenario)` starts from the
/// scenario's initial state. Inputs are `torque=[tau_left, tau_right]` (N·m, applied as given)
/// or `velocity=[v_q, omega_q]` (saturated, then through the inner loop); give exactly one.
#[pyclass(module = "ttmr._core", name = "Stepper")]
#[derive(Debug, Clone)]
pub struct PyStepper {
    stepper: Stepper,
}

/// Two floats, `what` naming them in errors.
fn pair(value: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; 2]> {
    match floats(value, what)?.as_slice() {
        [a, b] => Ok([*a, *b]),
        other => Err(PyValueError::new_err(format!(
            "{what} has {} components, expected 2",
            other.len()
        ))),
    }
}

/// The input named by exactly one of `torque` and `velocity`.
fn one_input(
    torque: Option<&Bound<'_, PyAny>>,
    velocity: Option<&Bound<'_, PyAny>>,
) -> PyResult<Input> {
    match (torque, velocity) {
        (Some(t), None) => Ok(Input::Torque(pair(t, "torque")?)),
        (None, Some(v)) => Ok(Input::Velocity(pair(v, "velocity")?)),
        _ => Err(PyTypeError::new_err(
            "give exactly one of torque=[tau_left, tau_right] (N·m) and velocity=[v_q, omega_q] \
             (m/s, rad/s)",
        )),
    }
}

/// The inputs of `Stepper.rollouts` from a float array (candidates, steps, 2), each pair made an
/// input by `kind` on up to `threads` threads, and its first two dimensions (each at least 1).
fn candidate_inputs(
    py: Python<'_>,
    value: &Bound<'_, PyAny>,
    kind: fn([f64; 2]) -> Input,
    threads: usize,
) -> PyResult<(Vec<Input>, [usize; 2])> {
    let array = py
        .import("numpy")?
        .call_method1("ascontiguousarray", (value, "float64"))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "the inputs must be a float array (candidates, steps, 2): {e}"
            ))
        })?;
    let array: PyReadonlyArrayDyn<'_, f64> = array
        .extract()
        .map_err(|_| PyTypeError::new_err("the inputs must be a float array"))?;
    match *array.shape() {
        [candidates, steps, 2] if candidates >= 1 && steps >= 1 => {
            let values = array
                .as_slice()
                .map_err(|e| PyTypeError::new_err(e.to_string()))?;
            Ok((to_inputs(values, kind, threads), [candidates, steps]))
        }
        ref other => {
            let dims: Vec<String> = other.iter().map(usize::to_string).collect();
            let comma = if dims.len() == 1 { "," } else { "" };
            Err(PyValueError::new_err(format!(
                "the inputs must be an array of shape (candidates, steps, 2), got one of shape \
                 ({}{comma})",
                dims.join(", ")
            )))
        }
    }
}

/// Fewest input pairs a conversion thread is started for (a start costs ≈ 30 µs).
const PAIRS_PER_THREAD: usize = 1 << 15;

/// `values` in pairs, each made an input by `kind`: one pass from NumPy's buffer to the inputs,
/// split over up to `threads` threads of its own. On one thread this pass over new memory was
/// ≈ 0.8 ms of a 1,024 × 100 call, serial before the parallel rollouts. The caller keeps the GIL
/// (no Python code writes the buffer meanwhile), so the pass waits for no pool another call may
/// be using.
fn to_inputs(values: &[f64], kind: fn([f64; 2]) -> Input, threads: usize) -> Vec<Input> {
    let pairs = values.len() / 2;
    let threads = threads.min(pairs / PAIRS_PER_THREAD).max(1);
    let per_thread = pairs.div_ceil(threads).max(1);
    let mut inputs = Vec::with_capacity(pairs);
    let fill = |slots: &mut [MaybeUninit<Input>], values: &[f64]| {
        for (slot, v) in slots.iter_mut().zip(values.chunks_exact(2)) {
            slot.write(kind([v[0], v[1]]));
        }
    };
    std::thread::scope(|scope| {
        let mut parts = inputs.spare_capacity_mut()[..pairs]
            .chunks_mut(per_thread)
            .zip(values.chunks(2 * per_thread));
        let first = parts.next();
        for (slots, values) in parts {
            scope.spawn(move || fill(slots, values));
        }
        if let Some((slots, values)) = first {
            fill(slots, values);
        }
    });
    // SAFETY: the chunks cover the first `pairs` slots, and `fill` wrote each of them (a panic
    // in a thread would have left `scope` before this line).
    unsafe { inputs.set_len(pairs) };
    inputs
}

/// Command segments from `[{"until": T, "tau": [..]} | {"until": T, "v": [..]}, …]` (the
/// spelling of a scenario's `segments`).
fn segments(commands: &Bound<'_, PyAny>) -> PyResult<Vec<Segment>> {
    let list = commands.cast::<PyList>().map_err(|_| {
        PyTypeError::new_err(format!(
            "commands must be a list of dicts like {{\"until\": 2.0, \"tau\": [1.0, 1.0]}} or \
             {{\"until\": 2.0, \"v\": [0.5, 0.0]}}, got {}",
            type_name(commands)
        ))
    })?;
    let mut out = Vec::new();
    for (i, item) in list.iter().enumerate() {
        let dict = item.cast::<PyDict>().map_err(|_| {
            PyTypeError::new_err(format!(
                "commands[{i}] must be a dict, got {}",
                type_name(&item)
            ))
        })?;
        let until: f64 = dict
            .get_item("until")?
            .ok_or_else(|| PyValueError::new_err(format!("commands[{i}] has no \"until\"")))?
            .extract()
            .map_err(|_| {
                PyTypeError::new_err(format!("commands[{i}][\"until\"] must be a float"))
            })?;
        for key in dict.keys() {
            let key: String = key.extract().unwrap_or_default();
            if !matches!(key.as_str(), "until" | "tau" | "v") {
                return Err(PyValueError::new_err(format!(
                    "commands[{i}] has the unknown key {key:?} (keys: until, tau or v)"
                )));
            }
        }
        let input = match (dict.get_item("tau")?, dict.get_item("v")?) {
            (Some(t), None) => Input::Torque(pair(&t, &format!("commands[{i}][\"tau\"]"))?),
            (None, Some(v)) => Input::Velocity(pair(&v, &format!("commands[{i}][\"v\"]"))?),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "commands[{i}] needs exactly one of \"tau\" (torques, N·m) and \"v\" \
                     ([v_q, omega_q], m/s and rad/s)"
                )))
            }
        };
        out.push(Segment { until, input });
    }
    Ok(out)
}

/// (next state, ∂x_next/∂x, ∂x_next/∂u) as NumPy arrays.
type StepJacobians<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
);

/// Sensitivities as a dict of NumPy arrays.
fn sensitivities_dict<'py>(
    py: Python<'py>,
    s: Sensitivities,
    names: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let (samples, n, p) = (s.times.len(), s.dim, s.keys.len());
    let dict = PyDict::new(py);
    dict.set_item("t", vector(py, &s.times))?;
    dict.set_item("states", array(py, s.states, &[samples, n])?)?;
    dict.set_item("values", array(py, s.values, &[samples, n, p])?)?;
    dict.set_item("state_names", names)?;
    dict.set_item("keys", s.keys)?;
    Ok(dict)
}

#[pymethods]
impl PyStepper {
    /// The stepper of `scenario`: its plant, `integrator.dt`, inner loop and limits, at the
    /// scenario's initial state.
    #[new]
    fn new(py: Python<'_>, scenario: PyRef<'_, PyScenario>) -> PyResult<Self> {
        let stepper = core(py, || Stepper::from_scenario(&scenario.inner))?;
        Ok(PyStepper { stepper })
    }

    /// The current state (a copy), in the order `state_names`.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.stepper.state())
    }

    /// Replaces the state (the inner loop's PI memory and the time are kept).
    fn set_state(&mut self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let state = floats(state, "state")?;
        core(py, || self.stepper.set_state(&state))
    }

    /// Names of the state components in order.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.stepper.model().layout().names()
    }

    /// The step of `rollout`, s (the scenario's `integrator.dt`).
    #[getter]
    fn dt(&self) -> f64 {
        self.stepper.settings().dt
    }

    /// Sum of the steps taken, s.
    #[getter]
    fn time(&self) -> f64 {
        self.stepper.time()
    }

    /// Advances one step of `dt` (default: the stepper's) holding the input, and returns the
    /// wheel torques applied [tau_left, tau_right] (NaN for kinematic dynamics).
    #[pyo3(signature = (torque=None, velocity=None, dt=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        torque: Option<&Bound<'py, PyAny>>,
        velocity: Option<&Bound<'py, PyAny>>,
        dt: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let input = one_input(torque, velocity)?;
        let dt = dt.unwrap_or(self.stepper.settings().dt);
        let torque = core(py, || self.stepper.step(dt, input))?;
        Ok(vector(py, &torque))
    }

    /// The exact Jacobians of one step of `dt` from the current state (the stepper is not
    /// changed): (next_state (n,), dx_next/dx (n×n), dx_next/du (n×2)), u the torques or the
    /// commanded velocity through saturation and the inner loop.
    #[pyo3(signature = (torque=None, velocity=None, dt=None))]
    fn step_jacobians<'py>(
        &self,
        py: Python<'py>,
        torque: Option<&Bound<'py, PyAny>>,
        velocity: Option<&Bound<'py, PyAny>>,
        dt: Option<f64>,
    ) -> PyResult<StepJacobians<'py>> {
        let input = one_input(torque, velocity)?;
        let dt = dt.unwrap_or(self.stepper.settings().dt);
        let j = core(py, || self.stepper.step_jacobians(dt, input))?;
        Ok((
            vector(py, &j.state),
            matrix(py, &j.state_jacobian)?,
            matrix(py, &j.input_jacobian)?,
        ))
    }

    /// Rolls out `commands` (a list of `{"until": T, "tau": [..]}` or `{"until": T, "v": [..]}`)
    /// for `horizon` s from `state` (default: the current state) in steps of `dt`, GIL
    /// released; the stepper is not changed. Returns (t (K+1,), states (K+1, n)).
    #[pyo3(signature = (commands, horizon, state=None))]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        commands: &Bound<'py, PyAny>,
        horizon: f64,
        state: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
        let commands = segments(commands)?;
        let initial = match state {
            Some(s) => floats(s, "state")?,
            None => self.stepper.state().to_vec(),
        };
        let stepper = &self.stepper;
        let trajectory = py
            .detach(|| {
                guarded(|| {
                    let mut trajectory = Trajectory::new();
                    stepper.rollout(&initial, &commands, horizon, &mut trajectory)?;
                    Ok(trajectory)
                })
            })
            .map_err(|f| f.into_py_err(py))?;
        let states: Vec<f64> = trajectory.states().flatten().copied().collect();
        let shape = [trajectory.len(), trajectory.dim()];
        Ok((
            vector(py, trajectory.times()),
            array(py, states, &shape)?.into_any(),
        ))
    }

    /// Rolls out many candidate input sequences at once, as a sampling planner (MPPI, CEM)
    /// does every cycle: `torque` or `velocity` is an array (B, K, 2), candidate b holding
    /// `[b, k]` over step k of `dt`, all from `state` (default: the current state). Runs on
    /// `threads` threads (default: one per core) with the GIL released; Ctrl-C interrupts;
    /// the stepper is not changed. Returns (t (K+1,), states (B, K+1, n)), each candidate
    /// bit-identical to `step` applied input by input; a candidate whose state turns
    /// non-finite is NaN from there on.
    #[pyo3(signature = (torque=None, velocity=None, state=None, threads=None))]
    fn rollouts<'py>(
        &self,
        py: Python<'py>,
        torque: Option<&Bound<'py, PyAny>>,
        velocity: Option<&Bound<'py, PyAny>>,
        state: Option<&Bound<'py, PyAny>>,
        threads: Option<i64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
        let (values, kind): (_, fn([f64; 2]) -> Input) =
            match (torque, velocity) {
                (Some(t), None) => (t, Input::Torque),
                (None, Some(v)) => (v, Input::Velocity),
                _ => return Err(PyTypeError::new_err(
                    "give exactly one of torque= and velocity=, an array (candidates, steps, 2) \
                     of [tau_left, tau_right] (N·m) or [v_q, omega_q] (m/s, rad/s)",
                )),
            };
        let pool = thread_pool(threads)?;
        let (inputs, [candidates, steps]) =
            candidate_inputs(py, values, kind, pool.current_num_threads())?;
        let initial = match state {
            Some(s) => floats(s, "state")?,
            None => self.stepper.state().to_vec(),
        };
        let stepper = &self.stepper;
        let states = interruptible(py, |cancel| {
            guarded(|| {
                pool.install(|| {
                    let mut states = Vec::new();
                    stepper
                        .rollouts(&initial, &inputs, steps, cancel, &mut states)
                        .map(|_| states)
                })
            })
        })?
        .map_err(|f| f.into_py_err(py))?;
        let dt = stepper.settings().dt;
        let times: Vec<f64> = (0..=steps).map(|k| k as f64 * dt).collect();
        let n = initial.len();
        Ok((
            vector(py, &times),
            array(py, states, &[candidates, steps + 1, n])?.into_any(),
        ))
    }

    /// Trajectory sensitivities of `rollout(commands, horizon, state)`: a dict with `t`,
    /// `states` (K+1, n), `values` (K+1, n, p) = dx(t_k)/dp_j, `state_names` and `keys` — vehicle
    /// parameters by scenario key (the plant's; the controller's constants held) or
    /// `"initial.NAME"` for initial-state components. GIL released.
    #[pyo3(signature = (keys, commands, horizon, state=None))]
    fn sensitivities<'py>(
        &self,
        py: Python<'py>,
        keys: Vec<String>,
        commands: &Bound<'py, PyAny>,
        horizon: f64,
        state: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let commands = segments(commands)?;
        let initial = match state {
            Some(s) => floats(s, "state")?,
            None => self.stepper.state().to_vec(),
        };
        let stepper = &self.stepper;
        let s = py
            .detach(|| {
                guarded(|| {
                    let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
                    stepper.sensitivities(&initial, &commands, horizon, &keys)
                })
            })
            .map_err(|f| f.into_py_err(py))?;
        sensitivities_dict(py, s, self.state_names())
    }

    fn __repr__(&self) -> String {
        format!(
            "Stepper(state={}, dt={}, t={})",
            self.stepper.model().layout().describe(),
            self.stepper.settings().dt,
            self.stepper.time()
        )
    }
}

/// Trajectory sensitivities of `scenario`'s run (RK4, no `[disturbance]`): a dict with `t`
/// (the record's sample times), `states` (K, n), `values` (K, n, p) = dx(t_k)/dp_j, `state_names`
/// and `keys`. Keys are vehicle parameters by scenario key (the plant's; the controller's
/// constants held) or `"initial.NAME"` for initial-state components. GIL released.
#[pyfunction]
pub fn _sensitivity<'py>(
    py: Python<'py>,
    scenario: PyRef<'py, PyScenario>,
    keys: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario.inner.clone();
    let (s, names) = py
        .detach(|| {
            guarded(|| {
                let simulation = Simulation::new(&scenario)?;
                let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
                let names = simulation.model().layout().names();
                Ok((simulation.sensitivities(&keys)?, names))
            })
        })
        .map_err(|f| f.into_py_err(py))?;
    sensitivities_dict(py, s, names)
}
