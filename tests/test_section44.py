"""Tests of ctlib.section44: the motor and shaft plants, figures, dashboards and checks.

Numbers are checked against independent computations (closed-form solutions,
python-control, numpy roots, ctlib's built-in laws of Table 4.4.1 run by the
compiled simulator), never against the module's own output.  The laws the
notebook writes are repeated here as NB_LAWS (same code), so the dashboards
are tested with what the notebook passes them.
"""
import inspect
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
from ctlib.controllers import Controller  # noqa: E402
from ctlib.course import dashboards, motion, setups  # noqa: E402

ARM = setups.example("4.4-1").arm
inverse_dynamics, G_of = ARM.jit.inverse_dynamics, ARM.jit.G


def pd_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    kp, kv = p[0], p[1]
    return inverse_dynamics(q, qd, qdd_d + kv * (qd_d - qd) + kp * (q_d - q))


def pid_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
    kp, kv, ki = p[0], p[1], p[2]
    deps[:] = q_d - q
    return inverse_dynamics(q, qd, qdd_d + kv * (qd_d - qd) + kp * (q_d - q) + ki * eps)


def approximate_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    kp, kv = p[0], p[1]
    return inverse_dynamics(q_d, qd_d, qdd_d + kv * (qd_d - qd) + kp * (q_d - q))


def pd_plus_gravity(t, q, qd, q_d, qd_d, qdd_d, p):
    kp, kv = p[0], p[1]
    return kv * (qd_d - qd) + kp * (q_d - q) + G_of(q)


def classical_pd(t, q, qd, q_d, qd_d, qdd_d, p):
    kp, kv = p[0], p[1]
    return kv * (qd_d - qd) + kp * (q_d - q)


def classical_pid(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
    kp, kv, ki = p[0], p[1], p[2]
    deps[:] = q_d - q
    return kv * (qd_d - qd) + kp * (q_d - q) + ki * eps


NB_LAWS = {"PD CT": (pd_computed_torque, 0), "PID CT": (pid_computed_torque, 2),
           "approximate CT": (approximate_computed_torque, 0), "PD-gravity": (pd_plus_gravity, 0),
           "classical PD": (classical_pd, 0), "classical PID": (classical_pid, 2)}


def builtin(name, model, kp, kv, ki):
    """ctlib's own law for each head-to-head entry (independent of the notebook's)."""
    if name == "approximate CT":
        def numpy_law(t, q, qd, q_d, qd_d, qdd_d, p):       # M(q_d) a + N(q_d, qd_d), in numpy
            a = qdd_d + kv * (qd_d - qd) + kp * (q_d - q)
            return model.M(q_d) @ a + model.N(q_d, qd_d)
        return numpy_law
    return {"PD CT": lambda: ctl.computed_torque(model, kp, kv),
            "PID CT": lambda: ctl.computed_torque(model, kp, kv, ki),
            "PD-gravity": lambda: ctl.pd_gravity(model, kp, kv),
            "classical PD": lambda: ctl.independent_joint(kp, kv),
            "classical PID": lambda: ctl.independent_joint(kp, kv, ki)}[name]()


@pytest.fixture(scope="module")
def arm():
    return ARM


@pytest.fixture(scope="module")
def ref():
    return setups.example("4.4-1").reference


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt
    plt.close("all")


# ---------------------------------------------------------------------------
# Set-up and laws
# ---------------------------------------------------------------------------
def test_setup_is_example_441(arm, ref):
    ex = setups.example("4.4-1")
    assert ex.gains == ctl.critical_gains(10.0) == (100.0, 20.0)
    assert ex.arm is setups.planar_arm() and ex.reference is setups.sinusoid_441()
    assert np.allclose(ref(0.5)[0], [0.1, 0.0]) and np.allclose(ex.x0, 0.0)
    ex2 = setups.example("4.4-2")
    assert ex2.arm is ex.arm and ex2.gains == (100.0, 20.0, 500.0) and ex2.extra["tau_d"] == (1.0, 1.0)


def test_polar_arm_mass_matrix():
    pm = s44.polar_arm_model()
    m = pm["m1"] + pm["m2"]
    assert sp.simplify(pm["M"] - sp.diag(m * pm["q"][1] ** 2, m)) == sp.zeros(2, 2)
    assert not hasattr(s44, "polar_error_dynamics")          # the answer of Problem 4.4-13 is not handed out


def test_notebook_laws_equal_the_builtin_laws(arm, ref):
    rng = np.random.default_rng(3)
    kp, kv, ki = 100.0, 20.0, 50.0
    p = np.array([kp, kv, ki])
    for _ in range(5):
        q, qd, qr, qdr, qddr, eps = rng.uniform(-1, 1, (6, 2))
        r = (qr, qdr, qddr)
        for name, (law, n_state) in NB_LAWS.items():
            mine = Controller(law, p, state=n_state).torque(0.0, q, qd, r, z=eps if n_state else None)
            other = builtin(name, arm, kp, kv, ki)
            theirs = (other(0.0, q, qd, *r, p) if callable(other) and not isinstance(other, Controller)
                      else other.bind(2).torque(0.0, q, qd, r, z=eps if other.n_state else None))
            assert np.allclose(mine, theirs, rtol=1e-12, atol=1e-12), name


# ---------------------------------------------------------------------------
# What the notebook measures, computed here independently
# ---------------------------------------------------------------------------
def test_classical_pd_settles_at_the_gravity_offset(arm, ref):
    """Classical PD holds the arm against gravity: k_p e = G(q_d - e) at rest (Example 4.4-4)."""
    kp = 2500.0
    for q_d in (np.zeros(2), np.array([0.3, 0.2])):
        e = np.zeros(2)
        for _ in range(50):                                  # fixed point of e = G(q_d - e) / k_p
            e = arm.G(q_d - e) / kp
        assert np.allclose(kp * e, arm.G(q_d - e), rtol=1e-12)
        assert np.all(np.abs(e) < np.array([29.4, 9.8]) / kp)
        r = ctlib.simulate(arm, ctl.independent_joint(kp, 50.0), ctlib.paths.constant(q_d), 6.0)
        assert np.allclose(r.e[-1], e, atol=1e-7)
    r = ctlib.simulate(arm, ctl.independent_joint(kp, 100.0), ref, 6.0)
    assert math.isclose(np.abs(r.tau[:, 1]).max(), 250.0, rel_tol=1e-9)     # k_p e_2(0) at t = 0
    last = r.t >= r.t[-1] - 2.0
    assert np.allclose(r.e[last][:-1].mean(axis=0), arm.G(-e) / kp, rtol=0.02)  # the DC value


def test_lyapunov_decreases_and_balances(arm):
    sp_ = ctlib.paths.constant([0.6, -0.4])
    r = ctlib.simulate(arm, ctl.pd_gravity(arm, 100.0, 20.0), sp_, 3.0)
    V = arm.kinetic_energy(r.q, r.qd) + 0.5 * 100.0 * np.sum(r.e**2, axis=1)      # Theorem 4.4-1, (3)
    assert math.isclose(V[0], 0.5 * 100 * (0.6**2 + 0.4**2))
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    power = 20.0 * np.sum(r.qd**2, axis=1)
    lost = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(r.t))])
    assert np.abs(V[0] - V - lost).max() < 1e-4 * V[0]


