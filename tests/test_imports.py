"""What a student's kernel imports: the 4.4 Routh dashboard loads no sympy and no python-control.

sympy (about 35 MB) is needed only to derive an arm or to print its dynamics,
python-control only for the functions of :mod:`ctlib.digital` and
:mod:`ctlib.section46` that use it.  A kernel runs the cells of
``benchmarks.capacity.SETUP`` (the memory measured there); if one of those
modules comes in on the way, the test names the line that imported it.
(scipy is imported by numba itself, for its BLAS, and is not checked.)
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Modules the dashboard must not load.
LAZY = ("sympy", "control")

SCRIPT = """
import importlib.abc, json, sys, traceback
WATCH, first = set(sys.argv[1].split(",")), {}

class Watch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name in WATCH and name not in first:          # who imported it: the innermost ctlib line
            frames = [f for f in traceback.extract_stack() if "importlib" not in f.filename]
            ours = [f for f in frames if "ctlib" in f.filename] or frames
            first[name] = f"{ours[-1].filename}:{ours[-1].lineno}: {ours[-1].line}"
        return None

sys.meta_path.insert(0, Watch())
from benchmarks.capacity import SETUP
exec(SETUP)
print(json.dumps(first))
"""


def test_the_routh_dashboard_imports_no_sympy_and_no_control():
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-c", SCRIPT, ",".join(LAZY)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    imported = json.loads(done.stdout.strip().splitlines()[-1])
    assert not imported, "the Routh dashboard's kernel imports " + "; ".join(
        f"{name} (first from {where})" for name, where in imported.items())


def test_an_arm_built_without_sympy_still_has_its_chain_and_derivation():
    from ctlib import arms

    arm = arms.two_link_planar(m2=2.0)
    assert arm.name == "two-link planar elbow arm" and arm.chain.n == 2
    assert arm.with_params(m2=3.0).same_structure(arm)
    assert arm.symbolic.M.shape == (2, 2)
