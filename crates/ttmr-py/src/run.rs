//! `ttmr.run` and `ttmr.run_batch`: runs with the GIL released, batches in parallel on rayon;
//! Ctrl-C stops them (`interrupt`).

use std::sync::atomic::AtomicBool;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyList;
use rayon::prelude::*;
use ttmr_core::sweep::run_batch_here;
use ttmr_core::{Error, Scenario, Simulation};

use crate::convert::type_name;
use crate::error::{guarded, Failure};
use crate::interrupt::interruptible;
use crate::pool::thread_pool;
use crate::record::PyRecord;
use crate::scenario::PyScenario;

/// Builds and runs one scenario (no GIL needed); stops with `Error::Interrupted` once `cancel` is
/// set (it is not started if it already is).
fn simulate(scenario: &Scenario, cancel: &AtomicBool) -> Result<PyRecord, Failure> {
    guarded(|| Simulation::new(scenario)?.run_until(cancel)).map(|record| PyRecord {
        scenario: scenario.clone(),
        record,
    })
}

/// Builds and runs many scenarios on the pool this is called in; result i is
/// `simulate(&scenarios[i], cancel)`'s. The runs go through the core's batch
/// (`run_batch_here`: SIMD lanes where they pay). Should the core panic there (a bug), the
/// runs are repeated one by one, so that only the failing run's result is the panic.
fn simulate_all(scenarios: &[Scenario], cancel: &AtomicBool) -> Vec<Result<PyRecord, Failure>> {
    let built: Vec<Result<Simulation, Failure>> = scenarios
        .par_iter()
        .map(|s| guarded(|| Simulation::new(s)))
        .collect();
    let ready: Vec<&Simulation> = built.iter().filter_map(|b| b.as_ref().ok()).collect();
    let mut records = match guarded(|| Ok(run_batch_here(&ready, cancel))) {
        Ok(records) => records
            .into_iter()
            .map(|r| r.map_err(Failure::Core))
            .collect(),
        Err(_) => ready
            .par_iter()
            .map(|s| guarded(|| s.run_until(cancel)))
            .collect::<Vec<_>>(),
    }
    .into_iter();
    scenarios
        .iter()
        .zip(built)
        .map(|(scenario, build)| {
            build.and_then(|_| {
                let record = records
                    .next()
                    .unwrap_or(Err(Failure::Core(Error::Interrupted { t: 0.0 })))?;
                Ok(PyRecord {
                    scenario: scenario.clone(),
                    record,
                })
            })
        })
        .collect()
}

/// Runs a scenario to its end (or a jackknife event) and returns its `Result`. The GIL is
/// released while it runs, so other Python threads keep going; Ctrl-C stops it within
/// milliseconds (KeyboardInterrupt).
///
/// Raises `SimulationError` (with the time and reason) if the integration fails.
#[pyfunction]
pub fn run(py: Python<'_>, scenario: PyRef<'_, PyScenario>) -> PyResult<PyRecord> {
    let scenario = scenario.inner.clone();
    // On the wheel's pool, not rayon's global one: an MPPI controller's samples run in parallel.
    let pool = thread_pool(None)?;
    interruptible(py, |cancel| pool.install(|| simulate(&scenario, cancel)))?
        .map_err(|f| f.into_py_err(py))
}

/// Runs many scenarios in parallel (rayon, GIL released) and returns their results in input
/// order; each result is identical to `run(scenario)` (up to `summary["wall_time_s"]`).
///
/// `threads` sets the number of worker threads (default: one per core, or RAYON_NUM_THREADS).
/// If a run fails, all runs still finish, then the error of the first failing scenario in input
/// order is raised — unless `return_exceptions=True`, in which case its place in the list holds
/// the exception instead of a `Result`. Ctrl-C stops every run within milliseconds
/// (KeyboardInterrupt, whatever `return_exceptions` says).
#[pyfunction]
#[pyo3(signature = (scenarios, threads=None, return_exceptions=false))]
pub fn run_batch<'py>(
    py: Python<'py>,
    scenarios: &Bound<'py, PyAny>,
    threads: Option<i64>,
    return_exceptions: bool,
) -> PyResult<Bound<'py, PyList>> {
    let mut inputs: Vec<Scenario> = Vec::new();
    let items = scenarios.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "run_batch needs an iterable of Scenario, got {}",
            type_name(scenarios)
        ))
    })?;
    for (i, item) in items.enumerate() {
        let item = item?;
        let Ok(scenario) = item.cast::<PyScenario>() else {
            return Err(PyTypeError::new_err(format!(
                "run_batch: item {i} is {}, expected a Scenario",
                type_name(&item)
            )));
        };
        inputs.push(scenario.get().inner.clone());
    }
    let pool = thread_pool(threads)?;
    let outcomes: Vec<Result<PyRecord, Failure>> =
        interruptible(py, |cancel| pool.install(|| simulate_all(&inputs, cancel)))?;
    let results = PyList::empty(py);
    for outcome in outcomes {
        match outcome {
            Ok(record) => results.append(record)?,
            Err(failure) if return_exceptions => {
                results.append(failure.into_py_err(py).into_value(py))?
            }
            Err(failure) => return Err(failure.into_py_err(py)),
        }
    }
    Ok(results)
}
