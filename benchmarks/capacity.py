# benchmarks/capacity.py - how many students moving sliders one machine serves
"""Start K kernels, each with a course dashboard, and play a student moving a slider in each.

Run from the repository root::

    .venv/bin/python -m benchmarks.capacity            # K = 1, 2, 4, 8, 16; print the table
    .venv/bin/python -m benchmarks.capacity --write    # and put it into RESULTS.md
    .venv/bin/python -m benchmarks.capacity --smoke    # K = 2 for a few seconds (a test runs it)

Each kernel (ipykernel, started by jupyter_client as JupyterLab starts one)
runs the cells a student runs for the Routh dashboard of notebook 4.4: the
notebook's PID computed-torque law, written in the cell, and
``ctlib.section44.routh_dashboard(law)``; ``dash.widget()`` makes its figure a
live ipympl canvas, so every move re-simulates 10 s of Example 4.4-1 and
redraws the canvas (a blit, or a full drawing when the limits change, and
the PNG frame ipympl sends).  A student then moves the ``ki`` slider at a
steady rate (``--rate`` moves per second, a new value each time) by setting
the slider's value, as the page's widget message does.  The latency of a
move is request sent -> reply received (the kernel's update, simulation and
redraw, and the queueing behind other kernels).  All K kernels play at the
same time for ``--seconds``; kernels are started and set up once, before the
first timed step, and the first K of them play at step K.

Memory is each kernel's resident set (``VmRSS`` of ``/proc/<pid>/status``)
after its dashboard is drawn, and after the moves; CPU is the kernel's own
user + system time per move (``/proc/<pid>/stat``).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time

from jupyter_client.manager import KernelManager

from benchmarks.image import ROOT, write as write_results

BEGIN, END = "<!-- capacity: begin -->", "<!-- capacity: end -->"

#: The student's cells: the notebook's law, then the dashboard drawn on a live canvas.
SETUP = '''
import os, numpy as np
import ctlib
from ctlib import section44 as s44
from ctlib.course import setups
inverse_dynamics = setups.example("4.4-1").arm.jit.inverse_dynamics

def pid_computed_torque(t, q, qd, q_d, qd_d, qdd_d, p, eps, deps):
    kp, kv, ki = p[0], p[1], p[2]
    deps[:] = q_d - q
    return inverse_dynamics(q, qd, qdd_d + kv * (qd_d - qd) + kp * (q_d - q) + ki * eps)

dash = s44.routh_dashboard(pid_computed_torque)
box = dash.widget()
assert dash.error is None, dash.text
'''
#: One move of the slider (a value the controls accept).
MOVE = "dash.controls['ki'].value = {value}; assert dash.error is None"
#: The values the student moves through (k_i, stable and not: the limits change sometimes).
VALUES = [300.0, 500.0, 800.0, 1200.0, 1600.0, 2500.0, 1000.0, 700.0, 400.0, 200.0]


def rss_mb(pid):
    """Resident memory of process ``pid`` in MB (VmRSS)."""
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for process {pid}")


def unique_mb(pid):
    """Memory only process ``pid`` uses, in MB (USS: private pages of /proc/<pid>/smaps_rollup);
    RSS also counts the shared libraries (numba's LLVM, scipy, ...) that K kernels share."""
    total = 0
    with open(f"/proc/{pid}/smaps_rollup") as fh:
        for line in fh:
            if line.startswith(("Private_Clean:", "Private_Dirty:")):
                total += int(line.split()[1])
    return total / 1024


def cpu_seconds(pid):
    """User + system CPU time of process ``pid`` so far (s)."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Student:
    """One kernel with the dashboard drawn, and the client that moves its slider."""

    def __init__(self):
        env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
        env.pop("CTLIB_TEST", None)                 # the full 10 s runs a student gets
        env.pop("MPLBACKEND", None)
        self.km = KernelManager(kernel_name="python3")
        self.km.start_kernel(env=env)
        self.kc = self.km.client()
        self.kc.start_channels()
        self.kc.wait_for_ready(timeout=120)
        self.pid = self.km.provisioner.process.pid

    def run(self, code, timeout=300):
        """Execute ``code``; seconds from request to reply.  Raises if it failed."""
        start = time.perf_counter()
        msg_id = self.kc.execute(code, silent=True, store_history=False)
        while True:
            reply = self.kc.get_shell_msg(timeout=timeout)
            if reply["parent_header"].get("msg_id") == msg_id:
                break
        seconds = time.perf_counter() - start
        content = reply["content"]
        if content["status"] != "ok":
            raise RuntimeError(f"kernel {self.pid}: {content.get('ename')}: {content.get('evalue')}")
        return seconds

    def play(self, rate, seconds, offset, first, out):
        """Move the slider ``rate`` times a second for ``seconds``, from ``offset`` s on and from
        ``VALUES[first]``; the latencies are appended to ``out``."""
        start = time.perf_counter() + offset
        n = int(rate * seconds)
        for i in range(n):
            wait = start + i / rate - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            out.append(self.run(MOVE.format(value=VALUES[(first + i) % len(VALUES)])))

    def stop(self):
        self.kc.stop_channels()
        self.km.shutdown_kernel(now=True)


def percentile(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(round(q * (len(values) - 1))))]


def step(students, rate, seconds):
    """All ``students`` play at once; one row of the table (a dict)."""
    latencies = [[] for _ in students]
    cpu0 = [cpu_seconds(s.pid) for s in students]
    threads = [threading.Thread(target=s.play, args=(rate, seconds, k / (rate * len(students)), k, latencies[k]))
               for k, s in enumerate(students)]            # the students' moves spread over a period
    wall = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - wall
    moves = sum(len(x) for x in latencies)
    cpu = sum(cpu_seconds(s.pid) - c for s, c in zip(students, cpu0))
    everything = [x for lat in latencies for x in lat]
    return {"K": len(students), "moves": moves, "median": statistics.median(everything),
            "p95": percentile(everything, 0.95), "max": max(everything),
            "cpu_per_move": cpu / moves, "load": cpu / wall,
            "rss": [rss_mb(s.pid) for s in students], "uss": [unique_mb(s.pid) for s in students]}


def measure(ks=(1, 2, 4, 8, 16), rate=2.0, seconds=15.0, verbose=True):
    """Start max(ks) kernels, set each up, and run :func:`step` for every K; (rows, setup info)."""
    students = []
    try:
        t0 = time.perf_counter()
        first = Student()                     # alone first: it compiles what the cache lacks
        setup_first = first.run(SETUP)
        students.append(first)
        for _ in range(max(ks) - 1):
            students.append(Student())
        setups = [s.run(SETUP) for s in students[1:]]
        drawn = [rss_mb(s.pid) for s in students]
        info = {"uss_drawn": [unique_mb(s.pid) for s in students], "first_setup": setup_first, "setup": statistics.median(setups) if setups else setup_first,
                "rss_drawn": drawn, "start": time.perf_counter() - t0}
        if verbose:
            print(f"{len(students)} kernels ready in {info['start']:.0f} s; RSS after drawing "
                  f"{min(drawn):.0f}-{max(drawn):.0f} MB", file=sys.stderr, flush=True)
        rows = []
        for k in ks:
            row = step(students[:k], rate, seconds)
            rows.append(row)
            if verbose:
                print(f"K = {k}: median {1e3 * row['median']:.0f} ms, p95 {1e3 * row['p95']:.0f} ms, "
                      f"{row['moves']} moves", file=sys.stderr, flush=True)
        return rows, info
    finally:
        for s in students:
            s.stop()


def table(rows, info, rate, seconds):
    """The Markdown of one run of :func:`measure`."""
    drawn = info["rss_drawn"]
    lines = [f"Measured {time.strftime('%Y-%m-%d %H:%M')} by `python -m benchmarks.capacity`, "
             f"{os.cpu_count()} CPUs (other work may have run meanwhile; 1-minute load "
             f"{os.getloadavg()[0]:.1f} at the end). Each kernel: the notebook's PID computed-torque law "
             "and the 4.4 Routh dashboard on a live ipympl canvas (`dash.widget()`); each student moves "
             f"`ki` {rate:g} times a second, a new value each time, for {seconds:g} s, all K at once. "
             "Latency: request sent -> reply (simulate 10 s of Example 4.4-1 + redraw + queueing). "
             f"Setting up a kernel (import, law, dashboard, first frame) took {info['first_setup']:.1f} s "
             f"for the first and {info['setup']:.1f} s (median) for the others (cache warm). Memory "
             f"after the dashboard is drawn: {statistics.median(drawn):.0f} MB per kernel (median; "
             f"{min(drawn):.0f}-{max(drawn):.0f}); of it private to the kernel (USS, the rest is shared "
             f"libraries such as numba's LLVM): {statistics.median(info['uss_drawn']):.0f} MB.",
             "",
             "| K kernels | moves | median | p95 | max | kernel CPU per move | cores busy | "
             "RSS per kernel after (median, max) | USS per kernel (median) | p95 <= 200 ms |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r['K']} | {r['moves']} | {1e3 * r['median']:.0f} ms | {1e3 * r['p95']:.0f} ms | "
                     f"{1e3 * r['max']:.0f} ms | {1e3 * r['cpu_per_move']:.0f} ms | {r['load']:.2f} | "
                     f"{statistics.median(r['rss']):.0f} MB, {max(r['rss']):.0f} MB | {statistics.median(r['uss']):.0f} MB | "
                     f"{'yes' if r['p95'] <= 0.2 else '**no**'} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="K = 2 for 3 s (no RESULTS.md)")
    parser.add_argument("--rate", type=float, default=2.0, help="slider moves per second per student")
    parser.add_argument("--seconds", type=float, default=15.0, help="length of each step")
    parser.add_argument("--write", action="store_true", help="put the table into RESULTS.md")
    args = parser.parse_args(argv)
    ks, seconds = ((2,), 3.0) if args.smoke else ((1, 2, 4, 8, 16), args.seconds)
    rows, info = measure(ks, args.rate, seconds)
    text = table(rows, info, args.rate, seconds)
    print(text)
    if args.write and not args.smoke:
        write_results(text, BEGIN, END, "Capacity: K students moving sliders on one machine")


if __name__ == "__main__":
    main()
