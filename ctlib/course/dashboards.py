# ctlib/dashboards.py - sliders around a plain update(**params) function
"""Interactive dashboards: an ``update(**params)`` function plus widgets.

A dashboard of the course is a plain function that simulates and redraws an
existing matplotlib figure, returning a short text (metrics) to print::

    fig = ctlib.course.figures.new_figure(2, 1)
    def update(omega_n=10.0):
        ...                      # simulate, set line data on fig's axes
        return f"max |e| = {err:.3g} rad"

    dash = ctlib.course.dashboards.Dashboard(update, fig, omega_n=(10.0, 2.0, 50.0, 1.0))
    dash                         # shows sliders, the figure and the text

:class:`Dashboard` calls ``update`` once with the default values when it is
built, so a test run executes the same code a student does.  An exception
inside ``update`` never reaches the widget as a traceback: the message is
shown under the figure (and written on it) instead.  ``dash.times`` holds
the duration of every call in seconds.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot
(:func:`ctlib.course.figures.new_figure`), so the notebook shows each only through
its dashboard, redrawn in place.  Drawing the PNG costs more than the
simulation (about 0.1-0.3 s against 10 ms), so the dashboard renders it
itself: without the inline backend's tight bounding box (a second drawing
pass), and with the layout computed at the first drawing and then kept.
``dash.render_times`` holds those durations.
"""
from __future__ import annotations

import html
import io
import time

__all__ = ["Dashboard", "control"]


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


class Dashboard:
    """Widgets around ``update(**params)`` redrawing the figure ``fig``.

    Parameters
    ----------
    update : callable
        ``update(**params)`` redraws ``fig`` and returns a text to show (or None).
    fig : matplotlib.figure.Figure
    **controls
        One spec per parameter of ``update`` (see :func:`control`).
    """

    def __init__(self, update, fig, **controls):
        self.update = update
        self.fig = fig
        self.controls = {name: control(spec, name) for name, spec in controls.items()}
        self.times = []
        self.render_times = []
        self.text = ""
        self.error = None
        self._widget = None
        self.refresh()

    @property
    def values(self):
        return {name: c.value for name, c in self.controls.items()}

    def refresh(self, **changes):
        """Set some controls (as a student would) and redraw; returns the text."""
        for name, value in changes.items():
            self.controls[name].value = value
        return self._call(**self.values)

    def _call(self, **params):
        start = time.perf_counter()
        self.error = None
        try:
            self.text = self.update(**params) or ""
        except Exception as exc:        # a widget never shows a traceback
            self.error = exc
            self.text = f"⚠ {exc}"
            if self.fig.axes:
                self.fig.axes[0].set_title(f"⚠ {exc}"[:90], color="tab:red", fontsize=9)
        self.times.append(time.perf_counter() - start)
        return self.text

    # ------------------------------------------------------------ display
    def render(self):
        """The figure as PNG bytes (layout frozen after the first call)."""
        start = time.perf_counter()
        buf = io.BytesIO()
        self.fig.savefig(buf, format="png")
        if self.fig.get_layout_engine() is not None:
            self.fig.set_layout_engine("none")       # keep the positions just computed
        self.render_times.append(time.perf_counter() - start)
        return buf.getvalue()

    def widget(self):
        """The ipywidgets box: controls, figure and text."""
        if self._widget is None:
            import ipywidgets as w
            from IPython.display import Image, display

            status = w.HTML()

            def show(**params):
                status.value = "<pre>" + html.escape(self._call(**params)) + "</pre>"
                display(Image(data=self.render(), format="png"))

            out = w.interactive_output(show, self.controls)
            self._widget = w.VBox([w.VBox(list(self.controls.values())), out, status])
        return self._widget

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget())
