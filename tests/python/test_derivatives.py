"""Exact derivatives from Python (docs/derivatives.md): Model.jacobians and parameter_jacobian
against finite differences, stacked evaluation against row-by-row, ttmr.Stepper's steps,
rollouts and step Jacobians, and ttmr.sensitivity against finite differences of whole runs."""

from __future__ import annotations

import numpy as np
import pytest

import ttmr

TORQUE_RUN = """
name = "torque-run"
[vehicle]
preset = "paper-fixed-casters"
[model]
dynamics = "exact"
[integrator]
method = "rk4"
dt = 0.001
[control]
type = "torque-schedule"
segments = [{ until = 1.5, tau = [2.0, 2.0] }, { until = 3.0, tau = [1.6, 2.4] }]
[stop]
t_end = 3.0
[output]
rate_hz = 20.0
"""


def moving_state(model: ttmr.Model, seed: int = 0) -> np.ndarray:
    """The initial state with speeds, a hitch angle and turned casters."""
    rng = np.random.default_rng(seed)
    y = model.initial_state.copy()
    names = model.state_names
    y[names.index("v_q")] = 0.7
    y[names.index("omega_q")] = -0.4
    y[names.index("theta_n")] += 0.3
    for i, name in enumerate(names):
        if name.startswith("psi"):
            y[i] += rng.uniform(-1.0, 1.0)
    return y


