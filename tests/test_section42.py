# test_section42.py - tests of ctlib.section42 (notebook 4.2: path generation).
"""The notebook's helpers against independent facts, its dashboards through update(), and
the Problem 4.2-x check functions with right and wrong answers."""
import math
import time

import numpy as np
import pytest
import sympy as sp

import ctlib
from ctlib import section42 as s42
from ctlib.kinematics import two_link_fk


def timed(update, **params):
    """Call a dashboard update, print its duration and return its text."""
    start = time.perf_counter()
    text = update(**params)
    print(f"{update.__qualname__}({params}): {1e3 * (time.perf_counter() - start):.2f} ms")
    return text


# --- Example 4.2-1 ---------------------------------------------------------------------

def test_printed_ik_misses_the_circle_and_is_off_by_a2_over_a1():
    t = np.linspace(0.0, 2 * np.pi, 361)
    x, y = 2 + 0.5 * np.cos(t), 1 + 0.5 * np.sin(t)
    th1, th2 = s42.printed_two_link_ik(x, y, 2.0, 2.0)
    xf, yf = two_link_fk(th1, th2, 2.0, 2.0)
    assert np.hypot(xf - x, yf - y).min() > 1.0
    # cos(theta2) of the printed formula exceeds the true one by a2/a1 (here 1 / 2).
    a1, a2 = 2.0, 1.0
    _, th2p = s42.printed_two_link_ik(1.5, 1.0, a1, a2)
    _, th2t = ctlib.kinematics.two_link_ik(1.5, 1.0, a1, a2)
    assert math.cos(th2p) == pytest.approx(math.cos(th2t) + a2 / a1)


def test_printed_ik_gives_nan_where_its_cosine_leaves_the_unit_interval():
    th1, th2 = s42.printed_two_link_ik(3.9, 0.0, 2.0, 2.0)        # printed C = 3.9^2 / 8 > 1
    assert math.isnan(th2)


@pytest.mark.parametrize("center, radius, a1, a2, expected", [
    ((2.0, 1.0), 0.5, 2.0, 2.0, None),
    ((3.8, 0.0), 0.5, 2.0, 2.0, "beyond the reach a1 + a2 = 4 m"),
    ((0.5, 0.0), 0.2, 2.0, 1.0, "inside the unreachable disc r < |a1 - a2| = 1 m"),
    ((1.1, 0.0), 0.2, 2.0, 1.0, "passes r = 0.9 m from the base, inside the unreachable disc"),
    ((3.5, 0.0), 0.5, 2.0, 2.0, "touches the edge"),
    ((0.0, 0.0), 0.3, 2.0, 2.0, None),                         # around the base, a1 = a2
    ((0.3, 0.0), 0.3, 2.0, 2.0, "touches the edge"),           # through the base: folded arm
])
def test_circle_workspace_message(center, radius, a1, a2, expected):
    message = s42.circle_workspace_message(center, radius, a1, a2)
    if expected is None:
        assert message is None
        path = ctlib.paths.joint_space(ctlib.paths.circle(center, radius), a1, a2)
        path(np.linspace(0.0, 2 * np.pi, 401))                  # evaluates without error
    else:
        assert expected in message


def test_workspace_message_agrees_with_the_joint_space_path():
    rng = np.random.default_rng(1)
    for _ in range(40):
        center, radius = rng.uniform(-4, 4, 2), rng.uniform(0.1, 2.0)
        path = ctlib.paths.joint_space(ctlib.paths.circle(center, radius), 2.0, 1.5)
        try:
            path(np.linspace(0.0, 2 * np.pi, 2001))
            fails = False
        except ValueError:
            fails = True
        assert (s42.circle_workspace_message(center, radius, 2.0, 1.5) is not None) == fails


# --- cubic, quintic, LFPB ---------------------------------------------------------------

