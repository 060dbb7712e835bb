# benchmarks/image.py - the class image, simulated: a read-only warm cache, a student's first run
"""Simulate the image ``binder/`` builds, and time a student's first simulations in it.

Run from the repository root::

    .venv/bin/python -m benchmarks.image            # print the table
    .venv/bin/python -m benchmarks.image --write    # and put it into RESULTS.md
    .venv/bin/python -m benchmarks.image --notebooks all --write   # the notebooks too (~15 min)

There is no docker here, so the image is imitated step by step.  As
``binder/postBuild`` does: ``python -m ctlib.course.warm`` with
``CTLIB_CACHE_DIR`` set to a fresh folder (the shipped cache), with
``--notebooks`` every notebook run once into it as well (nbconvert, test
mode), then ``chmod -R a-w`` on it.  As ``binder/start`` does: each row runs in a fresh
interpreter with ``CTLIB_SYSTEM_CACHE`` naming that folder, as a student:
an empty ``HOME`` of its own and, when this runs as root (who may write
anywhere), another user (``setpriv``, uid 65534), so the read-only folder
really is read-only.  ``NUMBA_CPU_NAME`` is set in both steps as the binder
files set it (``--cpu``).

Each row reports the time to ``import ctlib``, to the end of the first
simulation (arm, controller and a 10 s run of Example 4.4-1's path), and a
second identical run; "compiled" counts numba files the student's process
wrote (a real file, not a link to the shipped cache, in its own cache) and
numba's own cache misses of the generated modules' functions (dispatcher
``stats``).  Target: first simulation <= 1 s and nothing compiled.  With
``--notebooks`` a second table: each notebook run top to bottom by a student
(nbconvert in a fresh kernel, as that user), its cells' times as nbclient
records them, and the numba files the student's kernel wrote.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
BEGIN, END = "<!-- image: begin -->", "<!-- image: end -->"
STUDENT_UID = 65534            # "nobody": only when this runs as root

#: One student's first cell: ``ARM`` and ``LAW`` are filled in per row.
FIRST_RUN = """
import json, sys, time, warnings
warnings.simplefilter("error")        # a CacheWarning (fallback, stale code) fails the row
t0 = time.perf_counter()
import math
import numpy as np
import ctlib
from ctlib import arms, cartesian, controllers, paths
t_import = time.perf_counter() - t0
t0 = time.perf_counter()
ARM
LAW
t_first = time.perf_counter() - t0
t0 = time.perf_counter()
LAW
t_second = time.perf_counter() - t0
from numba.core.registry import CPUDispatcher
hits = misses = 0
for name, module in list(sys.modules.items()):
    if name.startswith("ctlib_generated_"):
        for f in list(vars(module).values()):
            if isinstance(f, CPUDispatcher):
                hits += sum(f.stats.cache_hits.values())
                misses += sum(f.stats.cache_misses.values())
pycache = ctlib.codegen.cache_dir() / "__pycache__"
written = [p.name for p in pycache.glob("*.nb[ic]") if not p.is_symlink()] if pycache.is_dir() else []
assert res.status == "ok", res.status
print(json.dumps({"import": t_import, "first": t_first, "second": t_second, "hits": hits,
                  "misses": misses, "written": written, "cache": str(ctlib.codegen.cache_dir())}))
