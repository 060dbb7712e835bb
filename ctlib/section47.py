# ctlib/section47.py - set-ups, runs, figures, dashboards and checks of notebook 4.7
"""Section 4.7, Cartesian control: the course layer of ``4.7-cartesian-control``.

The notebook itself writes the laws of the section -- (4.7.10), (4.7.11),
(4.7.13) and the orientation error (4.7.19) -- as plain functions
``tau = law(t, q, qd, y_d, yd_d, ydd_d, p)``.  This module holds what is
not lesson content: the arm and path of the section, :func:`run` (one
:func:`ctlib.simulate` call plus the Cartesian outputs of the run), the
figures, the dashboards (each takes the notebook's laws and returns
``update, fig, controls``), reference solutions for the assert cells and the
checks of Problems 4.7-1 to 4.7-3.

The arm is the two-link planar arm with a1 = a2 = 2 m (``ARM_LENGTHS``), the
lengths of Example 4.2-1, so that the Example 4.2-1 circle
x = 2 + cos(t)/2, y = 1 + sin(t)/2 (radius up to 2.74 m) lies inside its
workspace (r <= 4 m); masses 1 kg, g = 9.8 m/s^2.
"""
from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

from . import cartesian, kinematics, paths
from .arms import three_link_planar, two_link_planar
from .controllers import Controller
from .course.figures import draw_planar_arm
from .simulate import simulate
from .course.checks import Checklist, register

__all__ = ["ARM_LENGTHS", "CIRCLE_CENTER", "CIRCLE_RADIUS", "arm", "arm3", "circle",
           "start_state", "center_configuration", "run", "run_joint", "second_order_response",
           "circle_figure", "pd_gravity_eigenvalues", "unstable_fraction", "three_link_ik",
           "pendulum_response", "orientation_run", "circle_at_distance", "condition_along_path",
           "condition_figure", "example_4_4_3_workspace_path", "cartesian_dashboard",
           "singularity_dashboard", "orientation_dashboard", "check_4_7_1", "check_4_7_2",
           "check_4_7_3"]

#: Link lengths of Example 4.2-1 (m): the circle needs a reach of 2.74 m.
ARM_LENGTHS = (2.0, 2.0)
#: The Example 4.2-1 circle: centre (m), radius (m); period 2 pi s.
CIRCLE_CENTER = (2.0, 1.0)
CIRCLE_RADIUS = 0.5
_DIRECTION = np.array(CIRCLE_CENTER) / np.hypot(*CIRCLE_CENTER)
_LENGTHS3 = (1.0, 1.0, 0.5)

_cache = {}


def arm(**changes):
    """The two-link planar arm of this section (a1 = a2 = 2 m, m1 = m2 = 1 kg)."""
    if "arm" not in _cache:
        _cache["arm"] = two_link_planar(a1=ARM_LENGTHS[0], a2=ARM_LENGTHS[1])
    return _cache["arm"].with_params(**changes) if changes else _cache["arm"]


def arm3():
    """The three-link planar arm (a = 1, 1, 0.5 m; 1 kg point masses) with output (x, y, phi)."""
    if "arm3" not in _cache:
        _cache["arm3"] = three_link_planar()
    return _cache["arm3"]


def circle(center=CIRCLE_CENTER, radius=CIRCLE_RADIUS, period=2 * math.pi):
    """The Example 4.2-1 circle (Figure 4.2.2) as a Cartesian path."""
    return paths.circle(center, radius, period)


def start_state(path, offset=0.2, lengths=ARM_LENGTHS, elbow="down"):
    """Arm at rest with its hand ``offset`` m below the path's start point.

    A start point out of reach is pulled back to 99.9 % of the reach.
    Returns x0 = [q, 0] for the two-link arm.
    """
    p = np.asarray(path(0.0)[0], float)[:2] - np.array([0.0, offset])
    r, reach = np.hypot(*p), sum(lengths)
    if r > 0.999 * reach:
        p = p * (0.999 * reach / r)
    q = np.array(kinematics.two_link_ik(p[0], p[1], *lengths, elbow=elbow))
    return np.r_[q, 0.0, 0.0]


def center_configuration(center=CIRCLE_CENTER):
    """q* (elbow down) with the hand at the circle's centre: where (4.7.11) inverts J once."""
    return np.array(kinematics.two_link_ik(*center, *ARM_LENGTHS))


# --------------------------------------------------------------------------
# Runs
# --------------------------------------------------------------------------
def _outputs(model, cond_warn, warn):
    """What a Cartesian run adds to its result: y, y', cond(J) and a warning near singularities."""
    def finish(res, plant):
        res.y = plant.fk(res.q)
        res.yd = np.einsum("kij,kj->ki", plant.jacobian(res.q), res.qd)
        res.cond = cartesian.condition_numbers(model, res.q)
        over = np.flatnonzero(~(res.cond <= cond_warn))
        if over.size:
            i = int(over[0])
            text = (f"J nearly singular: cond(J) = {res.cond[i]:.3g} > {cond_warn:g} at "
                    f"t = {res.t[i]:.3g} s")
            res.warnings.append(text)
            if warn:
                warnings.warn(cartesian.SingularityWarning(text), stacklevel=4)
    return finish


