# test_paths.py - tests of ctlib.paths (Section 4.2).
"""Paths meet their boundary conditions, are smooth where they should be, and their
derivatives are derivatives; the book's misprints are exposed on local copies."""
import math
import timeit

import numpy as np
import pytest

from ctlib.kinematics import two_link_fk, two_link_jacobian, two_link_jdot_qdot
from ctlib.paths import (circle, constant, cubic, cubic_coefficients, joint_space,
                         lfpb, lfpb_coefficients, minimum_time, quintic,
                         quintic_coefficients, sinusoid)

# Non-uniform via points for two joints.
TIMES = np.array([0.0, 0.7, 1.5, 3.0, 3.4])
Q = np.array([[0.0, 1.0], [1.2, -0.5], [0.4, 0.3], [2.0, 0.0], [1.5, 0.2]])
QD = np.array([[0.0, 0.0], [1.5, -2.0], [-0.7, 1.0], [0.5, 0.0], [0.0, 0.0]])
QDD = np.array([[0.0, 0.0], [-3.0, 4.0], [2.0, -1.0], [0.0, 1.0], [0.0, 0.0]])
EPS = 1e-9


def left_right(path, t):
    """Values just before and just after time t."""
    return path(t - EPS), path(t + EPS)


def assert_derivatives_are_finite_differences(path, t, h=1e-6, atol=1e-6):
    """qd and qdd agree with central differences of q and qd (away from kinks)."""
    q_p, qd_p, _ = path(t + h)
    q_m, qd_m, _ = path(t - h)
    _, qd, qdd = path(t)
    np.testing.assert_allclose(qd, (q_p - q_m) / (2 * h), atol=atol)
    np.testing.assert_allclose(qdd, (qd_p - qd_m) / (2 * h), atol=atol)


def interior_times(times, n=400, margin=1e-3):
    """Sample times inside the intervals, away from the via points."""
    t = np.linspace(times[0], times[-1], n)
    return t[np.min(np.abs(t[:, None] - times[None, :]), axis=1) > margin]


# --- the path protocol -----------------------------------------------------------

ALL_PATHS = {
    "cubic": lambda: cubic(TIMES, Q, QD),
    "quintic": lambda: quintic(TIMES, Q, QD, QDD),
    "lfpb": lambda: lfpb(TIMES, Q, QD, t_blend=0.15),
    "minimum_time": lambda: minimum_time([0.0, 1.0], [2.0, -1.0], [4.0, 3.0]),
    "sinusoid": lambda: sinusoid([0.1, 0.1], 2.0, [0, math.pi / 2]),
    "constant": lambda: constant([0.3, -0.2]),
    "circle": lambda: circle((2.0, 1.0), 0.5),
    "joint_space": lambda: joint_space(circle((2.0, 1.0), 0.5), 2.0, 2.0),
}


@pytest.mark.parametrize("name", ALL_PATHS)
def test_shapes_and_attributes(name):
    path = ALL_PATHS[name]()
    assert path.n == 2 and path.t_final > 0
    for q in path(0.3):
        assert q.shape == (2,)
    for q in path(np.linspace(0.0, 1.0, 12).reshape(3, 4)):
        assert q.shape == (3, 4, 2)
    for q in path(np.array([0.3])):
        assert q.shape == (1, 2)


def test_scalar_via_positions_mean_one_joint():
    path = cubic([0.0, 1.0], [0.0, 2.0], [0.0, 0.0])
    assert path.n == 1
    assert path(0.5)[0].shape == (1,)
    assert path(np.zeros(7))[0].shape == (7, 1)


@pytest.mark.parametrize("name", ["cubic", "lfpb", "sinusoid"])
def test_evaluation_is_vectorised(name):
    """20 001 samples in a few milliseconds at most (a Python loop would take ~100 ms)."""
    path = ALL_PATHS[name]()
    t = np.linspace(0.0, 3.4, 20001)
    best = min(timeit.repeat(lambda: path(t), number=1, repeat=5))
    assert best < 0.01


