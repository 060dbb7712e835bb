# ctlib/section45.py - set-ups, figures, dashboards and exercise checks for notebook 4.5 (digital robot control)
"""Helpers for the notebook ``4.5-digital-control.ipynb`` (Section 4.5).

The notebook writes the section's laws itself (digital computed torque of
Figs. 4.5.4 and 4.5.7, the PI loop of Fig. 4.5.9, PID computed torque with
anti-windup) and derives the sampled error map in sympy.  This module holds
what is not lesson content:

* the book's set-up of Example 4.5-1 (:func:`book_arm`,
  :func:`book_reference`, :func:`default_step`) and a reference run with the
  library's own digital computed torque (:func:`run_digital_ct`), used by
  the checks and tests;
* measurements and figures: errors at and between the samples
  (:func:`sampled_and_intersample_error`), the alternating torque
  (:func:`alternation_fraction`), the sample-period figure (cf. Figures
  4.5.5-4.5.6), the stability map (:func:`stability_map`, which runs the
  notebook's law);
* encoder records and the three velocity estimators side by side
  (:func:`encoder_record`, :func:`estimate_velocities`);
* Example 4.5-1b: the first-sample torque without initialisation and the
  error of the variant ``e'_k = qd_d_k - v_k`` (closed forms);
* the digital PID checks against python-control;
* anti-windup: figures for the DC motor and the robot,
  :func:`realised_outer_loop`;
* the dashboards, each ``factory(run, ...) -> (update, fig)`` for
  :class:`ctlib.course.dashboards.Dashboard`, where ``run`` is the notebook's own
  simulation of its law, plus a ``*_CONTROLS`` dict of slider specs;
* the check functions of Problems 4.5-1 to 4.5-4 (``check_4_5_1`` ...);
  a wrong answer gets a hint, never the expected value.

sympy and python-control are imported inside the functions that use them.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from . import arms, controllers, digital, paths
from .course.figures import new_figure
from .simulate import SimulationResult, simulate
from .course.checks import Checklist, register

__all__ = [
    # set-up and Example 4.5-1a
    "BOOK_KP", "BOOK_KV", "book_arm", "book_reference", "default_step", "run_digital_ct",
    "sample_rows", "sampled_and_intersample_error", "alternation_fraction",
    "plot_sample_period_study", "plot_intersample",
    # stability map
    "StabilityMap", "stability_map", "plot_stability_map", "boundary_agreement",
    # encoders and velocity estimates
    "EncoderRecord", "encoder_record", "estimate_velocities",
    "plot_ramp_estimates", "plot_position_only",
    # Example 4.5-1b
    "uninitialised_first_torque", "qdot_variant_error",
    # digital PID
    "OUTER_PID", "tustin_comparison", "pid_difference_vs_transfer", "pid_frequency_response",
    # anti-windup
    "plot_example_452", "realised_outer_loop",
    "ROBOT_WINDUP", "settling_time", "plot_outer_loop_set", "plot_robot_windup",
    # dashboards
    "sampling_dashboard", "SAMPLING_CONTROLS", "encoder_dashboard", "encoder_controls",
    "position_only_dashboard", "POSITION_ONLY_CONTROLS", "bode_dashboard", "BODE_CONTROLS",
    "pi_antiwindup_dashboard", "PI_CONTROLS", "robot_windup_dashboard", "ROBOT_WINDUP_CONTROLS",
    # exercises
    "PROBLEM_4_5_1", "PROBLEM_4_5_2",
    "check_4_5_1", "check_4_5_2", "check_4_5_3", "check_4_5_4",
]

#: Outer-loop gains of Example 4.5-1 (omega_n = 10 rad/s, critical damping, (4.4.22)).
BOOK_KP, BOOK_KV = 100.0, 20.0


# ---------------------------------------------------------------------------
# The set-up of Example 4.5-1
# ---------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def book_arm():
    """The two-link planar arm of Examples 4.4-1 and 4.5-1 (1 kg, 1 m, g = 9.8, no friction)."""
    return arms.two_link_planar()


def book_reference(period=2.0, amplitude=0.1):
    """Desired path of Example 4.4-1, eq. (5): ``A sin(2 pi t/P)``, ``A cos(2 pi t/P)``.

    The book uses ``A = 0.1`` rad and ``P = 2`` s; Problem 4.5-1 asks for ``P = 1`` s.
    """
    return paths.sinusoid([amplitude, amplitude], period, [0.0, math.pi / 2])


def default_step(Ts, max_step=0.005):
    """The Runge-Kutta step: the largest ``Ts / m`` (m whole) not above ``max_step``.

    The book integrates with T_R = 5 ms in Example 4.5-1; the step must divide
    the sample period for the zero-order hold to switch on the grid.
    """
    if not (Ts > 0 and math.isfinite(Ts)):
        raise ValueError(f"the sample period Ts must be a positive number of seconds, got {Ts!r}")
    return Ts / math.ceil(Ts / max_step - 1e-9)


def run_digital_ct(Ts, omega_n=10.0, velocity_filter=None, inner_every=1, t_final=10.0,
                   dt=None, period=2.0, x0=None, arm=None, bound=None, jit=True):
    """Digital PD computed torque (4.5.3) on the book's arm and path.

    Critically damped gains ``kp = omega_n^2``, ``kv = 2 omega_n`` (the
    book's 100 and 20 for ``omega_n = 10``), the zero-order-hold torque
    updated every ``Ts`` and the arm integrated with RK4 steps ``dt``
    (default :func:`default_step`).  ``velocity_filter`` (a
    :class:`ctlib.controllers.VelocityFilter`) makes it the position-only
    controller of Example 4.5-1b.  The arm starts at rest at ``q = 0``
    unless ``x0`` is given, so ``e_2(0) = 0.1`` rad.  This is the library's
    own law (:func:`ctlib.controllers.digital_computed_torque`), the
    reference the checks and tests compare the notebook's laws with;
    ``jit=False`` runs it in plain Python (no compilation, slower per step).

    Returns
    -------
    ctlib.SimulationResult
    """
    arm = arm or book_arm()
    kp, kv = controllers.critical_gains(omega_n)
    ctl = controllers.digital_computed_torque(arm, kp, kv, velocity_filter=velocity_filter,
                                              inner_every=inner_every)
    dt = default_step(Ts) if dt is None else dt
    return simulate(arm, ctl, book_reference(period), t_final, dt=dt, Ts=Ts, x0=x0, bound=bound, jit=jit)


def sample_rows(res):
    """Row indices of ``res.t`` at the controller's sample instants ``kT``."""
    if not res.Ts:
        raise ValueError("this result is not from a digital simulation (no Ts)")
    m = int(round(res.Ts / res.dt))
    return np.arange(0, res.t.size, m)


def sampled_and_intersample_error(res, after=2.0, joint=None):
    """Largest |e| for ``t >= after`` seen at the samples and over the whole grid.

    The controller sees only the first number; the arm does the second.

    Parameters
    ----------
    res : ctlib.SimulationResult
        A digital run (``Ts`` given).
    after : float
        Start of the window in s (skip the initial transient).
    joint : int or None
        One joint (0-based) or all.

    Returns
    -------
    at_samples, everywhere : float
    """
    e = res.e if joint is None else res.e[:, [joint]]
    rows = sample_rows(res)
    rows = rows[res.t[rows] >= after]
    window = res.t >= after
    if not rows.size or not window.any():
        return math.nan, math.nan
    return float(np.abs(e[rows]).max()), float(np.abs(e[window]).max())


def alternation_fraction(samples):
    """Fraction of consecutive sample-to-sample changes that flip sign.

    1.0 means the signal goes up, down, up, ... at every sample: the
    period-2T oscillation of an eigenvalue at ``z = -1``.
    """
    d = np.diff(np.asarray(samples, dtype=float), axis=0)
    if d.shape[0] < 2:
        return math.nan
    flips = np.sign(d[1:]) * np.sign(d[:-1]) < 0
    return float(flips.mean())


def _ms(Ts):
    return f"{1000 * Ts:g} ms"


def plot_sample_period_study(results, axes=None, torque_joint=1):
    """Errors (cf. Figure 4.5.5) and one joint's torque (cf. Figure 4.5.6) for each Ts.

    ``axes``: array of shape (len(results), 2) -- left column errors, right
    column torque; made with :func:`ctlib.course.figures.new_figure` if None.
    """
    if axes is None:
        fig, axes = new_figure(len(results), 2, width=11.0, height_per_row=2.0)
        axes = axes.reshape(len(results), 2)
    axes = np.asarray(axes).reshape(len(results), 2)
    for (Ts, res), (ax_e, ax_t) in zip(results.items(), axes):
        ax_e.plot(res.t, res.e[:, 0], lw=1, label="$e_1$")
        ax_e.plot(res.t, res.e[:, 1], lw=1, label="$e_2$")
        ax_e.set_ylabel("e (rad)")
        ax_e.set_title(f"T = {_ms(Ts)}: tracking errors", fontsize=9)
        ax_t.plot(res.t, res.tau[:, torque_joint], lw=1, color="tab:red",
                  label=f"$\\tau_{torque_joint + 1}$")
        ax_t.set_ylabel(f"$\\tau_{torque_joint + 1}$ (N m)")
        ax_t.set_title(f"T = {_ms(Ts)}: link {torque_joint + 1} torque", fontsize=9)
        for ax in (ax_e, ax_t):
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    return axes


def plot_intersample(res, ax, joint=1, window=(6.0, 8.0)):
    """The error of one joint between the samples (line) and at them (dots)."""
    sel = (res.t >= window[0]) & (res.t <= window[1])
    rows = sample_rows(res)
    rows = rows[(res.t[rows] >= window[0]) & (res.t[rows] <= window[1])]
    ax.plot(res.t[sel], res.e[sel, joint], lw=1.2, label=f"$e_{joint + 1}(t)$, between samples")
    ax.plot(res.t[rows], res.e[rows, joint], "o", ms=5, label=f"$e_{joint + 1}(kT)$, what the controller sees")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(f"$e_{joint + 1}$ (rad)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return ax


# ---------------------------------------------------------------------------
# Stability map over (Ts, omega_n)
# ---------------------------------------------------------------------------
@dataclass
class StabilityMap:
    """Result of :func:`stability_map`.

    Attributes
    ----------
    Ts : ndarray (nT,)
        Sample periods, s.
    omega_n : ndarray (nw,)
        Natural frequencies, rad/s (critical damping).
    worst : ndarray (nT, nw)
        Largest |e| over the second half of each run (rad); ``inf`` where
        the run diverged.
    seconds : float
        Wall time of the whole batch.
    t_final : float
        Length of each run, s.
    zeta : float
    """

    Ts: np.ndarray
    omega_n: np.ndarray
    worst: np.ndarray
    seconds: float
    t_final: float
    zeta: float = 1.0

    @property
    def diverged(self):
        return ~np.isfinite(self.worst)

    def boundary(self, omega_n=None):
        """Linearised largest stable period min(2/kv, 2kv/kp) for each omega_n."""
        w = self.omega_n if omega_n is None else np.asarray(omega_n, dtype=float)
        kp, kv = w ** 2, 2 * self.zeta * w
        return np.array([digital.largest_stable_period(a, b) for a, b in zip(np.ravel(kp), np.ravel(kv))]).reshape(np.shape(w))


def stability_map(run=None, Ts=None, omega_n=None, t_final=10.0, max_step=0.005):
    """Run digital PD computed torque over a grid of sample periods and gains.

    Each cell is one run of Example 4.5-1's arm and path with
    ``kp = omega_n^2``, ``kv = 2 omega_n``, shaded by the worst error over
    the second half of the run (after the start-up transient); a run that
    leaves simulate's bounds counts as diverged.

    Parameters
    ----------
    run : callable or None
        ``run(Ts, omega_n=..., t_final=..., dt=...) -> SimulationResult``, the
        notebook's digital computed-torque run (critical damping); default
        :func:`run_digital_ct`.
    Ts, omega_n : array_like or None
        Grids; default 20 log-spaced values each, 5-200 ms and 2-80 rad/s.
    t_final : float
        Length of each run (10 s: long enough for slow growth near the
        boundary to show).
    max_step : float
        Largest Runge-Kutta step (:func:`default_step`).

    Returns
    -------
    StabilityMap
    """
    Ts = np.geomspace(0.005, 0.2, 20) if Ts is None else np.asarray(Ts, dtype=float)
    omega_n = np.geomspace(2.0, 80.0, 20) if omega_n is None else np.asarray(omega_n, dtype=float)
    run = run or run_digital_ct
    worst = np.empty((Ts.size, omega_n.size))
    start = time.perf_counter()
    for i, T in enumerate(Ts):
        dt = default_step(T, max_step)
        for j, w in enumerate(omega_n):
            res = run(T, omega_n=w, t_final=t_final, dt=dt)
            worst[i, j] = res.max_error(t_final / 2) if res.ok else math.inf
    return StabilityMap(Ts, omega_n, worst, time.perf_counter() - start, t_final)


def plot_stability_map(smap, ax, fig=None):
    """Shade log10(worst error) over (omega_n, Ts); diverged cells black; the linear boundary."""
    from matplotlib.colors import LogNorm

    shown = np.ma.masked_invalid(np.where(smap.diverged, np.nan, smap.worst))
    mesh = ax.pcolormesh(smap.omega_n, 1000 * smap.Ts, shown, shading="nearest",
                         norm=LogNorm(vmin=max(float(shown.min()), 1e-7), vmax=max(float(shown.max()), 1e-6)),
                         cmap="viridis")
    div = np.ma.masked_where(~smap.diverged, np.ones_like(smap.worst))
    ax.pcolormesh(smap.omega_n, 1000 * smap.Ts, div, shading="nearest", cmap="Greys", vmin=0, vmax=1)
    w = np.geomspace(smap.omega_n[0], smap.omega_n[-1], 200)
    ax.plot(w, 1000 * smap.boundary(w), "r--", lw=2,
            label="linearised boundary T = min(2/k_v, 2k_v/k_p)")
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis, ticks in ((ax.xaxis, [2, 5, 10, 20, 50]), (ax.yaxis, [5, 10, 20, 50, 100, 200])):
        axis.set_major_locator(FixedLocator(ticks))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_locator(NullLocator())
    ax.set_xlabel("natural frequency $\\omega_n$ (rad/s), $k_p=\\omega_n^2$, $k_v=2\\omega_n$")
    ax.set_ylabel("sample period T (ms)")
    ax.set_ylim(1000 * smap.Ts[0] / 1.1, 1000 * smap.Ts[-1] * 1.1)
    ax.legend(loc="upper right", fontsize=8, title="black: diverged", title_fontsize=8)
    if fig is not None:
        fig.colorbar(mesh, ax=ax, label="worst |e| over 2nd half of run (rad)")
    return mesh


def boundary_agreement(smap, margin=0.05):
    """Compare the map with the linearised boundary away from it.

    A cell with ``T < (1 - margin) T_max`` should be bounded, one with
    ``T > (1 + margin) T_max`` should diverge.

    Returns
    -------
    agree, total : int
        Cells that behave as predicted, out of the cells outside the margin.
    """
    ratio = smap.Ts[:, None] / smap.boundary()[None, :]
    below, above = ratio < 1 - margin, ratio > 1 + margin
    agree = int(np.sum(below & ~smap.diverged) + np.sum(above & smap.diverged))
    return agree, int(below.sum() + above.sum())


# ---------------------------------------------------------------------------
# Velocity from encoder counts (4.5.6)-(4.5.7) and the alpha-beta tracker
# ---------------------------------------------------------------------------
@dataclass
class EncoderRecord:
    """Samples of a joint moving as ``A sin(2 pi t/P)`` read through an encoder.

    Attributes
    ----------
    t : sample times kT (s)
    q, qd, qdd_max : true angle (rad), true velocity (rad/s), peak |acceleration| (rad/s^2)
    q_measured : encoder reading (rad): noise added, then quantised (round)
    step : encoder resolution 2 pi / counts (rad)
    noise : noise standard deviation (rad)
    T : sample period (s)
    """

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
    """Quantised (and optionally noisy) encoder samples of a sinusoidal joint motion.

    The true motion is joint 1 of Example 4.4-1 (``0.1 sin(pi t)``).  Noise
    (standard deviation ``noise_counts`` counts, e.g. vibration or
    electrical jitter on the read-out) is added to the true angle before the
    encoder rounds it to a whole count, so small noise *dithers* the
    quantisation.  The generator is seeded, so a slider move that does not
    change the noise level redraws the same noise.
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
    rng = np.random.default_rng(seed)
    q_measured = digital.quantise(q + noise * rng.standard_normal(t.size), int(counts_per_rev), "round")
    return EncoderRecord(t, q, qd, q_measured, step, noise, T, amplitude * w * w)


def estimate_velocities(record, nu=0.1, unit_gain=False, tracking_index=None):
    """The three velocity estimates of Section 4.5 from one encoder record.

    * ``"difference"``: (4.5.6), :func:`ctlib.digital.difference_velocity`;
    * ``"filtered"``: (4.5.7) with pole ``nu`` (printed form, or unit gain),
      :func:`ctlib.digital.filtered_velocity`;
    * ``"alpha-beta"``: :func:`ctlib.digital.alpha_beta_track` with the
      steady-state Kalman gains for the tracking index
      ``Lambda = sigma_a T^2 / sigma_q`` (default: ``sigma_a`` = the path's peak
      acceleration, ``sigma_q^2 = step^2/12 + noise^2``, the quantisation
      and noise variances).

    Returns
    -------
    estimates : dict name -> ndarray
    info : dict
        ``alpha``, ``beta``, ``tracking_index``, ``dc_gain`` (of the filter)
        and ``rms`` (name -> RMS error against the true velocity, rad/s,
        skipping the first 0.1 s of start-up).
    """
    q, T = record.q_measured, record.T
    if tracking_index is None:
        sigma_q = math.sqrt(record.step ** 2 / 12 + record.noise ** 2)
        tracking_index = max(record.qdd_max, 1e-9) * T * T / sigma_q
    a, b = digital.alpha_beta_from_tracking_index(tracking_index)
    est = {
        "difference": digital.difference_velocity(q, T),
        "filtered": digital.filtered_velocity(q, T, nu, unit_gain=unit_gain),
        "alpha-beta": digital.alpha_beta_track(q, T, a, b, v0=record.qd[0])[1],
    }
    keep = record.t >= 0.1
    rms = {k: float(np.sqrt(np.mean((v[keep] - record.qd[keep]) ** 2))) for k, v in est.items()}
    info = {"alpha": a, "beta": b, "tracking_index": tracking_index,
            "dc_gain": 1.0 if unit_gain else 1.0 / (1.0 - nu), "rms": rms}
    return est, info


def plot_ramp_estimates(ax, nu=0.1, T=0.005, slope=0.5, n=40):
    """A ramp ``q = slope t`` through the printed and the unit-gain filters (4.5.7)."""
    t = np.arange(n) * T
    q = slope * t
    ax.plot(1000 * t, np.full(n, slope), "k-", lw=2, label="true velocity")
    ax.plot(1000 * t, digital.filtered_velocity(q, T, nu), "o-", ms=3,
            label=f"printed (4.5.7): settles at {slope / (1 - nu):.3g} = slope/(1-ν)")
    ax.plot(1000 * t, digital.filtered_velocity(q, T, nu, unit_gain=True), "s-", ms=3,
            label=f"unit gain: settles at {slope:.3g}")
    ax.set_xlabel("time t (ms)")
    ax.set_ylabel("velocity estimate (rad/s)")
    ax.set_title(f"ramp of slope {slope} rad/s, ν = {nu}, T = {_ms(T)}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return ax


# ---------------------------------------------------------------------------
# Example 4.5-1b: the first sample without initialisation, the q_dot variant
# ---------------------------------------------------------------------------
def uninitialised_first_torque(Ts, omega_n=10.0, x0=None, period=2.0, arm=None):
    """Torque at k = 0 of the position-only controller when the filters are not zeroed.

    With no initialisation the controller's memories hold ``q_{-1} = 0``,
    ``e_{-1} = 0`` and ``v_{-1} = ev_{-1} = 0``, so the first estimates are
    ``v_0 = q_0 / T`` and ``ev_0 = e_0 / T`` (printed gain) and::

        tau_0 = M(q_0) (qdd_d(0) + kp e_0 + kv e_0 / T) + N(q_0, q_0 / T)

    Returns
    -------
    ndarray (2,)
    """
    arm = arm or book_arm()
    kp, kv = controllers.critical_gains(omega_n)
    x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    q0 = x0[:2]
    qd_d, _, qdd_d = (np.asarray(a, float).ravel() for a in book_reference(period)(0.0))
    e0 = qd_d - q0
    return arm.M(q0) @ (qdd_d + kp * e0 + kv * e0 / Ts) + arm.N(q0, q0 / Ts)


def qdot_variant_error(Ts, omega_n=10.0, nu=0.1, unit_gain=False, period=2.0, amplitude=0.1):
    """Steady tracking-error amplitude of the variant ``e'_k = qd_d_k - v_k`` (Example 4.5-1b, eq. (1)).

    With computed torque the joints decouple into ``e'' = -kp e - kv e'_k``.
    The variant builds ``e'_k`` from the exact desired velocity and the
    *filtered* measured one, ``v = H(z) q`` with ``H`` of (4.5.7).  With
    ``q = q_d - e`` that is ``e'_k = (s - H) q_d + H e``: wherever
    ``H != s`` the desired path itself drives the error.  For a sinusoid of
    frequency ``w``, in the continuous approximation of the loop::

        |e| = kv |j w - H(e^{j w T})| A / |kp - w^2 + kv H(e^{j w T})|

    For the printed filter ``H ~ j w / (1 - nu)`` (DC gain 11 % high for
    nu = 0.1) and the first term dominates; for the unit-gain filter only
    the filter's lag remains.  The two-filter controller has no such term:
    it differentiates ``e`` itself.

    Returns
    -------
    float
        Amplitude in rad.
    """
    kp, kv = controllers.critical_gains(omega_n)
    w = 2 * math.pi / period
    z = np.exp(1j * w * Ts)
    g = (1 - nu) if unit_gain else 1.0
    H = g * (1 - 1 / z) / (Ts * (1 - nu / z))
    return float(kv * abs(1j * w - H) * amplitude / abs(kp - w ** 2 + kv * H))


def plot_position_only(part_b, part_a, axes):
    """Errors of the position-only controller (cf. Figure 4.5.8) over part a's e_2 (dotted)."""
    for ax, (Ts, r) in zip(np.ravel(axes), part_b.items()):
        ax.plot(r.t, r.e[:, 0], lw=1, label="$e_1$")
        ax.plot(r.t, r.e[:, 1], lw=1, label="$e_2$")
        if Ts in part_a:
            a = part_a[Ts]
            ax.plot(a.t, a.e[:, 1], "k:", lw=1, label="$e_2$ with measured velocities (part a)")
        ax.set_ylabel("tracking error (rad)")
        ax.set_title(f"T = {_ms(Ts)}: position measurements only, ν = 0.1", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    np.ravel(axes)[-1].set_xlabel("time t (s)")
    return axes


# ---------------------------------------------------------------------------
# Digital PID by the bilinear transform (4.5.8)-(4.5.20)
# ---------------------------------------------------------------------------
#: An outer-loop PID for the book's arm: kp = 100, kv = 20 (Example 4.5-1), ki = 500,
#: written as (4.5.8): k = kp, T_D = kv / kp, T_I = kp / ki; N = 10.
OUTER_PID = {"k": 100.0, "T_I": 0.2, "T_D": 0.2, "N": 10.0}


def _monic(num, den):
    num, den = np.atleast_1d(np.squeeze(num)).astype(float), np.atleast_1d(np.squeeze(den)).astype(float)
    return num / den[0], den / den[0]


def tustin_comparison(k, T_I, T_D, N, T):
    """(4.5.12)-(4.5.15) against python-control's Tustin discretisation of (4.5.8).

    Returns
    -------
    dict
        ``ours`` and ``control`` as (numerator, denominator) coefficient
        arrays in descending powers of z (denominator monic), and
        ``max_difference`` between them.
    """
    import control

    ours = digital.pid_discrete(k, T_I, T_D, N, T)
    theirs = control.sample_system(digital.pid_continuous(k, T_I, T_D, N), T, method="tustin")
    a = _monic(ours.num[0][0], ours.den[0][0])
    b = _monic(theirs.num[0][0], theirs.den[0][0])
    if a[0].shape != b[0].shape or a[1].shape != b[1].shape:
        return {"ours": a, "control": b, "max_difference": math.inf}
    diff = max(float(np.max(np.abs(a[0] - b[0]))), float(np.max(np.abs(a[1] - b[1]))))
    return {"ours": a, "control": b, "max_difference": diff}


def pid_difference_vs_transfer(k, T_I, T_D, N, T, e):
    """Run the difference equations (4.5.18)-(4.5.20) and K(z) (4.5.12) on one error record.

    Returns
    -------
    y_difference, y_transfer : ndarray
        :class:`ctlib.digital.DigitalPID` sample by sample, and
        ``control.forced_response`` of :func:`ctlib.digital.pid_discrete`.
    """
    import control

    e = np.asarray(e, dtype=float)
    pid = digital.DigitalPID(k, T_I, T_D, N, T)
    y_diff = np.array([float(pid.update(x)) for x in e])
    t = np.arange(e.size) * T
    y_tf = control.forced_response(digital.pid_discrete(k, T_I, T_D, N, T), t, e).outputs
    return y_diff, np.asarray(y_tf).ravel()


def pid_frequency_response(k, T_I, T_D, N, T, omega):
    """``K^c(j w)`` of (4.5.8) and ``K(e^{j w T})`` of (4.5.12) (numpy, no python-control).

    Returns
    -------
    Kc, Kz : complex ndarrays like ``omega``
    """
    w = np.asarray(omega, dtype=float)
    s = 1j * w
    Kc = k * (1 + (1 / (T_I * s) if math.isfinite(T_I) else 0) + T_D * s / (1 + T_D * s / N))
    T_Id, T_Dd, nu = digital.blt_pid_coefficients(k, T_I, T_D, N, T)
    z = np.exp(1j * w * T)
    Kz = k * (1 + ((T / T_Id) * (z + 1) / (z - 1) if math.isfinite(T_Id) else 0)
              + (T_Dd / T) * (z - 1) / (z - nu))
    return Kc, Kz


# ---------------------------------------------------------------------------
# Anti-windup: Example 4.5-2 read with sympy
# ---------------------------------------------------------------------------
def plot_example_452(cases, axes):
    """Speed and input of each case (cf. Figure 4.5.10); ``axes`` = (speed axis, input axis)."""
    ax_w, ax_u = axes
    for label, r in cases.items():
        (line,) = ax_w.plot(r.t, r.omega, lw=1.3, label=label)
        ax_u.step(r.t_samples, r.u, where="post", lw=1.1, color=line.get_color())
    ax_w.axhline(1.0, color="k", lw=0.6, ls=":")
    ax_w.set_ylabel("speed ω (rad/s)")
    ax_u.set_ylabel("input u (V)")
    ax_u.set_xlabel("time t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    ax_w.legend(fontsize=8, loc="lower right")
    return axes


# ---------------------------------------------------------------------------
# Anti-windup on the robot (Problem 4.5-4)
# ---------------------------------------------------------------------------
def _limits_vector(tau_max, n):
    lim = np.broadcast_to(np.asarray(tau_max, dtype=float), (n,)).copy()
    if np.any(~(lim > 0)):
        raise ValueError(f"torque limits must be positive, got {tau_max!r}")
    return lim


def _outer_loop_box(model, q, qd, qdd_d, tau_max):
    """Per-joint bounding box of the feasible outer-loop set (what Problem 4.5-4 asks for)."""
    q = np.asarray(q, dtype=float)
    lim = _limits_vector(tau_max, q.shape[-1])
    Minv = np.linalg.inv(model.M(q))
    c = -Minv @ model.N(q, qd) - np.asarray(qdd_d, dtype=float)
    return c - np.abs(Minv) @ lim, c + np.abs(Minv) @ lim


def _outer_loop_vertices(model, q, qd, qdd_d, tau_max):
    """Corners of the feasible set of ``v``, in order around it (two joints)."""
    lim = _limits_vector(tau_max, 2)
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
    return np.array([realised_outer_loop(model, q, qd, qdd_d, sg * lim) for sg in signs])


def realised_outer_loop(model, q, qd, qdd_d, tau):
    """The outer-loop signal that torque ``tau`` actually realises: ``M^-1 (tau - N) - qdd_d``."""
    q = np.asarray(q, dtype=float)
    return np.linalg.solve(model.M(q), np.asarray(tau, dtype=float) - model.N(q, qd)) - np.asarray(qdd_d, dtype=float)


#: The robot anti-windup case: Example 4.4-4's gains kp = 2500, kv = 100 (omega_n = 50)
#: with an integral gain ki = 20000 (closed-loop poles -67, -16.4 +- 5.4j), the book's
#: torque limits of +-35 N m, Ts = 5 ms, the arm starting at rest at q = 0.
ROBOT_WINDUP = {"kp": 2500.0, "kv": 100.0, "ki": 20000.0, "tau_max": 35.0, "Ts": 0.005,
                "t_final": 2.0}


def plot_outer_loop_set(ax, model, q, qd, qdd_d, tau_max, v_wanted, box):
    """The feasible outer-loop set (parallelogram), a box, a wanted and the realised v.

    ``box(model, q, qd, qdd_d, tau_max) -> (low, high)`` is the notebook's
    per-joint limits (Problem 4.5-4).  The realised v is what the clipped
    torque ``sat(tau)`` produces: the point of the set nearest to the wanted
    v in the torque metric ``|M(q) dv|``.
    """
    from matplotlib.patches import Rectangle

    corners = _outer_loop_vertices(model, q, qd, qdd_d, tau_max)
    low, high = (np.asarray(x, dtype=float) for x in box(model, q, qd, qdd_d, tau_max))
    tau_wanted = model.M(q) @ (np.asarray(qdd_d, float) + v_wanted) + model.N(q, qd)
    lim = _limits_vector(tau_max, model.n)
    v_real = realised_outer_loop(model, q, qd, qdd_d, np.clip(tau_wanted, -lim, lim))
    ax.fill(corners[:, 0], corners[:, 1], alpha=0.3, color="tab:blue",
            label=f"v with |τ_i| <= {', '.join(f'{x:g}' for x in lim)} N m")
    ax.add_patch(Rectangle(low, *(high - low), fill=False, ls="--", color="tab:blue",
                           label="per-joint limits (box)"))
    ax.plot(*v_wanted, "x", color="tab:red", ms=10, mew=2, label=f"wanted v = ({v_wanted[0]:.0f}, {v_wanted[1]:.0f})")
    ax.plot(*v_real, "o", color="k", label=f"realised by sat(τ): ({v_real[0]:.0f}, {v_real[1]:.0f})")
    ax.set_xlabel("$v_1$ (rad/s$^2$)")
    ax.set_ylabel("$v_2$ (rad/s$^2$)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return v_real


def plot_robot_windup(runs, axes):
    """Errors of both joints and joint 1's torque for each protection scheme; axes = 3 axes."""
    for name, r in runs.items():
        style = {"PD only": dict(color="0.5", ls=":")}.get(name, {})
        for j in range(2):
            axes[j].plot(r.t, r.e[:, j], lw=1.2, label=name, **style)
        axes[2].plot(r.t, r.tau[:, 0], lw=1.0, label=name, **style)
    for j in range(2):
        axes[j].set_ylabel(f"$e_{j + 1}$ (rad)")
        axes[j].set_ylim(-0.6, 0.6)
    axes[2].set_ylabel("$\\tau_1$ (N m)")
    axes[2].set_xlabel("time t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    return axes


def settling_time(res, band=0.01):
    """First time after which max |e| stays below ``band`` rad (inf if never)."""
    big = np.abs(res.e).max(axis=1) > band
    if not big.any():
        return 0.0
    last = int(np.nonzero(big)[0][-1])
    return math.inf if last + 1 >= res.t.size or not res.ok else float(res.t[last + 1])


# ---------------------------------------------------------------------------
# Dashboards
# ---------------------------------------------------------------------------
def _set_limits(ax, x, ys, cap=None, pad=0.08):
    """Axis limits from data (ignoring non-finite values), optionally capped at +-cap."""
    x = np.asarray(x, dtype=float)
    vals = np.concatenate([np.ravel(np.asarray(y, dtype=float)) for y in ys]) if ys else np.zeros(1)
    vals = vals[np.isfinite(vals)]
    if x.size and np.isfinite(x).all() and x[-1] > x[0]:
        ax.set_xlim(x[0], x[-1])
    if not vals.size:
        ax.set_ylim(-1, 1)
        return
    lo, hi = float(vals.min()), float(vals.max())
    if cap is not None:
        lo, hi = max(lo, -cap), min(hi, cap)
    span = hi - lo if hi > lo else max(abs(hi), 1e-9)
    ax.set_ylim(lo - pad * span, hi + pad * span)


SAMPLING_CONTROLS = {
    "Ts": (0.02, 0.005, 0.15, 0.005),
    "omega_n": (10.0, 2.0, 40.0, 1.0),
    "inner_every": (1, 1, 20, 1),
    "q2_start": (0.0, -0.2, 0.3, 0.01),
    "start_moving": False,
}


def sampling_dashboard(run, t_final=10.0):
    """Digital computed torque (4.5.3): sample period, gains, inner-loop rate and the start.

    ``run(Ts, omega_n=..., inner_every=..., t_final=..., x0=...)`` is the
    notebook's run of its own law.  The arm starts at ``q = (0, q2_start)``,
    at rest or (``start_moving``) with the path's velocity; ``q2_start = 0.1``
    with ``start_moving`` starts exactly on the path.  Shows both joints'
    errors between the samples (lines) and at them (dots), and the torques.
    The text gives the eigenvalues of the linearised sampled error map and
    its stability limit, and the worst error seen at the samples and
    between them.
    """
    fig, (ax_e, ax_t) = new_figure(2, 1, width=9.0, height_per_row=2.8)
    lines = {
        "e1": ax_e.plot([], [], lw=1, label="$e_1(t)$")[0],
        "e2": ax_e.plot([], [], lw=1, label="$e_2(t)$")[0],
        "s1": ax_e.plot([], [], ".", ms=4, color="tab:blue", label="$e_1(kT)$")[0],
        "s2": ax_e.plot([], [], ".", ms=4, color="tab:orange", label="$e_2(kT)$")[0],
        "t1": ax_t.plot([], [], lw=1, label="$\\tau_1$")[0],
        "t2": ax_t.plot([], [], lw=1, label="$\\tau_2$")[0],
    }
    ax_e.set_ylabel("tracking error (rad)")
    ax_t.set_ylabel("torque (N m)")
    ax_t.set_xlabel("time t (s)")
    for ax in (ax_e, ax_t):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=2)

    def update(Ts=0.02, omega_n=10.0, inner_every=1, q2_start=0.0, start_moving=False):
        x0 = [0.0, float(q2_start), 0.1 * math.pi if start_moving else 0.0, 0.0]
        res = run(Ts, omega_n=omega_n, inner_every=int(inner_every), t_final=t_final, x0=x0)
        rows = sample_rows(res)
        for j in range(2):
            lines[f"e{j + 1}"].set_data(res.t, res.e[:, j])
            lines[f"s{j + 1}"].set_data(res.t[rows], res.e[rows, j])
            lines[f"t{j + 1}"].set_data(res.t, res.tau[:, j])
        _set_limits(ax_e, [0, t_final], [res.e], cap=1.0)
        _set_limits(ax_t, [0, t_final], [res.tau], cap=300.0)
        kp, kv = controllers.critical_gains(omega_n)
        modes = digital.sampled_pd_modes(kp, kv, Ts)
        t_max = digital.largest_stable_period(kp, kv)
        eig = ", ".join(f"{complex(z).real:+.3f}{complex(z).imag:+.3f}j" if abs(complex(z).imag) > 1e-12
                        else f"{complex(z).real:+.3f}" for z in modes.eigenvalues)
        radius = float(np.max(np.abs(modes.eigenvalues)))
        verdict = ("inside the unit circle" if radius < 1 - 1e-9 else
                   "ON the unit circle" if radius <= 1 + 1e-9 else "OUTSIDE the unit circle")
        head = (f"Ts = {_ms(Ts)}, kp = {kp:g}, kv = {kv:g}: linearised eigenvalues {eig} "
                f"({verdict}; stable for T < {_ms(t_max)})")
        start = (f"q(0) = (0, {q2_start:g}) rad, " + ("moving with the path" if start_moving else "at rest"))
        ax_e.set_title(f"Ts = {_ms(Ts)}, ωn = {omega_n:g} rad/s, inner loop every {int(inner_every)} "
                       f"sample(s); {start}", fontsize=9, color="black")
        if not res.ok:
            ax_e.set_title(f"unstable: {res.status}", fontsize=9, color="tab:red")
            return f"{head}\nunstable: {res.status}"
        at_k, between = sampled_and_intersample_error(res, after=2.0)
        alt = alternation_fraction(res.tau[rows][res.t[rows] >= 2.0, 1])
        return (f"{head}\nmax |e| for t >= 2 s: {at_k:.3g} rad at the samples, {between:.3g} rad "
                f"between them; tau_2 alternates at {100 * alt:.0f} % of samples")

    return update, fig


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
    fig, (ax_v, ax_err) = new_figure(2, 1, width=9.0, height_per_row=2.8)
    names = ("difference", "filtered", "alpha-beta")
    labels = {"difference": "difference (4.5.6)", "filtered": "filtered (4.5.7)",
              "alpha-beta": "alpha-beta tracker"}
    true_line = ax_v.plot([], [], "k-", lw=2, label="true $\\dot q$")[0]
    est_lines = {k: ax_v.plot([], [], lw=1, label=labels[k])[0] for k in names}
    err_lines = {k: ax_err.plot([], [], lw=1, label=labels[k])[0] for k in names}
    ax_v.set_ylabel("velocity (rad/s)")
    ax_err.set_ylabel("estimate - true (rad/s)")
    ax_err.set_xlabel("time t (s)")
    for ax in (ax_v, ax_err):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)

    def update(counts_per_rev=1024, noise_counts=0.0, nu=0.1, unit_gain=False, T=0.005):
        rec = encoder_record(int(counts_per_rev), T, noise_counts, t_final)
        est, info = estimate_velocities(rec, nu, unit_gain)
        true_line.set_data(rec.t, rec.qd)
        for k in names:
            est_lines[k].set_data(rec.t, est[k])
            err_lines[k].set_data(rec.t, est[k] - rec.qd)
        # keep the filtered estimate and the truth in view; the raw difference may spike off-scale
        _set_limits(ax_v, rec.t, [rec.qd, est["filtered"], est["alpha-beta"]])
        _set_limits(ax_err, rec.t, [est[k] - rec.qd for k in names],
                    cap=3 * max(info["rms"]["filtered"], info["rms"]["alpha-beta"], 1e-6))
        ax_v.set_title(f"{int(counts_per_rev)} counts/rev (step {rec.step * 1e3:.3g} mrad), noise "
                       f"{noise_counts:g} counts, T = {_ms(T)}", fontsize=9, color="black")
        rms = info["rms"]
        return (f"RMS velocity error: difference {rms['difference']:.3g}, filtered (ν = {nu:g}, DC gain "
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
    fig, (ax_e, ax_t) = new_figure(2, 1, width=9.0, height_per_row=2.8)
    e_lines = [ax_e.plot([], [], lw=1, label=f"$e_{j + 1}$")[0] for j in range(2)]
    ref_line = ax_e.plot([], [], "k:", lw=1, label="$e_2$ with measured velocities (part a)")[0]
    t_lines = [ax_t.plot([], [], lw=1, label=f"$\\tau_{j + 1}$")[0] for j in range(2)]
    ax_e.set_ylabel("tracking error (rad)")
    ax_t.set_ylabel("torque (N m)")
    ax_t.set_xlabel("time t (s)")
    for ax in (ax_e, ax_t):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)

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
        _set_limits(ax_e, [0, t_final], [res.e[res.t >= 0.2], base.e[base.t >= 0.2]], cap=1.0)
        _set_limits(ax_t, [0, t_final], [res.tau], cap=1000.0)
        where = "exact" if not counts_per_rev else f"{int(counts_per_rev)} counts/rev"
        ax_e.set_title(f"Ts = {_ms(Ts)}, ν = {nu:g}, {where}, "
                       f"{'two filters' if velocity_error == 'filter' else 'variant qd_d - v'}"
                       f"{'' if initialise else ', NOT initialised'}", fontsize=9, color="black")
        if not res.ok:
            ax_e.set_title(f"unstable: {res.status}", fontsize=9, color="tab:red")
            return f"unstable: {res.status}"
        return (f"max |e| for t >= 1 s: {res.max_error(1.0):.3g} rad (measured velocities: "
                f"{base.max_error(1.0):.3g} rad); peak |tau| {res.peak_torque():.4g} N m "
                f"(measured velocities: {base.peak_torque():.4g} N m)")

    return update, fig


BODE_CONTROLS = {"Ts": (0.01, 0.001, 0.1, 0.001), "N": (10.0, 2.0, 20.0, 1.0)}


def bode_dashboard(k=OUTER_PID["k"], T_I=OUTER_PID["T_I"], T_D=OUTER_PID["T_D"]):
    """Bode plots of ``K^c(s)`` (4.5.8) and its bilinear transform ``K(z)`` (4.5.12)."""
    fig, (ax_m, ax_p) = new_figure(2, 1, width=9.0, height_per_row=2.8)
    omega = np.geomspace(0.1, 3000.0, 600)
    c_mag = ax_m.semilogx([], [], "k-", lw=2, label="$K^c(j\\omega)$ (4.5.8)")[0]
    d_mag = ax_m.semilogx([], [], "-", color="tab:orange", lw=1.5, label="$K(e^{j\\omega T})$ (4.5.12)")[0]
    c_ph = ax_p.semilogx([], [], "k-", lw=2)[0]
    d_ph = ax_p.semilogx([], [], "-", color="tab:orange", lw=1.5)[0]
    nyq = [ax.axvline(1.0, color="tab:red", ls="--", lw=1) for ax in (ax_m, ax_p)]
    pole = [ax.axvline(1.0, color="tab:gray", ls=":", lw=1) for ax in (ax_m, ax_p)]
    nyq[0].set_label("Nyquist π/T")
    pole[0].set_label("filter pole N/T_D")
    ax_m.set_ylabel("|K| (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency ω (rad/s)")
    for ax in (ax_m, ax_p):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(omega[0], omega[-1])
    ax_m.legend(loc="upper left", fontsize=7)

    def update(Ts=0.01, N=10.0):
        w_nyq = math.pi / Ts
        Kc, _ = pid_frequency_response(k, T_I, T_D, N, Ts, omega)
        wd = omega[omega < w_nyq * 0.999]
        _, Kz = pid_frequency_response(k, T_I, T_D, N, Ts, wd)
        c_mag.set_data(omega, 20 * np.log10(np.abs(Kc)))
        d_mag.set_data(wd, 20 * np.log10(np.abs(Kz)))
        c_ph.set_data(omega, np.degrees(np.angle(Kc)))
        d_ph.set_data(wd, np.degrees(np.angle(Kz)))
        for line in nyq:
            line.set_xdata([w_nyq, w_nyq])
        for line in pole:
            line.set_xdata([N / T_D, N / T_D])
        _set_limits(ax_m, omega, [20 * np.log10(np.abs(Kc)), 20 * np.log10(np.abs(Kz))])
        ax_p.set_ylim(-100, 100)
        T_Id, T_Dd, nu = digital.blt_pid_coefficients(k, T_I, T_D, N, Ts)
        ax_m.set_title(f"k = {k:g}, T_I = {T_I:g} s, T_D = {T_D:g} s, N = {N:g}, T = {_ms(Ts)}",
                       fontsize=9, color="black")
        warn = (f"; ν < 0 because T > 2 T_D/N = {_ms(2 * T_D / N)}: the derivative part "
                "alternates sign at the Nyquist frequency" if nu < 0 else "")
        Kc_n, Kz_n = pid_frequency_response(k, T_I, T_D, N, Ts, np.array([w_nyq]))
        return (f"T_Id = {T_Id:.4g} s, T_Dd = {T_Dd:.4g} s, ν = {nu:.4f}; at the Nyquist frequency "
                f"π/T = {w_nyq:.4g} rad/s: |K^c| = {20 * np.log10(abs(Kc_n[0])):.1f} dB, "
                f"|K| = {20 * np.log10(abs(Kz_n[0])):.1f} dB{warn}")

    return update, fig


PI_CONTROLS = {"alpha": (0.9, 0.0, 1.0, 0.05), "u_limit": (1.5, 1.05, 5.0, 0.05), "saturation": True}


def pi_antiwindup_dashboard(run, t_final=8.0):
    """Example 4.5-2: the DC motor under the anti-windup PI, with alpha and the limit.

    ``run(alpha=..., u_limit=..., t_final=...)`` is the notebook's loop of
    Fig. 4.5.9 (``u_limit=None``: no limit); it returns a
    :class:`ctlib.digital.DCMotorPIResponse`.
    """
    fig, (ax_w, ax_u) = new_figure(2, 1, width=9.0, height_per_row=2.6)
    free = run(alpha=1.0, u_limit=None, t_final=t_final)
    ax_w.plot(free.t, free.omega, color="0.6", lw=1.5, label="no limit")
    ax_u.step(free.t_samples, free.u, where="post", color="0.6", lw=1.2)
    w_line = ax_w.plot([], [], "tab:blue", lw=1.5, label="with the settings")[0]
    u_line = ax_u.step([], [], where="post", color="tab:blue", lw=1.2, label="u (applied)")[0]
    v_line = ax_u.step([], [], where="post", color="tab:green", lw=0.8, ls="--",
                       label="v (controller output)")[0]
    lim_lines = [ax_u.axhline(1.5, color="tab:red", lw=0.8, ls=":") for _ in range(2)]
    ax_w.axhline(1.0, color="k", lw=0.6, ls=":")
    ax_w.set_ylabel("speed ω (rad/s)")
    ax_u.set_ylabel("input (V)")
    ax_u.set_xlabel("time t (s)")
    for ax in (ax_w, ax_u):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
        ax.set_xlim(0, t_final)

    def update(alpha=0.9, u_limit=1.5, saturation=True):
        limit = float(u_limit) if saturation else None
        r = run(alpha=alpha, u_limit=limit, t_final=t_final)
        w_line.set_data(r.t, r.omega)
        u_line.set_data(r.t_samples, r.u)
        v_line.set_data(r.t_samples, r.v)
        for line, y in zip(lim_lines, (limit, -limit) if limit else (np.nan, np.nan)):
            line.set_ydata([y, y])
        _set_limits(ax_w, [0, t_final], [r.omega, free.omega])
        _set_limits(ax_u, [0, t_final], [r.u, r.v, free.u[:3]], cap=10.0)
        ax_w.set_title(f"α = {alpha:g}, " + (f"|u| <= {limit:g} V" if limit else "no limit"),
                       fontsize=9, color="black")
        note = ""
        if limit is not None and limit <= 1.0:
            note = (f"; the limit {limit:g} V is below the 1 V the motor needs to hold ω = 1: "
                    "the command cannot be reached")
        ts = r.settling_time()
        return (f"overshoot {r.overshoot():.2f} %, 2 % settling time "
                f"{'never (within the run)' if math.isinf(ts) else f'{ts:.2f} s'}; "
                f"no limit: {free.overshoot():.2f} %, {free.settling_time():.2f} s{note}")

    return update, fig


ROBOT_WINDUP_CONTROLS = {"ki": (20000.0, 0.0, 60000.0, 2000.0), "tau_max": (35.0, 20.0, 100.0, 1.0)}


def robot_windup_dashboard(run, t_final=2.0):
    """PID computed torque under torque limits, one line per anti-windup scheme.

    ``run(scheme, ki=..., tau_max=..., t_final=...)`` is the notebook's run of
    its law for the schemes "PD only", "none", "conditional",
    "box + conditional" and "back-calculation".
    """
    fig, (ax1, ax2, ax_t) = new_figure(3, 1, width=9.0, height_per_row=2.3)
    schemes = ("PD only", "none", "conditional", "box + conditional", "back-calculation")
    styles = {"PD only": dict(color="0.5", ls=":"), "none": dict(color="tab:red"),
              "conditional": dict(color="tab:blue"), "box + conditional": dict(color="tab:green"),
              "back-calculation": dict(color="tab:purple")}
    lines = {s: [ax.plot([], [], lw=1.2, label=s, **styles[s])[0] for ax in (ax1, ax2, ax_t)]
             for s in schemes}
    ax1.set_ylabel("$e_1$ (rad)")
    ax2.set_ylabel("$e_2$ (rad)")
    ax_t.set_ylabel("$\\tau_1$ (N m)")
    ax_t.set_xlabel("time t (s)")
    for ax in (ax1, ax2, ax_t):
        ax.grid(True, alpha=0.3)
    ax1.legend(loc="upper right", fontsize=7)

    def update(ki=20000.0, tau_max=35.0):
        p = ROBOT_WINDUP
        if ki >= p["kp"] * p["kv"]:
            raise ValueError(f"unstable even without limits: k_i = {ki:g} >= k_p k_v = "
                             f"{p['kp'] * p['kv']:g}")
        runs = {sc: run(sc, ki=ki, tau_max=tau_max, t_final=t_final) for sc in schemes}
        parts = []
        for s, res in runs.items():
            for j, line in enumerate(lines[s]):
                line.set_data(res.t, res.e[:, j] if j < 2 else res.tau[:, 0])
            ts = settling_time(res)
            parts.append(f"{s}: " + (f"settles (|e| < 0.01 rad) at {ts:.2f} s" if math.isfinite(ts)
                                     else f"does not settle (max |e| after 1 s = {res.max_error(1.0):.3g} rad)"))
        for j, ax in enumerate((ax1, ax2)):
            _set_limits(ax, [0, t_final], [r.e[:, j] for r in runs.values()], cap=1.0)
        _set_limits(ax_t, [0, t_final], [r.tau[:, 0] for r in runs.values()])
        ax1.set_title(f"kp = {p['kp']:g}, kv = {p['kv']:g}, ki = {ki:g}, |tau| <= {tau_max:g} N m, "
                      f"Ts = {_ms(p['Ts'])}", fontsize=9, color="black")
        return "; ".join(parts)

    return update, fig


# ---------------------------------------------------------------------------
# Exercises
# ---------------------------------------------------------------------------
def _not_done(c, answer, what="your answer"):
    if answer is None or answer is Ellipsis:
        c.check(False, "", f"not done yet: replace the placeholder (None) by {what}")
        return True
    return False


def _nothing_yet(title, answers, what, show):
    """One line, and False, when every answer is still the placeholder None."""
    if all(a is None or a is Ellipsis for a in answers):
        if show:
            print(f"{title}: not done yet -- replace the placeholders (None) by {what}")
        return True
    return False


def _close(got, expected, rtol):
    try:
        got = float(got)
    except (TypeError, ValueError):
        return False
    return math.isfinite(got) and abs(got - expected) <= rtol * abs(expected)


PROBLEM_4_5_1 = {"Ts": 0.02, "dt": 0.005, "nu": 0.1, "t_final": 5.0, "period": 1.0}


@functools.lru_cache(maxsize=1)
def _problem_451_runs():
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

    The expected numbers come from the library's own digital computed torque
    (:func:`ctlib.controllers.digital_computed_torque`), an implementation
    independent of the notebook's law.  A wrong answer gets a hint, not the number.

    Parameters
    ----------
    result : SimulationResult
        (a) the position-only controller (nu = 0.1, initialised, two filters)
        at Ts = 20 ms, dt = 5 ms, 5 s, on the path of period 1 s.
    xy : array (K, 2)
        (a) the end-effector position (x_2, y_2) at every time of ``result``.
    peak_torque_no_init : float
        (b) peak |tau| (N m) of the same run without initialising the filters.
    variant_max_error : float
        (c) max |e| (rad) for t >= 2 s with the variant ``e'_k = qd_d_k - v_k``.
    """
    title = "Problem 4.5-1"
    if _nothing_yet(title, (result, xy, peak_torque_no_init, variant_max_error),
                    "result_a, xy_a, peak_torque_b and variant_error_c", show):
        return False
    c = Checklist(title)
    p = PROBLEM_4_5_1
    runs = _problem_451_runs()
    if not _not_done(c, result, "the SimulationResult of part (a)"):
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
                    "use s45.book_reference(period=1.0)")
            want = runs["a"].max_error(1.0)
            got = result.max_error(1.0) if t[-1] >= 1.0 else math.nan
            c.check(_close(got, want, 0.02),
                    f"(a) max |e| after 1 s = {got:.3g} rad, as expected",
                    "(a) the error after 1 s is not that of the position-only controller: check "
                    "nu = 0.1, both filters initialised, dt = 5 ms, and the start at rest at q = 0")
    if not _not_done(c, xy, "the (K, 2) array of end-effector positions"):
        xy = np.asarray(xy, dtype=float)
        if isinstance(result, SimulationResult) and xy.shape == (result.t.size, 2):
            truth = book_arm().fk(result.q)
            c.check(np.allclose(xy, truth, atol=1e-9),
                    "(a) xy is the end-effector position a1 cos q1 + a2 cos(q1+q2), a1 sin q1 + a2 sin(q1+q2)",
                    "(a) xy does not match the forward kinematics of result.q (x2 = a1 cos q1 + a2 cos(q1 + q2), ...)")
        else:
            c.check(False, "", f"(a) xy should have shape (len(result.t), 2), got {xy.shape}")
    if not _not_done(c, peak_torque_no_init, "the peak torque of part (b)"):
        want = runs["b"].peak_torque()
        c.check(_close(peak_torque_no_init, want, 0.01),
                f"(b) peak |tau| without initialisation = {peak_torque_no_init:.4g} N m",
                "(b) not the peak torque of the uninitialised run: switch off the zeroing at k = 0 "
                "and look at result.peak_torque() (the first sample matters)")
    if not _not_done(c, variant_max_error, "the error of part (c)"):
        want = runs["c"].max_error(2.0)
        c.check(_close(variant_max_error, want, 0.02),
                f"(c) max |e| after 2 s with the variant = {variant_max_error:.3g} rad "
                f"({want / runs['a'].max_error(2.0):.0f} times part (a))",
                "(c) not the variant's error: build e'_k from the desired velocity minus the "
                "filtered measured one, and take result.max_error(2.0)")
    return c.done(show)


#: Problem 4.5-2: the gains, a 1 ms grid of sample periods (fine enough to separate 17 and
#: 18 ms), the run length and the error tolerance.
PROBLEM_4_5_2 = {"omega_n": (10.0, 25.0, 50.0), "periods": tuple(round(0.001 * k, 3) for k in range(1, 21)),
                 "t_final": 10.0, "tolerance": 0.1}


def _pd_gravity_works(law, omega_n, T):
    """Run ``law`` (p = [kp, kv]) sampled every T; True when the worst |e| of the second half is < 0.1 rad."""
    p = PROBLEM_4_5_2
    kp, kv = controllers.critical_gains(omega_n)
    ctl = controllers.Controller(law, [kp, kv], digital=True)
    res = simulate(book_arm(), ctl, book_reference(), p["t_final"], dt=default_step(T, 0.001), Ts=T)
    return res.ok and res.max_error(p["t_final"] / 2) < p["tolerance"]


def _pd_gravity_prediction(omega_n):
    """min over the path of min(2/(kv lam), 2kv/kp), lam = largest eigenvalue of M^-1 (q2 in [-0.1, 0.1])."""
    arm = book_arm()
    kp, kv = controllers.critical_gains(omega_n)
    lam = max(float(np.max(1 / np.linalg.eigvalsh(arm.M([0.0, q2])))) for q2 in np.linspace(-0.1, 0.1, 21))
    return digital.largest_stable_period(kp * lam, kv * lam)


@register("4.5-2")
def check_4_5_2(law=None, largest_period=None, predicted=None, show=True):
    """Problem 4.5-2: digital PD-plus-gravity; the largest workable sample period per gain.

    Parameters
    ----------
    law : callable
        The student's law ``law(t, q, qd, q_d, qd_d, qdd_d, p)`` with
        ``p = [kp, kv]``: ``tau = kv e' + kp e + G(q)`` (4.4.49); compared with
        the formula at random states.
    largest_period : dict
        omega_n -> the largest Ts in PROBLEM_4_5_2["periods"] for which the
        worst |e| over the second half of a 10 s run stays below 0.1 rad.
        Checked by running the (checked) ``law`` at that Ts and one grid
        step longer.
    predicted : dict
        omega_n -> the stability limit of the linearised sampled loop (s).
    """
    title = "Problem 4.5-2"
    if _nothing_yet(title, (law, largest_period, predicted), "your law, largest_period and predicted", show):
        return False
    c = Checklist(title)
    p = PROBLEM_4_5_2
    arm = book_arm()
    law_ok = False
    if not _not_done(c, law, "your law function"):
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
    if not _not_done(c, largest_period, "a dict {omega_n: largest Ts}"):
        if not isinstance(largest_period, dict):
            c.check(False, "", f"largest_period should be a dict {{10: ..., 25: ..., 50: ...}}, "
                    f"got {type(largest_period).__name__}")
        elif not law_ok:
            c.check(False, "", "largest_period is checked by running your law: get the law right first")
        else:
            grid = list(p["periods"])
            for w in p["omega_n"]:
                got = largest_period.get(w, largest_period.get(int(w)))
                match = [T for T in grid if got is not None and _close(got, T, 1e-6)]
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
    if not _not_done(c, predicted, "a dict {omega_n: predicted stability limit}"):
        if not isinstance(predicted, dict):
            c.check(False, "", f"predicted should be a dict, got {type(predicted).__name__}")
        else:
            for w in p["omega_n"]:
                want = _pd_gravity_prediction(w)
                got = predicted.get(w, predicted.get(int(w)))
                c.check(_close(got, want, 0.1),
                        f"ωn = {w:g}: linearised limit ≈ {_ms(round(float(got), 5))} (within 10 %)",
                        f"ωn = {w:g}: not the linearised limit. Hint: without M^-1 in the law the loop gains "
                        "are M^-1 kp and M^-1 kv; use the largest eigenvalue of M^-1 on the path with "
                        "ctlib.digital.largest_stable_period")
    return c.done(show)


def _random_states(rng, k=4):
    for _ in range(k):
        q = rng.uniform(-1.5, 1.5, 2)
        yield (q, rng.uniform(-2, 2, 2), q + rng.uniform(-0.2, 0.2, 2), rng.uniform(-2, 2, 2),
               rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2), rng.uniform(-3, 3, 2))


@register("4.5-3")
def check_4_5_3(error_terms=None, show=True):
    """Problem 4.5-3: the error system of digital computed torque (4.5.3).

    Parameters
    ----------
    error_terms : callable
        ``error_terms(arm, q, qd, q_k, qd_k, qdd_d, qdd_d_k, tau_d) -> (Delta, d)``
        such that, for the held torque
        ``tau = M(q_k)(qdd_d_k + s_k) + N(q_k, qd_k)`` and any outer-loop
        signal ``s_k = kv e'_k + kp e_k``, the error obeys
        ``e'' = -(I - Delta) s_k + d`` (Table 4.4.1's ``e'' = u - Delta u + d``
        with ``u = -s_k``).
    """
    if _nothing_yet("Problem 4.5-3", (error_terms,), "your function error_terms(...)", show):
        return False
    c = Checklist("Problem 4.5-3")
    if not callable(error_terms):
        c.check(False, "", f"give a function, got {type(error_terms).__name__}")
        return c.done(show)
    arm = book_arm()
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
            return c.done(show)
        true_delta = np.linalg.solve(arm.M(q), arm.M(q) - arm.M(q_k))
        worst_delta = max(worst_delta, float(np.abs(Delta - true_delta).max()))
        for s in rng.uniform(-50, 50, (3, 2)):
            tau = arm.M(q_k) @ (qdd_d_k + s) + arm.N(q_k, qd_k)
            e_dd = qdd_d - arm.forward_dynamics(q, qd, tau, tau_d)
            worst = max(worst, float(np.abs(e_dd - (-(np.eye(2) - Delta) @ s + d)).max()))
    if raised is not None:
        c.check(False, "", f"your function raised {type(raised).__name__}: {raised}")
        return c.done(show)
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
    return c.done(show)


#: Problem 4.5-4 (b), (c): the first sample of the robot windup run (at rest at q = 0, t = 0).
def _first_sample_facts(model):
    p = ROBOT_WINDUP
    q = qd = np.zeros(2)
    q_d, qd_d, qdd_d = (np.ravel(a) for a in book_reference()(0.0))
    v = p["kp"] * (q_d - q) + p["kv"] * (qd_d - qd)
    low, high = _outer_loop_box(model, q, qd, qdd_d, p["tau_max"])
    tau = model.M(q) @ (qdd_d + v) + model.N(q, qd)
    return bool(np.all((v >= low) & (v <= high))), bool(np.all(np.abs(tau) <= p["tau_max"]))


@register("4.5-4")
def check_4_5_4(outer_loop_limits=None, inside_box=None, torque_within_limits=None, show=True):
    """Problem 4.5-4: the limits on the outer loop that the torque limits imply.

    Parameters
    ----------
    outer_loop_limits : callable
        ``outer_loop_limits(model, q, qd, qdd_d, tau_max) -> (low, high)``,
        the per-joint bounding box of all ``v`` whose computed torque
        ``M(q)(qdd_d + v) + N(q, qd)`` respects ``|tau_i| <= tau_max_i``.
    inside_box : bool
        At the first sample of :data:`ROBOT_WINDUP` (at rest at q = 0), is the
        v that the PD part wants inside those limits?
    torque_within_limits : bool
        Is the torque that this v needs within ``|tau_i| <= 35`` N m?
    """
    title = "Problem 4.5-4"
    if _nothing_yet(title, (outer_loop_limits, inside_box, torque_within_limits),
                    "outer_loop_limits, inside_box_4 and torque_ok_4", show):
        return False
    c = Checklist(title)
    arm = book_arm()
    if not _not_done(c, outer_loop_limits, "your function outer_loop_limits(...)"):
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
    if not _not_done(c, inside_box, "True or False for part (b)"):
        c.check(bool(inside_box) == in_box, "(b) right",
                "(b) no: compare each v_i with your low_i and high_i at the first sample")
    if not _not_done(c, torque_within_limits, "True or False for part (c)"):
        c.check(bool(torque_within_limits) == feasible, "(c) right",
                "(c) no: compute tau = M(q)(qdd_d + v) + N(q, qd) and compare each |tau_i| with 35 N m")
    return c.done(show)
