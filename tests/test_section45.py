# test_section45.py - tests for ctlib.section45 (notebook 4.5, digital robot control)
"""Tests for :mod:`ctlib.section45`.

Numbers are checked against something computed another way: closed forms
(the sampled PD boundary 1/omega_n, the BLT frequency warping, the mapped
torque box), python-control, the library's own laws against the laws the
notebook writes (read from the notebook and run here), the arm's forward
dynamics, or a signal built by hand.  The dashboards are called directly
(as a slider move would) with every control off its default, and their
line data compared with a direct run; their times are printed, not asserted.
"""
import math
import pathlib
import time


import numpy as np
import pytest

import ctlib
import notebook_code
from ctlib import controllers, digital
from ctlib import section45 as s45
from ctlib.course import setups
from ctlib.course import dashboards
from ctlib.course.dashboards import Dashboard
from ctlib.simulate import SimulationResult


@pytest.fixture(scope="module")
def arm():
    return setups.planar_arm()


@pytest.fixture(scope="module")
def study():
    return {Ts: s45.run_digital_ct(Ts, dt=0.005) for Ts in (0.005, 0.02, 0.05, 0.1)}


NOTEBOOK = pathlib.Path(__file__).resolve().parents[1] / "notebooks" / "4.5-digital-control.ipynb"
NOTEBOOK_DEFINES = ("def digital_ct", "def position_only_ct", "def pi_antiwindup", "def pid_ct_windup",
                    "def qdot_variant_error")


@pytest.fixture(scope="module")
def nb():
    """The notebook's laws and runners, executed from its cells (what a student runs)."""
    import sympy as sp

    arm = setups.planar_arm()
    ns = {"np": np, "math": math, "sp": sp, "ctlib": ctlib, "controllers": controllers, "s45": s45,
          "setups": setups, "dg": digital, "arm": arm, "ref": setups.sinusoid_441(), "kp": 100.0, "kv": 20.0,
          "M": arm.jit.M, "N": arm.jit.N,
          "G": arm.jit.G, "inverse_dynamics": arm.jit.inverse_dynamics}
    return notebook_code.namespace(NOTEBOOK.name, NOTEBOOK_DEFINES, ns)


def timed(update, **params):
    start = time.perf_counter()
    text = update(**params)
    elapsed = time.perf_counter() - start
    print(f"{update.__qualname__.split('.')[0]}({params}): {1000 * elapsed:.1f} ms")
    return text


def fake_result(t, e, Ts, dt):
    """A SimulationResult whose error is ``e`` (one joint repeated), q_desired = e, q = 0."""
    e = np.column_stack([e, e])
    z = np.zeros_like(e)
    return SimulationResult(t=t, q=z, qd=z, tau=z, q_desired=e, qd_desired=z, qdd_desired=z,
                            eps=z, dt=dt, Ts=Ts)


# ---------------------------------------------------------------------------
# Set-up and Example 4.5-1a
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("Ts", [0.005, 0.012, 0.02, 0.095, 0.1])
def test_default_step_divides_the_period(Ts):
    dt = s45.default_step(Ts)
    m = Ts / dt
    assert dt <= 0.005 + 1e-15 and abs(m - round(m)) < 1e-9
    assert Ts / math.ceil(Ts / 0.005 - 1e-9) == dt
    with pytest.raises(ValueError, match="positive"):
        s45.default_step(0.0)


def test_example_451_is_example_441_sampled():
    ex = setups.example("4.5-1")
    assert ex.arm is setups.planar_arm() and ex.gains == (100.0, 20.0) and ex.dt == 0.005
    assert setups.sinusoid_441(period=1.0) is setups.sinusoid_441(period=1.0)
    t = np.linspace(0, 3, 7)
    q, qd, qdd = ex.reference(t)
    np.testing.assert_allclose(q[:, 0], 0.1 * np.sin(np.pi * t), atol=1e-12)
    np.testing.assert_allclose(q[:, 1], 0.1 * np.cos(np.pi * t), atol=1e-12)
    np.testing.assert_allclose(qdd, -np.pi ** 2 * q, atol=1e-12)


def test_sampled_and_intersample_error_on_a_built_signal():
    # e(t) = sin(pi t / Ts): zero at every sample, +-1 in between.
    Ts, dt = 0.1, 0.005
    t = np.arange(0, 4.0 + dt / 2, dt)
    res = fake_result(t, np.sin(np.pi * t / Ts), Ts, dt)
    rows = s45.sample_rows(res)
    np.testing.assert_allclose(res.t[rows], np.arange(rows.size) * Ts, atol=1e-12)
    at_k, between = s45.sampled_and_intersample_error(res, after=1.0)
    assert at_k < 1e-12 and between == pytest.approx(1.0)
    assert math.isnan(s45.sampled_and_intersample_error(res, after=10.0)[0])


def test_alternation_fraction():
    assert s45.alternation_fraction([0, 1, 0, 1, 0, 1]) == 1.0
    assert s45.alternation_fraction(np.arange(10.0)) == 0.0
    assert s45.alternation_fraction([0, 1, 0, 1, 2]) == pytest.approx(2 / 3)
    assert s45.alternation_fraction([1.0, 1.0, 1.0, 1.0]) == 0.0      # standing still is no flip
    assert math.isnan(s45.alternation_fraction([1.0, 2.0]))


def test_sample_period_study_reproduces_example_451a(study):
    worst = [r.max_error(2.0) for r in study.values()]
    assert all(r.ok for r in study.values())
    assert all(a < b for a, b in zip(worst, worst[1:]))
    r = study[0.1]
    rows = s45.sample_rows(r)
    late = r.t[rows] >= 2.0
    assert s45.alternation_fraction(r.tau[rows, 1][late]) == 1.0
    assert s45.alternation_fraction(study[0.02].tau[s45.sample_rows(study[0.02]), 1]) < 0.1
    at_k, between = s45.sampled_and_intersample_error(r, after=2.0)
    assert between > 5 * at_k


