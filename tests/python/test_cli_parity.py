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

from support import JACKKNIFE_SWEEP, SCENARIOS, cli_binary, short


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


def test_sweep_table_is_the_cli_runs_csv_with_its_jackknifed_column(cli: Path, tmp_path: Path) -> None:
    pandas = pytest.importorskip("pandas")
    study = tmp_path / "study.toml"
    study.write_text(JACKKNIFE_SWEEP)
    done = subprocess.run(
        [cli, "sweep", study, "--out", tmp_path / "out"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    runs_csv = tmp_path / "out" / "runs.csv"
    table = ttmr.sweep(ttmr.Sweep.from_file(study))
    # pandas reads the CLI's column as the bool column the Python table has.
    assert pandas.read_csv(runs_csv)["jackknifed"].dtype == table["jackknifed"].dtype == np.bool_
    # Cell for cell (numbers exactly: both are Rust's shortest round-trip form).
    with runs_csv.open(newline="") as f:
        header, *body = list(csv.reader(f))
    assert list(table.columns) == header
    assert header[-2:] == ["error", "jackknifed"]
    for i, column in enumerate(header):
        cells = [row[i] for row in body]
        if column == "error":
            assert list(table[column]) == cells
        elif column == "jackknifed":
            assert all(cell in ("true", "false") for cell in cells), cells
            assert list(table[column]) == [cell == "true" for cell in cells]
        else:
            written = np.array([float(cell) if cell else math.nan for cell in cells])
            np.testing.assert_array_equal(np.asarray(table[column], dtype=float), written, err_msg=column)
    assert list(table["jackknifed"]) == [False, False, True, False]


def _sparse(path: Path, size: int) -> Path:
    with path.open("wb") as f:
        f.truncate(size)
    return path


@pytest.mark.parametrize(
    "case", ["big", "dev-zero", "big-csv", "endless-csv", "endless-base", "big-base", "utf8"]
)
def test_bounded_reads_raise_the_cli_message(cli: Path, tmp_path: Path, case: str) -> None:
    """A file over its size limit (or not UTF-8) gives the CLI's message, word for word."""
    _sparse(tmp_path / "big.toml", (16 << 20) + 1)
    _sparse(tmp_path / "big.csv", (64 << 20) + 1)
    (tmp_path / "big-csv.toml").write_text('[reference]\ntype = "csv"\nfile = "big.csv"\n')
    (tmp_path / "endless-csv.toml").write_text('[reference]\ntype = "csv"\nfile = "/dev/zero"\n')
    (tmp_path / "endless-base.toml").write_text('base = "/dev/zero"\n')
    (tmp_path / "big-base.toml").write_text('base = "big.toml"\n')
    (tmp_path / "utf8.toml").write_bytes(b'a = 1\nb = "\xc3\xa9\xff"\n')
    path = {"dev-zero": Path("/dev/zero")}.get(case, tmp_path / f"{case}.toml")
    command, read = {
        "endless-base": ("sweep", ttmr.Sweep.from_file),
        "big-base": ("sweep", ttmr.Sweep.from_file),
    }.get(case, ("check", ttmr.Scenario.from_file))
    done = subprocess.run([cli, command, path], capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    cli_message = done.stderr.splitlines()[0].removeprefix("error: ")
    with pytest.raises(ttmr.ScenarioError) as caught:
        read(path)
    assert str(caught.value) == cli_message
