# ctlib/section46.py - helpers, figures, dashboards and checks of notebook 4.6 (optimal outer loop)
"""Section 4.6, optimal (LQ) outer-loop design: what ``4.6-optimal-outer-loop`` uses.

The error system of computed torque is n decoupled double integrators
(4.6.11): ``x = [e; e']``, ``A = [[0, I], [0, 0]]``, ``B = [[0], [I]]``, and
``u = -K x = -Kp e - Kv e'`` (4.6.14).  This module holds

* the double integrator and its controllability / observability matrices
  (4.6.7)-(4.6.8): :func:`double_integrator`, :func:`rank_tests`;
* Problem 4.6-1 by sympy: :func:`riccati_blocks` (the three n x n
  equations) and :func:`riccati_scalar_solution` (the closed form (4.6.15));
* comparisons: :func:`lqr_gains` (python-control), :func:`matrix_closed_form`
  (the matrix reading of (4.6.15)) and where it stops holding;
* the loop L(s) = K (sI - A)^-1 B and its margins (Theorem 4.6-1c):
  :func:`loop_transfer`, :func:`margins`, :func:`phase_margin_formula`,
  :func:`margin_figure`;
* the two-link runs and the LQ cost along them: :func:`ct_run`,
  :func:`lq_cost`;
* Problem 4.6-2: :func:`robustness_table`, :func:`coupled_pd_gravity`;
* dashboards :func:`tradeoff_dashboard`, :func:`robustness_dashboard`
  (each returns ``update, fig, controls``) and the checks
  :func:`check_4_6_1`, :func:`check_4_6_2`.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from . import controllers, paths
from .arms import two_link_planar
from .exercises import Checklist
from .simulate import simulate

__all__ = ["double_integrator", "sqrt_psd", "rank_tests", "riccati_blocks",
           "riccati_scalar_solution", "lqr_gains", "matrix_closed_form", "commute",
           "loop_transfer", "margins", "phase_margin_formula", "return_difference_min",
           "margin_figure", "lq_optimal_weights", "damping_ratio", "example_reference", "ct_run",
           "lq_cost", "mismatched_plant", "gain_run", "robustness_table", "coupled_pd_gravity",
           "tradeoff_dashboard", "robustness_dashboard", "check_4_6_1", "check_4_6_2"]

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
# Problem 4.6-1: the Riccati equation of the double integrator
# --------------------------------------------------------------------------
def riccati_blocks():
    """The Riccati equation (4.6.6) of (4.6.11) in n x n blocks (sympy matrix symbols).

    With ``P = [[P1, P2], [P2^T, P4]]``, ``Q = diag(Qp, Qv)`` the left side of
    (4.6.6) collapses to a 2 x 2 block matrix whose blocks are the three
    equations of Problem 4.6-1 (the (2, 1) block is the transpose of (1, 2)).
    Returns the sympy :class:`BlockMatrix`.
    """
    import sympy as sp

    n = sp.Symbol("n", integer=True, positive=True)
    P1, P2, P4, Qp, Qv, R = (sp.MatrixSymbol(s, n, n) for s in ("P1", "P2", "P4", "Q_p", "Q_v", "R"))
    I, Z = sp.Identity(n), sp.ZeroMatrix(n, n)
    A = sp.BlockMatrix([[Z, I], [Z, Z]])
    B = sp.BlockMatrix([[Z], [I]])
    P = sp.BlockMatrix([[P1, P2], [P2.T, P4]])
    Q = sp.BlockMatrix([[Qp, Z], [Z, Qv]])
    return sp.block_collapse(A.T * P + P * A + Q - P * B * R.I * B.T * P)


def riccati_scalar_solution():
    """Solve (4.6.6) for one joint (scalar q_p, q_v, r) and return the gains.

    Returns a dict: ``equations`` (the three scalar equations), ``solutions``
    (all of sympy's), ``P`` (the positive definite one as a Matrix), ``kp``,
    ``kv`` (from K = R^-1 B^T P, (4.6.5)) and the symbols ``(q_p, q_v, r)``.
    """
    import sympy as sp

    qp, qv, r = sp.symbols("q_p q_v r", positive=True)
    p1, p2, p4 = sp.symbols("p1 p2 p4", real=True)
    P = sp.Matrix([[p1, p2], [p2, p4]])
    A, B = sp.Matrix([[0, 1], [0, 0]]), sp.Matrix([0, 1])
    ric = A.T * P + P * A + sp.diag(qp, qv) - P * B * B.T * P / r
    equations = [sp.Eq(ric[0, 0], 0), sp.Eq(ric[0, 1], 0), sp.Eq(ric[1, 1], 0)]
    solutions = sp.solve([e.lhs for e in equations], [p1, p2, p4], dict=True)
    test = {qp: 2, qv: 3, r: 5}

    def positive_definite(s):
        Ps = np.array(P.subs(s).subs(test).evalf(), dtype=complex)
        return bool(np.all(np.abs(Ps.imag) < 1e-12) and np.all(np.linalg.eigvalsh(Ps.real) > 0))

    (best,) = [s for s in solutions if positive_definite(s)]
    Pbest = P.subs(best)
    K = (B.T * Pbest / r).applyfunc(sp.simplify)
    return {"equations": equations, "solutions": solutions, "P": Pbest, "kp": K[0],
            "kv": K[1], "symbols": (qp, qv, r)}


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


def matrix_closed_form(Qp, Qv, R):
    """(4.6.15) read with matrix square roots: Kp = sqrt(Qp R^-1), Kv = sqrt(2 Kp + Qv R^-1).

    Equal to the Riccati gains when R = rho I and Qp, Qv commute (e.g. both
    diagonal, or Qv = q I); otherwise it is not the LQ gain (and may not even
    be real).
    """
    from scipy.linalg import sqrtm

    Qp, Qv, R = (np.atleast_2d(np.asarray(x, float)) for x in (Qp, Qv, R))
    Ri = np.linalg.inv(R)
    Kp = sqrtm(Qp @ Ri)
    Kv = sqrtm(2 * Kp + Qv @ Ri)
    return np.real_if_close(Kp), np.real_if_close(Kv)


def commute(X, Y):
    """Largest entry of X Y - Y X."""
    X, Y = np.atleast_2d(X), np.atleast_2d(Y)
    return float(np.abs(X @ Y - Y @ X).max())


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
    axd = fig.subplot_mosaic([["mag", "nyq"], ["ph", "nyq"]])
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
                        label=f"{label}: PM = {pm:.1f} deg")
        axd["nyq"].plot(Lj.real, -Lj.imag, color=line.get_color(), lw=0.6, ls=":")
    axd["mag"].axhline(1, color="0.5", lw=0.8)
    axd["mag"].set_ylabel("|L(jw)|")
    axd["mag"].grid(True, which="both", alpha=0.3)
    axd["mag"].legend(fontsize=7)
    axd["ph"].axhline(-180, color="0.5", lw=0.8)
    axd["ph"].set_ylabel("phase of L (deg)")
    axd["ph"].set_xlabel("frequency w (rad/s)")
    axd["ph"].grid(True, which="both", alpha=0.3)
    ax = axd["nyq"]
    u = np.linspace(0, 2 * math.pi, 200)
    ax.plot(-1 + np.cos(u), np.sin(u), color="0.6", lw=0.8, ls="--",
            label="|1 + L| = 1 (L must stay outside)")
    ax.plot([-1], [0], "kx")
    ax.set_xlim(-3, 1)
    ax.set_ylim(-2, 2)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L(jw)")
    ax.set_ylabel("Im L(jw)")
    ax.set_title("Nyquist plot of L(s) = (kv s + kp)/s^2", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    return fig


def lq_optimal_weights(kp, kv, R=1.0):
    """Weights (Qp, Qv) for which given PD gains are LQ-optimal, or None.

    Inverting (4.6.15): ``Qp = kp^2 R`` and ``Qv = (kv^2 - 2 kp) R``; the gains
    are optimal for some weights exactly when ``kv^2 >= 2 kp`` (damping ratio
    at least 1/sqrt(2)).
    """
    qv = (kv**2 - 2 * kp) * R
    return (kp**2 * R, qv) if qv >= -1e-12 * max(1.0, kv**2) else None


def damping_ratio(kp, kv):
    """zeta of s^2 + kv s + kp."""
    return kv / (2 * math.sqrt(kp))


# --------------------------------------------------------------------------
# The two-link runs
# --------------------------------------------------------------------------
def example_reference():
    """q_d of Example 4.4-1: theta1 = 0.1 sin(pi t), theta2 = 0.1 cos(pi t) (rad)."""
    return paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])


def ct_run(kp, kv, t_final=3.0, dt=1e-3):
    """PD computed torque on the exact two-link arm (Example 4.4-1 set-up), from rest at q = 0."""
    return simulate(_arm(), controllers.computed_torque(_arm(), kp, kv), example_reference(),
                    t_final, dt=dt)


def lq_cost(res, Qp, Qv, R, kp, kv):
    """The performance index (4.6.4) along a run, by the trapezoidal rule (all joints).

    ``u = -Kv e' - Kp e`` is the outer-loop signal (4.6.14).
    """
    e, ed = res.e, res.ed
    u = -(np.asarray(kv) * ed + np.asarray(kp) * e)
    integrand = (np.asarray(Qp) * e**2 + np.asarray(Qv) * ed**2 + np.asarray(R) * u**2).sum(axis=1)
    return 0.5 * float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(res.t)))


def mismatched_plant(payload=1.0, friction=0.1):
    """The real arm of Problem 4.6-2: m2 = 1 + payload kg, viscous and Coulomb friction on both joints."""
    f = float(friction)
    return _arm().with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)


def gain_run(kp, kv, law="pd_gravity", payload=1.0, friction=0.1, t_final=4.0, dt=1e-3):
    """PD-gravity or approximate CT with nominal model on the mismatched plant (compiled)."""
    factory = controllers.pd_gravity if law == "pd_gravity" else controllers.approximate_computed_torque
    return simulate(mismatched_plant(payload, friction), factory(_arm(), kp, kv), example_reference(),
                    t_final, dt=dt)


def coupled_pd_gravity(Kp, Kv, model=None):
    """PD-gravity with full gain matrices: tau = Kp e + Kv e' + G(q) (a plain function).

    The compiled controllers take per-joint gains only, so coupled LQ gains
    run on the (slow) plain-function path of :func:`ctlib.simulate`.
    """
    model = model or _arm()
    Kp, Kv = np.asarray(Kp, float), np.asarray(Kv, float)

    def law(t, q, qd, ref):
        return Kp @ (ref.q - q) + Kv @ (ref.qd - qd) + model.G(q)

    return law


def robustness_table(designs, payload=1.0, friction=0.1, t_final=4.0, after=2.0):
    """Problem 4.6-2: rows (name, kp, kv, zeta, LQ-optimal?, law, max |e| after, peak tau).

    ``designs``: list of (name, kp, kv) with per-joint gains (scalars or
    pairs).  Both PD-gravity and approximate CT are run on the mismatched plant.
    """
    rows = []
    for name, kp, kv in designs:
        kp_a, kv_a = np.broadcast_to(kp, 2).astype(float), np.broadcast_to(kv, 2).astype(float)
        zeta = [damping_ratio(a, b) for a, b in zip(kp_a, kv_a)]
        optimal = all(lq_optimal_weights(a, b) is not None for a, b in zip(kp_a, kv_a))
        for law in ("pd_gravity", "approximate_ct"):
            res = gain_run(kp_a, kv_a, law, payload, friction, t_final)
            rows.append({"design": name, "kp": kp_a, "kv": kv_a, "zeta": np.array(zeta),
                         "lq_optimal": optimal, "law": law, "max_error": res.max_error(after),
                         "peak_torque": res.peak_torque(), "status": res.status})
    return rows


# --------------------------------------------------------------------------
# Dashboards
# --------------------------------------------------------------------------
def _log_slider(value, lo, hi, name):
    import ipywidgets as w

    return w.FloatLogSlider(value=value, base=10, min=lo, max=hi, step=0.05, description=name,
                            readout_format=".3g", continuous_update=True,
                            style={"description_width": "initial"}, layout=w.Layout(width="420px"))


def tradeoff_dashboard():
    """LQ weights -> gains -> poles, error and torque of the two-link arm; ``(update, fig, controls)``.

    ``update(Qp=1e4, Qv=200, R=1)``: scalar weights for both joints; the
    defaults give the Example 4.4-1 gains kp = 100, kv = 20.  Exact PD
    computed torque on the Example 4.4-1 arm and trajectory, 3 s, dt = 1 ms.
    """
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axd = fig.subplot_mosaic([["poles", "e"], ["poles", "tau"]], width_ratios=[1.0, 1.6])
    ax_p = axd["poles"]
    (poles,) = ax_p.plot([], [], "x", ms=9, mew=2, color="tab:red", label="closed-loop poles")
    (ref_poles,) = ax_p.plot([-10, -10], [0, 0], "o", mfc="none", color="0.4",
                             label="Example 4.4-1 (kp = 100, kv = 20)")
    (zeta_line,) = ax_p.plot([], [], color="0.7", lw=0.8, ls="--", label="zeta = 1/sqrt(2)")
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

    def update(Qp=1e4, Qv=200.0, R=1.0):
        kp, kv = controllers.lq_gains(Qp, Qv, R)
        res = ct_run(kp, kv)
        if not res.ok:
            raise RuntimeError(res.status)
        p = np.roots([1.0, kv, kp])
        poles.set_data(p.real, p.imag)
        big = max(12.0, 1.15 * np.abs(p).max())
        zeta_line.set_data(np.r_[-big, 0, -big], np.r_[big, 0, -big])
        ax_p.set_xlim(-big, 0.1 * big)
        ax_p.set_ylim(-big, big)
        for i in range(2):
            e_lines[i].set_data(res.t, res.e[:, i])
            tau_lines[i].set_data(res.t, res.tau[:, i])
        for key in ("e", "tau"):
            axd[key].relim()
            axd[key].autoscale_view()
        pm, _ = phase_margin_formula(kp, kv)
        cost = lq_cost(res, Qp, Qv, R, kp, kv)
        return (f"Kp = {kp:.4g}, Kv = {kv:.4g} (zeta = {damping_ratio(kp, kv):.3f}); poles "
                f"{', '.join(f'{z:.3g}' for z in p)}; phase margin {pm:.1f} deg\n"
                f"max |e| for t >= 1 s = {res.max_error(1.0):.2e} rad; peak |tau| = "
                f"{res.peak_torque():.4g} N m; PI (4.6.4) along the run = {cost:.4g}")

    controls = dict(Qp=_log_slider(1e4, 0, 8, "Qp"), Qv=_log_slider(200.0, -2, 6, "Qv"),
                    R=_log_slider(1.0, -3, 3, "R"))
    return update, fig, controls


ROBUST_LAWS = {"PD-gravity (4.4.49)": "pd_gravity", "approximate CT (4.4.43)": "approximate_ct"}


def robustness_dashboard():
    """LQ gains vs hand-picked gains on the mismatched arm; ``(update, fig, controls)``.

    ``update(law, payload, friction, kp_hand, kv_hand, Qp, Qv)``: the law
    (nominal model m2 = 1 kg, no friction), the plant's payload (kg) and
    friction (viscous N m s/rad and Coulomb N m), hand-picked gains, and LQ
    weights (R = 1: only the ratios matter).  4 s, dt = 1 ms, compiled.
    """
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_e, ax_t = fig.subplots(2, 1, sharex=True)
    (e_hand,) = ax_e.plot([], [], lw=1.3, label="hand-picked gains")
    (e_lq,) = ax_e.plot([], [], lw=1.3, label="LQ gains")
    (t_hand,) = ax_t.plot([], [], lw=1.2, label="hand-picked gains")
    (t_lq,) = ax_t.plot([], [], lw=1.2, label="LQ gains")
    ax_e.set_ylabel("|e(t)| (rad)")
    ax_t.set_ylabel("|tau(t)| (N m)")
    ax_t.set_xlabel("time t (s)")
    for ax in (ax_e, ax_t):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")

    def update(law="pd_gravity", payload=1.0, friction=0.1, kp_hand=100.0, kv_hand=6.0,
               Qp=1e4, Qv=0.0):
        kp_lq, kv_lq = controllers.lq_gains(Qp, Qv, 1.0)
        runs = {}
        for key, kp, kv in (("hand", kp_hand, kv_hand), ("lq", kp_lq, kv_lq)):
            runs[key] = gain_run(kp, kv, law, payload, friction)
        for (el, tl), res in zip(((e_hand, t_hand), (e_lq, t_lq)), runs.values()):
            el.set_data(res.t, np.linalg.norm(res.e, axis=1))
            tl.set_data(res.t, np.linalg.norm(res.tau, axis=1))
        for ax in (ax_e, ax_t):
            ax.relim()
            ax.autoscale_view()
        w = lq_optimal_weights(kp_hand, kv_hand)
        verdict = (f"hand gains are LQ-optimal for Qp = {w[0]:.4g}, Qv = {w[1]:.4g} (R = 1)"
                   if w is not None else
                   f"hand gains are not LQ-optimal for any weights: kv^2 = {kv_hand**2:.4g} "
                   f"< 2 kp = {2 * kp_hand:.4g}")
        lines = []
        for key, kp, kv in (("hand", kp_hand, kv_hand), ("LQ", kp_lq, kv_lq)):
            res = runs[key.lower()]
            lines.append(f"{key}: kp = {kp:.4g}, kv = {kv:.4g} (zeta = {damping_ratio(kp, kv):.2f}): "
                         f"max |e| for t >= 2 s = {res.max_error(2.0):.3g} rad, peak |tau| = "
                         f"{res.peak_torque():.3g} N m" + ("" if res.ok else f" -- {res.status}"))
        return "\n".join(lines + [verdict])

    import ipywidgets as wdg

    controls = dict(law=ROBUST_LAWS, payload=(1.0, 0.0, 3.0, 0.1), friction=(0.1, 0.0, 1.0, 0.05),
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


def check_4_6_1(riccati_solution, show=True):
    """Problem 4.6-1: the Riccati solution of one double integrator.

    ``riccati_solution(qp, qv, r) -> (p1, p2, p4)``, the entries of
    ``P = [[p1, p2], [p2, p4]]`` for the scalar weights.  Checked: the
    Riccati residual (4.6.6) vanishes, P is positive definite, and
    K = R^-1 B^T P equals both (4.6.15) and ``control.lqr``.
    """
    c = Checklist("Problem 4.6-1")
    if not c.check(riccati_solution is not None, "answer given",
                   "not done yet: replace None with a function riccati_solution(qp, qv, r)"):
        return c.done(show)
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


HAND_GAINS = (100.0, 20.0)          # Example 4.4-3 with omega_n = 10


def check_4_6_2(answer, show=True):
    """Problem 4.6-2: LQ gains for PD-gravity under payload and friction mismatch.

    ``answer`` is a dict with

    ``"inverse"``: weights (Qp, Qv, R) whose LQ gains (4.6.15) are the
    Example 4.4-3 gains for omega_n = 25 (kp = 625, kv = 50);

    ``"robust"``: scalar or diagonal weights (Qp, Qv, R) whose gains, in
    PD-gravity on the arm carrying a 1 kg payload with friction 0.1 (the
    controller knows neither), halve the largest error for 2 s <= t <= 4 s
    of the hand-picked Example 4.4-3 gains (kp = 100, kv = 20) with peak
    torque at most 100 N m.
    """
    c = Checklist("Problem 4.6-2")
    if not c.check(answer is not None, "answer given",
                   'not done yet: replace None with {"inverse": (Qp, Qv, R), "robust": (Qp, Qv, R)}'):
        return c.done(show)
    if not isinstance(answer, dict) or not {"inverse", "robust"} <= set(answer):
        c.check(False, "", 'the answer should be a dict with keys "inverse" and "robust"')
        return c.done(show)
    try:
        kp, kv = controllers.lq_gains(*answer["inverse"])
        c.check(np.allclose([kp, kv], [625.0, 50.0], rtol=1e-6),
                f"LQ gains kp = {kp:.4g}, kv = {kv:.4g}: Example 4.4-3's omega_n = 25 gains "
                "are LQ-optimal",
                f"those weights give kp = {kp:.4g}, kv = {kv:.4g}, not 625, 50: invert (4.6.15)")
    except (TypeError, ValueError) as exc:
        c.check(False, "", f'"inverse" should be three non-negative numbers (Qp, Qv, R): {exc}')
    try:
        kp, kv = controllers.lq_gains(*answer["robust"])
    except (TypeError, ValueError) as exc:
        c.check(False, "", f'"robust" should be scalar or diagonal weights (Qp, Qv, R): {exc}')
        return c.done(show)
    kp_a, kv_a = np.broadcast_to(kp, 2).astype(float), np.broadcast_to(kv, 2).astype(float)
    ref = gain_run(*HAND_GAINS, "pd_gravity")
    res = gain_run(kp_a, kv_a, "pd_gravity")
    e_ref, e = ref.max_error(2.0), res.max_error(2.0)
    c.check(res.ok and e <= 0.5 * e_ref,
            f"max |e| for t >= 2 s = {e:.3g} rad <= half of the hand-picked {e_ref:.3g} rad",
            f"max |e| for t >= 2 s = {e:.3g} rad; the target is <= {0.5 * e_ref:.3g} rad (half of "
            "the hand-picked gains'): weight the position error more")
    peak = res.peak_torque()
    c.check(peak <= 100.0, f"peak |tau| = {peak:.3g} N m <= 100 N m",
            f"peak |tau| = {peak:.3g} N m > 100 N m: raise R or lower Qp")
    return c.done(show)
