# ctlib/section44.py - Section 4.4: the plants of the Problems, figures, dashboards and checks
"""What notebook ``4.4-computed-torque.ipynb`` runs on; the lesson itself is in the notebook.

The derivations, the laws of Table 4.4.1 and the measurements are notebook
cells; Example 4.4-1's arm and path are ``ctlib.course.setups.example("4.4-1")``.
Here: the polar arm of Problem 4.4-13 (:func:`polar_arm_model`), the plants
of Problems 4.4-8..12 (DC motors: :class:`Motor`, :func:`simulate_motor_arm`;
flexible shafts: :class:`Shaft`, :func:`flexible_joint_poles`,
:func:`simulate_flexible_arm`), :func:`figure_runs`, the three dashboards
(:func:`routh_dashboard`, :func:`head_to_head_dashboard`, :func:`puma_dashboard`)
that run the notebook's laws, and the checks ``check_4_4_1`` ... ``check_4_4_13``.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import arms, controllers
from .controllers import Controller
from .course import figures
from .course.checks import Checklist, close, not_done, register
from .course.dashboards import Dashboard
from .course.motion import ArmView, Motion, TimeMarker, joint_points
from .course.setups import example, planar_arm, sinusoid_441
from .simulate import simulate, simulate_many

__all__ = ["polar_arm_model", "Motor", "simulate_motor_arm", "Shaft", "flexible_joint_poles", "simulate_flexible_arm",
           "figure_runs", "routh_dashboard", "head_to_head_dashboard", "puma_dashboard", "NO_LIMIT", "J_CLASSICAL", "E_FLOOR",
           *(f"check_4_4_{k}" for k in range(1, 14))]


def _sympy():
    import sympy as sp
    return sp


# ----------------------------------- The polar arm of Problem 4.4-13
@functools.lru_cache(maxsize=None)
def polar_arm_model():
    """Closed-form dynamics of the two-link polar arm (Problem 4.4-13), from :mod:`ctlib.symbolic`: a dict
    with ``M``, ``V`` (= C q'), ``G``, ``F`` (viscous + Coulomb, opaque ``sgn``), ``N = V + F + G``, the
    symbols ``q``, ``qd``, ``qdd_d``, the parameters by name (``m1``, ``m2``, ``g``, ``fv1`` ...), ``m2_hat``."""
    sp = _sympy()
    dyn = arms.two_link_polar().symbolic
    sgn = sp.Function("sgn")          # an opaque sign, so that sympy does not split cases
    F = dyn.F.xreplace({sp.sign(v): sgn(v) for v in dyn.qd})
    V = (dyn.closed_form("C") * sp.Matrix(dyn.qd)).applyfunc(sp.expand)
    M, G = dyn.closed_form("M"), dyn.closed_form("G")
    return dict(M=M, V=V, G=G, F=F, N=V + F + G, q=list(dyn.q), qd=list(dyn.qd),
                qdd_d=sp.Matrix(sp.symbols("qdd_d1:3", real=True)),
                m2_hat=sp.Symbol("m2_hat", positive=True), **{p.name: p for p in dyn.params})


# ----------------------------------- Problems 4.4-8 .. 4.4-11: the arm with DC-motor actuators
@dataclass(frozen=True)
class Motor:
    """Armature-controlled DC motor of each joint (Section 3.6; Problem 4.4-8):
    ``J_M q_M'' + B q_M' + r tau = K_M v``, ``B = b_m + k_b k_m / R_a``, ``K_M = k_m / R_a``, gear ``q = r q_M``.
    Problem 4.4-8 gives J_m, b_m and R_a; k_m = k_b = 1 N m/A is our choice (not given)."""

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


def simulate_motor_arm(law, r=0.1, t_final=2.0, dt=1e-2, motor=None, x0=None, arm=None):
    """The arm of Example 4.4-1 driven by DC motors through gears of ratio ``r`` (Problem 4.4-8).

    In joint coordinates ``(M(q) + j I) q'' + b q' + N(q, q') = (K_M/r) v``, ``j = J_m/r^2``,
    ``b = B/r^2``.  :func:`ctlib.simulate` runs the rigid arm ``M q'' + N = tau``
    behind motors that deliver ``tau = M (M + j I)^-1 ((K_M/r) v - b q') + j (M + j I)^-1 N``,
    which turns the arm's equation into the one above.

    ``law(q, qd, eps, q_d, qd_d, qdd_d, r)`` returns the armature voltages v (V; plain numpy, run as
    Python), ``eps`` the integral of q_d - q; ``r`` in (0, 1]; ``dt`` 10 ms is ample here; ``motor``,
    ``x0`` (rest at 0) and ``arm`` (``setups.planar_arm()``) default to the Problem's.  Returns the
    ctlib.SimulationResult; its ``tau`` is what the motors deliver to the links.
    """
    motor = Motor() if motor is None else motor
    arm = planar_arm() if arm is None else arm
    r = float(r)
    if not 0.0 < r <= 1.0:
        raise ValueError(f"the gear ratio must be in (0, 1], got {r}")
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
    return simulate(arm, Controller(motors_and_law, [], state=arm.n), sinusoid_441(), t_final, dt=dt, x0=x0, jit=False)


def _motor_voltage(kind, q, qd, eps, q_d, qd_d, qdd_d, r, kp=100.0, kv=20.0, ki=0.0):
    """Reference laws of Problems 4.4-8..11 in volts, for the checks (default :class:`Motor`)."""
    motor, arm = Motor(), planar_arm()
    j, b = motor.joint_inertia(r), motor.joint_damping(r)
    e, ed = q_d - q, qd_d - qd
    a = qdd_d + kv * ed + kp * e
    tau = {"exact": lambda: arm.M(q) @ a + j * a + b * qd + arm.N(q, qd),        # 4.4-8
           "arm only": lambda: arm.M(q) @ a + arm.N(q, qd),                      # 4.4-9
           "motor only": lambda: j * a + b * qd,                                 # 4.4-10
           "classical": lambda: (j * kv - b) * ed + j * (kp * e + ki * eps)}[kind]()   # 4.4-11
    return (r / motor.K_M) * tau


@functools.lru_cache(maxsize=None)
def _motor_error(kind, r, ki=0.0):
    """max |e| for 1 <= t <= 2 s under the reference law ``kind`` at gear ratio r."""
    def law(q, qd, eps, q_d, qd_d, qdd_d, r_):
        return _motor_voltage(kind, q, qd, eps, q_d, qd_d, qdd_d, r_, ki=ki)
    return float(simulate_motor_arm(law, r).max_error(1.0))


# ----------------------------------- Problem 4.4-12: the arm driven through flexible shafts
@dataclass(frozen=True)
class Shaft:
    """Motor inertia and flexible coupling of each joint (Example 3.6.1; Problem 4.4-12):
    ``J_m th_m'' + b (th_m' - q') + k (th_m - q) = u``, the link feels ``b (th_m' - q') + k (th_m - q)``.
    Our values (the book gives none): J_m = 0.1 kg m^2, b = 0.5 N m s/rad; the stiffness k is varied."""

    J_m: float = 0.1
    b: float = 0.5


def flexible_joint_poles(k, J_link, kp=100.0, kv=20.0, sensor="motor", shaft=None):
    """The 4 closed-loop poles (1/s) of one joint of Problem 4.4-12, linearised (no gravity, fixed inertia).

    Link ``J_link q'' = k (th - q) + b (th' - q')``, motor ``J_m th'' = u - k (th - q) - b (th' - q')``,
    rigid CT ``u = (J_link + J_m)(-k_p x - k_v x')`` with x = th (``sensor="motor"``) or q (``"link"``).
    """
    if sensor not in ("motor", "link"):
        raise ValueError(f"sensor must be 'motor' or 'link', not {sensor!r}")
    shaft = Shaft() if shaft is None else shaft
    Jm, b, Jt = shaft.J_m, shaft.b, shaft.J_m + J_link
    A = np.array([[0.0, 1.0, 0.0, 0.0],                     # state (q, q', th, th')
                  [-k / J_link, -b / J_link, k / J_link, b / J_link],
                  [0.0, 0.0, 0.0, 1.0],
                  [k / Jm, b / Jm, -k / Jm, -b / Jm]])
    A[3, [2, 3] if sensor == "motor" else [0, 1]] -= np.array([kp, kv]) * Jt / Jm      # u on the measured x
    return np.linalg.eigvals(A)


@functools.lru_cache(maxsize=None)
def _flexible_law(arm):
    """Shafts, motors and the rigid CT law as one law with state z = (theta_m, theta_m')."""
    M, N = arm.jit.M, arm.jit.N

    def rigid_ct_through_shafts(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):
        kp, kv, k, b, jm, link = p[0], p[1], p[2], p[3], p[4], p[5]
        n = q.shape[0]
        th, thd = z[:n], z[n:]                   # motor angles and rates
        x = th + link * (q - th)                 # what the controller measures
        xd = thd + link * (qd - thd)
        a = qdd_d + kv * (qd_d - xd) + kp * (q_d - x)
        u = M(x) @ a + jm * a + N(x, xd)          # rigid CT of arm plus motor inertia
        coupling = k * (th - q) + b * (thd - qd)  # what the shafts pass to the links
        dz[:n] = thd
        dz[n:] = (u - coupling) / jm
        return coupling

    return rigid_ct_through_shafts


def simulate_flexible_arm(stiffness, kp=100.0, kv=20.0, t_final=1.5, dt=2e-3, shaft=None,
                          sensor="motor"):
    """CT designed for a rigid arm, applied through flexible shafts (:class:`Shaft`; Problem 4.4-12).

    The controller believes motor and link rigidly joined and applies
    ``u = (M(x) + J_m I)(qdd_d + k_v (qd_d - x') + k_p (q_d - x)) + N(x, x')``, x the motor
    (``sensor="motor"``) or link angles.  The motor angles and rates are the law's state ``z``,
    integrated with the arm from rest at q = 0; 2 ms resolves k up to 1e4 N m/rad.
    Returns the ctlib.SimulationResult (``e`` is the link error).
    """
    flexible_joint_poles(1.0, 1.0, sensor=sensor)          # checks the sensor's name
    shaft = Shaft() if shaft is None else shaft
    p = [kp, kv, float(stiffness), shaft.b, shaft.J_m, 1.0 if sensor == "link" else 0.0]
    return simulate(planar_arm(), Controller(_flexible_law(planar_arm()), p, state=4), sinusoid_441(), t_final,
                    dt=dt)


# ----------------------------------- Figures and dashboards
def figure_runs(runs, what=("e", "tau"), title=None, after=None):
    """One column per run (a dict label -> SimulationResult), one row per quantity of
    :data:`ctlib.course.figures.ROWS`; ``after`` (s) hides the start-up transient.
    The legends sit right of the last column, never over the data."""
    cols = len(runs)
    fig, axes = figures.new_figure(len(what), cols, width=min(4.2 * cols, 13.0) + 1.6,
                                   height_per_row=2.4, sharex="col")
    axes = axes.reshape(len(what), cols)
    for c, (label, res) in enumerate(runs.items()):
        sel = slice(None) if after is None else res.t >= after
        for r, key in enumerate(what):
            name, unit, sym = figures.ROWS[key]
            data = getattr(res, key)
            for i in range(data.shape[1]):
                axes[r, c].plot(res.t[sel], data[sel, i], lw=1.1, label=f"${sym}_{i + 1}$")
            figures.style(axes[r, c], xlabel="time t (s)" if r == len(what) - 1 else None,
                          ylabel=f"{name} ({unit})" if c == 0 else None, title=label if r == 0 else None,
                          legend="outside" if c == cols - 1 else None)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def routh_dashboard(pid_law, t_final=10.0, dt=5e-3):
    """PID computed torque with the disturbance of Example 4.4-2; k_p, k_v, k_i sliders (4.4.42).

    ``pid_law(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps)`` is the notebook's law, ``p = [k_p, k_v, k_i]``.
    The RK4 step ``dt`` = 5 ms gives the errors of dt = 1 ms to 0.2 % over the sliders' ranges
    (the fastest root, about -60 1/s, times dt is 0.3: well inside RK4's stable region, 2.8).
    Left the joint errors, right the roots of ``s^3 + k_v s^2 + k_p s + k_i``; past ``k_i = k_p k_v``
    the title says "unstable" (the numbers are in the text under the figure).
    Returns a :class:`ctlib.course.dashboards.Dashboard`.
    """
    ex = example("4.4-2")                               # the arm, path, gains and tau_d of Example 4.4-2
    fig, (ax_e, ax_r) = figures.new_figure(1, 2, width=10.0, height_per_row=3.4, sharex=False)
    lines = [ax_e.plot([], [], lw=1.1, label=f"$e_{i + 1}$")[0] for i in range(2)]
    figures.style(ax_e, "time t (s)", "tracking error (rad)", legend="outside")
    (roots_line,) = ax_r.plot([], [], "x", ms=9, mew=2, color="k")
    ax_r.axvline(0.0, color="tab:red", lw=1)
    figures.style(ax_r, "Re s (1/s)", "Im s (rad/s)", "roots of $s^3 + k_v s^2 + k_p s + k_i$")

    def update(kp=100.0, kv=20.0, ki=500.0):
        res = simulate(ex.arm, Controller(pid_law, [kp, kv, ki], state=2), ex.reference, t_final, dt=dt,
                       tau_d=ex.extra["tau_d"])
        for i, line in enumerate(lines):
            line.set_data(res.t, res.e[:, i])
        figures.fit_limits(ax_e, [0.0, t_final], [res.e])
        roots = np.roots([1.0, kv, kp, ki])
        roots_line.set_data(roots.real, roots.imag)
        span = max(np.abs(roots).max() * 1.15, 1.0)
        ax_r.set_xlim(-span, 0.35 * span)
        ax_r.set_ylim(-0.8 * span, 0.8 * span)
        bound = kp * kv
        verdict = (f"stable: k_i = {ki:g} < k_p k_v = {bound:g}" if ki < bound else
                   f"marginal: k_i = k_p k_v = {bound:g} (roots on the imaginary axis)" if ki == bound else
                   f"unstable: k_i = {ki:g} > k_p k_v = {bound:g}")
        title = ("stable: k_i < k_p k_v" if ki < bound else "⚠ marginal: k_i = k_p k_v" if ki == bound else
                 "⚠ unstable: k_i > k_p k_v")                  # the numbers change with the sliders: in the text
        ax_e.set_title(title + ("" if res.ok else ", the run diverged (see below)"),
                       color="tab:green" if ki < bound else "tab:red", fontsize=10)
        last = res.max_error(max(res.t[-1] - 1.0, 0.0))
        return (f"{verdict}{'' if res.ok else '; ' + res.status}; largest root real part {roots.real.max():+.3g} 1/s; "
                f"max |e| in the last second of the run {last:.3g} rad")

    kp, kv, ki = ex.gains
    return Dashboard(update, fig, kp=(kp, 10.0, 400.0, 5.0), kv=(kv, 2.0, 60.0, 1.0), ki=(ki, 0.0, 6000.0, 50.0))


#: Torque-limit slider value meaning "no limit".
NO_LIMIT = 200.0
#: Joint 1's inertia along Example 4.4-1, M_11 = 3 + 2 cos(theta_2) at theta_2 = 0.1 rad: the J
#: of the classical Routh condition (4.4.62) (B = 0, no gear).
J_CLASSICAL = 3.0 + 2.0 * math.cos(0.1)
#: |e| below this is drawn at this value on the log panel (the runs reach 1e-12).
E_FLOOR = 1e-8


#: The two compared controllers' colours (arm, error and torque lines).
_COLORS = ("tab:blue", "tab:red")
#: Lines and arms are drawn every 5 ms (2 steps): 4 samples per pixel of a 10 s axis; a frame steps 4 ms at 1/10 speed.
_DRAW_DT = 5e-3
#: The arm panel's limits (m): the reach a1 + a2 = 2 m, stretched along x and sagging below, as in Example 4.4-1.
_ARM_XLIM, _ARM_YLIM = (-0.3, 2.2), (-1.4, 0.8)


def _legend(ax, **kw):
    """(Re)make ``ax``'s legend only when its labels changed (a new legend costs a full drawing)."""
    handles, labels = ax.get_legend_handles_labels()
    old = ax.get_legend()
    if old is not None and [t.get_text() for t in old.get_texts()] == labels:
        return
    if old is not None:
        old.remove()
    if labels:
        ax.legend(handles, labels, fontsize=8, **kw)


def head_to_head_dashboard(laws, t_final=10.0, dt=2.5e-3, after=0.5):
    """The laws of Table 4.4.1 two at a time on Example 4.4-1, as a Dashboard that plays the arms.

    ``laws`` maps a label to ``(law, n_state)``, a law of the notebook taking ``p = [k_p, k_v, k_i]``
    and the size of its state.  Controls: the law and the law it is compared with (or "none"),
    omega_n (critical damping), k_i, a payload (kg added to m2, unknown to the laws), the friction
    of Problem 4.4-6, a disturbance (N m per joint), a torque limit (200: none).  Left |e_i| (log,
    top) and the torques (bottom, scaled to t >= ``after`` s), joint 1 solid and joint 2 dashed, in
    each law's colour; right the two arms overlaid at time t (the play button and t (ms)), each
    with its hand's trace, and the desired hand position; time markers on both time plots.  Lines
    and arms show the runs every 5 ms (the numbers in the text use every step).
    The RK4 step ``dt`` = 2.5 ms gives the max and RMS errors and peak torques of dt = 1 ms to 0.2 %
    (not where a wound-up integrator spins the arm round); at 5 ms friction makes omega_n = 60 unstable.
    """
    import ipywidgets as widgets
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 5.6), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.75, 1.0])
    ax_e = fig.add_subplot(grid[0, 0])
    ax_t = fig.add_subplot(grid[1, 0], sharex=ax_e)
    ax_arm = fig.add_subplot(grid[:, 1])
    names = list(laws)
    e_lines, t_lines = [], []
    for color in _COLORS:
        e_lines.append([ax_e.semilogy([], [], ls, color=color, lw=1.1)[0] for ls in ("-", "--")])
        t_lines.append([ax_t.plot([], [], ls, color=color, lw=1.1)[0] for ls in ("-", "--")])
    limit_lines = [ax_t.axhline(s * NO_LIMIT, color="0.5", ls="--", lw=0.8, visible=False) for s in (1, -1)]
    figures.style(ax_e, ylabel="|tracking error| (rad)", legend=None)
    figures.style(ax_t, "time t (s)", "torque (N m)", legend=None)
    model = planar_arm()
    views = [ArmView(ax_arm, model, color=color) for color in _COLORS]
    ax_arm.set(xlim=_ARM_XLIM, ylim=_ARM_YLIM, aspect="equal")
    figures.style(ax_arm, "x (m)", "y (m)", "the arms at time t (x: desired hand position)", legend=None)
    motion = Motion(views[::-1], TimeMarker([ax_e, ax_t]))         # the first law's arm drawn last, on top
    hand_d = [np.zeros((0, 2))]             # the desired hand positions: the same path in every run, so computed once
    step = max(1, round(_DRAW_DT / dt))         # the samples drawn: every step-th

    def job(name, omega_n, ki, payload, friction, disturbance, torque_limit):
        """The simulate() arguments of law ``name``'s run."""
        law, n_state = laws[name]
        f = 0.1 if friction else 0.0
        plant = model.with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)
        kp, kv = controllers.critical_gains(omega_n)
        limited = torque_limit < NO_LIMIT
        return dict(arm=plant, controller=Controller(law, [kp, kv, ki], state=n_state),
                    reference=sinusoid_441(), t_final=t_final, dt=dt,
                    tau_d=[disturbance] * 2 if disturbance else None,
                    tau_max=torque_limit if limited else None)

    def flags(name, res, omega_n, ki):
        """What the text and the title say of law ``name``'s run ``res``."""
        kp, kv = controllers.critical_gains(omega_n)
        notes = []
        if name == "PID CT" and ki >= kp * kv:
            notes.append(f"unstable: k_i = {ki:g} >= k_p k_v = {kp * kv:g} (Routh, 4.4.42)")
        if name == "classical PID" and ki >= kp * kv / J_CLASSICAL:
            notes.append(f"unstable by Routh (4.4.62) with J = M_11 = {J_CLASSICAL:.3g} kg m^2: "
                         f"k_i = {ki:g} >= k_v k_p / J = {kp * kv / J_CLASSICAL:.4g}")
        words = ["unstable by Routh"] if notes else []          # for the title; the numbers are in notes
        if not res.ok:
            notes.append(res.status)
            words.append("the run " + res.status.split(" at t")[0])     # "diverged" or "stopped"
        return notes, words

    def draw(k, name, res):
        """Law ``k``'s (0: the first, 1: the compared one) lines and arm; ``res`` None: none."""
        for i in range(2):
            if res is None:
                e_lines[k][i].set_data([], [])
                t_lines[k][i].set_data([], [])
            else:
                e_lines[k][i].set_data(res.t[::step], np.maximum(np.abs(res.e[::step, i]), E_FLOOR))
                t_lines[k][i].set_data(res.t[::step], res.tau[::step, i])
            e_lines[k][i].set_label("_" if res is None else f"{name}: joint {i + 1}")
        views[k].links.set_label("_" if res is None else name)
        if res is None:
            views[k].follow(views[0].t, np.full((len(views[0].t), 2), np.nan))
        else:
            t, q = res.t[::step], res.q[::step]
            if k == 0 and len(hand_d[0]) < len(t):
                hand_d[0] = joint_points(model, res.q_desired[::step])[:, -1, :2]
            views[k].follow(t, q, desired=hand_d[0][: len(t)] if k == 0 else None)

    first, second = names[0], "PD-gravity" if "PD-gravity" in laws else names[-1]

    def update(controller=first, compare_with=second, omega_n=10.0, ki=500.0, payload=0.0, friction=False,
               disturbance=0.0, torque_limit=NO_LIMIT):
        plant = dict(omega_n=omega_n, ki=ki, payload=payload, friction=friction, disturbance=disturbance,
                     torque_limit=torque_limit)
        shown_names = [controller] + ([compare_with] if compare_with != "none" else [])
        runs = simulate_many([job(name, **plant) for name in shown_names], workers=2)   # side by side:
        res, other = (runs + [None])[:2]                       # compiled runs release the GIL
        notes, warn = flags(controller, res, omega_n, ki)
        other_notes, other_warn = flags(compare_with, other, omega_n, ki) if other is not None else ([], [])
        draw(0, controller, res)
        draw(1, compare_with, other)
        _legend(ax_e, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        _legend(ax_arm, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)     # outside: not redrawn by frames
        shown = [r for r in (res, other) if r is not None]
        figures.fit_limits(ax_e, [0.0, t_final], [np.maximum(np.abs(r.e), E_FLOOR) for r in shown], log=True)
        limited = torque_limit < NO_LIMIT
        for s, line in zip((1, -1), limit_lines):
            line.set_visible(limited)
            line.set_ydata([s * torque_limit] * 2)
        late = [r.tau[r.t >= min(after, r.t[-1])] for r in shown]
        figures.fit_limits(ax_t, [0.0, t_final], late + ([[torque_limit, -torque_limit]] if limited else []), pad=0.12)
        kp, kv = controllers.critical_gains(omega_n)
        gains = f"omega_n = {omega_n:g} rad/s (k_p = {kp:g}, k_v = {kv:g})"
        flagged = [f"{name}: {n}" for name, ns in ((controller, notes), (compare_with, other_notes)) for n in ns]
        brief = [f"{name}: {', '.join(ws)}" for name, ws in ((controller, warn), (compare_with, other_warn)) if ws]
        title = controller + (f" vs {compare_with}" if other is not None else "")    # the sliders' values: in the text
        ax_e.set_title("⚠ " + "; ".join(brief) + " (see below)" if brief else title, fontsize=9,
                       color="tab:red" if brief else "black")

        def numbers(r):
            later = min(2.0, r.t[-1])
            return (f"max |e| = {r.max_error():.3g} rad, max |e| (t >= 2 s) = {r.max_error(later):.3g} rad, "
                    f"RMS e (t >= 2 s) = {r.rms_error(later):.3g} rad, peak |tau| = {r.peak_torque():.3g} N m")

        head = f"{controller}, {gains}" + (f", k_i = {ki:g}" if "PID" in controller else "")
        text = f"{head}: {numbers(res)}"
        if other is not None:
            text += f"\ncompared with {compare_with}: {numbers(other)}"
        return (text + f" (torque axis drawn from t = {after:g} s)" + "".join(f"\n⚠ {n}" for n in flagged))

    compare = widgets.Dropdown(options=[*names, "none"], value=second, description="compare with",
                               style={"description_width": "initial"})
    return Dashboard(update, fig, motion=motion, controller=names, compare_with=compare,
                     omega_n=(10.0, 2.0, 60.0, 1.0), ki=(500.0, 0.0, 5000.0, 50.0),
                     payload=(0.0, 0.0, 3.0, 0.1), friction=False,
                     disturbance=(0.0, 0.0, 5.0, 0.1), torque_limit=(NO_LIMIT, 5.0, NO_LIMIT, 5.0))


#: The PUMA panel's limits (m) on each axis: the reach (a2 + d4 = 0.86 m) about the shoulder.
_PUMA_REACH = 0.9


def puma_dashboard(law, after=0.5):
    """Joint-space computed torque on the PUMA 560 in 3-D, as a Dashboard that plays the arm.

    ``law(t, q, qd, q_d, qd_d, qdd_d, p)`` is the notebook's law with ``p = [k_p, k_v]``; the arm,
    path and start are ``setups.example("4.4-PUMA")``.  Controls: omega_n (critical damping) and
    the start error (rad, each of joints 1-3 behind the path).  Left the arm at time t (drag it to
    turn the view), its hand's trace and the desired hand position; right the errors and torques of
    joints 1-3 (the wrist joints 4-6 stay on their path), with time markers; the torque axis is
    scaled to t >= ``after`` s, so the start-up kick (its peak is in the text) does not flatten the rest.
    """
    from matplotlib.figure import Figure

    ex = example("4.4-PUMA")
    arm = ex.arm
    fig = Figure(figsize=(11.0, 5.4), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.25])
    ax_arm = fig.add_subplot(grid[:, 0], projection="3d")
    ax_e = fig.add_subplot(grid[0, 1])
    ax_t = fig.add_subplot(grid[1, 1], sharex=ax_e)
    ax_arm.plot([0.0, 0.0], [0.0, 0.0], [-_PUMA_REACH, 0.0], color="0.75", lw=6)   # the pedestal (not modelled)
    view = ArmView(ax_arm, arm, color="tab:blue", label="PUMA 560 (x: desired hand position)")
    ax_arm.set(xlim=(-_PUMA_REACH, _PUMA_REACH), ylim=(-_PUMA_REACH, _PUMA_REACH), zlim=(-_PUMA_REACH, _PUMA_REACH),
               xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ticks = [-0.8, -0.4, 0.0, 0.4, 0.8]
    ax_arm.set(xticks=ticks, yticks=ticks, zticks=ticks)
    ax_arm.set_box_aspect((1.0, 1.0, 1.0))
    ax_arm.view_init(elev=25.0, azim=-60.0)
    ax_arm.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=8)   # outside: not redrawn at each move
    e_lines = [ax_e.plot([], [], ls, lw=lw, label=f"joint {i + 1}")[0]      # styles that show lines on top
               for i, (ls, lw) in enumerate((("-", 3.0), ("--", 1.8), (":", 1.5)))]      # of each other
    t_lines = [ax_t.plot([], [], lw=1.1, label=f"joint {i + 1}")[0] for i in range(3)]
    figures.style(ax_e, ylabel="tracking error (rad)", legend="outside")
    figures.style(ax_t, "time t (s)", "torque (N m)", legend=None)
    motion = Motion([view], TimeMarker([ax_e, ax_t]))
    q_start = ex.reference(0.0)[0]
    kp0, kv0 = ex.gains
    hand_d = [np.zeros((0, 3))]          # the desired hand positions: the path is fixed, so computed once

    def update(omega_n=math.sqrt(kp0), start_error=ex.extra["start_error"]):
        kp, kv = controllers.critical_gains(omega_n)
        x0 = np.r_[q_start - start_error * (np.arange(arm.n) < 3), np.zeros(arm.n)]
        res = simulate(arm, law, ex.reference, ex.t_final, dt=ex.dt, params=[kp, kv], x0=x0)
        if len(hand_d[0]) < len(res.t):
            hand_d[0] = joint_points(arm, res.q_desired)[:, -1]
        for i in range(3):
            e_lines[i].set_data(res.t, res.e[:, i])
            t_lines[i].set_data(res.t, res.tau[:, i])
        figures.fit_limits(ax_e, [0.0, ex.t_final], [res.e[:, :3]])
        figures.fit_limits(ax_t, [0.0, ex.t_final], [res.tau[res.t >= min(after, res.t[-1]), :3]], pad=0.12)
        view.follow(res.t, res.q, desired=hand_d[0][: len(res.t)])
        ax_e.set_title("joints 1-3" if res.ok else "⚠ the run " + res.status.split(" at t")[0] + " (see below)",
                       fontsize=9, color="black" if res.ok else "tab:red")
        later = min(1.0, res.t[-1])
        return (f"omega_n = {omega_n:g} rad/s (k_p = {kp:g}, k_v = {kv:g}): max |e| (joints 1-3) = {np.abs(res.e[:, :3]).max():.3g} rad, for t >= 1 s "
                f"{res.max_error(later):.3g} rad; wrist joints 4-6 max |e| = {np.abs(res.e[:, 3:]).max():.2g} rad; "
                f"peak |tau| = {res.peak_torque():.3g} N m (torque axis drawn from t = {after:g} s)"
                + ("" if res.ok else f"\n⚠ {res.status}"))

    return Dashboard(update, fig, motion=motion, omega_n=(math.sqrt(kp0), 2.0, 50.0, 1.0),
                     start_error=(ex.extra["start_error"], 0.0, 0.5, 0.01))