def run(law, params, path=None, x0=None, t_final=2 * math.pi, dt=0.005, plant=None, model=None,
        jit=True, warn=False, cond_warn=100.0, label=None):
    """Run a Cartesian law of the notebook: one :func:`ctlib.simulate` call.

    Parameters
    ----------
    law : callable
        ``tau = law(t, q, qd, y_d, yd_d, ydd_d, p)``; the reference it receives
        is the task-space path (y_d, y_d', y_d'').
    params : array_like
        Its parameter vector ``p`` (gains ...).
    path : callable
        Task-space path (default: the Example 4.2-1 circle).
    x0 : array (2n,)
        Start state (default: :func:`start_state`).
    plant, model : Arm
        The real arm and the arm the law was written for (default: the section's arm).
    jit : bool
        False runs the same law and loop as plain Python.
    warn : bool
        Also issue a :class:`ctlib.cartesian.SingularityWarning` when cond(J) > ``cond_warn``.

    Returns
    -------
    SimulationResult
        With ``y`` (hand output), ``yd``, ``cond`` (cond J(q(t))) and ``warnings``.
    """
    model = model or arm()
    plant = plant or model
    path = path or circle()
    x0 = start_state(path) if x0 is None else x0
    ctl = Controller(law, params, task_space=True, model=model, name=label or law.__name__,
                     options={"finish": _outputs(model, cond_warn, warn),
                              "on_linalg_error": " (J is singular: J^-1 does not exist)"})
    return simulate(plant, ctl, path, t_final, dt=dt, x0=x0, jit=jit)


def run_joint(law, params, path=None, x0=None, t_final=2 * math.pi, dt=0.005, plant=None,
              elbow="down", label=None):
    """Approach 2: the path through the inverse kinematics, tracked by a joint-space law.

    ``law(t, q, qd, q_d, qd_d, qdd_d, p)`` receives the joint path
    :func:`ctlib.paths.joint_space` of ``path``; the result carries the hand's
    Cartesian output ``y`` and the Cartesian path as its reference, like :func:`run`.
    """
    model = arm()
    plant = plant or model
    path = path or circle()
    x0 = start_state(path) if x0 is None else x0
    q_path = paths.joint_space(path, *ARM_LENGTHS, elbow=elbow)
    sim = simulate(plant, Controller(law, params, name=label or law.__name__), q_path, t_final,
                   dt=dt, x0=x0)
    y_d, yd_d, ydd_d = (np.asarray(a, float) for a in path(sim.t))
    return dataclasses.replace(
        sim, q_desired=y_d, qd_desired=yd_d, qdd_desired=ydd_d, y=model.fk(sim.q),
        yd=np.einsum("kij,kj->ki", model.jacobian(sim.q), sim.qd),
        cond=cartesian.condition_numbers(model, sim.q))


def second_order_response(t, e0, ed0, kp, kv):
    """Solution of e'' + kv e' + kp e = 0 with e(0) = e0, e'(0) = ed0 (per coordinate).

    In closed form from the roots l1, l2 of s^2 + kv s + kp:
    ``e = ((ed0 - l2 e0) exp(l1 t) - (ed0 - l1 e0) exp(l2 t)) / (l1 - l2)``, or
    ``e = (e0 + (ed0 - l e0) t) exp(l t)`` for a double root (critical
    damping) -- an independent reference for the simulated Cartesian error
    under (4.7.10).

    Returns
    -------
    ndarray (len(t), m)
    """
    t = np.asarray(t, float)
    e0, ed0 = np.atleast_1d(e0).astype(float), np.atleast_1d(ed0).astype(float)
    kp, kv = np.broadcast_to(kp, e0.shape), np.broadcast_to(kv, e0.shape)
    out = np.empty((t.size, e0.size))
    for i in range(e0.size):
        disc = np.sqrt(complex(kv[i] ** 2 - 4 * kp[i]))
        l1, l2 = (-kv[i] + disc) / 2, (-kv[i] - disc) / 2
        if abs(l1 - l2) <= 1e-9 * max(1.0, abs(l1)):
            lam = l1.real
            out[:, i] = (e0[i] + (ed0[i] - lam * e0[i]) * t) * np.exp(lam * t)
        else:
            out[:, i] = (((ed0[i] - l2 * e0[i]) * np.exp(l1 * t)
                          - (ed0[i] - l1 * e0[i]) * np.exp(l2 * t)) / (l1 - l2)).real
    return out