# ---------------------------------------------------------------------------
# The plants of Problems 4.4-8..12
# ---------------------------------------------------------------------------
def exact_volts(q, qd, eps, q_d, qd_d, qdd_d, r, motor=s44.Motor()):
    a = qdd_d + 20 * (qd_d - qd) + 100 * (q_d - q)
    tau = (ARM.M(q) + motor.J_m / r**2 * np.eye(2)) @ a + motor.B / r**2 * qd + ARM.N(q, qd)
    return r / motor.K_M * tau


def test_motor_arm_without_motor_is_the_rigid_arm(arm, ref):
    bare = s44.Motor(J_m=0.0, b_m=0.0, k_b=0.0)

    def ct_volts(q, qd, eps, q_d, qd_d, qdd_d, r):
        a = qdd_d + 20 * (qd_d - qd) + 100 * (q_d - q)
        return r / bare.K_M * (arm.M(q) @ a + arm.N(q, qd))

    for r in (1.0, 0.5):
        res = s44.simulate_motor_arm(ct_volts, r=r, t_final=2.0, dt=5e-3, motor=bare)
        sim = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 2.0, dt=5e-3)
        assert np.abs(res.e - sim.e).max() < 1e-9


def test_exact_motor_ct_gives_the_example_441_error():
    for r in (1.0, 0.1, 0.05):
        res = s44.simulate_motor_arm(exact_volts, r=r, t_final=2.0)
        t = res.t
        e2 = 0.1 * (1 + 10 * t) * np.exp(-10 * t)
        assert np.abs(res.e[:, 1] - e2).max() < 1e-6
    m = s44.Motor()
    assert math.isclose(m.B, 0.4) and math.isclose(m.K_M, 0.2)
    assert np.allclose(m.joint_inertia(np.array([1.0, 0.1])), [0.1, 10.0])


def test_motor_arm_obeys_the_geared_equation(arm, ref):
    """(M + J_m/r^2) q'' + (B/r^2) q' + N = (K_M/r) v along a run, from the run's own data."""
    m, r = s44.Motor(), 0.2

    def some_volts(q, qd, eps, q_d, qd_d, qdd_d, r_):
        return np.array([3.0 * np.sin(2 * q_d[0]) + 1.0, -2.0 + q[1]])

    res = s44.simulate_motor_arm(some_volts, r=r, t_final=1.0, dt=1e-3)
    k = np.arange(100, 900, 97)
    for i in k:
        qdd = (res.qd[i + 1] - res.qd[i - 1]) / (2 * 1e-3)
        lhs = (arm.M(res.q[i]) + m.J_m / r**2 * np.eye(2)) @ qdd + m.B / r**2 * res.qd[i] \
            + arm.N(res.q[i], res.qd[i])
        v = some_volts(res.q[i], res.qd[i], None, res.q_desired[i], None, None, r)
        assert np.allclose(lhs, m.K_M / r * v, rtol=1e-3, atol=1e-3)


def test_classical_motor_law_places_the_designed_poles():
    """Massless arm without gravity: each joint is the motor model (4.4.53), a linear loop."""
    import control

    m, r, kp, kv, ki = s44.Motor(), 0.5, 100.0, 20.0, 500.0
    J, B = m.J_m / r**2, m.B / r**2

    def classical(q, qd, eps, q_d, qd_d, qdd_d, r_):
        return r_ / m.K_M * ((J * kv - B) * (qd_d - qd) + J * (kp * (q_d - q) + ki * eps))

    light = setups.planar_arm().with_params(m1=1e-9, m2=1e-9, g=0.0)
    res = s44.simulate_motor_arm(classical, r=r, t_final=2.0, dt=5e-3, arm=light)
    A = np.array([[0, 1, 0], [-kp, -kv, ki], [-1, 0, 0]])
    Bm = np.array([[0, 0], [kp, kv - B / J], [1, 0]])
    sys_ = control.ss(A, Bm, [[1, 0, 0]], [[0, 0]])
    q_d, qd_d, _ = setups.sinusoid_441()(res.t)
    for j in range(2):
        out = control.forced_response(sys_, res.t, np.stack([q_d[:, j], qd_d[:, j]]), X0=[0, 0, 0])
        assert np.abs(res.q[:, j] - out.outputs).max() < 2e-4


