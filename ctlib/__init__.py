"""ctlib: computed-torque control of robot manipulators, taught interactively.

The package follows Chapter 4 of Lewis, Dawson & Abdallah, *Robot Manipulator
Control*: symbolic arm dynamics (:mod:`ctlib.symbolic`, :mod:`ctlib.arms`),
paths (:mod:`ctlib.paths`, Section 4.2), simulation (:mod:`ctlib.simulate`,
Section 4.3), the control laws of the chapter (:mod:`ctlib.laws`, written as
plain functions and compiled by :mod:`ctlib.jit`) with their parameters
(:mod:`ctlib.controllers`, Sections 4.4-4.6), digital control
(:mod:`ctlib.digital`, Section 4.5) and Cartesian control
(:mod:`ctlib.cartesian`, Section 4.7).

``ctlib.RUNNING_AS_TEST`` is true when the notebooks run as tests (the
environment variable ``CTLIB_TEST`` is set, as the test configuration does).
Notebooks use it only to shorten long runs, never to skip code.
"""
import os

__version__ = "0.1.0"

#: True when the course runs as a test; use it only to shorten long runs.
RUNNING_AS_TEST = os.environ.get("CTLIB_TEST", "") not in ("", "0")

from . import arms, cartesian, controllers, digital, jit, kinematics, laws, paths  # noqa: E402
from . import course, exercises  # noqa: E402
from .simulate import SimulationBatchError, SimulationResult, simulate, simulate_many  # noqa: E402

__all__ = ["arms", "cartesian", "controllers", "course", "digital", "exercises", "jit",
           "kinematics", "laws", "paths", "simulate", "simulate_many", "SimulationResult",
           "SimulationBatchError", "RUNNING_AS_TEST"]
