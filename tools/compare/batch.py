#!/usr/bin/env python3
"""Batch throughput per core: ttmr's ``run_batch`` against numba transcriptions of the same model.

    pip install -r tools/compare/requirements-batch.txt      # numpy, scipy, numba
    pip install target/wheels/ttmr-*.whl                      # the wheel of this checkout
    python3 tools/compare/batch.py [--shape runs|mppi] [--vehicles N] [--repeats 5]

The batch (issue 16, "the scalar path must win too"): N vehicles, the ``paper-fixed-casters``
preset with the ``paper`` dynamics (swivel disturbance on), each from rest under its own constant
wheel torques τ = [2.0, 2.2] · (1 + 0.2 (u − ½)), u uniform (seed 0). Two shapes:

- ``--shape runs`` (the default): 1,000 vehicles, RK4 at 1 ms for 4 s, recorded at 100 Hz;
- ``--shape mppi``: what one MPPI cycle rolls out, 1,024 vehicles × 100 RK4 steps of 20 ms
  (a 2 s horizon), every step's state kept (a planner's cost reads each one); MuJoCo and ttmr's
  exact model at the same 20 ms, and ttmr's ``Stepper.rollouts`` (one stepper, the batch's
  torques as an array (1024, 100, 2)), on one and two threads.

Rows, all on one core unless said:

- **ttmr run_batch** (``threads=1``), recording at 100 Hz like the harness, and recording only
  the end (``rate_hz = 0.25``);
- **numba @njit**, a plain scalar transcription of ``scipy_model.PaperModel.rhs`` (the model's
  constants as globals, compiled in) with an RK4 loop over the batch, storing the state at
  100 Hz; and the same with every vehicle's parameters passed at run time (an array per
  vehicle: what a Monte-Carlo study over parameters needs);
- **numba prange** on two threads, for scaling;
- **JAX** (when installed: ``pip install -r tools/compare/requirements-jacobians.txt``):
  ``jit(vmap(...))`` of the same right-hand side in ``jax.numpy``, float64, RK4 in a ``lax.scan``
  that stores the 100 Hz samples, on the CPU; one call for the whole batch;
- **MuJoCo** (when installed: ``pip install -r tools/compare/requirements.txt``):
  ``mujoco.rollout`` of the whole batch (one initial state, each vehicle's torques) through
  ``mujoco_model.py``, at the harness's step (10 ms, the largest within 5 mm of ttmr's exact
  model), on one thread, against ``ttmr run_batch`` of the *exact* model by RK4 at the same 10 ms
  and at 100 ms (the harness's largest ttmr step, still far inside MuJoCo's 5 mm).

Before anything is timed, every numba and JAX row's state at every 100 Hz sample must agree with
ttmr's to 1e-6 (the same RK4 on two transcriptions of one model: they agree to rounding). MuJoCo
cannot: its rolling constraints are soft contacts, so its check is the harness's accuracy limit,
q and n within 5 mm of ttmr's exact model at the end of every run, and its row is compared per
simulated vehicle-second rather than per step. JIT compilation
is excluded (a warm-up call first). Times are the best and the median of ``--repeats`` rounds,
round robin; the table gives ns per vehicle-step (one RK4 step of one vehicle).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import scipy_model  # noqa: E402
from run import MUJOCO_LIMIT, T_END, scenario  # noqa: E402

try:
    import numba
    from numba import njit, prange
except ImportError as error:  # pragma: no cover - reported, not hidden
    sys.exit(f"numba is not installed ({error}): pip install -r tools/compare/requirements-batch.txt")

BASE_TAU = (2.0, 2.2)  # N·m
AGREEMENT = 1e-6


@dataclass(frozen=True)
class Shape:
    """A batch's shape: vehicles, RK4 step and length, recording, and the coarser steps of the
    MuJoCo comparison."""

    vehicles: int
    dt: float  # s: RK4 step and control tick
    t_end: float  # s
    every: int  # steps per recorded sample
    mujoco_dt: float  # s: MuJoCo's step, and ttmr's exact model at the same step
    coarse_dt: float | None  # s: ttmr's exact model at a larger step still (None: no row)

    @property
    def steps(self) -> int:
        return int(round(self.t_end / self.dt))


SHAPES = {
    # The harness's runs (run.py): MuJoCo at 10 ms, the largest step within 5 mm, and ttmr's
    # largest timed step, 100 ms.
    "runs": Shape(1000, 1e-3, T_END, 10, 0.01, 0.1),
    # One MPPI cycle of issue 16's size: 1,024 samples x 2 s at 20 ms, every state kept.
    "mppi": Shape(1024, 0.02, 2.0, 1, 0.02, None),
}

# The model's constants, computed once as scipy_model does (globals: numba compiles them in).
_MODEL = scipy_model.PaperModel(BASE_TAU)
_P = _MODEL.p
R_PN, R_QP, D_CW = _P.r_pn, _P.r_qp, _P.d_cw
M_T, I_T, E_T, M_R, I_R = _MODEL.m_t, _MODEL.I_t, _MODEL.e_t, _MODEL.m_r, _MODEL.I_r
M_B_R_QCM = _P.m_B * _P.r_qcm
M_CW, RHO_H, W_Q = _P.m_cw, _P.rho_h, _P.w_q
(A1, B1), (A2, B2) = _P.casters()

# Per-vehicle parameter vector of the run-time variant, in this order.
PARAMETERS = ("r_pn", "r_qp", "d_cw", "m_t", "I_t", "e_t", "m_r", "I_r", "m_B_r_qcm", "m_cw",
              "a1", "b1", "a2", "b2", "tau_force", "tau_moment")


def parameter_vector(tau: tuple[float, float]) -> np.ndarray:
    """The run-time parameters of one vehicle (``PARAMETERS``), B̄τ folded in."""
    force = (tau[0] + tau[1]) / RHO_H
    moment = W_Q / 2.0 * (tau[1] - tau[0]) / RHO_H
    return np.array([R_PN, R_QP, D_CW, M_T, I_T, E_T, M_R, I_R, M_B_R_QCM, M_CW,
                     A1, B1, A2, B2, force, moment])


@njit(cache=False, inline="always")
def _rhs(y, out, p):
    """``scipy_model.PaperModel.rhs``, scalar, parameters in ``p`` (``PARAMETERS``)."""
    R, r, d = p[0], p[1], p[2]
    m_t, I_t, e_t, m_r, I_r, mb_rcm, m_cw = p[3], p[4], p[5], p[6], p[7], p[8], p[9]
    theta_n, theta_q, v, w = y[2], y[3], y[6], y[7]
    delta = theta_n - theta_q
    s, c = math.sin(delta), math.cos(delta)
    v_n = c * v - r * s * w
    thetadot_n = -(s * v + r * c * w) / R
    deltadot = thetadot_n - w
    k = I_t / (R * R)
    M11 = m_r + m_t * c * c + k * s * s
    M12 = r * s * c * (k - m_t)
    M22 = I_r + r * r * (m_t * s * s + k * c * c)
    nv1 = (deltadot * (v * s * c * (k - m_t) - w * r * (m_t * c * c + k * s * s))
           + e_t * r * w * thetadot_n / R - mb_rcm * w * w)
    nv2 = (deltadot * r * (v * (m_t * s * s + k * c * c) - w * r * s * c * (k - m_t))
           - e_t * r * thetadot_n * v / R + mb_rcm * w * v)
    td1 = 0.0
    td2 = 0.0
    for i in range(2):
        a, b = p[10 + 2 * i], p[11 + 2 * i]
        alpha = y[4 + i] - theta_n
        sa, ca = math.sin(alpha), math.cos(alpha)
        rate = (-v * ((R * c + b * s) * sa + a * s * ca)
                + w * r * ((R * s - b * c) * sa - a * c * ca)) / (d * R)
        out[4 + i] = rate
        f = m_cw * d * rate * rate / R
        td1 += f * ((R * c + b * s) * ca - a * s * sa)
        td2 += f * r * ((b * c - R * s) * ca - a * c * sa)
    f1 = p[14] - nv1 - td1
    f2 = p[15] - nv2 - td2
    det = M11 * M22 - M12 * M12
    out[0] = math.cos(theta_n) * v_n
    out[1] = math.sin(theta_n) * v_n
    out[2] = thetadot_n
    out[3] = w
    out[6] = (M22 * f1 - M12 * f2) / det
    out[7] = (M11 * f2 - M12 * f1) / det


@njit(cache=False, inline="always")
def _rhs_compiled(y, out, force, moment):
    """``_rhs`` with the model's constants compiled in; only B̄τ per vehicle."""
    R, r, d = R_PN, R_QP, D_CW
    theta_n, theta_q, v, w = y[2], y[3], y[6], y[7]
    delta = theta_n - theta_q
    s, c = math.sin(delta), math.cos(delta)
    v_n = c * v - r * s * w
    thetadot_n = -(s * v + r * c * w) / R
    deltadot = thetadot_n - w
    k = I_T / (R * R)
    M11 = M_R + M_T * c * c + k * s * s
    M12 = r * s * c * (k - M_T)
    M22 = I_R + r * r * (M_T * s * s + k * c * c)
    nv1 = (deltadot * (v * s * c * (k - M_T) - w * r * (M_T * c * c + k * s * s))
           + E_T * r * w * thetadot_n / R - M_B_R_QCM * w * w)
    nv2 = (deltadot * r * (v * (M_T * s * s + k * c * c) - w * r * s * c * (k - M_T))
           - E_T * r * thetadot_n * v / R + M_B_R_QCM * w * v)
    td1 = 0.0
    td2 = 0.0
    for i in range(2):
        a = A1 if i == 0 else A2
        b = B1 if i == 0 else B2
        alpha = y[4 + i] - theta_n
        sa, ca = math.sin(alpha), math.cos(alpha)
        rate = (-v * ((R * c + b * s) * sa + a * s * ca)
                + w * r * ((R * s - b * c) * sa - a * c * ca)) / (d * R)
        out[4 + i] = rate
        f = M_CW * d * rate * rate / R
        td1 += f * ((R * c + b * s) * ca - a * s * sa)
        td2 += f * r * ((b * c - R * s) * ca - a * c * sa)
    f1 = force - nv1 - td1
    f2 = moment - nv2 - td2
    det = M11 * M22 - M12 * M12
    out[0] = math.cos(theta_n) * v_n
    out[1] = math.sin(theta_n) * v_n
    out[2] = thetadot_n
    out[3] = w
    out[6] = (M22 * f1 - M12 * f2) / det
    out[7] = (M11 * f2 - M12 * f1) / det