def circle_figure(results, path=None, title="hand paths", separate=()):
    """x-y plane (desired circle and hand paths) and |p_d - p| on a log scale.

    ``results``: :class:`ctlib.SimulationResult` of Cartesian runs.  Runs in
    ``separate`` (e.g. one that drifts far off) get a third panel of their
    own, with its own scale, so they do not hide the others.
    """
    path = path or circle()
    fig = Figure(figsize=(13 if separate else 10, 4.2), layout="constrained")
    axes = fig.subplots(1, 3 if separate else 2)
    ax_xy, ax_e = axes[0], axes[1]
    tt = np.linspace(0, 2 * math.pi, 400)
    p = path(tt)[0]
    ax_xy.plot(p[:, 0], p[:, 1], "k--", lw=1, label="desired circle (cf. Figure 4.2.2)")
    for res in results:
        ax_xy.plot(res.y[:, 0], res.y[:, 1], lw=1.3, label=res.label)
        ax_e.semilogy(res.t, np.maximum(res.position_error(), 1e-16), lw=1.3, label=res.label)
    ax_xy.plot(*results[0].y[0, :2], "ko", ms=4)
    lo, hi = p.min(axis=0) - 0.4, p.max(axis=0) + 0.4
    ax_xy.set_xlim(lo[0], hi[0])
    ax_xy.set_ylim(lo[1], hi[1])
    ax_xy.set_aspect("equal")
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.set_title(title, fontsize=10)
    ax_xy.legend(fontsize=7, loc="lower left")
    ax_e.set_xlabel("time t (s)")
    ax_e.set_ylabel("hand error |p_d - p| (m)")
    ax_e.grid(True, alpha=0.3)
    ax_e.legend(fontsize=7, loc="lower left")
    if separate:
        ax_s = axes[2]
        ax_s.plot(p[:, 0], p[:, 1], "k--", lw=1, label="desired circle")
        for res in separate:
            ax_s.plot(res.y[:, 0], res.y[:, 1], lw=1.3, color="tab:red", label=res.label)
            ax_s.plot(*res.y[-1, :2], "o", color="tab:red", ms=4)
        ax_s.set_aspect("equal", adjustable="datalim")
        ax_s.set_xlabel("x (m)")
        ax_s.set_ylabel("y (m)")
        ax_s.set_title("own panel, own scale (dot: end of the run)", fontsize=9)
        ax_s.legend(fontsize=7, loc="best")
        ax_s.grid(True, alpha=0.3)
    return fig


# --------------------------------------------------------------------------
# Cartesian PD-gravity: as printed (C_hat = I) or with J^T
# --------------------------------------------------------------------------
def pd_gravity_eigenvalues(q, kp, kv, form="transpose", model=None):
    """Eigenvalues of Cartesian PD-gravity (4.7.13) linearised about set points q.

    At rest with exact gravity compensation the closed loop is
    ``M dq'' + kv S dq' + kp S dq = 0`` with ``S = J`` (``form="identity"``,
    the printed law) or ``S = J^T J`` (``form="transpose"``).  ``q`` may be a
    batch (..., n); the result has shape (..., 2n).
    """
    model = model or arm()
    q = np.asarray(q, float)
    M, J = model.M(q), model.jacobian(q)
    S = J if form == "identity" else np.swapaxes(J, -1, -2) @ J
    n = model.n
    MS = np.linalg.solve(M, S)
    batch = q.shape[:-1]
    A = np.zeros(batch + (2 * n, 2 * n))
    A[..., :n, n:] = np.eye(n)
    A[..., n:, :n] = -kp * MS
    A[..., n:, n:] = -kv * MS
    return np.linalg.eigvals(A)


def unstable_fraction(kp=100.0, kv=20.0, form="identity", model=None, grid=(73, 36)):
    """Share of a (theta1, theta2) grid (theta2 in (0, pi)) where the set point is unstable."""
    th1 = np.linspace(-math.pi, math.pi, grid[0])
    th2 = np.linspace(0.05, math.pi - 0.05, grid[1])
    q = np.stack(np.meshgrid(th1, th2, indexing="ij"), axis=-1).reshape(-1, 2)
    eig = pd_gravity_eigenvalues(q, kp, kv, form, model)
    return float(np.mean(eig.real.max(axis=-1) > 1e-9))


# --------------------------------------------------------------------------
# Orientation: the three-link arm
# --------------------------------------------------------------------------
def three_link_ik(x, y, phi, lengths=_LENGTHS3, elbow="down"):
    """Joint angles of the three-link planar arm with its hand at (x, y) and last link at angle phi."""
    a1, a2, a3 = lengths
    wx, wy = x - a3 * math.cos(phi), y - a3 * math.sin(phi)
    t1, t2 = kinematics.two_link_ik(wx, wy, a1, a2, elbow=elbow)
    return np.array([t1, t2, phi - t1 - t2])


def pendulum_response(t, phi0, kp, kv, orientation="sin"):
    """Orientation error under Cartesian CT: phi'' + kv phi' + kp f(phi) = 0, phi'(0) = 0.

    With e_o = sin(phi_d - phi) the error equation is a damped pendulum
    (f = sin), whose upright equilibrium is phi = pi; with the angle itself
    (f = identity) it is linear.  Solved by scipy (LSODA, tight tolerances)
    as an independent reference for the simulation.
    """
    from scipy.integrate import solve_ivp

    f = math.sin if orientation == "sin" else (lambda x: x)
    sol = solve_ivp(lambda _t, s: [s[1], -kv * s[1] - kp * f(s[0])], (t[0], t[-1]), [phi0, 0.0],
                    t_eval=t, rtol=1e-11, atol=1e-13, method="LSODA")
    return sol.y[0]


