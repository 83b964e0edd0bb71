#!/usr/bin/env python3
"""Derive the reduced dynamics of the ttmr tractor-trailer model and write reference values.

Model: a differential-drive robot (point q, heading theta_q) towing an off-axle trailer
(hitch p = q - r_qp e_q, trailer point n = p - r_pn e_n) with caster wheels.

What this script does
---------------------
1. PAPER variant (the model of the paper, caster masses lumped at the kingpins):
   * builds the kinetic energy T of every body as a function of the augmented coordinates
     xi_bar = [x_n, y_n, theta_n, theta_q, phi_1, phi_2] and their rates,
   * derives M(xi_bar) and c = Mdot xi_bar_dot - dT/dxi_bar (Lagrange, paper eqs 14-20),
   * projects with S_bar = [S; T_vphi]:  Mbar = S_bar^T M S_bar,
     nbar v = S_bar^T (M S_bar_dot v + c(xi_bar, S_bar v)),
   * cross-checks Mbar and nbar v symbolically against Kane's form,
   * derives the caster swivel rates Psi_dot_i (no lateral slip of the wheel centre c_i),
     and the swivel disturbance tau_d = sum_i m_cw d_cw Psi_dot_i^2 J_ki^T e_Psi_i,
   * checks v^T (dMbar/dt - 2 nbar) v = 0 symbolically,
   * simplifies everything into closed forms in Delta = theta_n - theta_q and
     beta_i = Psi_i - theta_n, proves them equal to the raw derivation, prints them and
     writes closed_forms.md.
2. Writes reference_paper.json: 25 random cases per layout (fixed seed) evaluated at 30 digits.
3. EXACT variant (caster wheel mass at the wheel centre, caster yaw and spin inertia, fixed-wheel
   spin inertia, massless kingpins), derived with Kane's method, for the layouts
   fixed-casters, four-casters (eq 4 imposed) and four-casters-free (trailer yaw free):
   writes reference_exact.json.

Run:  python3 tools/derive/derive.py      (needs sympy and mpmath; regenerates the JSON files
byte for byte).  `--no-exact` skips step 3, `--quiet` suppresses the printed closed forms.
"""
from __future__ import annotations

import json
import math
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import mpmath as mp
import sympy as sp

HERE = Path(__file__).resolve().parent
SEED = 20181012            # seed of the reference_paper.json draws
SEED_EXACT = 20181013      # seed of the reference_exact.json draws
N_CASES = 25
DPS = 30                   # working precision (decimal digits) of the reference evaluation
LAYOUTS = ("fixed-casters", "four-casters")
EXACT_LAYOUTS = ("fixed-casters", "four-casters", "four-casters-free")

# --------------------------------------------------------------------------------------------
# Symbols
# --------------------------------------------------------------------------------------------
x_n, y_n, th_n, th_q, phi_1, phi_2 = sp.symbols("x_n y_n theta_n theta_q phi_1 phi_2", real=True)
XI = [x_n, y_n, th_n, th_q]
XI_BAR = XI + [phi_1, phi_2]
XI_BAR_DOT = list(sp.symbols("xdot_n ydot_n thetadot_n thetadot_q phidot_1 phidot_2", real=True))
v_q, om_q, om_n = sp.symbols("v_q omega_q omega_n", real=True)
V = [v_q, om_q]
PSI = list(sp.symbols("Psi_1:5", real=True))       # caster headings (world frame)
BETA = list(sp.symbols("beta_1:5", real=True))     # Psi_i - theta_n
DELTA = sp.Symbol("Delta", real=True)              # hitch angle theta_n - theta_q

# parameters (TOML key, symbol)
m_B, r_qcm, I_qz, m_h, rho_h, w_q, I_hy, I_hz, r_qp = sp.symbols(
    "m_B r_qcm I_q^z m_h rho_h w_q I_h^y I_h^z r_qp", positive=True)
m_n, I_nz, r_pn, l, w_n, m_w, I_wz, m_cw, d_cw = sp.symbols(
    "m_n I_n^z r_pn l w_n m_w I_w^z m_cw d_cw", positive=True)
r_ncm = sp.Symbol("r_ncm", real=True)
I_cwz, I_cwy, rho_cw, I_wy, rho_w = sp.symbols("I_cw^z I_cw^y rho_cw I_w^y rho_w", positive=True)

PARAM_SYMBOLS = {
    "robot.body_mass": m_B,
    "robot.com_offset": r_qcm,
    "robot.body_inertia": I_qz,
    "robot.wheel_mass": m_h,
    "robot.wheel_radius": rho_h,
    "robot.wheel_separation": w_q,
    "robot.wheel_spin_inertia": I_hy,
    "robot.wheel_yaw_inertia": I_hz,
    "robot.hitch_offset": r_qp,
    "trailer.body_mass": m_n,
    "trailer.com_offset": r_ncm,
    "trailer.body_inertia": I_nz,
    "trailer.hitch_to_axle": r_pn,
    "trailer.length": l,
    "trailer.width": w_n,
    "trailer.fixed_wheel_mass": m_w,
    "trailer.fixed_wheel_yaw_inertia": I_wz,
    "trailer.caster.mass": m_cw,
    "trailer.caster.trail": d_cw,
}
EXACT_PARAM_SYMBOLS = dict(PARAM_SYMBOLS)
EXACT_PARAM_SYMBOLS.update({
    "trailer.caster.yaw_inertia": I_cwz,
    "trailer.caster.spin_inertia": I_cwy,
    "trailer.caster.wheel_radius": rho_cw,
    "trailer.fixed_wheel_spin_inertia": I_wy,
    "trailer.fixed_wheel_radius": rho_w,
})
PAPER_KEYS = list(PARAM_SYMBOLS)
EXACT_KEYS = list(EXACT_PARAM_SYMBOLS)

# Defaults of MODEL-NOTES.md (paper Sec. V plus the documented assumptions).
DEFAULTS = {
    "robot.body_mass": 50.0,
    "robot.com_offset": 0.125,
    "robot.body_inertia": 2.5416667,
    "robot.wheel_mass": 2.0,
    "robot.wheel_radius": 0.1,
    "robot.wheel_separation": 0.45,
    "robot.wheel_spin_inertia": 0.01,
    "robot.wheel_yaw_inertia": 0.005,
    "robot.hitch_offset": 0.5,
    "trailer.body_mass": 150.0,
    "trailer.com_offset": 0.4925,      # fixed-casters; four-casters: 0 (see draw_params)
    "trailer.body_inertia": 20.1278125,
    "trailer.hitch_to_axle": 0.75,
    "trailer.length": 0.985,
    "trailer.width": 0.8,
    "trailer.fixed_wheel_mass": 2.0,
    "trailer.fixed_wheel_yaw_inertia": 0.005,
    "trailer.caster.mass": 2.5,
    "trailer.caster.trail": 0.04,
    "trailer.caster.yaw_inertia": 0.00244140625,
    "trailer.caster.spin_inertia": 0.0048828125,
    "trailer.caster.wheel_radius": 0.0625,
    "trailer.fixed_wheel_spin_inertia": 0.01,
    "trailer.fixed_wheel_radius": 0.1,
}