def test_motor_arm_rejects_bad_ratios():
    with pytest.raises(ValueError, match="gear ratio"):
        s44.simulate_motor_arm(exact_volts, r=1.5)


def test_flexible_arm_stiff_limit_is_exact_computed_torque():
    res = s44.simulate_flexible_arm(1e6, t_final=0.4, dt=1e-4)
    assert res.ok
    t = res.t
    e2 = 0.1 * (1 + 10 * t) * np.exp(-10 * t)
    e1 = 0.1 * math.pi * t * np.exp(-10 * t)
    assert np.abs(res.e[:, 0] - e1).max() < 1e-4 and np.abs(res.e[:, 1] - e2).max() < 1e-4


def test_flexible_arm_energy_balance(arm, ref):
    """d/dt (arm energy + motor kinetic + spring) = u . th' - b |th' - q'|^2 along the run."""
    k, shaft = 3e3, s44.Shaft()
    res = s44.simulate_flexible_arm(k, t_final=1.0, dt=5e-4)
    assert res.ok
    t, q, qd = res.t, res.q, res.qd
    th, thd = res.z[:, :2], res.z[:, 2:]
    energy = (arm.kinetic_energy(q, qd) + arm.potential_energy(q)
              + 0.5 * shaft.J_m * np.sum(thd**2, 1) + 0.5 * k * np.sum((th - q) ** 2, 1))
    q_d, qd_d, qdd_d = ref(t)
    a = qdd_d + 20.0 * (qd_d - thd) + 100.0 * (q_d - th)
    u = np.einsum("tij,tj->ti", arm.M(th) + shaft.J_m * np.eye(2), a) + arm.N(th, thd)
    power = np.sum(u * thd, 1) - shaft.b * np.sum((thd - qd) ** 2, 1)
    supplied = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    assert np.abs(energy - energy[0] - supplied).max() < 1e-3 * np.abs(supplied).max()


def test_flexible_arm_twist_and_sensor_placement(arm):
    res = s44.simulate_flexible_arm(1e4)
    assert res.ok
    mean_e1 = res.e[res.t >= 1.0, 0].mean()
    assert math.isclose(mean_e1 * 1e4, float(arm.G(np.zeros(2))[0]), rel_tol=0.2)
    assert not s44.simulate_flexible_arm(1e3, sensor="link").ok
    for k in (30.0, 300.0, 3e3, 3e4):
        assert s44.flexible_joint_poles(k, 1.0).real.max() < 0
        assert s44.flexible_joint_poles(k, 1.0, sensor="link").real.max() > 0
    poles = s44.flexible_joint_poles(1e7, 1.0)
    assert np.allclose(np.sort(np.abs(poles))[:2], [10.0, 10.0], rtol=0.05)


