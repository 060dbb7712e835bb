# ctlib/section46.py - dashboards and checks of notebook 4.6 (optimal outer loop)
"""Section 4.6, LQ outer-loop design: what ``4.6-optimal-outer-loop`` shares with tests/.

The error system of computed torque is n double integrators (4.6.11),
``x = [e; e']``, with ``u = -Kp e - Kv e'`` (4.6.14).  The notebook derives the
Riccati blocks and (4.6.15), and writes the laws, the loop L(s), the Kalman
inequality and the RK4 step rule; this module keeps the error system, the
laws' parameter vector, the two dashboards (``(update, fig, controls)``, and for
the robustness one, whose arms move, ``(update, fig, controls, motion)``; driven by
tests/) and the checks of Problems 4.6-1 and 4.6-2.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from . import controllers
from .course.checks import Checklist, close, not_done, register
from .course.figures import fit_limits, round_up, style
from .course.motion import ArmView, Motion, TimeMarker
from .course.setups import example, mismatched_arm, planar_arm, sinusoid_441
from .simulate import simulate, simulate_many

__all__ = ["double_integrator", "phase_margin_formula", "gain_vector", "TRADEOFF_T", "PLOT_POINTS",
           "ROBUST_T", "ROBUST_DT", "tradeoff_dashboard", "robustness_dashboard", "check_4_6_1", "check_4_6_2a",
           "check_4_6_2b"]


def double_integrator(n=1):
    """A, B of the computed-torque error system (4.6.11) for n joints."""
    Z, I = np.zeros((n, n)), np.eye(n)
    return np.block([[Z, I], [Z, Z]]), np.vstack([Z, I])


def phase_margin_formula(kp, kv):
    """Phase margin (deg) of L(s) = (kv s + kp)/s^2 and its crossover w_c (rad/s), Theorem 4.6-1(c).

    |L(j w_c)| = 1 gives w_c^2 = (kv^2 + sqrt(kv^4 + 4 kp^2)) / 2; the phase is
    -180 deg + atan(kv w_c / kp).
    """
    wc = math.sqrt((kv**2 + math.sqrt(kv**4 + 4 * kp**2)) / 2)
    return math.degrees(math.atan2(kv * wc, kp)), wc


def gain_vector(kp, kv, n=2):
    """The parameter vector of the notebook's laws: ``p = [Kp row by row, Kv row by row]`` (4.6.14).

    ``kp``, ``kv``: scalars (the same gain on every joint), per-joint gains
    (a diagonal matrix) or n x n matrices (coupled gains); returns (2 n^2,).
    """
    def matrix(k, name):
        k = np.asarray(k, dtype=float)
        k = np.diag(np.broadcast_to(k, n)) if k.ndim < 2 else k
        if k.shape != (n, n):
            raise ValueError(f"{name} must be a scalar, {n} per-joint gains or an {n} x {n} "
                             f"matrix, got shape {k.shape}")
        return k

    return np.concatenate([matrix(kp, "kp").ravel(), matrix(kv, "kv").ravel()])


# --------------------------------------------------------------------------- dashboards
TRADEOFF_T = 3.0                 # s, length of the trade-off runs
PLOT_POINTS = 3000               # a plotted line keeps every k-th sample, k = ceil(K / PLOT_POINTS)
ROBUST_T = 4.0                   # s, length of the robustness runs (Problem 4.6-2)
ROBUST_DT = 2e-3                 # s, their RK4 step in the dashboard: the numbers of 1 ms to 0.5 %


def _log_slider(value, lo, hi, name):
    import ipywidgets as w

    return w.FloatLogSlider(value=value, base=10, min=lo, max=hi, step=0.05, description=name,
                            readout_format=".3g", style={"description_width": "initial"},
                            layout=w.Layout(width="420px"))


def tradeoff_dashboard(law, arm, step):
    """LQ weights -> gains (4.6.15) -> poles, error and torque of the two-link arm.

    ``law(t, q, qd, q_d, qd_d, qdd_d, p)``, ``p`` = :func:`gain_vector`, runs on
    ``arm`` along the Example 4.4-1 path for :data:`TRADEOFF_T` s with the RK4
    step ``dt, fine = step(kp, kv)`` (the notebook's step rule).
    ``update(Qp=1e4, Qv=200, R=1)``: the defaults give kp = 100, kv = 20.
    """
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axd = fig.subplot_mosaic([["poles", "e"], ["poles", "tau"]], width_ratios=[1.0, 1.6])
    ax_p, ax_e, ax_t = axd["poles"], axd["e"], axd["tau"]
    (poles,) = ax_p.plot([], [], "x", ms=9, mew=2, color="tab:red", label="closed-loop poles")
    ax_p.plot([-10, -10], [0, 0], "o", mfc="none", color="0.4", label="Example 4.4-1 (kp = 100, kv = 20)")
    (zeta_line,) = ax_p.plot([], [], color="0.7", lw=0.8, ls="--", label="ζ = 1/√2")
    for i in range(2):
        ax_e.plot([], [], lw=1.2, label=f"$e_{i + 1}$")
        ax_t.plot([], [], lw=1.2, label=f"$\\tau_{i + 1}$")
    style(ax_p, "Re s (1/s)", "Im s (rad/s)", legend="upper left")
    style(ax_e, None, "tracking error (rad)")
    style(ax_t, "time t (s)", "torque (N m)")
    ax_e.sharex(ax_t)
    reference = sinusoid_441()

    def update(Qp=1e4, Qv=200.0, R=1.0):
        kp, kv = controllers.lq_gains(Qp, Qv, R)
        dt, fine = step(kp, kv)
        res = simulate(arm, law, reference, TRADEOFF_T, dt=dt, params=gain_vector(kp, kv))
        p = np.roots([1.0, kv, kp])
        poles.set_data(p.real, p.imag)
        big = max(12.0, 1.15 * np.abs(p).max())
        zeta_line.set_data([-big, 0, -big], [big, 0, -big])
        ax_p.set_xlim(-big, 0.1 * big)
        ax_p.set_ylim(-big, big)
        k = max(1, math.ceil(res.t.size / PLOT_POINTS))
        for ax, data in ((ax_e, res.e), (ax_t, res.tau)):
            for i, line in enumerate(ax.get_lines()):
                line.set_data(res.t[::k], data[::k, i])
            fit_limits(ax, res.t, [data])
        head = (f"Kp = {kp:.4g}, Kv = {kv:.4g} (ζ = {kv / (2 * math.sqrt(kp)):.3f}); poles "
                f"{', '.join(f'{z:.3g}' for z in p)}; phase margin "
                f"{phase_margin_formula(kp, kv)[0]:.1f} deg; RK4 step {dt * 1e3:.3g} ms")
        ax_e.set_title("")
        if not res.ok:
            why = "step too large for these gains" if not fine else "the run failed"
            ax_e.set_title(f"⚠ {why} (see below)", color="tab:red", fontsize=9)      # the details: in the text
            return f"{head}\n{why}: {res.status}"
        return (f"{head}\nmax |e| for t >= 1 s = {res.max_error(1.0):.2e} rad; peak |tau| = "
                f"{res.peak_torque():.4g} N m")

    return update, fig, dict(Qp=_log_slider(1e4, 0, 8, "Qp"), Qv=_log_slider(200.0, -2, 6, "Qv"),
                             R=_log_slider(1.0, -3, 3, "R"))


def robustness_dashboard(laws):
    """LQ gains against hand-picked gains on the mismatched arm of Problem 4.6-2.

    ``laws``: label -> law ``(t, q, qd, q_d, qd_d, qdd_d, p)``, ``p`` =
    :func:`gain_vector`, written on the nominal model.
    ``update(law, payload, friction, kp_hand, kv_hand, Qp, Qv)``: the plant's
    payload (kg) and friction, hand-picked gains and LQ weights (R = 1); 4 s
    in steps of :data:`ROBUST_DT`.
    On the right the two runs' arms move overlaid, in the colours of their
    lines; the cross is the desired hand position.

    Returns
    -------
    update, fig, controls, motion
        For ``Dashboard(update, fig, motion=motion, **controls)``.
    """
    import ipywidgets as w

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1.0])
    ax_e = fig.add_subplot(grid[0, 0])                 # the time plots first: fig.axes[:2]
    ax_t = fig.add_subplot(grid[1, 0], sharex=ax_e)
    ax_arm = fig.add_subplot(grid[:, 1])
    labels = ("hand-picked gains", "LQ gains")
    for ax in (ax_e, ax_t):
        for label in labels:
            ax.plot([], [], lw=1.3, label=label)
    style(ax_e, None, "|e(t)| (rad)", legend="upper left")        # the runs end high on the right
    style(ax_t, "time t (s)", "|τ(t)| (N m)", legend="upper left")
    setup = example("4.6-2")
    after = setup.extra["after"]
    views = [ArmView(ax_arm, setup.arm, color=f"C{j}", label=label) for j, label in enumerate(labels)]
    reach = 1.1 * sum(setup.arm.values[a] for a in ("a1", "a2"))
    ax_arm.set(xlim=(-reach, reach), ylim=(-reach, reach), aspect="equal")
    style(ax_arm, "x (m)", "y (m)", legend=None)
    ax_arm.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8, frameon=False,
                  title="the arm (the plant)", title_fontsize=8)   # outside: not redrawn at each move
    motion = Motion(views, TimeMarker([ax_e, ax_t]))

    def update(law=next(iter(laws)), payload=1.0, friction=0.1, kp_hand=100.0, kv_hand=6.0,
               Qp=1e4, Qv=0.0):
        plant = mismatched_arm(payload, friction)
        lines = []
        gains = (("hand", (kp_hand, kv_hand)), ("LQ", controllers.lq_gains(Qp, Qv, 1.0)))
        runs = simulate_many([dict(arm=plant, controller=laws[law], reference=setup.reference, t_final=ROBUST_T,
                                   dt=ROBUST_DT, params=gain_vector(kp, kv)) for _, (kp, kv) in gains],
                             workers=2)                  # side by side: compiled runs release the GIL
        for j, ((key, (kp, kv)), res) in enumerate(zip(gains, runs)):
            for ax, data in ((ax_e, res.e), (ax_t, res.tau)):
                ax.get_lines()[j].set_data(res.t, np.linalg.norm(data, axis=1))
            views[j].follow(res.t, res.q, desired=setup.arm.fk(res.q_desired) if j == 0 else None)
            lines.append(f"{key}: kp = {kp:.4g}, kv = {kv:.4g} (ζ = {kv / (2 * math.sqrt(kp)):.2f}): "
                         f"max |e| for t >= {after:g} s = {res.max_error(after):.3g} rad, peak |tau| = "
                         f"{res.peak_torque():.3g} N m" + ("" if res.ok else f" -- {res.status}"))
        for ax in (ax_e, ax_t):                                   # norms: from 0 to a round top
            ys = np.concatenate([line.get_ydata() for line in ax.get_lines()[:2]])
            top = ys[np.isfinite(ys)].max(initial=0.0)
            ax.set(xlim=(0.0, ROBUST_T), ylim=(0.0, round_up(1.05 * top) if top > 0 else 1.0))
        lq = kv_hand**2 >= 2 * kp_hand * (1 - 1e-12)           # inside the LQ family (4.6.15)?
        rel = f"kv^2 = {kv_hand**2:.4g} {'>=' if lq else '<'} 2 kp = {2 * kp_hand:.4g}"
        lines.append(f"hand gains: {rel}, so they are LQ gains for some weights" if lq
                     else f"hand gains are not LQ gains for any weights: {rel}")
        return "\n".join(lines)

    controls = dict(
        law=list(laws), payload=(1.0, 0.0, 3.0, 0.1), friction=(0.1, 0.0, 1.0, 0.05),
        kp_hand=(100.0, 10.0, 2500.0, 10.0), kv_hand=(6.0, 0.5, 100.0, 0.5),
        Qp=_log_slider(1e4, 1, 8, "Qp (LQ)"),
        Qv=w.FloatSlider(value=0.0, min=0.0, max=2000.0, step=10.0, description="Qv (LQ)",
                         style={"description_width": "initial"}, layout=w.Layout(width="420px")))
    return update, fig, controls, motion


# --------------------------------------------------------------------------- exercises
_TEST_WEIGHTS = ((1.0, 0.0, 1.0), (1e4, 200.0, 1.0), (2.0, 3.0, 5.0), (400.0, 10.0, 0.1), (7.0, 0.5, 30.0))


@register("4.6-1")
def check_4_6_1(riccati_solution, show=True):
    """Problem 4.6-1: ``riccati_solution(qp, qv, r) -> (p1, p2, p4)``, P = [[p1, p2], [p2, p4]].

    Checked for several weights: the residual of (4.6.6) vanishes, P > 0,
    K = R^-1 B^T P equals (4.6.15) and ``control.lqr``, and the function is a
    closed form (it also takes sympy symbols), not a call of a Riccati solver.
    """
    import control

    title = "Problem 4.6-1"
    if not_done(title, riccati_solution, what="a function riccati_solution(qp, qv, r)", show=show):
        return None
    c = Checklist(title)
    A, B = double_integrator(1)
    residual_ok = pd_ok = gains_ok = True
    try:
        for qp, qv, r in _TEST_WEIGHTS:
            p1, p2, p4 = (float(x) for x in riccati_solution(qp, qv, r))
            P = np.array([[p1, p2], [p2, p4]])
            res = A.T @ P + P @ A + np.diag([qp, qv]) - P @ B @ B.T @ P / r
            residual_ok &= bool(np.abs(res).max() <= 1e-8 * max(1.0, np.abs(P).max() ** 2 / r))
            pd_ok &= bool(np.all(np.linalg.eigvalsh(P) > 0))
            K = (B.T @ P / r).ravel()
            gains_ok &= (close(K, np.ravel(control.lqr(A, B, np.diag([qp, qv]), r)[0]), 1e-7)
                         and close(K, controllers.lq_gains(qp, qv, r), 1e-7))
    except Exception as exc:
        c.check(False, "", f"your function raised {type(exc).__name__}: {exc}")
        return c.done(show)
    c.check(residual_ok, "A^T P + P A + Q - P B R^-1 B^T P = 0 for every test weight",
            "P does not solve the Riccati equation (4.6.6): write out its three scalar equations")
    c.check(pd_ok, "P is positive definite (the stabilising solution, Theorem 4.6-1a)",
            "P is not positive definite: of the solutions pick p2 > 0 and p4 > 0")
    c.check(gains_ok, "K = R^-1 B^T P gives (4.6.15) and matches control.lqr",
            "K = R^-1 B^T P = [p2, p4] / r does not give the LQ gains")
    c.check(_closed_form(riccati_solution),
            "a closed form: riccati_solution also works on sympy symbols q_p, q_v, r",
            "the exercise asks for the closed form: riccati_solution(qp, qv, r) should also work when "
            "qp, qv, r are sympy symbols (write the square roots as ** 0.5 or sp.sqrt; a numerical "
            "Riccati solver does not count)")
    return c.done(show)


def _closed_form(riccati_solution):
    """True when the function returns expressions in q_p, q_v, r that agree with its numbers."""
    import sympy as sp

    syms = sp.symbols("q_p q_v r", positive=True)
    try:
        exprs = [sp.sympify(x) for x in riccati_solution(*syms)]
        if not all(e.free_symbols and e.free_symbols <= set(syms) for e in exprs):
            return False
        for weights in _TEST_WEIGHTS:
            values = [float(e.subs(dict(zip(syms, weights)))) for e in exprs]
            if not close(values, [float(x) for x in riccati_solution(*weights)], 1e-9, 1e-12):
                return False
    except Exception:        # a numerical solver fails on symbols: not a closed form
        return False
    return True


@register("4.6-2a")
def check_4_6_2a(weights, show=True):
    """Problem 4.6-2(a): weights (Qp, Qv, R) whose LQ gains (4.6.15) are kp = 625, kv = 50."""
    title = "Problem 4.6-2(a)"
    if not_done(title, weights, what="the weights (Qp, Qv, R)", show=show):
        return None
    c = Checklist(title)
    try:
        kp, kv = (float(k) for k in controllers.lq_gains(*weights))
    except (TypeError, ValueError) as exc:
        c.check(False, "", f"give three non-negative numbers (Qp, Qv, R), R > 0: {exc}")
        return c.done(show)
    c.check(close(kp, 625.0, 1e-6), "kp = 625", f"these weights give kp = {kp:.4g}: kp depends on "
            "Qp / R only -- invert that part of (4.6.15)")
    c.check(close(kv, 50.0, 1e-6), "kv = 50",
            f"these weights give kv = {kv:.4g}: kv^2 = 2 kp + Qv / R -- solve it for Qv")
    return c.done(show)


ROBUST_TARGET = (0.05, 65.0)     # Problem 4.6-2(b): max |e| (rad) for t >= 2 s, peak |tau| (N m)


@register("4.6-2b")
def check_4_6_2b(weights, law=None, show=True):
    """Problem 4.6-2(b): LQ weights for PD-gravity on the mismatched arm (scalar or per joint).

    The gains (4.6.15) run ``law`` (the notebook's PD-gravity, ``p`` =
    :func:`gain_vector`; None: :func:`ctlib.controllers.pd_gravity`) on
    :func:`~ctlib.course.setups.mismatched_arm` along Example 4.4-1 for 4 s.
    Wanted: max |e| for t >= 2 s <= 0.05 rad with peak |tau| <= 65 N m.
    """
    title = "Problem 4.6-2(b)"
    if not_done(title, weights, what="the weights (Qp, Qv, R)", show=show):
        return None
    c = Checklist(title)
    try:
        kp, kv = controllers.lq_gains(*weights)
        if np.ndim(kp) == 2:
            raise ValueError("use scalar or per-joint (diagonal) weights")
        kp, kv = (np.broadcast_to(np.asarray(k, float), 2).copy() for k in (kp, kv))
    except (TypeError, ValueError) as exc:
        c.check(False, "", f"give scalar or per-joint weights (Qp, Qv, R): {exc}")
        return c.done(show)
    setup = example("4.6-2")
    if law is None:
        law, params = controllers.pd_gravity(planar_arm(), kp, kv), None
    else:
        params = gain_vector(kp, kv)
    res = simulate(setup.extra["plant"], law, setup.reference, ROBUST_T, params=params)
    e_max, tau_max = ROBUST_TARGET
    err = np.abs(res.e[res.t >= setup.extra["after"]]).max(axis=0) if res.ok else np.full(2, np.inf)
    peak = res.peak_torque()
    c.check(res.ok, "the run stays bounded", f"the run failed: {res.status}")
    c.check(err.max() <= e_max, f"max |e| for t >= 2 s = {err.max():.3g} rad <= {e_max} rad",
            f"max |e| for t >= 2 s = {err.max():.3g} rad (joint {int(np.argmax(err)) + 1} is the worse "
            f"one) > {e_max} rad: that joint needs more stiffness")
    equal = bool(np.allclose(kp[0], kp[1]) and np.allclose(kv[0], kv[1]))
    c.check(peak <= tau_max, f"peak |tau| = {peak:.3g} N m <= {tau_max} N m",
            f"peak |tau| = {peak:.3g} N m > {tau_max} N m: "
            + ("the same gains on both joints run into the torque limit before the error "
               "target -- give the joints different weights, and find which joint's gains "
               "set the torque peak" if equal else
               "find which joint's gains set the torque peak (at t near 0) and lower those"))
    return c.done(show)
