#!/usr/bin/env python3
"""ttmr's speed comparison harness: SciPy, MuJoCo and ttmr side by side, in one run.

    pip install -r tools/compare/requirements.txt
    python3 tools/compare/run.py [--repeats N] [--ttmr PATH]

The problem: the ``paper-fixed-casters`` vehicle from rest (q at the origin, hitch angle 0,
casters aligned), open-loop wheel torques τ = [2.0, 2.2] N·m for 4 s (a gentle left turn that
does not jackknife).

1. Agreement. ttmr's ``paper`` model (DP5, rtol 1e-12) and the independent SciPy right-hand
   side of ``scipy_model.py`` (DOP853, rtol 1e-10) must give the same trajectory: every state
   column within 1e-6 at ttmr's 100 Hz samples (SciPy's dense output interpolated there).
   Nothing is timed unless they agree.
2. Accuracy references: the same runs at rtol 1e-12 (``paper`` and ``exact``); every timed run's
   error is the largest distance of its q from the reference q of the same model.
3. MuJoCo (``mujoco_model.py``): what the contact settings do at one step, then a sweep of the
   time step against ttmr's ``exact`` model; the largest step that keeps q and n within 5 mm is
   the one timed (native ``rollout`` and a Python ``mj_step`` loop; the faster is reported).
4. Timing, round robin over all configurations (so that each sees the same machine load), best
   and median of ``--repeats`` rounds: SciPy RK45 and ttmr DP5 at rtol 1e-6, atol 1e-8 (10 Hz
   output for both; ttmr also in one control tick, without restarts), ttmr RK4 at 1 kHz, the
   same for ttmr's ``exact`` model plus RK4 at MuJoCo's step and at 100 ms, MuJoCo, the ttmr CLI
   process, and ``ttmr.run`` from Python (if the ``ttmr`` package is installed). "ttmr library"
   is the CLI's ``wall_time_s``: the time of the library call ``Simulation::run`` inside the
   process (scenario parsing and file output excluded); the harness has no Rust code of its own.
   Each CLI run is the first run of a fresh process (cold caches and branch predictors), while
   SciPy is timed in one process; so the Python rows also give the same library time of the
   same run repeated in one process ("library, warm": ``ttmr.run``'s ``wall_time_s``).

It prints one table of times and ratios, the accuracy lines and the machine (CPU, cores, load
average: other jobs may share the machine, so best-of times are reported next to medians).
Runs in well under five minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path.insert(0, str(HERE))

import scipy_model  # noqa: E402

TAU = (2.0, 2.2)  # N·m, left and right
T_END = 4.0  # s
TOL = (1e-6, 1e-8)  # (rtol, atol) of the timed adaptive runs
TIGHT = (1e-12, 1e-14)  # (rtol, atol) of ttmr's reference runs
AGREEMENT = 1e-6  # required max abs difference SciPy vs ttmr, every state column
MUJOCO_LIMIT = 5e-3  # m: the accuracy MuJoCo must keep
# MuJoCo time steps tried: each divides both T_END and the 0.1 s output period.
MUJOCO_STEPS = (0.02, 0.0125, 0.01, 0.005, 0.0025, 0.002, 0.001, 0.0005)
PYTHON_REPEATS = 50
STATE_COLUMNS = ("x_n", "y_n", "theta_n", "theta_q", "psi_1", "psi_2", "v_q", "omega_q")


# ---------------------------------------------------------------------------------------------
# Machine and ttmr binary


def machine() -> dict:
    """CPU model, logical cores, load average, Python and library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "load": os.getloadavg(),
            "python": platform.python_version()}


