"""Stubs of the compiled module ``ttmr._core`` (checked against it by ``mypy.stubtest``)."""

import os
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, ClassVar, Literal, TypedDict, final, overload

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "PRESETS",
    "ScenarioError",
    "SimulationError",
    "Scenario",
    "Result",
    "Model",
    "Planner",
    "Stepper",
    "_sensitivity",
    "_fit",
    "_fit_defaults",
    "_default_noise",
    "run",
    "run_batch",
    "_scenario_from_state",
    "_result_from_state",
    "Sweep",
    "_sweep_from_toml",
    "trailer_column",
]

__version__: str
PRESETS: list[str]

_FloatArray = npt.NDArray[np.float64]
_Floats = Sequence[float] | npt.NDArray[np.floating[Any]]
_Stacked = Sequence[Sequence[float]] | npt.NDArray[np.floating[Any]]

class _Terms(TypedDict):
    """The terms of eq (19), M̄ v̇ + n̄ v + τ̄_d = B̄ τ, at one state (U generalized speeds)."""

    mass_matrix: _FloatArray
    """M̄, U×U: mass matrix with the casters lumped at their kingpins (eq 28)."""
    bias: _FloatArray
    """n̄v, U: Coriolis and centripetal forces (eq 30 times v)."""
    input_matrix: _FloatArray
    """B̄, U×2: input matrix (eq 20)."""
    swivel_disturbance: _FloatArray
    """τ̄_d = ΔM v̇ + Δn, U: the casters' swivel effect in the model in use."""
    swivel_mass_matrix: _FloatArray
    """ΔM, U×U: what the caster wheels add to M̄ (exact dynamics only)."""
    swivel_bias: _FloatArray
    """Δn, U: what the caster wheels add to n̄v (eqs 21–23 in the paper variant)."""
    friction: _FloatArray
    """Generalized friction forces, U."""
    acceleration: _FloatArray
    """v̇ at the given torques, U."""
    psi_dot: _FloatArray
    """Ψ̇ of each caster, rad/s (eqs 12–13)."""
    xi_dot: _FloatArray
    """ξ̇ = [ẋ_n, ẏ_n, θ̇_n, θ̇_q, θ̇_n2, …] (eq 4)."""

class _Outlines(TypedDict):
    """The vehicle at one state in world coordinates (m), as the CLI's path figure draws it."""

    robot: _FloatArray
    """4×2 outline of the robot, counter-clockwise from front-left."""
    trailers: list[_FloatArray]
    """4×2 outline of each trailer."""
    drawbars: list[_FloatArray]
    """3×2 polyline of each drawbar: the body in front, the hitch p, the trailer's n."""
    casters: list[_FloatArray]
    """2×2 segment of each caster: kingpin to wheel contact."""
    wheels: list[_FloatArray]
    """2×2 segment of each wheel seen from above: driving wheels, fixed wheels, caster wheels."""

class ScenarioError(ValueError):
    """A scenario is invalid: malformed TOML, an unknown key, a wrong type, an impossible value
    or a bad combination. The message is the CLI's: ``source:line:column: what is wrong``."""

class SimulationError(RuntimeError):
    """A run failed while integrating (non-finite state, step-size underflow, singular mass
    matrix); the message gives the simulated time and the reason."""

    t: float
    """Simulated time of the failure, s."""
    reason: str
    """Why the integration failed."""

@final
class Scenario:
    """A validated scenario (a TOML scenario file, see docs/scenario.md); immutable, pickles."""

    __hash__: ClassVar[None]  # type: ignore[assignment]
    @staticmethod
    def from_toml(text: str) -> Scenario:
        """Parses TOML text (errors located as ``<string>:line:column``; a CSV reference is read
        relative to the current directory; unnamed scenarios are called "scenario")."""
    @staticmethod
    def from_file(path: str | os.PathLike[str]) -> Scenario:
        """Reads a scenario file exactly like ``ttmr run PATH`` (errors located as
        ``PATH:line:column``, named after the file stem, CSV references beside the file)."""
    @staticmethod
    def from_dict(d: dict[str, Any]) -> Scenario:
        """Builds a scenario from a dict shaped like the TOML file (as ``to_dict`` returns it);
        errors name the key (``<dict> at model.foo: ...``); ``None`` values count as absent. A
        dict or list that contains itself, or nesting deeper than 64 levels, is a ScenarioError
        naming the key."""
    def with_values(self, values: dict[str, Any]) -> Scenario:
        """A copy with each dotted key set, e.g. ``{"stop.t_end": 5.0}``; checked like keys in
        a file (ScenarioError naming the key)."""
    @staticmethod
    def preset(name: str) -> Scenario:
        """A default run of a vehicle preset (one of ``PRESETS``): Kanayama tracking of a 23.5 m
        circle at 0.5 m/s for 20 s."""
    def to_toml(self) -> str:
        """The scenario as TOML text; ``Scenario.from_toml(s.to_toml()) == s``."""
    def to_dict(self) -> dict[str, Any]:
        """The scenario as a dict shaped like the TOML file (only the keys that are set)."""
    @property
    def name(self) -> str:
        """The ``name`` key, else the file stem, else "scenario"."""
    @property
    def description(self) -> str | None:
        """The ``description`` key, if given."""
    def __eq__(self, value: object, /) -> bool: ...
    def __ne__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

