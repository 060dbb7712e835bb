# test_section47.py - tests of ctlib.section47 (notebook 4.7, Cartesian control)
"""Runs, figures, dashboards and exercise checks of Section 4.7, driven by laws written as
in the notebook (and checked against the library's separately written laws)."""
import math
import re
import time

import numpy as np
import pytest

import ctlib
from ctlib import cartesian, kinematics
from ctlib import section47 as s47
from ctlib.course import dashboards, motion, setups

ARM = setups.example("4.7").arm
fk, Jac, Jdot_qd, G = ARM.jit.fk, ARM.jit.J, ARM.jit.Jdot_qd, ARM.jit.G
inverse_dynamics = ARM.jit.inverse_dynamics
ARM3 = setups.three_link_arm()
fk3, Jac3, Jdot_qd3, inverse_dynamics3 = ARM3.jit.fk, ARM3.jit.J, ARM3.jit.Jdot_qd, ARM3.jit.inverse_dynamics


# --- the notebook's laws ------------------------------------------------------------------
def cartesian_ct(t, q, qd, y_d, yd_d, ydd_d, p):
    J = Jac(q)
    a = ydd_d - Jdot_qd(q, qd) + p[1] * (yd_d - J @ qd) + p[0] * (y_d - fk(q))
    return inverse_dynamics(q, qd, np.linalg.solve(J, a))


def joint_ct(t, q, qd, q_d, qd_d, qdd_d, p):
    return inverse_dynamics(q, qd, qdd_d + p[1] * (qd_d - qd) + p[0] * (q_d - q))


def approximate_cartesian_ct(t, q, qd, y_d, yd_d, ydd_d, p):
    J_star_inv = np.ascontiguousarray(p[2:6]).reshape((2, 2))
    a = ydd_d - Jdot_qd(q, qd) + p[1] * (yd_d - Jac(q) @ qd) + p[0] * (y_d - fk(q))
    return inverse_dynamics(q, qd, J_star_inv @ a)


def cartesian_pd_gravity(t, q, qd, y_d, yd_d, ydd_d, p):
    J = Jac(q)
    force = p[1] * (yd_d - J @ qd) + p[0] * (y_d - fk(q))
    if p[2] == 1.0:
        return J.T @ force + G(q)
    return force + G(q)


def damped_cartesian_ct(t, q, qd, y_d, yd_d, ydd_d, p):
    J = Jac(q)
    a = ydd_d - Jdot_qd(q, qd) + p[1] * (yd_d - J @ qd) + p[0] * (y_d - fk(q))
    return inverse_dynamics(q, qd, J.T @ np.linalg.solve(J @ J.T + p[2] ** 2 * np.eye(2), a))


def cartesian_ct_xyphi(t, q, qd, y_d, yd_d, ydd_d, p):
    J = Jac3(q)
    e = y_d - fk3(q)
    if p[2] == 1.0:
        e[2] = np.sin(e[2])
    else:
        e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
    a = ydd_d - Jdot_qd3(q, qd) + p[1] * (yd_d - J @ qd) + p[0] * e
    return inverse_dynamics3(q, qd, np.linalg.solve(J, a))


LAWS = {"ct": cartesian_ct, "joint": joint_ct, "approximate": approximate_cartesian_ct,
        "pd_gravity": cartesian_pd_gravity}
P_APPROX = [100.0, 20.0, *np.linalg.inv(ARM.jacobian(s47.center_configuration())).ravel()]


