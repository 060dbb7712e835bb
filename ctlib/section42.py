# ctlib/section42.py - derivation helpers, dashboards and exercise checks for notebook 4.2 (path generation)
"""Helpers for the notebook ``4.2-path-generation.ipynb`` (Section 4.2).

The path generators themselves live in :mod:`ctlib.paths` and the inverse
kinematics in :mod:`ctlib.kinematics`; this module holds what only the
notebook needs:

* the misprinted inverse kinematics of Example 4.2-1, eq. (3), to show why it
  fails (:func:`printed_two_link_ik`), and the workspace test for a circle
  (:func:`circle_workspace_message`);
* the symbolic set-ups of (4.2.6) and of the LFPB conditions behind (4.2.9)
  (:func:`cubic_system`, :func:`lfpb_conditions`, :func:`printed_lfpb_d_g`);
* the dashboards: the arm tracing the circle (:func:`circle_tracing`), cubic
  versus quintic through via points (:func:`via_point_paths`), LFPB
  (:func:`lfpb_profile`, cf. Figure 4.2.4) and minimum time
  (:func:`minimum_time_profile`, cf. Figure 4.2.5);
* the largest joint-1 acceleration of the two-link arm under a torque limit
  (:func:`joint1_acceleration_limit`), the "one step further" after (4.2.11);
* the check functions of Problems 4.2-1 to 4.2-4 (``check_4_2_1`` ...).

Each dashboard factory returns ``(update, fig)`` for
:class:`ctlib.dashboards.Dashboard`; ``update(**params)`` only moves line
data on the existing figure and returns a one-line text.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from . import kinematics, paths
from .exercises import Checklist
from .plots import draw_planar_arm, new_figure

__all__ = [
    "printed_two_link_ik",
    "circle_workspace_message",
    "cubic_system",
    "printed_cubic_d",
    "quintic_via_accelerations",
    "lfpb_conditions",
    "printed_lfpb_d_g",
    "joint1_acceleration_limit",
    "circle_tracing",
    "via_point_paths",
    "lfpb_profile",
    "minimum_time_profile",
    "PROBLEM_4_2_2",
    "check_4_2_1",
    "check_4_2_2",
    "check_4_2_3",
    "check_4_2_4",
]


# ---------------------------------------------------------------------------
# Example 4.2-1: inverse kinematics as printed, and the workspace
# ---------------------------------------------------------------------------

def printed_two_link_ik(x, y, a1, a2, elbow="down"):
    """Example 4.2-1, eqs. (2)-(6) exactly as printed, with the misprint in eq. (3).

    The printed eq. (3) reads C = (r^2 - a1^2 + a2^2) / (2 a1 a2); the law of
    cosines gives a minus sign in front of a2^2 (see
    :func:`ctlib.kinematics.two_link_ik`).  Kept only to show that its angles
    do not bring the hand back onto the path.  Where the printed C leaves
    [-1, 1] the angles are NaN.

    Returns
    -------
    theta1, theta2 : ndarray (rad)
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    r2 = x * x + y * y                                    # (2)
    C = (r2 - a1**2 + a2**2) / (2 * a1 * a2)              # (3) as printed
    with np.errstate(invalid="ignore"):
        D = np.sqrt(1 - C * C)                            # (4), NaN if |C| > 1
    if elbow == "up":
        D = -D
    theta2 = np.arctan2(D, C)                             # (5)
    theta1 = np.arctan2(y, x) - np.arctan2(a2 * np.sin(theta2), a1 + a2 * np.cos(theta2))  # (6)
    return theta1, theta2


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
# Cubic (4.2.6)-(4.2.7) and quintic (Problem 4.2-4)
# ---------------------------------------------------------------------------

def cubic_system():
    """The linear system (4.2.6) in sympy: ``(A, unknowns, rhs, symbols)``.

    ``A [a, b, c, d]^T = [q_k, qd_k, q_k1, qd_k1]^T`` with T the interval
    length; ``symbols`` is the tuple ``(T, q_k, q_k1, qd_k, qd_k1)``.
    """
    import sympy as sp

    T = sp.Symbol("T", positive=True)
    qk, qk1, vk, vk1 = sp.symbols("q_k q_k+1 qdot_k qdot_k+1")
    a, b, c, d = sp.symbols("a b c d")
    A = sp.Matrix([[1, 0, 0, 0], [0, 1, 0, 0], [1, T, T**2, T**3], [0, 1, 2 * T, 3 * T**2]])
    return A, sp.Matrix([a, b, c, d]), sp.Matrix([qk, vk, qk1, vk1]), (T, qk, qk1, vk, vk1)


