# ctlib/section47.py - runs, dashboards and checks of notebook 4.7 (Cartesian control)
"""Section 4.7, Cartesian control: what ``4.7-cartesian-control`` shares with tests/.

The notebook writes the laws of the section -- (4.7.10), (4.7.11), (4.7.13)
and the orientation error (4.7.19) -- as functions
``tau = law(t, q, qd, y_d, yd_d, ydd_d, p)``, and does their analysis in
view.  This module keeps :func:`run` (one :func:`ctlib.simulate` call plus
the hand's outputs), start states, the three dashboards (each returns
``update, fig, controls, motion``: the arm plays beside its plots; tests/
drive them) and the checks of Problems 4.7-1 to 4.7-3.  The set-ups are ``ctlib.course.setups.example("4.7")``
(a1 = a2 = 2 m, so the Example 4.2-1 circle lies inside the workspace) and
``example("4.7-3")``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from matplotlib.figure import Figure

from . import cartesian, kinematics, paths
from .controllers import Controller
from .course.checks import Checklist, close, not_done, register
from .course.figures import draw_planar_arm, fit_limits, style
from .course.motion import ArmView, Motion, TimeMarker
from .course.setups import circle_421, example, planar_arm, three_link_arm
from .simulate import simulate

__all__ = ["ARM_LENGTHS", "LENGTHS3", "start_state", "center_configuration", "run", "run_joint",
           "three_link_ik", "orientation_run", "circle_at_distance", "condition_along_path",
           "COND_CLIP", "T_FIT", "cartesian_dashboard", "singularity_dashboard", "orientation_dashboard",
           "check_4_7_1", "check_4_7_2", "check_4_7_3"]

#: Link lengths of the section's two-link arm (m): the circle needs a reach of 2.74 m.
ARM_LENGTHS = (2.0, 2.0)
#: Link lengths of the three-link arm (m).
LENGTHS3 = (1.0, 1.0, 0.5)
T_CIRCLE = 2 * math.pi           # s, one period of the circle


def start_state(path, offset=0.2, elbow="down"):
    """x0 = [q, 0]: the two-link arm at rest with its hand ``offset`` m below the path's start
    (a start out of reach is pulled back to 99.9 % of the reach)."""
    p = np.asarray(path(0.0)[0], float)[:2] - np.array([0.0, offset])
    r, reach = np.hypot(*p), sum(ARM_LENGTHS)
    p = p * (0.999 * reach / r) if r > 0.999 * reach else p
    return np.r_[kinematics.two_link_ik(p[0], p[1], *ARM_LENGTHS, elbow=elbow), 0.0, 0.0]


def center_configuration():
    """q* (elbow down) with the hand at the circle's centre (2, 1) m: where (4.7.11) inverts J once."""
    return np.array(kinematics.two_link_ik(2.0, 1.0, *ARM_LENGTHS))


def run(law, params, path=None, x0=None, t_final=T_CIRCLE, dt=0.005, plant=None, model=None,
        jit=True, warn=False, cond_warn=100.0, label=None):
    """Run a Cartesian law of the notebook along a task-space path: one :func:`ctlib.simulate` call.

    ``law(t, q, qd, y_d, yd_d, ydd_d, p)`` with ``p = params``; ``path``
    defaults to the Example 4.2-1 circle, ``x0`` to :func:`start_state`,
    ``model`` (the arm the law was written for) to the section's arm and
    ``plant`` to ``model``.  ``jit=False`` runs the same law as plain Python;
    ``warn`` also issues a :class:`ctlib.cartesian.SingularityWarning` when
    cond(J) > ``cond_warn``.  The result carries ``y``, ``yd``, ``cond`` and ``warnings``.
    """
    model = model or example("4.7").arm
    path = path or circle_421()
    ctl = Controller(law, params, task_space=True, model=model, name=label or law.__name__,
                     options={"finish": cartesian.cartesian_outputs(model, cond_warn, warn),
                              "on_linalg_error": " (J is singular: J^-1 does not exist)"})
    return simulate(plant or model, ctl, path, t_final, dt=dt,
                    x0=start_state(path) if x0 is None else x0, jit=jit)


