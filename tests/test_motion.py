"""The arm in motion (ctlib.course.motion) and dashboards that play it."""
import io
import math

import numpy as np
import pytest

import ctlib
from ctlib.course import dashboards, figures, motion

from test_dashboards import agg_picture, assert_same_picture


@pytest.mark.parametrize("make", [lambda: ctlib.arms.two_link_planar(a1=1.0, a2=0.7),
                                  ctlib.arms.two_link_polar, ctlib.arms.three_link_planar])
def test_joint_points_end_at_the_hand(make):
    arm = make()
    rng = np.random.default_rng(0)
    q = rng.uniform(-2, 2, size=(7, arm.n))
    if arm.name.lower().find("polar") >= 0:
        q[:, 1] = rng.uniform(0.5, 2.0, 7)           # the prismatic joint's length (m)
    pts = motion.joint_points(arm, q)
    assert pts.shape == (7, arm.n + 1, 3) and np.allclose(pts[:, 0], 0.0)
    for k in range(7):
        hand = np.atleast_1d(arm.fk(q[k]))
        assert np.allclose(pts[k, -1, :2], hand[:2], atol=1e-12)


def test_joint_points_of_a_planar_arm_are_its_links():
    arm = ctlib.arms.two_link_planar(a1=1.0, a2=0.7)
    q = np.array([0.3, -1.1])
    elbow = [math.cos(0.3), math.sin(0.3)]
    hand = [elbow[0] + 0.7 * math.cos(0.3 - 1.1), elbow[1] + 0.7 * math.sin(0.3 - 1.1)]
    assert np.allclose(motion.joint_points(arm, q), [[0, 0, 0], [*elbow, 0], [*hand, 0]])
    qs = np.array([[0.3, -1.1], [1.0, 0.5]])
    assert np.allclose(figures.planar_arm_points(qs, [1.0, 0.7]),
                       [figures.planar_arm_points(qk, [1.0, 0.7]) for qk in qs])   # batched = one by one


def test_joint_points_of_the_puma_end_at_its_fk():
    arm = ctlib.arms.puma560()
    q = np.array([0.1, -0.7, 0.4, 1.0, -0.5, 0.3])
    pts = motion.joint_points(arm, q)
    assert np.allclose(pts[-1], np.asarray(arm.fk(q))[:3, 3], atol=1e-12)
    assert np.linalg.norm(pts[2] - pts[1]) == pytest.approx(0.4318)   # the upper arm, a2
    with pytest.raises(ValueError, match="q: expected 6"):
        motion.joint_points(arm, [0.0, 0.0])


def _dh_points(rows, q):
    """The joint origins by products of 4 x 4 DH matrices, one sample at a time (the definition)."""
    T, out = np.eye(4), [np.zeros(3)]
    for (joint, a, alpha, d, theta), qi in zip(rows, q):
        th, dd = theta + (qi if joint == "revolute" else 0.0), d + (qi if joint == "prismatic" else 0.0)
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0.0, sa, ca, dd], [0.0, 0.0, 0.0, 1.0]])
        out.append(T[:3, 3])
    return np.array(out)


@pytest.mark.parametrize("make", [ctlib.arms.puma560, ctlib.arms.two_link_polar])
def test_joint_points_of_a_spatial_arm_are_the_dh_products(make):
    arm = make()
    rows = motion._dh_rows(arm)
    q = np.random.default_rng(3).uniform(-2.0, 2.0, size=(9, arm.n))
    pts = motion.joint_points(arm, q)
    assert pts.shape == (9, arm.n + 1, 3)
    for k in range(9):
        assert np.allclose(pts[k], _dh_points(rows, q[k]), atol=1e-13)
    assert np.allclose(motion.joint_points(arm, q[4]), pts[4], atol=0)        # one sample = its row


def _run():
    t = np.linspace(0.0, 2.0, 201)
    q = np.stack([np.sin(t), 0.5 * t], 1)
    return t, q


def test_a_view_shows_the_last_sample_at_or_before_t():
    arm = ctlib.arms.two_link_planar()
    fig, (ax,) = figures.new_figure(1, 1)
    view = motion.ArmView(ax, arm)
    t, q = _run()
    desired = figures.planar_arm_points(q[0], [1, 1])[-1] + 0 * q
    view.follow(t, q, desired=desired)
    view.show(1.005)                                   # between samples 100 (1.0 s) and 101
    assert np.allclose(np.c_[view.links.get_data()], figures.planar_arm_points(q[100], [1, 1]))
    assert len(view.trace.get_xdata()) == 101
    assert np.allclose(np.c_[view.target.get_data()].ravel(), desired[100])
    with pytest.raises(ValueError, match="q: expected shape"):
        view.follow(t, q[:, :1])
    with pytest.raises(ValueError, match="3-D axes"):
        motion.ArmView(ax, ctlib.arms.two_link_polar())