def test_cubic_system_solution_is_ctlib_and_printed_d_misses_the_end():
    A, _, rhs, (T, qk, qk1, vk, vk1) = s42.cubic_system()
    sol = A.LUsolve(rhs)
    ours = ctlib.paths.cubic_coefficients(T, qk, qk1, vk, vk1)
    assert all(sp.simplify(a - b) == 0 for a, b in zip(sol, ours))
    end = sol[0] + sol[1] * T + sol[2] * T**2 + s42.printed_cubic_d(T, qk, qk1, vk, vk1) * T**3
    assert sp.simplify(end - qk1 + 2 * T * (vk + vk1)) == 0


def test_quintic_via_accelerations_of_a_global_cubic():
    # Via points taken from q = t^3: the cubic reproduces it, so the one-sided accelerations
    # at each interior via point both equal 6 t_k; the ends are set to zero.
    times = np.array([0.0, 0.5, 1.5, 2.0, 3.0])
    qdd = s42.quintic_via_accelerations(times, times**3, 3 * times**2)
    np.testing.assert_allclose(qdd, np.r_[0.0, 6 * times[1:-1], 0.0], atol=1e-12)
    assert qdd.shape == times.shape


def test_quintic_via_accelerations_are_means_of_the_cubic_one_sided_values():
    times, q, qd = np.array([0.0, 1.0, 2.5, 3.0]), np.array([0.0, 2.0, -1.0, 0.5]), np.array([0.0, 1.0, 3.0, 0.0])
    cub = ctlib.paths.cubic(times, q, qd)
    before, after = cub(times[1:-1] - 1e-9)[2][:, 0], cub(times[1:-1] + 1e-9)[2][:, 0]
    assert np.all(np.abs(before - after) > 1.0)               # the cubic's q'' jumps here
    qdd = s42.quintic_via_accelerations(times, q, qd)
    np.testing.assert_allclose(qdd[1:-1], (before + after) / 2, atol=1e-6)
    assert qdd[0] == 0.0 and qdd[-1] == 0.0


def test_lfpb_conditions_are_solved_by_ctlib_and_printed_d_g_gap():
    eqs, unknowns, S, _ = s42.lfpb_conditions()
    assert len(eqs) == 8 and len(unknowns) == 8
    sol = sp.solve(eqs, unknowns, dict=True)
    assert len(sol) == 1
    sol = sol[0]
    co = ctlib.paths.lfpb_coefficients(S["t_k"], S["t_k"] + S["T"], S["q_k"], S["q_k1"], S["qd_k"],
                                       S["qd_k1"], t_blend=S["t_b"], check=False)
    for u in unknowns:
        assert sp.simplify(sol[u] - getattr(co, str(u))) == 0
    v = sol[unknowns[-1]]
    d_pr, g_pr = s42.printed_lfpb_d_g(S["t_k"] + S["T"], S["q_k"], S["q_k1"], S["qd_k1"], v, S["t_b"])
    gap = (2 * v * S["t_k"] - S["t_b"] * (S["qd_k"] - S["qd_k1"])) / 4
    assert sp.simplify(d_pr - sol[unknowns[3]] - gap) == 0
    assert sp.simplify(g_pr - sol[unknowns[6]] - gap / S["t_b"] ** 2) == 0


def test_printed_lfpb_d_g_hold_for_rest_to_rest_from_zero():
    co = ctlib.paths.lfpb_coefficients(0.0, 2.0, 1.0, 4.0, t_blend=0.5)
    d, g = s42.printed_lfpb_d_g(2.0, 1.0, 4.0, 0.0, co.v, 0.5)
    assert d == pytest.approx(co.d) and g == pytest.approx(co.g)


# --- torque-limited acceleration ----------------------------------------------------------

def closed_form_M(theta2, m1, m2, a1, a2):
    c = np.cos(theta2)
    return ((m1 + m2) * a1**2 + 2 * m2 * a1 * a2 * c + m2 * a2**2, m2 * a2 * (a2 + a1 * c), m2 * a2**2)


