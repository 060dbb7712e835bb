# test_section47.py - tests of ctlib.section47 (notebook 4.7, Cartesian control)
"""Derivations, runs, dashboards and exercise checks of Section 4.7."""
import math
import re
import time

import numpy as np
import pytest
import sympy as sp

import ctlib
from ctlib import cartesian, kinematics
from ctlib import section47 as s47


# --- derivations -----------------------------------------------------------------------

def test_error_system_derivation_is_4_7_8():
    edd, expected = s47.error_system_derivation()
    assert str(edd) == str(expected) == "J*M**(-1)*tau_d + u"


def test_jdot_qdot_derivation_matches_kinematics():
    _, jdq = s47.jdot_qdot_derivation()
    f = sp.lambdify(sp.symbols("theta1 theta2 omega1 omega2 a1 a2", real=True), jdq)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd = rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(np.ravel(f(*q, *qd, 2.0, 1.5)),
                                   kinematics.two_link_jdot_qdot(q, qd, 2.0, 1.5), atol=1e-12)


def test_ct_error_residual_is_round_off():
    assert s47.ct_error_residual(samples=10) < 1e-9


@pytest.mark.parametrize("kp, kv", [(100.0, 20.0), (100.0, 6.0), (100.0, 30.0)])
def test_second_order_response_against_the_matrix_exponential(kp, kv):
    from scipy.linalg import expm

    t = np.linspace(0, 1.5, 61)
    got = s47.second_order_response(t, [0.2, -0.1], [0.5, 0.3], kp, kv)
    A = np.array([[0.0, 1.0], [-kp, -kv]])
    want = np.array([(expm(A * tt) @ np.array([[0.2, -0.1], [0.5, 0.3]]))[0] for tt in t])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_orientation_identity_and_numeric_check():
    e_o, k_sin = s47.orientation_identity()
    assert sp.simplify(e_o - k_sin) == sp.zeros(3, 1)
    assert s47.orientation_error_check(samples=500) < 1e-12


def test_three_link_ik_round_trip():
    arm3 = s47.arm3()
    for x, y, phi, elbow in [(1.2, 0.6, 0.5, "up"), (1.5, 0.6, 0.2, "down"), (0.4, 1.3, 2.0, "up")]:
        q = s47.three_link_ik(x, y, phi, elbow=elbow)
        np.testing.assert_allclose(arm3.fk(q), [x, y, phi], atol=1e-12)


# --- runs --------------------------------------------------------------------------------

def test_cartesian_ct_and_approach_2_track_the_circle():
    path = s47.circle()
    x0 = s47.start_state(path)
    np.testing.assert_allclose(s47.arm().fk(x0[:2]), [2.5, 0.8], atol=1e-12)
    res = s47.run_cartesian("ct", path=path, x0=x0)
    e_exact = s47.second_order_response(res.t, [0.0, 0.2], [0.0, 0.5], 100.0, 20.0)
    assert np.abs(res.e - e_exact).max() < 1e-6
    assert res.max_position_error(2.0) < 1e-6
    joint = s47.run_approach2(path=path, x0=x0)
    assert joint.ok and joint.max_position_error(2.0) < 1e-6
    assert joint.position_error()[0] == pytest.approx(0.2, abs=1e-12)


def test_approximate_and_pd_gravity_laws():
    approx = s47.run_cartesian("approximate")
    jt = s47.run_cartesian("pd_gravity")
    printed = s47.run_cartesian("pd_gravity", form="identity")
    assert approx.max_position_error(2.0) < 0.005
    assert jt.max_position_error(2.0) < 0.05
    assert printed.max_position_error(2.0) > 1.0
    with pytest.raises(ValueError, match="law"):
        s47.run_cartesian("joint")


def test_printed_pd_gravity_is_unstable_and_transpose_is_not():
    q = np.array(kinematics.two_link_ik(2.0, 1.0, 2.0, 2.0))
    assert s47.pd_gravity_eigenvalues(q, 100.0, 20.0, "identity").real.max() > 1.0
    assert s47.pd_gravity_eigenvalues(q, 100.0, 20.0, "transpose").real.max() < -1.0
    assert s47.unstable_fraction(form="transpose") == 0.0
    assert 0.5 < s47.unstable_fraction(form="identity") < 0.8