@pytest.mark.parametrize("Ts, m", [(0.02, 1), (0.005, 5)])
def test_notebook_digital_ct_is_the_library_law(nb, Ts, m):
    mine = nb["run_ct"](Ts, inner_every=m, t_final=3.0)
    lib = s45.run_digital_ct(Ts, inner_every=m, t_final=3.0)
    np.testing.assert_allclose(mine.tau, lib.tau, atol=1e-9)
    np.testing.assert_allclose(mine.q, lib.q, atol=1e-12)


@pytest.mark.parametrize("kw", [dict(), dict(initialise=False), dict(variant=True),
                                dict(nu=0.5, unit_gain=True, counts_per_rev=1024)])
def test_notebook_position_only_ct_is_the_library_filter(nb, kw):
    mine = nb["run_position_only"](0.005, t_final=2.0, **kw)
    vf = controllers.VelocityFilter(nu=kw.get("nu", 0.1), unit_gain=kw.get("unit_gain", False),
                                    error_filter=not kw.get("variant", False),
                                    initialise=kw.get("initialise", True),
                                    counts_per_rev=kw.get("counts_per_rev"))
    lib = s45.run_digital_ct(0.005, velocity_filter=vf, t_final=2.0, dt=0.005)
    np.testing.assert_allclose(mine.tau, lib.tau, atol=1e-8)


@pytest.mark.parametrize("alpha, limit", [(1.0, None), (1.0, 1.5), (0.9, 1.5), (0.0, 1.5)])
def test_notebook_pi_loop_is_the_library_pi(nb, alpha, limit):
    mine = nb["run_motor"](alpha, limit, t_final=3.0)
    lib = digital.simulate_dc_motor_pi(u_limit=limit, alpha=alpha, t_final=3.0, substeps=20)
    np.testing.assert_allclose(mine.omega, lib.omega, atol=1e-12)
    np.testing.assert_allclose(mine.v, lib.v, atol=1e-12)
    np.testing.assert_allclose(mine.t, lib.t)


def test_linearised_boundary_separates_decay_from_growth():
    """Just inside T = 2/kv the z = -1 mode decays, just outside it grows (the nonlinear arm)."""
    inside = s45.run_digital_ct(0.095, t_final=20.0)
    outside = s45.run_digital_ct(0.105, t_final=20.0)
    assert inside.ok and inside.max_error(10.0) < 0.002
    assert not outside.ok and "diverged" in outside.status


def test_multirate_inner_loop_costs_accuracy_monotonically():
    errs = [s45.run_digital_ct(0.005, inner_every=m).max_error(2.0) for m in (1, 5, 20)]
    assert errs[0] < errs[1] < errs[2] < 0.01


# ---------------------------------------------------------------------------
# Stability map
# ---------------------------------------------------------------------------
def worst_errors(Ts, omega_n, t_final=10.0):
    """The stability map of the notebook, computed here with the library's law: worst |e| over
    the second half of each run, inf where the run diverged."""
    return np.array([[r.max_error(t_final / 2) if r.ok else np.inf
                      for r in (s45.run_digital_ct(T, omega_n=w, t_final=t_final, dt=s45.default_step(T))
                                for w in omega_n)] for T in Ts])


def test_stability_map_matches_one_over_omega_n():
    Ts = np.array([0.02, 0.05, 0.2])
    w = np.array([2.0, 10.0, 40.0])          # boundaries 500, 100, 25 ms
    np.testing.assert_allclose([digital.largest_stable_period(x * x, 2 * x) for x in w], 1 / w)
    worst = worst_errors(Ts, w, t_final=6.0)
    np.testing.assert_array_equal(np.isinf(worst), Ts[:, None] > 1 / w[None, :])


def test_full_stability_map_agrees_with_the_linear_boundary():
    """The notebook's 20 x 20 claim (under nbval it runs 10 x 10): every cell more than 5 % from
    T = 1/omega_n behaves as the linearised loop predicts."""
    Ts, w = np.geomspace(0.005, 0.2, 20), np.geomspace(2.0, 80.0, 20)
    start = time.perf_counter()
    diverged = np.isinf(worst_errors(Ts, w))
    print(f"20 x 20 map: {time.perf_counter() - start:.2f} s")
    ratio = Ts[:, None] * w[None, :]
    below, above = ratio < 0.95, ratio > 1.05
    assert below.sum() + above.sum() > 300
    assert not diverged[below].any() and diverged[above].all()


# ---------------------------------------------------------------------------
# Encoders and velocity estimates
# ---------------------------------------------------------------------------
def test_encoder_record_quantises_and_is_reproducible():
    rec = s45.encoder_record(1024, 0.005)
    levels = rec.q_measured / rec.step
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)
    assert np.abs(rec.q_measured - rec.q).max() <= rec.step / 2 + 1e-12
    noisy = s45.encoder_record(1024, 0.005, noise_counts=2.0)
    assert np.abs(noisy.q_measured - noisy.q).max() > rec.step
    np.testing.assert_array_equal(noisy.q_measured, s45.encoder_record(1024, 0.005, 2.0).q_measured)
    np.testing.assert_allclose(rec.qd, 0.1 * np.pi * np.cos(np.pi * rec.t))
    with pytest.raises(ValueError, match="whole number"):
        s45.encoder_record(100.5)


def test_velocity_estimates_on_a_fine_encoder():
    rec = s45.encoder_record(2 ** 24, 0.005)
    est, info = s45.estimate_velocities(rec, nu=0.1)
    keep = rec.t >= 0.1
    # printed filter: 11 % too fast everywhere, so its error is ~ 0.111 |qd|
    ratio = np.abs(est["filtered"][keep] - rec.qd[keep]).max() / (0.1 * np.pi)
    assert ratio == pytest.approx(1 / 0.9 - 1, abs=0.01)
    unit, _ = s45.estimate_velocities(rec, nu=0.1, unit_gain=True)
    assert info["rms"]["filtered"] > 5 * np.sqrt(np.mean((unit["filtered"][keep] - rec.qd[keep]) ** 2))
    assert info["dc_gain"] == pytest.approx(1 / 0.9)


