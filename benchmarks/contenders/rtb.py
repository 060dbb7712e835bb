# benchmarks/contenders/rtb.py - Peter Corke's Robotics Toolbox for Python
"""The Robotics Toolbox for Python (``pip install roboticstoolbox-python``).

The two-link arm as a ``DHRobot`` of two ``RevoluteDH`` links, standard DH:

* ``a = 1`` m, ``alpha = d = 0``: every joint axis is the base z axis, so the
  arm moves in the base x-y plane; joint i's variable is the DH theta_i, the
  angle of link i relative to link i-1 -- for joint 2 that is the book's
  relative elbow angle theta2, so no conversion is needed;
* in standard DH, frame i sits at the *distal* end of link i (its x axis
  along the link), so the book's point mass at the end of link i is at
  ``r = [0, 0, 0]`` in that frame, with zero inertia ``I`` about it;
* motor inertia ``Jm``, friction ``B``, ``Tc`` zero and gear ratio ``G = 1``,
  stated explicitly: the toolbox adds ``G^2 Jm`` to M and friction to N;
* the toolbox's default gravity is ``[0, 0, -9.81]`` (along -z, the usual
  upright robot).  The book's arm hangs in a *vertical* plane with gravity
  along -y of the base, so ``gravity=[0, -9.8, 0]``.

``build`` checks that the toolbox's ``inertia(q)`` (M) and ``rne(q, qd, 0)``
(N) equal ctlib's at random configurations before anything is timed.

Simulations, with the toolbox's documented calls:

* ``fdyn(T, q0, Q)``: the toolbox's simulator -- scipy's RK45 through
  ``accel``, with the computed-torque law as the torque function ``Q``, at
  the default tolerance and at one tight enough to agree to 1e-6 rad; it
  returns the solver's own steps (we compare there, not via its ``dt=``
  option, which interpolates linearly and would add its own error);
* ``rne`` + ``accel`` in the RK4 loop of ``benchmarks/rk4.py``: the torque is
  ``rne(q, qd, qdd_d + v)`` -- inverse dynamics *is* computed torque,
  ``M(q)(qdd_d + v) + N(q, qd)`` -- and the arm is ``accel(q, qd, tau)``.
"""
from __future__ import annotations

import numpy as np

from .. import problem as P
from .. import rk4

NAME = "Robotics Toolbox for Python"
DISTRIBUTION = "roboticstoolbox-python"

# The loosest power-of-ten rtol (atol = rtol / 100) whose answer agrees with RK4 at
# dt = 1 ms to 1e-6 rad (tried 1e-3 ... 1e-10; 1e-4 gives 1.1e-6 rad, 1e-5 gives 9e-8).
FDYN_TIGHT = dict(rtol=1e-5, atol=1e-7)


def make_robot():
    import roboticstoolbox as rtb

    links = [rtb.RevoluteDH(a=a, alpha=0.0, d=0.0, m=m, r=[0.0, 0.0, 0.0], I=np.zeros((3, 3)),
                            Jm=0.0, B=0.0, Tc=[0.0, 0.0], G=1.0)
             for a, m in ((P.A1, P.M1), (P.A2, P.M2))]
    return rtb.DHRobot(links, gravity=[0.0, -P.G, 0.0], name="two-link planar (Example 4.4-1)")


def build(check_against=None):
    robot = make_robot()
    if check_against is not None:
        check_against(lambda q: robot.inertia(q), lambda q, qd: robot.rne(q, qd, np.zeros(2)),
                      NAME)

    def control(t, q, qd, kp, kv):
        q_d, qd_d, qdd_d = P.desired(t)
        return robot.rne(q, qd, qdd_d + kv * (qd_d - qd) + kp * (q_d - q))

    def accel(q, qd, tau):
        return robot.accel(q, qd, tau)

    def fdyn(solver_args):
        def run(t_final=P.T_FINAL, kp=P.KP, kv=P.KV):
            torque = lambda robot_, t, q, qd: control(t, q, qd, kp, kv)   # noqa: E731
            sol = robot.fdyn(t_final, np.zeros(2), torque, qd0=np.zeros(2),
                             solver_args=solver_args)
            return P.Trajectory(np.asarray(sol.t), np.asarray(sol.q), None)
        return run

    return {"continuous": [
                ("fdyn (RK45), default tolerance (rtol 1e-3)", fdyn({})),
                (f"fdyn (RK45), rtol {FDYN_TIGHT['rtol']:g}", fdyn(FDYN_TIGHT)),
                ("rne + accel in an RK4 loop",
                 lambda t_final=P.T_FINAL, kp=P.KP, kv=P.KV:
                     rk4.continuous(control, accel, t_final, kp, kv))],
            "digital": [
                ("rne + accel in an RK4 loop, ZOH",
                 lambda Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND:
                     rk4.digital(control, accel, Ts, kp, kv, t_final, bound))]}
