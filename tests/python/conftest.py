"""Shared fixtures: short versions of the bundled scenarios."""

from __future__ import annotations

import pytest

import ttmr

from support import SCENARIOS, short


@pytest.fixture(scope="session")
def paper_circle_text() -> str:
    """paper-circle.toml run for 5 s instead of 120 s (TOML text)."""
    text = (SCENARIOS / "paper-circle.toml").read_text()
    assert "t_end = 120.0" in text
    return text.replace("t_end = 120.0", "t_end = 5.0")


@pytest.fixture(scope="session")
def paper_circle(paper_circle_text: str) -> ttmr.Scenario:
    """The paper's first experiment, 5 s of it."""
    return ttmr.Scenario.from_toml(paper_circle_text)


@pytest.fixture(scope="session")
def bundled() -> list[ttmr.Scenario]:
    """Every bundled scenario, at most 5 s of each."""
    return [short(ttmr.Scenario.from_file(path)) for path in sorted(SCENARIOS.glob("*.toml"))]
