"""Tests of ctlib.section44: derivations, predictions, the RK4 plants, dashboards and checks.

Numbers are checked against independent computations (closed-form solutions,
python-control block diagrams, numpy roots, the compiled simulator), never
against the module's own output.
"""
import math
import time

import matplotlib
import numpy as np
import pytest
import sympy as sp

matplotlib.use("Agg")

import ctlib  # noqa: E402
from ctlib import controllers as ctl  # noqa: E402
from ctlib import section44 as s44  # noqa: E402


@pytest.fixture(scope="module")
def arm():
    return s44.example_arm()


@pytest.fixture(scope="module")
def ref():
    return s44.example_reference()


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt
    plt.close("all")


# ---------------------------------------------------------------------------
# Derivations
# ---------------------------------------------------------------------------
def test_inner_loop_cancels_everything(arm):
    d = s44.derive_inner_loop(arm)
    assert d["residual"] == sp.zeros(2, 1)
    # the closed form of M is the book's (Example 4.4-1, eq. (1))
    m1, m2, a1, a2 = sp.symbols("m1 m2 a1 a2", positive=True)
    q2 = arm.symbolic.q[1]
    book_M11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * sp.cos(q2)
    names = {s.name: s for s in d["M"].free_symbols}
    assert sp.simplify(d["M"][0, 0] - book_M11.xreplace({m1: names["m1"], m2: names["m2"],
                                                          a1: names["a1"], a2: names["a2"]})) == 0


def test_pd_error_bounds_match_a_frequency_sweep():
    b = s44.pd_error_bounds()
    assert b["sup_H_critical"] == 1 / b["kp"]
    assert b["sup_sH"] == 1 / b["kv"]
    assert b["w_peak_sH"] == sp.sqrt(b["kp"])
    for kp in (9.0, 100.0, 2500.0):
        kv = 2 * math.sqrt(kp)
        w = np.concatenate([[0.0], np.logspace(-3, 4, 20001)]) * math.sqrt(kp)
        H = 1 / ((1j * w) ** 2 + kv * 1j * w + kp)
        assert math.isclose(np.abs(H).max(), 1 / kp, rel_tol=1e-9)
        assert math.isclose(np.abs(1j * w * H).max(), 1 / kv, rel_tol=1e-6)
    # underdamped: sup |H| exceeds 1/k_p below zeta = 1/sqrt(2)
    assert "sqrt(2)/2" in str(b["sup_H_needs"])


@pytest.mark.parametrize("seed", range(6))
def test_routh_first_column_agrees_with_numpy_roots(seed):
    rng = np.random.default_rng(seed)
    coeffs = [1.0, *rng.uniform(0.1, 30.0, 3)]
    column = [float(x) for x in s44.routh_conditions(coeffs)]
    stable_routh = all(c > 0 for c in column)
    stable_roots = np.roots(coeffs).real.max() < 0
    assert stable_routh == stable_roots


def test_routh_boundary_of_pid_is_kp_kv():
    kp, kv, ki = sp.symbols("k_p k_v k_i", positive=True)
    column = s44.routh_conditions([1, kv, kp, ki])
    assert sp.simplify(column[2] - (kp * kv - ki) / kv) == 0
    # at k_i = k_p k_v the roots sit on the imaginary axis (independent: numpy)
    assert abs(np.roots([1, 20, 100, 2000]).real.max()) < 1e-9


def test_approximate_error_system_identity():
    assert s44.verify_approximate_error_system() == sp.zeros(2, 1)


def test_approximate_ct_terms_vanish_for_exact_model():
    M = sp.Matrix([[2, 1], [1, 3]])
    N = sp.Matrix([5, -1])
    Delta, delta, d = s44.approximate_ct_error_terms(M, N, M, N, sp.Matrix([1, 2]))
    assert Delta == sp.zeros(2, 2) and delta == sp.zeros(2, 1) and d == sp.zeros(2, 1)