def find_ttmr(explicit: str | None) -> Path:
    """The ``ttmr`` binary: ``--ttmr``, ``$TTMR_BIN``, or cargo's release build (built if
    missing; cargo honours ``CARGO_TARGET_DIR``)."""
    if explicit or os.environ.get("TTMR_BIN"):
        path = Path(explicit or os.environ["TTMR_BIN"])
        if not path.is_file():
            sys.exit(f"error: ttmr binary {path} not found")
        return path
    if shutil.which("cargo") is None:
        sys.exit("error: no ttmr binary: pass --ttmr PATH or set TTMR_BIN (cargo not found)")
    meta = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"],
                          cwd=REPO, check=True, capture_output=True, text=True)
    path = Path(json.loads(meta.stdout)["target_directory"]) / "release" / "ttmr"
    print(f"building the CLI (cargo build --release -p ttmr-cli) -> {path}", flush=True)
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "ttmr-cli"], cwd=REPO,
                   check=True)
    return path


# ---------------------------------------------------------------------------------------------
# ttmr runs


def scenario(dynamics: str, method: str, dt: float, rate_hz: float,
             tol: tuple[float, float] = TOL, tau: tuple[float, float] = TAU,
             t_end: float = T_END) -> str:
    """The comparison scenario as ttmr TOML (defaults: robot at the origin, casters aligned),
    under the wheel torques ``tau`` for ``t_end`` s."""
    tolerances = f"rtol = {tol[0]!r}\natol = {tol[1]!r}\n" if method == "dopri5" else ""
    return f"""name = "compare-{dynamics}-{method}"
[vehicle]
preset = "paper-fixed-casters"
[model]
dynamics = "{dynamics}"
swivel_disturbance = true
[integrator]
method = "{method}"
dt = {dt!r}
{tolerances}[control]
type = "torque-schedule"
segments = [{{ until = {t_end!r}, tau = [{tau[0]!r}, {tau[1]!r}] }}]
[stop]
t_end = {t_end!r}
[output]
rate_hz = {rate_hz!r}
"""


@dataclass
class CliRun:
    """One ``ttmr run``: process wall time, summary.json and the trajectory columns."""

    process_s: float
    summary: dict
    columns: dict[str, np.ndarray]