CONVENTIONS_PAPER = (
    "PAPER variant (caster masses lumped at the kingpins, no caster/fixed-wheel spin inertia). "
    "State [x_n, y_n, theta_n, theta_q, Psi_1..Psi_k, v_q, omega_q]; Delta = theta_n - theta_q. "
    "p = q - r_qp e_q, n = p - r_pn e_n; kingpin k_i = n + R(theta_n)(a_i, b_i); fixed-casters: "
    "(l, +w_n/2), (l, -w_n/2) plus fixed wheels at n +- (w_n/2) e_n_perp; four-casters: "
    "c1 (+l/2,+w_n/2), c2 (+l/2,-w_n/2), c3 (-l/2,+w_n/2), c4 (-l/2,-w_n/2), eq (4) imposed. "
    "Wheel centre c_i = k_i - d_cw (cos Psi_i, sin Psi_i); Psi_dot_i = (k_i_dot . e_Psi_perp)/d_cw. "
    "Wheel 1 = LEFT, tau = [tau_left, tau_right], phi_dot = T_vphi v, T_vphi = (1/rho_h)"
    "[[1, -w_q/2], [1, w_q/2]], input_matrix = T_vphi^T. Equation: mass_matrix v_dot + bias + "
    "swivel_disturbance = input_matrix tau, bias = nbar(xi, xi_dot) v, swivel_disturbance = "
    "sum_i m_cw d_cw Psi_dot_i^2 J_ki^T e_Psi_i. Robot COM at q + r_qcm e_q, trailer COM at "
    "n + r_ncm e_n. kinetic_energy includes the driving-wheel spin energy. "
    "trailer.fixed_wheel_* are unused in four-casters."
)
CONVENTIONS_EXACT = (
    "EXACT variant: as the paper variant, but each caster wheel mass m_cw sits at the wheel centre "
    "c_i = k_i - d_cw e_Psi_i (kingpins massless), with yaw inertia I_cw^z (rate Psi_dot_i) and spin "
    "inertia I_cw^y (rate (k_i_dot . e_Psi_i)/rho_cw); fixed wheels also carry spin inertia I_w^y with "
    "rates (v_n - theta_dot_n w_n/2)/rho_w (left, +w_n/2) and (v_n + theta_dot_n w_n/2)/rho_w (right). "
    "Kane: mass_matrix = sum m J^T J + I j^T j, bias = sum m J^T (Jdot u) + I j^T (jdot u). "
    "Speeds u = [v_q, omega_q] (fixed-casters, four-casters: eq (4) imposed) or "
    "[v_q, omega_q, omega_n] (four-casters-free: no constraint at n, n_dot = v_q e_q - r_qp omega_q "
    "e_q_perp - r_pn omega_n e_n_perp); state [x_n, y_n, theta_n, theta_q, Psi_1..Psi_k, speeds...]. "
    "swivel_disturbance is identically zero (all caster inertia is in mass_matrix and bias)."
)


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------
def unit(angle):
    """Unit vector (cos a, sin a)."""
    return sp.Matrix([sp.cos(angle), sp.sin(angle)])


def unit_perp(angle):
    """Unit vector (-sin a, cos a), the left normal of unit(angle)."""
    return sp.Matrix([-sp.sin(angle), sp.cos(angle)])


def rot(angle):
    """Planar rotation matrix R(a)."""
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


def caster_offsets(layout):
    """Kingpin offsets (a_i, b_i) from n in the trailer frame, in the caster numbering."""
    if layout == "fixed-casters":
        return [(l, w_n / 2), (l, -w_n / 2)]
    if layout in ("four-casters", "four-casters-free"):
        return [(l / 2, w_n / 2), (l / 2, -w_n / 2), (-l / 2, w_n / 2), (-l / 2, -w_n / 2)]
    raise ValueError(layout)


def fixed_wheel_offsets(layout):
    """Fixed trailer wheel offsets b (left first) along e_n_perp from n; empty if none."""
    return [w_n / 2, -w_n / 2] if layout == "fixed-casters" else []


def n_point():
    return sp.Matrix([x_n, y_n])


def hitch_point():
    """p = n + r_pn e_n."""
    return n_point() + r_pn * unit(th_n)


def robot_point():
    """q = p + r_qp e_q (midpoint of the driving axle)."""
    return hitch_point() + r_qp * unit(th_q)


def kingpin_point(a, b):
    """k_i = n + R(theta_n) (a_i, b_i)."""
    return n_point() + rot(th_n) * sp.Matrix([a, b])


# --------------------------------------------------------------------------------------------
# Kinematics
# --------------------------------------------------------------------------------------------
def S_matrix():
    """S(xi) of eq (4): xi_dot = S v (eq 4 imposed)."""
    d = th_n - th_q
    return sp.Matrix([
        [sp.cos(th_n) * sp.cos(d), -sp.cos(th_n) * sp.sin(d) * r_qp],
        [sp.sin(th_n) * sp.cos(d), -sp.sin(th_n) * sp.sin(d) * r_qp],
        [-sp.sin(d) / r_pn, -sp.cos(d) * r_qp / r_pn],
        [0, 1],
    ])


def T_vphi():
    """Wheel spin rates from v (eq 27): [phi1_dot, phi2_dot] = T_vphi [v_q, omega_q]."""
    return sp.Matrix([[1, -w_q / 2], [1, w_q / 2]]) / rho_h


def S_bar():
    """S_bar = [S; T_vphi] (eq 27)."""
    return S_matrix().col_join(T_vphi())


def B_bar(n_speeds=2):
    """Reduced input matrix: the motor torques act on phi_1, phi_2, so B_bar = T_vphi^T."""
    b = T_vphi().T
    if n_speeds == 3:
        b = b.col_join(sp.zeros(1, 2))
    return b


def xi_dot_free():
    """xi_dot for four-casters-free, speeds [v_q, omega_q, omega_n]."""
    ndot = v_q * unit(th_q) - r_qp * om_q * unit_perp(th_q) - r_pn * om_n * unit_perp(th_n)
    return sp.Matrix([ndot[0], ndot[1], om_n, om_q])


def check_S():
    """Verify eq (4): with xi_dot = S v, q moves with v_q e_q, theta_q rotates with omega_q, and n
    has no lateral velocity.  Also verify the free-layout xi_dot reproduces S when omega_n is the
    constrained value."""
    xdot = S_matrix() * sp.Matrix(V)
    qdot = robot_point().jacobian(XI) * xdot
    assert sp.simplify(qdot - v_q * unit(th_q)) == sp.zeros(2, 1)
    assert sp.simplify(xdot[3] - om_q) == 0
    assert sp.simplify(unit_perp(th_n).dot(xdot[0:2, 0])) == 0
    # free layout: q_dot from xi_dot_free must be v_q e_q too
    xf = xi_dot_free()
    assert sp.simplify(robot_point().jacobian(XI) * xf - v_q * unit(th_q)) == sp.zeros(2, 1)
    xf_c = xf.subs(om_n, xdot[2])
    assert sp.simplify(xf_c - xdot) == sp.zeros(4, 1)


def psi_dot_expressions(layout, xi_dot):
    """Psi_dot_i = (k_i_dot . e_Psi_i_perp) / d_cw: no lateral slip of c_i = k_i - d_cw e_Psi_i."""
    out = []
    for i, (a, b) in enumerate(caster_offsets(layout)):
        kdot = kingpin_point(a, b).jacobian(XI) * xi_dot
        out.append(kdot.dot(unit_perp(PSI[i])) / d_cw)
    return out


# --------------------------------------------------------------------------------------------
# Bodies
# --------------------------------------------------------------------------------------------
@dataclass
class PointMass:
    """A point mass at position pos(config)."""
    name: str
    mass: sp.Expr
    pos: sp.Matrix


@dataclass
class Rotor:
    """A yaw/spin inertia whose angle is a coordinate expression (paper variant)."""
    name: str
    inertia: sp.Expr
    angle: sp.Expr


@dataclass
class MassV:
    """A point mass given by its velocity, linear in the speeds (Kane form)."""
    name: str
    mass: sp.Expr
    vel: sp.Matrix


@dataclass
class RotorV:
    """A rotor given by its angular rate, linear in the speeds (Kane form)."""
    name: str
    inertia: sp.Expr
    rate: sp.Expr