# ----------------------------------- Exercise checks (contract: ctlib.course.checks)
_ALIASES = {"k_p": "kp", "kp": "kp", "K_p": "kp", "k_v": "kv", "kv": "kv", "K_v": "kv", "k_i": "ki", "ki": "ki",
            "K_i": "ki", "s": "s", "J": "J", "B": "B", "omega": "w", "w": "w", "ω": "w"}


def _by_name(expr, allowed):
    """``expr`` with its symbols replaced by canonical ones (by name); the unknown names; the symbols."""
    sp = _sympy()
    expr = sp.sympify(expr)
    canon = {name: sp.Symbol(name, positive=True) for name in set(_ALIASES.values())}
    unknown = sorted(s.name for s in expr.free_symbols if _ALIASES.get(s.name) not in allowed)
    return expr.xreplace({s: canon[_ALIASES[s.name]] for s in expr.free_symbols if s.name not in unknown}), unknown, canon


def _as_function(c, name, expr, allowed):
    """f(**canonical names) -> the value of a sympy answer, or None (the failure recorded in ``c``)."""
    sp = _sympy()
    try:
        sexpr, unknown, canon = _by_name(expr, allowed)
    except (sp.SympifyError, TypeError) as exc:
        return c.check(False, "", f"{name}: not a sympy expression ({exc})") or None
    if unknown:
        return c.check(False, "", f"{name}: unknown symbol(s) {unknown}; use only {', '.join(sorted(allowed))}") or None
    return lambda **v: sexpr.subs({canon[k]: x for k, x in v.items()})     # judged by close()


