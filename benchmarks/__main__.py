# benchmarks/__main__.py - `python -m benchmarks`: ctlib against the tools a student would use
"""Time ctlib and its peers side by side on the chapter's problems; write RESULTS.md.

Run from the repository root, after ``pip install -e '.[bench]'`` (the peers
are optional: a missing one shows as "not installed")::

    python -m benchmarks                 # everything: about 10 minutes on 2 cores
    python -m benchmarks --quick         # no PUMA 560, 3 repeats
    python -m benchmarks --problems 1,2 --contenders ctlib_ref,numpy_rk4 --no-write

The problems (each contender as its users would write it, see
``benchmarks/contenders/``; the arm, controller and reference of
``benchmarks/problem.py``):

1. Example 4.4-1: PD computed torque, 10 s, RK4 at dt = 1 ms, and adaptive;
2. Example 4.5-1: digital computed torque, Ts = 5 ms, dt = 1 ms (ZOH);
3. a stability map: 400 digital runs over 20 x 20 (Ts, omega_n), each
   stopped when it diverges (|q| or |qd| > 100);
4. cold start: ctlib's sympy derivation and code generation (two-link,
   three-link planar, PUMA 560) in fresh interpreters with an empty cache
   (``benchmarks.core.rows_cold``), and every contender's import + model set-up;
5. one slider update of a 4.4-style dashboard: simulate, put the result into
   the lines of a two-row figure (errors, torques) and draw it with Agg.

Timing and agreement rules are in ``benchmarks/harness.py``.  Progress goes
to stderr, the table to stdout and, with the date, machine, load and
versions, to ``benchmarks/RESULTS.md``.
"""
from __future__ import annotations

import argparse
import dataclasses
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")            # before anything imports pyplot (Modern Robotics plots)

import numpy as np  # noqa: E402

from . import harness as H  # noqa: E402
from . import problem as P  # noqa: E402
from .contenders import MODULES, load  # noqa: E402
from .core import in_subprocess, rows_cold  # noqa: E402
from .harness import fmt  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = Path(__file__).resolve().parent / "RESULTS.md"

PROBLEMS = {
    "1": "1 · Ex. 4.4-1, 10 s",
    "2": "2 · Ex. 4.5-1, Ts = 5 ms",
    "3": "3 · 400 digital runs",
    "4": "4 · cold start",
    "5": "5 · dashboard update",
}
#: ctlib's targets (from the core issue), seconds.
TARGETS = {"1": 0.010, "2": 0.010, "3": 2.0, "5": 0.050}
#: Contenders slower than this on problem 1 are not timed as dashboards (a slider
#: that takes seconds is no slider); the table says so.
DASHBOARD_MAX = 2.0
#: The sweep runs timed for the contenders other than ctlib: 8 of the 400, spread over
#: the grid (stride 53 is prime to 20, so every row and column band is visited); their
#: time is scaled by RK4 steps to the whole sweep.
SWEEP_SAMPLE = tuple((53 * k) % 400 for k in range(8))

MODEL_CHECKS = {}                # contender -> (max |dM|, max |dN|) against ctlib


# --------------------------------------------------------------------------
# Set-up
# --------------------------------------------------------------------------
def ctlib_arm():
    import ctlib

    return ctlib.arms.two_link_planar(m1=P.M1, m2=P.M2, a1=P.A1, a2=P.A2, g=P.G)


def check_model(mass, bias, name, samples=20):
    """A peer's M(q) and N(q, qd) must equal ctlib's before its times mean anything."""
    arm = ctlib_arm()
    rng = np.random.default_rng(0)
    dM = dN = 0.0
    for _ in range(samples):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        dM = max(dM, float(np.abs(np.asarray(mass(q)) - arm.M(q)).max()))
        dN = max(dN, float(np.abs(np.asarray(bias(q, qd)) - arm.N(q, qd)).max()))
    MODEL_CHECKS[name] = (dM, dN)
    if not (dM <= 1e-9 and dN <= 1e-9):
        raise ValueError(f"its model is not the book's arm: M(q) differs from ctlib's by "
                         f"{dM:.3g}, N(q, qd) by {dN:.3g}")


