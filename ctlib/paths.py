# paths.py - desired trajectories q_d(t) for Section 4.2 (interpolation, LFPB, minimum time, Cartesian paths).
"""Path generation (Section 4.2).

Every path is a callable object with

``n``
    number of joints (or Cartesian coordinates);
``t_initial``, ``t_final``
    the time interval on which the path is defined (``-math.inf`` and
    ``math.inf`` for periodic paths);
``path(t) -> (q, qd, qdd)``
    position, velocity and acceleration.  For an array ``t`` each has shape
    ``t.shape + (n,)``, for a scalar ``t`` shape ``(n,)``.  Evaluation is
    vectorised: there is no Python loop over the time samples.  (The arrays
    are transposed views of joint-major results, so they are not
    C-contiguous; use ``np.ascontiguousarray`` where that matters.)

Via-point positions given as scalars (shape ``(K,)``) mean one joint, n = 1.

Outside [t_initial, t_final] a path *coasts* from its boundary state: the
velocity keeps its boundary value, the acceleration is zero and the position
integrates the velocity, q(t) = q(t_f) + qd(t_f) (t - t_f) (likewise before
t_initial).  With zero end velocity - the usual rest-to-rest case - this holds
the end position at rest.  With a nonzero end velocity it keeps qd = dq/dt
true everywhere, which a reference for a tracking controller needs; simply
freezing q while reporting qd != 0 would not be a trajectory at all.

Contents
    :func:`cubic` (4.2.3)-(4.2.7), :func:`quintic` (Problem 4.2-4),
    :func:`lfpb` and :func:`lfpb_coefficients` (4.2.8)-(4.2.9),
    :func:`minimum_time` (4.2.10)-(4.2.11) and Problem 4.2-1,
    :func:`sinusoid`, :func:`constant`, :func:`circle` (Example 4.2-1) and
    :func:`joint_space` (Cartesian path -> joint path through the inverse
    kinematics).  The coefficient formulas :func:`cubic_coefficients`,
    :func:`quintic_coefficients` and :func:`lfpb_coefficients` are plain
    arithmetic, so they also accept sympy symbols.
"""
import math
from collections import namedtuple

import numpy as np

from .kinematics import (_unreachable, two_link_ik, two_link_jacobian,
                         two_link_jdot_qdot)

__all__ = [
    "DesiredPath",
    "cubic",
    "cubic_coefficients",
    "quintic",
    "quintic_coefficients",
    "lfpb",
    "lfpb_coefficients",
    "LFPBCoefficients",
    "minimum_time",
    "sinusoid",
    "constant",
    "circle",
    "joint_space",
]


# ---------------------------------------------------------------------------
# The path object
# ---------------------------------------------------------------------------

class DesiredPath:
    """Base class of all paths: attributes ``n``, ``t_initial``, ``t_final`` and ``__call__``.

    Subclasses implement ``_evaluate(t)`` for a 1-D array ``t`` inside
    [t_initial, t_final], returning three arrays of shape ``(n, len(t))``:
    joint-major, so that NumPy's inner loops run along the long time axis
    (an ``(M, 2)`` layout makes every operation loop over pairs, about ten
    times slower).  ``__call__`` handles the coasting outside the interval
    and returns the transposes, of shape ``t.shape + (n,)``; for a 1-D ``t``
    these are views, not copies.
    """

    def __init__(self, n, t_initial=-math.inf, t_final=math.inf):
        self.n = int(n)
        self.t_initial = float(t_initial)
        self.t_final = float(t_final)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        inside = np.clip(flat, self.t_initial, self.t_final)
        q, qd, qdd = self._evaluate(inside)          # each (n, M)
        dt = flat - inside
        if np.any(dt != 0):                    # coast outside [t_initial, t_final]
            q = q + qd * dt
            qdd = np.where(dt != 0, 0.0, qdd)
        shape = t.shape + (self.n,)
        return q.T.reshape(shape), qd.T.reshape(shape), qdd.T.reshape(shape)

    def _evaluate(self, t):
        raise NotImplementedError

    def __repr__(self):
        return (f"<{type(self).__name__} n={self.n}, "
                f"t in [{self.t_initial:g}, {self.t_final:g}]>")


