//! The one place where ttmr-core's [`Error`] becomes a Python exception.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use ttmr_core::Error;

create_exception!(
    ttmr._core,
    ScenarioError,
    PyValueError,
    "A scenario is invalid: malformed TOML, an unknown key, a wrong type, an impossible value or \
     a bad combination. The message is the CLI's: `source:line:column: what is wrong`."
);
create_exception!(
    ttmr._core,
    SimulationError,
    PyRuntimeError,
    "A run failed while integrating (non-finite state, step-size underflow, singular mass \
     matrix). The message gives the simulated time and the reason; the attributes `t` (s) and \
     `reason` (str) give them separately."
);

/// Maps a ttmr-core error to its Python exception: scenario and parameter errors to
/// `ScenarioError`, a wrong state length to `ValueError`, a failed integration to
/// `SimulationError` (with `t` and `reason` attributes). The message is the error's Display,
/// the same text the CLI prints.
pub fn to_py_err(py: Python<'_>, error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::InvalidParameter { .. } | Error::Scenario { .. } => ScenarioError::new_err(message),
        Error::StateLength { .. } => PyValueError::new_err(message),
        Error::Interrupted { .. } => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
        Error::Simulation { t, reason } => {
            let err = SimulationError::new_err(message);
            let value = err.value(py);
            // Setting attributes on a fresh exception instance cannot fail in practice; if it
            // did, the exception would still carry the full message.
            let _ = value.setattr("t", t);
            let _ = value.setattr("reason", reason);
            err
        }
    }
}

/// Runs a ttmr-core call, turning a panic (a bug in ttmr-core) into a `RuntimeError` instead of
/// pyo3's `PanicException`, so no input can escape `except Exception`. Safe to call without
/// the GIL (inside `Python::detach` and on rayon threads).
pub fn guarded<T>(call: impl FnOnce() -> Result<T, Error>) -> Result<T, Failure> {
    match catch_unwind(AssertUnwindSafe(call)) {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(error)) => Err(Failure::Core(error)),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(Failure::Panic(what))
        }
    }
}

/// Why a guarded ttmr-core call failed.
#[derive(Debug)]
pub enum Failure {
    /// An error ttmr-core reported.
    Core(Error),
    /// A panic in ttmr-core (a bug).
    Panic(String),
}

impl Failure {
    /// The Python exception.
    pub fn into_py_err(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Core(error) => to_py_err(py, error),
            Failure::Panic(what) => PyRuntimeError::new_err(format!(
                "internal error in ttmr-core (please report it with the scenario): {what}"
            )),
        }
    }
}

/// A guarded ttmr-core call with its error already mapped (for calls made with the GIL held).
pub fn core<T>(py: Python<'_>, call: impl FnOnce() -> Result<T, Error>) -> PyResult<T> {
    guarded(call).map_err(|f| f.into_py_err(py))
}
