# ctlib/section42.py - exercise checks for notebook 4.2 (path generation)
"""The checks of Problems 4.2-1 to 4.2-4 (``ctlib.exercises.check_4_2_1`` ...).

The lesson (the derivations of (4.2.6)-(4.2.11), the workspace test of
Example 4.2-1 and the dashboards of Figures 4.2.2-4.2.5) is written in the
notebook ``4.2-path-generation.ipynb``; the path generators are in
:mod:`ctlib.paths`.  The checks follow :mod:`ctlib.course.checks`: they take
sympy expressions, match their symbols by name (so ``real=True`` and the like
are fine) and evaluate them on numbers; a failing item says what the answer
does wrong and never prints the expected value.
"""
from __future__ import annotations

import math

import numpy as np

from .course.checks import Checklist, close, not_done, register

__all__ = ["PROBLEM_4_2_2", "check_4_2_1", "check_4_2_2", "check_4_2_2b", "check_4_2_3", "check_4_2_4",
           "check_4_2_4b"]

#: Problem 4.2-2 with its last point read as q(2) = 10, q'(2) = 0 (our assumption; see the notebook).
PROBLEM_4_2_2 = dict(times=(0.0, 1.0, 2.0), q=(0.0, 5.0, 10.0), qd=(0.0, 40.0, 0.0))

TOL = 1e-9      # relative and absolute tolerance of a right value


def _expression(c, answer, allowed, what):
    """``answer`` as a sympy expression in symbols named in ``allowed``; None (after a hint) if not."""
    import sympy as sp

    problem = None
    if callable(answer) and not isinstance(answer, sp.Basic):
        problem = "as a sympy expression, not a Python function"
    else:
        try:
            expr = sp.sympify(answer)
        except (sp.SympifyError, TypeError):
            expr = None
        if isinstance(expr, sp.Equality):
            problem = "as an expression (the right-hand side), not an equation"
        elif not isinstance(expr, sp.Expr):
            problem = f"as one sympy expression, got {type(answer).__name__}"
    if problem:
        c.check(False, "", f"give {what} {problem}")
        return None
    extra = sorted({s.name for s in expr.free_symbols} - set(allowed))
    if extra:
        c.check(False, "", f"{what} may contain only the symbols {', '.join(allowed)}; yours also has "
                           f"{', '.join(extra)}")
        return None
    return expr


def _symbol(expr, name):
    """The symbol called ``name`` in ``expr`` (a fresh one if it has none)."""
    import sympy as sp

    return next((s for s in expr.free_symbols if s.name == name), sp.Symbol(name))


def _value(expr, **values):
    """Float value of ``expr`` with its symbols replaced by name; NaN if it is not real."""
    try:
        z = complex(expr.subs({s: values[s.name] for s in expr.free_symbols}).evalf())
    except (TypeError, ValueError, ZeroDivisionError):
        return math.nan
    return z.real if abs(z.imag) <= 1e-12 * max(1.0, abs(z.real)) else math.nan


def _polynomial(c, expr, var, degree, what):
    """True if ``expr`` is a polynomial of degree <= ``degree`` in the symbol named ``var`` (else a hint)."""
    x = _symbol(expr, var)
    if not expr.is_polynomial(x):
        return c.check(False, "", f"{what} is not a polynomial in {var}")
    n = int(expr.as_poly(x).degree()) if x in expr.free_symbols else 0
    return n <= degree or c.check(False, "", f"{what} has degree {n} in {var}; the polynomial asked for has "
                                             f"degree {degree}")


def _pair(c, answer, what):
    """True if the answer is a pair (one item per interval of Problem 4.2-2), else a hint."""
    return (isinstance(answer, (tuple, list)) and len(answer) == 2) or c.check(False, "", f"give a pair {what}")


# --- Problem 4.2-1 -----------------------------------------------------------------------------

_MIN_TIME_SYMBOLS = ("q_0", "q_f", "v_0", "v_f", "a_M", "t_0", "sigma")
_MIN_TIME_CASES = (                      # (q0, qf, v0, vf, a_M, t0, sigma, what it tests)
    (0.0, 10.0, 0.0, 0.0, 10.0, 0.0, 1, "rest to rest: (4.2.11)"),
    (0.0, 10.0, 0.0, 0.0, 10.0, 2.0, 1, "rest to rest, start time t_0 = 2 s"),
    (1.0, -2.0, 0.0, 0.0, 3.0, 0.5, -1, "rest to rest in the negative direction"),
    (0.0, 10.0, 2.0, -3.0, 10.0, 0.0, 1, "nonzero end velocities"),
    (0.0, 4.0, 1.0, 3.0, 2.0, 1.0, 1, "nonzero end velocities, t_0 = 1 s"),
    (0.0, 1.0, 4.0, 0.0, 2.0, 0.0, -1, "arriving too fast: the joint must brake first"),
    (1.0, -2.0, 1.0, 1.5, 3.0, 0.0, -1, "negative move starting with a positive velocity"),
)