def printed_cubic_d(T, q0, q1, qd0, qd1):
    """d of (4.2.7) as printed, with "- T[...]" (the derivation gives "+ T[...]")."""
    return (2 * (q0 - q1) - T * (qd0 + qd1)) / T**3


def quintic_via_accelerations(times, q, qd):
    """Via accelerations for a quintic that smooths the cubic: our choice, not the book's.

    At each interior via point, the mean of the cubic's accelerations just
    before and just after it; zero at the two ends (start and stop at rest).

    Returns
    -------
    ndarray, shape like ``q``
    """
    times = np.asarray(times, dtype=float)
    q = np.asarray(q, dtype=float)
    cub = paths.cubic(times, q, qd)
    co = cub.coeffs                                   # (K - 1, 4, n): a, b, c, d
    T = np.diff(times)[:, None]
    start = 2 * co[:, 2]                               # q'' at tau = 0 of each interval
    end = 2 * co[:, 2] + 6 * co[:, 3] * T              # q'' at tau = T
    qdd = np.zeros((times.size, co.shape[2]))
    qdd[1:-1] = (end[:-1] + start[1:]) / 2
    return qdd.reshape(q.shape)


# ---------------------------------------------------------------------------
# LFPB (4.2.8)-(4.2.9)
# ---------------------------------------------------------------------------

def lfpb_conditions():
    """The eight conditions on one LFPB interval (4.2.8) for a general start time t_k.

    Unknowns a, b, c, d, e, f, g and v for a given blend time t_b: the
    boundary conditions (4.2.2) at t_k and t_{k+1} = t_k + T, and continuity
    of q and q' where the blends meet the line (t_k + t_b and t_{k+1} - t_b).

    Returns
    -------
    equations : list of sympy expressions (each = 0)
    unknowns : list of sympy symbols (a, ..., g, v)
    symbols : dict of the data symbols (t, t_k, T, t_b, q_k, q_k1, qd_k, qd_k1)
    pieces : tuple (first blend, line, last blend) as expressions in t
    """
    import sympy as sp

    t, tk = sp.symbols("t t_k", real=True)
    T, tb = sp.symbols("T t_b", positive=True)
    qk, qk1, vk, vk1 = sp.symbols("q_k q_k+1 qdot_k qdot_k+1")
    a, b, c, d, e, f, g, v = sp.symbols("a b c d e f g v")
    tk1 = tk + T
    first = a + b * (t - tk) + c * (t - tk) ** 2
    line = d + v * t
    last = e + f * (t - tk1) + g * (t - tk1) ** 2
    equations = [
        first.subs(t, tk) - qk, sp.diff(first, t).subs(t, tk) - vk,          # (4.2.2) at t_k
        last.subs(t, tk1) - qk1, sp.diff(last, t).subs(t, tk1) - vk1,        # (4.2.2) at t_k+1
        (first - line).subs(t, tk + tb), sp.diff(first - line, t).subs(t, tk + tb),
        (last - line).subs(t, tk1 - tb), sp.diff(last - line, t).subs(t, tk1 - tb),
    ]
    symbols = dict(t=t, t_k=tk, T=T, t_b=tb, q_k=qk, q_k1=qk1, qd_k=vk, qd_k1=vk1)
    return equations, [a, b, c, d, e, f, g, v], symbols, (first, line, last)


def printed_lfpb_d_g(t_k1, q_k, q_k1, qd_k1, v, t_b):
    """d and g of (4.2.9) as printed (valid only for t_k = 0 with equal end velocities)."""
    d = (q_k + q_k1 - v * t_k1) / 2
    g = (v * t_k1 + q_k - q_k1 + 2 * t_b * (qd_k1 - v)) / (2 * t_b**2)
    return d, g


# ---------------------------------------------------------------------------
# Minimum time under a torque limit (after (4.2.11))
# ---------------------------------------------------------------------------

