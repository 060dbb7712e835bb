# test_digital.py - tests for ctlib.digital (Section 4.5, digital robot control)
"""Tests for :mod:`ctlib.digital`.

Each test compares with something computed another way: python-control's
Tustin and ZOH discretisations, scipy's ``lfilter``, ``expm``, ``solve_ivp``
and discrete Riccati solver, or a closed form derived by hand.
"""
import doctest
import math
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from scipy.integrate import solve_ivp

import ctlib.digital as dg

REPO = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(45)


def test_doc_examples_run():
    result = doctest.testmod(dg)
    assert result.attempted > 0 and result.failed == 0


def test_import_is_light():
    """Importing the module must not pull in sympy or python-control."""
    code = ("import sys, ctlib; before = set(sys.modules); import ctlib.digital; "
            "new = {m.split('.')[0] for m in set(sys.modules) - before}; "
            "assert not new & {'sympy', 'control', 'scipy'}, new")
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True)


# ---------------------------------------------------------------------------
# Velocity estimation (4.5.6)-(4.5.7)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("nu", [0.0, 0.1, 0.5, 0.9])
def test_printed_filter_dc_gain_is_one_over_one_minus_nu(nu):
    T, c = 0.01, 2.0
    q = c * np.arange(600) * T                       # ramp of slope c
    v = dg.filtered_velocity(q, T, nu)
    assert v[-1] == pytest.approx(c / (1 - nu), rel=1e-9)
    assert dg.FilteredVelocity(T, nu).dc_gain == pytest.approx(1 / (1 - nu))


@pytest.mark.parametrize("nu", [0.0, 0.1, 0.5, 0.9])
def test_unit_gain_filter_dc_gain_is_one(nu):
    T, c = 0.01, 2.0
    q = c * np.arange(600) * T
    v = dg.filtered_velocity(q, T, nu, unit_gain=True)
    assert v[-1] == pytest.approx(c, rel=1e-9)


@pytest.mark.parametrize("unit_gain", [False, True])
def test_filter_equals_lfilter(unit_gain):
    """(4.5.7) is V/Q = g (1 - z^-1) / (T (1 - nu z^-1)); compare with scipy."""
    T, nu = 0.005, 0.3
    g = (1 - nu) if unit_gain else 1.0
    q = 0.5 + np.sin(np.arange(300) * T * 7.0) + 0.01 * RNG.standard_normal(300)
    b, a = g * np.array([1.0, -1.0]) / T, [1.0, -nu]
    # No initialisation: q_{-1} = v_{-1} = 0 are lfilter's zero initial conditions.
    cold = dg.filtered_velocity(q, T, nu, unit_gain, initialise=False)
    np.testing.assert_allclose(cold, scipy.signal.lfilter(b, a, q), rtol=1e-12, atol=1e-9)
    # Initialised (v_0 = 0): as if the joint had always been at q_0.
    warm = dg.filtered_velocity(q, T, nu, unit_gain, initialise=True)
    np.testing.assert_allclose(warm, scipy.signal.lfilter(b, a, q - q[0]), rtol=1e-12, atol=1e-9)


def test_uninitialised_filter_kicks():
    T, q0 = 0.005, 0.5
    q = np.full(5, q0)
    kick = dg.filtered_velocity(q, T, 0.1, initialise=False)[0]
    assert kick == pytest.approx(q0 / T)                 # 100 rad/s from a joint at rest
    assert dg.filtered_velocity(q, T, 0.1, initialise=True)[0] == 0.0


def test_difference_velocity_is_backward_difference():
    T = 0.01
    q = np.sin(np.arange(50) * T)
    v = dg.difference_velocity(q, T)
    assert v[0] == 0.0
    np.testing.assert_allclose(v[1:], np.diff(q) / T, rtol=1e-12)


def test_estimators_work_column_by_column():
    T = 0.01
    q = np.column_stack([np.sin(np.arange(80) * T), 3 * np.arange(80) * T])
    v = dg.filtered_velocity(q, T, 0.2)
    assert v.shape == q.shape
    for j in range(2):
        np.testing.assert_allclose(v[:, j], dg.filtered_velocity(q[:, j], T, 0.2))
    position, velocity = dg.alpha_beta_track(q, T, 0.5, 0.2)
    assert position.shape == velocity.shape == q.shape
    np.testing.assert_allclose(velocity[:, 1], dg.alpha_beta_track(q[:, 1], T, 0.5, 0.2)[1])


