# test_section46.py - tests of ctlib.section46 (notebook 4.6, optimal outer loop)
"""LQ design of the computed-torque outer loop: gains, margins, dashboards, checks."""
import math
import time

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from scipy.linalg import solve_continuous_are

import ctlib
from ctlib import section46 as s46
from ctlib.course import dashboards, setups
from ctlib.course.dashboards import Dashboard
from ctlib.controllers import lq_gains, lq_gains_riccati

WEIGHTS = [(1.0, 0.0, 1.0), (1e4, 200.0, 1.0), (2.0, 3.0, 5.0), (400.0, 10.0, 0.1)]

# The notebook's two laws, written the same way (p = s46.gain_vector(kp, kv)).
ARM = ctlib.arms.two_link_planar()
inverse_dynamics, G = ARM.jit.inverse_dynamics, ARM.jit.G


def pd_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    Kp, Kv = p[:4].reshape(2, 2), p[4:].reshape(2, 2)
    return inverse_dynamics(q, qd, qdd_d + Kv @ (qd_d - qd) + Kp @ (q_d - q))


def pd_gravity(t, q, qd, q_d, qd_d, qdd_d, p):
    Kp, Kv = p[:4].reshape(2, 2), p[4:].reshape(2, 2)
    return Kp @ (q_d - q) + Kv @ (qd_d - qd) + G(q)


LAWS = {"PD-gravity": pd_gravity, "approximate CT": pd_computed_torque}
REF = setups.sinusoid_441()


def lqr_gains(Qp, Qv, R):
    """(Kp, Kv) from control.lqr on the n-joint double integrator, Q = blockdiag(Qp, Qv)."""
    import control

    n = len(Qp)
    A, B = s46.double_integrator(n)
    K, _, _ = control.lqr(A, B, np.block([[Qp, np.zeros((n, n))], [np.zeros((n, n)), Qv]]), R)
    return K[:, :n], K[:, n:]


def rk4_step_size(kp, kv, t_final=s46.TRADEOFF_T, dt_max=1e-3, max_steps=60000):
    """The notebook's step rule: largest dt = t_final / N with |p| dt <= 1, dt <= dt_max."""
    fastest = float(np.abs(np.roots([1.0, kv, kp])).max())
    n_steps = min(max(math.ceil(t_final / dt_max - 1e-9), math.ceil(t_final * fastest)), max_steps)
    return t_final / n_steps, fastest * t_final / n_steps <= 2.5


@pytest.mark.parametrize("Qp, Qv, R", WEIGHTS + [([1e6, 1e4], [0.0, 50.0], [1.0, 2.0])])
def test_closed_form_and_riccati_equal_control_lqr(Qp, Qv, R):
    Kp_l, Kv_l = lqr_gains(np.diag(np.atleast_1d(Qp)), np.diag(np.atleast_1d(Qv)),
                               np.diag(np.atleast_1d(R)))
    kp, kv = lq_gains(Qp, Qv, R)
    np.testing.assert_allclose(np.diag(np.atleast_1d(kp)), Kp_l, atol=1e-9)
    np.testing.assert_allclose(np.diag(np.atleast_1d(kv)), Kv_l, atol=1e-9)


def test_riccati_gains_of_coupled_weights_equal_control_lqr():
    Qp = np.array([[100.0, 30.0], [30.0, 50.0]])
    for Qv, R in [(10 * np.eye(2), np.eye(2)), (np.diag([1.0, 40.0]), np.eye(2)),
                  (10 * np.eye(2), np.diag([1.0, 4.0]))]:
        Kp_r, Kv_r = lq_gains_riccati(Qp, Qv, R)
        Kp_l, Kv_l = lqr_gains(Qp, Qv, R)
        np.testing.assert_allclose(Kp_r, Kp_l, atol=1e-8)
        np.testing.assert_allclose(Kv_r, Kv_l, atol=1e-8)


