"""An MJCF model of the ttmr tractor-trailer (``paper-fixed-casters``) for MuJoCo.

Bodies, masses and inertias are those of ``crates/ttmr-core/src/vehicle.rs`` (the defaults that
``scipy_model.Params`` also uses), arranged as a physics engine needs them:

* ``robot``: free joint; its frame origin is q (midpoint of the driving axle) at axle height;
  body mass m_B at r_qcm ahead of q with yaw inertia I_q^z;
* ``wheel_left`` / ``wheel_right``: driving wheels at q ± (w_q/2) e_q⊥, hinge about the axle,
  mass m_h, inertia (I_h^z, I_h^y, I_h^z), a sphere of radius ρ_h touching the floor; a motor on
  each hinge applies the wheel torque τ_left / τ_right (the reaction acts on the robot body);
* ``trailer``: child of the robot, hinged about the vertical at the hitch p = q − r_qp e_q;
  mass m_n at r_ncm ahead of n = p − r_pn e_n with yaw inertia I_n^z; site ``n`` marks n;
* ``fixed_left`` / ``fixed_right``: unpowered wheels at n ± (w_n/2) e_n⊥ (mass m_w, inertia
  (I_w^z, I_w^y, I_w^z), sphere of radius ρ_w);
* ``caster_1`` (front left) / ``caster_2`` (front right): one body per caster wheel, with two
  joints applied in order: the swivel hinge about the vertical at the kingpin (l, ±w_n/2) from
  n, then the wheel's spin hinge at the wheel centre, d_cw behind the kingpin; mass m_cw at the
  wheel centre, inertia (I_cw^z, I_cw^y, I_cw^z); the kingpin itself is massless, as in ttmr's
  ``exact`` variant.

The wheels are spheres on a plane with ``condim = 3``: sliding friction in both tangential
directions (no longitudinal or lateral slip while the friction is not saturated) and no
torsional or rolling friction, so a wheel can pivot about its contact point freely, as ttmr
assumes. The friction coefficient is far above what the run needs. Only wheel-floor contacts
exist. The out-of-plane inertias (roll, pitch) of the two bodies have no counterpart in the
planar model; they only matter through contact compliance.

What keeps MuJoCo from ttmr's ideal rolling constraints is that every contact is soft
(``solref``/``solimp``): the wheels sink into the floor (rolling radius slightly below ρ) and
the friction constraints allow a small creep velocity. Stiffer contacts than MuJoCo's defaults
are what matters (``run.py`` shows it: 8.5-9 mm with the defaults at any step, under 1 mm with
these); MuJoCo keeps the ``solref`` time constant at two steps or more, so at large steps the
contacts soften again. The elliptic cone with ``impratio`` 10 makes friction a little harder;
``noslip_iterations`` (a post-pass that removes the creep) changes nothing measurable on top.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import mujoco

from scipy_model import Params


@dataclass(frozen=True)
class ExactExtras:
    """Parameters the exact model adds to :class:`scipy_model.Params` (vehicle.rs defaults)."""

    rho_w: float = 0.1  # fixed-wheel radius
    I_wy: float = 0.01  # fixed-wheel spin inertia
    rho_cw: float = 0.0625  # caster wheel radius
    I_cwy: float = 2.5 * 0.0625**2 / 2.0  # caster wheel spin inertia
    I_cwz: float = 2.5 * 0.0625**2 / 4.0  # caster wheel yaw inertia


@dataclass(frozen=True)
class Physics:
    """MuJoCo solver settings (the knobs that decide how well the no-slip contacts hold)."""

    timestep: float = 1e-3
    integrator: str = "Euler"  # MuJoCo's default (semi-implicit); "implicitfast" gives the same here
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 0  # with the elliptic cone, noslip changes nothing here
    friction: float = 2.0
    solref: tuple[float, float] = (0.005, 1.0)  # MuJoCo's default: (0.02, 1)
    solimp: tuple[float, float, float] = (0.99, 0.999, 0.0005)  # default: (0.9, 0.95, 0.001)
    iterations: int = 100  # MuJoCo's default
    tolerance: float = 1e-8  # MuJoCo's default


def mjcf(physics: Physics = Physics(), p: Params = Params(), x: ExactExtras = ExactExtras()) -> str:
    """The MJCF text of the vehicle on a floor, robot q at the origin heading along +x."""
    f = lambda *v: " ".join(f"{float(e):.17g}" for e in v)  # noqa: E731
    # Robot and trailer roll/pitch inertias: boxes of the outline with a height of 0.3 m.
    robot_inertia = f(p.m_B * (0.5**2 + 0.3**2) / 12.0, p.m_B * (0.6**2 + 0.3**2) / 12.0, p.I_qz)
    trailer_inertia = f(p.m_n * (p.w_n**2 + 0.3**2) / 12.0, p.m_n * (p.l**2 + 0.3**2) / 12.0,
                        p.I_nz)
    caster_z = x.rho_cw - p.rho_h  # caster wheel centre height relative to the axle height
    caster_x = -p.r_pn + p.l - p.d_cw  # wheel centre (aligned caster) from the hitch p

    def wheel(name, pos, mass, inertia, radius):
        return (f'<body name="{name}" pos="{pos}">'
                f'<joint name="{name}_spin" type="hinge" axis="0 1 0"/>'
                f'<inertial pos="0 0 0" mass="{mass}" diaginertia="{inertia}"/>'
                f'<geom class="wheel" size="{radius}"/></body>')

    def caster(name, side):
        return (f'<body name="{name}" pos="{f(caster_x, side * p.w_n / 2.0, caster_z)}">'
                f'<joint name="{name}_swivel" type="hinge" axis="0 0 1" pos="{f(p.d_cw, 0, 0)}"/>'
                f'<joint name="{name}_spin" type="hinge" axis="0 1 0"/>'
                f'<inertial pos="0 0 0" mass="{p.m_cw}" diaginertia="{f(x.I_cwz, x.I_cwy, x.I_cwz)}"/>'
                f'<geom class="wheel" size="{x.rho_cw}"/></body>')

    return f"""
