# test_section43.py - tests of notebook 4.3 (computer simulation) and of ctlib.section43.
"""The notebook's dashboards (read from its cells and run here) through update(): every slider
moved, plotted data compared with a direct computation; the T_R choices; and the Problem 4.3-x
checks with right answers (from closed forms and integrations written here) and wrong ones (each
gets its hint, never the expected value)."""
import math
import pathlib
import time

import numpy as np
import pytest
from matplotlib.figure import Figure

import ctlib
import notebook_code
from ctlib import section43 as s43
from ctlib.course import figures
from ctlib.course.dashboards import Dashboard

NOTEBOOK = pathlib.Path(__file__).resolve().parents[1] / "notebooks" / "4.3-simulation.ipynb"
NOTEBOOK_DEFINES = ("def digital_dashboard", "def cycle_of")


@pytest.fixture(scope="module")
def nb():
    """The notebook's dashboards, executed from its cells (what a student runs)."""
    ns = {"np": np, "ctlib": ctlib, "s43": s43, "Figure": Figure,
          **{name: getattr(figures, name) for name in ("new_figure", "style", "fit_limits")}}
    return notebook_code.namespace(NOTEBOOK.name, NOTEBOOK_DEFINES, ns)


@pytest.fixture(scope="module")
def arm():
    return ctlib.arms.two_link_planar()


REFERENCE_44 = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])


def timed(update, **params):
    """Call a dashboard update, print its duration and return its text."""
    start = time.perf_counter()
    text = update(**params)
    print(f"{update.__qualname__}({params}): {1e3 * (time.perf_counter() - start):.2f} ms")
    return text


def test_no_library_shortcut_to_the_exercises():
    for name in ("rk4", "rk4_step", "van_der_pol", "limit_cycle", "flexible_coupling_rhs",
                 "flexible_coupling_exact", "flexible_coupling_matrices", "twist_frequency"):
        assert not hasattr(s43, name), name


# --- the digital loop ------------------------------------------------------------------------

def test_step_choices_divide_the_period():
    assert s43.step_choices(0.1) == [0.001, 0.002, 0.004, 0.005, 0.01, 0.02]
    assert s43.step_choices(0.035) == [0.001, 0.005, 0.007]
    assert s43.step_choices(0.005) == [0.001, 0.005]
    for T in np.arange(0.005, 0.1501, 0.005):
        for step in s43.step_choices(T):
            m = T / step
            assert abs(m - round(m)) < 1e-9 and step <= 0.02
    assert s43.step_choices(0.0025) == [0.0025]                     # no whole millisecond divides it


def lib_run(arm, loops=None):
    """A direct simulation of the sampled loop, with ctlib.simulate (what the dashboard must plot)."""
    def run(T, T_R, kp, kv, t_final, loop="ours"):
        if loops is not None:
            loops.append(loop)
        ctl = ctlib.controllers.digital_computed_torque(arm, kp, kv)
        return ctlib.simulate(arm, ctl, REFERENCE_44, t_final, dt=T_R, Ts=T)
    return run


def sampled_poles(kp, kv, T):
    """Poles of e'' = -(kp e_k + kv e'_k) held over one period (written out here)."""
    Phi = np.array([[1 - kp * T**2 / 2, T - kv * T**2 / 2], [-kp * T, 1 - kv * T]])
    return np.linalg.eigvals(Phi)


def test_snap_step():
    assert s43.snap_step(0.1, 0.005) == 0.005
    for T, T_R in ((0.02, 0.003), (0.1, 0.0013), (0.035, 0.004), (0.1, 0.5)):
        step = s43.snap_step(T, T_R)
        assert abs(T / step - round(T / step)) < 1e-9 and round(T / step) >= 1