@final
class Result:
    """One run: the CLI's trajectory.csv as float64 NumPy columns plus its summary.json;
    immutable, pickles."""

    def __getitem__(self, name: str, /) -> _FloatArray:
        """One column as a float64 array (a copy); KeyError lists the columns."""
    def __contains__(self, name: str, /) -> bool: ...
    def __iter__(self) -> Iterator[str]:
        """The column names, in CSV order."""
    def __len__(self) -> int:
        """Number of recorded samples."""
    @property
    def columns(self) -> list[str]:
        """Column names, in the CLI's CSV order."""
    @property
    def summary(self) -> dict[str, Any]:
        """The run's metrics: the CLI's summary.json as a dict (absent metrics are None)."""
    @property
    def scenario(self) -> Scenario:
        """The scenario that was run."""
    @property
    def obstacles(self) -> list[_FloatArray]:
        """The planner's obstacles (an mppi scenario's map; else empty), each (m, 2), m."""
    def replay_html(self) -> str:
        """The animated replay page of this run, as ``ttmr run`` writes it (replay.html)."""
    def to_dict(self) -> dict[str, _FloatArray]:
        """All columns as a dict of float64 arrays, in CSV order."""
    def to_pandas(self) -> Any:
        """The columns as a pandas DataFrame (ImportError if pandas is not installed)."""
    def __reduce__(self) -> tuple[Any, ...]: ...

@final
class Model:
    """The plant model of a scenario (vehicle, dynamics, swivel switch) as a run integrates it.
    States are 1-D sequences in the order ``state_names``; a wrong length raises ValueError
    naming the expected layout."""

    def __new__(cls, scenario: Scenario) -> Model: ...
    def state_derivative(self, state: _Floats | _Stacked, tau: _Floats | _Stacked) -> _FloatArray:
        """dx/dt at ``state`` with wheel torques ``tau`` = [tau_left, tau_right] (N·m; for
        kinematic dynamics the velocity [v_q, omega_q]). Stacked states (N, n) and/or inputs
        (N, 2) give (N, n); a single row is broadcast. GIL released."""
    def jacobians(
        self, state: _Floats | _Stacked, tau: _Floats | _Stacked
    ) -> tuple[_FloatArray, _FloatArray]:
        """Exact (A, B): A = d(dx/dt)/dx (n×n), B = d(dx/dt)/dtau (n×2); stacked inputs give
        (N, n, n) and (N, n, 2). GIL released."""
    def parameter_jacobian(self, state: _Floats, tau: _Floats, keys: list[str]) -> _FloatArray:
        """Exact d(dx/dt)/dp (n×p) for vehicle parameters named by scenario keys."""
    @property
    def parameter_keys(self) -> list[str]:
        """Every numeric vehicle parameter by its scenario key."""
    def terms(self, state: _Floats, tau: _Floats | None = None) -> _Terms:
        """Every term of eq (19) at ``state`` with torques ``tau`` (default zero)."""
    @property
    def state_names(self) -> list[str]:
        """Names of the state components in order."""
    @property
    def initial_state(self) -> _FloatArray:
        """The state the scenario's run starts from (a copy)."""
    @property
    def dynamics(self) -> Literal["paper", "exact", "kinematic"]:
        """The dynamics variant."""
    @property
    def swivel_disturbance(self) -> bool:
        """Whether the casters' swivel effect τ̄_d is modelled."""
    @property
    def trailer_count(self) -> int:
        """Number of trailers in the chain."""
    def outlines(self, state: _Floats) -> _Outlines:
        """The vehicle drawn at ``state``: outlines, drawbars, casters and wheels (m)."""
    @property
    def columns(self) -> list[str]:
        """Names of the recorded columns of a run of this vehicle, in trajectory.csv order."""
    def __reduce__(self) -> tuple[Any, ...]: ...

