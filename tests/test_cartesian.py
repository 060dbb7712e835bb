# test_cartesian.py - tests of ctlib.cartesian (Section 4.7 controllers)
"""Cartesian CT, approximate CT and PD-gravity: the laws against the arm, compiled against
plain Python, and the behaviour near singular Jacobians."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

import ctlib
from ctlib import cartesian, kinematics
from ctlib.cartesian import (SingularityWarning, approximate_cartesian_computed_torque,
                             cartesian_computed_torque, cartesian_image, cartesian_pd_gravity,
                             reach_message, simulate_cartesian, stack_paths, task_error)

A = 2.0
ARM = ctlib.arms.two_link_planar(a1=A, a2=A)
ARM3 = ctlib.arms.three_link_planar()
CIRCLE = ctlib.paths.circle((2.0, 1.0), 0.5)
Q_START = np.array(kinematics.two_link_ik(2.5, 0.8, A, A))
X0 = np.r_[Q_START, 0.0, 0.0]
Q_CENTER = np.array(kinematics.two_link_ik(2.0, 1.0, A, A))


def controllers():
    return {
        "ct": cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0),
        "ct damped": cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0, inverse="damped", damping=0.2),
        "approximate": approximate_cartesian_computed_torque(ARM.with_params(m2=1.5), CIRCLE,
                                                             100.0, 20.0, Q_CENTER),
        "pd_gravity": cartesian_pd_gravity(ARM, CIRCLE, 400.0, 40.0),
        "pd_gravity identity": cartesian_pd_gravity(ARM, CIRCLE, 100.0, 20.0, form="identity"),
    }


# --- the laws, against the arm's own dynamics ------------------------------------------
def torque(ctl, t, q, qd, path=CIRCLE):
    return ctl.torque(t, q, qd, path(t))


def errors(t, q, qd, path=CIRCLE):
    y_d, yd_d, ydd_d = path(t)
    J = ARM.jacobian(q)
    return y_d - ARM.fk(q), yd_d - J @ qd, ydd_d, J


def random_states(k, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield (rng.uniform(0, 6), np.array([rng.uniform(-3, 3), rng.uniform(0.3, 2.8)]),
               rng.normal(size=2))


def test_cartesian_ct_makes_the_cartesian_error_linear():
    """(4.7.10) with the exact model: e'' + Kv e' + Kp e = 0, via forward dynamics."""
    kp, kv = np.array([100.0, 60.0]), np.array([20.0, 9.0])
    ctl = cartesian_computed_torque(ARM, CIRCLE, kp, kv)
    for t, q, qd in random_states(10):
        qdd = ARM.forward_dynamics(q, qd, torque(ctl, t, q, qd))
        y_d, yd_d, ydd_d = CIRCLE(t)
        J = kinematics.two_link_jacobian(*q, A, A)
        e = y_d - np.array(kinematics.two_link_fk(*q, A, A))
        ed = yd_d - J @ qd
        edd = ydd_d - (J @ qdd + kinematics.two_link_jdot_qdot(q, qd, A, A))
        np.testing.assert_allclose(edd + kv * ed + kp * e, 0.0, atol=1e-9)


def test_damped_inverse_is_damped_pinv_and_approximate_uses_frozen_jacobian():
    lam = 0.3
    damped = cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0, inverse="damped", damping=lam)
    approx = approximate_cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0, Q_CENTER)
    for t, q, qd in random_states(5):
        e, ed, ydd_d, J = errors(t, q, qd)
        a = ydd_d - ARM.jdot_qdot(q, qd) + 20.0 * ed + 100.0 * e
        expected = ARM.M(q) @ kinematics.damped_pinv(J, lam) @ a + ARM.N(q, qd)
        np.testing.assert_allclose(torque(damped, t, q, qd), expected, rtol=1e-12, atol=1e-10)
        C_hat = ARM.M(q) @ np.linalg.inv(ARM.jacobian(Q_CENTER))
        np.testing.assert_allclose(torque(approx, t, q, qd), C_hat @ a + ARM.N(q, qd),
                                   rtol=1e-12, atol=1e-10)


def test_pd_gravity_forms():
    jt = cartesian_pd_gravity(ARM, CIRCLE, 400.0, 40.0)
    ident = cartesian_pd_gravity(ARM, CIRCLE, 400.0, 40.0, form="identity")
    for t, q, qd in random_states(5):
        e, ed, _, J = errors(t, q, qd)
        f = 40.0 * ed + 400.0 * e
        np.testing.assert_allclose(torque(jt, t, q, qd), J.T @ f + ARM.G(q), atol=1e-10)
        np.testing.assert_allclose(torque(ident, t, q, qd), f + ARM.G(q), atol=1e-10)


