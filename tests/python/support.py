"""Helpers of the Python tests: where the scenarios and the CLI are, short scenarios."""

from __future__ import annotations

import os
from pathlib import Path

import ttmr

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def short(scenario: ttmr.Scenario, t_end: float = 5.0) -> ttmr.Scenario:
    """The scenario stopped after at most ``t_end`` seconds."""
    d = scenario.to_dict()
    stop = d.setdefault("stop", {})
    stop["t_end"] = min(stop.get("t_end", t_end), t_end)
    return ttmr.Scenario.from_dict(d)


def cli_binary() -> Path | None:
    """The `ttmr` CLI: $TTMR_BIN, else target/release/ttmr (under $CARGO_TARGET_DIR if set)."""
    if os.environ.get("TTMR_BIN"):
        return Path(os.environ["TTMR_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for candidate in (target / "release" / "ttmr", ROOT / "target" / "release" / "ttmr"):
        if candidate.is_file():
            return candidate
    return None


# A four-run sweep of 0.5 s runs: one jackknifes (a 0.01 rad limit), two fail (a negative mass).
JACKKNIFE_SWEEP = """
seed = 3
[scenario.vehicle]
preset = "paper-fixed-casters"
[scenario.reference]
type = "circle"
radius = 5.0
speed = 0.5
[scenario.stop]
t_end = 0.5
[[vary]]
key = "stop.jackknife_angle"
values = [1.5, 0.01]
[[vary]]
key = "vehicle.robot.body_mass"
values = [50.0, -5.0]
"""
