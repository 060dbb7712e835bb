# ctlib/exercises.py - check functions for the chapter's Problems
"""Check functions for the Problems of Chapter 4, one per exercise.

Each ``check_4_x_y(answer, ...)`` says what is right and what is wrong in a
student's answer, specifically, and returns True when all is right.  They
live next to the notebook they serve, in ``ctlib.section4x``; this module
finds them under one name::

    ctlib.exercises.check_4_2_2(my_path)

Authors of check functions build their feedback with :class:`Checklist`.
"""
from __future__ import annotations

import importlib

__all__ = ["Checklist"]

SECTIONS = ("section42", "section43", "section44", "section45", "section46", "section47")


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
        """Record one check: ``right`` is shown when ok, ``wrong`` otherwise."""
        ok = bool(ok)
        self.items.append((ok, right if ok else (wrong or right)))
        return ok

    def done(self, show=True):
        """Print the list (when ``show``) and return True when all passed."""
        passed = sum(ok for ok, _ in self.items)
        all_ok = passed == len(self.items)
        if show:
            head = (f"all {passed} checks passed" if all_ok
                    else f"{len(self.items) - passed} of {len(self.items)} checks failed")
            print(f"{self.title}: {head}")
            for ok, text in self.items:
                print(f"  {'✓' if ok else '✗'} {text}")
        return all_ok


def _sections():
    for name in SECTIONS:
        try:
            yield importlib.import_module(f"ctlib.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"ctlib.{name}":
                raise


def __getattr__(name):
    if name.startswith("check_"):
        for module in _sections():
            if hasattr(module, name):
                return getattr(module, name)
    raise AttributeError(f"module 'ctlib.exercises' has no attribute {name!r}")


def __dir__():
    return sorted(set(__all__) | {a for m in _sections() for a in dir(m) if a.startswith("check_")})