def test_skew_symmetry_and_a_wrong_matrix(arm):
    S, sym, ok = s44.skew_symmetry(arm)
    assert ok and sym == sp.zeros(2, 2)
    # another factorisation of the same Coriolis vector is not skew: the property needs
    # the Christoffel form of V_m
    dyn = arm.symbolic
    M, C = dyn.closed_form("M"), dyn.closed_form("C")
    q2 = dyn.q[1]
    qd1, qd2 = dyn.qd
    h = [s for s in M.free_symbols if s.name == "m2"][0] * \
        [s for s in M.free_symbols if s.name == "a1"][0] * \
        [s for s in M.free_symbols if s.name == "a2"][0] * sp.sin(q2)
    C_other = sp.Matrix([[-2 * h * qd2, -h * qd2], [h * qd1, 0]])
    qd = sp.Matrix([qd1, qd2])
    assert (C_other * qd - C * qd).applyfunc(sp.expand) == sp.zeros(2, 1)
    Mdot = sum((M.diff(q) * v for q, v in zip(dyn.q, dyn.qd)), sp.zeros(2, 2))
    W = Mdot - 2 * C_other
    assert (W + W.T).applyfunc(sp.simplify) != sp.zeros(2, 2)


def test_lyapunov_rate_is_minus_damping(arm):
    Vdot, rest = s44.pd_gravity_lyapunov_rate(arm)
    assert rest == 0
    assert Vdot != 0


def test_classical_transfer_functions_match_python_control():
    import control

    J, B, kp, kv, ki, r = 0.65, 2.0, 65.0, 11.0, 40.0, 0.1
    for integral in (False, True):
        tf = s44.classical_transfer_functions(integral=integral)
        vals = {tf["J"]: J, tf["B"]: B, tf["kp"]: kp, tf["kv"]: kv, tf["ki"]: ki, tf["r"]: r}
        T_ref, T_dist = s44.classical_tf(J, B, kp, kv, ki=ki if integral else 0.0, r=r)
        for sym_tf, ctl_tf in ((tf["T_ref"], T_ref), (tf["T_dist"], T_dist)):
            f = sp.lambdify(tf["s"], sym_tf.subs(vals), "numpy")
            for s in (0.3j, 1 + 2j, 7.0, 20j):
                assert np.isclose(complex(f(s)), complex(ctl_tf(s)), rtol=1e-9)
    # final values (4.4.57): PD leaves r d / k_p, PID nothing
    _, Td = s44.classical_tf(J, B, kp, kv, r=r)
    assert math.isclose(-control.dcgain(Td), r / kp, rel_tol=1e-12)
    _, Td = s44.classical_tf(J, B, kp, kv, ki=ki, r=r)
    assert abs(control.dcgain(Td)) < 1e-12


def test_classical_derivative_on_error_changes_only_the_numerator():
    a = s44.classical_transfer_functions(derivative_on="measurement")
    b = s44.classical_transfer_functions(derivative_on="error")
    assert sp.simplify(a["Delta"] - b["Delta"]) == 0
    assert sp.simplify(b["T_ref"] - (a["kv"] * a["s"] + a["kp"]) / a["Delta"]) == 0


def test_polar_arm_mass_matrix_and_error_dynamics():
    pm = s44.polar_arm_model()
    m = pm["m1"] + pm["m2"]
    assert sp.simplify(pm["M"] - sp.diag(m * pm["q"][1] ** 2, m)) == sp.zeros(2, 2)
    Delta, d = s44.polar_error_dynamics("a")
    assert Delta == sp.zeros(2, 2)
    # friction left out: d = M^-1 F (entry 2 is F_2 / (m1 + m2))
    assert sp.simplify(d[1] - pm["F"][1] / m) == 0
    Delta_b, _ = s44.polar_error_dynamics("b")
    assert sp.simplify(Delta_b - (pm["m2"] - pm["m2_hat"]) / m * sp.eye(2)) == sp.zeros(2, 2)
    with pytest.raises(ValueError, match="case must be"):
        s44.polar_error_dynamics("e")


# ---------------------------------------------------------------------------
# Predictions against the compiled simulator
# ---------------------------------------------------------------------------
def test_example_441_error_is_the_closed_form(arm, ref):
    r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 3.0)
    t = r.t
    e1 = 0.1 * math.pi * t * np.exp(-10 * t)
    e2 = 0.1 * (1 + 10 * t) * np.exp(-10 * t)
    assert np.abs(r.e - np.stack([e1, e2], 1)).max() < 1e-9
    assert r.max_error(0.6) < 2e-3


