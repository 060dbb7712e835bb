# ctlib/course/figures.py - the figure factory and the house style of the course
"""Figures shared by the notebooks: responses, torques and the planar arm.

Figures are made with :func:`new_figure`, a pyplot-free
:class:`matplotlib.figure.Figure`, so dashboards can redraw them in place.
Every axis carries its unit; joints are named as in the book
(e_1, e_2, ... or theta_1, theta_2).
"""
from __future__ import annotations

import math
import weakref

import numpy as np
from matplotlib.figure import Figure

__all__ = ["new_figure", "style", "fit_limits", "fitted_range", "round_up", "ROWS", "plot_response", "update_lines",
           "draw_planar_arm", "planar_arm_points"]


def new_figure(rows=1, cols=1, width=8.0, height_per_row=2.6, sharex=True):
    """A Figure with a grid of axes (returned as ``fig, axes`` with axes flat)."""
    fig = Figure(figsize=(width, height_per_row * rows), layout="constrained")
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False).ravel()
    return fig, axes


ROWS = {"q": ("joint angle", "rad", "\\theta"), "e": ("tracking error", "rad", "e"),
        "loge": ("|tracking error|", "rad, log scale", "|e|"),
        "ed": ("velocity error", "rad/s", "\\dot e"), "tau": ("torque", "N m", "\\tau")}


def _row_data(res, key):
    return np.abs(res.e) if key == "loge" else getattr(res, key)


def plot_response(res, fig=None, what=("e", "tau"), title=None, joint_names=None, caps=None):
    """The response figure of the course: one row per quantity, one line per joint.

    ``what`` lists rows among ``"q"`` (rad), ``"e"`` (rad), ``"loge"``
    (|e| on a log axis, where differences of orders of magnitude show),
    ``"ed"`` (rad/s) and ``"tau"`` (N m).  ``caps`` maps a row to the
    largest |value| its axis shows (so a t = 0 spike does not fix the
    torque axis).  Returns ``(fig, axes)``; :func:`update_lines` puts a new
    result into the same lines.
    """
    if fig is None:
        fig, axes = new_figure(len(what), 1)
    else:
        axes = np.array(fig.axes)
    n = res.q.shape[1]
    names = joint_names or [str(i + 1) for i in range(n)]
    for ax, key in zip(axes, what):
        name, unit, sym = ROWS[key]
        data = _row_data(res, key)
        for i in range(n):
            ax.plot(res.t, data[:, i], label=f"${sym}_{{{names[i]}}}$", lw=1.2)
        if key == "loge":
            ax.set_yscale("log")
        style(ax, ylabel=f"{name} ({unit})")
    axes[-1].set_xlabel("time t (s)")
    if title:
        axes[0].set_title(title, fontsize=10)
    update_lines(axes, res, what, caps=caps)
    return fig, axes


def update_lines(axes, res, what=("e", "tau"), rescale=True, caps=None):
    """Put a new result into the lines drawn by :func:`plot_response` (and refit the axes)."""
    caps = caps or {}
    for ax, key in zip(axes, what):
        data = _row_data(res, key)
        for i, line in enumerate(ax.get_lines()[: data.shape[1]]):
            line.set_data(res.t, data[:, i])
        if rescale:
            fit_limits(ax, res.t, [data], cap=caps.get(key), log=(key == "loge"))


def planar_arm_points(q, lengths):
    """Joint positions of a planar revolute arm from the base: (n + 1, 2), or (N, n + 1, 2) for q (N, n)."""
    q, a = np.asarray(q, dtype=float), np.asarray(lengths, dtype=float)
    if q.ndim not in (1, 2) or a.ndim != 1 or q.shape[-1] != len(a):
        raise ValueError(f"q: expected {a.size} joint angles (one per link length), or rows of them; "
                         f"got shape {q.shape}")
    out = np.zeros(q.shape[:-1] + (a.size + 1, 2))
    theta = np.zeros(q.shape[:-1])            # the absolute angle of link j: q_1 + ... + q_j
    for j in range(a.size):                   # over the links: for 2000 samples 3 times faster
        theta = theta + q[..., j]             # than numpy's cumsum along the short last axis
        out[..., j + 1, 0] = out[..., j, 0] + a[j] * np.cos(theta)
        out[..., j + 1, 1] = out[..., j, 1] + a[j] * np.sin(theta)
    return out