def run_cli(binary: Path, toml: str, work: Path) -> CliRun:
    """Runs ``ttmr run`` on ``toml`` in ``work`` and reads what it wrote."""
    path = work / "scenario.toml"
    path.write_text(toml)
    out = work / "out"
    start = time.perf_counter()
    done = subprocess.run([str(binary), "run", str(path), "--out", str(out)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    process_s = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"error: ttmr run failed ({done.returncode}): {done.stderr.strip()}")
    summary = json.loads((out / "summary.json").read_text())
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    return CliRun(process_s, summary, {name: table[name] for name in table.dtype.names})


@dataclass
class Timing:
    """Wall times of repeated runs of one configuration, and its accuracy."""

    label: str
    model: str  # "paper" or "exact": which ttmr library row it is compared with
    times: list[float] = field(default_factory=list)  # s per run of T_END simulated seconds
    error: float | None = None  # max |q - q_ref| (m)
    note: str = ""
    step: float | None = None  # time step (MuJoCo)

    @property
    def best(self) -> float:
        return min(self.times)

    @property
    def median(self) -> float:
        return statistics.median(self.times)


def q_error(t, x_q, y_q, reference: dict[str, np.ndarray]) -> float:
    """Largest distance (m) of q from the reference q, reference interpolated at ``t``."""
    rx = np.interp(t, reference["t"], reference["x_q"])
    ry = np.interp(t, reference["t"], reference["y_q"])
    return float(np.max(np.hypot(np.asarray(x_q) - rx, np.asarray(y_q) - ry)))


class CliBench:
    """A ttmr configuration timed through the CLI: the library time (``wall_time_s``) and the
    process time of each run."""

    def __init__(self, binary: Path, toml: str, work: Path, label: str, model: str):
        self.binary, self.toml, self.work = binary, toml, work
        self.library = Timing(label, model)
        self.process = Timing(label.replace(" library", "") + " (CLI process)", model)
        self.last: CliRun | None = None

    def once(self) -> None:
        """One run; appends its times."""
        self.last = run_cli(self.binary, self.toml, self.work)
        self.library.times.append(self.last.summary["wall_time_s"])
        self.process.times.append(self.last.process_s)

    def finish(self, reference: dict[str, np.ndarray]) -> Timing:
        """Sets the accuracy from the last run and returns the library timing."""
        c = self.last.columns
        self.library.error = self.process.error = q_error(c["t"], c["x_q"], c["y_q"], reference)
        self.library.note = f"{self.last.summary['rhs_evaluations']} f-evals"
        return self.library

    def evaluations(self) -> tuple[int, int]:
        """(all right-hand-side evaluations, those of the ticks' decisions: one per tick)."""
        summary = self.last.summary
        return summary["rhs_evaluations"], summary["ticks"]


def round_robin(benches: list, repeats: int) -> None:
    """Calls every bench's ``once`` in turn, ``repeats`` rounds: every configuration sees the
    same mix of machine load, and the best of its rounds is its least disturbed run."""
    for _ in range(repeats):
        for bench in benches:
            bench()


# ---------------------------------------------------------------------------------------------
# Steps of the harness


def check_agreement(binary: Path, work: Path) -> tuple[dict[str, np.ndarray], list[str]]:
    """SciPy vs ttmr, paper model, tight tolerances; exits if any state column differs > 1e-6.

    Returns ttmr's trajectory (the paper model's accuracy reference) and report lines.
    """
    ttmr = run_cli(binary, scenario("paper", "dopri5", 0.01, 100.0, TIGHT), work)
    c = ttmr.columns
    sol = scipy_model.integrate(TAU, T_END, rtol=1e-10, atol=1e-12, method="DOP853",
                                dense_output=True)
    y = sol.sol(c["t"])
    x_q, y_q = scipy_model.PaperModel(TAU).robot_position(y)
    diffs = {name: float(np.max(np.abs(y[i] - c[name]))) for i, name in enumerate(STATE_COLUMNS)}
    diffs["x_q"] = float(np.max(np.abs(x_q - c["x_q"])))
    diffs["y_q"] = float(np.max(np.abs(y_q - c["y_q"])))
    worst = max(diffs.values())
    hitch = float(np.max(np.abs(c["hitch_angle"])))
    events = ", ".join(e["kind"] for e in ttmr.summary["events"]) or "none"
    verdict = "AGREE" if worst <= AGREEMENT else "DISAGREE"
    lines = [
        f"SciPy DOP853 (rtol 1e-10, atol 1e-12) vs ttmr paper DP5 (rtol 1e-12, atol 1e-14), "
        f"{len(c['t'])} samples at 100 Hz over {T_END:g} s:",
        "  max |difference| " + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()),
        f"  worst {worst:.2e} (required <= {AGREEMENT:g}): {verdict}; max |hitch angle| "
        f"{hitch:.3f} rad, events: {events}",
    ]
    print("\n".join(lines), flush=True)
    if worst > AGREEMENT or ttmr.summary["events"]:
        sys.exit("error: SciPy and ttmr disagree (or the run jackknifed): nothing timed")
    return c, lines


class ScipyBench:
    """SciPy RK45 at the practical tolerance, 10 Hz output (``t_eval``), timed in process."""

    def __init__(self):
        self.timing = Timing(f"SciPy RK45 (rtol {TOL[0]:g})", "paper")
        self.t_eval = np.linspace(0.0, T_END, int(round(T_END * 10)) + 1)
        self.sol = None

    def once(self) -> None:
        start = time.perf_counter()
        self.sol = scipy_model.integrate(TAU, T_END, rtol=TOL[0], atol=TOL[1], method="RK45",
                                         t_eval=self.t_eval)
        self.timing.times.append(time.perf_counter() - start)

    def finish(self, reference: dict[str, np.ndarray]) -> Timing:
        x_q, y_q = scipy_model.PaperModel(TAU).robot_position(self.sol.y)
        self.timing.error = q_error(self.sol.t, x_q, y_q, reference)
        self.timing.note = f"{self.sol.nfev} f-evals"
        return self.timing


