# ctlib/course/motion.py - the simulated arm in motion, linked to the run's time axis
"""Watch a run: the arm at time t beside its error and torque plots.

A :class:`Motion` is what a dashboard animates.  It holds

* one or more :class:`ArmView` (the links and joints at time t, the hand's
  trace so far and the desired point; planar arms in 2-D, any other arm as a
  3-D stick figure you can rotate with the mouse), and
* :class:`TimeMarker` lines on the time plots, at the same instant.

``update`` gives each view its run (``view.follow(t, q, desired)``);
:class:`ctlib.course.dashboards.Dashboard` adds a play button and a time
slider and calls :meth:`Motion.show` for each frame, redrawing only these
artists over the rest of the figure::

    view = ArmView(ax_arm, arm)
    motion = Motion([view], TimeMarker([ax_e, ax_tau]))
    def update(kp=100.0):
        res = ctlib.simulate(arm, law, ref, 10.0, params=[kp, 20.0])
        ...                                  # the error and torque lines
        view.follow(res.t, res.q)
    Dashboard(update, fig, motion=motion, kp=(100.0, 10.0, 400.0, 10.0))

Where no kernel is live, :meth:`Motion.strip` draws the arm at a few
instants side by side (a static strip), and the dashboard's picture carries it.
"""
from __future__ import annotations

import math

import numpy as np

from .figures import new_figure, planar_arm_points

__all__ = ["joint_points", "ArmView", "TimeMarker", "Motion"]


def _dh_rows(arm):
    """Each link's (joint kind, a, alpha, d, theta) as floats, the arm's parameters put in."""
    import sympy as sp                 # the DH rows are sympy expressions (arm.chain)

    def value(x):
        x = sp.sympify(x)
        return float(x.subs({s: arm.values[s.name] for s in x.free_symbols}))

    return [(link.joint, *map(value, (link.a, link.alpha, link.d, link.theta))) for link in arm.chain.links]


def joint_points(arm, q):
    """Positions of the base and every joint frame's origin (standard DH, Appendix A).

    Parameters
    ----------
    arm : ctlib.arms.Arm
    q : array_like, shape (n,) or (N, n)
        Joint values (rad, or m for a prismatic joint).

    Returns
    -------
    ndarray, shape (n + 1, 3) or (N, n + 1, 3)
        Point 0 is the base; point n is the end effector (``arm.fk``'s position).
    """
    return _points(_dh_rows(arm), q, arm.name)


def _points(rows, q, name):
    """:func:`joint_points` from the numeric DH rows (an ArmView keeps its arm's rows)."""
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    if q.shape[1] != len(rows):
        raise ValueError(f"q: expected {len(rows)} joint values per sample for {name}, got shape {q.shape}")
    if _planar(rows):                           # sums of angles, in the x-y plane
        out = np.zeros((len(q), len(rows) + 1, 3))
        out[..., :2] = planar_arm_points(q + np.array([r[4] for r in rows]), [r[1] for r in rows])
        return out[0] if single else out
    # T_j = T_{j-1} A_j with A_j = Rz(theta) Tz(d) Tx(a) Rx(alpha): the columns x, y, z of the
    # rotation and the origin o, each (N, 3), updated one link at a time (elementwise over the
    # samples; for a run of the PUMA 1.7 times faster than stacks of 4 x 4 products)
    x, y, z = (np.broadcast_to(np.eye(3)[k], (len(q), 3)) for k in range(3))
    o = np.zeros((len(q), 3))
    points = [o]
    for j, (joint, a, alpha, d, theta) in enumerate(rows):
        th = theta + q[:, j] if joint == "revolute" else np.full(len(q), theta)
        dd = d + q[:, j] if joint == "prismatic" else np.full(len(q), d)
        ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
        ca, sa = math.cos(alpha), math.sin(alpha)
        o = o + a * (ct * x + st * y) + dd[:, None] * z
        u = ct * y - st * x                     # Rz(theta)'s y column, before Rx(alpha)
        x, y, z = ct * x + st * y, ca * u + sa * z, ca * z - sa * u
        points.append(o)
    out = np.stack(points, 1)
    return out[0] if single else out


def _planar(rows):
    """Revolute joints about parallel axes, no offsets along them: an arm in the x-y plane."""
    return all(j == "revolute" and abs(al) < 1e-12 and abs(d) < 1e-12 for j, _, al, d, _ in rows)


def _index(t, time):
    """The last sample at or before ``time``."""
    return int(np.clip(np.searchsorted(t, time, side="right") - 1, 0, len(t) - 1))