def joint1_acceleration_limit(arm, theta2, tau_max, joint2="held"):
    """Largest joint-1 acceleration from rest of a two-joint arm with |tau_i| <= tau_max.

    At rest (q' = 0) the arm equation is tau = M(q) q'' + G(q), and M, G of
    the planar arm depend on theta2 only (theta1 is set to 0 here; with
    gravity, G also depends on theta1 -- pass an arm with g = 0 for a
    horizontal arm).  Three readings of "the acceleration of joint 1":

    ``"held"``
        joint 2 is kept rigid, q''_2 = 0: tau = M[:, 0] q''_1 + G, and both
        torques must stay within the limit;
    ``"free"``
        joint 2 is left limp, tau_2 = 0: q'' = M^-1 ([tau_1, 0] - G);
    ``"best"``
        both motors help, any q''_2: maximise q''_1 = [M^-1 (tau - G)]_1 over
        the box |tau_i| <= tau_max, which gives
        tau_max ||row_1(M^-1)||_1 - row_1(M^-1) G.

    Parameters
    ----------
    arm : ctlib.arms.Arm
        A two-joint arm, e.g. ``ctlib.arms.two_link_planar(g=0.0)``.
    theta2 : float or array_like
        Elbow angle(s) in rad: 0 is extended, pi folded.
    tau_max : float
        Torque limit of each motor (N m).
    joint2 : {"held", "free", "best"}

    Returns
    -------
    ndarray or float
        Largest q''_1 in rad/s^2.  With gravity it may be negative (the
        motors cannot hold the arm, which falls); NaN, for ``"held"``, where
        no q''_1 keeps both torques within the limit.
    """
    if joint2 not in ("held", "free", "best"):
        raise ValueError(f'joint2 must be "held", "free" or "best", got {joint2!r}')
    theta2 = np.asarray(theta2, dtype=float)
    q = np.stack([np.zeros_like(theta2), theta2], axis=-1)
    M, G = arm.M(q), arm.G(q)
    if joint2 == "held":
        col = M[..., :, 0]                                  # tau_i = M_i1 a + G_i
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(col > 0, (tau_max - G) / col, np.where(col < 0, (-tau_max - G) / col, np.inf))
            lo = np.where(col > 0, (-tau_max - G) / col, np.where(col < 0, (tau_max - G) / col, -np.inf))
        hold_ok = np.all((col != 0) | (np.abs(G) <= tau_max), axis=-1)   # a joint q''_1 does not load
        a_up, a_lo = up.min(axis=-1), lo.max(axis=-1)
        out = np.where(hold_ok & (a_up >= a_lo), a_up, np.nan)
    else:
        Minv = np.linalg.inv(M)                             # 2 x 2, well conditioned here
        row = Minv[..., 0, :]
        if joint2 == "free":
            out = row[..., 0] * (tau_max - G[..., 0]) - row[..., 1] * G[..., 1]
        else:
            out = tau_max * np.abs(row).sum(axis=-1) - np.einsum("...i,...i->...", row, G)
    return float(out) if out.ndim == 0 else out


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


