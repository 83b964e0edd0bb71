#!/usr/bin/env python3
"""Evaluate the paper's PRINTED formulas next to the derived model and write ERRATA.md.

For every checked equation this script evaluates, at the random states of reference_paper.json
(30 significant digits, mpmath):
  * the formula as printed (after the obvious text-extraction repairs listed per equation),
  * the derived value (tools/derive/derive.py: Lagrange projection, verified against Kane),
  * the corrected formula (which must agree with the derivation to ~1e-28),
and reports "right as printed" or "wrong" with the maximum relative discrepancy
max_cases |printed - derived| / |derived| (entry-wise; for vector quantities the infinity norm
over the entries of one case).

The COM of the fixed-casters trailer is not stated in the paper; eqs (29), (30) and e_1 put it
l/2 ahead of n.  The (28)-(31) comparisons therefore use the fixed-casters reference states
with trailer.com_offset replaced by l/2 (all other parameters and the states unchanged); the
corrected forms for a general COM offset r_ncm are given in closed_forms.md.

Run:  python3 tools/derive/paper_vs_derived.py    (writes tools/derive/ERRATA.md)
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import mpmath as mp
import sympy as sp

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.dont_write_bytecode = True  # keep tools/derive free of __pycache__
import derive as D  # noqa: E402

RIGHT_TOL = mp.mpf(10) ** -20      # "right as printed" threshold on the relative discrepancy


# --------------------------------------------------------------------------------------------
# Derived values (evaluators built from derive.py)
# --------------------------------------------------------------------------------------------
def build_evaluators():
    """mpmath evaluators of the derived quantities needed here, per layout."""
    evs = {}
    for layout in D.LAYOUTS:
        m = D.derive_paper(layout, verify=False)
        k = len(D.caster_offsets(layout))
        cdots = []
        for i, (a, b) in enumerate(D.caster_offsets(layout)):
            c = D.kingpin_point(a, b) - D.d_cw * D.unit(D.PSI[i])
            cdots.append(c.jacobian(D.XI) * m.xi_dot + sp.diff(c, D.PSI[i]) * m.psi_dot[i])
        lump = D.lumped_constants(layout)
        plus = D.lagrange_reduced(layout, dT_sign=+1)
        outputs = {
            "mass_matrix": m.Mbar,
            "bias": m.nbar_v,
            "bias_eq16_sign": plus["nbar_v"],
            "swivel_disturbance": m.tau_d,
            "input_matrix": m.B,
            "psi_dot": m.psi_dot,
            "xi_dot": m.xi_dot,
            "mass_matrix_dot": D.mbar_dot(m.Mbar, m.xi_dot),
            "caster_velocity": [e for cd in cdots for e in cd],
            "T_vphi": D.T_vphi(),
            "S": D.S_matrix(),
            "lumped": [lump[s] for s in (D.m_T, D.I_tr, D.I_B, D.e_1, D.e_2)],
            "kinetic_energy": m.T,
        }
        evs[layout] = D.make_evaluator(D.PARAM_SYMBOLS, layout, D.V, outputs)
        assert k == len(m.psi_dot)
    return evs


@dataclass
class Case:
    """One evaluation point: mpf parameters/state and the derived values."""
    layout: str
    p: dict
    st: list
    der: dict

    # state accessors -------------------------------------------------------------------
    @property
    def th_n(self):
        return self.st[2]

    @property
    def th_q(self):
        return self.st[3]

    @property
    def psi(self):
        return self.st[4:-2]

    @property
    def v(self):
        return self.st[-2]

    @property
    def w(self):
        return self.st[-1]

    @property
    def D(self):
        return self.th_n - self.th_q

    def beta(self, i):
        return self.psi[i] - self.th_n


def load_cases(evs, com_at_half_length=False):
    """Reference cases of reference_paper.json, re-evaluated at 30 digits (optionally with the
    fixed-casters trailer COM moved to l/2, the paper's implicit assumption)."""
    doc = json.loads((HERE / "reference_paper.json").read_text())
    out = {}
    with mp.workdps(D.DPS):
        for layout in D.LAYOUTS:
            lst = []
            for c in doc["cases"][layout]:
                params = dict(c["params"])
                if com_at_half_length and layout == "fixed-casters":
                    params["trailer.com_offset"] = params["trailer.length"] / 2
                der = evs[layout](params, c["state"])
                p = {k: mp.mpf(x) for k, x in params.items()}
                lst.append(Case(layout, p, [mp.mpf(x) for x in c["state"]], der))
            out[layout] = lst
    return out


# --------------------------------------------------------------------------------------------
# Printed formulas
# --------------------------------------------------------------------------------------------
def P(case):
    """Short parameter names of a case (mpf)."""
    p = case.p
    return dict(
        mB=p["robot.body_mass"], rqcm=p["robot.com_offset"], Iq=p["robot.body_inertia"],
        mh=p["robot.wheel_mass"], rho=p["robot.wheel_radius"], wq=p["robot.wheel_separation"],
        Ihy=p["robot.wheel_spin_inertia"], Ihz=p["robot.wheel_yaw_inertia"], r=p["robot.hitch_offset"],
        mn=p["trailer.body_mass"], rncm=p["trailer.com_offset"], In=p["trailer.body_inertia"],
        R=p["trailer.hitch_to_axle"], l=p["trailer.length"], wn=p["trailer.width"],
        mw=p["trailer.fixed_wheel_mass"], Iwz=p["trailer.fixed_wheel_yaw_inertia"],
        mcw=p["trailer.caster.mass"], d=p["trailer.caster.trail"])


def eq1_v(case, factor_omega=1):
    """Eq (1) read as v = (rho_h/2) [[1, 1], [-1/w_q, 1/w_q]] phi_dot (factor_omega=2: corrected)."""
    q = P(case)
    phid = [sum(case.der["T_vphi"][i][j] * [case.v, case.w][j] for j in range(2)) for i in range(2)]
    vq = q["rho"] / 2 * (phid[0] + phid[1])
    wq = q["rho"] / 2 * factor_omega * (-phid[0] + phid[1]) / q["wq"]
    return [vq, wq]


def eq3_rows(case, corrected=False):
    """Rows of L_xi (eq 3) times S (eq 4): must vanish for a constraint of (4)."""
    thn, thq, D_ = case.th_n, case.th_q, case.D
    q = P(case)
    if corrected:
        row1 = [-mp.sin(thn), mp.cos(thn), 0, 0]
    else:
        row1 = [mp.cos(thn), mp.sin(thn), 0, mp.sin(D_) * q["r"]]
    row2 = [-mp.sin(thq), mp.cos(thq), mp.cos(D_) * q["R"], q["r"]]
    S = case.der["S"]
    res = []
    for row in (row1, row2):
        res.append([sum(row[i] * S[i][j] for i in range(4)) for j in range(2)])
    return res


def eq4_constraint_solution(case):
    """xi_dot solved from the physical constraints (no lateral slip at q and n, q_dot . e_q = v_q,
    theta_q_dot = omega_q) -- independent of the printed S."""
    q = P(case)
    thn, thq, D_ = case.th_n, case.th_q, case.D
    # q_dot = n_dot + R thdot_n e_n_perp + r thdot_q e_q_perp
    A = mp.matrix([
        [-mp.sin(thq), mp.cos(thq), q["R"] * mp.cos(D_), q["r"]],        # e_q_perp . q_dot = 0
        [-mp.sin(thn), mp.cos(thn), 0, 0],                                 # e_n_perp . n_dot = 0
        [mp.cos(thq), mp.sin(thq), -q["R"] * mp.sin(D_), 0],                 # e_q . q_dot = v_q
        [0, 0, 0, 1],
    ])
    rhs = mp.matrix([0, 0, case.v, case.w])
    x = mp.lu_solve(A, rhs)
    return [x[i] for i in range(4)]


def eq4_printed(case):
    q = P(case)
    thn, D_ = case.th_n, case.D
    S = [[mp.cos(thn) * mp.cos(D_), -mp.cos(thn) * mp.sin(D_) * q["r"]],
         [mp.sin(thn) * mp.cos(D_), -mp.sin(thn) * mp.sin(D_) * q["r"]],
         [-mp.sin(D_) / q["R"], -mp.cos(D_) * q["r"] / q["R"]],
         [0, 1]]
    return [S[i][0] * case.v + S[i][1] * case.w for i in range(4)]


def eq8_10_printed(case):
    """Caster contact-point velocities (8) (fixed-casters) / (9)-(10) (four-casters), with
    theta_1 -> theta_n, '1' -> l, '1/2' -> l/2.  Returns [vx1, vy1, vx2, vy2, ...]."""
    q = P(case)
    thn = case.th_n
    xd, yd, thd = case.der["xi_dot"][0], case.der["xi_dot"][1], case.der["xi_dot"][2]
    psd = case.der["psi_dot"]
    s, c = mp.sin(thn), mp.cos(thn)
    L = q["l"] if case.layout == "fixed-casters" else q["l"] / 2
    h = q["wn"] / 2
    d = q["d"]
    terms = [
        (-(L * s + h * c), -(h * s - L * c)),     # c1
        (-(L * s - h * c), +(h * s + L * c)),     # c2
        (+(L * s - h * c), -(h * s + L * c)),     # c3 (eq 10)
        (+(L * s + h * c), +(h * s - L * c)),     # c4 (eq 10)
    ]
    out = []
    for i in range(len(case.psi)):
        P_ = case.psi[i]
        out.append(d * mp.sin(P_) * psd[i] + terms[i][0] * thd + xd)
        out.append(-d * mp.cos(P_) * psd[i] + terms[i][1] * thd + yd)
    return out


def eq12_13_printed(case):
    """Swivel rates (12) (fixed-casters) / (12) with l -> l/2 and (13) (four-casters)."""
    q = P(case)
    D_, v, w = case.D, case.v, case.w
    s, c = mp.sin(D_), mp.cos(D_)
    R, r, d, h = q["R"], q["r"], q["d"], q["wn"] / 2
    L = q["l"] if case.layout == "fixed-casters" else q["l"] / 2
    out = []
    for i in range(len(case.psi)):
        sb, cb = mp.sin(case.beta(i)), mp.cos(case.beta(i))
        if i == 0:
            val = (-v / (d * R) * (L * s * cb + (h * s + R * c) * sb)
                   + w * r / (d * R) * ((R * s - h * c) * sb - L * c * cb))
        elif i == 1:
            val = (-v / (d * R) * (L * s * cb - (h * s - R * c) * sb)
                   + w * r / (d * R) * ((R * s + h * c) * sb - L * c * cb))
        elif i == 2:
            val = (-v / (d * R) * (-L * s * cb + (h * s + R * c) * sb)
                   + w * r / (d * R) * ((R * s - h * c) * sb + L * c * cb))
        else:
            val = (-v / (d * R) * (-L * s * cb - (h * s - R * c) * sb)
                   + w * r / (d * R) * ((R * s + h * c) * sb + L * c * cb))
        out.append(val)
    return out


def lumped_printed(case, quarter_mn_length=True, e1_literal=True):
    """m_T, I_tr (29), I_B (31), e_1, e_2 as printed.

    quarter_mn_length: '1/4 m_n' read as '1/4 m_n l^2' (else literally 1/4 m_n);
    e1_literal: 'e_1 = m_B + 2 m_h r_pn + l m_n/2 + 2 l m_cw' (else (m_B + 2 m_h) r_pn + ...)."""
    q = P(case)
    mT = q["mB"] + 2 * q["mh"] + q["mn"] + 2 * q["mw"] + 2 * q["mcw"]
    quarter = q["mn"] * q["l"] ** 2 / 4 if quarter_mn_length else q["mn"] / 4
    Itr = ((2 * q["mh"] + q["mB"]) * q["R"] ** 2 + q["In"] + quarter
           + q["mcw"] * (q["wn"] ** 2 / 2 + 2 * q["l"] ** 2) + 2 * q["Iwz"] + q["wn"] ** 2 / 2 * q["mw"])
    IB = (q["mB"] * (q["r"] + q["rqcm"]) ** 2 + 2 * q["mh"] * (q["r"] ** 2 + q["wq"] ** 2 / 4)
          + q["Iq"] + 2 * q["Ihz"])
    if e1_literal:
        e1 = q["mB"] + 2 * q["mh"] * q["R"] + q["l"] * q["mn"] / 2 + 2 * q["l"] * q["mcw"]
    else:
        e1 = (q["mB"] + 2 * q["mh"]) * q["R"] + q["l"] * q["mn"] / 2 + 2 * q["l"] * q["mcw"]
    e2 = (q["mB"] + 2 * q["mh"]) * q["r"] + q["rqcm"] * q["mB"]
    return dict(mT=mT, Itr=Itr, IB=IB, e1=e1, e2=e2)


def eq28_printed(case, last_term="Itr"):
    """Mbar of (28) with the lumped constants of (29)-(31) ('1/4 m_n' -> '1/4 m_n l^2')."""
    q = P(case)
    k = lumped_printed(case)
    s, c = mp.sin(case.D), mp.cos(case.D)
    R, r = q["R"], q["r"]
    M11 = 2 * q["Ihy"] / q["rho"] ** 2 + k["Itr"] / R ** 2 * s ** 2 + k["mT"] * c ** 2
    M12 = (k["Itr"] / R ** 2 - k["mT"]) * s * c * r
    M22 = (q["Ihy"] * q["wq"] ** 2 / (2 * q["rho"] ** 2) + (k["Itr"] / R ** 2 * c ** 2 + k["mT"] * s ** 2) * r ** 2
           - 2 * k["e2"] * r + k[last_term])
    return [[M11, M12], [M12, M22]]


def eq30_printed(case, e1_literal=True, n12_inertia="IB", row2="printed"):
    """nbar of (30) ('Delta theta' -> Delta theta_dot), returned as the matrix [[n11, n12], [n21, n22]].

    row2 = 'printed': [-n12, -n11]; 'corrected': the derived second row (paper grouping)."""
    q = P(case)
    k = lumped_printed(case, e1_literal=e1_literal)
    s, c = mp.sin(case.D), mp.cos(case.D)
    R, r = q["R"], q["r"]
    thd_n = case.der["xi_dot"][2]
    thd_q = case.w
    Dd = thd_n - thd_q
    Iz = k[n12_inertia]
    n11 = c * s * (k["Itr"] / R ** 2 - k["mT"]) * Dd
    n12 = -k["e2"] * thd_q + k["e1"] * thd_n * r / R - Dd * r / R ** 2 * (k["mT"] * c ** 2 * R ** 2 + Iz * s ** 2)
    if row2 == "printed":
        n21, n22 = -n12, -n11
    else:
        n21 = k["e2"] * thd_q - k["e1"] * thd_n * r / R + Dd * r / R ** 2 * (k["mT"] * s ** 2 * R ** 2 + k["Itr"] * c ** 2)
        n22 = -r ** 2 * n11
    return [[n11, n12], [n21, n22]]


def matvec(A, x):
    return [sum(A[i][j] * x[j] for j in range(len(x))) for i in range(len(A))]


def eq21_23_printed(case, prefactor_half=True, l_sign=1, cos34_sign=1):
    """Swivel disturbance (21)-(22) (fixed-casters) / (21)+(23) (four-casters), 'psi^2' -> Psi_dot^2.

    l_sign=-1 flips every l-term, cos34_sign=-1 flips the cos-terms of casters 3, 4 in row 2."""
    q = P(case)
    s, c = mp.sin(case.D), mp.cos(case.D)
    R, r, h, l = q["R"], q["r"], q["wn"] / 2, q["l"]
    ps2 = [x ** 2 for x in case.der["psi_dot"]]
    cb = [mp.cos(case.beta(i)) for i in range(len(case.psi))]
    sb = [mp.sin(case.beta(i)) for i in range(len(case.psi))]
    pref = q["d"] * q["mcw"] / (2 * R) if prefactor_half else q["d"] * q["mcw"] / R
    L = l_sign * l
    if case.layout == "fixed-casters":
        t1 = (ps2[0] * ((h * s + R * c) * cb[0] + L * s * sb[0])
              + ps2[1] * (-(h * s - R * c) * cb[1] + L * s * sb[1]))
        t2 = (r * ps2[0] * ((h * c - R * s) * cb[0] + L * c * sb[0])
              + r * ps2[1] * (-(h * c + R * s) * cb[1] + L * c * sb[1]))
    else:
        t1 = (ps2[0] * (2 * (h * s + R * c) * cb[0] + L * s * sb[0])
              + ps2[1] * (-2 * (h * s - R * c) * cb[1] + L * s * sb[1])
              + ps2[2] * (2 * (h * s + R * c) * cb[2] - L * s * sb[2])
              + ps2[3] * (-2 * (h * s - R * c) * cb[3] - L * s * sb[3]))
        t2 = (r * ps2[0] * (2 * (h * c - R * s) * cb[0] + L * c * sb[0])
              + r * ps2[1] * (-2 * (h * c + R * s) * cb[1] + L * c * sb[1])
              + r * ps2[2] * (cos34_sign * -2 * (h * c - R * s) * cb[2] - L * c * sb[2])
              + r * ps2[3] * (cos34_sign * 2 * (h * c + R * s) * cb[3] - L * c * sb[3]))
    return [pref * t1, pref * t2]


# --------------------------------------------------------------------------------------------
# Comparison machinery
# --------------------------------------------------------------------------------------------
def flat(x):
    if isinstance(x, (list, tuple)):
        out = []
        for y in x:
            out.extend(flat(y))
        return out
    return [x]


def discrepancy(cases, printed, derived):
    """(max relative, max absolute) discrepancy over the cases; relative = inf-norm of the
    difference over inf-norm of the derived value, per case.  When the derived value is
    identically 0 (residual checks) the relative discrepancy is the absolute one."""
    rel, ab = mp.mpf(0), mp.mpf(0)
    with mp.workdps(D.DPS):
        for c in cases:
            p, d = flat(printed(c)), flat(derived(c))
            diff = max(abs(a - b) for a, b in zip(p, d))
            scale = max(abs(b) for b in d)
            ab = max(ab, diff)
            rel = max(rel, diff / scale if scale != 0 else diff)
    return rel, ab


def derived_is_zero(cases, derived):
    return all(x == 0 for c in cases for x in flat(derived(c)))


@dataclass
class Check:
    eq: str
    quantity: str
    printed_text: str
    verdict_text: str           # what differs (empty when right)
    corrected_text: str
    cases_key: str              # "fixed-casters", "four-casters", "both", "fixed-com" (COM at l/2)
    printed: object
    derived: object
    corrected: object = None
    expect_right: bool = False
    extra: str = ""
    verdict_override: str = ""  # table verdict when "right" needs a qualifier (e.g. a typo)


def fmt(x):
    return mp.nstr(x, 3) if x != 0 else "0"


def run_checks(checks, case_sets):
    results = []
    for ch in checks:
        if ch.cases_key == "both":
            cases = case_sets["fixed-casters"] + case_sets["four-casters"]
        else:
            cases = case_sets[ch.cases_key]
        rel, ab = discrepancy(cases, ch.printed, ch.derived)
        right = rel < RIGHT_TOL
        if right != ch.expect_right:
            raise SystemExit(f"{ch.eq} {ch.quantity}: expected {'right' if ch.expect_right else 'wrong'}, "
                             f"got relative discrepancy {fmt(rel)}")
        crel = None
        if ch.corrected is not None:
            crel, _ = discrepancy(cases, ch.corrected, ch.derived)
            if crel > RIGHT_TOL:
                raise SystemExit(f"{ch.eq} {ch.quantity}: corrected form disagrees ({fmt(crel)})")
        results.append((ch, derived_is_zero(cases, ch.derived), rel, ab, crel))
        print(f"{ch.eq:>10} {ch.quantity:<42} {'right' if right else 'WRONG':<6} rel {fmt(rel):>9}  abs {fmt(ab):>9}"
              + (f"  corrected rel {fmt(crel)}" if crel is not None else ""))
    return results


def define_checks():
    """All checked equations: printed vs derived (vs corrected)."""
    der = lambda key: (lambda c: c.der[key])  # noqa: E731
    vel = lambda c: [c.v, c.w]  # noqa: E731
    chks = []
    # ---- eq (1)
    chks.append(Check(
        "(1)", "v from the wheel rates",
        "v = (rho_h/2) [[1, 1], [-1, 1], [1/w_q, 1/w_q]] phi_dot (a garbled 3x2 block; read as (rho_h/2) "
        "[[1, 1], [-1/w_q, 1/w_q]] phi_dot)",
        "omega_q comes out a factor 2 too small: it must be the inverse of T_vphi (27).",
        "v = (rho_h/2) [[1, 1], [-2/w_q, 2/w_q]] [phi1_dot, phi2_dot]  (v_q = rho_h (phi1_dot + phi2_dot)/2, "
        "omega_q = rho_h (phi2_dot - phi1_dot)/w_q)",
        "both", lambda c: eq1_v(c), vel, lambda c: eq1_v(c, factor_omega=2)))
    # ---- eq (3)
    chks.append(Check(
        "(3)", "row 1 of L_xi, residual L_1 S",
        "L_1 = [cos(theta_n), sin(theta_n), 0, sin(Delta) r_qp]",
        "not a constraint of (4): L_1 S = [cos(Delta), 0] != 0 (it annihilates the omega_q column only).",
        "L_1 = [-sin(theta_n), cos(theta_n), 0, 0]  (no lateral velocity at n)",
        "both", lambda c: eq3_rows(c)[0], lambda c: [0, 0], lambda c: eq3_rows(c, corrected=True)[0]))
    chks[-1].extra = "Residual = max |entry of L_1 S| (the derived value is 0)."
    chks.append(Check(
        "(3)", "row 2 of L_xi, residual L_2 S",
        "L_2 = [-sin(theta_q), cos(theta_q), cos(Delta) r_pn, r_qp]",
        "", "(no lateral velocity at q)",
        "both", lambda c: eq3_rows(c)[1], lambda c: [0, 0], expect_right=True))
    # ---- eq (4)
    chks.append(Check(
        "(4)", "xi_dot = S v",
        "S = [[c_thn c_D, -c_thn s_D r_qp], [s_thn c_D, -s_thn s_D r_qp], [-s_D/r_pn, -c_D r_qp/r_pn], [0, 1]]",
        "", "", "both", eq4_printed, eq4_constraint_solution, expect_right=True))
    chks[-1].extra = ("Derived value: xi_dot solved numerically from the physical constraints (no lateral slip at "
                      "q and at n, q_dot . e_q = v_q, theta_q_dot = omega_q).")
    # ---- eqs (8)-(10)
    chks.append(Check(
        "(8)", "caster contact velocities, fixed-casters",
        "v_ci = [d_cw s_Psi Psi_dot - (1 s_thn +- w_n/2 c_thn) theta_n_dot + x_n_dot, ...] with '1' = l",
        "", "", "fixed-casters", eq8_10_printed, der("caster_velocity"), expect_right=True))
    chks.append(Check(
        "(9)-(10)", "caster contact velocities, four-casters",
        "as (8) with theta_1_dot = theta_n_dot and '1/2' = l/2; (10) for c3, c4",
        "", "", "four-casters", eq8_10_printed, der("caster_velocity"), expect_right=True))
    # ---- eqs (12), (13)
    chks.append(Check(
        "(12)", "swivel rates Psi_dot_1,2, fixed-casters",
        "Psi_dot_c1 = -v_q/(d_cw r_pn) (l s_D c_b1 + (w_n/2 s_D + r_pn c_D) s_b1) + omega_q r_qp/(d_cw r_pn) "
        "((r_pn s_D - w_n/2 c_D) s_b1 - l c_D c_b1), b_i = Psi_i - theta_n; Psi_dot_c2 likewise",
        "", "", "fixed-casters", eq12_13_printed, der("psi_dot"), expect_right=True))
    chks.append(Check(
        "(12)-(13)", "swivel rates Psi_dot_1..4, four-casters",
        "(12) with l -> l/2 for c1, c2; (13) for c3, c4 ('1/2' = l/2)",
        "", "", "four-casters", eq12_13_printed, der("psi_dot"), expect_right=True))
    # ---- eq (16) sign
    chks.append(Check(
        "(16)", "sign of dE/dxi (effect on nbar v)",
        "d/dt(dE/dxi_bar_dot) + dE/dxi_bar = F - L^T lambda",
        "the sign of dE/dxi_bar is wrong (Lagrange: d/dt(dE/dq_dot) - dE/dq = F); with '+' the projected "
        "nbar v changes.",
        "d/dt(dE/dxi_bar_dot) - dE/dxi_bar = F - L^T lambda",
        "both", der("bias_eq16_sign"), der("bias")))
    chks[-1].extra = ("Evaluated by redoing the projection (20) with c = Mdot xi_bar_dot + dT/dxi_bar; Mbar is "
                      "unaffected. The printed (28), (30) do not follow this sign either (likely a typo).")
    # ---- eq (20)
    chks.append(Check(
        "(20)", "B_bar",
        "B_bar = (1/rho_n) [[1, 1], [-w_q/2, w_q/2]]  (rho_n read as rho_h)",
        "", "B_bar = T_vphi^T; 'rho_n' is a typo for rho_h (no rho_n exists).",
        "both", lambda c: [[1 / P(c)["rho"], 1 / P(c)["rho"]], [-P(c)["wq"] / (2 * P(c)["rho"]), P(c)["wq"] / (2 * P(c)["rho"])]],
        der("input_matrix"), expect_right=True, verdict_override="typo: rho_n for rho_h; right with rho_h"))
    # ---- lumped constants
    lump = lambda i: (lambda c: c.der["lumped"][i])  # noqa: E731
    chks.append(Check(
        "m_T", "total mass", "m_T = m_B + 2 m_h + m_n + 2 m_w + 2 m_cw", "", "",
        "fixed-com", lambda c: lumped_printed(c)["mT"], lump(0), expect_right=True))
    chks.append(Check(
        "(29)", "I_tr, literal '1/4 m_n'",
        "I_tr = (2 m_h + m_B) r_pn^2 + I_n + 1/4 m_n + m_cw (w_n^2/2 + 2 l^2) + 2 I_w^z + w_n^2/2 m_w",
        "'1/4 m_n' has lost its length factor (dimensionally inconsistent).",
        "I_tr = (2 m_h + m_B) r_pn^2 + I_n^z + 1/4 m_n l^2 + m_cw (w_n^2/2 + 2 l^2) + 2 I_w^z + w_n^2/2 m_w "
        "(COM at l/2; in general m_n r_ncm^2 instead of 1/4 m_n l^2)",
        "fixed-com", lambda c: lumped_printed(c, quarter_mn_length=False)["Itr"], lump(1),
        lambda c: lumped_printed(c)["Itr"]))
    chks.append(Check(
        "(31)", "I_B", "I_B = m_B (r_qp + r_qcm)^2 + 2 m_h (r_qp^2 + w_q^2/4) + I_q^z + 2 I_h^z", "", "",
        "fixed-com", lambda c: lumped_printed(c)["IB"], lump(2), expect_right=True))
    chks.append(Check(
        "e_2", "e_2", "e_2 = (m_B + 2 m_h) r_qp + r_qcm m_B", "", "",
        "fixed-com", lambda c: lumped_printed(c)["e2"], lump(4), expect_right=True))
    chks.append(Check(
        "e_1", "e_1, literal",
        "e_1 = m_B + 2 m_h r_pn + l m_n/2 + 2 l m_cw   ('I' read as l)",
        "garbled and dimensionally inconsistent: m_B is not multiplied by r_pn.",
        "e_1 = (m_B + 2 m_h) r_pn + l m_n/2 + 2 l m_cw  (COM at l/2; in general (m_B + 2 m_h) r_pn + m_n r_ncm "
        "+ m_cw sum_i a_i)",
        "fixed-com", lambda c: lumped_printed(c)["e1"], lump(3), lambda c: lumped_printed(c, e1_literal=False)["e1"]))
    # ---- eq (28)
    M = lambda i, j: (lambda c: c.der["mass_matrix"][i][j])  # noqa: E731
    chks.append(Check(
        "(28)", "M11", "M11 = 2 I_h^y/rho_h^2 + I_tr/r_pn^2 s_D^2 + m_T c_D^2", "", "",
        "fixed-com", lambda c: eq28_printed(c)[0][0], M(0, 0), expect_right=True))
    chks.append(Check(
        "(28)", "M12 = M21", "M12 = (I_tr/r_pn^2 - m_T) s_D c_D r_qp", "", "",
        "fixed-com", lambda c: eq28_printed(c)[0][1], M(0, 1), expect_right=True))
    chks.append(Check(
        "(28)", "M22",
        "M22 = I_h^y w_q^2/(2 rho_h^2) + (I_tr/r_pn^2 c_D^2 + m_T s_D^2) r_qp^2 - 2 e_2 r_qp + I_tr",
        "the last term is the trailer inertia I_tr (counted twice); it must be the robot inertia about the "
        "hitch, I_B of (31).",
        "M22 = I_h^y w_q^2/(2 rho_h^2) + (I_tr/r_pn^2 c_D^2 + m_T s_D^2) r_qp^2 - 2 e_2 r_qp + I_B",
        "fixed-com", lambda c: eq28_printed(c)[1][1], M(1, 1), lambda c: eq28_printed(c, last_term="IB")[1][1]))
    # ---- eq (30)
    bias = lambda i: (lambda c: c.der["bias"][i])  # noqa: E731
    v_of = lambda c: [c.v, c.w]  # noqa: E731
    chks.append(Check(
        "(30)", "(nbar v)_1, as printed (e_1 literal)",
        "nbar = [[n11, n12], [-n12, -n11]], n11 = c_D s_D (I_tr/r_pn^2 - m_T) Ddot, "
        "n12 = -e_2 theta_q_dot + e_1 theta_n_dot r_qp/r_pn - Ddot r_qp/r_pn^2 (m_T c_D^2 r_pn^2 + I_B s_D^2), "
        "'Delta theta' read as Ddot = Delta theta_dot",
        "e_1 garbled (see e_1) and n12 names the wrong inertia in its Ddot term (I_B instead of I_tr).",
        "n12 = -e_2 omega_q + e_1 theta_n_dot r_qp/r_pn - Ddot r_qp/r_pn^2 (m_T c_D^2 r_pn^2 + I_tr s_D^2), "
        "e_1 = (m_B + 2 m_h) r_pn + l m_n/2 + 2 l m_cw",
        "fixed-com", lambda c: matvec(eq30_printed(c), v_of(c))[0], bias(0),
        lambda c: matvec(eq30_printed(c, e1_literal=False, n12_inertia="Itr"), v_of(c))[0]))
    chks.append(Check(
        "(30)", "(nbar v)_1, e_1 repaired, I_B kept",
        "as above with e_1 = (m_B + 2 m_h) r_pn + l m_n/2 + 2 l m_cw",
        "the Ddot term of n12 uses I_B; it must be I_tr.", "(see previous line)",
        "fixed-com", lambda c: matvec(eq30_printed(c, e1_literal=False), v_of(c))[0], bias(0)))
    chks.append(Check(
        "(30)", "n12 entry, e_1 repaired, I_B kept",
        "n12 as printed with the repaired e_1",
        "I_B -> I_tr in the Ddot term.",
        "n12 = -e_2 omega_q + e_1 theta_n_dot r_qp/r_pn - Ddot r_qp/r_pn^2 (m_T c_D^2 r_pn^2 + I_tr s_D^2)",
        "fixed-com", lambda c: eq30_printed(c, e1_literal=False)[0][1],
        lambda c: D_n12(c), lambda c: eq30_printed(c, e1_literal=False, n12_inertia="Itr")[0][1]))
    chks.append(Check(
        "(30)", "n11 entry",
        "n11 = c_D s_D (I_tr/r_pn^2 - m_T) Ddot", "", "",
        "fixed-com", lambda c: eq30_printed(c)[0][0], lambda c: D_n11(c), expect_right=True))
    chks.append(Check(
        "(30)", "(nbar v)_2, row 2 = -row 1 (n12 repaired)",
        "[n21, n22] = [-n12, -n11]",
        "row 2 is not the negative of row 1: n21 != -n12 (the s_D^2/c_D^2 weights of m_T r_pn^2 and I_tr are "
        "swapped) and n22 = -n11 is dimensionally wrong (missing r_qp^2).",
        "n21 = e_2 omega_q - e_1 theta_n_dot r_qp/r_pn + Ddot r_qp/r_pn^2 (m_T s_D^2 r_pn^2 + I_tr c_D^2), "
        "n22 = -r_qp^2 n11 = -r_qp^2 c_D s_D (I_tr/r_pn^2 - m_T) Ddot",
        "fixed-com", lambda c: matvec(eq30_printed(c, e1_literal=False, n12_inertia="Itr"), v_of(c))[1], bias(1),
        lambda c: matvec(eq30_printed(c, e1_literal=False, n12_inertia="Itr", row2="corrected"), v_of(c))[1]))
    chks.append(Check(
        "(30)", "(nbar v)_2, fully as printed",
        "[n21, n22] = [-n12, -n11] with the printed n12 and e_1",
        "all of the above.", "(see previous line)",
        "fixed-com", lambda c: matvec(eq30_printed(c), v_of(c))[1], bias(1)))
    chks.append(Check(
        "(30)", "v^T (dMbar/dt - 2 nbar) v, printed nbar",
        "skew-symmetry property with the printed (28), (30)",
        "the printed nbar violates v^T (dMbar/dt - 2 nbar) v = 0 (energy balance).",
        "0 (the corrected nbar satisfies it; closed_forms.md shows dMbar/dt - 2 nbar skew-symmetric)",
        "fixed-com", lambda c: skew_residual(c, eq30_printed(c)), lambda c: [0],
        lambda c: skew_residual(c, eq30_printed(c, e1_literal=False, n12_inertia="Itr", row2="corrected"))))
    chks[-1].extra = ("Absolute residual (the derived value is 0); relative column = residual / "
                      "|v^T dMbar/dt v| is given in the notes below the table.")
    # ---- eqs (21)-(23)
    td = der("swivel_disturbance")
    chks.append(Check(
        "(21)-(22)", "tau_d, fixed-casters, as printed",
        "tau_d = d_cw m_cw/(2 r_pn) [t1; t2], t1 = Psi1_dot^2 ((w_n/2 s_D + r_pn c_D) c_b1 + l s_D s_b1) + "
        "Psi2_dot^2 (-(w_n/2 s_D - r_pn c_D) c_b2 + l s_D s_b2), t2 = r_qp Psi1_dot^2 ((w_n/2 c_D - r_pn s_D) c_b1 "
        "+ l c_D s_b1) + r_qp Psi2_dot^2 (-(w_n/2 c_D + r_pn s_D) c_b2 + l c_D s_b2); 'psi^2' = Psi_dot^2",
        "prefactor is half the derived one (d_cw m_cw / r_pn) and every l-term has the wrong sign.",
        "tau_d = d_cw m_cw / r_pn [t1; t2] with -l instead of +l in all four l-terms",
        "fixed-casters", lambda c: eq21_23_printed(c), td, lambda c: eq21_23_printed(c, False, -1)))
    chks.append(Check(
        "(21)-(22)", "tau_d, fixed-casters, prefactor repaired only",
        "as printed with d_cw m_cw / r_pn", "the l-terms' signs.", "(see previous line)",
        "fixed-casters", lambda c: eq21_23_printed(c, prefactor_half=False), td))
    chks.append(Check(
        "(21)-(22)", "tau_d, fixed-casters, l-signs repaired only",
        "as printed with -l", "the prefactor (factor 2).", "(see above)",
        "fixed-casters", lambda c: eq21_23_printed(c, l_sign=-1), td))
    chks.append(Check(
        "(21)+(23)", "tau_d, four-casters, as printed",
        "prefactor d_cw m_cw/(2 r_pn) of (21) with the bracket (23) (factor 2 on the cos-terms, l on the "
        "sin-terms)",
        "the prefactor is right here; every l-term (8 of them) has the wrong sign, and in row 2 the cos-terms "
        "of casters 3 and 4 have the wrong sign.",
        "(23) with -l for +l and +l for -l in all l-terms; row 2: caster 3 cos-term +2 (w_n/2 c_D - r_pn s_D) "
        "c_b3, caster 4 cos-term -2 (w_n/2 c_D + r_pn s_D) c_b4",
        "four-casters", lambda c: eq21_23_printed(c), td, lambda c: eq21_23_printed(c, True, -1, -1)))
    chks.append(Check(
        "(21)+(23)", "tau_d, four-casters, l-signs repaired only",
        "as printed with the l-terms' signs flipped", "row-2 cos-terms of casters 3, 4.", "(see previous line)",
        "four-casters", lambda c: eq21_23_printed(c, l_sign=-1), td))
    return chks


def D_n11(c):
    """Derived n11 (matrix form of closed_forms.md; identical in both groupings)."""
    return derived_nmat(c)[0][0]


def D_n12(c):
    return derived_nmat(c)[0][1]


def derived_nmat(c):
    """Derived nbar matrix (entries linear in omega_q, theta_n_dot, Deltadot) from the lumped
    constants of the derivation (proven equal to the raw derivation in derive.py)."""
    q = P(c)
    mT, Itr, _, e1, e2 = c.der["lumped"]
    s, co = mp.sin(c.D), mp.cos(c.D)
    R, r = q["R"], q["r"]
    thd_n = c.der["xi_dot"][2]
    Dd = thd_n - c.w
    n11 = co * s * (Itr / R ** 2 - mT) * Dd
    n12 = -e2 * c.w + e1 * thd_n * r / R - Dd * r / R ** 2 * (mT * co ** 2 * R ** 2 + Itr * s ** 2)
    n21 = e2 * c.w - e1 * thd_n * r / R + Dd * r / R ** 2 * (mT * s ** 2 * R ** 2 + Itr * co ** 2)
    n22 = -r ** 2 * n11
    return [[n11, n12], [n21, n22]]


def skew_residual(c, nmat):
    """v^T (dMbar/dt - 2 nbar) v with the derived dMbar/dt."""
    v = [c.v, c.w]
    Md = c.der["mass_matrix_dot"]
    return [sum(v[i] * (Md[i][j] - 2 * nmat[i][j]) * v[j] for i in range(2) for j in range(2))]


# --------------------------------------------------------------------------------------------
# Facts worth recording
# --------------------------------------------------------------------------------------------
def extra_facts(case_sets):
    """Numbers quoted in ERRATA.md besides the table."""
    facts = {}
    with mp.workdps(D.DPS):
        # energy: the paper's tau_d does work, v^T tau_d != 0
        w = []
        for lay in D.LAYOUTS:
            for c in case_sets[lay]:
                td = c.der["swivel_disturbance"]
                w.append(abs(c.v * td[0] + c.w * td[1]))
        facts["tau_d_power_max"] = max(w)
        # skew residual relative to v^T Mdot v for the printed nbar
        rel = []
        for c in case_sets["fixed-com"]:
            v = [c.v, c.w]
            Md = c.der["mass_matrix_dot"]
            ref = abs(sum(v[i] * Md[i][j] * v[j] for i in range(2) for j in range(2)))
            rel.append(abs(skew_residual(c, eq30_printed(c))[0]) / ref)
        facts["skew_rel_printed"] = max(rel)
        # steady circle of MODEL-NOTES.md: R = 23.5, r_qp = 0.5, r_pn = 0.75
        Rc, r, R = mp.mpf("23.5"), mp.mpf("0.5"), mp.mpf("0.75")
        f = lambda Dl: -(mp.sin(Dl) * Rc + r * mp.cos(Dl)) / R - 1  # noqa: E731  thetadot_n/omega_q - 1
        Dss = mp.findroot(f, -0.05)
        facts["delta_ss"] = Dss
        facts["delta_ss_formula"] = -mp.atan2(r, Rc) - mp.asin(R / mp.sqrt(Rc ** 2 + r ** 2))
        v_n = mp.cos(Dss) * Rc - r * mp.sin(Dss)      # per unit omega_q
        facts["n_radius"] = v_n
        facts["n_radius_formula"] = mp.sqrt(Rc ** 2 + r ** 2 - R ** 2)
        # determinant of (v_q, omega_q) -> (v_n, theta_n_dot)
        dets = []
        for c in case_sets["fixed-casters"]:
            q = P(c)
            s, co = mp.sin(c.D), mp.cos(c.D)
            A = [[co, -q["r"] * s], [-s / q["R"], -q["r"] * co / q["R"]]]
            dets.append(abs(A[0][0] * A[1][1] - A[0][1] * A[1][0] + q["r"] / q["R"]))
        facts["det_residual"] = max(dets)
    return facts


# --------------------------------------------------------------------------------------------
# ERRATA.md
# --------------------------------------------------------------------------------------------
CASE_DESC = {
    "both": "50 (25 fixed-casters + 25 four-casters)",
    "fixed-casters": "25 fixed-casters",
    "four-casters": "25 four-casters",
    "fixed-com": "25 fixed-casters, COM at l/2",
}


def errata_markdown(results, facts):
    L = []
    L.append("# Errata of the paper's printed formulas\n")
    L.append("Generated by `tools/derive/paper_vs_derived.py` (do not edit by hand). Every printed formula")
    L.append("is evaluated at the random states of `reference_paper.json` (30 digits) next to the value derived")
    L.append("from the kinetic energy by `derive.py` (Lagrange projection, cross-checked against Kane).")
    L.append("Discrepancy = max over the cases of |printed - derived|_inf / |derived|_inf; \"right\" means")
    L.append("below 1e-20. For every \"wrong\" entry the corrected form was evaluated too and agrees with the")
    L.append("derivation to < 1e-20 (column \"corrected\").\n")
    L.append("Text-extraction repairs applied before evaluating (not counted as errata): \"psi^2\" = Psi_dot^2 in")
    L.append("(21)-(23); \"Delta theta\" = Delta theta_dot in (30); theta_1_dot = theta_n_dot, \"1\" = l and")
    L.append("\"1/2\" = l/2 in (8)-(10), (12)-(13); \"I\" = l in e_1; \"1/4 m_n\" = 1/4 m_n l^2 in (29) wherever")
    L.append("I_tr is used by (28), (30) (the literal reading is listed separately).\n")
    L.append("Conventions (MODEL-NOTES.md): wheel 1 = left; caster 1 at +w_n/2; Psi_i in the world frame;")
    L.append("the fixed-casters trailer COM is not stated in the paper -- (29), (30), e_1 put it at l/2, so the")
    L.append("(28)-(31) rows use the fixed-casters states with trailer.com_offset = l/2 (\"COM at l/2\").\n")
    L.append("| eq | quantity | verdict | max rel. discrepancy | max abs. discrepancy | corrected | cases |")
    L.append("|---|---|---|---|---|---|---|")
    for ch, zero, rel, ab, crel in results:
        verdict = ("right as printed" if rel < RIGHT_TOL else "**wrong**") if not ch.verdict_override \
            else ch.verdict_override
        rel_s = "n/a (derived = 0)" if zero else fmt(rel)
        L.append(f"| {ch.eq} | {ch.quantity} | {verdict} | {rel_s} | {fmt(ab)} | "
                 f"{fmt(crel) if crel is not None else '-'} | {CASE_DESC[ch.cases_key]} |")
    L.append("")
    L.append("## Details\n")
    for ch, zero, rel, ab, crel in results:
        right = rel < RIGHT_TOL
        what = "max abs. residual" if zero else "max rel. discrepancy"
        L.append(f"### {ch.eq} -- {ch.quantity}\n")
        L.append(f"- As printed: `{ch.printed_text}`")
        if right:
            L.append(f"- Verdict: {ch.verdict_override or 'right as printed'} ({what} {fmt(rel)}).")
            if ch.corrected_text:
                L.append(f"- Note: {ch.corrected_text}")
        else:
            L.append(f"- Verdict: wrong -- {ch.verdict_text}")
            L.append(f"- Corrected: `{ch.corrected_text}`")
            head = "Max absolute residual" if zero else f"Max relative discrepancy {fmt(rel)} (max absolute"
            tail = f" {fmt(ab)}" if zero else f" {fmt(ab)})"
            L.append(f"- {head}{tail} over {CASE_DESC[ch.cases_key]} states"
                     + (f"; corrected form: {fmt(crel)}." if crel is not None else "."))
        if ch.extra:
            L.append(f"- {ch.extra}")
        L.append("")
    L.append("## Remarks without a number\n")
    L.append("- (15): the augmented coordinates are printed as [xi^T, phi_h1_dot, phi_h2_dot]; they are the wheel")
    L.append("  ANGLES phi_h1, phi_h2 (their rates are the generalized velocities).")
    L.append("- (18), (24)-(26) define the caster wheels' rotational inertia, but (28)-(31) and (21)-(23) never")
    L.append("  use it; the fixed wheels' kinetic energy is said to be neglected, yet m_w and I_w^z appear in m_T")
    L.append("  and I_tr. The paper variant keeps m_w, I_w^z and drops all caster/fixed-wheel spin inertia.")
    L.append("- (19) is written M v_dot + n v = B tau - tau_d; the reference JSON uses the same sign, with tau_d")
    L.append("  on the left: M v_dot + n v + tau_d = B tau.")
    L.append("- (21)-(23) neglect Psi_ddot and lump the caster mass at the kingpin, so tau_d does work: v^T tau_d is")
    L.append(f"  not zero (max |v^T tau_d| = {fmt(facts['tau_d_power_max'])} W over the 50 reference states). The")
    L.append("  paper variant is therefore not energy-conserving; the exact variant (reference_exact.json) is.")
    L.append(f"- With the printed (28), (30): max |v^T (dMbar/dt - 2 nbar) v| / |v^T dMbar/dt v| = "
             f"{fmt(facts['skew_rel_printed'])}.")
    L.append("- The four-caster trailer (Fig. 1b) has no fixed wheels, so nothing physical enforces eq (4) at n;")
    L.append("  the paper (and the paper variant here) imposes it anyway. The exact variant also provides")
    L.append("  `four-casters-free` with the trailer yaw rate as a third speed.\n")
    L.append("## Validation facts reproduced from the derived kinematics\n")
    L.append(f"- Steady circle of q, R = 23.5 m, r_qp = 0.5, r_pn = 0.75: Delta_ss = {mp.nstr(facts['delta_ss'], 10)} rad "
             f"(formula -atan2(r_qp, R) - asin(r_pn/sqrt(R^2 + r_qp^2)) = {mp.nstr(facts['delta_ss_formula'], 10)}); "
             f"n runs on radius {mp.nstr(facts['n_radius'], 8)} m (sqrt(R^2 + r_qp^2 - r_pn^2) = "
             f"{mp.nstr(facts['n_radius_formula'], 8)}).")
    L.append(f"- det of (v_q, omega_q) -> (v_n, theta_n_dot) = -r_qp/r_pn (max residual {fmt(facts['det_residual'])}).")
    return "\n".join(L) + "\n"


def main():
    evs = build_evaluators()
    plain = load_cases(evs)
    half = load_cases(evs, com_at_half_length=True)
    case_sets = {"fixed-casters": plain["fixed-casters"], "four-casters": plain["four-casters"],
                 "fixed-com": half["fixed-casters"]}
    # the derived values must reproduce reference_paper.json (double rounding)
    doc = json.loads((HERE / "reference_paper.json").read_text())
    for lay in D.LAYOUTS:
        for c, ref in zip(plain[lay], doc["cases"][lay]):
            for key in ("mass_matrix", "bias", "swivel_disturbance", "psi_dot", "xi_dot", "kinetic_energy"):
                a, b = flat(D.to_float(c.der[key])), flat(ref[key])
                assert all(abs(x - y) <= 1e-15 * max(1, abs(y)) for x, y in zip(a, b)), (lay, key)
    results = run_checks(define_checks(), case_sets)
    facts = extra_facts(case_sets)
    (HERE / "ERRATA.md").write_text(errata_markdown(results, facts))
    print(f"wrote {HERE / 'ERRATA.md'}")


if __name__ == "__main__":
    main()
