"""The dashboard wrapper, the standard figures and the exercise checklist."""
import math
import re

import numpy as np
import pytest

import ctlib
from ctlib.course import canvas, dashboards, figures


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


def test_a_dashboard_running_two_simulations_says_what_failed_as_one_run_would():
    arm = ctlib.arms.two_link_planar()
    ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    fig, axes = figures.new_figure(1, 1)

    def update(dt=1e-3):
        jobs = [dict(arm=arm, controller=ctlib.controllers.computed_torque(arm, 100.0, 20.0),
                     reference=ref, t_final=0.2, dt=step) for step in (1e-3, dt)]
        runs = ctlib.simulate_many(jobs, workers=2)
        return f"{len(runs)} runs"

    dash = dashboards.Dashboard(update, fig, dt=(1e-3, -1e-3, 1e-2, 1e-3))
    assert dash.text == "2 runs"
    text = dash.refresh(dt=-1e-3)
    assert isinstance(dash.error, ValueError) and text == f"⚠ {dash.error}"
    assert "the step dt must be a positive" in text and "simulations failed" not in text


def test_simulate_many_equals_one_by_one():
    arm = ctlib.arms.two_link_planar()
    ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    jobs = [dict(arm=arm, controller=ctlib.controllers.digital_computed_torque(arm, kp, 20.0),
                 reference=ref, t_final=1.0, Ts=0.01) for kp in (50.0, 100.0, 150.0)]
    together = ctlib.simulate_many(jobs, workers=2)
    for job, res in zip(jobs, together):
        assert np.array_equal(ctlib.simulate(**job).q, res.q)


def _ramp_dashboard():
    fig, axes = figures.new_figure(2, 1)
    t = np.linspace(0.0, 1.0, 200)
    lines = [axes[0].plot(t, t)[0], axes[1].plot(t, t)[0]]
    axes[0].legend(["ramp"])

    def update(k=1.0):
        for line in lines:
            line.set_ydata(k * t)
        for ax in axes:
            figures.fit_limits(ax, t, [k * t])     # refits at every call, as dashboards do
        axes[0].set_title(f"k = {k:g}")
        return f"k = {k:g}"

    return dashboards.Dashboard(update, fig, k=(1.0, 0.1, 10.0, 0.1)), axes


