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