def _min_time_hint(got, q0, qf, v0, vf, a, t0, sigma, want):
    """Where the student's switching time leads (never the right t_s)."""
    if not math.isfinite(got):
        return "your t_s is not a real number here; check the sign under the square root"
    if t0 != 0 and close(got, want - t0, TOL, TOL):
        return "that is the length of the first phase; t_s is a time, measured from t = 0: add t_0"
    tau1 = got - t0
    v_s = v0 + sigma * a * tau1
    tau2 = sigma * (v_s - vf) / a
    if tau1 < 0:
        return f"your t_s = {got:.4g} s comes before the start t_0"
    if tau2 < 0:
        return (f"with your t_s = {got:.4g} s the joint reaches v_s = {v_s:.4g} at the switch, from which the "
                f"second phase, at {'-' if sigma > 0 else '+'}a_M, cannot end at v_f")
    q_end = q0 + (v0 + v_s) / 2 * tau1 + (v_s + vf) / 2 * tau2
    return f"with your t_s = {got:.4g} s the two phases end at q = {q_end:.4g} instead of q_f = {qf:g}"


@register("4.2-1")
def check_4_2_1(t_s, show=True):
    """Problem 4.2-1: the switching time ``t_s`` of a minimum-time move with end velocities (cf. (4.2.11)).

    ``t_s`` is a sympy expression in ``q_0, q_f, v_0, v_f, a_M, t_0, sigma`` (sigma = +1 if the move
    starts at +a_M, -1 if at -a_M), tried on seven moves, one of which must brake first.
    """
    title = "Problem 4.2-1"
    if not_done(title, t_s, what="t_s, a sympy expression", show=show):
        return None
    c = Checklist(title)
    expr = _expression(c, t_s, _MIN_TIME_SYMBOLS, "t_s")
    if expr is None:
        return c.done(show)
    has_sigma = "sigma" in {s.name for s in expr.free_symbols}
    for q0, qf, v0, vf, a, t0, sigma, what in _MIN_TIME_CASES:
        label = f"{what} (q_0={q0:g}, q_f={qf:g}, v_0={v0:g}, v_f={vf:g}, a_M={a:g}, t_0={t0:g}, sigma={sigma:+d})"
        want = t0 + (math.sqrt(sigma * a * (qf - q0) + (v0**2 + vf**2) / 2) - sigma * v0) / a
        got = _value(expr, q_0=q0, q_f=qf, v_0=v0, v_f=vf, a_M=a, t_0=t0, sigma=sigma)
        if close(got, want, TOL, TOL):
            c.check(True, label)
            continue
        hint = _min_time_hint(got, q0, qf, v0, vf, a, t0, sigma, want)
        if sigma < 0 and not has_sigma:
            hint += "; your t_s has no sigma, but this move starts with -a_M"
        c.check(False, "", f"{label}: {hint}")
    return c.done(show)


# --- Problem 4.2-2 -----------------------------------------------------------------------------

def _cubic(T, q0, q1, v0, v1, d_sign=+1):
    """Coefficients (a, b, c, d) of (4.2.7); ``d_sign=-1`` gives d as our copy of the text reads it."""
    return (q0, v0, (3 * (q1 - q0) - T * (2 * v0 + v1)) / T**2, (2 * (q0 - q1) + d_sign * T * (v0 + v1)) / T**3)


