"""The wheel gives the CLI's numbers: every CSV column to 1e-12, and the same summary."""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import ttmr

from support import SCENARIOS, cli_binary, short


@pytest.fixture(scope="module")
def cli() -> Path:
    binary = cli_binary()
    if binary is None or not binary.is_file():
        pytest.skip(
            "the ttmr CLI is not built: run `cargo build --release -p ttmr-cli` or set TTMR_BIN"
        )
    usage = subprocess.run([binary, "--help"], capture_output=True, text=True)
    if " run " not in usage.stdout:
        pytest.skip(f"{binary} has no `run` command yet")
    return binary


def read_csv(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """trajectory.csv: floats in shortest round-trip form, NaN as an empty cell."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    columns = {
        name: np.array([float(row[i]) if row[i] else math.nan for row in body])
        for i, name in enumerate(header)
    }
    return header, columns


def run_cli(cli: Path, scenario_file: Path, out: Path) -> tuple[list[str], dict, dict]:
    done = subprocess.run(
        [cli, "run", scenario_file, "--out", out], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    header, columns = read_csv(out / "trajectory.csv")
    summary = json.loads((out / "summary.json").read_text())
    return header, columns, summary


def assert_same_run(result: ttmr.Result, header, columns, summary) -> None:
    assert result.columns == header
    assert len(result) == len(columns["t"])
    for name in header:
        np.testing.assert_allclose(
            result[name], columns[name], rtol=1e-12, atol=1e-12, equal_nan=True, err_msg=name
        )
    ours = result.summary
    assert ours.keys() == summary.keys()
    for key in ours:
        if key != "wall_time_s":
            assert _close(ours[key], summary[key]), (key, ours[key], summary[key])


def _close(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    return a == b


def test_paper_circle_matches_the_cli_csv(cli: Path, paper_circle_text: str, tmp_path: Path):
    scenario_file = tmp_path / "paper-circle.toml"
    scenario_file.write_text(paper_circle_text)
    result = ttmr.run(ttmr.Scenario.from_file(scenario_file))
    assert_same_run(result, *run_cli(cli, scenario_file, tmp_path / "out"))


@pytest.mark.parametrize(
    "path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem
)
def test_every_bundled_scenario_matches_the_cli(cli: Path, path: Path, tmp_path: Path):
    # Written through to_toml, so this also checks that the text round-trips for the CLI.
    scenario_file = tmp_path / path.name
    scenario_file.write_text(short(ttmr.Scenario.from_file(path)).to_toml())
    result = ttmr.run(ttmr.Scenario.from_file(scenario_file))
    assert_same_run(result, *run_cli(cli, scenario_file, tmp_path / "out"))


def test_missing_file_message_is_the_clis(cli: Path, tmp_path: Path):
    missing = tmp_path / "absent.toml"
    done = subprocess.run([cli, "run", missing], capture_output=True, text=True)
    with pytest.raises(ttmr.ScenarioError) as caught:
        ttmr.Scenario.from_file(missing)
    assert str(caught.value) in done.stderr


def test_scenario_error_message_is_the_clis(cli: Path, paper_circle_text: str, tmp_path: Path):
    bad = tmp_path / "bad.toml"
    bad.write_text(paper_circle_text.replace("radius = 23.5", "radius = -1.0"))
    done = subprocess.run([cli, "run", bad], capture_output=True, text=True)
    assert done.returncode == 2
    with pytest.raises(ttmr.ScenarioError) as caught:
        ttmr.Scenario.from_file(bad)
    assert f"error: {caught.value}" in done.stderr


JACKKNIFE_SWEEP = """
seed = 3
[scenario.vehicle]
preset = "paper-fixed-casters"
[scenario.reference]
type = "circle"
radius = 5.0
speed = 0.5
[scenario.stop]
t_end = 0.5
[[vary]]
key = "stop.jackknife_angle"
values = [1.5, 0.01]
[[vary]]
key = "vehicle.robot.body_mass"
values = [50.0, -5.0]
"""


def test_sweep_table_is_the_cli_runs_csv_with_its_jackknifed_column(cli: Path, tmp_path: Path) -> None:
    pandas = pytest.importorskip("pandas")
    study = tmp_path / "study.toml"
    study.write_text(JACKKNIFE_SWEEP)
    done = subprocess.run(
        [cli, "sweep", study, "--out", tmp_path / "out"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    written = pandas.read_csv(tmp_path / "out" / "runs.csv", float_precision="round_trip")
    written["error"] = written["error"].fillna("")
    table = ttmr.sweep(ttmr.Sweep.from_file(study))
    assert list(table.columns) == list(written.columns)
    assert list(table.columns)[-1] == "jackknifed"
    assert written["jackknifed"].dtype == table["jackknifed"].dtype == np.bool_
    for column in table.columns:
        if table[column].dtype == object:
            assert list(table[column]) == list(written[column]), column
        else:
            np.testing.assert_array_equal(table[column], written[column], err_msg=column)
    assert list(table["jackknifed"]) == [False, False, True, False]
