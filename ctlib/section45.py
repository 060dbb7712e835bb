# ctlib/section45.py - measurements, dashboards and exercise checks for notebook 4.5 (digital robot control)
"""Helpers for the notebook ``4.5-digital-control.ipynb`` (Section 4.5).

The notebook writes the section's laws (Figs. 4.5.4, 4.5.7, 4.5.9, PID
computed torque with anti-windup), derives the sampled error map, the
velocity filter and the anti-windup difference equation in sympy, and draws
its figures.  This module keeps what several cells, the dashboards and the
checks share:

* :func:`run_digital_ct`, the library's own digital computed torque (4.5.3)
  on Example 4.5-1 (:func:`ctlib.course.setups.example`), the independent
  reference of the checks and tests; :func:`default_step`; :func:`continuous_ct`, the
  continuous law the sampling dashboard's arm is compared with;
* measurements: :func:`sample_rows`, :func:`sampled_and_intersample_error`,
  :func:`alternation_fraction`, :func:`settling_time`;
* encoder records and the three velocity estimates (4.5.6)-(4.5.7);
* ``K^c(jw)`` (4.5.8) and ``K(e^{jwT})`` (4.5.12);
* the dashboards, each ``factory(run, ...) -> (update, fig)`` for
  :class:`ctlib.course.dashboards.Dashboard`, where ``run`` is the
  notebook's own simulation of its law, with a ``*_CONTROLS`` dict; those
  whose run moves the arm return ``(update, fig, motion)``, the arm in motion
  (:mod:`ctlib.course.motion`) for ``Dashboard(..., motion=motion)``;
* the checks of Problems 4.5-1 to 4.5-4 (contract: :mod:`ctlib.course.checks`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from . import controllers, digital
from .course.checks import Checklist, close, not_done, register, unanswered
from .course.figures import fit_limits, new_figure, round_up, style
from .course.motion import ArmView, Motion, TimeMarker
from .course.setups import planar_arm, sinusoid_441
from .simulate import SimulationResult, simulate

__all__ = [
    "default_step", "run_digital_ct", "sample_rows", "sampled_and_intersample_error",
    "alternation_fraction", "settling_time",
    "EncoderRecord", "encoder_record", "estimate_velocities",
    "OUTER_PID", "pid_frequency_response", "ROBOT_WINDUP",
    "continuous_ct", "sampling_dashboard", "SAMPLING_CONTROLS", "encoder_dashboard", "encoder_controls",
    "position_only_dashboard", "POSITION_ONLY_CONTROLS", "bode_dashboard", "BODE_CONTROLS",
    "pi_antiwindup_dashboard", "PI_CONTROLS", "robot_windup_dashboard", "ROBOT_WINDUP_CONTROLS",
    "PROBLEM_4_5_1", "PROBLEM_4_5_2", "check_4_5_1", "check_4_5_2", "check_4_5_3", "check_4_5_4",
]


# ----------------------------------------------------- Example 4.5-1 (library law) and measurements
def default_step(Ts, max_step=0.005):
    """The Runge-Kutta step: the largest ``Ts / m`` (m whole) not above ``max_step``.

    The book integrates with T_R = 5 ms; the step must divide the sample
    period for the zero-order hold to switch on the grid.
    """
    if not (Ts > 0 and math.isfinite(Ts)):
        raise ValueError(f"the sample period Ts must be a positive number of seconds, got {Ts!r}")
    return Ts / math.ceil(Ts / max_step - 1e-9)


def run_digital_ct(Ts, omega_n=10.0, velocity_filter=None, inner_every=1, t_final=10.0,
                   dt=None, period=2.0, x0=None, bound=None, jit=True):
    """Digital PD computed torque (4.5.3) on Example 4.5-1's arm and path (library law).

    Gains ``kp = omega_n^2``, ``kv = 2 omega_n`` (the book's 100, 20), the
    torque held for ``Ts``, RK4 steps ``dt`` (default :func:`default_step`),
    start at rest at ``q = 0`` unless ``x0``.  ``velocity_filter`` (a
    :class:`ctlib.controllers.VelocityFilter`) makes it the position-only
    controller of Example 4.5-1b.  This is
    :func:`ctlib.controllers.digital_computed_torque`, independent of the
    notebook's laws; ``jit=False`` runs it in plain Python.

    Returns
    -------
    ctlib.SimulationResult
    """
    arm = planar_arm()
    kp, kv = controllers.critical_gains(omega_n)
    ctl = controllers.digital_computed_torque(arm, kp, kv, velocity_filter=velocity_filter,
                                              inner_every=inner_every)
    dt = default_step(Ts) if dt is None else dt
    return simulate(arm, ctl, sinusoid_441(period=period), t_final, dt=dt, Ts=Ts, x0=x0, bound=bound,
                    jit=jit)


def sample_rows(res):
    """Row indices of ``res.t`` at the controller's sample instants ``kT``."""
    if not res.Ts:
        raise ValueError("this result is not from a digital simulation (no Ts)")
    return np.arange(0, res.t.size, int(round(res.Ts / res.dt)))


def sampled_and_intersample_error(res, after=2.0, joint=None):
    """Largest |e| for ``t >= after`` at the samples (what the controller sees) and everywhere.

    Returns ``(at_samples, everywhere)`` in rad (NaN if the window is empty);
    ``joint`` (0-based) restricts to one joint.
    """
    e = res.e if joint is None else res.e[:, [joint]]
    rows = sample_rows(res)
    rows = rows[res.t[rows] >= after]
    window = res.t >= after
    if not rows.size or not window.any():
        return math.nan, math.nan
    return float(np.abs(e[rows]).max()), float(np.abs(e[window]).max())


def alternation_fraction(samples):
    """Fraction of consecutive changes that flip sign (1.0: the period-2T mode at z = -1)."""
    d = np.diff(np.asarray(samples, dtype=float), axis=0)
    if d.shape[0] < 2:
        return math.nan
    return float((np.sign(d[1:]) * np.sign(d[:-1]) < 0).mean())


def settling_time(res, band=0.01):
    """First time after which max |e| stays below ``band`` rad (inf if never)."""
    big = np.abs(res.e).max(axis=1) > band
    if not big.any():
        return 0.0
    last = int(np.nonzero(big)[0][-1])
    return math.inf if last + 1 >= res.t.size or not res.ok else float(res.t[last + 1])


def _ms(Ts):
    return f"{1000 * Ts:g} ms"


# ----------------------------------------------------- velocity from encoder counts (4.5.6)-(4.5.7)
@dataclass
class EncoderRecord:
    """Encoder samples of ``A sin(2 pi t/P)``: times ``t`` = kT (s), true ``q`` (rad), ``qd`` (rad/s),
    ``q_measured`` (noise added, then rounded to a count), ``step`` = 2 pi/counts and ``noise`` (rad),
    ``T`` (s), ``qdd_max`` (rad/s^2)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_measured: np.ndarray
    step: float
    noise: float
    T: float
    qdd_max: float


def encoder_record(counts_per_rev=1024, T=0.005, noise_counts=0.0, t_final=2.0, amplitude=0.1,
                   period=2.0, seed=0):
    """Joint 1 of Example 4.4-1 (``0.1 sin(pi t)``) read by an encoder every ``T``.

    Gaussian noise of ``noise_counts`` counts is added before the reading
    is rounded to a whole count (small noise dithers the quantisation); the
    generator is seeded, so the same settings redraw the same noise.
    """
    if not (float(counts_per_rev).is_integer() and counts_per_rev >= 1):
        raise ValueError(f"counts per revolution must be a whole number >= 1, got {counts_per_rev!r}")
    if not noise_counts >= 0:
        raise ValueError(f"the noise level must be >= 0 counts, got {noise_counts!r}")
    T = float(T)
    t = np.arange(int(round(t_final / T)) + 1) * T
    w = 2 * math.pi / period
    q, qd = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
    step = 2 * math.pi / counts_per_rev
    noise = float(noise_counts) * step
    noisy = q + noise * np.random.default_rng(seed).standard_normal(t.size)
    return EncoderRecord(t, q, qd, digital.quantise(noisy, int(counts_per_rev), "round"), step, noise, T,
                         amplitude * w * w)


def estimate_velocities(record, nu=0.1, unit_gain=False, tracking_index=None):
    """The difference (4.5.6), the filter (4.5.7) and the alpha-beta tracker on one record.

    The tracker's gains come from the tracking index ``sigma_a T^2 / sigma_q``
    (default: ``sigma_a`` = the peak acceleration, ``sigma_q^2 = step^2/12 + noise^2``).

    Returns
    -------
    estimates : dict "difference" / "filtered" / "alpha-beta" -> ndarray (rad/s)
    info : dict with ``alpha``, ``beta``, ``tracking_index``, ``dc_gain`` and ``rms``
        (name -> RMS error against the true velocity after the first 0.1 s).
    """
    q, T = record.q_measured, record.T
    if tracking_index is None:
        sigma_q = math.sqrt(record.step ** 2 / 12 + record.noise ** 2)
        tracking_index = max(record.qdd_max, 1e-9) * T * T / sigma_q
    a, b = digital.alpha_beta_from_tracking_index(tracking_index)
    est = {"difference": digital.difference_velocity(q, T),
           "filtered": digital.filtered_velocity(q, T, nu, unit_gain=unit_gain),
           "alpha-beta": digital.alpha_beta_track(q, T, a, b, v0=record.qd[0])[1]}
    keep = record.t >= 0.1
    rms = {k: float(np.sqrt(np.mean((v[keep] - record.qd[keep]) ** 2))) for k, v in est.items()}
    return est, {"alpha": a, "beta": b, "tracking_index": tracking_index,
                 "dc_gain": 1.0 if unit_gain else 1.0 / (1.0 - nu), "rms": rms}


# ----------------------------------------------------- digital PID (4.5.8)-(4.5.20), robot windup
#: An outer-loop PID for the book's arm: kp = 100, kv = 20, ki = 500 written as (4.5.8):
#: k = kp, T_D = kv / kp, T_I = kp / ki; N = 10.
OUTER_PID = {"k": 100.0, "T_I": 0.2, "T_D": 0.2, "N": 10.0}


def pid_frequency_response(k, T_I, T_D, N, T, omega):
    """``K^c(j w)`` of (4.5.8) and ``K(e^{j w T})`` of (4.5.12), as complex arrays like ``omega``."""
    s = 1j * np.asarray(omega, dtype=float)
    Kc = k * (1 + (1 / (T_I * s) if math.isfinite(T_I) else 0) + T_D * s / (1 + T_D * s / N))
    T_Id, T_Dd, nu = digital.blt_pid_coefficients(k, T_I, T_D, N, T)
    z = np.exp(s * T)
    Kz = k * (1 + ((T / T_Id) * (z + 1) / (z - 1) if math.isfinite(T_Id) else 0)
              + (T_Dd / T) * (z - 1) / (z - nu))
    return Kc, Kz


#: The robot anti-windup case: Example 4.4-4's kp = 2500, kv = 100 with ki = 20000, the
#: book's limits |tau_i| <= 35 N m, Ts = 5 ms, the arm starting at rest at q = 0.
ROBOT_WINDUP = {"kp": 2500.0, "kv": 100.0, "ki": 20000.0, "tau_max": 35.0, "Ts": 0.005,
                "t_final": 2.0}


def _outer_loop_box(model, q, qd, qdd_d, tau_max):
    """Per-joint bounding box of the feasible outer-loop set: check_4_5_4's own reference."""
    q = np.asarray(q, dtype=float)
    lim = np.broadcast_to(np.asarray(tau_max, dtype=float), q.shape)
    Minv = np.linalg.inv(model.M(q))
    c = -Minv @ model.N(q, qd) - np.asarray(qdd_d, dtype=float)
    return c - np.abs(Minv) @ lim, c + np.abs(Minv) @ lim


# ----------------------------------------------------- dashboards
def _two_rows(top, bottom, height=2.8):
    """A 2 x 1 dashboard figure with the y labels ``top``, ``bottom`` and t (s) below."""
    fig, (ax1, ax2) = new_figure(2, 1, width=9.0, height_per_row=height)
    ax1.set_ylabel(top)
    ax2.set_ylabel(bottom)
    ax2.set_xlabel("time t (s)")
    return fig, ax1, ax2


def _round_limits(ax, peak):
    """y limits +-(1, 2 or 5 times a power of ten) at or above ``peak``: a small change of the
    data keeps the axis (:func:`ctlib.course.figures.round_up`)."""
    top = round_up(peak)
    ax.set_ylim(-top, top)


def _title(ax, text, ok=True):
    ax.set_title(text, fontsize=9, color="black" if ok else "tab:red")


SAMPLING_CONTROLS = {
    "Ts": (0.02, 0.005, 0.15, 0.005),
    "omega_n": (10.0, 2.0, 40.0, 1.0),
    "inner_every": (1, 1, 20, 1),
    "q2_start": (0.0, -0.2, 0.3, 0.01),
    "start_moving": False,
}


#: The arm views' limits (m): the whole arm (its reach, 2 m), and a window around the hand's path.
_ARM_VIEW = {"reach": ((-2.2, 2.2), (-2.2, 2.2)), "hand": ((1.65, 2.25), (-0.3, 0.3))}


def _arm_axes(ax, limits, title=None):
    """An arm view's axes: fixed limits, equal aspect, labelled in metres; no title: the legend above.

    A legend outside the axes is part of the dashboard's background, not drawn again at
    every slider move (a legend over the axes costs several ms each time).
    """
    (x0, x1), (y0, y1) = limits
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal")
    style(ax, "x (m)", "y (m)", legend=None)
    if title:
        ax.set_title(title, fontsize=9)
    else:
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8, frameon=False)


