//! `ttmr.Result`: the recorded trajectory of one run as NumPy columns.

use numpy::PyArray1;
use pyo3::exceptions::{PyImportError, PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use ttmr_core::{Record, Scenario, Simulation, Summary};

use crate::convert::{polygons, quoted, vector};
use crate::error::core;
use crate::scenario::PyScenario;

/// The result of one run: the CLI's trajectory.csv as NumPy columns plus its summary.json.
///
/// `result["x_n"]` is a float64 array (a fresh copy) named like the CSV column; `result.columns`
/// lists the names in CSV order, `len(result)` is the number of samples and
/// `result.summary` the metrics. Columns without a value (e.g. `x_ref` of an open-loop run) are
/// NaN. Results are immutable and pickle.
#[pyclass(module = "ttmr._core", name = "Result", frozen)]
#[derive(Debug, Clone)]
pub struct PyRecord {
    pub(crate) scenario: Scenario,
    pub(crate) record: Record,
}

impl PyRecord {
    fn column_array<'py>(
        &self,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        match self.record.column(name) {
            Some(values) => Ok(vector(py, values)),
            None => Err(PyKeyError::new_err(format!(
                "no column {name:?}; the columns are {}",
                self.record.columns.join(", ")
            ))),
        }
    }
}

#[pymethods]
impl PyRecord {
    /// One column as a float64 array (a copy), e.g. `result["hitch_angle"]`.
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.column_array(py, name)
    }

    fn __contains__(&self, name: &str) -> bool {
        self.record.column(name).is_some()
    }

    /// The column names, in CSV order.
    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyList::new(py, &self.record.columns)?
            .try_iter()?
            .into_any())
    }

    /// Number of recorded samples.
    fn __len__(&self) -> usize {
        self.record.len()
    }

    /// Column names, in the CLI's CSV order.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.record.columns.clone()
    }

    /// The run's metrics: the CLI's summary.json as a dict (absent metrics are None).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.record.summary)
            .map_err(|e| PyValueError::new_err(format!("cannot convert the summary: {e}")))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The scenario that was run.
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.scenario.clone(),
        }
    }

    /// The animated replay page of this run, as `ttmr run` writes it (replay.html: one
    /// self-contained HTML document; `ttmr.plot.replay` writes and opens it).
    fn replay_html(&self, py: Python<'_>) -> PyResult<String> {
        core(py, || {
            let simulation = Simulation::new(&self.scenario)?;
            ttmr_replay::page(&self.record, simulation.model(), simulation.obstacles())
        })
    }

    /// The planner's obstacles (`control.obstacles` of an mppi scenario; empty for every other
    /// controller), each an (m, 2) array of vertices in m.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, numpy::PyArrayDyn<f64>>>> {
        let simulation = core(py, || Simulation::new(&self.scenario))?;
        polygons(py, simulation.obstacles())
    }

    /// All columns as a dict of float64 arrays, in CSV order.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (name, values) in self.record.columns.iter().zip(&self.record.data) {
            dict.set_item(name, vector(py, values))?;
        }
        Ok(dict)
    }

    /// The columns as a pandas DataFrame (needs pandas: `pip install 'ttmr[pandas]'`).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py.import("pandas").map_err(|e| {
            PyImportError::new_err(format!(
                "Result.to_pandas() needs pandas, which is not installed \
                 (pip install 'ttmr[pandas]'): {e}"
            ))
        })?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("columns", self.columns())?;
        pandas.call_method("DataFrame", (self.to_dict(py)?,), Some(&kwargs))
    }

    fn __repr__(&self) -> String {
        let s = &self.record.summary;
        format!(
            "Result(scenario={}, samples={}, t_reached={:?}, events={})",
            quoted(&s.scenario),
            self.record.len(),
            s.t_reached,
            s.events.len()
        )
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let to_toml = |what: &str, e: toml::ser::Error| {
            PyValueError::new_err(format!("cannot pickle the {what}: {e}"))
        };
        let scenario = toml::to_string(&self.scenario).map_err(|e| to_toml("scenario", e))?;
        let summary = toml::to_string(&self.record.summary).map_err(|e| to_toml("summary", e))?;
        let mut data = Vec::with_capacity(8 * self.record.data.len() * self.record.len());
        for column in &self.record.data {
            for value in column {
                data.extend_from_slice(&value.to_le_bytes());
            }
        }
        let rebuild = py.import("ttmr._core")?.getattr("_result_from_state")?;
        let state = (scenario, self.columns(), PyBytes::new(py, &data), summary);
        (rebuild, state).into_pyobject(py)
    }
}

/// Rebuilds a pickled result (used by `pickle`): the scenario and summary as TOML (which keeps
/// NaN), the columns' names, and their values as little-endian float64, column after column.
#[pyfunction]
pub fn _result_from_state(
    scenario: &str,
    columns: Vec<String>,
    data: &[u8],
    summary: &str,
) -> PyResult<PyRecord> {
    let corrupt = |what: String| PyValueError::new_err(format!("corrupt Result pickle: {what}"));
    let scenario: Scenario = toml::from_str(scenario).map_err(|e| corrupt(e.to_string()))?;
    let summary: Summary = toml::from_str(summary).map_err(|e| corrupt(e.to_string()))?;
    let values: Vec<f64> = data
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
        .collect();
    let rows = if columns.is_empty() {
        0
    } else {
        values.len() / columns.len()
    };
    if data.len() % 8 != 0 || rows * columns.len() != values.len() {
        return Err(corrupt(format!(
            "{} bytes do not hold {} equal float64 columns",
            data.len(),
            columns.len()
        )));
    }
    let data = if rows == 0 {
        vec![Vec::new(); columns.len()]
    } else {
        values.chunks_exact(rows).map(<[f64]>::to_vec).collect()
    };
    Ok(PyRecord {
        scenario,
        record: Record {
            columns,
            data,
            summary,
        },
    })
}
