"""Overrides without editing files: Scenario.with_values, ttmr.Sweep.from_scenario, and the
CLI's --set, all checked like keys in a file."""

import subprocess

import pytest

import ttmr
from support import SCENARIOS, cli_binary


def circle() -> ttmr.Scenario:
    return ttmr.Scenario.from_file(SCENARIOS / "paper-circle.toml")


def test_with_values_changes_only_the_given_keys():
    base = circle()
    changed = base.with_values({"stop.t_end": 5.0, "vehicle.trailer.caster.trail": 0.05})
    assert changed.to_dict()["stop"]["t_end"] == 5.0
    assert changed.to_dict()["vehicle"]["trailer"]["caster"]["trail"] == 0.05
    assert base.to_dict()["stop"]["t_end"] != 5.0  # scenarios are immutable
    result = ttmr.run(changed)
    assert result.summary["t_reached"] == pytest.approx(5.0)
    # The same run as the file edited by hand.
    text = (SCENARIOS / "paper-circle.toml").read_text().replace("t_end = 120.0", "t_end = 5.0")
    assert "t_end = 5.0" in text
    edited = ttmr.Scenario.from_toml(text).with_values({"vehicle.trailer.caster.trail": 0.05})
    assert (ttmr.run(edited)["x_n"] == result["x_n"]).all()


@pytest.mark.parametrize(
    "values, words",
    [
        ({"stop.t_endd": 5.0}, "t_endd"),
        ({"stop.t_end": "abc"}, "stop.t_end"),
        ({"stop.t_end": -1.0}, "must be > 0 s"),
        ({"reference.lead": 2.0}, "does not apply"),
        ({"model.dynamics": "fast"}, "unknown value \"fast\" for model.dynamics"),
    ],
)
def test_a_wrong_key_or_value_is_a_scenario_error_naming_it(values, words):
    with pytest.raises(ttmr.ScenarioError) as caught:
        circle().with_values(values)
    assert words in str(caught.value), str(caught.value)


def test_a_sweep_from_a_scenario_in_memory_equals_the_same_sweep_from_a_file():
    base = circle().with_values({"stop.t_end": 3.0})
    vary = [{"key": "vehicle.trailer.caster.trail", "linspace": [0.02, 0.1, 3]}]
    in_memory = ttmr.Sweep.from_scenario(base, vary)
    assert len(in_memory) == 3
    assert in_memory.keys == ["vehicle.trailer.caster.trail"]
    text = base.to_toml()
    from_file = ttmr.Sweep.from_toml(
        "[[vary]]\nkey = \"vehicle.trailer.caster.trail\"\nlinspace = [0.02, 0.1, 3]\n"
        + "[scenario]\n"
        + "\n".join(
            line if not line.startswith("[") else "[scenario." + line[1:]
            for line in text.splitlines()
        )
    )
    assert in_memory.scenario(2) == from_file.scenario(2)
    with pytest.raises(ttmr.ScenarioError):
        ttmr.Sweep.from_scenario(base, [{"key": "vehicle.trailer.casterr.trail", "values": [1.0]}])


def test_cli_set_overrides_a_key_and_names_a_wrong_one(tmp_path):
    binary = cli_binary()
    if binary is None:
        pytest.skip("the ttmr CLI is not built")
    out = tmp_path / "out"
    done = subprocess.run(
        [str(binary), "run", str(SCENARIOS / "paper-circle.toml"), "--out", str(out),
         "--set", "stop.t_end=2", "--set", "model.dynamics=exact"],
        capture_output=True, text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "2.000 s of 2.000 s" in done.stdout
    bad = subprocess.run(
        [str(binary), "check", str(SCENARIOS / "paper-circle.toml"), "--set", "stop.t_end=-1"],
        capture_output=True, text=True,
    )
    assert bad.returncode == 2
    assert "--set stop.t_end=-1" in bad.stderr and "must be > 0 s" in bad.stderr
