"""Shared fixtures: short versions of the bundled scenarios."""

from __future__ import annotations

import signal

import pytest

import ttmr

from support import SCENARIOS, short

# The Ctrl-C tests (test_interrupt.py, test_fit.py) send SIGINT and expect Python's handler.
# A shell that starts the suite as a background job (`cmd &` without job control) hands it
# SIGINT ignored, and Python then keeps it ignored, in this process and in the children the
# tests start. Restore the handler Python installs by default, so that the tests check ttmr
# however the suite was started.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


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
