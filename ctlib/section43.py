# ctlib/section43.py - numerical experiments, dashboards and exercise checks for notebook 4.3 (simulation)
"""Helpers for the notebook ``4.3-simulation.ipynb`` (Section 4.3).

The simulator itself is :func:`ctlib.simulate` (the book's TRESP); this
module holds the experiments the notebook runs on it and the two small
systems of the Problems:

* the implicit state-space form (4.3.3)-(4.3.4) in sympy
  (:func:`implicit_state_space`);
* conditioning of M(q) and solving (4.3.5) versus inverting M
  (:func:`condition_numbers`, :func:`solve_vs_inverse`,
  :func:`time_solve_vs_inverse`);
* Runge-Kutta: one readable step (:func:`rk4_step`), a small fixed-step
  integrator (:func:`rk4`), the error against the step size
  (:func:`step_size_errors`) and the energy drift of the free arm
  (:func:`energy_drift`);
* the digital loop of Figure 4.3.3 with sliders for T and T_R
  (:func:`digital_loop`);
* Problem 4.3-1, the motor with a flexible coupling shaft
  (:data:`FLEX`, :func:`flexible_coupling_matrices`,
  :func:`flexible_coupling_exact`, :func:`check_4_3_1`);
* Problem 4.3-2, the Van der Pol oscillator (:func:`van_der_pol`,
  :func:`limit_cycle`, :func:`van_der_pol_dashboard`, :func:`check_4_3_2`).
"""
from __future__ import annotations

import math
import time

import numpy as np
from matplotlib.figure import Figure

from . import controllers, paths
from .exercises import Checklist
from .plots import new_figure
from .simulate import simulate

__all__ = [
    "implicit_state_space",
    "condition_numbers",
    "solve_vs_inverse",
    "time_solve_vs_inverse",
    "rk4_step",
    "rk4",
    "step_size_errors",
    "energy_drift",
    "digital_loop",
    "FLEX",
    "flexible_coupling_matrices",
    "flexible_coupling_rhs",
    "flexible_coupling_exact",
    "twist_frequency",
    "van_der_pol",
    "limit_cycle",
    "averaged_amplitude",
    "van_der_pol_dashboard",
    "check_4_3_1",
    "check_4_3_2",
]


# ---------------------------------------------------------------------------
# The implicit state-space form (4.3.3)-(4.3.5)
# ---------------------------------------------------------------------------

def implicit_state_space(arm):
    """E(x) x' = f(x, u) of (4.3.3)-(4.3.4) for an arm, in sympy.

    With x = [q, q'], u = [tau, tau_d]:
    E = [[I, 0], [0, M(q)]] and f = [q', -N(q, q') + tau - tau_d], where
    N = C(q, q') q' + F(q') + G(q).

    Returns
    -------
    x, E, f : sympy matrices
    tau, tau_d : sympy matrices of the input symbols
    """
    import sympy as sp

    dyn = arm.symbolic
    n = arm.n
    q, qd = sp.Matrix(dyn.q), sp.Matrix(dyn.qd)
    M = dyn.closed_form("M")
    N = (dyn.closed_form("C") * qd + dyn.closed_form("F") + dyn.closed_form("G")).applyfunc(sp.expand)
    tau = sp.Matrix(sp.symbols(f"tau1:{n + 1}", real=True))
    tau_d = sp.Matrix(sp.symbols(f"tau_d1:{n + 1}", real=True))
    E = sp.diag(sp.eye(n), M)
    f = sp.Matrix.vstack(qd, -N + tau - tau_d)
    return sp.Matrix.vstack(q, qd), E, f, tau, tau_d


# ---------------------------------------------------------------------------
# Solving (4.3.5) versus inverting M
# ---------------------------------------------------------------------------

def condition_numbers(arm, theta2):
    """2-norm condition number of M(q) of a planar two-link arm as a function of theta2.

    M of the planar arm does not depend on theta1, so theta2 covers the
    whole workspace (the hand's distance r from the base fixes |theta2|).
    """
    theta2 = np.asarray(theta2, dtype=float)
    q = np.stack([np.zeros_like(theta2), theta2], axis=-1)
    return np.linalg.cond(arm.M(q))


