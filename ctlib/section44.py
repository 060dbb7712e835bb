# ctlib/section44.py - Section 4.4: computed-torque control, every controller of Table 4.4.1
"""Derivations, simulations, figures, dashboards and exercise checks of Section 4.4.

The notebook ``4.4-computed-torque.ipynb`` calls this module; the pieces are

* **derivations** (sympy): the inner loop (4.4.9) -> (4.4.10)
  (:func:`derive_inner_loop`), the error bounds (4.4.30), (4.4.32)
  (:func:`pd_error_bounds`), Routh arrays (4.4.42), (4.4.62)
  (:func:`routh_array`), the approximate-CT error system (4.4.44)-(4.4.47)
  (:func:`approximate_ct_error_terms`), the skew symmetry of M' - 2 V_m
  (:func:`skew_symmetry`) and the classical loop transfer functions
  (4.4.55), (4.4.60) (:func:`classical_transfer_functions`);
* **predictions** checked against the simulator: the ripple of a held
  reference (:func:`ripple_prediction`), the PD bias M^-1 tau_d / k_p
  (:func:`pd_bias_prediction`), the linear error system driven by the
  measured disturbance (:func:`linear_error_response`), the static offset of
  classical PD (:func:`classical_static_offset`) and the Lyapunov function of
  Theorem 4.4-1 (:func:`lyapunov_pd_gravity`);
* **plants the compiled simulator does not have**: the arm with DC-motor
  actuators of Problems 4.4-8..11 (:func:`simulate_motor_arm`) and the arm
  driven through flexible shafts of Problem 4.4-12
  (:func:`simulate_flexible_arm`), both small fixed-step RK4 loops in numpy;
* **dashboards**: the Routh boundary of the PID outer loop
  (:func:`routh_dashboard`) and the head-to-head comparison of Table 4.4.1
  (:func:`head_to_head_dashboard`);
* **checks** ``check_4_4_1`` ... ``check_4_4_13`` for Problems 4.4-1 to 4.4-13
  (also reachable as ``ctlib.exercises.check_4_4_N``).

Unless said otherwise the set-up is the book's Example 4.4-1: the two-link
planar arm with m1 = m2 = 1 kg, a1 = a2 = 1 m, g = 9.8 m/s^2, the reference
theta_1d = 0.1 sin(pi t), theta_2d = 0.1 cos(pi t) and, because the book does
not state it, the initial state q(0) = q'(0) = 0, so e(0) = q_d(0) = (0, 0.1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import arms, controllers, paths, plots
from .exercises import Checklist
from .simulate import simulate

__all__ = [
    # set-up
    "example_arm", "example_reference", "EXAMPLE_GAINS", "JOINT_COLORS",
    # derivations
    "derive_inner_loop", "pd_error_bounds", "routh_array", "routh_conditions",
    "approximate_ct_error_terms", "verify_approximate_error_system", "skew_symmetry",
    "pd_gravity_lyapunov_rate",
    "classical_transfer_functions", "classical_tf", "polar_arm_model", "polar_error_dynamics",
    # predictions
    "ripple_prediction", "pd_bias_prediction", "linear_error_response",
    "classical_static_offset", "lyapunov_pd_gravity", "dissipated_energy",
    "desired_torque", "torque_stats", "mean_over_period",
    # plants of Problems 4.4-8..12
    "Motor", "motor_torque_law", "simulate_motor_arm", "MotorArmResult", "gear_study", "gear_studies",
    "Shaft", "simulate_flexible_arm", "flexible_joint_poles", "flexible_study",
    # figures and dashboards
    "figure_runs", "figure_example_441", "subplots", "routh_dashboard", "head_to_head_dashboard",
    "HEAD_TO_HEAD", "head_to_head_run",
    # checks
    "check_4_4_1", "check_4_4_2", "check_4_4_3", "check_4_4_4", "check_4_4_5", "check_4_4_6",
    "check_4_4_7", "check_4_4_8", "check_4_4_9", "check_4_4_10", "check_4_4_11",
    "check_4_4_12", "check_4_4_13",
]

#: PD gains of Example 4.4-1 (4.4.22) with omega_n = 10 rad/s: (k_p, k_v).
EXAMPLE_GAINS = (100.0, 20.0)
#: Joint colours: joint 2 red, as the book's figures print it.
JOINT_COLORS = ("tab:blue", "tab:red")

_ARM_CACHE = {}


def example_arm(**params):
    """The two-link planar arm of Example 4.4-1 (m = 1 kg, a = 1 m), optionally changed."""
    if "base" not in _ARM_CACHE:
        _ARM_CACHE["base"] = arms.two_link_planar()
    return _ARM_CACHE["base"].with_params(**params) if params else _ARM_CACHE["base"]


_REFERENCE = paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])


def example_reference():
    """theta_1d = 0.1 sin(2 pi t / 2), theta_2d = 0.1 cos(2 pi t / 2): Example 4.4-1, eq. (5).

    Always the same (immutable) path object, so :func:`ctlib.simulate` can
    reuse its table of reference values from one dashboard update to the next.
    """
    return _REFERENCE


# ==========================================================================
# Derivations (sympy)
# ==========================================================================
def _sympy():
    import sympy as sp
    return sp


def derive_inner_loop(arm=None):
    """Substitute the computed-torque law (4.4.9)/(4.4.14) into the arm (4.4.2).

    With ``tau = M(q)(qdd_d + Kv e' + Kp e) + N(q, q')`` the plant
    ``M q'' = tau - N - tau_d`` gives
    ``M e'' = M qdd_d - M q'' = -M (Kv e' + Kp e) + tau_d``: the nonlinear
    terms N cancel exactly, and multiplying by M^-1 leaves the decoupled
    linear error system (4.4.10)/(4.4.15) ``e'' + Kv e' + Kp e = M^-1 tau_d``.

    Returns
    -------
    dict
        ``M``, ``N`` (closed forms of the arm), ``tau`` (the law),
        ``M_edd`` (M e'' computed from the plant, expanded), ``residual`` =
        ``M (e'' + Kv e' + Kp e) - tau_d`` expanded (a zero vector), and the
        symbols used (``e, ed, qdd_d, tau_d, Kp, Kv``).
    """
    sp = _sympy()
    arm = example_arm() if arm is None else arm
    dyn = arm.symbolic
    n = arm.n
    M = dyn.closed_form("M")
    N = (dyn.closed_form("C") * sp.Matrix(dyn.qd) + dyn.closed_form("G") + dyn.F)
    qdd_d = sp.Matrix(sp.symbols(f"qdd_d1:{n + 1}", real=True))
    e = sp.Matrix(sp.symbols(f"e1:{n + 1}", real=True))
    ed = sp.Matrix(sp.symbols(f"ed1:{n + 1}", real=True))
    tau_d = sp.Matrix(sp.symbols(f"tau_d1:{n + 1}", real=True))
    kp = sp.symbols(f"k_p1:{n + 1}", positive=True)
    kv = sp.symbols(f"k_v1:{n + 1}", positive=True)
    Kp, Kv = sp.diag(*kp), sp.diag(*kv)
    tau = M * (qdd_d + Kv * ed + Kp * e) + N                       # (4.4.14)
    M_qdd = tau - N - tau_d                                         # plant (4.4.2): M q'' = ...
    M_edd = (M * qdd_d - M_qdd).applyfunc(sp.expand)                # M e'' = M (qdd_d - q'')
    residual = (M_edd + M * (Kv * ed + Kp * e) - tau_d).applyfunc(sp.expand)
    return dict(M=M, N=N, tau=tau, M_edd=M_edd, residual=residual, e=e, ed=ed, qdd_d=qdd_d,
                tau_d=tau_d, Kp=Kp, Kv=Kv)


def _simp(x):
    """Cheap simplification of rational expressions (trig functions kept as symbols)."""
    sp = _sympy()
    return sp.factor(sp.cancel(sp.together(x)))


def pd_error_bounds():
    """Suprema of |H(jw)| and |jw H(jw)| for H = 1/(s^2 + k_v s + k_p) (4.4.25)-(4.4.33).

    ``|H(jw)|^2 = 1 / ((k_p - w^2)^2 + k_v^2 w^2)``.  At critical damping
    (k_v = 2 sqrt(k_p), (4.4.22)) this is ``1/(k_p + w^2)^2``, largest at w = 0:
    sup |H| = 1/k_p (4.4.30).  ``|jw H|^2 = 1/((k_p - w^2)^2 / w^2 + k_v^2)`` is
    largest at w^2 = k_p for *any* damping: sup |jw H| = 1/k_v (4.4.32,
    Problem 4.4-1).

    Returns
    -------
    dict of sympy expressions: ``H2``, ``sH2`` (squared magnitudes),
    ``H2_critical``, ``sup_H_critical``, ``w_peak_sH`` and ``sup_sH``, plus
    ``sup_H_needs`` (the damping condition for the peak of |H| to sit at w = 0:
    zeta >= 1/sqrt(2)) and the symbols ``w, kp, kv``.
    """
    sp = _sympy()
    w, kp, kv = sp.symbols("omega k_p k_v", positive=True)
    zeta = sp.Symbol("zeta", positive=True)
    H2 = 1 / ((kp - w**2) ** 2 + kv**2 * w**2)
    sH2 = sp.simplify(w**2 * H2)
    H2c = sp.factor(H2.subs(kv, 2 * sp.sqrt(kp)))
    # |H|^2 decreasing in w for critical damping: d/dw < 0 for w > 0
    dH2c = sp.simplify(sp.diff(H2c, w))
    sup_H = sp.sqrt(H2c.subs(w, 0))
    crit = sp.solve(sp.diff(sH2, w), w)
    w_peak = [c for c in crit if c.is_positive][0]
    sup_sH = sp.simplify(sp.sqrt(sH2.subs(w, w_peak)))
    # the peak of |H| leaves w = 0 when the w^2-coefficient of the denominator turns negative
    den = sp.expand(((kp - w**2) ** 2 + kv**2 * w**2).subs({kp: 1, kv: 2 * zeta}))
    coeff_w2 = sp.Poly(den, w).coeff_monomial(w**2)
    needs = sp.solve(sp.Ge(coeff_w2, 0), zeta)
    return dict(H2=H2, sH2=sH2, H2_critical=H2c, dH2_critical=dH2c, sup_H_critical=sup_H,
                w_peak_sH=w_peak, sup_sH=sup_sH, sup_H_needs=needs, w=w, kp=kp, kv=kv, zeta=zeta)


def routh_array(coeffs):
    """Routh array of a polynomial given by its coefficients, highest power first.

    Works on sympy expressions or numbers.  Returns a list of rows; the first
    column must keep one sign for all roots to lie in the open left half plane.

    >>> [row[0] for row in routh_array([1, 20, 100, 500])]
    [1, 20, 75, 500]
    """
    sp = _sympy()
    c = [sp.sympify(x) for x in coeffs]
    width = (len(c) + 1) // 2
    rows = [c[0::2] + [0] * (width - len(c[0::2])), c[1::2] + [0] * (width - len(c[1::2]))]
    for _ in range(len(c) - 2):
        a, b = rows[-2], rows[-1]
        if b[0] == 0:
            raise ZeroDivisionError("a zero in the first column: use the epsilon method")
        new = [sp.simplify((b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0]) for j in range(width - 1)]
        rows.append(new + [0])
    return rows


def routh_conditions(coeffs):
    """First column of the Routh array (all positive <=> stable, for a positive leading coefficient)."""
    return [row[0] for row in routh_array(coeffs)]


def approximate_ct_error_terms(M, N, M_hat, N_hat, qdd_d, tau_d=None):
    """Mismatch terms of approximate computed torque (4.4.45)-(4.4.47).

    ``Delta = I - M^-1 M_hat``, ``delta = M^-1 (N - N_hat)`` and
    ``d = M^-1 tau_d + Delta qdd_d + delta``, so that the error obeys
    ``e'' = u - Delta u + d`` (4.4.44).  Arguments are sympy matrices.

    Returns
    -------
    (Delta, delta, d) : sympy matrices, entries simplified
    """
    sp = _sympy()
    n = M.shape[0]
    Minv = M.inv()
    Delta = (sp.eye(n) - Minv * M_hat).applyfunc(_simp)
    delta = (Minv * (N - N_hat)).applyfunc(_simp)
    tau_d = sp.zeros(n, 1) if tau_d is None else tau_d
    d = (Minv * tau_d + Delta * qdd_d + delta).applyfunc(_simp)
    return Delta, delta, d


def verify_approximate_error_system(n=2):
    """Check (4.4.44) for general symbolic n x n matrices (a sympy identity).

    Builds a symmetric M, any M_hat, vectors N, N_hat, tau_d, qdd_d and u,
    applies ``tau = M_hat (qdd_d - u) + N_hat`` (4.4.43) to
    ``M q'' + N + tau_d = tau`` and returns ``e'' - (u - Delta u + d)``,
    simplified: a zero vector.
    """
    sp = _sympy()
    M = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"m{min(i, j) + 1}{max(i, j) + 1}"))
    Mh = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"mhat{i + 1}{j + 1}"))
    vec = lambda name: sp.Matrix(sp.symbols(f"{name}1:{n + 1}"))  # noqa: E731
    N, Nh, tau_d, qdd_d, u = vec("N"), vec("Nhat"), vec("tau_d"), vec("qdd_d"), vec("u")
    tau = Mh * (qdd_d - u) + Nh
    qdd = M.LUsolve(tau - N - tau_d)
    edd = qdd_d - qdd
    Delta, _, d = approximate_ct_error_terms(M, N, Mh, Nh, qdd_d, tau_d)
    return (edd - (u - Delta * u + d)).applyfunc(_simp)


def skew_symmetry(arm=None):
    """``S = M'(q) - 2 V_m(q, q')`` and whether it is skew symmetric (Table 3.3.1, prop. 2).

    ``M' = sum_i dM/dq_i q'_i``; V_m is the arm's Christoffel matrix
    (``arm.symbolic.closed_form("C")``).  Returns ``(S, S + S^T simplified,
    is_skew)``.
    """
    sp = _sympy()
    arm = example_arm() if arm is None else arm
    dyn = arm.symbolic
    M = dyn.closed_form("M")
    C = dyn.closed_form("C")
    Mdot = sum((M.diff(qi) * qdi for qi, qdi in zip(dyn.q, dyn.qd)), sp.zeros(*M.shape))
    S = (Mdot - 2 * C).applyfunc(lambda x: sp.factor(sp.simplify(x)))
    sym = (S + S.T).applyfunc(sp.simplify)
    return S, sym, all(x == 0 for x in sym)


def pd_gravity_lyapunov_rate(arm=None):
    """dV/dt along PD-gravity set-point control, Theorem 4.4-1 eqs. (3)-(6), with sympy.

    ``V = 1/2 (q'^T M q' + e^T K_p e)`` with e = q_d - q constant q_d, so
    e' = -q'.  Along the closed loop (2), ``M q'' = -V_m q' - K_v q' + K_p e``:
    ``dV/dt = q'^T (M q'') + 1/2 q'^T M' q' - q'^T K_p e
    = q'^T (M'/2 - V_m) q' - q'^T K_v q'``, and skew symmetry removes the
    first term.  Returns ``(Vdot, Vdot + q'^T K_v q')``; the second is zero.
    """
    sp = _sympy()
    arm = example_arm() if arm is None else arm
    dyn = arm.symbolic
    n = arm.n
    M, Vm = dyn.closed_form("M"), dyn.closed_form("C")
    qd = sp.Matrix(dyn.qd)
    e = sp.Matrix(sp.symbols(f"e1:{n + 1}", real=True))
    Kp = sp.diag(*sp.symbols(f"k_p1:{n + 1}", positive=True))
    Kv = sp.diag(*sp.symbols(f"k_v1:{n + 1}", positive=True))
    Mdot = sum((M.diff(qi) * qdi for qi, qdi in zip(dyn.q, dyn.qd)), sp.zeros(n, n))
    M_qdd = -Vm * qd - Kv * qd + Kp * e                              # closed loop (2)
    Vdot = (qd.T * M_qdd + qd.T * Mdot * qd / 2 - qd.T * Kp * e)[0, 0]
    Vdot = sp.expand(Vdot)                     # skew symmetry: cancels term by term
    return Vdot, sp.expand(Vdot + (qd.T * Kv * qd)[0, 0])


def classical_transfer_functions(integral=False, derivative_on="measurement"):
    """Closed-loop transfer functions of independent joint control (4.4.55), (4.4.60).

    Solves the loop equations of Figures 4.4.11/4.4.12 with sympy (the
    algebra that Mason's rule packages): motor ``(J s^2 + B s) theta = u - r d``
    (4.4.53) and ``u = k_p E + k_i E / s - k_v s theta`` (derivative on the
    measurement, the book's figure) or ``... + k_v s E`` (derivative on the
    error), ``E = theta_d - theta``.

    Returns
    -------
    dict of sympy expressions ``T_ref`` (theta / theta_d), ``T_dist``
    (theta / d), ``Delta`` (characteristic polynomial, numerator of
    1 + loop gain) and the symbols ``s, J, B, kp, kv, ki, r``.
    """
    sp = _sympy()
    s, J, B = sp.symbols("s J B", positive=True)
    kp, kv, ki, r = sp.symbols("k_p k_v k_i r", positive=True)
    theta, theta_d, d = sp.symbols("theta theta_d d")
    E = theta_d - theta
    u = kp * E + (ki * E / s if integral else 0)
    u += -kv * s * theta if derivative_on == "measurement" else kv * s * E
    sol = sp.solve(sp.Eq((J * s**2 + B * s) * theta, u - r * d), theta)[0]
    T_ref = sp.factor(sp.simplify(sol.diff(theta_d)))
    T_dist = sp.factor(sp.simplify(sol.diff(d)))
    Delta = sp.expand(sp.denom(sp.together(T_ref)))
    lead = sp.Poly(Delta, s).LC()
    Delta = sp.expand(Delta * J / lead)                      # normalise to leading coefficient J
    return dict(T_ref=T_ref, T_dist=T_dist, Delta=Delta, s=s, J=J, B=B, kp=kp, kv=kv, ki=ki, r=r)


def classical_tf(J, B, kp, kv, ki=0.0, r=1.0):
    """python-control closed loops of Figures 4.4.11/4.4.12 built from blocks.

    Plant ``P = 1/(J s^2 + B s)``; velocity feedback ``k_v s`` around it, then
    the PI (or P) compensator on the error.  Returns ``(T_ref, T_dist)``:
    theta/theta_d and theta/d as :class:`control.TransferFunction`.
    """
    import control

    s = control.tf("s")
    P = 1 / (J * s**2 + B * s)
    inner = control.feedback(P, kv * s)                       # velocity loop
    Cc = kp + ki / s if ki else control.tf([kp], [1])
    T_ref = control.minreal(control.feedback(Cc * inner, 1), verbose=False)
    T_dist = control.minreal(-r * control.feedback(inner, Cc), verbose=False)
    return T_ref, T_dist


_POLAR = {}


def polar_arm_model():
    """Closed-form dynamics of the two-link polar arm (Problem 4.4-13), from :mod:`ctlib.symbolic`.

    Returns a dict with ``M``, ``V`` (= C q'), ``G``, ``F`` (viscous + Coulomb
    friction), ``N = V + F + G``, the joint symbols ``q, qd``, desired
    accelerations ``qdd_d`` and the parameter symbols by name (``m1``,
    ``m2``, ``g``, ``fv1`` ...), plus ``m2_hat`` for a payload estimate.
    """
    if "model" in _POLAR:
        return dict(_POLAR["model"])
    sp = _sympy()
    arm = arms.two_link_polar()
    dyn = arm.symbolic
    M = dyn.closed_form("M")
    V = (dyn.closed_form("C") * sp.Matrix(dyn.qd)).applyfunc(sp.expand)
    G = dyn.closed_form("G")
    # Coulomb friction with an opaque sgn() so that sympy does not split it into cases
    sgn = sp.Function("sgn")
    F = dyn.F.xreplace({sp.sign(v): sgn(v) for v in dyn.qd})
    params = {p.name: p for p in dyn.params}
    _POLAR["model"] = dict(M=M, V=V, G=G, F=F, N=V + F + G, q=list(dyn.q), qd=list(dyn.qd),
                           qdd_d=sp.Matrix(sp.symbols("qdd_d1:3", real=True)),
                           m2_hat=sp.Symbol("m2_hat", positive=True), **params)
    return dict(_POLAR["model"])


def polar_error_dynamics(case):
    """(Delta, d) of the error system (4.4.44) for the polar arm, Problem 4.4-13.

    ``case``: ``"a"`` friction left out of the CT law; ``"b"`` payload
    estimate ``m2_hat`` instead of m2; ``"c"`` PD-gravity
    (M_hat = I, N_hat = G - qdd_d); ``"d"`` classical PD
    (M_hat = I, N_hat = -qdd_d).  The disturbance tau_d is taken as zero.
    """
    if ("case", case) in _POLAR:
        return _POLAR[("case", case)]
    sp = _sympy()
    pm = polar_arm_model()
    M, N, G, F, V = pm["M"], pm["N"], pm["G"], pm["F"], pm["V"]
    qdd_d = pm["qdd_d"]
    if case == "a":
        M_hat, N_hat = M, V + G
    elif case == "b":
        sub = {pm["m2"]: pm["m2_hat"]}
        M_hat, N_hat = M.subs(sub), (V + G + F).subs(sub)
    elif case == "c":
        M_hat, N_hat = sp.eye(2), G - qdd_d
    elif case == "d":
        M_hat, N_hat = sp.eye(2), -qdd_d
    else:
        raise ValueError(f"case must be 'a', 'b', 'c' or 'd', not {case!r}")
    Delta, _, d = approximate_ct_error_terms(M, N, M_hat, N_hat, qdd_d)
    _POLAR[("case", case)] = (Delta, d)
    return Delta, d


# ==========================================================================
# Predictions checked against simulations
# ==========================================================================
def ripple_prediction(result):
    """Error caused by holding the reference over each RK4 step: ``e ~ (T_R / 2) q'_d(t)``.

    With ``hold_reference=True`` the controller sees, during the step from
    t_k to t_k + T_R, the reference of t_k: a zero-order hold of the whole
    triple (q_d, q'_d, q''_d).  At frequencies well below 1/T_R a zero-order
    hold is a delay of T_R / 2, so the arm follows q_d(t - T_R/2) and the
    error is ``q_d(t) - q_d(t - T_R/2) ~ (T_R/2) q'_d(t)``; its largest value
    is ``(T_R / 2) max |q'_d|``.
    """
    return 0.5 * result.dt * result.qd_desired


def pd_bias_prediction(arm, result, tau_d, kp):
    """Quasi-static PD computed-torque error ``e ~ M(q)^-1 tau_d / k_p`` along a run (4.4.15).

    From ``e'' + K_v e' + K_p e = M^-1 tau_d`` with a slowly varying right-hand side.
    Returns an array (K, n) evaluated at the run's joint angles.
    """
    tau_d = np.broadcast_to(np.asarray(tau_d, float), (arm.n,))
    w = np.linalg.solve(arm.M(result.q), np.broadcast_to(tau_d, result.q.shape)[..., None])[..., 0]
    return w / np.asarray(kp, float)


def linear_error_response(arm, result, tau_d, kp, kv, ki=0.0):
    """Response of the linear error system (4.4.15)/(4.4.38) to the measured w = M(q(t))^-1 tau_d.

    Exact computed torque turns the arm into this linear system, so the
    simulated nonlinear error must equal its response from the same initial
    error.  Uses :func:`control.forced_response` per joint.  Returns e (K, n).
    """
    import control

    tau_d = np.broadcast_to(np.asarray(tau_d, float), (arm.n,))
    w = np.linalg.solve(arm.M(result.q), np.broadcast_to(tau_d, result.q.shape)[..., None])[..., 0]
    kp, kv, ki = (np.broadcast_to(np.asarray(x, float), (arm.n,)) for x in (kp, kv, ki))
    out = np.zeros_like(result.e)
    for i in range(arm.n):
        # state (eps, e, e'): eps' = e, e' = e', e'' = -ki eps - kp e - kv e' + w
        A = np.array([[0, 1, 0], [0, 0, 1], [-ki[i], -kp[i], -kv[i]]])
        sys = control.ss(A, [[0], [0], [1]], [[0, 1, 0]], [[0]])
        x0 = [0.0, result.e[0, i], result.ed[0, i]]
        resp = control.forced_response(sys, result.t, w[:, i], X0=x0)
        out[:, i] = resp.outputs
    return out


def classical_static_offset(arm, kp, q_d=(0.0, 0.0), iterations=50):
    """Static error of classical PD: the solution e of ``k_p e = G(q_d - e)`` (fixed point).

    At rest the PD torque ``k_p e`` must hold the arm against gravity; this
    is the DC offset the book points out in Example 4.4-4.
    """
    q_d = np.asarray(q_d, float)
    kp = np.broadcast_to(np.asarray(kp, float), q_d.shape)
    e = np.zeros_like(q_d)
    for _ in range(iterations):
        e_new = arm.G(q_d - e) / kp
        if np.max(np.abs(e_new - e)) < 1e-14:
            return e_new
        e = e_new
    return e


def lyapunov_pd_gravity(arm, result, kp):
    """V(t) = 1/2 (q'^T M(q) q' + e^T K_p e), the Lyapunov function of Theorem 4.4-1, eq. (3)."""
    kp = np.broadcast_to(np.asarray(kp, float), (arm.n,))
    kinetic = arm.kinetic_energy(result.q, result.qd)
    return kinetic + 0.5 * np.sum(kp * result.e**2, axis=-1)


def dissipated_energy(result, kv):
    """Integral of q'^T K_v q' dt from 0 to t: V(0) - V(t) by eq. (6).

    Trapezoid rule with the Euler-Maclaurin end correction
    ``- h^2/12 (p'(t) - p'(0))`` (p' by second-order differences), accurate
    to O(h^4) on the uniform output grid.
    """
    kv = np.broadcast_to(np.asarray(kv, float), (result.q.shape[1],))
    power = np.sum(kv * result.qd**2, axis=-1)
    h = float(result.t[1] - result.t[0])
    trap = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * h)])
    slope = np.gradient(power, h, edge_order=2)
    return trap - h**2 / 12 * (slope - slope[0])


def desired_torque(arm, result):
    """Inverse-dynamics torque along the reference, M(q_d) q''_d + N(q_d, q'_d) (4.4.9 with e = 0)."""
    return arm.inverse_dynamics(result.q_desired, result.qd_desired, result.qdd_desired)


def torque_stats(result, after=2.0):
    """(peak |tau| over the whole run, peak for t >= after, RMS for t >= after), per joint."""
    sel = result.t >= after
    tau = result.tau
    return (np.abs(tau).max(axis=0), np.abs(tau[sel]).max(axis=0),
            np.sqrt(np.mean(tau[sel] ** 2, axis=0)))


def mean_over_period(result, period=2.0, what="e"):
    """Mean of ``result.<what>`` over the last full period of the reference (the DC value)."""
    sel = result.t >= result.t[-1] - period
    return getattr(result, what)[sel][:-1].mean(axis=0)


# ==========================================================================
# Fast numpy dynamics (for the small RK4 plants below)
# ==========================================================================
_NUMPY_DYN = {}


def _numpy_dynamics(arm):
    """``(M(Q), N(Q, QD))`` as numpy functions on batches (B, n), from the sympy closed forms.

    Much faster than calling the compiled arm point by point inside a Python
    loop; the entries are lambdified once per arm and parameter set.
    """
    key = (id(arm._module), tuple(arm.p))
    if key in _NUMPY_DYN:
        return _NUMPY_DYN[key]
    if arm.name == "two-link planar elbow arm":
        _NUMPY_DYN[key] = _two_link_numpy(arm.values)
        return _NUMPY_DYN[key]
    sp = _sympy()
    dyn = arm.symbolic
    values = {p: arm.values[p.name] for p in dyn.params}
    M = dyn.closed_form("M").subs(values)
    N = (dyn.closed_form("C") * sp.Matrix(dyn.qd) + dyn.closed_form("G") + dyn.F).subs(values)
    args = list(dyn.q) + list(dyn.qd)
    fM = sp.lambdify(list(dyn.q), list(M), "numpy")
    fN = sp.lambdify(args, list(N), "numpy")
    n = arm.n

    def stack(entries, shape, batch):
        out = np.empty((batch, len(entries)))
        for k, x in enumerate(entries):
            out[:, k] = x                      # constants broadcast along the batch
        return out.reshape((batch,) + shape)

    def M_fn(Q):
        return stack(fM(*Q.T), (n, n), Q.shape[0])

    def N_fn(Q, QD):
        return stack(fN(*Q.T, *QD.T), (n,), Q.shape[0])

    _NUMPY_DYN[key] = (M_fn, N_fn)
    return M_fn, N_fn


def _two_link_numpy(p):
    """M and N of the two-link planar arm written out (Example 4.4-1, eq. (1), with
    sin(theta_2) for the misprinted sin(theta_2_dot)); the tests compare them
    with the arm's derived dynamics."""
    m1, m2, a1, a2, g = (p[k] for k in ("m1", "m2", "a1", "a2", "g"))
    fv = np.array([p["fv1"], p["fv2"]])
    fd = np.array([p["fd1"], p["fd2"]])

    def M_fn(Q):
        c2 = np.cos(Q[:, 1])
        out = np.empty((Q.shape[0], 2, 2))
        out[:, 0, 0] = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * c2
        out[:, 0, 1] = out[:, 1, 0] = m2 * a2**2 + m2 * a1 * a2 * c2
        out[:, 1, 1] = m2 * a2**2
        return out

    def N_fn(Q, QD):
        s2, c1, c12 = np.sin(Q[:, 1]), np.cos(Q[:, 0]), np.cos(Q[:, 0] + Q[:, 1])
        h = m2 * a1 * a2 * s2
        out = np.empty((Q.shape[0], 2))
        out[:, 0] = (-h * (2 * QD[:, 0] * QD[:, 1] + QD[:, 1] ** 2)
                     + (m1 + m2) * g * a1 * c1 + m2 * g * a2 * c12)
        out[:, 1] = h * QD[:, 0] ** 2 + m2 * g * a2 * c12
        if np.any(fv) or np.any(fd):
            out += fv * QD + fd * np.sign(QD)
        return out

    return M_fn, N_fn


def _solve(A, b):
    """Batched solve of A x = b, A (B, n, n), b (B, n); explicit for n = 2."""
    if A.shape[-1] == 2:
        det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
        out = np.empty_like(b)
        out[:, 0] = (A[:, 1, 1] * b[:, 0] - A[:, 0, 1] * b[:, 1]) / det
        out[:, 1] = (A[:, 0, 0] * b[:, 1] - A[:, 1, 0] * b[:, 0]) / det
        return out
    return np.linalg.solve(A, b[..., None])[..., 0]


def _reference_half_grid(reference, n_steps, dt, n):
    t_half = np.arange(2 * n_steps + 1) * (dt / 2)
    q, qd, qdd = reference(t_half)
    return [np.asarray(x, float).reshape(t_half.size, n) for x in (q, qd, qdd)]


def _rk4(rhs, y0, n_steps, dt, bound=1e6):
    """Fixed-step RK4 of y' = rhs(j, y) with j the half-step index; returns (Y, status, last)."""
    Y = np.full((n_steps + 1,) + y0.shape, np.nan)
    Y[0] = y = y0
    for i in range(n_steps):
        k1 = rhs(2 * i, y)
        k2 = rhs(2 * i + 1, y + 0.5 * dt * k1)
        k3 = rhs(2 * i + 1, y + 0.5 * dt * k2)
        k4 = rhs(2 * i + 2, y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(y)) or np.max(np.abs(y)) > bound:
            return Y, f"diverged at t = {(i + 1) * dt:.4g} s", i
        Y[i + 1] = y
    return Y, "ok", n_steps


# ==========================================================================
# Problems 4.4-8 .. 4.4-11: the arm with DC-motor actuators
# ==========================================================================
@dataclass(frozen=True)
class Motor:
    """Armature-controlled DC motor of each joint (Section 3.6; Problem 4.4-8).

    ``J_M q_M'' + B q_M' + R tau = K_M v`` with ``B = b_m + k_b k_m / R_a``
    and ``K_M = k_m / R_a``; ``R`` is the gear ratio (``q = r q_M``, r <= 1).
    Problem 4.4-8 gives J_m = 0.1 kg m^2, b_m = 0.2 N m s/rad, R_a = 5 ohm; the
    torque and back-emf constants are not given: we choose
    k_m = k_b = 1 N m/A (= 1 V s/rad).
    """

    J_m: float = 0.1
    b_m: float = 0.2
    R_a: float = 5.0
    k_m: float = 1.0
    k_b: float = 1.0

    @property
    def B(self):
        """Total motor damping b_m + k_b k_m / R_a (N m s/rad)."""
        return self.b_m + self.k_b * self.k_m / self.R_a

    @property
    def K_M(self):
        """Voltage-to-torque constant k_m / R_a (N m / V)."""
        return self.k_m / self.R_a

    def joint_inertia(self, r):
        """Motor inertia seen at the joint, J_m / r^2 (kg m^2)."""
        return self.J_m / np.asarray(r, float) ** 2

    def joint_damping(self, r):
        """Motor damping seen at the joint, B / r^2 (N m s/rad)."""
        return self.B / np.asarray(r, float) ** 2


MOTOR_LAWS = ("exact", "arm only", "motor only", "classical")


def motor_torque_law(kind, kp, kv, ki=0.0):
    """A controller for the arm with motors, as ``law(q, qd, eps, ref, M, N, Jr, Br) -> tau_cmd``.

    The voltage is ``v = (r / K_M) tau_cmd`` (the static motor gain, so the
    controller speaks in joint torques); with ``a = qdd_d + k_v e' + k_p e``:

    ``"exact"`` (4.4-8)      ``tau_cmd = (M + J_m/r^2) a + (B/r^2) q' + N``: exact CT of arm plus motors;
    ``"arm only"`` (4.4-9)   ``tau_cmd = M a + N``: CT designed on the arm, motors neglected;
    ``"motor only"`` (4.4-10) ``tau_cmd = (J_m/r^2) a + (B/r^2) q'``: CT designed on the motors only;
    ``"classical"`` (4.4-11) independent joint PID designed on the motor model
    (4.4.53) alone, ``J = J_m/r^2``, ``B = B/r^2``: ``tau_cmd = (J k_v - B) e'
    + J k_p e + J k_i eps``, which gives each motor the characteristic
    polynomial ``J (s^3 + k_v s^2 + k_p s + k_i)`` of (4.4.61).
    """
    if kind not in MOTOR_LAWS:
        raise ValueError(f"kind must be one of {MOTOR_LAWS}, not {kind!r}")

    def law(q, qd, eps, ref, M, N, Jr, Br):
        q_d, qd_d, qdd_d = ref
        e, ed = q_d - q, qd_d - qd
        if kind == "classical":                  # gains placed on the motor model (4.4.53)
            return (Jr[:, None] * kv - Br[:, None]) * ed + Jr[:, None] * (kp * e + ki * eps)
        a = qdd_d + kv * ed + kp * e
        if kind == "arm only":
            return np.einsum("bij,bj->bi", M, a) + N
        if kind == "motor only":
            return Jr[:, None] * a + Br[:, None] * qd
        return np.einsum("bij,bj->bi", M, a) + Jr[:, None] * a + Br[:, None] * qd + N

    law.kind = kind
    return law


@dataclass
class MotorArmResult:
    """Result of :func:`simulate_motor_arm`; arrays have time first, then the batch of gear ratios.

    ``t`` (K,), ``r`` (B,), ``q, qd, e`` (K, B, n), ``v`` (K, B, n) armature
    voltages in V, ``status``.
    """

    t: np.ndarray
    r: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    e: np.ndarray
    v: np.ndarray
    status: str

    def max_error(self, after=0.0):
        """Largest |e| over joints for t >= after, one value per gear ratio (rad)."""
        sel = self.t >= after
        return np.nanmax(np.abs(self.e[sel]), axis=(0, 2))

    def peak_voltage(self):
        return np.nanmax(np.abs(self.v), axis=(0, 2))


def simulate_motor_arm(law, r=0.1, t_final=2.0, dt=5e-3, arm=None, motor=None, reference=None,
                       x0=None, voltage=False):
    """Two-link arm plus DC motors under ``law``, for one or several gear ratios r (RK4).

    Joint i obeys the motor equation ``J_m q_M'' + B q_M' + r tau = K_M v``
    with ``q = r q_M``, so, in joint coordinates,
    ``(M(q) + J_m/r^2) q'' + (B/r^2) q' + N(q, q') = (K_M / r) v``.

    Parameters
    ----------
    law : callable
        From :func:`motor_torque_law` (gives tau_cmd; v = (r/K_M) tau_cmd),
        or, with ``voltage=True``, a student's ``law(q, qd, q_d, qd_d, qdd_d) -> v``
        for a single gear ratio (arrays of shape (n,)).
    r : float or array (B,)
        Gear ratio(s); an array runs the cases side by side (a batch).
    t_final, dt : float
        Run length and RK4 step (s).  ``dt = 5 ms`` is ample for the gains used
        (the largest errors change by less than 1e-4 relative at dt = 1 ms).
    x0 : array (2n,) or None
        Initial [q, q'] (default zero, as in Example 4.4-1).
    """
    arm = example_arm() if arm is None else arm
    motor = Motor() if motor is None else motor
    reference = example_reference() if reference is None else reference
    r = np.atleast_1d(np.asarray(r, float))
    if np.any(r <= 0) or np.any(r > 1):
        raise ValueError(f"gear ratios must be in (0, 1], got {r}")
    n, B = arm.n, r.size
    n_steps = int(round(t_final / dt))
    Mf, Nf = _numpy_dynamics(arm)
    Jr, Br = motor.joint_inertia(r), motor.joint_damping(r)
    refs = _reference_half_grid(reference, n_steps, dt, n)
    x0 = np.zeros(2 * n) if x0 is None else np.asarray(x0, float)
    y0 = np.tile(np.concatenate([x0, np.zeros(n)]), (B, 1))
    if voltage and B != 1:
        raise ValueError("a voltage law (voltage=True) runs one gear ratio at a time")

    def command(j, y, refs_j):
        q, qd, eps = y[:, :n], y[:, n:2 * n], y[:, 2 * n:]
        M, N = Mf(q), Nf(q, qd)
        if voltage:
            v = np.asarray(law(q[0], qd[0], *(x[0] for x in refs_j)), float)
            return q, qd, M, N, (motor.K_M / r[:, None]) * np.broadcast_to(v, (B, n))
        return q, qd, M, N, law(q, qd, eps, refs_j, M, N, Jr, Br)

    eye = np.eye(n)

    def rhs(j, y):
        refs_j = tuple(x[j][None, :] for x in refs)
        q, qd, M, N, tau = command(j, y, refs_j)
        A = M + Jr[:, None, None] * eye
        qdd = _solve(A, tau - Br[:, None] * qd - N)
        return np.concatenate([qd, qdd, refs_j[0] - q], axis=1)

    Y, status, last = _rk4(rhs, y0, n_steps, dt)
    t = np.arange(n_steps + 1) * dt
    K = last + 1
    grid = tuple(x[0:2 * K:2] for x in refs)                       # (K, n) on the output grid
    if voltage:
        tau = np.stack([command(2 * k, Y[k], tuple(x[k][None, :] for x in grid))[4]
                        for k in range(K)])
    else:                                                           # the law is vectorised: one call
        flat = Y[:K].reshape(K * B, 3 * n)
        Jrep, Brep = np.tile(Jr, K), np.tile(Br, K)
        refs_flat = tuple(np.repeat(x, B, axis=0) for x in grid)
        q_, qd_ = flat[:, :n], flat[:, n:2 * n]
        tau = law(q_, qd_, flat[:, 2 * n:], refs_flat, Mf(q_), Nf(q_, qd_), Jrep, Brep)
        tau = tau.reshape(K, B, n)
    V = np.full((n_steps + 1, B, n), np.nan)
    V[:K] = tau * (r[:, None] / motor.K_M)
    q, qd = Y[..., :n], Y[..., n:2 * n]
    e = refs[0][0::2][:, None, :] - q
    return MotorArmResult(t=t, r=r, q=q, qd=qd, e=e, v=V, status=status)


# ==========================================================================
# Problem 4.4-12: the arm driven through flexible shafts
# ==========================================================================
@dataclass(frozen=True)
class Shaft:
    """Motor inertia and flexible coupling of each joint (Example 3.6.1; Problem 4.4-12).

    ``J_m th_m'' + b (th_m' - q') + k (th_m - q) = u`` (motor side) and the
    link side feels ``b (th_m' - q') + k (th_m - q)`` as its joint torque.
    Our values (the book gives none): J_m = 0.1 kg m^2 (as in Problem 4.4-8),
    damping b = 0.5 N m s/rad; stiffness k is the parameter to vary.
    """

    J_m: float = 0.1
    b: float = 0.5

    def resonance(self, k, J_link):
        """Resonant frequency (rad/s) of motor + shaft + link locked at the other end:
        sqrt(k (1/J_m + 1/J_link)) -- the omega_r of (4.4.23) for this two-mass system."""
        return np.sqrt(np.asarray(k, float) * (1.0 / self.J_m + 1.0 / np.asarray(J_link, float)))


def flexible_joint_poles(k, J_link, kp=100.0, kv=20.0, sensor="motor", shaft=None):
    """Closed-loop poles of one joint of Problem 4.4-12, linearised (no gravity, fixed inertia).

    Link ``J_link q'' = k (th - q) + b (th' - q')``, motor
    ``J_m th'' = u - k (th - q) - b (th' - q')`` and the rigid CT law
    ``u = (J_link + J_m)(-k_p x - k_v x')`` with x = th (motor encoder) or
    x = q (link sensor).  Returns the 4 eigenvalues (1/s).
    """
    shaft = Shaft() if shaft is None else shaft
    Jm, b, Jt = shaft.J_m, shaft.b, shaft.J_m + J_link
    # state (q, q', th, th')
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-k / J_link, -b / J_link, k / J_link, b / J_link],
                  [0.0, 0.0, 0.0, 1.0],
                  [k / Jm, b / Jm, -k / Jm, -b / Jm]])
    gain = np.array([-Jt * kp, -Jt * kv]) / Jm
    if sensor == "motor":
        A[3, 2:] += gain
    elif sensor == "link":
        A[3, :2] += gain
    else:
        raise ValueError(f"sensor must be 'motor' or 'link', not {sensor!r}")
    return np.linalg.eigvals(A)


def simulate_flexible_arm(stiffness, kp=100.0, kv=20.0, t_final=1.5, dt=2e-3, shaft=None,
                          arm=None, reference=None, sensor="motor", return_states=False):
    """CT control designed for a rigid arm, applied through flexible shafts (Problem 4.4-12).

    The controller believes motor and link are rigidly joined and applies
    ``u = (M(x) + J_m I)(qdd_d + k_v (qd_d - x') + k_p (q_d - x)) + N(x, x')``
    at the motors, where ``x`` is what it measures: the motor angles
    (``sensor="motor"``, encoders on the motors, the usual case) or the link
    angles (``sensor="link"``).  Each value of ``stiffness`` (N m/rad, one per
    batch member) is simulated side by side from rest at q = 0, shafts relaxed.

    ``dt = 2 ms`` resolves shafts up to k = 1e4 N m/rad (omega_r ~ 330 rad/s):
    the errors change by less than 1e-4 relative at dt = 1 ms.

    Returns
    -------
    (t, e, status) : times (K,), link errors q_d - q (K, B, n), status text;
    with ``return_states`` also the states (K, B, 4n): q, q', th_m, th_m'.
    """
    if sensor not in ("motor", "link"):
        raise ValueError(f"sensor must be 'motor' or 'link', not {sensor!r}")
    arm = example_arm() if arm is None else arm
    shaft = Shaft() if shaft is None else shaft
    reference = example_reference() if reference is None else reference
    k = np.atleast_1d(np.asarray(stiffness, float))
    n, B = arm.n, k.size
    n_steps = int(round(t_final / dt))
    Mf, Nf = _numpy_dynamics(arm)
    refs = _reference_half_grid(reference, n_steps, dt, n)
    eye = np.eye(n)

    def rhs(j, y):
        q, qd, th, thd = (y[:, i * n:(i + 1) * n] for i in range(4))
        x, xd = (th, thd) if sensor == "motor" else (q, qd)
        Mx, Nx = Mf(x), Nf(x, xd)
        a = refs[2][j] + kv * (refs[1][j] - xd) + kp * (refs[0][j] - x)
        u = np.einsum("bij,bj->bi", Mx + shaft.J_m * eye, a) + Nx
        coupling = k[:, None] * (th - q) + shaft.b * (thd - qd)
        qdd = _solve(Mf(q), coupling - Nf(q, qd))
        thdd = (u - coupling) / shaft.J_m
        return np.concatenate([qd, qdd, thd, thdd], axis=1)

    Y, status, _ = _rk4(rhs, np.zeros((B, 4 * n)), n_steps, dt)
    t = np.arange(n_steps + 1) * dt
    e = refs[0][0::2][:, None, :] - Y[..., :n]
    return (t, e, status, Y) if return_states else (t, e, status)


# ==========================================================================
# Figures
# ==========================================================================
_LABELS = {"q": ("joint angle", "rad", "\\theta"), "e": ("tracking error", "rad", "e"),
           "ed": ("velocity error", "rad/s", "\\dot e"), "tau": ("torque", "N m", "\\tau")}


def _margins(fig, rows, cols, width, height, title=False):
    """Fixed margins in inches (so figures need no tight-bbox pass when displayed)."""
    fig.subplots_adjust(left=0.85 / width, right=1 - 0.15 / width, bottom=0.55 / height,
                        top=1 - (0.6 if title else 0.35) / height,
                        hspace=0.3, wspace=0.32 if cols > 1 else 0.2)


def _static_figure(rows, cols, width, height_per_row=2.4, sharex=True, title=False):
    """A pyplot-free Figure with a fixed layout (cheaper to render than constrained layout)."""
    from matplotlib.figure import Figure

    height = height_per_row * rows + 0.4
    fig = Figure(figsize=(width, height))
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    _margins(fig, rows, cols, width, height, title)
    return fig, axes


def subplots(rows=1, cols=1, width=8.0, height=2.8, **kwargs):
    """``plt.subplots`` with fixed margins in inches; returns ``(fig, ax)`` or ``(fig, axes)``.

    The notebook's figures set their margins this way so that the inline
    backend can display them without its costly tight-bounding-box pass.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=(width, height), squeeze=False, **kwargs)
    _margins(fig, rows, cols, width, height)
    return fig, (axes[0, 0] if rows == cols == 1 else axes.ravel())


def _thin(t, after=None, max_points=2500):
    """Index array selecting t >= after, thinned to at most ``max_points`` points for plotting."""
    idx = np.arange(t.size) if after is None else np.flatnonzero(t >= after)
    step = max(1, idx.size // max_points)
    return idx[::step]


def figure_runs(runs, what=("e", "tau"), title=None, width=None, after=None):
    """A grid of panels: one column per run (a dict label -> SimulationResult), one row per quantity.

    Each panel shows both joints (joint 2 red, as in the book); ``after``
    (s) restricts the time axis, e.g. to hide the start-up transient.
    Lines are thinned to 2500 points (the runs have 10^4 or more).
    """
    cols = len(runs)
    fig, axes = _static_figure(len(what), cols, width or max(6.5, min(4.2 * cols, 13.0)),
                               title=bool(title))
    for c, (label, res) in enumerate(runs.items()):
        sel = _thin(res.t, after)
        for r, key in enumerate(what):
            ax = axes[r, c]
            name, unit, sym = _LABELS[key]
            data = getattr(res, key)
            for i in range(data.shape[1]):
                ax.plot(res.t[sel], data[sel, i], color=JOINT_COLORS[i % 2], lw=1.1,
                        label=f"${sym}_{i + 1}$")
            ax.grid(True, alpha=0.3)
            if c == 0:
                ax.set_ylabel(f"{name} ({unit})")
            if r == 0:
                ax.set_title(label, fontsize=10)
            if r == len(what) - 1:
                ax.set_xlabel("time t (s)")
            if c == 0:
                ax.legend(loc="upper right", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def figure_example_441(res):
    """Joint angles, tracking errors and torques of Example 4.4-1 (cf. Figures 4.4.3-4.4.5)."""
    fig, axes = _static_figure(3, 1, 8.0, 2.2)
    axes = axes[:, 0]
    k = _thin(res.t)
    t = res.t[k]
    for i in range(2):
        axes[0].plot(t, res.q[k, i], color=JOINT_COLORS[i], label=f"$\\theta_{i + 1}$")
        axes[0].plot(t, res.q_desired[k, i], color=JOINT_COLORS[i], ls=":", lw=1,
                     label=f"$\\theta_{{{i + 1}d}}$")
        axes[1].plot(t, res.e[k, i], color=JOINT_COLORS[i], label=f"$e_{i + 1}$")
        axes[2].plot(t, res.tau[k, i], color=JOINT_COLORS[i], label=f"$\\tau_{i + 1}$")
    for ax, lab, cf in zip(axes, ("joint angle (rad)", "tracking error (rad)", "torque (N m)"),
                           ("cf. Figure 4.4.3", "cf. Figure 4.4.4", "cf. Figure 4.4.5")):
        ax.set_ylabel(lab)
        ax.set_title(cf, fontsize=9, loc="left")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    axes[-1].set_xlabel("time t (s)")
    return fig


# ==========================================================================
# Dashboards
# ==========================================================================
def routh_dashboard(t_final=10.0, dt=1e-3):
    """PID computed torque with the disturbance of Example 4.4-2 and a k_i slider (4.4.42).

    Left: the joint errors; right: the roots of ``s^3 + k_v s^2 + k_p s + k_i``
    with the imaginary axis.  Past ``k_i = k_p k_v`` the title says
    "unstable" and the errors grow.  Returns a :class:`ctlib.dashboards.Dashboard`.
    """
    from .dashboards import Dashboard

    arm, ref = example_arm(), example_reference()
    fig, axes = plots.new_figure(1, 2, width=10.0, height_per_row=3.4, sharex=False)
    ax_e, ax_r = axes
    lines = [ax_e.plot([], [], color=JOINT_COLORS[i], lw=1.1, label=f"$e_{i + 1}$")[0]
             for i in range(2)]
    ax_e.set_xlabel("time t (s)")
    ax_e.set_ylabel("tracking error (rad)")
    ax_e.grid(True, alpha=0.3)
    ax_e.legend(loc="upper left", fontsize=8)
    (roots_line,) = ax_r.plot([], [], "x", ms=9, mew=2, color="k")
    ax_r.axvline(0.0, color="tab:red", lw=1)
    ax_r.set_xlabel("Re s (1/s)")
    ax_r.set_ylabel("Im s (rad/s)")
    ax_r.grid(True, alpha=0.3)
    ax_r.set_title("roots of $s^3 + k_v s^2 + k_p s + k_i$", fontsize=9)

    def update(ki=500.0, omega_n=10.0):
        kp, kv = controllers.critical_gains(omega_n)
        res = simulate(arm, controllers.computed_torque(arm, kp, kv, ki), ref, t_final, dt=dt,
                       tau_d=[1.0, 1.0])
        for i, line in enumerate(lines):
            line.set_data(res.t, res.e[:, i])
        ax_e.relim()
        ax_e.autoscale_view()
        roots = np.roots([1.0, kv, kp, ki])
        roots_line.set_data(roots.real, roots.imag)
        span = max(np.abs(roots).max() * 1.15, 1.0)
        ax_r.set_xlim(-span, 0.35 * span)
        ax_r.set_ylim(-0.8 * span, 0.8 * span)
        bound = kp * kv
        if ki < bound:
            verdict = f"stable: k_i = {ki:g} < k_p k_v = {bound:g}"
        elif ki == bound:
            verdict = f"marginal: k_i = k_p k_v = {bound:g} (roots on the imaginary axis)"
        else:
            verdict = f"unstable: k_i = {ki:g} > k_p k_v = {bound:g}"
        color = "tab:green" if ki < bound else "tab:red"
        ax_e.set_title(verdict, color=color, fontsize=10)
        growth = res.max_error(res.t[-1] - 1.0) / max(res.max_error(1.0), 1e-300)
        status = "" if res.ok else f"; {res.status}"
        return (f"{verdict}; largest root real part {roots.real.max():+.3g} 1/s; "
                f"max |e| in the last second {res.max_error(res.t[-1] - 1.0):.3g} rad "
                f"({growth:.3g} x the max after 1 s){status}")

    return Dashboard(update, fig, ki=(500.0, 0.0, 4000.0, 50.0),
                     omega_n=(10.0, 4.0, 20.0, 1.0))


#: The controllers of the head-to-head dashboard (Table 4.4.1), by dropdown label.
HEAD_TO_HEAD = ("PD CT", "PID CT", "approximate CT", "PD-gravity", "classical PD",
                "classical PID")
#: The approximate CT of the dashboard refreshes M_hat, N_hat only every this many 1 ms samples.
APPROX_INNER_EVERY = 50
#: Torque-limit slider value meaning "no limit".
NO_LIMIT = 200.0
#: Joint 1's inertia along Example 4.4-1, M_11 = 3 + 2 cos(theta_2) at theta_2 = 0.1 rad: the J
#: of the classical Routh condition (4.4.62) (with B = 0 and no gear).
J_CLASSICAL = 3.0 + 2.0 * math.cos(0.1)


def head_to_head_run(controller="PD CT", omega_n=10.0, ki=500.0, payload=0.0, friction=False,
                     disturbance=0.0, torque_limit=NO_LIMIT, t_final=10.0, dt=1e-3):
    """One run of the head-to-head comparison; returns ``(result, controller object)``.

    The plant is the arm of Example 4.4-1 carrying ``payload`` kg more at its
    tip (m2 = 1 + payload) that no controller knows about, with the friction
    of Problem 4.4-6 (v = k = 0.1) when ``friction``, a constant disturbance
    of ``disturbance`` N m on each joint and torque limits ``torque_limit``
    (>= 200 N m: none).  The controllers' model is the nominal arm (m2 = 1 kg,
    no friction).  "approximate CT" is PD computed torque whose M_hat, N_hat
    are refreshed only every 50 ms (outer loop at 1 kHz): the book's second
    reason for (4.4.43), saving the computation of M and N.
    """
    if controller not in HEAD_TO_HEAD:
        raise ValueError(f"controller must be one of {HEAD_TO_HEAD}, not {controller!r}")
    model = example_arm()
    f = 0.1 if friction else 0.0
    plant = model.with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)
    kp, kv = controllers.critical_gains(omega_n)
    C = controllers
    ctl = {"PD CT": lambda: C.computed_torque(model, kp, kv),
           "PID CT": lambda: C.computed_torque(model, kp, kv, ki),
           "approximate CT": lambda: C.digital_computed_torque(
               model, kp, kv, inner_every=APPROX_INNER_EVERY),
           "PD-gravity": lambda: C.pd_gravity(model, kp, kv),
           "classical PD": lambda: C.independent_joint(kp, kv),
           "classical PID": lambda: C.independent_joint(kp, kv, ki)}[controller]()
    tau_max = None if torque_limit >= NO_LIMIT else torque_limit
    res = simulate(plant, ctl, example_reference(), t_final, dt=dt,
                   Ts=dt if ctl.digital else None,
                   tau_d=[disturbance, disturbance] if disturbance else None, tau_max=tau_max)
    return res, ctl


def head_to_head_dashboard(t_final=10.0, dt=1e-3):
    """The controllers of Table 4.4.1 side by side on Example 4.4-1 (see :func:`head_to_head_run`).

    One figure (errors and torques of both joints); a dropdown over
    :data:`HEAD_TO_HEAD` and sliders for omega_n (critical damping,
    k_p = omega_n^2, k_v = 2 omega_n), k_i, payload, friction, disturbance
    and torque limit.  The text gives max |e|, RMS e after 2 s and the peak
    torque, and flags k_i > k_p k_v or a diverged run.
    """
    from .dashboards import Dashboard

    fig, axes = plots.new_figure(2, 1, width=9.0, height_per_row=2.8)
    lines = []
    for ax, key in zip(axes, ("e", "tau")):
        name, unit, sym = _LABELS[key]
        lines.append([ax.plot([], [], color=JOINT_COLORS[i], lw=1.1,
                              label=f"${sym}_{i + 1}$")[0] for i in range(2)])
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    limit_lines = [axes[1].axhline(s * NO_LIMIT, color="0.5", ls="--", lw=0.8, visible=False)
                   for s in (1, -1)]
    axes[1].set_xlabel("time t (s)")

    def update(controller="PD CT", omega_n=10.0, ki=500.0, payload=0.0, friction=False,
               disturbance=0.0, torque_limit=NO_LIMIT):
        res, ctl = head_to_head_run(controller, omega_n, ki, payload, friction, disturbance,
                                    torque_limit, t_final, dt)
        for ax, key, pair in zip(axes, ("e", "tau"), lines):
            data = getattr(res, key)
            for i, line in enumerate(pair):
                line.set_data(res.t, data[:, i])
            ax.relim()
            ax.autoscale_view()
        axes[0].set_xlim(0.0, t_final)
        for s, line in zip((1, -1), limit_lines):
            line.set_visible(torque_limit < NO_LIMIT)
            line.set_ydata([s * torque_limit] * 2)
        kp, kv = controllers.critical_gains(omega_n)
        notes = []
        if controller == "PID CT" and ki >= kp * kv:
            notes.append(f"unstable: k_i = {ki:g} >= k_p k_v = {kp * kv:g} (Routh, 4.4.42)")
        if controller == "classical PID" and ki >= kp * kv / J_CLASSICAL:
            notes.append(f"unstable by Routh (4.4.62) with J = M_11 = {J_CLASSICAL:.3g} kg m^2: "
                         f"k_i = {ki:g} >= k_v k_p / J = {kp * kv / J_CLASSICAL:.4g}")
        if not res.ok:
            notes.append(res.status)
        head = f"{controller}, omega_n = {omega_n:g} rad/s (k_p = {kp:g}, k_v = {kv:g})"
        if "PID" in controller:
            head += f", k_i = {ki:g}"
        axes[0].set_title(head if not notes else "; ".join(notes), fontsize=9,
                          color="tab:red" if notes else "black")
        after = min(2.0, res.t[-1])
        text = (f"{head}: max |e| = {res.max_error():.3g} rad, max |e| (t >= 2 s) = "
                f"{res.max_error(after):.3g} rad, RMS e (t >= 2 s) = {res.rms_error(after):.3g} "
                f"rad, peak |tau| = {res.peak_torque():.3g} N m")
        return text + ("".join(f"\n⚠ {n}" for n in notes))

    return Dashboard(update, fig, controller=list(HEAD_TO_HEAD),
                     omega_n=(10.0, 2.0, 60.0, 1.0), ki=(500.0, 0.0, 5000.0, 50.0),
                     payload=(0.0, 0.0, 3.0, 0.1), friction=False,
                     disturbance=(0.0, 0.0, 5.0, 0.1), torque_limit=(NO_LIMIT, 5.0, NO_LIMIT, 5.0))


# ==========================================================================
# Exercise checks
# ==========================================================================
_ALIASES = {"k_p": "kp", "kp": "kp", "K_p": "kp", "k_v": "kv", "kv": "kv", "K_v": "kv",
            "k_i": "ki", "ki": "ki", "K_i": "ki", "s": "s", "J": "J", "B": "B"}


def _not_done(title, what):
    c = Checklist(title)
    c.check(False, "", f"not done yet: {what}")
    return c.done()


def _by_name(expr, allowed):
    """Replace the free symbols of a sympy expression by canonical ones, by name."""
    sp = _sympy()
    expr = sp.sympify(expr)
    canon = {name: sp.Symbol(name, positive=True) for name in set(_ALIASES.values())}
    subs, unknown = {}, []
    for sym in expr.free_symbols:
        key = _ALIASES.get(sym.name)
        if key is None or key not in allowed:
            unknown.append(sym.name)
        else:
            subs[sym] = canon[key]
    return expr.xreplace(subs), sorted(unknown), canon


def _sup_numeric(kp, kv, derivative):
    w = np.concatenate([[0.0], np.logspace(-3, 4, 40001)]) * math.sqrt(kp)
    h = (1j * w) ** derivative / ((1j * w) ** 2 + kv * 1j * w + kp)
    return float(np.abs(h).max())


def check_4_4_1(sup_H=None, sup_sH=None):
    """Problem 4.4-1: sup |H(jw)| and sup |jw H(jw)| for critical damping, as expressions.

    Give sympy expressions (or numbers-valued functions ``f(kp, kv)``) in
    ``k_p`` and/or ``k_v``; they are compared with a dense frequency sweep
    at several critically damped gain pairs (k_v = 2 sqrt(k_p)).
    """
    title = "Problem 4.4-1"
    if sup_H is None or sup_sH is None:
        return _not_done(title, "give sup_H and sup_sH as expressions in k_p, k_v")
    c = Checklist(title)
    for name, expr, deriv, right in (("sup|H|", sup_H, 0, "1/k_p"), ("sup|jwH|", sup_sH, 1, "1/k_v")):
        if callable(expr) and not hasattr(expr, "free_symbols"):
            f = expr
            unknown = []
        else:
            sexpr, unknown, canon = _by_name(expr, {"kp", "kv"})
            if not unknown:
                sp = _sympy()
                f = sp.lambdify((canon["kp"], canon["kv"]), sexpr, "math")
        if unknown:
            c.check(False, "", f"{name}: unknown symbol(s) {unknown}; use k_p and k_v only "
                               "(a supremum over omega no longer depends on omega)")
            continue
        bad = []
        for kp in (4.0, 100.0, 2500.0):
            kv = 2 * math.sqrt(kp)
            got, want = float(f(kp, kv)), _sup_numeric(kp, kv, deriv)
            if not math.isclose(got, want, rel_tol=1e-4):
                bad.append(f"k_p = {kp:g}: yours {got:.6g}, the Bode peak is {want:.6g}")
        c.check(not bad, f"{name} = {right} at critical damping", f"{name}: " + "; ".join(bad))
    return c.done()


def check_4_4_2(answer=None):
    """Problem 4.4-2: an underdamped run of Example 4.4-1.

    ``answer = dict(zeta=..., min_e2=...)``: the damping ratio you used with
    omega_n = 10 rad/s (k_p = 100, k_v = 20 zeta) and the most negative value
    of e_2 you measured.  From the assumed start e_2(0) = 0.1 rad,
    e_2'(0) = 0, the free response of (4.4.15) undershoots to
    ``-0.1 exp(-zeta pi / sqrt(1 - zeta^2))``.
    """
    title = "Problem 4.4-2"
    if answer is None:
        return _not_done(title, "set answer = dict(zeta=..., min_e2=...)")
    c = Checklist(title)
    zeta = float(answer.get("zeta", float("nan")))
    min_e2 = float(answer.get("min_e2", float("nan")))
    if not c.check(0 < zeta < 1, f"zeta = {zeta:g} is underdamped",
                   f"zeta = {zeta:g} is not underdamped: choose 0 < zeta < 1"):
        return c.done()
    want = -0.1 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    c.check(min_e2 < 0, "e_2 overshoots zero (it goes negative)",
            f"min e_2 = {min_e2:.4g} should be negative: an underdamped error overshoots zero")
    c.check(math.isclose(min_e2, want, rel_tol=0.02, abs_tol=2e-4),
            f"min e_2 = {min_e2:.4g} rad matches -0.1 exp(-zeta pi/sqrt(1-zeta^2)) = {want:.4g}",
            f"min e_2 = {min_e2:.4g} rad, but the second-order error system gives {want:.4g}: "
            "use k_v = 2 zeta omega_n with omega_n = 10 and start from q(0) = q'(0) = 0")
    return c.done()


def check_4_4_3(delta1=None, ki_max=None):
    """Problem 4.4-3: the PID characteristic polynomial (4.4.61) and the Routh bound (4.4.62).

    ``delta1``: Delta_1(s) as a sympy expression in s, J, B, k_p, k_v, k_i;
    ``ki_max``: the largest stable k_i (an expression, or the inequality
    ``k_i < ...``).
    """
    sp = _sympy()
    title = "Problem 4.4-3"
    if delta1 is None or ki_max is None:
        return _not_done(title, "give delta1 (a polynomial in s) and ki_max")
    c = Checklist(title)
    allowed = {"s", "J", "B", "kp", "kv", "ki"}
    tf = classical_transfer_functions(integral=True)
    ref = tf["Delta"].xreplace({tf[k]: sp.Symbol(n, positive=True) for k, n in
                                (("s", "s"), ("J", "J"), ("B", "B"), ("kp", "kp"),
                                 ("kv", "kv"), ("ki", "ki"))})
    mine, unknown, canon = _by_name(delta1, allowed)
    if c.check(not unknown, "Delta_1 uses s, J, B, k_p, k_v, k_i",
               f"Delta_1 has unknown symbol(s) {unknown}"):
        ratio = sp.simplify(mine / ref)
        c.check(ratio != 0 and canon["s"] not in ratio.free_symbols,
                "Delta_1(s) = J s^3 + (B + k_v) s^2 + k_p s + k_i (up to a constant factor)",
                f"Delta_1 = {sp.expand(mine)} is not proportional to {ref}")
    if isinstance(ki_max, sp.core.relational.Relational):
        ki_max = ki_max.rhs if _by_name(ki_max.lhs, allowed)[0] == canon["ki"] else ki_max.lhs
    bound, unknown, canon = _by_name(ki_max, allowed)
    want = (canon["B"] + canon["kv"]) * canon["kp"] / canon["J"]
    if c.check(not unknown, "the bound uses J, B, k_p, k_v", f"the bound has unknown symbol(s) {unknown}"):
        c.check(sp.simplify(bound - want) == 0, "k_i < (B + k_v) k_p / J (Routh)",
                f"your bound {bound} differs from the Routh condition {want}")
    return c.done()


def _payload_run(omega_n, ki=0.0):
    arm = example_arm()
    kp, kv = controllers.critical_gains(omega_n)
    return simulate(arm, controllers.computed_torque(arm, kp, kv, ki), example_reference(), 10.0,
                    plant_changes=[(5.0, {"m2": 2.0})])


def _friction_run(omega_n, ki=0.0):
    plant = arms.two_link_planar(fv=0.1, fd=0.1)
    model = plant.with_params(fv1=0, fv2=0, fd1=0, fd2=0)
    kp, kv = controllers.critical_gains(omega_n)
    return simulate(plant, controllers.computed_torque(model, kp, kv, ki), example_reference(), 10.0)


def _numbers(c, answer, measure, label, rel=0.03):
    """Compare {key: number} with measure(key); returns the measured values."""
    measured = {}
    for key, value in answer.items():
        want = measure(key)
        measured[key] = want
        c.check(math.isclose(float(value), want, rel_tol=rel, abs_tol=1e-6),
                f"{label(key)}: {float(value):.4g} (we measure {want:.4g})",
                f"{label(key)}: yours {float(value):.4g}, we measure {want:.4g}")
    return measured


def _split(answer, flag):
    answer = dict(answer)
    verdict = answer.pop(flag, None)
    return answer, verdict


def check_4_4_4(answer=None):
    """Problem 4.4-4: PD CT when m2 becomes 2 kg at t = 5 s (the controller keeps m2 = 1 kg).

    ``answer = {10: max|e| for 5 <= t <= 10 at omega_n = 10, 25: ..., ...,
    "larger_gains_help": True/False}`` (at least two omega_n values).
    """
    title = "Problem 4.4-4"
    if answer is None:
        return _not_done(title, "fill in {omega_n: max |e| after 5 s, ..., 'larger_gains_help': ...}")
    c = Checklist(title)
    values, verdict = _split(answer, "larger_gains_help")
    if not c.check(len(values) >= 2, "at least two omega_n values", "try at least two values of omega_n"):
        return c.done()
    meas = _numbers(c, values, lambda w: _payload_run(float(w)).max_error(5.0),
                    lambda w: f"omega_n = {w:g}: max |e| for t >= 5 s")
    ws = sorted(meas)
    truth = all(meas[a] > meas[b] for a, b in zip(ws, ws[1:]))
    c.check(verdict is truth, f"larger gains {'do' if truth else 'do not'} help",
            f"'larger_gains_help' should be {truth}: look at how the error changes with omega_n")
    return c.done()


def check_4_4_5(answer=None):
    """Problem 4.4-5: PD vs PID CT (omega_n = 10, k_i = 500) with the payload of Problem 4.4-4.

    ``answer = {"PD": max|e| for 8 <= t <= 10, "PID": the same with k_i = 500,
    "integral_helps": True/False}``.
    """
    title = "Problem 4.4-5"
    if answer is None:
        return _not_done(title, "fill in {'PD': ..., 'PID': ..., 'integral_helps': ...}")
    c = Checklist(title)
    values, verdict = _split(answer, "integral_helps")
    missing = {"PD", "PID"} - set(values)
    if not c.check(not missing, "PD and PID values given", f"missing {sorted(missing)}"):
        return c.done()
    meas = _numbers(c, values, lambda k: _payload_run(10.0, 500.0 if k == "PID" else 0.0).max_error(8.0),
                    lambda k: f"{k}: max |e| for t >= 8 s")
    truth = meas["PID"] < 0.5 * meas["PD"]
    c.check(verdict is truth, f"the integral term {'helps' if truth else 'does not help'} "
            "(it removes the constant part: the payload's extra gravity)",
            f"'integral_helps' should be {truth}")
    return c.done()


def check_4_4_6(answer=None):
    """Problem 4.4-6: PD CT on the arm with friction v = k = 0.1 that the controller ignores.

    ``answer = {omega_n: max|e| for 2 <= t <= 10, ..., "larger_gains_help": ...}``.
    """
    title = "Problem 4.4-6"
    if answer is None:
        return _not_done(title, "fill in {omega_n: max |e| after 2 s, ..., 'larger_gains_help': ...}")
    c = Checklist(title)
    values, verdict = _split(answer, "larger_gains_help")
    if not c.check(len(values) >= 2, "at least two omega_n values", "try at least two values of omega_n"):
        return c.done()
    meas = _numbers(c, values, lambda w: _friction_run(float(w)).max_error(2.0),
                    lambda w: f"omega_n = {w:g}: max |e| for t >= 2 s")
    ws = sorted(meas)
    truth = all(meas[a] > meas[b] for a, b in zip(ws, ws[1:]))
    c.check(verdict is truth, f"larger gains {'do' if truth else 'do not'} help",
            f"'larger_gains_help' should be {truth}")
    return c.done()


def check_4_4_7(answer=None):
    """Problem 4.4-7: PID (k_i = 500) vs PD CT, omega_n = 10, with the friction of Problem 4.4-6.

    ``answer = {"PD": max|e| for t >= 2 s, "PID": ..., "integral_removes_it": True/False}``:
    does the integral term remove the friction error the way it removed the
    constant disturbance of Example 4.4-2 (to under a tenth)?
    """
    title = "Problem 4.4-7"
    if answer is None:
        return _not_done(title, "fill in {'PD': ..., 'PID': ..., 'integral_removes_it': ...}")
    c = Checklist(title)
    values, verdict = _split(answer, "integral_removes_it")
    missing = {"PD", "PID"} - set(values)
    if not c.check(not missing, "PD and PID values given", f"missing {sorted(missing)}"):
        return c.done()
    meas = _numbers(c, values, lambda k: _friction_run(10.0, 500.0 if k == "PID" else 0.0).max_error(2.0),
                    lambda k: f"{k}: max |e| for t >= 2 s")
    truth = meas["PID"] < 0.1 * meas["PD"]
    c.check(verdict is truth,
            f"the integral term {'removes' if truth else 'does not remove'} the friction error: "
            "friction changes sign with the velocity, so its average is nearly zero",
            f"'integral_removes_it' should be {truth}: compare the two numbers")
    return c.done()


#: Gear ratios, gains and horizon of the actuator Problems 4.4-8..11.
ACTUATOR_CASE = dict(kp=100.0, kv=20.0, t_final=2.0, after=1.0)


def _exact_voltage(q, qd, q_d, qd_d, qdd_d, r=0.1, kp=100.0, kv=20.0, motor=None, variant="exact"):
    motor = Motor() if motor is None else motor
    Mf, Nf = _numpy_dynamics(example_arm())
    M, N = Mf(q[None]), Nf(q[None], qd[None])
    law = motor_torque_law(variant, kp, kv)
    tau = law(q[None], qd[None], np.zeros((1, 2)), (q_d[None], qd_d[None], qdd_d[None]), M, N,
              np.atleast_1d(motor.joint_inertia(r)), np.atleast_1d(motor.joint_damping(r)))
    return (r / motor.K_M) * tau[0]


def check_4_4_8(law=None, r=0.1):
    """Problem 4.4-8: exact CT in armature voltages for the arm with motors (k_p = 100, k_v = 20).

    ``law(q, qd, q_d, qd_d, qdd_d) -> v`` (arrays (2,), volts) for gear ratio
    ``r`` and the :class:`Motor` constants.  Checked at random states
    against the exact law and by simulation: the error must die out as in
    Example 4.4-1 (below 1e-4 rad after 1 s).
    """
    title = "Problem 4.4-8"
    if law is None:
        return _not_done(title, "write law(q, qd, q_d, qd_d, qdd_d) returning the voltages v")
    c = Checklist(title)
    rng = np.random.default_rng(44)
    worst, hint = 0.0, ""
    hints = {"arm only": "you left out the motor terms J_m/r^2 and B/r^2",
             "motor only": "you left out the arm's M(q) and N(q, q')"}
    for _ in range(5):
        q, qd, q_d, qd_d, qdd_d = rng.uniform(-1, 1, (5, 2))
        want = _exact_voltage(q, qd, q_d, qd_d, qdd_d, r)
        got = np.asarray(law(q, qd, q_d, qd_d, qdd_d), float)
        err = float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-9))
        if err > worst:
            worst = err
            for variant, text in hints.items():
                if np.allclose(got, _exact_voltage(q, qd, q_d, qd_d, qdd_d, r, variant=variant),
                               rtol=1e-6):
                    hint = text
            if not hint and np.allclose(got * r, want, rtol=1e-6):
                hint = "your voltage is 1/r times too large: v = (r / K_M) tau"
            if not hint and np.allclose(got, want * r * r, rtol=1e-6):
                hint = "the motor terms are seen at the joint as J_m/r^2 and B/r^2"
    c.check(worst < 1e-6, "v equals the exact CT voltage at random states",
            f"v differs from the exact CT voltage (relative error {worst:.3g})"
            + (f": {hint}" if hint else ""))
    res = simulate_motor_arm(law, r=r, voltage=True, t_final=1.2)
    err = float(res.max_error(1.0)[0])
    c.check(err < 1e-4, f"the error dies out: max |e| for t >= 1 s is {err:.2g} rad",
            f"the error does not die out: max |e| for t >= 1 s is {err:.3g} rad"
            + ("" if res.status == "ok" else f" ({res.status})"))
    return c.done()


_GEAR_CACHE = {}


def gear_study(kind, ratios, kp=100.0, kv=20.0, ki=0.0):
    """max |e| for 1 <= t <= 2 s of the arm with motors under ``motor_torque_law(kind, ...)``.

    One batch run over the gear ratios (Problems 4.4-9..11); returns
    ``{r: max |e|}``.  Results are remembered, so a check after a solution is free.
    """
    return gear_studies([(kind, kp, kv, ki)], ratios)[(kind, float(kp), float(kv), float(ki))]


def gear_studies(specs, ratios):
    """:func:`gear_study` for several laws ``(kind, kp, kv, ki)`` in one batch run.

    Returns ``{(kind, kp, kv, ki): {r: max |e|}}``.
    """
    ratios = tuple(float(r) for r in ratios)
    specs = [(k, float(kp), float(kv), float(ki)) for k, kp, kv, ki in specs]
    todo = [sp_ for sp_ in specs if (sp_, ratios) not in _GEAR_CACHE]
    if todo:
        laws = [motor_torque_law(*sp_) for sp_ in todo]
        R = len(ratios)

        def law(q, qd, eps, ref, M, N, Jr, Br):          # each law on its block of rows
            out = np.empty_like(q)
            for j, f in enumerate(laws):
                rows = slice(j * R, (j + 1) * R) if q.shape[0] == R * len(laws) else None
                if rows is None:                          # the output pass: K*B rows, interleaved
                    rows = np.flatnonzero((np.arange(q.shape[0]) % (R * len(laws))) // R == j)
                ref_j = tuple(x if x.shape[0] == 1 else x[rows] for x in ref)
                out[rows] = f(q[rows], qd[rows], eps[rows], ref_j, M[rows], N[rows], Jr[rows],
                              Br[rows])
            return out

        res = simulate_motor_arm(law, r=np.tile(ratios, len(todo)), t_final=ACTUATOR_CASE["t_final"])
        errs = res.max_error(ACTUATOR_CASE["after"])
        for j, sp_ in enumerate(todo):
            _GEAR_CACHE[(sp_, ratios)] = dict(zip(ratios, (float(x) for x in errs[j * R:(j + 1) * R])))
    return {sp_: dict(_GEAR_CACHE[(sp_, ratios)]) for sp_ in specs}


def _motor_errors(kind, ratios, kp=100.0, kv=20.0, ki=0.0):
    return gear_study(kind, ratios, kp, kv, ki)


def _gear_check(title, answer, kind, flag, expect_increasing, ki=0.0, kp=100.0, kv=20.0):
    if answer is None:
        return _not_done(title, f"fill in {{r: max |e| for t >= 1 s, ..., {flag!r}: ...}}")
    c = Checklist(title)
    values, verdict = _split(answer, flag)
    values = {float(r): v for r, v in values.items()}
    if not c.check(len(values) >= 2, "at least two gear ratios", "try at least two gear ratios"):
        return c.done()
    ratios = sorted(values)
    meas = _motor_errors(kind, ratios, kp, kv, ki)
    for r in ratios:
        value = float(values[r])
        c.check(math.isclose(value, meas[r], rel_tol=0.03, abs_tol=1e-6),
                f"r = {r:g}: max |e| = {value:.4g} rad (we measure {meas[r]:.4g})",
                f"r = {r:g}: yours {value:.4g}, we measure {meas[r]:.4g} "
                f"(t_final = 2 s, error after 1 s, k_p = {kp:g}, k_v = {kv:g})")
    errs = [meas[r] for r in ratios]                      # increasing r
    worse_small_r = all(a > b for a, b in zip(errs, errs[1:]))
    truth = worse_small_r if expect_increasing else all(a < b for a, b in zip(errs, errs[1:]))
    c.check(verdict is truth, f"{flag} is {truth}", f"{flag!r} should be {truth}")
    return c.done()


def check_4_4_9(answer=None):
    """Problem 4.4-9: CT designed on the arm alone, run on arm plus motors.

    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "worse_as_r_decreases": True/False}``.
    """
    return _gear_check("Problem 4.4-9", answer, "arm only", "worse_as_r_decreases", True)


def check_4_4_10(answer=None):
    """Problem 4.4-10: CT designed on the motors alone, run on arm plus motors.

    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "better_as_r_decreases": True/False}``.
    """
    return _gear_check("Problem 4.4-10", answer, "motor only", "better_as_r_decreases", False)


def check_4_4_11(answer=None):
    """Problem 4.4-11: classical PID designed on the motor model, run on arm plus motors.

    Gains placed for ``J (s^3 + k_v s^2 + k_p s + k_i)`` with the outer-loop
    numbers of Problem 4.4-10 (k_p = 100, k_v = 20) and k_i = 500
    (``motor_torque_law("classical", 100, 20, 500)``).
    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "better_as_r_decreases": True/False}``.
    """
    return _gear_check("Problem 4.4-11", answer, "classical", "better_as_r_decreases", False,
                       ki=500.0)


_FLEX_CACHE = {}


def flexible_study(ks):
    """Mean of e_1 over 1 <= t <= 1.5 s for rigid CT through shafts of stiffness ``ks``.

    Motor encoders (Problem 4.4-12); one batch run, remembered.  Returns ``{k: mean e_1}``.
    """
    key = tuple(float(k) for k in ks)
    if key not in _FLEX_CACHE:
        t, e, _ = simulate_flexible_arm(key)
        _FLEX_CACHE[key] = dict(zip(key, (float(x) for x in e[t >= 1.0, :, 0].mean(axis=0))))
    return dict(_FLEX_CACHE[key])


def check_4_4_12(answer=None):
    """Problem 4.4-12: rigid CT (omega_n = 10) through flexible shafts, motor encoders.

    ``answer = {k: mean of e_1 over 1 <= t <= 1.5 s, ..., "link_sensing_stable": True/False}``
    for at least two shaft stiffnesses k (N m/rad), and whether the same
    controller is stable when it measures the link angles instead (judged
    from :func:`flexible_joint_poles` for joint 2, J_link = 1 kg m^2, at your stiffest shaft).
    The mean error should be close to the shaft's twist under gravity,
    G_1(0, 0) / k = 29.4 N m / k.
    """
    title = "Problem 4.4-12"
    if answer is None:
        return _not_done(title, "fill in {k: mean e_1 over 1..1.5 s, ..., 'link_sensing_stable': ...}")
    c = Checklist(title)
    values, verdict = _split(answer, "link_sensing_stable")
    values = {float(k): v for k, v in values.items()}
    if not c.check(len(values) >= 2, "at least two stiffnesses", "try at least two stiffnesses"):
        return c.done()
    ks = sorted(values)
    meas = flexible_study(ks)
    g1 = float(example_arm().G(np.zeros(2))[0])
    for k in ks:
        value = float(values[k])
        c.check(math.isclose(value, meas[k], rel_tol=0.03, abs_tol=1e-6),
                f"k = {k:g}: mean e_1 = {value:.4g} rad (we measure {meas[k]:.4g}); "
                f"k e_1 = {k * value:.3g} N m vs G_1 = {g1:.3g} N m",
                f"k = {k:g}: yours {value:.4g}, we measure {meas[k]:.4g} (mean of e_1 for t >= 1 s)")
    truth = bool(flexible_joint_poles(ks[-1], 1.0, sensor="link").real.max() < 0)
    c.check(verdict is truth, f"with link sensing the loop is {'stable' if truth else 'unstable'}",
            f"'link_sensing_stable' should be {truth}: look at flexible_joint_poles(..., sensor='link')")
    return c.done()


_POLAR_NAMES = ("q1", "q2", "qd1", "qd2", "qdd_d1", "qdd_d2", "m1", "m2", "m2_hat", "g",
                "fv1", "fv2", "fd1", "fd2")


def _polar_numeric(case, values):
    """(Delta, d) of Problem 4.4-13 evaluated numerically at ``values`` (by symbol name)."""
    pm = polar_arm_model()

    def num(expr):
        return _evaluate(expr, values)

    M, N, G, V = (num(pm[k]) for k in ("M", "N", "G", "V"))
    qdd_d = np.array([values["qdd_d1"], values["qdd_d2"]])
    if case == "a":
        M_hat, N_hat = M, V + G
    elif case == "b":
        swapped = dict(values, m2=values["m2_hat"])
        M_hat = _evaluate(pm["M"], swapped)
        N_hat = _evaluate(pm["N"], swapped)
    elif case == "c":
        M_hat, N_hat = np.eye(2), G - qdd_d
    elif case == "d":
        M_hat, N_hat = np.eye(2), -qdd_d
    else:
        raise ValueError(f"case must be 'a', 'b', 'c' or 'd', not {case!r}")
    Minv = np.linalg.inv(M)
    Delta = np.eye(2) - Minv @ M_hat
    d = Delta @ qdd_d + Minv @ (N - N_hat)
    return Delta, d


def _evaluate(expr, values):
    """A sympy matrix/expression as a float array, its symbols replaced by name (sgn -> sign)."""
    sp = _sympy()
    expr = sp.Matrix(expr) if not isinstance(expr, sp.MatrixBase) else expr
    subs = {}
    for sym in expr.free_symbols:
        if sym.name not in values:
            raise KeyError(sym.name)
        subs[sym] = values[sym.name]
    out = expr.xreplace(subs)
    out = out.replace(lambda x: isinstance(x, sp.core.function.AppliedUndef) and x.func.__name__ == "sgn",
                      lambda x: sp.sign(x.args[0]))
    arr = np.array(out.evalf(), dtype=float)
    return arr.reshape(arr.shape[0]) if arr.ndim == 2 and arr.shape[1] == 1 else arr


def check_4_4_13(case=None, Delta=None, d=None):
    """Problem 4.4-13: the error system (4.4.44) of the polar arm, case "a", "b", "c" or "d".

    ``Delta`` (2 x 2) and ``d`` (2 x 1) are sympy matrices built from
    :func:`polar_arm_model` (tau_d = 0).  They are compared numerically at
    random values of every symbol, so any algebraically equal form passes.
    """
    sp = _sympy()
    title = f"Problem 4.4-13 ({case})" if case else "Problem 4.4-13"
    if case is None or Delta is None or d is None:
        return _not_done(title, "give the case and your Delta and d")
    c = Checklist(title)
    if not c.check(case in ("a", "b", "c", "d"), f"case {case!r}",
                   f"case must be 'a', 'b', 'c' or 'd', not {case!r}"):
        return c.done()
    rng = np.random.default_rng(413)
    points = []
    for _ in range(3):
        v = dict(zip(_POLAR_NAMES, rng.uniform(0.3, 2.0, len(_POLAR_NAMES))))
        for name in ("q1", "qd1", "qd2", "qdd_d1", "qdd_d2"):
            v[name] *= rng.choice([-1.0, 1.0])
        points.append(v)
    for name, got, k, shape in (("Delta", Delta, 0, (2, 2)), ("d", d, 1, (2, 1))):
        got = sp.Matrix(got)
        if not c.check(got.shape == shape, f"{name} has shape {shape}",
                       f"{name} should have shape {shape}, not {got.shape}"):
            continue
        try:
            wrong = set()
            for v in points:
                mine = _evaluate(got, v).reshape(shape)
                want = _polar_numeric(case, v)[k].reshape(shape)
                wrong |= {f"[{i}, {j}]" for i in range(shape[0]) for j in range(shape[1])
                          if not math.isclose(mine[i, j], want[i, j], rel_tol=1e-9, abs_tol=1e-12)}
        except KeyError as exc:
            c.check(False, "", f"{name} uses an unknown symbol {exc.args[0]!r}; use the symbols "
                               f"of s44.polar_arm_model(): {', '.join(_POLAR_NAMES)}")
            continue
        except (TypeError, ValueError) as exc:
            c.check(False, "", f"{name} could not be evaluated to numbers ({exc})")
            continue
        hint = "" if not wrong else (f"{name} differs in entries {', '.join(sorted(wrong))}; "
                                     f"expected {polar_error_dynamics(case)[k].tolist()}")
        c.check(not wrong, f"{name} is right", hint)
    return c.done()