def test_task_error_orientation_is_4_7_19():
    rng = np.random.default_rng(1)
    q = rng.uniform(-2, 2, size=(50, 3))
    y_d = ARM3.fk(q) + rng.uniform(-3, 3, size=(50, 3))
    e_sin = task_error(ARM3, q, y_d, "sin")
    e_ang = task_error(ARM3, q, y_d, "angle")
    phi, phi_d = ARM3.fk(q)[:, 2], y_d[:, 2]
    z = np.array([0.0, 0.0, 1.0])
    e_o = kinematics.orientation_error(kinematics.rotation_about(z, phi), kinematics.rotation_about(z, phi_d))
    np.testing.assert_allclose(e_sin[:, 2], e_o[:, 2], atol=1e-13)
    np.testing.assert_allclose(e_sin[:, 2], np.sin(phi_d - phi), atol=1e-13)
    assert np.all(np.abs(e_ang[:, 2]) <= math.pi)
    np.testing.assert_allclose(np.sin(e_ang[:, 2]), np.sin(phi_d - phi), atol=1e-12)
    np.testing.assert_allclose(e_sin[:, :2], y_d[:, :2] - ARM3.fk(q)[:, :2], atol=1e-13)
    with pytest.raises(ValueError, match="orientation"):
        task_error(ARM3, q, y_d, "quaternion")


def test_task_error_refuses_pose_outputs():
    fake = SimpleNamespace(chain=SimpleNamespace(task="pose"), name="spatial arm")
    with pytest.raises(NotImplementedError, match="planar"):
        task_error(fake, np.zeros(6), np.zeros(6))


# --- the compiled law against the same law run as plain Python -------------------------

@pytest.mark.parametrize("name", list(controllers()))
def test_compiled_equals_python(name):
    ctl = controllers()[name]
    plant = ARM.with_params(m2=1.3, fv1=0.2, fv2=0.1)
    slow = simulate_cartesian(plant, ctl, 0.3, 0.005, X0, compiled=False)
    fast = simulate_cartesian(plant, ctl, 0.3, 0.005, X0)
    assert slow.ok and fast.ok and not slow.compiled and fast.compiled
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-10)
    np.testing.assert_allclose(fast.tau, slow.tau, atol=1e-7)
    np.testing.assert_allclose(fast.y, slow.y, atol=1e-10)
    np.testing.assert_allclose(fast.cond, slow.cond, rtol=1e-8)


@pytest.mark.parametrize("orientation", ["sin", "angle"])
def test_compiled_equals_python_three_link(orientation):
    path = stack_paths(ctlib.paths.circle((1.2, 0.8), 0.3), ctlib.paths.constant(0.5))
    ctl = cartesian_computed_torque(ARM3, path, 100.0, 20.0, orientation=orientation)
    x0 = np.r_[0.1, 1.2, -1.5, 0.0, 0.0, 0.0]
    slow = simulate_cartesian(ARM3, ctl, 0.2, 0.005, x0, compiled=False)
    fast = simulate_cartesian(ARM3, ctl, 0.2, 0.005, x0)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-10)
    np.testing.assert_allclose(fast.e, slow.e, atol=1e-10)


@pytest.mark.parametrize("damping", [0.0, 0.2])
def test_controllers_cartesian_ct_is_the_same_law(damping):
    ref = ctlib.simulate(ARM, ctlib.controllers.cartesian_computed_torque(ARM, 100.0, 20.0, damping=damping),
                         CIRCLE, 1.0, dt=0.005, x0=X0)
    inverse = "damped" if damping else "exact"
    ours = simulate_cartesian(ARM, cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0, inverse=inverse,
                                                             damping=damping or 0.05), 1.0, 0.005, X0)
    np.testing.assert_allclose(ours.q, ref.q, atol=1e-12)
    np.testing.assert_allclose(ours.tau, ref.tau, atol=1e-9)


def test_circle_tracked_in_cartesian_space():
    res = simulate_cartesian(ARM, cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0), 2 * math.pi, 0.005, X0)
    assert res.ok and res.max_position_error(2.0) < 1e-6
    assert res.position_error()[0] == pytest.approx(0.2, abs=1e-12)
    assert res.peak_torque() == pytest.approx(np.abs(res.tau).max())
    assert res.message() == "" and res.cond.shape == res.t.shape
    for after in (-1.0, 0.0, 0.0025, 0.005, 2.0, res.t[-1], res.t[-1] + 1.0):   # the definition, by a mask
        sel = res.t >= after
        assert (res.max_position_error(after) == res.position_error()[sel].max() if sel.any()
                else math.isnan(res.max_position_error(after)))