def test_orientation_error_is_a_pendulum():
    for phi0, kind in [(120.0, "sin"), (120.0, "angle"), (170.0, "sin")]:
        res = s47.orientation_run(phi0, kind, omega_n=5.0, t_final=2.0)
        ref = s47.pendulum_response(res.t, math.radians(phi0), 25.0, 10.0, kind)
        assert np.abs(res.orientation_angle_error() - ref).max() < 1e-6
        assert res.max_position_error() < 1e-7
    stuck = s47.orientation_run(180.0, "sin", t_final=1.0)
    assert abs(abs(stuck.orientation_angle_error()[-1]) - math.pi) < 1e-9


def test_singular_geometry_helpers():
    t = np.linspace(0, 2 * math.pi, 300)
    near = s47.condition_along_path(s47.circle_at_distance(2.24), t)
    assert 2.0 < near.max() < 3.0
    far = s47.condition_along_path(s47.circle_at_distance(3.7), t)
    assert np.isinf(far).any() and np.isfinite(far).any()
    np.testing.assert_allclose(np.hypot(*s47.circle_at_distance(3.0).center), 3.0)
    arm, path = s47.example_4_4_3_workspace_path()
    assert np.hypot(*path(0.5)[0]) == pytest.approx(2.0, abs=1e-12)
    assert np.hypot(*path(0.0)[0]) < 2.0


# --- dashboards --------------------------------------------------------------------------

def timed(update, **params):
    start = time.perf_counter()
    text = update(**params)
    return text, (time.perf_counter() - start) * 1e3


def test_cartesian_dashboard():
    update, fig, controls = s47.cartesian_dashboard()
    assert set(controls) == {"law", "omega_n", "radius", "offset", "payload"}
    ax_xy = fig.axes[0]
    for params in ({}, {"law": "joint"}, {"law": "approximate", "payload": 1.0},
                   {"law": "pd_gravity", "radius": 0.8}, {"law": "pd_identity"},
                   {"omega_n": 30.0, "offset": 0.0}):
        text, ms = timed(update, **params)
        print(f"cartesian dashboard {params}: {ms:.1f} ms")
        desired = next(l for l in ax_xy.get_lines() if l.get_label() == "desired")
        x, y = desired.get_data()
        r = params.get("radius", 0.5)
        np.testing.assert_allclose(np.hypot(x - 2.0, y - 1.0), r, atol=1e-12)
        assert "max |p_d - p|" in text
    text = update()
    error = float(re.search(r"t >= 2 s = ([-+.e0-9]+) m", text).group(1))
    assert "(4.7.10)" in text and error < 1e-6
    err_line = fig.axes[1].get_lines()[0]
    assert err_line.get_ydata()[0] == pytest.approx(0.2, abs=1e-9)


def test_singularity_dashboard():
    update, fig, controls = s47.singularity_dashboard()
    for params in ({}, {"distance": 3.5}, {"distance": 3.7}, {"distance": 3.7, "inverse": "damped"},
                   {"distance": 3.7, "inverse": "transpose"}, {"distance": 3.8, "damping": 0.5,
                                                               "inverse": "damped"}):
        text, ms = timed(update, **params)
        print(f"singularity dashboard {params}: {ms:.1f} ms")
    assert "⚠" not in update()
    text = update(distance=3.7)
    assert "leaves the workspace" in text and "diverged" in text
    text = update(distance=3.7, inverse="damped")
    assert "diverged" not in text and "nearly singular" in text
    cond_path = fig.axes[1].get_lines()[1]
    assert cond_path.get_ydata().max() == s47.COND_CLIP      # out of reach: clipped, not inf