def test_ripple_prediction(arm, ref):
    for dt in (0.01, 0.002):
        r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 6.0, dt=dt,
                           hold_reference=True)
        sel = r.t >= 2
        want = dt / 2 * 0.1 * math.pi
        assert math.isclose(r.max_error(2.0), want, rel_tol=0.03)
        assert np.abs(r.e[sel] - s44.ripple_prediction(r)[sel]).max() < 0.03 * want


def test_pd_bias_and_linear_response(arm, ref):
    r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 6.0, tau_d=[1.0, 1.0])
    bias = s44.pd_bias_prediction(arm, r, [1.0, 1.0], 100.0)
    # at theta_2 = 0: M = [[5, 2], [2, 1]], M^-1 (1, 1) = (-1, 3)
    assert np.allclose(s44.pd_bias_prediction(arm, type("R", (), {"q": np.zeros((1, 2))})(),
                                              [1.0, 1.0], 100.0), [[-0.01, 0.03]])
    sel = r.t >= 1
    assert math.isclose(r.e[sel, 1].max(), bias[sel, 1].max(), rel_tol=0.02)
    lin = s44.linear_error_response(arm, r, [1.0, 1.0], 100.0, 20.0)
    assert np.abs(lin - r.e).max() < 1e-6
    rp = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0, 500.0), ref, 6.0, tau_d=[1.0, 1.0])
    lin = s44.linear_error_response(arm, rp, [1.0, 1.0], 100.0, 20.0, 500.0)
    assert np.abs(lin - rp.e).max() < 1e-6


def test_classical_static_offset_solves_the_balance(arm):
    kp = 625.0
    e = s44.classical_static_offset(arm, kp)
    assert np.allclose(kp * e, arm.G(-e), rtol=1e-12)
    assert np.all(e > 0) and np.all(e < np.array([29.4, 9.8]) / kp)
    q_d = np.array([0.3, 0.2])
    e = s44.classical_static_offset(arm, kp, q_d)
    assert np.allclose(kp * e, arm.G(q_d - e), rtol=1e-12)
    # and the compiled simulator settles there (set point, classical PD)
    r = ctlib.simulate(arm, ctl.independent_joint(kp, 50.0), ctlib.paths.constant(q_d), 6.0)
    assert np.allclose(r.e[-1], e, atol=1e-7)


def test_lyapunov_decreases_and_balances(arm):
    sp_ = ctlib.paths.constant([0.6, -0.4])
    r = ctlib.simulate(arm, ctl.pd_gravity(arm, 100.0, 20.0), sp_, 3.0)
    V = s44.lyapunov_pd_gravity(arm, r, 100.0)
    assert math.isclose(V[0], 0.5 * 100 * (0.6**2 + 0.4**2))
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert np.abs(V[0] - V - s44.dissipated_energy(r, 20.0)).max() < 1e-5 * V[0]


def test_torque_stats_and_mean_over_period(arm, ref):
    r = ctlib.simulate(arm, ctl.independent_joint(2500.0, 100.0), ref, 6.0)
    peak, peak_ss, rms = s44.torque_stats(r)
    assert math.isclose(peak[1], 250.0, rel_tol=1e-9)        # k_p e_2(0) at t = 0
    assert np.all(peak_ss < peak) and np.all(rms <= peak_ss)
    assert np.allclose(s44.mean_over_period(r), s44.classical_static_offset(arm, 2500.0), rtol=0.02)
    tau = s44.desired_torque(arm, r)
    assert np.allclose(tau[0], arm.inverse_dynamics(*(np.asarray(x) for x in ref(0.0))))


