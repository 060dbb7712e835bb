# ctlib/section44.py - Section 4.4: set-ups, plants, figures, dashboards and checks
"""The machinery of notebook ``4.4-computed-torque.ipynb`` that is not lesson content.

The derivations of Section 4.4 and the control laws of Table 4.4.1 are written
in the notebook itself; this module holds what they run on:

* **set-up**: the arm and reference of Example 4.4-1 (:func:`example_arm`,
  :func:`example_reference`), the Routh array (:func:`routh_array`), the polar
  arm of Problem 4.4-13 (:func:`polar_arm_model`);
* **measurements** along a run: the response of the linear error system
  (4.4.15)/(4.4.38) (:func:`linear_error_response`), the static offset of
  classical PD (:func:`classical_static_offset`), the energy the damping
  dissipates (:func:`dissipated_energy`), torque statistics;
* **plants** that are not a rigid arm: the arm with DC-motor actuators of
  Problems 4.4-8..11 (:func:`simulate_motor_arm`) and the arm driven through
  flexible shafts of Problem 4.4-12 (:func:`simulate_flexible_arm`), both run
  by :func:`ctlib.simulate` on :func:`ctlib.arms.two_link_planar`;
* **figures and dashboards**: :func:`figure_runs`, :func:`figure_example_441`,
  :func:`routh_dashboard` and :func:`head_to_head_dashboard`, which run the
  laws the notebook defines;
* **checks** ``check_4_4_1`` ... ``check_4_4_13`` (also reachable as
  ``ctlib.exercises.check_4_4_N``).

Unless said otherwise the set-up is the book's Example 4.4-1: the two-link
planar arm with m1 = m2 = 1 kg, a1 = a2 = 1 m, g = 9.8 m/s^2, the reference
theta_1d = 0.1 sin(pi t), theta_2d = 0.1 cos(pi t) and, because the book does
not state it, the initial state q(0) = q'(0) = 0, so e(0) = q_d(0) = (0, 0.1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import arms, controllers, paths
from .course import figures
from .controllers import Controller
from .simulate import simulate
from .course.checks import Checklist, register

__all__ = [
    # set-up
    "example_arm", "example_reference", "EXAMPLE_GAINS", "JOINT_COLORS", "routh_array",
    "routh_conditions", "polar_arm_model",
    # measurements
    "linear_error_response", "classical_static_offset", "dissipated_energy", "torque_stats",
    "mean_over_period",
    # plants of Problems 4.4-8..12
    "Motor", "simulate_motor_arm", "Shaft", "flexible_joint_poles", "simulate_flexible_arm",
    # figures and dashboards
    "figure_runs", "figure_example_441", "subplots", "routh_dashboard", "head_to_head_dashboard",
    "head_to_head_run", "NO_LIMIT",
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


def _sympy():
    import sympy as sp
    return sp


# ==========================================================================
# Set-up helpers
# ==========================================================================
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


# ==========================================================================
# Measurements along a run
# ==========================================================================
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



def simulate_motor_arm(law, r=0.1, t_final=2.0, dt=1e-2, motor=None, x0=None):
    """The arm of Example 4.4-1 driven by DC motors through gears of ratio ``r`` (Problem 4.4-8).

    Joint i obeys ``J_m q_M'' + B q_M' + r tau = K_M v`` with ``q = r q_M``;
    eliminating the link torque tau gives, in joint coordinates,
    ``(M(q) + J_m/r^2 I) q'' + (B/r^2) q' + N(q, q') = (K_M/r) v``.

    :func:`ctlib.simulate` runs the rigid arm ``M q'' + N = tau``; the motors
    are put in front of it.  With ``j = J_m/r^2`` and ``b = B/r^2`` the torque
    the motors deliver to the links is
    ``tau = M (M + j I)^-1 ((K_M/r) v - b q') + j (M + j I)^-1 N``,
    which turns the arm's equation into the one above.

    Parameters
    ----------
    law : callable
        ``v = law(q, qd, eps, q_d, qd_d, qdd_d, r)``: the armature voltages
        (V, shape (2,)); ``eps`` is the integral of the joint error q_d - q
        (for a PID law).  Plain numpy; it runs as Python (``jit=False``).
    r : float
        Gear ratio, 0 < r <= 1.
    t_final, dt : float
        Run length and Runge-Kutta step (s); 10 ms is ample for the laws of
        Problems 4.4-8..11 with k_p = 100, k_v = 20 (their largest errors
        change by under 2e-4 relative at 2 ms).
    x0 : array (4,) or None
        Initial [q, q'] (default zero, as in Example 4.4-1).

    Returns
    -------
    ctlib.SimulationResult
        ``tau`` holds the torques the motors deliver to the links.
    """
    motor = Motor() if motor is None else motor
    r = float(r)
    if not 0.0 < r <= 1.0:
        raise ValueError(f"the gear ratio must be in (0, 1], got {r}")
    arm = example_arm()
    M, N = arm.jit.M, arm.jit.N
    j, b, gain = motor.joint_inertia(r), motor.joint_damping(r), motor.K_M / r
    eye = np.eye(arm.n)

    def motors_and_law(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
        deps[:] = q_d - q
        v = np.asarray(law(q, qd, eps.copy(), q_d, qd_d, qdd_d, r), dtype=float)
        Mq = M(q)
        A_inv = np.linalg.inv(Mq + j * eye)
        return Mq @ (A_inv @ (gain * v - b * qd)) + j * (A_inv @ N(q, qd))

    motors_and_law.__name__ = getattr(law, "__name__", "law") + " with motors"
    return simulate(arm, Controller(motors_and_law, [], state=arm.n), example_reference(),
                    t_final, dt=dt, x0=x0, jit=False)


def _motor_voltage(kind, q, qd, eps, q_d, qd_d, qdd_d, r, kp=100.0, kv=20.0, ki=0.0, motor=None):
    """Reference laws of Problems 4.4-8..11, in volts (used by the checks)."""
    motor = Motor() if motor is None else motor
    arm = example_arm()
    j, b = motor.joint_inertia(r), motor.joint_damping(r)
    e, ed = q_d - q, qd_d - qd
    a = qdd_d + kv * ed + kp * e
    if kind == "exact":                                        # 4.4-8: arm plus motors
        tau = arm.jit.M(q) @ a + j * a + b * qd + arm.jit.N(q, qd)
    elif kind == "arm only":                                   # 4.4-9
        tau = arm.jit.M(q) @ a + arm.jit.N(q, qd)
    elif kind == "motor only":                                 # 4.4-10
        tau = j * a + b * qd
    elif kind == "classical":                                  # 4.4-11: J (s^3 + kv s^2 + kp s + ki)
        tau = (j * kv - b) * ed + j * (kp * e + ki * eps)
    else:
        raise ValueError(kind)
    return (r / motor.K_M) * tau


_GEAR_CACHE = {}


def _motor_errors(kind, ratios, ki=0.0):
    """max |e| for 1 <= t <= 2 s under the reference law ``kind``, per gear ratio (cached)."""
    out = {}
    for r in ratios:
        key = (kind, float(r), float(ki))
        if key not in _GEAR_CACHE:
            def law(q, qd, eps, q_d, qd_d, qdd_d, r_):
                return _motor_voltage(kind, q, qd, eps, q_d, qd_d, qdd_d, r_, ki=ki)
            _GEAR_CACHE[key] = float(simulate_motor_arm(law, r).max_error(1.0))
        out[float(r)] = _GEAR_CACHE[key]
    return out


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



_FLEX_LAW = {}


def _flexible_law():
    """The shafts, the motors and the rigid CT law as one law with state z = (theta_m, theta_m')."""
    if "law" in _FLEX_LAW:
        return _FLEX_LAW["law"]
    arm = example_arm()
    M, N = arm.jit.M, arm.jit.N

    def rigid_ct_through_shafts(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):
        kp, kv, k, b, jm, link = p[0], p[1], p[2], p[3], p[4], p[5]
        n = q.shape[0]
        th, thd = z[:n], z[n:]
        x = th + link * (q - th)                 # what the controller measures
        xd = thd + link * (qd - thd)
        a = qdd_d + kv * (qd_d - xd) + kp * (q_d - x)
        u = M(x) @ a + jm * a + N(x, xd)          # rigid CT of arm plus motor inertia
        coupling = k * (th - q) + b * (thd - qd)  # what the shafts pass to the links
        dz[:n] = thd
        dz[n:] = (u - coupling) / jm
        return coupling

    _FLEX_LAW["law"] = rigid_ct_through_shafts
    return rigid_ct_through_shafts


def simulate_flexible_arm(stiffness, kp=100.0, kv=20.0, t_final=1.5, dt=2e-3, shaft=None,
                          sensor="motor"):
    """CT control designed for a rigid arm, applied through flexible shafts (Problem 4.4-12).

    Each motor (inertia J_m, angle theta_m) drives its link through a shaft,
    ``J_m theta_m'' = u - k (theta_m - q) - b (theta_m' - q')``, and the link
    feels ``k (theta_m - q) + b (theta_m' - q')`` as its joint torque.  The
    controller believes motor and link are rigidly joined and applies
    ``u = (M(x) + J_m I)(qdd_d + k_v (qd_d - x') + k_p (q_d - x)) + N(x, x')``,
    where ``x`` is what it measures: the motor angles (``sensor="motor"``,
    encoders on the motors) or the link angles (``sensor="link"``).  The motor
    angles are the law's state, integrated by :func:`ctlib.simulate` with the
    arm.  From rest at q = 0, shafts relaxed.  ``dt = 2 ms`` resolves shafts up
    to k = 1e4 N m/rad (omega_r ~ 330 rad/s).

    Returns
    -------
    ctlib.SimulationResult
        ``e`` is the link error q_d - q; ``z`` the motor angles and rates.
    """
    if sensor not in ("motor", "link"):
        raise ValueError(f"sensor must be 'motor' or 'link', not {sensor!r}")
    shaft = Shaft() if shaft is None else shaft
    p = [kp, kv, float(stiffness), shaft.b, shaft.J_m, 1.0 if sensor == "link" else 0.0]
    return simulate(example_arm(), Controller(_flexible_law(), p, state=4), example_reference(),
                    t_final, dt=dt)


# ==========================================================================
# Figures
# ==========================================================================
_LABELS = {"q": ("joint angle", "rad", "\\theta"), "e": ("tracking error", "rad", "e"),
           "ed": ("velocity error", "rad/s", "\\dot e"), "tau": ("torque", "N m", "\\tau")}


def _margins(fig, rows, cols, width, height, title=False, legend_room=0.0):
    """Fixed margins in inches; ``legend_room`` inches on the right for legends outside the axes."""
    fig.subplots_adjust(left=0.85 / width, right=1 - (0.15 + legend_room) / width,
                        bottom=0.55 / height,
                        top=1 - (0.6 if title else 0.35) / height,
                        hspace=0.3, wspace=0.32 if cols > 1 else 0.2)


def _static_figure(rows, cols, width, height_per_row=2.4, sharex=True, title=False,
                   legend_room=0.0):
    """A pyplot-free Figure with a fixed layout (cheaper to render than constrained layout)."""
    from matplotlib.figure import Figure

    height = height_per_row * rows + 0.4
    fig = Figure(figsize=(width, height))
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    _margins(fig, rows, cols, width, height, title, legend_room)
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
    Lines are thinned to 2500 points (the runs have 10^4 or more).  The
    legends sit outside the axes, right of the last column, so they never
    cover data.
    """
    cols = len(runs)
    fig, axes = _static_figure(len(what), cols, width or max(6.5, min(4.2 * cols, 13.0)) + 0.6,
                               title=bool(title), legend_room=0.6)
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
            if c == cols - 1:
                ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def figure_example_441(res):
    """Joint angles, tracking errors and torques of Example 4.4-1 (cf. Figures 4.4.3-4.4.5)."""
    fig, axes = _static_figure(3, 1, 8.8, 2.2, legend_room=0.8)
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
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[-1].set_xlabel("time t (s)")
    return fig


# ==========================================================================
# Dashboards
# ==========================================================================
def routh_dashboard(pid_law, t_final=10.0, dt=1e-3):
    """PID computed torque with the disturbance of Example 4.4-2; k_p, k_v, k_i sliders (4.4.42).

    ``pid_law(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps)`` is the notebook's law
    with ``p = [k_p, k_v, k_i]``; each update runs it with new ``p`` (no new
    compilation).  Left: the joint errors; right: the roots of
    ``s^3 + k_v s^2 + k_p s + k_i`` with the imaginary axis.  Past
    ``k_i = k_p k_v`` the title says "unstable" and the errors grow.
    Returns a :class:`ctlib.course.dashboards.Dashboard`.
    """
    from .course.dashboards import Dashboard

    arm, ref = example_arm(), example_reference()
    fig, axes = figures.new_figure(1, 2, width=10.0, height_per_row=3.4, sharex=False)
    ax_e, ax_r = axes
    lines = [ax_e.plot([], [], color=JOINT_COLORS[i], lw=1.1, label=f"$e_{i + 1}$")[0]
             for i in range(2)]
    ax_e.set_xlabel("time t (s)")
    ax_e.set_ylabel("tracking error (rad)")
    ax_e.grid(True, alpha=0.3)
    fig.legend(handles=lines, loc="outside lower center", ncol=2, fontsize=8)
    (roots_line,) = ax_r.plot([], [], "x", ms=9, mew=2, color="k")
    ax_r.axvline(0.0, color="tab:red", lw=1)
    ax_r.set_xlabel("Re s (1/s)")
    ax_r.set_ylabel("Im s (rad/s)")
    ax_r.grid(True, alpha=0.3)
    ax_r.set_title("roots of $s^3 + k_v s^2 + k_p s + k_i$", fontsize=9)

    def update(kp=100.0, kv=20.0, ki=500.0):
        res = simulate(arm, Controller(pid_law, [kp, kv, ki], state=arm.n), ref, t_final, dt=dt,
                       tau_d=[1.0, 1.0])
        for i, line in enumerate(lines):
            line.set_data(res.t, res.e[:, i])
        ax_e.set_xlim(0.0, t_final)
        ax_e.relim()
        ax_e.autoscale_view(scalex=False)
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
        if not res.ok:
            verdict += f"; {res.status}"
        ax_e.set_title(verdict, color="tab:green" if ki < bound else "tab:red", fontsize=10)
        last = res.max_error(max(res.t[-1] - 1.0, 0.0))
        return (f"{verdict}; largest root real part {roots.real.max():+.3g} 1/s; "
                f"max |e| in the last second of the run {last:.3g} rad")

    return Dashboard(update, fig, kp=(100.0, 10.0, 400.0, 5.0), kv=(20.0, 2.0, 60.0, 1.0),
                     ki=(500.0, 0.0, 6000.0, 50.0))


#: Torque-limit slider value meaning "no limit".
NO_LIMIT = 200.0
#: Joint 1's inertia along Example 4.4-1, M_11 = 3 + 2 cos(theta_2) at theta_2 = 0.1 rad: the J
#: of the classical Routh condition (4.4.62) (with B = 0 and no gear).
J_CLASSICAL = 3.0 + 2.0 * math.cos(0.1)
#: |e| below this is drawn at this value on the log panel (the runs reach 1e-12).
E_FLOOR = 1e-8


def head_to_head_run(laws, controller, omega_n=10.0, ki=500.0, payload=0.0, friction=False,
                     disturbance=0.0, torque_limit=NO_LIMIT, t_final=10.0, dt=1e-3):
    """One run of the head-to-head comparison of Table 4.4.1; returns a SimulationResult.

    ``laws`` maps a label to ``(law, n_state)``: a law of the notebook taking
    ``p = [k_p, k_v, k_i]`` and the size of its state (0 or 2).  Gains are
    critically damped, ``k_p = omega_n^2``, ``k_v = 2 omega_n``.  The plant is
    the arm of Example 4.4-1 carrying ``payload`` kg more at its tip
    (m2 = 1 + payload) that no controller knows about, with the friction of
    Problem 4.4-6 (v = k = 0.1) when ``friction``, a constant disturbance of
    ``disturbance`` N m on each joint and torque limits ``torque_limit``
    (>= 200 N m: none).
    """
    if controller not in laws:
        raise ValueError(f"controller must be one of {tuple(laws)}, not {controller!r}")
    law, n_state = laws[controller]
    f = 0.1 if friction else 0.0
    plant = example_arm().with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)
    kp, kv = controllers.critical_gains(omega_n)
    ctl = Controller(law, [kp, kv, ki], state=n_state)
    tau_max = None if torque_limit >= NO_LIMIT else torque_limit
    return simulate(plant, ctl, example_reference(), t_final, dt=dt,
                    tau_d=[disturbance, disturbance] if disturbance else None, tau_max=tau_max)


def _torque_limits(res, after, extra=()):
    """y-limits of the torque panel from the data after ``after`` s (the t = 0 kick left out)."""
    sel = res.t >= min(after, res.t[-1])
    data = res.tau[sel]
    lo, hi = float(np.nanmin(data)), float(np.nanmax(data))
    for x in extra:
        lo, hi = min(lo, x), max(hi, x)
    pad = 0.12 * max(hi - lo, 1e-3)
    return lo - pad, hi + pad


def head_to_head_dashboard(laws, t_final=10.0, dt=1e-3, after=0.5):
    """The laws of Table 4.4.1 side by side on Example 4.4-1 (see :func:`head_to_head_run`).

    Top: |e_i| on a log axis (so 1e-2 and 1e-6 rad are both readable);
    bottom: the torques, scaled to the data for t >= ``after`` s so the
    start-up kick at t = 0 does not squash the rest (its peak is in the text).
    A dropdown over the labels of ``laws`` and sliders for omega_n (critical
    damping), k_i, payload, friction, disturbance and torque limit.
    """
    from .course.dashboards import Dashboard

    labels = list(laws)
    fig, axes = figures.new_figure(2, 1, width=9.0, height_per_row=2.8)
    ax_e, ax_t = axes
    e_lines = [ax_e.semilogy([], [], color=JOINT_COLORS[i], lw=1.1, label=f"joint {i + 1}")[0]
               for i in range(2)]
    t_lines = [ax_t.plot([], [], color=JOINT_COLORS[i], lw=1.1)[0] for i in range(2)]
    ax_e.set_ylabel("|tracking error| (rad)")
    ax_t.set_ylabel("torque (N m)")
    ax_t.set_xlabel("time t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.legend(handles=e_lines, loc="outside right upper", fontsize=8)
    limit_lines = [ax_t.axhline(s * NO_LIMIT, color="0.5", ls="--", lw=0.8, visible=False)
                   for s in (1, -1)]

    def update(controller=labels[0], omega_n=10.0, ki=500.0, payload=0.0, friction=False,
               disturbance=0.0, torque_limit=NO_LIMIT):
        res = head_to_head_run(laws, controller, omega_n, ki, payload, friction, disturbance,
                               torque_limit, t_final, dt)
        mag = np.maximum(np.abs(res.e), E_FLOOR)
        for i in range(2):
            e_lines[i].set_data(res.t, mag[:, i])
            t_lines[i].set_data(res.t, res.tau[:, i])
        ax_e.set_xlim(0.0, t_final)
        finite = mag[np.isfinite(mag)]
        top = float(finite.max()) if finite.size else 1.0
        ax_e.set_ylim(E_FLOOR / 2, 3.0 * top)
        limited = torque_limit < NO_LIMIT
        for s, line in zip((1, -1), limit_lines):
            line.set_visible(limited)
            line.set_ydata([s * torque_limit] * 2)
        ax_t.set_ylim(*_torque_limits(res, after, (torque_limit, -torque_limit) if limited else ()))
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
        ax_e.set_title(head if not notes else "; ".join(notes), fontsize=9,
                       color="tab:red" if notes else "black")
        later = min(2.0, res.t[-1])
        text = (f"{head}: max |e| = {res.max_error():.3g} rad, max |e| (t >= 2 s) = "
                f"{res.max_error(later):.3g} rad, RMS e (t >= 2 s) = {res.rms_error(later):.3g} "
                f"rad, peak |tau| = {res.peak_torque():.3g} N m (torque axis drawn from "
                f"t = {after:g} s)")
        return text + "".join(f"\n⚠ {n}" for n in notes)

    return Dashboard(update, fig, controller=labels,
                     omega_n=(10.0, 2.0, 60.0, 1.0), ki=(500.0, 0.0, 5000.0, 50.0),
                     payload=(0.0, 0.0, 3.0, 0.1), friction=False,
                     disturbance=(0.0, 0.0, 5.0, 0.1), torque_limit=(NO_LIMIT, 5.0, NO_LIMIT, 5.0))


# ==========================================================================
# Exercise checks
# ==========================================================================
_ALIASES = {"k_p": "kp", "kp": "kp", "K_p": "kp", "k_v": "kv", "kv": "kv", "K_v": "kv",
            "k_i": "ki", "ki": "ki", "K_i": "ki", "s": "s", "J": "J", "B": "B",
            "omega": "w", "w": "w", "ω": "w"}


def _not_done(title, what):
    """The one line an unanswered exercise prints; returns None (no bare False in the notebook)."""
    print(f"{title}: not done yet ({what})")
    return None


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


def _as_function(c, name, expr, allowed):
    """A numeric function f(**canonical names) from a sympy expression, or None (recorded)."""
    sp = _sympy()
    if expr is None:
        c.check(False, "", f"{name}: missing")
        return None
    try:
        sexpr, unknown, canon = _by_name(expr, allowed)
    except (sp.SympifyError, TypeError) as exc:
        c.check(False, "", f"{name}: not a sympy expression ({exc})")
        return None
    if unknown:
        c.check(False, "", f"{name}: unknown symbol(s) {unknown}; use only "
                           f"{', '.join(sorted(allowed))}")
        return None
    names = sorted(allowed)
    f = sp.lambdify([canon[k] for k in names], sexpr, "math")
    return lambda **v: float(f(*(v[k] for k in names)))


def _H2(kp, kv, w):
    return 1.0 / ((kp - w * w) ** 2 + (kv * w) ** 2)


@register("4.4-1")
def check_4_4_1(H2_critical=None, w_peak=None, sup_H=None, sup_sH=None):
    """Problem 4.4-1: the steps to (4.4.30) and (4.4.32), as sympy expressions.

    ``H2_critical``: |H(j omega)|^2 at critical damping, in omega and k_p;
    ``w_peak``: the frequency where |j omega H(j omega)| is largest, for any
    damping (in k_p, k_v); ``sup_H`` (critical damping) and ``sup_sH`` (any
    damping): the suprema, in k_p and k_v.  Compared numerically at several
    gains; a wrong answer gets a hint, never the value.
    """
    title = "Problem 4.4-1"
    if all(x is None for x in (H2_critical, w_peak, sup_H, sup_sH)):
        return _not_done(title, "give H2_critical, w_peak, sup_H and sup_sH as sympy expressions")
    c = Checklist(title)
    cases = [(4.0, 4.0), (100.0, 20.0), (2500.0, 100.0)]           # critically damped
    loose = [(100.0, 6.0), (49.0, 30.0)]                          # other damping
    f = _as_function(c, "H2_critical", H2_critical, {"w", "kp"})
    if f is not None:
        ok = all(math.isclose(f(w=w, kp=kp), _H2(kp, kv, w), rel_tol=1e-9)
                 for kp, kv in cases for w in (0.3, 3.0, 30.0))
        c.check(ok, "|H(jw)|^2 at critical damping is right",
                "|H(jw)|^2 at critical damping is not right: put k_v = 2 sqrt(k_p) into "
                "(k_p - w^2)^2 + k_v^2 w^2 and expand")
    f = _as_function(c, "w_peak", w_peak, {"kp", "kv"})
    if f is not None:
        def peak(kp, kv):
            w = np.logspace(-3, 3, 200001) * math.sqrt(kp)
            return float(w[np.argmax(w * w * _H2(kp, kv, w))])
        ok = all(math.isclose(f(kp=kp, kv=kv), peak(kp, kv), rel_tol=1e-3) for kp, kv in cases + loose)
        c.check(ok, "the peak frequency of |jwH| is right (and does not depend on the damping)",
                "the peak frequency of |jwH| is not right: where is (k_p - w^2)^2 / w^2 smallest?")
    for name, expr, deriv, gains in (("sup_H", sup_H, 0, cases), ("sup_sH", sup_sH, 1, cases + loose)):
        f = _as_function(c, name, expr, {"kp", "kv"})
        if f is None:
            continue
        ok = all(math.isclose(f(kp=kp, kv=kv), _sup_numeric(kp, kv, deriv), rel_tol=1e-4)
                 for kp, kv in gains)
        hint = ("|H| at critical damping falls from w = 0: evaluate it there" if deriv == 0 else
                "evaluate |jwH| at your peak frequency; the result holds for every damping")
        c.check(ok, f"{name} is right", f"{name} is not the Bode peak: {hint}")
    return c.done()


def _sup_numeric(kp, kv, derivative):
    w = np.concatenate([[0.0], np.logspace(-3, 4, 40001)]) * math.sqrt(kp)
    h = (1j * w) ** derivative / ((1j * w) ** 2 + kv * 1j * w + kp)
    return float(np.abs(h).max())


_RUNS = {}


def _underdamped_run(zeta):
    key = ("4.4-2", round(float(zeta), 12))
    if key not in _RUNS:
        arm = example_arm()
        kp, kv = controllers.critical_gains(10.0, zeta=zeta)
        _RUNS[key] = simulate(arm, controllers.computed_torque(arm, kp, kv), example_reference(), 3.0)
    return _RUNS[key]


@register("4.4-2")
def check_4_4_2(answer=None):
    """Problem 4.4-2: an underdamped run of Example 4.4-1.

    ``answer = dict(zeta=..., min_e1=..., min_e2=...)``: the damping ratio
    used with omega_n = 10 rad/s (k_p = 100, k_v = 20 zeta) and the most
    negative values of e_1 and e_2 measured in the first 3 s of the run from
    rest at q = 0.  They are compared with our own run at that zeta.
    """
    title = "Problem 4.4-2"
    if answer is None:
        return _not_done(title, "set answer = dict(zeta=..., min_e1=..., min_e2=...)")
    c = Checklist(title)
    zeta = float(answer.get("zeta", float("nan")))
    if not c.check(0 < zeta < 1, f"zeta = {zeta:g} is underdamped",
                   f"zeta = {zeta:g} is not underdamped: choose 0 < zeta < 1"):
        return c.done()
    res = _underdamped_run(zeta)
    for i, key in enumerate(("min_e1", "min_e2")):
        if not c.check(key in answer, f"{key} given", f"{key} is missing"):
            continue
        value, want = float(answer[key]), float(res.e[:, i].min())
        c.check(math.isclose(value, want, rel_tol=0.02, abs_tol=2e-4),
                f"{key} = {value:.4g} rad agrees with our run",
                f"{key} = {value:.4g} rad does not agree with our run at this zeta: simulate with "
                "k_p = 100, k_v = 20 zeta from q(0) = q'(0) = 0 for 3 s and take the minimum of "
                f"e[:, {i}] (the error q_d - q, not q)")
    return c.done()


@register("4.4-3")
def check_4_4_3(delta1=None, routh_s1=None, ki_max=None):
    """Problem 4.4-3: the PID loop of Figure 4.4.12, step by step.

    ``delta1``: the characteristic polynomial Delta_1(s) (any constant
    multiple), ``routh_s1``: the first-column entry of the s^1 row of its
    Routh array (for Delta_1 with leading coefficient J), ``ki_max``: the
    largest stable k_i (an expression, or the inequality ``k_i < ...``).
    Symbols s, J, B, k_p, k_v, k_i.
    """
    sp = _sympy()
    title = "Problem 4.4-3"
    if delta1 is None and routh_s1 is None and ki_max is None:
        return _not_done(title, "give delta1, routh_s1 and ki_max")
    c = Checklist(title)
    allowed = {"s", "J", "B", "kp", "kv", "ki"}
    S = {k: sp.Symbol(k, positive=True) for k in allowed}
    ref = S["J"] * S["s"] ** 3 + (S["B"] + S["kv"]) * S["s"] ** 2 + S["kp"] * S["s"] + S["ki"]
    entry = ((S["B"] + S["kv"]) * S["kp"] - S["J"] * S["ki"]) / (S["B"] + S["kv"])
    bound_ref = (S["B"] + S["kv"]) * S["kp"] / S["J"]

    def same(got, want, scale_free=False):
        mine, unknown, _ = _by_name(got, allowed)
        if unknown:
            return None, unknown
        if scale_free:
            ratio = sp.simplify(mine / want)
            return bool(ratio != 0 and S["s"] not in ratio.free_symbols), []
        return sp.simplify(mine - want) == 0, []

    if delta1 is not None:
        ok, unknown = same(delta1, ref, scale_free=True)
        if c.check(not unknown, "Delta_1 uses s, J, B, k_p, k_v, k_i",
                   f"Delta_1 has unknown symbol(s) {unknown}"):
            c.check(ok, "Delta_1(s) is the characteristic polynomial",
                    "Delta_1 is not the closed loop's characteristic polynomial: write the motor "
                    "(4.4.53) with u = (k_p + k_i/s) E - k_v s theta and clear the 1/s")
    else:
        c.check(False, "", "delta1 is missing")
    if routh_s1 is not None:
        ok, unknown = same(routh_s1, entry)
        if c.check(not unknown, "the Routh entry uses J, B, k_p, k_v, k_i",
                   f"the Routh entry has unknown symbol(s) {unknown}"):
            c.check(ok, "the s^1 entry of the Routh array is right",
                    "the s^1 entry is not right: it is (a1 a2 - a0 a3)/a1 for "
                    "a0 s^3 + a1 s^2 + a2 s + a3")
    else:
        c.check(False, "", "routh_s1 is missing")
    if ki_max is not None:
        if isinstance(ki_max, sp.core.relational.Relational):
            lhs = _by_name(ki_max.lhs, allowed)[0]
            ki_max = ki_max.rhs if lhs == S["ki"] else ki_max.lhs
        ok, unknown = same(ki_max, bound_ref)
        if c.check(not unknown, "the bound uses J, B, k_p, k_v",
                   f"the bound has unknown symbol(s) {unknown}"):
            c.check(ok, "the Routh bound on k_i is right",
                    "the bound is not right: the s^1 entry must stay positive; solve for k_i")
    else:
        c.check(False, "", "ki_max is missing")
    return c.done()


def _payload_run(omega_n, ki=0.0):
    key = ("payload", float(omega_n), float(ki))
    if key not in _RUNS:
        arm = example_arm()
        kp, kv = controllers.critical_gains(omega_n)
        _RUNS[key] = simulate(arm, controllers.computed_torque(arm, kp, kv, ki), example_reference(),
                              10.0, plant_changes=[(5.0, {"m2": 2.0})])
    return _RUNS[key]


def _friction_run(omega_n, ki=0.0):
    key = ("friction", float(omega_n), float(ki))
    if key not in _RUNS:
        plant = arms.two_link_planar(fv=0.1, fd=0.1)
        model = plant.with_params(fv1=0, fv2=0, fd1=0, fd2=0)
        kp, kv = controllers.critical_gains(omega_n)
        _RUNS[key] = simulate(plant, controllers.computed_torque(model, kp, kv, ki),
                              example_reference(), 10.0)
    return _RUNS[key]


def _numbers(c, answer, measure, label, hint, rel=0.03):
    """Compare {key: number} with measure(key) (hint on failure, never our value)."""
    measured = {}
    for key, value in answer.items():
        want = measure(key)
        measured[key] = want
        c.check(math.isclose(float(value), want, rel_tol=rel, abs_tol=1e-6),
                f"{label(key)}: {float(value):.4g} agrees with our run",
                f"{label(key)}: {float(value):.4g} is not within {100 * rel:g} % of our run; {hint}")
    return measured


def _split(answer, flag):
    answer = dict(answer)
    verdict = answer.pop(flag, None)
    return answer, verdict


def _verdict(c, verdict, truth, flag, right, look):
    if not c.check(isinstance(verdict, bool), f"{flag} given", f"give {flag!r} as True or False"):
        return
    c.check(verdict is truth, right, f"{flag!r}: look again at {look}")


@register("4.4-4")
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
                    lambda w: f"omega_n = {w:g}: max |e| for t >= 5 s",
                    "use k_p = omega_n^2, k_v = 2 omega_n, plant_changes=[(5.0, {'m2': 2.0})] "
                    "and result.max_error(5.0)")
    ws = sorted(meas)
    truth = all(meas[a] > meas[b] for a, b in zip(ws, ws[1:]))
    _verdict(c, verdict, truth, "larger_gains_help",
             f"larger gains {'do' if truth else 'do not'} help", "how your errors change with omega_n")
    return c.done()


@register("4.4-5")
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
                    lambda k: f"{k}: max |e| for t >= 8 s",
                    "omega_n = 10 (k_p = 100, k_v = 20), k_i = 500 for PID, the payload at 5 s, "
                    "result.max_error(8.0)")
    truth = meas["PID"] < 0.5 * meas["PD"]
    _verdict(c, verdict, truth, "integral_helps",
             f"the integral term {'helps' if truth else 'does not help'} "
             "(it removes the constant part: the payload's extra gravity)", "your two numbers")
    return c.done()


@register("4.4-6")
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
                    lambda w: f"omega_n = {w:g}: max |e| for t >= 2 s",
                    "the plant has the friction, the controller's model does not; "
                    "result.max_error(2.0)")
    ws = sorted(meas)
    truth = all(meas[a] > meas[b] for a, b in zip(ws, ws[1:]))
    _verdict(c, verdict, truth, "larger_gains_help",
             f"larger gains {'do' if truth else 'do not'} help", "how your errors change with omega_n")
    return c.done()


@register("4.4-7")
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
                    lambda k: f"{k}: max |e| for t >= 2 s",
                    "omega_n = 10, k_i = 500 for PID, friction in the plant only, "
                    "result.max_error(2.0)")
    truth = meas["PID"] < 0.1 * meas["PD"]
    _verdict(c, verdict, truth, "integral_removes_it",
             f"the integral term {'removes' if truth else 'does not remove'} the friction error: "
             "friction changes sign with the velocity, so its average is nearly zero",
             "the ratio of your two numbers (under a tenth?)")
    return c.done()


@register("4.4-8")
def check_4_4_8(law=None, r=0.1):
    """Problem 4.4-8: exact CT in armature voltages for the arm with motors (k_p = 100, k_v = 20).

    ``law(q, qd, eps, q_d, qd_d, qdd_d, r) -> v`` (arrays (2,), volts) for the
    :class:`Motor` constants.  Checked at random states against the exact law
    and by simulation (:func:`simulate_motor_arm`): the error must die out as
    in Example 4.4-1 (below 1e-4 rad after 1 s).
    """
    title = "Problem 4.4-8"
    if law is None:
        return _not_done(title, "write law(q, qd, eps, q_d, qd_d, qdd_d, r) returning the voltages v")
    c = Checklist(title)
    rng = np.random.default_rng(44)
    worst, hint = 0.0, ""
    hints = {"arm only": "you left out the motor terms J_m/r^2 and B/r^2",
             "motor only": "you left out the arm's M(q) and N(q, q')"}
    for _ in range(5):
        q, qd, q_d, qd_d, qdd_d = rng.uniform(-1, 1, (5, 2))
        eps = np.zeros(2)
        want = _motor_voltage("exact", q, qd, eps, q_d, qd_d, qdd_d, r)
        got = np.asarray(law(q, qd, eps, q_d, qd_d, qdd_d, r), float)
        err = float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-9))
        if err > worst:
            worst = err
            for variant, text in hints.items():
                if np.allclose(got, _motor_voltage(variant, q, qd, eps, q_d, qd_d, qdd_d, r),
                               rtol=1e-6):
                    hint = text
            if not hint and np.allclose(got * r, want, rtol=1e-6):
                hint = "your voltage is 1/r times too large: v = (r / K_M) tau"
            if not hint and np.allclose(got, want * r * r, rtol=1e-6):
                hint = "the motor terms are seen at the joint as J_m/r^2 and B/r^2"
    c.check(worst < 1e-6, "v equals the exact CT voltage at random states",
            f"v differs from the exact CT voltage (relative error {worst:.3g})"
            + (f": {hint}" if hint else ""))
    res = simulate_motor_arm(law, r=r, t_final=1.2)
    err = float(res.max_error(1.0))
    c.check(err < 1e-4, f"the error dies out: max |e| for t >= 1 s is {err:.2g} rad",
            f"the error does not die out: max |e| for t >= 1 s is {err:.3g} rad"
            + ("" if res.ok else f" ({res.status})"))
    return c.done()


def _gear_check(title, answer, kind, flag, expect_increasing, ki=0.0):
    if answer is None:
        return _not_done(title, f"fill in {{r: max |e| for t >= 1 s, ..., {flag!r}: ...}}")
    c = Checklist(title)
    values, verdict = _split(answer, flag)
    values = {float(r): v for r, v in values.items()}
    if not c.check(len(values) >= 2, "at least two gear ratios", "try at least two gear ratios"):
        return c.done()
    ratios = sorted(values)
    meas = _motor_errors(kind, ratios, ki)
    for r in ratios:
        value = float(values[r])
        c.check(math.isclose(value, meas[r], rel_tol=0.03, abs_tol=1e-6),
                f"r = {r:g}: max |e| = {value:.4g} rad agrees with our run",
                f"r = {r:g}: {value:.4g} rad is not within 3 % of our run; check your law "
                "(k_p = 100, k_v = 20), simulate_motor_arm(law, r) and result.max_error(1.0)")
    errs = [meas[r] for r in ratios]                      # increasing r
    truth = (all(a > b for a, b in zip(errs, errs[1:])) if expect_increasing
             else all(a < b for a, b in zip(errs, errs[1:])))
    _verdict(c, verdict, truth, flag, f"{flag} is {truth}", "how your errors change with r")
    return c.done()


@register("4.4-9")
def check_4_4_9(answer=None):
    """Problem 4.4-9: CT designed on the arm alone, run on arm plus motors.

    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "worse_as_r_decreases": True/False}``.
    """
    return _gear_check("Problem 4.4-9", answer, "arm only", "worse_as_r_decreases", True)


@register("4.4-10")
def check_4_4_10(answer=None):
    """Problem 4.4-10: CT designed on the motors alone, run on arm plus motors.

    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "better_as_r_decreases": True/False}``.
    """
    return _gear_check("Problem 4.4-10", answer, "motor only", "better_as_r_decreases", False)


@register("4.4-11")
def check_4_4_11(answer=None):
    """Problem 4.4-11: classical PID designed on the motor model, run on arm plus motors.

    Gains placed for ``J (s^3 + k_v s^2 + k_p s + k_i)`` with ``J = J_m/r^2``,
    k_p = 100, k_v = 20, k_i = 500.
    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "better_as_r_decreases": True/False}``.
    """
    return _gear_check("Problem 4.4-11", answer, "classical", "better_as_r_decreases", False,
                       ki=500.0)


def _flexible_mean(k):
    key = ("flex", float(k))
    if key not in _RUNS:
        res = simulate_flexible_arm(k)
        _RUNS[key] = float(res.e[res.t >= 1.0, 0].mean())
    return _RUNS[key]


@register("4.4-12")
def check_4_4_12(answer=None):
    """Problem 4.4-12: rigid CT (omega_n = 10) through flexible shafts, motor encoders.

    ``answer = {k: mean of e_1 over 1 <= t <= 1.5 s, ..., "link_sensing_stable": True/False}``
    for at least two shaft stiffnesses k (N m/rad), and whether the same
    controller is stable when it measures the link angles instead (judged
    for joint 2, J_link = 1 kg m^2, at your stiffest shaft).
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
    g1 = float(example_arm().G(np.zeros(2))[0])
    for k in ks:
        value = float(values[k])
        c.check(math.isclose(value, _flexible_mean(k), rel_tol=0.03, abs_tol=1e-6),
                f"k = {k:g}: mean e_1 = {value:.4g} rad; k e_1 = {k * value:.3g} N m vs "
                f"G_1 = {g1:.3g} N m",
                f"k = {k:g}: {value:.4g} rad is not within 3 % of our run; use "
                "simulate_flexible_arm(k) and the mean of e[:, 0] for t >= 1 s")
    truth = bool(flexible_joint_poles(ks[-1], 1.0, sensor="link").real.max() < 0)
    _verdict(c, verdict, truth, "link_sensing_stable",
             f"with link sensing the loop is {'stable' if truth else 'unstable'}",
             "the real parts of flexible_joint_poles(k, 1.0, sensor='link')")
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


@register("4.4-13")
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
    hints = {"Delta": "Delta = I - M^-1 M_hat (4.4.45)",
             "d": "d = Delta qdd_d + M^-1 (N - N_hat) with tau_d = 0 (4.4.46)-(4.4.47)"}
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
        c.check(not wrong, f"{name} is right",
                f"{name} differs in entries {', '.join(sorted(wrong))}: recall {hints[name]}")
    return c.done()
