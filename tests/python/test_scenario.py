"""ttmr.Scenario: read like the CLI, written back as TOML and dicts, named, presets."""

from __future__ import annotations

import numpy as np
import pytest

import ttmr

from support import SCENARIOS


def test_from_file_names_the_scenario_after_the_file_stem(tmp_path):
    path = tmp_path / "my-run.toml"
    path.write_text('[reference]\ntype = "line"\n[stop]\nt_end = 1.0\n')
    assert ttmr.Scenario.from_file(path).name == "my-run"
    assert ttmr.Scenario.from_file(str(path)).name == "my-run"


def test_a_name_in_the_file_wins(paper_circle):
    assert paper_circle.name == "paper-circle"


def test_from_toml_without_a_name():
    assert ttmr.Scenario.from_toml('[reference]\ntype = "line"\n').name == "scenario"


def test_toml_round_trip(bundled):
    for scenario in bundled:
        again = ttmr.Scenario.from_toml(scenario.to_toml())
        assert again == scenario
        assert again.to_toml() == scenario.to_toml()


def test_dict_round_trip(bundled):
    for scenario in bundled:
        d = scenario.to_dict()
        assert isinstance(d, dict)
        assert ttmr.Scenario.from_dict(d) == scenario


def test_dicts_edit_parameters(paper_circle):
    d = paper_circle.to_dict()
    d.setdefault("vehicle", {}).setdefault("trailer", {})["body_mass"] = 300.0
    heavy = ttmr.Scenario.from_dict(d)
    assert heavy != paper_circle
    assert heavy.to_dict()["vehicle"]["trailer"]["body_mass"] == 300.0
    light, loaded = ttmr.run_batch([paper_circle, heavy])
    assert not np.array_equal(light["tau_1"], loaded["tau_1"])


def test_dicts_accept_numpy_values_and_skip_none(paper_circle):
    d = paper_circle.to_dict()
    d["reference"]["radius"] = np.float64(20.0)
    d["output"]["rate_hz"] = np.int64(20)
    d["description"] = None
    scenario = ttmr.Scenario.from_dict(d)
    assert scenario.to_dict()["reference"]["radius"] == 20.0
    assert scenario.description is None


@pytest.mark.parametrize("name", ttmr.PRESETS)
def test_presets_run(name):
    scenario = ttmr.Scenario.preset(name)
    assert scenario.name == name
    assert scenario.to_dict()["vehicle"]["preset"] == name
    d = scenario.to_dict()
    d["stop"] = {"t_end": 1.0}
    result = ttmr.run(ttmr.Scenario.from_dict(d))
    assert result["t"][-1] == pytest.approx(1.0)


def test_repr_names_the_scenario(paper_circle):
    assert repr(paper_circle) == (
        "Scenario(name='paper-circle', vehicle='paper-four-casters', dynamics='paper')"
    )


def test_scenarios_are_unhashable_values(paper_circle):
    assert paper_circle == ttmr.Scenario.from_toml(paper_circle.to_toml())
    assert paper_circle != "paper-circle"
    with pytest.raises(TypeError):
        hash(paper_circle)


def test_description_comes_from_the_file():
    scenario = ttmr.Scenario.from_toml('description = "a test"\n[reference]\ntype = "line"\n')
    assert scenario.description == "a test"


def test_bundled_scenario_files_exist():
    assert (SCENARIOS / "paper-circle.toml").is_file()