def test_phase_margin_formula_equals_control_margin():
    import control

    gm, pm, _, wc = control.margin(control.tf([20.0, 100.0], [1.0, 0.0, 0.0]))
    assert math.isinf(gm)
    assert (pm, wc) == pytest.approx(s46.phase_margin_formula(100.0, 20.0), abs=1e-8)
    # closed form by hand: w_c^2 = (400 + sqrt(160000 + 40000)) / 2
    wc2 = (400 + math.sqrt(2e5)) / 2
    assert wc == pytest.approx(math.sqrt(wc2))
    assert pm == pytest.approx(math.degrees(math.atan(20 * math.sqrt(wc2) / 100)))
    pm_min = math.degrees(math.atan(math.sqrt(2 * (1 + math.sqrt(2)))))
    for kp in (1.0, 100.0, 1e4):
        assert s46.phase_margin_formula(*lq_gains(kp**2, 0.0, 1.0))[0] == pytest.approx(pm_min)


def test_gain_vector():
    np.testing.assert_array_equal(s46.gain_vector(100.0, 20.0), [100, 0, 0, 100, 20, 0, 0, 20])
    np.testing.assert_array_equal(s46.gain_vector([1.0, 2.0], [3.0, 4.0]), [1, 0, 0, 2, 3, 0, 0, 4])
    K = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(s46.gain_vector(K, 2 * K), np.r_[K.ravel(), 2 * K.ravel()])
    with pytest.raises(ValueError, match="kp must be"):
        s46.gain_vector(np.ones((3, 3)), 1.0)


def test_notebook_laws_equal_the_builtin_ones():
    rng = np.random.default_rng(1)
    ct = ctlib.controllers.computed_torque(ARM, [100.0, 50.0], [20.0, 14.0])
    pdg = ctlib.controllers.pd_gravity(ARM, [100.0, 50.0], [20.0, 14.0])
    p = s46.gain_vector([100.0, 50.0], [20.0, 14.0])
    for t in rng.uniform(0, 3, 4):
        q, qd = rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(pd_computed_torque(t, q, qd, *REF(t), p), ct.torque(t, q, qd, REF(t)))
        np.testing.assert_allclose(pd_gravity(t, q, qd, *REF(t), p), pdg.torque(t, q, qd, REF(t)))
    plant = setups.mismatched_arm(1.0, 0.1)
    assert plant.values["m2"] == 2.0 and plant.values["fd1"] == 0.1
    ours = ctlib.simulate(plant, pd_gravity, REF, 0.5, params=p)
    builtin = ctlib.simulate(plant, pdg, REF, 0.5)
    np.testing.assert_allclose(ours.q, builtin.q, atol=1e-10)


def test_every_tradeoff_setting_runs():
    """Corners and middle of the sliders: LQ is stable, so no run may diverge."""
    for Qp in (1.0, 1e4, 1e8):
        for Qv in (1e-2, 1e2, 1e6):
            for R in (1e-3, 1.0, 1e3):
                kp, kv = lq_gains(Qp, Qv, R)
                dt, fine = rk4_step_size(kp, kv)
                res = ctlib.simulate(ARM, pd_computed_torque, REF, s46.TRADEOFF_T, dt=dt,
                                     params=s46.gain_vector(kp, kv))
                assert fine and res.ok, (Qp, Qv, R, res.status)


# --- dashboards --------------------------------------------------------------------------

def timed(update, **params):
    start = time.perf_counter()
    text = update(**params)
    return text, (time.perf_counter() - start) * 1e3


def test_tradeoff_dashboard_plots_the_run_of_each_slider_setting():
    update, fig, controls = s46.tradeoff_dashboard(pd_computed_torque, ARM, rk4_step_size)
    assert set(controls) == {"Qp", "Qv", "R"}
    ax_poles, ax_e, ax_tau = fig.axes
    for params in ({}, {"Qp": 1e6}, {"Qv": 0.01}, {"R": 0.01}, {"R": 100.0},
                   {"Qp": 1e4, "Qv": 1e5, "R": 1e-3}):
        text, ms = timed(update, **params)
        print(f"tradeoff dashboard {params}: {ms:.1f} ms")
        w = {"Qp": 1e4, "Qv": 200.0, "R": 1.0} | params
        kp, kv = lq_gains(w["Qp"], w["Qv"], w["R"])
        dt, _ = rk4_step_size(kp, kv)
        direct = ctlib.simulate(ARM, ctlib.controllers.computed_torque(ARM, kp, kv), REF,
                                s46.TRADEOFF_T, dt=dt)
        k = math.ceil(direct.t.size / s46.PLOT_POINTS)
        for i in range(2):
            np.testing.assert_allclose(ax_e.get_lines()[i].get_xdata(), direct.t[::k])
            np.testing.assert_allclose(ax_e.get_lines()[i].get_ydata(), direct.e[::k, i], atol=1e-9)
            np.testing.assert_allclose(ax_tau.get_lines()[i].get_ydata(), direct.tau[::k, i],
                                       rtol=1e-9, atol=1e-6)
        poles = ax_poles.get_lines()[0]
        got = np.sort_complex(np.asarray(poles.get_xdata()) + 1j * np.asarray(poles.get_ydata()))
        np.testing.assert_allclose(got, np.sort_complex(np.roots([1.0, kv, kp])), atol=1e-9)
        assert f"Kp = {kp:.4g}" in text and "diverged" not in text and "too large" not in text
    text = update()
    assert "Kp = 100, Kv = 20 (ζ = 1.000)" in text and "phase margin 76.3 deg" in text
    assert ax_e.get_lines()[1].get_ydata()[0] == pytest.approx(0.1)      # e_2(0) = 0.1 rad


