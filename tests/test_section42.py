# test_section42.py - tests of notebook 4.2 (path generation) and its checks in ctlib.section42.
"""The notebook's workspace test and dashboards (read from its cells and run here, every slider
moved, plotted data compared with a direct computation), the library's polynomial coefficients
against the derivations, and the Problem 4.2-x checks with right and wrong answers (a wrong answer
gets a hint, never the expected value)."""
import pathlib
import time

import numpy as np
import pytest
import sympy as sp
from matplotlib.figure import Figure

import ctlib
import notebook_code
from ctlib import section42 as s42
from ctlib.course import dashboards, figures, motion

NOTEBOOK = pathlib.Path(__file__).resolve().parents[1] / "notebooks" / "4.2-path-generation.ipynb"
NOTEBOOK_DEFINES = ("def workspace_message", "def circle_dashboard", "VIA_TIMES = ", "def profile_figure",
                    "def lfpb_dashboard", "def minimum_time_dashboard")


@pytest.fixture(scope="module")
def nb():
    """The notebook's workspace test and dashboards, executed from its cells (what a student runs)."""
    ns = {"np": np, "ctlib": ctlib, "Figure": Figure, "Dashboard": dashboards.Dashboard,
          **{name: getattr(figures, name) for name in ("new_figure", "style", "fit_limits", "draw_planar_arm")},
          **{name: getattr(motion, name) for name in ("ArmView", "Motion", "TimeMarker")}}
    return notebook_code.namespace(NOTEBOOK.name, NOTEBOOK_DEFINES, ns)


def timed(update, **params):
    """Call a dashboard update, print its duration and return its text."""
    start = time.perf_counter()
    text = update(**params)
    print(f"{update.__qualname__}({params}): {1e3 * (time.perf_counter() - start):.2f} ms")
    return text


def test_the_module_holds_only_the_checks():
    # the derivations and dashboards are the notebook's; nothing here computes an exercise's answer
    assert set(s42.__all__) == {"PROBLEM_4_2_2", "check_4_2_1", "check_4_2_2", "check_4_2_2b", "check_4_2_3",
                                "check_4_2_4", "check_4_2_4b"}
    for name in ("cubic_system", "lfpb_conditions", "minimum_time_switch", "circle_tracing", "via_point_paths"):
        assert not hasattr(s42, name), name


# --- Example 4.2-1 ---------------------------------------------------------------------

@pytest.mark.parametrize("center, radius, a1, a2, expected", [
    ((2.0, 1.0), 0.5, 2.0, 2.0, None),
    ((3.8, 0.0), 0.5, 2.0, 2.0, "beyond the reach a1 + a2 = 4 m"),
    ((0.5, 0.0), 0.2, 2.0, 1.0, "inside the unreachable disc r < |a1 - a2| = 1 m"),
    ((1.1, 0.0), 0.2, 2.0, 1.0, "passes r = 0.9 m from the base, inside the unreachable disc"),
    ((3.5, 0.0), 0.5, 2.0, 2.0, "touches the edge"),
    ((0.0, 0.0), 0.3, 2.0, 2.0, None),                         # around the base, a1 = a2
    ((0.3, 0.0), 0.3, 2.0, 2.0, "touches the edge"),           # through the base: folded arm
])
def test_workspace_message(nb, center, radius, a1, a2, expected):
    message = nb["workspace_message"](center, radius, a1, a2)
    if expected is None:
        assert message is None
        path = ctlib.paths.joint_space(ctlib.paths.circle(center, radius), a1, a2)
        path(np.linspace(0.0, 2 * np.pi, 401))                  # evaluates without error
    else:
        assert expected in message