def paper_bodies(layout):
    """Bodies of the PAPER variant, positions/angles as functions of xi_bar."""
    q = robot_point()
    masses = [
        PointMass("robot body", m_B, q + r_qcm * unit(th_q)),
        PointMass("left driving wheel", m_h, q + w_q / 2 * unit_perp(th_q)),
        PointMass("right driving wheel", m_h, q - w_q / 2 * unit_perp(th_q)),
        PointMass("trailer body", m_n, n_point() + r_ncm * unit(th_n)),
    ]
    rotors = [
        Rotor("robot body yaw", I_qz, th_q),
        Rotor("left wheel yaw", I_hz, th_q),
        Rotor("right wheel yaw", I_hz, th_q),
        Rotor("left wheel spin", I_hy, phi_1),
        Rotor("right wheel spin", I_hy, phi_2),
        Rotor("trailer body yaw", I_nz, th_n),
    ]
    for j, b in enumerate(fixed_wheel_offsets(layout)):
        masses.append(PointMass(f"fixed wheel {j + 1}", m_w, n_point() + b * unit_perp(th_n)))
        rotors.append(Rotor(f"fixed wheel {j + 1} yaw", I_wz, th_n))
    for i, (a, b) in enumerate(caster_offsets(layout)):
        masses.append(PointMass(f"caster {i + 1} (at kingpin)", m_cw, kingpin_point(a, b)))
    return masses, rotors


def paper_bodies_velocity(layout):
    """PAPER-variant bodies in Kane form: velocities with xi_bar_dot = S_bar v."""
    masses, rotors = paper_bodies(layout)
    xbd = S_bar() * sp.Matrix(V)
    mv = [MassV(b.name, b.mass, b.pos.jacobian(XI_BAR) * xbd) for b in masses]
    rv = [RotorV(r.name, r.inertia, (sp.Matrix([r.angle]).jacobian(XI_BAR) * xbd)[0]) for r in rotors]
    return mv, rv


def exact_bodies_velocity(layout):
    """EXACT-variant bodies in Kane form.  Returns (masses, rotors, speeds, xi_dot, psi_dot)."""
    if layout == "four-casters-free":
        speeds = [v_q, om_q, om_n]
        xdot = xi_dot_free()
    else:
        speeds = list(V)
        xdot = S_matrix() * sp.Matrix(V)
    q = robot_point()

    def vel(pos):
        return pos.jacobian(XI) * xdot

    thd_n, thd_q = xdot[2], xdot[3]
    phid = T_vphi() * sp.Matrix(V)
    masses = [
        MassV("robot body", m_B, vel(q + r_qcm * unit(th_q))),
        MassV("left driving wheel", m_h, vel(q + w_q / 2 * unit_perp(th_q))),
        MassV("right driving wheel", m_h, vel(q - w_q / 2 * unit_perp(th_q))),
        MassV("trailer body", m_n, vel(n_point() + r_ncm * unit(th_n))),
    ]
    rotors = [
        RotorV("robot body yaw", I_qz, thd_q),
        RotorV("left wheel yaw", I_hz, thd_q),
        RotorV("right wheel yaw", I_hz, thd_q),
        RotorV("left wheel spin", I_hy, phid[0]),
        RotorV("right wheel spin", I_hy, phid[1]),
        RotorV("trailer body yaw", I_nz, thd_n),
    ]
    v_n = unit(th_n).dot(xdot[0:2, 0])
    for j, b in enumerate(fixed_wheel_offsets(layout)):
        masses.append(MassV(f"fixed wheel {j + 1}", m_w, vel(n_point() + b * unit_perp(th_n))))
        rotors.append(RotorV(f"fixed wheel {j + 1} yaw", I_wz, thd_n))
        rotors.append(RotorV(f"fixed wheel {j + 1} spin", I_wy, (v_n - b * thd_n) / rho_w))
    psid = psi_dot_expressions(layout, xdot)
    for i, (a, b) in enumerate(caster_offsets(layout)):
        k = kingpin_point(a, b)
        kdot = vel(k)
        c = k - d_cw * unit(PSI[i])
        cdot = vel(c) + sp.diff(c, PSI[i]) * psid[i]
        masses.append(MassV(f"caster {i + 1} wheel (at wheel centre)", m_cw, cdot))
        rotors.append(RotorV(f"caster {i + 1} yaw", I_cwz, psid[i]))
        rotors.append(RotorV(f"caster {i + 1} spin", I_cwy, kdot.dot(unit(PSI[i])) / rho_cw))
    return masses, rotors, speeds, xdot, psid


# --------------------------------------------------------------------------------------------
# Dynamics
# --------------------------------------------------------------------------------------------
def kinetic_energy_xi_bar(layout):
    """T(xi_bar, xi_bar_dot) of the PAPER-variant bodies."""
    masses, rotors = paper_bodies(layout)
    xbd = sp.Matrix(XI_BAR_DOT)
    T = sp.S.Zero
    for b in masses:
        vb = b.pos.jacobian(XI_BAR) * xbd
        T += b.mass * vb.dot(vb) / 2
    for r in rotors:
        w = (sp.Matrix([r.angle]).jacobian(XI_BAR) * xbd)[0]
        T += r.inertia * w ** 2 / 2
    return T


def lagrange_reduced(layout, dT_sign=-1):
    """Paper eqs (14)-(20): Mbar = S_bar^T M S_bar, nbar v = S_bar^T (M S_bar_dot v + c(S_bar v)).

    c(xi_bar, xi_bar_dot) = Mdot xi_bar_dot - dT/dxi_bar, so that the Lagrange equations read
    M xi_bar_ddot + c = B tau - L^T lambda.  (dT_sign=+1 evaluates the sign printed in eq 16,
    used only by paper_vs_derived.py.)
    """
    T = kinetic_energy_xi_bar(layout)
    xbd = sp.Matrix(XI_BAR_DOT)
    M = sp.hessian(T, XI_BAR_DOT)
    M = M.applyfunc(sp.expand)
    Mdot = sp.zeros(6, 6)
    for k, qk in enumerate(XI_BAR):
        Mdot += M.diff(qk) * XI_BAR_DOT[k]
    c = Mdot * xbd + dT_sign * sp.Matrix([sp.diff(T, qk) for qk in XI_BAR])
    Sb = S_bar()
    sv = Sb * sp.Matrix(V)
    subs_rates = dict(zip(XI_BAR_DOT, sv))
    c_v = c.subs(subs_rates)
    Sb_dot = sp.zeros(6, 2)
    for k, qk in enumerate(XI_BAR):
        Sb_dot += Sb.diff(qk) * sv[k]
    Mbar = Sb.T * M * Sb
    nbar_v = Sb.T * (M * Sb_dot * sp.Matrix(V) + c_v)
    return {"T": T, "M": M, "Mbar": Mbar, "nbar_v": nbar_v}


def kane_reduced(masses, rotors, speeds, config, config_dot):
    """Kane's form: Mbar = sum m J^T J + I j^T j, bias = sum m J^T (Jdot u) + I j^T (jdot u).

    J = d(vel)/d(speeds); Jdot u = sum_k dJ/dconfig_k * config_dot_k * u.
    """
    u = sp.Matrix(speeds)
    n = len(speeds)
    Mbar = sp.zeros(n, n)
    bias = sp.zeros(n, 1)
    T = sp.S.Zero
    for b in masses:
        J = b.vel.jacobian(speeds)
        Jd = sp.zeros(*J.shape)
        for qk, qdk in zip(config, config_dot):
            Jd += J.diff(qk) * qdk
        Mbar += b.mass * J.T * J
        bias += b.mass * J.T * (Jd * u)
        T += b.mass * b.vel.dot(b.vel) / 2
    for r in rotors:
        j = sp.Matrix([r.rate]).jacobian(speeds)
        jd = sp.zeros(*j.shape)
        for qk, qdk in zip(config, config_dot):
            jd += j.diff(qk) * qdk
        Mbar += r.inertia * j.T * j
        bias += r.inertia * j.T * (jd * u)
        T += r.inertia * r.rate ** 2 / 2
    return {"Mbar": Mbar, "bias": bias, "T": T}


