# ctlib/exercises.py - where a notebook finds the check of a Problem
"""The checks of the chapter's Problems, by problem number.

``ctlib.exercises.check_4_2_2(my_path)`` (or ``check("4.2-2", my_path)``)
runs the check registered for Problem 4.2-2; the contract every check
follows is in :mod:`ctlib.course.checks`.  The section modules that define
the checks are imported on first use.
"""
from __future__ import annotations

import importlib

from .course.checks import CHECKS, attribute_name

__all__ = ["check", "problems"]

SECTIONS = ("section42", "section43", "section44", "section45", "section46", "section47")


def _load():
    for name in SECTIONS:
        importlib.import_module(f"ctlib.{name}")
    return {attribute_name(number): f for number, f in CHECKS.items()}


def problems():
    """The problem numbers that have a check, in the book's order."""
    _load()
    def key(number):
        section, rest = number.split("-")
        digits = "".join(ch for ch in rest if ch.isdigit())
        return (section, int(digits), rest)
    return sorted(CHECKS, key=key)


def check(problem, *args, **kwargs):
    """Run the check of ``problem`` (e.g. ``"4.4-13"``) on the student's answer."""
    _load()
    try:
        function = CHECKS[problem]
    except KeyError:
        raise KeyError(f"no check for Problem {problem!r}; there are checks for {', '.join(problems())}") from None
    return function(*args, **kwargs)


def __getattr__(name):
    if name.startswith("check_"):
        found = _load().get(name)
        if found is not None:
            return found
    raise AttributeError(f"module 'ctlib.exercises' has no attribute {name!r}")


def __dir__():
    return sorted(set(__all__) | set(_load()))