def test_workspace_message_agrees_with_the_joint_space_path(nb):
    rng = np.random.default_rng(1)
    for _ in range(40):
        center, radius = rng.uniform(-4, 4, 2), rng.uniform(0.1, 2.0)
        path = ctlib.paths.joint_space(ctlib.paths.circle(center, radius), 2.0, 1.5)
        try:
            path(np.linspace(0.0, 2 * np.pi, 2001))
            fails = False
        except ValueError:
            fails = True
        assert (nb["workspace_message"](center, radius, 2.0, 1.5) is not None) == fails


# --- dashboards ---------------------------------------------------------------------------

def _circle_views(motion):
    """The arm on the chosen branch and the faint other elbow, by their legend labels."""
    arm, = [v for v in motion.views if v.links.get_label().startswith("arm")]
    other, = [v for v in motion.views if v.links.get_label() == "other elbow"]
    return arm, other


def test_circle_dashboard(nb):
    update, fig, motion = nb["circle_dashboard"](2.0, 2.0)
    text = timed(update)
    assert "FK(IK) misses the circle by at most" in text and "elbow down" in text
    view, other = _circle_views(motion)
    for t in (0.0, 1.3, 4.0):
        text = timed(update, elbow="up")
        motion.show(t)
        k = np.searchsorted(view.t, t, side="right") - 1
        hand = np.array(view.links.get_data())[:, -1]
        np.testing.assert_allclose(hand, [2 + 0.5 * np.cos(view.t[k]), 1 + 0.5 * np.sin(view.t[k])], atol=1e-12)
        np.testing.assert_allclose(np.array(view.trace.get_data())[:, -1], hand, atol=1e-12)
        np.testing.assert_allclose(np.array(view.target.get_data()).ravel(), hand, atol=1e-12)
        np.testing.assert_allclose(np.array(other.links.get_data())[:, -1], hand, atol=1e-12)   # same hand,
        assert np.hypot(*(np.array(other.links.get_data())[:, 1] - np.array(view.links.get_data())[:, 1])) > 0.1  # other elbow
        theta2 = np.unwrap(np.radians(fig.axes[2].get_lines()[0].get_ydata()))
        assert (theta2 < 0).all()                                    # elbow up: theta2 < 0
        assert motion.marker.lines[0].get_xdata()[0] == pytest.approx(t)
    text = timed(update, x_c=3.8, y_c=0.0)
    assert text.startswith("⚠ circle leaves the workspace: its farthest point is r = 4.3 m")   # the numbers:
    assert fig.axes[0].get_title() == "⚠ circle leaves the workspace (see below)"             # in the text
    assert fig.axes[0].title.get_color() == "tab:red"
    motion.show(2.0)
    assert np.isnan(np.array(view.links.get_data(), dtype=float)[:, 1:]).all()      # no arm drawn (the base stays)
    text = timed(update, x_c=-1.0, y_c=2.0, radius=0.8)               # any reachable circle
    motion.show(2.0)
    assert "misses the circle by" in text and np.isfinite(np.array(view.links.get_data())).all()


def test_circle_dashboard_joint_limits_hold_the_curves_and_stay(nb):
    # fixed limits (a change redraws the whole figure): theta2 0..180 deg (down) or -180..0 (up), theta1 on
    # quarter turns around its curve; every reachable circle's curves lie inside them
    update, fig, _ = nb["circle_dashboard"](2.0, 2.0)
    rng = np.random.default_rng(7)
    for _ in range(60):
        x_c, y_c, radius, elbow = *rng.uniform(-3.5, 3.5, 2), rng.uniform(0.1, 2.0), rng.choice(["down", "up"])
        if nb["workspace_message"]((x_c, y_c), radius, 2.0, 2.0) is None:
            update(x_c=x_c, y_c=y_c, radius=radius, elbow=elbow)
            for ax in fig.axes[1:]:
                lo, hi = ax.get_ylim()
                y = ax.get_lines()[0].get_ydata()
                assert lo <= y.min() and y.max() <= hi and lo % 90 == 0 and hi % 90 == 0
            assert fig.axes[2].get_ylim() == ((0, 180) if elbow == "down" else (-180, 0))
    limits = set()
    for x_c in np.arange(1.5, 2.61, 0.1):                         # the book's circle, moved along x
        update(x_c=x_c)
        limits.add(tuple(ax.get_ylim() + ax.get_xlim() for ax in fig.axes[1:]))
    assert len(limits) == 1