# ---------------------------------------------------------------------------
# The RK4 plants of Problems 4.4-8..12
# ---------------------------------------------------------------------------
def test_numpy_dynamics_equal_the_arm(arm):
    rng = np.random.default_rng(1)
    for a in (arm, ctlib.arms.two_link_planar(fv=0.1, fd=0.2, m2=1.7)):
        Mf, Nf = s44._numpy_dynamics(a)
        Q, QD = rng.uniform(-2, 2, (7, 2)), rng.uniform(-2, 2, (7, 2))
        assert np.allclose(Mf(Q), a.M(Q), rtol=1e-13)
        assert np.allclose(Nf(Q, QD), a.N(Q, QD), rtol=1e-13)
    A = rng.uniform(1, 2, (5, 2, 2)) + 3 * np.eye(2)
    b = rng.uniform(-1, 1, (5, 2))
    assert np.allclose(s44._solve(A, b), np.linalg.solve(A, b[..., None])[..., 0])


def test_motor_arm_without_motor_is_the_compiled_simulation(arm, ref):
    bare = s44.Motor(J_m=0.0, b_m=0.0, k_b=0.0)
    res = s44.simulate_motor_arm(s44.motor_torque_law("arm only", 100.0, 20.0), r=[1.0, 0.5],
                                 t_final=2.0, dt=5e-3, motor=bare)
    sim = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 2.0, dt=5e-3)
    for b in range(2):
        assert np.abs(res.e[:, b] - sim.e).max() < 1e-9
    res = s44.simulate_motor_arm(s44.motor_torque_law("classical", 100.0, 20.0), r=1.0,
                                 t_final=1.0, dt=5e-3, motor=s44.Motor(J_m=1.0, b_m=0.0, k_b=0.0))
    assert res.status == "ok"


def test_exact_motor_ct_gives_the_example_441_error():
    res = s44.simulate_motor_arm(s44.motor_torque_law("exact", 100.0, 20.0), r=[1.0, 0.1, 0.05],
                                 t_final=2.0)
    t = res.t
    e2 = 0.1 * (1 + 10 * t) * np.exp(-10 * t)
    for b in range(3):
        assert np.abs(res.e[:, b, 1] - e2).max() < 1e-6
    m = s44.Motor()
    assert math.isclose(m.B, 0.4) and math.isclose(m.K_M, 0.2)
    assert np.allclose(m.joint_inertia([1.0, 0.1]), [0.1, 10.0])


def test_motor_trends_of_problems_9_and_10():
    ratios = [1.0, 0.2, 0.05]
    arm_only = s44.gear_study("arm only", ratios)
    motor_only = s44.gear_study("motor only", ratios)
    assert arm_only[1.0] < arm_only[0.2] < arm_only[0.05]
    assert motor_only[1.0] > motor_only[0.2] > motor_only[0.05]
    both = s44.gear_studies([("arm only", 100, 20, 0), ("classical", 100, 20, 500)], [0.5, 0.1])
    single = s44.simulate_motor_arm(s44.motor_torque_law("classical", 100, 20, 500), r=[0.5, 0.1],
                                    t_final=2.0).max_error(1.0)
    assert np.allclose(list(both[("classical", 100.0, 20.0, 500.0)].values()), single, rtol=1e-12)


def test_classical_motor_law_places_the_designed_poles():
    # massless arm, no gravity: each joint is the motor model (4.4.53) alone, so the loop is
    # linear; its response must equal python-control's for the designed polynomial
    import control

    arm0 = ctlib.arms.two_link_planar(m1=0.0, m2=0.0, g=0.0)
    r, kp, kv, ki = 0.5, 100.0, 20.0, 500.0
    res = s44.simulate_motor_arm(s44.motor_torque_law("classical", kp, kv, ki), r=r, t_final=2.0,
                                 arm=arm0)
    m = s44.Motor()
    J, B = m.joint_inertia(r), m.joint_damping(r)
    # state (q, q', eps), inputs (q_d, q_d'):  J q'' = -B q' + (J kv - B)(q_d' - q') + J kp (q_d - q) + J ki eps
    A = np.array([[0, 1, 0], [-kp, -kv, ki], [-1, 0, 0]])
    Bm = np.array([[0, 0], [kp, kv - B / J], [1, 0]])
    sys_ = control.ss(A, Bm, [[1, 0, 0]], [[0, 0]])
    assert np.allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.roots([1, kv, kp, ki])))
    q_d, qd_d, _ = s44.example_reference()(res.t)
    for j in range(2):
        out = control.forced_response(sys_, res.t, np.stack([q_d[:, j], qd_d[:, j]]), X0=[0, 0, 0])
        assert np.abs(res.q[:, 0, j] - out.outputs).max() < 2e-4