def _via_points(times, *columns, names):
    """Check via-point data; return times (K,) and each column as (K, n)."""
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 2:
        raise ValueError(f"times must be a 1-D sequence of at least 2 via times, got shape {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ValueError("via times must be finite")
    steps = np.diff(times)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(f"via times must increase strictly: times[{k}] = {times[k]:g}, "
                         f"times[{k + 1}] = {times[k + 1]:g}")
    out = []
    shape = None
    for name, col in zip(names, columns):
        col = np.asarray(col, dtype=float)
        if col.ndim == 1:
            col = col[:, None]
        if col.ndim != 2 or col.shape[0] != times.size:
            raise ValueError(f"{name} must have shape (K,) or (K, n) with K = {times.size} "
                             f"via points, got {np.shape(columns[len(out)])}")
        if shape is not None and col.shape != shape:
            raise ValueError(f"{name} has shape {col.shape}, but {names[0]} has {shape}")
        if not np.all(np.isfinite(col)):
            raise ValueError(f"{name} must be finite")
        shape = col.shape
        out.append(col)
    return (times, *out)


# ---------------------------------------------------------------------------
# Polynomial interpolation: cubic (4.2.3)-(4.2.7) and quintic (Problem 4.2-4)
# ---------------------------------------------------------------------------

def _numbers_only(who, *args):
    """Refuse sympy expressions: solving these conditions symbolically is the lesson itself."""
    if any(hasattr(a, "free_symbols") for a in args):
        raise TypeError(f"{who} takes numbers (floats or arrays), not sympy expressions: the symbolic "
                        "solution is derived in notebook 4.2 (and asked for in Problems 4.2-2 and 4.2-4)")


def cubic_coefficients(T, q0, q1, qd0, qd1):
    """Coefficients a, b, c, d of the cubic (4.2.3) on one interval of length T, (4.2.7).

    They solve (4.2.6): q(0) = q0, q'(0) = qd0, q(T) = q1, q'(T) = qd1 for
    q(tau) = a + b tau + c tau^2 + d tau^3, tau = t - t_k.  Works on floats
    and arrays (one interval per element); sympy expressions are refused,
    because the symbolic solution is the notebook's derivation.

    Notes
    -----
    Our copy of (4.2.7) reads d = (2[q0 - q1] - T[qd0 + qd1]) / T^3.  Solving
    (4.2.6) gives a plus sign in front of T.  The two agree only when
    qd0 + qd1 = 0 (e.g. rest-to-rest); with nonzero via velocities the
    d of our copy misses the end point q(T) = q1 (see
    ``test_printed_cubic_d_misses_the_end_point`` in tests/test_paths.py).
    """
    _numbers_only("cubic_coefficients", T, q0, q1, qd0, qd1)
    a = q0
    b = qd0
    c = (3 * (q1 - q0) - T * (2 * qd0 + qd1)) / T**2
    d = (2 * (q0 - q1) + T * (qd0 + qd1)) / T**3     # "+ T": our copy reads "- T" (see Notes)
    return a, b, c, d


def quintic_coefficients(T, q0, q1, qd0, qd1, qdd0, qdd1):
    """Coefficients c0..c5 of the quintic matching q, q', q'' at both ends (Problem 4.2-4).

    q(tau) = c0 + c1 tau + ... + c5 tau^5 on [0, T] with q, q', q'' equal to
    (q0, qd0, qdd0) at tau = 0 and (q1, qd1, qdd1) at tau = T.  Solving the
    6 x 6 analogue of (4.2.6) (done with sympy in the tests) gives the
    formulas below, with h = q1 - q0.  Works on floats and arrays; sympy
    expressions are refused (the symbolic solution is Problem 4.2-4).
    """
    _numbers_only("quintic_coefficients", T, q0, q1, qd0, qd1, qdd0, qdd1)
    h = q1 - q0
    c0 = q0
    c1 = qd0
    c2 = qdd0 / 2
    c3 = (20 * h - (8 * qd1 + 12 * qd0) * T - (3 * qdd0 - qdd1) * T**2) / (2 * T**3)
    c4 = (-30 * h + (14 * qd1 + 16 * qd0) * T + (3 * qdd0 - 2 * qdd1) * T**2) / (2 * T**4)
    c5 = (12 * h - 6 * (qd1 + qd0) * T + (qdd1 - qdd0) * T**2) / (2 * T**5)
    return c0, c1, c2, c3, c4, c5


class PiecewisePolynomialPath(DesiredPath):
    """Piecewise polynomial in local time tau = t - breaks[p] on each piece [breaks[p], breaks[p+1]].

    All the via-point paths (cubic, quintic, LFPB, minimum time) are
    evaluated by this one fast routine.

    Parameters
    ----------
    breaks : ndarray, shape (P + 1,)
        Piece boundaries, increasing.
    coeffs : ndarray, shape (P, degree + 1, n)
        ``coeffs[p, j]`` multiplies tau^j on piece p.
    times : ndarray, optional
        The via times the path was built from (default: ``breaks``).
    """

    def __init__(self, breaks, coeffs, times=None):
        super().__init__(coeffs.shape[2], breaks[0], breaks[-1])
        self.breaks = breaks
        self.coeffs = coeffs
        self.times = breaks if times is None else times
        self._by_power = np.ascontiguousarray(coeffs.transpose(1, 2, 0))   # (degree + 1, n, P)

    def _evaluate(self, t):
        p = np.searchsorted(self.breaks, t, side="right") - 1
        np.clip(p, 0, self.breaks.size - 2, out=p)
        tau = t - np.take(self.breaks, p)
        c = np.take(self._by_power, p, axis=-1)       # (degree + 1, n, M); np.take is faster than [..., p]
        # Horner's rule for the polynomial and its first two derivatives at once
        # (in place, to avoid allocating a new array for every step).
        q, d1, d2 = c[-1].copy(), np.zeros_like(c[0]), np.zeros_like(c[0])
        for j in range(c.shape[0] - 2, -1, -1):
            d2 *= tau
            d2 += d1                                   # q'' / 2
            d1 *= tau
            d1 += q                                    # q'
            q *= tau
            q += c[j]                                  # q
        d2 *= 2.0
        return q, d1, d2


def _quadratic_pieces(evaluate, breaks):
    """Coefficients, in powers of t - breaks[p], of a path that is quadratic on every piece.

    ``evaluate(t)`` is a readable (slower) evaluator of the path; it is called
    once, at the midpoint m of each piece, and the Taylor series about m is
    moved back to the start s of the piece (exact for quadratics):
    q(s) = q(m) - q'(m) h + q''(m) h^2 / 2, q'(s) = q'(m) - q''(m) h, h = m - s.
    """
    mid = (breaks[:-1] + breaks[1:]) / 2
    h = (mid - breaks[:-1])[:, None]
    q, qd, qdd = evaluate(mid)
    return np.stack([q - qd * h + qdd * h**2 / 2, qd - qdd * h, qdd / 2], axis=1)


def cubic(times, q, qd):
    """Cubic via-point interpolation (4.2.3)-(4.2.7).

    On each interval [t_k, t_{k+1}] a cubic in tau = t - t_k matches the
    tabulated positions and velocities at both ends (boundary conditions
    (4.2.2)), so q and q' are continuous and q'' is piecewise linear (4.2.5).
    The intervals need not be equal: T = t_{k+1} - t_k is taken per interval.

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing via times t_0 < ... < t_{K-1}.
    q, qd : array_like, shape (K,) or (K, n)
        Via positions and velocities.

    Returns
    -------
    PiecewisePolynomialPath
        ``coeffs[k]`` holds (a, b, c, d) of (4.2.7) for interval k;
        ``times`` the via times.

    Examples
    --------
    >>> path = cubic([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0])
    >>> q, qd, qdd = path(0.5)
    >>> float(q[0]), float(qd[0])
    (0.5, 1.5)
    """
    times, q, qd = _via_points(times, q, qd, names=("q", "qd"))
    T = np.diff(times)[:, None]
    coeffs = np.stack(cubic_coefficients(T, q[:-1], q[1:], qd[:-1], qd[1:]), axis=1)
    return PiecewisePolynomialPath(times, coeffs)


def quintic(times, q, qd, qdd):
    """Quintic via-point interpolation matching accelerations too (Problem 4.2-4).

    Like :func:`cubic`, but each interval is a fifth-order polynomial that
    also matches the tabulated accelerations, so q, q' and q'' are all
    continuous at the via points.

    Parameters
    ----------
    times : array_like, shape (K,)
    q, qd, qdd : array_like, shape (K,) or (K, n)

    Returns
    -------
    PiecewisePolynomialPath
    """
    times, q, qd, qdd = _via_points(times, q, qd, qdd, names=("q", "qd", "qdd"))
    T = np.diff(times)[:, None]
    coeffs = np.stack(quintic_coefficients(T, q[:-1], q[1:], qd[:-1], qd[1:],
                                           qdd[:-1], qdd[1:]), axis=1)
    return PiecewisePolynomialPath(times, coeffs)


# ---------------------------------------------------------------------------
# Linear function with parabolic blends (4.2.8)-(4.2.9)
# ---------------------------------------------------------------------------

LFPBCoefficients = namedtuple("LFPBCoefficients", "a b c d e f g v t_blend")
LFPBCoefficients.__doc__ = """Coefficients of one LFPB interval (4.2.8), with its velocity v and blend time."""


def lfpb_coefficients(t_k, t_k1, q_k, q_k1, qd_k=0.0, qd_k1=0.0, *,
                      t_blend=None, velocity=None, check=True):
    """The seven coefficients a..g of one LFPB interval (4.2.8), for any start time t_k.

    On [t_k, t_{k+1}], with blend time t_b at both ends,

    - first blend:  q = a + b (t - t_k) + c (t - t_k)^2,            t_k <= t < t_k + t_b
    - linear part:  q = d + v t,                                    (absolute time t)
    - last blend:   q = e + f (t - t_{k+1}) + g (t - t_{k+1})^2,    t_{k+1} - t_b <= t <= t_{k+1}

    The boundary conditions (4.2.2) and continuity of q and q' at both blend
    points give, with T = t_{k+1} - t_k,

    a = q_k, b = qd_k, c = (v - qd_k) / (2 t_b),
    d = [q_k + q_{k+1} + t_b (qd_k - qd_{k+1}) / 2 - v (t_k + t_{k+1})] / 2,
    e = q_{k+1}, f = qd_{k+1}, g = (qd_{k+1} - v) / (2 t_b),

    together with the consistency condition that ties v and t_b,

    v (T - t_b) = q_{k+1} - q_k - t_b (qd_k + qd_{k+1}) / 2.

    Give exactly one of ``t_blend`` or ``velocity``; the other follows from
    the consistency condition, t_b = (v T - (q_{k+1} - q_k)) / (v - (qd_k + qd_{k+1}) / 2).

    Parameters
    ----------
    t_k, t_k1 : float
        Interval start and end time.
    q_k, q_k1, qd_k, qd_k1 : float or array_like
        Positions and velocities at the two via points (arrays: one per joint).
    t_blend, velocity : float or array_like, optional
        Blend time t_b (0 < t_b <= T/2) or linear-segment velocity v.
    check : bool
        Check feasibility (numbers only).  Pass ``False`` for sympy symbols.

    Returns
    -------
    LFPBCoefficients
        ``(a, b, c, d, e, f, g, v, t_blend)``.

    Raises
    ------
    ValueError
        If ``check`` and the interval is infeasible (see :func:`lfpb`).

    Notes
    -----
    Comparison with the printed (4.2.9).  a, b, c, e, f are as printed.  The
    printed d = (q_k + q_{k+1} - v t_{k+1}) / 2 and
    g = (v t_{k+1} + q_k - q_{k+1} + 2 t_b [qd_{k+1} - v]) / (2 t_b^2) differ
    from the ones above (with v and t_b consistent) by

    d_printed - d = (2 v t_k - t_b (qd_k - qd_{k+1})) / 4,
    g_printed - g = (d_printed - d) / t_b^2,

    so both hold exactly when 2 v t_k = t_b (qd_k - qd_{k+1}); in practice
    when t_k = 0 and qd_k = qd_{k+1} (for instance a rest-to-rest move that
    starts at t = 0, Figure 4.2.4).  The printed d is the line through the
    interval midpoint with time measured from t_k = 0 and equal end
    velocities; the printed g is what position continuity at the last blend
    gives once that d is used.  A general via sequence needs the formulas
    above; ``tests/test_paths.py`` checks both claims with sympy.
    """
    T = t_k1 - t_k
    dq = q_k1 - q_k
    mean_qd = (qd_k + qd_k1) / 2
    if (t_blend is None) == (velocity is None):
        raise ValueError("give exactly one of t_blend or velocity")
    if check:
        t_blend, velocity = _lfpb_solve(T, dq, qd_k, qd_k1, t_blend, velocity, "")
    elif t_blend is None:
        t_blend = (velocity * T - dq) / (velocity - mean_qd)
    if velocity is None:
        velocity = (dq - t_blend * mean_qd) / (T - t_blend)
    tb, v = t_blend, velocity
    a, b, c = q_k, qd_k, (v - qd_k) / (2 * tb)
    d = (q_k + q_k1 + tb * (qd_k - qd_k1) / 2 - v * (t_k + t_k1)) / 2
    e, f, g = q_k1, qd_k1, (qd_k1 - v) / (2 * tb)
    return LFPBCoefficients(a, b, c, d, e, f, g, v, tb)


def _lfpb_solve(T, dq, qd0, qd1, t_blend, velocity, label):
    """Numeric t_b and v for LFPB intervals (arrays broadcast); raise ValueError if infeasible.

    ``t_blend`` and ``velocity`` may hold NaN where the other one is given.
    ``label(i)`` names the offending (flattened) entry i in messages.
    """
    T, dq, qd0, qd1 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (T, dq, qd0, qd1)))
    nan = np.full(T.shape, np.nan)
    tb = nan if t_blend is None else np.broadcast_to(np.asarray(t_blend, dtype=float), T.shape)
    v = nan if velocity is None else np.broadcast_to(np.asarray(velocity, dtype=float), T.shape)
    mean_qd = (qd0 + qd1) / 2

    def fail(mask, message):
        """Raise for the first True entry of mask; message(r) builds the text, r(x) reads entry i of x."""
        if np.any(mask):
            i = int(np.flatnonzero(np.ravel(mask))[0])
            r = lambda x: float(np.ravel(np.broadcast_to(x, T.shape))[i])   # noqa: E731
            raise ValueError((label(i) if label else "") + message(r))

    fail(~(T > 0), lambda r: f"the interval must have positive length, got T = {r(T):.6g}")
    given_tb, given_v = ~np.isnan(tb), ~np.isnan(v)
    fail(given_tb == given_v, lambda r: "give exactly one of t_blend or velocity "
                                        "(the other follows from the consistency condition)")

    # Velocity given: the consistency condition v (T - t_b) = dq - t_b mean_qd fixes t_b.
    speed = np.abs(np.nan_to_num(v)) + np.abs(mean_qd) + np.abs(dq) / T      # a velocity scale
    degenerate = given_v & (np.abs(v - mean_qd) <= 1e-12 * speed)
    # v = qd0 = qd1 = dq / T: a straight line, the same for every t_b; take t_b = T/2.
    straight = degenerate & (np.abs(qd1 - qd0) <= 1e-12 * speed) & (np.abs(v - dq / T) <= 1e-12 * speed)
    with np.errstate(divide="ignore", invalid="ignore"):
        tb_from_v = np.where(straight, T / 2, (v * T - dq) / (v - mean_qd))
    lo, hi = dq / T, 2 * dq / T - mean_qd      # t_b runs from 0 to T/2 as v runs from lo to hi

    def unreachable(r):
        text = f"velocity v = {r(v):.6g} cannot be reached in this interval (T = {r(T):.6g}): "
        if r(degenerate):
            return text + ("it equals the mean of the end velocities, which leaves the blend "
                           "time undetermined; give t_blend instead")
        return text + (f"it needs blend time t_b = {r(tb_from_v):.6g}, outside (0, T/2]; reachable "
                       f"velocities lie between {r(lo):.6g} (excluded) and {r(hi):.6g} (included)")

    fail(given_v & ((degenerate & ~straight) | ~(tb_from_v > 0) | (2 * tb_from_v > T * (1 + 1e-12))),
         unreachable)
    tb = np.where(given_v, tb_from_v, tb)

    # Blend time given: 0 < t_b <= T/2; then v follows.
    fail(given_tb & ~(tb > 0), lambda r: f"blend time t_b = {r(tb):.6g} must be positive")
    fail(given_tb & (2 * tb > T * (1 + 1e-12)),
         lambda r: (f"blend time too long: 2 t_b = {2 * r(tb):.6g} exceeds the "
                    f"interval length T = {r(T):.6g}"))
    tb = np.minimum(tb, T / 2)
    v = np.where(given_v, v, (dq - tb * mean_qd) / (T - tb))
    if tb.ndim == 0:
        return float(tb), float(v)
    return tb, v