def _H(kp, kv, w, derivative=0):
    """|(j w)^derivative H(j w)| with H = 1 / (s^2 + k_v s + k_p)."""
    return np.abs((1j * w) ** derivative / ((1j * w) ** 2 + kv * 1j * w + kp))


@register("4.4-1")
def check_4_4_1(H2_critical=None, w_peak=None, sup_H=None, sup_sH=None):
    """Problem 4.4-1, the steps to (4.4.30) and (4.4.32) as sympy expressions: ``H2_critical`` =
    |H(j omega)|^2 at critical damping (omega, k_p); ``w_peak``: where |j omega H| peaks, any damping;
    ``sup_H`` (critical damping), ``sup_sH`` (any damping): the suprema.  Compared at several gains."""
    title = "Problem 4.4-1"
    if not_done(title, H2_critical, w_peak, sup_H, sup_sH, what="H2_critical, w_peak, sup_H and sup_sH"):
        return None
    c = Checklist(title)
    cases = [(4.0, 4.0), (100.0, 20.0), (2500.0, 100.0)]           # critically damped
    loose = cases + [(100.0, 6.0), (49.0, 30.0)]                  # and other damping
    grid = lambda kp: np.concatenate([[0.0], np.logspace(-3, 3, 200001)]) * math.sqrt(kp)  # noqa: E731
    f = _as_function(c, "H2_critical", H2_critical, {"w", "kp"})
    if f is not None:
        c.check(all(close(f(w=w, kp=kp), _H(kp, kv, w) ** 2) for kp, kv in cases for w in (0.3, 3.0, 30.0)),
                "|H(jw)|^2 at critical damping is right", "|H(jw)|^2 at critical damping is not right: put "
                "k_v = 2 sqrt(k_p) into (k_p - w^2)^2 + k_v^2 w^2 and expand")
    f = _as_function(c, "w_peak", w_peak, {"kp", "kv"})
    if f is not None:
        c.check(all(close(f(kp=kp, kv=kv), grid(kp)[np.argmax(_H(kp, kv, grid(kp), 1))], rtol=1e-3)
                    for kp, kv in loose),
                "the peak frequency of |jwH| is right (and does not depend on the damping)",
                "the peak frequency of |jwH| is not right: where is (k_p - w^2)^2 / w^2 smallest?")
    for name, expr, deriv, gains, hint in (
            ("sup_H", sup_H, 0, cases, "|H| at critical damping falls from w = 0: evaluate it there"),
            ("sup_sH", sup_sH, 1, loose, "evaluate |jwH| at your peak frequency; it holds for every damping")):
        f = _as_function(c, name, expr, {"kp", "kv"})
        if f is not None:
            c.check(all(close(f(kp=kp, kv=kv), _H(kp, kv, grid(kp), deriv).max(), rtol=1e-4) for kp, kv in gains),
                    f"{name} is right", f"{name} is not the Bode peak: {hint}")
    return c.done()


