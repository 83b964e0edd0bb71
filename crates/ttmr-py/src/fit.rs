//! `ttmr.fit` (compiled half): parameter identification from logs (ttmr-core's `fit::Fit`),
//! run with the GIL released; Ctrl-C stops it after the current iteration (`interrupt`). The
//! facade (`python/ttmr/_fit.py`) reads the logs into columns and wraps the dict returned here
//! in a `FitResult`.

use std::ops::ControlFlow;
use std::sync::atomic::Ordering;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use ttmr_core::fit::{
    default_noise, Fit, FitParameter, FitReport, FitSettings, Log, Loss, DEFAULT_NOISE,
};
use ttmr_core::Error;

use crate::convert::{matrix, vector};
use crate::error::guarded;
use crate::interrupt::interruptible;
use crate::pool::thread_pool;
use crate::scenario::PyScenario;

/// A log as the facade passes it: its source (a path, `logs[0]`), its column names (one of
/// them `t`) and one column per name (NaN: not logged).
type LogColumns = (String, Vec<String>, Vec<Vec<f64>>);

/// The loss named `loss`: "squares" or "huber".
fn parse_loss(loss: &str) -> Result<Loss, Error> {
    match loss {
        "squares" => Ok(Loss::Squares),
        "huber" => Ok(Loss::Huber),
        other => Err(Error::invalid(
            "loss",
            format!("{other:?}"),
            "must be \"squares\" or \"huber\"",
        )),
    }
}

/// The fit file's defaults (ttmr-core's `FitSettings::default()`) as a dict of `segment`,
/// `dt`, `loss`, `huber`, `max_iterations` and `tolerance`: what `ttmr.fit`'s keyword
/// defaults must equal (a test checks them).
#[pyfunction]
pub fn _fit_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = FitSettings::default();
    let out = PyDict::new(py);
    out.set_item("segment", d.segment)?;
    out.set_item("dt", d.dt)?;
    out.set_item(
        "loss",
        match d.loss {
            Loss::Squares => "squares",
            Loss::Huber => "huber",
        },
    )?;
    out.set_item("huber", d.huber)?;
    out.set_item("max_iterations", d.max_iterations)?;
    out.set_item("tolerance", d.tolerance)?;
    Ok(out)
}

/// ttmr-core's `DEFAULT_NOISE` (name, σ): the noise `ttmr.fit` takes without `noise`.
#[pyfunction]
pub fn _default_noise() -> Vec<(&'static str, f64)> {
    DEFAULT_NOISE.to_vec()
}

/// Fits `parameters` (key, lower, upper) of `scenario` (the initial guess) to `logs`, with the
/// signals of `noise` (name, σ; `None`: ttmr-core's `default_noise` of the logs) in the
/// residual, and returns the report as a dict (the fields of ttmr-core's `FitReport`,
/// `scenario` the fitted scenario, `report` the text report). The GIL is released while it
/// runs; Ctrl-C raises KeyboardInterrupt after the current iteration.
/// Raises `ScenarioError` for a bad log, key, bound, signal or setting.
#[pyfunction]
#[pyo3(signature = (
    scenario, logs, parameters, noise, segment, dt, loss, huber, max_iterations, tolerance
))]
#[allow(clippy::too_many_arguments)]
pub fn _fit<'py>(
    py: Python<'py>,
    scenario: PyRef<'py, PyScenario>,
    logs: Vec<LogColumns>,
    parameters: Vec<(String, Option<f64>, Option<f64>)>,
    noise: Option<Vec<(String, f64)>>,
    segment: f64,
    dt: Option<f64>,
    loss: &str,
    huber: f64,
    max_iterations: usize,
    tolerance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let base = scenario.inner.clone();
    let loss = loss.to_string();
    let pool = thread_pool(None)?;
    let report = interruptible(py, move |cancel| {
        pool.install(|| {
            guarded(|| {
                let settings = FitSettings {
                    segment,
                    dt,
                    loss: parse_loss(&loss)?,
                    huber,
                    max_iterations,
                    tolerance,
                };
                let logs = logs
                    .into_iter()
                    .map(|(source, names, data)| Log::from_columns(&source, names, data))
                    .collect::<Result<Vec<_>, _>>()?;
                let parameters = parameters
                    .into_iter()
                    .map(|(key, lower, upper)| FitParameter { key, lower, upper })
                    .collect();
                let noise = match noise {
                    Some(noise) => noise,
                    None => default_noise(&logs)?,
                };
                let fit = Fit::new(base, logs, parameters, &noise, settings)?;
                fit.run(&mut |_| {
                    if cancel.load(Ordering::Relaxed) {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                })
            })
        })
    })?
    .map_err(|f| f.into_py_err(py))?;
    report_dict(py, report)
}

/// The report as a dict of plain values and NumPy arrays.
fn report_dict(py: Python<'_>, report: FitReport) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("report", report.table())?;
    d.set_item("keys", &report.keys)?;
    d.set_item("initial", &report.initial)?;
    d.set_item("estimates", &report.estimates)?;
    d.set_item("standard_errors", &report.standard_errors)?;
    d.set_item("correlation", matrix(py, &report.correlation)?)?;
    d.set_item("identifiable", &report.identifiable)?;
    d.set_item("warnings", &report.warnings)?;
    d.set_item("iterations", report.iterations)?;
    d.set_item("evaluations", report.evaluations)?;
    d.set_item("converged", report.converged)?;
    d.set_item("initial_cost", report.initial_cost)?;
    d.set_item("cost", report.cost)?;
    d.set_item("residual_scale", report.residual_scale)?;
    d.set_item("samples", report.samples)?;
    d.set_item("degrees_of_freedom", report.degrees_of_freedom)?;
    d.set_item("segments", report.segments)?;
    let residuals = PyList::empty(py);
    for r in &report.residuals {
        let item = PyDict::new(py);
        item.set_item("log", &r.log)?;
        item.set_item("signal", &r.signal)?;
        item.set_item("t", vector(py, &r.times))?;
        item.set_item("residuals", vector(py, &r.residuals))?;
        item.set_item("rms", r.rms)?;
        item.set_item("noise", r.noise)?;
        residuals.append(item)?;
    }
    d.set_item("residuals", residuals)?;
    d.set_item(
        "scenario",
        PyScenario {
            inner: report.fitted,
        },
    )?;
    Ok(d)
}