@pytest.mark.parametrize("m1, m2, a1, a2", [(1.0, 1.0, 1.0, 1.0), (2.0, 0.5, 0.8, 1.3)])
def test_joint1_acceleration_limit_closed_forms(m1, m2, a1, a2):
    arm = ctlib.arms.two_link_planar(m1=m1, m2=m2, a1=a1, a2=a2, g=0.0)
    th = np.linspace(-np.pi, np.pi, 37)
    M11, M21, M22 = closed_form_M(th, m1, m2, a1, a2)
    tau_m = 7.0
    held = s42.joint1_acceleration_limit(arm, th, tau_m, "held")
    np.testing.assert_allclose(held, tau_m / np.maximum(np.abs(M11), np.abs(M21)), rtol=1e-12)
    free = s42.joint1_acceleration_limit(arm, th, tau_m, "free")
    np.testing.assert_allclose(free, tau_m / (a1**2 * (m1 + m2 * np.sin(th) ** 2)), rtol=1e-12)
    # "best": the maximum of a linear function over the torque box sits at a corner.
    best = s42.joint1_acceleration_limit(arm, th, tau_m, "best")
    corners = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * tau_m
    q = np.stack([np.zeros_like(th), th], -1)
    by_corner = np.max([arm.forward_dynamics(q, np.zeros_like(q), np.broadcast_to(c, q.shape))[:, 0]
                        for c in corners], axis=0)
    np.testing.assert_allclose(best, by_corner, rtol=1e-10)


def test_joint1_acceleration_limit_with_gravity():
    arm = ctlib.arms.two_link_planar()                      # g = 9.8, theta1 = 0: arm horizontal
    th = np.array([0.0, 1.0, 2.5])
    q = np.stack([np.zeros_like(th), th], -1)
    tau_m = 40.0
    held = s42.joint1_acceleration_limit(arm, th, tau_m, "held")
    tau = arm.M(q)[:, :, 0] * held[:, None] + arm.G(q)        # the torques at that acceleration
    assert np.all(np.abs(tau) <= tau_m * (1 + 1e-12))
    assert np.allclose(np.abs(tau).max(axis=1), tau_m)        # one motor is at its limit
    free = s42.joint1_acceleration_limit(arm, th, tau_m, "free")
    expected = arm.forward_dynamics(q, np.zeros_like(q), np.stack([np.full_like(th, tau_m), np.zeros_like(th)], -1))
    np.testing.assert_allclose(free, expected[:, 0], rtol=1e-10)
    # tau_m = 5 cannot hold the stretched horizontal arm (G = (29.4, 9.8) N m): it can only fall,
    # at least at (5 - 29.4) / 5 = -4.88 rad/s^2; with tau_m = 1 the two joints' ranges of q''_1 do not meet.
    assert s42.joint1_acceleration_limit(arm, 0.0, 5.0, "held") == pytest.approx((5.0 - 29.4) / 5.0)
    assert math.isnan(s42.joint1_acceleration_limit(arm, 0.0, 1.0, "held"))
    assert isinstance(s42.joint1_acceleration_limit(arm, 0.0, 50.0, "free"), float)
    with pytest.raises(ValueError, match="joint2 must be"):
        s42.joint1_acceleration_limit(arm, 0.0, 1.0, "rigid")


# --- dashboards ---------------------------------------------------------------------------