@functools.lru_cache(maxsize=None)
def _ct_run(omega_n, zeta=1.0, ki=0.0, plant="nominal", t_final=10.0):
    """Our reference runs of CT (ctlib's built-in law) on Example 4.4-1: the nominal arm, the
    payload of Problem 4.4-4 (m2 = 2 kg at t = 5 s) or the friction of Problem 4.4-6."""
    arm = arms.two_link_planar(fv=0.1, fd=0.1) if plant == "friction" else planar_arm()
    model = arm.with_params(fv1=0, fv2=0, fd1=0, fd2=0) if plant == "friction" else arm
    kp, kv = controllers.critical_gains(omega_n, zeta=zeta)
    changes = [(5.0, {"m2": 2.0})] if plant == "payload" else None
    return simulate(arm, controllers.computed_torque(model, kp, kv, ki), sinusoid_441(), t_final,
                    plant_changes=changes)


@register("4.4-2")
def check_4_4_2(answer=None):
    """Problem 4.4-2: ``answer = dict(zeta=..., min_e1=..., min_e2=...)``, an underdamped run of
    Example 4.4-1 (omega_n = 10 rad/s): the most negative e_1, e_2 in 3 s from rest at q = 0."""
    title = "Problem 4.4-2"
    if not_done(title, answer, what="dict(zeta=..., min_e1=..., min_e2=...)"):
        return None
    c = Checklist(title)
    zeta = float(answer.get("zeta", float("nan")))
    if not c.check(0 < zeta < 1, f"zeta = {zeta:g} is underdamped", f"zeta = {zeta:g} is not underdamped: "
                   "choose 0 < zeta < 1"):
        return c.done()
    res = _ct_run(10.0, round(zeta, 12), t_final=3.0)
    for i, key in enumerate(("min_e1", "min_e2")):
        if c.check(key in answer, f"{key} given", f"{key} is missing"):
            c.check(close(answer[key], res.e[:, i].min(), rtol=0.02, atol=2e-4),
                    f"{key} = {float(answer[key]):.4g} rad agrees with our run",
                    f"{key} does not agree with our run at this zeta: simulate with k_p = 100, k_v = 20 zeta "
                    f"from q(0) = q'(0) = 0 for 3 s and take the minimum of e[:, {i}] (the error q_d - q, not q)")
    return c.done()


