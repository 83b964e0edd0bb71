#!/usr/bin/env python3
"""Arenstorf orbit with SciPy's RK45 (Dormand-Prince 5(4)), for comparison with ttmr's Dopri5.

Same problem and tolerances as the test `dp5_arenstorf_orbit_returns_to_start` in
crates/ttmr-core/tests/integrators.rs (Hairer, Norsett & Wanner, Solving ODEs I, sec. II.0).
Run: python3 tools/compare/arenstorf_scipy.py [tol]   (needs `pip install scipy numpy`).

SciPy's RK45 uses the same tableau and error norm but a plain (non-PI) controller and its own
initial step, so step counts differ from DOPRI5's; both cost 6 f calls per attempted step plus
2 at the start, which gives the number of rejected steps below.
"""

import sys

import numpy as np
from scipy.integrate import solve_ivp

MU = 0.012277471
MU1 = 1.0 - MU
T = 17.0652165601579625588917206249
Y0 = np.array([0.994, 0.0, 0.0, -2.00158510637908252240537862224])


def arenstorf(_t, y):
    r1 = (y[0] + MU) ** 2 + y[1] ** 2
    r1 *= np.sqrt(r1)
    r2 = (y[0] - MU1) ** 2 + y[1] ** 2
    r2 *= np.sqrt(r2)
    return np.array([
        y[2],
        y[3],
        y[0] + 2.0 * y[3] - MU1 * (y[0] + MU) / r1 - MU * (y[0] - MU1) / r2,
        y[1] - 2.0 * y[2] - MU1 * y[1] / r1 - MU * y[1] / r2,
    ])


def main():
    tol = float(sys.argv[1]) if len(sys.argv) > 1 else 1e-10
    sol = solve_ivp(arenstorf, (0.0, T), Y0, method="RK45", rtol=tol, atol=tol)
    if not sol.success:
        sys.exit(f"solve_ivp failed: {sol.message}")
    y_end = sol.y[:, -1]
    accepted = len(sol.t) - 1
    rejected = (sol.nfev - 2) // 6 - accepted
    pos_err = float(np.hypot(y_end[0] - Y0[0], y_end[1] - Y0[1]))
    full_err = float(np.linalg.norm(y_end - Y0))
    print(f"SciPy RK45 rtol=atol={tol:g}: nfev {sol.nfev}, steps {accepted} accepted "
          f"(~{rejected} rejected); return error position {pos_err:.3e}, full state {full_err:.3e}")


if __name__ == "__main__":
    main()