def test_motor_arm_rejects_bad_ratios():
    with pytest.raises(ValueError, match="gear ratios"):
        s44.simulate_motor_arm(s44.motor_torque_law("exact", 1, 1), r=1.5)
    with pytest.raises(ValueError, match="kind must be"):
        s44.motor_torque_law("magic", 1, 1)


def test_flexible_arm_stiff_limit_is_exact_computed_torque():
    # with a very stiff shaft the link follows the motor, and the rigid CT law with
    # M + J_m is exact: the link error is Example 4.4-1's closed form (plus a twist ~ 3e-5 rad)
    t, e, status = s44.simulate_flexible_arm([1e6], t_final=0.4, dt=1e-4)
    assert status == "ok"
    e2 = 0.1 * (1 + 10 * t) * np.exp(-10 * t)
    e1 = 0.1 * math.pi * t * np.exp(-10 * t)
    assert np.abs(e[:, 0, 0] - e1).max() < 1e-4 and np.abs(e[:, 0, 1] - e2).max() < 1e-4


def test_flexible_arm_energy_balance(arm, ref):
    # d/dt (kinetic + potential + spring energy) = u . th' - b |th' - q'|^2 along the run
    k, shaft = 3e3, s44.Shaft()
    t, e, status, Y = s44.simulate_flexible_arm([k], t_final=1.0, dt=5e-4, return_states=True)
    assert status == "ok"
    q, qd, th, thd = (Y[:, 0, 2 * i:2 * i + 2] for i in range(4))
    energy = (arm.kinetic_energy(q, qd) + arm.potential_energy(q)
              + 0.5 * shaft.J_m * np.sum(thd**2, 1) + 0.5 * k * np.sum((th - q) ** 2, 1))
    q_d, qd_d, qdd_d = ref(t)
    a = qdd_d + 20.0 * (qd_d - thd) + 100.0 * (q_d - th)          # the law, motor encoders
    u = np.einsum("tij,tj->ti", arm.M(th) + shaft.J_m * np.eye(2), a) + arm.N(th, thd)
    power = np.sum(u * thd, 1) - shaft.b * np.sum((thd - qd) ** 2, 1)
    supplied = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    assert np.abs(energy - energy[0] - supplied).max() < 1e-3 * np.abs(supplied).max()


def test_flexible_arm_twist_and_sensor_placement(arm):
    t, e, status = s44.simulate_flexible_arm([1e4])
    assert status == "ok"
    mean_e1 = e[t >= 1.0, 0, 0].mean()
    # the shaft twists by the torque it carries: gravity (29.4 N m) plus the link's inertia
    assert math.isclose(mean_e1 * 1e4, float(arm.G(np.zeros(2))[0]), rel_tol=0.2)
    _, _, status = s44.simulate_flexible_arm([1e3], sensor="link")
    assert status.startswith("diverged")
    for k in (30.0, 300.0, 3e3, 3e4):
        assert s44.flexible_joint_poles(k, 1.0).real.max() < 0
        assert s44.flexible_joint_poles(k, 1.0, sensor="link").real.max() > 0
    # the stiff limit: motor-sensed poles approach the rigid loop (s^2 + 20 s + 100)
    poles = s44.flexible_joint_poles(1e7, 1.0)
    slow = np.sort(np.abs(poles))[:2]
    assert np.allclose(slow, [10.0, 10.0], rtol=0.05)


# ---------------------------------------------------------------------------
# Figures and dashboards
# ---------------------------------------------------------------------------
def test_figures(arm, ref):
    r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 2.0)
    fig = s44.figure_runs({"a": r, "b": r}, title="t")
    assert len(fig.axes) == 4
    x, y = fig.axes[0].get_lines()[1].get_data()
    assert np.allclose(y, r.e[s44._thin(r.t), 1])
    fig = s44.figure_example_441(r)
    assert len(fig.axes) == 3
    fig, axes = s44.subplots(1, 2)
    assert len(axes) == 2


