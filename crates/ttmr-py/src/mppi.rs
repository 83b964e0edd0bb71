//! `ttmr.mppi.Planner` (ttmr-core's `mppi::Planner`): one MPPI cycle from a state, for a closed
//! loop written in Python (docs/mppi.md); a scenario run with `type = "mppi"` uses the same
//! planner through `ttmr.run`.

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use ttmr_core::mppi::Planner;
use ttmr_core::Simulation;

use crate::convert::{array, floats, polygons, vector};
use crate::error::core;
use crate::pool::thread_pool;
use crate::scenario::PyScenario;

/// The MPPI planner of a scenario with `[control] type = "mppi"`: its settings and map, the
/// model its controller believes in, its inner loop, limits and reference.
#[pyclass(module = "ttmr._core", name = "Planner")]
#[derive(Debug, Clone)]
pub struct PyPlanner {
    planner: Planner,
    state_names: Vec<String>,
}

#[pymethods]
impl PyPlanner {
    /// The planner of `scenario` (its `[control]` must be `type = "mppi"`).
    #[new]
    fn new(py: Python<'_>, scenario: PyRef<'_, PyScenario>) -> PyResult<Self> {
        let simulation = core(py, || Simulation::new(&scenario.inner))?;
        let resolved = simulation.resolved();
        let (Some(settings), Some(reference)) = (&resolved.planner, &resolved.reference) else {
            return Err(PyValueError::new_err(
                "ttmr.mppi.Planner needs a scenario with [control] type = \"mppi\" (and a \
                 [reference]); this one's control has another type",
            ));
        };
        let planner = core(py, || {
            Planner::new(
                resolved.controller_model.clone(),
                &resolved.controller,
                reference.clone(),
                settings.clone(),
            )
        })?;
        Ok(PyPlanner {
            planner,
            state_names: resolved.plant.layout().names(),
        })
    }

    /// One planning cycle at time `t` (s) from `state` (in the order of `Stepper.state_names`):
    /// returns the command [v_q, omega_q] to hold for one `step`; the plan is then shifted.
    /// The GIL is released while the samples roll out.
    fn plan<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let state = floats(state, "state")?;
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t must be finite, got {t}")));
        }
        let planner = &mut self.planner;
        let pool = thread_pool(None)?;
        let command = py
            .detach(|| pool.install(|| crate::error::guarded(|| planner.plan(t, &state))))
            .map_err(|failure| failure.into_py_err(py))?;
        Ok(vector(py, &[command[0], command[1]]))
    }

    /// The plan: one [v_q, omega_q] per planning step, the next to apply first, shape (H, 2).
    #[getter]
    fn nominal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
        let plan = self.planner.nominal();
        let values = plan.iter().flat_map(|u| [u[0], u[1]]).collect();
        array(py, values, &[plan.len(), 2])
    }

    /// The samples' costs S of the last cycle, shape (K,) (sample 0: the plan itself).
    #[getter]
    fn costs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.planner.costs())
    }

    /// The planning period and rollout step, s.
    #[getter]
    fn step(&self) -> f64 {
        self.planner.settings().step
    }

    /// K: samples per cycle.
    #[getter]
    fn samples(&self) -> usize {
        self.planner.settings().samples
    }

    /// The map's obstacles, each an (m, 2) array of vertices in m.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, numpy::PyArrayDyn<f64>>>> {
        polygons(py, &self.planner.settings().obstacles)
    }

    /// Names of the state components `plan` takes, in order.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }
}