def run_joint(law, params, path=None, x0=None, t_final=T_CIRCLE, dt=0.005, plant=None,
              elbow="down", label=None):
    """Approach 2: the path through the inverse kinematics (:func:`ctlib.paths.joint_space`),
    tracked by a joint-space law ``law(t, q, qd, q_d, qd_d, qdd_d, p)``; the result carries
    the hand's ``y`` and the Cartesian path as its reference, like :func:`run`."""
    model = example("4.7").arm
    path = path or circle_421()
    sim = simulate(plant or model, Controller(law, params, name=label or law.__name__),
                   paths.joint_space(path, *ARM_LENGTHS, elbow=elbow), t_final, dt=dt,
                   x0=start_state(path) if x0 is None else x0)
    y_d, yd_d, ydd_d = (np.asarray(a, float) for a in path(sim.t))
    return dataclasses.replace(sim, q_desired=y_d, qd_desired=yd_d, qdd_desired=ydd_d, y=model.fk(sim.q),
                               yd=np.einsum("kij,kj->ki", model.jacobian(sim.q), sim.qd),
                               cond=cartesian.condition_numbers(model, sim.q))


def three_link_ik(x, y, phi, elbow="down"):
    """Joint angles of the three-link arm with its hand at (x, y) m and last link at angle phi (rad)."""
    a1, a2, a3 = LENGTHS3
    t1, t2 = kinematics.two_link_ik(x - a3 * math.cos(phi), y - a3 * math.sin(phi), a1, a2, elbow=elbow)
    return np.array([t1, t2, phi - t1 - t2])


ORIENTATION_SET_POINT = (1.2, 0.6, 0.5)        # x (m), y (m), phi (rad)


def orientation_run(law, phi0_deg, orientation="sin", omega_n=5.0, t_final=4.0, dt=0.005):
    """The three-link arm holding (x, y) while it turns its last link back by ``phi0_deg``.

    ``law`` is the notebook's (x, y, phi) Cartesian CT with ``p = [kp, kv,
    1 for e_o = sin(phi_d - phi) (4.7.19) or 0 for the angle]``, kp = omega_n^2, kv = 2 omega_n.
    """
    x, y, phi = ORIENTATION_SET_POINT
    q0 = three_link_ik(x, y, phi - math.radians(phi0_deg), elbow="up")
    path = cartesian.stack_paths(paths.constant([x, y]), paths.constant(phi))
    p = [omega_n**2, 2 * omega_n, 1.0 if orientation == "sin" else 0.0]
    return run(law, p, path, np.r_[q0, 0.0, 0.0, 0.0], t_final, dt, model=three_link_arm())


def circle_at_distance(distance, radius=0.5):
    """The Example 4.2-1 circle with its centre moved to ``distance`` m from the base, same direction."""
    return circle_421(radius, tuple(distance * np.array([2.0, 1.0]) / math.hypot(2.0, 1.0)))


def condition_along_path(path, t, elbow="down"):
    """cond(J) of the two-link arm along a Cartesian path through the IK (inf where out of reach)."""
    p = np.asarray(path(t)[0], float)
    out = np.full(len(t), np.inf)
    ok = np.hypot(p[:, 0], p[:, 1]) < sum(ARM_LENGTHS) * (1 - 1e-12)
    if ok.any():
        q1, q2 = kinematics.two_link_ik(p[ok, 0], p[ok, 1], *ARM_LENGTHS, elbow=elbow)
        out[ok] = kinematics.condition_number(kinematics.two_link_jacobian(q1, q2, *ARM_LENGTHS))
    return out