def test_alpha_beta_beats_the_difference_on_a_coarse_noisy_encoder():
    rec = s45.encoder_record(1024, 0.005, noise_counts=0.5)
    est, info = s45.estimate_velocities(rec)
    assert info["rms"]["alpha-beta"] < 0.2 * info["rms"]["difference"]
    np.testing.assert_allclose(est["difference"], digital.difference_velocity(rec.q_measured, 0.005))
    a, b = digital.alpha_beta_from_tracking_index(info["tracking_index"])
    assert (a, b) == (info["alpha"], info["beta"])


def test_velocity_filter_gain_and_lag_match_the_frequency_response():
    """The notebook's sympy result (gain 1/(1 - nu), lag T(1 + nu)/(2(1 - nu))) against H(e^{jwT})."""
    nu_v, T_v, w = 0.3, 0.01, 0.5
    zz = np.exp(1j * w * T_v)
    H = (1 - 1 / zz) / (T_v * (1 - nu_v / zz))
    assert abs(H / (1j * w)) == pytest.approx(1 / (1 - nu_v), rel=1e-3)
    assert -np.angle(H / (1j * w)) / w == pytest.approx(T_v * (1 + nu_v) / (2 * (1 - nu_v)), rel=1e-3)


# ---------------------------------------------------------------------------
# Example 4.5-1b
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("x0", [None, [0.3, -0.2, 0.0, 0.0]])
def test_uninitialised_first_torque_equals_the_simulator(arm, x0):
    """The notebook's kick: memories at zero give v_0 = q_0/T, ev_0 = e_0/T at k = 0."""
    vf = controllers.VelocityFilter(nu=0.1, initialise=False)
    res = s45.run_digital_ct(0.005, velocity_filter=vf, t_final=0.1, x0=x0)
    q0 = np.zeros(2) if x0 is None else np.array(x0[:2])
    q_d, _, qdd_d = (np.ravel(a) for a in setups.sinusoid_441()(0.0))
    e0 = q_d - q0
    kick = arm.M(q0) @ (qdd_d + 100 * e0 + 20 * e0 / 0.005) + arm.N(q0, q0 / 0.005)
    np.testing.assert_allclose(res.tau[0], kick, rtol=1e-9)


@pytest.mark.parametrize("Ts, unit_gain", [(0.005, False), (0.005, True), (0.02, False)])
def test_qdot_variant_error_formula_matches_simulation(nb, Ts, unit_gain):
    vf = controllers.VelocityFilter(nu=0.1, error_filter=False, unit_gain=unit_gain)
    res = s45.run_digital_ct(Ts, velocity_filter=vf, dt=0.005)
    assert res.max_error(5.0) == pytest.approx(nb["qdot_variant_error"](Ts, unit_gain=unit_gain), rel=0.05)


def test_two_filters_beat_the_variant():
    book = s45.run_digital_ct(0.005, velocity_filter=controllers.VelocityFilter(0.1), dt=0.005)
    variant = s45.run_digital_ct(0.005, velocity_filter=controllers.VelocityFilter(0.1, error_filter=False), dt=0.005)
    assert variant.max_error(5.0) > 20 * book.max_error(5.0)


# ---------------------------------------------------------------------------
# Digital PID
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("T, N", [(0.001, 10.0), (0.01, 10.0), (0.05, 3.0), (0.1, 20.0)])
def test_tustin_agrees_with_python_control(T, N):
    import control

    def monic(tf):
        num, den = (np.atleast_1d(np.squeeze(x)).astype(float) for x in (tf.num[0][0], tf.den[0][0]))
        return num / den[0], den / den[0]

    ours = monic(digital.pid_discrete(100.0, 0.2, 0.2, N, T))
    theirs = monic(control.sample_system(digital.pid_continuous(100.0, 0.2, 0.2, N), T, method="tustin"))
    assert len(ours[0]) == len(ours[1]) == 3
    for a, b in zip(ours, theirs):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_difference_equations_equal_the_transfer_function():
    import control

    e = np.random.default_rng(7).standard_normal(300)
    pid = digital.DigitalPID(**s45.OUTER_PID, T=0.01)
    y_diff = np.array([float(pid.update(x)) for x in e])
    y_tf = np.ravel(control.forced_response(digital.pid_discrete(**s45.OUTER_PID, T=0.01),
                                            np.arange(e.size) * 0.01, e).outputs)
    np.testing.assert_allclose(y_diff, y_tf, rtol=1e-9, atol=1e-9 * np.abs(y_tf).max())


@pytest.mark.parametrize("T", [0.002, 0.02, 0.08])
def test_blt_frequency_warping(T):
    """K(e^{jwT}) = K^c(j (2/T) tan(wT/2)): the defining property of the bilinear transform."""
    w = np.geomspace(0.1, 0.99 * np.pi / T, 50)
    _, Kz = s45.pid_frequency_response(**s45.OUTER_PID, T=T, omega=w)
    Kc_warped, _ = s45.pid_frequency_response(**s45.OUTER_PID, T=T, omega=2 / T * np.tan(w * T / 2))
    np.testing.assert_allclose(Kz, Kc_warped, rtol=1e-9)


# ---------------------------------------------------------------------------
# Anti-windup: Example 4.5-2
# ---------------------------------------------------------------------------
def test_difference_equation_of_example_452_is_what_digital_pi_runs():
    """v_k = alpha v_{k-1} + k e_k + k(-1 + T/T_I) e_{k-1} + (1 - alpha) u_{k-1}, the notebook's reading."""
    k, T, T_I, alpha = 3.318, 0.05, 1.0, 0.7
    pi = digital.DigitalPI(k, T_I, T, limits=1.5, alpha=alpha)
    e = np.random.default_rng(3).uniform(-1, 1, 60)
    v_prev = u_prev = e_prev = 0.0
    for e_k in e:
        u = float(pi.update(e_k))
        v = alpha * v_prev + k * e_k + k * (-1 + T / T_I) * e_prev + (1 - alpha) * u_prev
        assert v == pytest.approx(float(pi.v), abs=1e-12)
        v_prev, u_prev, e_prev = v, min(max(v, -1.5), 1.5), e_k
        assert u == pytest.approx(u_prev)