def agg_picture(dash):
    """The figure as matplotlib's Agg draws it whole, nothing animated (not the dashboard's path)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    live = dash.live
    canvas = live.canvas
    canvas.mpl_disconnect(live.draw_cid)
    animated = [a for a in live._animated() + (dash.motion.artists() if dash.motion else []) if a.get_animated()]
    for a in animated:
        a.set_animated(False)
    engine = dash.fig.get_layout_engine()
    dash.fig.set_layout_engine("none")          # the axes where they are (a new layout moves them a little)
    try:
        FigureCanvasAgg.draw(canvas)
        return np.asarray(canvas.buffer_rgba()).copy()
    finally:
        dash.fig.set_layout_engine(engine)
        for a in animated:
            a.set_animated(True)
        live.draw_cid = canvas.mpl_connect("draw_event", live._on_draw)


def assert_same_picture(shown, drawn, spared=40):
    """The same picture but for rounding and a few pixels of drawing order.

    Texts and legends are blended from kept sprites (within 2 of 255 levels), and a line
    drawn over the kept background lies over the axes' spines where Agg draws it under
    them: at most ``spared`` pixels (of ~400,000) may differ by more.  A missing, stale or
    moved text or line differs in hundreds.
    """
    diff = np.abs(shown.astype(int) - drawn.astype(int)).max(axis=2)
    off = np.argwhere(diff > 2)
    assert len(off) <= spared, f"{len(off)} pixels differ by more than 2 of 255 (at {off[:3].tolist()} ...)"


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_live_redraw_blits_what_a_full_drawing_would_show():
    dash, axes = _ramp_dashboard()
    dash.widget()
    assert dash.full_draws == 1 and dash.blits == 0
    dash.controls["k"].value = 1.1               # the data leave the y axes: they grow, with room
    assert dash.full_draws + dash.axes_draws == 2 and axes[0].get_ylim()[1] > 1.1 * 1.15
    for k in (1.2, 1.3):                         # small steps now fit: only the lines are drawn
        dash.controls["k"].value = k
    assert dash.blits == 2 and dash.full_draws + dash.axes_draws == 2
    assert axes[0].get_title() == "k = 1.3" and dash.history[-1] == {"k": 1.3}
    blitted = np.asarray(dash.fig.canvas.buffer_rgba()).copy()
    assert_same_picture(blitted, agg_picture(dash))
    dash.live.invalidate()                       # force a full drawing of the same state
    dash.live.draw()
    assert np.array_equal(blitted, np.asarray(dash.fig.canvas.buffer_rgba()))
    redrawn = lambda: dash.full_draws + dash.axes_draws
    full = redrawn()
    dash.controls["k"].value = 5.0               # the data leave the axes: they rescale
    assert redrawn() == full + 1 and axes[0].get_ylim()[1] >= 5.0
    assert_same_picture(np.asarray(dash.fig.canvas.buffer_rgba()).copy(), agg_picture(dash))
    dash.controls["k"].value = 0.5               # ... and shrink to a tenth: rescale again
    assert redrawn() == full + 2 and axes[0].get_ylim()[1] < 1.0
    assert_same_picture(np.asarray(dash.fig.canvas.buffer_rgba()).copy(), agg_picture(dash))
    assert [h["k"] for h in dash.history] == [1.0, 1.1, 1.2, 1.3, 5.0, 0.5]
    assert axes[0].get_xlim() == (0.0, 1.0)      # the data did not leave the x axis: it stays


def test_the_output_carries_a_static_image():
    dash, _ = _ramp_dashboard()
    bundle = dash._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    import base64
    assert base64.b64decode(bundle["image/png"])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "ctlib-drawn" in dash._status.value and '&quot;k&quot;: 1.0' in dash._status.value


def test_png_dashboards_without_ipympl(monkeypatch):
    monkeypatch.setattr(dashboards, "LIVE", False)
    dash, _ = _ramp_dashboard()
    image = dash.widget().children[1]
    first = image.value
    dash.controls["k"].value = 2.0
    assert image.value[:8] == b"\x89PNG\r\n\x1a\n" and image.value != first


def test_a_failing_update_never_raises_into_the_widget():
    dash, axes = _ramp_dashboard()
    dash.widget()
    dash.update = lambda k: 1 / 0
    dash.controls["k"].value = 2.0
    assert dash.text.startswith("⚠") and "division" in dash.text and "⚠" in dash._status.value


def test_an_html_export_shows_the_figure(tmp_path):
    """Where no kernel is live the dashboard is a picture: nbconvert's HTML without widget
    state shows the PNG of the output; an export with the widget state keeps the live
    canvas's picture in it (ipympl's ``_data_url``), which the page's widget manager shows."""
    nbformat = pytest.importorskip("nbformat")
    nbconvert = pytest.importorskip("nbconvert")
    nbclient = pytest.importorskip("nbclient")
    source = ("from ctlib.course import dashboards, figures\n"
              "fig, axes = figures.new_figure(1, 1)\n"
              "line, = axes[0].plot([0, 1], [0, 1])\n"
              "def update(k=1.0):\n"
              "    line.set_ydata([0, k])\n"
              "    return f'k = {k}'\n"
              "dashboards.Dashboard(update, fig, k=(1.0, 0.0, 2.0, 0.1))")
    for keep_state in (False, True):
        nb = nbformat.v4.new_notebook()
        nb.cells = [nbformat.v4.new_code_cell(source)]
        nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", store_widget_state=keep_state,
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
        assert "image/png" in nb.cells[0].outputs[0]["data"]
        html, _ = nbconvert.HTMLExporter().from_notebook_node(nb)
        if not keep_state:
            assert re.search(r'<img[^>]*src="data:image/png;base64,', html)
        else:
            states = nb.metadata["widgets"]["application/vnd.jupyter.widget-state+json"]["state"]
            canvas = [m["state"] for m in states.values() if m["model_name"] == "MPLCanvasModel"]
            if dashboards.LIVE:
                assert canvas and canvas[0]["_data_url"].startswith("data:image/png;base64,")