# --------------------------------------------------------------------------- dashboards
#: The circle dashboard fits its torque axis to t >= T_FIT (s): the spike at the start, which
#: grows with omega_n^2, would rescale the axis at every move; the text reports it instead.
T_FIT = 0.2


def _legend_above(ax):
    """A legend of the axes' visible labelled lines, above the axes, made again only when that
    list changed.  Outside the axes it is part of the dashboard's background: no line
    crosses it and a redraw does not draw it again (a new legend costs a full drawing)."""
    handles = [ln for ln in ax.get_lines() if ln.get_visible() and not ln.get_label().startswith("_")]
    labels = [ln.get_label() for ln in handles]
    old = ax.get_legend()
    if old is not None and [t.get_text() for t in old.get_texts()] == labels:
        return
    if old is not None:
        old.remove()
    ax.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.01), borderaxespad=0.0,
              ncol=2, fontsize=8)


def _show(view, visible):
    """Show or hide an arm view (links, trace and desired point)."""
    for artist in view.artists():
        artist.set_visible(visible)


def _xy_figure(xlim, ylim, boundary=None):
    """Workspace (left: fixed limits, equal aspect) and two time panels (right, torques below).

    Returns ``fig, axd, desired, taus``: the axes by name (``"xy"``, ``"top"``,
    ``"bottom"``), the desired path's line and the two torque lines.  The time axis is
    one period of the circle, set here once: updates fit only the y axes (``fit_limits(ax, (), ...)``).
    """
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axd = fig.subplot_mosaic([["xy", "top"], ["xy", "bottom"]], width_ratios=[1.0, 1.25])
    ax = axd["xy"]
    if boundary is not None:
        w = np.linspace(0, 2 * math.pi, 300)
        ax.plot(boundary * np.cos(w), boundary * np.sin(w), color="0.6", lw=1,
                label=f"workspace edge r = {boundary:g} m")
    (desired,) = ax.plot([], [], "k--", lw=1, label="desired circle", zorder=3)
    ax.set(xlim=xlim, ylim=ylim, aspect="equal")
    style(ax, "x (m)", "y (m)", legend=None)
    taus = [axd["bottom"].plot([], [], lw=1.2, label=f"$\\tau_{i + 1}$")[0] for i in range(2)]
    style(axd["bottom"], "time t (s)", "torque (N m)", legend="outside")
    axd["top"].sharex(axd["bottom"])
    axd["bottom"].set_xlim(0, T_CIRCLE)
    axd["top"].set_yscale("log")
    return fig, axd, desired, taus


def _draw_run(axd, desired, taus, view, path, res, tau_cap=None, fit_from=0.0):
    """The desired path, the run in ``view`` (the arm, its hand's trace, the desired point) and
    the torques (clipped at +-``tau_cap``; the axis fitted to t >= ``fit_from``)."""
    pts = path(np.linspace(0, T_CIRCLE, 300))[0]
    desired.set_data(pts[:, 0], pts[:, 1])
    view.follow(res.t, res.q, desired=res.y_desired[:, :2])
    tau = res.tau if tau_cap is None else np.clip(res.tau, -tau_cap, tau_cap)
    for i, line in enumerate(taus):
        line.set_data(res.t, tau[:, i])
    fit_limits(axd["bottom"], (), [tau[res.t >= fit_from]])


LAW_CHOICES = {"Cartesian CT (4.7.10)": "ct", "approach 2: IK + joint CT": "joint",
               "approximate Cartesian CT (4.7.11)": "approximate",
               "Cartesian PD-gravity, J^T (4.7.13)": "pd_gravity",
               "Cartesian PD-gravity as printed, C_hat = I": "pd_identity"}