class _Sensitivities(TypedDict):
    """Trajectory sensitivities: dx(t_k)/dp_j at the samples."""

    t: _FloatArray
    """Sample times, s (K,)."""
    states: _FloatArray
    """The states at the samples (K, n)."""
    values: _FloatArray
    """dx_i(t_k)/dp_j (K, n, p)."""
    state_names: list[str]
    """Names of the n state components."""
    keys: list[str]
    """The p keys, in column order."""

@final
class Planner:
    """The MPPI planner of a scenario with ``[control] type = "mppi"`` (docs/mppi.md)."""

    def __new__(cls, scenario: Scenario) -> Planner: ...
    def plan(self, t: float, state: _Floats) -> _FloatArray:
        """One cycle at time t from state; the command [v_q, omega_q] to hold for one step."""
    @property
    def nominal(self) -> _FloatArray:
        """The plan, one [v_q, omega_q] per planning step, shape (H, 2)."""
    @property
    def costs(self) -> _FloatArray:
        """The samples' costs of the last cycle, shape (K,)."""
    @property
    def step(self) -> float:
        """The planning period and rollout step, s."""
    @property
    def samples(self) -> int:
        """Samples per cycle."""
    @property
    def obstacles(self) -> list[_FloatArray]:
        """The map's polygons, each (m, 2), m."""
    @property
    def state_names(self) -> list[str]:
        """Names of the state components ``plan`` takes."""

@final
class Stepper:
    """One vehicle advanced by fixed RK4 steps (the scenario's dt, inner loop and limits), from
    the scenario's initial state. Inputs: ``torque=[tau_left, tau_right]`` or
    ``velocity=[v_q, omega_q]``, exactly one."""

    def __new__(cls, scenario: Scenario) -> Stepper: ...
    @property
    def state(self) -> _FloatArray:
        """The current state (a copy)."""
    def set_state(self, state: _Floats) -> None:
        """Replaces the state (PI memory and time kept)."""
    @property
    def state_names(self) -> list[str]:
        """Names of the state components in order."""
    @property
    def dt(self) -> float:
        """The step of ``rollout``, s."""
    @property
    def time(self) -> float:
        """Sum of the steps taken, s."""
    def step(
        self, torque: _Floats | None = None, velocity: _Floats | None = None, dt: float | None = None
    ) -> _FloatArray:
        """One step holding the input; returns the torques applied."""
    def step_jacobians(
        self, torque: _Floats | None = None, velocity: _Floats | None = None, dt: float | None = None
    ) -> tuple[_FloatArray, _FloatArray, _FloatArray]:
        """(next state, dx_next/dx, dx_next/du) of one step; the stepper is not changed."""
    def rollout(
        self, commands: list[dict[str, Any]], horizon: float, state: _Floats | None = None
    ) -> tuple[_FloatArray, _FloatArray]:
        """(t, states) of a rollout of ``[{"until": T, "tau"|"v": [a, b]}, …]``."""
    def rollouts(
        self,
        torque: Any | None = None,
        velocity: Any | None = None,
        state: _Floats | None = None,
        threads: int | None = None,
    ) -> tuple[_FloatArray, _FloatArray]:
        """(t (K+1,), states (B, K+1, n)) of B candidates, inputs (B, K, 2) held a step each
        (torques on one trailer: four candidates at a time in SIMD lanes with AVX2, two on
        fixed casters without)."""
    def sensitivities(
        self,
        keys: list[str],
        commands: list[dict[str, Any]],
        horizon: float,
        state: _Floats | None = None,
    ) -> _Sensitivities:
        """dx(t)/dp of a rollout for vehicle keys or ``"initial.NAME"``."""

def _sensitivity(scenario: Scenario, keys: list[str]) -> _Sensitivities:
    """Trajectory sensitivities of a scenario's run (use ``ttmr.sensitivity``)."""

class _SignalResiduals(TypedDict):
    """The residuals of one signal of one log at a fit's estimate."""

    log: str
    """The log's source (a path, ``logs[0]``)."""
    signal: str
    """Signal name (a trajectory.csv column)."""
    t: _FloatArray
    """Sample times, s."""
    residuals: _FloatArray
    """Model minus log, in the signal's unit (angles on the circle)."""
    rms: float
    """Root mean square of the residuals."""
    noise: float
    """The noise σ given for the signal."""