@register("4.4-3")
def check_4_4_3(delta1=None, routh_s1=None, ki_max=None):
    """Problem 4.4-3, the PID loop of Figure 4.4.12: ``delta1`` = Delta_1(s) (any constant multiple),
    ``routh_s1`` = the s^1 entry of its Routh array (leading coefficient J), ``ki_max`` = the largest
    stable k_i (or ``k_i < ...``); in the symbols s, J, B, k_p, k_v, k_i."""
    sp = _sympy()
    title = "Problem 4.4-3"
    if not_done(title, delta1, routh_s1, ki_max, what="delta1, routh_s1 and ki_max"):
        return None
    c = Checklist(title)
    allowed = {"s", "J", "B", "kp", "kv", "ki"}
    s, J, B, kp, kv, ki = (sp.Symbol(k, positive=True) for k in ("s", "J", "B", "kp", "kv", "ki"))
    if isinstance(ki_max, sp.core.relational.Relational):
        ki_max = ki_max.rhs if _by_name(ki_max.lhs, allowed)[0] == ki else ki_max.lhs
    for k, (name, got, want, right, wrong) in enumerate((
            ("Delta_1", delta1, J * s**3 + (B + kv) * s**2 + kp * s + ki, "Delta_1(s) is the characteristic "
             "polynomial", "Delta_1 is not the closed loop's characteristic polynomial: write the motor "
             "(4.4.53) with u = (k_p + k_i/s) E - k_v s theta and clear the 1/s"),
            ("the Routh entry", routh_s1, ((B + kv) * kp - J * ki) / (B + kv), "the s^1 entry of the Routh "
             "array is right", "the s^1 entry is not right: it is (a1 a2 - a0 a3)/a1 for a0 s^3 + a1 s^2 + "
             "a2 s + a3"),
            ("the bound", ki_max, (B + kv) * kp / J, "the Routh bound on k_i is right",
             "the bound is not right: the s^1 entry must stay positive; solve for k_i"))):
        try:
            mine, unknown, _ = _by_name(got, allowed)
        except (sp.SympifyError, TypeError):
            c.check(False, "", f"{name} is not a sympy expression")
            continue
        if c.check(not unknown, f"{name} uses only s, J, B, k_p, k_v, k_i", f"{name} has unknown symbol(s) {unknown}"):
            ratio = sp.simplify(mine / want)                 # Delta_1: any constant multiple
            c.check((ratio != 0 and s not in ratio.free_symbols) if k == 0 else sp.simplify(mine - want) == 0,
                    right, wrong)
    return c.done()