def test_per_sample_class_reset_restarts():
    f = dg.FilteredVelocity(0.01, 0.5)
    first = [float(f.update(x)) for x in (0.0, 0.1, 0.3)]
    f.reset()
    assert [float(f.update(x)) for x in (0.0, 0.1, 0.3)] == first


@pytest.mark.parametrize("counts", [1, 360, 4096])
@pytest.mark.parametrize("mode", ["floor", "round"])
def test_quantisation_step_is_two_pi_over_counts(counts, mode):
    step = 2 * np.pi / counts
    q = np.linspace(-3 * step, 40 * step, 5001)
    qq = dg.quantise(q, counts, mode)
    levels = qq / step
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)       # multiples of the step
    np.testing.assert_allclose(np.diff(np.unique(np.round(levels))), 1.0)  # consecutive levels
    error = qq - q
    if mode == "floor":
        assert error.max() <= 1e-12 and error.min() > -step - 1e-12
    else:
        assert np.abs(error).max() <= step / 2 + 1e-12


def test_difference_of_quantised_angle_spikes_by_one_count_over_T():
    counts, T = 1000, 0.001
    q = dg.quantise(0.3 * np.arange(200) * T, counts)   # 0.3 rad/s, slower than 1 count/sample
    v = dg.difference_velocity(q, T)
    np.testing.assert_allclose(np.unique(np.round(v, 9)), [0.0, round(2 * np.pi / counts / T, 9)])


@pytest.mark.parametrize("gains", [dg.alpha_beta_critically_damped(0.6),
                                   dg.alpha_beta_from_tracking_index(0.05)])
def test_alpha_beta_tracker_converges_on_ramp(gains):
    T, c, q0 = 0.01, -1.5, 0.4
    t = np.arange(1500) * T
    position, velocity = dg.alpha_beta_track(q0 + c * t, T, *gains)
    assert velocity[-1] == pytest.approx(c, rel=1e-9)
    assert position[-1] == pytest.approx(q0 + c * t[-1], abs=1e-9)


def test_alpha_beta_first_steps_by_hand():
    tracker = dg.AlphaBetaTracker(0.1, 0.5, 0.2)
    assert float(tracker.update(1.0)) == 0.0 and float(tracker.position) == 1.0   # k = 0: x = q_0
    v1 = float(tracker.update(1.3))          # x_pred = 1, residual 0.3
    assert float(tracker.position) == pytest.approx(1.15) and v1 == pytest.approx(0.6)
    v2 = float(tracker.update(1.5))          # x_pred = 1.21, residual 0.29
    assert float(tracker.position) == pytest.approx(1.355) and v2 == pytest.approx(1.18)


def test_alpha_beta_beats_difference_on_noisy_encoder():
    T, counts = 0.001, 2000
    t = np.arange(3000) * T
    q = dg.quantise(np.sin(2 * t), counts, "round")
    sigma_q = 2 * np.pi / counts / np.sqrt(12)
    gains = dg.alpha_beta_from_tracking_index(4.0 * T**2 / sigma_q)   # |q''| <= 4 rad/s^2
    _, v_ab = dg.alpha_beta_track(q, T, *gains)
    v_diff = dg.difference_velocity(q, T)
    truth = 2 * np.cos(2 * t)
    late = slice(500, None)
    rms = lambda v: np.sqrt(np.mean((v[late] - truth[late]) ** 2))     # noqa: E731
    assert rms(v_ab) < 0.2 * rms(v_diff)