def continuous_ct(omega_n=10.0, t_final=10.0, x0=None, dt=0.005):
    """Continuous PD computed torque (4.4.9) on Example 4.5-1's arm and path: what sampling is compared with.

    The law is evaluated at every Runge-Kutta stage (no hold), gains
    ``kp = omega_n^2``, ``kv = 2 omega_n``, start ``x0`` (default: at rest at q = 0).

    Returns
    -------
    ctlib.SimulationResult
    """
    arm = planar_arm()
    kp, kv = controllers.critical_gains(omega_n)
    return simulate(arm, controllers.computed_torque(arm, kp, kv), sinusoid_441(), t_final, dt=dt, x0=x0)


def sampling_dashboard(run, t_final=10.0):
    """Digital computed torque (4.5.3): sample period, gains, inner-loop rate and the start.

    ``run(Ts, omega_n=..., inner_every=..., t_final=..., x0=...)`` is the
    notebook's run of its own law.  The arm starts at ``q = (0, q2_start)``,
    at rest or (``start_moving``) with the path's velocity.  Lines: errors
    between the samples, dots: at them; below, the torques.  The text gives
    the eigenvalues of the linearised sampled error map and the worst errors.
    On the right the arm moves (whole, and near the hand), under the digital
    law and under continuous computed torque (:func:`continuous_ct`) from the
    same start; the cross is the desired hand position.

    Returns
    -------
    update, fig, motion
        For ``Dashboard(update, fig, motion=motion, **SAMPLING_CONTROLS)``.
    """
    fig = Figure(figsize=(10.0, 5.6), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.7, 1.0])
    ax_e = fig.add_subplot(grid[0, 0])                 # the time plots first: fig.axes[:2]
    ax_t = fig.add_subplot(grid[1, 0], sharex=ax_e)
    axd = {"reach": fig.add_subplot(grid[0, 1]), "hand": fig.add_subplot(grid[1, 1])}
    ax_e.set_ylabel("tracking error (rad)")
    ax_t.set_ylabel("torque (N m)")
    ax_t.set_xlabel("time t (s)")
    e_lines = [ax_e.plot([], [], lw=1, label=f"$e_{j}(t)$")[0] for j in (1, 2)]
    s_lines = [ax_e.plot([], [], ".", ms=4, color=c, label=f"$e_{j}(kT)$")[0]
               for j, c in ((1, "tab:blue"), (2, "tab:orange"))]
    t_lines = [ax_t.plot([], [], lw=1, label=f"$\\tau_{j}$")[0] for j in (1, 2)]
    for ax in (ax_e, ax_t):
        style(ax, legend="outside")         # outside: drawn with the background, not at every move
    ax_t.set_xlim(0, t_final)               # shared, set once: updates fit only the y axes
    arm = planar_arm()
    views = []
    for key, title in (("reach", None), ("hand", "near the hand")):
        ax = axd[key]
        ghost = ArmView(ax, arm, color="0.7", label="continuous computed torque")
        ghost.links.set(lw=7, ms=9)                    # wide, under the digital arm: it shows where they part
        views += [ghost, ArmView(ax, arm, color="tab:red", label="digital, Ts from the slider")]
        _arm_axes(ax, _ARM_VIEW[key], title)
    motion = Motion(views, TimeMarker([ax_e, ax_t]))
    continuous = {}                # the grey arms' run, for the (omega_n, start) it was made for

    def update(Ts=0.02, omega_n=10.0, inner_every=1, q2_start=0.0, start_moving=False):
        x0 = [0.0, float(q2_start), 0.1 * math.pi if start_moving else 0.0, 0.0]
        res = run(Ts, omega_n=omega_n, inner_every=int(inner_every), t_final=t_final, x0=x0)
        rows = sample_rows(res)
        for j in range(2):
            e_lines[j].set_data(res.t, res.e[:, j])
            s_lines[j].set_data(res.t[rows], res.e[rows, j])
            t_lines[j].set_data(res.t, res.tau[:, j])
        fit_limits(ax_e, (), [res.e], cap=1.0)
        fit_limits(ax_t, (), [res.tau], cap=300.0)
        if continuous.get("for") != (omega_n, x0):      # Ts and the inner loop do not change it: run once
            smooth = continuous_ct(omega_n, t_final, x0)
            for ghost in views[0::2]:
                ghost.follow(smooth.t, smooth.q)
            continuous["for"] = (omega_n, x0)
        desired = arm.fk(res.q_desired)
        for sampled in views[1::2]:
            sampled.follow(res.t, res.q, desired=desired)
        kp, kv = controllers.critical_gains(omega_n)
        eigs = [complex(z) for z in digital.sampled_pd_modes(kp, kv, Ts).eigenvalues]
        eig = ", ".join(f"{z.real:+.3f}{z.imag:+.3f}j" if abs(z.imag) > 1e-12 else f"{z.real:+.3f}"
                        for z in eigs)
        radius = max(abs(z) for z in eigs)
        verdict = ("inside the unit circle" if radius < 1 - 1e-9 else
                   "ON the unit circle" if radius <= 1 + 1e-9 else "OUTSIDE the unit circle")
        head = (f"Ts = {_ms(Ts)}, kp = {kp:g}, kv = {kv:g}: linearised eigenvalues {eig} "
                f"({verdict}; stable for T < {_ms(digital.largest_stable_period(kp, kv))})\n"
                f"inner loop every {int(inner_every)} sample(s); q(0) = (0, {q2_start:g}) rad, "
                + ("moving with the path" if start_moving else "at rest"))
        if not res.ok:                         # a fixed warning on the figure; the text has the details
            _title(ax_e, "⚠ unstable: the run diverged (see below)", ok=False)
            return f"{head}\nunstable: {res.status}"
        _title(ax_e, "errors between the samples (lines) and at them (dots)")
        at_k, between = sampled_and_intersample_error(res, after=2.0)
        alt = alternation_fraction(res.tau[rows][res.t[rows] >= 2.0, 1])
        return (f"{head}\nmax |e| for t >= 2 s: {at_k:.3g} rad at the samples, {between:.3g} rad "
                f"between them; tau_2 alternates at {100 * alt:.0f} % of samples")

    return update, fig, motion


