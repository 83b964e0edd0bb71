"""The replay page (replay.html) in a real browser: headless Chromium over the DevTools protocol.

The page must load without console errors and without any request but its own file, draw the
vehicle at time T exactly where the CSV and the core's sketch put it, play, follow the vehicle
and mark the jackknife. Screenshots at three times go to $TTMR_SCREENSHOTS (else a temporary
folder). Without a browser the tests are skipped, unless TTMR_REQUIRE_BROWSER=1 (CI) makes that
a failure.
"""

from __future__ import annotations

import csv
import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ttmr

from browser import Browser, find_chromium
from support import SCENARIOS, cli_binary

#: Coordinates on the page are rounded to 0.1 mm (ttmr-replay's DECIMALS).
ROUNDING = 0.5e-4


def _browser() -> str:
    executable = find_chromium()
    if executable is None:
        if os.environ.get("TTMR_REQUIRE_BROWSER") == "1":
            pytest.fail("TTMR_REQUIRE_BROWSER=1 but no Chromium found (apt-get install chromium)")
        pytest.skip("no Chromium: install Debian's chromium package to run the browser tests")
    return executable


def _cli() -> Path:
    binary = cli_binary()
    if binary is None:
        pytest.skip("the ttmr CLI is not built: set TTMR_BIN or build target/release/ttmr")
    return binary


def _run(scenario: str, out: Path) -> Path:
    subprocess.run(
        [str(_cli()), "run", str(SCENARIOS / scenario), "--out", str(out)],
        check=True,
        capture_output=True,
        text=True,
    )
    return out


def _csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {
        name: np.array([float(r[i]) if r[i] else np.nan for r in body])
        for i, name in enumerate(header)
    }


def _shape(state: dict[str, Any], part: str) -> np.ndarray:
    for shape in state["drawn"]:
        if shape["part"] == part:
            return np.array(shape["points"], dtype=float)
    raise AssertionError(f"no shape {part!r} drawn: {[s['part'] for s in state['drawn']]}")