def _playing_dashboard():
    arm = ctlib.arms.two_link_planar()
    fig, axes = figures.new_figure(2, 1)
    ax_e, ax_arm = axes
    ax_arm.remove()
    ax_arm = fig.add_subplot(2, 2, 4)
    ax_arm.set(xlim=(-2.2, 2.2), ylim=(-2.2, 2.2), aspect="equal")
    err, = ax_e.plot([], [])
    view = motion.ArmView(ax_arm, arm)
    play = motion.Motion([view], motion.TimeMarker([ax_e]))

    def update(k=1.0, t_final=2.0):
        t = np.linspace(0.0, t_final, int(100 * t_final) + 1)
        q = np.stack([k * np.sin(t), 0.5 * t], 1)
        err.set_data(t, k * np.sin(t))
        figures.fit_limits(ax_e, t, [k * np.sin(t)])
        view.follow(t, q)
        return f"k = {k}"

    return dashboards.Dashboard(update, fig, motion=play, k=(1.0, 0.5, 2.0, 0.1),
                                t_final=(2.0, 1.0, 3.0, 0.5)), view, play


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_frame_redraws_the_arm_as_a_full_drawing_would():
    dash, view, play = _playing_dashboard()
    dash.widget()
    assert dash.clock.value == dash.play.max == 2000            # the end of the run, at first
    full, blits = dash.full_draws, dash.blits
    dash.clock.value = 700
    assert dash.frames == 1 and (dash.full_draws, dash.blits) == (full, blits)   # a frame, nothing else
    assert play.marker.lines[0].get_xdata()[0] == pytest.approx(0.7)
    framed = np.asarray(dash.fig.canvas.buffer_rgba()).copy()
    assert_same_picture(framed, agg_picture(dash))              # the same state, drawn whole by Agg
    assert '&quot;t_ms&quot;: 700' in dash._status.value


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_new_gain_carries_on_from_the_same_time_and_a_longer_run_widens_the_clock():
    dash, view, play = _playing_dashboard()
    dash.widget()
    dash.clock.value = 500
    dash.controls["k"].value = 1.5
    assert play.time == pytest.approx(0.5) and len(view.trace.get_xdata()) == 51
    dash.controls["t_final"].value = 3.0
    assert dash.clock.max == dash.play.max == 3000 and play.time == pytest.approx(0.5)
    dash.speed.value = 0.25
    assert dash.play.step == 10                                 # 40 ms frames at quarter speed


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_the_static_picture_carries_a_strip_of_the_arm():
    from PIL import Image
    dash, view, play = _playing_dashboard()
    dash.widget()
    figure = Image.open(io.BytesIO(dash.live.png()))
    still = Image.open(io.BytesIO(dash._static_png()))
    assert still.size[0] == figure.size[0] and still.size[1] > figure.size[1] * 1.2
    strip = play.strip(n=4)
    assert [ax.get_title() for ax in strip.axes] == ["t = 0 s", "t = 0.67 s", "t = 1.3 s", "t = 2 s"]


def test_a_3d_view_of_the_puma():
    arm = ctlib.arms.puma560()
    from matplotlib.figure import Figure
    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    view = motion.ArmView(ax, arm)
    t = np.linspace(0, 1, 11)
    view.follow(t, np.outer(t, [0.5, -0.3, 0.2, 0.0, 0.4, 0.0]))
    view.show(1.0)
    x, y, z = view.links.get_data_3d()
    assert np.allclose([x[-1], y[-1], z[-1]], np.asarray(arm.fk([0.5, -0.3, 0.2, 0.0, 0.4, 0.0]))[:3, 3])


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_shorter_run_clamps_the_clock_without_a_frame_of_its_own():
    dash, view, play = _playing_dashboard()
    dash.widget()
    dash.controls["t_final"].value = 3.0
    dash.clock.value = 2800
    frames = dash.frames
    dash.controls["t_final"].value = 1.0           # the run ends before the time shown
    assert dash.clock.value == dash.clock.max == 1000 and dash.frames == frames
    assert play.time == pytest.approx(1.0) and len(view.trace.get_xdata()) == 101


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_the_static_picture_shows_the_instant_played_last():
    from PIL import Image
    dash, view, play = _playing_dashboard()
    dash.widget()
    dash.clock.value = 300                         # a frame after the first picture
    shown = np.asarray(dash.live.canvas.buffer_rgba())
    still = np.asarray(Image.open(io.BytesIO(dash._static_png())).convert("RGBA"))
    assert np.array_equal(still[: shown.shape[0], : shown.shape[1]], shown)
