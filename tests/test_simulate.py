"""The simulator (Section 4.3) and the book's Example 4.4-1 / 4.4-2 / 4.5-1 facts."""
import math
import sys

import numpy as np
import pytest

import ctlib
from ctlib import controllers as C

BOOK_REF = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])


@pytest.fixture(scope="module")
def arm():
    return ctlib.arms.two_link_planar()


@pytest.fixture(scope="module")
def example_441(arm):
    return ctlib.simulate(arm, C.computed_torque(arm, 100.0, 20.0), BOOK_REF, t_final=10.0, dt=1e-3)


def test_example_4_4_1_transient_and_exact_tracking(example_441):
    res = example_441
    assert res.ok and res.t[-1] == pytest.approx(10.0)
    assert res.e[0] == pytest.approx([0.0, 0.1])                  # from q(0) = qd(0) = 0
    assert np.abs(res.e[res.t >= 0.6]).max() < 2e-3               # "vanishes within 0.6 s"
    assert np.abs(res.e[res.t >= 2.0]).max() < 1e-6               # exact cancellation
    # the error obeys e'' + kv e' + kp e = 0: compare with the closed form (critical damping)
    t = res.t
    e0, ed0 = 0.1, -0.1 * math.pi * 0.0 - 0.0                     # e2(0) = 0.1, e2'(0) = qd2_d(0) - 0 = 0
    closed = (e0 + (ed0 + 10 * e0) * t) * np.exp(-10 * t)
    assert np.abs(res.e[:, 1] - closed).max() < 1e-6


@pytest.mark.parametrize("after", [-1.0, 0.0, 0.6, 0.6005, 2.0, 10.0, 10.5])
def test_max_and_rms_error_are_over_the_samples_at_or_after_a_time(example_441, after):
    res = example_441
    e = (res.q_desired - res.q)[res.t >= after]             # the definition, by a mask
    if not len(e):
        assert math.isnan(res.max_error(after)) and math.isnan(res.rms_error(after))
        return
    assert res.max_error(after) == np.abs(e).max()
    assert res.rms_error(after) == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-14)


@pytest.mark.parametrize("method", ["max_error", "rms_error"])
def test_max_and_rms_error_name_an_after_that_is_not_a_time(example_441, method):
    with pytest.raises(TypeError, match="after must be a number, got 'x'"):
        getattr(example_441, method)("x")


def test_reference_held_per_step_gives_the_ripple(arm):
    ctl = C.computed_torque(arm, 100.0, 20.0)
    ripple = {}
    for dt in (0.01, 0.001):
        res = ctlib.simulate(arm, ctl, BOOK_REF, 6.0, dt=dt, hold_reference=True)
        ripple[dt] = np.abs(res.e[res.t >= 2.0]).max()
    # with the reference held, the error at step starts is about dt/2 |qd_d| (|qd_d| <= 0.1 pi)
    bound = 0.01 / 2 * 0.1 * math.pi
    assert 0.3 * bound < ripple[0.01] < 1.5 * bound
    assert ripple[0.001] < ripple[0.01] / 5


def test_compiled_and_python_paths_agree(arm, example_441):
    ctl = C.computed_torque(arm, 100.0, 20.0)
    res = ctlib.simulate(arm, lambda t, q, qd, ref: ctl.torque(t, q, qd, ref), BOOK_REF, 1.0,
                         dt=1e-3)
    assert np.abs(res.q - example_441.q[: res.t.size]).max() < 1e-12
    assert np.abs(res.tau - example_441.tau[: res.t.size]).max() < 1e-9


def test_adaptive_agrees_with_rk4(arm, example_441):
    res = ctlib.simulate(arm, C.computed_torque(arm, 100.0, 20.0), BOOK_REF, 2.0, dt=1e-3,
                         method="adaptive")
    assert res.ok
    assert np.abs(res.q - example_441.q[: res.t.size]).max() < 1e-6


