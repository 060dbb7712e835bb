# ctlib/course/setups.py - the book's set-ups, each written once
"""The arms, paths, starts and gains of the chapter's examples, each written once.

Every notebook that runs "the arm of Example 4.4-1" takes it from here, so
the same numbers never appear under two names.  Arms and paths are built
once per process and then shared: :func:`ctlib.simulate` keys its cache of
reference tables by value, so sharing is safe and fast.

>>> s = example("4.4-1")
>>> s.arm.name, s.gains, s.t_final
('two-link planar elbow arm', (100.0, 20.0), 10.0)
>>> float(s.reference(0.5)[0][0])          # theta_1d(0.5) = 0.1 sin(pi/2)
0.1
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .. import arms, paths

__all__ = ["Setup", "example", "EXAMPLES", "planar_arm", "sinusoid_441"]


@dataclass(frozen=True)
class Setup:
    """One example's arm, desired path, start, gains and run length.

    Attributes
    ----------
    arm : ctlib.arms.Arm
    reference : callable
        ``reference(t) -> (q_d, qd_d, qdd_d)``, a :mod:`ctlib.paths` object.
    x0 : numpy.ndarray
        Start state ``[q, qd]``.
    gains : tuple
        The example's gains (for computed torque ``(k_p, k_v)`` in 1/s^2, 1/s).
    t_final, dt : float
        Run length and Runge-Kutta step (s).
    extra : dict
        Anything else the example fixes (sample period, torque limit, ...).
    """

    arm: object
    reference: object
    x0: np.ndarray
    gains: tuple
    t_final: float
    dt: float
    extra: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=None)
def planar_arm(a1=1.0, a2=1.0):
    """The two-link planar arm of the book (m1 = m2 = 1 kg, g = 9.8 m/s^2), links a1, a2 (m)."""
    return arms.two_link_planar(a1=a1, a2=a2)


@functools.lru_cache(maxsize=None)
def sinusoid_441(amplitude=0.1, period=2.0):
    """theta_1d = A sin(2 pi t / P), theta_2d = A cos(2 pi t / P): Example 4.4-1, eq. (5)."""
    return paths.sinusoid([amplitude, amplitude], period, [0.0, math.pi / 2])


# Each section keeps its set-ups in its own block below (builders, then a dict
# number -> builder); EXAMPLES joins them.

# ===================================================================== 4.2 and 4.3
EXAMPLES_42_43 = {}

# ===================================================================== 4.4
def _example_441():
    """PD computed torque, omega_n = 10 rad/s, from rest at q = 0 (the book gives no start)."""
    return Setup(arm=planar_arm(), reference=sinusoid_441(), x0=np.zeros(4), gains=(100.0, 20.0),
                 t_final=10.0, dt=1e-3)


def _example_442():
    """PD vs PID computed torque, gains (k_p, k_v, k_i), against the constant disturbance tau_d (N m)."""
    return Setup(arm=planar_arm(), reference=sinusoid_441(), x0=np.zeros(4), gains=(100.0, 20.0, 500.0),
                 t_final=10.0, dt=1e-3, extra={"tau_d": (1.0, 1.0)})


EXAMPLES_44 = {"4.4-1": _example_441, "4.4-2": _example_442}

# ===================================================================== 4.5
EXAMPLES_45 = {}

# ===================================================================== 4.6 and 4.7
EXAMPLES_46_47 = {}

# ===================================================================== all
EXAMPLES = {**EXAMPLES_42_43, **EXAMPLES_44, **EXAMPLES_45, **EXAMPLES_46_47}


@functools.lru_cache(maxsize=None)
def example(number):
    """The :class:`Setup` of the book's Example ``number`` (e.g. ``"4.4-1"``)."""
    try:
        build = EXAMPLES[number]
    except KeyError:
        raise KeyError(f"no set-up for Example {number!r}; known: {', '.join(EXAMPLES)}") from None
    return build()