def swivel_disturbance(layout, psid):
    """Paper variant: tau_d = sum_i m_cw d_cw Psi_dot_i^2 J_ki^T e_Psi_i  (Psi_ddot neglected).

    Comes from the wheel-centre acceleration c_ddot = k_ddot + d_cw Psi_dot^2 e_Psi
    - d_cw Psi_ddot e_Psi_perp; the k_ddot part is in Mbar/nbar (mass lumped at k_i)."""
    xdot = S_matrix() * sp.Matrix(V)
    tau = sp.zeros(2, 1)
    for i, (a, b) in enumerate(caster_offsets(layout)):
        Jk = (kingpin_point(a, b).jacobian(XI) * xdot).jacobian(V)
        tau += m_cw * d_cw * psid[i] ** 2 * Jk.T * unit(PSI[i])
    return tau


def mbar_dot(Mbar, xi_dot, extra=()):
    """dMbar/dt = dMbar/dxi . xi_dot (+ optional (coord, rate) pairs, e.g. Psi)."""
    out = sp.zeros(*Mbar.shape)
    for k, qk in enumerate(XI):
        out += Mbar.diff(qk) * xi_dot[k]
    for qk, qdk in extra:
        out += Mbar.diff(qk) * qdk
    return out


# --------------------------------------------------------------------------------------------
# Closed forms
# --------------------------------------------------------------------------------------------
def to_relative(expr, layout):
    """Substitute theta_q = theta_n - Delta, Psi_i = theta_n + beta_i."""
    k = len(caster_offsets(layout))
    subs = {th_q: th_n - DELTA}
    subs.update({PSI[i]: th_n + BETA[i] for i in range(k)})
    return sp.sympify(expr).xreplace(subs)


def _trig_polynomial(expr):
    """Expand the trig functions of sums and map sin(a), cos(a) of every angle symbol a to
    polynomial variables.  Returns (numerator polynomial, relations s^2 + c^2 - 1, generators,
    back-substitution dict, denominator)."""
    e = sp.expand(sp.expand_trig(expr))
    angles = sorted({f.args[0] for f in e.atoms(sp.sin, sp.cos)}, key=str)
    if not all(a.is_Symbol for a in angles):
        raise ValueError(f"trig arguments are not plain angle symbols: {angles}")
    subs, back, gens, rel = {}, {}, [], []
    for a in angles:
        s_, c_ = sp.Dummy(f"s_{a}"), sp.Dummy(f"c_{a}")
        subs[sp.sin(a)], subs[sp.cos(a)] = s_, c_
        back[s_], back[c_] = sp.sin(a), sp.cos(a)
        gens += [s_, c_]
        rel.append(s_ ** 2 + c_ ** 2 - 1)
    num, den = sp.fraction(sp.together(e.xreplace(subs)))
    return sp.expand(num), rel, gens, back, den


def trig_normal_form(expr):
    """Canonical form of a trig polynomial: remainder modulo sin^2 + cos^2 = 1 (sin^2 -> 1 - cos^2).

    The relations s_a^2 + c_a^2 - 1 of distinct angles have coprime leading terms, so they form a
    Groebner basis and the remainder is unique: two expressions are equal iff their normal forms
    are.  Returns the normal form with sin/cos restored, collected over the trig monomials."""
    num, rel, gens, back, den = _trig_polynomial(expr)
    if not gens:
        return sp.factor_terms(sp.simplify(num / den))
    _, r = sp.reduced(num, rel, *gens, order="lex")
    poly = sp.Poly(sp.expand(r), *gens)
    out = sp.S.Zero
    for monom, coeff in poly.terms():
        trig = sp.Mul(*[g ** k for g, k in zip(gens, monom)]).xreplace(back)
        out += sp.factor(coeff / den) * trig
    return out


def simplify_relative(expr, layout):
    """Closed form in Delta, beta_i (canonical trig normal form)."""
    return trig_normal_form(to_relative(expr, layout))


def is_zero(expr):
    """Exact zero test for trig polynomials (rational in the parameters)."""
    num, rel, gens, _, _ = _trig_polynomial(expr)
    if num == 0:
        return True
    if not gens:
        return sp.simplify(num) == 0
    _, r = sp.reduced(num, rel, *gens, order="lex")
    return sp.expand(r) == 0


# Lumped constants (symbols used in the closed forms) ------------------------------------------
m_t, I_t, e_t = sp.symbols("m_t I_t e_t", real=True)            # trailer side, about n
m_r, I_r = sp.symbols("m_r I_r", real=True)                      # robot side, about q (incl. spin)
m_T, I_tr, I_B, e_1, e_2 = sp.symbols("m_T I_tr^z I_B^z e_1 e_2", real=True)  # paper grouping
thd_n_s, Dd_s = sp.symbols("thetadot_n Deltadot", real=True)
PSID_S = list(sp.symbols("Psidot_1:5", real=True))


def lumped_constants(layout):
    """Definitions of the lumped constants for a layout (dict symbol -> expression)."""
    co = caster_offsets(layout)
    fw = fixed_wheel_offsets(layout)
    sum_a = sum((a for a, _ in co), sp.S.Zero)
    sum_r2 = sum((a ** 2 + b ** 2 for a, b in co), sp.S.Zero)
    mt = m_n + m_cw * len(co) + m_w * len(fw)
    It = I_nz + m_n * r_ncm ** 2 + m_cw * sum_r2 + sum((I_wz + m_w * b ** 2 for b in fw), sp.S.Zero)
    et = m_n * r_ncm + m_cw * sum_a
    mr = m_B + 2 * m_h + 2 * I_hy / rho_h ** 2
    Ir = I_qz + m_B * r_qcm ** 2 + 2 * I_hz + m_h * w_q ** 2 / 2 + I_hy * w_q ** 2 / (2 * rho_h ** 2)
    return {
        m_t: sp.expand(mt), I_t: sp.expand(It), e_t: sp.expand(et), m_r: mr, I_r: Ir,
        # paper grouping (moments about the hitch p)
        m_T: m_B + 2 * m_h + mt,
        I_tr: sp.expand((m_B + 2 * m_h) * r_pn ** 2 + It),
        I_B: m_B * (r_qp + r_qcm) ** 2 + 2 * m_h * (r_qp ** 2 + w_q ** 2 / 4) + I_qz + 2 * I_hz,
        e_1: sp.expand((m_B + 2 * m_h) * r_pn + et),
        e_2: (m_B + 2 * m_h) * r_qp + m_B * r_qcm,
    }


