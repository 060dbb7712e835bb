"""The dashboard wrapper, the standard figures and the exercise checklist."""
import math

import numpy as np
import pytest

import ctlib
from ctlib.course import dashboards, figures


def test_dashboard_calls_update_once_and_catches_errors():
    fig, axes = figures.new_figure(1, 1)
    (line,) = axes[0].plot([0, 1], [0, 0])
    calls = []

    def update(k=1.0, shape="flat", show=True):
        calls.append((k, shape, show))
        if k < 0:
            raise ValueError("k must be non-negative")
        line.set_ydata([0, k])
        return f"slope {k:g}"

    dash = dashboards.Dashboard(update, fig, k=(1.0, -1.0, 5.0, 0.5), shape=["flat", "steep"],
                                show=True)
    assert calls == [(1.0, "flat", True)] and dash.text == "slope 1"
    assert dash.refresh(k=2.5) == "slope 2.5" and list(line.get_ydata()) == [0, 2.5]
    text = dash.refresh(k=-1.0)                       # an error becomes a message, not a traceback
    assert text.startswith("⚠") and "non-negative" in text
    assert isinstance(dash.error, ValueError) and "⚠" in axes[0].get_title()
    assert len(dash.times) == 3 and all(t >= 0 for t in dash.times)
    widget = dash.widget()
    assert len(widget.children) == 3
    png = dash.render()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(dash.render_times) >= 1
    with pytest.raises(TypeError, match="cannot make a control"):
        dashboards.control(object(), "x")


def test_plot_response_and_update_lines():
    arm = ctlib.arms.two_link_planar()
    ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    res = ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 100, 20), ref, 1.0)
    fig, axes = figures.plot_response(res, what=("q", "e", "tau"))
    assert [ax.get_ylabel() for ax in axes] == ["joint angle (rad)", "tracking error (rad)",
                                                 "torque (N m)"]
    assert axes[-1].get_xlabel() == "time t (s)"
    res2 = ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 400, 40), ref, 1.0)
    figures.update_lines(axes, res2, what=("q", "e", "tau"))
    assert np.allclose(axes[1].get_lines()[1].get_ydata(), res2.e[:, 1])
    fig, axes = figures.plot_response(res, what=("loge", "tau"), caps={"tau": 50.0})
    assert axes[0].get_yscale() == "log" and np.allclose(axes[0].get_lines()[0].get_ydata(), abs(res.e[:, 0]))
    assert axes[1].get_ylim()[1] <= 50.0 * 1.1     # the cap holds the torque axis
    pts = figures.planar_arm_points([0.0, math.pi / 2], [1.0, 1.0])
    assert np.allclose(pts, [[0, 0], [1, 0], [1, 1]])


def test_checklist(capsys):
    c = ctlib.course.checks.Checklist("Problem X")
    c.check(True, "right")
    c.check(False, "shown when right", "q(1) should be 5, got 4")
    assert c.done() is False
    out = capsys.readouterr().out
    assert "1 of 2 checks failed" in out and "✗ q(1) should be 5, got 4" in out
    with pytest.raises(AttributeError):
        ctlib.exercises.check_9_9_9


def test_simulate_many_equals_one_by_one():
    arm = ctlib.arms.two_link_planar()
    ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    jobs = [dict(arm=arm, controller=ctlib.controllers.digital_computed_torque(arm, kp, 20.0),
                 reference=ref, t_final=1.0, Ts=0.01) for kp in (50.0, 100.0, 150.0)]
    together = ctlib.simulate_many(jobs, workers=2)
    for job, res in zip(jobs, together):
        assert np.array_equal(ctlib.simulate(**job).q, res.q)