<mujoco model="ttmr-paper-fixed-casters">
  <option timestep="{physics.timestep}" integrator="{physics.integrator}" cone="{physics.cone}"
          impratio="{physics.impratio}" noslip_iterations="{physics.noslip_iterations}"
          iterations="{physics.iterations}" tolerance="{physics.tolerance}" solver="Newton"
          gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="wheel">
      <geom type="sphere" contype="0" conaffinity="1" condim="3"
            friction="{physics.friction} 0 0" solref="{f(*physics.solref)}"
            solimp="{f(*physics.solimp)}"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="50 50 0.1" contype="1" conaffinity="1"
          friction="{physics.friction} 0 0" solref="{f(*physics.solref)}"
          solimp="{f(*physics.solimp)}"/>
    <body name="robot" pos="0 0 {p.rho_h}">
      <freejoint name="robot_free"/>
      <inertial pos="{f(p.r_qcm, 0, 0)}" mass="{p.m_B}" diaginertia="{robot_inertia}"/>
      <site name="q" pos="0 0 0"/>
      {wheel("wheel_left", f(0, p.w_q / 2.0, 0), p.m_h, f(p.I_hz, p.I_hy, p.I_hz), p.rho_h)}
      {wheel("wheel_right", f(0, -p.w_q / 2.0, 0), p.m_h, f(p.I_hz, p.I_hy, p.I_hz), p.rho_h)}
      <body name="trailer" pos="{f(-p.r_qp, 0, 0)}">
        <joint name="hitch" type="hinge" axis="0 0 1"/>
        <inertial pos="{f(-p.r_pn + p.r_ncm, 0, 0)}" mass="{p.m_n}" diaginertia="{trailer_inertia}"/>
        <site name="n" pos="{f(-p.r_pn, 0, 0)}"/>
        {wheel("fixed_left", f(-p.r_pn, p.w_n / 2.0, x.rho_w - p.rho_h), p.m_w, f(p.I_wz, x.I_wy, p.I_wz), x.rho_w)}
        {wheel("fixed_right", f(-p.r_pn, -p.w_n / 2.0, x.rho_w - p.rho_h), p.m_w, f(p.I_wz, x.I_wy, p.I_wz), x.rho_w)}
        {caster("caster_1", 1.0)}
        {caster("caster_2", -1.0)}
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_left" joint="wheel_left_spin" gear="1"/>
    <motor name="tau_right" joint="wheel_right_spin" gear="1"/>
  </actuator>
