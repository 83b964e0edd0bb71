"""The PAPER model of ttmr as a plain NumPy right-hand side, for ``scipy.integrate.solve_ivp``.

Written from ``docs/model.md`` (sections 1-3) and ``tools/derive/closed_forms.md``, independently
of the Rust code: it is what a user would write to simulate the paper's model in SciPy, and the
baseline that ttmr's speed is compared against.

Vehicle: the ``paper-fixed-casters`` preset (Fig. 1a) with the MODEL-NOTES defaults, the same as
``crates/ttmr-core/src/vehicle.rs``. Model: ``dynamics = "paper"`` with ``swivel_disturbance =
true`` and no friction:

    M̄(Δθ) v̇ + n̄v + τ̄_d = B̄ τ,     v = [v_q, ω_q],  τ = [τ_left, τ_right]

with M̄ and n̄v from the closed forms, τ̄_d = Σ_i m_cw d_cw Ψ̇_i² J_kiᵀ e_Ψi (eqs 21-22 corrected),
B̄ = (1/ρ_h) [[1, 1], [-w_q/2, w_q/2]] and Ψ̇_i from the general swivel-rate formula.

State (as in ttmr): ``[x_n, y_n, θ_n, θ_q, Ψ_1, Ψ_2, v_q, ω_q]``.

The right-hand side uses ``math`` for the scalar trigonometry and solves the 2 × 2 system by
Cramer's rule: a reasonably efficient plain-Python/NumPy baseline, not a deliberately slow one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class Params:
    """Parameters of the ``paper-fixed-casters`` vehicle (SI units; MODEL-NOTES defaults)."""

    # Robot (tractor).
    m_B: float = 50.0  # body mass
    r_qcm: float = 0.125  # q -> body COM (forward)
    I_qz: float = 50.0 * (0.6**2 + 0.5**2) / 12.0  # body yaw inertia about its COM
    m_h: float = 2.0  # mass of one driving wheel
    rho_h: float = 0.1  # driving-wheel radius
    w_q: float = 0.45  # driving-wheel separation
    I_hy: float = 0.01  # driving-wheel spin inertia
    I_hz: float = 0.005  # driving-wheel yaw inertia
    r_qp: float = 0.5  # q -> hitch p (backwards)
    # Trailer (fixed-casters layout).
    m_n: float = 150.0  # trailer body mass
    l: float = 0.985  # trailer length = caster x-position from n
    w_n: float = 0.8  # trailer track
    r_ncm: float = 0.985 / 2.0  # n -> trailer COM (forward), l/2
    I_nz: float = 150.0 * (0.985**2 + 0.8**2) / 12.0  # trailer yaw inertia about its COM
    r_pn: float = 0.75  # hitch p -> n (backwards)
    m_w: float = 2.0  # mass of one fixed wheel
    I_wz: float = 0.005  # fixed-wheel yaw inertia
    # Casters.
    m_cw: float = 2.5  # caster wheel mass (lumped at the kingpin in the paper model)
    d_cw: float = 0.04  # trail: kingpin -> wheel centre

    def casters(self) -> tuple[tuple[float, float], ...]:
        """Kingpin positions (a_i, b_i) in the trailer frame from n: front-left, front-right."""
        return ((self.l, self.w_n / 2.0), (self.l, -self.w_n / 2.0))


class PaperModel:
    """Right-hand side of the paper model for constant wheel torques ``tau``.

    The lumped constants of ``closed_forms.md`` (m_t, I_t, e_t, m_r, I_r) are computed once here.
    """

    def __init__(self, tau, params: Params | None = None):
        p = params or Params()
        self.p = p
        self.tau = np.asarray(tau, dtype=float)
        self.m_t = p.m_n + 2.0 * p.m_w + 2.0 * p.m_cw
        self.I_t = (p.I_nz + p.m_n * p.r_ncm**2 + 2.0 * p.I_wz + p.m_w * p.w_n**2 / 2.0
                    + p.m_cw * (2.0 * p.l**2 + p.w_n**2 / 2.0))
        self.e_t = p.m_n * p.r_ncm + 2.0 * p.l * p.m_cw
        self.m_r = p.m_B + 2.0 * p.m_h + 2.0 * p.I_hy / p.rho_h**2
        self.I_r = (p.I_qz + p.m_B * p.r_qcm**2 + 2.0 * p.I_hz + p.m_h * p.w_q**2 / 2.0
                    + p.I_hy * p.w_q**2 / (2.0 * p.rho_h**2))
        # B̄ τ (eq 20 with ρ_n read as ρ_h) is constant for constant torques.
        t1, t2 = self.tau
        self.generalized_input = ((t1 + t2) / p.rho_h, p.w_q / 2.0 * (t2 - t1) / p.rho_h)
        self.casters = p.casters()

    def rhs(self, _t: float, y: np.ndarray) -> np.ndarray:
        """State derivative ``[ẋ_n, ẏ_n, θ̇_n, θ̇_q, Ψ̇_1, Ψ̇_2, v̇_q, ω̇_q]``."""
        p = self.p
        R, r, d = p.r_pn, p.r_qp, p.d_cw
        m_t, I_t, e_t = self.m_t, self.I_t, self.e_t
        theta_n, theta_q = y[2], y[3]
        v, w = y[6], y[7]
        delta = theta_n - theta_q
        s, c = math.sin(delta), math.cos(delta)

        # Kinematics (eq 4): forward speed of n, trailer yaw rate, hitch-angle rate.
        v_n = c * v - r * s * w
        thetadot_n = -(s * v + r * c * w) / R
        deltadot = thetadot_n - w

        # Mass matrix (closed forms).
        k = I_t / R**2
        M11 = self.m_r + m_t * c * c + k * s * s
        M12 = r * s * c * (k - m_t)
        M22 = self.I_r + r * r * (m_t * s * s + k * c * c)

        # Coriolis / centripetal term n̄v (vector form, unique).
        nv1 = (deltadot * (v * s * c * (k - m_t) - w * r * (m_t * c * c + k * s * s))
               + e_t * r * w * thetadot_n / R - p.m_B * p.r_qcm * w * w)
        nv2 = (deltadot * r * (v * (m_t * s * s + k * c * c) - w * r * s * c * (k - m_t))
               - e_t * r * thetadot_n * v / R + p.m_B * p.r_qcm * w * v)

        # Casters: swivel rates (general formula) and the swivel disturbance τ̄_d (paper).
        psi_dot = [0.0, 0.0]
        td1 = td2 = 0.0
        for i, (a, b) in enumerate(self.casters):
            alpha = y[4 + i] - theta_n
            sa, ca = math.sin(alpha), math.cos(alpha)
            rate = (-v * ((R * c + b * s) * sa + a * s * ca)
                    + w * r * ((R * s - b * c) * sa - a * c * ca)) / (d * R)
            psi_dot[i] = rate
            f = p.m_cw * d * rate * rate / R
            td1 += f * ((R * c + b * s) * ca - a * s * sa)
            td2 += f * r * ((b * c - R * s) * ca - a * c * sa)

        # v̇ = M̄⁻¹ (B̄τ − n̄v − τ̄_d), 2 × 2 by Cramer's rule.
        f1 = self.generalized_input[0] - nv1 - td1
        f2 = self.generalized_input[1] - nv2 - td2
        det = M11 * M22 - M12 * M12
        vdot = (M22 * f1 - M12 * f2) / det
        wdot = (M11 * f2 - M12 * f1) / det

        return np.array([
            math.cos(theta_n) * v_n,
            math.sin(theta_n) * v_n,
            thetadot_n,
            w,
            psi_dot[0],
            psi_dot[1],
            vdot,
            wdot,
        ])

    def robot_position(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position of q from state rows (works on arrays): q = n + r_pn e_n + r_qp e_q."""
        p = self.p
        x_q = y[0] + p.r_pn * np.cos(y[2]) + p.r_qp * np.cos(y[3])
        y_q = y[1] + p.r_pn * np.sin(y[2]) + p.r_qp * np.sin(y[3])
        return x_q, y_q


def initial_state(params: Params | None = None) -> np.ndarray:
    """At rest, q at the origin heading along x, hitch angle 0, casters aligned with the trailer.

    This is ttmr's default initial state for a run without a reference.
    """
    p = params or Params()
    return np.array([-(p.r_qp + p.r_pn), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def integrate(tau, t_end: float, rtol: float, atol: float, method: str = "DOP853",
              dense_output: bool = False, t_eval=None):
    """Integrates the paper model from :func:`initial_state` under constant torques ``tau``."""
    model = PaperModel(tau)
    sol = solve_ivp(model.rhs, (0.0, t_end), initial_state(), method=method, rtol=rtol,
                    atol=atol, dense_output=dense_output, t_eval=t_eval)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol


if __name__ == "__main__":
    solution = integrate([2.0, 2.2], 4.0, 1e-10, 1e-12)
    final = solution.y[:, -1]
    print("nfev", solution.nfev, "final state", final)
    print("max |hitch angle| (rad)", float(np.max(np.abs(solution.y[2] - solution.y[3]))))
