# benchmarks/contenders/pinocchio_rk4.py - Pinocchio's rnea and aba in a Python RK4 loop
"""Pinocchio (``pip install pin``): the C++ rigid-body library, from Python.

The model is built in code (no URDF file): two revolute joints about z
(``JointModelRZ``), joint 2 placed at ``(a1, 0, 0)`` in joint 1's frame; each
body is the book's point mass, ``Inertia(m, lever, 0)`` with the mass at
``(a, 0, 0)`` in its joint's frame (the distal end of the link) and zero
rotational inertia about it.  Pinocchio's joint 2 coordinate is the angle
of body 2 relative to body 1: the book's relative theta2.  Its default
gravity is ``(0, 0, -9.81)``; the book's arm moves in a vertical x-y plane
with gravity along -y, so ``model.gravity.linear = (0, -9.8, 0)``.
``build`` checks ``crba`` (M) and ``rnea(q, qd, 0)`` (N) against ctlib.

The torque is ``rnea(q, qd, qdd_d + v)`` (inverse dynamics = computed
torque) and the arm is ``aba(q, qd, tau)`` (articulated-body forward
dynamics), both inside the RK4 loop of ``benchmarks/rk4.py``.  Both
functions return views of buffers in ``data`` that the next call
overwrites, hence the copies.
"""
from __future__ import annotations

import numpy as np

from .. import problem as P
from .. import rk4

NAME = "Pinocchio"
DISTRIBUTION = "pin"


def make_model():
    import pinocchio as pin

    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    for i, (a, m) in enumerate(((P.A1, P.M1), (P.A2, P.M2)), 1):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        model.appendBodyToJoint(joint, pin.Inertia(m, np.array([a, 0.0, 0.0]), np.zeros((3, 3))),
                                pin.SE3.Identity())
        parent, placement = joint, pin.SE3(np.eye(3), np.array([a, 0.0, 0.0]))
    model.gravity.linear = np.array([0.0, -P.G, 0.0])
    return pin, model


def build(check_against=None):
    pin, model = make_model()
    data = model.createData()

    def mass_matrix(q):
        M = pin.crba(model, data, np.asarray(q, float)).copy()
        return np.triu(M) + np.triu(M, 1).T          # crba fills the upper triangle

    if check_against is not None:
        check_against(mass_matrix, lambda q, qd: pin.rnea(model, data, q, qd, np.zeros(2)).copy(),
                      NAME)

    def control(t, q, qd, kp, kv):
        q_d, qd_d, qdd_d = P.desired(t)
        return pin.rnea(model, data, q, qd, qdd_d + kv * (qd_d - qd) + kp * (q_d - q)).copy()

    def accel(q, qd, tau):
        return pin.aba(model, data, q, qd, tau).copy()

    return {"continuous": [("rnea + aba in an RK4 loop",
                            lambda t_final=P.T_FINAL, kp=P.KP, kv=P.KV:
                                rk4.continuous(control, accel, t_final, kp, kv))],
            "digital": [("rnea + aba in an RK4 loop, ZOH",
                         lambda Ts, kp, kv, t_final=P.T_FINAL, bound=P.BOUND:
                             rk4.digital(control, accel, Ts, kp, kv, t_final, bound))]}