# ---------------------------------------------------------------------------
# Figures and dashboards
# ---------------------------------------------------------------------------
def _inside(fig, legend_owner):
    """True when a legend's box overlaps the plotting area of an axes of ``fig``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    r = canvas.get_renderer()
    boxes = [leg.get_window_extent(r) for leg in legend_owner]
    return any(b.overlaps(ax.get_window_extent(r)) for b in boxes for ax in fig.axes)


def test_figure_runs(arm, ref):
    r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 20.0), ref, 2.0)
    fig = s44.figure_runs({"a": r, "b": r}, title="t")
    assert len(fig.axes) == 4
    x, y = fig.axes[0].get_lines()[1].get_data()
    assert np.allclose(y, r.e[:, 1]) and fig.axes[2].get_ylabel() == "torque (N m)"
    assert not _inside(fig, [ax.get_legend() for ax in fig.axes if ax.get_legend()])
    fig = s44.figure_runs({"a": r}, what=("q", "e", "tau"), after=1.0)
    x, y = fig.axes[1].get_lines()[0].get_data()
    assert x[0] >= 1.0 and np.allclose(y, r.e[r.t >= 1.0, 0])
    assert not _inside(fig, [ax.get_legend() for ax in fig.axes if ax.get_legend()])


def test_routh_dashboard_moves_every_slider(arm, ref):
    dash = s44.routh_dashboard(pid_computed_torque)
    assert dash.error is None, dash.text
    assert dash.text.startswith("stable: k_i = 500 < k_p k_v = 2000")
    ax_e, ax_r = dash.fig.axes
    for change in ({}, {"ki": 3000.0}, {"kp": 60.0}, {"kv": 35.0}, {"ki": 700.0, "kv": 8.0}):
        dash.refresh(**change)
        assert dash.error is None, dash.text
        kp, kv, ki = (dash.values[k] for k in ("kp", "kv", "ki"))
        direct = ctlib.simulate(arm, ctl.computed_torque(arm, kp, kv, ki), ref, 10.0, dt=5e-3, tau_d=[1.0, 1.0])
        for i in range(2):
            t, e = ax_e.get_lines()[i].get_data()
            assert np.allclose(e, direct.e[:, i], atol=1e-12), (change, i)
        re, im = ax_r.get_lines()[0].get_data()
        roots = np.roots([1, kv, kp, ki])
        assert np.allclose(np.sort(re), np.sort(roots.real)) and np.allclose(np.sort(im), np.sort(roots.imag))
        word = "stable" if ki < kp * kv else "unstable"
        assert dash.text.startswith(word + ":"), dash.text
        title = "stable: k_i < k_p k_v" if ki < kp * kv else "⚠ unstable: k_i > k_p k_v"   # no numbers: those
        assert ax_e.get_title() in (title, title + ", the run diverged (see below)")      # are in the text
    dash.refresh(kp=100.0, kv=20.0, ki=2000.0)
    assert dash.text.startswith("marginal") and ax_e.get_title() == "⚠ marginal: k_i = k_p k_v"
    dash.refresh(kp=100.0, kv=20.0, ki=3000.0)
    t, e2 = ax_e.get_lines()[1].get_data()
    assert np.abs(e2[t >= t[-1] - 1]).max() > 10 * np.abs(e2[(t >= 1) & (t <= 2)]).max()
    print(f"routh dashboard: {1e3 * np.median(dash.times[1:]):.1f} ms per update")


def head_to_head_direct(arm, ref, name, omega_n=10.0, ki=500.0, payload=0.0, friction=False,
                        disturbance=0.0, torque_limit=s44.NO_LIMIT, dt=2.5e-3):
    f = 0.1 if friction else 0.0
    plant = arm.with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)
    kp, kv = omega_n**2, 2 * omega_n
    law = builtin(name, arm, kp, kv, ki)
    jit = not callable(law) or isinstance(law, Controller)
    return ctlib.simulate(plant, law, ref, 10.0, dt=dt, tau_d=[disturbance] * 2 if disturbance else None,
                          tau_max=None if torque_limit >= s44.NO_LIMIT else torque_limit,
                          jit=jit if name != "approximate CT" else False)


#: The head-to-head draws every DRAWN-th sample of its runs (lines and arms: every 5 ms).
DRAWN = 2


def _check_plotted(dash, direct, after=0.5):
    ax_e, ax_t = dash.fig.axes[:2]
    for i in range(2):
        _, e = ax_e.get_lines()[i].get_data()
        _, tau = ax_t.get_lines()[i].get_data()
        assert np.allclose(e, np.maximum(np.abs(direct.e[::DRAWN, i]), s44.E_FLOOR), rtol=1e-7, atol=1e-12)
        assert np.allclose(tau, direct.tau[::DRAWN, i], rtol=1e-7, atol=1e-9)
    lo, hi = ax_t.get_ylim()
    late = direct.tau[direct.t >= after]
    assert lo <= late.min() and hi >= late.max()              # every later torque is on the axis


def test_head_to_head_every_controller_and_slider(arm, ref):
    dash = s44.head_to_head_dashboard(NB_LAWS)
    assert dash.error is None, dash.text
    assert "peak |tau| = 78.8 N m" in dash.text
    lo, hi = dash.fig.axes[1].get_ylim()
    assert hi < 78.8                                           # the t = 0 kick does not set the axis
    assert dash.fig.axes[0].get_yscale() == "log"
    for name in NB_LAWS:
        dash.refresh(controller=name)
        assert dash.error is None, dash.text
        _check_plotted(dash, head_to_head_direct(arm, ref, name))
    moves = [dict(controller="PID CT", omega_n=25.0), dict(controller="PID CT", ki=900.0),
             dict(controller="PD CT", payload=1.0), dict(controller="PD-gravity", friction=True),
             dict(controller="classical PD", disturbance=2.0),
             dict(controller="classical PID", omega_n=50.0, ki=1000.0, torque_limit=35.0)]
    for move in moves:
        dash.refresh(**move)
        assert dash.error is None, dash.text
        values = {k: v for k, v in dash.values.items() if k not in ("controller", "compare_with")}
        _check_plotted(dash, head_to_head_direct(arm, ref, dash.values["controller"], **values))
        dash.refresh(omega_n=10.0, ki=500.0, payload=0.0, friction=False, disturbance=0.0,
                     torque_limit=s44.NO_LIMIT)
    print(f"head-to-head dashboard: {1e3 * np.median(dash.times[1:]):.1f} ms per update")


def _step(dashboard):
    """The RK4 step a dashboard runs at (its ``dt`` default)."""
    return inspect.signature(dashboard).parameters["dt"].default


def _numbers(r, after=2.0):
    return np.array([r.max_error(), r.max_error(after), r.rms_error(after), r.peak_torque()])


def test_routh_dashboard_step_gives_the_numbers_of_1_ms(arm, ref):
    dt = _step(s44.routh_dashboard)
    for kp, kv, ki in ((10.0, 2.0, 0.0), (100.0, 20.0, 500.0), (100.0, 20.0, 1800.0), (400.0, 2.0, 500.0),
                       (400.0, 60.0, 6000.0), (10.0, 60.0, 100.0)):
        fine, coarse = (ctlib.simulate(arm, ctl.computed_torque(arm, kp, kv, ki), ref, 10.0, dt=h, tau_d=[1.0, 1.0])
                        for h in (1e-3, dt))
        assert fine.ok and coarse.ok
        assert np.allclose(_numbers(coarse, 9.0), _numbers(fine, 9.0), rtol=2e-3), (kp, kv, ki)


def test_head_to_head_step_gives_the_numbers_of_1_ms(arm, ref):
    dt = _step(s44.head_to_head_dashboard)
    assert DRAWN * dt == pytest.approx(5e-3)                 # lines and arms drawn every 5 ms
    cases = (dict(), dict(omega_n=60.0), dict(omega_n=60.0, friction=True), dict(omega_n=2.0, friction=True),
             dict(payload=3.0, disturbance=5.0), dict(omega_n=50.0, ki=1000.0, torque_limit=35.0))
    for name in ("PD CT", "PID CT", "PD-gravity", "classical PD", "classical PID"):
        for case in cases:
            fine, coarse = (head_to_head_direct(arm, ref, name, dt=h, **case) for h in (1e-3, dt))
            assert fine.ok == coarse.ok, (name, case)
            if fine.ok:
                assert np.allclose(_numbers(coarse), _numbers(fine), rtol=2e-3, atol=1e-7), (name, case)
    # what the notebook says after the dashboard (omega_n = 10), at the dashboard's step
    hand = lambda r, q: motion.joint_points(arm, q)[:, -1, :2]        # noqa: E731
    r = head_to_head_direct(arm, ref, "PD-gravity", dt=dt)
    assert np.hypot(*(hand(r, r.q) - hand(r, r.q_desired)).T).max() == pytest.approx(0.17, abs=0.005)  # 17 cm
    r = head_to_head_direct(arm, ref, "classical PD", dt=dt)
    assert r.e[r.t >= 2.0, 0].mean() == pytest.approx(0.28, abs=0.005)                         # sags 0.28 rad
    r = head_to_head_direct(arm, ref, "PID CT", payload=1.0, dt=dt)
    assert np.hypot(*(hand(r, r.q) - hand(r, r.q_desired)).T)[r.t >= 5.0].max() < 0.02        # within 2 cm


def test_head_to_head_flags_and_limits():
    dash = s44.head_to_head_dashboard(NB_LAWS)
    ax_e = dash.fig.axes[0]
    assert ax_e.get_title() == "PD CT vs PD-gravity"              # the title names the laws, the text the gains
    assert "omega_n = 10 rad/s (k_p = 100, k_v = 20)" in dash.refresh(omega_n=10.0)
    text = dash.refresh(controller="PID CT", ki=2500.0)
    assert "unstable: k_i = 2500 >= k_p k_v = 2000 (Routh, 4.4.42)" in text
    assert ax_e.get_title() == "⚠ PID CT: unstable by Routh (see below)"
    text = dash.refresh(controller="classical PID", ki=500.0)
    assert "Routh (4.4.62)" in text and "k_v k_p / J = 400.8" in text
    dash.refresh(controller="classical PID", ki=1000.0, omega_n=50.0, torque_limit=35.0)
    _, tau = dash.fig.axes[1].get_lines()[0].get_data()
    assert np.abs(tau).max() == pytest.approx(35.0)
    limits = [line for line in dash.fig.axes[1].get_lines() if line.get_linestyle() == "--" and line.get_color() == "0.5"]
    assert len(limits) == 2 and all(line.get_visible() for line in limits)
    assert sorted(line.get_ydata()[0] for line in limits) == [-35.0, 35.0]
    text = dash.refresh(controller="PID CT", omega_n=2.0, ki=5000.0, torque_limit=200.0)
    assert "diverged at t =" in text and dash.error is None
    assert ax_e.get_title() == "⚠ PID CT: unstable by Routh, the run diverged (see below)"


def test_head_to_head_standard_case_timing():
    dash = s44.head_to_head_dashboard(NB_LAWS)
    for _ in range(3):
        dash.refresh(controller="PD CT")
    for name in NB_LAWS:
        start = time.perf_counter()
        dash.update(controller=name)
        print(f"  {name}: {1e3 * (time.perf_counter() - start):.1f} ms")


def _arm_view(dash, name):
    """The arm view of the law ``name`` (by its legend label)."""
    view, = [v for v in dash.motion.views if v.links.get_label() == name]
    return view


def test_head_to_head_compares_two_laws(arm, ref):
    dash = s44.head_to_head_dashboard(NB_LAWS)
    assert dash.values["compare_with"] == "PD-gravity" and "compared with PD-gravity" in dash.text
    ax_e, ax_t = dash.fig.axes[:2]
    for move in ({}, dict(compare_with="classical PD", payload=1.0), dict(controller="PID CT", compare_with="PD CT")):
        dash.refresh(**move)
        values = {k: v for k, v in dash.values.items() if k not in ("controller", "compare_with")}
        direct = head_to_head_direct(arm, ref, dash.values["compare_with"], **values)
        for i in range(2):                                       # the compared law's lines: 2 and 3
            assert np.allclose(ax_e.get_lines()[2 + i].get_ydata(), np.maximum(np.abs(direct.e[::DRAWN, i]), s44.E_FLOOR),
                               rtol=1e-7, atol=1e-12)
            assert np.allclose(ax_t.get_lines()[2 + i].get_ydata(), direct.tau[::DRAWN, i], rtol=1e-7, atol=1e-9)
        labels = [t.get_text() for t in dash.fig.axes[2].get_legend().get_texts()]
        assert labels == [dash.values["controller"], dash.values["compare_with"]]      # the arms' legend
    dash.refresh(compare_with="none", payload=0.0)
    assert "compared with" not in dash.text and len(ax_e.get_lines()[2].get_xdata()) == 0
    assert [t.get_text() for t in dash.fig.axes[2].get_legend().get_texts()] == ["PID CT"]


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_head_to_head_plays_both_arms_as_a_direct_run(arm, ref):
    dash = s44.head_to_head_dashboard(NB_LAWS)
    dash.widget()
    assert dash.motion is not None and len(dash.motion.views) == 2 and dash.clock.max == 10000
    full, blits, frames = dash.full_draws, dash.blits, dash.frames
    dash.clock.value = 2500
    assert dash.frames == frames + 1 and (dash.full_draws, dash.blits) == (full, blits)   # a frame, nothing else
    for name in ("PD CT", "PD-gravity"):
        direct = head_to_head_direct(arm, ref, name)
        t, q = direct.t[::DRAWN], direct.q[::DRAWN]
        k = np.searchsorted(t, 2.5, side="right") - 1
        view = _arm_view(dash, name)
        assert np.allclose(view.t, t)
        assert np.allclose(np.array(view.links.get_data()).T, motion.joint_points(arm, q[k])[:, :2], atol=1e-9)
        assert np.allclose(np.array(view.trace.get_data()).T, motion.joint_points(arm, q[: k + 1])[:, -1, :2],
                           atol=1e-9)
    x, y = _arm_view(dash, "PD CT").target.get_data()
    assert np.allclose([x[0], y[0]], np.asarray(arm.fk(ref(t[k])[0]))[:2], atol=1e-9)   # the desired hand
    assert [line.get_xdata()[0] for line in dash.motion.marker.lines] == [pytest.approx(2.5)] * 2
    assert all(line.axes in dash.fig.axes[:2] for line in dash.motion.marker.lines)
    sag = np.hypot(*(np.array(_arm_view(dash, "PD-gravity").links.get_data())[:, -1]
                     - np.array(_arm_view(dash, "PD CT").links.get_data())[:, -1]))
    assert sag > 0.02                                     # the two hands are visibly apart (m)


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_head_to_head_gain_change_keeps_the_time(arm, ref):
    dash = s44.head_to_head_dashboard(NB_LAWS)
    dash.widget()
    dash.clock.value = 4000
    dash.refresh(omega_n=25.0)
    assert dash.motion.time == pytest.approx(4.0) and dash.clock.value == 4000
    direct = head_to_head_direct(arm, ref, "PD-gravity", omega_n=25.0)
    k = np.searchsorted(direct.t[::DRAWN], 4.0, side="right") - 1
    assert np.allclose(np.array(_arm_view(dash, "PD-gravity").links.get_data()).T,
                       motion.joint_points(arm, direct.q[::DRAWN][k])[:, :2], atol=1e-9)
    assert [line.get_xdata()[0] for line in dash.motion.marker.lines] == [pytest.approx(4.0)] * 2


@pytest.fixture(scope="module")
def puma_setup():
    return setups.example("4.4-PUMA")


@pytest.fixture(scope="module")
def puma_law(puma_setup):
    """The notebook's PUMA law (same code)."""
    M_puma, N_puma = puma_setup.arm.jit.M, puma_setup.arm.jit.N

    def puma_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
        kp, kv = p[0], p[1]
        return M_puma(q) @ (qdd_d + kv * (qd_d - qd) + kp * (q_d - q)) + N_puma(q, qd)

    return puma_computed_torque