class PythonBench:
    """``ttmr.run`` through the Python package (if it can be imported), timed in process."""

    def __init__(self, toml: str):
        try:
            import ttmr  # noqa: PLC0415
        except ImportError as error:
            self.ttmr = None
            self.message = f"ttmr Python package not importable ({error}): Python row skipped"
            return
        self.ttmr = ttmr
        self.scenario = ttmr.Scenario.from_toml(toml)
        self.timing = Timing("ttmr Python ttmr.run", "paper")
        # The same library time as the CLI row's (the summary's wall_time_s), but of runs
        # repeated in one process, as SciPy's are: warm caches and branch predictors.
        self.warm = Timing(f"ttmr DP5 (rtol {TOL[0]:g}, dt 0.1 s) library, warm", "paper")
        self.result = None

    def once(self) -> None:
        start = time.perf_counter()
        self.result = self.ttmr.run(self.scenario)
        self.timing.times.append(time.perf_counter() - start)
        self.warm.times.append(self.result.summary["wall_time_s"])

    def finish(self, cli: CliBench) -> Timing:
        same = float(np.max(np.abs(np.asarray(self.result["x_q"]) - cli.last.columns["x_q"])))
        if same == 0.0:  # the same simulation as the CLI's, so the same accuracy
            self.timing.error = cli.library.error
        self.timing.note = "conversion to NumPy included"
        self.warm.error = self.timing.error
        self.warm.note = "ttmr.run's wall_time_s: the CLI row's run, repeated in one process"
        self.message = (f"ttmr Python {self.ttmr.__version__} from "
                        f"{Path(self.ttmr.__file__).parent}; its x_q equals the CLI's to {same:.1e}")
        return self.timing


def mujoco_study(exact_ref: dict[str, np.ndarray]) -> tuple[list[str], "MujocoBench | None"]:
    """MuJoCo: which settings matter, the error against the time step, and the timing at the
    largest step within 5 mm of ttmr's exact model."""
    try:
        import mujoco  # noqa: F401, PLC0415

        import mujoco_model  # noqa: PLC0415
    except ImportError as error:
        return [f"MuJoCo not available ({error}): MuJoCo rows skipped"], None

    def errors(physics):
        vehicle = mujoco_model.MujocoVehicle(physics)
        t, pos = vehicle.run(TAU, T_END)
        rx = lambda name: np.interp(t, exact_ref["t"], exact_ref[name])  # noqa: E731
        eq = float(np.max(np.hypot(pos[:, 0] - rx("x_q"), pos[:, 1] - rx("y_q"))))
        en = float(np.max(np.hypot(pos[:, 2] - rx("x_n"), pos[:, 3] - rx("y_n"))))
        return eq, en, vehicle

    base = mujoco_model.Physics()
    lines = [f"MuJoCo {mujoco.__version__}: {T_END:g} s, max distance of q and n from ttmr exact "
             "(DP5, rtol 1e-12)"]
    defaults = replace(base, cone="pyramidal", impratio=1.0, noslip_iterations=0,
                       solref=(0.02, 1.0), solimp=(0.9, 0.95, 0.001))
    study = [
        ("MuJoCo defaults (pyramidal cone, impratio 1, solref 0.02, solimp 0.9/0.95/0.001)",
         defaults),
        ("+ stiff contacts (solref 0.005, solimp 0.99/0.999/0.0005)",
         replace(defaults, solref=base.solref, solimp=base.solimp)),
        ("+ elliptic cone, impratio 10", base),
        ("+ noslip_iterations 10", replace(base, noslip_iterations=10)),
    ]
    lines.append("  settings at time step 2 ms (Euler, condim 3, friction 2, Newton):")
    for name, physics in study:
        eq, en, _ = errors(replace(physics, timestep=0.002))
        lines.append(f"    {name:<86} q {eq * 1e3:6.2f} mm, n {en * 1e3:6.2f} mm")
    # The sweep uses the elliptic cone and stiff contacts without noslip (noslip costs ~20 %
    # per step and, with the elliptic cone, does not change the result).
    sweep_physics = base
    lines.append("  time step sweep (elliptic cone, impratio 10, stiff contacts, Euler):")
    chosen = None
    best = None
    for step in MUJOCO_STEPS:
        eq, en, vehicle = errors(replace(sweep_physics, timestep=step))
        ok = max(eq, en) <= MUJOCO_LIMIT
        lines.append(f"    dt = {step * 1e3:6.2f} ms: q {eq * 1e3:6.2f} mm, n {en * 1e3:6.2f} mm"
                     f"{'  <= 5 mm' if ok else ''}")
        if best is None or max(eq, en) < best[0]:
            best = (max(eq, en), step, eq, vehicle)
        if ok and chosen is None:
            chosen = (step, eq, en, vehicle)
    if chosen is None:
        lines.append(f"  no step reached 5 mm; best {best[0] * 1e3:.2f} mm at {best[1] * 1e3:g} ms"
                     " (timed there)")
        chosen = (best[1], best[2], best[0], best[3])
    step, eq, en, vehicle = chosen
    return lines, MujocoBench(vehicle, step, eq, en)


