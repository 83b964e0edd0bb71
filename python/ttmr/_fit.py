"""Parameter identification from logs: ``fit`` (vehicle parameters by scenario key fitted to
logged runs) and its ``FitResult``. The fit itself is ttmr-core's (Levenberg–Marquardt on the
simulation error with multiple shooting, exact Jacobians; docs/fit.md); this module only reads
the logs into columns and wraps the report."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Union, cast

import numpy as np
import numpy.typing as npt

from ttmr._core import Scenario, ScenarioError, _default_noise, _fit

if TYPE_CHECKING:
    from ttmr._core import _SignalResiduals
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

_FloatArray = npt.NDArray[np.float64]

DEFAULT_NOISE: dict[str, float] = dict(_default_noise())
"""The noise σ taken for a signal when ``fit`` is given no ``noise``, as by a fit file without
``[noise]`` (ttmr-core's ``DEFAULT_NOISE``): 1 cm on the robot's position, 0.5° on its heading
and on the hitch angle (signal units: m, rad), for those of these signals the logs have."""

LogLike = Union[str, "os.PathLike[str]", Mapping[str, Any], Any]
"""A log: a path to a CSV or Parquet file, a dict of arrays, a pandas DataFrame or a
``ttmr.Result``."""


class FitResult:
    """What :func:`ttmr.fit` found: estimates with standard errors, their correlation, which
    parameters the logs determine, the residuals and the fitted scenario."""

    keys: list[str]
    """The fitted keys, in order."""
    initial: dict[str, float]
    """The initial guesses (the base scenario's values), by key."""
    estimates: dict[str, float]
    """The estimates, by key."""
    standard_errors: dict[str, float]
    """Standard errors of the estimates, by key (inf where the logs do not determine one)."""
    correlation: _FloatArray
    """Correlation matrix of the estimates (p×p, in the order of ``keys``; NaN where a standard
    error is inf)."""
    identifiable: dict[str, bool]
    """Whether the logs determine each parameter (finite standard error below half its size)."""
    warnings: list[str]
    """What to know: parameters not identifiable (and the excitation that would identify them),
    strong correlations, no convergence."""
    iterations: int
    """Levenberg–Marquardt iterations."""
    evaluations: int
    """Simulations of all segments."""
    converged: bool
    """Whether the cost stopped decreasing within the tolerance."""
    initial_cost: float
    """The cost ½ Σ ρ(r) at the initial guess."""
    cost: float
    """The cost at the estimate."""
    residual_scale: float
    """√(Σ w r² / degrees of freedom): about 1 when the noise levels given are the logs'."""
    samples: int
    """Measurement residuals."""
    degrees_of_freedom: int
    """Degrees of freedom of the residual variance."""
    segments: int
    """Multiple-shooting segments."""
    residuals: list[_SignalResiduals]
    """Residuals by log and signal: dicts with ``log``, ``signal``, ``t`` (s), ``residuals``
    (model minus log, in the signal's unit; angles on the circle), ``rms`` and ``noise`` (σ)."""
    scenario: Scenario
    """The base scenario with the estimates."""

    def __init__(self, raw: Mapping[str, Any]) -> None:
        keys = list(raw["keys"])
        self.keys = keys
        self.initial = dict(zip(keys, raw["initial"]))
        self.estimates = dict(zip(keys, raw["estimates"]))
        self.standard_errors = dict(zip(keys, raw["standard_errors"]))
        self.correlation = np.asarray(raw["correlation"], dtype=np.float64)
        self.identifiable = dict(zip(keys, raw["identifiable"]))
        self.warnings = list(raw["warnings"])
        self.iterations = int(raw["iterations"])
        self.evaluations = int(raw["evaluations"])
        self.converged = bool(raw["converged"])
        self.initial_cost = float(raw["initial_cost"])
        self.cost = float(raw["cost"])
        self.residual_scale = float(raw["residual_scale"])
        self.samples = int(raw["samples"])
        self.degrees_of_freedom = int(raw["degrees_of_freedom"])
        self.segments = int(raw["segments"])
        self.residuals = list(raw["residuals"])
        self.scenario = raw["scenario"]
        self._report = str(raw["report"])

    def report(self) -> str:
        """The report as text, the same as ``ttmr fit`` prints: one line per parameter (guess,
        estimate ± standard error, whether identifiable), the residuals' RMS against their
        noise, the fit's progress and the warnings."""
        return self._report

    def __repr__(self) -> str:
        state = "converged" if self.converged else "NOT converged"
        return (
            f"FitResult({len(self.keys)} parameters, {state} after {self.iterations} "
            f"iterations, residual scale {self.residual_scale:.4g})"
        )

    def plot(self, ax: Axes | Sequence[Axes] | None = None) -> Figure:
        """Draws the residuals against t with their ±σ noise band (matplotlib) and returns the
        figure.

        ``ax``: None (a new figure, one subplot per log and signal), a sequence of Axes (one per
        entry of ``residuals``), or one Axes (every residual on it, in units of its σ).
        """
        try:
            import matplotlib.pyplot as plt
        except ImportError as error:
            raise ImportError(
                "FitResult.plot needs matplotlib, which is not installed "
                "(pip install 'ttmr[plot]')"
            ) from error
        count = len(self.residuals)
        if ax is None:
            figure, grid = plt.subplots(
                max(count, 1), 1, squeeze=False, sharex=True, figsize=(8.0, 1.0 + 2.0 * count)
            )
            axes: list[Axes] = list(grid[:, 0])
            self._draw_each(axes)
            figure.tight_layout()
            return figure
        if isinstance(ax, Sequence) or isinstance(ax, np.ndarray):
            axes = list(np.ravel(np.asarray(ax, dtype=object)))
            if len(axes) != count:
                raise ValueError(
                    f"plot needs one Axes per residual series ({count}), got {len(axes)}"
                )
            self._draw_each(axes)
            return cast("Figure", axes[0].get_figure())
        single = ax
        for r in self.residuals:
            single.plot(
                r["t"], r["residuals"] / r["noise"], linewidth=0.8, label=_label(r)
            )
        _band(single, 1.0)
        single.set_xlabel("t (s)")
        single.set_ylabel("residual / σ")
        single.legend(loc="upper right", fontsize="small")
        return cast("Figure", single.get_figure())

    def _draw_each(self, axes: Sequence[Axes]) -> None:
        for a, r in zip(axes, self.residuals):
            a.plot(r["t"], r["residuals"], linewidth=0.8, color="#1f5fbf")
            _band(a, r["noise"])
            a.set_ylabel(r["signal"])
            a.set_title(
                f"{_label(r)}: RMS {r['rms']:.3g}, σ {r['noise']:.3g}", fontsize="small"
            )
        if axes:
            axes[-1].set_xlabel("t (s)")


def _band(ax: Axes, sigma: float) -> None:
    """The ±σ band as dashed near-black lines over the data (a shaded band under thousands of
    samples cannot be seen)."""
    for level, label in ((sigma, "±σ"), (-sigma, None)):
        ax.axhline(level, color="#111111", linestyle="--", linewidth=1.2, zorder=3, label=label)


def _label(r: _SignalResiduals) -> str:
    return f"{r['signal']} ({r['log']})"


def _read_csv(path: str | os.PathLike[str]) -> tuple[str, list[str], list[list[float]], list[int]]:
    """A CSV log as columns, the way the CLI reads one: a header naming the columns, then one
    row per sample; an empty cell is NaN, blank lines and lines starting with # are skipped.
    Also returns the line number of each row (for messages)."""
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as f:
            text = f.read()
    except OSError as error:
        raise ScenarioError(f"{source}: cannot be read: {error.strerror or error}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{source}: is not UTF-8 text (a CSV log)") from None
    lines = [
        (number, line)
        for number, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise ScenarioError(
            f"{source}: the log is empty: it needs a header naming t and the logged columns"
        )
    header_line, header = lines[0]
    names = [cell.strip() for cell in header.split(",")]
    columns: list[list[float]] = [[] for _ in names]
    rows: list[int] = []
    for number, line in lines[1:]:
        cells = [cell.strip() for cell in line.split(",")]
        if len(cells) != len(names):
            raise ScenarioError(
                f"{source}:{number}: {len(cells)} cells, but the header (line {header_line}) "
                f"names {len(names)} columns"
            )
        for j, cell in enumerate(cells):
            if not cell:
                columns[j].append(math.nan)
                continue
            try:
                columns[j].append(float(cell))
            except ValueError:
                raise ScenarioError(
                    f'{source}:{number}: column {names[j]}: "{cell[:40]}" is not a number'
                ) from None
        rows.append(number)
    return source, names, columns, rows


def _read_parquet(path: str | os.PathLike[str]) -> tuple[str, list[str], list[list[float]]]:
    """A Parquet log as columns, the way the CLI reads one: every column by name (a null is
    NaN), the columns pandas adds for a DataFrame's index left out. Needs pyarrow."""
    source = os.fspath(path)
    try:
        import pyarrow.parquet as pq  # type: ignore[import-untyped, import-not-found, unused-ignore]  # noqa: PLC0415
    except ImportError:
        raise ScenarioError(
            f"{source}: reading a Parquet log needs pyarrow (pip install pyarrow), or pass the "
            "log as a DataFrame"
        ) from None
    try:
        table = pq.read_table(source)
    except (OSError, ValueError, NotImplementedError) as error:  # pyarrow's ArrowInvalid, …
        raise ScenarioError(f"{source}: cannot be read: {error}") from None
    names: list[str] = []
    data: list[list[float]] = []
    for name in table.column_names:
        if name.startswith("__index_level_"):
            continue
        column = table.column(name)
        try:
            values = column.to_numpy(zero_copy_only=False).astype(np.float64)
        except (TypeError, ValueError):
            raise ScenarioError(
                f"{source}: column {name} ({column.type}) is not a column of numbers"
            ) from None
        names.append(name)
        data.append(values.tolist())
    return source, names, data


def _columns(log: Any, source: str) -> tuple[list[str], list[list[float]]]:
    """The named columns of a dict of arrays, a DataFrame or a ``ttmr.Result``."""
    if isinstance(log, Mapping):
        names = [str(name) for name in log]
        values = [log[name] for name in log]
    elif hasattr(log, "columns") and hasattr(log, "__getitem__"):
        raw_names = list(log.columns)
        names = [str(name) for name in raw_names]
        values = [log[name] for name in raw_names]
    else:
        raise TypeError(
            f"{source} is {type(log).__name__}: a log is a path to a CSV file, a dict of "
            "arrays, a pandas DataFrame or a ttmr.Result"
        )
    data: list[list[float]] = []
    for name, value in zip(names, values):
        try:
            column = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ScenarioError(f"{source}: column {name} is not an array of numbers") from None
        if column.ndim != 1:
            raise ScenarioError(
                f"{source}: column {name} must be 1-D, got an array of shape {column.shape}"
            )
        data.append(column.tolist())
    return names, data


def _is_one_log(logs: Any) -> bool:
    return (
        isinstance(logs, (str, os.PathLike, Mapping))
        or (hasattr(logs, "columns") and hasattr(logs, "__getitem__"))
    )


def _bound(value: Any, what: str) -> float | None:
    if value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{what}: {value!r} is not a number (or None)") from None


def fit(
    scenario: Scenario | str | os.PathLike[str],
    logs: LogLike | Sequence[LogLike],
    keys: str | Sequence[str],
    bounds: Mapping[str, tuple[float | None, float | None]] | None = None,
    noise: Mapping[str, float] | None = None,
    *,
    segment: float = 2.0,
    dt: float | None = None,
    loss: str = "squares",
    huber: float = 1.345,
    max_iterations: int = 100,
    tolerance: float = 1e-6,
) -> FitResult:
    """Fits vehicle parameters of ``scenario`` to logged runs (ttmr-core's fit, docs/fit.md):
    Levenberg–Marquardt on the simulation error with multiple shooting and exact Jacobians. The
    GIL is released while it runs; Ctrl-C raises KeyboardInterrupt after the current iteration.

    ``scenario``: a ``Scenario`` or a path to one; its vehicle is the initial guess, its model
    variant, integrator step and inner loop are used.
    ``logs``: one log or a list of them, each a path to a CSV file (a header line naming ``t``
    and columns of trajectory.csv; an empty cell is not logged, ``#`` lines are skipped) or to
    a Parquet file (``.parquet``, read with pyarrow; a null is not logged), a dict of arrays, a
    pandas DataFrame or a ``ttmr.Result``. The inputs are ``tau_1, tau_2``
    (N·m) or ``wheel_speed_1, wheel_speed_2`` (rad/s), held from sample to sample.
    ``keys``: the parameters to fit, by scenario key (``"vehicle.trailer.body_mass"``, see
    ``Model.parameter_keys``).
    ``bounds``: key → (lower, upper), either None; the guess must lie strictly inside.
    ``noise``: signal → σ (signal units) for each signal in the residual: ``x_q``, ``y_q``,
    ``theta_q``, ``hitch_angle`` (``hitch_angle2``, … for chains) or a state name. Default:
    1 cm for x_q, y_q and 0.5° for theta_q, hitch_angle, for those some log has, as a fit file
    without ``[noise]`` (``DEFAULT_NOISE``).
    ``segment``: multiple-shooting segment length, s. ``dt``: largest integration step, s
    (None: the scenario's). ``loss``: ``"squares"`` or ``"huber"`` (residuals beyond ``huber``
    σ count linearly). ``max_iterations``, ``tolerance``: when to stop. The defaults are the
    fit file's (docs/fit.md).

    Raises ``ScenarioError`` (with the location: the log and row, the key, ``loss``, …) for a
    bad log, key, bound, signal or setting.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.from_file(scenario)
    key_list = [keys] if isinstance(keys, str) else [str(k) for k in keys]
    if _is_one_log(logs):
        log_list = [logs]
    elif isinstance(logs, Sequence):
        log_list = list(logs)
    else:
        raise TypeError(
            f"logs is {type(logs).__name__}: give one log (a path to a CSV file, a dict of "
            "arrays, a pandas DataFrame, a ttmr.Result) or a list of them"
        )
    columns: list[tuple[str, list[str], list[list[float]]]] = []
    csv_rows: dict[str, list[int]] = {}
    for i, log in enumerate(log_list):
        if isinstance(log, (str, os.PathLike)) and os.fspath(log).lower().endswith(".parquet"):
            source, names, data = _read_parquet(log)
        elif isinstance(log, (str, os.PathLike)):
            source, names, data, rows = _read_csv(log)
            csv_rows[source] = rows
        else:
            source = f"logs[{i}]"
            names, data = _columns(log, source)
        columns.append((source, names, data))
    given = dict(bounds or {})
    for key in given:
        if key not in key_list:
            raise ScenarioError(
                f"bounds: {key!r} is not one of the keys fitted ({', '.join(key_list)})"
            )
    parameters: list[tuple[str, float | None, float | None]] = []
    for key in key_list:
        pair = given.get(key, (None, None))
        if not (isinstance(pair, Sequence) and not isinstance(pair, str) and len(pair) == 2):
            raise ScenarioError(f"bounds[{key!r}]: {pair!r} is not a pair (lower, upper)")
        parameters.append(
            (
                key,
                _bound(pair[0], f"bounds[{key!r}] lower"),
                _bound(pair[1], f"bounds[{key!r}] upper"),
            )
        )
    if int(max_iterations) < 1:
        raise ScenarioError(f"max_iterations = {max_iterations}: must be ≥ 1")
    # Without noise, the core takes DEFAULT_NOISE for the signals the logs have.
    sigmas = (
        None if noise is None else [(str(name), float(sigma)) for name, sigma in noise.items()]
    )
    try:
        raw = _fit(
            scenario,
            columns,
            parameters,
            sigmas,
            float(segment),
            None if dt is None else float(dt),
            loss,
            float(huber),
            int(max_iterations),
            float(tolerance),
        )
    except ScenarioError as error:
        raise _at_line(error, csv_rows) from None
    return FitResult(raw)


def _at_line(error: ScenarioError, csv_rows: Mapping[str, list[int]]) -> ScenarioError:
    """A core error located at `PATH row K` of a CSV log, located at the file's line instead
    (`PATH:LINE`, as the CLI says)."""
    message = str(error)
    for source, rows in csv_rows.items():
        match = re.match(re.escape(source) + r" row (\d+):", message)
        if match and int(match.group(1)) < len(rows):
            line = rows[int(match.group(1))]
            return ScenarioError(f"{source}:{line}:" + message[match.end():])
    return error