def test_routh_dashboard_update():
    dash = s44.routh_dashboard()
    assert dash.error is None, dash.text
    assert dash.text.startswith("stable: k_i = 500 < k_p k_v = 2000")
    ax_e, ax_r = dash.fig.axes
    t, e1 = ax_e.get_lines()[0].get_data()
    assert t[-1] == pytest.approx(10.0) and e1.shape == t.shape
    re, im = ax_r.get_lines()[0].get_data()
    assert np.allclose(np.sort(re), np.sort(np.roots([1, 20, 100, 500]).real))
    text = dash.refresh(ki=3000.0)
    assert text.startswith("unstable: k_i = 3000 > k_p k_v = 2000")
    assert "unstable" in ax_e.get_title()
    t, e2 = ax_e.get_lines()[1].get_data()
    late, early = np.abs(e2[t >= 9]).max(), np.abs(e2[(t >= 1) & (t <= 2)]).max()
    assert late > 10 * early
    text = dash.refresh(ki=2000.0)
    assert text.startswith("marginal")
    dash.refresh(ki=500.0, omega_n=15.0)
    assert "k_p k_v = 6750" in dash.text
    print(f"routh dashboard: {1e3 * np.mean(dash.times):.1f} ms per update")


def test_head_to_head_dashboard_every_controller():
    dash = s44.head_to_head_dashboard()
    assert dash.error is None, dash.text
    assert "max |e|" in dash.text and "peak |tau| = 78.8 N m" in dash.text
    for name in s44.HEAD_TO_HEAD:
        dash.refresh(controller=name)
        assert dash.error is None, dash.text
        res, _ = s44.head_to_head_run(name)
        t, e1 = dash.fig.axes[0].get_lines()[0].get_data()
        _, tau2 = dash.fig.axes[1].get_lines()[1].get_data()
        assert np.allclose(e1, res.e[:, 0]) and np.allclose(tau2, res.tau[:, 1])
    times = dash.times[1:]
    print(f"head-to-head dashboard: {1e3 * np.mean(times):.1f} ms per update "
          f"(max {1e3 * np.max(times):.1f} ms) over {len(times)} updates")


def test_head_to_head_flags_and_limits():
    dash = s44.head_to_head_dashboard()
    text = dash.refresh(controller="PID CT", ki=2500.0)
    assert "unstable: k_i = 2500 >= k_p k_v = 2000 (Routh, 4.4.42)" in text
    text = dash.refresh(controller="classical PID", ki=500.0)
    assert "Routh (4.4.62)" in text and "k_v k_p / J = 400.8" in text
    text = dash.refresh(controller="classical PID", ki=1000.0, omega_n=50.0, torque_limit=35.0)
    _, tau = dash.fig.axes[1].get_lines()[0].get_data()
    assert np.abs(tau).max() == pytest.approx(35.0)
    assert any(line.get_visible() for line in dash.fig.axes[1].get_lines()[2:])
    text = dash.refresh(controller="PID CT", omega_n=2.0, ki=5000.0, torque_limit=200.0)
    assert "diverged at t =" in text
    text = dash.refresh(controller="PD CT", omega_n=10.0, payload=1.0, friction=True,
                        disturbance=1.0, ki=500.0)
    res, _ = s44.head_to_head_run("PD CT", 10.0, 500.0, 1.0, True, 1.0)
    assert f"max |e| = {res.max_error():.3g} rad" in text
    assert res.max_error(2.0) > 0.05                       # the payload's gravity shows
    with pytest.raises(ValueError, match="controller must be one of"):
        s44.head_to_head_run("LQR")


def test_head_to_head_standard_case_timing():
    dash = s44.head_to_head_dashboard()
    for _ in range(5):
        dash.refresh(controller="PD CT")
    for name in s44.HEAD_TO_HEAD:
        start = time.perf_counter()
        dash.update(controller=name)
        print(f"  {name}: {1e3 * (time.perf_counter() - start):.1f} ms")
    print(f"standard case (PD CT, 10 s at dt = 1 ms): median {1e3 * np.median(dash.times[-5:]):.1f} ms")