def test_tradeoff_dashboard_says_step_too_large():
    coarse = lambda kp, kv: rk4_step_size(kp, kv, max_steps=3000)     # dt = 1 ms at most
    update, fig, _ = s46.tradeoff_dashboard(pd_computed_torque, ARM, coarse)
    text = update(Qp=1e4, Qv=1e5, R=1e-3)
    assert "step too large for these gains: diverged at t =" in text      # the details in the text
    assert fig.axes[1].get_title() == "⚠ step too large for these gains (see below)"     # the title constant
    update(Qp=1e4, Qv=2e5, R=1e-3)
    assert fig.axes[1].get_title() == "⚠ step too large for these gains (see below)"


def test_robustness_dashboard_plots_the_runs_of_each_slider_setting():
    update, fig, controls, _ = s46.robustness_dashboard(LAWS)
    assert set(controls) == {"law", "payload", "friction", "kp_hand", "kv_hand", "Qp", "Qv"}
    ax_e, ax_t = fig.axes[:2]
    defaults = dict(law="PD-gravity", payload=1.0, friction=0.1, kp_hand=100.0, kv_hand=6.0,
                    Qp=1e4, Qv=0.0)
    for params in ({}, {"law": "approximate CT"}, {"payload": 0.0}, {"friction": 0.5},
                   {"kp_hand": 400.0}, {"kv_hand": 20.0}, {"Qp": 1e6}, {"Qv": 500.0}):
        text, ms = timed(update, **params)
        print(f"robustness dashboard {params}: {ms:.1f} ms")
        w = defaults | params
        plant = setups.mismatched_arm(w["payload"], w["friction"])
        kp_lq, kv_lq = lq_gains(w["Qp"], w["Qv"], 1.0)
        for j, (kp, kv) in enumerate(((w["kp_hand"], w["kv_hand"]), (kp_lq, kv_lq))):
            if w["law"] == "PD-gravity":
                ctl = ctlib.controllers.pd_gravity(ARM, kp, kv)
            else:
                ctl = ctlib.controllers.approximate_computed_torque(ARM, kp, kv)
            direct = ctlib.simulate(plant, ctl, REF, s46.ROBUST_T, dt=s46.ROBUST_DT)
            np.testing.assert_allclose(ax_e.get_lines()[j].get_ydata(),
                                       np.linalg.norm(direct.e, axis=1), atol=1e-9)
            np.testing.assert_allclose(ax_t.get_lines()[j].get_ydata(),
                                       np.linalg.norm(direct.tau, axis=1), rtol=1e-9, atol=1e-6)
    assert "not LQ gains for any weights: kv^2 = 36 < 2 kp = 200" in update()
    assert "LQ gains for some weights" in update(kp_hand=100.0, kv_hand=20.0)
    assert "Qp =" not in update(kp_hand=625.0, kv_hand=50.0)     # no weights handed out (4.6-2a)