def missing_row(problem, c):
    status = "not installed" if c.error.startswith("not installed") else "failed"
    return H.Row(PROBLEMS[problem], c.name, "—", status=status, note=c.error)


def find(rows, contender, method):
    return next((r for r in rows if r.contender == contender and r.method == method), None)


# --------------------------------------------------------------------------
# The problems
# --------------------------------------------------------------------------
def problem_1(contenders, ref):
    """Example 4.4-1, continuous control; returns (rows, entries)."""
    rows, entries = [], []
    for c in contenders:
        if c.error:
            rows.append(missing_row("1", c))
            continue
        for i, (label, run) in enumerate(c.methods.get("continuous", [])):
            row = H.Row(PROBLEMS["1"], c.name, label)
            if c.key == "ctlib_ref":
                row.baseline = i == 0               # ratios are to ctlib's RK4
                row.target = TARGETS["1"] if "RK4" in label else None
            rows.append(row)
            entries.append(H.Entry(row, run=lambda h, run=run: run(h)))
    H.round_robin(entries)
    for e in entries:
        if e.row.status == "ok":
            e.row.delta = H.max_deviation(e.result, ref)
    return rows, entries


def problem_2(contenders, ref):
    rows, entries = [], []
    for c in contenders:
        if c.error:
            rows.append(missing_row("2", c))
            continue
        for i, (label, run) in enumerate(c.methods.get("digital", [])):
            row = H.Row(PROBLEMS["2"], c.name, label)
            if c.key == "ctlib_ref":
                row.baseline, row.target = i == 0, TARGETS["2"]
            rows.append(row)
            entries.append(H.Entry(row, run=lambda h, run=run: run(P.TS, P.KP, P.KV, h, P.BOUND)))
    H.round_robin(entries)
    for e in entries:
        if e.row.status == "ok":
            e.row.delta = H.max_deviation(e.result, ref)
    return rows


def sweep_deviation(results, refs, horizon):
    """Largest |Δq| over the stable sweep runs; NaN if any run stops at another step than ctlib's.

    A diverging run ends when |q| or |qd| passes 100: there an adaptive solver's
    relative tolerance is an absolute error of 100 x rtol, which says nothing
    about the stability map.  What must agree there is *when* it diverged.
    """
    worst = 0.0
    for res, ref in zip(results, refs):
        end = min(ref.t[-1], horizon)
        if abs(res.t[-1] - end) > 1e-9:
            return float("nan")
        if ref.ok:
            worst = max(worst, H.max_deviation(res, ref))
    return worst


def problem_3(contenders, p2_rows):
    ctlib = contenders[0]
    jobs = P.sweep_jobs()
    H.log("  (the reference sweep: ctlib, untimed)")
    refs = ctlib.methods["sweep"][0][1](jobs)
    steps = [len(r.t) - 1 for r in refs]

    def work(h, which=range(len(jobs))):
        return float(sum(min(steps[j], round(h / P.DT)) for j in which))

    rows, entries = [], []
    for i, (label, sweep) in enumerate(ctlib.methods["sweep"]):
        row = H.Row(PROBLEMS["3"], ctlib.name, label, baseline=i == 0, target=TARGETS["3"])
        rows.append(row)
        entries.append(H.Entry(row, run=lambda h, sweep=sweep: sweep(jobs, h), work=work))
    sample = [jobs[j] for j in SWEEP_SAMPLE]
    sample_refs = [refs[j] for j in SWEEP_SAMPLE]
    for c in contenders[1:]:
        if c.error:
            rows.append(missing_row("3", c))
            continue
        for label, run in c.methods.get("digital", []):
            row = H.Row(PROBLEMS["3"], c.name, label)
            rows.append(row)
            p2 = find(p2_rows, c.name, label)
            if p2 is not None and not H.agrees(p2):
                row.status = "skipped"
                row.note = ("not timed: its answer to problem 2 disagrees with ctlib's"
                            if p2.status == "ok" else "not timed: it failed in problem 2")
                continue
            row.scaled = True
            row.add_note(f"{len(sample)} of the 400 runs timed, scaled by RK4 steps to all 400")
            entries.append(H.Entry(
                row, run=lambda h, run=run: [run(Ts, kp, kv, h, P.BOUND) for Ts, kp, kv in sample],
                work=lambda h: work(h, SWEEP_SAMPLE), full_work=work(P.T_FINAL), warm=0.05))
    H.round_robin(entries)
    for e in entries:
        if e.row.status != "ok":
            continue
        if e.row.contender == ctlib.name:
            e.row.delta = sweep_deviation(e.result, refs, e.horizon)
        else:
            e.row.delta = sweep_deviation(e.result, sample_refs, e.horizon)
    runs_ok = sum(r.ok for r in refs)
    return rows, (f"{runs_ok} of the 400 runs are stable; the other {400 - runs_ok} stop "
                  f"when they diverge; {int(sum(steps)):,} RK4 steps in all. Δe is over the "
                  f"stable runs; a diverging run must stop at the same step as ctlib's")