def as_drawn(frame, shape):
    """What ipympl's page draws from a frame in its "full" mode: the frame on a cleared canvas of ``shape``."""
    from PIL import Image
    import io
    img = np.asarray(Image.open(io.BytesIO(frame)))
    page = np.zeros(shape, np.uint8)
    page[:img.shape[0], :img.shape[1]] = img
    return page


@pytest.mark.parametrize("now, old, want", [
    ((0.0, 1.0), (0.0, 1.2), (0.0, 1.2)),            # inside and fills most of it: kept
    ((0.0, 0.4), (0.0, 1.0), (0.0, 1.0)),            # fills more than a third: kept
    ((0.0, 0.3), (0.0, 1.2), (0.0, 0.3)),            # fills less than a third: taken
    ((-1.0, 5.0), (-2.0, 4.0), (-2.0, 6.2)),         # passes on top: grows there, the bottom stays
    ((-3.0, 4.0), (-2.0, 4.0), (-4.4, 4.0)),         # passes at the bottom
    ((10.0, 11.0), (0.0, 2.0), (10.0, 11.2)),        # moved away: taken, with room where it passed
    ((1.0, 0.0), (1.2, 0.0), (1.2, 0.0)),            # an inverted axis stays inverted
])
def test_sticky_limits(now, old, want):
    assert np.allclose(canvas.sticky(now, old), want)


@pytest.mark.parametrize("now, data, old, want", [
    ((-0.1, 1.1), (0.0, 1.0), (0.0, 1.05), (0.0, 1.05)),      # only the pad passes: kept
    ((-0.1, 1.3), (0.0, 1.2), (0.0, 1.05), (0.0, 1.58)),      # the data pass on top: only the top grows
    ((-0.1, 0.5), (0.0, 0.4), (0.0, 2.0), (-0.1, 0.5)),       # spans less than a third: taken, as asked
])
def test_sticky_limits_keep_the_axis_while_the_data_fit(now, data, old, want):
    assert np.allclose(canvas.sticky(now, old, data=data), want)


def test_a_live_figure_keeps_limits_while_the_fitted_data_fit_them():
    fig, (ax,) = figures.new_figure(1, 1)
    t = np.linspace(0.0, 1.0, 50)
    line = ax.plot(t, t)[0]
    figures.fit_limits(ax, t, [t])
    assert figures.fitted_range(ax) == (0.0, 1.0)
    live = canvas.LiveFigure(fig) if dashboards.LIVE else None
    if live is None:
        pytest.skip("ipympl is not installed")
    live.first_frame()
    shown = ax.get_ylim()
    line.set_ydata(1.02 * t)                    # the data grow 2 %: inside the pad shown
    figures.fit_limits(ax, t, [1.02 * t])
    live.draw()
    assert ax.get_ylim() == shown and live.blits == 1
    ax.set_ylim(-0.1, 1.12)                     # limits not from fit_limits: taken as asked for
    assert figures.fitted_range(ax) is None
    live.draw()
    assert ax.get_ylim() != shown


