//! `ttmr._core`: the compiled half of the Python package. It converts Python objects to
//! ttmr-core types and back and maps ttmr-core's errors to Python exceptions; every number it
//! returns is computed by ttmr-core. The typed facade is `python/ttmr/__init__.py`.

use pyo3::prelude::*;

mod convert;
mod error;
mod fit;
mod input;
mod interrupt;
mod model;
mod mppi;
mod pool;
mod record;
mod run;
mod scenario;
mod stepper;
mod sweep;

/// The compiled module `ttmr._core` (use it through `ttmr`).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PRESETS", ttmr_core::Vehicle::PRESETS.to_vec())?;
    m.add("ScenarioError", py.get_type::<error::ScenarioError>())?;
    m.add("SimulationError", py.get_type::<error::SimulationError>())?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<record::PyRecord>()?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<stepper::PyStepper>()?;
    m.add_class::<mppi::PyPlanner>()?;
    m.add_function(wrap_pyfunction!(stepper::_sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(fit::_fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit::_fit_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(fit::_default_noise, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(model::trailer_column, m)?)?;
    m.add_function(wrap_pyfunction!(run::run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::_scenario_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(record::_result_from_state, m)?)?;
    m.add_class::<sweep::PySweep>()?;
    m.add_function(wrap_pyfunction!(sweep::_sweep_from_toml, m)?)?;
    Ok(())
}