def problem_4(contenders, quick):
    rows = []
    H.log("  ctlib cold start (benchmarks.core.rows_cold) ...")
    for name, (t, _, _), target in rows_cold(quick):
        rows.append(H.Row(PROBLEMS["4"], "ctlib", name, times=[t], target=target))
        H.log(f"  ctlib: {name}: {fmt(t)}")
    for c in contenders:
        if c.error:
            rows.append(missing_row("4", c))
            continue
        label = "import + build the two-link arm (fresh interpreter"
        label += ", empty cache: includes the derivation)" if c.key == "ctlib_ref" else ")"
        code = f"""
            import sys, time
            sys.path.insert(0, {str(ROOT)!r})
            t = time.perf_counter()
            from benchmarks.contenders import {c.key} as contender
            contender.build()
            print(time.perf_counter() - t)"""
        row = H.Row(PROBLEMS["4"], c.name, label)
        try:
            with tempfile.TemporaryDirectory() as cache:
                row.times = [in_subprocess(code, cache)]
            H.log(f"  {c.name}: {label}: {fmt(row.times[0])}")
        except subprocess.CalledProcessError as exc:
            row.status = "failed"
            row.note = ((exc.stderr or "").strip().splitlines() or ["(no message)"])[-1]
        rows.append(row)
    return rows


def dashboard_update(run, how="draw"):
    """update(h): simulate, refresh the lines of a (errors, torques) figure, draw it.

    ``how="draw"`` renders with Agg (``canvas.draw()``); ``"png"`` makes the PNG
    that ``display(fig)`` sends to a notebook (``bbox_inches="tight"``, as the
    inline backend does); ``"frozen"`` draws like ``"draw"`` but switches the
    constrained layout off after the first draw (the axes keep their places),
    to show what the layout solver costs; ``"blit"`` draws the figure once, keeps
    it as a background and then only draws the four lines onto it (axis limits
    fixed), as an interactive backend with blitting (ipympl) could.  A
    ``Figure`` made without pyplot -- the course's figures -- has a canvas
    whose ``draw()`` does nothing, hence the explicit Agg canvas.
    """
    import ctlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    state = {}

    def update(h):
        res = run(h)
        view = res if hasattr(res, "e") else SimpleNamespace(
            t=res.t, q=res.q, e=P.desired_grid(res.t)[0] - res.q, tau=res.tau)
        if not state:                                   # the first call makes the figure
            fig, axes = state["fig"], state["axes"] = ctlib.course.figures.plot_response(view)
            canvas = FigureCanvasAgg(fig)
            for line in (line for ax in axes for line in ax.get_lines()):
                line.set_animated(how == "blit")
            canvas.draw()
            if how in ("frozen", "blit"):
                fig.set_layout_engine("none")
            state["background"] = canvas.copy_from_bbox(fig.bbox)
            return res
        fig, axes = state["fig"], state["axes"]
        ctlib.course.figures.update_lines(axes, view, rescale=how != "blit")
        if how == "png":
            fig.savefig(io.BytesIO(), format="png", bbox_inches="tight")
        elif how == "blit":
            fig.canvas.restore_region(state["background"])
            for ax in axes:
                for line in ax.get_lines():
                    ax.draw_artist(line)
            fig.canvas.blit(fig.bbox)
        else:
            fig.canvas.draw()
        return res
    return update


