# ctlib/course/warm.py - compile what the course runs, before a student's first slider
"""Compile the course's simulation code ahead of time: ``python -m ctlib.course.warm``.

Numba compiles each arm's Runge-Kutta loop and each built-in law the first
time it runs (5-15 s for a loop, about a second for a law) and keeps the
machine code on disk.  ``python3 dev.py lab`` runs this module in the
background while JupyterLab starts, so that a fresh checkout's first slider
responds like every later one.  With a warm cache it takes a second or two.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from .. import arms, cartesian, controllers, paths, simulate
from . import png, setups

__all__ = ["warm"]


def _joint_laws(arm):
    """(controller, simulate's extra arguments) for every built-in joint-space law."""
    n = arm.n
    digital = {"Ts": 0.01}
    return [(controllers.computed_torque(arm, 100.0, 20.0), {}),
            (controllers.computed_torque(arm, 100.0, 20.0, 500.0), {}),
            (controllers.approximate_computed_torque(arm, 100.0, 20.0), {}),
            (controllers.pd_gravity(arm, 100.0, 20.0), {}),
            (controllers.independent_joint([100.0] * n, [20.0] * n, [10.0] * n), {}),
            (controllers.zero_torque(), {}),
            (controllers.digital_computed_torque(arm, 100.0, 20.0), digital),
            (controllers.digital_computed_torque(arm, 100.0, 20.0, velocity_filter=controllers.VelocityFilter(0.5)), digital)]


def warm(verbose=True):
    """Run every built-in law once on each planar arm of the course, the Cartesian set-ups and the
    PUMA 560's loop (a few steps each), and compile the live figures' frame encoder; returns seconds."""
    start = time.perf_counter()
    planar = arms.two_link_planar()
    for arm in (planar, arms.two_link_polar(), arms.three_link_planar()):
        t0 = time.perf_counter()
        ref = paths.constant(np.full(arm.n, 0.1))
        for law, extra in _joint_laws(arm):
            simulate(arm, law, ref, t_final=0.02, dt=0.005, **extra)
        if verbose:
            print(f"ctlib warm: {arm.name}: loop and built-in laws ready ({time.perf_counter() - t0:.1f} s)",
                  flush=True)
    t0 = time.perf_counter()
    circle = paths.circle((1.2, 0.8), 0.2, 2 * math.pi)
    cartesian.simulate_cartesian(planar, cartesian.cartesian_computed_torque(planar, circle, 100.0, 20.0),
                                 0.02, dt=0.005)
    # Section 4.7's set-up as the notebook runs it: the run above stops at t = 0 (a singular
    # start), and here the arrays reach h(q) and J(q) along the run (fk_batch, jacobian_batch)
    # with other numba types (read-only or not), which compile once more.
    s47 = setups.example("4.7")
    cartesian.simulate_cartesian(s47.arm, cartesian.cartesian_computed_torque(s47.arm, s47.reference, 100.0, 20.0),
                                 0.02, dt=s47.dt, x0=s47.x0)
    if verbose:
        print(f"ctlib warm: Cartesian computed torque ready ({time.perf_counter() - t0:.1f} s)", flush=True)
    t0 = time.perf_counter()           # Section 4.4's PUMA 560 in 3-D: its loop is the longest compile (~30 s)
    puma = arms.puma560()
    simulate(puma, controllers.computed_torque(puma, 100.0, 20.0), paths.constant(np.full(puma.n, 0.1)),
             t_final=0.02, dt=0.005)
    if verbose:
        print(f"ctlib warm: {puma.name}: loop ready ({time.perf_counter() - t0:.1f} s)", flush=True)
    png.prepare(verbose=False)        # the live figures' frame encoder (about 3 s the first time)
    return time.perf_counter() - start


if __name__ == "__main__":
    total = warm()
    print(f"ctlib warm: done in {total:.1f} s", flush=True)
    sys.exit(0)
