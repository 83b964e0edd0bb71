"""ttmr.fit: parameter identification from logs made by ttmr itself (a "truth" vehicle run with
noise added), from DataFrames, dicts and the CLI's trajectory.csv; errors located; the report
and the residual plot (crates/ttmr-core/tests/fit.rs is the same setup in Rust)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import ttmr

from support import cli_binary

TRUTH = """
[vehicle]
preset = "paper-fixed-casters"
[vehicle.trailer]
body_mass = 120.0
body_inertia = 15.0
[vehicle.trailer.caster]
trail = 0.05
rolling_resistance = 20.0
[vehicle.robot]
hitch_offset = 0.45
[model]
dynamics = "exact"
[integrator]
method = "rk4"
dt = 0.01
[control]
type = "kanayama"
inner = "computed-torque"
bandwidth = 10.0
[reference]
type = "waypoints"
speed = 0.6
accel = 0.4
points = [[0.0, 0.0], [6.0, 0.0], [9.0, 4.0], [5.0, 7.0], [5.0, 12.0], [-2.0, 10.0], [-4.0, 4.0], [1.0, 3.0]]
corner_radius = 0.6
[output]
rate_hz = 100.0
[stop]
t_end = 20.0
"""

TRUE_VALUES = {
    "vehicle.trailer.body_mass": 120.0,
    "vehicle.trailer.body_inertia": 15.0,
    "vehicle.trailer.caster.trail": 0.05,
    "vehicle.trailer.caster.rolling_resistance": 20.0,
    "vehicle.robot.hitch_offset": 0.45,
}
FACTORS = {
    "vehicle.trailer.body_mass": 1.3,
    "vehicle.trailer.body_inertia": 0.7,
    "vehicle.trailer.caster.trail": 1.3,
    "vehicle.trailer.caster.rolling_resistance": 0.7,
    "vehicle.robot.hitch_offset": 1.3,
}
KEYS = list(TRUE_VALUES)
BOUNDS = {key: (0.0, None) for key in KEYS}
DEGREE = math.radians(0.5)
NOISE = {"x_q": 0.01, "y_q": 0.01, "theta_q": DEGREE, "hitch_angle": DEGREE}
COLUMNS = ["t", "x_q", "y_q", "theta_q", "hitch_angle", "tau_1", "tau_2"]


@pytest.fixture(scope="module")
def truth() -> ttmr.Scenario:
    return ttmr.Scenario.from_toml(TRUTH)


@pytest.fixture(scope="module")
def guess(truth: ttmr.Scenario) -> ttmr.Scenario:
    return truth.with_values({key: TRUE_VALUES[key] * FACTORS[key] for key in KEYS})


@pytest.fixture(scope="module")
def clean(truth: ttmr.Scenario) -> dict[str, np.ndarray]:
    """The truth's run: the logged columns, without noise."""
    result = ttmr.run(truth)
    return {name: np.array(result[name]) for name in COLUMNS}


def noisy(clean: dict[str, np.ndarray], seed: int) -> dict[str, np.ndarray]:
    """The log with Gaussian noise on the pose (1 cm, 0.5°) and the hitch angle (0.5°)."""
    rng = np.random.default_rng(seed)
    log = dict(clean)
    for name, sigma in NOISE.items():
        log[name] = clean[name] + rng.normal(0.0, sigma, size=clean[name].shape)
    return log


# Seeds whose fits converge in a few iterations (the fit's iterations depend on the noise drawn:
# body_mass and trail are strongly correlated on this path, so some draws crawl along the valley).
SEEDS = {"dataframe": 2, "dict": 3}


@pytest.fixture(scope="module")
def fits(guess: ttmr.Scenario, clean: dict[str, np.ndarray]) -> dict[str, ttmr.FitResult]:
    """Fits from the guess of a DataFrame log and of a dict log (different noise)."""
    pandas = pytest.importorskip("pandas")
    frame = pandas.DataFrame(noisy(clean, SEEDS["dataframe"]))
    return {
        "dataframe": ttmr.fit(guess, frame, KEYS, BOUNDS),
        "dict": ttmr.fit(guess, [noisy(clean, SEEDS["dict"])], KEYS, BOUNDS),
    }


@pytest.fixture(scope="module")
def fitted(fits: dict[str, ttmr.FitResult]) -> ttmr.FitResult:
    return fits["dataframe"]


