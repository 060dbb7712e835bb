# benchmarks/harness.py - interleaved timing, agreement with ctlib, the markdown table
"""The machinery of ``python -m benchmarks``, kept apart so the smoke test can use it.

Timing rules (one process, all contenders side by side):

* **warm-up** -- every method runs once on a short horizon (``WARM`` s of
  simulated time) before anything is timed: ctlib loads its compiled code,
  the others import lazily-loaded parts and fill caches;
* **round-robin** -- then the methods take turns, one timed call each per
  round (the order rotates every round), so a burst of load from another
  user of the machine spreads over all of them instead of hitting one;
* **repeats** -- up to ``REPEATS`` timed calls per method, fewer for slow
  ones: a method stops once its calls have used ``BUDGET`` s (at least one
  call always counts);
* **long runs are shortened** -- a method whose warm-up predicts more than
  ``LONG`` s for the full problem is timed on a shorter horizon and its time
  scaled up by the work (simulated seconds, or RK4 steps in the sweep); the
  table marks such medians with "≈" and says by how much they were scaled.
  A fixed-step loop costs the same per step, so this changes little but the
  wall-clock time of the benchmark.

Agreement: the largest |Δe| = |Δq| (rad, both joints, all compared times)
between a method's result -- from its last timed call -- and ctlib's, on
ctlib's 1 ms grid or, for solvers with their own steps, interpolated in
ctlib's result with cubic Hermite polynomials (q and qd known; error
~1e-11 rad here).  Above ``TOLERANCE`` the table flags it: a fast wrong
answer does not count.
"""
from __future__ import annotations

import math
import statistics
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import problem as P
from .core import fmt as _fmt

TOLERANCE = 1e-6      # rad: agreement needed to count
WARM = 0.1            # s of simulated time in the warm-up call (and the shortest timed run)
REPEATS = 5           # timed calls per method, at most
BUDGET = 20.0         # s of wall-clock time per method per problem, then stop repeating
LONG = 30.0           # s: a full run predicted longer than this is timed on a shorter horizon
LONG_RUN = 10.0       # s: ... chosen to take about this long


@dataclass
class Row:
    """One line of the table."""

    problem: str
    contender: str
    method: str
    times: list = field(default_factory=list)   # s, already scaled to the full problem
    delta: float | None = None                   # max |Δe| against ctlib, rad
    target: float | None = None                  # ctlib's target for this problem, s
    baseline: bool = False                       # the ctlib row the ratios of its problem use
    scaled: bool = False                         # median extrapolated from a shorter run
    note: str = ""
    status: str = "ok"                           # "ok", "not installed", "skipped", "failed"
    why: str = ""                                # for RESULTS.md, if a target is missed

    @property
    def missed(self):
        return self.target is not None and self.median is not None and self.median > self.target

    @property
    def median(self):
        return statistics.median(self.times) if self.times else None

    def add_note(self, text):
        self.note = f"{self.note}; {text}" if self.note else text


@dataclass
class Entry:
    """A method to time: ``run(horizon)`` simulates ``horizon`` s (or the sweep up to it)."""

    row: Row
    run: Callable[[float], object]
    work: Callable[[float], float] = lambda h: h      # amount of work at a horizon
    full: float = P.T_FINAL                          # the horizon of the real problem
    full_work: float | None = None                   # work of the real problem (default work(full))
    warm: float | None = None                        # warm-up horizon (default WARM)
    shorten: bool = True                             # may a long run be timed shorter?
    horizon: float = P.T_FINAL
    scale: float = 1.0
    spent: float = 0.0
    result: object = None


def fmt(seconds):
    """benchmarks.core's µs / ms / s, and minutes or hours for the very slow."""
    if seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    if seconds >= 100:
        return f"{seconds / 60:.1f} min"
    return _fmt(seconds)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def _call(entry, horizon):
    start = time.perf_counter()
    entry.result = entry.run(horizon)
    elapsed = time.perf_counter() - start
    entry.spent += elapsed
    return elapsed


