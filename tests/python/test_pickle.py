"""Scenarios, results and models pickle (so multiprocessing, Dask and Ray can ship them)."""

from __future__ import annotations

import copy
import multiprocessing
import pickle

import numpy as np
import pytest

import ttmr


@pytest.mark.parametrize("protocol", range(2, pickle.HIGHEST_PROTOCOL + 1))
def test_scenario_round_trips(bundled, protocol):
    for scenario in bundled:
        back = pickle.loads(pickle.dumps(scenario, protocol=protocol))
        assert isinstance(back, ttmr.Scenario)
        assert back == scenario
        assert back.to_toml() == scenario.to_toml()


def test_result_round_trips_exactly(bundled):
    for scenario in bundled:
        result = ttmr.run(scenario)
        back = pickle.loads(pickle.dumps(result))
        assert back.columns == result.columns
        assert len(back) == len(result)
        for name in result.columns:
            np.testing.assert_array_equal(back[name], result[name])
        assert back.summary == result.summary
        assert back.scenario == result.scenario


def test_nan_columns_survive_a_pickle():
    scenario = ttmr.Scenario.from_toml(
        """
        [control]
        type = "torque-schedule"
        segments = [{ until = 1.0, tau = [1.0, 1.0] }]
        """
    )
    result = ttmr.run(scenario)
    assert np.all(np.isnan(result["x_ref"]))
    back = pickle.loads(pickle.dumps(result))
    assert np.all(np.isnan(back["x_ref"]))
    assert back.summary == result.summary


def test_model_round_trips(paper_circle):
    model = ttmr.Model(paper_circle)
    back = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(back.initial_state, model.initial_state)
    assert back.state_names == model.state_names


def test_copy_and_deepcopy(paper_circle):
    assert copy.copy(paper_circle) == paper_circle
    assert copy.deepcopy(paper_circle) == paper_circle


def _final_hitch_angle(scenario: ttmr.Scenario) -> float:
    return float(ttmr.run(scenario)["hitch_angle"][-1])


def test_scenarios_ship_to_worker_processes(paper_circle):
    context = multiprocessing.get_context("spawn")
    with context.Pool(1) as pool:
        [remote] = pool.map(_final_hitch_angle, [paper_circle])
    assert remote == _final_hitch_angle(paper_circle)


def test_corrupt_state_is_a_value_error(paper_circle):
    rebuild, (scenario, columns, data, summary) = ttmr.run(paper_circle).__reduce__()
    with pytest.raises(ValueError, match="corrupt"):
        rebuild(scenario, columns, data[:-8], summary)
    with pytest.raises(ValueError, match="corrupt"):
        rebuild(scenario, columns, data, "not = [toml")


def test_errors_pickle_with_their_details():
    with pytest.raises(ttmr.ScenarioError) as scenario_error:
        ttmr.Scenario.from_toml("x = 1")
    back = pickle.loads(pickle.dumps(scenario_error.value))
    assert type(back) is ttmr.ScenarioError and str(back) == str(scenario_error.value)
    [failure] = ttmr.run_batch(
        [
            ttmr.Scenario.from_toml(
                '[control]\ntype = "torque-schedule"\n'
                "segments = [{ until = 2.0, tau = [1e300, -1e300] }]\n"
            )
        ],
        return_exceptions=True,
    )
    back = pickle.loads(pickle.dumps(failure))
    assert type(back) is ttmr.SimulationError
    assert (back.t, back.reason, str(back)) == (failure.t, failure.reason, str(failure))