def problem_5(p1_entries, ref):
    rows, entries = [], []
    for e1 in p1_entries:
        r1 = e1.row
        variants = [("draw", "")]
        if r1.baseline:      # for ctlib: what the notebook really does, and a cheaper redraw
            variants += [("png", ", + PNG for display(fig) as in the notebook"),
                         ("frozen", ", layout frozen after the first draw"),
                         ("blit", ", only the lines redrawn (blitting, fixed axes)")]
        for how, suffix in variants:
            row = H.Row(PROBLEMS["5"], r1.contender, r1.method + suffix)
            rows.append(row)
            if r1.status != "ok":
                row.status, row.note = "skipped", "failed in problem 1"
            elif not H.agrees(r1):
                row.status, row.note = "skipped", "not timed: its answer to problem 1 disagrees"
            elif r1.median > DASHBOARD_MAX:
                row.status = "skipped"
                row.note = f"not timed: its simulation alone takes {fmt(r1.median)} (problem 1)"
            elif getattr(e1.result, "tau", None) is None:
                row.status, row.note = "skipped", "not timed: its result has no torques to plot"
            else:
                row.baseline = r1.baseline and how == "draw"
                # targets on what the course does; "frozen" and "blit" show what would help
                row.target = TARGETS["5"] if r1.target is not None and how in ("draw", "png") \
                    else None
                # The redraw costs the same whatever the horizon: no shortened runs; the
                # warm-up (full length) makes the figure.
                entries.append(H.Entry(row, run=dashboard_update(e1.run, how),
                                       warm=P.T_FINAL, shorten=False))
    H.round_robin(entries)
    for e in entries:
        if e.row.status == "ok":
            e.row.delta = H.max_deviation(e.result, ref)
    return rows


# --------------------------------------------------------------------------
# Machine, versions, RESULTS.md
# --------------------------------------------------------------------------
def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform
    return platform.processor() or platform.machine()


def uptime():
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def versions(contenders):
    import ctlib

    out = [f"Python {sys.version.split()[0]}", f"ctlib {ctlib.__version__}"]
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
                                capture_output=True, text=True).stdout.strip()
        if commit:
            out[-1] += f" (git {commit})"
    except OSError:
        pass
    names = ["numpy", "scipy", "sympy", "numba", "matplotlib"]
    names += [c.distribution for c in contenders if c.distribution not in names + ["ctlib"]]
    for name in names:
        try:
            out.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            out.append(f"{name} not installed")
    return out


def closing_notes(rows):
    """Each missed ctlib target with its time; then why, and what would close it.

    Misses with the same explanation (e.g. the dashboard rows) share one item.
    """
    groups = {}
    for row in rows:
        if row.contender == "ctlib" and row.missed:
            groups.setdefault((row.problem, why(row, rows)), []).append(row)
    return [f"- **{problem}**: " + "; ".join(f"{r.method}: {fmt(r.median)}" for r in missed)
            + f" (target ≤ {fmt(missed[0].target)}). {text}".rstrip()
            for (problem, text), missed in groups.items()]


