# benchmarks/contenders/__init__.py - the contenders, one module each
"""Each module simulates the chapter's problems with one tool, as its users would.

A module has ``NAME``, ``DISTRIBUTION`` (the pip name, for the versions) and
``build(check_against=None)``, which imports the tool, builds the two-link
arm (checking its M(q) and N(q, qd) with ``check_against`` when given) and
returns ``{"continuous": [(label, run)], "digital": [(label, run)]}`` where

* ``run(t_final, kp, kv) -> Trajectory`` -- Example 4.4-1 (continuous control);
* ``run(Ts, kp, kv, t_final, bound) -> Trajectory`` -- digital control.

Only ``build`` imports the tool, so a tool that is not installed shows as
"not installed" in the table instead of breaking the run.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field

#: In the order of the table: ctlib first (the reference), then the baseline.
MODULES = ("ctlib_ref", "numpy_rk4", "scipy_ivp", "rtb", "modern_robotics", "pinocchio_rk4")


@dataclass
class Contender:
    key: str                      # module name
    name: str                     # tool name for the table
    distribution: str             # pip name (versions)
    methods: dict = field(default_factory=dict)   # "continuous"/"digital" -> [(label, run)]
    error: str | None = None      # why it is not available ("not installed: ...")


def load(keys=MODULES, check_against=None):
    """Import and build each contender; failures become ``Contender.error``, never exceptions."""
    out = []
    for key in keys:
        module = importlib.import_module(f"{__name__}.{key}")
        c = Contender(key, module.NAME, module.DISTRIBUTION)
        try:
            c.methods = module.build(check_against=check_against)
        except ImportError as exc:
            c.error = f"not installed ({type(exc).__name__}: {exc})"
        except Exception as exc:            # e.g. its model disagrees with the book's arm
            c.error = f"failed to build: {type(exc).__name__}: {exc}"
        out.append(c)
    return out
