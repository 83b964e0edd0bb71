"""ttmr.mppi.Planner: the planner of a ``type = "mppi"`` scenario driven from Python. A loop of
Planner.plan and Stepper.step is the scenario's run; bad uses raise."""

from __future__ import annotations

import numpy as np
import pytest

import ttmr
from ttmr.mppi import Planner

# A straight 0.4 m/s line with a block beside it (crates/ttmr-core/tests/mppi.rs), ticks of
# 2⁻⁹ s (so that tick times and lengths are exact, as in a Stepper's sum of steps), 128 samples
# over 2 s at 50 ticks: small enough for a Python loop.
BLOCK_SCENARIO = """
[vehicle]
preset = "paper-fixed-casters"
[model]
dynamics = "exact"
[integrator]
dt = 0.001953125
[control]
type = "mppi"
inner = "ideal"
samples = 128
horizon = 2.0
step = 0.09765625
obstacles = [[[3.0, 0.25], [3.4, 0.25], [3.4, 0.65], [3.0, 0.65]]]
[reference]
type = "line"
start = [0.0, 0.0]
speed = 0.4
accel = 0.4
[stop]
t_end = 3.0
[output]
rate_hz = 51.2
"""


def test_a_python_loop_of_plan_and_step_is_the_scenarios_run():
    scenario = ttmr.Scenario.from_toml(BLOCK_SCENARIO)
    result = ttmr.run(scenario)
    planner, plant = Planner(scenario), ttmr.Stepper(scenario)
    assert planner.state_names == plant.state_names
    ticks = round(planner.step / plant.dt)
    assert ticks == 50
    dt = plant.dt
    for i in range(round(3.0 / dt)):  # 3 s
        if i % ticks == 0:
            command = planner.plan(i * dt, plant.state)
        plant.step(velocity=command)
    names = plant.state_names
    state = plant.state
    # Not bit for bit: a Stepper and a run already differ in the last bit under a plain
    # velocity schedule (the same 3 s at these ticks: 2.8e-17 m in x_n), and the planner's
    # weights carry such a difference on. 1e-12 is four orders above what is seen (3e-16).
    for column in ("x_n", "y_n", "theta_n", "theta_q", "v_q", "omega_q"):
        assert abs(result[column][-1] - state[names.index(column)]) < 1e-12, column
    # The vehicle moved along the line: the check is not of a vehicle at rest.
    assert result["x_n"][-1] > 0.5


def test_the_plan_and_the_samples_have_their_shapes_and_repeat_exactly():
    scenario = ttmr.Scenario.from_toml(BLOCK_SCENARIO)
    state = ttmr.Stepper(scenario).state
    a, b = Planner(scenario), Planner(scenario)
    first = [a.plan(0.1 * k, state) for k in range(3)]
    second = [b.plan(0.1 * k, state) for k in range(3)]
    assert all(np.array_equal(x, y) for x, y in zip(first, second))
    assert a.nominal.shape == (21, 2)  # ⌈2 s / 0.09765625 s⌉
    assert a.costs.shape == (128,) and a.samples == 128
    assert np.ptp(a.costs) > 0  # the samples differ
    [block] = a.obstacles
    np.testing.assert_array_equal(block, [[3.0, 0.25], [3.4, 0.25], [3.4, 0.65], [3.0, 0.65]])


def test_a_scenario_of_another_controller_is_refused():
    kanayama = BLOCK_SCENARIO[: BLOCK_SCENARIO.index("[control]")] + BLOCK_SCENARIO[
        BLOCK_SCENARIO.index("[reference]") :
    ]
    with pytest.raises(ValueError, match='type = "mppi"'):
        Planner(ttmr.Scenario.from_toml(kanayama))


def test_a_state_of_the_wrong_length_or_time_is_an_error():
    planner = Planner(ttmr.Scenario.from_toml(BLOCK_SCENARIO))
    with pytest.raises(ValueError, match="state has 2 components, expected 8"):
        planner.plan(0.0, [0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        planner.plan(float("nan"), ttmr.Stepper(ttmr.Scenario.from_toml(BLOCK_SCENARIO)).state)