def closed_forms(layout):
    """Hand-structured closed forms (in lumped constants), verified against the derivation."""
    s, c = sp.sin(DELTA), sp.cos(DELTA)
    R, r = r_pn, r_qp
    k = len(caster_offsets(layout))
    f = {}
    # kinematics
    f["v_n"] = c * v_q - r * s * om_q                      # forward speed of n
    f["thetadot_n"] = -(s * v_q + r * c * om_q) / R
    f["xi_dot"] = [sp.cos(th_n) * f["v_n"], sp.sin(th_n) * f["v_n"], f["thetadot_n"], om_q]
    # mass matrix, trailer/robot grouping
    f["M11"] = m_r + m_t * c ** 2 + I_t / R ** 2 * s ** 2
    f["M12"] = r * s * c * (I_t / R ** 2 - m_t)
    f["M22"] = I_r + r ** 2 * (m_t * s ** 2 + I_t / R ** 2 * c ** 2)
    # paper grouping (eq 28 corrected)
    f["M11_paper"] = 2 * I_hy / rho_h ** 2 + I_tr / R ** 2 * s ** 2 + m_T * c ** 2
    f["M12_paper"] = (I_tr / R ** 2 - m_T) * s * c * r
    f["M22_paper"] = (I_hy * w_q ** 2 / (2 * rho_h ** 2) + (I_tr / R ** 2 * c ** 2 + m_T * s ** 2) * r ** 2
                      - 2 * e_2 * r + I_B)
    # nbar matrix (entries linear in omega_q, thetadot_n, Deltadot), trailer/robot grouping
    f["n11"] = s * c * (I_t / R ** 2 - m_t) * Dd_s
    f["n12"] = -m_B * r_qcm * om_q + e_t * r / R * thd_n_s - r * Dd_s * (m_t * c ** 2 + I_t / R ** 2 * s ** 2)
    f["n21"] = m_B * r_qcm * om_q - e_t * r / R * thd_n_s + r * Dd_s * (m_t * s ** 2 + I_t / R ** 2 * c ** 2)
    f["n22"] = -r ** 2 * s * c * (I_t / R ** 2 - m_t) * Dd_s
    # paper grouping (eq 30 corrected)
    f["n11_paper"] = c * s * (I_tr / R ** 2 - m_T) * Dd_s
    f["n12_paper"] = -e_2 * om_q + e_1 * thd_n_s * r / R - Dd_s * r / R ** 2 * (m_T * c ** 2 * R ** 2 + I_tr * s ** 2)
    f["n21_paper"] = e_2 * om_q - e_1 * thd_n_s * r / R + Dd_s * r / R ** 2 * (m_T * s ** 2 * R ** 2 + I_tr * c ** 2)
    f["n22_paper"] = -r ** 2 * c * s * (I_tr / R ** 2 - m_T) * Dd_s
    # nbar v as a vector
    f["bias1"] = -m_B * r_qcm * om_q ** 2 + e_t * r / R * thd_n_s * om_q + Dd_s * (
        s * c * (I_t / R ** 2 - m_t) * v_q - r * (m_t * c ** 2 + I_t / R ** 2 * s ** 2) * om_q)
    f["bias2"] = m_B * r_qcm * v_q * om_q - e_t * r / R * thd_n_s * v_q + Dd_s * r * (
        (m_t * s ** 2 + I_t / R ** 2 * c ** 2) * v_q - r * s * c * (I_t / R ** 2 - m_t) * om_q)
    # casters
    f["psi_dot"] = []
    f["tau_d_terms"] = []
    for i, (a, b) in enumerate(caster_offsets(layout)):
        sb, cb = sp.sin(BETA[i]), sp.cos(BETA[i])
        f["psi_dot"].append(
            -v_q / (d_cw * R) * (a * s * cb + (b * s + R * c) * sb)
            + om_q * r / (d_cw * R) * ((R * s - b * c) * sb - a * c * cb))
        f["tau_d_terms"].append([
            m_cw * d_cw / R * PSID_S[i] ** 2 * ((R * c + b * s) * cb - a * s * sb),
            m_cw * d_cw / R * PSID_S[i] ** 2 * r * ((b * c - R * s) * cb - a * c * sb),
        ])
    f["tau_d"] = [sum((t[j] for t in f["tau_d_terms"]), sp.S.Zero) for j in range(2)]
    f["k"] = k
    return f


def expand_closed(expr, layout, forms, keep_psi_dot=False):
    """Replace lumped symbols and rate abbreviations (thetadot_n, Deltadot and, unless
    keep_psi_dot, Psidot_i) by their definitions."""
    defs = lumped_constants(layout)
    subs = dict(defs)
    subs[thd_n_s] = forms["thetadot_n"]
    subs[Dd_s] = forms["thetadot_n"] - om_q
    if not keep_psi_dot:
        for i, p in enumerate(forms["psi_dot"]):
            subs[PSID_S[i]] = p
    return sp.sympify(expr).xreplace(subs)


# --------------------------------------------------------------------------------------------
# Paper-variant model assembly
# --------------------------------------------------------------------------------------------
@dataclass
class PaperModel:
    layout: str
    Mbar: sp.Matrix
    nbar_v: sp.Matrix
    tau_d: sp.Matrix
    B: sp.Matrix
    psi_dot: list
    xi_dot: sp.Matrix
    T: sp.Expr
    kane: dict = field(default_factory=dict)
    checks: list = field(default_factory=list)


def derive_paper(layout, verify=True):
    """Derive the PAPER-variant reduced dynamics of a layout (and verify it)."""
    lag = lagrange_reduced(layout)
    xdot = S_matrix() * sp.Matrix(V)
    psid = psi_dot_expressions(layout, xdot)
    tau = swivel_disturbance(layout, psid)
    T_v = lag["T"].subs(dict(zip(XI_BAR_DOT, S_bar() * sp.Matrix(V))))
    model = PaperModel(layout, lag["Mbar"], lag["nbar_v"], tau, B_bar(), psid, xdot, T_v)
    if not verify:
        return model
    mv, rv = paper_bodies_velocity(layout)
    kane = kane_reduced(mv, rv, V, XI, list(xdot))
    model.kane = kane
    chk = model.checks
    f = closed_forms(layout)
    vv = sp.Matrix(V)
    # closed forms, expanded to the parameters, in relative angles (Delta, beta_i)
    M_cf = sp.Matrix([[f["M11"], f["M12"]], [f["M12"], f["M22"]]]).applyfunc(lambda e: expand_closed(e, layout, f))
    b_cf = sp.Matrix([f["bias1"], f["bias2"]]).applyfunc(lambda e: expand_closed(e, layout, f))
    # 1. the raw derivations (Lagrange projection and Kane) against the closed forms
    for name, Mraw, braw in (("Lagrange", lag["Mbar"], lag["nbar_v"]), ("Kane", kane["Mbar"], kane["bias"])):
        ok = all(is_zero(to_relative(Mraw[i, j], layout) - M_cf[i, j]) for i, j in ((0, 0), (0, 1), (1, 1)))
        ok &= sp.expand(Mraw[0, 1] - Mraw[1, 0]) == 0
        chk.append((f"Mbar ({name}) == closed form", ok))
        chk.append((f"nbar v ({name}) == closed form",
                    all(is_zero(to_relative(braw[i], layout) - b_cf[i]) for i in range(2))))
    # 2. kinetic energy
    chk.append(("T(xi_bar_dot = S_bar v) == T of the Kane body velocities", is_zero(to_relative(T_v - kane["T"], layout))))
    chk.append(("T == v^T Mbar v / 2", is_zero(to_relative(T_v, layout) - (vv.T * M_cf * vv)[0] / 2)))
    # 3. paper grouping == trailer/robot grouping
    ok = all(is_zero(expand_closed(f[key + "_paper"], layout, f) - expand_closed(f[key], layout, f))
             for key in ("M11", "M12", "M22", "n11", "n12", "n21", "n22"))
    chk.append(("paper grouping (m_T, I_tr, I_B, e_1, e_2) == trailer/robot grouping", ok))
    ok = all(is_zero(expand_closed(f[f"n{i + 1}1"] * v_q + f[f"n{i + 1}2"] * om_q, layout, f) - b_cf[i])
             for i in range(2))
    chk.append(("nbar (matrix form) v == nbar v", ok))
    # 4. skew symmetry, dMbar/dt = dMbar/dxi . S v with Mbar(theta_n - theta_q)
    M_abs = M_cf.xreplace({DELTA: th_n - th_q})
    Md = mbar_dot(M_abs, xdot).applyfunc(lambda e: to_relative(e, layout))
    skew = (vv.T * Md * vv)[0] - 2 * (vv.T * b_cf)[0]
    chk.append(("v^T (dMbar/dt - 2 nbar) v == 0", is_zero(skew)))
    nmat = sp.Matrix([[f["n11"], f["n12"]], [f["n21"], f["n22"]]]).applyfunc(lambda e: expand_closed(e, layout, f))
    K = Md - 2 * nmat
    chk.append(("dMbar/dt - 2 nbar (matrix form) is skew-symmetric", all(is_zero(e) for e in (K + K.T))))
    chk.append(("nbar v is a quadratic form in v", all(
        sp.expand(e.xreplace({v_q: 2 * v_q, om_q: 2 * om_q}) - 4 * e) == 0 for e in lag["nbar_v"])))
    # 5. casters and kinematics
    chk.append(("psi_dot == closed form", all(
        is_zero(to_relative(psid[i], layout) - f["psi_dot"][i]) for i in range(f["k"]))))
    # tau_d is checked with the swivel rates kept as symbols (they are checked just above)
    tau_sym = swivel_disturbance(layout, PSID_S[:f["k"]])
    tau_closed = [expand_closed(e, layout, f, keep_psi_dot=True) for e in f["tau_d"]]
    chk.append(("tau_d == closed form", all(
        is_zero(to_relative(tau_sym[i], layout) - tau_closed[i]) for i in range(2))))
    chk.append(("xi_dot == closed form", all(
        is_zero(to_relative(xdot[i], layout) - f["xi_dot"][i]) for i in range(4))))
    return model


