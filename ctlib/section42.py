# ctlib/section42.py - dashboards and exercise checks for notebook 4.2 (path generation)
"""Dashboards and checks for the notebook ``4.2-path-generation.ipynb`` (Section 4.2).

The lesson itself (the derivations of (4.2.6)-(4.2.11), the formulas as our
copy of the text reads them, the choice of via accelerations, the torque
limit) is in the notebook.  The path generators live in :mod:`ctlib.paths`
and the inverse kinematics in :mod:`ctlib.kinematics`.  This module holds:

* the workspace test for a circle (:func:`circle_workspace_message`);
* the dashboards: the arm tracing the circle of Example 4.2-1
  (:func:`circle_tracing`), cubic versus quintic through via points
  (:func:`via_point_paths`), LFPB (:func:`lfpb_profile`, cf. Figure 4.2.4)
  and minimum time (:func:`minimum_time_profile`, cf. Figure 4.2.5);
* the check functions of Problems 4.2-1 to 4.2-4 (``check_4_2_1`` ...).
  A failing check says what is wrong and gives a hint, never the expected
  value.

Each dashboard factory returns ``(update, fig)`` for
:class:`ctlib.course.dashboards.Dashboard`; ``update(**params)`` only moves line
data on the existing figure and returns a one-line text.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from . import kinematics, paths
from .course.figures import draw_planar_arm, new_figure
from .course.checks import Checklist, register

__all__ = [
    "circle_workspace_message",
    "circle_tracing",
    "VIA_TIMES",
    "VIA_Q",
    "via_point_paths",
    "lfpb_profile",
    "minimum_time_profile",
    "PROBLEM_4_2_2",
    "check_4_2_1",
    "check_4_2_2",
    "check_4_2_2b",
    "check_4_2_3",
    "check_4_2_4",
    "check_4_2_4b",
]


# ---------------------------------------------------------------------------
# Example 4.2-1: the workspace
# ---------------------------------------------------------------------------

def circle_workspace_message(center, radius, a1, a2, margin=1e-9):
    """Why a circle cannot be traced by the two-link arm, or None if it can.

    The hand reaches the annulus |a1 - a2| <= r <= a1 + a2.  A circle of
    centre c and radius R spans distances from ``| |c| - R |`` to ``|c| + R``
    from the base.  On the edge of the annulus the arm is stretched or
    folded, J is singular and q' = J^-1 p' does not exist, so touching the
    edge (within ``margin``) is refused too.

    Returns
    -------
    str or None
    """
    d = math.hypot(float(center[0]), float(center[1]))
    r_far, r_near = d + radius, abs(d - radius)
    outer, inner = a1 + a2, abs(a1 - a2)
    if r_far > outer + margin:
        return (f"circle leaves the workspace: its farthest point is r = {r_far:.3g} m from "
                f"the base, beyond the reach a1 + a2 = {outer:.3g} m")
    if r_near < inner - margin:
        return (f"circle leaves the workspace: it passes r = {r_near:.3g} m from the base, "
                f"inside the unreachable disc r < |a1 - a2| = {inner:.3g} m")
    if r_far > outer - margin or (inner > 0 and r_near < inner + margin) or (inner == 0 and r_near < margin):
        return ("circle touches the edge of the workspace: there the arm is stretched or folded, "
                "the Jacobian is singular and the joint rates are unbounded")
    return None


# ---------------------------------------------------------------------------
# Dashboards
# ---------------------------------------------------------------------------

def _note(ax):
    """An empty text in the middle of ``ax``, for messages written on the figure."""
    return ax.text(0.5, 0.5, "", transform=ax.transAxes, ha="center", va="center", fontsize=9,
                   color="tab:red", zorder=10,
                   bbox=dict(boxstyle="round", facecolor="white", edgecolor="tab:red", alpha=0.9))


def _wrap(text, width=55):
    import textwrap

    return textwrap.fill(text, width)


def circle_tracing(a1=2.0, a2=2.0, n_points=241):
    """The arm tracing the circle of Example 4.2-1, with a time slider (cf. Figures 4.2.2-4.2.3).

    ``update(t, x_c, y_c, radius, elbow)`` draws the arm at time t (s) on the
    circle x = x_c + R cos t, y = y_c + R sin t (period 2 pi s), the part of
    the circle traced so far, the other elbow branch faintly, and theta1,
    theta2 (deg) over one period with a marker at t.  The joint angles of a
    circle are computed once and cached, so moving the time slider only
    moves lines.  A circle outside the workspace gives a message, not an
    exception.

    Returns
    -------
    update : callable
    fig : matplotlib.figure.Figure
    """
    fig = Figure(figsize=(10.0, 4.6), layout="constrained")
    axd = fig.subplot_mosaic([["arm", "th1"], ["arm", "th2"]], width_ratios=[1.1, 1.0])
    ax, ax1, ax2 = axd["arm"], axd["th1"], axd["th2"]
    ang = np.linspace(0, 2 * np.pi, 361)
    reach = a1 + a2
    ax.plot(reach * np.cos(ang), reach * np.sin(ang), color="0.75", lw=1, label="reach a1 + a2")
    if a1 != a2:
        ax.plot(abs(a1 - a2) * np.cos(ang), abs(a1 - a2) * np.sin(ang), color="0.75", lw=1)
    (desired,) = ax.plot([], [], "--", color="0.4", lw=1, label="desired circle")
    (traced,) = ax.plot([], [], color="tab:blue", lw=2.5, label="traced so far")
    other = draw_planar_arm(ax, [0.0, 0.0], [a1, a2], color="0.7", alpha=0.6, label="other elbow")
    arm_line = draw_planar_arm(ax, [0.0, 0.0], [a1, a2], color="tab:orange", label="arm")
    ax.set_xlim(-reach * 1.05, reach * 1.05)
    ax.set_ylim(-reach * 1.05, reach * 1.05)
    ax.set_title("hand path and arm (cf. Figure 4.2.2)", fontsize=10)
    ax.legend(loc="lower left", fontsize=7)
    ax.grid(True, alpha=0.3)
    t_grid = np.linspace(0.0, 2 * np.pi, n_points)
    lines = {}
    for axj, name in ((ax1, "theta_1"), (ax2, "theta_2")):
        (lines[name],) = axj.plot([], [], color="tab:blue", lw=1.5)
        (lines[name + "_dot"],) = axj.plot([], [], "o", color="tab:orange", ms=7)
        axj.set_ylabel(f"$\\{name}$ (deg)")
        axj.grid(True, alpha=0.3)
        axj.set_xlim(0, 2 * np.pi)
    ax1.set_title("joint angles (cf. Figure 4.2.3)", fontsize=10)
    ax2.set_xlabel("time t (s)")
    note = _note(ax)
    cache = {}

    def joint_angles(x_c, y_c, radius, elbow):
        key = (x_c, y_c, radius, elbow)
        if key not in cache:
            circle = paths.circle((x_c, y_c), radius)
            path = paths.joint_space(circle, a1, a2, elbow)
            other_path = paths.joint_space(circle, a1, a2, "up" if elbow == "down" else "down")
            cache.clear()
            cache[key] = (path, other_path, np.degrees(np.unwrap(path(t_grid)[0], axis=0)))
        return cache[key]

    def blank(message):
        for line in (traced, arm_line, other, *lines.values()):
            line.set_data([], [])
        desired.set_color("tab:red")
        ax.set_title("⚠ circle not reachable", color="tab:red", fontsize=10)
        note.set_text(_wrap("⚠ " + message, 40))
        return "⚠ " + message

    def update(t=0.0, x_c=2.0, y_c=1.0, radius=0.5, elbow="down"):
        circle = paths.circle((x_c, y_c), radius)
        p = circle(t_grid)[0]
        desired.set_data(p[:, 0], p[:, 1])
        message = circle_workspace_message((x_c, y_c), radius, a1, a2)
        if message:
            return blank(message)
        desired.set_color("0.4")
        note.set_text("")
        ax.set_title("hand path and arm (cf. Figure 4.2.2)", color="black", fontsize=10)
        path, other_path, deg = joint_angles(x_c, y_c, radius, elbow)
        q_t = path(float(t))[0]
        k = int(np.searchsorted(t_grid, t, side="right"))
        p_now = circle(float(t))[0]
        traced.set_data(np.append(p[:k, 0], p_now[0]), np.append(p[:k, 1], p_now[1]))
        draw_planar_arm(ax, q_t, [a1, a2], line=arm_line)
        draw_planar_arm(ax, other_path(float(t))[0], [a1, a2], line=other)
        for j, name in enumerate(("theta_1", "theta_2")):
            near = np.interp(t, t_grid, deg[:, j])           # the unwrapped branch at t
            mark = math.degrees(q_t[j])
            mark += 360.0 * round((near - mark) / 360.0)
            lines[name].set_data(t_grid, deg[:, j])
            lines[name + "_dot"].set_data([t], [mark])
            lo, hi = deg[:, j].min(), deg[:, j].max()
            pad = max(2.0, 0.1 * (hi - lo))
            (ax1 if j == 0 else ax2).set_ylim(lo - pad, hi + pad)
        x_fk, y_fk = kinematics.two_link_fk(q_t[0], q_t[1], a1, a2)
        fk_error = math.hypot(x_fk - p_now[0], y_fk - p_now[1])
        return (f"t = {t:.2f} s: hand at ({p_now[0]:.3f}, {p_now[1]:.3f}) m, "
                f"theta1 = {math.degrees(q_t[0]):.1f} deg, theta2 = {math.degrees(q_t[1]):.1f} deg "
                f"(elbow {elbow}); FK(IK) misses the point by {fk_error:.1e} m")

    return update, fig


#: Via points of the cubic / quintic dashboard: times (s) and positions (deg) of one joint.
VIA_TIMES = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
VIA_Q = np.array([0.0, 30.0, 20.0, 60.0, 45.0])


def via_point_paths(via_accelerations, times=VIA_TIMES, q=VIA_Q, n_samples=801):
    """Cubic (4.2.3)-(4.2.7) versus quintic (Problem 4.2-4) through a table of via points.

    ``update(v1, v2, v3, show_quintic)`` sets the velocities (deg/s) at the
    interior via points (the ends are at rest), redraws q, q' and q'' of the
    cubic, and of the quintic whose via accelerations are
    ``via_accelerations(times, q, qd)`` (the notebook's choice), and reports
    the jumps of the cubic's q'' at the via points.

    Parameters
    ----------
    via_accelerations : callable
        ``via_accelerations(times, q, qd)`` -> q'' at every via point (deg/s^2).

    Returns
    -------
    update : callable
    fig : matplotlib.figure.Figure
    """
    times, q = np.asarray(times, dtype=float), np.asarray(q, dtype=float)
    fig, axes = new_figure(3, 1, height_per_row=2.1)
    t = np.linspace(times[0], times[-1], n_samples)
    styles = {"cubic": dict(color="tab:blue", lw=1.8), "quintic": dict(color="tab:green", lw=1.5, ls="--")}
    lines = {}
    for ax, row, unit in zip(axes, ("q", "qd", "qdd"), ("deg", "deg/s", "deg/s$^2$")):
        for kind, style in styles.items():
            (lines[kind, row],) = ax.plot([], [], label=kind, **style)
        ax.set_ylabel({"q": "position q", "qd": "velocity $\\dot q$", "qdd": "accel. $\\ddot q$"}[row]
                      + f" ({unit})")
        ax.grid(True, alpha=0.3)
        for tk in times:
            ax.axvline(tk, color="0.85", lw=0.8, zorder=0)
    (via_q,) = axes[0].plot(times, q, "ko", ms=5, label="via points")
    (via_v,) = axes[1].plot(times, np.zeros_like(times), "ko", ms=5)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[0].set_title("cubic vs quintic through the same via points", fontsize=10)
    axes[-1].set_xlabel("time t (s)")

    def update(v1=20.0, v2=10.0, v3=0.0, show_quintic=True):
        qd = np.array([0.0, v1, v2, v3, 0.0])
        cub = paths.cubic(times, q, qd)
        data = {"cubic": cub(t)}
        qdd_via = via_accelerations(times, q, qd)
        data["quintic"] = paths.quintic(times, q, qd, qdd_via)(t)
        for kind in styles:
            for j, row in enumerate(("q", "qd", "qdd")):
                if kind == "quintic" and not show_quintic:
                    lines[kind, row].set_data([], [])
                else:
                    lines[kind, row].set_data(t, data[kind][j][:, 0])
        via_v.set_data(times, qd)
        for ax in axes:
            ax.relim()
            ax.autoscale_view()
        co = cub.coeffs[:, :, 0]
        T = np.diff(times)
        jumps = 2 * co[1:, 2] - (2 * co[:-1, 2] + 6 * co[:-1, 3] * T[:-1])
        text = (f"cubic: peak |q''| = {np.abs(data['cubic'][2]).max():.0f} deg/s^2, q'' jumps at the "
                f"via points by {', '.join(f'{j:+.0f}' for j in jumps)} deg/s^2")
        if show_quintic:
            text += f"; quintic: peak |q''| = {np.abs(data['quintic'][2]).max():.0f} deg/s^2, no jumps"
        return text

    return update, fig


def _profile_figure():
    """Three stacked axes (acceleration, velocity, position in degrees), one empty line each."""
    fig, axes = new_figure(3, 1, height_per_row=2.0)
    labels = ("(a) acceleration (deg/s$^2$)", "(b) velocity (deg/s)", "(c) position (deg)")
    lines = []
    for ax, label in zip(axes, labels):
        (line,) = ax.plot([], [], color="tab:blue", lw=1.8)
        lines.append(line)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, alpha=0.3)
    return fig, axes, lines


def lfpb_profile(q0=0.0, q1=90.0, T=2.0, n_samples=801):
    """One rest-to-rest LFPB interval (4.2.8): acceleration, velocity, position (cf. Figure 4.2.4).

    ``update(given, t_blend, v)``: ``given`` is ``"t_b"`` (then v follows
    from the consistency condition v (T - t_b) = q1 - q0) or ``"v"`` (then
    t_b follows).  An infeasible choice (2 t_b > T, or v outside
    ((q1 - q0)/T, 2 (q1 - q0)/T]) blanks the plot and returns the reason.

    Returns
    -------
    update : callable
    fig : matplotlib.figure.Figure
    """
    fig, axes, lines = _profile_figure()
    t = np.linspace(0.0, T, n_samples)
    marks = [ax.axvline(0.0, color="tab:orange", lw=0.8, ls=":") for ax in axes] + \
            [ax.axvline(T, color="tab:orange", lw=0.8, ls=":") for ax in axes]
    axes[0].set_title(f"LFPB from {q0:g} to {q1:g} deg in T = {T:g} s (cf. Figure 4.2.4)", fontsize=10)
    axes[-1].set_xlabel("time t (s)")
    axes[-1].set_xlim(0.0, T)
    note = _note(axes[1])

    def update(given="t_b", t_blend=0.5, v=60.0):
        kwargs = {"t_blend": t_blend} if given == "t_b" else {"velocity": v}
        try:
            path = paths.lfpb([0.0, T], [q0, q1], **kwargs)
        except ValueError as err:
            for line in lines:
                line.set_data([], [])
            reason = str(err).split(": ", 1)[-1]          # drop "LFPB interval 0 (...), joint 0"
            axes[0].set_title("⚠ infeasible choice", color="tab:red", fontsize=10)
            note.set_text(_wrap("⚠ infeasible: " + reason, 70))
            return "⚠ infeasible: " + reason
        note.set_text("")
        axes[0].set_title(f"LFPB from {q0:g} to {q1:g} deg in T = {T:g} s (cf. Figure 4.2.4)",
                          color="black", fontsize=10)
        q, qd, qdd = path(t)
        for line, y in zip(lines, (qdd, qd, q)):
            line.set_data(t, y[:, 0])
        co = path.coefficients
        tb, vel = float(co.t_blend[0, 0]), float(co.v[0, 0])
        for m, x in zip(marks, [tb] * 3 + [T - tb] * 3):
            m.set_xdata([x, x])
        for ax in axes:
            ax.relim()
            ax.autoscale_view()
        return (f"t_b = {tb:.3g} s, v = {vel:.4g} deg/s, blend acceleration v/t_b = {vel / tb:.4g} deg/s^2 "
                f"({'v follows from t_b' if given == 't_b' else 't_b follows from v'}); "
                f"feasible v for this move: {(q1 - q0) / T:g} < v <= {2 * (q1 - q0) / T:g} deg/s")

    return update, fig


def minimum_time_profile(q0=0.0, n_samples=801):
    """Bang-bang minimum-time move from rest to rest (cf. Figure 4.2.5), (4.2.10)-(4.2.11).

    ``update(a_max, q_f)``: acceleration limit a_M (deg/s^2) and final
    position (deg).  The time axis is fixed so that a larger a_M visibly
    shortens the move.

    Returns
    -------
    update : callable
    fig : matplotlib.figure.Figure
    """
    fig, axes, lines = _profile_figure()
    switch = [ax.axvline(0.0, color="tab:orange", lw=1, ls="--") for ax in axes]
    axes[0].set_title("minimum-time move (cf. Figure 4.2.5); dashed: switching time $t_s$", fontsize=10)
    axes[-1].set_xlabel("time t (s)")

    def update(a_max=90.0, q_f=90.0):
        path = paths.minimum_time(q0, q_f, a_max)
        t_end = max(4.0, 1.1 * path.t_final)
        t = np.linspace(0.0, t_end, n_samples)
        q, qd, qdd = path(t)
        for line, y in zip(lines, (qdd, qd, q)):
            line.set_data(t, y[:, 0])
        for m in switch:
            m.set_xdata([path.t_switch, path.t_switch])
        axes[-1].set_xlim(0.0, t_end)
        for ax in axes:
            ax.relim()
            ax.autoscale_view(scalex=False)
        return (f"a_M = {a_max:g} deg/s^2: t_s = {path.t_switch:.3f} s, t_f = {path.t_final:.3f} s "
                f"(t_f / 2 = {path.t_final / 2:.3f} s by (4.2.10); "
                f"sqrt(|q_f - q_0| / a_M) = {math.sqrt(abs(q_f - q0) / a_max):.3f} s by (4.2.11)); "
                f"peak velocity {np.abs(qd).max():.1f} deg/s")

    return update, fig


# ---------------------------------------------------------------------------
# Exercises
# ---------------------------------------------------------------------------
# The checks take sympy expressions and match their symbols by name, so any
# assumptions (real=True, positive=True) a student puts on the symbols are fine.
# A failing item says what the answer does wrong (its value, or the consequence
# of its value) and gives a hint; it never prints the expected value.

#: Problem 4.2-2 with its last point read as q(2) = 10, q'(2) = 0 (our assumption; see the notebook).
PROBLEM_4_2_2 = dict(times=(0.0, 1.0, 2.0), q=(0.0, 5.0, 10.0), qd=(0.0, 40.0, 0.0))


def _not_done(title, answer, show):
    """True (and one line printed) while the answer is still the placeholder None."""
    if answer is None or answer is Ellipsis:
        if show:
            print(f"{title}: not done yet -- replace None by your answer")
        return True
    return False


def _expression(c, answer, allowed, what):
    """``answer`` as a sympy expression whose symbols are named in ``allowed``; None (and a hint) if not."""
    import sympy as sp

    if callable(answer) and not isinstance(answer, sp.Basic):
        c.check(False, "", f"give {what} as a sympy expression, not a Python function")
        return None
    try:
        expr = sp.sympify(answer)
    except (sp.SympifyError, TypeError):
        c.check(False, "", f"give {what} as a sympy expression, got {type(answer).__name__}")
        return None
    if isinstance(expr, sp.Equality):
        c.check(False, "", f"give {what} as an expression (the right-hand side), not an equation")
        return None
    if not isinstance(expr, sp.Expr):
        c.check(False, "", f"give {what} as one sympy expression, got {type(answer).__name__}")
        return None
    extra = sorted({s.name for s in expr.free_symbols} - set(allowed))
    if extra:
        c.check(False, "", f"{what} may contain only the symbols {', '.join(allowed)}; "
                           f"yours also has {', '.join(extra)}")
        return None
    return expr


def _symbol(expr, name):
    """The symbol called ``name`` in ``expr`` (a fresh one if ``expr`` does not contain it)."""
    import sympy as sp

    return next((s for s in expr.free_symbols if s.name == name), sp.Symbol(name))


def _value(expr, **values):
    """Float value of ``expr`` with its symbols replaced by name; NaN if it is not real."""
    try:
        z = complex(expr.subs({s: values[s.name] for s in expr.free_symbols}).evalf())
    except (TypeError, ValueError, ZeroDivisionError):
        return math.nan
    return z.real if abs(z.imag) <= 1e-12 * max(1.0, abs(z.real)) else math.nan


def _close(got, want, rel=1e-9):
    return math.isfinite(got) and abs(got - want) <= rel * max(1.0, abs(want))


def _polynomial_in(c, expr, var, degree, what):
    """True if ``expr`` is a polynomial of at most ``degree`` in the symbol named ``var`` (else a hint)."""
    x = _symbol(expr, var)
    if not expr.is_polynomial(x):
        c.check(False, "", f"{what} is not a polynomial in {var}")
        return False
    n = 0 if x not in expr.free_symbols else int(expr.as_poly(x).degree())
    if n > degree:
        c.check(False, "", f"{what} has degree {n} in {var}; the polynomial asked for has degree {degree}")
        return False
    return True


# --- Problem 4.2-1 -----------------------------------------------------------------------------

_MIN_TIME_SYMBOLS = ("q_0", "q_f", "v_0", "v_f", "a_M", "t_0", "sigma")
_MIN_TIME_CASES = (                      # (q0, qf, v0, vf, a_M, t0, sigma, what it tests)
    (0.0, 10.0, 0.0, 0.0, 10.0, 0.0, 1, "rest to rest: (4.2.11)"),
    (0.0, 10.0, 0.0, 0.0, 10.0, 2.0, 1, "rest to rest, start time t_0 = 2 s"),
    (1.0, -2.0, 0.0, 0.0, 3.0, 0.5, -1, "rest to rest in the negative direction"),
    (0.0, 10.0, 2.0, -3.0, 10.0, 0.0, 1, "nonzero end velocities"),
    (0.0, 4.0, 1.0, 3.0, 2.0, 1.0, 1, "nonzero end velocities, t_0 = 1 s"),
    (0.0, 1.0, 4.0, 0.0, 2.0, 0.0, -1, "arriving too fast: the joint must brake first"),
    (1.0, -2.0, 1.0, 1.5, 3.0, 0.0, -1, "negative move starting with a positive velocity"),
)


def _switching_time(q0, qf, v0, vf, a, t0, sigma):
    """t_s of the bang-bang move whose first phase accelerates at sigma a_M (Problem 4.2-1)."""
    return t0 + (math.sqrt(sigma * a * (qf - q0) + (v0**2 + vf**2) / 2) - sigma * v0) / a


@register("4.2-1")
def check_4_2_1(t_s, show=True):
    """Problem 4.2-1: the switching time of a minimum-time move with nonzero end velocities.

    Parameters
    ----------
    t_s : sympy expression
        The switching time in the symbols ``q_0, q_f, v_0, v_f, a_M, t_0`` and
        ``sigma`` (= +1 if the move starts with +a_M, -1 if with -a_M);
        compare (4.2.11).  Evaluated on seven moves, among them one that must
        brake first.  A wrong value is reported by where the two phases of
        the student's t_s would end, not by the right t_s.
    show : bool
        Print the list of checks.

    Returns
    -------
    bool
        True when every move is right.
    """
    title = "Problem 4.2-1"
    if _not_done(title, t_s, show):
        return False
    c = Checklist(title)
    expr = _expression(c, t_s, _MIN_TIME_SYMBOLS, "t_s")
    if expr is None:
        return c.done(show)
    has_sigma = "sigma" in {s.name for s in expr.free_symbols}
    for q0, qf, v0, vf, a, t0, sigma, what in _MIN_TIME_CASES:
        label = f"{what} (q_0={q0:g}, q_f={qf:g}, v_0={v0:g}, v_f={vf:g}, a_M={a:g}, t_0={t0:g}, sigma={sigma:+d})"
        want = _switching_time(q0, qf, v0, vf, a, t0, sigma)
        got = _value(expr, q_0=q0, q_f=qf, v_0=v0, v_f=vf, a_M=a, t_0=t0, sigma=sigma)
        if _close(got, want):
            c.check(True, label)
            continue
        if not math.isfinite(got):
            hint = "your t_s is not a real number here; check the sign under the square root"
        elif t0 != 0 and _close(got, want - t0):
            hint = "that is the length of the first phase; t_s is a time, measured from t = 0: add t_0"
        else:
            tau1 = got - t0
            v_s = v0 + sigma * a * tau1
            tau2 = sigma * (v_s - vf) / a
            if tau1 < 0:
                hint = f"your t_s = {got:.4g} s comes before the start t_0"
            elif tau2 < 0:
                hint = (f"with your t_s = {got:.4g} s the joint reaches v_s = {v_s:.4g} at the switch, "
                        f"from which the second phase, at {'-' if sigma > 0 else '+'}a_M, cannot end at v_f")
            else:
                q_end = q0 + (v0 + v_s) / 2 * tau1 + (v_s + vf) / 2 * tau2
                hint = (f"with your t_s = {got:.4g} s the two phases end at q = {q_end:.4g} "
                        f"instead of q_f = {qf:g}")
        if sigma < 0 and not has_sigma:
            hint += "; your t_s has no sigma, but this move starts with -a_M"
        c.check(False, "", f"{label}: {hint}")
    return c.done(show)


# --- Problem 4.2-2 -----------------------------------------------------------------------------

def _cubic_in_t(k, d_sign=+1):
    """Interval k of Problem 4.2-2 as a sympy polynomial in absolute time t (d_sign=-1: d as our copy reads)."""
    import sympy as sp

    t = sp.Symbol("t")
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    T = sp.nsimplify(times[k + 1] - times[k])
    q0, q1, v0, v1 = (sp.nsimplify(x) for x in (q[k], q[k + 1], qd[k], qd[k + 1]))
    a, b, c, _ = paths.cubic_coefficients(T, q0, q1, v0, v1)
    d = (2 * (q0 - q1) + d_sign * T * (v0 + v1)) / T**3
    tau = t - sp.nsimplify(times[k])
    return sp.expand(a + b * tau + c * tau**2 + d * tau**3)


@register("4.2-2")
def check_4_2_2(pieces, show=True):
    """Problem 4.2-2 (a): the two cubics of the path 0 -> 5 -> 10 (our reading of the last point).

    Parameters
    ----------
    pieces : pair of sympy expressions
        ``(q_first, q_second)``: the cubic on [0, 1] s and the cubic on
        [1, 2] s, each a polynomial in the *absolute* time ``t`` (a symbol
        named t), for the data :data:`PROBLEM_4_2_2`: q(0) = 0, q'(0) = 0,
        q(1) = 5, q'(1) = 40, q(2) = 10, q'(2) = 0.  Each of the eight
        boundary conditions (4.2.2) is reported.
    show : bool
        Print the list of checks.

    Returns
    -------
    bool
    """
    import sympy as sp

    title = "Problem 4.2-2 (a)"
    if _not_done(title, pieces, show):
        return False
    c = Checklist(title)
    if not isinstance(pieces, (tuple, list)) or len(pieces) != 2:
        c.check(False, "", "give a pair (q_first, q_second) of sympy expressions in t")
        return c.done(show)
    exprs = []
    for k, piece in enumerate(pieces):
        what = f"the cubic of interval {k + 1}"
        expr = _expression(c, piece, ("t",), what)
        if expr is None or not _polynomial_in(c, expr, "t", 3, what):
            return c.done(show)
        exprs.append(expr)
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    for k, expr in enumerate(exprs):
        t = _symbol(expr, "t")
        for i in (k, k + 1):
            got_q, got_v = _value(expr, t=times[i]), _value(sp.diff(expr, t), t=times[i])
            c.check(_close(got_q, q[i]), f"interval {k + 1}: q({times[i]:g}) = {q[i]:g}",
                    f"interval {k + 1}: your q({times[i]:g}) = {got_q:.6g}, the table asks for {q[i]:g}")
            c.check(_close(got_v, qd[i]), f"interval {k + 1}: q'({times[i]:g}) = {qd[i]:g}",
                    f"interval {k + 1}: your q'({times[i]:g}) = {got_v:.6g}, the table asks for {qd[i]:g}")
        if sp.expand(expr - _cubic_in_t(k, d_sign=-1)) == 0 and qd[k] + qd[k + 1] != 0:
            c.check(False, "", f"interval {k + 1}: this is the cubic with d as our copy of (4.2.7) reads it; "
                               "solve (4.2.6) yourself and compare the sign in front of T")
    t = _symbol(exprs[1], "t")
    local = [_value(exprs[1], t=0.0), _value(exprs[1], t=1.0),
             _value(sp.diff(exprs[1], t), t=0.0), _value(sp.diff(exprs[1], t), t=1.0)]
    if np.allclose(local, [q[1], q[2], qd[1], qd[2]], atol=1e-9):
        c.check(False, "", "interval 2 is written in the local time tau = t - 1; "
                           "substitute tau = t - 1 to write it in t")
    return c.done(show)


def _acceleration_sides(v1):
    """q'' just before and just after t = 1 s for the data of Problem 4.2-2 with q'(1) = v1."""
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    T1, T2 = times[1] - times[0], times[2] - times[1]
    _, _, c1, d1 = paths.cubic_coefficients(T1, q[0], q[1], qd[0], v1)
    _, _, c2, _ = paths.cubic_coefficients(T2, q[1], q[2], v1, qd[2])
    return 2 * c1 + 6 * d1 * T1, 2 * c2


@register("4.2-2b")
def check_4_2_2b(v1, show=True):
    """Problem 4.2-2 (b): the via velocity q'(1) for which q'' does not jump at t = 1 s.

    Parameters
    ----------
    v1 : float or sympy number
        q'(1) (units/s) with the other data of :data:`PROBLEM_4_2_2` kept.
        A wrong value is answered by the acceleration jump it leaves.
    show : bool
        Print the list of checks.

    Returns
    -------
    bool
    """
    title = "Problem 4.2-2 (b)"
    if _not_done(title, v1, show):
        return False
    c = Checklist(title)
    try:
        v = float(v1)
    except (TypeError, ValueError):
        c.check(False, "", f"give q'(1) as a number, got {type(v1).__name__}")
        return c.done(show)
    before, after = _acceleration_sides(v)
    hint = ""
    if v == PROBLEM_4_2_2["qd"][1]:
        hint = "that is the table's velocity, whose cubics jump; "
    c.check(_close(before, after), f"with q'(1) = {v:g}, q'' is continuous at t = 1 s",
            f"{hint}with q'(1) = {v:g}, q'' jumps at t = 1 s from {before:.4g} to {after:.4g} units/s^2: "
            "write q'' at both sides of t = 1 with q'(1) as a symbol, and solve")
    return c.done(show)


# --- Problem 4.2-3 -----------------------------------------------------------------------------

_BLEND_TIMES = (0.05, 0.1, 0.2, 0.3, 0.45, 0.5)


@register("4.2-3")
def check_4_2_3(velocities, show=True):
    """Problem 4.2-3: cruise velocities of the LFPB through the via points of Problem 4.2-2.

    Parameters
    ----------
    velocities : pair of sympy expressions
        ``(v_first, v_second)``: the velocity v of the linear part of each
        interval as a function of the blend time ``t_b`` (a symbol named
        t_b), from the consistency condition.  Evaluated for several blend
        times in (0, T/2]; a wrong value is answered by the distance the
        blends and the line would cover with it.
    show : bool
        Print the list of checks.

    Returns
    -------
    bool
    """
    title = "Problem 4.2-3"
    if _not_done(title, velocities, show):
        return False
    c = Checklist(title)
    if not isinstance(velocities, (tuple, list)) or len(velocities) != 2:
        c.check(False, "", "give a pair (v_first, v_second) of sympy expressions in t_b")
        return c.done(show)
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    for k, answer in enumerate(velocities):
        expr = _expression(c, answer, ("t_b",), f"v of interval {k + 1}")
        if expr is None:
            continue
        T, dq, v0, v1 = times[k + 1] - times[k], q[k + 1] - q[k], qd[k], qd[k + 1]
        hint = None
        for tb in _BLEND_TIMES:
            got = _value(expr, t_b=tb)
            if _close(got, (dq - tb * (v0 + v1) / 2) / (T - tb)):
                continue
            if "t_b" not in {s.name for s in expr.free_symbols}:
                hint = "your v does not depend on t_b, but the consistency condition ties v to t_b"
            elif all(_close(_value(expr, t_b=x), dq / (T - x)) for x in _BLEND_TIMES):
                hint = ("that is the rest-to-rest value (q_k+1 - q_k)/(T - t_b); with via velocities the "
                        "blends cover t_b (qdot_k + qdot_k+1)/2 more, see the consistency condition")
            elif not math.isfinite(got):
                hint = f"your v is not a finite real number at t_b = {tb:g} s"
            else:
                covered = (v0 + got) / 2 * tb + got * (T - 2 * tb) + (got + v1) / 2 * tb
                hint = (f"at t_b = {tb:g} s your v = {got:.4g}: the two blends and the line would cover "
                        f"{covered:.4g} units, but the interval needs q_k+1 - q_k = {dq:g}")
            break
        c.check(hint is None, f"interval {k + 1}: v(t_b) right for t_b from {_BLEND_TIMES[0]:g} "
                              f"to {_BLEND_TIMES[-1]:g} s", f"interval {k + 1}: {hint}")
    return c.done(show)


# --- Problem 4.2-4 -----------------------------------------------------------------------------

_QUINTIC_SYMBOLS = ("tau", "T", "q_0", "q_1", "v_0", "v_1", "a_0", "a_1")


@register("4.2-4")
def check_4_2_4(q_quintic, show=True):
    """Problem 4.2-4: the quintic matching q, q', q'' at both ends of an interval.

    Parameters
    ----------
    q_quintic : sympy expression
        q(tau) on [0, T], a polynomial of degree 5 in the local time ``tau``
        whose coefficients are expressions in ``T, q_0, q_1, v_0, v_1, a_0,
        a_1`` (symbols matched by name).  Each of the six conditions is
        tested on six sets of numbers and reported.
    show : bool
        Print the list of checks.

    Returns
    -------
    bool
    """
    import sympy as sp

    title = "Problem 4.2-4"
    if _not_done(title, q_quintic, show):
        return False
    c = Checklist(title)
    expr = _expression(c, q_quintic, _QUINTIC_SYMBOLS, "q(tau)")
    if expr is None or not _polynomial_in(c, expr, "tau", 5, "q(tau)"):
        return c.done(show)
    tau = _symbol(expr, "tau")
    derivs = [expr, sp.diff(expr, tau), sp.diff(expr, tau, 2)]
    rng = np.random.default_rng(42)
    cases = [(1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)] + [
        (float(rng.uniform(0.5, 3.0)), *map(float, rng.uniform(-2, 2, 6))) for _ in range(5)]
    names = ("q(0) = q_0", "q'(0) = v_0", "q''(0) = a_0", "q(T) = q_1", "q'(T) = v_1", "q''(T) = a_1")
    failures = dict.fromkeys(names)
    for T, q0, q1, v0, v1, a0, a1 in cases:
        data = dict(T=T, q_0=q0, q_1=q1, v_0=v0, v_1=v1, a_0=a0, a_1=a1)
        wants = (q0, v0, a0, q1, v1, a1)
        for j, (name, want) in enumerate(zip(names, wants)):
            got = _value(derivs[j % 3], tau=0.0 if j < 3 else T, **data)
            if not _close(got, want, 1e-8) and failures[name] is None:
                failures[name] = (f"with T={T:.3g}, q_0={q0:.3g}, q_1={q1:.3g}, v_0={v0:.3g}, v_1={v1:.3g}, "
                                  f"a_0={a0:.3g}, a_1={a1:.3g} it gives {got:.6g}, not {want:.3g}")
    for name in names:
        c.check(failures[name] is None, name, f"{name} fails: {failures[name]}")
    return c.done(show)


@register("4.2-4b")
def check_4_2_4b(v_peak, show=True):
    """Problem 4.2-4 (b): the peak velocity of the rest-to-rest quintic.

    Parameters
    ----------
    v_peak : sympy expression
        The largest velocity (signed: negative for q_1 < q_0) of the quintic
        with v_0 = v_1 = a_0 = a_1 = 0, in the symbols ``q_0, q_1, T``.
    show : bool
        Print the list of checks.

    Returns
    -------
    bool
    """
    title = "Problem 4.2-4 (b)"
    if _not_done(title, v_peak, show):
        return False
    c = Checklist(title)
    expr = _expression(c, v_peak, ("q_0", "q_1", "T"), "the peak velocity")
    if expr is None:
        return c.done(show)
    for q0, q1, T in ((0.0, 1.0, 1.0), (2.0, 5.0, 3.0), (2.0, -1.0, 0.5)):
        got, h = _value(expr, q_0=q0, q_1=q1, T=T), q1 - q0
        label = f"q_0 = {q0:g}, q_1 = {q1:g}, T = {T:g} s"
        if _close(got, 15 * h / (8 * T)):
            c.check(True, label)
            continue
        if _close(got, 1.5 * h / T):
            hint = "that is the peak velocity of the rest-to-rest cubic; use the quintic"
        elif _close(got, h / T):
            hint = "that is the average velocity (q_1 - q_0)/T; the peak is higher"
        elif _close(abs(got), abs(15 * h / (8 * T))):
            hint = "the joint moves backwards here: give the signed velocity"
        else:
            hint = ("by symmetry the velocity of a rest-to-rest quintic peaks at tau = T/2; "
                    "evaluate q'(T/2) of your quintic with v_0 = v_1 = a_0 = a_1 = 0")
        c.check(False, "", f"{label}: your value {got:.4g} -- {hint}")
    return c.done(show)