def encoder_controls():
    """Slider specs of :func:`encoder_dashboard` (a selection slider for counts per revolution)."""
    import ipywidgets as w

    counts = w.SelectionSlider(options=[2 ** b for b in range(8, 17)], value=1024,
                               description="counts per rev", style={"description_width": "initial"},
                               layout=w.Layout(width="420px"))
    return {"counts_per_rev": counts, "noise_counts": (0.0, 0.0, 3.0, 0.1),
            "nu": (0.1, 0.0, 0.95, 0.05), "unit_gain": False, "T": (0.005, 0.002, 0.02, 0.001)}


def encoder_dashboard(t_final=2.0):
    """Velocity from encoder counts: difference (4.5.6), filter (4.5.7), alpha-beta tracker."""
    fig, ax_v, ax_err = _two_rows("velocity (rad/s)", "estimate - true (rad/s)")
    labels = {"difference": "difference (4.5.6)", "filtered": "filtered (4.5.7)",
              "alpha-beta": "alpha-beta tracker"}
    true_line = ax_v.plot([], [], "k-", lw=2, label="true $\\dot q$")[0]
    est_lines = {k: ax_v.plot([], [], lw=1, label=s)[0] for k, s in labels.items()}
    err_lines = {k: ax_err.plot([], [], lw=1, label=s)[0] for k, s in labels.items()}
    style(ax_v, legend="outside")           # one legend (the same colours below), drawn with the background
    style(ax_err, legend=None)

    def update(counts_per_rev=1024, noise_counts=0.0, nu=0.1, unit_gain=False, T=0.005):
        rec = encoder_record(int(counts_per_rev), T, noise_counts, t_final)
        est, info = estimate_velocities(rec, nu, unit_gain)
        true_line.set_data(rec.t, rec.qd)
        for k in labels:
            est_lines[k].set_data(rec.t, est[k])
            err_lines[k].set_data(rec.t, est[k] - rec.qd)
        _title(ax_v, "joint 1's velocity from encoder counts (settings below)")   # fixed: no text to redraw
        rms = info["rms"]      # keep the truth and the smooth estimates in view; the difference may spike
        cap = 3 * max(rms["filtered"], rms["alpha-beta"], 1e-6)
        for ax, peak in ((ax_v, max(np.abs(v).max() for v in (rec.qd, est["filtered"], est["alpha-beta"]))),
                         (ax_err, min(max(np.abs(est[k] - rec.qd).max() for k in labels), cap))):
            ax.set_xlim(rec.t[0], rec.t[-1])
            _round_limits(ax, 1.05 * peak)
        return (f"{int(counts_per_rev)} counts/rev (step {rec.step * 1e3:.3g} mrad), noise "
                f"{noise_counts:g} counts, T = {_ms(T)}\n"
                f"RMS velocity error: difference {rms['difference']:.3g}, filtered (ν = {nu:g}, DC gain "
                f"{info['dc_gain']:.3f}) {rms['filtered']:.3g}, alpha-beta {rms['alpha-beta']:.3g} rad/s; "
                f"one count per sample = {rec.step / T:.3g} rad/s; tracker α = {info['alpha']:.3f}, "
                f"β = {info['beta']:.4f} (tracking index {info['tracking_index']:.3g})")

    return update, fig