def puma_direct(ex, omega_n=10.0, start_error=0.1):
    """ctlib's built-in computed torque on the PUMA set-up (independent of the notebook's law)."""
    kp, kv = omega_n**2, 2 * omega_n
    x0 = np.r_[ex.reference(0.0)[0] - start_error * (np.arange(6) < 3), np.zeros(6)]
    return ctlib.simulate(ex.arm, ctl.computed_torque(ex.arm, kp, kv), ex.reference, ex.t_final, dt=ex.dt, x0=x0)


def test_puma_setup_is_a_rest_to_rest_quintic(puma_setup):
    ex = puma_setup
    assert ex.arm.n == 6 and ex.t_final == 4.0
    for t, q in ((0.0, np.zeros(6)), (2.0, ex.extra["via"]), (4.0, np.zeros(6))):
        q_d, qd_d, qdd_d = ex.reference(t)
        assert np.allclose(q_d, q) and np.allclose(qd_d, 0.0) and np.allclose(qdd_d, 0.0)
    assert np.allclose(ex.x0, np.r_[-0.1, -0.1, -0.1, np.zeros(9)])
    assert np.allclose(ex.extra["via"][3:], 0.0)                     # the wrist is held at 0


def test_puma_dashboard_plots_a_direct_run(puma_setup, puma_law):
    dash = s44.puma_dashboard(puma_law)
    assert dash.error is None, dash.text
    ax_arm, ax_e, ax_t = dash.fig.axes
    assert hasattr(ax_arm, "zaxis") and ax_arm.get_xlim() == ax_arm.get_ylim() == ax_arm.get_zlim() == (-0.9, 0.9)
    assert (ax_arm.get_xlabel(), ax_arm.get_ylabel(), ax_arm.get_zlabel()) == ("x (m)", "y (m)", "z (m)")
    for move in ({}, dict(omega_n=25.0), dict(start_error=0.3), dict(omega_n=3.0)):
        dash.refresh(**move)
        assert dash.error is None, dash.text
        assert ax_e.get_title() == "joints 1-3" and f"omega_n = {dash.values['omega_n']:g} rad/s (k_p" in dash.text
        direct = puma_direct(puma_setup, **dash.values)
        for i in range(3):
            assert np.allclose(ax_e.get_lines()[i].get_ydata(), direct.e[:, i], atol=1e-9), (move, i)
            assert np.allclose(ax_t.get_lines()[i].get_ydata(), direct.tau[:, i], rtol=1e-7, atol=1e-7), (move, i)
        lo, hi = ax_t.get_ylim()
        late = direct.tau[direct.t >= 0.5, :3]
        assert lo <= late.min() and hi >= late.max()                 # every later torque is on the axis
        view, = dash.motion.views
        assert np.allclose(view.points, motion.joint_points(puma_setup.arm, direct.q), atol=1e-9)
        assert np.allclose(view.desired, motion.joint_points(puma_setup.arm, direct.q_desired)[:, -1], atol=1e-12)
    print(f"PUMA dashboard: {1e3 * np.median(dash.times[1:]):.1f} ms per update")


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_puma_dashboard_plays_the_arm_in_3d(puma_setup, puma_law):
    dash = s44.puma_dashboard(puma_law)
    dash.widget()
    assert dash.clock.max == 4000
    full, blits, frames = dash.full_draws, dash.blits, dash.frames
    dash.clock.value = 1300
    assert dash.frames == frames + 1 and (dash.full_draws, dash.blits) == (full, blits)   # a frame, nothing else
    direct = puma_direct(puma_setup)
    k = np.searchsorted(direct.t, 1.3, side="right") - 1
    view, = dash.motion.views
    drawn = np.array(view.links.get_data_3d()).T
    assert np.allclose(drawn, motion.joint_points(puma_setup.arm, direct.q[k]), atol=1e-9)
    hand_d = np.asarray(puma_setup.arm.fk(puma_setup.reference(direct.t[k])[0]))[:3, 3]
    assert np.allclose(np.array(view.target.get_data_3d()).ravel(), hand_d, atol=1e-9)
    assert len(view.trace.get_data_3d()[0]) == k + 1
    assert [line.get_xdata()[0] for line in dash.motion.marker.lines] == [pytest.approx(1.3)] * 2
    dash.refresh(omega_n=4.0)                                         # a gain change keeps the time
    assert dash.motion.time == pytest.approx(1.3) and dash.clock.value == 1300
    slow = puma_direct(puma_setup, omega_n=4.0)
    assert np.allclose(np.array(view.links.get_data_3d()).T, motion.joint_points(puma_setup.arm, slow.q[k]),
                       atol=1e-9)