def test_fit_limits_sets_an_axis_only_when_its_limits_change():
    fig, (ax,) = figures.new_figure(1, 1)
    t = np.linspace(0.0, 2.0, 50)
    ax.plot(t, t)
    ax.get_xlim(), ax.get_ylim()                # the plot's pending autoscaling done
    changed = []
    ax.callbacks.connect("xlim_changed", lambda a: changed.append("x"))
    ax.callbacks.connect("ylim_changed", lambda a: changed.append("y"))
    figures.fit_limits(ax, t, [t])
    assert changed == ["x", "y"] and ax.get_xlim() == (0.0, 2.0)
    figures.fit_limits(ax, t, [t])              # the same limits: nothing is set again
    assert changed == ["x", "y"]
    figures.fit_limits(ax, t, [3 * t])          # new data: only y changes
    assert changed == ["x", "y", "y"] and ax.get_ylim()[1] > 6.0
    ax.set_xlim(0.5, 1.0)                       # moved by hand: set back
    figures.fit_limits(ax, t, [3 * t])
    assert ax.get_xlim() == (0.0, 2.0)
    ax.set_autoscalex_on(True)                  # the limits shown but autoscaling on: set (turns it off)
    figures.fit_limits(ax, t, [3 * t])
    assert not ax.get_autoscalex_on()