POSITION_ONLY_CONTROLS = {
    "Ts": (0.005, 0.005, 0.05, 0.005),
    "nu": (0.1, 0.0, 0.9, 0.05),
    "counts_per_rev": {"exact positions": 0, "65536": 65536, "16384": 16384, "4096": 4096,
                       "1024": 1024, "256": 256},
    "velocity_error": {"second filter on e_k (book)": "filter", "qd_d_k - v_k (variant)": "variant"},
    "initialise": True,
    "unit_gain": False,
}


def position_only_dashboard(run, run_measured, t_final=5.0):
    """Example 4.5-1b: computed torque from encoder positions only, with its options.

    ``run(Ts, nu=..., unit_gain=..., initialise=..., variant=...,
    counts_per_rev=..., t_final=...)`` is the notebook's position-only run and
    ``run_measured(Ts, t_final=...)`` its run with measured velocities (part a).
    """
    fig, ax_e, ax_t = _two_rows("tracking error (rad)", "torque (N m)")
    e_lines = [ax_e.plot([], [], lw=1, label=f"$e_{j + 1}$")[0] for j in range(2)]
    ref_line = ax_e.plot([], [], "k:", lw=1, label="$e_2$ with measured velocities (part a)")[0]
    t_lines = [ax_t.plot([], [], lw=1, label=f"$\\tau_{j + 1}$")[0] for j in range(2)]
    for ax in (ax_e, ax_t):
        style(ax, legend="outside")         # outside: drawn with the background, not at every move

    def update(Ts=0.005, nu=0.1, counts_per_rev=0, velocity_error="filter", initialise=True,
               unit_gain=False):
        if velocity_error not in ("filter", "variant"):
            raise ValueError(f"velocity_error must be 'filter' or 'variant', got {velocity_error!r}")
        res = run(Ts, nu=nu, unit_gain=bool(unit_gain), initialise=bool(initialise),
                  variant=velocity_error == "variant", counts_per_rev=int(counts_per_rev) or None,
                  t_final=t_final)
        base = run_measured(Ts, t_final=t_final)
        for j in range(2):
            e_lines[j].set_data(res.t, res.e[:, j])
            t_lines[j].set_data(res.t, res.tau[:, j])
        ref_line.set_data(base.t, base.e[:, 1])
        fit_limits(ax_e, [0, t_final], [res.e[res.t >= 0.2], base.e[base.t >= 0.2]], cap=1.0)
        fit_limits(ax_t, [0, t_final], [res.tau], cap=1000.0)
        where = "exact" if not counts_per_rev else f"{int(counts_per_rev)} counts/rev"
        head = f"Ts = {_ms(Ts)}, ν = {nu:g}: "
        if not res.ok:                         # a fixed warning on the figure; the text has the details
            _title(ax_e, "⚠ unstable: the run diverged (see below)", ok=False)
            return f"{head}unstable: {res.status}"
        _title(ax_e, f"{where}, {'two filters' if velocity_error == 'filter' else 'variant qd_d - v'}"
                     f"{'' if initialise else ', NOT initialised'}")          # the choices, not the sliders
        return (f"{head}max |e| for t >= 1 s: {res.max_error(1.0):.3g} rad (measured velocities: "
                f"{base.max_error(1.0):.3g} rad); peak |tau| {res.peak_torque():.4g} N m "
                f"(measured velocities: {base.peak_torque():.4g} N m)")

    return update, fig


BODE_CONTROLS = {"Ts": (0.01, 0.001, 0.1, 0.001), "N": (10.0, 2.0, 20.0, 1.0)}


