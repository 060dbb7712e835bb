# benchmarks/contenders/numpy_rk4.py - the baseline a student writes first
"""A plain numpy RK4 loop over the closed form of Example 4.4-1.

This is the program a student writes from the book before knowing any
toolbox: M(q) and N(q, qd) typed in from Example 4.4-1 as small numpy
arrays, the controller as a Python function, ``np.linalg.solve`` for the
accelerations, and the textbook Runge-Kutta loop of ``benchmarks/rk4.py``.
Nothing is vectorised or compiled: every stage costs a few dozen numpy calls
on 2-vectors, which is exactly the overhead this contender is here to show.
"""
from __future__ import annotations

import numpy as np

from .. import problem as P
from .. import rk4

NAME = "numpy RK4 loop"
DISTRIBUTION = "numpy"


def build(check_against=None):
    m1, m2, a1, a2, g = P.M1, P.M2, P.A1, P.A2, P.G

    # Example 4.4-1 (theta2 relative to link 1, gravity along -y)
    def M(q):
        c2 = np.cos(q[1])
        m12 = m2 * a2**2 + m2 * a1 * a2 * c2
        return np.array([[(m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * c2, m12],
                         [m12, m2 * a2**2]])

    def N(q, qd):
        s2 = np.sin(q[1])
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        V = np.array([-m2 * a1 * a2 * (2 * qd[0] * qd[1] + qd[1]**2) * s2,
                      m2 * a1 * a2 * qd[0]**2 * s2])
        G = np.array([(m1 + m2) * g * a1 * c1 + m2 * g * a2 * c12, m2 * g * a2 * c12])
        return V + G

    def control(t, q, qd, kp, kv):          # PD computed torque (4.4.14)
        q_d, qd_d, qdd_d = P.desired(t)
        return M(q) @ (qdd_d + kv * (qd_d - qd) + kp * (q_d - q)) + N(q, qd)

    def accel(q, qd, tau):                  # the arm: M(q) qdd = tau - N(q, qd)
        return np.linalg.solve(M(q), tau - N(q, qd))

    return {"continuous": [("numpy RK4 loop", lambda t_final=P.T_FINAL, kp=P.KP, kv=P.KV:
                            rk4.continuous(control, accel, t_final, kp, kv))],
            "digital": [("numpy RK4 loop, ZOH", lambda Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND:
                         rk4.digital(control, accel, Ts, kp, kv, t_final, bound))]}