@pytest.mark.parametrize("lam", [0.01, 0.3, 1.0, 5.0])
def test_tracking_index_gains_equal_steady_state_kalman_gain(lam):
    """Kalata's formula vs the Riccati equation of the constant-velocity model."""
    T, sigma_q = 0.02, 1e-3
    sigma_a = lam * sigma_q / T**2
    A = np.array([[1.0, T], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    G = np.array([[T**2 / 2], [T]])
    P = scipy.linalg.solve_discrete_are(A.T, H.T, sigma_a**2 * G @ G.T, np.array([[sigma_q**2]]))
    K = P @ H.T / (H @ P @ H.T + sigma_q**2)
    alpha, beta = dg.alpha_beta_from_tracking_index(lam)
    assert alpha == pytest.approx(K[0, 0], rel=1e-7)
    assert beta == pytest.approx(T * K[1, 0], rel=1e-7)


@pytest.mark.parametrize("pole", [0.0, 0.3, 0.8])
def test_critically_damped_gains_give_double_pole(pole):
    T = 0.01
    alpha, beta = dg.alpha_beta_critically_damped(pole)
    A = np.array([[1.0, T], [0.0, 1.0]])
    K = np.array([[alpha], [beta / T]])
    error_map = (np.eye(2) - K @ np.array([[1.0, 0.0]])) @ A
    np.testing.assert_allclose(np.poly(error_map), [1.0, -2 * pole, pole**2], atol=1e-12)


# ---------------------------------------------------------------------------
# Digital PID by the bilinear transform (4.5.8)-(4.5.20)
# ---------------------------------------------------------------------------
PID_CASES = [  # (k, T_I, T_D, N, T)
    (2.0, 0.5, 0.1, 8.0, 0.01),
    (10.0, 0.2, 0.05, 3.0, 0.005),
    (0.7, 3.0, 0.4, 10.0, 0.1),
    (1.5, 1.0, 0.01, 10.0, 0.05),          # N T > 2 T_D: negative nu
    (4.0, math.inf, 0.2, 5.0, 0.02),       # PD
    (4.0, 0.8, 0.0, 5.0, 0.02),            # PI
]


def test_pid_continuous_is_4_5_8():
    k, T_I, T_D, N = 2.0, 0.5, 0.1, 8.0
    s = 1j * np.array([0.3, 2.0, 40.0])
    expected = k * (1 + 1 / (T_I * s) + T_D * s / (1 + T_D * s / N))
    np.testing.assert_allclose(dg.pid_continuous(k, T_I, T_D, N)(s), expected, rtol=1e-12)


@pytest.mark.parametrize("k, T_I, T_D, N, T", PID_CASES)
def test_blt_pid_equals_tustin(k, T_I, T_D, N, T):
    tustin = control.sample_system(dg.pid_continuous(k, T_I, T_D, N), T, method="tustin")
    ours = dg.pid_discrete(k, T_I, T_D, N, T)
    assert ours.dt == T
    w = np.array([0.01, 0.1, 0.5, 0.9, 0.99]) * np.pi / T
    np.testing.assert_allclose(ours(np.exp(1j * w * T)), tustin(np.exp(1j * w * T)), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(ours.poles()), np.sort_complex(tustin.poles()),
                               atol=1e-9)


@pytest.mark.parametrize("k, T_I, T_D, N, T", [c for c in PID_CASES if c[2] > 0])
def test_derivative_pole_maps_by_4_5_11(k, T_I, T_D, N, T):
    s_pole = -N / T_D
    _, _, nu = dg.blt_pid_coefficients(k, T_I, T_D, N, T)
    assert nu == pytest.approx((1 + s_pole * T / 2) / (1 - s_pole * T / 2), rel=1e-12)
    tustin = control.sample_system(dg.pid_continuous(k, T_I, T_D, N), T, method="tustin")
    assert np.min(np.abs(tustin.poles() - nu)) < 1e-9


def test_sympy_derivation_confirms_printed_4_5_13_to_4_5_15():
    d = dg.derive_blt_pid()
    assert d["matches_print"] == {"T_Id": True, "T_Dd": True, "nu": True}
    assert d["K_z_equals_blt"] and d["pole_maps_by_4_5_11"]
    k, T_I, T_D, N, T, _, _ = d["symbols"]
    values = {k: 2.0, T_I: 0.5, T_D: 0.1, N: 8.0, T: 0.01}
    numeric = dg.blt_pid_coefficients(2.0, 0.5, 0.1, 8.0, 0.01)
    derived = [float(d[key].subs(values)) for key in ("T_Id", "T_Dd", "nu")]
    np.testing.assert_allclose(numeric, derived, rtol=1e-12)


def test_blt_coefficients_limits_without_integral_or_derivative():
    assert dg.blt_pid_coefficients(1.0, math.inf, 0.0, 5.0, 0.01) == (math.inf, 0.0, -1.0)
    # T_D -> 0+ tends to (T_Dd, nu) = (0, -1)
    _, T_Dd, nu = dg.blt_pid_coefficients(1.0, 1.0, 1e-9, 5.0, 0.01)
    assert T_Dd == pytest.approx(0.0, abs=1e-8) and nu == pytest.approx(-1.0, abs=1e-6)


@pytest.mark.parametrize("k, T_I, T_D, N, T", PID_CASES)
def test_digital_pid_difference_equations_equal_transfer_function(k, T_I, T_D, N, T):
    n = 60
    time = np.arange(n) * T
    impulse = np.r_[1.0, np.zeros(n - 1)]
    step = np.ones(n)
    noise = RNG.standard_normal(n)
    K = dg.pid_discrete(k, T_I, T_D, N, T)
    pid = dg.DigitalPID(k, T_I, T_D, N, T)
    for e in (impulse, step, noise):
        pid.reset()
        ours = np.array([float(pid.update(e_k)) for e_k in e])
        expected = control.forced_response(K, timepts=time, inputs=e).outputs
        np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_digital_pid_sign_is_book_minus_u():
    """update returns K(z) e_k = -u_k: a unit error first gives k(1 + T/T_Id + T_Dd/T) > 0."""
    k, T_I, T_D, N, T = 2.0, 0.5, 0.1, 8.0, 0.01
    T_Id, T_Dd, _ = dg.blt_pid_coefficients(k, T_I, T_D, N, T)
    y0 = float(dg.DigitalPID(k, T_I, T_D, N, T).update(1.0))
    assert y0 == pytest.approx(k * (1 + T / T_Id + T_Dd / T)) and y0 > 0


# ---------------------------------------------------------------------------
# Anti-windup (4.5.21)-(4.5.24), Example 4.5-2
# ---------------------------------------------------------------------------
def test_mpz_pi_is_example_4_5_2_eq_1():
    k, T_I, T = 3.318, 1.0, 0.05
    z = np.exp(1j * np.array([0.2, 1.0, 2.5]))
    np.testing.assert_allclose(dg.pi_discrete_mpz(k, T_I, T)(z), k * (1 + (T / T_I) / (z - 1)),
                               rtol=1e-12)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 0.9, 1.0])