def test_circle_dashboard_joint_plot_matches_the_ik(nb):
    update, fig, motion = nb["circle_dashboard"](2.0, 2.0)
    for params in (dict(), dict(x_c=1.5, y_c=-1.0, radius=0.7, elbow="up")):
        timed(update, **params)
        center = (params.get("x_c", 2.0), params.get("y_c", 1.0))
        circle = ctlib.paths.circle(center, params.get("radius", 0.5))
        for j in range(2):
            t_line, deg = fig.axes[1 + j].get_lines()[0].get_data()
            q = ctlib.paths.joint_space(circle, 2.0, 2.0, params.get("elbow", "down"))(t_line)[0]
            np.testing.assert_allclose(np.cos(np.radians(deg)), np.cos(q[:, j]), atol=1e-9)
            np.testing.assert_allclose(np.sin(np.radians(deg)), np.sin(q[:, j]), atol=1e-9)


@pytest.fixture
def circle_dash(nb):
    """The notebook's circle dashboard, built by its own cell, with its widgets (no page)."""
    ns = dict(nb, A1=2.0, A2=2.0)
    notebook_code.namespace(NOTEBOOK.name, ("update_circle, fig_circle",), ns)
    dash = ns["dash_circle"]
    dash.widget()
    return dash


needs_ipympl = pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")


@needs_ipympl
def test_circle_dashboard_plays_the_ik_path(circle_dash):
    dash = circle_dash
    view, other = _circle_views(dash.motion)
    assert dash.clock.max == dash.play.max == round(2000 * np.pi)     # one turn, 2 pi s, in ms
    full, blits = dash.full_draws, dash.blits
    frames = dash.frames
    dash.clock.value = 1700
    assert dash.frames == frames + 1 and (dash.full_draws, dash.blits) == (full, blits)   # a frame, nothing else
    k = np.searchsorted(view.t, 1.7, side="right") - 1
    circle = ctlib.paths.circle((2.0, 1.0), 0.5)
    for v, elbow in ((view, "down"), (other, "up")):
        q = ctlib.paths.joint_space(circle, 2.0, 2.0, elbow)(view.t)[0]          # a direct IK run
        drawn = np.array(v.links.get_data()).T
        np.testing.assert_allclose(drawn, motion.joint_points(v.arm, q[k])[:, :2], atol=1e-12)
    assert len(view.trace.get_xdata()) == k + 1
    np.testing.assert_allclose(np.array(view.target.get_data()).ravel(), circle(view.t[k])[0], atol=1e-12)
    assert [line.get_xdata()[0] for line in dash.motion.marker.lines] == [pytest.approx(1.7)] * 2


@needs_ipympl
def test_circle_dashboard_keeps_the_time_when_the_circle_changes(circle_dash):
    dash = circle_dash
    view, _ = _circle_views(dash.motion)
    dash.clock.value = 2500
    dash.refresh(radius=1.0, elbow="up")
    assert dash.motion.time == pytest.approx(2.5) and dash.clock.value == 2500
    k = np.searchsorted(view.t, 2.5, side="right") - 1
    q = ctlib.paths.joint_space(ctlib.paths.circle((2.0, 1.0), 1.0), 2.0, 2.0, "up")(view.t[k])[0]
    np.testing.assert_allclose(np.array(view.links.get_data()).T, motion.joint_points(view.arm, q)[:, :2],
                               atol=1e-12)
    dash.refresh(x_c=3.8, y_c=0.0)                          # out of reach: no arm, the clock stays
    assert dash.error is None and dash.clock.max == round(2000 * np.pi) and dash.clock.value == 2500