@njit(cache=False)
def _vehicle_compiled(y0, force, moment, dt, steps, every, samples):
    """One vehicle by RK4 (constants compiled in); its state every ``every`` steps."""
    y = y0.copy()
    k1, k2, k3, k4, z = (np.empty(8), np.empty(8), np.empty(8), np.empty(8), np.empty(8))
    samples[0, :] = y
    for step in range(steps):
        _rhs_compiled(y, k1, force, moment)
        for j in range(8):
            z[j] = y[j] + 0.5 * dt * k1[j]
        _rhs_compiled(z, k2, force, moment)
        for j in range(8):
            z[j] = y[j] + 0.5 * dt * k2[j]
        _rhs_compiled(z, k3, force, moment)
        for j in range(8):
            z[j] = y[j] + dt * k3[j]
        _rhs_compiled(z, k4, force, moment)
        for j in range(8):
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if (step + 1) % every == 0:
            samples[(step + 1) // every, :] = y


@njit(cache=False)
def _vehicle(y0, p, dt, steps, every, samples):
    """One vehicle by RK4, parameters at run time; its state every ``every`` steps."""
    y = y0.copy()
    k1, k2, k3, k4, z = (np.empty(8), np.empty(8), np.empty(8), np.empty(8), np.empty(8))
    samples[0, :] = y
    for step in range(steps):
        _rhs(y, k1, p)
        for j in range(8):
            z[j] = y[j] + 0.5 * dt * k1[j]
        _rhs(z, k2, p)
        for j in range(8):
            z[j] = y[j] + 0.5 * dt * k2[j]
        _rhs(z, k3, p)
        for j in range(8):
            z[j] = y[j] + dt * k3[j]
        _rhs(z, k4, p)
        for j in range(8):
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if (step + 1) % every == 0:
            samples[(step + 1) // every, :] = y


@njit(cache=False)
def batch_compiled(y0, forces, moments, dt, steps, every, out):
    """The batch with the constants compiled in, serially."""
    for i in range(forces.shape[0]):
        _vehicle_compiled(y0, forces[i], moments[i], dt, steps, every, out[i])


@njit(cache=False)
def batch_runtime(y0, parameters, dt, steps, every, out):
    """The batch with each vehicle's parameters at run time, serially."""
    for i in range(parameters.shape[0]):
        _vehicle(y0, parameters[i], dt, steps, every, out[i])


@njit(cache=False, parallel=True)
def batch_prange(y0, parameters, dt, steps, every, out):
    """``batch_runtime`` with the vehicles spread over numba's threads."""
    for i in prange(parameters.shape[0]):
        _vehicle(y0, parameters[i], dt, steps, every, out[i])


def jax_batch(dt: float, steps: int, every: int):
    """``jit(vmap(...))`` of one vehicle by RK4 in ``jax.numpy`` (float64), parameters at run
    time, ``steps`` steps of ``dt``, the state every ``every`` steps; ``None`` when JAX is not
    installed."""
    # One core, like the other single-thread rows (XLA would spread the vmap over all cores).
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                                       "intra_op_parallelism_threads=1")
    try:
        import jax  # noqa: PLC0415
    except ImportError:
        return None
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp  # noqa: PLC0415

    def rhs(y, p):
        R, r, d = p[0], p[1], p[2]
        m_t, I_t, e_t, m_r, I_r, mb_rcm, m_cw = p[3], p[4], p[5], p[6], p[7], p[8], p[9]
        theta_n, theta_q, v, w = y[2], y[3], y[6], y[7]
        delta = theta_n - theta_q
        s, c = jnp.sin(delta), jnp.cos(delta)
        v_n = c * v - r * s * w
        thetadot_n = -(s * v + r * c * w) / R
        deltadot = thetadot_n - w
        k = I_t / (R * R)
        M11 = m_r + m_t * c * c + k * s * s
        M12 = r * s * c * (k - m_t)
        M22 = I_r + r * r * (m_t * s * s + k * c * c)
        nv1 = (deltadot * (v * s * c * (k - m_t) - w * r * (m_t * c * c + k * s * s))
               + e_t * r * w * thetadot_n / R - mb_rcm * w * w)
        nv2 = (deltadot * r * (v * (m_t * s * s + k * c * c) - w * r * s * c * (k - m_t))
               - e_t * r * thetadot_n * v / R + mb_rcm * w * v)
        a, b = jnp.stack([p[10], p[12]]), jnp.stack([p[11], p[13]])
        alpha = y[4:6] - theta_n
        sa, ca = jnp.sin(alpha), jnp.cos(alpha)
        rate = (-v * ((R * c + b * s) * sa + a * s * ca)
                + w * r * ((R * s - b * c) * sa - a * c * ca)) / (d * R)
        f = m_cw * d * rate * rate / R
        td1 = jnp.sum(f * ((R * c + b * s) * ca - a * s * sa))
        td2 = jnp.sum(f * r * ((b * c - R * s) * ca - a * c * sa))
        f1 = p[14] - nv1 - td1
        f2 = p[15] - nv2 - td2
        det = M11 * M22 - M12 * M12
        return jnp.stack([jnp.cos(theta_n) * v_n, jnp.sin(theta_n) * v_n, thetadot_n, w,
                          rate[0], rate[1], (M22 * f1 - M12 * f2) / det,
                          (M11 * f2 - M12 * f1) / det])

    def rk4(y, p):
        k1 = rhs(y, p)
        k2 = rhs(y + 0.5 * dt * k1, p)
        k3 = rhs(y + 0.5 * dt * k2, p)
        k4 = rhs(y + dt * k3, p)
        return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def vehicle(y0, p):
        def sample(y, _):
            y = jax.lax.fori_loop(0, every, lambda _, z: rk4(z, p), y)
            return y, y

        _, ys = jax.lax.scan(sample, y0, None, length=steps // every)
        return jnp.concatenate([y0[None, :], ys])

    run = jax.jit(jax.vmap(vehicle, in_axes=(None, 0)))
    return jax, lambda y0, parameters: run(y0, parameters).block_until_ready()


def mujoco_batch(taus: list[tuple[float, float]], dt: float, t_end: float):
    """``mujoco.rollout`` of the whole batch for ``t_end`` s at the step ``dt`` (one thread):
    MuJoCo and a callable that runs it and returns the end positions [x_q, y_q, x_n, y_n] of
    every vehicle; ``None`` when MuJoCo is not installed."""
    try:
        import mujoco  # noqa: PLC0415
        from mujoco import rollout  # noqa: PLC0415

        import mujoco_model  # noqa: PLC0415
    except ImportError:
        return None
    from dataclasses import replace  # noqa: PLC0415

    vehicle = mujoco_model.MujocoVehicle(replace(mujoco_model.Physics(), timestep=dt))
    m, d = vehicle.model, vehicle.data
    steps = vehicle.steps(t_end)
    control = np.repeat(np.asarray(taus, dtype=float)[:, None, :], steps, axis=1)
    initial = np.tile(vehicle.initial, (len(taus), 1))
    size = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    states = np.empty((len(taus), steps, size))

    def run() -> np.ndarray:
        vehicle.reset()
        rollout.rollout(m, d, initial, control, nstep=steps, state=states)
        ends = np.empty((len(taus), 4))
        for i in range(len(taus)):
            mujoco.mj_setState(m, d, states[i, -1], mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_kinematics(m, d)
            ends[i] = vehicle.positions()
        return ends

    return mujoco, run


STATE_COLUMNS = ("x_n", "y_n", "theta_n", "theta_q", "psi_1", "psi_2", "v_q", "omega_q")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shape", choices=sorted(SHAPES), default="runs",
                        help="runs: 1,000 x 4 s at 1 ms; mppi: 1,024 x 100 steps of 20 ms")
    parser.add_argument("--vehicles", type=int, help="default: the shape's")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    shape = SHAPES[args.shape]
    dt, t_end, every, steps_per_run = shape.dt, shape.t_end, shape.every, shape.steps
    try:
        import ttmr
    except ImportError as error:
        sys.exit(f"the ttmr package is not importable ({error}): install the wheel first")

    n = args.vehicles or shape.vehicles
    rng = np.random.default_rng(0)
    scale = 1.0 + 0.2 * (rng.random(n) - 0.5)
    taus = [(BASE_TAU[0] * float(f), BASE_TAU[1] * float(f)) for f in scale]
    parameters = np.array([parameter_vector(t) for t in taus])
    forces, moments = parameters[:, 14].copy(), parameters[:, 15].copy()
    y0 = scipy_model.initial_state()
    samples = steps_per_run // every + 1
    rate_hz = 1.0 / (every * dt)
    # The harness's scenario (run.py), each vehicle under its own torques.
    recorded = [ttmr.Scenario.from_toml(scenario("paper", "rk4", dt, rate_hz, tau=t, t_end=t_end))
                for t in taus]
    end_only = [ttmr.Scenario.from_toml(scenario("paper", "rk4", dt, 1.0 / t_end, tau=t,
                                                 t_end=t_end))
                for t in taus]

    # Agreement first (and the JIT compilation, not timed).
    out_compiled = np.empty((n, samples, 8))
    out_runtime = np.empty((n, samples, 8))
    out_prange = np.empty((n, samples, 8))
    batch_compiled(y0, forces, moments, dt, steps_per_run, every, out_compiled)
    batch_runtime(y0, parameters, dt, steps_per_run, every, out_runtime)
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    batch_prange(y0, parameters, dt, steps_per_run, every, out_prange)
    # ttmr's 100 Hz samples of every vehicle, (n, samples, 8): what every row must agree with.
    ttmr_samples = np.array([np.column_stack([np.asarray(result[c]) for c in STATE_COLUMNS])
                             for result in ttmr.run_batch(recorded, threads=1)])
    if ttmr_samples.shape != (n, samples, 8):
        sys.exit(f"ttmr recorded {ttmr_samples.shape}, expected {(n, samples, 8)}")
    worst = max(float(np.max(np.abs(out - ttmr_samples)))
                for out in (out_compiled, out_runtime, out_prange))
    print(f"agreement, {n} vehicles x {samples} samples x 8 states ({rate_hz:g} Hz): worst {worst:.2e} "
          f"(required <= {AGREEMENT:g}): {'AGREE' if worst <= AGREEMENT else 'DISAGREE'}")
    if not worst <= AGREEMENT:
        sys.exit(1)

    # Batch rollouts (the MPPI shape, every state kept): one Stepper of the harness's scenario,
    # each vehicle's torques held over every step of exactly dt (a run's step is the difference
    # of its tick times, equal to dt only to rounding).
    rollout_torques = None
    if every == 1:
        stepper = ttmr.Stepper(recorded[0])
        rollout_torques = np.repeat(np.asarray(taus)[:, None, :], steps_per_run, axis=1)
        _, rolled = stepper.rollouts(torque=rollout_torques, threads=1)
        worst_rolled = float(np.max(np.abs(rolled - ttmr_samples)))
        print(f"agreement, ttmr Stepper.rollouts against ttmr run_batch: worst {worst_rolled:.2e} "
              f"(required <= {AGREEMENT:g}): {'AGREE' if worst_rolled <= AGREEMENT else 'DISAGREE'}")
        if not worst_rolled <= AGREEMENT:
            sys.exit(1)

    jax_run = jax_batch(dt, steps_per_run, every)
    if jax_run is None:
        print("JAX not installed: its row is skipped (pip install -r "
              "tools/compare/requirements-jacobians.txt)")
    else:
        jax, jax_call = jax_run
        out_jax = np.asarray(jax_call(y0, parameters))  # compiles, not timed
        worst_jax = float(np.max(np.abs(out_jax - ttmr_samples)))
        print(f"agreement, JAX {jax.__version__} against ttmr: worst {worst_jax:.2e} (required "
              f"<= {AGREEMENT:g}): {'AGREE' if worst_jax <= AGREEMENT else 'DISAGREE'}")
        if not worst_jax <= AGREEMENT:
            sys.exit(1)

    def end_positions(scenarios) -> np.ndarray:
        """[x_q, y_q, x_n, y_n] of every run at its end."""
        return np.array([[np.asarray(r[c])[-1] for c in ("x_q", "y_q", "x_n", "y_n")]
                         for r in ttmr.run_batch(scenarios, threads=1)])

    mujoco_dt, coarse_dt = shape.mujoco_dt, shape.coarse_dt
    mujoco_run = mujoco_batch(taus, mujoco_dt, t_end)
    exact = [ttmr.Scenario.from_toml(scenario("exact", "rk4", mujoco_dt, 1.0 / t_end, tau=t,
                                              t_end=t_end))
             for t in taus]
    exact_ends = end_positions(exact)
    if mujoco_run is None:
        print("MuJoCo not installed: its row is skipped (pip install -r "
              "tools/compare/requirements.txt)")
    else:
        mujoco, mujoco_call = mujoco_run
        ends = mujoco_call()
        miss = float(np.max(np.hypot(ends[:, 0::2] - exact_ends[:, 0::2],
                                     ends[:, 1::2] - exact_ends[:, 1::2])))
        print(f"MuJoCo {mujoco.__version__} at {mujoco_dt * 1e3:g} ms against ttmr exact (RK4 at "
              f"{mujoco_dt * 1e3:g} ms), q and n at {t_end:g} s: worst {miss * 1e3:.2f} mm "
              f"(required <= {MUJOCO_LIMIT * 1e3:g} mm): "
              f"{'WITHIN' if miss <= MUJOCO_LIMIT else 'OUTSIDE'}")
        if not miss <= MUJOCO_LIMIT:
            sys.exit(1)
    # ttmr's exact model at the largest step the harness times (run.py: 1.5e-7 m there), its
    # distance from the 10 ms runs checked here.
    coarse = []
    if coarse_dt is not None:
        coarse = [ttmr.Scenario.from_toml(scenario("exact", "rk4", coarse_dt, 1.0 / t_end, tau=t,
                                                   t_end=t_end))
                  for t in taus]
        coarse_ends = end_positions(coarse)
        print(f"ttmr exact RK4 at {coarse_dt * 1e3:g} ms against {mujoco_dt * 1e3:g} ms, q and n "
              f"at {t_end:g} s: worst {float(np.max(np.abs(coarse_ends - exact_ends))):.1e} m")

    def time_it(call) -> callable:
        times: list[float] = []

        def once() -> None:
            start = time.perf_counter()
            call()
            times.append(time.perf_counter() - start)

        once.times = times
        return once

    record_row = f"ttmr run_batch, 1 thread, {rate_hz:g} Hz record"
    rows = {
        record_row: time_it(
            lambda: ttmr.run_batch(recorded, threads=1)),
        "ttmr run_batch, 1 thread, end only": time_it(
            lambda: ttmr.run_batch(end_only, threads=1)),
        "numba @njit, constants compiled in": time_it(
            lambda: batch_compiled(y0, forces, moments, dt, steps_per_run, every, out_compiled)),
        "numba @njit, parameters at run time": time_it(
            lambda: batch_runtime(y0, parameters, dt, steps_per_run, every, out_runtime)),
        f"ttmr run_batch, 2 threads, {rate_hz:g} Hz record": time_it(
            lambda: ttmr.run_batch(recorded, threads=2)),
        "numba prange, 2 threads": time_it(
            lambda: batch_prange(y0, parameters, dt, steps_per_run, every, out_prange)),
    }
    if rollout_torques is not None:
        for threads in (1, 2):
            rows[f"ttmr Stepper.rollouts, {threads} thread{'s' * (threads > 1)}"] = time_it(
                lambda threads=threads: stepper.rollouts(torque=rollout_torques, threads=threads))
    step_of = dict.fromkeys(rows, dt)
    if jax_run is not None:
        rows["JAX jit(vmap), one intra-op thread"] = time_it(lambda: jax_call(y0, parameters))
        step_of["JAX jit(vmap), one intra-op thread"] = dt
    exact_row = f"ttmr run_batch exact, RK4 {mujoco_dt * 1e3:g} ms, 1 thread"
    rows[exact_row] = time_it(lambda: ttmr.run_batch(exact, threads=1))
    step_of[exact_row] = mujoco_dt
    if coarse:
        coarse_row = f"ttmr run_batch exact, RK4 {coarse_dt * 1e3:g} ms, 1 thread"
        rows[coarse_row] = time_it(lambda: ttmr.run_batch(coarse, threads=1))
        step_of[coarse_row] = coarse_dt
    if mujoco_run is not None:
        mujoco_row = f"MuJoCo rollout {mujoco_dt * 1e3:g} ms, 1 thread"
        rows[mujoco_row] = time_it(mujoco_call)
        step_of[mujoco_row] = mujoco_dt
    for _ in range(args.repeats):
        for once in rows.values():
            once()

    cpu = "unknown CPU"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    print(f"machine: {cpu}, {os.cpu_count()} logical cores; numba {numba.__version__}, "
          f"NumPy {np.__version__}, ttmr {getattr(ttmr, '__version__', '?')}")
    print(f"batch ({args.shape}): {n} vehicles x {steps_per_run} RK4 steps of {dt * 1e3:g} ms; "
          f"best and median of "
          f"{args.repeats} rounds, ns per vehicle-step")
    reference = min(rows[record_row].times)
    print("(rows marked * take other steps: their ns are per their own step; compare them "
          "per simulated vehicle-second, the last column)")
    print(f"{'row':<46} {'best':>8} {'median':>8} {'/ ttmr 1 thread':>16} {'us/vehicle-s':>13}")
    for label, once in rows.items():
        best, median = min(once.times), statistics.median(once.times)
        steps = n * int(round(t_end / step_of[label]))
        mark = " *" if step_of[label] != dt else ""
        print(f"{label + mark:<46} {best / steps * 1e9:8.1f} {median / steps * 1e9:8.1f} "
              f"{best / reference:16.2f} {best / (n * t_end) * 1e6:13.2f}")


if __name__ == "__main__":
    main()