# --------------------------------------------------------------------------------------------
# Numerical evaluation (mpmath, DPS digits)
# --------------------------------------------------------------------------------------------
def state_symbols(layout, speeds):
    k = len(caster_offsets(layout))
    return XI + PSI[:k] + list(speeds)


def make_evaluator(param_symbols, layout, speeds, outputs):
    """Lambdify {name: Matrix/list/expr} into an mpmath function (params, state) -> dict."""
    args = list(param_symbols.values()) + state_symbols(layout, speeds)
    names, shapes, flat = [], [], []
    for name, val in outputs.items():
        if isinstance(val, sp.MatrixBase) and val.shape[1] == 1:
            shapes.append((val.shape[0],))          # column vector -> flat list
            flat.extend(list(val))
        elif isinstance(val, sp.MatrixBase):
            shapes.append(val.shape)
            flat.extend(list(val))
        elif isinstance(val, (list, tuple)):
            shapes.append((len(val),))
            flat.extend(val)
        else:
            shapes.append(())
            flat.append(val)
        names.append(name)
    fn = sp.lambdify(args, flat, modules="mpmath", cse=True)
    keys = list(param_symbols)

    def evaluate(params, state):
        with mp.workdps(DPS):
            vals = fn(*([mp.mpf(params[k]) for k in keys] + [mp.mpf(x) for x in state]))
            out, pos = {}, 0
            for name, shape in zip(names, shapes):
                if shape == ():
                    out[name] = mp.mpf(vals[pos])
                    pos += 1
                elif len(shape) == 1:
                    out[name] = [mp.mpf(x) for x in vals[pos:pos + shape[0]]]
                    pos += shape[0]
                else:
                    r, c = shape
                    out[name] = [[mp.mpf(vals[pos + i * c + j]) for j in range(c)] for i in range(r)]
                    pos += r * c
            return out
    return evaluate


def paper_evaluator(model):
    """mpmath evaluator of a PaperModel."""
    outputs = {
        "mass_matrix": model.Mbar,
        "bias": model.nbar_v,
        "swivel_disturbance": model.tau_d,
        "input_matrix": model.B,
        "psi_dot": model.psi_dot,
        "xi_dot": model.xi_dot,
        "kinetic_energy": model.T,
    }
    if model.kane:
        outputs["kane_mass_matrix"] = model.kane["Mbar"]
        outputs["kane_bias"] = model.kane["bias"]
    return make_evaluator(PARAM_SYMBOLS, model.layout, V, outputs)


def draw_params(rng, layout, keys):
    """Each parameter uniformly within +-30 % of its default; the four-caster trailer COM offset
    (default 0) is drawn in [-0.1, 0.1] so that the COM terms are exercised."""
    out = {}
    for key in keys:
        d = DEFAULTS[key]
        if key == "trailer.com_offset" and layout.startswith("four-casters"):
            out[key] = rng.uniform(-0.1, 0.1)
        else:
            out[key] = rng.uniform(0.7 * d, 1.3 * d)
    return out


def draw_state(rng, layout, n_speeds=2):
    """[x_n, y_n, theta_n, theta_q, Psi_1..Psi_k, v_q, omega_q(, omega_n)]."""
    k = len(caster_offsets(layout))
    st = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi),
          rng.uniform(-math.pi, math.pi)]
    st += [rng.uniform(-math.pi, math.pi) for _ in range(k)]
    st += [rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 2.0)]
    if n_speeds == 3:
        st.append(rng.uniform(-2.0, 2.0))
    return st


def to_float(x):
    """mpf (or nested lists of mpf) -> Python float(s), correctly rounded."""
    if isinstance(x, list):
        return [to_float(y) for y in x]
    return float(x)


def max_rel_diff(a, b):
    """max |a-b| / max(1, |b|) over nested lists of mpf."""
    fa, fb = [], []

    def flat(x, acc):
        if isinstance(x, list):
            for y in x:
                flat(y, acc)
        else:
            acc.append(x)
    flat(a, fa)
    flat(b, fb)
    return max(abs(x - y) / max(1, abs(y)) for x, y in zip(fa, fb))


def paper_cases(models):
    """Random cases of reference_paper.json, plus numerical self-checks at DPS digits."""
    rng = random.Random(SEED)
    cases = {}
    worst = {}
    for layout in LAYOUTS:
        ev = paper_evaluator(models[layout])
        lst = []
        w = 0
        for _ in range(N_CASES):
            params = draw_params(rng, layout, PAPER_KEYS)
            state = draw_state(rng, layout)
            out = ev(params, state)
            v = [mp.mpf(state[-2]), mp.mpf(state[-1])]
            with mp.workdps(DPS):
                M = out["mass_matrix"]
                T2 = sum(v[i] * M[i][j] * v[j] for i in range(2) for j in range(2)) / 2
                w = max(w, max_rel_diff(out["kane_mass_matrix"], M), max_rel_diff(out["kane_bias"], out["bias"]),
                        abs(T2 - out["kinetic_energy"]) / out["kinetic_energy"])
            lst.append({
                "params": params,
                "state": state,
                "mass_matrix": to_float(out["mass_matrix"]),
                "bias": to_float(out["bias"]),
                "swivel_disturbance": to_float(out["swivel_disturbance"]),
                "input_matrix": to_float(out["input_matrix"]),
                "psi_dot": to_float(out["psi_dot"]),
                "xi_dot": to_float(out["xi_dot"]),
                "kinetic_energy": to_float(out["kinetic_energy"]),
            })
        cases[layout] = lst
        worst[layout] = w
    return cases, worst


