# benchmarks/laws.py - control laws written as plain Python: how fast, how soon
"""Time laws a student writes as plain functions against the built-in ones.

Run from the repository root (after ``python3 dev.py test`` made .venv)::

    .venv/bin/python -m benchmarks.laws                    # print the table
    .venv/bin/python -m benchmarks.laws --write            # and put it into RESULTS.md
    .venv/bin/python -m benchmarks.laws --before OLD_CHECKOUT   # also time another checkout

The rows are the targets of the plain-Python-laws issue: a new 10-line law
from its definition to the first result (the loop already compiled and
cached), Example 4.4-1 with that law and with the built-in one, and the
cold start (empty cache) of the first simulation.  Cold and first-use
numbers come from fresh interpreters with their own cache folder; warm
numbers are medians after a warm-up.  ``--before`` runs the same problems
with another ctlib checkout (e.g. the commit before the change), whose
plain-function laws had the form ``tau = f(t, q, qd, ref)``.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
BEGIN, END = "<!-- laws: begin -->", "<!-- laws: end -->"

SETUP = """
import math, statistics, time
import numpy as np
import ctlib
arm = ctlib.arms.two_link_planar()
ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, math.pi / 2])

def median(fn, k=7):
    fn()
    ts = []
    for _ in range(k):
        t0 = time.perf_counter(); fn(); ts.append(time.perf_counter() - t0)
    return statistics.median(ts)
"""

STUDENT_LAW = """
M, N = arm.jit.M, arm.jit.N
def computed_torque(t, q, qd, q_d, qd_d, qdd_d, p):
    kp, kv = p[0], p[1]
    e, ed = q_d - q, qd_d - qd
    return M(q) @ (qdd_d + kv * ed + kp * e) + N(q, qd)