@register("4.2-2")
def check_4_2_2(pieces, show=True):
    """Problem 4.2-2 (a): the cubics on [0, 1] s and [1, 2] s of :data:`PROBLEM_4_2_2`, polynomials in ``t``.

    Each boundary condition (4.2.2) is reported.
    """
    import sympy as sp

    title = "Problem 4.2-2 (a)"
    if not_done(title, pieces, what="a pair of sympy expressions in t", show=show):
        return None
    c = Checklist(title)
    if not _pair(c, pieces, "(q_first, q_second) of sympy expressions in t"):
        return c.done(show)
    exprs = []
    for k, piece in enumerate(pieces):
        what = f"the cubic of interval {k + 1}"
        expr = _expression(c, piece, ("t",), what)
        if expr is None or not _polynomial(c, expr, "t", 3, what):
            return c.done(show)
        exprs.append(expr)
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    for k, expr in enumerate(exprs):
        t = _symbol(expr, "t")
        for i in (k, k + 1):
            for name, f, want in (("q", expr, q[i]), ("q'", sp.diff(expr, t), qd[i])):
                got = _value(f, t=times[i])
                c.check(close(got, want, TOL, TOL), f"interval {k + 1}: {name}({times[i]:g}) = {want:g}",
                        f"interval {k + 1}: your {name}({times[i]:g}) = {got:.6g}, the table asks for {want:g}")
        tau = t - sp.nsimplify(times[k])
        data = (sp.nsimplify(x) for x in (times[k + 1] - times[k], q[k], q[k + 1], qd[k], qd[k + 1]))
        a, b, cc, d = _cubic(*data, d_sign=-1)
        if sp.expand(expr - (a + b * tau + cc * tau**2 + d * tau**3)) == 0 and qd[k] + qd[k + 1] != 0:
            c.check(False, "", f"interval {k + 1}: this is the cubic with d as our copy of (4.2.7) reads it; "
                               "solve (4.2.6) yourself and compare the sign in front of T")
    t = _symbol(exprs[1], "t")
    local = [_value(exprs[1], t=0.0), _value(exprs[1], t=1.0),
             _value(sp.diff(exprs[1], t), t=0.0), _value(sp.diff(exprs[1], t), t=1.0)]
    if np.allclose(local, [q[1], q[2], qd[1], qd[2]], atol=TOL):
        c.check(False, "", "interval 2 is written in the local time tau = t - 1; substitute tau = t - 1 "
                           "to write it in t")
    return c.done(show)


@register("4.2-2b")
def check_4_2_2b(v1, show=True):
    """Problem 4.2-2 (b): the via velocity q'(1) for which q'' does not jump at t = 1 s.

    A wrong value is answered by the acceleration jump it leaves.
    """
    title = "Problem 4.2-2 (b)"
    if not_done(title, v1, what="the number q'(1)", show=show):
        return None
    c = Checklist(title)
    try:
        v = float(v1)
    except (TypeError, ValueError):
        c.check(False, "", f"give q'(1) as a number, got {type(v1).__name__}")
        return c.done(show)
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    T1, T2 = times[1] - times[0], times[2] - times[1]
    _, _, c1, d1 = _cubic(T1, q[0], q[1], qd[0], v)
    before, after = 2 * c1 + 6 * d1 * T1, 2 * _cubic(T2, q[1], q[2], v, qd[2])[2]      # (4.2.5) at t = 1 s
    hint = "that is the table's velocity, whose cubics jump; " if v == qd[1] else ""
    c.check(close(before, after, TOL, TOL), f"with q'(1) = {v:g}, q'' is continuous at t = 1 s",
            f"{hint}with q'(1) = {v:g}, q'' jumps at t = 1 s from {before:.4g} to {after:.4g} units/s^2: "
            "write q'' at both sides of t = 1 with q'(1) as a symbol, and solve")
    return c.done(show)


# --- Problem 4.2-3 -----------------------------------------------------------------------------

_BLEND_TIMES = (0.05, 0.1, 0.2, 0.3, 0.45, 0.5)


def _lfpb_hint(expr, got, tb, dq, T, v0, v1):
    """What a wrong cruise velocity does (never the right one)."""
    if "t_b" not in {s.name for s in expr.free_symbols}:
        return "your v does not depend on t_b, but the consistency condition ties v to t_b"
    if all(close(_value(expr, t_b=x), dq / (T - x), TOL, TOL) for x in _BLEND_TIMES):
        return ("that is the rest-to-rest value (q_k+1 - q_k)/(T - t_b); with via velocities the blends cover "
                "t_b (qdot_k + qdot_k+1)/2 more, see the consistency condition")
    if not math.isfinite(got):
        return f"your v is not a finite real number at t_b = {tb:g} s"
    covered = (v0 + got) / 2 * tb + got * (T - 2 * tb) + (got + v1) / 2 * tb
    return (f"at t_b = {tb:g} s your v = {got:.4g}: the two blends and the line would cover {covered:.4g} "
            f"units, but the interval needs q_k+1 - q_k = {dq:g}")


@register("4.2-3")
def check_4_2_3(velocities, show=True):
    """Problem 4.2-3: the LFPB cruise velocity v(t_b) of each interval of Problem 4.2-2 (sympy, in ``t_b``).

    Tried for blend times in (0, T/2].
    """
    title = "Problem 4.2-3"
    if not_done(title, velocities, what="a pair of sympy expressions in t_b", show=show):
        return None
    c = Checklist(title)
    if not _pair(c, velocities, "(v_first, v_second) of sympy expressions in t_b"):
        return c.done(show)
    times, q, qd = (PROBLEM_4_2_2[key] for key in ("times", "q", "qd"))
    for k, answer in enumerate(velocities):
        expr = _expression(c, answer, ("t_b",), f"v of interval {k + 1}")
        if expr is None:
            continue
        T, dq, v0, v1 = times[k + 1] - times[k], q[k + 1] - q[k], qd[k], qd[k + 1]
        hint = None
        for tb in _BLEND_TIMES:
            got = _value(expr, t_b=tb)
            if not close(got, (dq - tb * (v0 + v1) / 2) / (T - tb), TOL, TOL):
                hint = _lfpb_hint(expr, got, tb, dq, T, v0, v1)
                break
        c.check(hint is None, f"interval {k + 1}: v(t_b) right for t_b from {_BLEND_TIMES[0]:g} to "
                              f"{_BLEND_TIMES[-1]:g} s", f"interval {k + 1}: {hint}")
    return c.done(show)


