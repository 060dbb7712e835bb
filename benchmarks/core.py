# benchmarks/core.py - ctlib's own speed, against the targets of the core issue
"""Time ctlib on the chapter's problems and print a markdown table.

Run from the repository root (after ``python3 dev.py test`` made .venv)::

    .venv/bin/python -m benchmarks.core            # everything (PUMA: minutes on first use)
    .venv/bin/python -m benchmarks.core --quick    # skip the PUMA 560

Cold-start numbers (derivation, compilation, import) are measured in fresh
subprocesses with an empty cache folder, so they are what a student's first
run costs; warm numbers are medians of repeated calls after warm-up.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

REPEATS = 7


def median_time(fn, repeats=REPEATS):
    fn()                                      # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times), max(times)


def in_subprocess(code, cache_dir):
    """Seconds reported by ``code`` (which prints one float) in a fresh interpreter."""
    env = dict(os.environ, CTLIB_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def example_441_setup():
    import ctlib

    arm = ctlib.arms.two_link_planar()
    ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
    return ctlib, arm, ref


def rows_warm():
    ctlib, arm, ref = example_441_setup()
    ct = ctlib.controllers.computed_torque(arm, 100.0, 20.0)
    dig = ctlib.controllers.digital_computed_torque(arm, 100.0, 20.0)
    rows = []
    med = median_time(lambda: ctlib.simulate(arm, ct, ref, 10.0, dt=1e-3))
    rows.append(("Example 4.4-1, 10 s, RK4 dt = 1 ms", med, 0.010))
    med = median_time(lambda: ctlib.simulate(arm, ct, ref, 10.0, dt=1e-3, method="adaptive"), 3)
    rows.append(("Example 4.4-1, 10 s, adaptive LSODA (rtol 1e-9)", med, None))
    med = median_time(lambda: ctlib.simulate(arm, dig, ref, 10.0, dt=1e-3, Ts=5e-3))
    rows.append(("Example 4.5-1, 10 s, Ts = 5 ms, dt = 1 ms", med, 0.010))

    def sweep():
        jobs = []
        for Ts in np.linspace(0.001, 0.1, 20).round(3):
            for wn in np.linspace(5, 50, 20):
                kp, kv = ctlib.controllers.critical_gains(wn)
                jobs.append(dict(arm=arm, controller=ctlib.controllers.digital_computed_torque(
                    arm, kp, kv), reference=ref, t_final=10.0, dt=1e-3, Ts=float(Ts), bound=100.0))
        return ctlib.simulate_many(jobs)
    rows.append(("400 digital runs (20 x 20 Ts, omega_n), 10 s each", median_time(sweep, 3), 2.0))

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, axes = ctlib.course.figures.plot_response(ctlib.simulate(arm, ct, ref, 10.0))
    FigureCanvasAgg(fig)    # a Figure made without pyplot has a canvas whose draw() does nothing

    def update():
        res = ctlib.simulate(arm, ct, ref, 10.0)
        ctlib.course.figures.update_lines(axes, res)
        fig.canvas.draw()
    rows.append(("dashboard update: simulate + redraw (Agg)", median_time(update), 0.050))
    return rows


def rows_cold(quick):
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        t = in_subprocess("""
            import time; t = time.perf_counter(); import ctlib
            print(time.perf_counter() - t)""", cache)
        rows.append(("import ctlib", (t, t, t), 2.0))
        t = in_subprocess("""
            import time, ctlib; t = time.perf_counter(); ctlib.arms.two_link_planar()
            print(time.perf_counter() - t)""", cache)
        rows.append(("two-link derivation + code generation (empty cache)", (t, t, t), 1.0))
        code = """
            import time, math, ctlib
            arm = ctlib.arms.two_link_planar(); arm.M([0.0, 0.0]); arm.N([0.0, 0.0], [0.0, 0.0])
            ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])
            t = time.perf_counter()
            ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 100, 20), ref, 1.0)
            print(time.perf_counter() - t)"""
        t = in_subprocess(code, cache)
        rows.append(("warm-up: first simulation compiles the loop", (t, t, t), 5.0))
        t = in_subprocess(code, cache)
        rows.append(("same, restarted kernel (loaded from the disk cache)", (t, t, t), 5.0))
        t = in_subprocess("""
            import time, ctlib; t = time.perf_counter(); ctlib.arms.three_link_planar()
            print(time.perf_counter() - t)""", cache)
        rows.append(("three-link derivation + code generation", (t, t, t), None))
        if not quick:
            t = in_subprocess("""
                import time, ctlib; t = time.perf_counter(); ctlib.arms.puma560()
                print(time.perf_counter() - t)""", cache)
            rows.append(("PUMA 560 derivation + code generation", (t, t, t), 20.0))
            t = in_subprocess("""
                import time, numpy as np, ctlib; arm = ctlib.arms.puma560()
                t = time.perf_counter(); q = np.zeros(6)
                arm.M(q); arm.C(q, q); arm.G(q); print(time.perf_counter() - t)""", cache)
            rows.append(("PUMA 560 first M, C, G call: numba compilation", (t, t, t), None))
            t = in_subprocess("""
                import time, numpy as np, ctlib, timeit; arm = ctlib.arms.puma560(); m = arm._module
                q, qd, p = np.random.rand(6), np.random.rand(6), arm.p
                M, v = np.zeros((6, 6)), np.zeros(6)
                f = lambda: (m.mass_matrix(q, p, M), m.coriolis_matrix(q, qd, p, M), m.gravity(q, p, v))
                f(); print(min(timeit.repeat(f, number=2000, repeat=5)) / 2000)""", cache)
            rows.append(("PUMA 560 one evaluation of M, C and G", (t, t, t), 50e-6))
    return rows


def fmt(seconds):
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} µs"
    if seconds < 1:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the PUMA 560")
    args = parser.parse_args(argv)
    rows = rows_cold(args.quick) + rows_warm()
    print(f"ctlib core benchmarks ({time.strftime('%Y-%m-%d')}, {os.cpu_count()} CPUs, "
          f"Python {sys.version.split()[0]})\n")
    print("| problem | median | min-max | target | |")
    print("|---|---|---|---|---|")
    for name, (med, lo, hi), target in rows:
        verdict = "" if target is None else ("ok" if med <= target else "**missed**")
        print(f"| {name} | {fmt(med)} | {fmt(lo)}-{fmt(hi)} | "
              f"{'' if target is None else '<= ' + fmt(target)} | {verdict} |")


if __name__ == "__main__":
    main()
