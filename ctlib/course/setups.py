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
def planar_arm(a1=1.0, a2=1.0, g=9.8):
    """The two-link planar arm of the book (m1 = m2 = 1 kg), links a1, a2 (m), gravity g (m/s^2;
    0 for an arm moving in a horizontal plane)."""
    return arms.two_link_planar(a1=a1, a2=a2, g=g)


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


def _puma_44():
    """Joint-space computed torque (4.4.14) on the PUMA 560 (our example; the book has none): a
    rest-to-rest quintic of the first three joints to ``extra["via"]`` (rad) at 2 s and back at 4 s,
    the wrist held at 0; the arm starts at rest ``extra["start_error"]`` rad behind the path on
    joints 1-3.  RK4 with dt = 5 ms (the error then follows (4.4.15) to 1e-8 rad up to omega_n = 50)."""
    arm = arms.puma560()
    via = np.array([1.2, 0.6, -0.9, 0.0, 0.0, 0.0])
    q = np.stack([np.zeros(6), via, np.zeros(6)])
    reference = paths.quintic([0.0, 2.0, 4.0], q, np.zeros_like(q), np.zeros_like(q))
    start_error = 0.1
    x0 = np.r_[q[0] - start_error * (np.arange(6) < 3), np.zeros(6)]
    return Setup(arm=arm, reference=reference, x0=x0, gains=(100.0, 20.0), t_final=4.0, dt=5e-3,
                 extra={"via": via, "start_error": start_error})


EXAMPLES_44 = {"4.4-1": _example_441, "4.4-2": _example_442, "4.4-PUMA": _puma_44}

# ===================================================================== 4.5
def _example_451():
    """Example 4.5-1: Example 4.4-1 under digital control, T_R = 5 ms; extra["periods"] = the T of 4.5-1a."""
    return Setup(arm=planar_arm(), reference=sinusoid_441(), x0=np.zeros(4), gains=(100.0, 20.0),
                 t_final=10.0, dt=0.005, extra={"periods": (0.005, 0.02, 0.05, 0.1), "nu": 0.1})


EXAMPLES_45 = {"4.5-1": _example_451}

# ===================================================================== 4.6 and 4.7
def mismatched_arm(payload=1.0, friction=0.1):
    """The real arm of Problem 4.6-2: m2 = 1 + payload (kg), viscous and Coulomb friction
    ``friction`` (N m s/rad, N m) on both joints; the controllers believe :func:`planar_arm`."""
    f = float(friction)
    return planar_arm().with_params(m2=1.0 + payload, fv1=f, fv2=f, fd1=f, fd2=f)


@functools.lru_cache(maxsize=None)
def three_link_arm():
    """The three-link planar arm of Section 4.7 (a = 1, 1, 0.5 m, 1 kg point masses), y = (x, y, phi)."""
    return arms.three_link_planar()


def circle_421(radius=0.5, center=(2.0, 1.0)):
    """The Example 4.2-1 circle x = 2 + r cos t, y = 1 + r sin t (m), period 2 pi s (Figure 4.2.2)."""
    return paths.circle(center, radius, 2 * math.pi)


def _problem_462():
    return Setup(arm=planar_arm(), reference=sinusoid_441(), x0=np.zeros(4), gains=(100.0, 6.0),
                 t_final=4.0, dt=1e-3, extra={"plant": mismatched_arm(), "after": 2.0})


def _section_47():
    """a1 = a2 = 2 m so the circle (reach up to 2.74 m) lies inside the workspace; the hand
    starts at rest 0.2 m below the circle's start point (2.5, 1) m, elbow down."""
    from ..kinematics import two_link_ik
    return Setup(arm=planar_arm(2.0, 2.0), reference=circle_421(),
                 x0=np.r_[two_link_ik(2.5, 0.8, 2.0, 2.0), 0.0, 0.0], gains=(100.0, 20.0),
                 t_final=2 * math.pi, dt=0.005)


def _problem_473():
    """Example 4.4-3 with y_d = h(q_d) given in workspace coordinates."""
    from ..cartesian import cartesian_image
    return Setup(arm=planar_arm(), reference=cartesian_image(planar_arm(), sinusoid_441()),
                 x0=np.zeros(4), gains=(), t_final=4.0, dt=1e-3)


EXAMPLES_46_47 = {"4.6-2": _problem_462, "4.7": _section_47, "4.7-3": _problem_473}

# ===================================================================== all
def _join(*blocks):
    joined = {}
    for block in blocks:
        for number, build in block.items():
            if number in joined:
                raise ValueError(f"the set-up {number!r} is written twice in ctlib.course.setups")
            joined[number] = build
    return joined


EXAMPLES = _join(EXAMPLES_42_43, EXAMPLES_44, EXAMPLES_45, EXAMPLES_46_47)


@functools.lru_cache(maxsize=None)
def example(number):
    """The :class:`Setup` of the book's Example or Problem ``number`` (e.g. ``"4.4-1"``,
    ``"4.6-2"``), or of a section's running example (``"4.7"``)."""
    try:
        build = EXAMPLES[number]
    except KeyError:
        raise KeyError(f"no set-up for Example {number!r}; known: {', '.join(EXAMPLES)}") from None
    return build()