ORIENTATION_CHOICES = {"e_o = sin(phi_d - phi), (4.7.19)": "sin", "e_o = phi_d - phi (angle)": "angle"}
ORIENTATION_SET_POINT = (1.2, 0.6, 0.5)        # x (m), y (m), phi (rad)


def orientation_run(law, phi0_deg, orientation="sin", omega_n=5.0, t_final=4.0, dt=0.005):
    """Three-link arm held at (x, y) while turning its last link back by ``phi0_deg``.

    ``law(t, q, qd, y_d, yd_d, ydd_d, p)`` is the notebook's (x, y, phi)
    Cartesian CT with ``p = [kp, kv, 1 for e_o = sin(phi_d - phi) or 0 for
    the angle]``; kp = omega_n^2, kv = 2 omega_n.
    """
    x, y, phi = ORIENTATION_SET_POINT
    q0 = three_link_ik(x, y, phi - math.radians(phi0_deg), elbow="up")
    path = cartesian.stack_paths(paths.constant([x, y]), paths.constant(phi))
    p = [omega_n**2, 2 * omega_n, 1.0 if orientation == "sin" else 0.0]
    return run(law, p, path, np.r_[q0, 0.0, 0.0, 0.0], t_final, dt, model=arm3())


# --------------------------------------------------------------------------
# Singularities
# --------------------------------------------------------------------------
def circle_at_distance(distance, radius=CIRCLE_RADIUS):
    """The Example 4.2-1 circle with its centre moved to ``distance`` m from the base (same direction)."""
    return paths.circle(tuple(distance * _DIRECTION), radius)


def condition_along_path(path, t, lengths=ARM_LENGTHS, elbow="down"):
    """cond(J) along a Cartesian path through the IK (inf where out of reach)."""
    p = np.asarray(path(t)[0], float)
    r = np.hypot(p[:, 0], p[:, 1])
    out = np.full(len(t), np.inf)
    ok = r < sum(lengths) * (1 - 1e-12)
    if ok.any():
        q1, q2 = kinematics.two_link_ik(p[ok, 0], p[ok, 1], *lengths, elbow=elbow)
        out[ok] = kinematics.condition_number(kinematics.two_link_jacobian(q1, q2, *lengths))
    return out