def mean_cubic_accelerations(times, q, qd):
    """The notebook's via accelerations, computed another way: one-sided limits of the cubic."""
    cub = ctlib.paths.cubic(times, q, qd)
    inner = np.asarray(times[1:-1], dtype=float)
    before, after = cub(inner - 1e-9)[2][:, 0], cub(inner + 1e-9)[2][:, 0]
    return np.concatenate([[0.0], (before + after) / 2, [0.0]])


def test_via_dashboard(nb):
    times, q_via = nb["VIA_TIMES"], nb["VIA_Q"]
    update, fig = nb["via_dashboard"](times, q_via, mean_cubic_accelerations)
    text = timed(update)
    assert text.startswith("cubic: peak |q''|") and "quintic" in text
    t, q = fig.axes[0].get_lines()[0].get_data()          # cubic position
    np.testing.assert_allclose(np.interp(times, t, q), q_via, atol=1e-9)
    t, qd = fig.axes[1].get_lines()[0].get_data()
    np.testing.assert_allclose(np.interp(times, t, qd), [0, 20, 10, 0, 0], atol=1e-9)
    text = timed(update, v1=80.0, v2=-40.0, v3=30.0, show_quintic=False)
    assert "quintic" not in text
    assert len(fig.axes[0].get_lines()[1].get_xdata()) == 0          # quintic hidden
    t, qd = fig.axes[1].get_lines()[0].get_data()
    np.testing.assert_allclose(np.interp(times, t, qd), [0, 80, -40, 30, 0], atol=1e-9)
    # every slider moves the plotted data: compare with a direct computation at that value
    for kwargs in (dict(v1=-35.0), dict(v2=55.0), dict(v3=-90.0)):
        text = timed(update, **kwargs)
        qd_via = np.array([0.0, kwargs.get("v1", 20.0), kwargs.get("v2", 10.0), kwargs.get("v3", 0.0), 0.0])
        direct = ctlib.paths.cubic(times, q_via, qd_via)(t)
        for ax, y in zip(fig.axes, direct):
            np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), y[:, 0], atol=1e-9)
        qui = ctlib.paths.quintic(times, q_via, qd_via, mean_cubic_accelerations(times, q_via, qd_via))(t)
        for ax, y in zip(fig.axes, qui):
            np.testing.assert_allclose(ax.get_lines()[1].get_ydata(), y[:, 0], atol=1e-6)
        co = ctlib.paths.cubic(times, q_via, qd_via).coeffs[:, :, 0]     # (4.2.5): q'' = 2c + 6d tau
        jumps = 2 * co[1:, 2] - (2 * co[:-1, 2] + 6 * co[:-1, 3] * np.diff(times)[:-1])
        assert f"by {', '.join(f'{j:+.0f}' for j in jumps)} deg/s^2" in text


def test_lfpb_dashboard(nb):
    update, fig = nb["lfpb_dashboard"](q0=0.0, q1=90.0, T=2.0)
    text = timed(update)
    assert "t_b = 0.5 s, v = 60 deg/s" in text
    t, q = fig.axes[2].get_lines()[0].get_data()
    assert q[0] == pytest.approx(0.0) and q[-1] == pytest.approx(90.0)
    t, qd = fig.axes[1].get_lines()[0].get_data()
    assert qd.max() == pytest.approx(60.0)
    text = timed(update, given="v", v=70.0)
    assert "t_b = 0.714 s" in text                             # (70 * 2 - 90) / 70
    for kwargs in (dict(given="t_b", t_blend=0.3), dict(given="v", v=80.0)):
        timed(update, **kwargs)
        key = {"t_blend": kwargs["t_blend"]} if "t_blend" in kwargs else {"velocity": kwargs["v"]}
        direct = ctlib.paths.lfpb([0.0, 2.0], [0.0, 90.0], **key)(t)
        for ax, y in zip(fig.axes, (direct[2], direct[1], direct[0])):
            np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), y[:, 0], atol=1e-9)
    for kwargs, words in ((dict(given="v", v=100.0), "reachable velocities lie between 45"),
                          (dict(given="t_b", t_blend=1.2), "blend time too long"),
                          (dict(given="v", v=45.0), "cannot be reached")):
        text = timed(update, **kwargs)
        assert text.startswith("⚠ infeasible") and words in text
        assert fig.axes[0].get_title() == f"⚠ infeasible {'velocity' if 'v' in kwargs else 'blend time'} (see below)"
        assert len(fig.axes[0].get_lines()[0].get_xdata()) == 0