def test_example_452_cases(nb):
    run = nb["run_motor"]
    cases = {"no limit": run(substeps=50), "limit, α = 1": run(1.0, 1.5, substeps=50),
             "limit, α = 0.9": run(0.9, 1.5, substeps=50), "limit, α = 0": run(0.0, 1.5, substeps=50)}
    assert cases["limit, α = 1"].overshoot() == pytest.approx(10.8, abs=0.05)
    assert cases["limit, α = 0.9"].overshoot() == 0.0
    assert cases["limit, α = 0"].settling_time() > cases["limit, α = 0.9"].settling_time()
    assert all(np.abs(r.u).max() <= 1.5 + 1e-12 for label, r in cases.items() if "limit," in label)


# ---------------------------------------------------------------------------
# Anti-windup on the robot
# ---------------------------------------------------------------------------
def random_state(rng):
    return rng.uniform(-1.5, 1.5, 2), rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)


def realised(model, q, qd, qdd_d, tau):
    """The outer-loop signal a torque realises, v = M^-1 (tau - N) - qdd_d (the notebook's v-bar)."""
    return np.linalg.solve(model.M(q), tau - model.N(q, qd)) - qdd_d


def right_box(model, q, qd, qdd_d, tau_max):
    """Problem 4.5-4 (a), written here independently of the library."""
    Minv = np.linalg.inv(model.M(q))
    c = -Minv @ model.N(q, qd) - qdd_d
    h = np.abs(Minv) @ np.broadcast_to(tau_max, (2,))
    return c - h, c + h


def test_right_box_contains_every_feasible_v_and_is_tight(arm):
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, qd, qdd = random_state(rng)
        lim = rng.uniform(10, 60, 2)
        low, high = right_box(arm, q, qd, qdd, lim)
        taus = rng.uniform(-1, 1, (200, 2)) * lim
        vs = np.array([realised(arm, q, qd, qdd, t) for t in taus])
        assert np.all(vs >= low - 1e-9) and np.all(vs <= high + 1e-9)
        corners = np.array([realised(arm, q, qd, qdd, sg * lim)
                            for sg in ([1, 1], [1, -1], [-1, -1], [-1, 1])])
        np.testing.assert_allclose(corners.min(axis=0), low, atol=1e-9)   # touches each face
        np.testing.assert_allclose(corners.max(axis=0), high, atol=1e-9)


def test_realised_outer_loop_inverts_computed_torque(arm):
    rng = np.random.default_rng(5)
    q, qd, qdd = random_state(rng)
    v = rng.uniform(-50, 50, 2)
    tau = arm.M(q) @ (qdd + v) + arm.N(q, qd)
    np.testing.assert_allclose(realised(arm, q, qd, qdd, tau), v, atol=1e-10)


@pytest.mark.parametrize("scheme, anti_windup", [("none", False), ("conditional", True)])
def test_notebook_windup_law_is_the_library_pid(nb, scheme, anti_windup):
    p = s45.ROBOT_WINDUP
    mine = nb["run_windup"](scheme, t_final=0.6)
    ctl = controllers.digital_computed_torque(setups.planar_arm(), p["kp"], p["kv"], ki=p["ki"], anti_windup=anti_windup)
    lib = ctlib.simulate(setups.planar_arm(), ctl, setups.sinusoid_441(), 0.6, dt=p["Ts"], Ts=p["Ts"],
                         tau_max=p["tau_max"])
    np.testing.assert_allclose(mine.q, lib.q, atol=1e-9)
    np.testing.assert_allclose(mine.tau, lib.tau, atol=1e-7)


@pytest.mark.parametrize("scheme", ["none", "conditional", "box", "box + conditional", "back-calculation"])
def test_every_scheme_is_plain_pid_when_nothing_saturates(nb, scheme):
    p = s45.ROBOT_WINDUP
    a = nb["run_windup"](scheme, tau_max=1e6, t_final=0.3)
    b = nb["run_windup"]("none", tau_max=1e6, t_final=0.3)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)
    assert p["tau_max"] == 35.0


def test_robot_windup_runs(nb):
    runs = {k: nb["run_windup"](k) for k in ("PD only", "none", "conditional", "box", "box + conditional")}
    assert runs["none"].max_error(1.0) > 1.0
    assert all(runs[k].max_error(1.0) < 1e-3 for k in ("conditional", "box + conditional"))
    assert (s45.settling_time(runs["PD only"]) < s45.settling_time(runs["box + conditional"])
            < s45.settling_time(runs["conditional"]) < s45.settling_time(runs["box"]))
    assert math.isinf(s45.settling_time(runs["none"]))
    for r in runs.values():
        assert np.abs(r.tau).max() <= s45.ROBOT_WINDUP["tau_max"] + 1e-9


def test_settling_time_on_a_built_signal():
    t = np.arange(0, 2.0001, 0.01)
    res = fake_result(t, np.where(t < 0.5, 0.1, 0.001), None, 0.01)
    assert s45.settling_time(res) == pytest.approx(0.5)
    assert s45.settling_time(fake_result(t, np.full(t.size, 0.001), None, 0.01)) == 0.0
    assert math.isinf(s45.settling_time(fake_result(t, np.full(t.size, 0.1), None, 0.01)))


def test_saturated_torque_realises_a_feasible_v_at_the_first_sample(arm):
    """The notebook's figure: the wanted v is inside the box but needs more than 35 N m; sat(tau)
    realises a v on the parallelogram's edge."""
    q = qd = np.zeros(2)
    qdd = np.array([0.0, -np.pi ** 2 * 0.1])
    v_wanted = np.array([2500 * 0.0 + 100 * 0.1 * np.pi, 2500 * 0.1])
    low, high = right_box(arm, q, qd, qdd, 35.0)
    tau_wanted = arm.M(q) @ (qdd + v_wanted) + arm.N(q, qd)
    assert np.all((low <= v_wanted) & (v_wanted <= high)) and np.abs(tau_wanted).max() > 35.0
    v_real = realised(arm, q, qd, qdd, np.clip(tau_wanted, -35.0, 35.0))
    tau = arm.M(q) @ (qdd + v_real) + arm.N(q, qd)
    assert np.all(np.abs(tau) <= 35.0 + 1e-9) and np.isclose(np.abs(tau).max(), 35.0)