def _study(title, answer, flag, key, measure, label, hint, keys=None, falls=None, right=None, look=None):
    """The shape of Problems 4.4-4..12: ``answer = {key: number, ..., flag: True/False}``.

    Each number is compared with ``measure(key)`` (3 %; a failure gives the hint, never our value).
    With ``falls`` (True / False) the flag is true when our numbers all fall (rise) as the key
    grows; otherwise ``right(measured) -> (truth, text)``.
    """
    items = ", ".join(f"{k!r}: ..." for k in keys) if keys else f"{key}: ..., ..."
    if not_done(title, answer, what=f"{{{items}, {flag!r}: ...}}"):
        return None
    c = Checklist(title)
    values = {k: v for k, v in dict(answer).items() if k != flag}
    if keys:
        missing = set(keys) - set(values)
        if not c.check(not missing, f"{' and '.join(keys)} values given", f"missing {sorted(missing)}"):
            return c.done()
    elif not c.check(len(values) >= 2, "at least two values", "try at least two values"):
        return c.done()
    meas = {}
    for key, value in values.items():
        meas[key] = measure(key)
        shown = f"{value:.4g} rad" if isinstance(value, (int, float, np.floating)) else repr(value)
        c.check(close(value, meas[key], rtol=0.03, atol=1e-6), f"{label(key)} = {shown} agrees with our run",
                f"{label(key)} = {shown} is not within 3 % of our run; {hint}")
    if falls is not None:
        ours = [meas[k] for k in sorted(meas)]
        truth = all((a > b) if falls else (a < b) for a, b in zip(ours, ours[1:]))
        right = f"{flag} is {truth}"
    else:
        truth, right = right(meas)
    verdict = answer.get(flag)
    if c.check(isinstance(verdict, bool), f"{flag} given", f"give {flag!r} as True or False"):
        c.check(verdict is truth, right, f"{flag!r}: look again at {look}")
    return c.done()