def why(row, rows):
    """The explanation of a miss, from what the other rows of this run measured."""
    def median(problem, words):
        found = [r for r in rows if r.contender == "ctlib" and r.problem.startswith(problem)
                 and words in r.method and r.median is not None]
        return found[0].median if found else None

    problem, method = row.problem[0], row.method
    load = ("The machine is shared: the load in the header slows a 2-core run by tens of "
            "per cent, so a miss by a few per cent may not survive an idle machine.")
    if problem in "12":
        kept = median("1", "reference table reused")
        fresh = median("1", "RK4 (compiled)")
        table = (f" Building the reference table costs {fmt(fresh - kept)} of it (problem 1: "
                 f"{fmt(fresh)} with a new path object, {fmt(kept)} with the table reused)"
                 if kept and fresh and fresh > kept else "")
        return (f"Most of it is the compiled loop: 10,000 RK4 steps x 4 stages, each with M, N, "
                f"the control law and a Cholesky solve.{table}: numpy evaluates q_d, qd_d, "
                f"qdd_d at all 20,001 half-steps and `simulate` copies them into a table, which "
                f"it caches by the path's values (a dashboard's repeated runs reuse it). What "
                f"would close the rest: evaluate the standard paths inside the compiled loop. " + load)
    if problem == "3":
        return ("simulate_many spreads the runs over both cores with threads; with other "
                "users on the same two cores the second thread gains little (compare the "
                "one-thread row). " + load)
    if problem == "4" and "compiles" in method:
        cached = median("4", "restarted kernel")
        return ("A one-off cost: numba compiles the loop of `ctlib/simloop.py` with the arm's "
                "generated functions inlined, once per machine and arm"
                + (f"; a restarted kernel loads it from the disk cache in {fmt(cached)}"
                   if cached else "")
                + ". What would close it: pay it at set-up rather than in the first cell "
                "(`dev.py lab` running one simulation per course arm after installing), or "
                "compile less (a `run` without the options a given controller does not use).")
    if problem == "5":
        sim = median("1", "RK4 (compiled)")
        frozen, blit = median("5", "layout frozen"), median("5", "blitting")
        parts = [f"The simulation is {fmt(sim)} of it (problem 1); the rest is matplotlib."
                 if sim else "Most of it is matplotlib.",
                 "Agg redraws everything: two axes, their ticks and mathtext legends, four "
                 "10,001-point lines; the constrained-layout solver measures every text again "
                 "on each draw" + (f" (frozen after the first draw: {fmt(frozen)})"
                                   if frozen else "") + ".",
                 "In the notebook, `display(fig)` then encodes a PNG with "
                 "`bbox_inches='tight'` (the PNG row), which draws once more.",
                 "Thinning the lines does not help (text dominates); what closes it is drawing "
                 "only what changes: keep the rendered figure as a background and redraw the "
                 "four lines onto it with fixed axis limits"
                 + (f" ({fmt(blit)} with the simulation)" if blit else "")
                 + " -- blitting, which needs an interactive backend such as ipympl instead "
                 "of the inline PNG."]
        return " ".join(parts)
    return ""