@pytest.mark.parametrize("limits", [None, (-1e6, 1e6)])
def test_unsaturated_pi_equals_mpz_transfer_function(alpha, limits):
    k, T_I, T = 3.318, 1.0, 0.05
    n = 80
    e = RNG.standard_normal(n)
    pi = dg.DigitalPI(k, T_I, T, limits, alpha)
    ours = np.array([float(pi.update(e_k)) for e_k in e])
    expected = control.forced_response(dg.pi_discrete_mpz(k, T_I, T), timepts=np.arange(n) * T,
                                       inputs=e).outputs
    np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-12)


def test_pi_first_samples_follow_corrected_eq_7():
    """v_k = alpha v_{k-1} + k e_k + k(-1 + T/T_I) e_{k-1} + (1 - alpha) u_{k-1}, by hand."""
    k, T_I, T, alpha = 2.0, 0.5, 0.1, 0.5
    pi = dg.DigitalPI(k, T_I, T, (-1.0, 1.0), alpha)
    u0 = pi.update(0.4)                       # v0 = 0.8
    assert (u0, pi.v) == pytest.approx((0.8, 0.8))
    u1 = pi.update(0.7)                       # v1 = 0.4 + 1.4 + 2(-0.8)(0.4) + 0.4 = 1.56
    assert pi.v == pytest.approx(1.56) and u1 == pytest.approx(1.0)
    pi.update(0.0)                            # v2 = 0.78 + 0 + 2(-0.8)(0.7) + 0.5 = 0.16
    assert pi.v == pytest.approx(0.16)


