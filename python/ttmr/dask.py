"""Sweeps on a Dask cluster: ``ttmr.dask.sweep(client, sweep)`` returns the same table as
:func:`ttmr.sweep`, row for row.

The sweep is shipped once to every worker as self-contained TOML (its base scenario inlined);
runs go out in chunks of about ``target_seconds`` of work each (default 0.1 s, estimated by
timing the first run locally), so scheduling overhead stays small. Each worker runs its chunk
single-threaded in Rust; run i gets the same parameters and random stream wherever it runs.
"""

from __future__ import annotations

import math
import time
from typing import Any

from ttmr._core import Sweep
from ttmr._sweep import SweepLike, as_sweep, table


def _run_chunk(sweep: Sweep, runs: list[int]) -> list[Any]:
    return list(sweep.run_rows(runs, 1))


def chunk_size(sweep: Sweep, target_seconds: float = 0.1) -> int:
    """Runs per chunk so that a chunk is about ``target_seconds`` of work (times run 0 once)."""
    start = time.perf_counter()
    sweep.run_rows([0], 1)
    elapsed = max(time.perf_counter() - start, 1e-6)
    return max(1, math.ceil(target_seconds / elapsed))


def sweep(client: Any, sweep: SweepLike, chunk: int | None = None, target_seconds: float = 0.1) -> Any:
    """Runs a sweep on the ``dask.distributed`` cluster behind ``client`` and returns its table
    (as :func:`ttmr.sweep` does). ``chunk``: runs per task (default: about ``target_seconds``
    of work each)."""
    s = as_sweep(sweep)
    n = len(s)
    if chunk is None:
        chunk = chunk_size(s, target_seconds)
    if chunk < 1:
        raise ValueError(f"chunk must be at least 1, got {chunk}")
    # hash=False: a key of its own per call. With content-hashed keys a second sweep of the same
    # table reuses the first one's key, and the release of the first call's future can then
    # drop the data under the second ("Key lost during replication", tasks cancelled).
    shipped = client.scatter(s, broadcast=True, hash=False)
    chunks = [list(range(i, min(i + chunk, n))) for i in range(0, n, chunk)]
    futures = [client.submit(_run_chunk, shipped, runs, pure=False) for runs in chunks]
    rows = [row for part in client.gather(futures) for row in part]
    return table(s, rows)