def test_every_law_compiled_equals_the_same_law_as_python(arm):
    dig = C.digital_computed_torque(arm.with_params(m2=1.2), 100, 20, ki=50.0,
                                    velocity_filter=C.VelocityFilter(nu=0.2, counts_per_rev=4096),
                                    inner_every=2)
    for ctl, Ts in ((C.computed_torque(arm.with_params(m2=1.5), 100, 20, ki=300.0), None),
                    (C.pd_gravity(arm, 400, 40), None), (C.independent_joint(400, 40, ki=100.0), None),
                    (C.computed_torque(arm, 100, 20, ki=300.0, anti_windup=True), None), (dig, 0.01)):
        kw = dict(dt=1e-3, Ts=Ts, tau_max=30.0)
        fast = ctlib.simulate(arm, ctl, BOOK_REF, 0.5, **kw)
        slow = ctlib.simulate(arm, ctl, BOOK_REF, 0.5, jit=False, **kw)
        assert fast.compiled and not slow.compiled
        assert np.abs(fast.q - slow.q).max() < 1e-12, ctl.name
        assert np.abs(fast.z - slow.z).max() < 1e-10, ctl.name


def test_structurally_different_model_runs(arm):
    polar_model = ctlib.arms.two_link_polar()      # a silly model, but it must run
    res = ctlib.simulate(arm, C.pd_gravity(polar_model, 100, 20), None, 0.05, dt=1e-3)
    assert res.t.size == 51


def test_energy_conserved_without_input_error_shrinks_like_dt4(arm):
    x0 = [0.5, -0.3, 0.0, 0.0]
    drift = {}
    for dt in (0.004, 0.002):
        res = ctlib.simulate(arm, C.zero_torque(), None, 2.0, dt=dt, x0=x0)
        E = arm.energy(res.q, res.qd)
        drift[dt] = np.abs(E - E[0]).max()
    assert drift[0.002] < 1e-6
    assert 8 < drift[0.004] / drift[0.002] < 40        # fourth order: ~16


def test_disturbance_bias_of_pd_and_its_removal_by_pid(arm):
    tau_d = np.array([1.0, 1.0])
    pd = ctlib.simulate(arm, C.computed_torque(arm, 100, 20), None, 5.0, tau_d=tau_d)
    # regulation: kp e = M(q)^-1 tau_d at rest (4.4.15), e = -q
    q_end = pd.q[-1]
    predicted = np.linalg.solve(arm.M(q_end), tau_d) / 100
    assert pd.e[-1] == pytest.approx(predicted, rel=1e-6)
    pid = ctlib.simulate(arm, C.computed_torque(arm, 100, 20, ki=500), None, 10.0, tau_d=tau_d)
    assert np.abs(pid.e[-1]).max() < 1e-4
    assert np.abs(pid.eps[-1]) @ np.ones(2) > 0


def test_routh_boundary_for_pid_computed_torque(arm):
    # s^3 + kv s^2 + kp s + ki (4.4.41): stable iff ki < kp kv = 2000 (4.4.42)
    stable = ctlib.simulate(arm, C.computed_torque(arm, 100, 20, ki=1900), BOOK_REF, 10.0)
    growing = ctlib.simulate(arm, C.computed_torque(arm, 100, 20, ki=2100), BOOK_REF, 10.0)
    assert stable.ok and np.abs(stable.e[-1000:]).max() < np.abs(stable.e[:1000]).max()
    assert np.abs(growing.e[-1000:]).max() > np.abs(growing.e[:1000]).max()
    unstable = ctlib.simulate(arm, C.computed_torque(arm, 100, 20, ki=4000), BOOK_REF, 10.0)
    assert not unstable.ok and "diverged at t =" in unstable.status


def test_divergence_is_reported_not_raised(arm):
    with np.errstate(all="raise"):
        res = ctlib.simulate(arm, C.independent_joint(1e7, 0.0), BOOK_REF, 2.0, dt=0.01)
    assert res.status.startswith("diverged at t =")
    assert np.all(np.isfinite(res.q))