def test_dc_motor_zoh_closed_form():
    tau = np.linspace(0, 0.3, 7)
    phi, gamma = dg.dc_motor_zoh(2.0, 3.0, tau)
    np.testing.assert_allclose(phi, np.exp(-2 * tau), rtol=1e-14)
    np.testing.assert_allclose(gamma, 1.5 * (1 - np.exp(-2 * tau)), rtol=1e-12, atol=1e-15)
    phi0, gamma0 = dg.dc_motor_zoh(0.0, 3.0, tau)       # pure integrator
    np.testing.assert_allclose(phi0, 1.0)
    np.testing.assert_allclose(gamma0, 3.0 * tau)


def test_motor_samples_equal_closed_loop_zoh_step():
    """No limit: the sampled speed is the step response of G_zoh(z) K(z) / (1 + G_zoh K)."""
    k, T_I, T, a, b = 3.318, 1.0, 0.05, 1.0, 1.0
    res = dg.simulate_dc_motor_pi(k, T_I, T, t_final=3.0, a=a, b=b)
    G = control.sample_system(control.tf([b], [1.0, a]), T, method="zoh")
    loop = control.feedback(dg.pi_discrete_mpz(k, T_I, T) * G, 1)
    expected = control.forced_response(loop, timepts=res.t_samples,
                                       inputs=np.ones_like(res.t_samples)).outputs
    np.testing.assert_allclose(res.omega_samples, expected, rtol=1e-9, atol=1e-12)


def test_motor_between_samples_matches_ode_with_held_input():
    T = 0.05
    res = dg.simulate_dc_motor_pi(T=T, u_limit=1.5, alpha=0.9, t_final=2.0, a=1.3, b=0.8,
                                  substeps=10)
    held = lambda t: res.u[min(int(t / T + 1e-9), len(res.u) - 1)]          # noqa: E731
    sol = solve_ivp(lambda t, w: -1.3 * w + 0.8 * held(t), (0, 2.0), [0.0], t_eval=res.t,
                    max_step=T / 20, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.omega, sol.y[0], atol=2e-6)


def run(limit, alpha):
    return dg.simulate_dc_motor_pi(u_limit=limit, alpha=alpha, t_final=8.0, substeps=50)


NO_OVERSHOOT = 0.5   # percent: "no overshoot" means below this


def test_example_4_5_2_no_limit_is_fast_without_overshoot():
    res = run(None, 1.0)
    assert res.overshoot() < NO_OVERSHOOT
    # a closed loop like exp(-3.318 t) settles to 2 % in ln(50)/3.318 = 1.18 s
    assert 0.9 < res.settling_time() < 1.3
    assert res.u[0] == pytest.approx(3.318)          # unlimited: first input is k e_0


def test_example_4_5_2_windup_overshoots():
    res = run(1.5, 1.0)
    assert res.overshoot() > 5.0
    assert res.u.max() == pytest.approx(1.5)
    # wound up: the input is still at the limit when the speed first reaches the command
    first = int(np.argmax(res.omega_samples >= 1.0))
    assert res.omega_samples[first] >= 1.0 and res.u[first] == pytest.approx(1.5)


@pytest.mark.parametrize("alpha", [0.9, 0.5, 0.0])
def test_example_4_5_2_antiwindup_removes_overshoot(alpha):
    res = run(1.5, alpha)
    assert res.overshoot() < NO_OVERSHOOT
    assert res.omega[-1] == pytest.approx(1.0, abs=1e-3)
    assert np.sum(res.u >= 1.5) < np.sum(run(1.5, 1.0).u >= 1.5)     # shorter saturation


def test_example_4_5_2_slower_as_alpha_decreases():
    times = [run(1.5, alpha).settling_time() for alpha in (0.9, 0.5, 0.0)]
    assert times[0] < times[1] < times[2] < 6.0