def test_circle_tracing_dashboard():
    update, fig = s42.circle_tracing(a1=2.0, a2=2.0)
    text = timed(update)
    assert "FK(IK) misses the point by" in text and "elbow down" in text
    arm_line = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "arm"][0]
    traced = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "traced so far"][0]
    for t in (0.0, 1.3, 4.0):
        text = timed(update, t=t, elbow="up")
        hand = np.array(arm_line.get_data())[:, -1]
        np.testing.assert_allclose(hand, [2 + 0.5 * np.cos(t), 1 + 0.5 * np.sin(t)], atol=1e-12)
        np.testing.assert_allclose(np.array(traced.get_data())[:, -1], hand, atol=1e-12)
        theta2_marker = fig.axes[2].get_lines()[1].get_ydata()[0]
        assert theta2_marker < 0                                  # elbow up: theta2 < 0
    text = timed(update, x_c=3.8, y_c=0.0)
    assert text.startswith("⚠ circle leaves the workspace")
    assert len(arm_line.get_xdata()) == 0
    text = timed(update, t=2.0, x_c=-1.0, y_c=2.0, radius=0.8)      # any reachable circle
    assert "misses the point by" in text and len(arm_line.get_xdata()) == 3


def test_circle_tracing_joint_plot_matches_the_ik():
    update, fig = s42.circle_tracing()
    timed(update, t=1.0)
    t_line, deg = fig.axes[1].get_lines()[0].get_data()
    q = ctlib.paths.joint_space(ctlib.paths.circle((2.0, 1.0), 0.5), 2.0, 2.0)(t_line)[0]
    np.testing.assert_allclose(deg, np.degrees(q[:, 0]), atol=1e-9)


def test_via_point_paths_dashboard():
    update, fig = s42.via_point_paths()
    text = timed(update)
    assert text.startswith("cubic: peak |q''|") and "quintic" in text
    t, q = fig.axes[0].get_lines()[0].get_data()          # cubic position
    np.testing.assert_allclose(np.interp(s42.VIA_TIMES, t, q), s42.VIA_Q, atol=1e-9)
    t, qd = fig.axes[1].get_lines()[0].get_data()
    np.testing.assert_allclose(np.interp(s42.VIA_TIMES, t, qd), [0, 20, 10, 0, 0], atol=1e-9)
    text = timed(update, v1=80.0, v2=-40.0, v3=30.0, show_quintic=False)
    assert "quintic" not in text
    assert len(fig.axes[0].get_lines()[1].get_xdata()) == 0          # quintic hidden
    t, qd = fig.axes[1].get_lines()[0].get_data()
    np.testing.assert_allclose(np.interp(s42.VIA_TIMES, t, qd), [0, 80, -40, 30, 0], atol=1e-9)


def test_lfpb_profile_dashboard():
    update, fig = s42.lfpb_profile(q0=0.0, q1=90.0, T=2.0)
    text = timed(update)
    assert "t_b = 0.5 s, v = 60 deg/s" in text
    t, q = fig.axes[2].get_lines()[0].get_data()
    assert q[0] == pytest.approx(0.0) and q[-1] == pytest.approx(90.0)
    t, qd = fig.axes[1].get_lines()[0].get_data()
    assert qd.max() == pytest.approx(60.0)
    text = timed(update, given="v", v=70.0)
    assert "t_b = 0.714 s" in text                             # (70 * 2 - 90) / 70
    for kwargs, words in ((dict(given="v", v=100.0), "reachable velocities lie between 45"),
                          (dict(given="t_b", t_blend=1.2), "blend time too long"),
                          (dict(given="v", v=45.0), "cannot be reached")):
        text = timed(update, **kwargs)
        assert text.startswith("⚠ infeasible") and words in text
        assert len(fig.axes[0].get_lines()[0].get_xdata()) == 0


def test_minimum_time_profile_dashboard():
    update, fig = s42.minimum_time_profile()
    text = timed(update)
    assert "t_s = 1.000 s, t_f = 2.000 s" in text
    t, qdd = fig.axes[0].get_lines()[0].get_data()
    assert set(np.round(np.unique(qdd), 9)) == {-90.0, 0.0, 90.0}
    text = timed(update, a_max=10.0, q_f=-90.0)
    assert "t_s = 3.000 s, t_f = 6.000 s" in text
    t, q = fig.axes[2].get_lines()[0].get_data()
    assert q[-1] == pytest.approx(-90.0)


# --- exercise checks ------------------------------------------------------------------------