def test_digital_dashboard_plots_the_run_of_every_slider(nb, arm):
    run = lib_run(arm)
    update, fig = nb["digital_dashboard"](run, sampled_poles, t_final=2.0)
    text = timed(update)
    assert text.startswith("T = 100 ms, T_R = 5 ms (20 RK4 steps per sample), kp = 100, kv = 20")
    assert "on its stability limit" in text
    ax_e, ax_tau = fig.axes
    cases = [dict(), dict(T=0.05), dict(T=0.05, T_R=0.002), dict(T=0.05, kp=200.0), dict(T=0.05, kv=30.0)]
    for params in cases:
        values = dict(dict(T=0.1, T_R=0.005, kp=100.0, kv=20.0), **params)
        text = timed(update, **values)
        direct = run(values["T"], values["T_R"], values["kp"], values["kv"], 2.0)
        m = round(values["T"] / values["T_R"])
        assert f"({m} RK4 steps per sample)" in text
        for ax, key in ((ax_e, "e"), (ax_tau, "tau")):
            lines = ax.get_lines()
            for i in range(2):
                t, y = lines[2 * i].get_data()
                np.testing.assert_array_equal(t, direct.t)
                np.testing.assert_allclose(y, getattr(direct, key)[:, i], rtol=0, atol=1e-12)
                ts, ys = lines[2 * i + 1].get_data()                       # the samples t = kT
                np.testing.assert_allclose(ts, np.arange(0.0, 2.0 + 1e-9, values["T"]), atol=1e-12)
                np.testing.assert_allclose(ys, getattr(direct, key)[::m, i], atol=1e-12)
    tau = ax_tau.get_lines()[0].get_ydata()
    assert np.all(tau[1:10] == tau[0])                                     # zero-order hold (m = 10)
    loops = []
    update_loops, _ = nb["digital_dashboard"](lib_run(arm, loops), sampled_poles)
    update_loops(loop="ctlib")
    update_loops()
    assert loops == ["ctlib", "ours"]                                      # the loop menu reaches run
    assert "stable: |z| = " in update(T=0.05) and "unstable" not in update(T=0.05)


def test_digital_dashboard_snaps_the_step_and_reports_instability(nb, arm):
    run = lib_run(arm)
    update, fig = nb["digital_dashboard"](run, sampled_poles)
    text = timed(update, T=0.02, T_R=0.003)                   # 3 ms does not divide 20 ms
    assert "T_R = 3 ms does not divide T: moved to" in text
    t = fig.axes[0].get_lines()[0].get_xdata()
    m = 0.02 / (t[1] - t[0])
    assert abs(m - round(m)) < 1e-6 and f"({round(m)} RK4 steps per sample)" in text
    direct = run(0.02, 0.02 / round(m), 100.0, 20.0, 2.0)
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), direct.e[:, 0], atol=1e-12)
    update(T=0.1, T_R=0.0013)                                 # snapped to T / m or a whole-ms divisor
    t = fig.axes[0].get_lines()[0].get_xdata()
    assert abs(0.1 / (t[1] - t[0]) - round(0.1 / (t[1] - t[0]))) < 1e-6
    text = timed(update, T=0.15, T_R=0.005)
    assert text.startswith("⚠ T = 150 ms") and "diverged at t =" in text and "unstable: |z| =" in text
    assert fig.axes[0].get_title() == "⚠ unstable: the run diverged (see below)"     # the time: in the text
    text = timed(update, T=0.1, kv=25.0)                      # T kv = 2.5 > 2
    assert "sampled loop unstable: |z| = " in text and "T k_v = 2.5" in text
    assert fig.axes[0].title.get_color() == "tab:red" and "⚠" in fig.axes[0].get_title()
    titles = set()
    for T in (0.02, 0.03, 0.05):                              # stable: the title stays, the numbers move
        text = timed(update, T=T)
        assert "sampled loop stable: |z| = " in text and f"T k_v = {20 * T:.3g}" in text
        titles.add(fig.axes[0].get_title())
    assert titles == {"sampled loop stable (cf. Figure 4.3.3)"}


def test_digital_loop_controls_offer_only_divisors(arm):
    controls = s43.digital_loop_controls()
    assert [v for _, v in controls["T_R"].options] == s43.step_choices(0.1)
    seen = []
    dash = Dashboard(lambda **p: seen.append(p) or "", ctlib.course.figures.new_figure()[0], **controls)
    assert seen[-1] == dict(T=0.1, T_R=0.005, kp=100.0, kv=20.0)
    dash.refresh(T=0.035)
    assert [v for _, v in controls["T_R"].options] == s43.step_choices(0.035)
    assert seen[-1]["T"] == 0.035 and seen[-1]["T_R"] == 0.005      # 5 ms divides 35 ms: kept
    dash.refresh(T=0.12)
    assert seen[-1]["T_R"] in s43.step_choices(0.12)
    for T in (0.005, 0.045, 0.15):
        dash.refresh(T=T)
        assert seen[-1]["T_R"] in s43.step_choices(T)
    dash.refresh(kp=300.0, kv=40.0)
    assert seen[-1]["kp"] == 300.0 and seen[-1]["kv"] == 40.0