def bode_dashboard(k=OUTER_PID["k"], T_I=OUTER_PID["T_I"], T_D=OUTER_PID["T_D"]):
    """Bode plots of ``K^c(s)`` (4.5.8) and its bilinear transform ``K(z)`` (4.5.12)."""
    fig, ax_m, ax_p = _two_rows("|K| (dB)", "phase (deg)")
    ax_p.set_xlabel("frequency ω (rad/s)")
    omega = np.geomspace(0.1, 3000.0, 600)
    c_mag = ax_m.semilogx([], [], "k-", lw=2, label="$K^c(j\\omega)$ (4.5.8)")[0]
    d_mag = ax_m.semilogx([], [], "-", color="tab:orange", lw=1.5, label="$K(e^{j\\omega T})$ (4.5.12)")[0]
    c_ph = ax_p.semilogx([], [], "k-", lw=2)[0]
    d_ph = ax_p.semilogx([], [], "-", color="tab:orange", lw=1.5)[0]
    nyq = [ax.axvline(1.0, color="tab:red", ls="--", lw=1, label="Nyquist π/T") for ax in (ax_m, ax_p)]
    pole = [ax.axvline(1.0, color="tab:gray", ls=":", lw=1, label="filter pole N/T_D") for ax in (ax_m, ax_p)]
    style(ax_m, legend="outside")           # outside: drawn with the background, not at every move
    style(ax_p, legend=None)
    for ax in (ax_m, ax_p):
        ax.set_xlim(omega[0], omega[-1])

    def update(Ts=0.01, N=10.0):
        w_nyq = math.pi / Ts
        Kc, _ = pid_frequency_response(k, T_I, T_D, N, Ts, omega)
        wd = omega[omega < w_nyq * 0.999]
        _, Kz = pid_frequency_response(k, T_I, T_D, N, Ts, wd)
        c_mag.set_data(omega, 20 * np.log10(np.abs(Kc)))
        d_mag.set_data(wd, 20 * np.log10(np.abs(Kz)))
        c_ph.set_data(omega, np.degrees(np.angle(Kc)))
        d_ph.set_data(wd, np.degrees(np.angle(Kz)))
        for a, b in zip(nyq, pole):
            a.set_xdata([w_nyq, w_nyq])
            b.set_xdata([N / T_D, N / T_D])
        fit_limits(ax_m, omega, [20 * np.log10(np.abs(Kc)), 20 * np.log10(np.abs(Kz))])
        ax_p.set_ylim(-100, 100)
        T_Id, T_Dd, nu = digital.blt_pid_coefficients(k, T_I, T_D, N, Ts)
        _title(ax_m, f"k = {k:g}, T_I = {T_I:g} s, T_D = {T_D:g} s (N and T below)")
        warn = (f"; ν < 0 because T > 2 T_D/N = {_ms(2 * T_D / N)}: the derivative part "
                "alternates sign at the Nyquist frequency" if nu < 0 else "")
        Kc_n, Kz_n = pid_frequency_response(k, T_I, T_D, N, Ts, np.array([w_nyq]))
        return (f"N = {N:g}, T = {_ms(Ts)}: T_Id = {T_Id:.4g} s, T_Dd = {T_Dd:.4g} s, ν = {nu:.4f}; "
                f"at the Nyquist frequency π/T = {w_nyq:.4g} rad/s: |K^c| = {20 * np.log10(abs(Kc_n[0])):.1f} dB, "
                f"|K| = {20 * np.log10(abs(Kz_n[0])):.1f} dB{warn}")

    return update, fig


PI_CONTROLS = {"alpha": (0.9, 0.0, 1.0, 0.05), "u_limit": (1.5, 1.05, 5.0, 0.05), "saturation": True}


def pi_antiwindup_dashboard(run, t_final=8.0):
    """Example 4.5-2: the DC motor under the anti-windup PI, with alpha and the limit.

    ``run(alpha=..., u_limit=..., t_final=...)`` is the notebook's loop of
    Fig. 4.5.9 (``u_limit=None``: no limit), returning a
    :class:`ctlib.digital.DCMotorPIResponse`.
    """
    fig, ax_w, ax_u = _two_rows("speed ω (rad/s)", "input (V)", height=2.6)
    free = run(alpha=1.0, u_limit=None, t_final=t_final)
    ax_w.plot(free.t, free.omega, color="0.6", lw=1.5, label="no limit")
    ax_u.step(free.t_samples, free.u, where="post", color="0.6", lw=1.2)
    w_line = ax_w.plot([], [], "tab:blue", lw=1.5, label="with the settings")[0]
    u_line = ax_u.step([], [], where="post", color="tab:blue", lw=1.2, label="u (applied)")[0]
    v_line = ax_u.step([], [], where="post", color="tab:green", lw=0.8, ls="--",
                       label="v (controller output)")[0]
    lim_lines = [ax_u.axhline(1.5, color="tab:red", lw=0.8, ls=":") for _ in range(2)]
    ax_w.axhline(1.0, color="k", lw=0.6, ls=":")
    for ax in (ax_w, ax_u):
        style(ax, legend="outside")         # outside: drawn with the background, not at every move
        ax.set_xlim(0, t_final)

    def update(alpha=0.9, u_limit=1.5, saturation=True):
        limit = float(u_limit) if saturation else None
        r = run(alpha=alpha, u_limit=limit, t_final=t_final)
        w_line.set_data(r.t, r.omega)
        u_line.set_data(r.t_samples, r.u)
        v_line.set_data(r.t_samples, r.v)
        for line, y in zip(lim_lines, (limit, -limit) if limit else (np.nan, np.nan)):
            line.set_ydata([y, y])
        fit_limits(ax_w, [0, t_final], [r.omega, free.omega])
        fit_limits(ax_u, [0, t_final], [r.u, r.v, free.u[:3]], cap=10.0)
        _title(ax_w, "the anti-windup PI (Fig. 4.5.9)" + ("" if limit else ", no limit"))
        note = ""
        if limit is not None and limit <= 1.0:
            note = (f"; the limit {limit:g} V is below the 1 V the motor needs to hold ω = 1: "
                    "the command cannot be reached")
        ts = r.settling_time()
        return (f"α = {alpha:g}, " + (f"|u| <= {limit:g} V" if limit else "no limit") +
                f": overshoot {r.overshoot():.2f} %, 2 % settling time "
                f"{'never (within the run)' if math.isinf(ts) else f'{ts:.2f} s'}; "
                f"no limit: {free.overshoot():.2f} %, {free.settling_time():.2f} s{note}")

    return update, fig


ROBOT_WINDUP_CONTROLS = {"ki": (20000.0, 0.0, 60000.0, 2000.0), "tau_max": (35.0, 20.0, 100.0, 1.0)}