@register("4.4-4")
def check_4_4_4(answer=None):
    """Problem 4.4-4: PD CT when m2 becomes 2 kg at t = 5 s (the controller keeps m2 = 1 kg).
    ``answer = {omega_n: max|e| for 5 <= t <= 10, ... (two or more), "larger_gains_help": bool}``."""
    return _study("Problem 4.4-4", answer, "larger_gains_help", "omega_n",
                  lambda w: _ct_run(float(w), plant="payload").max_error(5.0),
                  lambda w: f"omega_n = {w:g}: max |e| for t >= 5 s", "use k_p = omega_n^2, k_v = 2 omega_n, "
                  "plant_changes=[(5.0, {'m2': 2.0})] and result.max_error(5.0)", falls=True,
                  look="how your errors change with omega_n")


@register("4.4-5")
def check_4_4_5(answer=None):
    """Problem 4.4-5: PD vs PID CT (omega_n = 10, k_i = 500) with the payload of Problem 4.4-4.
    ``answer = {"PD": max|e| for 8 <= t <= 10, "PID": ..., "integral_helps": bool}``."""
    def verdict(m):
        helps = m["PID"] < 0.5 * m["PD"]
        return helps, (f"the integral term {'helps' if helps else 'does not help'} (it removes the "
                       "constant part: the payload's extra gravity)")
    return _study("Problem 4.4-5", answer, "integral_helps", None,
                  lambda k: _ct_run(10.0, ki=500.0 if k == "PID" else 0.0, plant="payload").max_error(8.0),
                  lambda k: f"{k}: max |e| for t >= 8 s", "omega_n = 10 (k_p = 100, k_v = 20), k_i = 500 for "
                  "PID, the payload at 5 s, result.max_error(8.0)", keys=("PD", "PID"), right=verdict,
                  look="your two numbers")


@register("4.4-6")
def check_4_4_6(answer=None):
    """Problem 4.4-6: PD CT on the arm with friction v = k = 0.1 that the controller ignores.
    ``answer = {omega_n: max|e| for 2 <= t <= 10, ..., "larger_gains_help": bool}``."""
    return _study("Problem 4.4-6", answer, "larger_gains_help", "omega_n",
                  lambda w: _ct_run(float(w), plant="friction").max_error(2.0),
                  lambda w: f"omega_n = {w:g}: max |e| for t >= 2 s", "the plant has the friction, the "
                  "controller's model does not; result.max_error(2.0)", falls=True,
                  look="how your errors change with omega_n")


@register("4.4-7")
def check_4_4_7(answer=None):
    """Problem 4.4-7: PID (k_i = 500) vs PD CT at omega_n = 10 with the friction of Problem 4.4-6.
    ``answer = {"PD": max|e| for t >= 2 s, "PID": ..., "integral_removes_it": bool}`` (to under a tenth?)."""
    def verdict(m):
        truth = m["PID"] < 0.1 * m["PD"]
        return truth, (f"the integral term {'removes' if truth else 'does not remove'} the friction "
                       "error: friction changes sign with the velocity, so its average is nearly zero")
    return _study("Problem 4.4-7", answer, "integral_removes_it", None,
                  lambda k: _ct_run(10.0, ki=500.0 if k == "PID" else 0.0, plant="friction").max_error(2.0),
                  lambda k: f"{k}: max |e| for t >= 2 s", "omega_n = 10, k_i = 500 for PID, friction in the "
                  "plant only, result.max_error(2.0)", keys=("PD", "PID"), right=verdict,
                  look="the ratio of your two numbers (under a tenth?)")


@register("4.4-8")
def check_4_4_8(law=None, r=0.1):
    """Problem 4.4-8: exact CT in armature volts for arm plus motors (k_p = 100, k_v = 20).
    ``law(q, qd, eps, q_d, qd_d, qdd_d, r) -> v`` is compared with the exact law at random states
    and simulated (:func:`simulate_motor_arm`): max |e| below 1e-4 rad after 1 s."""
    title = "Problem 4.4-8"
    if not_done(title, law, what="law(q, qd, eps, q_d, qd_d, qdd_d, r) returning the voltages v"):
        return None
    c = Checklist(title)
    rng = np.random.default_rng(44)
    worst, hint = 0.0, ""
    for _ in range(5):
        q, qd, q_d, qd_d, qdd_d = rng.uniform(-1, 1, (5, 2))
        volts = lambda kind: _motor_voltage(kind, q, qd, np.zeros(2), q_d, qd_d, qdd_d, r)  # noqa: E731
        want, got = volts("exact"), np.asarray(law(q, qd, np.zeros(2), q_d, qd_d, qdd_d, r), float)
        err = float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-9))
        if err > worst:
            worst = err
            hint = next((text for ok, text in (
                (close(got, volts("arm only"), rtol=1e-6), "you left out the motor terms J_m/r^2 and B/r^2"),
                (close(got, volts("motor only"), rtol=1e-6), "you left out the arm's M(q) and N(q, q')"),
                (close(got * r, want, rtol=1e-6), "your voltage is 1/r times too large: v = (r / K_M) tau"),
                (close(got, want * r * r, rtol=1e-6), "the motor terms are seen at the joint as J_m/r^2 and B/r^2"))
                if ok), hint)
    c.check(worst < 1e-6, "v equals the exact CT voltage at random states",
            f"v differs from the exact CT voltage (relative error {worst:.3g})" + (f": {hint}" if hint else ""))
    res = simulate_motor_arm(law, r=r, t_final=1.2)
    err = float(res.max_error(1.0))
    c.check(err < 1e-4, f"the error dies out: max |e| for t >= 1 s is {err:.2g} rad",
            f"the error does not die out: max |e| for t >= 1 s is {err:.3g} rad" + ("" if res.ok else f" ({res.status})"))
    return c.done()