@pytest.mark.parametrize("law", ["PD-gravity", "approximate CT"])
def test_robustness_dashboard_step_gives_the_numbers_of_1_ms(law):
    """ROBUST_DT against 1 ms over the sliders' ranges: max |e| for t >= 2 s and peak |tau| to 0.5 %."""
    gains = [(kp, kv) for kp in (10.0, 100.0, 2500.0) for kv in (0.5, 6.0, 100.0)]
    gains += [lq_gains(Qp, Qv, 1.0) for Qp in (10.0, 1e4, 1e8) for Qv in (0.0, 2000.0)]
    builtin = (ctlib.controllers.pd_gravity if law == "PD-gravity" else
               ctlib.controllers.approximate_computed_torque)
    for payload, friction in ((0.0, 0.0), (1.0, 0.1), (3.0, 1.0), (0.0, 1.0)):
        plant = setups.mismatched_arm(payload, friction)
        for kp, kv in gains:
            fine, coarse = (ctlib.simulate(plant, builtin(ARM, kp, kv), REF, s46.ROBUST_T, dt=dt)
                            for dt in (1e-3, s46.ROBUST_DT))
            assert fine.ok and coarse.ok
            np.testing.assert_allclose([coarse.max_error(2.0), coarse.peak_torque()],
                                       [fine.max_error(2.0), fine.peak_torque()], rtol=5e-3, atol=1e-6,
                                       err_msg=f"{payload, friction, kp, kv}")


def links_of(q, a1=1.0, a2=1.0):
    """Base, elbow and hand of the two-link arm at q (rows; x, y in m), written out."""
    q1, q2 = q
    elbow = np.array([a1 * math.cos(q1), a1 * math.sin(q1)])
    return np.array([[0.0, 0.0], elbow, elbow + [a2 * math.cos(q1 + q2), a2 * math.sin(q1 + q2)]])


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_robustness_dashboard_plays_both_arms_on_the_plant():
    update, fig, controls, motion = s46.robustness_dashboard(LAWS)
    dash = Dashboard(update, fig, motion=motion, **controls)
    dash.widget()
    ax_e, ax_t, ax_arm = fig.axes
    assert dash.clock.max == 1000 * s46.ROBUST_T
    assert ax_arm.get_aspect() == 1.0 and (ax_arm.get_xlabel(), ax_arm.get_ylabel()) == ("x (m)", "y (m)")
    assert ax_arm.get_xlim() == ax_arm.get_ylim() and ax_arm.get_xlim()[1] >= 2.0    # fixed: the reach
    assert [t.get_text() for t in ax_arm.get_legend().get_texts()] == ["hand-picked gains", "LQ gains"]
    dash.refresh(payload=2.0, kp_hand=400.0)
    full, frames = dash.full_draws, dash.frames
    dash.clock.value = 2345
    assert dash.frames == frames + 1 and dash.full_draws == full          # a frame, no full drawing
    plant = setups.mismatched_arm(2.0, 0.1)
    kp_lq, kv_lq = lq_gains(1e4, 0.0, 1.0)
    runs = [ctlib.simulate(plant, ctlib.controllers.pd_gravity(ARM, kp, kv), REF, s46.ROBUST_T, dt=s46.ROBUST_DT)
            for kp, kv in ((400.0, 6.0), (kp_lq, kv_lq))]
    for view, run in zip(motion.views, runs):
        k = np.searchsorted(run.t, 2.345, side="right") - 1
        np.testing.assert_allclose(np.column_stack(view.links.get_data()), links_of(run.q[k]), atol=1e-9)
        assert len(view.trace.get_xdata()) == k + 1
    np.testing.assert_allclose(np.ravel(motion.views[0].target.get_data()), links_of(runs[0].q_desired[k])[-1],
                               atol=1e-12)
    hands = [np.column_stack(v.links.get_data())[-1] for v in motion.views]
    assert np.linalg.norm(hands[0] - hands[1]) > 0.05            # stiffer hand gains: the arms part
    for ax in (ax_e, ax_t):
        assert ax.get_lines()[-1].get_xdata()[0] == pytest.approx(2.345)  # the time marker
    dash.refresh(payload=0.0)                                    # a new plant: the same instant
    assert motion.time == pytest.approx(2.345) and dash.clock.value == 2345
    light = ctlib.simulate(setups.mismatched_arm(0.0, 0.1), ctlib.controllers.pd_gravity(ARM, 400.0, 6.0),
                           REF, s46.ROBUST_T, dt=s46.ROBUST_DT)
    np.testing.assert_allclose(np.column_stack(motion.views[0].links.get_data()), links_of(light.q[k]),
                               atol=1e-9)


# --- exercise checks -----------------------------------------------------------------------