def robot_windup_dashboard(run, t_final=2.0):
    """PID computed torque under torque limits, one line per anti-windup scheme.

    ``run(scheme, ki=..., tau_max=..., t_final=...)`` is the notebook's run of
    its law for "PD only" (no integrator: ``ki`` is ignored, so it is run once per
    ``tau_max``), "none", "conditional", "box + conditional" and "back-calculation".
    On the right the arm moves under "none" and under "conditional" (without and
    with anti-windup), overlaid in their lines' colours; the cross is the desired
    hand position.

    Returns
    -------
    update, fig, motion
        For ``Dashboard(update, fig, motion=motion, **ROBOT_WINDUP_CONTROLS)``.
    """
    fig = Figure(figsize=(10.0, 6.9), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=[1.7, 1.0])
    axes = [fig.add_subplot(grid[0, 0])]               # the time plots first: fig.axes[:3]
    axes += [fig.add_subplot(grid[k, 0], sharex=axes[0]) for k in (1, 2)]
    ax_arm = fig.add_subplot(grid[:, 1])
    colors = {"PD only": "0.5", "none": "tab:red", "conditional": "tab:blue",
              "box + conditional": "tab:green", "back-calculation": "tab:purple"}
    lines = {s: [ax.plot([], [], lw=1.2, label=s, color=c, ls=":" if s == "PD only" else "-")[0]
                 for ax in axes] for s, c in colors.items()}
    for ax, label in zip(axes, ("$e_1$ (rad)", "$e_2$ (rad)", "$\\tau_1$ (N m)")):
        style(ax, ylabel=label, legend="outside" if ax is axes[0] else None)    # outside: drawn once
    axes[2].set_xlabel("time t (s)")
    axes[2].set_xlim(0, t_final)                       # shared, set once: updates set only the y axes
    shown = {"none": "no anti-windup", "conditional": "conditional integration"}
    arm = planar_arm()
    views = {s: ArmView(ax_arm, arm, color=colors[s], label=label) for s, label in shown.items()}
    _arm_axes(ax_arm, _ARM_VIEW["reach"])
    motion = Motion(list(views.values()), TimeMarker(axes))
    pd_only = {}                                       # the "PD only" run, for the tau_max it was made for

    def update(ki=20000.0, tau_max=35.0):
        p = ROBOT_WINDUP
        if ki >= p["kp"] * p["kv"]:
            raise ValueError(f"unstable even without limits: k_i = {ki:g} >= k_p k_v = "
                             f"{p['kp'] * p['kv']:g}")
        if pd_only.get("for") != tau_max:              # no integrator: ki does not change it, run once
            pd_only.update({"for": tau_max, "run": run("PD only", ki=ki, tau_max=tau_max, t_final=t_final)})
        runs = {s: pd_only["run"] if s == "PD only" else run(s, ki=ki, tau_max=tau_max, t_final=t_final)
                for s in colors}
        parts = []
        for s, res in runs.items():
            for j, line in enumerate(lines[s]):
                line.set_data(res.t, res.e[:, j] if j < 2 else res.tau[:, 0])
            ts = settling_time(res)
            parts.append(f"{s}: " + (f"settles (|e| < 0.01 rad) at {ts:.2f} s" if math.isfinite(ts)
                                     else f"does not settle (max |e| after 1 s = {res.max_error(1.0):.3g} rad)"))
        for s, view in views.items():
            view.follow(runs[s].t, runs[s].q, desired=arm.fk(runs[s].q_desired) if s == "none" else None)
        for j in range(2):                             # +-(1, 2, 5 x 10^k): a small step keeps the axis
            _round_limits(axes[j], min(1.0, max(np.abs(r.e[:, j]).max() for r in runs.values())))
        axes[2].set_ylim(-1.1 * tau_max, 1.1 * tau_max)    # the torques stay within the limit
        _title(axes[0], f"PID computed torque, kp = {p['kp']:g}, kv = {p['kv']:g}, Ts = {_ms(p['Ts'])}")
        return f"ki = {ki:g}, |tau| <= {tau_max:g} N m: " + "; ".join(parts)

    return update, fig, motion


# ----------------------------------------------------- exercises (contract: ctlib.course.checks; a
# problem in parts lists the parts still at their placeholder and returns None until all are answered)
def _missing(c, answer, what):
    """One part still a placeholder: a "not done yet" item, and the check will return None."""
    if not unanswered(answer):
        return False
    c.check(False, "", f"not done yet: replace the placeholder None by {what}")
    c.missing = True
    return True


def _finish(c, show):
    """Print the checklist; True or False once every part is answered, None before."""
    ok = c.done(show)
    return None if getattr(c, "missing", False) else ok


PROBLEM_4_5_1 = {"Ts": 0.02, "dt": 0.005, "nu": 0.1, "t_final": 5.0, "period": 1.0}


def _problem_451_runs():
    """The three runs of Problem 4.5-1 with the library's law (plain Python: no compilation, ~0.3 s)."""
    p = PROBLEM_4_5_1
    kw = dict(t_final=p["t_final"], dt=p["dt"], period=p["period"], jit=False)   # no compilation
    return {
        "a": run_digital_ct(p["Ts"], velocity_filter=controllers.VelocityFilter(p["nu"]), **kw),
        "b": run_digital_ct(p["Ts"], velocity_filter=controllers.VelocityFilter(p["nu"], initialise=False), **kw),
        "c": run_digital_ct(p["Ts"], velocity_filter=controllers.VelocityFilter(p["nu"], error_filter=False), **kw),
    }


@register("4.5-1")
def check_4_5_1(result=None, xy=None, peak_torque_no_init=None, variant_max_error=None, show=True):
    """Problem 4.5-1: Example 4.5-1b with a 1 s period; the Cartesian path; parts (b) and (c).

    (a) ``result``: the position-only controller (nu = 0.1, initialised, two
    filters) at Ts = 20 ms, dt = 5 ms, 5 s; ``xy`` (K, 2): the end effector
    (x_2, y_2) at every time of it.  (b) ``peak_torque_no_init`` (N m) without
    initialising the filters.  (c) ``variant_max_error``: max |e| (rad) for
    t >= 2 s with ``e'_k = qd_d_k - v_k``.  Compared with
    :func:`run_digital_ct` (the library's law, not the notebook's).
    """
    title = "Problem 4.5-1"
    answers = (result, xy, peak_torque_no_init, variant_max_error)
    if all(map(unanswered, answers)) and not_done(
            title, *answers, what="result_a, xy_a, peak_torque_b and variant_error_c", show=show):
        return None
    c = Checklist(title)
    p = PROBLEM_4_5_1
    runs = _problem_451_runs()
    if not _missing(c, result, "the SimulationResult of part (a)"):
        if not isinstance(result, SimulationResult):
            c.check(False, "", f"(a) give the SimulationResult that ctlib.simulate returns, got {type(result).__name__}")
        else:
            c.check(result.ok, "(a) the run finished", f"(a) the run stopped: {result.status}")
            c.check(result.Ts is not None and abs(result.Ts - p["Ts"]) < 1e-12,
                    "(a) digital control with Ts = 20 ms",
                    f"(a) use Ts = 20 ms (got Ts = {result.Ts})")
            t = result.t
            expected = 0.1 * np.sin(2 * np.pi * t / p["period"])
            period_ok = result.q_desired.shape[1] == 2 and np.allclose(result.q_desired[:, 0], expected, atol=1e-9)
            c.check(period_ok, "(a) the desired path has period 1 s",
                    "(a) joint 1's desired path should be 0.1 sin(2 pi t / 1 s): "
                    "use ctlib.course.setups.sinusoid_441(period=1.0)")
            want = runs["a"].max_error(1.0)
            got = result.max_error(1.0) if t[-1] >= 1.0 else math.nan
            c.check(close(got, want, 0.02),
                    f"(a) max |e| after 1 s = {got:.3g} rad, as expected",
                    "(a) the error after 1 s is not that of the position-only controller: check "
                    "nu = 0.1, both filters initialised, dt = 5 ms, and the start at rest at q = 0")
    if not _missing(c, xy, "the (K, 2) array of end-effector positions"):
        xy = np.asarray(xy, dtype=float)
        if isinstance(result, SimulationResult) and xy.shape == (result.t.size, 2):
            truth = planar_arm().fk(result.q)
            c.check(np.allclose(xy, truth, atol=1e-9),
                    "(a) xy is the end-effector position a1 cos q1 + a2 cos(q1+q2), a1 sin q1 + a2 sin(q1+q2)",
                    "(a) xy does not match the forward kinematics of result.q (x2 = a1 cos q1 + a2 cos(q1 + q2), ...)")
        else:
            c.check(False, "", f"(a) xy should have shape (len(result.t), 2), got {xy.shape}")
    if not _missing(c, peak_torque_no_init, "the peak torque of part (b)"):
        want = runs["b"].peak_torque()
        c.check(close(peak_torque_no_init, want, 0.01),
                f"(b) peak |tau| without initialisation = {want:.4g} N m",
                "(b) not the peak torque of the uninitialised run: switch off the zeroing at k = 0 "
                "and look at result.peak_torque() (the first sample matters)")
    if not _missing(c, variant_max_error, "the error of part (c)"):
        want = runs["c"].max_error(2.0)
        c.check(close(variant_max_error, want, 0.02),
                f"(c) max |e| after 2 s with the variant = {want:.3g} rad "
                f"({want / runs['a'].max_error(2.0):.0f} times part (a))",
                "(c) not the variant's error: build e'_k from the desired velocity minus the "
                "filtered measured one, and take result.max_error(2.0)")
    return _finish(c, show)


