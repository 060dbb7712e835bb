# test_kinematics.py - tests of ctlib.kinematics (Example 4.2-1, Section 4.7).
"""Two-link kinematics and the Section 4.7 helpers, checked against independent facts."""
import math

import numpy as np
import pytest

from ctlib.kinematics import (axis_angle, condition_number, damped_pinv,
                              orientation_error, rotation_about, solve_jacobian,
                              two_link_fk, two_link_ik, two_link_jacobian,
                              two_link_jdot_qdot)

A1 = A2 = 2.0                       # Example 4.2-1
T_CIRCLE = np.linspace(0.0, 2 * math.pi, 2001)


def example_circle(t):
    """Example 4.2-1, eq. (7): x = 2 + cos(t)/2, y = 1 + sin(t)/2."""
    return 2.0 + 0.5 * np.cos(t), 1.0 + 0.5 * np.sin(t)


# --- inverse and forward kinematics ----------------------------------------

@pytest.mark.parametrize("elbow", ["down", "up"])
def test_ik_then_fk_returns_the_example_circle(elbow):
    x, y = example_circle(T_CIRCLE)
    theta1, theta2 = two_link_ik(x, y, A1, A2, elbow)
    xf, yf = two_link_fk(theta1, theta2, A1, A2)
    assert np.max(np.hypot(xf - x, yf - y)) < 1e-12


def test_elbow_sign_conventions():
    x, y = example_circle(T_CIRCLE)
    _, down = two_link_ik(x, y, A1, A2, "down")
    _, up = two_link_ik(x, y, A1, A2, "up")
    assert np.all(down > 0) and np.all(up < 0)
    np.testing.assert_allclose(up, -down, atol=1e-14)
    # Hand at (2, 2) with a1 = a2 = 2: link 1 along x and link 2 up (down), or link 1 up and link 2 along x (up).
    assert two_link_ik(2.0, 2.0, A1, A2, "down") == pytest.approx((0.0, math.pi / 2), abs=1e-15)
    assert two_link_ik(2.0, 2.0, A1, A2, "up") == pytest.approx((math.pi / 2, -math.pi / 2), abs=1e-15)


def test_ik_returns_floats_for_scalars_and_arrays_for_arrays():
    theta1, theta2 = two_link_ik(1.0, 2.0, 2.0, 1.5)
    assert isinstance(theta1, float) and isinstance(theta2, float)
    x = np.full((3, 4), 1.0)
    theta1, theta2 = two_link_ik(x, 2.0, 2.0, 1.5)
    assert theta1.shape == theta2.shape == (3, 4)


def test_law_of_cosines_derived_with_sympy():
    sp = pytest.importorskip("sympy")
    t1, t2, a1, a2 = sp.symbols("theta1 theta2 a1 a2", real=True)
    x = a1 * sp.cos(t1) + a2 * sp.cos(t1 + t2)
    y = a1 * sp.sin(t1) + a2 * sp.sin(t1 + t2)
    r2 = sp.trigsimp(sp.expand(x**2 + y**2))
    # cos(theta2) = (r^2 - a1^2 - a2^2) / (2 a1 a2): both a^2 terms negative.
    assert sp.simplify((r2 - a1**2 - a2**2) / (2 * a1 * a2) - sp.cos(t2)) == 0


def printed_ik(x, y, a1, a2):
    """Example 4.2-1 eqs. (2)-(6) exactly as printed, with the misprinted eq. (3)."""
    r2 = x**2 + y**2
    C = (r2 - a1**2 + a2**2) / (2 * a1 * a2)           # printed: "+ a2^2"
    D = np.sqrt(np.clip(1 - C**2, 0.0, None))
    theta2 = np.arctan2(D, C)
    theta1 = np.arctan2(y, x) - np.arctan2(a2 * np.sin(theta2), a1 + a2 * np.cos(theta2))
    return theta1, theta2


def test_printed_eq3_does_not_return_the_circle():
    x, y = example_circle(T_CIRCLE)
    xf, yf = two_link_fk(*printed_ik(x, y, A1, A2), A1, A2)
    assert np.max(np.hypot(xf - x, yf - y)) > 0.5        # misses by metres, not round-off


