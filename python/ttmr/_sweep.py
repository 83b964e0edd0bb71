"""Parameter sweeps and Monte-Carlo studies on one machine (docs/sweep.md).

``ttmr.sweep(sweep)`` runs every run of a sweep in parallel in Rust (GIL released) and returns
the table the CLI writes as ``runs.csv``: one row per run — ``run``, each varied key, each metric,
``error``, ``jackknifed`` — sorted by ``run``. :func:`ttmr.dask.sweep` returns the same table from a Dask cluster.
"""

from __future__ import annotations

import os
from typing import Any, Union

import numpy as np

from ttmr._core import Sweep

SweepLike = Union[Sweep, str, "os.PathLike[str]"]


def as_sweep(sweep: SweepLike) -> Sweep:
    """A :class:`ttmr.Sweep` from a sweep or the path of a sweep file."""
    if isinstance(sweep, Sweep):
        return sweep
    if isinstance(sweep, (str, os.PathLike)):
        return Sweep.from_file(sweep)
    raise TypeError(f"expected a ttmr.Sweep or the path of a sweep file, got {type(sweep).__name__}")


def table(sweep: Sweep, rows: list[Any]) -> Any:
    """The runs table from rows ``(run, parameters, metrics, error, jackknifed)``: a pandas
    DataFrame when pandas is installed, else a dict of NumPy arrays; sorted by run. ``jackknifed``
    is a bool column, last as in ``runs.csv``."""
    rows = sorted(rows, key=lambda row: row[0])
    columns: dict[str, Any] = {"run": np.array([row[0] for row in rows], dtype=np.int64)}
    for k, key in enumerate(sweep.keys):
        values = [row[1][k] for row in rows]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        columns[key] = np.array(values, dtype=np.float64 if numeric else object)
    for m, metric in enumerate(sweep.metrics):
        columns[metric] = np.array([row[2][m] for row in rows], dtype=np.float64)
    columns["error"] = np.array([row[3] for row in rows], dtype=object)
    columns["jackknifed"] = np.array([row[4] for row in rows], dtype=np.bool_)
    try:
        import pandas  # type: ignore[import-untyped,unused-ignore]
    except ImportError:
        return columns
    return pandas.DataFrame(columns)


def sweep(sweep: SweepLike, threads: int | None = None) -> Any:
    """Runs a sweep (a :class:`ttmr.Sweep` or a sweep file path) on ``threads`` threads (default:
    all cores) and returns its table (see :func:`table`). A failing run is a row with its error.
    Ctrl-C stops every run within milliseconds (KeyboardInterrupt)."""
    s = as_sweep(sweep)
    return table(s, s.run_rows(None, threads))