def render_results(report):
    rows = [H.Row(**r) for r in report["rows"]]
    misses = closing_notes(rows)
    return "\n".join([
        "# Benchmarks: ctlib and the tools a student would use instead", "",
        "Written by `python -m benchmarks` (see `benchmarks/__main__.py`); rerun it rather "
        "than editing the numbers.", "", *report["header"], "", H.render(rows), "",
        *report["notes"], "",
        "## Where ctlib misses a target", "",
        *(misses or ["- nowhere in this run."]), ""])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="no PUMA 560; 3 repeats")
    parser.add_argument("--problems", default="1,2,3,4,5", help="e.g. 1,2")
    parser.add_argument("--contenders", default=",".join(MODULES),
                        help=f"modules of benchmarks/contenders (ctlib_ref first): {MODULES}")
    parser.add_argument("--no-write", action="store_true", help="do not write RESULTS.md")
    parser.add_argument("--output", default=str(RESULTS), help="where to write the results")
    parser.add_argument("--save-json", metavar="PATH", help="also keep the raw rows as JSON")
    parser.add_argument("--render", metavar="JSON",
                        help="no timing: write RESULTS.md again from rows saved by --save-json")
    args = parser.parse_args(argv)
    if args.render:
        report = json.loads(Path(args.render).read_text(encoding="utf-8"))
        Path(args.output).write_text(render_results(report), encoding="utf-8")
        H.log(f"wrote {args.output}")
        return
    problems = args.problems.split(",")
    keys = [k.strip() for k in args.contenders.split(",") if k.strip()]
    if keys[0] != "ctlib_ref":
        keys.insert(0, "ctlib_ref")
    if args.quick:
        H.REPEATS = 3
    started, load_before = time.strftime("%Y-%m-%d %H:%M"), uptime()
    t0 = time.perf_counter()
    loads = []

    def begin(number, what):
        loads.append(f"{number}: {os.getloadavg()[0]:.1f}")
        H.log(f"problem {number}: {what} (load {os.getloadavg()[0]:.1f})")

    contenders = load(keys, check_against=check_model)
    ctlib_c = contenders[0]
    if ctlib_c.error:
        sys.exit(f"ctlib itself is not usable: {ctlib_c.error}")
    for c in contenders:
        H.log(f"{c.name}: {c.error or 'ready'}")
    # The trajectories everyone is compared with (untimed; ctlib's RK4 at dt = 1 ms).
    ref_1 = ctlib_c.methods["continuous"][0][1](P.T_FINAL)
    ref_2 = ctlib_c.methods["digital"][0][1](P.TS, P.KP, P.KV, P.T_FINAL, P.BOUND)

    rows, notes = [], []
    p1_entries, p2_rows = [], []
    if "1" in problems or "5" in problems:
        begin(1, "Example 4.4-1")
        p1_rows, p1_entries = problem_1(contenders, ref_1)
        rows += p1_rows if "1" in problems else []
    if "2" in problems or "3" in problems:
        begin(2, "Example 4.5-1")
        p2_rows = problem_2(contenders, ref_2)
        rows += p2_rows if "2" in problems else []
    if "3" in problems:
        begin(3, "the sweep")
        p3_rows, sweep_note = problem_3(contenders, p2_rows)
        rows += p3_rows
        notes.append(f"- Problem 3: {sweep_note}.")
    if "4" in problems:
        begin(4, "cold start")
        rows += problem_4(contenders, args.quick)
    if "5" in problems:
        begin(5, "dashboard update")
        rows += problem_5(p1_entries, ref_1)

    print(H.render(rows))
    elapsed = time.perf_counter() - t0
    header = [
        f"- **Date**: {started} (the run took {elapsed / 60:.1f} min)",
        f"- **Machine**: {cpu_model()}, {os.cpu_count()} cores, shared with other users "
        f"(their tests and notebooks ran meanwhile). `uptime` before: `{load_before}`; "
        f"after: `{uptime()}`; 1-minute load at the start of each problem: "
        f"{', '.join(loads)}",
        f"- **Versions**: {', '.join(versions(contenders))}",
        f"- **Rules**: all contenders in one process, interleaved round-robin after a warm-up; "
        f"median of up to {H.REPEATS} timed calls (fewer for slow ones: at most "
        f"{H.BUDGET:g} s each); \"≈\" marks a median scaled from a shorter run (the note "
        f"says how); × ctlib is the ratio to the median of ctlib's first row in the same "
        f"problem; max abs Δe is the largest |e − e_ctlib| in rad, in bold above "
        f"{H.TOLERANCE:g} (see `benchmarks/harness.py`).",
    ]
    if MODEL_CHECKS:
        notes.append("- Model checks before timing (20 random q, qd against ctlib): " + "; ".join(
            f"{name}: max |ΔM| = {dM:.1e}, max |ΔN| = {dN:.1e}"
            for name, (dM, dN) in MODEL_CHECKS.items()))
    report = {"header": header, "notes": notes, "rows": [dataclasses.asdict(r) for r in rows]}
    if args.save_json:
        Path(args.save_json).write_text(json.dumps(report, indent=1), encoding="utf-8")
    if not args.no_write:
        Path(args.output).write_text(render_results(report), encoding="utf-8")
        H.log(f"wrote {args.output}")


if __name__ == "__main__":
    main()