def condition_figure(distances, t):
    """cond J along the circle for several centre distances, on a log axis with plain ticks."""
    fig = Figure(figsize=(8, 3.2), layout="constrained")
    ax = fig.subplots()
    for d in distances:
        ax.semilogy(t, condition_along_path(circle_at_distance(d), t),
                    label=f"centre at {d} m (max r = {d + 0.5:.2f} m)")
    ax.yaxis.set_major_locator(FixedLocator([1, 2, 5, 10, 20, 50, 100, 200, 500]))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("cond J along the circle (1)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return fig


# --------------------------------------------------------------------------
# Problem 4.7-3: Example 4.4-3 in workspace coordinates
# --------------------------------------------------------------------------
def example_4_4_3_workspace_path():
    """(arm, path): the Example 4.4-1/4.4-3 arm (a1 = a2 = 1 m) and y_d = h(q_d).

    q_d = (0.1 sin(pi t), 0.1 cos(pi t)) rad, mapped to the workspace through
    the forward kinematics (:func:`ctlib.cartesian.cartesian_image`).
    """
    model = two_link_planar()
    q_path = paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    return model, cartesian.cartesian_image(model, q_path)


# --------------------------------------------------------------------------
# Dashboards
# --------------------------------------------------------------------------
def _xy_figure(boundary=None):
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axd = fig.subplot_mosaic([["xy", "top"], ["xy", "bottom"]], width_ratios=[1.0, 1.25])
    ax = axd["xy"]
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if boundary is not None:
        w = np.linspace(0, 2 * math.pi, 300)
        ax.plot(boundary * np.cos(w), boundary * np.sin(w), color="0.6", lw=1,
                label=f"workspace edge r = {boundary:g} m")
    (actual,) = ax.plot([], [], color="tab:blue", lw=1.6, label="hand")
    (desired,) = ax.plot([], [], "k--", lw=1, label="desired", zorder=3)
    arm_line = draw_planar_arm(ax, np.zeros(2), ARM_LENGTHS, color="tab:orange", alpha=0.7,
                               label="arm at the end")
    ax.legend(fontsize=7, loc="lower left")
    return fig, axd, desired, actual, arm_line


LAW_CHOICES = {"Cartesian CT (4.7.10)": "ct",
               "approach 2: IK + joint CT": "joint",
               "approximate Cartesian CT (4.7.11)": "approximate",
               "Cartesian PD-gravity, J^T (4.7.13)": "pd_gravity",
               "Cartesian PD-gravity as printed, C_hat = I": "pd_identity"}


def _law_params(law, omega_n):
    """The parameter vector p of each notebook law for gains kp = omega_n^2, kv = 2 omega_n."""
    kp, kv = omega_n**2, 2.0 * omega_n
    if law == "approximate":
        return [kp, kv, *np.linalg.inv(arm().jacobian(center_configuration())).ravel()]
    if law in ("pd_gravity", "pd_identity"):
        return [kp, kv, 1.0 if law == "pd_gravity" else 0.0]
    return [kp, kv]


def cartesian_dashboard(laws):
    """The notebook's laws tracking the circle; returns ``(update, fig, controls)``.

    ``laws``: dict with the notebook's functions under ``"ct"`` (4.7.10),
    ``"joint"`` (joint-space CT for approach 2), ``"approximate"`` (4.7.11),
    ``"pd_gravity"`` (4.7.13; ``p[2]`` = 1 for J^T, 0 as printed).
    ``update(law, omega_n, radius, offset, payload)``: which law (the keys
    above, or ``"pd_identity"`` for PD-gravity as printed), the gains
    kp = omega_n^2, kv = 2 omega_n in ``p``, the circle radius (m), the
    initial hand offset below the circle (m) and the payload added to m2 in
    the plant only (kg).  One period (2 pi s), RK4 with dt = 5 ms.
    """
    fig, axd, desired, actual, arm_line = _xy_figure()
    ax_e, ax_t = axd["top"], axd["bottom"]
    (err_line,) = ax_e.semilogy([1e-3, 1], [1, 1], lw=1.3)
    ax_e.set_ylabel("|p_d - p| (m)")
    ax_e.grid(True, alpha=0.3)
    tau_lines = [ax_t.plot([], [], lw=1.2, label=f"$\\tau_{i + 1}$")[0] for i in range(2)]
    ax_t.set_ylabel("torque (N m)")
    ax_t.set_xlabel("time t (s)")
    ax_t.grid(True, alpha=0.3)
    ax_t.legend(fontsize=7, loc="upper right")
    ax_e.sharex(ax_t)
    axd["xy"].set_xlim(-0.2, 3.8)
    axd["xy"].set_ylim(-1.2, 2.4)

    def update(law="ct", omega_n=10.0, radius=0.5, offset=0.2, payload=0.0):
        path = circle(radius=radius)
        plant = arm(m2=1.0 + payload) if payload else arm()
        x0 = start_state(path, offset)
        p = _law_params(law, omega_n)
        names = {v: k for k, v in LAW_CHOICES.items()}
        if law == "joint":
            res = run_joint(laws["joint"], p, path, x0, plant=plant, label=names[law])
        else:
            fn = laws["pd_gravity" if law == "pd_identity" else law]
            res = run(fn, p, path, x0, plant=plant, label=names[law])
        tt = np.linspace(0, 2 * math.pi, 300)
        pts = path(tt)[0]
        desired.set_data(pts[:, 0], pts[:, 1])
        actual.set_data(res.y[:, 0], res.y[:, 1])
        draw_planar_arm(axd["xy"], res.q[-1], ARM_LENGTHS, line=arm_line)
        err_line.set_data(res.t, np.maximum(res.position_error(), 1e-12))
        for i, line in enumerate(tau_lines):
            line.set_data(res.t, res.tau[:, i])
        for ax in (ax_e, ax_t):
            ax.relim()
            ax.autoscale_view()
        ax_e.set_title(res.label, fontsize=9, color="k")
        text = (f"{res.label}: max |p_d - p| for t >= 2 s = {res.max_position_error(2.0):.3g} m; "
                f"peak |tau| = {res.peak_torque():.4g} N m")
        return text + ("; " + res.message() if res.message() else "")

    controls = dict(law=LAW_CHOICES, omega_n=(10.0, 2.0, 40.0, 1.0), radius=(0.5, 0.1, 0.9, 0.05),
                    offset=(0.2, 0.0, 0.5, 0.05), payload=(0.0, 0.0, 2.0, 0.1))
    return update, fig, controls


#: Condition numbers above this are drawn at this value (out of reach or singular).
COND_CLIP = 1e6

INVERSE_CHOICES = {"exact J^-1": "exact", "damped least squares": "damped",
                   "PD-gravity with J^T (no inverse)": "transpose"}


def singularity_dashboard(laws):
    """The circle moved toward the workspace edge; returns ``(update, fig, controls)``.

    ``laws``: the notebook's functions under ``"exact"`` (4.7.10, p = [kp, kv]),
    ``"damped"`` (damped least squares, p = [kp, kv, lambda]) and
    ``"transpose"`` (PD-gravity, p = [kp, kv, 1]).
    ``update(distance, inverse, damping, omega_n)``: the centre's distance from
    the base (m; the default 2.24 m is Example 4.2-1, 3.5 m makes the circle
    touch the edge r = 4 m), which law, lambda (m) and the gains.
    """
    fig, axd, desired, actual, arm_line = _xy_figure(boundary=sum(ARM_LENGTHS))
    ax_c, ax_t = axd["top"], axd["bottom"]
    (cond_line,) = ax_c.semilogy([0, 1], [1, 1], lw=1.3, label="cond J(q(t)) in the run")
    (cond_path,) = ax_c.semilogy([0, 1], [1, 1], "k--", lw=1, label="cond J along the circle (IK)")
    ax_c.set_ylabel(f"cond J (1; clipped at {COND_CLIP:.0e})", fontsize=8)
    ax_c.grid(True, alpha=0.3)
    ax_c.legend(fontsize=7, loc="upper right")
    tau_lines = [ax_t.plot([], [], lw=1.2, label=f"$\\tau_{i + 1}$")[0] for i in range(2)]
    ax_t.set_ylabel("torque (N m)")
    ax_t.set_xlabel("time t (s)")
    ax_t.grid(True, alpha=0.3)
    ax_t.legend(fontsize=7, loc="upper right")
    ax_c.sharex(ax_t)
    axd["xy"].set_xlim(-0.5, 4.5)
    axd["xy"].set_ylim(-0.5, 3.0)
    t_full = np.arange(0, 2 * math.pi, 0.005)
    names = {v: k for k, v in INVERSE_CHOICES.items()}

    def update(distance=2.24, inverse="exact", damping=0.1, omega_n=10.0):
        path = circle_at_distance(distance)
        x0 = start_state(path, 0.0)
        kp, kv = omega_n**2, 2.0 * omega_n
        p = {"exact": [kp, kv], "damped": [kp, kv, damping], "transpose": [kp, kv, 1.0]}[inverse]
        label = names[inverse] + (f" (lambda = {damping:g} m)" if inverse == "damped" else "")
        res = run(laws[inverse], p, path, x0, label=label)
        pts = path(t_full)[0]
        desired.set_data(pts[:, 0], pts[:, 1])
        actual.set_data(res.y[:, 0], res.y[:, 1])
        draw_planar_arm(axd["xy"], res.q[-1], ARM_LENGTHS, line=arm_line)
        cond_line.set_data(res.t, np.minimum(res.cond, COND_CLIP))
        cond_path.set_data(t_full, np.minimum(condition_along_path(path, t_full), COND_CLIP))
        tau = np.clip(res.tau, -1e4, 1e4)
        for i, line in enumerate(tau_lines):
            line.set_data(res.t, tau[:, i])
        for ax in (ax_c, ax_t):
            ax.relim()
            ax.autoscale_view()
        ax_t.set_xlim(0, 2 * math.pi)
        reach = cartesian.reach_message(path, *ARM_LENGTHS, t_full)
        ax_c.set_title(res.label + ("" if res.ok else " -- stopped"), fontsize=9,
                       color="k" if res.ok else "tab:red")
        lines = [f"{res.label}: max |p_d - p| (t >= 1 s) = {res.max_position_error(1.0):.3g} m, "
                 f"peak |tau| = {res.peak_torque():.4g} N m, max cond J = {np.nanmax(res.cond):.3g}"]
        lines += [f"⚠ {m}" for m in ([reach] if reach else []) + ([res.status] if not res.ok else [])
                  + res.warnings]
        return "\n".join(lines)

    controls = dict(distance=(2.24, 2.24, 3.8, 0.02), inverse=INVERSE_CHOICES,
                    damping=(0.1, 0.01, 0.5, 0.01), omega_n=(10.0, 2.0, 30.0, 1.0))
    return update, fig, controls


def orientation_dashboard(law):
    """Orientation error (4.7.19) in closed loop; returns ``(update, fig, controls)``.

    ``law``: the notebook's (x, y, phi) Cartesian CT (see :func:`orientation_run`).
    ``update(phi0_deg, error, omega_n)``: the initial orientation error (deg),
    which error the law uses, and the gains kp = omega_n^2, kv = 2 omega_n.
    The hand position is held; only the last link's angle moves.
    """
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax_arm, ax_phi = fig.subplots(1, 2, width_ratios=[1.0, 1.6])
    ax_arm.set_xlim(-0.4, 2.0)
    ax_arm.set_ylim(-0.4, 1.9)
    start = draw_planar_arm(ax_arm, np.zeros(3), _LENGTHS3, color="0.6", label="start")
    end = draw_planar_arm(ax_arm, np.zeros(3), _LENGTHS3, color="tab:orange", label="end of the run")
    ax_arm.legend(fontsize=7, loc="upper left")
    (phi_line,) = ax_phi.plot([], [], lw=1.4, label="$\\phi_d - \\phi$ (deg)")
    (eo_line,) = ax_phi.plot([], [], lw=1.2, ls="--", label="$e_o$ the law sees (x 57.3, deg)")
    ax_phi.axhline(0, color="0.5", lw=0.8)
    ax_phi.set_xlabel("time t (s)")
    ax_phi.set_ylabel("orientation error (deg)")
    ax_phi.grid(True, alpha=0.3)
    ax_phi.legend(fontsize=7, loc="upper right")

    def update(phi0_deg=150.0, error="sin", omega_n=5.0):
        res = orientation_run(law, phi0_deg, error, omega_n)
        dphi = np.degrees(res.orientation_angle_error())
        if phi0_deg >= 180.0:                    # wrapping puts +180 at -180: keep it readable
            dphi = np.where(dphi < -179.0, dphi + 360.0, dphi)
        e_o = np.sin(np.radians(dphi)) if error == "sin" else np.radians(dphi)
        phi_line.set_data(res.t, dphi)
        eo_line.set_data(res.t, np.degrees(e_o))
        draw_planar_arm(ax_arm, res.q[0], _LENGTHS3, line=start)
        draw_planar_arm(ax_arm, res.q[-1], _LENGTHS3, line=end)
        ax_phi.relim()
        ax_phi.autoscale_view()
        small = np.flatnonzero(np.abs(dphi) > 5.0)
        settle = res.t[small[-1] + 1] if small.size and small[-1] + 1 < res.t.size else None
        when = (f"|phi_d - phi| < 5 deg from t = {settle:.2f} s" if settle is not None
                else ("already within 5 deg" if not small.size
                      else f"still {abs(dphi[-1]):.0f} deg off after {res.t[-1]:.0f} s"))
        return (f"{when}; hand position error stays below {res.max_position_error():.1e} m; "
                f"peak |tau| = {res.peak_torque():.3g} N m" + ("; " + res.message() if res.message() else ""))

    controls = dict(phi0_deg=(150.0, 0.0, 180.0, 5.0), error=ORIENTATION_CHOICES,
                    omega_n=(5.0, 1.0, 20.0, 1.0))
    return update, fig, controls


# --------------------------------------------------------------------------
# Exercises
# --------------------------------------------------------------------------
def _states(n_samples, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n_samples):
        q = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.4, 2.7)])
        yield q, rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)


