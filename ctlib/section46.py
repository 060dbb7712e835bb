# ctlib/section46.py - set-ups, figures, dashboards and checks of notebook 4.6 (optimal outer loop)
"""Section 4.6, optimal (LQ) outer-loop design: the machinery ``4.6-optimal-outer-loop`` uses.

The error system of computed torque is n decoupled double integrators
(4.6.11): ``x = [e; e']``, ``A = [[0, I], [0, 0]]``, ``B = [[0], [I]]``, and
``u = -K x = -Kp e - Kv e'`` (4.6.14).  The derivations (the Riccati blocks,
the closed form (4.6.15)) and the control laws live in the notebook; this
module holds

* the double integrator and its controllability / observability matrices
  (4.6.7)-(4.6.8): :func:`double_integrator`, :func:`rank_tests`;
* the gains from python-control's ``lqr``: :func:`lqr_gains`;
* the loop L(s) = K (sI - A)^-1 B and its margins (Theorem 4.6-1c):
  :func:`loop_transfer`, :func:`margins`, :func:`phase_margin_formula`,
  :func:`return_difference_min`, :func:`margin_figure`;
* set-ups: :func:`example_reference`, :func:`mismatched_plant`, the laws'
  parameter vector :func:`gain_vector` and the step :func:`rk4_step`;
* dashboards :func:`tradeoff_dashboard`, :func:`robustness_dashboard`
  (each returns ``update, fig, controls``) and the checks
  :func:`check_4_6_1`, :func:`check_4_6_2a`, :func:`check_4_6_2b`.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from . import controllers, paths
from .arms import two_link_planar
from .simulate import simulate
from .course.checks import Checklist, register

__all__ = ["double_integrator", "sqrt_psd", "rank_tests", "lqr_gains", "loop_transfer", "margins",
           "phase_margin_formula", "return_difference_min",
           "margin_figure", "damping_ratio", "example_reference", "mismatched_plant",
           "gain_vector", "rk4_step", "plot_stride", "lq_family", "tradeoff_dashboard",
           "robustness_dashboard", "check_4_6_1", "check_4_6_2a", "check_4_6_2b"]

_cache = {}


def _arm():
    """The arm of Examples 4.4-1 and 4.4-3 (a1 = a2 = 1 m, m1 = m2 = 1 kg)."""
    if "arm" not in _cache:
        _cache["arm"] = two_link_planar()
    return _cache["arm"]


# --------------------------------------------------------------------------
# LQ review (4.6.1)-(4.6.8)
# --------------------------------------------------------------------------
def double_integrator(n=1):
    """A, B of the computed-torque error system (4.6.11) for n joints."""
    Z, I = np.zeros((n, n)), np.eye(n)
    return np.block([[Z, I], [Z, Z]]), np.vstack([Z, I])


def sqrt_psd(Q):
    """Symmetric square root of a symmetric positive semidefinite matrix (sqrt(Q) of the theorem)."""
    Q = np.atleast_2d(np.asarray(Q, float))
    w, V = np.linalg.eigh(0.5 * (Q + Q.T))
    if w.min() < -1e-12 * max(1.0, abs(w).max()):
        raise ValueError(f"Q must be positive semidefinite; it has eigenvalue {w.min():.3g}")
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


def rank_tests(Qp, Qv, n=None):
    """Controllability of (A, B) and observability of (A, sqrt(Q)) (4.6.7)-(4.6.8).

    Scalar weights mean the same weight on every joint (n = 1 by default).
    Uses ``control.ctrb`` and ``control.obsv``.  Returns a dict with the
    matrices U, V, their ranks and the state dimension.
    """
    import control

    Qp, Qv = np.atleast_2d(np.asarray(Qp, float)), np.atleast_2d(np.asarray(Qv, float))
    n = max(Qp.shape[0], Qv.shape[0]) if n is None else n
    Qp = Qp[0, 0] * np.eye(n) if Qp.size == 1 else Qp
    Qv = Qv[0, 0] * np.eye(n) if Qv.size == 1 else Qv
    A, B = double_integrator(n)
    Q = np.block([[Qp, np.zeros((n, n))], [np.zeros((n, n)), Qv]])
    U = control.ctrb(A, B)
    V = control.obsv(A, sqrt_psd(Q))
    return {"U": U, "V": V, "rank_U": int(np.linalg.matrix_rank(U)),
            "rank_V": int(np.linalg.matrix_rank(V)), "states": 2 * n}


# --------------------------------------------------------------------------
# Gains from python-control
# --------------------------------------------------------------------------
def lqr_gains(Qp, Qv, R):
    """(Kp, Kv) from ``control.lqr`` on the double integrator, as n x n matrices."""
    import control

    Qp, Qv, R = (np.atleast_2d(np.asarray(x, float)) for x in (Qp, Qv, R))
    n = Qp.shape[0]
    A, B = double_integrator(n)
    Q = np.block([[Qp, np.zeros((n, n))], [np.zeros((n, n)), Qv]])
    K, _, _ = control.lqr(A, B, Q, R)
    K = np.asarray(K)
    return K[:, :n], K[:, n:]


# --------------------------------------------------------------------------
# Theorem 4.6-1(c): the loop and its margins
# --------------------------------------------------------------------------
def loop_transfer(kp, kv):
    """L(s) = K (sI - A)^-1 B = (kv s + kp) / s^2 for one joint (python-control TF).

    The loop is broken at the input u of the double integrator, with
    u = -K x fed back (4.6.2).
    """
    import control

    A, B = double_integrator(1)
    L = control.ss(A, B, np.array([[kp, kv]]), 0.0)
    return control.tf(L)


def margins(kp, kv):
    """(gain margin, phase margin in deg, crossover frequency in rad/s) from ``control.margin``."""
    import control

    gm, pm, _, wcp = control.margin(loop_transfer(kp, kv))
    return float(gm), float(pm), float(wcp)


def phase_margin_formula(kp, kv):
    """Phase margin of (kv s + kp)/s^2 in closed form (deg) and its crossover (rad/s).

    |L(j w_c)| = 1 gives w_c^2 = (kv^2 + sqrt(kv^4 + 4 kp^2)) / 2 and the phase
    is -180 deg + atan(kv w_c / kp).
    """
    wc = math.sqrt((kv**2 + math.sqrt(kv**4 + 4 * kp**2)) / 2)
    return math.degrees(math.atan2(kv * wc, kp)), wc


def return_difference_min(Kp, Kv, w=None):
    """min over w of sigma_min(I + L(jw)) -- at least 1 for LQ gains with R = rho I (Kalman)."""
    Kp, Kv = np.atleast_2d(Kp), np.atleast_2d(Kv)
    w = np.logspace(-2, 4, 2000) if w is None else np.asarray(w, float)
    s = 1j * w[:, None, None]
    L = (Kp + s * Kv) / s**2                # K (sI - A)^-1 B = (Kp + s Kv) / s^2
    I = np.eye(Kp.shape[0])
    return float(np.linalg.svd(I + L, compute_uv=False)[:, -1].min())


def margin_figure(gains):
    """Bode magnitude/phase and Nyquist plot of L(s) for a list of (label, kp, kv)."""
    import control

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    axd = fig.subplot_mosaic([["mag", "nyq"], ["ph", "nyq"]], width_ratios=[1.0, 1.1])
    w = np.logspace(-1, 3, 600)
    for label, kp, kv in gains:
        mag, ph, _ = control.frequency_response(loop_transfer(kp, kv), w)
        mag, ph = np.squeeze(mag), np.degrees(np.squeeze(ph))
        pm, wc = phase_margin_formula(kp, kv)
        (line,) = axd["mag"].loglog(w, mag, label=label)
        axd["ph"].semilogx(w, ph, color=line.get_color())
        axd["ph"].plot([wc], [-180 + pm], "o", color=line.get_color(), ms=4)
        Lj = mag * np.exp(1j * np.radians(ph))
        axd["nyq"].plot(Lj.real, Lj.imag, color=line.get_color(),
                        label=f"PM = {pm:.1f}°")
        axd["nyq"].plot(Lj.real, -Lj.imag, color=line.get_color(), lw=0.6, ls=":")
    axd["mag"].axhline(1, color="0.5", lw=0.8)
    axd["mag"].set_ylabel("|L(jω)| (1)")
    axd["mag"].grid(True, which="both", alpha=0.3)
    axd["mag"].legend(fontsize=7, loc="lower left")
    axd["ph"].axhline(-180, color="0.5", lw=0.8)
    axd["ph"].set_ylabel("phase of L (deg)")
    axd["ph"].set_xlabel("frequency ω (rad/s)")
    axd["ph"].grid(True, which="both", alpha=0.3)
    ax = axd["nyq"]
    u = np.linspace(0, 2 * math.pi, 200)
    ax.plot(-1 + np.cos(u), np.sin(u), color="0.6", lw=0.8, ls="--",
            label="|1 + L| = 1 (L must stay outside)")
    ax.plot([-1], [0], "kx")
    ax.set_xlim(-3, 1)
    ax.set_ylim(-2, 2)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L(jω) (1)")
    ax.set_ylabel("Im L(jω) (1)")
    ax.set_title("Nyquist plot of L(s) = (kv s + kp)/s²", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return fig


def damping_ratio(kp, kv):
    """zeta of s^2 + kv s + kp."""
    return kv / (2 * math.sqrt(kp))


# --------------------------------------------------------------------------
# Set-ups of the two-link runs
# --------------------------------------------------------------------------
def example_reference():
    """q_d of Example 4.4-1: theta1 = 0.1 sin(pi t), theta2 = 0.1 cos(pi t) (rad)."""
    return paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])


def mismatched_plant(payload=1.0, friction=0.1):
    """The real arm of Problem 4.6-2: m2 = 1 + payload kg, viscous and Coulomb friction on both joints."""
    f = float(friction)
    return _arm().with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)


def gain_vector(kp, kv, n=2):
    """The parameter vector of the notebook's laws: p = [Kp row by row, Kv row by row].

    The laws compute the outer loop u = -Kp e - Kv e' (4.6.14) with gain
    matrices, so one compiled law takes scalar, per-joint and coupled gains.

    Parameters
    ----------
    kp, kv : float, array (n,) or array (n, n)
        A scalar (the same gain on every joint), per-joint gains (a diagonal
        matrix) or full matrices (coupled gains, e.g. from
        :func:`ctlib.controllers.lq_gains_riccati`).
    n : int
        Number of joints.

    Returns
    -------
    ndarray (2 n^2,)
    """
    def matrix(k, name):
        k = np.asarray(k, dtype=float)
        if k.ndim < 2:
            k = np.diag(np.broadcast_to(k, n))
        if k.shape != (n, n):
            raise ValueError(f"{name} must be a scalar, {n} per-joint gains or an {n} x {n} "
                             f"matrix, got shape {k.shape}")
        return k

    return np.concatenate([matrix(kp, "kp").ravel(), matrix(kv, "kv").ravel()])


TRADEOFF_T = 3.0                 # s, length of the trade-off runs
MAX_STEPS = 60000                # finest trade-off grid: dt = 50 us (about 0.3 s per run)


def rk4_step(kp, kv, t_final=TRADEOFF_T, dt_max=1e-3, max_steps=None):
    """A Runge-Kutta step for the error poles of s^2 + kv s + kp: |p| dt <= 1, dt <= dt_max.

    The poles are those of the closed-loop error system (4.6.11) with
    u = -kp e - kv e' (4.6.14).

    RK4 on e' = p e is stable only for |p| dt < 2.78 (real p), so a fixed step
    of 1 ms cannot follow poles faster than about 2800 1/s.  The step is the
    largest dt = t_final / N (N whole) with |p_fastest| dt <= 1, but not below
    ``t_final / max_steps`` (default :data:`MAX_STEPS`).  Returns
    ``(dt, fine_enough)``; ``fine_enough`` is False when the cap stopped the
    step from reaching |p| dt <= 2.5.
    """
    fastest = float(np.abs(np.roots([1.0, kv, kp])).max())
    n_steps = max(int(math.ceil(t_final / dt_max - 1e-9)), int(math.ceil(t_final * fastest)))
    n_steps = min(n_steps, MAX_STEPS if max_steps is None else int(max_steps))
    dt = t_final / n_steps
    return dt, fastest * dt <= 2.5


# --------------------------------------------------------------------------
# Dashboards
# --------------------------------------------------------------------------
def _log_slider(value, lo, hi, name):
    import ipywidgets as w

    return w.FloatLogSlider(value=value, base=10, min=lo, max=hi, step=0.05, description=name,
                            readout_format=".3g", continuous_update=True,
                            style={"description_width": "initial"}, layout=w.Layout(width="420px"))


PLOT_POINTS = 3000               # points per plotted line (the runs are thinned to this)


def plot_stride(n_samples):
    """Every how many samples a line is drawn (at most about PLOT_POINTS points)."""
    return max(1, int(math.ceil(n_samples / PLOT_POINTS)))


def tradeoff_dashboard(law, arm):
    """LQ weights -> gains -> poles, error and torque of the two-link arm; ``(update, fig, controls)``.

    ``law(t, q, qd, q_d, qd_d, qdd_d, p)`` is the notebook's computed-torque
    law with ``p`` = :func:`gain_vector` ``(kp, kv)``, run on ``arm`` (the
    exact model) along the Example 4.4-1 trajectory for 3 s with the step of
    :func:`rk4_step`.  ``update(Qp=1e4, Qv=200, R=1)``: scalar weights for
    both joints; the defaults give the Example 4.4-1 gains kp = 100, kv = 20.
    """
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axd = fig.subplot_mosaic([["poles", "e"], ["poles", "tau"]], width_ratios=[1.0, 1.6])
    ax_p = axd["poles"]
    (poles,) = ax_p.plot([], [], "x", ms=9, mew=2, color="tab:red", label="closed-loop poles")
    (ref_poles,) = ax_p.plot([-10, -10], [0, 0], "o", mfc="none", color="0.4",
                             label="Example 4.4-1 (kp = 100, kv = 20)")
    (zeta_line,) = ax_p.plot([], [], color="0.7", lw=0.8, ls="--", label="ζ = 1/√2")
    ax_p.axhline(0, color="0.5", lw=0.6)
    ax_p.axvline(0, color="0.5", lw=0.6)
    ax_p.set_xlabel("Re s (1/s)")
    ax_p.set_ylabel("Im s (rad/s)")
    ax_p.grid(True, alpha=0.3)
    ax_p.legend(fontsize=7, loc="upper left")
    e_lines = [axd["e"].plot([], [], lw=1.2, label=f"$e_{i + 1}$")[0] for i in range(2)]
    axd["e"].set_ylabel("tracking error (rad)")
    axd["e"].grid(True, alpha=0.3)
    axd["e"].legend(fontsize=7, loc="upper right")
    tau_lines = [axd["tau"].plot([], [], lw=1.2, label=f"$\\tau_{i + 1}$")[0] for i in range(2)]
    axd["tau"].set_ylabel("torque (N m)")
    axd["tau"].set_xlabel("time t (s)")
    axd["tau"].grid(True, alpha=0.3)
    axd["tau"].legend(fontsize=7, loc="upper right")
    axd["e"].sharex(axd["tau"])
    reference = example_reference()

    def update(Qp=1e4, Qv=200.0, R=1.0):
        kp, kv = controllers.lq_gains(Qp, Qv, R)
        dt, fine = rk4_step(kp, kv)
        res = simulate(arm, law, reference, TRADEOFF_T, dt=dt, params=gain_vector(kp, kv))
        p = np.roots([1.0, kv, kp])
        poles.set_data(p.real, p.imag)
        big = max(12.0, 1.15 * np.abs(p).max())
        zeta_line.set_data(np.r_[-big, 0, -big], np.r_[big, 0, -big])
        ax_p.set_xlim(-big, 0.1 * big)
        ax_p.set_ylim(-big, big)
        k = plot_stride(res.t.size)
        for i in range(2):
            e_lines[i].set_data(res.t[::k], res.e[::k, i])
            tau_lines[i].set_data(res.t[::k], res.tau[::k, i])
        for key in ("e", "tau"):
            axd[key].relim()
            axd[key].autoscale_view()
        pm, _ = phase_margin_formula(kp, kv)
        head = (f"Kp = {kp:.4g}, Kv = {kv:.4g} (ζ = {damping_ratio(kp, kv):.3f}); poles "
                f"{', '.join(f'{z:.3g}' for z in p)}; phase margin {pm:.1f} deg; "
                f"RK4 step {dt * 1e3:.3g} ms")
        if not res.ok:
            why = ("step too large for these gains" if not fine else "the run failed")
            axd["e"].set_title(f"{why}: {res.status}"[:90], color="tab:red", fontsize=9)
            return f"{head}\n{why}: {res.status}"
        axd["e"].set_title("")
        return (f"{head}\nmax |e| for t >= 1 s = {res.max_error(1.0):.2e} rad; peak |tau| = "
                f"{res.peak_torque():.4g} N m")

    controls = dict(Qp=_log_slider(1e4, 0, 8, "Qp"), Qv=_log_slider(200.0, -2, 6, "Qv"),
                    R=_log_slider(1.0, -3, 3, "R"))
    return update, fig, controls


ROBUST_T = 4.0                   # s, length of the robustness runs
ROBUST_AFTER = 2.0               # s, errors are measured from here on


def lq_family(kp, kv):
    """Whether PD gains (kp, kv) are LQ gains (4.6.15) for some weights: kv^2 >= 2 kp."""
    return bool(kv**2 >= 2 * kp * (1 - 1e-12))


def robustness_dashboard(laws):
    """LQ gains vs hand-picked gains on the mismatched arm; ``(update, fig, controls)``.

    ``laws``: dict label -> law ``(t, q, qd, q_d, qd_d, qdd_d, p)`` with
    ``p`` = :func:`gain_vector` ``(kp, kv)`` (the notebook's PD-gravity and
    computed-torque laws, built on the nominal model m2 = 1 kg, no friction).
    ``update(law, payload, friction, kp_hand, kv_hand, Qp, Qv)``: the law's
    label, the plant's payload (kg) and friction (viscous N m s/rad and
    Coulomb N m), hand-picked gains, and LQ weights (R = 1: only the ratios
    matter).  4 s at dt = 1 ms.
    """
    import ipywidgets as wdg

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_e, ax_t = fig.subplots(2, 1, sharex=True)
    (e_hand,) = ax_e.plot([], [], lw=1.3, label="hand-picked gains")
    (e_lq,) = ax_e.plot([], [], lw=1.3, label="LQ gains")
    (t_hand,) = ax_t.plot([], [], lw=1.2, label="hand-picked gains")
    (t_lq,) = ax_t.plot([], [], lw=1.2, label="LQ gains")
    ax_e.set_ylabel("|e(t)| (rad)")
    ax_t.set_ylabel("|τ(t)| (N m)")
    ax_t.set_xlabel("time t (s)")
    for ax in (ax_e, ax_t):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    reference = example_reference()
    first = next(iter(laws))

    def update(law=first, payload=1.0, friction=0.1, kp_hand=100.0, kv_hand=6.0,
               Qp=1e4, Qv=0.0):
        kp_lq, kv_lq = controllers.lq_gains(Qp, Qv, 1.0)
        plant = mismatched_plant(payload, friction)
        lines = []
        for (el, tl), (key, kp, kv) in zip(((e_hand, t_hand), (e_lq, t_lq)),
                                          (("hand", kp_hand, kv_hand), ("LQ", kp_lq, kv_lq))):
            res = simulate(plant, laws[law], reference, ROBUST_T, params=gain_vector(kp, kv))
            el.set_data(res.t, np.linalg.norm(res.e, axis=1))
            tl.set_data(res.t, np.linalg.norm(res.tau, axis=1))
            lines.append(f"{key}: kp = {kp:.4g}, kv = {kv:.4g} (ζ = {damping_ratio(kp, kv):.2f}): "
                         f"max |e| for t >= {ROBUST_AFTER:g} s = {res.max_error(ROBUST_AFTER):.3g} "
                         f"rad, peak |tau| = {res.peak_torque():.3g} N m"
                         + ("" if res.ok else f" -- {res.status}"))
        for ax in (ax_e, ax_t):
            ax.relim()
            ax.autoscale_view()
        verdict = (f"hand gains: kv^2 = {kv_hand**2:.4g} >= 2 kp = {2 * kp_hand:.4g}, so they are "
                   "LQ gains for some weights" if lq_family(kp_hand, kv_hand) else
                   f"hand gains are not LQ gains for any weights: kv^2 = {kv_hand**2:.4g} "
                   f"< 2 kp = {2 * kp_hand:.4g}")
        return "\n".join(lines + [verdict])

    controls = dict(law=list(laws), payload=(1.0, 0.0, 3.0, 0.1), friction=(0.1, 0.0, 1.0, 0.05),
                    kp_hand=(100.0, 10.0, 2500.0, 10.0), kv_hand=(6.0, 0.5, 100.0, 0.5),
                    Qp=_log_slider(1e4, 1, 8, "Qp (LQ)"),
                    Qv=wdg.FloatSlider(value=0.0, min=0.0, max=2000.0, step=10.0,
                                       description="Qv (LQ)", style={"description_width": "initial"},
                                       layout=wdg.Layout(width="420px")))
    return update, fig, controls


# --------------------------------------------------------------------------
# Exercises
# --------------------------------------------------------------------------
_TEST_WEIGHTS = ((1.0, 0.0, 1.0), (1e4, 200.0, 1.0), (2.0, 3.0, 5.0), (400.0, 10.0, 0.1),
                 (7.0, 0.5, 30.0))


def _not_done(title, what):
    print(f"{title}: not done yet -- {what}")
    return False


@register("4.6-1")
def check_4_6_1(riccati_solution, show=True):
    """Problem 4.6-1: the Riccati solution of one double integrator.

    ``riccati_solution(qp, qv, r) -> (p1, p2, p4)``, the entries of
    ``P = [[p1, p2], [p2, p4]]`` for the scalar weights.  Checked: the
    Riccati residual (4.6.6) vanishes, P is positive definite, and
    K = R^-1 B^T P equals both (4.6.15) and ``control.lqr``.
    """
    if riccati_solution is None:
        return _not_done("Problem 4.6-1", "replace None with a function riccati_solution(qp, qv, r)")
    c = Checklist("Problem 4.6-1")
    A, B = double_integrator(1)
    residual_ok = pd_ok = gains_ok = True
    try:
        for qp, qv, r in _TEST_WEIGHTS:
            p1, p2, p4 = (float(x) for x in riccati_solution(qp, qv, r))
            P = np.array([[p1, p2], [p2, p4]])
            Q = np.diag([qp, qv])
            res = A.T @ P + P @ A + Q - P @ B @ B.T @ P / r
            residual_ok &= bool(np.abs(res).max() <= 1e-8 * max(1.0, np.abs(P).max() ** 2 / r))
            pd_ok &= bool(np.all(np.linalg.eigvalsh(P) > 0))
            K = (B.T @ P / r).ravel()
            Kl = np.concatenate([g.ravel() for g in lqr_gains(qp, qv, r)])
            gains_ok &= bool(np.allclose(K, Kl, rtol=1e-7) and
                             np.allclose(K, controllers.lq_gains(qp, qv, r), rtol=1e-7))
    except Exception as exc:
        c.check(False, "", f"your function raised {type(exc).__name__}: {exc}")
        return c.done(show)
    c.check(residual_ok, "A^T P + P A + Q - P B R^-1 B^T P = 0 for every test weight",
            "P does not solve the Riccati equation (4.6.6): write out its three scalar equations")
    c.check(pd_ok, "P is positive definite (the stabilising solution, Theorem 4.6-1a)",
            "P is not positive definite: of the solutions pick p2 > 0 and p4 > 0")
    c.check(gains_ok, "K = R^-1 B^T P gives (4.6.15) and matches control.lqr",
            "K = R^-1 B^T P = [p2, p4] / r does not give the LQ gains")
    return c.done(show)


@register("4.6-2a")
def check_4_6_2a(weights, show=True):
    """Problem 4.6-2(a): weights (Qp, Qv, R) whose LQ gains are kp = 625, kv = 50.

    Those are the Example 4.4-3 gains for omega_n = 25 rad/s; the check runs
    the weights through (4.6.15) (:func:`ctlib.controllers.lq_gains`).
    """
    title = "Problem 4.6-2(a)"
    if weights is None:
        return _not_done(title, "replace None with the weights (Qp, Qv, R)")
    c = Checklist(title)
    try:
        kp, kv = controllers.lq_gains(*weights)
        kp, kv = float(kp), float(kv)
    except (TypeError, ValueError) as exc:
        c.check(False, "", f"give three non-negative numbers (Qp, Qv, R), R > 0: {exc}")
        return c.done(show)
    c.check(math.isclose(kp, 625.0, rel_tol=1e-6), "kp = 625",
            f"these weights give kp = {kp:.4g}: kp depends on Qp / R only -- invert that part "
            "of (4.6.15)")
    c.check(math.isclose(kv, 50.0, rel_tol=1e-6), "kv = 50",
            f"these weights give kv = {kv:.4g}: kv^2 = 2 kp + Qv / R -- solve it for Qv")
    return c.done(show)


ROBUST_TARGET = (0.05, 65.0)     # Problem 4.6-2(b): max |e| (rad) for t >= 2 s, peak |tau| (N m)


@register("4.6-2b")
def check_4_6_2b(weights, law=None, show=True):
    """Problem 4.6-2(b): LQ weights for PD-gravity on the mismatched arm.

    ``weights`` = (Qp, Qv, R), scalars or per-joint (diagonal) weights.  The
    gains (4.6.15) run PD plus gravity on :func:`mismatched_plant` along the
    Example 4.4-1 trajectory for 4 s: ``law`` is the notebook's PD-gravity
    law with ``p`` = :func:`gain_vector` ``(kp, kv)`` (already compiled, so
    the check is quick); None runs :func:`ctlib.controllers.pd_gravity` with
    the nominal model instead.  Wanted: max |e| for t >= 2 s at most 0.05 rad with
    peak |tau| at most 65 N m -- a torque the hand-picked omega_n = 10 gains
    (peak 62 N m) nearly use already.  Raising the gains of both joints
    together cannot meet both.
    """
    title = "Problem 4.6-2(b)"
    if weights is None:
        return _not_done(title, "replace None with the weights (Qp, Qv, R)")
    c = Checklist(title)
    try:
        kp, kv = controllers.lq_gains(*weights)
        kp_a, kv_a = (np.broadcast_to(np.asarray(k, float), 2).copy() for k in (kp, kv))
        if np.ndim(kp) == 2:
            raise ValueError("use scalar or per-joint (diagonal) weights")
    except (TypeError, ValueError) as exc:
        c.check(False, "", f"give scalar or per-joint weights (Qp, Qv, R): {exc}")
        return c.done(show)
    if law is None:
        law, params = controllers.pd_gravity(_arm(), kp_a, kv_a), None
    else:
        params = gain_vector(kp_a, kv_a)
    res = simulate(mismatched_plant(), law, example_reference(), ROBUST_T, params=params)
    e_max, tau_max = ROBUST_TARGET
    err = np.abs(res.e[res.t >= ROBUST_AFTER]).max(axis=0) if res.ok else np.full(2, np.inf)
    peak = res.peak_torque()
    c.check(res.ok, "the run stays bounded", f"the run failed: {res.status}")
    worse = int(np.argmax(err)) + 1
    c.check(err.max() <= e_max,
            f"max |e| for t >= 2 s = {err.max():.3g} rad <= {e_max} rad",
            f"max |e| for t >= 2 s = {err.max():.3g} rad (joint {worse} is the worse one) "
            f"> {e_max} rad: that joint needs more stiffness")
    equal = bool(np.allclose(kp_a[0], kp_a[1]) and np.allclose(kv_a[0], kv_a[1]))
    c.check(peak <= tau_max, f"peak |tau| = {peak:.3g} N m <= {tau_max} N m",
            f"peak |tau| = {peak:.3g} N m > {tau_max} N m: "
            + ("the same gains on both joints run into the torque limit before the error "
               "target -- give the joints different weights, and find which joint's gains "
               "set the torque peak" if equal else
               "find which joint's gains set the torque peak (at t near 0) and lower those"))
    return c.done(show)