def cartesian_dashboard(laws):
    """The notebook's laws tracking the circle; returns ``(update, fig, controls, motion)``.

    ``laws``: the notebook's functions under ``"ct"`` (4.7.10, p = [kp, kv]),
    ``"joint"`` (joint CT for approach 2), ``"approximate"`` (4.7.11, p = [kp,
    kv, J(q*)^-1 by rows]) and ``"pd_gravity"`` (4.7.13, p = [kp, kv, 1 for
    J^T, 0 as printed: the choice ``"pd_identity"``).
    ``update(law, omega_n, radius, offset, payload)``: kp = omega_n^2,
    kv = 2 omega_n, the circle's radius (m), the hand's start offset below it
    (m) and a payload on m2 (kg) of the plant only.  One period, dt = 5 ms.
    ``motion`` (for ``Dashboard(..., motion=motion)``) plays the arm; with a
    payload the same law on the arm without it is overlaid in grey, its error
    dashed.  The torque axis is fitted to t >= :data:`T_FIT`.
    """
    model = example("4.7").arm
    fig, axd, desired, taus = _xy_figure(xlim=(-0.3, 3.7), ylim=(-1.9, 2.1))
    ax_xy, ax_e, ax_t = axd["xy"], axd["top"], axd["bottom"]
    nominal = ArmView(ax_xy, model, color="0.6", label="same law, no payload")
    arm_view = ArmView(ax_xy, model, color="tab:blue", label="arm")
    arm_view.target.set_label("desired point at t")
    (err_line,) = ax_e.plot([1e-3, 1], [1, 1], lw=1.3, color="tab:blue")
    (err_nominal,) = ax_e.plot([1e-3, 1], [1, 1], lw=1.1, ls="--", color="0.5")   # grey: no payload
    style(ax_e, None, "|p_d - p| (m)", legend=None)
    ax_t.set_ylabel(f"torque (N m),\naxis fitted to t ≥ {T_FIT:g} s")
    early_note = ax_t.text(0.05, 0.95, "", transform=ax_t.transAxes, va="top", fontsize=8,
                           bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
    motion = Motion([nominal, arm_view], TimeMarker([ax_e, ax_t]))   # the grey arm under the blue
    names = {v: k for k, v in LAW_CHOICES.items()}
    J_star_inv = np.linalg.inv(model.jacobian(center_configuration())).ravel()

    def update(law="ct", omega_n=10.0, radius=0.5, offset=0.2, payload=0.0):
        path, x0 = circle_421(radius), start_state(circle_421(radius), offset)
        p = [omega_n**2, 2.0 * omega_n, *{"approximate": J_star_inv, "pd_gravity": [1.0],
                                         "pd_identity": [0.0]}.get(law, [])]

        def on(plant):
            if law == "joint":
                return run_joint(laws["joint"], p, path, x0, plant=plant, label=names[law])
            return run(laws["pd_gravity" if law == "pd_identity" else law], p, path, x0, plant=plant,
                       label=names[law])

        res = on(model.with_params(m2=1.0 + payload) if payload else None)
        base = on(None) if payload else res            # the same law on the arm without the payload
        _draw_run(axd, desired, taus, arm_view, path, res, fit_from=T_FIT)
        nominal.follow(base.t, base.q)
        _show(nominal, bool(payload))
        err_nominal.set_visible(bool(payload))
        arm_view.links.set_label("arm with the payload" if payload else "arm")
        err_line.set_data(res.t, np.maximum(res.position_error(), 1e-12))
        err_nominal.set_data(base.t, np.maximum(base.position_error(), 1e-12))
        fit_limits(ax_e, (), [err_line.get_ydata()] + ([err_nominal.get_ydata()] if payload else []),
                   log=True)
        _legend_above(ax_xy)
        ax_e.set_title(res.label, fontsize=9, color="k")
        early = res.tau[res.t < T_FIT]
        lo, hi = ax_t.get_ylim()
        off = early.size and (early.min() < lo or early.max() > hi)
        early_note.set_text(f"t < {T_FIT:g} s: |τ| goes beyond this axis (see below)" if off else "")
        text = (f"{res.label}: max |p_d - p| for t >= 2 s = {res.max_position_error(2.0):.3g} m; "
                f"peak |tau| = {res.peak_torque():.4g} N m"
                + (f" (for t < {T_FIT:g} s |tau| up to {np.abs(early).max():.3g} N m, off the axis)" if off else ""))
        if payload:
            text += "; without the payload " + (f"{base.max_position_error(2.0):.3g} m" if base.ok
                                                else base.status.split(":")[0])
        return text + ("; " + res.message() if res.message() else "")

    return update, fig, dict(law=LAW_CHOICES, omega_n=(10.0, 2.0, 40.0, 1.0), radius=(0.5, 0.1, 0.9, 0.05),
                             offset=(0.2, 0.0, 0.5, 0.05), payload=(0.0, 0.0, 2.0, 0.1)), motion


#: Condition numbers above this are drawn at this value (out of reach or singular).
COND_CLIP = 1e6
INVERSE_CHOICES = {"exact J^-1": "exact", "damped least squares": "damped",
                   "PD-gravity with J^T (no inverse)": "transpose"}


def singularity_dashboard(laws):
    """The circle moved toward the workspace edge; returns ``(update, fig, controls, motion)``.

    ``laws``: the notebook's functions under ``"exact"`` (4.7.10, p = [kp, kv]),
    ``"damped"`` (damped least squares, p = [kp, kv, lambda]) and
    ``"transpose"`` (PD-gravity, p = [kp, kv, 1]).
    ``update(distance, inverse, damping, omega_n)``: the centre's distance from
    the base (m; 2.24 m is Example 4.2-1, at 3.5 m the circle touches the
    edge r = 4 m), which law, lambda (m) and kp = omega_n^2, kv = 2 omega_n.
    ``motion`` plays the arm; beside a damped or J^T run the exact law's arm is
    overlaid in red (a diverged run stops at its last sample).
    """
    model = example("4.7").arm
    fig, axd, desired, taus = _xy_figure(xlim=(-0.6, 4.4), ylim=(-2.0, 3.0), boundary=sum(ARM_LENGTHS))
    ax_xy, ax_c = axd["xy"], axd["top"]
    exact_view = ArmView(ax_xy, model, color="tab:red", label="exact J^-1, for comparison")
    arm_view = ArmView(ax_xy, model, color="tab:blue", label="arm")
    arm_view.target.set_label("desired point at t")
    (run_line,) = ax_c.plot([0, 1], [1, 1], lw=1.3, label="in the run")
    (path_line,) = ax_c.plot([0, 1], [1, 1], "k--", lw=1, label="along the\ncircle (IK)")
    style(ax_c, None, f"cond J (1; clipped at {COND_CLIP:.0e})", legend="outside")   # outside: drawn once
    motion = Motion([exact_view, arm_view], TimeMarker([ax_c, axd["bottom"]]))
    t_full = np.arange(0, T_CIRCLE, 0.005)
    t_path = t_full[::4]                       # cond J along the circle: 315 points, about one a pixel
    names = {v: k for k, v in INVERSE_CHOICES.items()}

    def update(distance=2.24, inverse="exact", damping=0.1, omega_n=10.0):
        path = circle_at_distance(distance)
        x0 = start_state(path, 0.0)
        p = [omega_n**2, 2.0 * omega_n, *{"exact": [], "damped": [damping], "transpose": [1.0]}[inverse]]
        label = names[inverse] + (f" (lambda = {damping:g} m)" if inverse == "damped" else "")
        res = run(laws[inverse], p, path, x0, label=label)
        exact = res if inverse == "exact" else run(laws["exact"], p[:2], path, x0, label=names["exact"])
        _draw_run(axd, desired, taus, arm_view, path, res, tau_cap=1e4)
        exact_view.follow(exact.t, exact.q)
        _show(exact_view, inverse != "exact")
        arm_view.links.set_label(names[inverse])
        _legend_above(ax_xy)
        run_line.set_data(res.t, np.minimum(res.cond, COND_CLIP))
        path_line.set_data(t_path, np.minimum(condition_along_path(path, t_path), COND_CLIP))
        fit_limits(ax_c, (), [run_line.get_ydata(), path_line.get_ydata()], log=True)
        ax_c.set_title(names[inverse] if res.ok else f"⚠ {names[inverse]}: the run stopped (see below)",
                       fontsize=9, color="k" if res.ok else "tab:red")        # the law, not the sliders
        reach = cartesian.reach_message(path, *ARM_LENGTHS, t_full)
        lines_ = [f"{res.label}: max |p_d - p| (t >= 1 s) = {res.max_position_error(1.0):.3g} m, "
                  f"peak |tau| = {res.peak_torque():.4g} N m, max cond J = {np.nanmax(res.cond):.3g}"]
        if inverse != "exact":
            lines_.append("exact J^-1 (the red arm): " + ("tracks too" if exact.ok else
                                                          f"stops at t = {exact.t[-1]:.3g} s"))
        lines_ += [f"⚠ {m}" for m in ([reach] if reach else []) + ([] if res.ok else [res.status])
                   + res.warnings]
        return "\n".join(lines_)

    return update, fig, dict(distance=(2.24, 2.24, 3.8, 0.02), inverse=INVERSE_CHOICES,
                             damping=(0.1, 0.01, 0.5, 0.01), omega_n=(10.0, 2.0, 30.0, 1.0)), motion


ORIENTATION_CHOICES = {"e_o = sin(phi_d - phi), (4.7.19)": "sin", "e_o = phi_d - phi (angle)": "angle"}


def orientation_dashboard(law):
    """Orientation error (4.7.19) in closed loop (see :func:`orientation_run`);
    returns ``(update, fig, controls, motion)``.

    ``update(phi0_deg, error, omega_n)``: the initial orientation error (deg),
    which error the law uses and kp = omega_n^2, kv = 2 omega_n.  ``motion``
    plays the three-link arm turning its last link toward the dotted one (phi_d).
    """
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax_arm, ax_phi = fig.subplots(1, 2, width_ratios=[1.0, 1.6])
    x, y, phi_d = ORIENTATION_SET_POINT
    a3 = LENGTHS3[2]
    ax_arm.plot([x - a3 * math.cos(phi_d), x], [y - a3 * math.sin(phi_d), y], ":", color="k", lw=2,
                label="desired last link ($\\phi_d$)")
    start = draw_planar_arm(ax_arm, np.zeros(3), LENGTHS3, color="0.75", label="start")
    view = ArmView(ax_arm, three_link_arm(), color="tab:orange", label="arm at t")
    view.target.set_label("desired hand point")
    ax_arm.set(xlim=(-0.4, 2.0), ylim=(-0.4, 1.4))
    style(ax_arm, "x (m)", "y (m)", legend=None)
    _legend_above(ax_arm)
    ax_phi.plot([], [], lw=1.4, label="$\\phi_d - \\phi$ (deg)")
    ax_phi.plot([], [], lw=1.2, ls="--", label="$e_o$ the law sees (x 57.3, deg)")
    ax_phi.axhline(0, color="0.5", lw=0.8)
    style(ax_phi, "time t (s)", "orientation error (deg)", legend="outside")   # outside: drawn once
    motion = Motion([view], TimeMarker([ax_phi]))

    def update(phi0_deg=150.0, error="sin", omega_n=5.0):
        res = orientation_run(law, phi0_deg, error, omega_n)
        dphi = np.degrees(res.orientation_angle_error())
        if phi0_deg >= 180.0:                    # wrapping puts +180 at -180: keep it readable
            dphi = np.where(dphi < -179.0, dphi + 360.0, dphi)
        e_o = np.degrees(np.sin(np.radians(dphi))) if error == "sin" else dphi
        for line, data in zip(ax_phi.get_lines(), (dphi, e_o)):
            line.set_data(res.t, data)
        fit_limits(ax_phi, res.t, [dphi, e_o])
        draw_planar_arm(ax_arm, res.q[0], LENGTHS3, line=start)
        view.follow(res.t, res.q, desired=res.y_desired[:, :2])
        off = np.flatnonzero(np.abs(dphi) > 5.0)
        if not off.size:
            when = "already within 5 deg"
        elif off[-1] + 1 < res.t.size:
            when = f"|phi_d - phi| < 5 deg from t = {res.t[off[-1] + 1]:.2f} s"
        else:
            when = f"still {abs(dphi[-1]):.0f} deg off after {res.t[-1]:.0f} s"
        return (f"{when}; hand position error stays below {res.max_position_error():.1e} m; "
                f"peak |tau| = {res.peak_torque():.3g} N m" + ("; " + res.message() if res.message() else ""))

    return update, fig, dict(phi0_deg=(150.0, 0.0, 180.0, 5.0), error=ORIENTATION_CHOICES,
                             omega_n=(5.0, 1.0, 20.0, 1.0)), motion

# --------------------------------------------------------------------------- exercises
def _states(n_samples, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n_samples):
        q = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.4, 2.7)])
        yield q, rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)