@pytest.mark.parametrize("kind", sorted(SEEDS))
def test_recovers_the_truth_from_a_dataframe_and_a_dict(
    fits: dict[str, ttmr.FitResult], kind: str
) -> None:
    fitted = fits[kind]
    assert fitted.converged, fitted.warnings
    assert fitted.keys == KEYS
    for key, true in TRUE_VALUES.items():
        estimate, se = fitted.estimates[key], fitted.standard_errors[key]
        assert fitted.identifiable[key], fitted.warnings
        assert abs(estimate - true) <= 2.0 * se, (key, estimate, se)
        assert fitted.initial[key] == pytest.approx(true * FACTORS[key])
    assert abs(fitted.residual_scale - 1.0) < 0.05, fitted.residual_scale
    assert fitted.correlation.shape == (5, 5)
    np.testing.assert_allclose(np.diag(fitted.correlation), 1.0)
    assert fitted.cost < fitted.initial_cost
    assert [(r["log"], r["signal"]) for r in fitted.residuals] == [
        ("logs[0]", signal) for signal in NOISE
    ]
    for r in fitted.residuals:
        assert r["t"].shape == r["residuals"].shape
        assert r["noise"] == pytest.approx(NOISE[r["signal"]])
    # The fitted scenario carries the estimates and runs.
    model = ttmr.Model(fitted.scenario)
    assert model.trailer_count == 1
    d = fitted.scenario.to_dict()
    assert d["vehicle"]["trailer"]["body_mass"] == fitted.estimates["vehicle.trailer.body_mass"]
    assert d["vehicle"]["robot"]["hitch_offset"] == fitted.estimates["vehicle.robot.hitch_offset"]
    assert len(ttmr.run(fitted.scenario)) > 0