def _not_done(title, answer, what, show):
    """True (after printing one line) when the exercise has no answer yet."""
    if answer is None or answer is Ellipsis:
        if show:
            print(f"{title}: not done yet -- replace None with {what}")
        return True
    return False


@register("4.7-1")
def check_4_7_1(cartesian_dynamics, show=True):
    """Problem 4.7-1: Cartesian dynamics and the computed torque designed on them.

    ``cartesian_dynamics(M, N, J, Jdot_qdot) -> (M_y, N_y)`` gives the arm's
    dynamics in Cartesian space, ``F = M_y y'' + N_y`` with ``tau = J^T F``
    (Section 3.5).  The check compares with ``M_y = J^-T M J^-1``,
    ``N_y = J^-T (N - M J^-1 J' q')`` at random states, and checks that the
    Cartesian CT designed on them, ``F = M_y (y''_d + v) + N_y``, gives
    the torque of (4.7.10).
    """
    if _not_done("Problem 4.7-1", cartesian_dynamics,
                 "a function cartesian_dynamics(M, N, J, Jdot_qdot)", show):
        return False
    c = Checklist("Problem 4.7-1")
    model = arm()
    ok_M = ok_N = ok_sym = ok_tau = True
    err = ""
    try:
        for q, qd, ydd_d, v in _states(10, 1):
            M, N, J, jdq = model.M(q), model.N(q, qd), model.jacobian(q), model.jdot_qdot(q, qd)
            My, Ny = (np.asarray(a, float) for a in cartesian_dynamics(M, N, J, jdq))
            Ji = np.linalg.inv(J)
            My_ref = Ji.T @ M @ Ji
            Ny_ref = Ji.T @ (N - M @ Ji @ jdq)
            ok_M &= My.shape == (2, 2) and np.allclose(My, My_ref, rtol=1e-8, atol=1e-10)
            ok_sym &= My.shape == (2, 2) and np.allclose(My, My.T) and np.all(np.linalg.eigvalsh(
                0.5 * (My + My.T)) > 0)
            ok_N &= np.shape(Ny) == (2,) and np.allclose(Ny, Ny_ref, rtol=1e-8, atol=1e-10)
            if ok_M and ok_N:
                tau = J.T @ (My @ (ydd_d + v) + Ny)
                tau_ref = M @ Ji @ (ydd_d - jdq + v) + N
                ok_tau &= np.allclose(tau, tau_ref, rtol=1e-8, atol=1e-9)
    except Exception as exc:                    # a student's code may fail: say how
        err = f"{type(exc).__name__}: {exc}"
    if err:
        c.check(False, "", f"your function raised {err}")
        return c.done(show)
    c.check(ok_sym, "M_y is symmetric positive definite", "M_y should be symmetric positive definite")
    c.check(ok_M, "M_y = J^-T M J^-1", "M_y is wrong: from tau = J^T F and q'' = J^-1 (y'' - J' q')")
    c.check(ok_N, "N_y = J^-T (N - M J^-1 J' q')",
            "N_y is wrong: collect the terms without y'' (the J' q' term belongs to it)")
    c.check(ok_tau, "J^T (M_y (y''_d + v) + N_y) equals the Cartesian CT law (4.7.10)",
            "the Cartesian CT built on your M_y, N_y does not equal (4.7.10)")
    return c.done(show)