#: Problem 4.5-2: the gains, a 1 ms grid of sample periods (fine enough to separate 17 and
#: 18 ms), the run length and the error tolerance.
PROBLEM_4_5_2 = {"omega_n": (10.0, 25.0, 50.0), "periods": tuple(round(0.001 * k, 3) for k in range(1, 21)),
                 "t_final": 10.0, "tolerance": 0.1}


def _pd_gravity_works(law, omega_n, T):
    """Run ``law`` (p = [kp, kv]) sampled every T; True when the worst |e| of the second half is < 0.1 rad."""
    p = PROBLEM_4_5_2
    kp, kv = controllers.critical_gains(omega_n)
    ctl = controllers.Controller(law, [kp, kv], digital=True)
    res = simulate(planar_arm(), ctl, sinusoid_441(), p["t_final"], dt=default_step(T, 0.001), Ts=T)
    return res.ok and res.max_error(p["t_final"] / 2) < p["tolerance"]


def _pd_gravity_prediction(omega_n):
    """min over the path of min(2/(kv lam), 2kv/kp), lam = largest eigenvalue of M^-1 (q2 in [-0.1, 0.1])."""
    arm = planar_arm()
    kp, kv = controllers.critical_gains(omega_n)
    lam = max(float(np.max(1 / np.linalg.eigvalsh(arm.M([0.0, q2])))) for q2 in np.linspace(-0.1, 0.1, 21))
    return digital.largest_stable_period(kp * lam, kv * lam)


@register("4.5-2")
def check_4_5_2(law=None, largest_period=None, predicted=None, show=True):
    """Problem 4.5-2: digital PD-plus-gravity (4.4.49); the largest workable sample period per gain.

    ``law(t, q, qd, q_d, qd_d, qdd_d, p)``, p = [kp, kv], is compared with
    ``kv e' + kp e + G(q)`` at random states; ``largest_period`` (omega_n ->
    Ts from PROBLEM_4_5_2["periods"]) is checked by running ``law`` at that Ts
    and one grid step longer; ``predicted`` (omega_n -> s): the linearised limit.
    """
    title = "Problem 4.5-2"
    answers = (law, largest_period, predicted)
    if all(map(unanswered, answers)) and not_done(
            title, *answers, what="your law, largest_period and predicted", show=show):
        return None
    c = Checklist(title)
    p = PROBLEM_4_5_2
    arm = planar_arm()
    law_ok = False
    if not _missing(c, law, "your law function"):
        rng = np.random.default_rng(452)
        worst, raised = 0.0, None
        for _ in range(4):
            q, qd, q_d, qd_d = (rng.uniform(-1, 1, 2) for _ in range(4))
            kp, kv = rng.uniform(10, 100, 2)
            try:
                tau = np.asarray(law(0.0, q, qd, q_d, qd_d, np.zeros(2), np.array([kp, kv])), dtype=float)
            except Exception as exc:          # report, do not raise
                raised = exc
                break
            want = kv * (qd_d - qd) + kp * (q_d - q) + arm.G(q)
            worst = max(worst, float(np.abs(tau - want).max()) if tau.shape == (2,) else math.inf)
        if raised is not None:
            c.check(False, "", f"your law raised {type(raised).__name__}: {raised}")
        else:
            law_ok = c.check(worst < 1e-9, "the law is kv e' + kp e + G(q) with p = [kp, kv]",
                    "the law's torque is not kv (qd_d - qd) + kp (q_d - q) + G(q) with kp = p[0], kv = p[1]"
                    " (G = arm.jit.G, bound outside the law)")
    if not _missing(c, largest_period, "a dict {omega_n: largest Ts}"):
        if not isinstance(largest_period, dict):
            c.check(False, "", f"largest_period should be a dict {{10: ..., 25: ..., 50: ...}}, "
                    f"got {type(largest_period).__name__}")
        elif not law_ok:
            c.check(False, "", "largest_period is checked by running your law: get the law right first")
        else:
            grid = list(p["periods"])
            for w in p["omega_n"]:
                got = largest_period.get(w, largest_period.get(int(w)))
                match = [T for T in grid if got is not None and close(got, T, 1e-6)]
                if not match:
                    c.check(False, "", f"ωn = {w:g}: give a period from PROBLEM_4_5_2['periods'] (seconds), got {got!r}")
                    continue
                T = match[0]
                works = _pd_gravity_works(law, w, T)
                nxt = grid.index(T) + 1
                next_fails = nxt == len(grid) or not _pd_gravity_works(law, w, grid[nxt])
                c.check(works and next_fails, f"ωn = {w:g}: {_ms(T)} works and the next period on the grid does not",
                        f"ωn = {w:g}: " + ("at your period the worst error is not below 0.1 rad (or the run "
                                           "diverged): try shorter periods" if not works else
                                           "the next longer period on the grid works too: keep going"))
    if not _missing(c, predicted, "a dict {omega_n: predicted stability limit}"):
        if not isinstance(predicted, dict):
            c.check(False, "", f"predicted should be a dict, got {type(predicted).__name__}")
        else:
            for w in p["omega_n"]:
                want = _pd_gravity_prediction(w)
                got = predicted.get(w, predicted.get(int(w)))
                c.check(close(got, want, 0.1), f"ωn = {w:g}: the linearised limit, within 10 %",
                        f"ωn = {w:g}: not the linearised limit. Hint: without M^-1 in the law the loop gains "
                        "are M^-1 kp and M^-1 kv; use the largest eigenvalue of M^-1 on the path with "
                        "ctlib.digital.largest_stable_period")
    return _finish(c, show)


def _random_states(rng, k=4):
    for _ in range(k):
        q = rng.uniform(-1.5, 1.5, 2)
        yield (q, rng.uniform(-2, 2, 2), q + rng.uniform(-0.2, 0.2, 2), rng.uniform(-2, 2, 2),
               rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2), rng.uniform(-3, 3, 2))