def test_unreachable_points_raise_with_the_annulus():
    with pytest.raises(ValueError, match=r"\(5, 0\).*annulus \|a1 - a2\| = 0 <= r <= a1 \+ a2 = 4"):
        two_link_ik(5.0, 0.0, A1, A2)
    # Inside the hole of the annulus of an arm with unequal links.
    with pytest.raises(ValueError, match=r"r = 0\.5 .*\|a1 - a2\| = 1 <= r <= a1 \+ a2 = 3"):
        two_link_ik(0.5, 0.0, 2.0, 1.0)


def test_first_unreachable_point_of_an_array_is_named():
    x = np.array([1.0, 2.0, 4.5, 6.0])
    with pytest.raises(ValueError, match=r"\(4\.5, 0\) \(index 2, first of 2 unreachable\)"):
        two_link_ik(x, 0.0, A1, A2)


def test_points_on_the_boundary_are_reachable_despite_round_off():
    phi = np.linspace(0.0, 2 * math.pi, 101)
    x, y = 4.0 * np.cos(phi), 4.0 * np.sin(phi)          # |C| may exceed 1 by an ulp
    _, theta2 = two_link_ik(x, y, A1, A2)
    assert np.max(np.abs(theta2)) < 1e-6


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="elbow must be"):
        two_link_ik(1.0, 1.0, A1, A2, elbow="left")
    with pytest.raises(ValueError, match="link lengths must be positive"):
        two_link_ik(1.0, 1.0, -1.0, A2)


# --- Jacobian and J' q' ----------------------------------------------------------