# --- Van der Pol -----------------------------------------------------------------------------

def vdp_rk4(alpha, x0=(0.1, 0.1), t_final=200.0, dt=0.01):
    """Classical RK4 in plain floats (independent of the notebook's and the check's integrators)."""
    n = int(round(t_final / dt))
    x1, x2 = float(x0[0]), float(x0[1])
    out = np.empty((n + 1, 2))
    out[0] = x1, x2

    def f(a, b):
        return b, -alpha * (a * a - 1.0) * b - a

    for i in range(1, n + 1):
        k1 = f(x1, x2)
        k2 = f(x1 + dt / 2 * k1[0], x2 + dt / 2 * k1[1])
        k3 = f(x1 + dt / 2 * k2[0], x2 + dt / 2 * k2[1])
        k4 = f(x1 + dt * k3[0], x2 + dt * k3[1])
        x1 += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        x2 += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        out[i] = x1, x2
    return np.arange(n + 1) * dt, out


def test_van_der_pol_dashboard_plots_the_run_of_its_slider(nb):
    calls = []

    def run(alpha, x0, t_final, dt):
        calls.append((alpha, t_final, dt))
        return vdp_rk4(alpha, x0, t_final, dt)

    envelope = lambda alpha, r0, t: 2.0 / np.sqrt(1.0 + (4.0 / r0**2 - 1.0) * np.exp(-alpha * t))  # noqa: E731
    update, fig = nb["van_der_pol_dashboard"](run, envelope)
    ax_t, ax_p = fig.axes
    for alpha in (0.1, 0.05, 0.8, 3.0):
        text = timed(update, alpha=alpha)
        t_final = min(240.0, max(60.0, 12.0 / alpha))
        assert calls[-1] == (alpha, t_final, 0.025)
        t, x = vdp_rk4(alpha, (0.1, 0.1), t_final, 0.025)
        l1, l2, env = ax_t.get_lines()[:3]
        np.testing.assert_allclose(l1.get_xdata(), t)
        np.testing.assert_allclose(l1.get_ydata(), x[:, 0])
        np.testing.assert_allclose(l2.get_ydata(), x[:, 1])
        np.testing.assert_allclose(ax_p.get_lines()[0].get_xdata(), x[:, 0])
        np.testing.assert_allclose(ax_p.get_lines()[0].get_ydata(), x[:, 1])
        if alpha <= 0.3:
            np.testing.assert_allclose(env.get_ydata(), envelope(alpha, math.hypot(0.1, 0.1), t))
        else:
            assert np.all(np.isnan(env.get_ydata()))
        amplitude = float(text.split("max x1 = ")[1].split(",")[0])
        assert (1.99 if alpha >= 0.1 else 1.5) < amplitude < 2.03
        assert text.startswith(f"alpha = {alpha:g}: ")
        assert ax_t.get_title() == "Van der Pol oscillator, x(0) = (0.1, 0.1)"    # alpha: on its slider
    with pytest.raises(ValueError, match="alpha must be positive"):
        update(alpha=0.0)


def test_van_der_pol_dashboard_measures_the_published_cycle(nb):
    # mu = 1: amplitude 2.00862, period 6.66329 -- standard values of the Van der Pol limit cycle,
    # found by many independent integrations (not by this code).
    update, _ = nb["van_der_pol_dashboard"](lambda a, x0, tf, dt: vdp_rk4(a, x0, 120.0, 0.01), lambda a, r0, t: t)
    text = update(alpha=1.0)
    amplitude = float(text.split("max x1 = ")[1].split(",")[0])
    period = float(text.split("period = ")[1].split(" s")[0])
    assert amplitude == pytest.approx(2.00862, abs=2e-4) and period == pytest.approx(6.66329, abs=2e-3)


# --- Problem 4.3-1 ---------------------------------------------------------------------------