@register("4.7-2")
def check_4_7_2(error_acceleration, show=True):
    """Problem 4.7-2: error system of approximate Cartesian CT (4.7.11).

    ``error_acceleration(J, Jdot_qdot, M, N, C_hat, N_hat, ydd_d, u, tau_d)``
    should return e''_y for the law ``tau = C_hat (y''_d - J' q' - u) + N_hat``
    applied to ``M q'' + N + tau_d = tau``.  Compared with the accelerations
    of the arm (forward dynamics) for a model with the wrong payload.
    """
    if _not_done("Problem 4.7-2", error_acceleration, "a function error_acceleration(J, "
                 "Jdot_qdot, M, N, C_hat, N_hat, ydd_d, u, tau_d)", show):
        return False
    c = Checklist("Problem 4.7-2")
    plant, model = arm(m2=2.0, fv1=0.3, fv2=0.3), arm()
    exact_ok = approx_ok = True
    err = ""
    try:
        for q, qd, ydd_d, u in _states(10, 2):
            tau_d = 0.5 * u[::-1]
            J, jdq = plant.jacobian(q), plant.jdot_qdot(q, qd)
            M, N = plant.M(q), plant.N(q, qd)
            for exact in (True, False):
                C_hat = (M if exact else model.M(q)) @ np.linalg.inv(J if exact else
                                                                     model.jacobian(q + 0.1))
                N_hat = N if exact else model.N(q, qd)
                tau = C_hat @ (ydd_d - jdq - u) + N_hat
                qdd = plant.forward_dynamics(q, qd, tau, tau_d)
                edd_ref = ydd_d - (J @ qdd + jdq)
                edd = np.asarray(error_acceleration(J, jdq, M, N, C_hat, N_hat, ydd_d, u, tau_d),
                                 float)
                good = edd.shape == (2,) and np.allclose(edd, edd_ref, rtol=1e-8, atol=1e-9)
                if exact:
                    exact_ok &= good
                else:
                    approx_ok &= good
    except Exception as exc:
        err = f"{type(exc).__name__}: {exc}"
    if err:
        c.check(False, "", f"your function raised {err}")
        return c.done(show)
    c.check(exact_ok, "with C_hat = M J^-1, N_hat = N it reduces to e'' = u + J M^-1 tau_d (4.7.8)",
            "with the exact model your formula should reduce to (4.7.8)-(4.7.9)")
    c.check(approx_ok, "with an approximate model it matches the arm's accelerations",
            "with an approximate model your e'' differs from the arm's: start from "
            "q'' = M^-1 (tau - N - tau_d) and y'' = J q'' + J' q'")
    return c.done(show)