class LFPBPath(PiecewisePolynomialPath):
    """Linear functions with parabolic blends through via points; see :func:`lfpb`.

    Attributes
    ----------
    times : ndarray, shape (K,)
        Via times.
    coefficients : LFPBCoefficients
        Each field an array of shape (K - 1, n): interval k, joint i.
    breaks, coeffs
        The same path as quadratic pieces between all blend points (used for
        fast evaluation; built from :meth:`evaluate_segments`).
    """

    def __init__(self, times, coefficients):
        self.times = times                       # evaluate_segments needs these two
        self.coefficients = coefficients
        tb = coefficients.t_blend
        breaks = np.unique(np.concatenate([times, (times[:-1, None] + tb).ravel(),
                                           (times[1:, None] - tb).ravel()]))
        super().__init__(breaks, _quadratic_pieces(self.evaluate_segments, breaks), times)

    def evaluate_segments(self, t):
        """Evaluate (4.2.8) directly: pick blend, line or blend on each interval (1-D ``t``)."""
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 2)
        co = self.coefficients
        t_col = t[:, None]
        tau0 = t_col - self.times[k][:, None]                # time since t_k
        tau1 = t_col - self.times[k + 1][:, None]            # time to t_{k+1} (<= 0)
        tb = co.t_blend[k]
        first = tau0 < tb
        last = ~first & (tau1 >= -tb)
        a, b, c, d, e, f, g, v = (x[k] for x in co[:8])
        q = np.where(first, a + (b + c * tau0) * tau0,
                     np.where(last, e + (f + g * tau1) * tau1, d + v * t_col))
        qd = np.where(first, b + 2 * c * tau0, np.where(last, f + 2 * g * tau1, v))
        qdd = np.where(first, 2 * c, np.where(last, 2 * g, 0.0))
        return q, qd, qdd