@pytest.mark.parametrize("name", ["cubic", "quintic", "lfpb"])
def test_paths_hold_the_end_state_outside_their_interval(name):
    path = ALL_PATHS[name]()                          # these start and end at rest
    for t, k in ((-1.0, 0), (TIMES[-1] + 2.0, -1)):
        q, qd, qdd = path(np.array([t, t - 0.5]))
        np.testing.assert_allclose(q, np.stack([Q[k], Q[k]]), atol=1e-14)
        np.testing.assert_allclose(qd, 0.0, atol=1e-14)
        np.testing.assert_allclose(qdd, 0.0, atol=0.0)


def test_nonzero_end_velocity_coasts_after_the_end():
    path = cubic([0.0, 1.0], [0.0, 1.0], [0.0, 2.0])
    q, qd, qdd = path(np.array([1.5, 3.0]))
    np.testing.assert_allclose(q[:, 0], [1.0 + 2.0 * 0.5, 1.0 + 2.0 * 2.0])
    np.testing.assert_allclose(qd[:, 0], 2.0)
    np.testing.assert_allclose(qdd[:, 0], 0.0)


def test_bad_via_points_raise():
    with pytest.raises(ValueError, match="increase strictly"):
        cubic([0.0, 1.0, 1.0], [0, 1, 2], [0, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        cubic([0.0, 1.0, 2.0], [0, 1], [0, 0])
    with pytest.raises(ValueError, match="at least 2"):
        cubic([0.0], [0.0], [0.0])


# --- cubic (4.2.3)-(4.2.7) ---------------------------------------------------------

def test_cubic_meets_positions_and_velocities_at_every_via_point():
    path = cubic(TIMES, Q, QD)
    q, qd, _ = path(TIMES)
    np.testing.assert_allclose(q, Q, atol=1e-12)
    np.testing.assert_allclose(qd, QD, atol=1e-12)
    for tk in TIMES[1:-1]:                                # continuity from both sides
        (q_l, qd_l, _), (q_r, qd_r, _) = left_right(path, tk)
        np.testing.assert_allclose(q_l, q_r, atol=1e-7)
        np.testing.assert_allclose(qd_l, qd_r, atol=1e-7)


def test_cubic_derivatives_and_linear_acceleration():
    path = cubic(TIMES, Q, QD)
    assert_derivatives_are_finite_differences(path, interior_times(TIMES))
    t = np.linspace(0.8, 1.4, 7)                          # inside one interval: qdd is linear
    qdd = path(t)[2]
    np.testing.assert_allclose(np.diff(qdd, 2, axis=0), 0.0, atol=1e-12)


def test_cubic_coefficients_solve_4_2_6():
    sp = pytest.importorskip("sympy")
    T, q0, q1, v0, v1 = sp.symbols("T q0 q1 v0 v1", positive=True)
    M = sp.Matrix([[1, 0, 0, 0], [0, 1, 0, 0], [1, T, T**2, T**3], [0, 1, 2 * T, 3 * T**2]])
    solved = M.LUsolve(sp.Matrix([q0, v0, q1, v1]))
    values = dict(zip((T, q0, q1, v0, v1), np.random.default_rng(1).uniform(0.5, 2.0, 5)))
    ours = cubic_coefficients(*(values[s] for s in (T, q0, q1, v0, v1)))
    np.testing.assert_allclose([float(x.subs(values)) for x in solved], ours, rtol=1e-12)


def test_the_coefficients_refuse_symbols():
    sp = pytest.importorskip("sympy")
    T = sp.Symbol("T")
    with pytest.raises(TypeError, match="cubic_coefficients takes numbers.*Problems 4.2-2 and 4.2-4"):
        cubic_coefficients(T, 0.0, 1.0, 0.0, 0.0)
    with pytest.raises(TypeError, match="quintic_coefficients takes numbers"):
        quintic_coefficients(2.0, 0.0, sp.Symbol("q1"), 0.0, 0.0, 0.0, 0.0)


def printed_cubic_d(T, q0, q1, v0, v1):
    """d of (4.2.7) as printed: '- T[...]'."""
    return (2 * (q0 - q1) - T * (v0 + v1)) / T**3


def test_printed_cubic_d_misses_the_end_point():
    T, q0, q1 = 2.0, 0.0, 1.0
    end = lambda v0, v1, d: q0 + v0 * T + c * T**2 + d * T**3      # noqa: E731
    # Rest to rest: qd0 + qd1 = 0, so the printed sign does not matter ...
    a, b, c, d = cubic_coefficients(T, q0, q1, 0.0, 0.0)
    assert printed_cubic_d(T, q0, q1, 0.0, 0.0) == d
    # ... but with via velocities the printed d misses q(T) = q1 by 2 (v0 + v1) T.
    v0, v1 = 0.5, 1.0
    a, b, c, d = cubic_coefficients(T, q0, q1, v0, v1)
    assert end(v0, v1, d) == pytest.approx(q1, abs=1e-14)
    assert end(v0, v1, printed_cubic_d(T, q0, q1, v0, v1)) == pytest.approx(q1 - 2 * (v0 + v1) * T)


# --- quintic (Problem 4.2-4) -------------------------------------------------------

def test_quintic_matches_positions_velocities_accelerations():
    path = quintic(TIMES, Q, QD, QDD)
    for values, table in zip(path(TIMES), (Q, QD, QDD)):
        np.testing.assert_allclose(values, table, atol=1e-10)
    for tk in TIMES[1:-1]:
        left, right = left_right(path, tk)
        for l_, r_ in zip(left, right):                   # q, qd and qdd continuous
            np.testing.assert_allclose(l_, r_, atol=1e-6)
    assert_derivatives_are_finite_differences(path, interior_times(TIMES), atol=1e-5)


def test_quintic_coefficients_solve_the_six_conditions():
    sp = pytest.importorskip("sympy")
    T, tau, q0, q1, v0, v1, a0, a1 = sp.symbols("T tau q0 q1 v0 v1 a0 a1")
    c = sp.symbols("c0:6")
    p = sum(cj * tau**j for j, cj in enumerate(c))
    conditions = [p.subs(tau, 0) - q0, p.diff(tau).subs(tau, 0) - v0, p.diff(tau, 2).subs(tau, 0) - a0,
                  p.subs(tau, T) - q1, p.diff(tau).subs(tau, T) - v1, p.diff(tau, 2).subs(tau, T) - a1]
    solved = sp.solve(conditions, c)
    values = dict(zip((T, q0, q1, v0, v1, a0, a1), np.random.default_rng(2).uniform(0.5, 2.0, 7)))
    ours = quintic_coefficients(*(values[s] for s in (T, q0, q1, v0, v1, a0, a1)))
    np.testing.assert_allclose([float(solved[cj].subs(values)) for cj in c], ours, rtol=1e-10)


# --- LFPB (4.2.8)-(4.2.9) --------------------------------------------------------------

def test_lfpb_single_rest_to_rest_segment_is_figure_4_2_4():
    q0, q1, T, tb = 1.0, 4.0, 2.0, 0.5
    path = lfpb([0.0, T], [q0, q1], t_blend=tb)
    v = (q1 - q0) / (T - tb)                      # area under the trapezoid of Figure 4.2.4(b)
    alpha = v / tb
    t = np.linspace(0.0, T, 801)
    expected_q = np.where(t < tb, q0 + alpha * t**2 / 2,
                          np.where(t < T - tb, q0 + alpha * tb**2 / 2 + v * (t - tb),
                                   q1 - alpha * (T - t) ** 2 / 2))
    expected_qdd = np.where(t < tb, alpha, np.where(t < T - tb, 0.0, -alpha))
    q, qd, qdd = path(t)
    np.testing.assert_allclose(q[:, 0], expected_q, atol=1e-12)
    np.testing.assert_allclose(qdd[:, 0], expected_qdd, atol=1e-12)
    assert np.max(qd) == pytest.approx(v)


def test_lfpb_meets_via_points_and_is_continuous_at_blends():
    tb = np.array([0.2, 0.3, 0.5, 0.1])[:, None] * np.array([1.0, 0.8])   # per interval and joint
    path = lfpb(TIMES, Q, QD, t_blend=tb)
    q, qd, _ = path(TIMES)
    np.testing.assert_allclose(q, Q, atol=1e-12)
    np.testing.assert_allclose(qd, QD, atol=1e-12)
    for j in range(2):
        blends = np.concatenate([TIMES[:-1] + tb[:, j], TIMES[1:] - tb[:, j], TIMES[1:-1]])
        for t in blends:
            (q_l, qd_l, _), (q_r, qd_r, _) = left_right(path, t)
            assert q_l[j] == pytest.approx(q_r[j], abs=1e-7)
            assert qd_l[j] == pytest.approx(qd_r[j], abs=1e-7)
    t = interior_times(np.sort(np.concatenate([TIMES, TIMES[:-1] + tb.ravel()[::2], TIMES[1:] - tb.ravel()[::2],
                                               TIMES[:-1] + tb[:, 1], TIMES[1:] - tb[:, 1]])))
    assert_derivatives_are_finite_differences(path, t)


def test_lfpb_with_given_velocity_cruises_at_it():
    v = np.array([2.2, -1.8, 1.8, -2.0])                      # one velocity per interval (joint 0)
    path = lfpb(TIMES, Q[:, 0], QD[:, 0], velocity=v)
    tb = path.coefficients.t_blend[:, 0]
    assert np.all((tb > 0) & (2 * tb <= np.diff(TIMES)))
    mid = TIMES[:-1] + np.diff(TIMES) / 2
    np.testing.assert_allclose(path(mid)[1][:, 0], v, atol=1e-12)
    np.testing.assert_allclose(path(TIMES)[0][:, 0], Q[:, 0], atol=1e-12)


def test_lfpb_coefficients_for_general_start_time_satisfy_all_conditions():
    sp = pytest.importorskip("sympy")
    tk, T, tb, t = sp.symbols("t_k T t_b t", positive=True)
    q0, q1, v0, v1 = sp.symbols("q_k q_k1 qd_k qd_k1")
    co = lfpb_coefficients(tk, tk + T, q0, q1, v0, v1, t_blend=tb, check=False)
    first = co.a + co.b * (t - tk) + co.c * (t - tk) ** 2
    line = co.d + co.v * t
    last = co.e + co.f * (t - tk - T) + co.g * (t - tk - T) ** 2
    conditions = [first.subs(t, tk) - q0, first.diff(t).subs(t, tk) - v0,
                  last.subs(t, tk + T) - q1, last.diff(t).subs(t, tk + T) - v1,
                  (first - line).subs(t, tk + tb), (first - line).diff(t).subs(t, tk + tb),
                  (last - line).subs(t, tk + T - tb), (last - line).diff(t).subs(t, tk + T - tb)]
    assert all(sp.simplify(c) == 0 for c in conditions)
    # The velocity form of the same interval gives the same coefficients.
    co_v = lfpb_coefficients(tk, tk + T, q0, q1, v0, v1, velocity=co.v, check=False)
    assert sp.simplify(co_v.t_blend - tb) == 0 and sp.simplify(co_v.d - co.d) == 0


def test_printed_lfpb_d_and_g_hold_only_when_2_v_tk_equals_tb_times_velocity_jump():
    sp = pytest.importorskip("sympy")
    tk, T, tb = sp.symbols("t_k T t_b", positive=True)
    q0, q1, v0, v1 = sp.symbols("q_k q_k1 qd_k qd_k1")
    co = lfpb_coefficients(tk, tk + T, q0, q1, v0, v1, t_blend=tb, check=False)
    v, tk1 = co.v, tk + T
    d_printed = (q0 + q1 - v * tk1) / 2
    g_printed = (v * tk1 + q0 - q1 + 2 * tb * (v1 - v)) / (2 * tb**2)
    gap = (2 * v * tk - tb * (v0 - v1)) / 4                 # documented in lfpb_coefficients
    assert sp.simplify(d_printed - co.d - gap) == 0
    assert sp.simplify(g_printed - co.g - gap / tb**2) == 0
    # Zero gap, for instance t_k = 0 with equal end velocities (rest to rest from t = 0):
    assert sp.simplify(gap.subs({tk: 0, v1: v0})) == 0
    # A numeric case: the printed d is off for an interval that starts at t_k = 1.
    num = lfpb_coefficients(1.0, 3.0, 0.0, 4.0, t_blend=0.5)
    assert (0.0 + 4.0 - num.v * 3.0) / 2 != pytest.approx(num.d)


@pytest.mark.parametrize("kwargs, message", [
    (dict(t_blend=0.4), r"interval 0 \(t = 0 to 0\.7\), joint 0: blend time too long: 2 t_b = 0\.8 "
                        r"exceeds the interval length T = 0\.7"),
    (dict(t_blend=[0.1, 0.1, 0.0, 0.1]), r"interval 2 \(t = 1\.5 to 3\), joint 0: blend time t_b = 0 must be positive"),
    (dict(t_blend=-0.1), r"interval 0 .*must be positive"),
    (dict(velocity=100.0), r"interval 0 .*velocity v = 100 cannot be reached"),
    (dict(velocity=[[1.0, 2.0]]), r"interval 0 \(t = 0 to 0\.7\), joint 0: velocity v = 1 cannot be reached"),
    (dict(), r"exactly one of t_blend or velocity"),
    (dict(t_blend=0.1, velocity=2.0), r"exactly one of t_blend or velocity"),
])
def test_lfpb_infeasible_requests_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        lfpb(TIMES, Q, QD, **kwargs)


def test_lfpb_unreachable_velocity_names_the_reachable_range():
    # Rest to rest by 10 in 2 s: v between 5 (t_b -> 0) and 10 (t_b = T/2).
    with pytest.raises(ValueError, match=r"between 5 \(excluded\) and 10 \(included\)"):
        lfpb([0.0, 2.0], [0.0, 10.0], velocity=12.0)
    with pytest.raises(ValueError, match=r"between 5 \(excluded\)"):
        lfpb([0.0, 2.0], [0.0, 10.0], velocity=5.0)
    assert lfpb([0.0, 2.0], [0.0, 10.0], velocity=10.0).coefficients.t_blend[0, 0] == pytest.approx(1.0)


# --- minimum time (4.2.10)-(4.2.11), Problem 4.2-1 ------------------------------------

def test_minimum_time_example():
    tr = minimum_time(0.0, 10.0, 10.0)
    assert tr.t_switch == pytest.approx(1.0) and tr.t_final == pytest.approx(2.0)
    q, qd, qdd = tr(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(q[:, 0], [0.0, 5.0, 10.0])
    np.testing.assert_allclose(qd[:, 0], [0.0, 10.0, 0.0])


@pytest.mark.parametrize("q0, qf, a, t0", [(0.0, 10.0, 10.0, 0.0), (2.0, -3.0, 4.0, 1.5), (1.0, 1.5, 0.2, -2.0)])
def test_rest_to_rest_switches_at_half_time(q0, qf, a, t0):
    tr = minimum_time(q0, qf, a, t0=t0)
    assert tr.t_switch == pytest.approx((t0 + tr.t_final) / 2)              # (4.2.10)
    assert tr.t_switch == pytest.approx(t0 + math.sqrt(abs(qf - q0) / a))  # (4.2.11), either direction
    q, qd, _ = tr(np.array([t0, tr.t_final]))
    np.testing.assert_allclose(q[:, 0], [q0, qf], atol=1e-12)
    np.testing.assert_allclose(qd[:, 0], 0.0, atol=1e-12)


def lp_minimum_time(q0, qf, a, v0, vf, steps=200):
    """Independent check: shortest horizon for which piecewise-constant |u| <= a reaches (qf, vf)."""
    from scipy.optimize import linprog

    def feasible(T):
        h = T / steps
        t_mid = (np.arange(steps) + 0.5) * h
        A_eq = np.vstack([np.full(steps, h), h * (T - t_mid)])
        b_eq = [vf - v0, qf - q0 - v0 * T]
        res = linprog(np.zeros(steps), A_eq=A_eq, b_eq=b_eq, bounds=(-a, a), method="highs")
        return res.status == 0

    lo, hi = 0.0, 1.0
    while not feasible(hi):
        hi *= 2
    while hi - lo > 1e-6 * hi:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("q0, qf, a, v0, vf", [
    (0.0, 10.0, 10.0, 2.0, -3.0),
    (0.0, 1.0, 2.0, 4.0, 0.0),        # too fast: must brake first (negative first phase)
    (1.0, -2.0, 3.0, 1.0, 1.5),
    (0.0, -1.0, 5.0, -2.0, -2.0),
])
def test_nonzero_end_velocities(q0, qf, a, v0, vf):
    tr = minimum_time(q0, qf, a, v0=v0, vf=vf, t0=0.5)
    q, qd, qdd = tr(np.array([0.5, tr.t_final]))
    np.testing.assert_allclose(q[:, 0], [q0, qf], atol=1e-10)
    np.testing.assert_allclose(qd[:, 0], [v0, vf], atol=1e-10)
    t = np.linspace(0.5, tr.t_final, 2001)
    q, qd, qdd = tr(t)
    assert np.max(np.abs(qdd)) <= a * (1 + 1e-15)
    smooth = (np.abs(t - tr.t_switch) > 1e-3) & (t > 0.5 + 1e-3) & (t < tr.t_final - 1e-3)
    assert_derivatives_are_finite_differences(tr, t[smooth], atol=1e-5)
    (q_l, qd_l, _), (q_r, qd_r, _) = left_right(tr, tr.t_switch)
    np.testing.assert_allclose([q_l, qd_l], [q_r, qd_r], atol=1e-7)
    duration = tr.t_final - 0.5
    lp = lp_minimum_time(q0, qf, a, v0, vf)
    assert duration <= lp + 1e-9 and lp - duration < 2e-3


def test_minimum_time_for_several_joints():
    tr = minimum_time([0.0, 0.0], [10.0, -2.5], 10.0)
    np.testing.assert_allclose(tr.t_switch, [1.0, 0.5])
    np.testing.assert_allclose(tr.t_arrive, [2.0, 1.0])
    assert tr.t_final == pytest.approx(2.0)
    q, qd, qdd = tr(1.5)                          # joint 1 has arrived and rests
    np.testing.assert_allclose([q[1], qd[1], qdd[1]], [-2.5, 0.0, 0.0])
    # A joint that arrives early with a nonzero final velocity coasts on at that velocity.
    tr = minimum_time([0.0, 0.0], [10.0, 1.0], 10.0, vf=[0.0, 2.0])
    t_arrive = tr.t_arrive[1]
    assert t_arrive < tr.t_final
    q, qd, qdd = tr(np.array([t_arrive, (t_arrive + tr.t_final) / 2, tr.t_final + 1.0]))
    dt = np.array([0.0, (tr.t_final - t_arrive) / 2, tr.t_final + 1.0 - t_arrive])
    np.testing.assert_allclose(q[:, 1], 1.0 + 2.0 * dt, atol=1e-12)
    np.testing.assert_allclose(qd[:, 1], 2.0, atol=1e-12)
    np.testing.assert_allclose(qdd[1:, 1], 0.0)


@pytest.mark.parametrize("a_max", [0.0, -1.0])
def test_minimum_time_needs_a_positive_acceleration_limit(a_max):
    with pytest.raises(ValueError, match="a_max must be positive"):
        minimum_time(0.0, 1.0, a_max)


def test_minimum_time_rejects_non_finite_input():
    with pytest.raises(ValueError, match="qf must be finite"):
        minimum_time(0.0, math.inf, 1.0)


# --- periodic and Cartesian paths ----------------------------------------------------

def test_sinusoid_is_the_example_4_4_1_reference():
    path = sinusoid([0.1, 0.1], 2.0, [0, math.pi / 2])
    t = np.linspace(0.0, 5.0, 501)
    q, qd, qdd = path(t)
    w = math.pi
    np.testing.assert_allclose(q, np.stack([0.1 * np.sin(w * t), 0.1 * np.cos(w * t)], -1), atol=1e-15)
    np.testing.assert_allclose(qd, np.stack([0.1 * w * np.cos(w * t), -0.1 * w * np.sin(w * t)], -1), atol=1e-14)
    np.testing.assert_allclose(qdd, -w**2 * q, atol=1e-14)
    assert path.t_final == math.inf
    with pytest.raises(ValueError, match="period must be positive"):
        sinusoid(1.0, 0.0)


def test_constant_path():
    q, qd, qdd = constant([0.3, -0.2])(np.linspace(0, 1, 5))
    np.testing.assert_allclose(q, np.tile([0.3, -0.2], (5, 1)))
    assert not qd.any() and not qdd.any()


def test_circle_is_example_4_2_1():
    t = np.linspace(0.0, 2 * math.pi, 201)
    p, pd, pdd = circle((2.0, 1.0), 0.5)(t)
    np.testing.assert_allclose(p, np.stack([2 + 0.5 * np.cos(t), 1 + 0.5 * np.sin(t)], -1), atol=1e-15)
    np.testing.assert_allclose(pd, np.stack([-0.5 * np.sin(t), 0.5 * np.cos(t)], -1), atol=1e-15)
    np.testing.assert_allclose(pdd, np.stack([-0.5 * np.cos(t), -0.5 * np.sin(t)], -1), atol=1e-15)
    with pytest.raises(ValueError, match="radius must be positive"):
        circle((0.0, 0.0), 0.0)


@pytest.mark.parametrize("elbow", ["down", "up"])
def test_joint_space_circle_traced_back_through_fk(elbow):
    cart = circle((2.0, 1.0), 0.5)
    path = joint_space(cart, 2.0, 2.0, elbow)
    t = np.linspace(0.0, 2 * math.pi, 2001)
    p, pd, pdd = cart(t)
    q, qd, qdd = path(t)
    assert np.all(q[:, 1] > 0) if elbow == "down" else np.all(q[:, 1] < 0)
    np.testing.assert_allclose(np.stack(two_link_fk(q[:, 0], q[:, 1], 2.0, 2.0), -1), p, atol=1e-12)
    J = two_link_jacobian(q[:, 0], q[:, 1], 2.0, 2.0)
    np.testing.assert_allclose(np.einsum("tij,tj->ti", J, qd), pd, atol=1e-10)
    np.testing.assert_allclose(np.einsum("tij,tj->ti", J, qdd) + two_link_jdot_qdot(q, qd, 2.0, 2.0),
                               pdd, atol=1e-10)
    assert_derivatives_are_finite_differences(path, t[::50])


def test_joint_space_outside_the_workspace_names_point_and_time():
    path = joint_space(circle((3.8, 0.0), 0.5), 2.0, 2.0)   # reaches r = 4.3 at t = 0
    with pytest.raises(ValueError, match=r"annulus .* \(at t = 0\)"):
        path(np.linspace(0.0, 1.0, 11))
    path = joint_space(circle((0.0, 0.0), 4.5, phase=0.0), 2.0, 2.0)
    with pytest.raises(ValueError, match=r"\(4\.5, 0\) is out of reach.*at t = 0"):
        path(0.0)


def test_joint_space_at_a_singular_configuration_raises():
    path = joint_space(circle((3.5, 0.0), 0.5), 2.0, 2.0)    # touches r = 4 (arm stretched) at t = 0
    with pytest.raises(ValueError, match=r"singular Jacobian at t = 0"):
        path(np.linspace(-1.0, 1.0, 21))
    path(np.linspace(0.5, 1.0, 5))                            # away from it, fine