"""

SIMULATE = "res = ctlib.simulate(arm, {law}, ref, 10.0{extra})"
SINUSOID = "ref = paths.sinusoid([0.1] * arm.n, 2.0, [0.0] * arm.n)"
#: (row, the arm and its path, the first simulation): the course's arms as the notebooks use them.
ROWS = [
    ("4.3-4.6: two-link planar arm, computed torque", f"arm = arms.two_link_planar(); {SINUSOID}",
     SIMULATE.format(law="controllers.computed_torque(arm, 100.0, 20.0)", extra="")),
    ("4.5: two-link planar arm, digital computed torque, Ts = 5 ms",
     f"arm = arms.two_link_planar(); {SINUSOID}",
     SIMULATE.format(law="controllers.digital_computed_torque(arm, 100.0, 20.0)", extra=", Ts=0.005")),
    ("4.3: two-link polar arm, PD + gravity (quintic move, r from 1 to 1.2 m)",
     "arm = arms.two_link_polar(); ref = paths.quintic([0.0, 2.0], [[0.0, 1.0], [0.5, 1.2]], [[0.0, 0.0]] * 2, [[0.0, 0.0]] * 2)",
     SIMULATE.format(law="controllers.pd_gravity(arm, 100.0, 20.0)", extra=", x0=[0.0, 1.0, 0.0, 0.0]")),
    ("4.7: three-link planar arm, computed torque", f"arm = arms.three_link_planar(); {SINUSOID}",
     SIMULATE.format(law="controllers.computed_torque(arm, 100.0, 20.0)", extra="")),
    ("4.7: Cartesian computed torque, the circle of Section 4.7",
     "from ctlib.course import setups; s = setups.example('4.7'); arm = s.arm",
     "res = cartesian.simulate_cartesian(arm, cartesian.cartesian_computed_torque(arm, s.reference, "
     "100.0, 20.0), 10.0, x0=s.x0)"),
]


def as_student():
    """The command prefix that runs a process as a student: [] or setpriv to another user.

    Raises
    ------
    RuntimeError
        When this runs as root and ``setpriv`` is missing (root would ignore ``chmod a-w``).
    """
    if not hasattr(os, "getuid") or os.getuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        raise RuntimeError("running as root needs setpriv to act as a student (root writes "
                           "into read-only folders)")
    return ["setpriv", f"--reuid={STUDENT_UID}", f"--regid={STUDENT_UID}", "--clear-groups"]


def open_folder(parent=None):
    """A new empty folder that the student (another user, when root) can enter and read."""
    folder = Path(tempfile.mkdtemp(prefix="ctlib-image-", dir=parent))
    folder.chmod(0o755)
    return folder


def make_home(parent):
    """An empty HOME of the student's own."""
    home = parent / "home"
    home.mkdir()
    if as_student():
        os.chown(home, STUDENT_UID, STUDENT_UID)
    return home


def freeze(folder):
    """``chmod -R a-w folder`` (the shipped cache is read-only)."""
    for path in [folder, *folder.rglob("*")]:
        if not path.is_symlink():
            path.chmod(stat.S_IMODE(path.stat().st_mode) & ~0o222)


def thaw_and_remove(folder):
    """Undo :func:`freeze` and delete ``folder``."""
    for path in [folder, *folder.rglob("*")]:
        if path.is_dir() and not path.is_symlink():
            path.chmod(0o755)
    shutil.rmtree(folder, ignore_errors=True)


def environment(home, **extra):
    """A student's environment: nothing of this machine's but PATH, the venv and ctlib's checkout."""
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(home),
           "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    env.update({k: str(v) for k, v in extra.items() if v is not None})
    return env


def warm(shipped, cpu=None, timeout=900):
    """Fill ``shipped`` as binder/postBuild does (``python -m ctlib.course.warm``); seconds taken."""
    t0 = time.perf_counter()
    env = dict(os.environ, CTLIB_CACHE_DIR=str(shipped))
    env.pop("CTLIB_SYSTEM_CACHE", None)
    if cpu:
        env["NUMBA_CPU_NAME"] = cpu
    done = subprocess.run([sys.executable, "-m", "ctlib.course.warm"], env=env, capture_output=True,
                          text=True, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"warming failed:\n{done.stderr[-3000:]}")
    return time.perf_counter() - t0


def run_student(code, shipped, home, cpu=None, timeout=600):
    """Run ``code`` in a fresh interpreter as a student of the image; the CompletedProcess.

    The code is a file in ``home`` (as a notebook cell, its functions have a source that
    ctlib can read, so a student's law is compiled into a file of their cache).
    """
    env = environment(home, CTLIB_SYSTEM_CACHE=shipped, NUMBA_CPU_NAME=cpu)
    cell = home / "first_cell.py"
    cell.write_text(code, encoding="utf-8")
    cell.chmod(0o644)
    return subprocess.run([*as_student(), sys.executable, str(cell)], env=env, cwd=home,
                          capture_output=True, text=True, timeout=timeout)