# ---------------------------------------------------------------------------
# Dashboards: call update as a slider would; assert on lines and text
# ---------------------------------------------------------------------------
def test_sampling_dashboard():
    update, fig, _ = s45.sampling_dashboard(s45.run_digital_ct)
    text = timed(update)
    assert "inside the unit circle" in text and "stable for T < 100 ms" in text
    ax_e, ax_t = fig.axes[:2]
    t, e2 = ax_e.get_lines()[1].get_data()
    assert t[-1] == pytest.approx(10.0) and abs(e2[0] - 0.1) < 1e-12
    samples = ax_e.get_lines()[3].get_xdata()
    np.testing.assert_allclose(np.diff(samples), 0.02)
    # every control off its default: the lines are a direct run at those values
    text = timed(update, Ts=0.05, omega_n=12.0, inner_every=3, q2_start=0.05, start_moving=True)
    direct = s45.run_digital_ct(0.05, omega_n=12.0, inner_every=3, t_final=10.0,
                                x0=[0.0, 0.05, 0.1 * np.pi, 0.0])
    for j in range(2):
        np.testing.assert_array_equal(ax_e.get_lines()[j].get_ydata(), direct.e[:, j])
        np.testing.assert_array_equal(ax_t.get_lines()[j].get_ydata(), direct.tau[:, j])
    assert "inner loop every 3 sample(s); q(0) = (0, 0.05) rad, moving with the path" in text
    title = ax_e.get_title()                                         # what the panel shows: no slider values
    text = timed(update, Ts=0.1, omega_n=10.0, inner_every=1)
    assert "ON the unit circle" in text and "alternates at 100 %" in text
    at_rest = np.abs(ax_t.get_lines()[1].get_ydata()).max()
    timed(update, Ts=0.1, q2_start=0.1, start_moving=True)          # on the path: a weak excitation
    assert np.abs(np.diff(ax_t.get_lines()[1].get_ydata()[-200:])).max() < 0.2 * at_rest
    assert ax_e.get_title() == title
    text = timed(update, Ts=0.105)
    assert text.startswith("Ts = 105 ms") and "unstable: diverged at t =" in text
    assert ax_e.get_title() == "⚠ unstable: the run diverged (see below)" and ax_e.title.get_color() == "tab:red"
    text = timed(update, Ts=0.05, omega_n=25.0, inner_every=10)
    assert "OUTSIDE" in text and "unstable" in text
    dash = Dashboard(update, fig, **s45.SAMPLING_CONTROLS)
    assert dash.error is None and "linearised eigenvalues" in dash.text


def hand_of(q, a1=1.0, a2=1.0):
    """Base, elbow and hand of the two-link arm at q (rows; x, y in m), written out."""
    q1, q2 = q
    elbow = np.array([a1 * math.cos(q1), a1 * math.sin(q1)])
    return np.array([[0.0, 0.0], elbow, elbow + [a2 * math.cos(q1 + q2), a2 * math.sin(q1 + q2)]])