def via_point_paths(times=VIA_TIMES, q=VIA_Q, n_samples=801):
    """Cubic (4.2.3)-(4.2.7) versus quintic (Problem 4.2-4) through a table of via points.

    ``update(v1, v2, v3, show_quintic)`` sets the velocities (deg/s) at the
    interior via points (the ends are at rest), redraws q, q' and q'' of the
    cubic, and of the quintic whose via accelerations are
    :func:`quintic_via_accelerations`, and reports the jumps of the cubic's
    q'' at the via points.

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
        qdd_via = quintic_via_accelerations(times, q, qd)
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

#: Problem 4.2-2 with its garbled last point read as q(2) = 10, q'(2) = 0 (our assumption).
PROBLEM_4_2_2 = dict(times=(0.0, 1.0, 2.0), q=(0.0, 5.0, 10.0), qd=(0.0, 40.0, 0.0))

_MIN_TIME_CASES = (                      # (q0, qf, v0, vf, a_max, t0, what it tests)
    (0.0, 10.0, 0.0, 0.0, 10.0, 0.0, "rest to rest, (4.2.11)"),
    (1.0, -2.0, 0.0, 0.0, 3.0, 0.5, "rest to rest, moving in the negative direction"),
    (0.0, 10.0, 2.0, -3.0, 10.0, 0.0, "nonzero end velocities"),
    (0.0, 4.0, 1.0, 3.0, 2.0, 1.0, "nonzero end velocities, start time t0 = 1"),
    (0.0, 1.0, 4.0, 0.0, 2.0, 0.0, "arriving too fast: the joint must brake first"),
    (1.0, -2.0, 1.0, 1.5, 3.0, 0.0, "negative move starting with positive velocity"),
)


def _not_done(c, answer):
    if answer is None or answer is Ellipsis:
        c.check(False, "", "not done yet: replace the placeholder (None) by your answer")
        return True
    return False


def check_4_2_1(switching_time, show=True):
    """Problem 4.2-1: the switching time of a minimum-time move with nonzero end velocities.

    Parameters
    ----------
    switching_time : callable
        ``switching_time(q0, qf, v0, vf, a_max, t0)`` -> t_s (s).  Compared
        with :func:`ctlib.paths.minimum_time` on six moves, including one
        that must brake first.
    """
    c = Checklist("Problem 4.2-1")
    if _not_done(c, switching_time):
        return c.done(show)
    if not callable(switching_time):
        c.check(False, "", "give a function switching_time(q0, qf, v0, vf, a_max, t0), "
                           f"got {type(switching_time).__name__}")
        return c.done(show)
    for q0, qf, v0, vf, a, t0, what in _MIN_TIME_CASES:
        expected = paths.minimum_time(q0, qf, a, v0=v0, vf=vf, t0=t0).t_switch
        label = f"{what} (q0={q0:g}, qf={qf:g}, v0={v0:g}, vf={vf:g}, a_M={a:g}, t0={t0:g})"
        try:
            got = switching_time(q0, qf, v0, vf, a, t0)
            if got is None:
                c.check(False, "", "your function returned None: not done yet?")
                break
            got = float(got)
        except Exception as exc:                         # report, do not raise
            c.check(False, "", f"{label}: your function raised {type(exc).__name__}: {exc}")
            continue
        ok = math.isfinite(got) and abs(got - expected) <= 1e-6 * max(1.0, abs(expected))
        hint = ""
        if not ok and t0 != 0 and abs(got - (expected - t0)) < 1e-6:
            hint = " (that is the length of the first phase; t_s is measured from t = 0, so add t0)"
        c.check(ok, f"{label}: t_s = {expected:.4f} s",
                f"{label}: expected t_s = {expected:.4f} s, got {got:.4f} s{hint}")
    return c.done(show)


def _poly_value(coeffs, tau, deriv=0):
    coeffs = np.asarray(coeffs, dtype=float)
    poly = np.polynomial.polynomial.Polynomial(coeffs)
    return float(poly.deriv(deriv)(tau)) if deriv else float(poly(tau))


def check_4_2_2(coefficients, show=True):
    """Problem 4.2-2: the two cubics of the path 0 -> 5 -> 10 (our reading of the garbled end point).

    Parameters
    ----------
    coefficients : array_like, shape (2, 4)
        Row k holds (a, b, c, d) of interval k in powers of tau = t - t_k,
        as in (4.2.3), for the data :data:`PROBLEM_4_2_2`:
        q(0) = 0, q'(0) = 0, q(1) = 5, q'(1) = 40, q(2) = 10, q'(2) = 0.
    """
    c = Checklist("Problem 4.2-2")
    if _not_done(c, coefficients):
        return c.done(show)
    try:
        co = np.asarray(coefficients, dtype=float)
    except (TypeError, ValueError):
        co = None
    if co is None or co.shape != (2, 4):
        c.check(False, "", "give a 2 x 4 array: one row (a, b, c, d) per interval, "
                           f"got {np.shape(coefficients) if co is not None else type(coefficients).__name__}")
        return c.done(show)
    times, q, qd = (np.array(PROBLEM_4_2_2[k]) for k in ("times", "q", "qd"))
    for k in range(2):
        T = times[k + 1] - times[k]
        for end, tau, idx in (("start", 0.0, k), ("end", T, k + 1)):
            got_q, got_v = _poly_value(co[k], tau), _poly_value(co[k], tau, 1)
            c.check(abs(got_q - q[idx]) < 1e-9, f"interval {k + 1}: q({times[idx]:g}) = {q[idx]:g}",
                    f"interval {k + 1} gives q({times[idx]:g}) = {got_q:.6g} at its {end}, should be {q[idx]:g}")
            c.check(abs(got_v - qd[idx]) < 1e-9, f"interval {k + 1}: q'({times[idx]:g}) = {qd[idx]:g}",
                    f"interval {k + 1} gives q'({times[idx]:g}) = {got_v:.6g} at its {end}, should be {qd[idx]:g}")
        d_printed = printed_cubic_d(T, q[k], q[k + 1], qd[k], qd[k + 1])
        if abs(co[k, 3] - d_printed) < 1e-9 and abs(qd[k] + qd[k + 1]) > 0:
            c.check(False, "", f"interval {k + 1}: your d = {co[k, 3]:g} is the printed (4.2.7), whose sign "
                               "in front of T is wrong; solve (4.2.6) again")
    # Interval 2 written in absolute time t instead of tau = t - 1?
    at_local = [_poly_value(co[1], 0.0), _poly_value(co[1], 1.0)]
    at_absolute = [_poly_value(co[1], 1.0), _poly_value(co[1], 2.0),
                   _poly_value(co[1], 1.0, 1), _poly_value(co[1], 2.0, 1)]
    if (not np.allclose(at_local, q[1:], atol=1e-9)
            and np.allclose(at_absolute, [q[1], q[2], qd[1], qd[2]], atol=1e-9)):
        c.check(False, "", "interval 2 is written in powers of t; (4.2.3) uses tau = t - t_k = t - 1")
    return c.done(show)


def check_4_2_3(velocities, t_blend=0.2, show=True):
    """Problem 4.2-3: LFPB through the via points of Problem 4.2-2, cruise velocities.

    Parameters
    ----------
    velocities : array_like, shape (2,)
        Linear-segment velocity v of each interval for the blend time
        ``t_blend`` (the same on both intervals).
    t_blend : float
        The blend time used (s), 0 < t_b <= 0.5 for these 1 s intervals.
    """
    c = Checklist("Problem 4.2-3")
    if _not_done(c, velocities):
        return c.done(show)
    v = np.ravel(np.asarray(velocities, dtype=float))
    if v.shape != (2,):
        c.check(False, "", f"give two velocities (one per interval), got shape {v.shape}")
        return c.done(show)
    times, q, qd = (np.array(PROBLEM_4_2_2[k]) for k in ("times", "q", "qd"))
    if not 0 < t_blend <= 0.5:
        c.check(False, "", f"t_b = {t_blend:g} s is infeasible: it must lie in (0, T/2] = (0, 0.5] s")
        return c.done(show)
    for k in range(2):
        co = paths.lfpb_coefficients(times[k], times[k + 1], q[k], q[k + 1], qd[k], qd[k + 1], t_blend=t_blend)
        T = times[k + 1] - times[k]
        rest = (q[k + 1] - q[k]) / (T - t_blend)
        ok = abs(v[k] - co.v) < 1e-9 * max(1.0, abs(co.v))
        hint = ""
        if not ok and abs(v[k] - rest) < 1e-9 * max(1.0, abs(rest)):
            hint = (" -- that is the rest-to-rest value (q_k+1 - q_k)/(T - t_b); with via velocities the "
                    "blends add t_b (qdot_k + qdot_k+1)/2 to the distance, see the consistency condition")
        c.check(ok, f"interval {k + 1}: v = {co.v:.6g} for t_b = {t_blend:g} s",
                f"interval {k + 1}: expected v = {co.v:.6g}, got {v[k]:.6g}{hint}")
    return c.done(show)


def check_4_2_4(quintic_coefficients, show=True):
    """Problem 4.2-4: the quintic matching q, q', q'' at both ends of an interval.

    Parameters
    ----------
    quintic_coefficients : callable
        ``f(T, q0, q1, v0, v1, a0, a1)`` -> (c0, ..., c5) of
        q(tau) = c0 + c1 tau + ... + c5 tau^5 on [0, T].  Tested on random
        numbers; each of the six conditions is reported.
    """
    c = Checklist("Problem 4.2-4")
    if _not_done(c, quintic_coefficients):
        return c.done(show)
    if not callable(quintic_coefficients):
        c.check(False, "", "give a function f(T, q0, q1, v0, v1, a0, a1) returning six coefficients")
        return c.done(show)
    rng = np.random.default_rng(42)
    cases = [(1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)] + [
        (float(rng.uniform(0.5, 3.0)), *map(float, rng.uniform(-2, 2, 6))) for _ in range(5)]
    names = ("q(0) = q0", "q'(0) = v0", "q''(0) = a0", "q(T) = q1", "q'(T) = v1", "q''(T) = a1")
    failures = {name: None for name in names}
    for T, q0, q1, v0, v1, a0, a1 in cases:
        try:
            co = np.asarray(quintic_coefficients(T, q0, q1, v0, v1, a0, a1), dtype=float).ravel()
        except Exception as exc:
            c.check(False, "", f"your function raised {type(exc).__name__}: {exc}")
            return c.done(show)
        if co.size != 6:
            c.check(False, "", f"a quintic has six coefficients c0..c5, your function returned {co.size}")
            return c.done(show)
        got = [_poly_value(co, 0.0), _poly_value(co, 0.0, 1), _poly_value(co, 0.0, 2),
               _poly_value(co, T), _poly_value(co, T, 1), _poly_value(co, T, 2)]
        want = [q0, v0, a0, q1, v1, a1]
        for name, g, w in zip(names, got, want):
            if abs(g - w) > 1e-8 * max(1.0, abs(w)) and failures[name] is None:
                failures[name] = f"with T={T:.3g}, q0={q0:.3g}, q1={q1:.3g}, v0={v0:.3g}, v1={v1:.3g}, " \
                                 f"a0={a0:.3g}, a1={a1:.3g}: got {g:.6g}, want {w:.6g}"
    for name in names:
        c.check(failures[name] is None, name, f"{name} fails {failures[name]}")
    return c.done(show)