# --- Problem 4.2-4 -----------------------------------------------------------------------------

_QUINTIC_SYMBOLS = ("tau", "T", "q_0", "q_1", "v_0", "v_1", "a_0", "a_1")


@register("4.2-4")
def check_4_2_4(q_quintic, show=True):
    """Problem 4.2-4 (a): the quintic q(tau) on [0, T] matching q, q', q'' at both ends of an interval.

    A sympy expression in ``tau, T, q_0, q_1, v_0, v_1, a_0, a_1``; each of the six conditions is
    tried on six sets of numbers and reported.
    """
    import sympy as sp

    title = "Problem 4.2-4"
    if not_done(title, q_quintic, what="q(tau), a sympy expression", show=show):
        return None
    c = Checklist(title)
    expr = _expression(c, q_quintic, _QUINTIC_SYMBOLS, "q(tau)")
    if expr is None or not _polynomial(c, expr, "tau", 5, "q(tau)"):
        return c.done(show)
    tau = _symbol(expr, "tau")
    derivs = [expr, sp.diff(expr, tau), sp.diff(expr, tau, 2)]
    rng = np.random.default_rng(42)
    cases = [(1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)] + [
        (float(rng.uniform(0.5, 3.0)), *map(float, rng.uniform(-2, 2, 6))) for _ in range(5)]
    names = ("q(0) = q_0", "q'(0) = v_0", "q''(0) = a_0", "q(T) = q_1", "q'(T) = v_1", "q''(T) = a_1")
    failures = dict.fromkeys(names)
    for T, q0, q1, v0, v1, a0, a1 in cases:
        data = dict(T=T, q_0=q0, q_1=q1, v_0=v0, v_1=v1, a_0=a0, a_1=a1)
        for j, (name, want) in enumerate(zip(names, (q0, v0, a0, q1, v1, a1))):
            got = _value(derivs[j % 3], tau=0.0 if j < 3 else T, **data)
            if not close(got, want, 1e-8, 1e-8) and failures[name] is None:
                failures[name] = (f"with T={T:.3g}, q_0={q0:.3g}, q_1={q1:.3g}, v_0={v0:.3g}, v_1={v1:.3g}, "
                                  f"a_0={a0:.3g}, a_1={a1:.3g} your q(tau) gives {got:.6g}")
    for name in names:
        c.check(failures[name] is None, name, f"{name} fails: {failures[name]}")
    return c.done(show)


@register("4.2-4b")
def check_4_2_4b(v_peak, show=True):
    """Problem 4.2-4 (b): the peak velocity (signed) of the rest-to-rest quintic, in ``q_0, q_1, T``."""
    title = "Problem 4.2-4 (b)"
    if not_done(title, v_peak, what="the peak velocity, a sympy expression", show=show):
        return None
    c = Checklist(title)
    expr = _expression(c, v_peak, ("q_0", "q_1", "T"), "the peak velocity")
    if expr is None:
        return c.done(show)
    for q0, q1, T in ((0.0, 1.0, 1.0), (2.0, 5.0, 3.0), (2.0, -1.0, 0.5)):
        got, h = _value(expr, q_0=q0, q_1=q1, T=T), q1 - q0
        label = f"q_0 = {q0:g}, q_1 = {q1:g}, T = {T:g} s"
        if close(got, 15 * h / (8 * T), TOL, TOL):
            c.check(True, label)
            continue
        hints = ((1.5 * h / T, "that is the peak velocity of the rest-to-rest cubic; use the quintic"),
                 (h / T, "that is the average velocity (q_1 - q_0)/T; the peak is higher"),
                 (-15 * h / (8 * T), "the joint moves backwards here: give the signed velocity"))
        hint = next((text for value, text in hints if close(got, value, TOL, TOL)),
                    "by symmetry the velocity of a rest-to-rest quintic peaks at tau = T/2; evaluate q'(T/2) "
                    "of your quintic with v_0 = v_1 = a_0 = a_1 = 0")
        c.check(False, "", f"{label}: your value {got:.4g} -- {hint}")
    return c.done(show)
