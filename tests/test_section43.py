# test_section43.py - tests of ctlib.section43 (notebook 4.3: computer simulation).
"""The notebook's numerical experiments against independent facts (closed forms, exact
solutions, published Van der Pol values), its dashboards through update(), and the
Problem 4.3-x check functions with right and wrong answers."""
import math
import time

import numpy as np
import pytest
import sympy as sp

import ctlib
from ctlib import section43 as s43


@pytest.fixture(scope="module")
def arm():
    return ctlib.arms.two_link_planar()


def timed(update, **params):
    """Call a dashboard update, print its duration and return its text."""
    start = time.perf_counter()
    text = update(**params)
    print(f"{update.__qualname__}({params}): {1e3 * (time.perf_counter() - start):.2f} ms")
    return text


# --- state-space form and conditioning ------------------------------------------------------

def test_implicit_state_space_matches_the_numeric_model(arm):
    x, E, f, tau, tau_d = s43.implicit_state_space(arm)
    assert E.shape == (4, 4) and f.shape == (4, 1) and x.shape == (4, 1)
    assert E[:2, :2] == sp.eye(2) and E[:2, 2:] == sp.zeros(2, 2)
    values = {s: arm.values[str(s)] for s in arm.symbolic.params}
    rng = np.random.default_rng(3)
    q, qd, t_, td_ = (rng.standard_normal(2) for _ in range(4))
    point = dict(zip(list(x), [*q, *qd]))
    point.update(zip(list(tau), t_))
    point.update(zip(list(tau_d), td_))
    E_num = np.array(E.subs(values).subs(point), dtype=float)
    f_num = np.array(f.subs(values).subs(point), dtype=float).ravel()
    np.testing.assert_allclose(E_num[2:, 2:], arm.M(q), atol=1e-12)
    np.testing.assert_allclose(f_num[:2], qd)
    np.testing.assert_allclose(f_num[2:], -arm.N(q, qd) + t_ - td_, atol=1e-12)
    # Solving E x' = f gives the forward dynamics.
    np.testing.assert_allclose(np.linalg.solve(E_num, f_num)[2:], arm.forward_dynamics(q, qd, t_, td_), atol=1e-10)


def test_condition_numbers_closed_form(arm):
    kappa = s43.condition_numbers(arm, np.array([0.0, np.pi, np.pi / 2]))
    assert kappa[0] == pytest.approx(17 + 12 * math.sqrt(2))       # eigenvalues 3 +- 2 sqrt 2
    assert kappa[1] == pytest.approx(1.0)                           # M = I when folded
    M = np.array([[3.0, 1.0], [1.0, 1.0]])                          # theta2 = pi/2
    w = np.linalg.eigvalsh(M)
    assert kappa[2] == pytest.approx(w[1] / w[0])
    # A lighter first link makes the stretched arm worse, roughly like 1 / m1.
    assert s43.condition_numbers(arm.with_params(m1=1e-4), 0.0) == pytest.approx(25 / 1e-4, rel=1e-3)


def test_solve_versus_inverse(arm):
    good = s43.solve_vs_inverse(arm.M([0.0, 1.0]), n_samples=30)
    for name in ("solve", "cholesky", "lstsq", "inverse", "adjugate"):
        assert good[name]["forward"] < 1e-14 and good[name]["residual_max"] < 1e-14
    bad = s43.solve_vs_inverse(arm.with_params(m1=1e-8).M([0.0, 0.0]), n_samples=30)
    assert bad["kappa"] == pytest.approx(2.5e9, rel=1e-3)
    assert bad["solve"]["residual_max"] < 1e-14 and bad["cholesky"]["residual_max"] < 1e-14
    assert bad["inverse"]["residual"] > 1e-10 and bad["adjugate"]["residual"] > 1e-10
    for name in ("solve", "inverse"):                         # forward errors ~ kappa * eps for all
        assert 1e-10 < bad[name]["forward"] < 1e-6
    three = s43.solve_vs_inverse(np.diag([1.0, 2.0, 4.0]), n_samples=5)
    assert "adjugate" not in three


def test_time_solve_vs_inverse_returns_positive_times(arm):
    timing = s43.time_solve_vs_inverse(arm, n_batch=200, n_single=20)
    assert set(timing) == {"solve (batched)", "inverse (batched)", "solve (one)", "inverse (one)"}
    assert all(0 < t < 1e-2 for t in timing.values())
    print({k: f"{1e6 * v:.2f} us" for k, v in timing.items()})


# --- Runge-Kutta ---------------------------------------------------------------------------