def test_torque_limits_are_respected(arm):
    res = ctlib.simulate(arm, C.independent_joint(2500, 100, ki=1000), BOOK_REF, 3.0, tau_max=35.0)
    assert np.abs(res.tau).max() <= 35.0 + 1e-12
    assert np.isclose(np.abs(res.tau).max(), 35.0)


def test_payload_change_is_unknown_to_the_controller(arm):
    ctl = C.computed_torque(arm, 100, 20)
    res = ctlib.simulate(arm, ctl, BOOK_REF, 8.0, plant_changes=[(5.0, {"m2": 2.0})])
    before = np.abs(res.e[(res.t > 3) & (res.t < 5)]).max()
    after = np.abs(res.e[res.t > 5.5]).max()
    assert before < 1e-6 < 1e-3 < after


def test_digital_control_example_4_5_1(arm):
    kp, kv = C.critical_gains(10.0)
    dig = C.digital_computed_torque(arm, kp, kv)
    errors = {}
    for Ts in (0.005, 0.02, 0.05):
        res = ctlib.simulate(arm, dig, BOOK_REF, 6.0, dt=0.005, Ts=Ts)
        errors[Ts] = np.abs(res.e[res.t > 3]).max()
        held = res.tau[:-1].reshape(-1, int(round(Ts / 0.005)), 2)
        assert np.all(held == held[:, :1])                       # zero-order hold
        assert res.sample_times[1] == pytest.approx(Ts)
    assert errors[0.005] < errors[0.02] < errors[0.05]
    slow = ctlib.simulate(arm, dig, BOOK_REF, 6.0, dt=0.005, Ts=0.1)
    tau2 = slow.tau[slow.t > 3, 1][::20]                         # one value per sample
    swings = np.diff(tau2 - tau2.mean())
    assert np.mean(np.sign(swings[1:]) != np.sign(swings[:-1])) > 0.8   # alternating: z = -1


def test_velocity_filter_variants(arm):
    kp, kv = C.critical_gains(10.0)
    good = C.digital_computed_torque(arm, kp, kv, velocity_filter=C.VelocityFilter(nu=0.1))
    res = ctlib.simulate(arm, good, BOOK_REF, 6.0, dt=0.001, Ts=0.005)
    assert res.ok and np.abs(res.e[res.t > 3]).max() < 5e-3
    coarse = C.VelocityFilter(nu=0.1, counts_per_rev=4096)
    assert coarse.quantum == pytest.approx(2 * math.pi / 4096)
    with pytest.raises(ValueError, match="nu must be in"):
        C.VelocityFilter(nu=1.0)


def test_bad_inputs_raise_clear_errors(arm):
    ctl = C.computed_torque(arm, 100, 20)
    with pytest.raises(ValueError, match="does not divide the sample period"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, dt=0.003, Ts=0.005)
    with pytest.raises(ValueError, match="positive number of seconds"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, dt=0.0)
    with pytest.raises(ValueError, match="flat state"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, x0=[0.0, 0.0])
    with pytest.raises(ValueError, match="expected"):
        ctlib.simulate(arm, ctl, ctlib.paths.sinusoid([0.1] * 3, 2.0), 1.0)
    with pytest.raises(ValueError, match="give the sample period Ts"):
        ctlib.simulate(arm, C.digital_computed_torque(arm, 100, 20), BOOK_REF, 1.0)
    with pytest.raises(ValueError, match="torque limits must be positive"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, tau_max=0.0)
    with pytest.raises(ValueError, match="kp must be a scalar or have 2 entries"):
        ctlib.simulate(arm, C.computed_torque(arm, [1, 2, 3], 20), BOOK_REF, 1.0)
    with pytest.raises(ValueError, match="method must be"):
        ctlib.simulate(arm, ctl, BOOK_REF, 1.0, method="euler")


