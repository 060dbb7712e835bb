# benchmarks/dashboards.py - the kernel's side of every course dashboard, without a browser
"""Time each dashboard of the course in the kernel: ``python -m benchmarks.dashboards``.

Runs every code cell of each notebook in one IPython shell (as a kernel would, the live
canvases included, but with no page attached), finds the dashboards the cells built, and
moves each one's first slider (or dropdown) as the browser tests do: 8 steps up, then a
drag across the range in 20 steps.  For every move it reports the Dashboard's own
timings: ``update`` (the simulation and setting line data) and the redraw (a blit, or a
full drawing when limits or labels changed), with the frame's PNG encoding.  A dashboard
that plays the arm (``motion=``) is also played for 100 frames (4 s at 25 frames a second)
and the kernel time per frame is reported.  The browser
tests (``tests/browser/``) measure the same callbacks from the page, plus the transport.

    python -m benchmarks.dashboards                # all six notebooks (about a minute)
    python -m benchmarks.dashboards 4.4 4.7        # some
"""
from __future__ import annotations

import argparse
import contextlib
import io
import pathlib
import statistics
import sys
import time

import nbformat

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _move_values(control, n_up=8, n_drag=20):
    """The values a student's moves give a control: 8 steps, then a drag end to end."""
    if hasattr(control, "options"):
        opts = [o[1] if isinstance(o, tuple) else o for o in control.options]
        return (opts[1:] + opts[:1]) * 2
    lo, hi, step, v = control.min, control.max, control.step, control.value
    ups = [min(hi, v + step * (k + 1)) for k in range(n_up)]
    drag = [lo + (hi - lo) * k / n_drag for k in range(1, n_drag + 1)]
    drag = [min(hi, lo + step * round((x - lo) / step)) for x in drag]      # on the slider's steps, as a hand's
    if isinstance(v, int):
        drag = [int(round(x)) for x in drag]
    return ups + drag


def run_notebook(path):
    """Execute a notebook's code cells; returns the dashboards built, in order, and the run time."""
    from IPython.core.interactiveshell import InteractiveShell

    from ctlib.course.dashboards import Dashboard

    shell = InteractiveShell.instance()
    shell.run_cell("import matplotlib; matplotlib.use('agg')", silent=True)
    found, init = [], Dashboard.__init__

    def keep(self, *args, **kwargs):          # a dashboard shown and not named is kept too
        init(self, *args, **kwargs)
        found.append(self)

    start = time.perf_counter()
    Dashboard.__init__ = keep
    try:
        with contextlib.redirect_stdout(io.StringIO()):       # the cells' own printing
            _run_cells(shell, path)
    finally:
        Dashboard.__init__ = init
        InteractiveShell.clear_instance()
    return found, time.perf_counter() - start


def _run_cells(shell, path):
    for cell in nbformat.read(path, 4).cells:
        if cell.cell_type == "code":
            source = "\n".join(line for line in cell.source.splitlines()
                               if not line.startswith("%matplotlib"))     # no GUI here: Agg
            result = shell.run_cell(source, silent=True)
            if not result.success:
                raise RuntimeError(f"{path.name}: a cell failed: {result.error_in_exec or result.error_before_exec}")


def measure(dash):
    """Move the first control; (name, n, update median, redraw median, kernel median, p95, full, axes, blit, why, play)."""
    dash.widget()
    sliders = [(n, c) for n, c in dash.controls.items() if hasattr(c, "step")]
    name, control = (sliders or list(dash.controls.items()))[0]     # the first slider, as in tests/browser
    n0, f0, b0 = len(dash.times), dash.full_draws, dash.blits
    a0 = getattr(dash, "axes_draws", 0)              # (a checkout before axes-only drawings: none)
    for value in _move_values(control):
        control.value = value
    upd = [1e3 * t for t in dash.times[n0:]]
    red = [1e3 * t for t in dash.draw_times[-len(upd):]] if upd else []
    tot = sorted(u + r for u, r in zip(upd, red))
    p95 = tot[min(len(tot) - 1, int(round(0.95 * (len(tot) - 1))))] if tot else float("nan")
    return (name, len(upd), statistics.median(upd), statistics.median(red), statistics.median(tot), p95,
            dash.full_draws - f0, getattr(dash, "axes_draws", 0) - a0, dash.blits - b0, dash.full_reason, play(dash))


def play(dash, frames=100):
    """Play the run (a dashboard with a motion): median and p95 kernel time per frame (ms), or None."""
    if getattr(dash, "motion", None) is None:      # (a checkout before motions: none)
        return None
    n0 = len(dash.frame_times)
    step = dash.frame_interval_ms
    for ms in range(0, min(dash.clock.max, frames * step) + 1, step):
        dash.clock.value = ms
    got = sorted(1e3 * t for t in dash.frame_times[n0:])
    return len(got), statistics.median(got), got[min(len(got) - 1, int(round(0.95 * (len(got) - 1))))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", help="section numbers, e.g. 4.4 (default: all)")
    parser.add_argument("--cpu", action="store_true",
                        help="time with the process's CPU time (steadier on a busy machine)")
    args = parser.parse_args(argv)
    if args.cpu:
        import types

        from ctlib.course import dashboards
        dashboards.time = types.SimpleNamespace(perf_counter=time.process_time, process_time=time.process_time)
    paths = sorted((ROOT / "notebooks").glob("4.*.ipynb"))
    if args.notebooks:
        paths = [p for p in paths if any(p.name.startswith(n) for n in args.notebooks)]
    print("| notebook | dashboard | control | moves | update (ms) | redraw (ms) | kernel median (ms) "
          "| kernel p95 (ms) | redraws | last drawing not a blit | play: frame median / p95 (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    medians = []
    for path in paths:
        print(f"running {path.name} ...", file=sys.stderr, flush=True)
        dashes, _ = run_notebook(path)
        for k, dash in enumerate(dashes, 1):
            name, n, u, r, tot, p95, full, axes, blit, why, frames = measure(dash)
            medians.append(tot)
            played = "" if frames is None else f"{frames[0]} frames: {frames[1]:.1f} / {frames[2]:.1f}"
            print(f"| {path.name[:3]} | {k} | {name} | {n} | {u:.1f} | {r:.1f} | {tot:.1f} | {p95:.1f} "
                  f"| {full} full / {axes} axes / {blit} blit | {why if full or axes else ''} | {played} |", flush=True)
    if medians:
        print(f"\n{len(medians)} dashboards: kernel median per dashboard: median {statistics.median(medians):.1f} ms, "
              f"max {max(medians):.1f} ms; {sum(m <= 30 for m in medians)} of {len(medians)} at most 30 ms")


if __name__ == "__main__":
    main()