def _exact_solve(M, b):
    """Solution of M x = b for the floating-point M and b, in exact rational arithmetic (as floats)."""
    from fractions import Fraction

    n = len(b)
    A = [[Fraction(float(M[i, j])) for j in range(n)] + [Fraction(float(b[i]))] for i in range(n)]
    for k in range(n):                                    # Gauss-Jordan; exact, so any nonzero pivot will do
        p = next(i for i in range(k, n) if A[i][k] != 0)
        A[k], A[p] = A[p], A[k]
        for i in range(n):
            if i != k and A[i][k] != 0:
                f = A[i][k] / A[k][k]
                A[i] = [a - f * c for a, c in zip(A[i], A[k])]
    return np.array([float(A[i][n] / A[i][i]) for i in range(n)])


def _exact_residual(M, x, b):
    """||M x - b|| / ||b|| with M x - b evaluated exactly (so round-off in the check itself vanishes)."""
    from fractions import Fraction

    n = len(b)
    r = [sum(Fraction(float(M[i, j])) * Fraction(float(x[j])) for j in range(n)) - Fraction(float(b[i]))
         for i in range(n)]
    return math.sqrt(float(sum(ri * ri for ri in r))) / float(np.linalg.norm(b))


def solve_vs_inverse(M, n_samples=200, rng=None):
    """Accuracy of four ways of getting q'' from M q'' = b (4.3.5), for one matrix M.

    Right-hand sides b = M x with x drawn from a standard normal (moderate
    accelerations).  The reference solution of the *given* floating-point M
    and b is computed in exact rational arithmetic, and so are the
    residuals, so what is measured is the error each method adds.

    Methods: ``"solve"`` (LU with pivoting, ``numpy.linalg.solve``),
    ``"cholesky"`` (M is symmetric positive definite; what ctlib's compiled
    forward dynamics uses), ``"lstsq"`` (the "least-squares techniques" of
    the text, SVD based), ``"inverse"`` (``inv(M) @ b``) and ``"adjugate"``
    (the analytic 2 x 2 inverse, "for simpler arms", 2 x 2 only).

    Returns
    -------
    dict
        method -> dict(forward=median relative error of q'',
        forward_max=..., residual=median ||M q'' - b|| / ||b||, residual_max=...),
        plus ``"kappa"``: the condition number of M.
    """
    import scipy.linalg as sl

    rng = np.random.default_rng(0) if rng is None else rng
    M = np.asarray(M, dtype=float)
    Minv = np.linalg.inv(M)
    chol = sl.cho_factor(M)
    methods = {
        "solve": lambda b: np.linalg.solve(M, b),
        "cholesky": lambda b: sl.cho_solve(chol, b),
        "lstsq": lambda b: np.linalg.lstsq(M, b, rcond=None)[0],
        "inverse": lambda b: Minv @ b,
    }
    if M.shape == (2, 2):
        det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
        methods["adjugate"] = lambda b: np.array([M[1, 1] * b[0] - M[0, 1] * b[1],
                                                  M[0, 0] * b[1] - M[1, 0] * b[0]]) / det
    fwd = {k: [] for k in methods}
    res = {k: [] for k in methods}
    for _ in range(n_samples):
        b = M @ rng.standard_normal(M.shape[0])
        exact = _exact_solve(M, b)
        for name, method in methods.items():
            x = method(b)
            fwd[name].append(np.linalg.norm(x - exact) / np.linalg.norm(exact))
            res[name].append(_exact_residual(M, x, b))
    out = {name: dict(forward=float(np.median(fwd[name])), forward_max=float(np.max(fwd[name])),
                      residual=float(np.median(res[name])), residual_max=float(np.max(res[name])))
           for name in methods}
    out["kappa"] = float(np.linalg.cond(M))
    return out