def _fails(c, function, *args):
    """Call the student's function; None (after a ✗ line) when it raises."""
    try:
        return tuple(np.asarray(a, float) for a in function(*args))
    except Exception as exc:                    # a student's code may fail: say how
        c.check(False, "", f"your function raised {type(exc).__name__}: {exc}")
        return None


@register("4.7-1")
def check_4_7_1(cartesian_dynamics, show=True):
    """Problem 4.7-1: ``cartesian_dynamics(M, N, J, Jdot_qdot) -> (M_y, N_y)``, the arm's
    dynamics in Cartesian space F = M_y y'' + N_y with tau = J^T F.

    Compared at random states with the Cartesian dynamics of Section 3.5, and the
    Cartesian CT built on them, J^T (M_y (y''_d + v) + N_y), with (4.7.10).
    """
    title = "Problem 4.7-1"
    if not_done(title, cartesian_dynamics, what="a function cartesian_dynamics(M, N, J, Jdot_qdot)",
                show=show):
        return None
    c, model = Checklist(title), example("4.7").arm
    ok = dict(M=True, N=True, sym=True, tau=True)
    for q, qd, ydd_d, v in _states(10, 1):
        M, N, J, jdq = model.M(q), model.N(q, qd), model.jacobian(q), model.jdot_qdot(q, qd)
        answer = _fails(c, lambda *a: cartesian_dynamics(*a)[:2], M, N, J, jdq)
        if answer is None:
            return c.done(show)
        My, Ny = answer
        Ji = np.linalg.inv(J)
        ok["M"] &= close(My, Ji.T @ M @ Ji, 1e-8, 1e-10)
        ok["sym"] &= My.shape == (2, 2) and close(My, My.T, 1e-8, 1e-10) and bool(
            np.all(np.linalg.eigvalsh(0.5 * (My + My.T)) > 0))
        ok["N"] &= close(Ny, Ji.T @ (N - M @ Ji @ jdq), 1e-8, 1e-10)
        if ok["M"] and ok["N"]:
            ok["tau"] &= close(J.T @ (My @ (ydd_d + v) + Ny), M @ Ji @ (ydd_d - jdq + v) + N, 1e-8, 1e-9)
    c.check(ok["sym"], "M_y is symmetric positive definite", "M_y should be symmetric positive definite")
    c.check(ok["M"], "M_y = J^-T M J^-1", "M_y is wrong: from tau = J^T F and q'' = J^-1 (y'' - J' q')")
    c.check(ok["N"], "N_y = J^-T (N - M J^-1 J' q')",
            "N_y is wrong: collect the terms without y'' (the J' q' term belongs to it)")
    c.check(ok["tau"], "J^T (M_y (y''_d + v) + N_y) equals the Cartesian CT law (4.7.10)",
            "the Cartesian CT built on your M_y, N_y does not equal (4.7.10)")
    return c.done(show)