def flex_closed_form(t, J_m, J_L, k, b, u):
    """Step response from rest in closed form: common motion plus a damped twist."""
    J = J_m + J_L
    J_eq = J_m * J_L / J
    wn, zeta = math.sqrt(k / J_eq), b / (2 * math.sqrt(k * J_eq))
    wd, sigma = wn * math.sqrt(1 - zeta**2), zeta * wn
    static = u * J_L / (k * J)
    phi = math.atan2(zeta, math.sqrt(1 - zeta**2))
    mean, mean_d = u * t**2 / (2 * J), u * t / J
    twist = static * (1 - np.exp(-sigma * t) * np.cos(wd * t - phi) / math.cos(phi))
    twist_d = static * np.exp(-sigma * t) * (sigma * np.cos(wd * t - phi) + wd * np.sin(wd * t - phi)) / math.cos(phi)
    # theta_m = mean + (J_L / J) twist, theta_L = mean - (J_m / J) twist
    return np.column_stack([mean + J_L / J * twist, mean - J_m / J * twist,
                            mean_d + J_L / J * twist_d, mean_d - J_m / J * twist_d])


T_FLEX = np.linspace(0.0, 3.0, 1501)


def test_check_4_3_1_accepts_the_closed_form(capsys):
    x = flex_closed_form(T_FLEX, **s43.FLEX)
    assert s43.check_4_3_1(T_FLEX, x)
    assert "all 4 checks passed" in capsys.readouterr().out
    other = dict(s43.FLEX, k=20.0, u=2.0)
    assert s43.check_4_3_1(T_FLEX, flex_closed_form(T_FLEX, **other), params=other)
    capsys.readouterr()
    assert s43.check_4_3_1(T_FLEX, x, show=False) and capsys.readouterr().out == ""


def test_check_4_3_1_hints_without_the_answer(capsys):
    p = s43.FLEX
    stiff = flex_closed_form(T_FLEX, **dict(p, k=20.0))
    assert not s43.check_4_3_1(T_FLEX, stiff)
    out = capsys.readouterr().out
    assert "compare with the damped frequency the transfer function above predicts" in out
    assert "11.1" not in out and "11.2" not in out                 # the expected frequency is not given
    assert not s43.check_4_3_1(T_FLEX, flex_closed_form(T_FLEX, **dict(p, J_L=0.8)))
    assert "the shaft as a whole" in capsys.readouterr().out
    swapped = flex_closed_form(T_FLEX, **p)[:, [1, 0, 3, 2]]
    assert not s43.check_4_3_1(T_FLEX, swapped)
    assert "the load runs ahead of the motor" in capsys.readouterr().out
    x = flex_closed_form(T_FLEX, **p)
    bad_v = x.copy()
    bad_v[:, 2:] *= 1.1
    assert not s43.check_4_3_1(T_FLEX, bad_v)
    assert "the velocities are off" in capsys.readouterr().out
    assert not s43.check_4_3_1(T_FLEX[:500], x[:500])
    assert "run at least 2 s" in capsys.readouterr().out
    assert not s43.check_4_3_1(T_FLEX, x.T)
    assert "one row per time" in capsys.readouterr().out
    blown = x.copy()
    blown[-1, 0] = np.nan
    assert not s43.check_4_3_1(T_FLEX, blown)
    assert "blew up" in capsys.readouterr().out


def test_check_4_3_1_not_done_is_one_line(capsys):
    assert s43.check_4_3_1(None, None) is None
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "not done yet" in out
    assert ctlib.exercises.check_4_3_1 is s43.check_4_3_1


# --- Problem 4.3-2 ---------------------------------------------------------------------------

def measured(t, x1, n=4):
    """Amplitude and period from the last n sample maxima (a student's simple measurement)."""
    i = np.flatnonzero((x1[1:-1] > x1[:-2]) & (x1[1:-1] >= x1[2:])) + 1
    i = i[-n:]
    return float(x1[i].mean()), float(np.diff(t[i]).mean())


@pytest.fixture(scope="module")
def vdp_answer():
    runs = {alpha: vdp_rk4(alpha) for alpha in (0.1, 0.8)}
    cycle = {alpha: measured(t, x[:, 0]) for alpha, (t, x) in runs.items()}
    return runs, cycle