def test_jacobian_is_the_derivative_of_fk():
    rng = np.random.default_rng(0)
    theta = rng.uniform(-math.pi, math.pi, size=(50, 2))
    J = two_link_jacobian(theta[:, 0], theta[:, 1], 1.3, 0.7)
    assert J.shape == (50, 2, 2)
    h = 1e-6
    for j in range(2):
        dt = np.zeros(2)
        dt[j] = h
        plus = np.stack(two_link_fk(*(theta + dt).T, 1.3, 0.7), -1)
        minus = np.stack(two_link_fk(*(theta - dt).T, 1.3, 0.7), -1)
        np.testing.assert_allclose(J[:, :, j], (plus - minus) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(np.linalg.det(J), 1.3 * 0.7 * np.sin(theta[:, 1]), atol=1e-12)


def test_jdot_qdot_is_the_finite_difference_of_J_along_a_motion():
    t = np.linspace(0.0, 3.0, 31)
    q = lambda t: np.stack([np.sin(t), 0.5 * np.cos(2 * t) + 1.0], -1)          # noqa: E731
    qd = lambda t: np.stack([np.cos(t), -np.sin(2 * t)], -1)                   # noqa: E731
    J = lambda t: two_link_jacobian(q(t)[..., 0], q(t)[..., 1], 1.3, 0.7)       # noqa: E731
    h = 1e-5
    Jdot = (J(t + h) - J(t - h)) / (2 * h)
    expected = np.einsum("...ij,...j->...i", Jdot, qd(t))
    got = two_link_jdot_qdot(q(t), qd(t), 1.3, 0.7)
    assert got.shape == (31, 2)
    np.testing.assert_allclose(got, expected, atol=1e-8)


# --- orientation ---------------------------------------------------------------

def random_rotations(rng, size):
    axes = rng.normal(size=(size, 3))
    return rotation_about(axes, rng.uniform(-math.pi, math.pi, size))


def test_rotation_about_is_a_rotation():
    R = random_rotations(np.random.default_rng(1), 20)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    Rz = rotation_about([0, 0, 2.0], math.pi / 2)            # axis need not be a unit vector
    np.testing.assert_allclose(Rz, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    with pytest.raises(ValueError, match="zero vector"):
        rotation_about([0, 0, 0], 1.0)


@pytest.mark.parametrize("angle", [1e-9, 0.3, math.pi / 2, 2.0, math.pi - 1e-7, math.pi])
def test_axis_angle_inverts_rotation_about(angle):
    k = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    axis, phi = axis_angle(rotation_about(k, angle))
    assert phi == pytest.approx(angle, abs=1e-12)
    if angle == math.pi:
        axis = axis * np.sign(axis @ k)                        # k and -k are the same rotation by pi
    np.testing.assert_allclose(axis, k, atol=1e-7)


def test_axis_angle_of_identity_and_batches():
    axis, phi = axis_angle(np.eye(3))
    assert phi == 0.0 and np.allclose(axis, [0, 0, 1])
    rng = np.random.default_rng(2)
    R = random_rotations(rng, 30)
    axes, angles = axis_angle(R)
    np.testing.assert_allclose(rotation_about(axes, angles), R, atol=1e-12)


def test_orientation_error_is_k_sin_phi():
    rng = np.random.default_rng(3)
    R = random_rotations(rng, 25)
    k = rng.normal(size=(25, 3))
    k /= np.linalg.norm(k, axis=-1, keepdims=True)
    phi = rng.uniform(-math.pi / 2, math.pi / 2, 25)
    R_d = rotation_about(k, phi) @ R                          # rotate R into R_d about k by phi
    e = orientation_error(R, R_d)
    np.testing.assert_allclose(e, k * np.sin(phi)[:, None], atol=1e-14)
    np.testing.assert_allclose(orientation_error(R_d, R), -e, atol=1e-14)
    np.testing.assert_allclose(orientation_error(R, R), 0.0, atol=1e-15)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3, 3\)"):
        orientation_error(np.eye(2), np.eye(2))


# --- inverses near singularities ---------------------------------------------------

def test_condition_number():
    assert condition_number(np.eye(2)) == 1.0
    assert condition_number(np.diag([2.0, 1e-3])) == pytest.approx(2e3)
    assert condition_number(np.zeros((2, 2))) == math.inf
    assert condition_number(np.array([[1.0, 2.0], [2.0, 4.0]])) > 1e15
    stack = np.stack([np.eye(2), np.diag([1.0, 0.1])])
    np.testing.assert_allclose(condition_number(stack), [1.0, 10.0])


def test_damped_pinv():
    rng = np.random.default_rng(4)
    J = rng.normal(size=(2, 3))
    lam = 0.3
    explicit = J.T @ np.linalg.inv(J @ J.T + lam**2 * np.eye(2))
    np.testing.assert_allclose(damped_pinv(J, lam), explicit, atol=1e-14)
    np.testing.assert_allclose(damped_pinv(J, 0.0), np.linalg.pinv(J), atol=1e-14)
    # Bounded at a singular configuration: ||J^#|| <= 1 / (2 lambda).
    J_sing = two_link_jacobian(0.3, 0.0, A1, A2)
    assert np.linalg.norm(damped_pinv(J_sing, lam), 2) <= 1 / (2 * lam) + 1e-12
    stack = two_link_jacobian(np.zeros(4), np.array([0.0, 0.5, 1.0, 2.0]), A1, A2)
    assert damped_pinv(stack, lam).shape == (4, 2, 2)
    with pytest.raises(ValueError, match="damping must be >= 0"):
        damped_pinv(J, -1.0)


def test_solve_jacobian():
    J = two_link_jacobian(0.3, 1.0, A1, A2)
    v = np.array([0.2, -0.1])
    np.testing.assert_allclose(J @ solve_jacobian(J, v), v, atol=1e-14)
    with pytest.raises(ValueError, match="singular Jacobian"):
        solve_jacobian(two_link_jacobian(0.3, 0.0, A1, A2), v)        # arm stretched out
    stack = two_link_jacobian(np.zeros(3), np.array([1.0, 1e-12, 2.0]), A1, A2)
    with pytest.raises(ValueError, match="singular Jacobian at index 1"):
        solve_jacobian(stack, np.ones((3, 2)))
    with pytest.raises(ValueError, match="square"):
        solve_jacobian(np.ones((2, 3)), v)
