# benchmarks/contenders/modern_robotics.py - the library of Lynch & Park's "Modern Robotics"
"""Modern Robotics (``pip install modern_robotics``): screw theory in plain numpy.

The arm in the book's product-of-exponentials form (Lynch & Park, Ch. 8):

* ``Mlist``: the frame of each link's centre of mass relative to the previous
  one at the home position q = 0 (arm stretched along x): link 1's mass at
  ``(a1, 0, 0)``, link 2's a further ``(a2, 0, 0)``, and the end-effector
  frame at link 2's mass (identity);
* ``Glist``: spatial inertias ``diag(Ixx, Iyy, Izz, m, m, m)`` in those frames;
  point masses have zero rotational inertia, ``diag(0, 0, 0, m, m, m)``;
* ``Slist``: screw axes in the space frame, both joints about z:
  ``S1 = (0, 0, 1, 0, 0, 0)``, and joint 2 through ``(a1, 0, 0)``, so
  ``S2 = (w, -w x p) = (0, 0, 1, 0, -a1, 0)``.  Joint 2's angle is relative to
  link 1 (a product of exponentials), the book's theta2;
* gravity is an argument, ``g = (0, -9.8, 0)``: the book's arm moves in a
  vertical x-y plane with gravity along -y.

``build`` checks ``MassMatrix`` and ``InverseDynamics(q, qd, 0)`` against
ctlib.  Two ways to simulate, both with the library's documented calls:

* ``SimulateControl`` -- the library's own computed-torque simulator: it
  evaluates ``ComputedTorque`` once per reference sample ``dt`` and
  integrates ``ForwardDynamics`` with ``intRes`` **Euler** steps in between
  (the controller is held: it is a digital controller with Ts = dt).  It
  also draws a pyplot figure of the result at the end (the Agg backend
  makes ``plt.show()`` a no-op; closing the figure is inside the timing).
  Its rows ``thetamat[k]`` are the state *after* step k, i.e. at t_{k+1}.
  For Example 4.4-1: dt = 1 ms, intRes = 1; for Example 4.5-1:
  dt = Ts = 5 ms, intRes = 5 (1 ms Euler steps).  Euler is first order, so
  its answer differs from RK4's by far more than 1e-6 rad;
* ``ComputedTorque`` + ``ForwardDynamics`` in the RK4 loop of
  ``benchmarks/rk4.py``: the same law and arm, the same accuracy as ctlib.
"""
from __future__ import annotations

import numpy as np

from .. import problem as P
from .. import rk4

NAME = "Modern Robotics"
DISTRIBUTION = "modern_robotics"


def make_model():
    M01, M12 = np.eye(4), np.eye(4)
    M01[0, 3], M12[0, 3] = P.A1, P.A2
    Mlist = np.array([M01, M12, np.eye(4)])
    Glist = np.array([np.diag([0.0, 0.0, 0.0, m, m, m]) for m in (P.M1, P.M2)])
    Slist = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                      [0.0, 0.0, 1.0, 0.0, -P.A1, 0.0]]).T
    g = np.array([0.0, -P.G, 0.0])
    return Mlist, Glist, Slist, g


def build(check_against=None):
    import modern_robotics as mr

    Mlist, Glist, Slist, g = make_model()
    Ftip = np.zeros(6)
    if check_against is not None:
        check_against(lambda q: mr.MassMatrix(q, Mlist, Glist, Slist),
                      lambda q, qd: mr.InverseDynamics(q, qd, np.zeros(2), g, Ftip, Mlist, Glist,
                                                       Slist), NAME)

    def control(t, q, qd, kp, kv):
        q_d, qd_d, qdd_d = P.desired(t)
        # eint = 0 and Ki = 0: PD computed torque
        return mr.ComputedTorque(q, qd, np.zeros(2), g, Mlist, Glist, Slist, q_d, qd_d, qdd_d,
                                 kp, 0.0, kv)

    def accel(q, qd, tau):
        return mr.ForwardDynamics(q, qd, tau, g, Ftip, Mlist, Glist, Slist)

    def simulate_control(Ts, kp, kv, t_final, int_res):
        import warnings

        import matplotlib.pyplot as plt

        steps = int(round(t_final / Ts))
        # The reference at the samples t_k = k Ts, k = 0 .. steps - 1
        t = np.arange(steps) * Ts
        q_d, qd_d, qdd_d = P.desired_grid(t)
        with warnings.catch_warnings():     # plt.show() on Agg warns that it cannot show
            warnings.simplefilter("ignore", UserWarning)
            taumat, thetamat = mr.SimulateControl(
                np.zeros(2), np.zeros(2), g, np.zeros((steps, 6)), Mlist, Glist, Slist,
                q_d, qd_d, qdd_d, g, Mlist, Glist, kp, 0.0, kv, Ts, int_res)
        plt.close("all")                    # its figure; a few ms, kept inside the timing
        t_out = np.concatenate([[0.0], t + Ts])             # row k is the state at t_{k+1}
        q_out = np.vstack([np.zeros((1, 2)), thetamat])
        return P.Trajectory(t_out, q_out, np.vstack([taumat, taumat[-1:]]))

    return {"continuous": [
                ("SimulateControl (Euler, dt = 1 ms, intRes = 1)",
                 lambda t_final=P.T_FINAL, kp=P.KP, kv=P.KV:
                     simulate_control(P.DT, kp, kv, t_final, 1)),
                ("ComputedTorque + ForwardDynamics in an RK4 loop",
                 lambda t_final=P.T_FINAL, kp=P.KP, kv=P.KV:
                     rk4.continuous(control, accel, t_final, kp, kv))],
            "digital": [
                ("SimulateControl (dt = Ts, intRes = Ts / 1 ms, Euler)",
                 lambda Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND:
                     simulate_control(Ts, kp, kv, t_final, int(round(Ts / P.DT)))),
                ("ComputedTorque + ForwardDynamics in an RK4 loop, ZOH",
                 lambda Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND:
                     rk4.digital(control, accel, Ts, kp, kv, t_final, bound))]}