def test_notebook_laws_equal_the_library_laws():
    path, rng = setups.circle_421(), np.random.default_rng(3)
    q_star = s47.center_configuration()
    pairs = [(cartesian_ct, [100.0, 20.0], ctlib.controllers.cartesian_computed_torque(ARM, 100.0, 20.0)),
             (approximate_cartesian_ct, P_APPROX,
              cartesian.approximate_cartesian_computed_torque(ARM, path, 100.0, 20.0, q_star)),
             (cartesian_pd_gravity, [100.0, 20.0, 1.0], cartesian.cartesian_pd_gravity(ARM, path, 100.0, 20.0)),
             (cartesian_pd_gravity, [100.0, 20.0, 0.0],
              cartesian.cartesian_pd_gravity(ARM, path, 100.0, 20.0, form="identity")),
             (damped_cartesian_ct, [100.0, 20.0, 0.1],
              cartesian.cartesian_computed_torque(ARM, path, 100.0, 20.0, inverse="damped", damping=0.1))]
    for law, p, ctl in pairs:
        for _ in range(5):
            t, q, qd = rng.uniform(0, 6), np.array([rng.uniform(-3, 3), rng.uniform(0.3, 2.8)]), rng.normal(size=2)
            np.testing.assert_allclose(law(t, q, qd, *path(t), np.array(p)), ctl.torque(t, q, qd, path(t)),
                                       rtol=1e-10, atol=1e-10)
    path3 = cartesian.stack_paths(ctlib.paths.circle((1.2, 0.8), 0.3), ctlib.paths.constant(0.5))
    for flag, kind in ((1.0, "sin"), (0.0, "angle")):
        ctl = cartesian.cartesian_computed_torque(ARM3, path3, 100.0, 20.0, orientation=kind)
        for _ in range(5):
            t, q, qd = rng.uniform(0, 6), rng.uniform(-1, 1, 3) + [0, 1.0, 0], rng.normal(size=3)
            np.testing.assert_allclose(cartesian_ct_xyphi(t, q, qd, *path3(t), np.array([100.0, 20.0, flag])),
                                       ctl.torque(t, q, qd, path3(t)), rtol=1e-10, atol=1e-10)


def test_three_link_ik_round_trip():
    for x, y, phi, elbow in [(1.2, 0.6, 0.5, "up"), (1.5, 0.6, 0.2, "down"), (0.4, 1.3, 2.0, "up")]:
        q = s47.three_link_ik(x, y, phi, elbow=elbow)
        np.testing.assert_allclose(ARM3.fk(q), [x, y, phi], atol=1e-12)


def pendulum_response(t, phi0, kp, kv, orientation="sin"):
    """phi'' + kv phi' + kp f(phi) = 0, phi'(0) = 0, f = sin or the identity (as in the notebook), by LSODA."""
    from scipy.integrate import solve_ivp

    f = np.sin if orientation == "sin" else (lambda x: x)
    sol = solve_ivp(lambda _t, s: [s[1], -kv * s[1] - kp * f(s[0])], (t[0], t[-1]), [phi0, 0.0],
                    t_eval=t, rtol=1e-11, atol=1e-13, method="LSODA")
    return sol.y[0]


# --- runs --------------------------------------------------------------------------------
def test_cartesian_ct_and_approach_2_track_the_circle():
    path = setups.circle_421()
    x0 = s47.start_state(path)
    np.testing.assert_allclose(ARM.fk(x0[:2]), [2.5, 0.8], atol=1e-12)
    res = s47.run(cartesian_ct, [100.0, 20.0], path, x0)
    assert res.compiled
    tt = res.t[:, None]              # double root s = -10: e = (e0 + (e0' + 10 e0) t) exp(-10 t)
    e_exact = (np.array([0.0, 0.2]) + np.array([0.0, 2.5]) * tt) * np.exp(-10.0 * tt)
    assert np.abs(res.e - e_exact).max() < 1e-6
    assert res.max_position_error(2.0) < 1e-6
    np.testing.assert_allclose(res.y, ARM.fk(res.q))
    joint = s47.run_joint(joint_ct, [100.0, 20.0], path, x0)
    assert joint.ok and joint.max_position_error(2.0) < 1e-6
    assert joint.position_error()[0] == pytest.approx(0.2, abs=1e-12)
    np.testing.assert_allclose(joint.y, ARM.fk(joint.q))


def test_approximate_and_pd_gravity_laws():
    approx = s47.run(approximate_cartesian_ct, P_APPROX)
    jt = s47.run(cartesian_pd_gravity, [100.0, 20.0, 1.0])
    printed = s47.run(cartesian_pd_gravity, [100.0, 20.0, 0.0])
    assert approx.max_position_error(2.0) < 0.005
    assert jt.max_position_error(2.0) < 0.05
    assert not printed.ok and "diverged" in printed.status


def test_orientation_error_is_a_pendulum():
    for phi0, kind in [(120.0, "sin"), (120.0, "angle"), (170.0, "sin")]:
        res = s47.orientation_run(cartesian_ct_xyphi, phi0, kind, omega_n=5.0, t_final=2.0)
        ref = pendulum_response(res.t, math.radians(phi0), 25.0, 10.0, kind)
        assert np.abs(res.orientation_angle_error() - ref).max() < 1e-6
        assert res.max_position_error() < 1e-7
    stuck = s47.orientation_run(cartesian_ct_xyphi, 180.0, "sin", t_final=1.0)
    assert abs(abs(stuck.orientation_angle_error()[-1]) - math.pi) < 1e-9