def _per_interval(x, K, n, name):
    """Broadcast a scalar / (K-1,) / (K-1, n) / (1, n) parameter to shape (K-1, n); None -> NaN."""
    if x is None:
        return np.full((K - 1, n), np.nan)
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        if x.size != K - 1:
            raise ValueError(f"{name} with one value per interval must have length {K - 1}, "
                             f"got {x.size}; for one value per joint pass shape (1, n)")
        x = x[:, None]
    try:
        return np.array(np.broadcast_to(x, (K - 1, n)))
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have shape ({K - 1},), (1, {n}) "
                         f"or ({K - 1}, {n}); got {x.shape}") from None


def lfpb(times, q, qd=None, *, t_blend=None, velocity=None):
    """Linear function with parabolic blends (LFPB) through via points, (4.2.8)-(4.2.9).

    Each interval [t_k, t_{k+1}] is a constant-acceleration blend of length
    t_b, a constant-velocity segment and a second blend of length t_b that
    meets the next via point with its tabulated velocity.  q and q' are
    continuous everywhere; q'' is piecewise constant (Figure 4.2.4).  The
    coefficients come from :func:`lfpb_coefficients`, derived for a general
    start time t_k and nonzero via velocities.

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing via times.
    q : array_like, shape (K,) or (K, n)
        Via positions.
    qd : array_like, shape (K,) or (K, n), optional
        Via velocities; default zero (stop at every via point).
    t_blend, velocity : float or array_like, optional
        Blend time t_b or linear-segment velocity v: a scalar, one value per
        interval (shape (K-1,)), one per joint (shape (1, n)) or one per
        interval and joint (shape (K-1, n)).  For every interval and joint
        exactly one must be given; to mix, give both arrays with NaN where
        the other one applies.

    Returns
    -------
    LFPBPath

    Raises
    ------
    ValueError
        Naming the interval and joint, if t_b <= 0, if 2 t_b exceeds the
        interval length, if a velocity cannot be reached in the interval (its
        blend time falls outside (0, T/2]), or if neither or both of
        t_blend and velocity apply.

    Examples
    --------
    A rest-to-rest move of 10 in 2 s with 0.5 s blends cruises at v = 10 / 1.5:

    >>> path = lfpb([0.0, 2.0], [0.0, 10.0], t_blend=0.5)
    >>> round(float(path.coefficients.v[0, 0]), 6)
    6.666667
    """
    if qd is None:
        qd = np.zeros_like(np.asarray(q, dtype=float))
    times, q, qd = _via_points(times, q, qd, names=("q", "qd"))
    K, n = q.shape
    tb = _per_interval(t_blend, K, n, "t_blend")
    v = _per_interval(velocity, K, n, "velocity")
    T = np.broadcast_to(np.diff(times)[:, None], (K - 1, n))

    def label(i):
        k, j = divmod(i, n)
        return f"LFPB interval {k} (t = {times[k]:g} to {times[k + 1]:g}), joint {j}: "

    tb, _ = _lfpb_solve(T, q[1:] - q[:-1], qd[:-1], qd[1:], tb, v, label)
    co = lfpb_coefficients(times[:-1, None], times[1:, None], q[:-1], q[1:], qd[:-1], qd[1:],
                           t_blend=tb, check=False)
    return LFPBPath(times, co)