@register("4.7-3")
def check_4_7_3(answer, show=True):
    """Problem 4.7-3: Example 4.4-3 with the trajectory given in workspace coordinates.

    ``answer`` is a dict with ``"kp"``, ``"kv"``: Cartesian PD-gravity gains
    (J^T form, N/m and N s/m) that keep the hand within 1 cm of y_d(t) for
    1 s <= t <= 4 s from the rest state q = 0, with |tau| <= 100 N m over
    the same interval; and ``"touch_times"``: the times in [0, 4] s at which y_d
    touches the edge of the workspace (r = a1 + a2).
    """
    if _not_done("Problem 4.7-3", answer, 'a dict {"kp": ..., "kv": ..., "touch_times": [...]}',
                 show):
        return False
    c = Checklist("Problem 4.7-3")
    if not isinstance(answer, dict) or not {"kp", "kv", "touch_times"} <= set(answer):
        c.check(False, "", 'the answer should be a dict with keys "kp", "kv", "touch_times"')
        return c.done(show)
    touch = np.sort(np.atleast_1d(np.asarray(answer["touch_times"], float)))
    expected = np.array([0.5, 1.5, 2.5, 3.5])
    c.check(touch.shape == expected.shape and np.allclose(touch, expected, atol=0.02),
            "y_d touches r = a1 + a2 = 2 m at t = 0.5, 1.5, 2.5, 3.5 s (theta2d = 0)",
            f"touch times {touch.tolist()} are not right: where is theta2d = 0.1 cos(pi t) zero?")
    try:
        kp, kv = float(answer["kp"]), float(answer["kv"])
    except (TypeError, ValueError):
        c.check(False, "", "kp and kv should be numbers (the same gain for x and y)")
        return c.done(show)
    if not (kp > 0 and kv > 0):
        c.check(False, "", f"kp and kv must be positive, got {kp}, {kv}")
        return c.done(show)
    model, path = example_4_4_3_workspace_path()
    ctl = cartesian.cartesian_pd_gravity(model, path, kp, kv)
    res = cartesian.simulate_cartesian(model, ctl, 4.0, 0.001)
    if not res.ok:
        c.check(False, "", f"the run failed: {res.status}")
        return c.done(show)
    err = res.max_position_error(1.0)
    c.check(err < 0.01, f"max |p_d - p| for t >= 1 s is {err * 1000:.2f} mm < 10 mm",
            f"max |p_d - p| for t >= 1 s is {err * 1000:.1f} mm: raise the gains")
    peak = float(np.abs(res.tau[res.t >= 1.0]).max())
    c.check(peak <= 100, f"|tau| <= {peak:.0f} N m <= 100 N m for t >= 1 s",
            f"|tau| reaches {peak:.0f} N m > 100 N m for t >= 1 s: the gains are too high")
    return c.done(show)
