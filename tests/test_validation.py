"""Bad input is refused with a message naming the argument: arm parameters and gain design."""
import math
import re

import numpy as np
import pytest
import sympy as sp

import ctlib
from ctlib import arms, symbolic
from ctlib import controllers as C

NAN, INF = float("nan"), float("inf")


def planar(**changes):
    return arms.two_link_planar().with_params(**changes) if changes else arms.two_link_planar()


# ------------------------------------------------------------ 5. arm parameters
@pytest.mark.parametrize("make,message", [
    (lambda: arms.two_link_planar(m2=-1), "m2 of two-link planar elbow arm must be a mass >= 0 in kg, got -1"),
    (lambda: arms.two_link_planar(m1=NAN), "m1 of two-link planar elbow arm must be a mass >= 0 in kg, got nan"),
    (lambda: arms.two_link_planar(m1=INF), "m1 of two-link planar elbow arm must be a mass >= 0 in kg, got inf"),
    (lambda: arms.two_link_planar(a1=0.0), "a1 of two-link planar elbow arm must be a positive link length in m, got 0"),
    (lambda: arms.two_link_planar(a2=-0.5), "a2 of two-link planar elbow arm must be a positive link length in m, got -0.5"),
    (lambda: arms.two_link_planar(g=NAN), "g of two-link planar elbow arm must be a finite gravity constant in m/s^2, got nan"),
    (lambda: arms.two_link_planar(g=-INF), "g of two-link planar elbow arm must be a finite gravity constant in m/s^2, got -inf"),
    (lambda: arms.two_link_planar(fv=(0.1, NAN)), "fv2 of two-link planar elbow arm must be a friction coefficient >= 0, got nan"),
    (lambda: arms.two_link_planar(fd=-0.2), "fd1 of two-link planar elbow arm must be a friction coefficient >= 0, got -0.2"),
    (lambda: arms.two_link_polar(m1=-3.0), "m1 of two-link polar arm must be a mass >= 0 in kg, got -3"),
    (lambda: arms.two_link_polar(g=INF), "g of two-link polar arm must be a finite gravity constant in m/s^2, got inf"),
    (lambda: arms.three_link_planar(m=(1.0, NAN, 1.0)), "m2 of three-link planar arm (point masses) must be a mass >= 0 in kg, got nan"),
    (lambda: arms.three_link_planar(a=(1.0, 1.0, 0.0)), "a3 of three-link planar arm (point masses) must be a positive link length in m, got 0"),
    (lambda: planar(m2=-1), "m2 of two-link planar elbow arm must be a mass >= 0 in kg, got -1"),
    (lambda: planar(fv1=-0.1), "fv1 of two-link planar elbow arm must be a friction coefficient >= 0, got -0.1"),
    (lambda: planar(g=NAN), "g of two-link planar elbow arm must be a finite gravity constant in m/s^2, got nan"),
    (lambda: planar(a2=0), "a2 of two-link planar elbow arm must be a positive link length in m, got 0"),
])
def test_impossible_arms_are_refused(make, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        make()


@pytest.mark.parametrize("value", ["abc", None, [1.0, 2.0], b"1", sp.Symbol("m")])
def test_a_parameter_that_is_not_a_number_is_named(value):
    base = arms.two_link_planar()
    with pytest.raises(ValueError, match=re.escape(f"parameter m2 of two-link planar elbow arm must be "
                                                   f"a number, got {value!r}")):
        arms.Arm(base.chain, values={"m2": value})
    with pytest.raises(ValueError, match="parameter m2 .* must be a number"):
        base.with_params(m2=value)


def test_values_must_be_a_dict_and_known():
    base = arms.two_link_planar()
    with pytest.raises(ValueError, match=r"^values must be a dict of parameter values by name, got \[1\.0\]$"):
        arms.Arm(base.chain, values=[1.0])
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['m9'\]"):
        arms.Arm(base.chain, values=dict(base.values, m9=1.0))
    with pytest.raises(ValueError, match=r"no value given for parameter\(s\) \['m1'\]"):
        arms.Arm(base.chain, values={k: v for k, v in base.values.items() if k != "m1"})


def test_possible_arms_are_accepted():
    massless = arms.two_link_planar(m1=0.0, m2=0.0, g=0.0)            # the motor-only arm of 4.4
    assert np.allclose(massless.M([0.3, 0.2]), 0.0)
    heavy = planar(m2=2.5, fv1=0.3, fd2=0.1, g=-9.8)                  # gravity may point either way
    assert heavy.values["m2"] == 2.5 and heavy.values["g"] == -9.8
    assert np.isclose(heavy.M([0.0, 0.0])[1, 1], 2.5)                # m2 a2^2
    assert arms.Arm(heavy.chain, values={k: np.float64(v) for k, v in heavy.values.items()}).values == heavy.values
    assert arms.two_link_polar(m1=0.0).values["m1"] == 0.0
    assert ctlib.arms.three_link_planar(m=(1, 2, 3)).values["m3"] == 3.0


def test_other_parameters_need_only_be_finite(tmp_path, monkeypatch):
    monkeypatch.setenv("CTLIB_CACHE_DIR", str(tmp_path))
    L, m = sp.symbols("L m1", positive=True)
    chain = symbolic.planar_chain([L], [m], name="pendulum", values={"L": 1.0, "m1": 1.0, "g": 9.8})
    assert arms.Arm(chain, values={"L": -2.0}).values["L"] == -2.0      # no rule for the name L
    with pytest.raises(ValueError, match=r"^parameter L of pendulum must be a finite number, got nan$"):
        arms.Arm(chain, values={"L": NAN})


# ----------------------------------------------------------------------- 6. gains
@pytest.mark.parametrize("args,message", [
    ((NAN,), "omega_n must be a finite positive frequency in rad/s, got nan"),
    ((INF,), "omega_n must be a finite positive frequency in rad/s, got inf"),
    (([10.0, 0.0],), "omega_n must be a finite positive frequency in rad/s, got [10.  0.]"),
    ((-1.0,), "omega_n must be a finite positive frequency in rad/s, got -1.0"),
    (("fast",), "omega_n must be a number or an array of numbers, got 'fast'"),
    ((10.0, -0.1), "zeta must be a finite damping ratio >= 0, got -0.1"),
    ((10.0, NAN), "zeta must be a finite damping ratio >= 0, got nan"),
    (([1.0, 2.0], [1.0, 1.0, 1.0]), "omega_n and zeta have different sizes: (2,) and (3,)"),
])
def test_critical_gains_refuses(args, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        C.critical_gains(*args)


@pytest.mark.parametrize("omega_n,zeta", [(10.0, 0.7), (4.0, 0.0), (2.0, 1.0)])
def test_critical_gains_place_the_poles(omega_n, zeta):
    kp, kv = C.critical_gains(omega_n, zeta)
    poles = np.roots([1.0, kv, kp])
    assert np.allclose(np.abs(poles), omega_n)                       # natural frequency
    assert np.allclose(-poles.real / np.abs(poles), zeta)            # damping ratio
    kp2, kv2 = C.critical_gains([omega_n, 1.0], zeta)
    assert kp2[0] == kp and kv2[0] == kv


@pytest.mark.parametrize("args,message", [
    ((NAN, 1.0, 1.0), "Qp must be finite, got nan"),
    ((1.0, [1.0, INF], 1.0), "Qv must be finite, got [ 1. inf]"),
    ((1.0, 1.0, np.diag([1.0, NAN])), "R must be finite"),
    ((1.0, 1.0, 0.0), "R must be positive, got 0.0"),
    ((1.0, 1.0, np.diag([1.0, -1.0])), "R must be positive, got [ 1. -1.]"),
    ((-1.0, 1.0, 1.0), "Qp must be >= 0, got -1.0"),
    ((1.0, np.diag([1.0, -2.0]), 1.0), "Qv must be >= 0, got [ 1. -2.]"),
    (([1.0, 2.0], [1.0, 2.0, 3.0], 1.0), "Qp, Qv and R must have one entry per joint (or one for all), got 2, 3 and 1 entries"),
    ((np.ones((2, 3)), 1.0, 1.0), "Qp must be a scalar, a per-joint sequence or a square matrix, got shape (2, 3)"),
    ((np.array([[1.0, 2.0], [0.0, 1.0]]), 1.0, 1.0), "Qp must be symmetric, got [[1.0, 2.0], [0.0, 1.0]]"),
    ((1.0, 1.0, np.array([[1.0, 0.5], [0.0, 1.0]])), "R must be symmetric"),
    (("a lot", 1.0, 1.0), "Qp must be a number or an array of numbers, got 'a lot'"),
])
def test_lq_gains_refuses(args, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}"):
        C.lq_gains(*args)


def test_lq_gains_on_diagonal_matrices_is_the_closed_form():
    qp, qv, r = [100.0, 4.0, 9.0], [1.0, 0.0, 2.0], [1.0, 0.5, 2.0]
    kp, kv = C.lq_gains(np.diag(qp), np.diag(qv), np.diag(r))
    want_kp = [math.sqrt(a / c) for a, c in zip(qp, r)]
    want_kv = [math.sqrt(2 * k + b / c) for k, b, c in zip(want_kp, qv, r)]
    assert kp.shape == kv.shape == (3,)
    assert np.allclose(kp, want_kp) and np.allclose(kv, want_kv)
    kp1, kv1 = C.lq_gains(np.diag(qp), 2.0, 1.0)                       # mixed with scalars
    assert np.allclose(kp1, np.sqrt(qp)) and np.allclose(kv1, np.sqrt(2 * np.sqrt(qp) + 2.0))


def double_integrator_lqr(Qp, Qv, R):
    import control

    n = Qp.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    K, _, _ = control.lqr(A, B, np.block([[Qp, np.zeros((n, n))], [np.zeros((n, n)), Qv]]), R)
    return K[:, :n], K[:, n:]


def test_lq_gains_with_full_weights_are_the_riccati_matrices():
    Qp = np.array([[10.0, 3.0], [3.0, 5.0]])
    Qv, R = np.diag([1.0, 2.0]), np.array([[1.0, 0.2], [0.2, 2.0]])
    Kp, Kv = C.lq_gains(Qp, Qv, R)
    Kp_ref, Kv_ref = double_integrator_lqr(Qp, Qv, R)
    assert Kp.shape == Kv.shape == (2, 2)
    assert np.allclose(Kp, Kp_ref) and np.allclose(Kv, Kv_ref)
    Kp, Kv = C.lq_gains(Qp, [1.0, 2.0], 1.0)                           # sequence -> diagonal, scalar -> I
    Kp_ref, Kv_ref = double_integrator_lqr(Qp, np.diag([1.0, 2.0]), np.eye(2))
    assert np.allclose(Kp, Kp_ref) and np.allclose(Kv, Kv_ref)


@pytest.mark.parametrize("args,message", [
    ((np.diag([1.0, -1.0]), np.eye(2), np.eye(2)), "Qp must be positive semidefinite, its smallest eigenvalue is -1"),
    ((np.array([[1.0, 2.0], [2.0, 1.0]]), np.eye(2), np.eye(2)), "Qp must be positive semidefinite, its smallest eigenvalue is -1"),
    ((np.eye(2), np.diag([1.0, -0.5]), np.eye(2)), "Qv must be positive semidefinite, its smallest eigenvalue is -0.5"),
    ((np.eye(2), np.eye(2), np.diag([1.0, 0.0])), "R must be positive definite, its smallest eigenvalue is 0"),
    ((np.eye(2), np.eye(2), -np.eye(2)), "R must be positive definite, its smallest eigenvalue is -1"),
    ((np.array([[1.0, 0.3], [0.0, 1.0]]), np.eye(2), np.eye(2)), "Qp must be symmetric"),
    ((np.eye(2), np.eye(2), np.array([[1.0, 0.0], [0.1, 1.0]])), "R must be symmetric"),
    ((np.eye(3), np.eye(2), 1.0), "Qp, Qv and R must all be n x n (or scalars), got sizes {'Qp': 3, 'Qv': 2}"),
    ((np.eye(2) * NAN, np.eye(2), np.eye(2)), "Qp must be finite"),
])
def test_lq_gains_riccati_refuses(args, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}"):
        C.lq_gains_riccati(*args)


def test_lq_gains_riccati_semidefinite_weights():
    Qp, R = np.array([[10.0, 3.0], [3.0, 5.0]]), np.eye(2)
    Kp, Kv = C.lq_gains_riccati(Qp, np.zeros((2, 2)), R)              # Qv = 0 is allowed
    Kp_ref, Kv_ref = double_integrator_lqr(Qp, np.zeros((2, 2)), R)
    assert np.allclose(Kp, Kp_ref) and np.allclose(Kv, Kv_ref)
    with pytest.raises(ValueError, match=r"^the Riccati equation \(4\.6\.6\) has no finite solution"):
        C.lq_gains_riccati(np.ones((2, 2)), np.zeros((2, 2)), R)       # q1 - q2 weighted nowhere


@pytest.mark.parametrize("value,message", [
    ([1.0, NAN], "kp must be finite, got [ 1. nan]"),
    ("high", "kp must be a number or an array of numbers, got 'high'"),
    ([1.0, 2.0, 3.0], "kp must be a scalar or have 2 entries, got shape (3,)"),
    (np.ones((2, 2)), "kp must be diagonal here"),
])
def test_gains_array_names_the_argument(value, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}"):
        C.gains_array(value, 2, "kp")
    assert np.array_equal(C.gains_array(np.diag([3.0, 4.0]), 2, "kp"), [3.0, 4.0])


def test_friction_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match=r"fv must be one number or 2 numbers \(one per joint\)"):
        ctlib.arms.two_link_planar(fv=[1, 2, 3])
    with pytest.raises(ValueError, match="fd must be one number or 2 numbers"):
        ctlib.arms.two_link_polar(fd="lots")
    assert ctlib.arms.two_link_planar(fv=[0.5, 0.25]).values["fv2"] == 0.25