# ---------------------------------------------------------------------------
# Minimum-time (bang-bang) trajectories (4.2.10)-(4.2.11), Problem 4.2-1
# ---------------------------------------------------------------------------

def _bang_bang(dq, a, v0, vf):
    """Minimum-time bang-bang move by dq with |q''| <= a from velocity v0 to vf.

    The first phase accelerates at sigma a for tau1, the second at -sigma a
    for tau2 (sigma = +-1).  The end velocity gives vf = v_s - sigma a tau2
    with v_s = v0 + sigma a tau1 the velocity at the switch; the end position
    then gives v_s^2 = sigma a dq + (v0^2 + vf^2) / 2, so

    tau1 = sigma (v_s - v0) / a,   tau2 = sigma (v_s - vf) / a.

    Of the (up to four) sign choices with tau1, tau2 >= 0 the fastest is
    returned.  For v0 = vf = 0 this is tau1 = tau2 = sqrt(|dq| / a),
    i.e. (4.2.10)-(4.2.11).

    Returns
    -------
    sigma, tau1, tau2, v_s : ndarrays
    """
    best = None
    for sigma in (1.0, -1.0):
        vs2 = sigma * a * dq + (v0**2 + vf**2) / 2
        root = np.sqrt(np.maximum(vs2, 0.0))
        for vs in (root, -root):
            tau1 = sigma * (vs - v0) / a
            tau2 = sigma * (vs - vf) / a
            tol = 1e-12 * (np.abs(v0) + np.abs(vf) + root + 1e-300) / a
            ok = (vs2 >= -1e-12 * (v0**2 + vf**2 + np.abs(a * dq))) & (tau1 >= -tol) & (tau2 >= -tol)
            tau1, tau2 = np.maximum(tau1, 0.0), np.maximum(tau2, 0.0)
            total = np.where(ok, tau1 + tau2, np.inf)
            cand = (np.broadcast_to(sigma, total.shape), tau1, tau2, vs, total)
            if best is None:
                best = cand
            else:
                better = total < best[4]
                best = tuple(np.where(better, new, old) for new, old in zip(cand, best))
    return best[:4], best[4]