def time_solve_vs_inverse(arm, n_batch=20000, n_single=2000, rng=None):
    """Time (s per right-hand side) of solving versus inverting M, batched and one at a time.

    Uses M(q) of ``arm`` at random configurations.  Returns a dict
    ``{"solve (batched)": ..., "inverse (batched)": ..., "solve (one)": ..., "inverse (one)": ...}``.
    Timings depend on the machine; the notebook prints them and asserts nothing.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    q = rng.uniform(-np.pi, np.pi, (n_batch, arm.n))
    Ms = arm.M(q)
    b = rng.standard_normal((n_batch, arm.n, 1))

    def best(f, number):
        times = []
        for _ in range(3):
            start = time.perf_counter()
            f()
            times.append(time.perf_counter() - start)
        return min(times) / number

    return {
        "solve (batched)": best(lambda: np.linalg.solve(Ms, b), n_batch),
        "inverse (batched)": best(lambda: np.linalg.inv(Ms) @ b, n_batch),
        "solve (one)": best(lambda: [np.linalg.solve(Ms[i], b[i]) for i in range(n_single)], n_single),
        "inverse (one)": best(lambda: [np.linalg.inv(Ms[i]) @ b[i] for i in range(n_single)], n_single),
    }


# ---------------------------------------------------------------------------
# Runge-Kutta
# ---------------------------------------------------------------------------

def rk4_step(f, t, x, h):
    """One classical fourth-order Runge-Kutta step of x' = f(t, x) from t to t + h."""
    k1 = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4(f, x0, t_final, dt):
    """Fixed-step RK4 for a small system x' = f(t, x) (what TRESP does without a controller).

    Returns
    -------
    t : ndarray (K,)
    x : ndarray (K, len(x0))
    """
    n_steps = int(round(t_final / dt))
    if n_steps < 1 or abs(n_steps * dt - t_final) > 1e-9 * t_final:
        raise ValueError(f"the step dt = {dt:g} s must divide t_final = {t_final:g} s")
    x = np.empty((n_steps + 1, np.size(x0)))
    x[0] = x0
    t = np.arange(n_steps + 1) * dt
    for i in range(n_steps):
        x[i + 1] = rk4_step(f, t[i], x[i], dt)
    return t, x


def step_size_errors(arm, x0, t_final, dts, reference_dt=1e-4):
    """Error of the free (tau = 0) motion at t_final against the RK4 step size.

    The reference is RK4 with ``reference_dt`` (its own error is smaller than
    the others by (dt / reference_dt)^4).

    Returns
    -------
    errors : ndarray
        max |q(t_final) - q_ref(t_final)| (rad) for each dt.
    reference : SimulationResult
    """
    zero = controllers.zero_torque()
    ref = simulate(arm, zero, None, t_final, dt=reference_dt, x0=x0)
    errors = []
    for dt in dts:
        res = simulate(arm, zero, None, t_final, dt=float(dt), x0=x0)
        errors.append(float(np.abs(res.q[-1] - ref.q[-1]).max()) if res.ok else math.inf)
    return np.array(errors), ref


def energy_drift(arm, x0, t_final, dts):
    """Energy drift of the free arm (tau = 0, no friction) against the RK4 step.

    With no input and no friction, E = K + P is constant; RK4 changes it by
    an amount that shrinks like dt^4.

    Returns
    -------
    drift : ndarray
        max_t |E(t) - E(0)| (J) for each dt.
    slope : float
        Slope of log(drift) against log(dt), fitted by least squares.
    """
    zero = controllers.zero_torque()
    drift = []
    for dt in dts:
        res = simulate(arm, zero, None, t_final, dt=float(dt), x0=x0)
        E = arm.energy(res.q, res.qd)
        drift.append(float(np.abs(E - E[0]).max()) if res.ok else math.inf)
    drift = np.array(drift)
    slope = float(np.polyfit(np.log(np.asarray(dts, dtype=float)), np.log(drift), 1)[0])
    return drift, slope


# ---------------------------------------------------------------------------
# The digital loop of Figure 4.3.3
# ---------------------------------------------------------------------------