class ArmView:
    """One arm drawn at time t: links and joints, the hand's trace so far, the desired point.

    Parameters
    ----------
    ax : matplotlib axes
        A 2-D axes for a planar arm (drawn in its x-y plane), a 3-D axes
        (``projection="3d"``) for any other arm.
    arm : ctlib.arms.Arm
    color, label : str
        The links' colour and the legend's label (e.g. the controller's name).
    trace : bool
        Draw the path of the hand up to time t.
    """

    def __init__(self, ax, arm, color="C0", label=None, trace=True):
        self.ax, self.arm = ax, arm
        self.three_d = hasattr(ax, "zaxis")
        self._rows = _dh_rows(arm)               # sympy once; each run is numpy only
        if not self.three_d and not _planar(self._rows):
            raise ValueError(f"ax: {arm.name} is not a planar arm; give a 3-D axes (projection='3d')")
        self.t = np.zeros(1)
        self.points = _points(self._rows, np.zeros((1, arm.n)), arm.name)
        self.desired = None
        kw = dict(color=color)
        self.links = self._line("o-", lw=3, ms=5, label=label, zorder=4, **kw)
        self.trace = self._line("-", lw=1, alpha=0.7, zorder=3, **kw) if trace else None
        self.target = self._line("x", ms=8, mew=2, color="k", zorder=5)

    def _line(self, fmt, **kw):
        (line,) = (self.ax.plot([], [], [], fmt, **kw) if self.three_d else self.ax.plot([], [], fmt, **kw))
        return line

    def artists(self):
        """The artists a frame moves."""
        return [a for a in (self.links, self.trace, self.target) if a is not None]

    def follow(self, t, q, desired=None):
        """Take a run: times ``t`` (N,), joint values ``q`` (N, n), desired hand points (N, 2 or 3)."""
        t, q = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
        if t.ndim != 1 or q.shape != (len(t), self.arm.n):
            raise ValueError(f"q: expected shape ({len(t)}, {self.arm.n}) to go with t, got {q.shape}")
        self.t, self.points = t, _points(self._rows, q, self.arm.name)
        self.desired = None if desired is None else np.asarray(desired, dtype=float)
        if self.desired is not None and len(self.desired) != len(t):
            raise ValueError(f"desired: expected {len(t)} points to go with t, got {len(self.desired)}")

    @property
    def duration(self):
        return float(self.t[-1])

    def _set(self, line, pts):
        if self.three_d:
            line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
        else:
            line.set_data(pts[:, 0], pts[:, 1])

    def show(self, time):
        """Put the arm where it is at ``time`` (s; the last sample at or before it)."""
        k = _index(self.t, time)
        self._set(self.links, self.points[k])
        if self.trace is not None:
            self._set(self.trace, self.points[: k + 1, -1])
        if self.desired is not None:
            d = self.desired[k]
            self._set(self.target, np.append(d, 0.0)[None, :3] if len(d) == 2 and self.three_d else d[None, :])
        else:
            self._set(self.target, np.zeros((0, 3)))

    def draw_at(self, ax, time, color="C0"):
        """Draw this view's arm at ``time`` on another axes (for a static strip)."""
        k = _index(self.t, time)
        pts, hand = self.points[k], self.points[: k + 1, -1]
        dims = 3 if self.three_d else 2
        ax.plot(*hand[:, :dims].T, "-", lw=1, color=color, alpha=0.7)
        ax.plot(*pts[:, :dims].T, "o-", lw=2.5, ms=4, color=color)
        if self.desired is not None:
            ax.plot(*np.atleast_2d(self.desired[k][:dims]).T, "x", ms=7, mew=2, color="k")


class TimeMarker:
    """A vertical line at time t on each of some time plots."""

    def __init__(self, axes, color="0.35"):
        self.lines = [ax.axvline(0.0, color=color, lw=1, ls=":", zorder=6) for ax in axes]

    def artists(self):
        return list(self.lines)

    def show(self, time):
        for line in self.lines:
            line.set_xdata([time, time])


class Motion:
    """Arm views and time markers moved together (what a dashboard animates).

    Parameters
    ----------
    views : list of ArmView
        Two or more show controllers side by side (one axes each) or overlaid (one axes).
    marker : TimeMarker, optional
    """

    def __init__(self, views, marker=None):
        self.views = list(views)
        if not self.views or not all(isinstance(v, ArmView) for v in self.views):
            raise TypeError("views: expected a list of ArmView")
        self.marker = marker
        self.time = None                         # None: the end of the run

    @property
    def duration(self):
        """The longest run's last time (s)."""
        return max(v.duration for v in self.views)

    def artists(self):
        out = [a for v in self.views for a in v.artists()]
        return out + (self.marker.artists() if self.marker is not None else [])

    def show(self, time=None):
        """Move every view and the marker to ``time`` (s; None: the end of the run)."""
        self.time = time
        at = self.duration if time is None else min(float(time), self.duration)
        for v in self.views:
            v.show(at)
        if self.marker is not None:
            self.marker.show(at)
        return at

    def strip(self, n=5, width=8.0):
        """A figure of the arm(s) at ``n`` instants from 0 to the end (each panel titled with t)."""
        times = np.linspace(0.0, self.duration, n)
        three_d = self.views[0].three_d
        fig, axes = new_figure(1, n, width=width, height_per_row=width / n + 0.4, sharex=not three_d)
        if three_d:
            for ax in axes:
                ax.remove()
            axes = [fig.add_subplot(1, n, k + 1, projection="3d") for k in range(n)]
        first = self.views[0].ax
        for ax, time in zip(axes, times):
            for v in self.views:
                v.draw_at(ax, time, color=v.links.get_color())
            ax.set_title(f"t = {time:.2g} s", fontsize=9)
            ax.set_xlim(first.get_xlim())
            ax.set_ylim(first.get_ylim())
            if three_d:
                ax.set_zlim(first.get_zlim())
                ax.view_init(first.elev, first.azim)
            else:
                ax.set_aspect("equal")
                ax.tick_params(labelsize=7)
            ax.set_xlabel("x (m)", fontsize=8)
        axes[0].set_ylabel("y (m)", fontsize=8)
        return fig
