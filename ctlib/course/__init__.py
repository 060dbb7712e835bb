"""The course layer: what the notebooks share beyond the library.

Each idea has one contract:

* :mod:`ctlib.course.setups` - the book's examples (arm, path, start, gains), each written once;
* :mod:`ctlib.course.figures` - the figure factory and the house style;
* :mod:`ctlib.course.dashboards` - sliders around a plain ``update(**params)`` function;
* :mod:`ctlib.course.canvas` - the dashboards' live figures, redrawn as little as possible;
* :mod:`ctlib.course.motion` - the arm in motion at time t, linked to the time plots;
* :mod:`ctlib.course.checks` - the exercise checks, registered by problem number
  (reached from a notebook as ``ctlib.exercises.check_4_2_1``).

The library proper (dynamics, paths, simulation, laws) never imports from here.
"""
from . import canvas, checks, dashboards, figures, motion, setups

__all__ = ["canvas", "checks", "dashboards", "figures", "motion", "setups"]