def test_singular_runs_warn_and_stop():
    far = s47.circle_at_distance(3.6)
    x0 = s47.start_state(far, 0.0)
    with pytest.warns(cartesian.SingularityWarning, match="nearly singular"):
        exact = s47.run(cartesian_ct, [100.0, 20.0], far, x0, warn=True)
    assert "diverged" in exact.status and exact.warnings
    damped = s47.run(damped_cartesian_ct, [100.0, 20.0, 0.1], far, x0)
    assert damped.ok and damped.peak_torque() < 300


def test_singular_geometry_helpers():
    t = np.linspace(0, 2 * math.pi, 300)
    near = s47.condition_along_path(s47.circle_at_distance(2.24), t)
    assert 2.0 < near.max() < 3.0
    far = s47.condition_along_path(s47.circle_at_distance(3.7), t)
    assert np.isinf(far).any() and np.isfinite(far).any()
    np.testing.assert_allclose(np.hypot(*s47.circle_at_distance(3.0).center), 3.0)
    path = setups.example("4.7-3").reference
    assert np.hypot(*path(0.5)[0]) == pytest.approx(2.0, abs=1e-12)
    assert np.hypot(*path(0.0)[0]) < 2.0


# --- dashboards --------------------------------------------------------------------------
def timed(update, **params):
    start = time.perf_counter()
    text = update(**params)
    return text, (time.perf_counter() - start) * 1e3


def line(ax, label):
    return next(l for l in ax.get_lines() if l.get_label() == label)