def right_riccati(qp, qv, r):
    p2 = (qp * r) ** 0.5
    p4 = (r * (2 * p2 + qv)) ** 0.5
    return p2 * p4 / r, p2, p4


def test_check_4_6_1(capsys):
    assert ctlib.exercises.check_4_6_1(None) is None
    out = capsys.readouterr().out
    assert "not done yet" in out and out.count("\n") == 1
    assert ctlib.exercises.check_4_6_1(right_riccati)
    capsys.readouterr()

    def other_root(qp, qv, r):                  # also solves (4.6.6), but P is indefinite
        p1, p2, p4 = right_riccati(qp, qv, r)
        return -p1, p2, -p4

    assert not s46.check_4_6_1(other_root)
    out = capsys.readouterr().out
    assert "✓ A^T P + P A" in out and "not positive definite" in out
    assert not s46.check_4_6_1(lambda qp, qv, r: (1.0, 1.0))
    assert "raised ValueError" in capsys.readouterr().out


def test_check_4_6_1_wants_the_closed_form_not_a_solver(capsys):
    """A numerical Riccati solver passes the numbers but is not the exercise's closed form."""
    from scipy.linalg import solve_continuous_are

    def by_solver(qp, qv, r):
        A, B = s46.double_integrator(1)
        P = solve_continuous_are(A, B, np.diag([qp, qv]), np.array([[r]]))
        return P[0, 0], P[0, 1], P[1, 1]

    assert not s46.check_4_6_1(by_solver)
    out = capsys.readouterr().out
    assert "✓ A^T P + P A" in out and "should also work when" in out and "closed form" in out


def test_check_4_6_2a(capsys):
    assert ctlib.exercises.check_4_6_2a(None) is None
    out = capsys.readouterr().out
    assert "not done yet" in out and out.count("\n") == 1
    assert ctlib.exercises.check_4_6_2a((625.0**2, 1250.0, 1.0))
    assert ctlib.exercises.check_4_6_2a((2 * 625.0**2, 2500.0, 2.0))      # any R
    capsys.readouterr()
    assert not s46.check_4_6_2a((625.0, 50.0, 1.0))
    out = capsys.readouterr().out
    assert "invert" in out and "390625" not in out and "1250" not in out   # a hint, not the answer
    assert not s46.check_4_6_2a((625.0**2, 0.0, 1.0))
    out = capsys.readouterr().out
    assert "✓ kp = 625" in out and "solve it for Qv" in out
    assert not s46.check_4_6_2a((1.0, 1.0))
    assert "three non-negative numbers" in capsys.readouterr().out


SOLUTION_B = ([4.5e5, 1e5], [1350.0, 650.0], 1.0)


def test_check_4_6_2b_accepts_per_joint_weights(capsys):
    assert ctlib.exercises.check_4_6_2b(None) is None
    out = capsys.readouterr().out
    assert "not done yet" in out and out.count("\n") == 1
    assert ctlib.exercises.check_4_6_2b(SOLUTION_B, law=pd_gravity)
    assert ctlib.exercises.check_4_6_2b(SOLUTION_B)                  # ctlib's own PD-gravity
    capsys.readouterr()


@pytest.mark.parametrize("wn", [10.0, 15.0, 20.0, 23.0, 24.0, 25.0, 30.0])
def test_check_4_6_2b_rejects_raising_all_gains(wn, capsys):
    for Qv in (0.0, 2 * wn**2, 10 * wn**2):                      # zeta = 0.71, 1 and more
        assert not s46.check_4_6_2b((wn**4, Qv, 1.0), law=pd_gravity)
    out = capsys.readouterr().out
    assert "rad" in out and str(SOLUTION_B[0][0]) not in out


def test_check_4_6_2b_hints(capsys):
    assert not s46.check_4_6_2b(([1e6, 1e4], [0.0, 0.0], 1.0), law=pd_gravity)   # joint 2 left soft
    assert "joint 2 is the worse one" in capsys.readouterr().out
    assert not s46.check_4_6_2b((30.0**4, 1800.0, 1.0), law=pd_gravity)
    assert "different weights" in capsys.readouterr().out
    assert not s46.check_4_6_2b((np.array([[1e4, 1e3], [1e3, 1e4]]), 0.0, 1.0), law=pd_gravity)
    assert "per-joint" in capsys.readouterr().out