class _FitReport(TypedDict):
    """What a fit found (the fields of ttmr-core's ``FitReport``)."""

    keys: list[str]
    initial: list[float]
    estimates: list[float]
    standard_errors: list[float]
    correlation: _FloatArray
    identifiable: list[bool]
    warnings: list[str]
    iterations: int
    evaluations: int
    converged: bool
    initial_cost: float
    cost: float
    residual_scale: float
    samples: int
    degrees_of_freedom: int
    segments: int
    residuals: list[_SignalResiduals]
    scenario: Scenario
    """The base scenario with the estimates."""
    report: str
    """The text report (``ttmr fit``'s)."""

def _fit(
    scenario: Scenario,
    logs: list[tuple[str, list[str], list[list[float]]]],
    parameters: list[tuple[str, float | None, float | None]],
    noise: list[tuple[str, float]] | None,
    segment: float,
    dt: float | None,
    loss: str,
    huber: float,
    max_iterations: int,
    tolerance: float,
) -> _FitReport:
    """Fits vehicle parameters to logs, GIL released (use ``ttmr.fit``)."""

def _default_noise() -> list[tuple[str, float]]:
    """The noise σ (name, σ) a fit takes without ``noise`` (ttmr-core's ``DEFAULT_NOISE``)."""

def _fit_defaults() -> dict[str, Any]:
    """The fit file's defaults (``segment``, ``dt``, ``loss``, ``huber``, ``max_iterations``,
    ``tolerance``), which ``ttmr.fit``'s keyword defaults equal."""

def trailer_column(base: str, index: int) -> str:
    """The name of trailer ``index``'s column ``base`` (0: the first trailer): ``x_n``,
    ``x_n2``, … — the one suffix rule of every per-trailer name."""

def run(scenario: Scenario) -> Result:
    """Runs a scenario to its end (or a jackknife event), GIL released; raises
    SimulationError if the integration fails. Ctrl-C stops it within milliseconds
    (KeyboardInterrupt)."""
@overload
def run_batch(
    scenarios: Iterable[Scenario],
    threads: int | None = None,
    return_exceptions: Literal[False] = False,
) -> list[Result]:
    """Runs scenarios in parallel (rayon, GIL released); results in input order, identical to
    ``run``. A failure raises the first failing scenario's error after all runs finish, unless
    ``return_exceptions=True`` puts the exception in its place. Ctrl-C stops every run within
    milliseconds (KeyboardInterrupt)."""
@overload
def run_batch(
    scenarios: Iterable[Scenario],
    threads: int | None = None,
    return_exceptions: bool = False,
) -> list[Result | ScenarioError | RuntimeError]: ...
def _scenario_from_state(state: str) -> Scenario:
    """Rebuilds a pickled scenario."""
def _result_from_state(scenario: str, columns: list[str], data: bytes, summary: str) -> Result:
    """Rebuilds a pickled result."""

_Row = tuple[int, list[float | int | str | bool], list[float], str, bool]

@final
class Sweep:
    """A parameter sweep: a base scenario and the varied keys (docs/sweep.md)."""

    @staticmethod
    def from_file(path: str | os.PathLike[str]) -> Sweep: ...
    @staticmethod
    def from_toml(text: str) -> Sweep: ...
    @staticmethod
    def from_scenario(
        scenario: Scenario, vary: list[dict[str, Any]], samples: int = 1, seed: int = 0
    ) -> Sweep:
        """A sweep of ``scenario`` (in memory) over ``vary``, axes shaped like the ``[[vary]]``
        tables of a sweep file (``{"key": ..., "linspace": [first, last, count]}``, ...)."""
    def to_toml(self) -> str: ...
    def __len__(self) -> int: ...
    @property
    def keys(self) -> list[str]: ...
    @property
    def metrics(self) -> list[str]: ...
    @property
    def base_name(self) -> str: ...
    def scenario(self, run: int) -> Scenario: ...
    def run_rows(self, runs: list[int] | None = None, threads: int | None = None) -> list[_Row]:
        """Runs the given runs (default: all) in parallel, GIL released; one row ``(run,
        parameters, metrics, error, jackknifed)`` per run, sorted by run. Ctrl-C stops every run
        within milliseconds (KeyboardInterrupt)."""
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

def _sweep_from_toml(text: str) -> Sweep: ...