def test_orientation_dashboard():
    update, fig, controls = s47.orientation_dashboard()
    for params in ({}, {"phi0_deg": 180.0}, {"phi0_deg": 180.0, "error": "angle"},
                   {"phi0_deg": 0.0}, {"omega_n": 20.0, "phi0_deg": 90.0}):
        text, ms = timed(update, **params)
        print(f"orientation dashboard {params}: {ms:.1f} ms")
    assert "still 180 deg off" in update(phi0_deg=180.0, error="sin")
    assert "from t = " in update(phi0_deg=180.0, error="angle")
    assert "already within 5 deg" in update(phi0_deg=0.0)
    phi_line = fig.axes[1].get_lines()[0]
    assert phi_line.get_ydata()[0] == pytest.approx(0.0, abs=1e-9)
    update(phi0_deg=90.0)
    assert phi_line.get_ydata()[0] == pytest.approx(90.0, abs=1e-9)


# --- exercise checks -----------------------------------------------------------------------

def right_cartesian_dynamics(M, N, J, Jdot_qdot):
    Ji = np.linalg.inv(J)
    return Ji.T @ M @ Ji, Ji.T @ (N - M @ Ji @ Jdot_qdot)


def test_check_4_7_1(capsys):
    assert not ctlib.exercises.check_4_7_1(None)
    assert "not done yet" in capsys.readouterr().out
    assert ctlib.exercises.check_4_7_1(right_cartesian_dynamics)

    def forgot_jdot(M, N, J, Jdot_qdot):
        Ji = np.linalg.inv(J)
        return Ji.T @ M @ Ji, Ji.T @ N

    assert not s47.check_4_7_1(forgot_jdot)
    out = capsys.readouterr().out
    assert "N_y is wrong" in out and "✓ M_y = J^-T M J^-1" in out

    def raises(M, N, J, Jdot_qdot):
        raise RuntimeError("oops")

    assert not s47.check_4_7_1(raises)
    assert "RuntimeError: oops" in capsys.readouterr().out


def right_error_acceleration(J, Jdot_qdot, M, N, C_hat, N_hat, ydd_d, u, tau_d):
    Delta = np.eye(2) - J @ np.linalg.solve(M, C_hat)
    return u + Delta @ (ydd_d - Jdot_qdot - u) + J @ np.linalg.solve(M, N - N_hat + tau_d)


def test_check_4_7_2(capsys):
    assert not s47.check_4_7_2(None)
    assert ctlib.exercises.check_4_7_2(right_error_acceleration)

    def exact_only(J, Jdot_qdot, M, N, C_hat, N_hat, ydd_d, u, tau_d):
        return u + J @ np.linalg.solve(M, tau_d)

    capsys.readouterr()
    assert not s47.check_4_7_2(exact_only)
    out = capsys.readouterr().out
    assert "✓ with C_hat = M J^-1" in out and "✗ with an approximate model" in out


def test_check_4_7_3(capsys):
    good = {"kp": 2500.0, "kv": 200.0, "touch_times": [0.5, 1.5, 2.5, 3.5]}
    assert ctlib.exercises.check_4_7_3(good)
    capsys.readouterr()
    assert not s47.check_4_7_3({"kp": 100.0, "kv": 20.0, "touch_times": [1.0, 2.0, 3.0, 4.0]})
    out = capsys.readouterr().out
    assert "touch times" in out and "raise the gains" in out
    assert not s47.check_4_7_3({"kp": 3e4, "kv": 5.0, "touch_times": [0.5, 1.5, 2.5, 3.5]})
    assert "too high" in capsys.readouterr().out          # 8 mm, but 500 N m of chatter
    assert not s47.check_4_7_3({"kp": 1e5, "kv": 1e4, "touch_times": [0.5, 1.5, 2.5, 3.5]})
    assert "the run failed: diverged" in capsys.readouterr().out
    assert not s47.check_4_7_3({"kp": "soft"})
    assert "keys" in capsys.readouterr().out
    assert not s47.check_4_7_3(None)
    assert "not done yet" in capsys.readouterr().out


def test_cartesian_result_from_joint_run_is_consistent():
    res = s47.run_approach2(t_final=0.5)
    assert isinstance(res, cartesian.CartesianResult)
    np.testing.assert_allclose(res.y, s47.arm().fk(res.q))
