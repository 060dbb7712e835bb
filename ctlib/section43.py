# ctlib/section43.py - the T_R choices of the digital-loop dashboard and the checks of notebook 4.3
"""The machinery of notebook ``4.3-simulation.ipynb`` that is not lesson content.

The lesson (the state equation (4.3.3)-(4.3.5), the Runge-Kutta step, the
digital loop of Figure 4.3.3, the sampled-loop analysis and the dashboards
around them) is written in the notebook.  This module holds:

* :func:`step_choices`, :func:`snap_step` and :func:`digital_loop_controls`:
  the Runge-Kutta steps T_R that divide the sample period T, and sliders
  whose T_R offers only those;
* :data:`FLEX`, :func:`check_4_3_1` and :func:`check_4_3_2`: the Problems'
  data and checks (contract of :mod:`ctlib.course.checks`).  A check compares
  the student's simulated trajectory with its own integration (scipy's
  ``solve_ivp``); a failing item gives a hint, never the expected value.
"""
from __future__ import annotations

import math

import numpy as np

from .course.checks import Checklist, not_done, register

__all__ = ["step_choices", "snap_step", "digital_loop_controls", "FLEX", "check_4_3_1", "check_4_3_2"]


def step_choices(T, largest=0.02, unit=1e-3):
    """Runge-Kutta steps T_R = j * unit <= largest that divide the sample period T (s), increasing.

    ``[T]`` when no multiple of ``unit`` divides T.

    >>> step_choices(0.1)
    [0.001, 0.002, 0.004, 0.005, 0.01, 0.02]
    """
    n_units = round(T / unit)
    if abs(T / unit - n_units) > 1e-9 * max(1.0, T / unit) or n_units < 1:
        return [float(T)]
    out = [round(j * unit, 12) for j in range(1, n_units + 1) if n_units % j == 0 and j * unit <= largest * (1 + 1e-12)]
    return out or [float(T)]


def snap_step(T, T_R):
    """T_R itself if it divides T, else the nearest step that does: a :func:`step_choices` entry or T / m."""
    m = round(T / T_R)
    if m >= 1 and abs(m * T_R - T) <= 1e-9 * T:
        return T_R
    best = min(step_choices(T), key=lambda s: abs(math.log(s / T_R)))
    m = max(1, m)                                # off the grid: the nearest T / m may be closer
    return T / m if abs(T / m - T_R) < abs(best - T_R) else best


def digital_loop_controls(T=0.1, T_R=0.005, kp=100.0, kv=20.0):
    """Sliders ``T``, ``T_R``, ``kp``, ``kv`` for :class:`ctlib.course.dashboards.Dashboard`.

    T_R offers only :func:`step_choices` of T; when T moves, its choices
    follow, and its value becomes the choice nearest the previous one.
    """
    import ipywidgets as w

    style, layout = {"description_width": "initial"}, w.Layout(width="420px")

    def options(period):
        return [(f"{1e3 * s:g} ms", s) for s in step_choices(period)]

    def nearest(period, step):
        return min(step_choices(period), key=lambda s: abs(math.log(s / step)))

    T_w = w.FloatSlider(value=T, min=0.005, max=0.15, step=0.005, readout_format=".3f", description="T (s)",
                        style=style, layout=layout)
    T_R_w = w.SelectionSlider(options=options(T), value=nearest(T, T_R), description="T_R", style=style,
                              layout=layout)
    kp_w = w.FloatSlider(value=kp, min=10.0, max=800.0, step=10.0, description="k_p (1/s²)", style=style,
                         layout=layout)
    kv_w = w.FloatSlider(value=kv, min=2.0, max=60.0, step=1.0, description="k_v (1/s)", style=style,
                         layout=layout)

    def follow(change):
        previous = T_R_w.value
        T_R_w.options = options(change["new"])
        T_R_w.value = nearest(change["new"], previous)

    T_w.observe(follow, names="value")
    return {"T": T_w, "T_R": T_R_w, "kp": kp_w, "kv": kv_w}