def run_notebooks(notebooks, out, env, prefix=()):
    """Execute ``notebooks`` as binder/postBuild does (test mode, outputs into ``out``)."""
    done = subprocess.run([*prefix, sys.executable, "-m", "nbconvert", "--to", "notebook", "--execute",
                           "--ExecutePreprocessor.timeout=600", "--output-dir", str(out),
                           *map(str, notebooks)], env=dict(env, CTLIB_TEST="1"),
                          capture_output=True, text=True, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"running the notebooks failed:\n{done.stderr[-3000:]}")


def cell_seconds(path):
    """(seconds, source) of each executed code cell of the notebook at ``path`` (nbclient's timing)."""
    from datetime import datetime

    def at(stamp):
        return datetime.fromisoformat(stamp.replace("Z", "+00:00"))

    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    out = []
    for c in cells:
        timing = c.get("metadata", {}).get("execution", {})
        if c["cell_type"] == "code" and "shell.execute_reply" in timing:
            seconds = (at(timing["shell.execute_reply"]) - at(timing["iopub.execute_input"])).total_seconds()
            out.append((seconds, "".join(c["source"])))
    return out


def notebook_run(notebook, shipped, folder, cpu=None):
    """A student runs ``notebook`` top to bottom in a fresh kernel; (cell times, files compiled)."""
    home = make_home(folder)
    copy = home / notebook.name
    shutil.copy(notebook, copy)
    if as_student():
        os.chown(copy, STUDENT_UID, STUDENT_UID)          # nbconvert writes the executed copy over it
    env = environment(home, CTLIB_SYSTEM_CACHE=shipped, NUMBA_CPU_NAME=cpu)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    run_notebooks([copy], home, env, as_student())
    pycache = home / ".cache" / "ctlib" / "__pycache__"
    written = [p.name for p in pycache.glob("*.nb[ic]") if not p.is_symlink()] if pycache.is_dir() else []
    return cell_seconds(copy), written