def run_cli(scenario: ttmr.Scenario, tmp_path: Path, *flags: str) -> Path:
    """`ttmr run` of `scenario` (skips without the CLI); returns its output folder."""
    cli = cli_binary()
    if cli is None or not cli.is_file():
        pytest.skip("the ttmr CLI is not built: set TTMR_BIN or build target/release/ttmr")
    scenario_file = tmp_path / "scenario.toml"
    scenario_file.write_text(scenario.to_toml())
    out = tmp_path / "out"
    done = subprocess.run(
        [cli, "run", scenario_file, "--out", out, *flags], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return out


def test_a_cli_trajectory_csv_is_a_log(
    truth: ttmr.Scenario, guess: ttmr.Scenario, tmp_path: Path
) -> None:
    out = run_cli(truth, tmp_path)
    guess_file = tmp_path / "guess.toml"
    guess_file.write_text(guess.to_toml())
    # The scenario as a path, the log as a path (every column of trajectory.csv), no noise.
    result = ttmr.fit(guess_file, out / "trajectory.csv", KEYS, BOUNDS)
    assert result.converged, result.warnings
    assert [r["log"] for r in result.residuals] == [str(out / "trajectory.csv")] * 4
    for key, true in TRUE_VALUES.items():
        assert result.estimates[key] == pytest.approx(true, rel=1e-3), key
    # The CLI with a fit file without [noise] takes the same default σ of the same signals, in
    # the same order (ttmr-core's DEFAULT_NOISE): the same fit, bit for bit.
    assert NOISE == ttmr._fit.DEFAULT_NOISE
    code, err, report = fit_cli(tmp_path, guess, out / "trajectory.csv", noise=False)
    assert code == 0, err
    assert [(r["signal"], r["noise"]) for r in report["signals"]] == list(NOISE.items())
    assert report["estimates"] == result.estimates
    assert report["iterations"] == result.iterations


def fit_cli(
    tmp_path: Path, guess: ttmr.Scenario, log: Path, noise: bool = True
) -> tuple[int, str, dict]:
    """`ttmr fit` of the five keys to `log` from `guess`: (exit code, stderr, fit.json); with
    `noise`, the fit file's `[noise]` table is NOISE, else it has none."""
    (tmp_path / "guess.toml").write_text(guess.to_toml())
    parameters = "".join(f'[[parameters]]\nkey = "{key}"\nlower = 0.0\n\n' for key in KEYS)
    fit_file = tmp_path / f"fit-{log.stem}{'' if noise else '-default-noise'}.toml"
    table = "".join(f"{name} = {sigma!r}\n" for name, sigma in NOISE.items())
    table = f"[noise]\n{table}" if noise else ""
    fit_file.write_text(f'base = "guess.toml"\nlogs = ["{log}"]\n\n{parameters}{table}')
    out = tmp_path / fit_file.stem
    done = subprocess.run(
        [cli_binary(), "fit", fit_file, "--out", out], capture_output=True, text=True
    )
    report = json.loads((out / "fit.json").read_text()) if done.returncode == 0 else {}
    return done.returncode, done.stderr, report


def test_a_parquet_log_is_read_by_path_from_python_and_the_cli(
    truth: ttmr.Scenario, guess: ttmr.Scenario, tmp_path: Path
) -> None:
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    out = run_cli(truth, tmp_path, "--parquet")
    log = pd.read_parquet(out / "trajectory.parquet")
    assert list(log.columns) == list(pd.read_csv(out / "trajectory.csv").columns)
    # The path and the DataFrame give the same fit, bit for bit, and it recovers the truth.
    by_path = ttmr.fit(guess, out / "trajectory.parquet", KEYS, BOUNDS)
    by_frame = ttmr.fit(guess, log, KEYS, BOUNDS)
    assert by_path.converged, by_path.warnings
    assert by_path.estimates == by_frame.estimates
    for key, true in TRUE_VALUES.items():
        assert by_path.estimates[key] == pytest.approx(true, rel=1e-3), key
    # The CLI reads ttmr's Parquet (uncompressed) and pandas' (Snappy, with an index column)
    # as it reads the CSV of the same run: the same estimates, bit for bit.
    import pyarrow.parquet as pq  # noqa: PLC0415

    pandas_file = tmp_path / "pandas-log.parquet"
    log.set_axis(np.arange(len(log)) * 3, axis=0).to_parquet(pandas_file)
    assert pq.read_metadata(pandas_file).row_group(0).column(0).compression == "SNAPPY"
    assert "__index_level_0__" in pq.read_schema(pandas_file).names  # a non-range index
    reports = {}
    for name in ("trajectory.csv", "trajectory.parquet"):
        code, err, reports[name] = fit_cli(tmp_path, guess, out / name)
        assert code == 0, err
    code, err, reports["pandas"] = fit_cli(tmp_path, guess, pandas_file)
    assert code == 0, err
    for name in ("trajectory.parquet", "pandas"):
        assert reports[name]["estimates"] == reports["trajectory.csv"]["estimates"], name
        assert reports[name]["standard_errors"] == reports["trajectory.csv"]["standard_errors"]
    assert reports["trajectory.csv"]["estimates"]["vehicle.trailer.body_mass"] == pytest.approx(
        120.0, rel=1e-3
    )
    # Python with its defaults (noise too) and the CLI with the fit file's: the same fit, to
    # rounding (the file's noise table is sorted by name, so the residuals' order differs).
    assert by_path.iterations == reports["trajectory.csv"]["iterations"]
    for key, value in reports["trajectory.csv"]["estimates"].items():
        assert by_path.estimates[key] == pytest.approx(value, rel=1e-12, abs=0.0), key


def test_the_keyword_defaults_are_the_fit_files() -> None:
    """`ttmr.fit`'s options default to the fit file's (ttmr-core's `FitSettings::default()`),
    so that the two front ends stop at the same point."""
    import inspect  # noqa: PLC0415

    from ttmr._core import _fit_defaults  # noqa: PLC0415

    defaults = _fit_defaults()
    signature = inspect.signature(ttmr.fit)
    assert set(defaults) == {"segment", "dt", "loss", "huber", "max_iterations", "tolerance"}
    for name, value in defaults.items():
        assert signature.parameters[name].default == value, name


def test_a_bad_parquet_log_is_an_error_that_says_why(
    guess: ttmr.Scenario, tmp_path: Path
) -> None:
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    if cli_binary() is None or not cli_binary().is_file():
        pytest.skip("the ttmr CLI is not built")
    not_parquet = tmp_path / "text.parquet"
    not_parquet.write_text("t,x_q\n0,1\n")
    code, err, _ = fit_cli(tmp_path, guess, not_parquet)
    assert code == 2, err
    assert "logs[0]" in err and "not a Parquet file" in err, err
    with pytest.raises(ttmr.ScenarioError, match="text.parquet: cannot be read"):
        ttmr.fit(guess, not_parquet, KEYS)
    words = tmp_path / "words.parquet"
    pd.DataFrame({"t": [0.0, 0.1], "x_q": ["a", "b"]}).to_parquet(words)
    code, err, _ = fit_cli(tmp_path, guess, words)
    assert code == 2, err
    assert "column x_q" in err and "is not a number" in err, err
    with pytest.raises(ttmr.ScenarioError, match="column x_q .* is not a column of numbers"):
        ttmr.fit(guess, words, KEYS)
    # The CLI reads uncompressed and Snappy columns, and names any other codec.
    zstd = tmp_path / "zstd.parquet"
    pd.DataFrame({"t": [0.0, 0.1], "x_q": [0.0, 0.0]}).to_parquet(zstd, compression="zstd")
    code, err, _ = fit_cli(tmp_path, guess, zstd)
    assert code == 2, err
    assert "compressed with ZSTD" in err and "Snappy" in err, err
    # Checked as any log: without t it says so.
    no_t = tmp_path / "no-t.parquet"
    pd.DataFrame({"x_q": [0.0, 0.1]}).to_parquet(no_t)
    code, err, _ = fit_cli(tmp_path, guess, no_t)
    assert code == 2 and "no t column" in err, err


@pytest.fixture(scope="module")
def short_log(clean: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {name: column[:200] for name, column in clean.items()}


def test_bad_input_is_located(
    guess: ttmr.Scenario, short_log: dict[str, np.ndarray], tmp_path: Path
) -> None:
    def fails(*args: object, **options: object) -> str:
        with pytest.raises(ttmr.ScenarioError) as raised:
            ttmr.fit(*args, **options)  # type: ignore[arg-type]
        return str(raised.value)

    without_t = {k: v for k, v in short_log.items() if k != "t"}
    assert fails(guess, without_t, KEYS).startswith("logs[0]: the log has no t column")
    unknown = dict(short_log, speed=short_log["t"])
    assert fails(guess, [short_log, unknown], KEYS).startswith("logs[1]: unknown column speed")
    backwards = dict(short_log, t=short_log["t"].copy())
    backwards["t"][5] = backwards["t"][4]
    assert fails(guess, backwards, KEYS).startswith("logs[0] row 5: t = ")
    # In a CSV file the row is the file's line.
    csv = tmp_path / "log.csv"
    csv.write_text("# a log\nt,x_q,tau_1,tau_2\n0,0,1,1\n0.1,0,1,1\n0.1,0,1,1\n")
    assert fails(guess, csv, KEYS).startswith(f"{csv}:5: t = 0.1 s does not come after")
    csv.write_text("t,x_q,tau_1,tau_2\n0,0,1,1\n0.1,abc,1,1\n")
    assert fails(guess, csv, KEYS).startswith(f'{csv}:3: column x_q: "abc" is not a number')
    message = fails(guess, short_log, ["vehicle.trailer.layout"])
    assert message.startswith("parameters[0].key"), message
    assert "vehicle.trailer.layout" in message
    message = fails(guess, short_log, KEYS, {"vehicle.trailer.body_mass": (200.0, None)})
    assert message.startswith("parameters[0].lower"), message
    assert "exclude the initial guess" in message
    message = fails(guess, short_log, KEYS, {"vehicle.trailer.mass": (0.0, None)})
    assert message.startswith("bounds: 'vehicle.trailer.mass' is not one of the keys"), message
    message = fails(guess, short_log, KEYS, loss="cauchy")
    assert message.startswith("loss"), message
    assert '"squares"' in message and '"huber"' in message
    message = fails(guess, short_log, KEYS, noise={"speed": 0.1})
    assert message.startswith("noise.speed"), message
    with pytest.raises(TypeError, match="logs is int"):
        ttmr.fit(guess, 42, KEYS)


def test_report_and_plot(fitted: ttmr.FitResult) -> None:
    text = fitted.report()
    for key in KEYS:
        assert key in text
    assert "converged" in text
    assert repr(fitted).startswith("FitResult(5 parameters, converged")
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    figure = fitted.plot()
    assert isinstance(figure, Figure)
    assert len(figure.axes) == len(fitted.residuals)
    for axes, r in zip(figure.axes, fitted.residuals):
        # The ±σ band: two dashed lines at ±noise, drawn over the residuals.
        data, *band = axes.get_lines()
        assert sorted(line.get_ydata()[0] for line in band) == [-r["noise"], r["noise"]]
        assert all(line.get_zorder() > data.get_zorder() for line in band)
    plt.close(figure)
    figure, ax = plt.subplots()
    assert fitted.plot(ax) is figure
    plt.close(figure)


@pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals")
def test_ctrl_c_stops_a_fit(guess: ttmr.Scenario, clean: dict[str, np.ndarray]) -> None:
    # These two logs together crawl along the body_mass–trail valley (not converged after 100
    # iterations, 7 s; docs/fit.md, Limits): SIGINT after 0.5 s must stop the fit within an
    # iteration.
    logs = [noisy(clean, 1), noisy(clean, 2)]
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            ttmr.fit(guess, logs, KEYS, BOUNDS, max_iterations=1000)
    finally:
        timer.cancel()
    assert time.monotonic() - start < 2.0


def test_a_fit_that_cannot_follow_the_log_says_so() -> None:
    # The bundled log, with two of its five mis-calibrated parameters free: the model with the
    # other three wrong cannot follow the log, no step is accepted, and the warning says why
    # (not "the cost was still falling").
    example = Path(__file__).resolve().parents[2] / "examples" / "fit"
    result = ttmr.fit(
        str(example / "guess.toml"),
        [str(example / "field-log.csv")],
        ["vehicle.trailer.body_mass", "vehicle.trailer.caster.trail"],
        bounds={"vehicle.trailer.body_mass": (0, None)},
    )
    assert not result.converged
    assert result.iterations < 100
    (warning,) = [w for w in result.warnings if "did not converge" in w]
    assert "no step lowers the cost" in warning
    assert "fit every parameter that may be wrong" in warning
    assert "still falling" not in warning
