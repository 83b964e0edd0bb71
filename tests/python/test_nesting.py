"""Python objects that contain themselves or nest absurdly deep are ScenarioErrors naming the key,
not a stack overflow. Each case runs in a child interpreter, so a crash fails the test instead of
killing the test run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import ttmr

HERE = Path(__file__).resolve().parent

# argv[1] builds the object (iteratively: the deep ones are too deep for recursion in Python
# too); the child prints the ScenarioError's message and how long from_dict took.
CHILD = r"""
import json, sys, time
import numpy as np
import ttmr

def deep_dicts(depth):
    top = inner = {}
    for _ in range(depth):
        inner["a"] = {}
        inner = inner["a"]
    return top

def deep_lists(depth):
    top = inner = []
    for _ in range(depth):
        inner.append([])
        inner = inner[0]
    return {"reference": {"points": top}}

def self_dict():
    d = ttmr.Scenario.preset("paper-fixed-casters").to_dict()
    d["vehicle"]["robot"] = {"again": d}
    return d

def self_inner_dict():
    d = ttmr.Scenario.preset("paper-fixed-casters").to_dict()
    d["vehicle"]["trailer"] = {"back": d["vehicle"]}
    return d

def self_list():
    points = [[0.0, 0.0], [1.0, 0.0]]
    points.append(points)
    return {"reference": {"type": "waypoints", "points": points}}

def self_array():
    cell = np.empty(1, dtype=object)
    cell[0] = cell
    return {"model": {"x": cell}}

value = {
    "dict": self_dict,
    "inner_dict": self_inner_dict,
    "list": self_list,
    "array": self_array,
    "deep_dicts": lambda: deep_dicts(15_000),
    "deep_lists": lambda: deep_lists(15_000),
}[sys.argv[1]]()
start = time.monotonic()
try:
    ttmr.Scenario.from_dict(value)
except ttmr.ScenarioError as e:
    print(json.dumps({"message": str(e), "seconds": time.monotonic() - start}))
else:
    print(json.dumps({"message": None}))
"""

CYCLE = "TOML cannot hold a cycle"
DEEP = "(a scenario needs fewer than 10)"
A64 = ".".join(["a"] * 64)
POINTS64 = "reference.points" + "[0]" * 62


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("dict", f"the scenario contains itself at key vehicle.robot.again: {CYCLE}"),
        ("inner_dict", f"the dict at vehicle contains itself at key vehicle.trailer.back: {CYCLE}"),
        (
            "list",
            f"the list at reference.points contains itself at key reference.points[2]: {CYCLE}",
        ),
        ("array", f"the ndarray at model.x contains itself at key model.x[0]: {CYCLE}"),
        ("deep_dicts", f"the scenario is nested more than 64 levels deep at key {A64} {DEEP}"),
        ("deep_lists", f"the scenario is nested more than 64 levels deep at key {POINTS64} {DEEP}"),
    ],
)
def test_from_dict_refuses_cycles_and_deep_nesting(case: str, message: str):
    done = subprocess.run(
        [sys.executable, "-c", CHILD, case],
        cwd=HERE,
        env=dict(os.environ),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, f"the interpreter died ({done.returncode}): {done.stderr}"
    report = json.loads(done.stdout)
    assert report["message"] == message
    assert report["seconds"] < 0.5


def test_an_object_used_twice_is_not_a_cycle():
    start = [0.0, 0.0]
    d = ttmr.Scenario.preset("paper-fixed-casters").to_dict()
    points = [start, [6.0, 0.0], [6.0, 4.0], start]
    d["reference"] = {"type": "waypoints", "points": points, "speed": 0.5}
    assert ttmr.Scenario.from_dict(d).to_dict()["reference"]["points"] == [
        [0.0, 0.0],
        [6.0, 0.0],
        [6.0, 4.0],
        [0.0, 0.0],
    ]