def _gear_check(title, answer, kind, flag, worse_as_r_decreases, ki=0.0):
    answer = None if answer is None else {(k if k == flag else float(k)): v for k, v in dict(answer).items()}
    return _study(title, answer, flag, "r",
                  lambda r: _motor_error(kind, float(r), ki), lambda r: f"r = {r:g}: max |e|",
                  "check your law (k_p = 100, k_v = 20), simulate_motor_arm(law, r) and result.max_error(1.0)",
                  falls=worse_as_r_decreases, look="how your errors change with r")


@register("4.4-9")
def check_4_4_9(answer=None):
    """Problem 4.4-9: CT designed on the arm alone, run on arm plus motors.
    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "worse_as_r_decreases": bool}``."""
    return _gear_check("Problem 4.4-9", answer, "arm only", "worse_as_r_decreases", True)


@register("4.4-10")
def check_4_4_10(answer=None):
    """Problem 4.4-10: CT designed on the motors alone, run on arm plus motors.
    ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "better_as_r_decreases": bool}``."""
    return _gear_check("Problem 4.4-10", answer, "motor only", "better_as_r_decreases", False)


@register("4.4-11")
def check_4_4_11(answer=None):
    """Problem 4.4-11: classical PID on the motor model (4.4.53), poles at J (s^3 + k_v s^2 + k_p s + k_i),
    J = J_m/r^2, k_i = 500.  ``answer = {r: max|e| for 1 <= t <= 2 s, ..., "better_as_r_decreases": bool}``."""
    return _gear_check("Problem 4.4-11", answer, "classical", "better_as_r_decreases", False, ki=500.0)


@functools.lru_cache(maxsize=None)
def _flexible_mean(k):
    res = simulate_flexible_arm(k)
    return float(res.e[res.t >= 1.0, 0].mean())


@register("4.4-12")
def check_4_4_12(answer=None):
    """Problem 4.4-12: rigid CT (omega_n = 10) through flexible shafts, motor encoders.
    ``answer = {k: mean e_1 over 1 <= t <= 1.5 s, ... (two or more k, N m/rad), "link_sensing_stable": bool}``,
    link sensing judged for joint 2 (J_link = 1 kg m^2) at the stiffest shaft."""
    answer = None if answer is None else {(k if isinstance(k, str) else float(k)): v for k, v in dict(answer).items()}
    ks = sorted(k for k in (answer or {}) if not isinstance(k, str))
    stable = bool(ks) and bool(flexible_joint_poles(ks[-1], 1.0, sensor="link").real.max() < 0)
    return _study("Problem 4.4-12", answer, "link_sensing_stable", "k", _flexible_mean, lambda k: f"k = {k:g}: mean e_1",
                  "use simulate_flexible_arm(k) and the mean of e[:, 0] for t >= 1 s; compare k e_1 with the "
                  "gravity torque G_1", right=lambda m: (stable, "with link sensing the loop is "
                                                               f"{'stable' if stable else 'unstable'}"),
                  look="the real parts of flexible_joint_poles(k, 1.0, sensor='link')")


@functools.lru_cache(maxsize=None)
def _polar_case(case):
    """(Delta, d) of Problem 4.4-13 (4.4.45)-(4.4.47), tau_d = 0, as sympy matrices (opaque sgn)."""
    sp, pm = _sympy(), polar_arm_model()
    M, N, G, V, qdd, heavy = pm["M"], pm["N"], pm["G"], pm["V"], pm["qdd_d"], {pm["m2"]: pm["m2_hat"]}
    M_hat, N_hat = {"a": (M, V + G), "b": (M.subs(heavy), N.subs(heavy)), "c": (sp.eye(2), G - qdd),
                    "d": (sp.eye(2), -qdd)}[case]
    Delta = sp.eye(2) - M.inv() * M_hat
    return Delta, Delta * qdd + M.inv() * (N - N_hat)


def _numbers(expr, values):
    """A sympy matrix as floats, its symbols replaced by name (sgn -> sign); KeyError names an unknown one."""
    sp = _sympy()
    expr = sp.Matrix(expr)
    out = expr.xreplace({s: values[s.name] for s in expr.free_symbols})
    out = out.replace(lambda x: isinstance(x, sp.core.function.AppliedUndef) and x.func.__name__ == "sgn",
                      lambda x: sp.sign(x.args[0]))
    return np.array(out.evalf(), dtype=float)


@register("4.4-13")
def check_4_4_13(case=None, Delta=None, d=None):
    """Problem 4.4-13: ``Delta`` (2 x 2) and ``d`` (2 x 1) of the error system (4.4.44) of the polar arm,
    case "a", "b", "c" or "d", as sympy matrices in the symbols of :func:`polar_arm_model` (tau_d = 0).
    Compared numerically at random values of every symbol: any algebraically equal form passes."""
    sp = _sympy()
    title = f"Problem 4.4-13 ({case})" if case else "Problem 4.4-13"
    if not_done(title, case, Delta, d, what="the case and your Delta and d"):
        return None
    c = Checklist(title)
    if not c.check(case in ("a", "b", "c", "d"), f"case {case!r}", f"case must be 'a', 'b', 'c' or 'd', not {case!r}"):
        return c.done()
    names = ("q1", "q2", "qd1", "qd2", "qdd_d1", "qdd_d2", "m1", "m2", "m2_hat", "g", "fv1", "fv2", "fd1", "fd2")
    rng = np.random.default_rng(413)
    points = [dict(zip(names, rng.uniform(0.3, 2.0, len(names)) * np.where(
        [n in ("q1", "qd1", "qd2", "qdd_d1", "qdd_d2") for n in names], rng.choice([-1.0, 1.0], len(names)), 1.0)))
        for _ in range(3)]
    hints = {"Delta": "Delta = I - M^-1 M_hat (4.4.45)",
             "d": "d = Delta qdd_d + M^-1 (N - N_hat) with tau_d = 0 (4.4.46)-(4.4.47)"}
    for name, got, want, shape in zip(("Delta", "d"), (Delta, d), _polar_case(case), ((2, 2), (2, 1))):
        try:
            got = sp.Matrix(got)
            if not c.check(got.shape == shape, f"{name} has shape {shape}", f"{name} should have shape {shape}, "
                           f"not {got.shape}"):
                continue
            mine, ours = zip(*((_numbers(got, v), _numbers(want, v)) for v in points))
        except KeyError as exc:
            c.check(False, "", f"{name} uses an unknown symbol {exc.args[0]!r}; use the symbols of "
                               f"s44.polar_arm_model(): {', '.join(names)}")
            continue
        except (TypeError, ValueError, sp.SympifyError) as exc:
            c.check(False, "", f"{name} could not be evaluated to numbers ({exc})")
            continue
        wrong = sorted({f"[{i}, {j}]" for m, o in zip(mine, ours) for i in range(shape[0]) for j in range(shape[1])
                        if not close(m[i, j], o[i, j], rtol=1e-9, atol=1e-12)})
        c.check(not wrong, f"{name} is right", f"{name} differs in entries {', '.join(wrong)}: recall {hints[name]}")
    return c.done()