def round_robin(entries, repeats=None, budget=None, warm=WARM, long=LONG, long_run=LONG_RUN,
                quantum=0.01):
    """Time every entry (see the module docstring); fills ``entry.row.times``."""
    repeats = REPEATS if repeats is None else repeats      # read now: --quick changes them
    budget = BUDGET if budget is None else budget
    live = []
    for e in entries:
        full_work = e.work(e.full) if e.full_work is None else e.full_work
        h_warm = min(warm if e.warm is None else e.warm, e.full)
        try:
            w = _call(e, h_warm)
        except Exception as exc:                         # a contender that breaks is reported
            e.row.status = "failed"
            e.row.add_note(f"failed: {type(exc).__name__}: {exc}")
            continue
        predicted = w * e.work(e.full) / e.work(h_warm)   # one timed call at full horizon
        e.horizon = e.full
        if e.shorten and predicted > long:
            h = math.floor(e.full * long_run / predicted / quantum) * quantum
            e.horizon = max(round(h, 6), h_warm)
            e.row.scaled = True
        e.scale = full_work / e.work(e.horizon)
        if e.horizon < e.full:
            e.row.add_note(f"timed on {e.horizon:g} s of simulated time")
        if e.scale != 1:
            e.row.add_note(f"scaled ×{e.scale:.3g}")
        e.spent = 0.0
        live.append(e)
    for r in range(repeats):
        k = r % len(live) if live else 0
        for e in live[k:] + live[:k]:
            if e.row.times and (len(e.row.times) >= repeats or e.spent >= budget):
                continue
            try:
                elapsed = _call(e, e.horizon)
            except Exception as exc:
                e.row.status = "failed"
                e.row.add_note(f"failed: {type(exc).__name__}: {exc}")
                live.remove(e)
                continue
            e.row.times.append(elapsed * e.scale)
            log(f"  {e.row.contender}: {e.row.method}: {fmt(elapsed)}"
                + (f" (×{e.scale:.3g})" if e.scale != 1 else ""))


def max_deviation(traj, ref):
    """Largest |q - q_ctlib| (= |Δe|) over the times of ``traj`` that ``ref`` covers."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float)
    inside = t <= ref.t[-1] + 1e-9
    t, q = t[inside], q[inside]
    if t.size == 0:
        return math.nan
    k = np.rint(t / P.DT).astype(int)
    if np.all(np.abs(t - k * P.DT) < 1e-9):            # on ctlib's grid
        q_ref = ref.q[k]
    else:                                              # the solver's own steps
        from scipy.interpolate import CubicHermiteSpline
        q_ref = CubicHermiteSpline(ref.t, ref.q, ref.qd, axis=0)(t)
    d = np.abs(q - q_ref)
    return math.nan if not np.all(np.isfinite(d)) else float(d.max())


def agrees(row):
    return row.delta is not None and row.delta <= TOLERANCE


# --------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------
def _ratio(row, base):
    if base is None or row.median is None or base.median is None or not base.median:
        return ""
    r = row.median / base.median
    return "1" if row is base else (f"{r:.2g}" if r < 10 else f"{r:,.0f}")


def _delta(row):
    if row.delta is None:
        return ""
    if math.isnan(row.delta):
        return "**NaN / disagrees**"
    text = "0" if row.delta == 0 else f"{row.delta:.1e}"
    return f"**{text}**" if row.delta > TOLERANCE else text


def _verdict(row):
    if row.target is None or row.median is None:
        return ""
    ok = row.median <= row.target
    return f"target ≤ {fmt(row.target)}: " + ("ok" if ok else "**missed**")


def render(rows):
    """The markdown table: one line per row, problems in order, ratios to each baseline."""
    head = ("| problem | contender | method | median | min–max | runs | × ctlib | "
            "max abs Δe (rad) | note |")
    lines = [head, "|---|---|---|---:|---|---:|---:|---:|---|"]
    bases = {r.problem: r for r in rows if r.baseline and r.median is not None}
    last = None
    for row in rows:
        problem = row.problem if row.problem != last else ""
        last = row.problem
        if row.status != "ok" or row.median is None:
            lines.append(f"| {problem} | {row.contender} | {row.method} | {row.status} | | | | | "
                         f"{row.note} |")
            continue
        approx = "≈ " if row.scaled else ""
        spread = f"{fmt(min(row.times))}–{fmt(max(row.times))}" if len(row.times) > 1 else ""
        flag = ("**disagrees: a fast wrong answer does not count**"
                if row.delta is not None and not agrees(row) else "")
        note = "; ".join(x for x in (_verdict(row), flag, row.note) if x)
        lines.append(f"| {problem} | {row.contender} | {row.method} | {approx}{fmt(row.median)} "
                     f"| {spread} | {len(row.times)} | {_ratio(row, bases.get(row.problem))} | "
                     f"{_delta(row)} | {note} |")
    return "\n".join(lines)