def draw_planar_arm(ax, q, lengths, line=None, **style):
    """Draw (or move, if ``line`` is given) a planar arm at joint angles q."""
    pts = planar_arm_points(q, lengths)
    if line is None:
        (line,) = ax.plot(pts[:, 0], pts[:, 1], "o-", lw=3, ms=6, **style)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    else:
        line.set_data(pts[:, 0], pts[:, 1])
    return line


# ------------------------------------------------------------------ house style
def style(ax, xlabel=None, ylabel=None, title=None, legend="upper right", ncol=1):
    """The house style of an axes: labels with units, a light grid, a small legend.

    ``legend`` is a matplotlib location, ``"outside"`` (to the right of the
    axes, never over the data) or None for no legend.
    """
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        if legend == "outside":
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, ncol=ncol)
        else:
            ax.legend(loc=legend, fontsize=8, ncol=ncol)
    return ax


def round_up(x):
    """The smallest 1, 2 or 5 times a power of ten at or above ``x`` (> 0; tiny values: 1e-9).

    An axis limit from it stays put while the data change a little, so a slider's small
    steps need no new drawing of the axes.
    """
    if not (isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x) and x >= 0):
        raise ValueError(f"x: expected a finite number >= 0, got {x!r}")
    power = 10.0 ** math.floor(math.log10(max(x, 1e-9)))
    return power * next(m for m in (1, 2, 5, 10) if x <= m * power * (1 + 1e-9))


#: axes -> (the y limits :func:`fit_limits` set, the y range of the data it fitted them to)
_FITTED = weakref.WeakKeyDictionary()


def fitted_range(ax):
    """The y range ``(lo, hi)`` of the data :func:`fit_limits` last fitted ``ax`` to, or None.

    None too when ``ax``'s y limits are no longer the ones it set.  The limits hold the
    data and a pad; a live figure keeps the limits it shows while the data, not the pad,
    fit them (:func:`ctlib.course.canvas.sticky`).
    """
    hit = _FITTED.get(ax)
    return hit[1] if hit is not None and tuple(ax.get_ylim()) == hit[0] else None


def _set_lim(ax, axis, lo, hi):
    """``ax.set_xlim(lo, hi)`` (``axis`` "x") or ``set_ylim``, skipped when ``ax`` shows them already.

    A slider's step mostly asks for the limits shown (the time axis always); setting them
    again costs 0.05-0.3 ms a call (callbacks, shared axes) and changes nothing.
    """
    get, put, auto = ((ax.get_xlim, ax.set_xlim, ax.get_autoscalex_on) if axis == "x"
                      else (ax.get_ylim, ax.set_ylim, ax.get_autoscaley_on))
    if auto() or tuple(get()) != (lo, hi):
        put(lo, hi)


def fit_limits(ax, x, ys, cap=None, pad=0.08, log=False, decades=6):
    """Axis limits from the data (non-finite values ignored), the y range capped at +-cap.

    With ``log`` the y axis is logarithmic (for a log |e| panel) and shows
    from the smallest positive value, but at most ``decades`` decades below
    the largest (an error that touches 1e-15 once would otherwise squash
    the rest of the panel).
    """
    x = np.asarray(x, dtype=float)
    vals = np.concatenate([np.ravel(np.asarray(y, dtype=float)) for y in ys]) if len(ys) else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if x.size and np.isfinite(x).all() and x[-1] > x[0]:
        _set_lim(ax, "x", float(x[0]), float(x[-1]))
    if log:
        vals = vals[vals > 0]
        if vals.size:
            lo, hi = float(vals.min()), float(vals.max())
            if cap is not None:
                hi = min(hi, cap)
            lo = max(lo, hi * 10.0 ** -decades)
            _set_lim(ax, "y", lo / 2, max(hi * 2, lo * 10))
            _FITTED[ax] = (tuple(ax.get_ylim()), (lo, hi))
        return ax
    if not vals.size:
        _set_lim(ax, "y", -1.0, 1.0)
        _FITTED.pop(ax, None)
        return ax
    lo, hi = float(vals.min()), float(vals.max())
    if cap is not None:
        lo, hi = max(lo, -cap), min(hi, cap)
    span = hi - lo if hi > lo else max(abs(hi), 1e-9)
    _set_lim(ax, "y", lo - pad * span, hi + pad * span)
    _FITTED[ax] = (tuple(ax.get_ylim()), (lo, hi))
    return ax