@pytest.fixture(scope="module")
def sharp_turns(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper's 60 s sharp-turn run, written by `ttmr run`."""
    return _run("paper-sharp-turns.toml", tmp_path_factory.mktemp("sharp-turns"))


@pytest.fixture(scope="module")
def browser() -> Any:
    with Browser(_browser()) as b:
        yield b


def _open(browser: Browser, page: Path) -> None:
    browser.events.clear()
    browser.open(page.resolve().as_uri())
    assert browser.evaluate("window.ttmrReplay && window.ttmrReplay.ready") is True


def test_the_page_is_one_small_file_with_everything_inside(sharp_turns: Path) -> None:
    page = sharp_turns / "replay.html"
    size = page.stat().st_size
    assert size <= 2 * 1024 * 1024, f"replay.html of the 60 s run is {size} bytes"
    text = page.read_text()
    assert "<script src" not in text and "<link" not in text
    assert "http://" not in text and "https://" not in text


def test_the_vehicle_drawn_at_t_is_where_the_csv_puts_it(
    sharp_turns: Path, browser: Browser
) -> None:
    _open(browser, sharp_turns / "replay.html")
    columns = _csv(sharp_turns / "trajectory.csv")
    model = ttmr.Model(ttmr.Scenario.from_file(SCENARIOS / "paper-sharp-turns.toml"))
    names = model.state_names
    frame_step = 60.0 / 1500
    shots = Path(os.environ.get("TTMR_SCREENSHOTS", sharp_turns / "screenshots"))
    shots.mkdir(parents=True, exist_ok=True)
    pictures = []
    for when in (0.0, 13.37, 41.5):
        state = browser.evaluate(f"window.ttmrReplay.seek({when})")
        row = state["row"]
        # The frame shown is the last at or before T, and it is a row of the CSV.
        assert state["t"] == pytest.approx(when)
        assert columns["t"][row] == state["frameTime"]
        assert 0 <= when - state["frameTime"] < frame_step + 1e-9
        for key in ("x_q", "y_q", "theta_q"):
            assert abs(state["pose"][key] - columns[key][row]) <= ROUNDING, key
        # What is drawn is the core's sketch at the CSV's state of that row.
        expected = model.outlines([columns[n][row] for n in names])
        np.testing.assert_allclose(
            _shape(state, "robot"), expected["robot"], atol=ROUNDING + 1e-12, rtol=0
        )
        np.testing.assert_allclose(
            _shape(state, "trailer 1"), expected["trailers"][0], atol=ROUNDING + 1e-12, rtol=0
        )
        np.testing.assert_allclose(
            _shape(state, "trailer 1 drawbar"),
            expected["drawbars"][0],
            atol=ROUNDING + 1e-12,
            rtol=0,
        )
        casters = [s for s in state["drawn"] if s["part"].endswith("fork")]
        assert len(casters) == len(expected["casters"])
        for drawn, core in zip(casters, expected["casters"]):
            np.testing.assert_allclose(drawn["points"], core, atol=ROUNDING + 1e-12, rtol=0)
        pictures.append(browser.screenshot(shots / f"sharp-turns-t{when:05.2f}.png"))
    assert all(len(p) > 20_000 for p in pictures), [len(p) for p in pictures]
    assert len(set(pictures)) == 3, "the three screenshots should differ"
    assert browser.console_errors() == []
    requested = browser.requested_urls()
    assert requested and all(url.startswith("file://") for url in requested), requested


def test_it_plays_at_the_chosen_speed_and_pauses(sharp_turns: Path, browser: Browser) -> None:
    _open(browser, sharp_turns / "replay.html")
    browser.evaluate("window.ttmrReplay.seek(5)")
    browser.evaluate("window.ttmrReplay.setSpeed(8)")
    browser.evaluate("window.ttmrReplay.play()")
    start = time.monotonic()
    time.sleep(0.75)
    state = browser.evaluate("window.ttmrReplay.state()")
    elapsed = time.monotonic() - start
    assert state["playing"] is True
    # 8 s of simulated time per second, give or take the frames the browser skipped.
    assert 5 + 8 * 0.4 < state["t"] < 5 + 8 * (elapsed + 0.3), (state["t"], elapsed)
    browser.evaluate("window.ttmrReplay.pause()")
    paused = browser.evaluate("window.ttmrReplay.state()")["t"]
    time.sleep(0.2)
    assert browser.evaluate("window.ttmrReplay.state()")["t"] == paused
    assert browser.console_errors() == []


def test_the_follow_view_keeps_the_robot_in_the_middle(
    sharp_turns: Path, browser: Browser
) -> None:
    _open(browser, sharp_turns / "replay.html")
    browser.evaluate("window.ttmrReplay.setView('follow')")
    for when in (10.0, 30.0):
        state = browser.evaluate(f"window.ttmrReplay.seek({when})")
        assert state["view"] == "follow"
        assert state["window"]["cx"] == pytest.approx(state["pose"]["x_q"])
        assert state["window"]["cy"] == pytest.approx(state["pose"]["y_q"])
    fitted = browser.evaluate("window.ttmrReplay.setView('fit'), window.ttmrReplay.state()")
    followed_scale = state["pixelsPerMetre"]
    assert fitted["pixelsPerMetre"] < followed_scale


def test_the_jackknife_is_marked(tmp_path: Path, browser: Browser) -> None:
    out = _run("open-loop-torque.toml", tmp_path / "open-loop")
    _open(browser, out / "replay.html")
    events = browser.evaluate("window.ttmrReplay.events")
    assert [e["name"] for e in events] == ["jackknife"]
    t_event = events[0]["t"]
    before = browser.evaluate(
        f"window.ttmrReplay.seek({t_event / 2}), document.getElementById('event').className"
    )
    after = browser.evaluate(
        f"window.ttmrReplay.seek({t_event}), document.getElementById('event').textContent"
    )
    assert before == "ahead"
    assert after.startswith("jackknife at t = ") and "hitch angle" in after
    shots = Path(os.environ.get("TTMR_SCREENSHOTS", tmp_path))
    browser.screenshot(shots / "open-loop-jackknife.png")
    assert browser.console_errors() == []


def test_the_reversing_manoeuvre_is_drawn_pose_by_pose(tmp_path: Path, browser: Browser) -> None:
    """reverse.toml, where path.svg once stacked seven outlines: in the follow view the page draws
    one pose at a time, and the trailer drawn mid-manoeuvre is the core's at that CSV row."""
    out = _run("reverse.toml", tmp_path / "reverse")
    _open(browser, out / "replay.html")
    columns = _csv(out / "trajectory.csv")
    model = ttmr.Model(ttmr.Scenario.from_file(SCENARIOS / "reverse.toml"))
    browser.evaluate("window.ttmrReplay.setView('follow')")
    shots = Path(os.environ.get("TTMR_SCREENSHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    for when in (4.0, 15.0):
        state = browser.evaluate(f"window.ttmrReplay.seek({when})")
        row = state["row"]
        # Backing up: the robot drives with v_q < 0 and the trailer leads the way.
        assert columns["v_q"][row] < 0
        expected = model.outlines([columns[n][row] for n in model.state_names])
        np.testing.assert_allclose(
            _shape(state, "trailer 1"), expected["trailers"][0], atol=ROUNDING + 1e-12, rtol=0
        )
        assert sum(s["part"] == "robot" for s in state["drawn"]) == 1
        browser.screenshot(shots / f"reverse-follow-t{when:04.1f}.png")
    assert browser.console_errors() == []
