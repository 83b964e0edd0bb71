"""Ctrl-C stops every entry point that runs simulations within 100 ms, and leaves nothing running.

Each test starts a child Python that calls the entry point on runs lasting many minutes, sends
it SIGINT once it is inside the call and checks, in the child, when KeyboardInterrupt arrived
(time.monotonic() is CLOCK_MONOTONIC, shared by both processes), that no thread is left and that
the process uses no CPU afterwards (a worker still computing would).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals")

# Runs the entry point named in argv[1] on runs of 1e5 simulated seconds (10^8 ticks, the most
# stop.max_ticks allows by default: about a minute of wall time each); prints "calling" just before the call and, on KeyboardInterrupt, a JSON report.
CHILD = r"""
import json, sys, threading, time
import numpy as np
import ttmr
from support import ROOT, SCENARIOS

def long(text, t_end="t_end = 60.0", rate="rate_hz = 50.0"):
    assert t_end in text and rate in text, text
    return text.replace(t_end, "t_end = 1.0e5").replace(rate, "rate_hz = 1.0")

scenario = ttmr.Scenario.from_toml(long((SCENARIOS / "paper-sharp-turns.toml").read_text()))
study = ttmr.Sweep.from_file(ROOT / "studies" / "hitch-geometry.toml")
sweep = ttmr.Sweep.from_toml(long(study.to_toml()))
calls = {
    "run": lambda: ttmr.run(scenario),
    "run_batch": lambda: ttmr.run_batch([scenario] * 4, threads=2),
    "run_batch_default_threads": lambda: ttmr.run_batch([scenario] * 3),
    "sweep": lambda: ttmr.sweep(sweep, threads=2),
    "Sweep.run_rows": lambda: sweep.run_rows(),
    # 20,000 candidates x 200 steps through the inner loop: seconds of work, cancelled
    # between candidates (each well under a millisecond).
    "Stepper.rollouts": lambda: ttmr.Stepper(scenario).rollouts(
        velocity=np.tile([0.5, 0.1], (20_000, 200, 1)), threads=2),
}
call = calls[sys.argv[1]]
print("calling", flush=True)
try:
    call()
except KeyboardInterrupt:
    caught = time.monotonic()
    cpu = time.process_time()
    time.sleep(0.3)
    print(json.dumps({
        "caught": caught,
        "threads": threading.active_count(),
        "cpu_after_s": time.process_time() - cpu,
    }), flush=True)
    sys.exit(0)
print("the call returned", flush=True)
sys.exit(1)
"""

ENTRY_POINTS = [
    "run",
    "run_batch",
    "run_batch_default_threads",
    "sweep",
    "Sweep.run_rows",
    "Stepper.rollouts",
]


@pytest.mark.parametrize("entry_point", ENTRY_POINTS)
def test_ctrl_c_raises_keyboard_interrupt_within_100_ms(entry_point: str):
    path = os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, entry_point],
        cwd=HERE,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline() == "calling\n", child.stderr.read() if child.stderr else ""
        time.sleep(0.5)
        assert child.poll() is None, "the call ended before the signal"
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        try:
            out, err = child.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{entry_point} still running 10 s after SIGINT")
        exited = time.monotonic()
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 0, f"{out}\n{err}"
    report = json.loads(out)
    latency = report["caught"] - sent
    print(f"{entry_point}: KeyboardInterrupt {latency * 1e3:.1f} ms after SIGINT")
    assert 0 <= latency < 0.1
    # No worker left: no Python thread, no CPU used while the child sleeps 0.3 s, and the
    # interpreter exits right after.
    assert report["threads"] == 1
    assert report["cpu_after_s"] < 0.05
    assert exited - sent < 2.0
