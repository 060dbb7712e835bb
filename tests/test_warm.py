"""`python -m ctlib.course.warm` (run by `dev.py lab`) leaves nothing for a student's first cell to compile."""
import os
import subprocess
import sys

import pytest

import ctlib

FIRST_CELL = """
import math, ctlib, ctlib.course.setups
arm = ctlib.arms.two_link_polar()
ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
ctlib.simulate(arm, ctlib.controllers.pd_gravity(arm, 100.0, 20.0), ref, 0.1)
ctlib.simulate(arm, ctlib.controllers.digital_computed_torque(arm, 100.0, 20.0), ref, 0.1, Ts=0.01)
s = ctlib.course.setups.example("4.7")                    # Section 4.7's Cartesian run
ctlib.cartesian.simulate_cartesian(s.arm, ctlib.cartesian.cartesian_computed_torque(s.arm, s.reference, 100.0, 20.0),
                                   0.1, dt=s.dt, x0=s.x0)
print("done")
"""


@pytest.mark.slow
def test_after_warming_a_fresh_process_compiles_nothing(tmp_path):
    """With an empty cache of its own (so it can fail): warm, then a student's first cell."""
    env = dict(os.environ, CTLIB_CACHE_DIR=str(tmp_path / "cache"))
    warm = subprocess.run([sys.executable, "-m", "ctlib.course.warm"], capture_output=True, text=True,
                          timeout=900, env=env)
    assert warm.returncode == 0, warm.stderr[-2000:]
    assert "ctlib warm: done" in warm.stdout
    assert "compiling the simulation loop" in warm.stdout       # it really started from nothing
    def numba_files():
        return {(f.name, f.stat().st_mtime_ns) for f in (tmp_path / "cache" / "__pycache__").glob("*.nb[ic]")}

    before = numba_files()
    first = subprocess.run([sys.executable, "-c", FIRST_CELL], capture_output=True, text=True, timeout=300,
                           env=env)
    assert first.returncode == 0, first.stderr[-2000:]
    assert "done" in first.stdout and "compiling" not in first.stdout, first.stdout
    assert numba_files() == before, "numba compiled something after warming"      # its own cache files


def test_a_float_is_not_a_velocity_filter():
    arm = ctlib.arms.two_link_planar()
    with pytest.raises(TypeError, match="velocity_filter must be None or a ctlib.controllers.VelocityFilter"):
        ctlib.controllers.digital_computed_torque(arm, 100.0, 20.0, velocity_filter=0.5)