def test_checks_report_the_placeholder_without_raising(capsys):
    for check in (s42.check_4_2_1, s42.check_4_2_2, s42.check_4_2_3, s42.check_4_2_4):
        assert check(None) is False
        assert "not done yet" in capsys.readouterr().out
    assert ctlib.exercises.check_4_2_1 is s42.check_4_2_1          # found through ctlib.exercises


def test_check_4_2_1(capsys):
    def right(q0, qf, v0, vf, a, t0):
        return ctlib.paths.minimum_time(q0, qf, a, v0=v0, vf=vf, t0=t0).t_switch

    assert s42.check_4_2_1(right)
    rest_to_rest_only = lambda q0, qf, v0, vf, a, t0: t0 + math.sqrt(abs(qf - q0) / a)   # noqa: E731
    capsys.readouterr()
    assert not s42.check_4_2_1(rest_to_rest_only)
    out = capsys.readouterr().out
    assert "✓ rest to rest, (4.2.11)" in out and "✗ arriving too fast: the joint must brake first" in out
    no_t0 = lambda q0, qf, v0, vf, a, t0: right(q0, qf, v0, vf, a, t0) - t0            # noqa: E731
    assert not s42.check_4_2_1(no_t0)
    assert "add t0" in capsys.readouterr().out
    assert not s42.check_4_2_1(lambda *args: None)
    assert "returned None" in capsys.readouterr().out


def test_check_4_2_2(capsys):
    right = np.array([[0.0, 0.0, -25.0, 30.0], [5.0, 40.0, -65.0, 30.0]])      # solved by hand from (4.2.6)
    assert s42.check_4_2_2(right)
    printed = right.copy()
    printed[:, 3] = [-50.0, -50.0]                                            # d with the printed sign
    capsys.readouterr()
    assert not s42.check_4_2_2(printed)
    assert "the printed (4.2.7)" in capsys.readouterr().out
    absolute = right.copy()
    absolute[1] = np.polynomial.polynomial.polyadd(                            # interval 2 in powers of t
        np.zeros(4), np.polynomial.Polynomial(right[1])(np.polynomial.Polynomial([-1.0, 1.0])).coef)
    assert not s42.check_4_2_2(absolute)
    assert "powers of t" in capsys.readouterr().out
    assert not s42.check_4_2_2(np.zeros(3))
    assert "2 x 4 array" in capsys.readouterr().out


def test_check_4_2_3(capsys):
    assert s42.check_4_2_3([1.25, 1.25], t_blend=0.2)
    v = [ctlib.paths.lfpb_coefficients(0.0, 1.0, 0.0, 5.0, 0.0, 40.0, t_blend=0.4).v,
         ctlib.paths.lfpb_coefficients(1.0, 2.0, 5.0, 10.0, 40.0, 0.0, t_blend=0.4).v]
    assert s42.check_4_2_3(v, t_blend=0.4)
    capsys.readouterr()
    assert not s42.check_4_2_3([6.25, 6.25], t_blend=0.2)
    assert "rest-to-rest value" in capsys.readouterr().out
    assert not s42.check_4_2_3([1.0, 1.0], t_blend=0.7)
    assert "infeasible" in capsys.readouterr().out


def test_check_4_2_4(capsys):
    assert s42.check_4_2_4(ctlib.paths.quintic_coefficients)
    capsys.readouterr()
    def cubic_padded(T, q0, q1, v0, v1, a0, a1):
        return (*ctlib.paths.cubic_coefficients(T, q0, q1, v0, v1), 0.0, 0.0)

    assert not s42.check_4_2_4(cubic_padded)
    out = capsys.readouterr().out
    assert "✓ q(T) = q1" in out and "✗ q''(0) = a0 fails" in out and "✗ q''(T) = a1 fails" in out
    assert not s42.check_4_2_4(lambda *args: (1.0, 2.0))
    assert "six coefficients" in capsys.readouterr().out
