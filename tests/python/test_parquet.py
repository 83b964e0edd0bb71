"""runs.parquet (ttmr sweep) and trajectory.parquet (ttmr run --parquet) read with pandas/pyarrow:
the same columns, values (bit for bit) and dtypes as the CSVs beside them."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest

from support import JACKKNIFE_SWEEP, SCENARIOS, cli_binary

pandas = pytest.importorskip("pandas")
pyarrow_parquet = pytest.importorskip("pyarrow.parquet")

# The jackknife sweep (a jackknifed run, two failed runs: error text, null metrics) with a key of
# every other kind: an integer, a string and a bool.
SWEEP = JACKKNIFE_SWEEP + """
[[vary]]
key = "output.max_samples"
values = [100000]
[[vary]]
key = "integrator.method"
values = ["rk4"]
[[vary]]
key = "output.replay"
values = [false]
"""


@pytest.fixture(scope="module")
def cli() -> Path:
    binary = cli_binary()
    if binary is None:
        pytest.skip("the ttmr CLI is not built: set TTMR_BIN or build target/release/ttmr")
    return binary


def _cells(path: Path) -> dict[str, list[str]]:
    """The CSV's cells as text, by column (to compare numbers exactly, whatever pandas' parser does)."""
    with path.open(newline="") as f:
        header, *rows = list(csv.reader(f))
    return {name: [row[i] for row in rows] for i, name in enumerate(header)}


def _exact(cells: list[str]) -> np.ndarray:
    """A CSV column's numbers, parsed exactly (an empty cell is NaN)."""
    return np.array([float(cell) if cell else np.nan for cell in cells])


def test_runs_parquet_equals_runs_csv(cli: Path, tmp_path: Path) -> None:
    study = tmp_path / "study.toml"
    study.write_text(SWEEP)
    done = subprocess.run([cli, "sweep", study, "--out", tmp_path / "out"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    runs_csv = tmp_path / "out" / "runs.csv"
    from_csv = pandas.read_csv(runs_csv)
    from_parquet = pandas.read_parquet(tmp_path / "out" / "runs.parquet")
    cells = _cells(runs_csv)
    assert list(from_parquet.columns) == list(from_csv.columns) == list(cells)
    assert len(from_parquet) == len(from_csv) == 4
    # The dtypes pandas infers from the CSV, declared in the Parquet file; except that a float
    # column whose cells are all whole numbers (body_mass 50.0 and -5.0 are written 50 and -5)
    # reads from the CSV as int64, while the Parquet file keeps the sweep's float type.
    whole = {c for c in from_csv.columns if from_csv[c].dtype == "int64" and from_parquet[c].dtype == "float64"}
    assert whole == {"vehicle.robot.body_mass"}
    assert {c: t for c, t in from_parquet.dtypes.items() if c not in whole} == {
        c: t for c, t in from_csv.dtypes.items() if c not in whole
    }
    kinds = {"run": "int64", "output.max_samples": "int64", "stop.jackknife_angle": "float64"}
    kinds |= {"output.replay": "bool", "jackknifed": "bool", "max_abs_hitch_angle": "float64"}
    assert {c: str(from_parquet[c].dtype) for c in kinds} == kinds
    assert pandas.api.types.is_string_dtype(from_parquet["integrator.method"])
    for column in from_csv.columns:
        if pandas.api.types.is_float_dtype(from_parquet[column]):
            np.testing.assert_array_equal(from_parquet[column].to_numpy(), _exact(cells[column]), err_msg=column)
        else:
            pandas.testing.assert_series_equal(from_parquet[column], from_csv[column])
    assert from_parquet["error"].notna().sum() == 2  # body_mass = -5 is refused
    assert list(from_parquet["jackknifed"]) == [False, False, True, False]
    metadata = pyarrow_parquet.read_metadata(tmp_path / "out" / "runs.parquet").metadata
    assert b"ttmr.version" in metadata


def test_trajectory_parquet_equals_trajectory_csv(cli: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = subprocess.run(
        [cli, "run", SCENARIOS / "paper-sharp-turns.toml", "--out", out, "--parquet", "--set", "stop.t_end=10"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    cells = _cells(out / "trajectory.csv")
    from_parquet = pandas.read_parquet(out / "trajectory.parquet")
    assert list(from_parquet.columns) == list(cells)
    assert len(from_parquet) == 501
    # Every column is float64. (pandas reads a CSV column whose cells are all whole numbers, such
    # as y_q of a straight start, as int64; the Parquet file keeps the record's type.)
    assert (from_parquet.dtypes == "float64").all()
    for column, text in cells.items():
        np.testing.assert_array_equal(from_parquet[column].to_numpy(), _exact(text), err_msg=column)
    # A run without the flag removes the older table instead of leaving it beside a new CSV.
    done = subprocess.run(
        [cli, "run", SCENARIOS / "paper-sharp-turns.toml", "--out", out, "--set", "stop.t_end=1"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert not (out / "trajectory.parquet").exists()