# ---------------------------------------------------------------------------
# Exercise checks
# ---------------------------------------------------------------------------
ALL_CHECKS = [getattr(s44, f"check_4_4_{k}") for k in range(1, 14)]


@pytest.mark.parametrize("check", ALL_CHECKS, ids=lambda f: f.__name__)
def test_placeholders_print_one_line(check, capsys):
    assert check() is None                     # no bare False under the cell
    out = capsys.readouterr().out
    assert "not done yet" in out and out.count("\n") == 1


def test_checks_are_found_by_ctlib_exercises():
    assert ctlib.exercises.check_4_4_7 is s44.check_4_4_7


def test_check_4_4_1(capsys):
    w, kp, kv = sp.symbols("omega k_p k_v", positive=True)
    assert s44.check_4_4_1(1 / (kp + w**2) ** 2, sp.sqrt(kp), 1 / kp, 1 / kv)
    capsys.readouterr()
    assert not s44.check_4_4_1(1 / (kp + w**2), sp.sqrt(kp), 1 / kp, 2 / kv)
    out = capsys.readouterr().out
    assert "sup_sH is not the Bode peak" in out and "|H(jw)|^2 at critical damping is not right" in out
    assert "0.25" not in out and "1/k_v" not in out           # a hint, not the answer
    assert not s44.check_4_4_1(1 / (kp + w**2) ** 2, kp, 1 / kp + w, 1 / kv)
    out = capsys.readouterr().out
    assert "peak frequency of |jwH| is not right" in out and "unknown symbol(s) ['omega']" in out


