# ctlib/section45.py - set-ups, figures, dashboards and exercise checks for notebook 4.5 (digital robot control)
"""Helpers for the notebook ``4.5-digital-control.ipynb`` (Section 4.5).

The digital building blocks (velocity filters, the bilinear-transform PID,
the anti-windup PI, the sampled PD error map) live in :mod:`ctlib.digital`;
the digital computed-torque controller in :mod:`ctlib.controllers`.  This
module holds what the notebook needs on top of them:

* the book's set-up of Example 4.5-1 (:func:`book_arm`,
  :func:`book_reference`, :func:`run_digital_ct`) and the measurements of
  Example 4.5-1a: errors at and between the samples
  (:func:`sampled_and_intersample_error`), the alternating torque
  (:func:`alternation_fraction`), the sample-period study and its figure
  (cf. Figures 4.5.5-4.5.6);
* the stability map over sample period and natural frequency
  (:func:`stability_map`, :func:`plot_stability_map`) with the boundary of
  the linearised sampled error map;
* encoder records with quantisation and noise, and the three velocity
  estimators side by side (:func:`encoder_record`,
  :func:`estimate_velocities`, :func:`derive_velocity_filter`);
* Example 4.5-1b: the first-sample torque without initialisation
  (:func:`uninitialised_first_torque`) and the error of the variant
  ``e'_k = qd_d_k - v_k`` (:func:`qdot_variant_error`);
* the digital PID checks against python-control
  (:func:`tustin_comparison`, :func:`pid_difference_vs_transfer`,
  :func:`pid_frequency_response`);
* anti-windup: the sympy reading of Example 4.5-2 (:func:`derive_antiwindup_pi`),
  its four cases (:func:`example_452_cases`), and on the robot (Problem
  4.5-4) the torque limits mapped through the computed-torque input
  transformation (:func:`outer_loop_box`, :func:`outer_loop_vertices`,
  :func:`realised_outer_loop`) and a PID computed-torque controller with a
  choice of protections (:class:`PIDComputedTorque`);
* the dashboards (each factory returns ``(update, fig)`` for
  :class:`ctlib.dashboards.Dashboard`, plus a ``*_CONTROLS`` dict of slider
  specs): :func:`sampling_dashboard`, :func:`encoder_dashboard`,
  :func:`position_only_dashboard`, :func:`bode_dashboard`,
  :func:`pi_antiwindup_dashboard`, :func:`robot_windup_dashboard`;
* the check functions of Problems 4.5-1 to 4.5-4 (``check_4_5_1`` ...).

sympy and python-control are imported inside the functions that use them.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from . import arms, controllers, digital, paths
from .exercises import Checklist
from .plots import new_figure
from .simulate import SimulationResult, simulate

__all__ = [
    # set-up and Example 4.5-1a
    "BOOK_KP", "BOOK_KV", "book_arm", "book_reference", "default_step", "run_digital_ct",
    "sample_rows", "sampled_and_intersample_error", "alternation_fraction",
    "sample_period_study", "plot_sample_period_study", "plot_intersample",
    # stability map
    "StabilityMap", "stability_map", "plot_stability_map", "boundary_agreement",
    # encoders and velocity estimates
    "EncoderRecord", "encoder_record", "estimate_velocities", "derive_velocity_filter",
    "plot_ramp_estimates", "plot_position_only",
    # Example 4.5-1b
    "uninitialised_first_torque", "qdot_variant_error",
    # digital PID
    "OUTER_PID", "tustin_comparison", "pid_difference_vs_transfer", "pid_frequency_response",
    # anti-windup
    "derive_antiwindup_pi", "example_452_cases", "plot_example_452",
    "outer_loop_box", "outer_loop_vertices", "realised_outer_loop", "PIDComputedTorque",
    "robot_windup_runs", "ROBOT_WINDUP", "settling_time", "plot_outer_loop_set", "plot_robot_windup",
    # dashboards
    "sampling_dashboard", "SAMPLING_CONTROLS", "encoder_dashboard", "encoder_controls",
    "position_only_dashboard", "POSITION_ONLY_CONTROLS", "bode_dashboard", "BODE_CONTROLS",
    "pi_antiwindup_dashboard", "PI_CONTROLS", "robot_windup_dashboard", "ROBOT_WINDUP_CONTROLS",
    # exercises
    "PROBLEM_4_5_1", "PROBLEM_4_5_2", "pd_gravity_digital",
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
                   dt=None, period=2.0, x0=None, arm=None, bound=1e6):
    """Digital PD computed torque (4.5.3) on the book's arm and path.

    Critically damped gains ``kp = omega_n^2``, ``kv = 2 omega_n`` (the
    book's 100 and 20 for ``omega_n = 10``), the zero-order-hold torque
    updated every ``Ts`` and the arm integrated with RK4 steps ``dt``
    (default :func:`default_step`).  ``velocity_filter`` (a
    :class:`ctlib.controllers.VelocityFilter`) makes it the position-only
    controller of Example 4.5-1b.  The arm starts at rest at ``q = 0``
    unless ``x0`` is given, so ``e_2(0) = 0.1`` rad.

    Returns
    -------
    ctlib.SimulationResult
    """
    arm = arm or book_arm()
    kp, kv = controllers.critical_gains(omega_n)
    ctl = controllers.digital_computed_torque(arm, kp, kv, velocity_filter=velocity_filter,
                                              inner_every=inner_every)
    dt = default_step(Ts) if dt is None else dt
    return simulate(arm, ctl, book_reference(period), t_final, dt=dt, Ts=Ts, x0=x0, bound=bound)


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


def sample_period_study(periods=(0.005, 0.02, 0.05, 0.1), t_final=10.0, dt=0.005, **kw):
    """Example 4.5-1a: one run of :func:`run_digital_ct` per sample period.

    The book's Runge-Kutta period is T_R = 5 ms for every run.

    Returns
    -------
    dict
        ``Ts -> SimulationResult``.
    """
    return {Ts: run_digital_ct(Ts, t_final=t_final, dt=dt, **kw) for Ts in periods}


def _ms(Ts):
    return f"{1000 * Ts:g} ms"


def plot_sample_period_study(results, axes=None, torque_joint=1):
    """Errors (cf. Figure 4.5.5) and one joint's torque (cf. Figure 4.5.6) for each Ts.

    ``axes``: array of shape (len(results), 2) -- left column errors, right
    column torque; made with :func:`ctlib.plots.new_figure` if None.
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


def stability_map(Ts=None, omega_n=None, t_final=10.0, zeta=1.0, max_step=0.005, bound=1e3):
    """Run digital PD computed torque over a grid of sample periods and gains.

    Each cell is one run of Example 4.5-1's arm and path with
    ``kp = omega_n^2``, ``kv = 2 zeta omega_n``, shaded by the worst error over
    the second half of the run (after the start-up transient).  A run stops
    as diverged when a state leaves ``bound`` (1000 rad or rad/s).

    Parameters
    ----------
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
    arm, ref = book_arm(), book_reference()
    worst = np.empty((Ts.size, omega_n.size))
    start = time.perf_counter()
    for i, T in enumerate(Ts):
        dt = default_step(T, max_step)
        for j, w in enumerate(omega_n):
            kp, kv = w ** 2, 2 * zeta * w
            res = simulate(arm, controllers.digital_computed_torque(arm, kp, kv), ref, t_final,
                           dt=dt, Ts=T, bound=bound)
            worst[i, j] = res.max_error(t_final / 2) if res.ok else math.inf
    return StabilityMap(Ts, omega_n, worst, time.perf_counter() - start, t_final, zeta)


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


def derive_velocity_filter():
    """The filtered derivative (4.5.7) as a transfer function, with sympy.

    ``v_k = nu v_{k-1} + g (q_k - q_{k-1})/T`` gives
    ``H(z) = g (1 - z^-1) / (T (1 - nu z^-1))``.  Putting ``z = exp(sT)``
    and expanding for small ``sT``::

        H = g/(1 - nu) * s * (1 - s T (1 + nu) / (2 (1 - nu)) + ...)

    i.e. a differentiator with gain ``g/(1 - nu)`` (the DC gain on a ramp)
    and a lag of ``T (1 + nu) / (2 (1 - nu))`` seconds.

    Returns
    -------
    dict
        ``symbols`` ``(nu, T, z, s, g)``; ``H``; ``gain`` (``g/(1 - nu)``);
        ``delay``; ``pole`` (``nu``); ``printed_gain`` (``g = 1``) and
        ``unit_g`` (the ``g`` giving gain 1).
    """
    import sympy as sp

    nu, T, g = sp.symbols("nu T g", positive=True)
    z, s = sp.symbols("z s")
    H = g * (1 - 1 / z) / (T * (1 - nu / z))
    H_s = sp.series(H.subs(z, sp.exp(s * T)), s, 0, 3).removeO()
    gain = sp.simplify(H_s.coeff(s, 1))
    delay = sp.simplify(-H_s.coeff(s, 2) / gain)
    pole = sp.solve(sp.denom(sp.together(H)), z)
    return {
        "symbols": (nu, T, z, s, g),
        "H": H,
        "gain": gain,
        "delay": delay,
        "pole": [p for p in pole if p != 0][0],
        "printed_gain": gain.subs(g, 1),
        "unit_g": sp.solve(sp.Eq(gain, 1), g)[0],
    }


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
def derive_antiwindup_pi():
    """Turn the anti-windup PI of Example 4.5-2 into difference equations with sympy.

    Writes the polynomials in the delay ``d = z^-1``: ``R = 1 - d``,
    ``S = k (1 + (-1 + T/T_I) d)`` (eq. (2)), ``A_0 = 1 - alpha d`` (eq. (4)),
    and reads (4.5.23) ``A_0 v = S e + (A_0 - R) u`` off term by term.

    Returns
    -------
    dict
        ``symbols`` ``(k, T, T_I, alpha, d, z)``; ``difference``: the
        coefficients of ``v_k`` = sum of terms, keyed ``"v[k-1]"``,
        ``"e[k]"``, ``"e[k-1]"``, ``"u[k-1]"``; ``delays``: which power of
        ``d`` each term has (1 means one sample old, so eq. (7)'s printed
        ``e_{k+1}``, ``u_{k+1}`` would be a power of -1, one sample in the
        future); ``unsaturated_is_eq3``: with ``u = v``, (4.5.23) is
        ``R v = S e`` again; ``K_z``: ``S/R`` with ``d = 1/z``;
        ``K_z_is_eq1``: it equals eq. (1), ``k (1 + (T/T_I)/(z - 1))``;
        ``position_form`` and ``velocity_form``: the difference equation at
        ``alpha = 1`` and ``alpha = 0``.
    """
    import sympy as sp

    k, T, T_I, alpha = sp.symbols("k T T_I alpha", positive=True)
    d, z = sp.symbols("d z")
    R = 1 - d
    S = k * (1 + (-1 + T / T_I) * d)
    A0 = 1 - alpha * d
    rhs_v = sp.expand(1 - A0)            # v_k = (1 - A0) v + S e + (A0 - R) u
    rhs_e = sp.expand(S)
    rhs_u = sp.expand(A0 - R)
    difference = {
        "v[k-1]": rhs_v.coeff(d, 1),
        "e[k]": rhs_e.coeff(d, 0),
        "e[k-1]": rhs_e.coeff(d, 1),
        "u[k-1]": rhs_u.coeff(d, 1),
    }
    delays = {"v": sp.Poly(rhs_v, d).monoms()[0][0], "u": sp.Poly(rhs_u, d).monoms()[0][0],
              "e": [m[0] for m in sp.Poly(rhs_e, d).monoms()]}
    v = sp.Symbol("v")
    unsat = sp.expand(A0 * v - (A0 - R) * v - R * v) == 0
    K_z = sp.simplify((S / R).subs(d, 1 / z))
    eq1 = k * (1 + (T / T_I) / (z - 1))
    return {
        "symbols": (k, T, T_I, alpha, d, z),
        "difference": difference,
        "delays": delays,
        "unsaturated_is_eq3": unsat,
        "K_z": K_z,
        "K_z_is_eq1": sp.simplify(K_z - eq1) == 0,
        "position_form": {key: c.subs(alpha, 1) for key, c in difference.items()},
        "velocity_form": {key: c.subs(alpha, 0) for key, c in difference.items()},
    }


def example_452_cases(u_limit=1.5, t_final=8.0):
    """The runs of Figure 4.5.10 and the deadbeat case.

    Returns
    -------
    dict
        label -> :class:`ctlib.digital.DCMotorPIResponse` for no limit,
        ``alpha = 1`` (no protection), ``alpha = 0.9`` (the book's) and
        ``alpha = 0`` (deadbeat, velocity form).
    """
    run = functools.partial(digital.simulate_dc_motor_pi, t_final=t_final, substeps=50)
    return {
        "no limit": run(),
        "limit, α = 1 (no protection)": run(u_limit=u_limit, alpha=1.0),
        "limit, α = 0.9": run(u_limit=u_limit, alpha=0.9),
        "limit, α = 0 (velocity form)": run(u_limit=u_limit, alpha=0.0),
    }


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


def outer_loop_box(model, q, qd, qdd_d, tau_max):
    """Limits on the outer-loop signal ``v`` implied by torque limits ``|tau_i| <= tau_max_i``.

    Computed torque applies ``tau = M(q)(qdd_d + v) + N(q, qd)``; inverted,
    ``v = M^-1 (tau - N) - qdd_d``.  The torque box maps to a parallelogram
    (a parallelotope for n joints) in v-space centred at
    ``c = -M^-1 N - qdd_d``; its per-joint extent is
    ``c_i +- sum_j |(M^-1)_ij| tau_max_j``.  This bounding box is the
    tightest set of per-joint limits that excludes no feasible ``v``.  At
    zero error the integrator output *is* ``v``, so these are also the
    limits on the integrator in steady state.

    Returns
    -------
    low, high : ndarray (n,)
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    lim = _limits_vector(tau_max, n)
    Minv = np.linalg.inv(model.M(q))
    c = -Minv @ model.N(q, qd) - np.asarray(qdd_d, dtype=float)
    half = np.abs(Minv) @ lim
    return c - half, c + half


def outer_loop_vertices(model, q, qd, qdd_d, tau_max):
    """Corners of the feasible set of ``v`` (see :func:`outer_loop_box`), in order around it.

    For two joints the four rows trace the parallelogram (close it by
    repeating the first row).  For n joints: all 2^n corners.
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    lim = _limits_vector(tau_max, n)
    if n == 2:
        signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
    else:
        signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * n, indexing="ij")).reshape(n, -1).T
    return np.array([realised_outer_loop(model, q, qd, qdd_d, s * lim) for s in signs])


def realised_outer_loop(model, q, qd, qdd_d, tau):
    """The outer-loop signal that torque ``tau`` actually realises: ``M^-1 (tau - N) - qdd_d``."""
    q = np.asarray(q, dtype=float)
    return np.linalg.solve(model.M(q), np.asarray(tau, dtype=float) - model.N(q, qd)) - np.asarray(qdd_d, dtype=float)


class PIDComputedTorque:
    """Digital PID computed torque with actuator limits and a choice of anti-windup.

    A plain-function controller for :func:`ctlib.simulate` (call it with
    ``Ts`` given: it is then evaluated once per sample, and keeps its
    integrator between calls).  At sample k, with ``w`` the integrator
    output (``w = ki eps``)::

        v_k   = kp e_k + kv e'_k + w_k
        tau_k = sat(M(q_k)(qdd_d_k + v_k) + N(q_k, qd_k))

    and the integrator update depends on ``scheme``:

    ``"none"``
        ``w_{k+1} = w_k + ki T e_k`` always: windup.
    ``"conditional"``
        the increment is skipped for a joint whose torque is saturated (the
        same rule as ``computed_torque(..., anti_windup=True)``).
    ``"mapped"``
        conditional integration, and before use ``w`` is clamped into the
        limits of :func:`outer_loop_box` (or ``box``): the integrator never
        asks for more than the motors could deliver at zero error.  This
        answers Problem 4.5-4's "limits on the integrator outputs given the
        motor torque limits".
    ``"observer"``
        the book's (4.5.23) applied in v-coordinates: with
        ``w_bar = v_bar - kp e - kv e'`` the integrator output that the
        saturated torque actually realised (:func:`realised_outer_loop`),
        ``w_{k+1} = alpha w_k + (1 - alpha) w_bar_k + ki T e_k``.

    Parameters
    ----------
    model : Arm
        The controller's model (M_hat, N_hat).
    kp, kv, ki : float
        Outer-loop gains.
    Ts : float
        Sample period (the integrator step).
    tau_max : float or array (n,)
        Torque limits; pass the same to ``simulate(..., tau_max=...)``.
    scheme : {"none", "conditional", "mapped", "observer"}
    alpha : float
        Observer pole for ``"observer"``.
    box : callable, optional
        ``box(model, q, qd, qdd_d, tau_max) -> (low, high)``; default
        :func:`outer_loop_box`.

    Attributes
    ----------
    log : list of (t, w (n,), saturated (n,))
    """

    SCHEMES = ("none", "conditional", "mapped", "observer")

    def __init__(self, model, kp, kv, ki, Ts, tau_max, scheme="mapped", alpha=0.9, box=None):
        if scheme not in self.SCHEMES:
            raise ValueError(f"scheme must be one of {self.SCHEMES}, not {scheme!r}")
        self.model, self.kp, self.kv, self.ki = model, float(kp), float(kv), float(ki)
        self.Ts = float(Ts)
        self.tau_max = _limits_vector(tau_max, model.n)
        self.scheme, self.alpha = scheme, float(alpha)
        self.box = box or outer_loop_box
        self.reset()

    def reset(self):
        """Zero the integrator and the log."""
        self.w = np.zeros(self.model.n)
        self.log = []
        self._t_last = -math.inf

    def __call__(self, t, q, qd, ref):
        if t <= self._t_last:                   # a new run started
            self.reset()
        self._t_last = t
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        e, ed = ref.q - q, ref.qd - qd
        if self.scheme == "mapped":
            low, high = self.box(self.model, q, qd, ref.qdd, self.tau_max)
            self.w = np.clip(self.w, low, high)
        M, N = self.model.M(q), self.model.N(q, qd)
        wanted = M @ (ref.qdd + self.kp * e + self.kv * ed + self.w) + N
        tau = np.clip(wanted, -self.tau_max, self.tau_max)
        saturated = np.abs(wanted) > self.tau_max
        step = self.ki * self.Ts * e
        if self.scheme in ("conditional", "mapped"):
            step = np.where(saturated, 0.0, step)
        if self.scheme == "observer":
            w_bar = np.linalg.solve(M, tau - N) - ref.qdd - self.kp * e - self.kv * ed
            self.w = self.alpha * self.w + (1 - self.alpha) * w_bar
        self.log.append((t, self.w.copy(), saturated))
        self.w = self.w + step
        return tau


#: The robot anti-windup case: Example 4.4-4's gains kp = 2500, kv = 100 (omega_n = 50)
#: with an integral gain ki = 20000 (closed-loop poles -67, -16.4 +- 5.4j), the book's
#: torque limits of +-35 N m, Ts = 5 ms, the arm starting at rest at q = 0.
ROBOT_WINDUP = {"kp": 2500.0, "kv": 100.0, "ki": 20000.0, "tau_max": 35.0, "Ts": 0.005,
                "t_final": 2.0}


def _builtin_pid(arm, kp, kv, ki, anti_windup):
    return controllers.Controller("computed_torque", kp, kv, ki, model=arm, digital=True,
                                  anti_windup=anti_windup,
                                  name="digital PID computed torque")


def robot_windup_runs(schemes=("PD only", "none", "conditional", "mapped"), **changes):
    """Digital PID computed torque under torque limits, one run per protection scheme.

    ``"PD only"`` (ki = 0), ``"none"`` and ``"conditional"`` run compiled
    (:class:`ctlib.controllers.Controller` with ``digital=True`` and
    ``anti_windup``); ``"mapped"`` and ``"observer"`` run the plain-function
    :class:`PIDComputedTorque` (slower: keep ``t_final`` short).
    Parameters default to :data:`ROBOT_WINDUP`; pass e.g. ``ki=40000.0``.

    Returns
    -------
    dict
        scheme -> SimulationResult
    """
    p = {**ROBOT_WINDUP, **changes}
    arm, ref = book_arm(), book_reference()
    out = {}
    for scheme in schemes:
        if scheme == "PD only":
            ctl = _builtin_pid(arm, p["kp"], p["kv"], 0.0, False)
        elif scheme in ("none", "conditional"):
            ctl = _builtin_pid(arm, p["kp"], p["kv"], p["ki"], scheme == "conditional")
        else:
            ctl = PIDComputedTorque(arm, p["kp"], p["kv"], p["ki"], p["Ts"], p["tau_max"], scheme,
                                    alpha=p.get("alpha", 0.9))
        out[scheme] = simulate(arm, ctl, ref, p["t_final"], dt=p["Ts"], Ts=p["Ts"],
                               tau_max=p["tau_max"], bound=1e4)
    return out


def plot_outer_loop_set(ax, model, q, qd, qdd_d, tau_max, v_wanted):
    """The feasible outer-loop set (parallelogram), its bounding box, a wanted and the realised v."""
    from matplotlib.patches import Rectangle

    corners = outer_loop_vertices(model, q, qd, qdd_d, tau_max)
    low, high = outer_loop_box(model, q, qd, qdd_d, tau_max)
    tau_wanted = model.M(q) @ (np.asarray(qdd_d, float) + v_wanted) + model.N(q, qd)
    lim = _limits_vector(tau_max, model.n)
    v_real = realised_outer_loop(model, q, qd, qdd_d, np.clip(tau_wanted, -lim, lim))
    ax.fill(corners[:, 0], corners[:, 1], alpha=0.3, color="tab:blue",
            label=f"v with |τ_i| <= {', '.join(f'{x:g}' for x in lim)} N m")
    ax.add_patch(Rectangle(low, *(high - low), fill=False, ls="--", color="tab:blue",
                           label="bounding box: per-joint limits"))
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
}


def sampling_dashboard(t_final=10.0):
    """Digital computed torque (4.5.3): sample period, gains and a slower inner loop.

    Shows both joints' errors between the samples (lines) and at them
    (dots), and the torques.  The text gives the eigenvalues of the
    linearised sampled error map and its stability limit, and the worst
    error seen at the samples and between them.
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

    def update(Ts=0.02, omega_n=10.0, inner_every=1):
        res = run_digital_ct(Ts, omega_n=omega_n, inner_every=int(inner_every), t_final=t_final,
                             bound=1e4)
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
        ax_e.set_title(f"Ts = {_ms(Ts)}, ωn = {omega_n:g} rad/s, inner loop every {int(inner_every)} "
                       "sample(s)", fontsize=9, color="black")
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


def position_only_dashboard(t_final=5.0):
    """Example 4.5-1b: computed torque from encoder positions only, with its options."""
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
        vf = controllers.VelocityFilter(nu=nu, unit_gain=bool(unit_gain),
                                        error_filter=velocity_error == "filter",
                                        initialise=bool(initialise),
                                        counts_per_rev=int(counts_per_rev) or None)
        res = run_digital_ct(Ts, velocity_filter=vf, t_final=t_final, bound=1e4)
        base = run_digital_ct(Ts, t_final=t_final)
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


def pi_antiwindup_dashboard(t_final=8.0):
    """Example 4.5-2: the DC motor under the anti-windup PI, with alpha and the limit."""
    fig, (ax_w, ax_u) = new_figure(2, 1, width=9.0, height_per_row=2.6)
    free = digital.simulate_dc_motor_pi(t_final=t_final, substeps=20)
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
        r = digital.simulate_dc_motor_pi(u_limit=limit, alpha=alpha, t_final=t_final, substeps=20)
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


def robot_windup_dashboard(t_final=2.0):
    """PID computed torque under torque limits: no protection vs conditional integration (compiled)."""
    fig, (ax1, ax2, ax_t) = new_figure(3, 1, width=9.0, height_per_row=2.3)
    schemes = ("PD only", "none", "conditional")
    styles = {"PD only": dict(color="0.5", ls=":"), "none": dict(color="tab:red"),
              "conditional": dict(color="tab:blue")}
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
        runs = robot_windup_runs(schemes, ki=ki, tau_max=tau_max, t_final=t_final)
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
    kw = dict(t_final=p["t_final"], dt=p["dt"], period=p["period"])
    return {
        "a": run_digital_ct(p["Ts"], velocity_filter=controllers.VelocityFilter(p["nu"]), **kw),
        "b": run_digital_ct(p["Ts"], velocity_filter=controllers.VelocityFilter(p["nu"], initialise=False), **kw),
        "c": run_digital_ct(p["Ts"], velocity_filter=controllers.VelocityFilter(p["nu"], error_filter=False), **kw),
    }


def check_4_5_1(result=None, xy=None, peak_torque_no_init=None, variant_max_error=None, show=True):
    """Problem 4.5-1: Example 4.5-1b with a 1 s period; the Cartesian path; parts (b) and (c).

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
    c = Checklist("Problem 4.5-1")
    p = PROBLEM_4_5_1
    runs = _problem_451_runs() if any(x is not None for x in (result, peak_torque_no_init,
                                                              variant_max_error)) else {}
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
                    "use ctlib.paths.sinusoid([0.1, 0.1], 1.0, [0, pi/2])")
            want = runs["a"].max_error(1.0)
            got = result.max_error(1.0) if t[-1] >= 1.0 else math.nan
            c.check(_close(got, want, 0.02),
                    f"(a) max |e| after 1 s = {want:.3g} rad, as expected",
                    f"(a) max |e| after 1 s is {got:.3g} rad, expected {want:.3g} rad: check the controller "
                    "(velocity_filter=VelocityFilter(nu=0.1)), dt = 5 ms and x0 = 0")
    if not _not_done(c, xy, "the (K, 2) array of end-effector positions"):
        xy = np.asarray(xy, dtype=float)
        if isinstance(result, SimulationResult) and xy.shape == (result.t.size, 2):
            arm = book_arm()
            truth = arm.fk(result.q)
            c.check(np.allclose(xy, truth, atol=1e-9),
                    "(a) xy is the end-effector position a1 cos q1 + a2 cos(q1+q2), a1 sin q1 + a2 sin(q1+q2)",
                    "(a) xy does not match the forward kinematics of result.q (use arm.fk(result.q))")
        else:
            c.check(False, "", f"(a) xy should have shape (len(result.t), 2), got {xy.shape}")
    if not _not_done(c, peak_torque_no_init, "the peak torque of part (b)"):
        want = runs["b"].peak_torque()
        c.check(_close(peak_torque_no_init, want, 0.01),
                f"(b) peak |tau| without initialisation = {want:.4g} N m",
                f"(b) expected a peak |tau| of {want:.4g} N m, got {peak_torque_no_init}: "
                "VelocityFilter(nu=0.1, initialise=False), and look at result.peak_torque()")
    if not _not_done(c, variant_max_error, "the error of part (c)"):
        want = runs["c"].max_error(2.0)
        c.check(_close(variant_max_error, want, 0.02),
                f"(c) max |e| after 2 s with the variant = {want:.3g} rad "
                f"({want / runs['a'].max_error(2.0):.0f} times part (a))",
                f"(c) expected max |e| after 2 s = {want:.3g} rad, got {variant_max_error}: "
                "VelocityFilter(nu=0.1, error_filter=False)")
    return c.done(show)


PROBLEM_4_5_2 = {"omega_n": (10.0, 25.0, 50.0), "periods": (0.001, 0.002, 0.005, 0.01, 0.02, 0.05),
                 "t_final": 10.0, "tolerance": 0.1}


def pd_gravity_digital(arm, kp, kv):
    """Digital PD-plus-gravity (4.4.49): ``tau_k = kv e'_k + kp e_k + G(q_k)``, held over each sample."""
    return controllers.Controller("pd_gravity", kp, kv, model=arm, digital=True,
                                  name="digital PD plus gravity")


def _pd_gravity_table():
    p = PROBLEM_4_5_2
    arm, ref = book_arm(), book_reference()
    table = {}
    for w in p["omega_n"]:
        kp, kv = controllers.critical_gains(w)
        for T in p["periods"]:
            res = simulate(arm, pd_gravity_digital(arm, kp, kv), ref, p["t_final"],
                           dt=min(T, 0.001), Ts=T, bound=1e4)
            table[w, T] = res.max_error(p["t_final"] / 2) if res.ok else math.inf
    return table


def _pd_gravity_prediction(omega_n):
    """min over the path of min(2/(kv lam), 2kv/kp), lam = largest eigenvalue of M^-1 (q2 in [-0.1, 0.1])."""
    arm = book_arm()
    kp, kv = controllers.critical_gains(omega_n)
    lam = max(float(np.max(1 / np.linalg.eigvalsh(arm.M([0.0, q2])))) for q2 in np.linspace(-0.1, 0.1, 21))
    return digital.largest_stable_period(kp * lam, kv * lam)


def check_4_5_2(largest_period=None, predicted=None, show=True):
    """Problem 4.5-2: digital PD-plus-gravity; the largest workable sample period per gain.

    Parameters
    ----------
    largest_period : dict
        omega_n -> the largest Ts in PROBLEM_4_5_2["periods"] for which the
        worst |e| over the second half of a 10 s run stays below 0.1 rad.
    predicted : dict
        omega_n -> the stability limit of the linearised sampled loop (s).
    """
    c = Checklist("Problem 4.5-2")
    p = PROBLEM_4_5_2
    if not _not_done(c, largest_period, "a dict {omega_n: largest Ts}"):
        if not isinstance(largest_period, dict):
            c.check(False, "", f"largest_period should be a dict {{10: ..., 25: ..., 50: ...}}, "
                    f"got {type(largest_period).__name__}")
        else:
            table = _pd_gravity_table()
            for w in p["omega_n"]:
                works = [T for T in p["periods"] if table[w, T] < p["tolerance"]]
                want = max(works) if works else None
                got = largest_period.get(w, largest_period.get(int(w)))
                ok = got is not None and want is not None and _close(got, want, 1e-6)
                fails = [T for T in p["periods"] if T > (want or 0)]
                nxt = (f"; at {_ms(min(fails))} the worst error is {table[w, min(fails)]:.3g} rad"
                       if fails else "")
                c.check(ok, f"ωn = {w:g}: largest workable Ts = {_ms(want)}{nxt}",
                        f"ωn = {w:g}: expected {_ms(want) if want else 'none'}, got {got!r} "
                        "(seconds, from the list of periods)")
    if not _not_done(c, predicted, "a dict {omega_n: predicted stability limit}"):
        if not isinstance(predicted, dict):
            c.check(False, "", f"predicted should be a dict, got {type(predicted).__name__}")
        else:
            for w in p["omega_n"]:
                want = _pd_gravity_prediction(w)
                got = predicted.get(w, predicted.get(int(w)))
                c.check(_close(got, want, 0.1),
                        f"ωn = {w:g}: linearised limit ≈ {_ms(round(want, 5))} (within 10 %)",
                        f"ωn = {w:g}: expected about {_ms(round(want, 5))}, got {got!r}. Hint: without M^-1 in "
                        "the law the loop gains are M^-1 kp and M^-1 kv; use the largest eigenvalue of "
                        "M^-1 on the path with ctlib.digital.largest_stable_period")
    return c.done(show)


def _random_states(rng, k=4):
    for _ in range(k):
        q = rng.uniform(-1.5, 1.5, 2)
        yield (q, rng.uniform(-2, 2, 2), q + rng.uniform(-0.2, 0.2, 2), rng.uniform(-2, 2, 2),
               rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2), rng.uniform(-3, 3, 2))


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
    c = Checklist("Problem 4.5-3")
    if _not_done(c, error_terms, "your function error_terms(...)"):
        return c.done(show)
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


@functools.lru_cache(maxsize=1)
def _mapped_reference_error():
    return robot_windup_runs(("mapped",))["mapped"].max_error(0.5)


def check_4_5_4(outer_loop_limits=None, max_error=None, show=True):
    """Problem 4.5-4: the limits on the outer loop that the torque limits imply; the protected run.

    Parameters
    ----------
    outer_loop_limits : callable
        ``outer_loop_limits(model, q, qd, qdd_d, tau_max) -> (low, high)``,
        the per-joint bounding box of all ``v`` whose computed torque
        ``M(q)(qdd_d + v) + N(q, qd)`` respects ``|tau_i| <= tau_max_i``.
    max_error : float
        The max |e| for t >= 0.5 s of ``robot_windup_runs(("mapped",))``
        with your limits in ``PIDComputedTorque(..., box=outer_loop_limits)``.
    """
    c = Checklist("Problem 4.5-4")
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
                want_low, want_high = outer_loop_box(arm, q, qd, qdd, lim)
                worst = max(worst, float(np.abs(low - want_low).max()), float(np.abs(high - want_high).max()))
            if raised is not None:
                c.check(False, "", f"your function raised {type(raised).__name__}: {raised}")
            else:
                c.check(worst < 1e-8, "the limits are the bounding box of M^-1 (tau - N) - qdd_d over the torque box",
                        f"the limits differ from the bounding box by up to {worst:.3g} rad/s^2: v = M^-1 (tau - N) "
                        "- qdd_d, and v_i is extreme when each tau_j sits at the limit with the sign of (M^-1)_ij")
    if not _not_done(c, max_error, "the max error of the protected run"):
        want = _mapped_reference_error()
        c.check(_close(max_error, want, 0.02), f"max |e| after 0.5 s with the mapped limits = {want:.3g} rad",
                f"expected max |e| after 0.5 s = {want:.3g} rad, got {max_error}")
    return c.done(show)