class MujocoBench:
    """MuJoCo at the chosen step, timed two ways (native ``rollout`` and a Python loop over
    ``mj_step``); its row takes the faster."""

    def __init__(self, vehicle, step: float, error_q: float, error_n: float):
        self.vehicle, self.step, self.error_q, self.error_n = vehicle, step, error_q, error_n
        self.rollout: list[float] = []
        self.loop: list[float] = []

    def once(self) -> None:
        self.rollout.append(self.vehicle.time_rollout(TAU, T_END))
        self.loop.append(self.vehicle.time_loop(TAU, T_END))

    def finish(self) -> tuple[Timing, str]:
        native, loop = min(self.rollout), min(self.loop)
        use_rollout = native <= loop
        steps = self.vehicle.steps(T_END)
        timing = Timing(f"MuJoCo dt {self.step * 1e3:g} ms", "exact",
                        self.rollout if use_rollout else self.loop, error=self.error_q,
                        note=f"{steps} steps, "
                             f"{'native rollout' if use_rollout else 'Python mj_step loop'}")
        same = float(np.hypot(*(self.vehicle.loop_end - self.vehicle.rollout_end)))
        line = (f"MuJoCo timed at dt = {self.step * 1e3:g} ms, the largest step within 5 mm "
                f"(q {self.error_q * 1e3:.2f} mm, n {self.error_n * 1e3:.2f} mm): native rollout "
                f"{native / T_END * 1e3:.3f} ms per simulated s, Python loop over mj_step "
                f"{loop / T_END * 1e3:.3f} ms (same end point to {same:.1e} m); q moved "
                f"{self.vehicle.settle_drift():.1e} m while the vehicle settled on the floor")
        return timing, line


# ---------------------------------------------------------------------------------------------
# Report


