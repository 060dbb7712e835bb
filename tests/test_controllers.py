"""Gain design (4.4.21)-(4.4.22), LQ gains (4.6.15) and the controller objects."""
import numpy as np
import pytest

import ctlib
from ctlib import controllers as C


def test_critical_gains():
    assert C.critical_gains(10.0) == (100.0, 20.0)
    kp, kv = C.critical_gains([10.0, 25.0])
    assert np.allclose(kp, [100, 625]) and np.allclose(kv, [20, 50])
    # critically damped: double root of s^2 + kv s + kp
    assert np.allclose(np.roots([1, 20, 100]), [-10, -10])
    with pytest.raises(ValueError, match="positive"):
        C.critical_gains(0.0)


@pytest.mark.parametrize("Qp,Qv,R", [(100.0, 1.0, 1.0), ([1.0, 50.0], [0.0, 3.0], [0.5, 2.0]),
                                     (4.0, 0.0, 0.01)])
def test_lq_closed_form_equals_lqr(Qp, Qv, R):
    import control

    kp, kv = C.lq_gains(Qp, Qv, R)
    n = np.size(kp)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    Q = np.diag(np.concatenate([np.broadcast_to(Qp, n), np.broadcast_to(Qv, n)]))
    K, _, _ = control.lqr(A, B, Q, np.diag(np.broadcast_to(R, n)))
    assert np.allclose(K, np.hstack([np.diag(np.atleast_1d(kp)), np.diag(np.atleast_1d(kv))]))
    Kp, Kv = C.lq_gains_riccati(np.diag(np.broadcast_to(Qp, n)), np.diag(np.broadcast_to(Qv, n)),
                                np.diag(np.broadcast_to(R, n)))
    assert np.allclose(Kp, np.diag(np.atleast_1d(kp))) and np.allclose(Kv, np.diag(np.atleast_1d(kv)))


def test_lq_with_coupled_weights_is_not_the_closed_form():
    import control

    Qp = np.array([[10.0, 3.0], [3.0, 5.0]])
    Qv, R = np.eye(2), np.array([[1.0, 0.2], [0.2, 2.0]])
    Kp, Kv = C.lq_gains_riccati(Qp, Qv, R)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), np.zeros((2, 2))]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    K, _, _ = control.lqr(A, B, np.block([[Qp, np.zeros((2, 2))], [np.zeros((2, 2)), Qv]]), R)
    assert np.allclose(np.hstack([Kp, Kv]), K)
    assert np.abs(Kp - np.diag(np.diag(Kp))).max() > 0.1      # coupled gains
    Kp2, Kv2 = C.lq_gains(Qp, Qv, R)                          # full weights: the Riccati route
    assert np.allclose(Kp2, Kp) and np.allclose(Kv2, Kv)


def test_controller_validation_and_torque_law():
    arm = ctlib.arms.two_link_planar()
    with pytest.raises(TypeError, match="needs a model arm"):
        C.computed_torque(None, 1.0, 1.0)
    with pytest.raises(TypeError, match="law must be a function"):
        C.Controller("lqg", [1.0])
    with pytest.raises(ValueError, match="must be finite"):
        C.Controller(ctlib.laws.no_torque, [np.nan])
    q, qd = np.array([0.2, -0.4]), np.array([0.5, 1.0])
    ref = (np.array([0.1, 0.0]), np.array([0.0, 0.3]), np.array([1.0, -1.0]))
    e, ed = ref[0] - q, ref[1] - qd
    ct = C.computed_torque(arm, 100, 20).torque(0.0, q, qd, ref)
    assert np.allclose(ct, arm.M(q) @ (ref[2] + 20 * ed + 100 * e) + arm.N(q, qd))
    pdg = C.pd_gravity(arm, 100, 20).torque(0.0, q, qd, ref)
    assert np.allclose(pdg, 20 * ed + 100 * e + arm.G(q))
    ij = C.independent_joint([100, 50], [20, 10]).torque(0.0, q, qd, ref)
    assert np.allclose(ij, [20, 10] * ed + np.array([100, 50]) * e)
    assert C.digital_computed_torque(arm, 1, 1).digital
    with pytest.raises(ValueError, match="diagonal"):
        C.gains_array(np.ones((2, 2)), 2)
