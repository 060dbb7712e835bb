# benchmarks/contenders/scipy_ivp.py - scipy's solve_ivp on a hand-written right-hand side
"""``scipy.integrate.solve_ivp`` (LSODA) on a right-hand side written with floats.

The second program a student writes: the closed form of Example 4.4-1 typed
in with ``math`` and plain floats (no small numpy arrays: each one costs a
microsecond), the 2 x 2 solve by Cramer's rule, and scipy choosing the steps.
The controller and the plant are both computed in full -- the plant does not
"know" that computed torque cancels its dynamics.  An adaptive solver needs
a tolerance: scipy's default (rtol 1e-3, atol 1e-6) is what one gets without
thinking; the tight one is what it takes to agree with RK4 at dt = 1 ms to
better than 1e-6 rad.  Results are asked for on the 1 ms grid (``t_eval``,
interpolated by LSODA's own polynomial), and the torque for the plots is
computed afterwards on that grid, vectorised.

Digital control has no single right-hand side: the torque is held between
samples, so the run is one ``solve_ivp`` call per sample period.
"""
from __future__ import annotations

import math

import numpy as np

from .. import problem as P
from ..problem import Trajectory

NAME = "scipy solve_ivp"
DISTRIBUTION = "scipy"

# The loosest power-of-ten rtol (atol = rtol / 100) whose answer agrees with RK4 at
# dt = 1 ms to 1e-6 rad (tried 1e-3 ... 1e-10; 1e-5 gives 1.5e-6 rad, 1e-6 gives 4e-7).
TIGHT = dict(rtol=1e-6, atol=1e-8)
# The same rule for the digital runs, which restart the solver every sample: on Example
# 4.5-1, 1e-6 gives 1.6e-6 rad and 1e-7 gives 2e-7, but 1e-7 still misses by 1.1e-6 on the
# sweep's stiffer stable runs (omega_n up to 50 rad/s); 1e-8 agrees on both.
TIGHT_DIGITAL = dict(rtol=1e-8, atol=1e-10)


def build(check_against=None):
    from scipy.integrate import solve_ivp

    m1, m2, a1, a2, g = P.M1, P.M2, P.A1, P.A2, P.G

    def model(q1, q2, w1, w2):
        """M11, M12, M22, N1, N2 of Example 4.4-1 (theta2 relative, gravity along -y)."""
        c2, s2 = math.cos(q2), math.sin(q2)
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        M11 = (m1 + m2) * a1 * a1 + m2 * a2 * a2 + 2 * m2 * a1 * a2 * c2
        M12 = m2 * a2 * a2 + m2 * a1 * a2 * c2
        M22 = m2 * a2 * a2
        N1 = (-m2 * a1 * a2 * (2 * w1 * w2 + w2 * w2) * s2
              + (m1 + m2) * g * a1 * c1 + m2 * g * a2 * c12)
        N2 = m2 * a1 * a2 * w1 * w1 * s2 + m2 * g * a2 * c12
        return M11, M12, M22, N1, N2

    def torque(t, q1, q2, w1, w2, kp, kv):
        q1d, q2d, w1d, w2d, a1d, a2d = P.desired_floats(t)
        M11, M12, M22, N1, N2 = model(q1, q2, w1, w2)
        u1 = a1d + kv * (w1d - w1) + kp * (q1d - q1)
        u2 = a2d + kv * (w2d - w2) + kp * (q2d - q2)
        return M11 * u1 + M12 * u2 + N1, M12 * u1 + M22 * u2 + N2

    def arm(q1, q2, w1, w2, tau1, tau2):
        M11, M12, M22, N1, N2 = model(q1, q2, w1, w2)
        b1, b2 = tau1 - N1, tau2 - N2
        det = M11 * M22 - M12 * M12
        return [w1, w2, (M22 * b1 - M12 * b2) / det, (M11 * b2 - M12 * b1) / det]

    def held(t, x, tau1, tau2):                 # the arm under a torque held constant
        return arm(x[0], x[1], x[2], x[3], tau1, tau2)

    def closed_loop(t, x, kp, kv):
        tau1, tau2 = torque(t, x[0], x[1], x[2], x[3], kp, kv)
        return arm(x[0], x[1], x[2], x[3], tau1, tau2)

    def torque_on_grid(t, q, qd, kp, kv):
        """The same law as `torque`, vectorised over the output grid (for the plots)."""
        q_d, qd_d, qdd_d = P.desired_grid(t)
        u = qdd_d + kv * (qd_d - qd) + kp * (q_d - q)
        c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
        M11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * c2
        M12 = m2 * a2**2 + m2 * a1 * a2 * c2
        N1 = (-m2 * a1 * a2 * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1]**2) * s2
              + (m1 + m2) * g * a1 * c1 + m2 * g * a2 * c12)
        N2 = m2 * a1 * a2 * qd[:, 0]**2 * s2 + m2 * g * a2 * c12
        return np.stack([M11 * u[:, 0] + M12 * u[:, 1] + N1,
                         M12 * u[:, 0] + m2 * a2**2 * u[:, 1] + N2], 1)

    def lsoda(tol):
        def run(t_final=P.T_FINAL, kp=P.KP, kv=P.KV):
            n = int(round(t_final / P.DT))
            t = np.arange(n + 1) * P.DT
            sol = solve_ivp(closed_loop, (0.0, t[-1]), [0.0, 0.0, 0.0, 0.0], method="LSODA",
                            t_eval=t, args=(kp, kv), **tol)
            q, qd = sol.y[:2].T, sol.y[2:].T
            return Trajectory(sol.t, q, torque_on_grid(sol.t, q, qd, kp, kv))
        return run

    def digital(Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND):
        n, m = int(round(t_final / P.DT)), int(round(Ts / P.DT))
        t = np.arange(n + 1) * P.DT
        X, TAU = np.zeros((n + 1, 4)), np.zeros((n + 1, 2))
        x = np.zeros(4)
        for i in range(0, n, m):
            tau = torque(t[i], *x, kp, kv)
            grid = t[i:min(i + m, n) + 1]            # this sample period on the 1 ms grid
            sol = solve_ivp(held, (grid[0], grid[-1]), x, method="LSODA", t_eval=grid,
                            args=tau, **TIGHT_DIGITAL)
            X[i:i + grid.size], TAU[i:i + grid.size] = sol.y.T, tau
            x = sol.y[:, -1]
            bad = np.flatnonzero(~(np.abs(sol.y) <= bound).all(axis=0))
            if bad.size:                             # diverged: stop at the first bad row
                k = i + bad[0]
                return Trajectory(t[:k + 1], X[:k + 1, :2], TAU[:k + 1])
        return Trajectory(t, X[:, :2], TAU)

    return {"continuous": [("solve_ivp LSODA, float rhs, default tol (rtol 1e-3)", lsoda({})),
                           (f"solve_ivp LSODA, float rhs, rtol {TIGHT['rtol']:g}", lsoda(TIGHT))],
            "digital": [(f"solve_ivp LSODA per sample (ZOH), rtol {TIGHT_DIGITAL['rtol']:g}",
                         digital)]}