</mujoco>
"""


class MujocoVehicle:
    """The compiled model with helpers to settle it on the floor and run a torque schedule."""

    def __init__(self, physics: Physics = Physics()):
        self.physics = physics
        self.model = mujoco.MjModel.from_xml_string(mjcf(physics))
        self.data = mujoco.MjData(self.model)
        self.q_site = self.model.site("q").id
        self.n_site = self.model.site("n").id
        self.initial = self._settled_state()

    def _settled_state(self, seconds: float = 0.3) -> np.ndarray:
        """The full physics state after letting the vehicle sink into its contacts at rest.

        The velocities are zeroed and the time reset, so runs start from rest on the floor.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.ctrl[:] = 0.0
        for _ in range(int(round(seconds / m.opt.timestep))):
            mujoco.mj_step(m, d)
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        return state

    def settle_drift(self) -> float:
        """Horizontal displacement of q during settling, m (should be negligible)."""
        self.reset()
        return float(np.hypot(*self.data.site_xpos[self.q_site][:2]))

    def reset(self) -> None:
        """Back to the settled state at t = 0."""
        mujoco.mj_setState(self.model, self.data, self.initial,
                           mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def positions(self) -> np.ndarray:
        """[x_q, y_q, x_n, y_n] from the current kinematics (``mj_kinematics``/``mj_forward``)."""
        q = self.data.site_xpos[self.q_site]
        n = self.data.site_xpos[self.n_site]
        return np.array([q[0], q[1], n[0], n[1]])

    def run(self, tau, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        """Constant torques ``tau`` for ``t_end`` s from the settled state.

        Returns the time after every step (from 0) and the positions [x_q, y_q, x_n, y_n] then.
        """
        m, d = self.model, self.data
        self.reset()
        d.ctrl[:] = tau
        steps = self.steps(t_end)
        times = np.arange(steps + 1) * m.opt.timestep
        out = np.empty((steps + 1, 4))
        out[0] = self.positions()
        for i in range(1, steps + 1):
            mujoco.mj_step(m, d)
            # mj_step leaves the kinematics (site_xpos) of the state before the step.
            mujoco.mj_kinematics(m, d)
            out[i] = self.positions()
        return times, out

    def steps(self, t_end: float) -> int:
        """Number of time steps in ``t_end`` s (which must be a whole multiple of the step)."""
        steps = int(round(t_end / self.model.opt.timestep))
        if abs(steps * self.model.opt.timestep - t_end) > 1e-9 * t_end:
            raise ValueError(f"t_end = {t_end} is not a whole multiple of the time step")
        return steps

    def time_loop(self, tau, t_end: float) -> float:
        """Wall time (s) of one run of ``t_end`` s stepped by a plain Python loop over
        ``mj_step`` (the usual way of driving MuJoCo from Python)."""
        m, d = self.model, self.data
        steps = self.steps(t_end)
        self.reset()
        d.ctrl[:] = tau
        step = mujoco.mj_step
        start = time.perf_counter()
        for _ in range(steps):
            step(m, d)
        elapsed = time.perf_counter() - start
        self.loop_end = d.qpos[:2].copy()  # the free joint's position is q
        return elapsed

    def time_rollout(self, tau, t_end: float) -> float:
        """Wall time (s) of one run of ``t_end`` s with MuJoCo's native ``rollout`` (the
        stepping loop in C, no Python per step)."""
        from mujoco import rollout

        m, d = self.model, self.data
        steps = self.steps(t_end)
        key = (steps, tuple(float(v) for v in tau))
        if getattr(self, "_rollout_key", None) != key:
            self._rollout_key = key
            self._control = np.tile(np.asarray(tau, dtype=float), (1, steps, 1))
            size = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            self._states = np.empty((1, steps, size))
        self.reset()
        start = time.perf_counter()
        rollout.rollout(m, d, self.initial[None, :], self._control, nstep=steps,
                        state=self._states)
        elapsed = time.perf_counter() - start
        # Full-physics state = [time, qpos, ...]; the robot's free joint comes first.
        self.rollout_end = self._states[0, -1, 1:3].copy()
        return elapsed