# --------------------------------------------------------------------------------------------
# Exact variant
# --------------------------------------------------------------------------------------------
def derive_exact(layout):
    """EXACT-variant Kane dynamics; returns (evaluator, n_speeds)."""
    masses, rotors, speeds, xdot, psid = exact_bodies_velocity(layout)
    k = len(caster_offsets(layout))
    config = XI + PSI[:k]
    config_dot = list(xdot) + list(psid)
    kane = kane_reduced(masses, rotors, speeds, config, config_dot)
    Md = mbar_dot(kane["Mbar"], xdot, extra=list(zip(PSI[:k], psid)))
    u = sp.Matrix(speeds)
    power_residual = (u.T * Md * u)[0] / 2 - (u.T * kane["bias"])[0]
    outputs = {
        "mass_matrix": kane["Mbar"],
        "bias": kane["bias"],
        "swivel_disturbance": sp.zeros(len(speeds), 1),
        "input_matrix": B_bar(len(speeds)),
        "psi_dot": psid,
        "xi_dot": xdot,
        "kinetic_energy": kane["T"],
        "power_residual": power_residual,
    }
    return make_evaluator(EXACT_PARAM_SYMBOLS, layout, speeds, outputs), len(speeds)


def exact_lagrange_projection(layout):
    """Independent derivation of the EXACT variant, used as a cross-check of Kane's form:
    Lagrange in the full configuration Q = [xi, Psi_i, every wheel spin angle] with T from the
    body POSITIONS, M = d2T/dQdot2, c = Mdot Qdot - dT/dQ, projected with Qdot = S_Q(Q) u:
    Mbar = S_Q^T M S_Q, bias = S_Q^T (M S_Q_dot u + c(Q, S_Q u))."""
    if layout == "four-casters-free":
        speeds, xdot = [v_q, om_q, om_n], xi_dot_free()
    else:
        speeds, xdot = list(V), S_matrix() * sp.Matrix(V)
    k = len(caster_offsets(layout))
    fw = fixed_wheel_offsets(layout)
    psid = psi_dot_expressions(layout, xdot)
    spin_h = list(sp.symbols("phi_h1 phi_h2", real=True))
    spin_w = list(sp.symbols(f"phi_w1:{len(fw) + 1}", real=True))
    spin_c = list(sp.symbols(f"phi_c1:{k + 1}", real=True))
    config = XI + PSI[:k] + spin_h + spin_w + spin_c
    v_n = unit(th_n).dot(xdot[0:2, 0])
    phid_h = T_vphi() * sp.Matrix(V)
    rates = list(xdot) + list(psid) + list(phid_h) + [(v_n - b * xdot[2]) / rho_w for b in fw]
    for i, (a, b) in enumerate(caster_offsets(layout)):
        kdot = kingpin_point(a, b).jacobian(XI) * xdot
        rates.append(kdot.dot(unit(PSI[i])) / rho_cw)
    q = robot_point()
    masses = [(m_B, q + r_qcm * unit(th_q)), (m_h, q + w_q / 2 * unit_perp(th_q)),
              (m_h, q - w_q / 2 * unit_perp(th_q)), (m_n, n_point() + r_ncm * unit(th_n))]
    masses += [(m_w, n_point() + b * unit_perp(th_n)) for b in fw]
    masses += [(m_cw, kingpin_point(a, b) - d_cw * unit(PSI[i])) for i, (a, b) in enumerate(caster_offsets(layout))]
    rotors = [(I_qz, th_q), (I_hz, th_q), (I_hz, th_q), (I_hy, spin_h[0]), (I_hy, spin_h[1]), (I_nz, th_n)]
    rotors += [(I_wz, th_n) for _ in fw] + [(I_wy, s) for s in spin_w]
    rotors += [(I_cwz, PSI[i]) for i in range(k)] + [(I_cwy, s) for s in spin_c]
    nq = len(config)
    # M(Q) directly (= Hessian of T in Qdot)
    M = sp.zeros(nq, nq)
    for m, pos in masses:
        J = pos.jacobian(config)
        M += m * J.T * J
    for inertia, ang in rotors:
        j = sp.Matrix([ang]).jacobian(config)
        M += inertia * j.T * j
    qd = sp.Matrix(rates)
    Mdot = sp.zeros(nq, nq)
    for idx, qk in enumerate(config):
        if M.has(qk):
            Mdot += M.diff(qk) * qd[idx]
    dT = sp.Matrix([(qd.T * M.diff(qk) * qd)[0] / 2 if M.has(qk) else 0 for qk in config])
    c = Mdot * qd - dT
    SQ = qd.jacobian(speeds)
    SQd = sp.zeros(*SQ.shape)
    for idx, qk in enumerate(config):
        if SQ.has(qk):
            SQd += SQ.diff(qk) * qd[idx]
    u = sp.Matrix(speeds)
    Mbar = SQ.T * M * SQ
    bias = SQ.T * (M * SQd * u + c)
    return make_evaluator(EXACT_PARAM_SYMBOLS, layout, speeds, {"mass_matrix": Mbar, "bias": bias})


def exact_cases():
    """Random cases of reference_exact.json, plus numerical self-checks."""
    rng = random.Random(SEED_EXACT)
    cases, worst = {}, {}
    for layout in EXACT_LAYOUTS:
        ev, ns = derive_exact(layout)
        ev_lag = exact_lagrange_projection(layout)
        lst, w = [], 0
        for _ in range(N_CASES):
            params = draw_params(rng, layout, EXACT_KEYS)
            state = draw_state(rng, layout, ns)
            out = ev(params, state)
            u = [mp.mpf(x) for x in state[-ns:]]
            with mp.workdps(DPS):
                M = out["mass_matrix"]
                T2 = sum(u[i] * M[i][j] * u[j] for i in range(ns) for j in range(ns)) / 2
                scale = out["kinetic_energy"]
                lag = ev_lag(params, state)
                w = max(w, abs(T2 - scale) / scale, abs(out["power_residual"]) / scale,
                        max_rel_diff(lag["mass_matrix"], M), max_rel_diff(lag["bias"], out["bias"]))
            lst.append({
                "params": params,
                "state": state,
                "mass_matrix": to_float(out["mass_matrix"]),
                "bias": to_float(out["bias"]),
                "swivel_disturbance": to_float(out["swivel_disturbance"]),
                "input_matrix": to_float(out["input_matrix"]),
                "psi_dot": to_float(out["psi_dot"]),
                "xi_dot": to_float(out["xi_dot"]),
                "kinetic_energy": to_float(out["kinetic_energy"]),
            })
        cases[layout] = lst
        worst[layout] = w
    return cases, worst


# --------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------
def write_json(path, seed, conventions, cases):
    doc = {
        "generator": "tools/derive/derive.py",
        "seed": seed,
        "conventions": conventions,
        "cases": cases,
    }
    path.write_text(json.dumps(doc, indent=2) + "\n")


def txt(expr):
    """Plain-text rendering of an expression."""
    return sp.sstr(expr)


def tex(expr):
    return sp.latex(expr)