def first_run(arm, law, shipped, home, cpu=None):
    """One row: a fresh student's first simulation; the numbers FIRST_RUN prints."""
    code = FIRST_RUN.replace("ARM", arm).replace("LAW", law)
    done = run_student(code, shipped, home, cpu)
    if done.returncode != 0:
        raise RuntimeError(f"the student's first run failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure(cpu="generic", notebooks=(), verbose=True):
    """Warm (and run ``notebooks`` into the cache), freeze, and run every row with a new HOME
    each, then each notebook as a student; (rows, notebook rows, warm seconds, shipped MB)."""
    base = open_folder()
    try:
        shipped = base / "shipped"
        seconds = warm(shipped, cpu)
        if notebooks:
            t0 = time.perf_counter()
            env = dict(os.environ, CTLIB_CACHE_DIR=str(shipped), PYTHONPATH=str(ROOT))
            env.pop("CTLIB_SYSTEM_CACHE", None)
            if cpu:
                env["NUMBA_CPU_NAME"] = cpu
            run_notebooks(notebooks, base / "build-outputs", env)
            seconds += time.perf_counter() - t0
        size = sum(p.stat().st_size for p in shipped.rglob("*") if p.is_file()) / 1e6
        freeze(shipped)
        rows = []
        for k, (label, arm, law) in enumerate(ROWS):
            student = base / f"student{k}"
            student.mkdir()
            student.chmod(0o755)
            result = first_run(arm, law, shipped, make_home(student), cpu)
            rows.append((label, result))
            if verbose:
                print(f"{label}: first {result['first']:.2f} s, misses {result['misses']}, "
                      f"written {len(result['written'])}", file=sys.stderr, flush=True)
        nb_rows = []
        for k, notebook in enumerate(notebooks):
            folder = base / f"reader{k}"
            folder.mkdir()
            folder.chmod(0o755)
            cells, written = notebook_run(notebook, shipped, folder, cpu)
            nb_rows.append((notebook.name, cells, written))
            if verbose:
                print(f"{notebook.name}: {sum(t for t, _ in cells):.1f} s, written {len(written)}",
                      file=sys.stderr, flush=True)
        return rows, nb_rows, seconds, size
    finally:
        thaw_and_remove(base)


def notebook_table(nb_rows):
    """Markdown rows: each notebook run by a student in the image."""
    lines = ["", "", "Each notebook run top to bottom by a student in a fresh kernel of the image (nbconvert, "
             "test mode), after postBuild ran the notebooks once into the shipped cache:", "",
             "| notebook | all cells | slowest cell | first cell that simulates (the whole cell) | numba files "
             "compiled by the student |", "|---|---:|---:|---:|---:|"]
    for name, cells, written in nb_rows:
        slowest = max(cells)
        first = next(((t, src) for t, src in cells if re.search(r"simulate(_cartesian)?\(", src)
                      and not src.lstrip().startswith("def ")), None)
        lines.append(f"| {name} | {sum(t for t, _ in cells):.1f} s | {slowest[0]:.1f} s "
                     f"(`{slowest[1].splitlines()[0][:40]}`) | {f'{first[0]:.2f} s' if first else '-'} | "
                     f"{len(written)} |")
    return "\n".join(lines)


def table(rows, seconds, size, cpu, notebooks=False):
    """The Markdown of one run of :func:`measure`."""
    what = "`python -m ctlib.course.warm`" + (" and every notebook once" if notebooks else "")
    load = os.getloadavg()[0]
    lines = [f"Measured {time.strftime('%Y-%m-%d %H:%M')} by `python -m benchmarks.image`, "
             f"{os.cpu_count()} CPUs, 1-minute load {load:.1f} at the end, NUMBA_CPU_NAME="
             f"{cpu or '(unset: the host CPU)'}. Warming the shipped cache ({what}, as "
             f"binder/postBuild does) took {seconds:.0f} s and wrote "
             f"{size:.1f} MB; then `chmod -R a-w`, and each row is a fresh interpreter as "
             "another user with an empty HOME and CTLIB_SYSTEM_CACHE set (as binder/start does).",
             "",
             "| first simulation (10 s of the path, dt = 1 ms) | import ctlib | first run | "
             "second run | numba cache hits / misses | files compiled by the student | "
             "first run <= 1 s, nothing compiled |",
             "|---|---:|---:|---:|---:|---:|---|"]
    for label, r in rows:
        ok = r["first"] <= 1.0 and not r["misses"] and not r["written"]
        lines.append(f"| {label} | {r['import']:.2f} s | {r['first']:.2f} s | "
                     f"{1e3 * r['second']:.1f} ms | {r['hits']} / {r['misses']} | "
                     f"{len(r['written'])} | {'yes' if ok else '**no**'} |")
    return "\n".join(lines)


def write(text, begin=BEGIN, end=END, title="A class image that starts warm (binder/, simulated)"):
    """Put ``text`` under ``title`` between ``begin`` and ``end`` in RESULTS.md (replacing)."""
    old = RESULTS.read_text(encoding="utf-8")
    block = f"{begin}\n## {title}\n\n{text}\n{end}"
    if begin in old:
        new = re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: block, old, flags=re.S)
    else:
        new = old.rstrip("\n") + "\n\n" + block + "\n"
    RESULTS.write_text(new, encoding="utf-8")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cpu", default="generic",
                        help="NUMBA_CPU_NAME for warming and running ('host' leaves it unset; "
                             "default generic, as binder/ sets it)")
    parser.add_argument("--notebooks", default="",
                        help="also run these notebooks (comma-separated names in notebooks/, or "
                             "'all') into the cache at build time, then each as a student")
    parser.add_argument("--write", action="store_true", help="put the table into RESULTS.md")
    args = parser.parse_args(argv)
    cpu = None if args.cpu == "host" else args.cpu
    folder = ROOT / "notebooks"
    notebooks = (sorted(folder.glob("*.ipynb")) if args.notebooks == "all" else
                 [folder / n for n in args.notebooks.split(",") if n])
    rows, nb_rows, seconds, size = measure(cpu, notebooks)
    text = table(rows, seconds, size, cpu, bool(nb_rows)) + (notebook_table(nb_rows) if nb_rows else "")
    print(text)
    if args.write:
        write(text)


if __name__ == "__main__":
    main()