def test_minimum_time_dashboard(nb):
    update, fig = nb["minimum_time_dashboard"]()
    text = timed(update)
    assert "t_s = 1.000 s, t_f = 2.000 s" in text
    t, qdd = fig.axes[0].get_lines()[0].get_data()
    assert set(np.round(np.unique(qdd), 9)) == {-90.0, 0.0, 90.0}
    text = timed(update, a_max=10.0, q_f=-90.0)
    assert "t_s = 3.000 s, t_f = 6.000 s" in text
    t, q = fig.axes[2].get_lines()[0].get_data()
    assert q[-1] == pytest.approx(-90.0)
    for a_max, q_f in ((200.0, 90.0), (90.0, 45.0)):             # each slider alone
        timed(update, a_max=a_max, q_f=q_f)
        t = fig.axes[0].get_lines()[0].get_xdata()
        direct = ctlib.paths.minimum_time(0.0, q_f, a_max)(t)
        for ax, y in zip(fig.axes, (direct[2], direct[1], direct[0])):
            np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), y[:, 0], atol=1e-9)


# --- the library against the derivations ----------------------------------------------------

def hermite(tau, T, start, end):
    """The polynomial in tau with derivatives 0, 1, ... equal to ``start`` at 0 and ``end`` at T, solved here."""
    c = sp.symbols(f"c0:{2 * len(start)}")
    poly = sum(ci * tau**i for i, ci in enumerate(c))
    conditions = [sp.Eq(sp.diff(poly, tau, k).subs(tau, at), value)
                  for at, values in ((0, start), (T, end)) for k, value in enumerate(values)]
    return sp.Poly(poly.subs(sp.solve(conditions, c)), tau)


def test_library_polynomials_are_the_derived_ones():
    # the notebook's derivations, (4.2.6)-(4.2.7) and Problem 4.2-4, against ctlib.paths on numbers
    tau = sp.Symbol("tau")
    T, q0, q1, v0, v1, a0, a1 = np.random.default_rng(4).uniform(0.5, 2.0, 7)
    want = hermite(tau, T, (q0, v0), (q1, v1)).all_coeffs()[::-1]
    np.testing.assert_allclose(np.array(ctlib.paths.cubic_coefficients(T, q0, q1, v0, v1), float),
                               np.array(want, float), rtol=1e-12)
    want = hermite(tau, T, (q0, v0, a0), (q1, v1, a1)).all_coeffs()[::-1]
    np.testing.assert_allclose(np.array(ctlib.paths.quintic_coefficients(T, q0, q1, v0, v1, a0, a1), float),
                               np.array(want, float), rtol=1e-12)


# --- exercise checks ------------------------------------------------------------------------

Q0, QF, V0, VF, AM, T0, SIGMA = sp.symbols("q_0 q_f v_0 v_f a_M t_0 sigma", real=True)
TS_RIGHT = T0 + (sp.sqrt(SIGMA * AM * (QF - Q0) + (V0**2 + VF**2) / 2) - SIGMA * V0) / AM


@pytest.mark.parametrize("check", [s42.check_4_2_1, s42.check_4_2_2, s42.check_4_2_2b, s42.check_4_2_3,
                                   s42.check_4_2_4, s42.check_4_2_4b])