def test_rk4_step_is_fourth_order_taylor_for_exponential_growth():
    h = 0.3
    x = s43.rk4_step(lambda t, x: x, 0.0, np.array([1.0]), h)
    assert x[0] == pytest.approx(1 + h + h**2 / 2 + h**3 / 6 + h**4 / 24, abs=1e-15)
    # Integrates any quartic in t exactly (Simpson's rule is exact to degree 3; RK4 here too).
    x = s43.rk4_step(lambda t, x: np.array([3 * t**2 - 2 * t]), 1.0, np.array([0.0]), 0.5)
    assert x[0] == pytest.approx((1.5**3 - 1.5**2) - (1.0 - 1.0), abs=1e-14)


def test_rk4_global_error_shrinks_like_h4():
    f = lambda t, x: np.array([x[1], -x[0]])                    # noqa: E731  harmonic oscillator
    errs = []
    for dt in (0.1, 0.05):
        t, x = s43.rk4(f, np.array([1.0, 0.0]), 10.0, dt)
        errs.append(abs(x[-1, 0] - math.cos(10.0)))
    assert 14 < errs[0] / errs[1] < 18
    assert t[-1] == pytest.approx(10.0) and x.shape == (201, 2)
    with pytest.raises(ValueError, match="must divide"):
        s43.rk4(f, np.zeros(2), 1.0, 0.3)


X0 = np.array([np.pi / 3, -np.pi / 4, 0.0, 0.0])


def test_step_size_errors_are_fourth_order(arm):
    dts = np.array([0.004, 0.002, 0.001])
    errors, ref = s43.step_size_errors(arm, X0, 2.0, dts, reference_dt=2.5e-4)
    assert ref.ok and ref.dt == 2.5e-4
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 10) & (ratios < 24))


def test_energy_drift_slope_is_about_four(arm):
    drift, slope = s43.energy_drift(arm, X0, 2.0, np.array([0.008, 0.004, 0.002]))
    assert np.all(np.diff(drift) < 0)
    assert 3.6 < slope < 4.4
    # With friction the energy is not conserved: the same measure sees a large loss.
    damped = arm.with_params(fv1=0.5, fv2=0.5)
    drift_damped, _ = s43.energy_drift(damped, X0, 2.0, np.array([0.004, 0.002]))
    assert drift_damped.min() > 1e3 * drift.max()


# --- the digital loop ------------------------------------------------------------------------

def test_digital_loop_dashboard(arm):
    update, fig = s43.digital_loop(arm)
    text = timed(update)
    timed(update)
    assert text.startswith("T = 100 ms, T_R = 5 ms (20 RK4 steps per sample)")
    e_line, e_samples = fig.axes[0].get_lines()[:2]
    t, e1 = e_line.get_data()
    assert t.size == 401 and t[-1] == pytest.approx(2.0)
    ts, _ = e_samples.get_data()
    np.testing.assert_allclose(ts, np.arange(21) * 0.1, atol=1e-12)       # the sampling instants
    tau_line = fig.axes[1].get_lines()[0]
    tau = tau_line.get_ydata()
    held = tau[1:20]                                                       # within the first period
    assert np.all(held == tau[0])                                          # zero-order hold
    text = timed(update, T=0.02, T_R=0.002)
    assert "10 RK4 steps per sample" in text
    text = timed(update, T=0.02, T_R=0.003)
    assert text.startswith("⚠ T = 0.02 s, T_R = 0.003 s:") and "does not divide the sample period" in text
    assert len(e_line.get_xdata()) == 0
    text = timed(update, T=0.15, T_R=0.005)
    assert text.startswith("⚠ T = 0.15 s: diverged at t =")


def test_digital_loop_error_between_samples_exceeds_error_at_samples(arm):
    update, fig = s43.digital_loop(arm)
    text = update(T=0.1, T_R=0.005)
    at_samples, between = (float(v) for v in
                           text.split("max |e| = ")[1].replace(" rad at the samples, ", " ").split()[:2])
    assert between > 3 * at_samples
    text = update(T=0.02, T_R=0.002)
    at_samples, between = (float(v) for v in
                           text.split("max |e| = ")[1].replace(" rad at the samples, ", " ").split()[:2])
    assert between < 1.1 * at_samples


# --- Problem 4.3-1 ---------------------------------------------------------------------------