"""

#: name -> (code printing one number, cache: "warm" (shared, filled first) or "cold")
NEW = {
    "warm_cache": ("""
        res = ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 100.0, 20.0), ref, 1.0)
        res = ctlib.simulate(arm, lambda t, q, qd, q_d, qd_d, qdd_d, p: q, ref, 0.01)
        arm.jit.M(np.zeros(2)); arm.jit.N(np.zeros(2), np.zeros(2))
        print(0.0)""", "warm"),
    "first_result": ("""
        ctlib.simulate(arm, ctlib.controllers.zero_torque(), None, 0.01)   # numba set up
        t0 = time.perf_counter()
        exec(STUDENT_LAW)
        ctlib.simulate(arm, computed_torque, ref, 10.0, dt=1e-3, params=[100.0, 20.0])
        print(time.perf_counter() - t0)""", "warm"),
    "restart_fill": ("""
        import os, runpy
        path = os.path.join(os.environ["CTLIB_CACHE_DIR"], "student_law.py")
        with open(path, "w") as fh:
            fh.write("import ctlib\\narm = ctlib.arms.two_link_planar()\\n" + STUDENT_LAW)
        law = runpy.run_path(path)["computed_torque"]
        ctlib.simulate(arm, law, ref, 10.0, dt=1e-3, params=[100.0, 20.0])
        print(0.0)""", "warm"),
    "restart": ("""
        import os, runpy
        law = runpy.run_path(os.path.join(os.environ["CTLIB_CACHE_DIR"], "student_law.py"))
        ctlib.simulate(arm, ctlib.controllers.zero_torque(), None, 0.01)   # numba set up
        t0 = time.perf_counter()
        ctlib.simulate(arm, law["computed_torque"], ref, 10.0, dt=1e-3, params=[100.0, 20.0])
        print(time.perf_counter() - t0)""", "warm"),
    "student": ("""
        exec(STUDENT_LAW)
        print(median(lambda: ctlib.simulate(arm, computed_torque, ref, 10.0, dt=1e-3,
                                            params=[100.0, 20.0])))""", "warm"),
    "builtin": ("""
        ct = ctlib.controllers.computed_torque(arm, 100.0, 20.0)
        print(median(lambda: ctlib.simulate(arm, ct, ref, 10.0, dt=1e-3)))""", "warm"),
    "digital": ("""
        dig = ctlib.controllers.digital_computed_torque(arm, 100.0, 20.0)
        print(median(lambda: ctlib.simulate(arm, dig, ref, 10.0, dt=1e-3, Ts=5e-3)))""", "warm"),
    "cold": ("""
        t0 = time.perf_counter()
        ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 100.0, 20.0), ref, 10.0)
        print(time.perf_counter() - t0)""", "cold"),
}

#: the same problems for a checkout from before the change (laws as f(t, q, qd, ref))
OLD = {
    "warm_cache": NEW["warm_cache"][0].replace(
        "res = ctlib.simulate(arm, lambda t, q, qd, q_d, qd_d, qdd_d, p: q, ref, 0.01)\n", "")
    .replace("arm.jit.M(np.zeros(2)); arm.jit.N(np.zeros(2), np.zeros(2))", ""),
    "student": """
        ct = ctlib.controllers.computed_torque(arm, 100.0, 20.0)
        def law(t, q, qd, r):
            kp, kv = 100.0, 20.0
            e, ed = r.q - q, r.qd - qd
            return arm.M(q) @ (r.qdd + kv * ed + kp * e) + arm.N(q, qd)
        print(median(lambda: ctlib.simulate(arm, law, ref, 10.0, dt=1e-3), 1))""",
    "builtin": NEW["builtin"][0],
    "digital": NEW["digital"][0],
    "cold": NEW["cold"][0],
}


def run(code, cache, pythonpath=None):
    env = dict(os.environ, CTLIB_CACHE_DIR=cache, OMP_NUM_THREADS="1")
    env.pop("CTLIB_TEST", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    text = SETUP + f"STUDENT_LAW = {STUDENT_LAW!r}\n" + textwrap.dedent(code)
    out = subprocess.run([sys.executable, "-c", text], env=env, check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir()).stdout
    return float(out.strip().splitlines()[-1])


def measure(problems, pythonpath=None):
    results = {}
    with tempfile.TemporaryDirectory() as warm:
        for name, spec in problems.items():
            code, kind = spec if isinstance(spec, tuple) else (spec, "warm" if name != "cold" else "cold")
            if kind == "cold":
                with tempfile.TemporaryDirectory() as cold:
                    results[name] = run(code, cold, pythonpath)
            else:
                results[name] = run(code, warm, pythonpath)
    return results


def fmt(s):
    if s is None:
        return ""
    return f"{s * 1e3:.1f} ms" if s < 1 else f"{s:.2f} s"


def table(new, old):
    ratio = new["student"] / new["builtin"]
    rows = [
        ("a new 10-line law, definition to first result (loop cached; after the kernel's "
         "first simulation)", new["first_result"],
         old.get("student"), "<= 1 s (goal 0.3 s)", new["first_result"] <= 1.0),
        ("the same law in a restarted kernel (kept on disk), to first result, after the "
         "kernel's first simulation", new["restart"],
         old.get("student"), "", None),
        ("Example 4.4-1 with the student's CT law (10 s, dt = 1 ms)", new["student"],
         old.get("student"), f"<= 3 x built-in ({ratio:.2f} x)", ratio <= 3.0),
        ("Example 4.4-1 with the built-in law", new["builtin"], old.get("builtin"),
         "<= 10 ms (goal 5 ms)", new["builtin"] <= 0.010),
        ("Example 4.5-1, digital, Ts = 5 ms", new["digital"], old.get("digital"), "", None),
        ("cold start: first simulation, empty cache", new["cold"], old.get("cold"), "<= 5 s",
         new["cold"] <= 5.0),
    ]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [f"Measured {time.strftime('%Y-%m-%d %H:%M')} by `python -m benchmarks.laws`, "
             f"{os.cpu_count()} CPUs, 1-minute load {load:.1f} at the end (other work ran "
             "meanwhile: read the times as upper bounds). \"before\" is the checkout before "
             "the change, where a student's law `f(t, q, qd, ref)` ran in plain Python (so its first "
             "result took one whole slow run).",
             "", "| problem | now | before | target | |", "|---|---:|---:|---|---|"]
    for name, now, before, target, ok in rows:
        verdict = "" if ok is None else ("ok" if ok else "**missed**")
        lines.append(f"| {name} | {fmt(now)} | {fmt(before)} | {target} | {verdict} |")
    return "\n".join(lines)


def write(text):
    old = RESULTS.read_text(encoding="utf-8") if RESULTS.exists() else ""
    block = f"{BEGIN}\n## Control laws written as plain Python\n\n{text}\n{END}"
    if BEGIN in old:
        old = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block, old, flags=re.S)
    else:
        old = old.rstrip() + "\n\n" + block + "\n"
    RESULTS.write_text(old, encoding="utf-8")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", help="another ctlib checkout to time the same problems with")
    parser.add_argument("--write", action="store_true", help="write the table into RESULTS.md")
    args = parser.parse_args(argv)
    new = measure(NEW, str(ROOT))
    old = measure(OLD, str(Path(args.before).resolve())) if args.before else {}
    text = table(new, old)
    print(text)
    if args.write:
        write(text)


if __name__ == "__main__":
    main()
