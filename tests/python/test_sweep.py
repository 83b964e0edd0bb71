"""Sweeps from Python: the local table, reproducibility, pickling, errors, and Dask row for row."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

import ttmr

SWEEP = """
samples = 3
seed = 11
[scenario]
name = "tiny"
[scenario.vehicle]
preset = "paper-fixed-casters"
[scenario.control]
type = "kanayama"
[scenario.reference]
type = "circle"
radius = 5.0
speed = 0.5
[scenario.stop]
t_end = 0.5
[[vary]]
key = "vehicle.trailer.caster.trail"
uniform = [0.02, 0.06]
[[vary]]
key = "vehicle.robot.body_mass"
values = [50.0, -5.0]
"""


def _same(a, b) -> None:
    assert list(a.columns) == list(b.columns)
    for column in a.columns:
        left, right = np.asarray(a[column]), np.asarray(b[column])
        if left.dtype == object:
            assert list(left) == list(right), column
        else:
            np.testing.assert_array_equal(left, right, err_msg=column)


def test_sweep_table_has_runs_keys_metrics_and_errors() -> None:
    s = ttmr.Sweep.from_toml(SWEEP)
    assert len(s) == 6
    df = ttmr.sweep(s, threads=2)
    assert list(df.columns) == ["run", *s.keys, *s.metrics, "error", "jackknifed"]
    assert list(df["run"]) == list(range(6))
    good, bad = df[df["error"] == ""], df[df["error"] != ""]
    assert len(good) == 3 and len(bad) == 3
    assert all("vehicle.robot.body_mass = -5" in e for e in bad["error"])
    assert np.isfinite(good["rms_tracking_error"]).all()
    assert np.isnan(bad["rms_tracking_error"]).all()
    trails = df["vehicle.trailer.caster.trail"]
    assert ((trails >= 0.02) & (trails <= 0.06)).all()


def test_jackknifed_column_says_which_runs_jackknifed() -> None:
    # 4 runs: jackknife angle 1.5 or 0.01 rad x body mass 50 or -5. Run 2 folds at once; runs 1
    # and 3 fail (a failed run did not reach a jackknife).
    base = SWEEP[: SWEEP.index("[[vary]]")].replace("samples = 3", "samples = 1")
    s = ttmr.Sweep.from_toml(
        base
        + '[[vary]]\nkey = "stop.jackknife_angle"\nvalues = [1.5, 0.01]\n'
        + '[[vary]]\nkey = "vehicle.robot.body_mass"\nvalues = [50.0, -5.0]\n'
    )
    assert s.keys == ["stop.jackknife_angle", "vehicle.robot.body_mass"]
    df = ttmr.sweep(s, threads=2)
    assert list(df.columns)[-2:] == ["error", "jackknifed"]
    assert df["jackknifed"].dtype == np.bool_
    assert list(df["jackknifed"]) == [False, False, True, False]
    assert list(df["error"] != "") == [False, True, False, True]
    # jackknifed exactly where jackknife_t is set.
    assert list(df["jackknifed"]) == list(np.isfinite(df["jackknife_t"]))
    rows = s.run_rows([2])
    assert rows[0][0] == 2 and rows[0][4] is True


def test_same_table_with_one_and_two_threads() -> None:
    s = ttmr.Sweep.from_toml(SWEEP)
    _same(ttmr.sweep(s, threads=1), ttmr.sweep(s, threads=2))


def test_sweep_pickles_self_contained(tmp_path: Path) -> None:
    base = tmp_path / "base.toml"
    base.write_text('[control]\ntype = "velocity-schedule"\nsegments = [{ until = 0.3, v = [0.3, 0.1] }]\n')
    study = tmp_path / "study.toml"
    study.write_text('base = "base.toml"\n[[vary]]\nkey = "vehicle.trailer.body_mass"\nlinspace = [100.0, 200.0, 3]\n')
    s = ttmr.Sweep.from_file(study)
    base.unlink()  # the pickled form needs no file
    back = pickle.loads(pickle.dumps(s))
    _same(ttmr.sweep(back), ttmr.sweep(s))
    assert back.keys == ["vehicle.trailer.body_mass"]


def test_unknown_key_is_a_scenario_error_before_any_run() -> None:
    with pytest.raises(ttmr.ScenarioError, match="hitch_ofset"):
        ttmr.Sweep.from_toml(SWEEP.replace("vehicle.robot.body_mass", "vehicle.robot.hitch_ofset"))
    with pytest.raises(TypeError):
        ttmr.sweep(42)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="out of range"):
        ttmr.Sweep.from_toml(SWEEP).run_rows([99])


def test_dask_local_cluster_equals_local_sweep_row_for_row() -> None:
    distributed = pytest.importorskip("dask.distributed")
    import ttmr.dask

    s = ttmr.Sweep.from_toml(SWEEP)
    local = ttmr.sweep(s)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = ttmr.dask.sweep(client, s, chunk=2)
            auto = ttmr.dask.sweep(client, s)
            # Back-to-back sweeps of the same table: each must keep its own copy of the table
            # on the workers (content-hashed keys once let one call's release drop another's).
            again = [ttmr.dask.sweep(client, s, chunk=3) for _ in range(4)]
    _same(local, remote)
    _same(local, auto)
    for table in again:
        _same(local, table)