def closed_forms_markdown(models):
    """Text of closed_forms.md."""
    L = []
    L.append("# Closed forms of the reduced dynamics (PAPER variant)\n")
    L.append("Generated by `tools/derive/derive.py`; every expression below was proven equal to the raw")
    L.append("Lagrange derivation (paper eqs 14-20, projection with S_bar = [S; T_vphi]) and to Kane's")
    L.append("form by SymPy. Do not edit by hand.\n")
    L.append("Notation: Delta = theta_n - theta_q (hitch angle), beta_i = Psi_i - theta_n (caster heading")
    L.append("relative to the trailer), s = sin(Delta), c = cos(Delta), R = r_pn, r = r_qp. Equation:")
    L.append("`Mbar(Delta) v_dot + nbar v + tau_d = B_bar tau`, v = [v_q, omega_q], tau = [tau_left, tau_right].\n")
    L.append("Kinematics (eq 4): v_n = c v_q - r s omega_q (forward speed of n),")
    L.append("thetadot_n = -(s v_q + r c omega_q)/R, Deltadot = thetadot_n - omega_q,")
    L.append("xi_dot = [cos(theta_n) v_n, sin(theta_n) v_n, thetadot_n, omega_q].\n")
    L.append("B_bar = T_vphi^T = (1/rho_h) [[1, 1], [-w_q/2, w_q/2]] (eq 20 with rho_n -> rho_h).\n")
    for layout in LAYOUTS:
        f = closed_forms(layout)
        defs = lumped_constants(layout)
        L.append(f"## Layout `{layout}`\n")
        L.append("Casters (a_i, b_i) from n in the trailer frame: " +
                 ", ".join(f"c{i + 1} = ({txt(a)}, {txt(b)})" for i, (a, b) in enumerate(caster_offsets(layout))) +
                 (" ; fixed wheels at n +- (w_n/2) e_n_perp." if fixed_wheel_offsets(layout) else " ; no fixed wheels."))
        L.append("")
        L.append("### Lumped constants\n")
        L.append("Trailer side (about n) and robot side (about q, driving-wheel spin included):\n")
        L.append("```")
        for sym in (m_t, I_t, e_t, m_r, I_r):
            L.append(f"{txt(sym)} = {txt(defs[sym])}")
        L.append("```\n")
        L.append("Paper grouping (moments about the hitch p; corrected forms of m_T, I_tr (29), I_B (31), e_1, e_2):\n")
        L.append("```")
        for sym in (m_T, I_tr, I_B, e_1, e_2):
            L.append(f"{txt(sym)} = {txt(defs[sym])}")
        L.append("```")
        L.append("(m_T = m_B + 2 m_h + m_t, I_tr = (m_B + 2 m_h) R^2 + I_t, e_1 = (m_B + 2 m_h) R + e_t.)")
        if layout == "fixed-casters":
            L.append("With the paper's implicit COM r_ncm = l/2: m_n r_ncm^2 = m_n l^2/4 (the '1/4 m_n' of (29)) and")
            L.append("e_t = l (m_n/2 + 2 m_cw), e_1 = (m_B + 2 m_h) R + l m_n/2 + 2 l m_cw.")
        L.append("")
        L.append("### Mass matrix\n")
        L.append("```")
        for key in ("M11", "M12", "M22"):
            L.append(f"{key} = {txt(f[key])}")
        L.append("# paper grouping (eq 28, corrected last term of M22: I_B, not I_tr)")
        for key in ("M11", "M12", "M22"):
            L.append(f"{key} = {txt(f[key + '_paper'])}")
        L.append("```\n")
        L.append("LaTeX:\n")
        for key in ("M11", "M12", "M22"):
            L.append(f"$$\\bar M_{{{key[1:]}}} = {tex(f[key])}$$\n")
        L.append("### Coriolis/centripetal term nbar v\n")
        L.append("Vector form (unique):\n")
        L.append("```")
        L.append(f"(nbar v)_1 = {txt(f['bias1'])}")
        L.append(f"(nbar v)_2 = {txt(f['bias2'])}")
        L.append("```\n")
        L.append("Matrix form with entries linear in (omega_q, thetadot_n, Deltadot), the paper's grouping of (30);")
        L.append("with it dMbar/dt - 2 nbar is skew-symmetric (checked symbolically):\n")
        L.append("```")
        for key in ("n11", "n12", "n21", "n22"):
            L.append(f"{key} = {txt(f[key])}")
        L.append("# paper grouping (eq 30 corrected)")
        for key in ("n11", "n12", "n21", "n22"):
            L.append(f"{key} = {txt(f[key + '_paper'])}")
        L.append("```\n")
        L.append("### Caster swivel rates (no lateral slip of the wheel centre)\n")
        L.append("```")
        for i, p in enumerate(f["psi_dot"]):
            L.append(f"Psidot_{i + 1} = {txt(p)}")
        L.append("```\n")
        L.append("### Swivel disturbance tau_d = sum_i m_cw d_cw Psidot_i^2 J_ki^T e_Psi_i\n")
        L.append("```")
        for i, t in enumerate(f["tau_d_terms"]):
            L.append(f"caster {i + 1}: [{txt(t[0])},")
            L.append(f"            {txt(t[1])}]")
        L.append("```\n")
        L.append("Per caster: tau_d_i = (m_cw d_cw / R) Psidot_i^2 [ (R c + b_i s) cos(beta_i) - a_i s sin(beta_i),")
        L.append("r ((b_i c - R s) cos(beta_i) - a_i c sin(beta_i)) ].\n")
        L.append("### SymPy's own simplification of Mbar (canonical trig normal form of the raw Lagrange result)\n")
        L.append("```")
        m = models[layout]
        for (i, j) in ((0, 0), (0, 1), (1, 1)):
            L.append(f"M{i + 1}{j + 1} = {txt(simplify_relative(m.Mbar[i, j], layout))}")
        L.append("```\n")
        L.append("(SymPy's canonical form of nbar v -- sin^2 -> 1 - cos^2 -- is correct but not readable;")
        L.append("the structured forms above were proven equal to it.)\n")
    return "\n".join(L) + "\n"


def print_closed_forms():
    for layout in LAYOUTS:
        f = closed_forms(layout)
        defs = lumped_constants(layout)
        print(f"\n=== {layout} ===")
        for sym in (m_t, I_t, e_t, m_r, I_r, m_T, I_tr, I_B, e_1, e_2):
            print(f"  {txt(sym)} = {txt(defs[sym])}")
        for key in ("M11", "M12", "M22", "bias1", "bias2", "n11", "n12", "n21", "n22"):
            print(f"  {key} = {txt(f[key])}")
        for i, p in enumerate(f["psi_dot"]):
            print(f"  Psidot_{i + 1} = {txt(p)}")
        for j in range(2):
            print(f"  tau_d[{j + 1}] = {txt(f['tau_d'][j])}")


def main(argv):
    quiet = "--quiet" in argv
    t0 = time.time()
    check_S()
    print("[kinematics] eq (4) == solution of the constraints (q_dot = v_q e_q, no lateral slip at n): OK")
    models = {}
    all_ok = True
    for layout in LAYOUTS:
        models[layout] = derive_paper(layout)
        for name, ok in models[layout].checks:
            all_ok &= ok
            print(f"[{layout}] {name}: {'OK' if ok else 'FAILED'}")
    if not all_ok:
        raise SystemExit("symbolic checks failed")
    if not quiet:
        print_closed_forms()
    (HERE / "closed_forms.md").write_text(closed_forms_markdown(models))
    cases, worst = paper_cases(models)
    for layout, w in worst.items():
        print(f"[{layout}] numeric self-check (Kane vs Lagrange, T vs v^T M v / 2): max rel diff {mp.nstr(w, 3)}")
        if w > mp.mpf(10) ** (-(DPS - 6)):
            raise SystemExit("numeric self-check failed")
    write_json(HERE / "reference_paper.json", SEED, CONVENTIONS_PAPER, cases)
    print(f"wrote {HERE / 'reference_paper.json'}")
    if "--no-exact" not in argv:
        ecases, eworst = exact_cases()
        for layout, w in eworst.items():
            print(f"[exact {layout}] numeric self-check (Kane vs Lagrange projection, T vs u^T M u / 2, "
                  f"power u^T bias - u^T Mdot u / 2): "
                  f"max rel {mp.nstr(w, 3)}")
            if w > mp.mpf(10) ** (-(DPS - 6)):
                raise SystemExit("exact numeric self-check failed")
        write_json(HERE / "reference_exact.json", SEED_EXACT, CONVENTIONS_EXACT, ecases)
        print(f"wrote {HERE / 'reference_exact.json'}")
    print(f"done in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