def drawn(view):
    return np.column_stack(view.links.get_data())


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_sampling_dashboard_plays_the_digital_and_the_continuous_arm():
    update, fig, motion = s45.sampling_dashboard(s45.run_digital_ct, t_final=3.0)
    dash = Dashboard(update, fig, motion=motion, **s45.SAMPLING_CONTROLS)
    dash.widget()
    assert dash.clock.max == 3000                                    # the run's length, in ms
    ax_e, ax_t, ax_arm, ax_hand = fig.axes
    for ax in (ax_arm, ax_hand):
        assert ax.get_aspect() == 1.0 and (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    assert [t.get_text() for t in ax_arm.get_legend().get_texts()] == [
        "continuous computed torque", "digital, Ts from the slider"]
    dash.refresh(Ts=0.1, q2_start=0.05)
    full, frames = dash.full_draws, dash.frames
    dash.clock.value = 1230                                          # a frame: the arm at 1.23 s
    assert dash.frames == frames + 1 and dash.full_draws == full
    x0 = [0.0, 0.05, 0.0, 0.0]
    digital_run = s45.run_digital_ct(0.1, t_final=3.0, x0=x0)
    kp, kv = controllers.critical_gains(10.0)
    smooth = ctlib.simulate(setups.planar_arm(), controllers.computed_torque(setups.planar_arm(), kp, kv),
                            setups.sinusoid_441(), 3.0, dt=0.005, x0=x0)
    ghost, arm_view, ghost_zoom, arm_zoom = motion.views
    for view, run in ((ghost, smooth), (arm_view, digital_run), (ghost_zoom, smooth), (arm_zoom, digital_run)):
        k = np.searchsorted(run.t, 1.23, side="right") - 1
        np.testing.assert_allclose(drawn(view), hand_of(run.q[k]), atol=1e-12)
        assert len(view.trace.get_xdata()) == k + 1
    k = np.searchsorted(digital_run.t, 1.23, side="right") - 1
    np.testing.assert_allclose(np.ravel(arm_view.target.get_data()), hand_of(digital_run.q_desired[k])[-1],
                               atol=1e-12)
    assert not np.allclose(drawn(arm_view), drawn(ghost), atol=1e-3)   # at 100 ms the arms part
    for ax in (ax_e, ax_t):
        assert ax.get_lines()[-1].get_xdata()[0] == pytest.approx(1.23)   # the time marker
    dash.refresh(omega_n=12.0)                                       # a new gain: the same instant
    assert motion.time == pytest.approx(1.23) and dash.clock.value == 1230
    again = s45.run_digital_ct(0.1, omega_n=12.0, t_final=3.0, x0=x0)
    k = np.searchsorted(again.t, 1.23, side="right") - 1
    np.testing.assert_allclose(drawn(arm_view), hand_of(again.q[k]), atol=1e-12)


def test_sampling_dashboard_runs_the_notebook_law(nb):
    update, fig, _ = s45.sampling_dashboard(nb["run_ct"], t_final=2.0)
    timed(update, Ts=0.04, omega_n=8.0, inner_every=2, q2_start=-0.1)
    direct = s45.run_digital_ct(0.04, omega_n=8.0, inner_every=2, t_final=2.0, x0=[0.0, -0.1, 0.0, 0.0])
    np.testing.assert_allclose(fig.axes[0].get_lines()[1].get_ydata(), direct.e[:, 1], atol=1e-12)


def test_encoder_dashboard():
    update, fig = s45.encoder_dashboard()
    text = timed(update)
    assert "RMS velocity error" in text and "DC gain 1.111" in text
    ax_v = fig.axes[0]
    rec = s45.encoder_record(1024, 0.005, 0.0)
    est, _ = s45.estimate_velocities(rec, 0.1)
    np.testing.assert_array_equal(ax_v.get_lines()[2].get_ydata(), est["filtered"])
    text = timed(update, counts_per_rev=65536, noise_counts=1.0, nu=0.5, unit_gain=True, T=0.002)
    assert "DC gain 1.000" in text
    assert ax_v.get_lines()[0].get_xdata()[1] == pytest.approx(0.002)
    rec = s45.encoder_record(65536, 0.002, 1.0)                      # every control off its default
    est, _ = s45.estimate_velocities(rec, 0.5, True)
    for i, name in enumerate(("difference", "filtered", "alpha-beta")):
        np.testing.assert_array_equal(ax_v.get_lines()[1 + i].get_ydata(), est[name])
        np.testing.assert_array_equal(fig.axes[1].get_lines()[i].get_ydata(), est[name] - rec.qd)
    dash = Dashboard(update, fig, **s45.encoder_controls())
    assert dash.error is None
    dash.refresh(counts_per_rev=4096)
    assert dash.error is None and dash.text.startswith("4096 counts/rev (step 1.53 mrad), noise 0 counts")
    assert "counts/rev" not in fig.axes[0].get_title()               # the settings are in the text


def library_position_only(Ts, nu=0.1, unit_gain=False, initialise=True, variant=False,
                          counts_per_rev=None, t_final=10.0):
    vf = controllers.VelocityFilter(nu, unit_gain, not variant, initialise, counts_per_rev)
    return s45.run_digital_ct(Ts, velocity_filter=vf, t_final=t_final, dt=0.005)


def test_position_only_dashboard():
    update, fig = s45.position_only_dashboard(library_position_only, s45.run_digital_ct)
    text = timed(update)
    assert "max |e| for t >= 1 s" in text and "peak |tau| 78.6 N m" in text
    text = timed(update, initialise=False)
    assert "peak |tau| 847.4 N m" in text
    assert "NOT initialised" in fig.axes[0].get_title()
    text = timed(update, velocity_error="variant")
    got = float(text.split("t >= 1 s: ")[1].split(" rad")[0])
    assert got == pytest.approx(0.0061, rel=0.05)
    # every control off its default
    text = timed(update, Ts=0.02, nu=0.5, counts_per_rev=256, velocity_error="variant", initialise=False,
                 unit_gain=True)
    assert "256 counts/rev" in fig.axes[0].get_title() and text.startswith("Ts = 20 ms, ν = 0.5: ")
    direct = library_position_only(0.02, 0.5, True, False, True, 256, t_final=5.0)
    base = s45.run_digital_ct(0.02, t_final=5.0)
    for j in range(2):
        np.testing.assert_array_equal(fig.axes[0].get_lines()[j].get_ydata(), direct.e[:, j])
        np.testing.assert_array_equal(fig.axes[1].get_lines()[j].get_ydata(), direct.tau[:, j])
    np.testing.assert_array_equal(fig.axes[0].get_lines()[2].get_ydata(), base.e[:, 1])
    dash = Dashboard(update, fig, **s45.POSITION_ONLY_CONTROLS)
    assert dash.error is None
    odd = Dashboard(update, fig, **{**s45.POSITION_ONLY_CONTROLS, "velocity_error": ["filter", "bogus"]})
    odd.refresh(velocity_error="bogus")                # a wrong option: a message, not a traceback
    assert isinstance(odd.error, ValueError) and "velocity_error" in odd.text


def test_bode_dashboard():
    update, fig = s45.bode_dashboard()
    text = timed(update)
    assert "T_Id = 0.4 s" in text and "ν = 0.6000" in text
    d_mag = fig.axes[0].get_lines()[1]
    assert d_mag.get_xdata().max() < np.pi / 0.01
    w = d_mag.get_xdata()[10]
    _, Kz = s45.pid_frequency_response(**s45.OUTER_PID, T=0.01, omega=[w])
    assert d_mag.get_ydata()[10] == pytest.approx(20 * np.log10(abs(Kz[0])))
    timed(update, Ts=0.02, N=5.0)                                    # both sliders off their defaults
    d_mag = fig.axes[0].get_lines()[1]
    _, Kz = s45.pid_frequency_response(**{**s45.OUTER_PID, "N": 5.0}, T=0.02, omega=d_mag.get_xdata())
    np.testing.assert_allclose(d_mag.get_ydata(), 20 * np.log10(np.abs(Kz)))
    text = timed(update, Ts=0.05, N=10.0)
    assert "ν < 0" in text
    assert fig.axes[0].get_lines()[2].get_xdata()[0] == pytest.approx(np.pi / 0.05)


def library_motor(alpha=1.0, u_limit=None, t_final=8.0):
    return digital.simulate_dc_motor_pi(u_limit=u_limit, alpha=alpha, t_final=t_final, substeps=20)


def test_pi_antiwindup_dashboard():
    update, fig = s45.pi_antiwindup_dashboard(library_motor)
    text = timed(update)
    assert text.startswith("α = 0.9, |u| <= 1.5 V: overshoot 0.00 %") and "2.41 s" in text
    text = timed(update, alpha=1.0, u_limit=1.5, saturation=True)
    assert text.startswith("α = 1, |u| <= 1.5 V: overshoot 10.84 %")
    u, v = (fig.axes[1].get_lines()[i].get_ydata() for i in (1, 2))   # applied input, controller output
    assert np.abs(u).max() == pytest.approx(1.5) and v.max() > 2.0    # v winds up beyond the limit
    text = timed(update, alpha=0.5, u_limit=2.0, saturation=True)     # both sliders off their defaults
    direct = library_motor(0.5, 2.0)
    np.testing.assert_array_equal(fig.axes[0].get_lines()[1].get_ydata(), direct.omega)
    np.testing.assert_array_equal(fig.axes[1].get_lines()[2].get_ydata(), direct.v)
    text = timed(update, saturation=False)
    assert text.startswith("α = 0.9, no limit: overshoot 0.12 %") and "no limit" in fig.axes[0].get_title()
    np.testing.assert_array_equal(fig.axes[0].get_lines()[1].get_ydata(), library_motor(0.9, None).omega)
    text = timed(update, u_limit=0.9)
    assert "cannot be reached" in text


def test_pi_antiwindup_dashboard_runs_the_notebook_loop(nb):
    update, fig = s45.pi_antiwindup_dashboard(nb["run_motor"])
    timed(update, alpha=0.3, u_limit=1.2)
    np.testing.assert_allclose(fig.axes[0].get_lines()[1].get_ydata(), library_motor(0.3, 1.2).omega, atol=1e-12)


def test_robot_windup_dashboard(nb):
    update, fig, _ = s45.robot_windup_dashboard(nb["run_windup"])
    text = timed(update)
    assert "none: does not settle" in text and "conditional: settles" in text
    e1_none = fig.axes[0].get_lines()[1].get_ydata()
    assert np.abs(e1_none).max() > 0.4
    text = timed(update, ki=30000.0, tau_max=50.0)                    # both sliders off their defaults
    assert text.startswith("ki = 30000, |tau| <= 50 N m: PD only: ") and "ki" not in fig.axes[0].get_title()
    for i, scheme in enumerate(("PD only", "none", "conditional", "box + conditional", "back-calculation")):
        direct = nb["run_windup"](scheme, ki=30000.0, tau_max=50.0, t_final=2.0)
        np.testing.assert_array_equal(fig.axes[0].get_lines()[i].get_ydata(), direct.e[:, 0])
        np.testing.assert_array_equal(fig.axes[2].get_lines()[i].get_ydata(), direct.tau[:, 0])
    lib = ctlib.simulate(setups.planar_arm(), controllers.digital_computed_torque(
        setups.planar_arm(), 2500.0, 100.0, ki=30000.0, anti_windup=True), setups.sinusoid_441(), 2.0,
        dt=0.005, Ts=0.005, tau_max=50.0)
    np.testing.assert_allclose(fig.axes[1].get_lines()[2].get_ydata(), lib.e[:, 1], atol=1e-9)
    text = timed(update, ki=0.0, tau_max=100.0)
    assert text.count("settles (|e| < 0.01 rad)") == 5
    dash = Dashboard(update, fig, **{**s45.ROBOT_WINDUP_CONTROLS, "ki": (20000.0, 0.0, 400000.0, 2000.0)})
    dash.refresh(ki=300000.0, tau_max=35.0)            # beyond the notebook's slider: a message on the figure
    assert "unstable even without limits: k_i = 300000 >= k_p k_v = 250000" in dash.text
    assert fig.axes[0].title.get_color() == "tab:red"
    dash.refresh(ki=20000.0)                           # a good value clears the warning
    assert dash.error is None and fig.axes[0].title.get_color() == "black"


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_robot_windup_dashboard_plays_the_arm_with_and_without_anti_windup(nb):
    update, fig, motion = s45.robot_windup_dashboard(nb["run_windup"])
    dash = Dashboard(update, fig, motion=motion, **s45.ROBOT_WINDUP_CONTROLS)
    dash.widget()
    *time_axes, ax_arm = fig.axes
    assert len(time_axes) == 3 and dash.clock.max == 2000
    assert ax_arm.get_aspect() == 1.0 and (ax_arm.get_xlabel(), ax_arm.get_ylabel()) == ("x (m)", "y (m)")
    assert [t.get_text() for t in ax_arm.get_legend().get_texts()] == ["no anti-windup", "conditional integration"]
    dash.refresh(ki=30000.0, tau_max=50.0)
    full, frames = dash.full_draws, dash.frames
    dash.clock.value = 800
    assert dash.frames == frames + 1 and dash.full_draws == full
    arm = setups.planar_arm()
    none = nb["run_windup"]("none", ki=30000.0, tau_max=50.0, t_final=2.0)
    conditional = ctlib.simulate(arm, controllers.digital_computed_torque(
        arm, 2500.0, 100.0, ki=30000.0, anti_windup=True), setups.sinusoid_441(), 2.0,
        dt=0.005, Ts=0.005, tau_max=50.0)                            # the library's law
    for view, run in zip(motion.views, (none, conditional)):
        k = np.searchsorted(run.t, 0.8, side="right") - 1
        np.testing.assert_allclose(drawn(view), hand_of(run.q[k]), atol=1e-8)
    np.testing.assert_allclose(np.ravel(motion.views[0].target.get_data()), hand_of(none.q_desired[k])[-1],
                               atol=1e-12)
    for ax in time_axes:
        assert ax.get_lines()[-1].get_xdata()[0] == pytest.approx(0.8)
    dash.refresh(tau_max=35.0)                                       # a new limit: the same instant
    assert motion.time == pytest.approx(0.8) and dash.clock.value == 800
    again = nb["run_windup"]("none", ki=30000.0, tau_max=35.0, t_final=2.0)
    np.testing.assert_allclose(drawn(motion.views[0]), hand_of(again.q[k]), atol=1e-12)


# ---------------------------------------------------------------------------
# Exercises
# ---------------------------------------------------------------------------
def test_checks_are_found_by_ctlib_exercises():
    for n in range(1, 5):
        assert getattr(ctlib.exercises, f"check_4_5_{n}") is getattr(s45, f"check_4_5_{n}")


@pytest.mark.parametrize("check", [s45.check_4_5_1, s45.check_4_5_2, s45.check_4_5_3, s45.check_4_5_4])
def test_placeholders_are_not_done(check, capsys):
    assert check() is None
    out = capsys.readouterr().out
    assert "not done yet" in out and out.count("\n") == 1          # one line


def problem_451_answers(arm, period=1.0):
    p = s45.PROBLEM_4_5_1
    ref = setups.sinusoid_441(period=period)

    def run(vf):
        ctl = controllers.digital_computed_torque(arm, 100.0, 20.0, velocity_filter=vf)
        return ctlib.simulate(arm, ctl, ref, p["t_final"], dt=p["dt"], Ts=p["Ts"])

    res = run(controllers.VelocityFilter(0.1))
    return (res, arm.fk(res.q), run(controllers.VelocityFilter(0.1, initialise=False)).peak_torque(),
            run(controllers.VelocityFilter(0.1, error_filter=False)).max_error(2.0))


def test_check_4_5_1(arm, capsys):
    res, xy, peak, var = problem_451_answers(arm)
    assert s45.check_4_5_1(res, xy, peak, var)
    wrong, wrong_xy, _, _ = problem_451_answers(arm, period=2.0)
    assert not s45.check_4_5_1(wrong, wrong_xy, peak, var)
    out = capsys.readouterr().out
    assert "desired path should be 0.1 sin(2 pi t / 1 s)" in out
    assert not s45.check_4_5_1(res, xy[:, ::-1], 2 * peak, 3 * var)
    out = capsys.readouterr().out
    assert "does not match the forward kinematics" in out and "not the peak torque" in out
    assert "not the variant's error" in out
    assert f"{peak:.4g}" not in out and f"{var:.3g}" not in out       # hints, never the values
    assert s45.check_4_5_1(res, xy, peak, None) is None                 # a part left: None, not False
    assert "not done yet: replace the placeholder None by the error of part (c)" in capsys.readouterr().out


G_BOOK = setups.planar_arm().jit.G


def pd_gravity_law(t, q, qd, q_d, qd_d, qdd_d, p):
    return p[1] * (qd_d - qd) + p[0] * (q_d - q) + G_BOOK(q)


def pd_no_gravity(t, q, qd, q_d, qd_d, qdd_d, p):
    return p[1] * (qd_d - qd) + p[0] * (q_d - q)


def test_check_4_5_2(capsys):
    right = {10: 0.017, 25: 0.006, 50: 0.003}       # 17 ms works and 18 ms fails, as the issue measured
    arm = setups.planar_arm()
    lam = max(np.linalg.eigvalsh(np.linalg.inv(arm.M([0.0, q2]))).max() for q2 in np.linspace(-0.1, 0.1, 21))
    predicted = {w: digital.largest_stable_period(lam * w * w, lam * 2 * w) for w in (10.0, 25.0, 50.0)}
    assert predicted[10.0] == pytest.approx((3 - np.sqrt(8)) / 10, rel=1e-9)    # 2 mu_min / kv
    assert s45.check_4_5_2(pd_gravity_law, right, predicted)
    capsys.readouterr()
    assert not s45.check_4_5_2(pd_gravity_law, {**right, 10: 0.018, 50: 0.002}, {w: 1 / w for w in (10, 25, 50)})
    out = capsys.readouterr().out
    assert "ωn = 10: at your period the worst error is not below 0.1 rad" in out
    assert "ωn = 50: the next longer period on the grid works too" in out
    assert "largest eigenvalue of M^-1" in out
    assert "17 ms" not in out and "3 ms" not in out                     # hints, never the values
    assert not s45.check_4_5_2(pd_no_gravity, right, predicted)
    out = capsys.readouterr().out
    assert "G(q)" in out and "get the law right first" in out


def test_check_4_5_3(capsys):
    def right(arm, q, qd, q_k, qd_k, qdd_d, qdd_d_k, tau_d):
        M = arm.M(q)
        Delta = np.linalg.solve(M, M - arm.M(q_k))
        d = (np.linalg.solve(M, tau_d + arm.N(q, qd) - arm.N(q_k, qd_k)) + Delta @ qdd_d_k
             + qdd_d - qdd_d_k)
        return Delta, d

    def book_d(arm, q, qd, q_k, qd_k, qdd_d, qdd_d_k, tau_d):       # misses qdd_d - qdd_d_k
        Delta, d = right(arm, q, qd, q_k, qd_k, qdd_d, qdd_d_k, tau_d)
        return Delta, d - (qdd_d - qdd_d_k)

    def wrong_sign(arm, *args):
        Delta, d = right(arm, *args)
        return -Delta, d

    def broken(*args):
        raise RuntimeError("oops")

    assert s45.check_4_5_3(right)
    capsys.readouterr()
    assert not s45.check_4_5_3(book_d)
    assert "differs from -(I - Delta) s_k + d" in capsys.readouterr().out
    assert not s45.check_4_5_3(wrong_sign)
    assert "Delta is off" in capsys.readouterr().out
    assert not s45.check_4_5_3(broken)
    assert "raised RuntimeError: oops" in capsys.readouterr().out


def test_check_4_5_4(arm, capsys):
    def no_abs(model, q, qd, qdd_d, tau_max):
        Minv = np.linalg.inv(model.M(q))
        c = -Minv @ model.N(q, qd) - qdd_d
        h = np.abs(Minv @ np.broadcast_to(tau_max, (2,)))
        return c - h, c + h

    assert s45.check_4_5_4(right_box, True, False)     # the wanted v is in the box, its torque is not feasible
    capsys.readouterr()
    assert not s45.check_4_5_4(no_abs, False, True)
    out = capsys.readouterr().out
    assert "not the tightest per-joint box" in out
    assert "(b) no: compare each v_i" in out and "(c) no: compute tau" in out
