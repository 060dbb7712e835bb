# ctlib/course/dashboards.py - sliders around a plain update(**params) function
"""Interactive dashboards: an ``update(**params)`` function plus widgets.

A dashboard of the course is a plain function that simulates and redraws an
existing matplotlib figure, returning a short text (metrics) to print::

    fig, axes = ctlib.course.figures.new_figure(2, 1)
    def update(omega_n=10.0):
        ...                      # simulate, set line data on fig's axes
        return f"max |e| = {err:.3g} rad"

    dash = ctlib.course.dashboards.Dashboard(update, fig, omega_n=(10.0, 2.0, 50.0, 1.0))
    dash                         # shows sliders, the figure and the text

The contract:

* :class:`Dashboard` calls ``update`` once with the default values when it is
  built, so a test run executes the same code a student does.
* An exception inside ``update`` never reaches the widget as a traceback: the
  message is shown under the figure (and written on it) instead.
* The figure is **live** (an ipympl canvas): after each ``update`` only what
  changed is drawn again.  While the axes keep their limits, labels and set of
  artists, the lines, texts and titles are drawn over a saved background
  (blitting, a few milliseconds).  When only some axes' limits changed, only
  those axes are drawn again; otherwise the whole figure is drawn once and the
  layout is recomputed, so new tick labels never overlap the axis labels.
* Dragging a slider sends values as fast as the kernel takes them: ipywidgets
  keeps at most one change of a control in flight and replaces any waiting one
  by the newest, so intermediate values coalesce, a stale value is never drawn
  after a newer one, and the last value drawn is the slider's final value.
  ``dash.history`` lists the values drawn, in order.
* Where no kernel is live (an HTML export, a notebook opened without running
  it), the output carries a PNG of the figure, so the page is not blank.
* With ``motion=`` (a :class:`ctlib.course.motion.Motion`) the arm moves: a play
  button, a speed choice and a time slider (ms) show the run at time t, and only
  the arm and the time markers are drawn again for each frame.  A new gain
  re-simulates and carries on from the same time.
* ``dash.times`` holds the duration of every ``update`` call and
  ``dash.draw_times`` of every redraw, in seconds (``cpu_times`` and
  ``draw_cpu_times``: the kernel process's CPU time for them, all its threads
  (simulations run side by side count twice), which other programs sharing the
  cores do not lengthen); ``dash.full_draws``,
  ``dash.axes_draws`` (only the axes whose limits changed) and ``dash.blits`` count
  the three kinds of redraw.

Without ipympl (``LIVE = False``) the figure is shown as a PNG image redrawn
at every change (slower: 0.1-0.3 s per change).
"""
from __future__ import annotations

import base64
import html
import importlib.util
import io
import json
import time

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from ..simulate import SimulationBatchError
from .canvas import LiveFigure
from .png import png_bytes

__all__ = ["Dashboard", "control", "LIVE"]

#: Live figures (ipympl) when ipympl is installed; set False to get PNG images.
LIVE = importlib.util.find_spec("ipympl") is not None


def _shell():
    try:
        from IPython import get_ipython
    except ImportError:                         # pragma: no cover - IPython comes with ipywidgets
        return None
    return get_ipython()


def control(spec, name):
    """A widget from a short spec.

    ``(value, min, max, step)`` -> FloatSlider (IntSlider for ints);
    a list or dict -> Dropdown; a bool -> Checkbox; a widget -> itself.
    """
    import ipywidgets as w

    label = name.replace("_", " ")
    style = {"description_width": "initial"}
    if isinstance(spec, w.Widget):
        return spec
    if isinstance(spec, bool):
        return w.Checkbox(value=spec, description=label, style=style)
    if isinstance(spec, (list, dict)):
        options = list(spec.items()) if isinstance(spec, dict) else spec
        value = options[0][1] if isinstance(spec, dict) else options[0]
        return w.Dropdown(options=options, value=value, description=label, style=style)
    if isinstance(spec, tuple) and len(spec) == 4:
        value, lo, hi, step = spec
        cls = w.IntSlider if all(isinstance(v, int) for v in spec) else w.FloatSlider
        kwargs = {} if cls is w.IntSlider else {"readout_format": ".4g"}
        return cls(value=value, min=lo, max=hi, step=step, description=label,
                   continuous_update=True, style=style, layout=w.Layout(width="420px"), **kwargs)
    raise TypeError(f"cannot make a control for {name} from {spec!r}")


def _jsonable(value):
    try:
        json.dumps(value)
        return value
    except (TypeError, ValueError):
        return repr(value)