class MinimumTimePath(PiecewisePolynomialPath):
    """Bang-bang minimum-time path, one per joint; see :func:`minimum_time`.

    Attributes
    ----------
    t_switch, t_arrive : float or ndarray, shape (n,)
        Switching and arrival time of each joint (floats if all inputs were scalars).
    t_final : float
        Latest arrival time; after it every joint coasts at its final velocity.
    sigma : ndarray, shape (n,)
        +1 if the joint first accelerates in the positive direction, else -1.
    """

    def __init__(self, q0, v0, a, sigma, t0, ts, tf, scalar):
        self.q0, self.v0, self.a_max, self.sigma = q0, v0, a, sigma
        self._t0, self._ts, self._tf = t0, ts, tf
        self.t_switch = float(ts[0]) if scalar else ts
        self.t_arrive = float(tf[0]) if scalar else tf
        self._vs = v0 + sigma * a * (ts - t0)
        self._qs = q0 + v0 * (ts - t0) + sigma * a * (ts - t0) ** 2 / 2
        tau2 = tf - ts
        self._vf = self._vs - sigma * a * tau2
        self._qf = self._qs + self._vs * tau2 - sigma * a * tau2**2 / 2
        breaks = np.unique(np.concatenate([[t0], ts, tf]))
        t_final = breaks[-1]
        if breaks.size == 1:                     # nothing to do: one dummy coasting piece
            breaks = np.array([t0, t0 + 1.0])
        super().__init__(breaks, _quadratic_pieces(self.evaluate_segments, breaks))
        self.t_final = float(t_final)

    def evaluate_segments(self, t):
        """Evaluate the two phases (and the coasting after arrival) directly, for 1-D ``t``."""
        t = t[:, None]
        s1 = t - self._t0                         # time in the first phase
        s2 = t - self._ts                         # time in the second phase
        s3 = t - self._tf                         # time after this joint arrived
        acc = self.sigma * self.a_max
        phase1, phase2 = t < self._ts, t < self._tf
        q = np.where(phase1, self.q0 + self.v0 * s1 + acc * s1**2 / 2,
                     np.where(phase2, self._qs + self._vs * s2 - acc * s2**2 / 2,
                              self._qf + self._vf * s3))
        qd = np.where(phase1, self.v0 + acc * s1,
                      np.where(phase2, self._vs - acc * s2, self._vf))
        qdd = np.where(phase1, acc, np.where(phase2, -acc, 0.0))
        return q, qd, qdd


