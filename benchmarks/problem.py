# benchmarks/problem.py - the chapter's problems, stated once for every contender
"""Example 4.4-1 / 4.5-1 of Lewis, Dawson & Abdallah, as numbers and plain functions.

Every contender simulates the same closed loop:

* the two-link planar elbow arm of Figure 4.2.1: point masses ``m1 = m2 = 1`` kg
  at the ends of links ``a1 = a2 = 1`` m, ``g = 9.8`` m/s^2 along -y (the arm
  moves in the vertical x-y plane), theta1 from the x axis, theta2 *relative*
  to link 1, no friction;
* PD computed torque ``tau = M(q) (qdd_d + kv e' + kp e) + N(q, qd)`` with
  ``kp = 100``, ``kv = 20`` (omega_n = 10 rad/s, critical damping);
* the reference ``theta1_d = 0.1 sin(pi t)``, ``theta2_d = 0.1 cos(pi t)``,
  evaluated at every Runge-Kutta stage (continuous control) or at the samples
  (digital control);
* 10 s from ``q = qd = 0``, classical RK4 with ``dt = 1 ms``; digital control
  samples every ``Ts`` (5 ms in Example 4.5-1) and holds the torque (ZOH).

A contender returns a :class:`Trajectory`; the harness compares its ``q`` with
ctlib's (the tracking errors differ by the same amount, ``e = q_d - q``).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

M1 = M2 = 1.0          # kg, point masses at the distal ends of the links
A1 = A2 = 1.0          # m, link lengths
G = 9.8                # m/s^2, along -y
KP, KV = 100.0, 20.0   # outer-loop PD gains of Example 4.4-1
T_FINAL = 10.0         # s
DT = 1e-3              # s, RK4 step (the book's T_R); also the output grid
TS = 5e-3              # s, sample period of Example 4.5-1
BOUND = 100.0          # a sweep run stops when |q| or |qd| exceeds this (it diverged)

# The stability map of Section 4.5: 20 x 20 (Ts, omega_n), critical gains
# kp = omega_n^2, kv = 2 omega_n (the same grid as benchmarks/core.py).
SWEEP_TS = [float(x) for x in np.linspace(0.001, 0.1, 20).round(3)]
SWEEP_WN = [float(x) for x in np.linspace(5.0, 50.0, 20)]


def sweep_jobs():
    """The 400 (Ts, kp, kv) of the sweep, Ts-major order."""
    return [(ts, wn * wn, 2.0 * wn) for ts in SWEEP_TS for wn in SWEEP_WN]


class Trajectory(NamedTuple):
    """What a contender returns: times (K,), joint angles (K, 2), torques (K, 2) or None."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray | None = None


def desired(t):
    """(q_d, qd_d, qdd_d) at time t, as three (2,) arrays: the reference of Example 4.4-1."""
    s, c = math.sin(math.pi * t), math.cos(math.pi * t)
    w = math.pi
    return (np.array([0.1 * s, 0.1 * c]),
            np.array([0.1 * w * c, -0.1 * w * s]),
            np.array([-0.1 * w * w * s, -0.1 * w * w * c]))


def desired_floats(t):
    """The same reference as six floats (q1d, q2d, q1d', q2d', q1d'', q2d'')."""
    s, c = math.sin(math.pi * t), math.cos(math.pi * t)
    w = math.pi
    return 0.1 * s, 0.1 * c, 0.1 * w * c, -0.1 * w * s, -0.1 * w * w * s, -0.1 * w * w * c


def desired_grid(t):
    """The reference on an array of times: three (K, 2) arrays."""
    t = np.asarray(t, dtype=float)
    s, c, w = np.sin(np.pi * t), np.cos(np.pi * t), np.pi
    return (0.1 * np.stack([s, c], 1), 0.1 * w * np.stack([c, -s], 1),
            -0.1 * w * w * np.stack([s, c], 1))
