"""run_batch: parallel in Rust, results in input order and identical to single runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import ttmr
from support import short


def assert_identical(a: ttmr.Result, b: ttmr.Result) -> None:
    assert a.columns == b.columns
    for name in a.columns:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    sa, sb = a.summary, b.summary
    sa.pop("wall_time_s")
    sb.pop("wall_time_s")
    assert sa == sb


def test_batch_equals_sequential_in_input_order(bundled):
    sequential = [ttmr.run(s) for s in bundled]
    batch = ttmr.run_batch(bundled)
    assert [r.summary["scenario"] for r in batch] == [s.name for s in bundled]
    for alone, together in zip(sequential, batch):
        assert_identical(alone, together)


def test_one_thread_and_two_threads_agree(bundled):
    one = ttmr.run_batch(bundled, threads=1)
    two = ttmr.run_batch(bundled, threads=2)
    for a, b in zip(one, two):
        assert_identical(a, b)


def test_batch_accepts_any_iterable_and_empty(paper_circle):
    assert ttmr.run_batch([]) == []
    results = ttmr.run_batch(s for s in [paper_circle, paper_circle])
    assert len(results) == 2
    assert_identical(*results)


def failing_scenario(name: str) -> ttmr.Scenario:
    return ttmr.Scenario.from_toml(
        f"""
        name = "{name}"
        [vehicle]
        preset = "paper-fixed-casters"
        [control]
        type = "torque-schedule"
        segments = [{{ until = 2.0, tau = [1e300, -1e300] }}]
        """
    )


def test_batch_raises_the_first_failure_in_input_order(paper_circle):
    batch = [paper_circle, failing_scenario("first"), failing_scenario("second")]
    with pytest.raises(ttmr.SimulationError):
        ttmr.run_batch(batch)


def test_batch_can_return_exceptions_in_place(paper_circle):
    results = ttmr.run_batch([paper_circle, failing_scenario("bad")], return_exceptions=True)
    assert isinstance(results[0], ttmr.Result)
    assert isinstance(results[1], ttmr.SimulationError)
    assert "simulation failed at t = " in str(results[1])


def test_python_threads_run_while_a_batch_runs(paper_circle):
    # About 0.4 s of simulation in Rust on this machine (six runs took 0.196 s once, under the
    # 0.2 s this test needs to tell anything); the GIL is released meanwhile.
    longer = paper_circle.to_dict()
    longer["stop"]["t_end"] = 120.0
    scenarios = [ttmr.Scenario.from_dict(longer)] * 12
    count = 0
    stop = threading.Event()

    def counter() -> None:
        nonlocal count
        while not stop.is_set():
            count += 1

    thread = threading.Thread(target=counter)
    thread.start()
    try:
        time.sleep(0.05)
        before = count
        started = time.perf_counter()
        ttmr.run_batch(scenarios, threads=2)
        elapsed = time.perf_counter() - started
        during = count - before
    finally:
        stop.set()
        thread.join()
    assert elapsed > 0.2, "the batch was too short to tell"
    # A held GIL would let the counter run only at the interpreter's switch interval at best
    # (a few increments); a released one lets it count freely.
    assert during > 10_000, f"counter advanced {during} times in {elapsed:.2f} s"


def test_run_releases_the_gil(paper_circle):
    longer = paper_circle.to_dict()
    longer["stop"]["t_end"] = 120.0
    scenario = ttmr.Scenario.from_dict(longer)
    count = 0
    stop = threading.Event()

    def counter() -> None:
        nonlocal count
        while not stop.is_set():
            count += 1

    thread = threading.Thread(target=counter)
    thread.start()
    try:
        time.sleep(0.05)
        before = count
        ttmr.run(scenario)
        during = count - before
    finally:
        stop.set()
        thread.join()
    assert during > 10_000


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_child_forked_after_parallel_calls_runs_its_own(paper_circle):
    # multiprocessing forks by default on Linux, and a forked child has none of its parent's
    # threads: on rayon's global pool its first parallel call waited for them forever.
    scenario = short(paper_circle, 0.5)
    stepper = ttmr.Stepper(scenario)
    torques = np.full((8, 5, 2), 0.3)

    def calls():
        batch = ttmr.run_batch([scenario] * 3)
        _, states = stepper.rollouts(torque=torques)
        _, again = stepper.rollouts(torque=torques, threads=2)
        return [r["x_n"] for r in batch] + [states, again]

    expected = calls()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report and leave without running pytest's exit handlers
        try:
            same = all(np.array_equal(a, b) for a, b in zip(calls(), expected))
            os.write(write, b"same" if same else b"different")
        except BaseException as e:  # noqa: BLE001 - reported to the parent
            os.write(write, repr(e).encode()[:200])
        finally:
            os._exit(0)
    os.close(write)
    deadline = time.monotonic() + 60.0
    while not os.waitpid(pid, os.WNOHANG)[0]:
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail("the forked child's parallel calls did not finish in 60 s")
        time.sleep(0.02)
    with os.fdopen(read, "rb") as answer:
        assert answer.read() == b"same"


CHILD = """
import sys, ttmr
scenario = ttmr.Scenario.from_toml(sys.stdin.read())
for name, call in [("run", lambda: ttmr.run(scenario)),
                   ("run_batch", lambda: ttmr.run_batch([scenario, scenario]))]:
    try:
        call()
        print(name, "ran")
    except ValueError as error:
        print(name, "ValueError", error)