def test_settling_time_and_overshoot_on_known_curve():
    t = np.linspace(0, 5, 5001)
    res = dg.DCMotorPIResponse(t, 1 - np.exp(-t), None, None, None, None, 1.0)
    # first grid point after the last one outside the 2 % band: ln 50 rounded up to the grid
    assert math.log(50) <= res.settling_time() < math.log(50) + t[1]
    assert res.overshoot() == 0.0
    res = dg.DCMotorPIResponse(t, 1 - np.exp(-t) * np.cos(3 * t), None, None, None, None, 1.0)
    t_peak = (np.pi - np.arctan(1 / 3)) / 3     # first zero of d/dt: tan 3t = -1/3
    peak = np.exp(-t_peak) * 3 / np.sqrt(10)    # -e^-t cos 3t there
    assert res.overshoot() == pytest.approx(100 * peak, rel=1e-4)


# ---------------------------------------------------------------------------
# Sampled PD computed-torque error (Example 4.5-1a)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("kp, kv, T", [(100.0, 20.0, 0.1), (100.0, 20.0, 0.013), (25.0, 3.0, 0.3)])
def test_sampled_pd_matrix_equals_numerical_zoh(kp, kv, T):
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2], augmented[:2, 2:] = A, B
    E = scipy.linalg.expm(augmented * T)
    Phi, Gamma = E[:2, :2], E[:2, 2:]
    expected = Phi - Gamma @ np.array([[kp, kv]])
    np.testing.assert_allclose(dg.sampled_pd_error_matrix(kp, kv, T), expected, rtol=1e-12,
                               atol=1e-14)
    sys_d = dg.sampled_pd_error_ss(kp, kv, T)
    assert sys_d.dt == T
    np.testing.assert_allclose(sys_d.A, expected, atol=1e-14)


def test_sampled_pd_matrix_is_the_zero_order_hold_of_the_double_integrator():
    """Phi - Gamma K with Phi = e^{AT}, Gamma = int_0^T e^{At} B dt (derived here with sympy)."""
    import sympy as sp

    kp, kv, T, t = sp.symbols("k_p k_v T t", positive=True)
    A, B = sp.Matrix([[0, 1], [0, 0]]), sp.Matrix([0, 1])
    Gamma = sp.integrate((A * t).exp() * B, (t, 0, T))
    Phi_cl = (A * T).exp() - Gamma * sp.Matrix([[kp, kv]])
    values = {kp: 100.0, kv: 20.0, T: 0.037}
    np.testing.assert_allclose(np.array(Phi_cl.subs(values).evalf(), dtype=float),
                               dg.sampled_pd_error_matrix(100.0, 20.0, 0.037), rtol=1e-12)


def test_book_gains_have_eigenvalue_minus_one_at_T_0_1():
    Phi_cl = dg.sampled_pd_error_matrix(100.0, 20.0, 0.1)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(Phi_cl).real), [-1.0, 0.5], atol=1e-12)
    assert dg.largest_stable_period(100.0, 20.0) == pytest.approx(0.1)


def test_minus_one_mode_is_pure_velocity_and_unobservable():
    modes = dg.sampled_pd_modes(100.0, 20.0, 0.1)
    i = int(np.argmin(np.abs(modes.eigenvalues + 1)))
    v = modes.eigenvectors[:, i]
    assert abs(v[0]) < 1e-12 and abs(abs(v[1]) - 1) < 1e-12
    assert not modes.observable[i] and modes.observable[1 - i]
    assert modes.observability_rank == 1
    assert dg.sampled_pd_modes(100.0, 20.0, 0.05).observability_rank == 2
    assert dg.sampled_pd_modes(100.0, 20.0, 0.05).observable.all()


def test_velocity_error_flips_while_position_error_returns():
    """Integrate e'' = -kp e_k - kv e'_k over one period T = 2/kv from (0, 1)."""
    kp, kv = 100.0, 20.0
    T = 2 / kv
    sol = solve_ivp(lambda t, x: [x[1], -kp * 0.0 - kv * 1.0], (0, T), [0.0, 1.0],
                    t_eval=np.linspace(0, T, 101), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sol.y[:, -1], [0.0, -1.0], atol=1e-9)
    assert sol.y[0].max() == pytest.approx(1 / (2 * kv))   # but the error moved in between