def test_cartesian_dashboard():
    update, fig, controls, play = s47.cartesian_dashboard(LAWS)
    assert set(controls) == {"law", "omega_n", "radius", "offset", "payload"}
    ax_xy, ax_e, ax_t = fig.axes[0], fig.axes[1], fig.axes[2]
    hand = play.views[-1]                                 # the arm with the payload (if any)
    cases = [({}, cartesian_ct, [100.0, 20.0], 0.5, 0.2, 0.0),
             ({"law": "joint"}, joint_ct, [100.0, 20.0], 0.5, 0.2, 0.0),
             ({"law": "approximate", "payload": 1.0}, approximate_cartesian_ct, P_APPROX, 0.5, 0.2, 1.0),
             ({"law": "pd_gravity", "radius": 0.8}, cartesian_pd_gravity, [100.0, 20.0, 1.0], 0.8, 0.2, 0.0),
             ({"law": "pd_identity"}, cartesian_pd_gravity, [100.0, 20.0, 0.0], 0.5, 0.2, 0.0),
             ({"omega_n": 30.0, "offset": 0.0}, cartesian_ct, [900.0, 60.0], 0.5, 0.0, 0.0)]
    for params, law, p, radius, offset, payload in cases:
        text, ms = timed(update, **params)
        print(f"cartesian dashboard {params}: {ms:.1f} ms")
        path = setups.circle_421(radius)
        x0 = s47.start_state(path, offset)
        plant = ARM.with_params(m2=1.0 + payload)
        if law is joint_ct:
            sim = ctlib.simulate(plant, law, ctlib.paths.joint_space(path, 2.0, 2.0), 2 * math.pi,
                                 dt=0.005, x0=x0, params=p)
        else:
            sim = ctlib.simulate(plant, ctlib.controllers.Controller(law, p, task_space=True, model=ARM),
                                 path, 2 * math.pi, dt=0.005, x0=x0)
        y = ARM.fk(sim.q)
        play.show()                                       # the end of the run: the whole trace
        np.testing.assert_allclose(hand.trace.get_xydata(), y, atol=1e-9)
        x, yy = line(ax_xy, "desired circle").get_data()
        np.testing.assert_allclose(np.hypot(x - 2.0, yy - 1.0), radius, atol=1e-12)
        y_d = path(sim.t)[0]
        np.testing.assert_allclose(ax_e.get_lines()[0].get_ydata(),
                                   np.maximum(np.hypot(*(y_d - y).T), 1e-12), rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(ax_t.get_lines()[0].get_ydata(), sim.tau[:, 0], rtol=1e-7, atol=1e-9)
        assert "max |p_d - p|" in text
    text = update()
    error = float(re.search(r"t >= 2 s = ([-+.e0-9]+) m", text).group(1))
    assert "(4.7.10)" in text and error < 1e-6


def test_singularity_dashboard():
    update, fig, controls, play = s47.singularity_dashboard(
        {"exact": cartesian_ct, "damped": damped_cartesian_ct, "transpose": cartesian_pd_gravity})
    assert set(controls) == {"distance", "inverse", "damping", "omega_n"}
    ax_xy, ax_c, ax_t = fig.axes[0], fig.axes[1], fig.axes[2]
    cases = [({}, cartesian_ct, [100.0, 20.0], 2.24),
             ({"distance": 3.5}, cartesian_ct, [100.0, 20.0], 3.5),
             ({"distance": 3.7, "inverse": "damped"}, damped_cartesian_ct, [100.0, 20.0, 0.1], 3.7),
             ({"distance": 3.7, "inverse": "transpose"}, cartesian_pd_gravity, [100.0, 20.0, 1.0], 3.7),
             ({"distance": 3.8, "damping": 0.5, "inverse": "damped"}, damped_cartesian_ct,
              [100.0, 20.0, 0.5], 3.8),
             ({"omega_n": 5.0, "inverse": "damped"}, damped_cartesian_ct, [25.0, 10.0, 0.1], 2.24)]
    for params, law, p, d in cases:
        text, ms = timed(update, **params)
        print(f"singularity dashboard {params}: {ms:.1f} ms")
        path = s47.circle_at_distance(d)
        sim = ctlib.simulate(ARM, ctlib.controllers.Controller(law, p, task_space=True, model=ARM), path,
                             2 * math.pi, dt=0.005, x0=s47.start_state(path, 0.0))
        play.show()
        np.testing.assert_allclose(play.views[-1].trace.get_xydata(), ARM.fk(sim.q), atol=1e-9)
        np.testing.assert_allclose(ax_c.get_lines()[0].get_ydata(),
                                   np.minimum(cartesian.condition_numbers(ARM, sim.q), s47.COND_CLIP))
        np.testing.assert_allclose(ax_t.get_lines()[1].get_ydata(), np.clip(sim.tau[:, 1], -1e4, 1e4))
    assert "⚠" not in update()
    text = update(distance=3.7)
    assert "leaves the workspace" in text and "diverged" in text
    assert ax_c.get_title() == "⚠ exact J^-1: the run stopped (see below)"   # fixed: the details are in the text
    text = update(distance=3.7, inverse="damped", damping=0.2)
    assert "diverged" not in text and "nearly singular" in text
    assert ax_c.get_title() == "damped least squares" and "(lambda = 0.2 m)" in text
    cond_path = ax_c.get_lines()[1]
    assert cond_path.get_ydata().max() == s47.COND_CLIP      # out of reach: clipped, not inf


def test_orientation_dashboard():
    update, fig, controls, play = s47.orientation_dashboard(cartesian_ct_xyphi)
    assert set(controls) == {"phi0_deg", "error", "omega_n"}
    ax_arm, ax_phi = fig.axes
    assert {"start", "arm at t", "desired hand point"} <= {l.get_label() for l in ax_arm.get_lines()}
    for params in ({}, {"phi0_deg": 90.0}, {"phi0_deg": 120.0, "error": "angle"},
                   {"omega_n": 12.0, "phi0_deg": 60.0}):
        text, ms = timed(update, **params)
        print(f"orientation dashboard {params}: {ms:.1f} ms")
        phi0, kind, w = params.get("phi0_deg", 150.0), params.get("error", "sin"), params.get("omega_n", 5.0)
        ref = pendulum_response(np.arange(801) * 0.005, math.radians(phi0), w**2, 2 * w, kind)
        np.testing.assert_allclose(ax_phi.get_lines()[0].get_ydata(), np.degrees(ref), atol=1e-4)
        e_o = np.sin(ref) if kind == "sin" else ref
        np.testing.assert_allclose(ax_phi.get_lines()[1].get_ydata(), np.degrees(e_o), atol=1e-4)
    assert "still 180 deg off" in update(phi0_deg=180.0, error="sin")
    assert "from t = " in update(phi0_deg=180.0, error="angle")
    assert "already within 5 deg" in update(phi0_deg=0.0)


# --- the arm in motion ---------------------------------------------------------------------
live = pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
SING_LAWS = {"exact": cartesian_ct, "damped": damped_cartesian_ct, "transpose": cartesian_pd_gravity}


def direct_run(law, p, path, x0, plant=ARM, model=ARM, t_final=2 * math.pi):
    return ctlib.simulate(plant, ctlib.controllers.Controller(law, p, task_space=True, model=model), path,
                          t_final, dt=0.005, x0=x0)


def joints(view):
    """The arm's joints as drawn (base first)."""
    return np.c_[view.links.get_data()]


def at(sim, time):
    return int(np.searchsorted(sim.t, time, side="right") - 1)


def playing(make, *args):
    update, fig, controls, play = make(*args)
    dash = dashboards.Dashboard(update, fig, motion=play, **controls)
    dash.widget()
    return dash, play


def legend_of(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


@live
def test_the_circle_dashboard_plays_the_arm_and_overlays_the_arm_without_the_payload():
    dash, play = playing(s47.cartesian_dashboard, LAWS)
    ax_xy, ax_e, ax_t = dash.fig.axes[:3]
    nominal, arm_view = play.views
    assert dash.motion is play and dash.clock.max == round(1e3 * 2 * math.pi, -1) + 5      # 6285 ms
    assert ax_xy.get_aspect() == 1.0 and (ax_xy.get_xlabel(), ax_xy.get_ylabel()) == ("x (m)", "y (m)")
    limits = ax_xy.get_xlim(), ax_xy.get_ylim()
    full, blits = dash.full_draws, dash.blits
    dash.clock.value = 1000                                           # a frame, nothing else drawn
    assert dash.frames == 1 and (dash.full_draws, dash.blits) == (full, blits)
    path = setups.circle_421()
    x0 = s47.start_state(path, 0.2)
    sim = direct_run(cartesian_ct, [100.0, 20.0], path, x0)
    k = at(sim, 1.0)
    np.testing.assert_allclose(joints(arm_view), motion.joint_points(ARM, sim.q[k])[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.c_[arm_view.target.get_data()].ravel(), path(sim.t[k])[0], atol=1e-12)
    assert len(arm_view.trace.get_xdata()) == k + 1
    assert [m.get_xdata()[0] for m in play.marker.lines] == [pytest.approx(1.0)] * 2
    assert {m.axes for m in play.marker.lines} == {ax_e, ax_t}
    assert not any(a.get_visible() for a in nominal.artists())        # no payload: one arm
    assert "same law, no payload" not in legend_of(ax_xy)

    dash.controls["payload"].value = 1.0                              # the same instant, two arms
    assert play.time == pytest.approx(1.0) and dash.clock.value == 1000
    heavy = direct_run(cartesian_ct, [100.0, 20.0], path, x0, plant=ARM.with_params(m2=2.0))
    np.testing.assert_allclose(joints(arm_view), motion.joint_points(ARM, heavy.q[k])[:, :2], atol=1e-9)
    np.testing.assert_allclose(joints(nominal), motion.joint_points(ARM, sim.q[k])[:, :2], atol=1e-9)
    assert all(a.get_visible() for a in nominal.artists())
    assert {"same law, no payload", "arm with the payload"} <= set(legend_of(ax_xy))
    np.testing.assert_allclose(ax_e.get_lines()[1].get_ydata(),
                               np.maximum(np.hypot(*(sim.y_desired - ARM.fk(sim.q)).T), 1e-12), rtol=1e-7)

    dash.controls["omega_n"].value = 15.0                             # a new gain: the same time
    assert play.time == pytest.approx(1.0) and dash.clock.value == 1000
    stiff = direct_run(cartesian_ct, [225.0, 30.0], path, x0, plant=ARM.with_params(m2=2.0))
    np.testing.assert_allclose(joints(arm_view), motion.joint_points(ARM, stiff.q[k])[:, :2], atol=1e-9)
    assert (ax_xy.get_xlim(), ax_xy.get_ylim()) == limits             # the arm's axes stay put


def test_the_circle_torque_axis_is_fitted_after_the_start():
    update, fig, controls, play = s47.cartesian_dashboard(LAWS)
    ax_t = fig.axes[2]
    for omega_n, spike_shown in ((10.0, True), (30.0, True), (2.0, False)):
        text = update(omega_n=omega_n, offset=0.2)
        t = ax_t.get_lines()[0].get_xdata()
        tau = np.c_[ax_t.get_lines()[0].get_ydata(), ax_t.get_lines()[1].get_ydata()]
        lo, hi = ax_t.get_ylim()
        late, early = tau[t >= s47.T_FIT], tau[t < s47.T_FIT]
        assert lo <= late.min() and late.max() <= hi                  # the axis shows t >= T_FIT whole
        off = early.min() < lo or early.max() > hi
        note = ax_t.texts[0].get_text()
        assert off >= spike_shown and (note != "") == off             # the note says what the axis cuts
        if off:                                                       # the note is fixed, the size is in the text
            assert note == "t < 0.2 s: |τ| goes beyond this axis (see below)"
            assert f"for t < 0.2 s |tau| up to {np.abs(early).max():.3g} N m, off the axis" in text
    assert "t ≥ 0.2 s" in ax_t.get_ylabel() and "N m" in ax_t.get_ylabel()


@live
def test_the_singularity_dashboard_plays_a_run_that_stopped_beside_one_that_did_not():
    dash, play = playing(s47.singularity_dashboard, SING_LAWS)
    exact_view, arm_view = play.views
    assert not any(a.get_visible() for a in exact_view.artists())    # the exact law alone: one arm
    dash.refresh(distance=3.7, inverse="damped")
    path = s47.circle_at_distance(3.7)
    x0 = s47.start_state(path, 0.0)
    exact = direct_run(cartesian_ct, [100.0, 20.0], path, x0)
    damped = direct_run(damped_cartesian_ct, [100.0, 20.0, 0.1], path, x0)
    assert not exact.ok and exact.t[-1] < 0.1 and damped.ok
    assert play.duration == pytest.approx(damped.t[-1]) and dash.clock.max == round(1e3 * damped.t[-1])
    frames = dash.frames
    dash.clock.value = 3000
    assert dash.frames == frames + 1
    np.testing.assert_allclose(joints(arm_view), motion.joint_points(ARM, damped.q[at(damped, 3.0)])[:, :2],
                               atol=1e-9)
    np.testing.assert_allclose(joints(exact_view), motion.joint_points(ARM, exact.q[-1])[:, :2], atol=1e-9)
    assert all(a.get_visible() for a in exact_view.artists())
    assert "exact J^-1, for comparison" in legend_of(dash.fig.axes[0])
    assert f"stops at t = {exact.t[-1]:.3g} s" in dash.text
    dash.controls["omega_n"].value = 12.0                             # a new gain: the same time
    assert play.time == pytest.approx(3.0)
    damped12 = direct_run(damped_cartesian_ct, [144.0, 24.0, 0.1], path, x0)
    np.testing.assert_allclose(joints(arm_view),
                               motion.joint_points(ARM, damped12.q[at(damped12, 3.0)])[:, :2], atol=1e-9)


@live
def test_the_orientation_dashboard_plays_the_three_link_arm():
    dash, play = playing(s47.orientation_dashboard, cartesian_ct_xyphi)
    (view,) = play.views
    assert dash.clock.max == 4000
    full, blits = dash.full_draws, dash.blits
    dash.clock.value = 500
    assert dash.frames == 1 and (dash.full_draws, dash.blits) == (full, blits)
    x, y, phi = s47.ORIENTATION_SET_POINT
    path = cartesian.stack_paths(ctlib.paths.constant([x, y]), ctlib.paths.constant(phi))

    def sim(phi0_deg, omega_n):
        x0 = np.r_[s47.three_link_ik(x, y, phi - math.radians(phi0_deg), elbow="up"), 0.0, 0.0, 0.0]
        return direct_run(cartesian_ct_xyphi, [omega_n**2, 2 * omega_n, 1.0], path, x0, plant=ARM3,
                          model=ARM3, t_final=4.0)

    res = sim(150.0, 5.0)
    np.testing.assert_allclose(joints(view), motion.joint_points(ARM3, res.q[at(res, 0.5)])[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.c_[view.target.get_data()].ravel(), [x, y], atol=1e-12)
    dash.controls["omega_n"].value = 8.0
    assert play.time == pytest.approx(0.5) and dash.clock.value == 500
    res = sim(150.0, 8.0)
    np.testing.assert_allclose(joints(view), motion.joint_points(ARM3, res.q[at(res, 0.5)])[:, :2], atol=1e-9)


# --- exercise checks -----------------------------------------------------------------------

def right_cartesian_dynamics(M, N, J, Jdot_qdot):
    Ji = np.linalg.inv(J)
    return Ji.T @ M @ Ji, Ji.T @ (N - M @ Ji @ Jdot_qdot)


def test_check_4_7_1(capsys):
    assert ctlib.exercises.check_4_7_1(None) is None
    out = capsys.readouterr().out
    assert "not done yet" in out and len(out.strip().splitlines()) == 1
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
    assert s47.check_4_7_2(None) is None
    assert len(capsys.readouterr().out.strip().splitlines()) == 1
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
    assert s47.check_4_7_3(None) is None
    out = capsys.readouterr().out
    assert "not done yet" in out and len(out.strip().splitlines()) == 1
