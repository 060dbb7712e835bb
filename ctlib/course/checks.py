# ctlib/course/checks.py - the one contract of the exercise checks
"""Checks of the chapter's Problems: one contract, registered by problem number.

A check is a function ``check(answer, ..., show=True)`` registered under the
number of the Problem it serves::

    @register("4.2-1")
    def check_4_2_1(t_switch, show=True):
        title = "Problem 4.2-1"
        if not_done(title, t_switch, what="the switching time", show=show):
            return None
        c = Checklist(title)
        c.check(close(t_switch, ...), "t_s is right", "hint: solve q(t_s) = ... for t_s")
        return c.done(show)

The contract:

* An answer still at its placeholder (``None`` or ``...``) prints one line,
  "not done yet", and the check returns ``None``: an unanswered exercise
  neither fails the notebook nor shows a bare ``False``.
* Otherwise the check returns ``True`` or ``False`` and prints a
  :class:`Checklist`.  A failing item gives a hint, never the expected value.
* Notebooks reach every check as ``ctlib.exercises.check_4_2_1`` (the
  attribute name is the problem number with ``.`` and ``-`` as ``_``) or as
  ``ctlib.exercises.check("4.2-1", answer)``.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["Checklist", "PLACEHOLDERS", "CHECKS", "register", "unanswered", "not_done", "close",
           "attribute_name"]

#: Values that mean "the student has not answered yet".
PLACEHOLDERS = (None, Ellipsis)

#: Registered checks: problem number ("4.2-1") -> function.
CHECKS = {}


def attribute_name(problem):
    """``"4.2-2b"`` -> ``"check_4_2_2b"``."""
    return "check_" + problem.replace(".", "_").replace("-", "_")


def register(problem):
    """Decorator: register a check under its problem number (e.g. ``"4.4-13"``)."""
    def decorate(function):
        if problem in CHECKS and CHECKS[problem] is not function:
            raise ValueError(f"a check for Problem {problem} is registered twice")
        if function.__name__ != attribute_name(problem):
            raise ValueError(f"the check of Problem {problem} must be named {attribute_name(problem)}, "
                             f"not {function.__name__}")
        function.problem = problem
        CHECKS[problem] = function
        return function
    return decorate


def unanswered(*answers):
    """True when any answer is still a placeholder (None or ...)."""
    return any(any(a is p for p in PLACEHOLDERS) for a in answers)


def not_done(title, *answers, what="your answer", show=True):
    """True, after one printed line, while any answer is still a placeholder.

    >>> not_done("Problem 4.2-1", None, what="the switching time t_s")
    Problem 4.2-1: not done yet -- replace the placeholder None by the switching time t_s
    True
    >>> not_done("Problem 4.2-1", 0.5)
    False
    """
    if not unanswered(*answers):
        return False
    if show:
        print(f"{title}: not done yet -- replace the placeholder None by {what}")
    return True


def close(got, want, rtol=1e-9, atol=0.0):
    """True when ``got`` is finite and within ``atol + rtol |want|`` of ``want``, elementwise
    (numpy's ``isclose`` rule, with no hidden default ``atol``).

    Anything that is not a number (a string, a sympy expression with free
    symbols, an array of the wrong shape) is simply not close: a check never
    raises on a student's answer.

    >>> close(0.1 + 0.2, 0.3), close("0.3", 0.3), close([1.0, 2.0], [1.0, 2.0 + 1e-12])
    (True, False, True)
    """
    if isinstance(got, (str, bytes)):
        return False
    try:
        g = np.asarray(got, dtype=float)
        w = np.asarray(want, dtype=float)
    except (TypeError, ValueError):
        return False
    if g.shape != w.shape or not np.all(np.isfinite(g)):
        return False
    return bool(np.all(np.abs(g - w) <= atol + rtol * np.abs(w)))


class Checklist:
    """Collects named checks and prints them as a list of ✓ / ✗ lines.

    >>> c = Checklist("Problem 4.2-2")
    >>> c.check(1 + 1 == 2, "q(0) = 0", "q(0) should be 0")
    True
    >>> c.done()  # doctest: +NORMALIZE_WHITESPACE
    Problem 4.2-2: all 1 checks passed
      ✓ q(0) = 0
    True
    """

    def __init__(self, title):
        self.title = title
        self.items = []

    def check(self, ok, right, wrong=None):
        """Record one check: ``right`` is shown when ok, ``wrong`` (a hint) otherwise."""
        try:
            ok = bool(ok)
        except (TypeError, ValueError):   # e.g. an array or a sympy relational
            ok = False
        self.items.append((ok, right if ok else (wrong or right)))
        return ok

    @property
    def passed(self):
        return all(ok for ok, _ in self.items)

    def done(self, show=True):
        """Print the list (when ``show``) and return True when all passed."""
        n_ok = sum(ok for ok, _ in self.items)
        if show:
            head = (f"all {n_ok} checks passed" if self.passed
                    else f"{len(self.items) - n_ok} of {len(self.items)} checks failed")
            print(f"{self.title}: {head}")
            for ok, text in self.items:
                print(f"  {'✓' if ok else '✗'} {text}")
        return self.passed