@register("4.7-2")
def check_4_7_2(error_acceleration, show=True):
    """Problem 4.7-2: e''_y of approximate Cartesian CT (4.7.11) applied to M q'' + N + tau_d = tau.

    ``error_acceleration(J, Jdot_qdot, M, N, C_hat, N_hat, ydd_d, u, tau_d)`` is
    compared with the arm's own accelerations, for the exact model and for a
    model with the wrong payload.
    """
    title = "Problem 4.7-2"
    if not_done(title, error_acceleration, what="a function error_acceleration(J, Jdot_qdot, M, N, "
                "C_hat, N_hat, ydd_d, u, tau_d)", show=show):
        return None
    c, model = Checklist(title), example("4.7").arm
    plant = model.with_params(m2=2.0, fv1=0.3, fv2=0.3)
    good = {True: True, False: True}
    for q, qd, ydd_d, u in _states(10, 2):
        J, jdq, M, N = plant.jacobian(q), plant.jdot_qdot(q, qd), plant.M(q), plant.N(q, qd)
        for exact in (True, False):
            C_hat = M @ np.linalg.inv(J) if exact else model.M(q) @ np.linalg.inv(model.jacobian(q + 0.1))
            N_hat = N if exact else model.N(q, qd)
            qdd = plant.forward_dynamics(q, qd, C_hat @ (ydd_d - jdq - u) + N_hat, 0.5 * u[::-1])
            answer = _fails(c, lambda *a: (error_acceleration(*a),), J, jdq, M, N, C_hat, N_hat,
                            ydd_d, u, 0.5 * u[::-1])
            if answer is None:
                return c.done(show)
            good[exact] &= close(answer[0], ydd_d - (J @ qdd + jdq), 1e-8, 1e-9)
    c.check(good[True], "with C_hat = M J^-1, N_hat = N it reduces to e'' = u + J M^-1 tau_d (4.7.8)",
            "with the exact model your formula should reduce to (4.7.8)-(4.7.9)")
    c.check(good[False], "with an approximate model it matches the arm's accelerations",
            "with an approximate model your e'' differs from the arm's: start from "
            "q'' = M^-1 (tau - N - tau_d) and y'' = J q'' + J' q'")
    return c.done(show)


