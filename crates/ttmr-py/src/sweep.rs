//! `ttmr.Sweep`: parameter sweeps (the core's `ttmr_core::sweep`), run with the GIL released on a
//! rayon pool; rows come back as plain Python values for the facade (`ttmr.sweep`,
//! `ttmr.dask.sweep`) to tabulate.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use ttmr_core::sweep::{RunRow, Sweep, VarySpec, METRICS};
use ttmr_core::Error;

use crate::convert::{py_to_toml, toml_to_py};
use crate::error::{core, guarded, to_py_err};
use crate::interrupt::interruptible;
use crate::pool::thread_count;
use crate::scenario::{loader_in, PyScenario};

/// A parameter sweep: a base scenario and the varied keys (docs/sweep.md). Pickles as
/// self-contained TOML (base inlined), so it can be shipped to other processes or machines.
#[pyclass(name = "Sweep", module = "ttmr._core", frozen)]
pub struct PySweep {
    pub inner: Sweep,
}

fn row_to_py<'py>(py: Python<'py>, row: &RunRow) -> PyResult<Bound<'py, PyTuple>> {
    let parameters = PyList::empty(py);
    for value in &row.parameters {
        parameters.append(toml_to_py(py, value)?)?;
    }
    let metrics = PyList::empty(py);
    for value in row.metrics() {
        metrics.append(value.unwrap_or(f64::NAN))?;
    }
    PyTuple::new(
        py,
        [
            row.run.into_pyobject(py)?.into_any(),
            parameters.into_any(),
            metrics.into_any(),
            row.error
                .clone()
                .unwrap_or_default()
                .into_pyobject(py)?
                .into_any(),
            row.jackknifed().into_pyobject(py)?.to_owned().into_any(),
        ],
    )
}

#[pymethods]
impl PySweep {
    /// Reads a sweep file; `base = "..."` is resolved relative to it. Errors are
    /// `ScenarioError`s located as `path:line:column`; an unknown key fails here, before any run.
    /// The file may have at most 16 MiB, its base 16 MiB and a CSV reference 64 MiB (the CLI's
    /// limits and messages, docs/errors.md).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let source = path.display().to_string();
        let text = core(py, || crate::input::read_toml(&path, &source))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let loader = loader_in(dir);
        core(py, || Sweep::from_toml_str(&text, &source, &loader)).map(|inner| PySweep { inner })
    }

    /// Parses a sweep from TOML text (`base` relative to the current directory, or an inline
    /// `[scenario]`).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let loader = loader_in(std::env::current_dir().unwrap_or_default());
        core(py, || Sweep::from_toml_str(text, "<string>", &loader)).map(|inner| PySweep { inner })
    }

    /// A sweep of a `Scenario` in memory over `vary`, a list of axes shaped like the `[[vary]]`
    /// tables of a sweep file (`{"key": "vehicle.trailer.caster.trail", "linspace": [0.02, 0.1,
    /// 5]}`, `{"key": ..., "values": [...]}`, `{"key": ..., "uniform": [low, high]}`, …), with
    /// `samples` random draws per grid point from `seed`. Checked like a sweep file, before any
    /// run.
    #[staticmethod]
    #[pyo3(signature = (scenario, vary, samples=1, seed=0))]
    fn from_scenario(
        py: Python<'_>,
        scenario: PyRef<'_, PyScenario>,
        vary: &Bound<'_, PyAny>,
        samples: usize,
        seed: u64,
    ) -> PyResult<Self> {
        let axes = py_to_toml(vary, "vary")?;
        let axes: Vec<VarySpec> = axes.try_into().map_err(|e: toml::de::Error| {
            to_py_err(py, Error::scenario(format!("vary: {}", e.message().trim())))
        })?;
        let scenario = scenario.inner.clone();
        core(py, || Sweep::from_scenario(&scenario, axes, samples, seed))
            .map(|inner| PySweep { inner })
    }

    /// The sweep as self-contained TOML (base scenario inlined).
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        core(py, || self.inner.to_toml_string())
    }

    /// Number of runs: (product of the grid axes) × samples.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The varied keys (dotted), in column order.
    #[getter]
    fn keys(&self) -> Vec<String> {
        self.inner.keys().to_vec()
    }

    /// Names of the metric columns, in order.
    #[getter]
    fn metrics(&self) -> Vec<&'static str> {
        METRICS.to_vec()
    }

    /// Name of the base scenario.
    #[getter]
    fn base_name(&self) -> String {
        self.inner.base_name().to_string()
    }

    /// The scenario of run `i` (base with the run's parameters).
    fn scenario(&self, py: Python<'_>, run: usize) -> PyResult<PyScenario> {
        self.check_run(run)?;
        core(py, || self.inner.scenario(run)).map(|inner| PyScenario { inner })
    }

    /// Runs the given runs (default: all) on `threads` threads with the GIL released and
    /// returns one tuple `(run, parameters, metrics, error, jackknifed)` per run, sorted by run;
    /// a failed run has NaN metrics, its error message and `jackknifed` False (a jackknife ends a
    /// run: a failed run did not reach one). Ctrl-C stops every run within milliseconds
    /// (KeyboardInterrupt).
    #[pyo3(signature = (runs=None, threads=None))]
    fn run_rows<'py>(
        &self,
        py: Python<'py>,
        runs: Option<Vec<usize>>,
        threads: Option<i64>,
    ) -> PyResult<Bound<'py, PyList>> {
        let threads = thread_count(threads)?;
        let runs = runs.unwrap_or_else(|| (0..self.inner.len()).collect());
        for &run in &runs {
            self.check_run(run)?;
        }
        let rows = Mutex::new(Vec::with_capacity(runs.len()));
        let outcome = interruptible(py, |cancel| {
            guarded(|| {
                self.inner.run_many_until(&runs, threads, cancel, &|row| {
                    if let Ok(mut rows) = rows.lock() {
                        rows.push(row);
                    }
                })
            })
        })?;
        outcome.map_err(|f| f.into_py_err(py))?;
        let mut rows = rows.into_inner().unwrap_or_default();
        rows.sort_by_key(|r| r.run);
        let list = PyList::empty(py);
        for row in &rows {
            list.append(row_to_py(py, row)?)?;
        }
        Ok(list)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let py = slf.py();
        let text = core(py, || slf.get().inner.to_toml_string())?;
        let constructor = py.import("ttmr._core")?.getattr("_sweep_from_toml")?;
        Ok((constructor, (text,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Sweep(base={:?}, runs={}, keys={:?})",
            self.inner.base_name(),
            self.inner.len(),
            self.inner.keys()
        )
    }
}

impl PySweep {
    fn check_run(&self, run: usize) -> PyResult<()> {
        if run < self.inner.len() {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "run {run} is out of range: the sweep has {} runs",
                self.inner.len()
            )))
        }
    }
}

/// Unpickles a sweep (self-contained TOML).
#[pyfunction]
pub fn _sweep_from_toml(py: Python<'_>, text: &str) -> PyResult<PySweep> {
    let loader = |p: &str| -> std::io::Result<String> {
        Err(std::io::Error::other(format!(
            "a shipped sweep references {p}"
        )))
    };
    core(py, || {
        Sweep::from_toml_str(text, "<pickled sweep>", &loader)
    })
    .map(|inner| PySweep { inner })
}