# --- the checks -------------------------------------------------------------------------------

def _peaks(t, y):
    """Times and heights of the local maxima of samples y(t), refined by a parabola through three samples."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    ym, y0, yp = y[i - 1], y[i], y[i + 1]
    denom = ym - 2 * y0 + yp
    shift = np.where(denom != 0, 0.5 * (ym - yp) / np.where(denom != 0, denom, 1.0), 0.0)
    dt = (t[i + 1] - t[i - 1]) / 2 if i.size else np.empty(0)
    return t[i] + shift * dt, y0 - 0.25 * (ym - yp) * shift


def _cycle(t, x1, n_peaks=4):
    """(amplitude, period, settled) from the last ``n_peaks`` maxima of x1 in the second half of the run."""
    half = len(t) // 2
    pt, py = _peaks(t[half:], x1[half:])
    pt, py = pt[-n_peaks:], py[-n_peaks:]
    if pt.size < 2:
        return float(np.abs(x1[half:]).max()), math.nan, False
    settled = bool(np.ptp(py) <= 2e-3 * abs(py.mean()))
    return float(py.mean()), float(np.diff(pt).mean()), settled


#: Our parameters for Problem 4.3-1 (the book's are not in Chapter 4): motor and load
#: inertias (kg m^2), shaft stiffness (N m/rad) and damping (N m s/rad), step torque (N m).
FLEX = dict(J_m=0.1, J_L=0.4, k=10.0, b=0.05, u=1.0)


def _times(c, t, x, n_states, t_min, label=""):
    """The answer as float arrays (t, x), or None after recording what is wrong with its shape."""
    try:
        t, x = np.asarray(t, dtype=float).ravel(), np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        c.check(False, "", f"t and x must be arrays of numbers (t of shape (K,), x of shape (K, {n_states}))")
        return None
    if x.ndim != 2 or x.shape[0] != t.size or x.shape[1] != n_states:
        c.check(False, "", f"x must have one row per time and {n_states} columns: shape ({t.size}, {n_states}), "
                f"got {x.shape}")
        return None
    if not np.all(np.isfinite(x)):
        c.check(False, "", "x contains inf or NaN: the simulation blew up (is the step too long, a sign wrong?)")
        return None
    if not c.check(t.size > 2 and abs(t[0]) < 1e-12 and t[-1] >= t_min and np.all(np.diff(t) > 0),
                   f"{label}the run covers 0 to {t[-1]:g} s",
                   f"{label}start at t = 0, keep t increasing and run at least {t_min:g} s "
                   f"(got {t[0]:g} to {t[-1]:g} s)"):
        return None
    return t, x


def _reference(rhs, x0, t):
    """An independent integration of x' = rhs(t, x) on the times t (scipy's DOP853, tight tolerances)."""
    from scipy.integrate import solve_ivp

    return solve_ivp(rhs, (0.0, float(t[-1])), np.asarray(x0, float), method="DOP853", t_eval=t, rtol=1e-10,
                     atol=1e-11).y.T


def _frequency(t, y):
    """Mean angular frequency (rad/s) of an oscillation, from the spacing of its maxima (NaN if < 2)."""
    pt, _ = _peaks(t, y)
    return float(2 * math.pi / np.diff(pt).mean()) if pt.size >= 2 else math.nan


@register("4.3-1")
def check_4_3_1(t, x, params=None, show=True):
    """Problem 4.3-1: the simulated step response of the flexible coupling.

    Parameters
    ----------
    t : array_like (K,)
        Times (s), increasing from 0, covering at least 2 s.
    x : array_like (K, 4)
        [theta_m, theta_L, theta_m', theta_L'] (rad, rad/s) for the
        parameters ``params`` (default :data:`FLEX`): the torque u applied
        as a step at t = 0, everything at rest before.
    """
    title = "Problem 4.3-1"
    if not_done(title, t, x, what="the times t_flex and states x_flex of your run", show=show):
        return None
    c = Checklist(title)
    p = dict(FLEX if params is None else params)
    answer = _times(c, t, x, 4, 2.0)
    if answer is None:
        return c.done(show)
    t, x = answer
    J_m, J_L, k, b, u = (p[name] for name in ("J_m", "J_L", "k", "b", "u"))

    def rhs(_, s):
        torque = k * (s[0] - s[1]) + b * (s[2] - s[3])        # what the shaft transmits
        return [s[2], s[3], (u - torque) / J_m, torque / J_L]

    ref = _reference(rhs, np.zeros(4), t)
    J = J_m + J_L
    mean, mean_ref = (J_m * x[:, 0] + J_L * x[:, 1]) / J, (J_m * ref[:, 0] + J_L * ref[:, 1]) / J
    twist, twist_ref = x[:, 0] - x[:, 1], ref[:, 0] - ref[:, 1]
    scale = float(np.abs(ref[:, :2]).max())
    err_mean = float(np.abs(mean - mean_ref).max())
    c.check(err_mean <= 1e-4 * scale, "the motion of the shaft as a whole, (J_m theta_m + J_L theta_L)/(J_m + J_L), "
            "is right", f"the motion of the shaft as a whole, (J_m theta_m + J_L theta_L)/(J_m + J_L), is off by up "
            f"to {err_mean:.3g} rad: adding the two equations, the shaft terms cancel and "
            "J_m theta_m'' + J_L theta_L'' = u -- check the inertias and the input")
    err_twist = float(np.abs(twist - twist_ref).max())
    twist_scale = float(np.abs(twist_ref).max())
    ok = err_twist <= 1e-3 * twist_scale
    hint = ""
    if not ok:
        w, w_ref = _frequency(t, twist), _frequency(t, twist_ref)
        if np.mean(twist) * np.mean(twist_ref) < 0:
            hint = ": the load runs ahead of the motor -- check the signs of the coupling terms"
        elif not math.isfinite(w):
            hint = ": your twist does not oscillate -- the coupling k (theta_m - theta_L) acts on both inertias"
        elif abs(w - w_ref) > 0.02 * w_ref:
            hint = (f": your twist rings at {w:.3g} rad/s -- compare with the damped frequency the transfer "
                    "function above predicts, and check k and the inertias")
        elif err_twist > 0.1 * twist_scale:
            hint = ": the frequency is right but the size is not -- check the damping b and the input u"
        else:
            hint = ": close -- is the Runge-Kutta step short enough (try halving it)?"
    c.check(ok, f"the shaft twist theta_m - theta_L is right (max error {err_twist:.1e} rad)",
            f"the shaft twist theta_m - theta_L is off by up to {err_twist:.3g} rad{hint}")
    verr = float(np.abs(x[:, 2:] - ref[:, 2:]).max())
    c.check(verr <= 1e-3 * float(np.abs(ref[:, 2:]).max()), "the velocities match",
            f"the velocities are off by up to {verr:.3g} rad/s: the last two columns are theta_m', theta_L'")
    return c.done(show)


@register("4.3-2")
def check_4_3_2(runs, cycle=None, show=True):
    """Problem 4.3-2: simulated Van der Pol runs and the limit cycle measured on them.

    Parameters
    ----------
    runs : dict
        ``{0.1: (t, x), 0.8: (t, x)}``: times (s, from 0) and states (K, 2)
        of your simulations from x(0) = (0.1, 0.1).
    cycle : dict or None
        ``{0.1: (amplitude, period), 0.8: (amplitude, period)}``: the
        largest x1 on the settled cycle and its period (s), measured on
        your runs.
    """
    title = "Problem 4.3-2"
    if not_done(title, runs, cycle, what="your runs and the cycle measured on them", show=show):
        return None
    c = Checklist(title)
    if not isinstance(runs, dict) or not all(a in runs for a in (0.1, 0.8)):
        c.check(False, "", "runs must be a dict {0.1: (t, x), 0.8: (t, x)}")
        return c.done(show)
    if not isinstance(cycle, dict) or not all(a in cycle for a in (0.1, 0.8)):
        c.check(False, "", "cycle must be a dict {0.1: (amplitude, period), 0.8: (amplitude, period)}")
        return c.done(show)
    for alpha in (0.1, 0.8):
        try:
            t, x = runs[alpha]
        except (TypeError, ValueError):
            c.check(False, "", f"alpha = {alpha}: give the run as a pair (t, x)")
            continue
        answer = _times(c, t, x, 2, 10.0, f"alpha = {alpha}: ")
        if answer is None:
            continue
        t, x = answer
        if not c.check(np.allclose(x[0], (0.1, 0.1), atol=1e-12), f"alpha = {alpha}: starts at (0.1, 0.1)",
                       f"alpha = {alpha}: the run must start at x(0) = (0.1, 0.1), got {tuple(x[0])}"):
            continue
        every = np.unique(np.linspace(0, t.size - 1, min(t.size, 2001)).round().astype(int))
        t_c, x_c = t[every], x[every]                        # compared at up to 2001 of the times
        ref = _reference(lambda _, s, a=alpha: [s[1], -a * (s[0] ** 2 - 1.0) * s[1] - s[0]], x[0], t_c)
        err = float(np.abs(x_c - ref).max())
        ok = err <= 1e-2
        hint = ""
        if not ok:
            other = 0.8 if alpha == 0.1 else 0.1
            ref_other = _reference(lambda _, s, a=other: [s[1], -a * (s[0] ** 2 - 1.0) * s[1] - s[0]], x[0], t_c)
            if np.abs(x_c - ref_other).max() <= 1e-2:
                hint = f" -- it looks like the run for alpha = {other}: check which run goes where"
            elif np.abs(x[len(t) // 2:, 0]).max() < 0.5:
                hint = (" -- your oscillation dies out: the term -alpha (x1^2 - 1) x2 must pump energy in "
                        "while |x1| < 1; check its sign")
            elif err < 0.5:
                hint = " -- close: is the Runge-Kutta step short enough (try halving it)?"
            else:
                hint = " -- compare your right-hand side term by term with the state equation"
        if not c.check(ok, f"alpha = {alpha}: the run agrees with an independent integration (max error {err:.1e})",
                       f"alpha = {alpha}: the run differs from an independent integration by up to {err:.3g}{hint}"):
            continue
        settled = _cycle(t_c, ref[:, 0])[2]
        amp, per, _ = _cycle(t, x[:, 0])                    # measured on the student's own run
        if not c.check(settled, f"alpha = {alpha}: the run is long enough for the cycle to settle",
                       f"alpha = {alpha}: at t = {t[-1]:g} s the oscillation is still growing -- run longer "
                       "(the amplitude grows roughly like e^(alpha t / 2) at first)"):
            continue
        try:
            got_amp, got_per = (float(v) for v in cycle[alpha])
        except (TypeError, ValueError):
            c.check(False, "", f"alpha = {alpha}: give the cycle as a pair (amplitude, period)")
            continue
        c.check(abs(got_amp - amp) <= 5e-3 * amp, f"alpha = {alpha}: amplitude {got_amp:.4g} measured right",
                f"alpha = {alpha}: the amplitude {got_amp:.4g} is not the largest x1 on the settled cycle of your "
                "run -- take the peaks of x1 over the last few periods")
        hint = ""
        if abs(got_per * per - 2 * math.pi) < 0.02 * 2 * math.pi and abs(got_per - per) > 5e-3 * per:
            hint = " -- that looks like an angular frequency in rad/s; a period is a time"
        elif alpha == 0.8 and abs(got_per - 2 * math.pi) < 1e-3:
            hint = " -- 2 pi is the period for small alpha only; measure the time between peaks of your run"
        c.check(abs(got_per - per) <= 5e-3 * per, f"alpha = {alpha}: period {got_per:.4g} s measured right",
                f"alpha = {alpha}: the period {got_per:.4g} s does not match the spacing of the peaks of x1 in "
                f"your run{hint}")
    return c.done(show)