class Dashboard:
    """Widgets around ``update(**params)`` redrawing the figure ``fig``.

    Parameters
    ----------
    update : callable
        ``update(**params)`` redraws ``fig`` and returns a text to show (or None).
    fig : matplotlib.figure.Figure
        Made without pyplot (:func:`ctlib.course.figures.new_figure`).
    **controls
        One spec per parameter of ``update`` (see :func:`control`).
    """

    #: Milliseconds between frames while playing (25 frames per second).
    frame_interval_ms = 40
    SPEEDS = {"real time": 1.0, "1/2 speed": 0.5, "1/4 speed": 0.25, "1/10 speed": 0.1}

    def __init__(self, update, fig, motion=None, **controls):
        self.update = update
        self.fig = fig
        self.motion = motion
        self.controls = {name: control(spec, name) for name, spec in controls.items()}
        self.times, self.draw_times, self.render_times, self.frame_times = [], [], [], []
        self.cpu_times, self.draw_cpu_times = [], []    # the same as CPU time of the kernel process
        self.frames = 0
        self.clock = self.play = self.speed = None
        self.history = []
        self.text = ""
        self.error = None
        self._widget = self._status = self._image = None
        self.live = None                         # the LiveFigure, once shown (ipympl)
        self._drawing_due = False                # a drawing waits for the end of a kernel message
        self._png = None
        self._quiet = False
        self._call(**self.values)

    @property
    def full_draws(self):
        """Whole drawings of the live figure so far (see :class:`ctlib.course.canvas.LiveFigure`)."""
        return self.live.full_draws if self.live else 0

    @property
    def blits(self):
        """Redraws of only what changed, so far."""
        return self.live.blits if self.live else 0

    @property
    def axes_draws(self):
        """Drawings of only the axes whose limits changed, so far."""
        return self.live.axes_draws if self.live else 0

    @property
    def full_reason(self):
        """Why the live figure was last drawn whole."""
        return self.live.full_reason if self.live else ""

    @property
    def values(self):
        return {name: c.value for name, c in self.controls.items()}

    def refresh(self, **changes):
        """Set some controls (as a student would) and redraw; returns the text."""
        self._quiet = True
        try:
            for name, value in changes.items():
                self.controls[name].value = value
        finally:
            self._quiet = False
        self._changed()
        return self.text

    # ------------------------------------------------------------ update
    def _call(self, **params):
        start, cpu = time.perf_counter(), time.process_time()
        self.error = None
        try:
            self.text = self.update(**params) or ""
            if self.motion is not None:
                self.motion.show(self.motion.time)   # the same instant of the new run
        except Exception as exc:        # a widget never shows a traceback
            if isinstance(exc, SimulationBatchError):        # runs side by side: the first failure,
                exc = exc.errors[min(exc.errors)]           # as one run would have said it
            self.error = exc
            self.text = f"⚠ {exc}"
            if self.fig.axes:
                self.fig.axes[0].set_title(f"⚠ {exc}"[:90], color="tab:red", fontsize=9)
        self.times.append(time.perf_counter() - start)
        self.cpu_times.append(time.process_time() - cpu)
        self.history.append(dict(params))
        return self.text

    def _changed(self, change=None):
        if self._quiet:
            return
        self._call(**self.values)
        if self._widget is not None:
            self._after_message(self._present)

    def _present(self):
        """Draw what the last update changed, and say so in the status."""
        self._clock_range()
        try:
            self._redraw()
        except Exception as exc:        # e.g. a limit matplotlib refuses: say so, no traceback
            self.error = exc
            self.text = f"⚠ the figure could not be drawn: {exc}"
        self._show_status()

    def _after_message(self, draw):
        """Run ``draw`` once the kernel has handled the message being handled (one frame for it).

        One slider message can change several controls (a control whose observer moves
        another), each calling ``update``.  Their frames would reach the page within
        microseconds, and ipympl's page shows a frame by loading it as an image: a frame
        that arrives while the one before is still loading replaces it, so all but the last
        would be work thrown away (harmless, as every frame is whole; see
        :mod:`ctlib.course.canvas`).  So in a kernel the drawing waits for the end of the
        message and is done once; with no kernel (a test, a script) it is done at once.
        """
        loop = getattr(getattr(_shell(), "kernel", None), "io_loop", None)
        if loop is None:
            draw()
        elif not self._drawing_due:
            self._drawing_due = True

            def later():
                self._drawing_due = False
                draw()

            loop.add_callback(later)

    def _time_changed(self, change):
        """A frame: the play button or the time slider moved (ms)."""
        start = time.perf_counter()
        self.motion.show(change["new"] / 1e3)
        if self._quiet:                         # a shorter run clamped the slider: the redraw follows
            return
        if self._widget is not None:
            try:
                self._draw(frame=True)
            except Exception as exc:
                self.error = exc
                self.text = f"⚠ the figure could not be drawn: {exc}"
        self.frames += 1
        self.frame_times.append(time.perf_counter() - start)
        self._show_status()

    def _clock_range(self):
        """The time slider and play button span the run (after an update changed its length)."""
        if self.clock is None:
            return
        end = int(round(1e3 * self.motion.duration))
        self._quiet = True                      # the slider may clamp its value: no frame for that
        try:
            for w in (self.play, self.clock):
                if w.max != end:
                    w.max = end
        finally:
            self._quiet = False

    def _show_status(self):
        """The text, plus (hidden) what was drawn: the values, their number, the times (ms)."""
        drawn = {"n": len(self.history), "values": {k: _jsonable(v) for k, v in self.history[-1].items()},
                 "update_ms": round(1e3 * self.times[-1], 2) if self.times else None,
                 "draw_ms": round(1e3 * self.draw_times[-1], 2) if self.draw_times else None,
                 "update_cpu_ms": round(1e3 * self.cpu_times[-1], 2) if self.cpu_times else None,
                 "draw_cpu_ms": round(1e3 * self.draw_cpu_times[-1], 2) if self.draw_cpu_times else None,
                 "full_draws": self.full_draws, "axes_draws": self.axes_draws, "blits": self.blits,
                 "full_reason": self.full_reason}
        if self.motion is not None:
            drawn.update(t_ms=self.clock.value if self.clock is not None else None, frames=self.frames,
                         frame_ms=round(1e3 * self.frame_times[-1], 2) if self.frame_times else None)
        self._status.value = (f"<pre>{html.escape(self.text)}</pre>"
                              f"<span class='ctlib-drawn' hidden>{html.escape(json.dumps(drawn))}</span>")

    # ------------------------------------------------------------ drawing
    def render(self):
        """The figure as PNG bytes (a full drawing, as saved)."""
        start = time.perf_counter()
        buf = io.BytesIO()
        self.fig.savefig(buf, format="png")
        self.render_times.append(time.perf_counter() - start)
        return buf.getvalue()

    def _redraw(self):
        start, cpu = time.perf_counter(), time.process_time()
        self._draw()
        self.draw_times.append(time.perf_counter() - start)
        self.draw_cpu_times.append(time.process_time() - cpu)

    def _draw(self, frame=False):
        """Show the figure as it is now: after an update, or (``frame``) only the moving arm."""
        self._png = None                        # the first frame's picture is out of date
        if self._image is not None:             # PNG mode: the whole picture either way
            self._image.value = self.render()
        elif frame:
            self.live.draw_frame()
        else:
            self.live.draw()

    # ------------------------------------------------------------ display
    def widget(self):
        """The ipywidgets box: controls, figure (a live canvas) and text."""
        if self._widget is None:
            import ipywidgets as w

            self._status = w.HTML()
            if LIVE:
                self.live = LiveFigure(self.fig, moving=self.motion.artists if self.motion else None)
                view = self.live.canvas
            else:
                self._image = view = w.Image(format="png")
            for c in self.controls.values():
                c.observe(self._changed, names="value")
            rows = [w.VBox(list(self.controls.values()))]
            if self.motion is not None:
                rows.append(self._player())
            self._widget = w.VBox([*rows, view, self._status])
            if LIVE:
                start = time.perf_counter()
                self._png = self.live.first_frame()
                self.draw_times.append(time.perf_counter() - start)
            else:
                self._redraw()
            self._show_status()
        return self._widget

    def _player(self):
        """Play button, speed and time slider (ms), linked in the page so playing needs no kernel clock."""
        import ipywidgets as w

        end = int(round(1e3 * self.motion.duration))
        now = end if self.motion.time is None else int(round(1e3 * self.motion.time))
        step = self.frame_interval_ms
        self.play = w.Play(value=now, min=0, max=end, step=step, interval=step, description="play")
        self.clock = w.IntSlider(value=now, min=0, max=end, step=1, description="t (ms)",
                                 continuous_update=True, layout=w.Layout(width="420px"),
                                 style={"description_width": "initial"})
        self.speed = w.Dropdown(options=list(self.SPEEDS.items()), value=1.0, description="speed",
                                layout=w.Layout(width="180px"))
        w.jslink((self.play, "value"), (self.clock, "value"))

        def set_speed(change):
            self.play.step = max(1, int(round(step * change["new"])))

        self.speed.observe(set_speed, names="value")
        self.clock.observe(self._time_changed, names="value")
        box = w.HBox([self.play, self.speed, self.clock])
        box.add_class("ctlib-player")           # the browser tests tell it from the update's controls
        return box

    def _static_png(self):
        """PNG of the figure as drawn last (the live canvas's pixels, or the PNG image).

        With a motion, the arm at a few instants (:meth:`ctlib.course.motion.Motion.strip`)
        is added below the figure: where no kernel is live the run is a static strip.
        """
        if self.motion is None:
            if self._image is not None:
                return self._image.value
            return self._png if self._png is not None else self.live.png()   # _png: nothing drawn since
        if self._image is not None:
            from PIL import Image

            top = np.asarray(Image.open(io.BytesIO(self._image.value)).convert("RGBA"))
        else:
            top = np.asarray(self.live.canvas.buffer_rgba())
        strip = self.motion.strip(width=self.fig.get_figwidth())
        strip.set_dpi(self.fig.dpi)
        canvas = FigureCanvasAgg(strip)
        canvas.draw()
        bottom = np.asarray(canvas.buffer_rgba())
        width = max(top.shape[1], bottom.shape[1])
        pad = lambda a: np.pad(a, ((0, 0), (0, width - a.shape[1]), (0, 0)), constant_values=255)
        return png_bytes(np.vstack([pad(top), pad(bottom)]))

    def _repr_mimebundle_(self, include=None, exclude=None):
        bundle = self.widget()._repr_mimebundle_(include=include, exclude=exclude)
        bundle = dict(bundle or {})
        bundle["image/png"] = base64.b64encode(self._static_png()).decode("ascii")
        return bundle