def test_checks_report_the_placeholder_in_one_line(check, capsys):
    assert check(None) is None
    out = capsys.readouterr().out
    assert "not done yet" in out and out.count("\n") == 1
    assert getattr(ctlib.exercises, check.__name__) is check          # found through ctlib.exercises


@pytest.mark.parametrize("q0, qf, v0, vf, a, t0, sigma", [
    (0.0, 10.0, 0.0, 0.0, 10.0, 0.0, 1), (1.0, -2.0, 0.0, 0.0, 3.0, 0.5, -1), (0.0, 10.0, 2.0, -3.0, 10.0, 0.0, 1),
    (0.0, 4.0, 1.0, 3.0, 2.0, 1.0, 1), (0.0, 1.0, 4.0, 0.0, 2.0, 0.0, -1), (1.0, -2.0, 1.0, 1.5, 3.0, 0.0, -1)])
def test_switching_time_formula_is_the_minimum_time_switch(q0, qf, v0, vf, a, t0, sigma):
    # the formula the check accepts, with the sign of the minimum-time path, against ctlib.paths
    values = {Q0: q0, QF: qf, V0: v0, VF: vf, AM: a, T0: t0, SIGMA: sigma}
    expected = ctlib.paths.minimum_time(q0, qf, a, v0=v0, vf=vf, t0=t0).t_switch
    assert float(TS_RIGHT.subs(values)) == pytest.approx(expected, abs=1e-12)


def test_check_4_2_1(capsys):
    assert s42.check_4_2_1(TS_RIGHT)
    # other assumptions on the symbols are fine: symbols are matched by name
    q0, qf, am, t0 = sp.symbols("q_0 q_f a_M t_0", positive=True)
    assert s42.check_4_2_1(TS_RIGHT.subs({Q0: q0, QF: qf, AM: am, T0: t0}))
    capsys.readouterr()
    assert not s42.check_4_2_1(T0 + sp.sqrt((QF - Q0) / AM))                  # (4.2.11) only
    out = capsys.readouterr().out
    assert "✓ rest to rest: (4.2.11)" in out and "has no sigma" in out and "instead of q_f" in out
    assert not s42.check_4_2_1(TS_RIGHT - T0)
    assert "add t_0" in capsys.readouterr().out
    wrong = T0 + 2 * (TS_RIGHT - T0)
    assert not s42.check_4_2_1(wrong)
    out = capsys.readouterr().out
    # the hint reports where the student's switch leads, never the right t_s (1 s, 3 s, ...)
    assert "expected" not in out and "t_s = 1 s" not in out
    assert not s42.check_4_2_1(TS_RIGHT + sp.Symbol("t_f"))
    assert "yours also has t_f" in capsys.readouterr().out
    assert not s42.check_4_2_1(lambda *args: 1.0)
    assert "not a Python function" in capsys.readouterr().out
    assert not s42.check_4_2_1(sp.Eq(sp.Symbol("t_s"), TS_RIGHT))
    assert "not an equation" in capsys.readouterr().out


T_ = sp.Symbol("t")
CUBICS_RIGHT = (-25 * T_**2 + 30 * T_**3,                                      # solved by hand from (4.2.6)
                5 + 40 * (T_ - 1) - 65 * (T_ - 1) ** 2 + 30 * (T_ - 1) ** 3)


def test_check_4_2_2(capsys):
    assert s42.check_4_2_2(CUBICS_RIGHT)
    assert s42.check_4_2_2([sp.expand(p) for p in CUBICS_RIGHT])
    capsys.readouterr()
    tau = T_
    our_copy = (-25 * tau**2 - 50 * tau**3, CUBICS_RIGHT[1])            # d with "- T": (2(0-5) - 40) = -50
    assert not s42.check_4_2_2(our_copy)
    assert "d as our copy of (4.2.7) reads it" in capsys.readouterr().out
    local = (CUBICS_RIGHT[0], CUBICS_RIGHT[1].subs(T_, T_ + 1))               # interval 2 in tau
    assert not s42.check_4_2_2(local)
    assert "local time tau" in capsys.readouterr().out
    assert not s42.check_4_2_2((CUBICS_RIGHT[0] + T_**4, CUBICS_RIGHT[1]))
    assert "degree 4" in capsys.readouterr().out
    assert not s42.check_4_2_2(CUBICS_RIGHT[0])
    assert "give a pair" in capsys.readouterr().out
    assert not s42.check_4_2_2((CUBICS_RIGHT[0], CUBICS_RIGHT[1] + sp.Symbol("T")))
    assert "only the symbols t" in capsys.readouterr().out