def test_check_4_4_2(arm, ref, capsys):
    r = ctlib.simulate(arm, ctl.computed_torque(arm, 100.0, 10.0), ref, 3.0)
    right = dict(zeta=0.5, min_e1=r.e[:, 0].min(), min_e2=r.e[:, 1].min())
    assert s44.check_4_4_2(right)
    capsys.readouterr()
    formula = -0.1 * math.exp(-0.5 * math.pi / math.sqrt(0.75))
    assert not s44.check_4_4_2(dict(right, min_e1=formula))    # the e_2 formula does not give e_1
    out = capsys.readouterr().out
    assert "min_e1" in out and "does not agree" in out and f"{r.e[:, 0].min():.4g}" not in out
    assert not s44.check_4_4_2(dict(zeta=1.0, min_e1=0.0, min_e2=0.0))
    assert "not underdamped" in capsys.readouterr().out


def test_check_4_4_3(capsys):
    s, J, B, kp, kv, ki = sp.symbols("s J B k_p k_v k_i", positive=True)
    delta = J * s**3 + (B + kv) * s**2 + kp * s + ki
    entry = ((B + kv) * kp - J * ki) / (B + kv)
    assert s44.check_4_4_3(delta, entry, (B + kv) * kp / J)
    assert s44.check_4_4_3(delta / J, entry, sp.Lt(ki, (B + kv) * kp / J))
    capsys.readouterr()
    assert not s44.check_4_4_3(J * s**3 + kv * s**2 + kp * s + ki, kp - J * ki / kv, kv * kp / J)
    out = capsys.readouterr().out
    assert "Delta_1 is not" in out and "s^1 entry is not right" in out and "bound is not right" in out
    assert "B + k_v" not in out and "(B + kv)" not in out      # hints, not the answers