def digital_loop(arm, kp=100.0, kv=20.0, t_final=2.0):
    """Digital PD computed torque on ``arm`` with sliders for T and T_R (Figure 4.3.3).

    The reference is that of Example 4.4-1 (theta_1d = 0.1 sin(pi t),
    theta_2d = 0.1 cos(pi t)); the arm starts at rest at q = 0, so joint 2
    starts 0.1 rad off.  ``update(T, T_R)`` simulates with sample period T
    (s) and Runge-Kutta step T_R (s), then plots the tracking errors on the
    T_R grid (the state between samples) with dots at the sampling instants,
    and the torques, held constant by the zero-order hold.  A T_R that does
    not divide T gives the simulator's message instead of a plot.

    Returns
    -------
    update : callable
    fig : matplotlib.figure.Figure
    """
    reference = paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    ctl = controllers.digital_computed_torque(arm, kp, kv)
    fig, axes = new_figure(2, 1, height_per_row=2.6)
    colors = ("tab:blue", "tab:orange")
    lines = {}
    for ax, key, label in ((axes[0], "e", "tracking error e (rad)"), (axes[1], "tau", "torque $\\tau$ (N m)")):
        for i, color in enumerate(colors):
            sym = "e" if key == "e" else "\\tau"
            (lines[key, i],) = ax.plot([], [], color=color, lw=1.2, label=f"${sym}_{i + 1}$ (every $T_R$)")
            (lines[key, i, "s"],) = ax.plot([], [], "o", color=color, ms=3.5, mfc="white",
                                             label=f"${sym}_{i + 1}$ at the samples $kT$")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[0].set_title("digital computed torque: the state between samples (cf. Figure 4.3.3)", fontsize=10)
    axes[-1].set_xlabel("time t (s)")
    axes[-1].set_xlim(0.0, t_final)
    note = axes[0].text(0.5, 0.5, "", transform=axes[0].transAxes, ha="center", va="center", fontsize=9,
                        color="tab:red", zorder=10,
                        bbox=dict(boxstyle="round", facecolor="white", edgecolor="tab:red", alpha=0.9))

    def blank(message, where):
        import textwrap

        for line in lines.values():
            line.set_data([], [])
        axes[0].set_title("⚠ no simulation", color="tab:red", fontsize=10)
        note.set_text(textwrap.fill("⚠ " + message, 70))
        return f"⚠ {where}: {message}"

    def update(T=0.1, T_R=0.005):
        try:
            res = simulate(arm, ctl, reference, t_final, dt=T_R, Ts=T)
        except ValueError as err:
            return blank(str(err), f"T = {T:g} s, T_R = {T_R:g} s")
        k = np.searchsorted(res.t, res.sample_times - 1e-12)
        k = k[k < res.t.size]
        for key in ("e", "tau"):
            data = getattr(res, key)
            for i in range(min(arm.n, 2)):
                lines[key, i].set_data(res.t, data[:, i])
                lines[key, i, "s"].set_data(res.t[k], data[k, i])
        for ax in axes:
            ax.relim()
            ax.autoscale_view(scalex=False)
        if not res.ok:
            axes[0].set_title("⚠ unstable: " + res.status, color="tab:red", fontsize=9)
            axes[0].set_ylim(-1, 1)
            note.set_text("")
            return f"⚠ T = {T:g} s: {res.status} (the sample period is too long for these gains)"
        axes[0].set_title("digital computed torque: the state between samples (cf. Figure 4.3.3)",
                          color="black", fontsize=10)
        note.set_text("")
        late = res.t >= 1.0
        e_all = float(np.abs(res.e[late]).max())
        e_samples = float(np.abs(res.e[k[res.t[k] >= 1.0]]).max())
        return (f"T = {1e3 * T:g} ms, T_R = {1e3 * T_R:g} ms ({round(T / T_R)} RK4 steps per sample); "
                f"for t >= 1 s max |e| = {e_samples:.3g} rad at the samples, {e_all:.3g} rad "
                f"including between them")

    return update, fig