# --- singularities: flags, not crashes --------------------------------------------------

@pytest.mark.parametrize("compiled", [True, False])
def test_run_from_a_singular_start_stops_with_a_status(compiled):
    ctl = cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0)
    res = simulate_cartesian(ARM, ctl, 0.1, 0.005, np.zeros(4), compiled=compiled)
    assert not res.ok and "singular Jacobian" in res.status and "damping > 0" in res.status
    assert "t = 0 s" in res.status
    assert res.warnings and "cond(J)" in res.warnings[0]


def test_damped_inverse_survives_a_circle_out_of_reach():
    far = ctlib.paths.circle(tuple(3.7 * np.array([2.0, 1.0]) / math.sqrt(5)), 0.5)
    x0 = np.r_[kinematics.two_link_ik(*(far(0.0)[0] * 3.99 / np.hypot(*far(0.0)[0])), A, A), 0, 0]
    exact = simulate_cartesian(ARM, cartesian_computed_torque(ARM, far, 100.0, 20.0), 2 * math.pi, 0.005, x0)
    damped = simulate_cartesian(ARM, cartesian_computed_torque(ARM, far, 100.0, 20.0, inverse="damped",
                                                               damping=0.1), 2 * math.pi, 0.005, x0)
    assert "diverged" in exact.status and exact.warnings
    assert damped.ok and damped.peak_torque() < 500 and damped.warnings
    assert "leaves the workspace" in reach_message(far, A, A, np.linspace(0, 2 * math.pi, 200))


def test_warn_true_issues_a_singularity_warning():
    ctl = cartesian_computed_torque(ARM, CIRCLE, 100.0, 20.0, warn=True)
    with pytest.warns(SingularityWarning, match="nearly singular"):
        simulate_cartesian(ARM, ctl, 0.05, 0.005, np.r_[0.3, 0.01, 0.0, 0.0])


# --- paths and helpers ------------------------------------------------------------------

def test_stack_paths_and_cartesian_image():
    path = stack_paths(CIRCLE, ctlib.paths.constant(0.5))
    t = np.linspace(0, 3, 7)
    y, yd, ydd = path(t)
    assert path.n == 3 and y.shape == (7, 3) and np.all(y[:, 2] == 0.5) and np.all(ydd[:, 2] == 0)
    assert path(1.0)[0].shape == (3,)
    q_path = ctlib.paths.sinusoid([0.1, 0.2], 2.0, [0.0, 0.5])
    image = cartesian_image(ARM, q_path)
    tt = np.linspace(0, 2, 2001)
    y, yd, ydd = image(tt)
    np.testing.assert_allclose(y, ARM.fk(q_path(tt)[0]), atol=1e-14)
    np.testing.assert_allclose(np.gradient(y, tt, axis=0)[5:-5], yd[5:-5], atol=1e-5)   # y' = J q'
    np.testing.assert_allclose(np.gradient(yd, tt, axis=0)[5:-5], ydd[5:-5], atol=1e-4)


def test_reach_message():
    t = np.linspace(0, 2 * math.pi, 100)
    assert reach_message(CIRCLE, A, A, t) == ""
    assert "hole" in reach_message(ctlib.paths.circle((0.3, 0.0), 0.2), 2.0, 1.5, t)


def test_invalid_inputs_are_refused_with_messages():
    with pytest.raises(ValueError, match="law must be"):
        cartesian.cartesian_law_controller(ARM, "joint", 1.0, 1.0)
    with pytest.raises(ValueError, match="damping > 0"):
        cartesian_computed_torque(ARM, CIRCLE, 1.0, 1.0, inverse="damped", damping=0.0)
    with pytest.raises(ValueError, match="coordinates"):
        cartesian_computed_torque(ARM3, CIRCLE, 1.0, 1.0)
    with pytest.raises(ValueError, match="q_frozen"):
        approximate_cartesian_computed_torque(ARM, CIRCLE, 1.0, 1.0, None)
    with pytest.raises(ValueError, match="invertible"):
        approximate_cartesian_computed_torque(ARM, CIRCLE, 1.0, 1.0, [0.2, 0.0])
    with pytest.raises(ValueError, match="form"):
        cartesian_pd_gravity(ARM, CIRCLE, 1.0, 1.0, form="inverse")
    with pytest.raises(ValueError, match="kp"):
        cartesian_computed_torque(ARM, CIRCLE, [1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="x0"):
        simulate_cartesian(ARM, cartesian_computed_torque(ARM, CIRCLE, 1.0, 1.0), 1.0, 0.01, np.zeros(3))