def minimum_time(q0, qf, a_max, v0=0.0, vf=0.0, t0=0.0):
    """Minimum-time (bang-bang) trajectory under an acceleration limit, (4.2.10)-(4.2.11).

    Full acceleration +-a_max until the switching time t_s, then full
    acceleration the other way until the arrival time t_f.  For a move from
    rest to rest, t_s = (t0 + t_f) / 2 (4.2.10) and
    t_s = t0 + sqrt(|q_f - q_0| / a_max) (4.2.11; the book assumes
    q_f > q_0, the absolute value covers moves in either direction).

    With nonzero end velocities (Problem 4.2-1, derived in notebook 4.2) the
    first phase accelerates at sigma a_max and the second at -sigma a_max,
    sigma = +-1; the fastest sign choice with both phases of nonnegative
    length is used.  There is no
    velocity limit, and each joint moves independently (joints arrive at
    their own t_arrive and then coast at vf).

    Parameters
    ----------
    q0, qf : float or array_like, shape (n,)
        Initial and final positions.
    a_max : float or array_like, shape (n,)
        Acceleration limit a_M > 0.
    v0, vf : float or array_like, shape (n,)
        Initial and final velocities.
    t0 : float
        Start time.

    Returns
    -------
    MinimumTimePath
        With attributes ``t_switch``, ``t_arrive`` (per joint) and ``t_final``.

    Raises
    ------
    ValueError
        If a_max <= 0 or an input is not finite.

    Examples
    --------
    >>> tr = minimum_time(0.0, 10.0, 10.0)
    >>> tr.t_switch, tr.t_final
    (1.0, 2.0)
    """
    scalar = all(np.ndim(x) == 0 for x in (q0, qf, a_max, v0, vf))
    q0, qf, a, v0, vf = (np.atleast_1d(x).astype(float)
                         for x in np.broadcast_arrays(q0, qf, a_max, v0, vf))
    for name, x in (("q0", q0), ("qf", qf), ("a_max", a), ("v0", v0), ("vf", vf)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"minimum_time: {name} must be finite, got {x}")
    if not np.isfinite(t0):
        raise ValueError(f"minimum_time: t0 must be finite, got {t0}")
    if np.any(a <= 0):
        raise ValueError(f"minimum_time: the acceleration limit a_max must be positive, got {a}")
    (sigma, tau1, tau2, _), total = _bang_bang(qf - q0, a, v0, vf)
    if not np.all(np.isfinite(total)):       # cannot happen for a double integrator; guard anyway
        raise ValueError("minimum_time: no bang-bang trajectory meets these end conditions")
    t0 = float(t0)
    return MinimumTimePath(q0, v0, a, sigma, t0, t0 + tau1, t0 + tau1 + tau2, scalar)


# ---------------------------------------------------------------------------
# Periodic and constant paths
# ---------------------------------------------------------------------------

class SinusoidPath(DesiredPath):
    """q = A sin(2 pi t / period + phase) per joint, with exact derivatives; see :func:`sinusoid`."""

    def __init__(self, amplitude, period, phase):
        super().__init__(amplitude.size)
        self.amplitude, self.period, self.phase = amplitude, period, phase
        self.omega = 2 * math.pi / period

    def _evaluate(self, t):
        # sin(w t + phi) = sin(w t) cos(phi) + cos(w t) sin(phi): one sin and one cos per
        # distinct frequency instead of per joint (the joints usually share the period).
        s = np.empty((self.n, t.size))
        c = np.empty((self.n, t.size))
        for w in np.unique(self.omega):
            joints = self.omega == w
            sw, cw = np.sin(w * t), np.cos(w * t)
            cos_phi, sin_phi = np.cos(self.phase[joints])[:, None], np.sin(self.phase[joints])[:, None]
            s[joints] = sw * cos_phi + cw * sin_phi
            c[joints] = cw * cos_phi - sw * sin_phi
        A, w = self.amplitude[:, None], self.omega[:, None]
        return A * s, A * w * c, -A * w**2 * s


def sinusoid(amplitude, period, phase=0.0):
    """Sinusoidal reference q_i = A_i sin(2 pi t / period_i + phase_i).

    ``amplitude``, ``period`` and ``phase`` broadcast to one value per joint.
    Example 4.4-1 uses theta_1d = 0.1 sin(pi t), theta_2d = 0.1 cos(pi t),
    i.e. ``sinusoid([0.1, 0.1], 2.0, [0, math.pi / 2])``.

    Returns
    -------
    SinusoidPath
        ``t_initial = -inf``, ``t_final = inf``.
    """
    amplitude, period, phase = (np.atleast_1d(x).astype(float)
                                for x in np.broadcast_arrays(amplitude, period, phase))
    if amplitude.ndim != 1:
        raise ValueError(f"amplitude, period and phase must broadcast to shape (n,), got {amplitude.shape}")
    if not np.all(period > 0):
        raise ValueError(f"period must be positive, got {period}")
    return SinusoidPath(amplitude, period, phase)


class ConstantPath(DesiredPath):
    """Set point: q constant, q' = q'' = 0; see :func:`constant`."""

    def __init__(self, q):
        super().__init__(q.size)
        self.q = q

    def _evaluate(self, t):
        q = np.repeat(self.q[:, None], t.size, axis=1)
        return q, np.zeros_like(q), np.zeros_like(q)


def constant(q):
    """Constant set-point path q_d(t) = q (zero velocity and acceleration).

    Parameters
    ----------
    q : float or array_like, shape (n,)
    """
    q = np.atleast_1d(np.asarray(q, dtype=float))
    if q.ndim != 1:
        raise ValueError(f"q must be a scalar or have shape (n,), got {q.shape}")
    return ConstantPath(q)


# ---------------------------------------------------------------------------
# Cartesian paths and their joint-space images (Example 4.2-1)
# ---------------------------------------------------------------------------

class CirclePath(DesiredPath):
    """Planar circle p = center + radius (cos w, sin w), w = 2 pi t / period + phase; see :func:`circle`."""

    def __init__(self, center, radius, period, phase):
        super().__init__(2)
        self.center, self.radius, self.period, self.phase = center, radius, period, phase
        self.omega = 2 * math.pi / period

    def _evaluate(self, t):
        arg = self.omega * t + self.phase
        c, s = np.cos(arg), np.sin(arg)
        u = np.stack([c, s])                                     # unit radial vector, (2, M)
        du = np.stack([-s, c])                                   # unit tangent
        r, w = self.radius, self.omega
        return self.center[:, None] + r * u, r * w * du, -r * w**2 * u


