"""ttmr.plot draws the CLI's four figures from a Result."""

from __future__ import annotations

import pytest

import ttmr

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from ttmr import plot  # noqa: E402


@pytest.fixture(scope="module")
def result(paper_circle) -> ttmr.Result:
    return ttmr.run(paper_circle)


def test_figures_are_the_clis_four(result, tmp_path):
    figures = plot.figures(result)
    assert list(figures) == ["path", "hitch_angle", "swivel_disturbance", "torques"]
    for name, figure in figures.items():
        target = tmp_path / f"{name}.png"
        figure.savefig(target)
        assert target.stat().st_size > 1000
        plt.close(figure)


def test_path_draws_reference_and_outlines(result):
    figure = plot.path(result)
    ax = figure.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels[:3] == ["robot q", "trailer n", "reference"]
    assert ax.get_lines()[2].get_linestyle() == "--"
    assert len(ax.patches) >= 2 * 2  # robot and trailer outlines at t = 0 and the end at least
    plt.close(figure)


def test_path_fills_the_planners_obstacles(result):
    assert result.obstacles == []  # no planner, no map
    block = [[1.0, 0.3], [1.4, 0.3], [1.4, 0.7], [1.0, 0.7]]
    mppi = ttmr.run(
        ttmr.Scenario.from_toml(
            f"""
            [vehicle]
            preset = "paper-fixed-casters"
            [control]
            type = "mppi"
            inner = "ideal"
            samples = 16
            horizon = 0.5
            step = 0.1
            obstacles = [{block}]
            [reference]
            type = "line"
            start = [0.0, 0.0]
            speed = 0.4
            [stop]
            t_end = 0.5
            """
        )
    )
    [polygon] = mppi.obstacles
    assert polygon.tolist() == block
    figure = plot.path(mppi)
    ax = figure.axes[0]
    filled = [p for p in ax.patches if p.get_label() == "obstacles"]
    assert len(filled) == 1
    assert filled[0].get_xy()[:4].tolist() == block
    assert "obstacles" in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(figure)


def test_plots_draw_into_given_axes(result):
    figure, axes = plt.subplots(2, 2)
    assert plot.hitch_angle(result, ax=axes[0, 0]) is figure
    assert plot.torques(result, ax=axes[0, 1]) is figure
    assert plot.swivel_disturbance(result, ax=axes[1, 0]) is figure
    assert plot.path(result, ax=axes[1, 1]) is figure
    assert plot.swivel_disturbance(result, ax=[axes[0, 0], axes[1, 1]]) is figure
    plt.close(figure)


def test_kinematic_run_has_a_torque_note():
    scenario = ttmr.Scenario.from_toml(
        """
        [model]
        dynamics = "kinematic"
        [control]
        type = "velocity-schedule"
        segments = [{ until = 1.0, v = [0.5, 0.1] }]
        """
    )
    figure = plot.torques(ttmr.run(scenario))
    assert "kinematic" in figure.axes[0].texts[0].get_text()
    plt.close(figure)


def test_replay_writes_the_clis_page(tmp_path):
    """ttmr.plot.replay gives byte for byte the replay.html `ttmr run` writes for the same run."""
    import subprocess

    from support import SCENARIOS, cli_binary

    binary = cli_binary()
    if binary is None:
        pytest.skip("the ttmr CLI is not built: set TTMR_BIN or build target/release/ttmr")
    path = SCENARIOS / "open-loop-torque.toml"
    subprocess.run(
        [str(binary), "run", str(path), "--out", str(tmp_path / "cli")], check=True, capture_output=True
    )
    written = plot.replay(ttmr.run(ttmr.Scenario.from_file(path)), tmp_path / "python.html")
    assert written == tmp_path / "python.html"
    assert written.read_bytes() == (tmp_path / "cli" / "replay.html").read_bytes()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_animate_makes_a_gif_of_the_expected_frames(result, tmp_path):
    from PIL import Image

    target = tmp_path / "run.gif"
    animation = plot.animate(result, target, fps=4, speed=2.0, dpi=40)
    # 5 s at 2 s of run per second and 4 frames per second: frames at t = 0, 0.5, …, 5.
    with Image.open(target) as gif:
        assert gif.n_frames == 11
        gif.seek(0)
        first = gif.convert("RGB").tobytes()
        gif.seek(10)
        last = gif.convert("RGB").tobytes()
    assert first != last
    assert animation._fig.axes[0].get_title().endswith("t = 5.00 s")
    plt.close(animation._fig)
    with pytest.raises(ValueError, match="fps"):
        plot.animate(result, fps=0)
    with pytest.raises(ValueError, match="fps"):
        plot.animate(result, fps=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="speed"):
        plot.animate(result, speed=float("nan"))