@pytest.mark.parametrize("kp, kv", [(100.0, 20.0), (100.0, 5.0), (400.0, 20.0), (10.0, 1.0)])
def test_spectral_radius_crosses_one_at_largest_stable_period(kp, kv):
    T_max = dg.largest_stable_period(kp, kv)
    def radius(T):
        return np.max(np.abs(np.linalg.eigvals(dg.sampled_pd_error_matrix(kp, kv, T))))

    assert radius(0.999 * T_max) < 1 < radius(1.001 * T_max)
    # stable everywhere below T_max, unstable everywhere above (on a grid)
    assert all(radius(T) < 1 for T in np.linspace(1e-4, 0.999, 200) * T_max)
    assert all(radius(T) > 1 for T in np.linspace(1.001, 10.0, 200) * T_max)


# ---------------------------------------------------------------------------
# Bad inputs
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("make", [
    lambda: dg.difference_velocity([0.0, 1.0], 0.0),
    lambda: dg.filtered_velocity([0.0, 1.0], -0.01, 0.1),
    lambda: dg.FilteredVelocity(math.nan, 0.1),
    lambda: dg.AlphaBetaTracker(0.0, 0.5, 0.2),
    lambda: dg.blt_pid_coefficients(1.0, 1.0, 0.1, 5.0, 0.0),
    lambda: dg.pid_discrete(1.0, 1.0, 0.1, 5.0, -1.0),
    lambda: dg.DigitalPID(1.0, 1.0, 0.1, 5.0, 0.0),
    lambda: dg.DigitalPI(1.0, 1.0, 0.0),
    lambda: dg.pi_discrete_mpz(1.0, 1.0, 0.0),
    lambda: dg.simulate_dc_motor_pi(T=0.0),
    lambda: dg.sampled_pd_error_matrix(100.0, 20.0, 0.0),
])
def test_nonpositive_period_raises(make):
    with pytest.raises(ValueError, match="period T must be"):
        make()


@pytest.mark.parametrize("nu", [-0.1, 1.0, 1.5, math.nan])
def test_filter_pole_outside_unit_interval_raises(nu):
    with pytest.raises(ValueError, match=r"nu must lie in \[0, 1\)"):
        dg.filtered_velocity([0.0, 1.0], 0.01, nu)


@pytest.mark.parametrize("counts", [0, -5, 0.5, 100.5])
def test_bad_counts_per_rev_raises(counts):
    with pytest.raises(ValueError, match="counts_per_rev must be an integer >= 1"):
        dg.quantise([0.1], counts)


@pytest.mark.parametrize("limits", [(1.0, 1.0), (2.0, -1.0), 0.0, -1.5])
def test_bad_limits_raise(limits):
    with pytest.raises(ValueError, match="u_low < u_high"):
        dg.DigitalPI(1.0, 1.0, 0.05, limits)
    with pytest.raises(ValueError, match="u_low < u_high"):
        dg.simulate_dc_motor_pi(u_limit=limits)


@pytest.mark.parametrize("alpha", [-0.1, 1.1, math.nan])
def test_observer_pole_outside_unit_interval_raises(alpha):
    with pytest.raises(ValueError, match=r"alpha must lie in \[0, 1\]"):
        dg.DigitalPI(1.0, 1.0, 0.05, 1.5, alpha)


@pytest.mark.parametrize("make, match", [
    (lambda: dg.AlphaBetaTracker(0.01, 0.5, 3.5), "tracker is stable only"),
    (lambda: dg.alpha_beta_from_tracking_index(0.0), "tracking index"),
    (lambda: dg.alpha_beta_critically_damped(1.0), "double pole"),
    (lambda: dg.pid_continuous(1.0, 0.0, 0.1, 5.0), "reset time T_I"),
    (lambda: dg.pid_continuous(1.0, 1.0, -0.1, 5.0), "derivative time T_D"),
    (lambda: dg.pid_continuous(1.0, 1.0, 0.1, 0.0), "filter factor N"),
    (lambda: dg.largest_stable_period(0.0, 20.0), "PD gains"),
    (lambda: dg.quantise([0.1], 100, "ceil"), "mode must be"),
    (lambda: dg.simulate_dc_motor_pi(substeps=0), "substeps"),
    (lambda: dg.DCMotorPIResponse(*[None] * 6, 0.0).overshoot(), "zero command"),
])
def test_other_bad_inputs_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()