def test_cartesian_computed_torque_tracks_the_circle():
    arm = ctlib.arms.two_link_planar(a1=2.0, a2=2.0)
    circle = ctlib.paths.circle((2.0, 1.0), 0.5)              # Example 4.2-1
    th1, th2 = ctlib.kinematics.two_link_ik(2.5, 1.0, 2.0, 2.0)
    x0 = [th1, th2, 0.0, 0.0]
    ctl = C.cartesian_computed_torque(arm, 100.0, 20.0)
    res = ctlib.simulate(arm, ctl, circle, 2 * math.pi, x0=x0)
    assert res.ok and res.y.shape == res.q.shape
    assert np.abs(res.e[0]).max() < 1e-12                      # starts on the circle
    assert np.abs(res.e[res.t > 1.0]).max() < 1e-4             # Cartesian error, m
    p, _, _ = circle(res.t)
    assert np.allclose(arm.fk(res.q), res.y) and np.abs(res.y - p)[res.t > 1].max() < 1e-4
    slow = ctlib.simulate(arm, ctl, circle, 0.3, x0=x0, jit=False)
    assert np.abs(slow.q - res.q[: slow.t.size]).max() < 1e-12
    with pytest.raises(ValueError, match="square task"):
        C.cartesian_computed_torque(ctlib.arms.three_link_planar(task="xy"), 1, 1)
    with pytest.raises(ValueError, match=r"expected \(201, 3\)"):   # (x, y, phi) needs 3
        ctlib.simulate(arm3 := ctlib.arms.three_link_planar(),
                       C.cartesian_computed_torque(arm3, 1, 1), circle, 0.1)


def test_cartesian_near_the_boundary_needs_damping():
    arm = ctlib.arms.two_link_planar(a1=2.0, a2=2.0)
    far = ctlib.paths.circle((3.5, 0.0), 0.6, phase=math.pi)    # leaves the workspace (r = 4.1 > 4)
    th1, th2 = ctlib.kinematics.two_link_ik(2.9, 0.0, 2.0, 2.0)
    x0 = [th1, th2, 0.0, 0.0]
    plain = ctlib.simulate(arm, C.cartesian_computed_torque(arm, 100, 20), far, 2 * math.pi, x0=x0)
    damped = ctlib.simulate(arm, C.cartesian_computed_torque(arm, 100, 20, damping=0.05), far,
                            2 * math.pi, x0=x0)
    assert plain.status.startswith("diverged at t =")
    assert damped.ok and np.abs(damped.e).max() < 0.2


def test_a_runaway_run_is_reported_not_ok(arm):
    """kp < 0 pushes the arm away: with the old bound 1e6 this ended at |q| = 338 rad, "ok"."""
    res = ctlib.simulate(arm, C.computed_torque(arm, -100.0, 20.0), BOOK_REF, 2.0)
    assert res.status.startswith("diverged at t =") and "|q| <= 100" in res.status
    assert np.abs(res.q).max() > 100 and res.t[-1] < 2.0
    wide = ctlib.simulate(arm, C.computed_torque(arm, -100.0, 20.0), BOOK_REF, 2.0, bound=1e6)
    assert wide.ok                                      # the caller may widen the limits


def test_adaptive_run_of_an_unstable_loop_stops_at_the_bounds(arm, monkeypatch):
    # kp = -1e4 used to take 36-52 s to report divergence (LSODA's steps shrink)
    res = ctlib.simulate(arm, C.computed_torque(arm, -1e4, 20.0), BOOK_REF, 10.0,
                         method="adaptive")
    assert res.status.startswith("diverged at t =") and res.t[-1] < 1.0
    assert np.all(np.isfinite(res.q))
    # and a run that computes too long is stopped with a status that says so
    monkeypatch.setattr(sys.modules["ctlib.simulate"], "MAX_ADAPTIVE_SECONDS", 0.0)
    slow = ctlib.simulate(arm, C.computed_torque(arm, 100.0, 20.0), BOOK_REF, 1.0,
                          method="adaptive")
    assert "computed for longer than 0 s" in slow.status