def table(rows: list[Timing], library: dict[str, Timing]) -> list[str]:
    """The timing table: per simulated second, × real time, ratio to the ttmr library row of
    the same model, accuracy."""
    header = (f"{'run':<46} {'model':<6} {'best us/sim-s':>14} {'median':>10} "
              f"{'x real time':>12} {'/ ttmr lib':>10} {'q error (m)':>12}  note")
    out = [header, "-" * len(header)]
    for r in rows:
        per_s = r.best / T_END
        ratio = r.best / library[r.model].best
        error = f"{r.error:.1e}" if r.error is not None else "-"
        out.append(f"{r.label:<46} {r.model:<6} {per_s * 1e6:14.1f} {r.median / T_END * 1e6:10.1f} "
                   f"{1.0 / per_s:12.0f} {ratio:10.2f} {error:>12}  {r.note}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=25,
                        help="timing rounds (best of; default 25)")
    parser.add_argument("--ttmr", help="path of the ttmr binary (default: $TTMR_BIN or cargo's)")
    args = parser.parse_args()
    started = time.perf_counter()
    m = machine()
    binary = find_ttmr(args.ttmr)
    import scipy  # noqa: PLC0415

    print(f"machine: {m['cpu']}, {m['cores']} logical cores, load average at start "
          f"{m['load'][0]:.2f} {m['load'][1]:.2f} {m['load'][2]:.2f}; Python {m['python']}, "
          f"NumPy {np.__version__}, SciPy {scipy.__version__}; ttmr binary {binary}", flush=True)
    print(f"problem: paper-fixed-casters from rest, tau = {list(TAU)} N·m for {T_END:g} s\n",
          flush=True)

    with tempfile.TemporaryDirectory(prefix="ttmr-compare-") as tmp:
        work = Path(tmp)
        # 1. Agreement, then the accuracy references.
        paper_ref, agreement = check_agreement(binary, work)
        exact_ref = run_cli(binary, scenario("exact", "dopri5", 0.001, 1000.0, TIGHT),
                            work).columns
        print()
        # 2. MuJoCo: settings and time step.
        mujoco_lines, mujoco = mujoco_study(exact_ref)
        print("\n".join(mujoco_lines) + "\n", flush=True)

        # 3. Timing, round robin.
        print(f"timing: {args.repeats} rounds ...", flush=True)
        dp5 = f"rtol {TOL[0]:g}"
        cli = {
            "paper_dp5": CliBench(binary, scenario("paper", "dopri5", 0.1, 10.0), work,
                                  f"ttmr DP5 ({dp5}, dt 0.1 s) library", "paper"),
            "paper_tick": CliBench(binary, scenario("paper", "dopri5", T_END, 1.0 / T_END), work,
                                   f"ttmr DP5 ({dp5}, one tick) library", "paper"),
            "paper_rk4": CliBench(binary, scenario("paper", "rk4", 0.001, 10.0), work,
                                  "ttmr RK4 1 kHz library", "paper"),
            "exact_dp5": CliBench(binary, scenario("exact", "dopri5", 0.1, 10.0), work,
                                  f"ttmr exact DP5 ({dp5}, dt 0.1 s) library", "exact"),
            "exact_rk4": CliBench(binary, scenario("exact", "rk4", 0.001, 10.0), work,
                                  "ttmr exact RK4 1 kHz library", "exact"),
        }
        cli["exact_rk4_coarse"] = CliBench(binary, scenario("exact", "rk4", 0.1, 10.0), work,
                                           "ttmr exact RK4 dt 100 ms library", "exact")
        if mujoco:
            cli["exact_same_step"] = CliBench(
                binary, scenario("exact", "rk4", mujoco.step, 10.0), work,
                f"ttmr exact RK4 dt {mujoco.step * 1e3:g} ms library", "exact")
        sp = ScipyBench()
        py = PythonBench(scenario("paper", "dopri5", 0.1, 10.0))
        benches = [sp.once] + [b.once for b in cli.values()]
        if mujoco:
            benches.append(mujoco.once)
        if py.ttmr:
            benches += [py.once, py.once]  # cheap: two per round
        round_robin(benches, args.repeats)

    refs = {"paper": paper_ref, "exact": exact_ref}
    lib = {k: b.finish(refs[b.library.model]) for k, b in cli.items()}
    lib["paper_tick"].note += f", dt = t_end = {T_END:g} s: no restarts, 2 samples"
    lib["exact_rk4_coarse"].note += ": one step per output sample (10 Hz)"
    process = cli["paper_dp5"].process
    process.label = f"ttmr CLI process (DP5 {dp5})"
    process.note = "ttmr run: parse, simulate, write CSV + SVGs"
    rows = [sp.finish(paper_ref), lib["paper_dp5"], lib["paper_tick"], lib["paper_rk4"],
            lib["exact_dp5"], lib["exact_rk4"]]
    if mujoco:
        rows.append(lib["exact_same_step"])
    rows.append(lib["exact_rk4_coarse"])
    mujoco_timing = None
    if mujoco:
        lib["exact_same_step"].note += ": MuJoCo's step"
        mujoco_timing, mujoco_line = mujoco.finish()
        rows.append(mujoco_timing)
    rows.append(process)
    if py.ttmr:
        rows += [py.finish(cli["paper_dp5"]), py.warm]

    print(f"\ntimes per simulated second: best and median of {args.repeats} rounds "
          f"({2 * args.repeats} runs for Python); '/ ttmr lib' = best time / best time of the "
          "ttmr DP5 (dt 0.1 s) library row of the same model; q error = max distance of q from "
          "the rtol-1e-12 ttmr run of that model")
    print("\n".join(table(rows, {"paper": lib["paper_dp5"], "exact": lib["exact_dp5"]})))
    print()
    print(py.message)
    if mujoco:
        print(mujoco_line)
    print(f"SciPy vs ttmr agreement: {agreement[2].strip()}")
    scipy_ratio = rows[0].best / lib["paper_dp5"].best
    tick_ratio = rows[0].best / lib["paper_tick"].best
    print(f"target >= 1000x the SciPy baseline: SciPy RK45 / ttmr DP5 at {dp5} = "
          f"{scipy_ratio:.0f}x (one tick: {tick_ratio:.0f}x) -> "
          f"{'holds' if scipy_ratio >= 1000 else 'does NOT hold'}")
    # Issue 16: an open-loop schedule integrates from change to change (one restart here).
    total, ticks = cli["paper_dp5"].evaluations()
    scipy_evals = sp.sol.nfev
    print(f"target <= 1.5x SciPy RK45's f-evals at {dp5}: ttmr DP5 (dt 0.1 s) {total} "
          f"({total - ticks} integrating, {ticks} for the ticks' decisions) / {scipy_evals} = "
          f"{total / scipy_evals:.2f}x -> {'holds' if total <= 1.5 * scipy_evals else 'does NOT hold'}")
    print(f"target >= 250x SciPy RK45 in wall time (dt 0.1 s), the CLI's library time (the "
          f"first run of a fresh process): {scipy_ratio:.0f}x -> "
          f"{'holds' if scipy_ratio >= 250 else 'does NOT hold'}")
    if py.ttmr:
        # SciPy is timed in one process, best of its rounds; so is this row.
        warm_ratio = rows[0].best / py.warm.best
        print(f"  the same run repeated in one process, as SciPy is timed (ttmr.run's "
              f"wall_time_s): {warm_ratio:.0f}x -> "
              f"{'holds' if warm_ratio >= 250 else 'does NOT hold'}")
    if mujoco_timing:
        default_ratio = mujoco_timing.best / lib["exact_dp5"].best
        print(f"target >= 30x MuJoCo at equal or better accuracy (MuJoCo "
              f"{mujoco_timing.error:.1e} m): MuJoCo / ttmr exact DP5 at {dp5} "
              f"({lib['exact_dp5'].error:.1e} m) = {default_ratio:.0f}x -> "
              f"{'holds' if default_ratio >= 30 else 'does NOT hold'}")
        candidates = [lib[k] for k in ("exact_dp5", "exact_rk4", "exact_same_step",
                                       "exact_rk4_coarse") if lib[k].error <= mujoco_timing.error]
        fastest = min(candidates, key=lambda r: r.best)
        ratio = mujoco_timing.best / fastest.best
        print(f"  against the fastest ttmr exact row at least as accurate, "
              f"{fastest.label.replace(' library', '')} ({fastest.error:.1e} m): {ratio:.0f}x -> "
              f"{'holds' if ratio >= 30 else 'does NOT hold'}; at MuJoCo's own step "
              f"(ttmr RK4 dt {mujoco.step * 1e3:g} ms): "
              f"{mujoco_timing.best / lib['exact_same_step'].best:.0f}x")
    end = os.getloadavg()
    print(f"load average at end {end[0]:.2f} {end[1]:.2f} {end[2]:.2f}; harness ran "
          f"{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