def test_check_4_3_2_accepts_simulated_runs(vdp_answer, capsys):
    runs, cycle = vdp_answer
    assert s43.check_4_3_2(runs, cycle)
    assert "all 12 checks passed" in capsys.readouterr().out
    assert cycle[0.1][0] == pytest.approx(2.0, abs=1e-3)
    assert cycle[0.1][1] == pytest.approx(2 * math.pi * (1 + 0.1**2 / 16), abs=1e-2)  # small-alpha expansion
    assert ctlib.exercises.check_4_3_2 is s43.check_4_3_2


def test_check_4_3_2_wants_evidence_not_numbers(vdp_answer, capsys):
    runs, cycle = vdp_answer
    # The famous numbers without a simulation: a sine of amplitude 2 and period 2 pi.
    t = np.linspace(0.0, 200.0, 20001)
    fake = np.column_stack([0.1 * np.cos(t) + 0.1 * np.sin(t), -0.1 * np.sin(t) + 0.1 * np.cos(t)])
    fake[len(t) // 4:] *= 20
    fake_runs = {0.1: (t, fake), 0.8: (t, fake)}
    assert not s43.check_4_3_2(fake_runs, {0.1: (2.0, 2 * math.pi), 0.8: (2.0, 2 * math.pi)})
    assert "differs from an independent integration" in capsys.readouterr().out
    assert s43.check_4_3_2(None, {0.1: (2.0, 2 * math.pi), 0.8: (2.0, 2 * math.pi)}) is None
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "not done yet" in out
    assert s43.check_4_3_2(runs, None) is None
    assert "not done yet" in capsys.readouterr().out


def test_check_4_3_2_hints_without_the_answer(vdp_answer, capsys):
    runs, cycle = vdp_answer
    expected = [f"{v:.3f}" for a in (0.1, 0.8) for v in cycle[a]]
    swapped = {0.1: runs[0.8], 0.8: runs[0.1]}
    assert not s43.check_4_3_2(swapped, cycle)
    assert "it looks like the run for alpha = 0.8" in capsys.readouterr().out
    t, x = vdp_rk4(-0.1)                                     # damping with the wrong sign
    assert not s43.check_4_3_2({0.1: (t, x), 0.8: runs[0.8]}, cycle)
    assert "dies out" in capsys.readouterr().out
    short = vdp_rk4(0.1, t_final=40.0)
    assert not s43.check_4_3_2({0.1: short, 0.8: runs[0.8]}, cycle)
    assert "still growing -- run longer" in capsys.readouterr().out
    coarse = vdp_rk4(0.8, dt=0.4)
    assert not s43.check_4_3_2({0.1: runs[0.1], 0.8: coarse}, cycle)
    assert "differs from an independent integration" in capsys.readouterr().out
    omega = {0.1: cycle[0.1], 0.8: (cycle[0.8][0], 2 * math.pi / cycle[0.8][1])}
    assert not s43.check_4_3_2(runs, omega)
    out = capsys.readouterr().out
    assert "angular frequency" in out
    assert not s43.check_4_3_2(runs, {0.1: cycle[0.1], 0.8: (cycle[0.8][0], 2 * math.pi)})
    out += capsys.readouterr().out
    assert "2 pi is the period for small alpha only" in out
    assert not s43.check_4_3_2(runs, {0.1: (1.5, cycle[0.1][1]), 0.8: cycle[0.8]})
    out += capsys.readouterr().out
    assert "is not the largest x1 on the settled cycle" in out
    failing = [line for line in out.splitlines() if line.strip().startswith("✗")]
    assert failing and not any(e in line for e in expected for line in failing)   # no expected value in a hint
    assert not s43.check_4_3_2(runs, {0.1: 2.0, 0.8: cycle[0.8]})
    assert "give the cycle as a pair" in capsys.readouterr().out
    assert not s43.check_4_3_2([runs[0.1], runs[0.8]], cycle)
    assert "must be a dict" in capsys.readouterr().out
    t, x = runs[0.1]
    assert not s43.check_4_3_2({0.1: (t, x + 0.5), 0.8: runs[0.8]}, cycle)
    assert "must start at x(0) = (0.1, 0.1)" in capsys.readouterr().out