def central(f, x: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """Central differences of f at x, columns per component of x."""
    columns = []
    for j in range(len(x)):
        h = step * max(1.0, abs(x[j]))
        plus, minus = x.copy(), x.copy()
        plus[j] += h
        minus[j] -= h
        columns.append((f(plus) - f(minus)) / (2 * h))
    return np.stack(columns, axis=-1)


@pytest.fixture(params=ttmr.PRESETS)
def model(request) -> ttmr.Model:
    return ttmr.Model(ttmr.Scenario.preset(request.param))


def test_jacobians_match_finite_differences(model):
    y, tau = moving_state(model), np.array([3.0, -1.0])
    a, b = model.jacobians(y, tau)
    n = len(y)
    assert a.shape == (n, n) and b.shape == (n, 2) and a.dtype == np.float64
    fd_a = central(lambda s: model.state_derivative(s, tau), y)
    fd_b = central(lambda u: model.state_derivative(y, u), tau)
    scale = max(1.0, np.abs(a).max())
    assert np.abs(a - fd_a).max() / scale < 1e-6
    assert np.abs(b - fd_b).max() / max(1.0, np.abs(b).max()) < 1e-6
    # A wrong matrix would not pass: the torques do act.
    assert np.abs(b).max() > 0.01


def test_stacked_inputs_equal_row_by_row(model):
    rng = np.random.default_rng(1)
    states = np.stack([moving_state(model, seed) for seed in range(5)])
    taus = rng.uniform(-5, 5, size=(5, 2))
    f = model.state_derivative(states, taus)
    a, b = model.jacobians(states, taus)
    n = states.shape[1]
    assert f.shape == (5, n) and a.shape == (5, n, n) and b.shape == (5, n, 2)
    for k in range(5):
        np.testing.assert_array_equal(f[k], model.state_derivative(states[k], taus[k]))
        ak, bk = model.jacobians(states[k], taus[k])
        np.testing.assert_array_equal(a[k], ak)
        np.testing.assert_array_equal(b[k], bk)
    # One torque row broadcasts over the states, and nested lists work like arrays.
    one = model.jacobians(states.tolist(), [1.0, 2.0])[0]
    np.testing.assert_array_equal(one[3], model.jacobians(states[3], [1.0, 2.0])[0])
    with pytest.raises(ValueError, match="5 rows and tau 3"):
        model.jacobians(states, taus[:3])
    with pytest.raises(ValueError, match="expected 2"):
        model.state_derivative(states, np.zeros((5, 3)))
    with pytest.raises(ValueError):
        model.jacobians(states[:, :-1], taus)


def test_parameter_jacobian_matches_finite_differences_of_perturbed_scenarios():
    scenario = ttmr.Scenario.preset("paper-four-casters")
    model = ttmr.Model(scenario)
    y, tau = moving_state(model), np.array([2.0, 3.0])
    keys = [
        "vehicle.trailer.body_mass",
        "vehicle.trailer.caster.trail",
        "vehicle.trailer.hitch_to_axle",
        "vehicle.robot.hitch_offset",
        "vehicle.robot.wheel_radius",
    ]
    assert set(keys) <= set(model.parameter_keys)
    jacobian = model.parameter_jacobian(y, tau, keys)
    assert jacobian.shape == (len(y), len(keys))
    values = {
        "vehicle.trailer.body_mass": 150.0,
        "vehicle.trailer.caster.trail": 0.04,
        "vehicle.trailer.hitch_to_axle": 0.75,
        "vehicle.robot.hitch_offset": 0.5,
        "vehicle.robot.wheel_radius": 0.1,
    }
    for j, key in enumerate(keys):
        h = 1e-6 * values[key]

        def f(v: float, key: str = key) -> np.ndarray:
            return ttmr.Model(scenario.with_values({key: v})).state_derivative(y, tau)

        fd = (f(values[key] + h) - f(values[key] - h)) / (2 * h)
        column = jacobian[:, j]
        assert np.abs(column).max() > 0, key
        assert np.abs(column - fd).max() / max(1.0, np.abs(column).max()) < 1e-6, key
    with pytest.raises(ttmr.ScenarioError, match="vehicle.trailer.caster.trail"):
        model.parameter_jacobian(y, tau, ["vehicle.trailer.caster.trial"])


def test_linearize_takes_a_scenario_or_a_model():
    scenario = ttmr.Scenario.preset("paper-fixed-casters")
    model = ttmr.Model(scenario)
    y = moving_state(model)
    for a, b in (ttmr.linearize(scenario, y, [1.0, 1.0]), ttmr.linearize(model, y, [1.0, 1.0])):
        np.testing.assert_array_equal(a, model.jacobians(y, [1.0, 1.0])[0])
        np.testing.assert_array_equal(b, model.jacobians(y, [1.0, 1.0])[1])


def test_stepper_steps_rollouts_and_step_jacobians():
    scenario = ttmr.Scenario.from_toml(TORQUE_RUN)
    stepper = ttmr.Stepper(scenario)
    start = stepper.state
    np.testing.assert_array_equal(start, ttmr.Model(scenario).initial_state)
    commands = [{"until": 0.005, "tau": [2.0, 2.5]}]
    t, states = stepper.rollout(commands, 0.005)
    assert t.shape == (6,) and states.shape == (6, len(start))
    for k in range(5):
        stepper.step(torque=[2.0, 2.5])
        np.testing.assert_array_equal(stepper.state, states[k + 1])
    assert stepper.time == pytest.approx(0.005)
    stepper.set_state(start)
    np.testing.assert_array_equal(stepper.state, start)
    # Step Jacobians, torque and velocity input, against finite differences of step().
    y = start.copy()
    y[stepper.state_names.index("v_q")] = 0.5
    stepper.set_state(y)
    for kind, u in (("torque", np.array([2.0, 2.5])), ("velocity", np.array([0.501, 0.01]))):
        nxt, a, b = stepper.step_jacobians(**{kind: u})

        def step_from(state: np.ndarray, u: np.ndarray = u, kind: str = kind) -> np.ndarray:
            s = ttmr.Stepper(scenario)
            s.set_state(state)
            s.step(**{kind: u})
            return s.state

        np.testing.assert_array_equal(nxt, step_from(y))
        fd_a = central(step_from, y)
        fd_b = central(lambda v, kind=kind: step_from(y, v, kind), u)
        assert np.abs(a - fd_a).max() / max(1.0, np.abs(a).max()) < 1e-6, kind
        assert np.abs(b - fd_b).max() / max(1.0, np.abs(b).max()) < 1e-6, kind
        assert np.abs(b).max() > 0, kind
    np.testing.assert_array_equal(stepper.state, y)  # step_jacobians leaves it alone
    with pytest.raises(TypeError, match="exactly one"):
        stepper.step(torque=[1.0, 1.0], velocity=[0.5, 0.0])
    with pytest.raises(ValueError, match="unknown key"):
        stepper.rollout([{"until": 1.0, "tau": [1.0, 1.0], "x": 1}], 1.0)
    with pytest.raises(ValueError, match="needs exactly one"):
        stepper.rollout([{"until": 1.0, "tau": [1.0, 1.0], "v": [1.0, 0.0]}], 1.0)


def test_large_rollouts_convert_their_inputs_on_several_threads_in_order():
    # From 2**15 input pairs a thread each, the conversion of the array is split: 3 threads for
    # 300 x 330 pairs. Each candidate's torques differ, so a chunk out of place would show.
    stepper = ttmr.Stepper(ttmr.Scenario.from_toml(TORQUE_RUN))
    rng = np.random.default_rng(3)
    torques = 2.0 + 0.5 * rng.standard_normal((300, 330, 2))
    _, split = stepper.rollouts(torque=torques, threads=3)
    _, one = stepper.rollouts(torque=torques, threads=1)  # one thread converts them all
    np.testing.assert_array_equal(split, one)
    for b in (0, 99, 100, 199, 200, 299):  # candidates at the chunks' edges, stepped alone
        _, alone = stepper.rollouts(torque=torques[b:b + 1], threads=1)
        np.testing.assert_array_equal(split[b], alone[0], err_msg=f"candidate {b}")


def test_stepper_rollouts_equal_stepping_every_candidate():
    scenario = ttmr.Scenario.from_toml(TORQUE_RUN)
    stepper = ttmr.Stepper(scenario)
    start = stepper.state
    k = np.arange(40)
    torques = np.stack([np.stack([2.0 + 0.5 * np.sin(0.2 * k + b), 2.5 + 0 * k], axis=1)
                        for b in range(5)])
    torques[3, 10:] = [1e300, -1e300]  # blows up: NaN from its failure on, the rest go on
    t, states = stepper.rollouts(torque=torques, threads=1)
    assert t.shape == (41,) and states.shape == (5, 41, len(start))
    np.testing.assert_array_equal(t, np.arange(41) * stepper.dt)
    for b in range(5):
        s = ttmr.Stepper(scenario)
        np.testing.assert_array_equal(states[b, 0], start)
        for j in range(40):
            try:
                s.step(torque=torques[b, j])
            except ttmr.SimulationError:
                assert b == 3 and j >= 10
                assert np.isnan(states[b, j + 1:]).all()
                break
            np.testing.assert_array_equal(states[b, j + 1], s.state, err_msg=f"{b} {j}")
        else:
            assert b != 3
    np.testing.assert_array_equal(stepper.state, start)  # the stepper is not changed
    _, again = stepper.rollouts(torque=torques, threads=2)
    np.testing.assert_array_equal(again, states)
    # Velocity commands from another state, as a list.
    y = start.copy()
    y[stepper.state_names.index("v_q")] = 0.3
    commands = [[[0.4, 0.1]] * 3, [[0.2, -0.3]] * 3]
    _, moved = stepper.rollouts(velocity=commands, state=y)
    s = ttmr.Stepper(scenario)
    s.set_state(y)
    for j in range(3):
        s.step(velocity=[0.2, -0.3])
    np.testing.assert_array_equal(moved[1, -1], s.state)
    with pytest.raises(TypeError, match="exactly one"):
        stepper.rollouts(torque=torques, velocity=torques)
    with pytest.raises(TypeError, match="exactly one"):
        stepper.rollouts()
    with pytest.raises(ValueError, match=r"shape \(candidates, steps, 2\)"):
        stepper.rollouts(torque=torques[0])
    with pytest.raises(ValueError, match=r"shape \(candidates, steps, 2\)"):
        stepper.rollouts(torque=np.zeros((2, 0, 2)))
    with pytest.raises(TypeError, match="float array"):
        stepper.rollouts(torque=[["a", "b"]])
    bad = torques.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match=r"inputs\[42\].*finite \(candidate 1, step 2\)"):
        stepper.rollouts(torque=bad)
    with pytest.raises(ValueError, match="threads must be at least 1"):
        stepper.rollouts(torque=torques, threads=0)
    with pytest.raises(ValueError, match="state"):
        stepper.rollouts(torque=torques, state=start[:3])