def test_check_4_4_4_to_7_hint_without_our_numbers(arm, ref, capsys):
    pick = [(5.0, {"m2": 2.0})]
    vals = {w: ctlib.simulate(arm, ctl.computed_torque(arm, *ctl.critical_gains(w)), ref, 10.0,
                              plant_changes=pick).max_error(5.0) for w in (10, 25)}
    assert s44.check_4_4_4(dict(vals, larger_gains_help=True))
    capsys.readouterr()
    assert not s44.check_4_4_4({10: 0.5, 25: vals[25], "larger_gains_help": False})
    out = capsys.readouterr().out
    assert "not within 3 %" in out and f"{vals[10]:.4g}" not in out and "should be" not in out
    pd = ctlib.simulate(arm, ctl.computed_torque(arm, 100, 20), ref, 10.0, plant_changes=pick)
    pid = ctlib.simulate(arm, ctl.computed_torque(arm, 100, 20, 500), ref, 10.0, plant_changes=pick)
    assert s44.check_4_4_5({"PD": pd.max_error(8.0), "PID": pid.max_error(8.0), "integral_helps": True})
    assert not s44.check_4_4_5({"PD": pd.max_error(8.0)})
    assert "missing ['PID']" in capsys.readouterr().out
    plant = ctlib.arms.two_link_planar(fv=0.1, fd=0.1)
    model = plant.with_params(fv1=0, fv2=0, fd1=0, fd2=0)
    fr = {w: ctlib.simulate(plant, ctl.computed_torque(model, *ctl.critical_gains(w)), ref,
                            10.0).max_error(2.0) for w in (10, 30)}
    assert s44.check_4_4_6(dict(fr, larger_gains_help=True))
    pid = ctlib.simulate(plant, ctl.computed_torque(model, 100, 20, 500), ref, 10.0).max_error(2.0)
    assert s44.check_4_4_7({"PD": fr[10], "PID": pid, "integral_removes_it": False})
    capsys.readouterr()
    assert not s44.check_4_4_7({"PD": fr[10], "PID": pid, "integral_removes_it": True})
    out = capsys.readouterr().out
    assert "look again" in out and "False" not in out


def test_check_4_4_8(arm, capsys):
    motor, r = s44.Motor(), 0.1

    def arm_only(q, qd, eps, q_d, qd_d, qdd_d, r_):
        a = qdd_d + 20 * (qd_d - qd) + 100 * (q_d - q)
        return r_ / motor.K_M * (arm.M(q) @ a + arm.N(q, qd))

    assert s44.check_4_4_8(exact_volts)
    assert not s44.check_4_4_8(arm_only)
    out = capsys.readouterr().out
    assert "you left out the motor terms" in out and "does not die out" in out
    assert not s44.check_4_4_8(lambda *args: exact_volts(*args) / r)
    assert "1/r times too large" in capsys.readouterr().out


def test_check_4_4_9_to_11(capsys):
    m = s44.Motor()

    def law(kind):
        def volts(q, qd, eps, q_d, qd_d, qdd_d, r):
            J, B = m.J_m / r**2, m.B / r**2
            e, ed = q_d - q, qd_d - qd
            a = qdd_d + 20 * ed + 100 * e
            tau = {"arm": lambda: ARM.M(q) @ a + ARM.N(q, qd), "motor": lambda: J * a + B * qd,
                   "classical": lambda: (J * 20 - B) * ed + J * (100 * e + 500 * eps)}[kind]()
            return r / m.K_M * tau
        return volts

    ratios = [1.0, 0.2]
    runs = {k: {r: s44.simulate_motor_arm(law(k), r).max_error(1.0) for r in ratios}
            for k in ("arm", "motor", "classical")}
    assert s44.check_4_4_9(dict(runs["arm"], worse_as_r_decreases=True))
    assert s44.check_4_4_10(dict(runs["motor"], better_as_r_decreases=True))
    assert s44.check_4_4_11(dict(runs["classical"], better_as_r_decreases=True))
    capsys.readouterr()
    assert not s44.check_4_4_10(dict(runs["motor"], better_as_r_decreases=False))
    assert "look again" in capsys.readouterr().out
    assert not s44.check_4_4_9({1.0: 0.1, 0.2: 0.3, "worse_as_r_decreases": True})
    out = capsys.readouterr().out
    assert "not within 3 %" in out and f"{runs['arm'][1.0]:.4g}" not in out


def test_check_4_4_12(capsys):
    vals = {k: float(s44.simulate_flexible_arm(k).e[:, 0][s44.simulate_flexible_arm(k).t >= 1.0].mean())
            for k in (1e3, 1e4)}
    assert s44.check_4_4_12(dict(vals, link_sensing_stable=False))
    capsys.readouterr()
    assert not s44.check_4_4_12(dict(vals, link_sensing_stable=True))
    assert "look again" in capsys.readouterr().out
    assert not s44.check_4_4_12({1e3: 0.294, 1e4: vals[1e4], "link_sensing_stable": False})
    out = capsys.readouterr().out
    assert "k = 1000: mean e_1 = 0.294 rad is not within 3 %" in out and f"{vals[1e3]:.4g}" not in out


def test_check_4_4_13(capsys):
    pm = s44.polar_arm_model()
    M, N, G = pm["M"], pm["N"], pm["G"]
    Minv = M.inv()
    Delta = sp.eye(2) - Minv
    d = Delta * pm["qdd_d"] + Minv * (N - (G - pm["qdd_d"]))
    assert s44.check_4_4_13("c", Delta, d)
    capsys.readouterr()
    assert not s44.check_4_4_13("d", Delta, d)          # classical PD also leaves gravity in d
    out = capsys.readouterr().out
    assert "d differs in entries [0, 0], [1, 0]" in out and "Delta is right" in out
    assert "expected" not in out and "m1" not in out    # no expected matrix printed
    assert not s44.check_4_4_13("c", Delta, sp.Matrix([sp.Symbol("x"), 0]))
    assert "unknown symbol 'x'" in capsys.readouterr().out
    assert not s44.check_4_4_13("z", Delta, d)
    assert "case must be" in capsys.readouterr().out