def test_sticky_limits_on_a_log_axis():
    assert np.allclose(canvas.sticky((1e-3, 1.0), (1e-4, 10.0), log=True), (1e-4, 10.0))
    assert np.allclose(canvas.sticky((1e-3, 100.0), (1e-4, 10.0), log=True), (1e-4, 10 ** 3))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_legend_outside_its_axes_is_background_and_one_inside_is_redrawn():
    fig, axes = figures.new_figure(2, 1)
    t = np.linspace(0.0, 1.0, 50)
    lines = [ax.plot(t, t, label="ramp")[0] for ax in axes]
    figures.style(axes[0], legend="outside")
    figures.style(axes[1], legend="upper left")

    def update(k=1.0):
        for line in lines:
            line.set_ydata(k * t)

    dash = dashboards.Dashboard(update, fig, k=(1.0, 0.1, 2.0, 0.1))
    dash.widget()
    drawn = dash.live._animated()
    assert axes[0].get_legend() not in drawn and axes[1].get_legend() in drawn
    dash.controls["k"].value = 0.9
    assert dash.blits == 1
    blitted = np.asarray(fig.canvas.buffer_rgba()).copy()
    assert_same_picture(blitted, agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_new_limits_keep_the_layout_unless_tick_labels_need_room(monkeypatch):
    monkeypatch.setattr(dashboards.LiveFigure, "left_room_px", 0)   # no room kept at the left edge
    fig, axes = figures.new_figure(1, 1)
    t = np.linspace(0.0, 1.0, 50)
    line, = axes[0].plot(t, t)
    figures.style(axes[0], "t (s)", "y (m)")

    def update(k=1.0):
        line.set_ydata(k * t)
        figures.fit_limits(axes[0], t, [k * t])

    dash = dashboards.Dashboard(update, fig, k=(1.0, 0.1, 10000.0, 0.1))
    dash.widget()
    dash.live.sticky_limits = False              # every new k changes the limits
    position = axes[0].get_position().bounds
    dash.controls["k"].value = 0.9               # tick labels "0.0" .. "0.8": as wide as before
    assert dash.axes_draws == 1 and axes[0].get_position().bounds == position
    assert dash.full_reason == "axes 1: y limits (only those axes drawn)"
    dash.controls["k"].value = 5000.0            # "5000": wider; the layout is made again
    assert dash.full_draws == 2 and dash.full_reason == "axes 1: y limits"   # drawn whole, a new layout
    assert axes[0].get_position().bounds != position
    renderer = fig.canvas.get_renderer()
    label = axes[0].yaxis.label.get_window_extent(renderer)
    ticks = [tl.get_window_extent(renderer) for tl in canvas.shown_tick_labels(axes[0].yaxis)]
    assert len(ticks) >= 3
    assert label.x0 >= 0 and all(label.x1 <= tick.x0 for tick in ticks)   # no overlap, inside the figure


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_every_frame_is_the_whole_picture():
    # a frame the page loses (the next one arrived while it was loading) must not matter
    dash, _ = _ramp_dashboard()
    canvas = dash.widget().children[1]
    sent = []
    canvas.send_binary = sent.append
    for k in (1.1, 1.2, 1.3):                    # a full drawing, then blits
        dash.controls["k"].value = k
        assert canvas._image_mode == "full"
        assert np.array_equal(as_drawn(sent[-1], np.asarray(canvas.buffer_rgba()).shape),
                              np.asarray(canvas.buffer_rgba()))
    assert dash.blits == 2 and len(sent) == 3


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_changed_text_is_drawn_again_not_taken_from_its_sprite():
    dash, axes = _ramp_dashboard()
    dash.widget()
    for k in (1.1, 1.2, 1.3):
        dash.controls["k"].value = k
    axes[0].get_legend().get_texts()[0].set_text("a longer ramp")    # a change update() did not make
    axes[0].get_legend().get_texts()[0].set_color("tab:red")
    dash.refresh()
    assert_same_picture(np.asarray(dash.fig.canvas.buffer_rgba()).copy(), agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_legend_is_laid_out_again_only_when_its_place_or_look_changed(monkeypatch):
    from matplotlib.legend import Legend
    fig, (ax,) = figures.new_figure(1, 1)
    t = np.linspace(0.0, 1.0, 50)
    line, = ax.plot(t, t, label="ramp")
    ax.plot(t, 0.5 * t, label="half")
    figures.style(ax, "t (s)", "y (m)", legend="upper left")
    legend = ax.get_legend()

    def update(k=1.0):
        line.set_ydata(k * t)
    dash = dashboards.Dashboard(update, fig, k=(1.0, 0.1, 2.0, 0.1))
    dash.widget()
    laid = []
    extent = Legend.get_window_extent
    monkeypatch.setattr(Legend, "get_window_extent", lambda self, *a, **k: (laid.append(self), extent(self, *a, **k))[1])
    dash.controls["k"].value = 0.9
    dash.controls["k"].value = 0.8
    assert dash.blits == 2 and legend not in laid            # a fixed place: its box is known
    changes = [lambda: legend.set_loc("lower right"),        # moved
               lambda: legend.set_bbox_to_anchor((0.1, 0.1, 0.5, 0.5), transform=ax.transAxes),
               lambda: legend.legend_handles[0].set_color("tab:red"),   # restyled handle
               lambda: legend.legend_handles[1].set_linestyle("--"),
               lambda: legend.get_title().set_text("lines")]
    for k, change in zip((0.7, 0.6, 0.5, 0.4, 0.3), changes):
        laid.clear()
        change()                                             # a change update() did not make
        dash.controls["k"].value = k
        assert legend in laid
        assert_same_picture(np.asarray(dash.fig.canvas.buffer_rgba()).copy(), agg_picture(dash))
    legend.set_loc("best")                                   # follows the data: asked every time
    dash.controls["k"].value = 0.2
    laid.clear()
    dash.controls["k"].value = 0.1
    assert legend in laid
    assert_same_picture(np.asarray(dash.fig.canvas.buffer_rgba()).copy(), agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_text_moved_or_restyled_is_drawn_where_and_as_it_is_now(monkeypatch):
    from matplotlib.text import Text
    fig, (ax,) = figures.new_figure(1, 1)
    t = np.linspace(0.0, 1.0, 50)
    line, = ax.plot(t, t)
    note = ax.text(0.2, 0.5, "a note", fontsize=9)             # in data coordinates
    title = ax.set_title("fixed", fontsize=9)
    figures.style(ax, "t (s)", "y (m)", legend=None)

    def update(x=0.2, size=9.0, colour="black", top=1.0):
        note.set_position((x, 0.5))
        note.set_fontsize(size)
        title.set_color(colour)
        line.set_ydata(top * t)
        ax.set_ylim(-0.05, top + 0.05)
    dash = dashboards.Dashboard(update, fig, x=(0.2, 0.0, 1.0, 0.1), size=(9.0, 6.0, 14.0, 1.0),
                                colour=["black", "tab:red"], top=(1.0, 0.5, 3.0, 0.5))
    dash.widget()
    dash.live.sticky_limits = False
    laid = []
    extent = Text.get_window_extent
    monkeypatch.setattr(Text, "get_window_extent", lambda self, *a, **k: (laid.append(self), extent(self, *a, **k))[1])
    dash.controls["x"].value = 0.5               # moved
    assert note in laid
    laid.clear()
    dash.refresh()                               # the same values: nothing laid out again
    assert dash.blits >= 2 and note not in laid and title not in laid
    for name, value in (("x", 0.7), ("size", 12.0), ("colour", "tab:red"), ("top", 2.0)):
        dash.controls[name].value = value        # moved, bigger, red, new limits: the data transform
        assert_same_picture(np.asarray(dash.fig.canvas.buffer_rgba()).copy(), agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_in_a_kernel_one_message_gives_one_frame(monkeypatch):
    """Controls that move each other within one message: each update runs, one drawing follows."""
    import types
    queued = []
    shell = types.SimpleNamespace(kernel=types.SimpleNamespace(io_loop=types.SimpleNamespace(add_callback=queued.append)))
    dash, axes = _ramp_dashboard()
    dash.widget()
    monkeypatch.setattr(dashboards, "_shell", lambda: shell)
    drawings = lambda: dash.full_draws + dash.axes_draws + dash.blits
    drawn = drawings()
    for k in (1.1, 1.2, 1.3):                    # as if an observer moved the slider twice more
        dash.controls["k"].value = k
    assert [h["k"] for h in dash.history[-3:]] == [1.1, 1.2, 1.3] and len(queued) == 1
    assert drawings() == drawn                   # nothing drawn yet
    queued.pop()()                               # the message is handled: one drawing
    assert drawings() == drawn + 1 and axes[0].get_title() == "k = 1.3"
    assert '&quot;k&quot;: 1.3' in dash._status.value


def test_planar_arm_points_names_a_q_that_does_not_fit_the_links():
    with pytest.raises(ValueError, match="q: expected 2 joint angles"):
        figures.planar_arm_points([0.1], [1.0, 2.0])


def _two_panels(text=None, both=False, legend=None):
    """Two panels stacked; only the lower one's data follow the slider (``both``: the two).

    ``legend``: where the lower panel's legend goes (None: no legend)."""
    fig, axes = figures.new_figure(2, 1)
    t = np.linspace(0.0, 1.0, 100)
    upper, = axes[0].plot(t, np.sin(6 * t))
    figures.style(axes[0], "t (s)", "fixed (m)")
    line, = axes[1].plot(t, t, label="k t")
    figures.style(axes[1], "t (s)", "moving (m)", legend=legend)
    if text == "suptitle":
        fig.suptitle("a title above both panels")
    elif text is not None:
        fig.text(*text, "a note laid over the figure", fontsize=9)

    def update(k=1.0):
        line.set_ydata(k * t)
        figures.fit_limits(axes[1], t, [k * t])
        if both:
            upper.set_ydata(k * np.sin(6 * t))
            figures.fit_limits(axes[0], t, [k * np.sin(6 * t)])

    dash = dashboards.Dashboard(update, fig, k=(1.0, 0.1, 10000.0, 0.1))
    dash.widget()
    dash.live.sticky_limits = False              # every new k changes the limits
    return dash, axes


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_new_limits_of_one_panel_redraw_that_panel_only(monkeypatch):
    monkeypatch.setattr(dashboards.LiveFigure, "left_room_px", 0)   # no room kept at the left edge
    dash, axes = _two_panels()
    canvas = dash.live.canvas
    sent = []
    canvas.send_binary = sent.append
    top = dash.live._regions[axes[0]]
    before = np.asarray(canvas.buffer_rgba()).copy()
    dash.controls["k"].value = 0.8               # new y limits below; tick labels no wider
    assert (dash.full_draws, dash.axes_draws) == (1, 1)
    assert dash.full_reason == "axes 2: y limits (only those axes drawn)"
    after = np.asarray(canvas.buffer_rgba()).copy()
    assert_same_picture(after, agg_picture(dash))
    rows = slice(top[0], top[1])                 # the upper panel's pixels were left alone
    assert np.array_equal(after[rows], before[rows])
    dash.controls["k"].value = 0.7               # again: the frame sent is the whole new picture
    assert dash.axes_draws == 2 and canvas._image_mode == "full" and len(sent) == 2
    after = np.asarray(canvas.buffer_rgba()).copy()
    assert_same_picture(after, agg_picture(dash))
    assert np.array_equal(as_drawn(sent[-1], after.shape), after)
    position = axes[1].get_position().bounds
    dash.controls["k"].value = 5000.0            # "5000" is wider: its label moves into the margin
    assert dash.axes_draws == 3 and axes[1].get_position().bounds == position
    assert_same_picture(np.asarray(canvas.buffer_rgba()).copy(), agg_picture(dash))
    assert_labels_clear(axes[1])
    dash.controls["k"].value = 500000.0          # "500000" leaves no margin: the layout is made again
    assert dash.full_draws == 2 and dash.full_reason == "axes 2: y limits"
    assert axes[1].get_position().bounds != position
    assert_same_picture(np.asarray(canvas.buffer_rgba()).copy(), agg_picture(dash))
    assert_labels_clear(axes[1])


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_legend_outside_a_panel_drawn_alone_is_laid_from_its_sprite(monkeypatch):
    from matplotlib.legend import Legend
    monkeypatch.setattr(dashboards.LiveFigure, "left_room_px", 0)
    dash, axes = _two_panels(legend="outside")
    legend = axes[1].get_legend()
    assert not dash.live._over_axes(legend, axes[1])
    drawn = []
    draw = Legend.draw
    monkeypatch.setattr(Legend, "draw", lambda self, renderer: (
        drawn.append(self) if self.get_visible() else None, draw(self, renderer)))
    dash.controls["k"].value = 0.8               # the lower panel alone: its legend is drawn once, as a sprite
    dash.controls["k"].value = 0.7               # then laid from the sprite
    assert dash.axes_draws == 2 and drawn == [legend]
    assert legend.get_visible()
    assert_same_picture(np.asarray(dash.live.canvas.buffer_rgba()).copy(), agg_picture(dash))


def assert_labels_clear(ax):
    """The y label lies inside the figure and left of every tick label."""
    renderer = ax.figure.canvas.get_renderer()
    label = ax.yaxis.label.get_window_extent(renderer)
    ticks = [tl.get_window_extent(renderer) for tl in canvas.shown_tick_labels(ax.yaxis)]
    assert len(ticks) >= 3
    assert label.x0 >= 0 and all(label.x1 <= tick.x0 for tick in ticks)


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_panel_is_not_redrawn_alone_when_its_pixels_reach_a_figure_text():
    dash, axes = _two_panels(text=(0.6, 0.1))    # a figure text over the lower panel (below its line)
    dash.controls["k"].value = 0.8
    assert dash.axes_draws == 0 and dash.full_draws == 2 and dash.full_reason.endswith("(layout kept)")
    assert_same_picture(np.asarray(dash.live.canvas.buffer_rgba()).copy(), agg_picture(dash))
    dash, axes = _two_panels(text="suptitle")    # one above both panels' pixels: no matter
    dash.controls["k"].value = 0.8
    assert dash.axes_draws == 1
    assert_same_picture(np.asarray(dash.live.canvas.buffer_rgba()).copy(), agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_neighbour_whose_labels_lie_in_the_pixels_painted_is_drawn_again():
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8.0, 5.2))             # no layout: the upper panel's tick labels and
    upper = fig.add_axes([0.1, 0.58, 0.85, 0.38])   # x label reach down over the lower panel's top
    lower = fig.add_axes([0.1, 0.08, 0.85, 0.48])
    t = np.linspace(0.0, 1.0, 100)
    upper.plot(t, np.sin(6 * t))
    upper.set_xlabel("t (s)")
    line, = lower.plot(t, t)

    def update(k=1.0):
        line.set_ydata(k * t)
        figures.fit_limits(lower, t, [k * t])

    dash = dashboards.Dashboard(update, fig, k=(1.0, 0.1, 10.0, 0.1))
    dash.widget()
    dash.live.sticky_limits = False
    before = upper.xaxis.get_tightbbox(fig.canvas.get_renderer())
    assert before.y0 < lower.bbox.y1               # the labels lie over the lower panel's box
    dash.controls["k"].value = 0.8
    assert dash.axes_draws == 1 and dash.full_draws == 1
    assert_same_picture(np.asarray(dash.live.canvas.buffer_rgba()).copy(), agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_a_neighbour_whose_pixels_are_reached_is_drawn_again_too():
    dash, axes = _two_panels()
    dash.fig.get_layout_engine().set(h_pad=0.0, hspace=0.0)     # the panels' labels touch
    live = dash.live
    live.canvas.draw()                           # a new layout (and a new background)
    assert canvas._overlap(live._regions[axes[0]], live._regions[axes[1]])
    dash.controls["k"].value = 0.8
    assert dash.axes_draws == 1
    assert_same_picture(np.asarray(live.canvas.buffer_rgba()).copy(), agg_picture(dash))


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_panels_whose_labels_touch_may_both_widen_their_tick_labels():
    dash, axes = _two_panels(both=True)
    dash.fig.get_layout_engine().set(h_pad=0.0, hspace=0.0)     # the panels' labels touch
    live = dash.live
    live.canvas.draw()
    assert canvas._overlap(live._regions[axes[0]], live._regions[axes[1]])
    dash.controls["k"].value = 0.8               # ("-0.75" is wider than "-1.0": a new layout)
    full, alone = dash.full_draws, dash.axes_draws
    dash.controls["k"].value = 50.0              # narrower tick labels
    before = [live._regions[ax] for ax in axes]
    dash.controls["k"].value = 500.0             # both panels' tick labels get wider, side by side
    assert (dash.full_draws, dash.axes_draws) == (full, alone + 2)
    after = [live._regions[ax] for ax in axes]
    assert all(a[2] < b[2] for a, b in zip(after, before))      # both reach further left ...
    assert canvas._overlap(*after)               # ... along the band their labels share
    assert_same_picture(np.asarray(live.canvas.buffer_rgba()).copy(), agg_picture(dash))
    for ax in axes:
        assert_labels_clear(ax)


@pytest.mark.skipif(not dashboards.LIVE, reason="ipympl is not installed")
def test_the_layout_keeps_room_at_the_left_for_wider_tick_labels():
    dash, axes = _two_panels()
    room = canvas.LiveFigure.left_room_px
    renderer = dash.fig.canvas.get_renderer()
    assert min(ax.get_tightbbox(renderer).x0 for ax in axes) >= room - 1     # nothing in the room
    dash.controls["k"].value = 0.8
    dash.controls["k"].value = 5000.0            # "5000" is wider than "0.8": into the room
    assert dash.full_draws == 1 and dash.axes_draws == 2
    assert_same_picture(np.asarray(dash.live.canvas.buffer_rgba()).copy(), agg_picture(dash))
    assert_labels_clear(axes[1])


@pytest.mark.parametrize("x, want", [(0.7, 1.0), (1.0, 1.0), (1.2, 2.0), (2.0, 2.0), (3.1, 5.0), (5.5, 10.0),
                                     (0.012, 0.02), (4500.0, 5000.0), (0.0, 1e-9)])
def test_round_up_gives_one_two_or_five_times_a_power_of_ten(x, want):
    assert figures.round_up(x) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "3"])
def test_round_up_names_a_bad_x(bad):
    with pytest.raises(ValueError, match="x: expected a finite number >= 0"):
        figures.round_up(bad)