def test_sensitivity_matches_finite_differences_of_whole_runs():
    scenario = ttmr.Scenario.from_toml(TORQUE_RUN)
    keys = ["vehicle.trailer.body_mass", "vehicle.trailer.caster.trail", "initial.theta_q"]
    sens = ttmr.sensitivity(scenario, keys)
    result = ttmr.run(scenario)
    names = sens.state_names
    np.testing.assert_allclose(sens.t, result["t"], rtol=0, atol=1e-12)
    assert sens.values.shape == (len(result["t"]), len(names), len(keys))
    for i, name in enumerate(names):
        np.testing.assert_allclose(sens.states[:, i], result[name], rtol=1e-9, atol=1e-12)
    for key, value in (("vehicle.trailer.body_mass", 150.0), ("vehicle.trailer.caster.trail", 0.04)):
        h = 1e-5 * value
        plus = ttmr.run(scenario.with_values({key: value + h}))
        minus = ttmr.run(scenario.with_values({key: value - h}))
        fd = np.stack([(plus[n] - minus[n]) / (2 * h) for n in names], axis=1)
        exact = sens.of(key)
        assert np.abs(exact).max() > 0, key
        assert np.abs(exact - fd).max() / np.abs(exact).max() < 1e-5, key
    # The initial-state column starts as a unit vector.
    np.testing.assert_array_equal(sens["theta_q"][0], [0.0, 0.0, 1.0])


def test_sensitivity_needs_rk4():
    scenario = ttmr.Scenario.from_toml(TORQUE_RUN.replace('method = "rk4"', 'method = "dopri5"'))
    with pytest.raises(ttmr.ScenarioError, match='integrator.method = "rk4"'):
        ttmr.sensitivity(scenario, ["vehicle.trailer.body_mass"])
    with pytest.raises(ttmr.ScenarioError, match="names no state component"):
        ttmr.sensitivity(ttmr.Scenario.from_toml(TORQUE_RUN), ["initial.nope"])