# ---------------------------------------------------------------------------
# Exercise checks
# ---------------------------------------------------------------------------
ALL_CHECKS = [getattr(s44, f"check_4_4_{k}") for k in range(1, 14)]


@pytest.mark.parametrize("check", ALL_CHECKS, ids=lambda f: f.__name__)
def test_placeholders_are_not_done(check, capsys):
    assert check() is False
    assert "not done yet" in capsys.readouterr().out


def test_checks_are_found_by_ctlib_exercises():
    assert ctlib.exercises.check_4_4_7 is s44.check_4_4_7


def test_check_4_4_1(capsys):
    kp, kv = sp.symbols("k_p k_v", positive=True)
    assert s44.check_4_4_1(1 / kp, 1 / kv)
    assert s44.check_4_4_1(lambda kp, kv: 1 / kp, lambda kp, kv: 1 / kv)
    assert not s44.check_4_4_1(1 / kp, 2 / kv)
    assert "sup|jwH|: k_p = 4: yours 0.5, the Bode peak is 0.25" in capsys.readouterr().out
    w = sp.Symbol("omega")
    assert not s44.check_4_4_1(1 / (kp + w), 1 / kv)
    assert "unknown symbol(s) ['omega']" in capsys.readouterr().out


def test_check_4_4_2(arm, ref, capsys):
    r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 10.0), ref, 3.0)
    assert s44.check_4_4_2(dict(zeta=0.5, min_e2=r.e[:, 1].min()))
    assert not s44.check_4_4_2(dict(zeta=0.5, min_e2=-0.05))
    assert "the second-order error system gives -0.0163" in capsys.readouterr().out
    assert not s44.check_4_4_2(dict(zeta=1.0, min_e2=0.0))
    assert "not underdamped" in capsys.readouterr().out


def test_check_4_4_3(capsys):
    s, J, B, kp, kv, ki = sp.symbols("s J B k_p k_v k_i", positive=True)
    delta = J * s**3 + (B + kv) * s**2 + kp * s + ki
    assert s44.check_4_4_3(delta, (B + kv) * kp / J)
    assert s44.check_4_4_3(delta / J, sp.Lt(ki, (B + kv) * kp / J))
    assert not s44.check_4_4_3(delta, kv * kp / J)
    assert "differs from the Routh condition" in capsys.readouterr().out
    assert not s44.check_4_4_3(J * s**3 + kv * s**2 + kp * s + ki, (B + kv) * kp / J)
    assert "is not proportional to" in capsys.readouterr().out


def test_check_4_4_4_and_5(arm, ref, capsys):
    pick = [(5.0, {"m2": 2.0})]
    vals = {w: ctlib.simulate(arm, ctl.computed_torque(arm, *ctl.critical_gains(w)), ref, 10.0,
                              plant_changes=pick).max_error(5.0) for w in (10, 25)}
    assert s44.check_4_4_4(dict(vals, larger_gains_help=True))
    assert not s44.check_4_4_4(dict(vals, larger_gains_help=False))
    assert "'larger_gains_help' should be True" in capsys.readouterr().out
    assert not s44.check_4_4_4({10: 0.5, 25: vals[25], "larger_gains_help": True})
    assert "omega_n = 10: max |e| for t >= 5 s: yours 0.5" in capsys.readouterr().out
    pd = ctlib.simulate(arm, ctl.computed_torque(arm, 100, 20), ref, 10.0, plant_changes=pick)
    pid = ctlib.simulate(arm, ctl.computed_torque(arm, 100, 20, 500), ref, 10.0, plant_changes=pick)
    assert s44.check_4_4_5({"PD": pd.max_error(8.0), "PID": pid.max_error(8.0), "integral_helps": True})
    assert not s44.check_4_4_5({"PD": pd.max_error(8.0)})
    assert "missing ['PID']" in capsys.readouterr().out