def test_flexible_coupling_exact_solution_properties():
    p = s43.FLEX
    t = np.linspace(0.0, 3.0, 301)
    x = s43.flexible_coupling_exact(t, **p)
    J = p["J_m"] + p["J_L"]
    # The shaft forces cancel in the total angular momentum: the mean angle moves as one body.
    mean = (p["J_m"] * x[:, 0] + p["J_L"] * x[:, 1]) / J
    np.testing.assert_allclose(mean, p["u"] * t**2 / (2 * J), atol=1e-10)
    # The twist obeys a damped oscillator around the static twist u J_L / (k J).
    A, B = s43.flexible_coupling_matrices(p["J_m"], p["J_L"], p["k"], p["b"])
    J_eq = p["J_m"] * p["J_L"] / J
    wn, zeta = math.sqrt(p["k"] / J_eq), p["b"] / (2 * math.sqrt(p["k"] * J_eq))
    twist = x[:, 0] - x[:, 1]
    wd = wn * math.sqrt(1 - zeta**2)
    static = p["u"] * p["J_L"] / (p["k"] * J)
    phi = math.atan2(zeta, math.sqrt(1 - zeta**2))
    closed = static * (1 - np.exp(-zeta * wn * t) * np.cos(wd * t - phi) / math.cos(phi))
    np.testing.assert_allclose(twist, closed, atol=1e-10)
    fine = np.linspace(0.0, 3.0, 3001)
    x_fine = s43.flexible_coupling_exact(fine, **p)
    assert s43.twist_frequency(fine, x_fine[:, 0] - x_fine[:, 1]) == pytest.approx(wd, rel=1e-4)
    assert np.allclose(A @ np.array([1.0, 1.0, 0.0, 0.0]), 0.0) and B[2] == 1 / p["J_m"]
    # Linear in the input; and from a twisted rest state with u = 0 the mean stays put.
    np.testing.assert_allclose(s43.flexible_coupling_exact(t, **dict(p, u=2.5)), 2.5 * x, atol=1e-10)
    free = s43.flexible_coupling_exact(t, **dict(p, u=0.0), x0=[0.1, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(p["J_m"] * free[:, 0] + p["J_L"] * free[:, 1], p["J_m"] * 0.1, atol=1e-12)


def test_flexible_coupling_exact_on_uniform_and_scattered_times():
    t = np.linspace(0.5, 2.5, 201)
    scattered = np.random.default_rng(2).permutation(t)
    uniform = s43.flexible_coupling_exact(t, **s43.FLEX)
    np.testing.assert_allclose(s43.flexible_coupling_exact(scattered, **s43.FLEX),
                               uniform[np.searchsorted(t, scattered)], atol=1e-11)
    assert s43.flexible_coupling_exact(1.0, **s43.FLEX).shape == (4,)


def test_flexible_coupling_rk4_matches_the_exact_solution():
    p = s43.FLEX
    t, x = s43.rk4(s43.flexible_coupling_rhs(**p), np.zeros(4), 1.0, 1e-3)
    np.testing.assert_allclose(x, s43.flexible_coupling_exact(t, **p), atol=1e-9)
    f = s43.flexible_coupling_rhs(p["J_m"], p["J_L"], p["k"], p["b"], lambda t: 2.0)
    assert f(0.0, np.zeros(4))[2] == pytest.approx(2.0 / p["J_m"])


def test_twist_frequency_of_a_pure_sinusoid():
    t = np.linspace(0.0, 10.0, 10001)
    assert s43.twist_frequency(t, 0.3 + np.sin(4.0 * t + 0.2)) == pytest.approx(4.0, rel=1e-5)
    damped = 2.0 - np.exp(-0.3 * t) * np.cos(4.0 * t)
    assert s43.twist_frequency(t, damped) == pytest.approx(4.0, rel=1e-4)
    assert math.isnan(s43.twist_frequency(t[:50], t[:50]))


def test_check_4_3_1(capsys):
    p = s43.FLEX
    t, x = s43.rk4(s43.flexible_coupling_rhs(**p), np.zeros(4), 3.0, 2e-3)
    assert s43.check_4_3_1(t, x)
    assert s43.check_4_3_1(t, x[:, :2])                           # angles only
    capsys.readouterr()
    t2, x2 = s43.rk4(s43.flexible_coupling_rhs(**dict(p, k=20.0)), np.zeros(4), 3.0, 2e-3)
    assert not s43.check_4_3_1(t2, x2)
    assert "instead of 11.2 rad/s" in capsys.readouterr().out
    swapped = x[:, [1, 0, 3, 2]]
    assert not s43.check_4_3_1(t, swapped)
    assert "the load runs ahead of the motor" in capsys.readouterr().out
    assert not s43.check_4_3_1(t[:500], x[:500])
    assert "run at least 2 s" in capsys.readouterr().out
    assert not s43.check_4_3_1(t, x.T)
    assert "must have shape" in capsys.readouterr().out
    assert s43.check_4_3_1(None, None) is False
    assert "not done yet" in capsys.readouterr().out


# --- Problem 4.3-2 ---------------------------------------------------------------------------

def test_van_der_pol_with_alpha_zero_is_the_harmonic_oscillator():
    t, x = s43.van_der_pol(0.0, (0.1, 0.1), 20.0, 0.01)
    np.testing.assert_allclose(x[:, 0], 0.1 * np.cos(t) + 0.1 * np.sin(t), atol=1e-9)
    np.testing.assert_allclose(x[:, 1], -0.1 * np.sin(t) + 0.1 * np.cos(t), atol=1e-9)


def test_van_der_pol_limit_cycle_matches_published_values():
    # mu = 1: amplitude 2.00862, period 6.66329 -- the standard numerical values for the Van der Pol
    # limit cycle at mu = 1, found by many independent integrations (not by this code).
    t, x = s43.van_der_pol(1.0, (0.1, 0.1), 120.0, 0.01)
    amplitude, period = s43.limit_cycle(t, x)
    assert amplitude == pytest.approx(2.00862, abs=2e-4)
    assert period == pytest.approx(6.66329, abs=2e-3)
    t, x = s43.van_der_pol(0.1, (0.1, 0.1), 200.0, 0.01)
    amplitude, period = s43.limit_cycle(t, x)
    assert amplitude == pytest.approx(2.0, abs=1e-3)
    assert period == pytest.approx(2 * math.pi * (1 + 0.1**2 / 16), abs=2e-3)   # small-alpha expansion


def test_limit_cycle_of_a_sine():
    t = np.linspace(0.0, 50.0, 2001)
    amplitude, period = s43.limit_cycle(t, 1.7 * np.sin(1.3 * t))
    assert amplitude == pytest.approx(1.7, rel=1e-4)
    assert period == pytest.approx(2 * math.pi / 1.3, rel=1e-4)
    amplitude, period = s43.limit_cycle(t, np.exp(-t))                # no peak at all
    assert math.isnan(period)


def test_averaged_amplitude_solves_its_equation():
    alpha, r0 = 0.1, 0.2
    t = np.linspace(0.0, 150.0, 15001)
    r = s43.averaged_amplitude(alpha, r0, t)
    assert r[0] == pytest.approx(r0) and r[-1] == pytest.approx(2.0, abs=1e-3)
    drdt = np.gradient(r, t)[1:-1]                                   # central differences
    np.testing.assert_allclose(drdt, (alpha * r * (1 - r**2 / 4) / 2)[1:-1], atol=1e-7)


def test_van_der_pol_dashboard():
    update, fig = s43.van_der_pol_dashboard()
    text = timed(update)
    assert text.startswith("alpha = 0.1: limit cycle amplitude max x1 = 1.99")
    for alpha in (0.05, 0.8, 3.0):
        text = timed(update, alpha=alpha)
        amplitude = float(text.split("max x1 = ")[1].split(",")[0])
        assert 1.99 < amplitude < 2.03
        assert "nan" not in text
    t, x1 = fig.axes[0].get_lines()[0].get_data()
    assert t[-1] == pytest.approx(60.0)                              # 12 / alpha, at least 60 s
    ph_x, ph_y = fig.axes[1].get_lines()[0].get_data()
    np.testing.assert_allclose(ph_x, x1)
    with pytest.raises(ValueError, match="alpha must be positive"):
        update(alpha=0.0)


def test_check_4_3_2(capsys):
    right = {}
    for alpha in (0.1, 0.8):
        t, x = s43.van_der_pol(alpha, (0.1, 0.1), 200.0, 0.01)
        right[alpha] = s43.limit_cycle(t, x)
    assert s43.check_4_3_2(right)
    capsys.readouterr()
    assert not s43.check_4_3_2({0.1: (1.5, right[0.1][1]), 0.8: right[0.8]})
    assert "has not settled yet" in capsys.readouterr().out
    assert not s43.check_4_3_2({0.1: right[0.1], 0.8: (right[0.8][0], 2 * math.pi)})
    assert "2 pi is the small-alpha period" in capsys.readouterr().out
    assert not s43.check_4_3_2({0.1: right[0.1], 0.8: (right[0.8][0], 2 * math.pi / right[0.8][1])})
    assert "angular frequency" in capsys.readouterr().out
    assert not s43.check_4_3_2({0.1: 2.0, 0.8: right[0.8]})
    assert "give a pair" in capsys.readouterr().out
    assert not s43.check_4_3_2([2.0, 2.0])
    assert "give a dict" in capsys.readouterr().out
    assert s43.check_4_3_2(None) is False
    assert ctlib.exercises.check_4_3_2 is s43.check_4_3_2