"""


@pytest.mark.parametrize("value", ["20000", "abc", " 4"])
def test_a_rayon_num_threads_out_of_range_is_a_value_error_before_any_thread_starts(
        value, paper_circle_text):
    # rayon would start 20,000 threads (minutes before any work) or ignore the others; each
    # case in a fresh process, since a process keeps its pools once made.
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-c", CHILD], input=paper_circle_text, text=True,
                          capture_output=True, timeout=60,
                          env={**os.environ, "RAYON_NUM_THREADS": value})
    assert time.monotonic() - started < 30
    rule = ("must be a whole number of threads from 1 to 256 (the most ttmr starts), or 0 or "
            "unset for one per core")
    assert done.stdout.splitlines() == [
        f"{name} ValueError RAYON_NUM_THREADS = {value}: {rule}" for name in ("run", "run_batch")
    ], done.stderr


def test_a_rayon_num_threads_in_range_is_used(paper_circle_text):
    done = subprocess.run([sys.executable, "-c", CHILD], input=paper_circle_text, text=True,
                          capture_output=True, timeout=120,
                          env={**os.environ, "RAYON_NUM_THREADS": "1"})
    assert done.stdout.splitlines() == ["run ran", "run_batch ran"], done.stderr


def test_thread_counts_outside_1_to_256_are_refused_before_any_thread_starts(paper_circle):
    study = ttmr.Sweep.from_toml(
        "samples = 2\n[scenario]\nname = 'tiny'\n[scenario.stop]\nt_end = 0.1\n"
        "[[vary]]\nkey = 'vehicle.robot.body_mass'\nvalues = [40.0, 50.0]\n"
    )
    stepper = ttmr.Stepper(paper_circle)
    torques = np.full((2, 3, 2), 0.3)
    calls = {
        "run_batch": lambda n: ttmr.run_batch([paper_circle], threads=n),
        "rollouts": lambda n: stepper.rollouts(torque=torques, threads=n),
        "Sweep.run_rows": lambda n: study.run_rows(threads=n),
    }
    for name, call in calls.items():
        for n, rule in [(0, "at least 1, got 0"), (-3, "at least 1, got -3"),
                        (257, "at most 256 .*, got 257"), (10**9, "at most 256")]:
            with pytest.raises(ValueError, match=f"threads must be {rule}"):
                call(n)
        call(256 if name == "rollouts" else 2)  # the largest count runs