# ---------------------------------------------------------------------------
# Problem 4.3-1: motor with a flexible coupling shaft (Example 3.6.1)
# ---------------------------------------------------------------------------

#: Our parameters for Problem 4.3-1 (the book's are not in Chapter 4): motor and load
#: inertias (kg m^2), shaft stiffness (N m/rad) and damping (N m s/rad), step torque (N m).
FLEX = dict(J_m=0.1, J_L=0.4, k=10.0, b=0.05, u=1.0)


def flexible_coupling_matrices(J_m, J_L, k, b):
    """x' = A x + B u for x = [theta_m, theta_L, theta_m', theta_L'] (Example 3.6.1).

    J_m theta_m'' + b (theta_m' - theta_L') + k (theta_m - theta_L) = u,
    J_L theta_L'' + b (theta_L' - theta_m') + k (theta_L - theta_m) = 0.
    """
    A = np.array([[0.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [-k / J_m, k / J_m, -b / J_m, b / J_m],
                  [k / J_L, -k / J_L, b / J_L, -b / J_L]])
    B = np.array([0.0, 0.0, 1.0 / J_m, 0.0])
    return A, B


def flexible_coupling_rhs(J_m, J_L, k, b, u):
    """f(t, x) for :func:`rk4`: the coupled motor and load with input u(t) (a number or a function)."""
    A, B = flexible_coupling_matrices(J_m, J_L, k, b)
    if callable(u):
        return lambda t, x: A @ x + B * u(t)
    return lambda t, x: A @ x + B * u


def flexible_coupling_exact(t, J_m, J_L, k, b, u, x0=None):
    """Exact response to a constant torque u from x0 (default rest), by the matrix exponential.

    x(t) = e^{At} x0 + integral_0^t e^{A s} ds B u, computed at once from the
    exponential of the augmented matrix [[A, B u], [0, 0]] (A is singular:
    the rigid-body mode has a double eigenvalue at 0).
    """
    from scipy.linalg import expm

    A, B = flexible_coupling_matrices(J_m, J_L, k, b)
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = A, B * u
    z0 = np.append(np.zeros(4) if x0 is None else np.asarray(x0, float), 1.0)
    t = np.asarray(t, dtype=float)
    flat = t.ravel()
    out = np.empty((flat.size, 5))
    steps = np.diff(flat)
    if flat.size > 2 and steps[0] > 0 and np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
        # Uniform grid: x_{j+1} = e^{A h} x_j exactly (one exponential instead of one per time).
        Phi = expm(aug * steps[0])
        out[0] = expm(aug * flat[0]) @ z0
        for j in range(1, flat.size):
            out[j] = Phi @ out[j - 1]
    else:
        for j, tj in enumerate(flat):
            out[j] = expm(aug * tj) @ z0
    return out[:, :4].reshape(t.shape + (4,))


def _peaks(t, y):
    """Times and heights of the local maxima of samples y(t), refined by a parabola through three samples."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    ym, y0, yp = y[i - 1], y[i], y[i + 1]
    denom = ym - 2 * y0 + yp
    shift = np.where(denom != 0, 0.5 * (ym - yp) / np.where(denom != 0, denom, 1.0), 0.0)
    return t[i] + shift * (t[1] - t[0]), y0 - 0.25 * (ym - yp) * shift


def twist_frequency(t, twist):
    """Oscillation frequency (rad/s) of a (damped) oscillation, from the spacing of its maxima.

    The maxima of A + B e^{-sigma t} cos(omega t + phi) are exactly 2 pi / omega
    apart, whatever the offset A and the decay; t must be uniformly spaced.
    Returns NaN with fewer than two maxima.
    """
    peaks_t, _ = _peaks(t, twist)
    if peaks_t.size < 2:
        return math.nan
    return float(2 * math.pi / np.diff(peaks_t).mean())


# ---------------------------------------------------------------------------
# Problem 4.3-2: the Van der Pol oscillator
# ---------------------------------------------------------------------------

def van_der_pol(alpha, x0=(0.1, 0.1), t_final=150.0, dt=0.02):
    """RK4 solution of x1' = x2, x2' = -alpha (x1^2 - 1) x2 - x1 (Problem 4.3-2).

    Written with plain floats (no arrays inside the loop), so 7 500 steps take
    about 10 ms -- fast enough for a slider.

    Returns
    -------
    t : ndarray (K,)
    x : ndarray (K, 2)
    """
    n = int(round(t_final / dt))
    x1, x2 = float(x0[0]), float(x0[1])
    a = float(alpha)
    h2, h6 = dt / 2, dt / 6
    X1, X2 = [x1] * (n + 1), [x2] * (n + 1)
    for i in range(1, n + 1):
        k1a, k1b = x2, -a * (x1 * x1 - 1.0) * x2 - x1
        y1, y2 = x1 + h2 * k1a, x2 + h2 * k1b
        k2a, k2b = y2, -a * (y1 * y1 - 1.0) * y2 - y1
        y1, y2 = x1 + h2 * k2a, x2 + h2 * k2b
        k3a, k3b = y2, -a * (y1 * y1 - 1.0) * y2 - y1
        y1, y2 = x1 + dt * k3a, x2 + dt * k3b
        k4a, k4b = y2, -a * (y1 * y1 - 1.0) * y2 - y1
        x1 += h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
        x2 += h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
        X1[i], X2[i] = x1, x2
    return np.arange(n + 1) * dt, np.column_stack([X1, X2])


def limit_cycle(t, x, n_peaks=4):
    """Amplitude and period of the settled oscillation, from the last peaks of x1.

    Uses the last ``n_peaks`` maxima of x1 in the second half of the run;
    peak times and heights are refined by a parabola through the three
    samples around each maximum.

    Returns
    -------
    amplitude : float
        Mean height of those peaks of x1.
    period : float (s)
        Mean spacing of those peaks (NaN if fewer than two).
    """
    t, y = np.asarray(t, float), np.asarray(x, float)
    y = y[:, 0] if y.ndim == 2 else y
    half = len(t) // 2
    peaks_t, peaks_y = _peaks(t[half:], y[half:])
    peaks_t, peaks_y = peaks_t[-n_peaks:], peaks_y[-n_peaks:]
    if peaks_t.size == 0:
        return float(np.abs(y[half:]).max()), math.nan
    period = float(np.diff(peaks_t).mean()) if peaks_t.size > 1 else math.nan
    return float(peaks_y.mean()), period


def averaged_amplitude(alpha, r0, t):
    """Amplitude envelope r(t) = 2 / sqrt(1 + (4 / r0^2 - 1) e^{-alpha t}) (first-order averaging).

    From averaging x1 = r cos(t + phi) over one period for small alpha:
    r' = alpha r (1 - r^2 / 4) / 2, whose solution this is.  The limit
    cycle has amplitude 2 for every small alpha.
    """
    t = np.asarray(t, dtype=float)
    return 2.0 / np.sqrt(1.0 + (4.0 / r0**2 - 1.0) * np.exp(-alpha * t))


def van_der_pol_dashboard(x0=(0.1, 0.1), dt=0.025):
    """Van der Pol time plots and phase plane with a slider for alpha (Problem 4.3-2).

    ``update(alpha)`` integrates for 12 / alpha seconds (at least 60 s, at
    most 240 s: long enough for the oscillation to settle, since the
    amplitude grows roughly like e^(alpha t / 2)) and reports the limit
    cycle's amplitude and period.

    Returns
    -------
    update : callable
    fig : matplotlib.figure.Figure
    """
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    ax_t, ax_p = fig.subplots(1, 2, width_ratios=[1.6, 1.0])
    (l1,) = ax_t.plot([], [], lw=1.0, label="$x_1$")
    (l2,) = ax_t.plot([], [], lw=1.0, label="$x_2$")
    (env,) = ax_t.plot([], [], "k--", lw=0.8, label="averaging envelope of $x_1$")
    ax_t.set_xlabel("time t (s)")
    ax_t.set_ylabel("state (dimensionless)")
    ax_t.legend(loc="lower right", fontsize=7)
    ax_t.grid(True, alpha=0.3)
    (ph,) = ax_p.plot([], [], lw=0.8, color="tab:purple")
    (cyc,) = ax_p.plot([], [], lw=2.0, color="tab:red", label="last cycle")
    (start,) = ax_p.plot([x0[0]], [x0[1]], "ko", ms=4, label="start")
    ax_p.set_xlabel("$x_1$")
    ax_p.set_ylabel("$x_2$")
    ax_p.set_title("phase plane", fontsize=10)
    ax_p.legend(loc="upper right", fontsize=7)
    ax_p.grid(True, alpha=0.3)
    r0 = math.hypot(*x0)

    def update(alpha=0.1):
        if not alpha > 0:
            raise ValueError(f"alpha must be positive here, got {alpha}")
        t_final = min(240.0, max(60.0, 12.0 / alpha))
        t, x = van_der_pol(alpha, x0, t_final, dt)
        l1.set_data(t, x[:, 0])
        l2.set_data(t, x[:, 1])
        env.set_data(t, averaged_amplitude(alpha, r0, t) if alpha <= 0.3 else np.full_like(t, np.nan))
        amplitude, period = limit_cycle(t, x)
        ph.set_data(x[:, 0], x[:, 1])
        last = t >= t_final - (period if math.isfinite(period) else 7.0)
        cyc.set_data(x[last, 0], x[last, 1])
        ax_t.set_xlim(0.0, t_final)
        for ax in (ax_t, ax_p):
            ax.relim()
            ax.autoscale_view(scalex=ax is ax_p)
        ax_t.set_title(f"Van der Pol, alpha = {alpha:g}, x(0) = ({x0[0]:g}, {x0[1]:g})", fontsize=10)
        return (f"alpha = {alpha:g}: limit cycle amplitude max x1 = {amplitude:.4f}, "
                f"period = {period:.3f} s (2 pi = {2 * math.pi:.3f} s), run of {t_final:g} s")

    return update, fig


# ---------------------------------------------------------------------------
# Exercise checks
# ---------------------------------------------------------------------------

def _not_done(c, *answers):
    if any(a is None or a is Ellipsis for a in answers):
        c.check(False, "", "not done yet: replace the placeholder (None) by your answer")
        return True
    return False


def check_4_3_1(t, x, params=None, show=True):
    """Problem 4.3-1: a simulated step response of the flexible coupling.

    Parameters
    ----------
    t : array_like (K,)
        Times (s), from 0, covering at least 2 s.
    x : array_like (K, 4) or (K, 2)
        [theta_m, theta_L, theta_m', theta_L'] (or the two angles) in rad,
        rad/s, for the parameters ``params`` (default :data:`FLEX`: the
        torque u applied as a step at t = 0, everything at rest before).
    """
    c = Checklist("Problem 4.3-1")
    if _not_done(c, t, x):
        return c.done(show)
    p = dict(FLEX if params is None else params)
    t = np.asarray(t, dtype=float).ravel()
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] != t.size or x.shape[1] not in (2, 4):
        c.check(False, "", f"x must have shape ({t.size}, 4) or ({t.size}, 2): one row per time, got {x.shape}")
        return c.done(show)
    if not c.check(abs(t[0]) < 1e-12 and t[-1] >= 2.0, f"the run covers 0 to {t[-1]:g} s",
                   f"start at t = 0 and run at least 2 s (got {t[0]:g} to {t[-1]:g} s)"):
        return c.done(show)
    exact = flexible_coupling_exact(t, **p)
    scale = np.abs(exact[:, :2]).max()
    err = np.abs(x[:, :2] - exact[:, :2]).max(axis=0)
    for j, name in enumerate(("theta_m", "theta_L")):
        c.check(err[j] <= 1e-3 * scale, f"{name}(t) matches the exact solution (max error {err[j]:.1e} rad)",
                f"{name}(t) is off by up to {err[j]:.3g} rad (the motion reaches {scale:.3g} rad)")
    twist, twist_exact = x[:, 0] - x[:, 1], exact[:, 0] - exact[:, 1]
    static = p["u"] * p["J_L"] / (p["k"] * (p["J_m"] + p["J_L"]))
    err_twist = float(np.abs(twist - twist_exact).max())
    ok = err_twist <= 0.01 * abs(static)
    hint = ""
    if not ok:
        w, w_exact = twist_frequency(t, twist), twist_frequency(t, twist_exact)
        if np.mean(twist) * static < 0:
            hint = "; the load runs ahead of the motor: check the signs of the coupling terms"
        elif math.isfinite(w) and abs(w - w_exact) > 0.02 * w_exact:
            hint = (f"; it oscillates at {w:.3g} rad/s instead of {w_exact:.3g} rad/s: check k and the "
                    "inertias (the twist obeys delta'' + b (1/J_m + 1/J_L) delta' + k (1/J_m + 1/J_L) delta = u/J_m)")
    c.check(ok, f"the shaft twist theta_m - theta_L is right (max error {err_twist:.1e} rad, static twist "
                f"{static:.3g} rad)", f"the shaft twist theta_m - theta_L is off by up to {err_twist:.3g} rad{hint}")
    if x.shape[1] == 4:
        verr = float(np.abs(x[:, 2:] - exact[:, 2:]).max())
        vscale = float(np.abs(exact[:, 2:]).max())
        c.check(verr <= 1e-3 * vscale, "the velocities match", f"the velocities are off by up to {verr:.3g} rad/s")
    return c.done(show)


def check_4_3_2(answer, show=True):
    """Problem 4.3-2: limit-cycle amplitude and period of the Van der Pol oscillator.

    Parameters
    ----------
    answer : dict
        ``{0.1: (amplitude, period), 0.8: (amplitude, period)}``: the largest
        x1 on the settled cycle and its period in s, for x(0) = (0.1, 0.1).
    """
    c = Checklist("Problem 4.3-2")
    if _not_done(c, answer):
        return c.done(show)
    if not isinstance(answer, dict) or not all(a in answer for a in (0.1, 0.8)):
        c.check(False, "", "give a dict {0.1: (amplitude, period), 0.8: (amplitude, period)}")
        return c.done(show)
    for alpha in (0.1, 0.8):
        t, x = van_der_pol(alpha, (0.1, 0.1), 200.0, 0.01)
        amp, per = limit_cycle(t, x)
        try:
            got_amp, got_per = (float(v) for v in answer[alpha])
        except (TypeError, ValueError):
            c.check(False, "", f"alpha = {alpha}: give a pair (amplitude, period), got {answer[alpha]!r}")
            continue
        ok = abs(got_amp - amp) <= 0.01 * amp
        hint = ""
        if not ok and got_amp < 0.95 * amp:
            hint = (" -- the oscillation has not settled yet: the amplitude grows roughly like "
                    f"e^(alpha t / 2), so alpha = {alpha} needs about {math.ceil(12 / alpha / 10) * 10:g} s")
        c.check(ok, f"alpha = {alpha}: amplitude {amp:.3f}", f"alpha = {alpha}: amplitude should be {amp:.3f}, "
                f"got {got_amp:.4g}{hint}")
        ok = abs(got_per - per) <= 0.01 * per
        hint = ""
        if not ok and abs(got_per - 2 * math.pi / per) < 0.02:
            hint = " -- that is the angular frequency in rad/s; the period is 2 pi / omega"
        elif not ok and alpha == 0.8 and abs(got_per - 2 * math.pi) < 0.02:
            hint = " -- 2 pi is the small-alpha period; at alpha = 0.8 the cycle is slower"
        c.check(ok, f"alpha = {alpha}: period {per:.3f} s", f"alpha = {alpha}: period should be {per:.3f} s, "
                f"got {got_per:.4g} s{hint}")
    return c.done(show)