@register("4.7-3")
def check_4_7_3(answer, show=True):
    """Problem 4.7-3: Example 4.4-3 with y_d = h(q_d) in workspace coordinates (``example("4.7-3")``).

    ``answer = {"kp": ..., "kv": ..., "touch_times": [...]}``: Cartesian
    PD-gravity gains (J^T form, N/m, N s/m) keeping the hand within 1 cm of
    y_d for 1 s <= t <= 4 s from q = 0 with |tau| <= 100 N m there, and the
    times in [0, 4] s at which y_d touches the workspace edge r = a1 + a2.
    """
    title = "Problem 4.7-3"
    if not_done(title, answer, what='a dict {"kp": ..., "kv": ..., "touch_times": [...]}', show=show):
        return None
    c = Checklist(title)
    if not isinstance(answer, dict) or not {"kp", "kv", "touch_times"} <= set(answer):
        c.check(False, "", 'the answer should be a dict with keys "kp", "kv", "touch_times"')
        return c.done(show)
    touch = np.sort(np.atleast_1d(np.asarray(answer["touch_times"], float)))
    c.check(close(touch, [0.5, 1.5, 2.5, 3.5], 0.0, 0.02),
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
    setup = example("4.7-3")
    ctl = cartesian.cartesian_pd_gravity(setup.arm, setup.reference, kp, kv)
    res = cartesian.simulate_cartesian(setup.arm, ctl, setup.t_final, setup.dt)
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
