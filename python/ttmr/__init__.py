"""ttmr: a differential-drive robot towing off-axle trailers on caster wheels.

Python front end of the ttmr simulator. Everything is computed by the Rust core (the same code
as the ``ttmr`` command line), so a scenario run here gives the CLI's numbers::

    import ttmr

    scenario = ttmr.Scenario.from_file("scenarios/paper-circle.toml")
    result = ttmr.run(scenario)                 # GIL released while it runs
    result["hitch_angle"]                       # float64 NumPy array, named like the CSV column
    result.summary["max_abs_hitch_angle"]       # the CLI's summary.json as a dict

    results = ttmr.run_batch([scenario, ttmr.Scenario.preset("paper-fixed-casters")])

    model = ttmr.Model(scenario)
    model.terms(model.initial_state)["mass_matrix"]
    A, B = ttmr.linearize(model, model.initial_state, [1.0, 1.0])   # exact Jacobians
    ttmr.sensitivity(scenario, ["vehicle.trailer.body_mass"])        # dx(t)/dp of the run

    fitted = ttmr.fit(scenario, "log.csv", ["vehicle.trailer.body_mass"])  # from logs
    print(fitted.report())                      # estimates ± standard errors (docs/fit.md)

MPPI from a Python loop: :class:`ttmr.mppi.Planner` (docs/mppi.md). Plots
(``pip install 'ttmr[plot]'``) are in :mod:`ttmr.plot`. Sweeps: ``ttmr.sweep(path)`` on this
machine, ``ttmr.dask.sweep(client, path)`` on a Dask cluster (docs/sweep.md).
"""

from ttmr._core import (
    PRESETS,
    Model,
    Result,
    Scenario,
    ScenarioError,
    SimulationError,
    Stepper,
    Sweep,
    __version__,
    run,
    run_batch,
    trailer_column,
)
from ttmr._derivatives import Sensitivity, linearize, sensitivity
from ttmr._fit import FitResult, fit
from ttmr._sweep import sweep

__all__ = [
    "FitResult",
    "PRESETS",
    "Model",
    "Result",
    "Scenario",
    "ScenarioError",
    "Sensitivity",
    "SimulationError",
    "Stepper",
    "Sweep",
    "__version__",
    "fit",
    "linearize",
    "run",
    "run_batch",
    "sensitivity",
    "sweep",
    "trailer_column",
]