@register("4.5-3")
def check_4_5_3(error_terms=None, show=True):
    """Problem 4.5-3: the error system of digital computed torque (4.5.3).

    ``error_terms(arm, q, qd, q_k, qd_k, qdd_d, qdd_d_k, tau_d) -> (Delta, d)``
    such that under the held ``tau = M(q_k)(qdd_d_k + s_k) + N(q_k, qd_k)``,
    for any ``s_k``, ``e'' = -(I - Delta) s_k + d`` (Table 4.4.1, u = -s_k).
    """
    if not_done("Problem 4.5-3", error_terms, what="your function error_terms(...)", show=show):
        return None
    c = Checklist("Problem 4.5-3")
    if not callable(error_terms):
        c.check(False, "", f"give a function, got {type(error_terms).__name__}")
        return _finish(c, show)
    arm = planar_arm()
    rng = np.random.default_rng(453)
    worst, worst_delta, raised = 0.0, 0.0, None
    for q, qd, q_k, qd_k, qdd_d, qdd_d_k, tau_d in _random_states(rng):
        try:
            Delta, d = (np.asarray(x, dtype=float) for x in error_terms(arm, q, qd, q_k, qd_k, qdd_d,
                                                                          qdd_d_k, tau_d))
        except Exception as exc:              # report, do not raise
            raised = exc
            break
        if Delta.shape != (2, 2) or d.shape != (2,):
            c.check(False, "", f"return (Delta, d) with shapes (2, 2) and (2,), got {Delta.shape} and {d.shape}")
            return _finish(c, show)
        true_delta = np.linalg.solve(arm.M(q), arm.M(q) - arm.M(q_k))
        worst_delta = max(worst_delta, float(np.abs(Delta - true_delta).max()))
        for s in rng.uniform(-50, 50, (3, 2)):
            tau = arm.M(q_k) @ (qdd_d_k + s) + arm.N(q_k, qd_k)
            e_dd = qdd_d - arm.forward_dynamics(q, qd, tau, tau_d)
            worst = max(worst, float(np.abs(e_dd - (-(np.eye(2) - Delta) @ s + d)).max()))
    if raised is not None:
        c.check(False, "", f"your function raised {type(raised).__name__}: {raised}")
        return _finish(c, show)
    c.check(worst < 1e-8, "e'' = -(I - Delta) s_k + d holds at random states, torques and disturbances",
            f"e'' differs from -(I - Delta) s_k + d by up to {worst:.3g} rad/s^2 (compare with "
            "qdd_d - arm.forward_dynamics(q, qd, tau, tau_d))")
    c.check(worst_delta < 1e-8, "Delta = M(q)^-1 (M(q) - M(q_k))",
            f"Delta is off by up to {worst_delta:.3g}: the held M(q_k) meets the true M(q)")
    q = np.array([0.3, -0.4])
    qd = np.array([0.5, 1.0])
    z2 = np.zeros(2)
    try:
        Delta0, d0 = (np.asarray(x, float) for x in error_terms(arm, q, qd, q, qd, z2, z2, z2))
        ok0 = np.allclose(Delta0, 0, atol=1e-9) and np.allclose(d0, 0, atol=1e-9)
    except Exception as exc:                  # report, do not raise
        ok0 = False
        c.check(False, "", f"at q_k = q your function raised {type(exc).__name__}: {exc}")
    c.check(ok0, "with q_k = q, qd_k = qd and no disturbance, Delta = 0 and d = 0 (continuous computed torque)",
            "when the samples equal the state (T -> 0) Delta and d should vanish")
    return _finish(c, show)


#: Problem 4.5-4 (b), (c): the first sample of the robot windup run (at rest at q = 0, t = 0).
def _first_sample_facts(model):
    p = ROBOT_WINDUP
    q = qd = np.zeros(2)
    q_d, qd_d, qdd_d = (np.ravel(a) for a in sinusoid_441()(0.0))
    v = p["kp"] * (q_d - q) + p["kv"] * (qd_d - qd)
    low, high = _outer_loop_box(model, q, qd, qdd_d, p["tau_max"])
    tau = model.M(q) @ (qdd_d + v) + model.N(q, qd)
    return bool(np.all((v >= low) & (v <= high))), bool(np.all(np.abs(tau) <= p["tau_max"]))


@register("4.5-4")
def check_4_5_4(outer_loop_limits=None, inside_box=None, torque_within_limits=None, show=True):
    """Problem 4.5-4: the limits on the outer loop that the torque limits imply.

    (a) ``outer_loop_limits(model, q, qd, qdd_d, tau_max) -> (low, high)``: the
    per-joint bounding box of every v with ``|M(q)(qdd_d + v) + N| <= tau_max``.
    At the first sample of :data:`ROBOT_WINDUP`, is the v the PD part wants
    (b) ``inside_box``, (c) is its torque ``torque_within_limits`` (35 N m)?
    """
    title = "Problem 4.5-4"
    answers = (outer_loop_limits, inside_box, torque_within_limits)
    if all(map(unanswered, answers)) and not_done(
            title, *answers, what="outer_loop_limits, inside_box_4 and torque_ok_4", show=show):
        return None
    c = Checklist(title)
    arm = planar_arm()
    if not _missing(c, outer_loop_limits, "your function outer_loop_limits(...)"):
        if not callable(outer_loop_limits):
            c.check(False, "", f"give a function, got {type(outer_loop_limits).__name__}")
        else:
            rng = np.random.default_rng(454)
            worst, raised = 0.0, None
            for _ in range(5):
                q, qd, qdd = rng.uniform(-1.5, 1.5, 2), rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
                lim = rng.uniform(10, 60, 2)
                try:
                    low, high = (np.asarray(x, float) for x in outer_loop_limits(arm, q, qd, qdd, lim))
                except Exception as exc:      # report, do not raise
                    raised = exc
                    break
                want_low, want_high = _outer_loop_box(arm, q, qd, qdd, lim)
                worst = max(worst, float(np.abs(low - want_low).max()), float(np.abs(high - want_high).max()))
            if raised is not None:
                c.check(False, "", f"your function raised {type(raised).__name__}: {raised}")
            else:
                c.check(worst < 1e-8, "the limits are the bounding box of M^-1 (tau - N) - qdd_d over the torque box",
                        "the limits are not the tightest per-joint box: v = M^-1 (tau - N) - qdd_d, and v_i is "
                        "extreme when each tau_j sits at its limit with the sign of (M^-1)_ij")
    in_box, feasible = _first_sample_facts(arm)
    if not _missing(c, inside_box, "True or False for part (b)"):
        c.check(bool(inside_box) == in_box, "(b) right",
                "(b) no: compare each v_i with your low_i and high_i at the first sample")
    if not _missing(c, torque_within_limits, "True or False for part (c)"):
        c.check(bool(torque_within_limits) == feasible, "(c) right",
                "(c) no: compute tau = M(q)(qdd_d + v) + N(q, qd) and compare each |tau_i| with 35 N m")
    return _finish(c, show)