def test_check_4_2_2b(capsys):
    # q''(1-) = 4 v - 30 and q''(1+) = 30 - 4 v (by hand from (4.2.7) with T = 1): v = 7.5
    assert s42.check_4_2_2b(7.5)
    assert s42.check_4_2_2b(sp.Rational(15, 2))
    capsys.readouterr()
    assert not s42.check_4_2_2b(40)
    out = capsys.readouterr().out
    assert "table's velocity" in out and "from 130 to -130" in out and "7.5" not in out
    assert not s42.check_4_2_2b("fast")
    assert "as a number" in capsys.readouterr().out


TB = sp.Symbol("t_b", positive=True)


def test_check_4_2_3(capsys):
    right = (5 - 20 * TB) / (1 - TB)                   # (q_k+1 - q_k - t_b (0 + 40) / 2) / (1 - t_b)
    assert s42.check_4_2_3([right, right])
    capsys.readouterr()
    assert not s42.check_4_2_3([5 / (1 - TB), right])
    out = capsys.readouterr().out
    assert "rest-to-rest value" in out and "✓ interval 2" in out
    assert not s42.check_4_2_3([1.25, 1.25])                                  # the value at t_b = 0.2 only
    assert "does not depend on t_b" in capsys.readouterr().out
    assert not s42.check_4_2_3([right + 1, right])
    out = capsys.readouterr().out
    assert "would cover" in out and "needs q_k+1 - q_k = 5" in out
    assert not s42.check_4_2_3(right)
    assert "give a pair" in capsys.readouterr().out


QUINTIC_SYMBOLS = sp.symbols("tau T q_0 q_1 v_0 v_1 a_0 a_1")


def test_check_4_2_4(capsys):
    tau, T, q0, q1, v0, v1, a0, a1 = QUINTIC_SYMBOLS
    assert s42.check_4_2_4(hermite(tau, T, (q0, v0, a0), (q1, v1, a1)).as_expr())
    capsys.readouterr()
    assert not s42.check_4_2_4(hermite(tau, T, (q0, v0), (q1, v1)).as_expr())
    out = capsys.readouterr().out
    assert "✓ q(T) = q_1" in out and "✗ q''(0) = a_0 fails" in out and "✗ q''(T) = a_1 fails" in out
    assert not s42.check_4_2_4(tau**6)
    assert "degree 6" in capsys.readouterr().out
    assert not s42.check_4_2_4(sp.sin(tau))
    assert "not a polynomial" in capsys.readouterr().out


def test_check_4_2_4b(capsys):
    _, T, q0, q1 = QUINTIC_SYMBOLS[:4]
    assert s42.check_4_2_4b(15 * (q1 - q0) / (8 * T))                    # the classic 15/8 of the average
    capsys.readouterr()
    assert not s42.check_4_2_4b(3 * (q1 - q0) / (2 * T))
    assert "peak velocity of the rest-to-rest cubic" in capsys.readouterr().out
    assert not s42.check_4_2_4b(15 * sp.Abs(q1 - q0) / (8 * T))
    assert "signed velocity" in capsys.readouterr().out
    assert not s42.check_4_2_4b(2 * (q1 - q0) / T)
    out = capsys.readouterr().out
    assert "by symmetry" in out and "1.875" not in out