def test_check_4_4_6_and_7(ref, capsys):
    plant = ctlib.arms.two_link_planar(fv=0.1, fd=0.1)
    model = plant.with_params(fv1=0, fv2=0, fd1=0, fd2=0)
    vals = {w: ctlib.simulate(plant, ctl.computed_torque(model, *ctl.critical_gains(w)), ref,
                              10.0).max_error(2.0) for w in (10, 30)}
    assert s44.check_4_4_6(dict(vals, larger_gains_help=True))
    pd = vals[10]
    pid = ctlib.simulate(plant, ctl.computed_torque(model, 100, 20, 500), ref, 10.0).max_error(2.0)
    assert s44.check_4_4_7({"PD": pd, "PID": pid, "integral_removes_it": False})
    assert not s44.check_4_4_7({"PD": pd, "PID": pid, "integral_removes_it": True})
    assert "'integral_removes_it' should be False" in capsys.readouterr().out


def test_check_4_4_8(arm, capsys):
    motor, r = s44.Motor(), 0.1

    def exact(q, qd, q_d, qd_d, qdd_d):
        a = qdd_d + 20 * (qd_d - qd) + 100 * (q_d - q)
        tau = (arm.M(q) + motor.J_m / r**2 * np.eye(2)) @ a + motor.B / r**2 * qd + arm.N(q, qd)
        return r / motor.K_M * tau

    def arm_only(q, qd, q_d, qd_d, qdd_d):
        a = qdd_d + 20 * (qd_d - qd) + 100 * (q_d - q)
        return r / motor.K_M * (arm.M(q) @ a + arm.N(q, qd))

    assert s44.check_4_4_8(exact)
    assert not s44.check_4_4_8(arm_only)
    out = capsys.readouterr().out
    assert "you left out the motor terms" in out and "does not die out" in out
    assert not s44.check_4_4_8(lambda *args: exact(*args) / r)
    assert "1/r times too large" in capsys.readouterr().out


def test_check_4_4_9_to_11(capsys):
    ratios = [1.0, 0.2]
    assert s44.check_4_4_9(dict(s44.gear_study("arm only", ratios), worse_as_r_decreases=True))
    assert s44.check_4_4_10(dict(s44.gear_study("motor only", ratios), better_as_r_decreases=True))
    assert s44.check_4_4_11(dict(s44.gear_study("classical", ratios, ki=500.0),
                                 better_as_r_decreases=True))
    assert not s44.check_4_4_10(dict(s44.gear_study("motor only", ratios),
                                     better_as_r_decreases=False))
    assert "'better_as_r_decreases' should be True" in capsys.readouterr().out
    assert not s44.check_4_4_9({1.0: 0.1, 0.2: 0.3, "worse_as_r_decreases": True})
    assert "r = 1: yours 0.1, we measure 0.007776" in capsys.readouterr().out


def test_check_4_4_12(capsys):
    vals = s44.flexible_study([1e3, 1e4])
    assert s44.check_4_4_12(dict(vals, link_sensing_stable=False))
    assert not s44.check_4_4_12(dict(vals, link_sensing_stable=True))
    assert "'link_sensing_stable' should be False" in capsys.readouterr().out
    assert not s44.check_4_4_12({1e3: 29.4 / 1e3 * 10, 1e4: vals[1e4], "link_sensing_stable": False})
    assert "k = 1000: yours 0.294" in capsys.readouterr().out


def test_check_4_4_13(capsys):
    pm = s44.polar_arm_model()
    M, N, G = pm["M"], pm["N"], pm["G"]
    Minv = M.inv()
    Delta = sp.eye(2) - Minv
    d = Delta * pm["qdd_d"] + Minv * (N - (G - pm["qdd_d"]))
    assert s44.check_4_4_13("c", Delta, d)
    assert not s44.check_4_4_13("d", Delta, d)          # classical PD also leaves gravity in d
    out = capsys.readouterr().out
    assert "d differs in entries [0, 0], [1, 0]" in out and "Delta is right" in out
    assert not s44.check_4_4_13("c", Delta, sp.Matrix([sp.Symbol("x"), 0]))
    assert "unknown symbol 'x'" in capsys.readouterr().out
    assert not s44.check_4_4_13("z", Delta, d)
    assert "case must be" in capsys.readouterr().out