def circle(center, radius, period=2 * math.pi, phase=0.0):
    """Circular Cartesian path in the plane, with exact velocity and acceleration.

    p(t) = center + radius (cos(2 pi t / period + phase), sin(...)).
    Example 4.2-1, eq. (7): ``circle((2.0, 1.0), 0.5)``, i.e.
    x = 2 + cos(t) / 2, y = 1 + sin(t) / 2.

    Returns
    -------
    CirclePath
        n = 2 (x, y); ``t_final = inf``.
    """
    center = np.asarray(center, dtype=float)
    if center.shape != (2,):
        raise ValueError(f"center must be a point (x, y), got shape {center.shape}")
    if not radius > 0:
        raise ValueError(f"radius must be positive, got {radius!r}")
    if not period > 0:
        raise ValueError(f"period must be positive, got {period!r}")
    return CirclePath(center, float(radius), float(period), float(phase))


class JointSpacePath(DesiredPath):
    """Two-link joint path whose hand follows a planar Cartesian path; see :func:`joint_space`."""

    def __init__(self, cartesian_path, a1, a2, elbow, singular_tol):
        super().__init__(2, getattr(cartesian_path, "t_initial", -math.inf), cartesian_path.t_final)
        self.cartesian_path = cartesian_path
        self.a1, self.a2, self.elbow, self.singular_tol = a1, a2, elbow, singular_tol

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        p, pd, pdd = self.cartesian_path(t)
        x, y = p[..., 0], p[..., 1]
        try:
            theta1, theta2 = two_link_ik(x, y, self.a1, self.a2, self.elbow)
        except ValueError as err:
            bad = _unreachable(x, y, self.a1, self.a2)
            if t.ndim == 0 or not np.any(bad):
                when = float(t) if t.ndim == 0 else None
            else:
                when = float(np.broadcast_to(t, bad.shape).ravel()[np.flatnonzero(bad.ravel())[0]])
            raise ValueError(f"{err} (at t = {when:.6g})" if when is not None else str(err)) from err
        q = np.stack(np.broadcast_arrays(theta1, theta2), axis=-1)
        J = two_link_jacobian(theta1, theta2, self.a1, self.a2)
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]   # = a1 a2 sin(theta2)
        singular = np.abs(det) <= self.singular_tol * self.a1 * self.a2
        if np.any(singular):
            i = int(np.flatnonzero(np.ravel(singular))[0])
            ti = float(np.ravel(np.broadcast_to(t, singular.shape))[i])
            raise ValueError(
                f"singular Jacobian at t = {ti:.6g}: theta2 = {float(np.ravel(theta2)[i]):.3g}, "
                f"the arm is stretched or folded (hand on the edge of the workspace), so "
                f"J^-1 in q' = J^-1 p' does not exist")
        # Closed-form 2 x 2 inverse applied to a vector: J^-1 w = adj(J) w / det.
        def solve(w):
            return np.stack([J[..., 1, 1] * w[..., 0] - J[..., 0, 1] * w[..., 1],
                             -J[..., 1, 0] * w[..., 0] + J[..., 0, 0] * w[..., 1]], axis=-1) / det[..., None]
        qd = solve(pd)                                                       # q' = J^-1 p'
        qdd = solve(pdd - two_link_jdot_qdot(q, qd, self.a1, self.a2))       # q'' = J^-1 (p'' - J' q')
        return q, qd, qdd


def joint_space(cartesian_path, a1, a2, elbow="down", *, singular_tol=1e-9):
    """Map a planar Cartesian path to two-link joint space (Example 4.2-1).

    q = two_link_ik(p), q' = J^-1 p' and q'' = J^-1 (p'' - J' q'), from
    p' = J q' (4.7.6) and its derivative.

    Parameters
    ----------
    cartesian_path : path object with n = 2
        For instance :func:`circle`.
    a1, a2 : float
        Link lengths.
    elbow : {"down", "up"}
        Branch of the inverse kinematics (see :func:`~ctlib.kinematics.two_link_ik`).
    singular_tol : float
        |sin(theta2)| at or below which the Jacobian counts as singular.

    Returns
    -------
    JointSpacePath
        Same time interval as ``cartesian_path``.

    Raises
    ------
    ValueError
        When evaluated at a point outside the workspace (the message of
        :func:`~ctlib.kinematics.two_link_ik`, plus the time) or where the
        Jacobian is singular.

    Examples
    --------
    >>> path = joint_space(circle((2.0, 1.0), 0.5), 2.0, 2.0)
    >>> q, qd, qdd = path(0.0)
    >>> q.shape
    (2,)
    """
    if cartesian_path.n != 2:
        raise ValueError(f"joint_space needs a planar Cartesian path (n = 2), got n = {cartesian_path.n}")
    if elbow not in ("down", "up"):
        raise ValueError(f'elbow must be "down" or "up", got {elbow!r}')
    if not (a1 > 0 and a2 > 0):
        raise ValueError(f"link lengths must be positive, got a1 = {a1!r}, a2 = {a2!r}")
    return JointSpacePath(cartesian_path, float(a1), float(a2), elbow, float(singular_tol))
