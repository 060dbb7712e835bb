"""The sliders, tested as a student uses them: every notebook in JupyterLab in a real browser.

For each notebook of notebooks/ (a copy is served): open it in JupyterLab in headless
Chromium, Run All Cells, then for every dashboard (see ``nbdriver.find_dashboards``) move a
slider a few times with the keyboard, wait for the figure's image to change and for the
status text to follow. Any error output, a widget that never renders, a figure that does not
change within the bound or a caught error (``⚠``) in a status fails the notebook's test.
The latencies go to ``latency.md`` in the session's temporary folder (printed at the end),
with a screenshot of each notebook's first dashboard beside it.

Needs Chromium and the test extra; without them these tests skip and say how to enable them.
Select or deselect them with ``-m browser`` / ``-m "not browser"``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

import nbdriver
from nbdriver import BOUND_S, RESULTS, RUN_TIMEOUT_S, notebooks, write_report

pytestmark = pytest.mark.browser

MOVES = 8  # slider moves per dashboard (latency: median, p95 and max over these)


def run_in_lab(page, lab, serve_dir, relpath, shot_dir, *, bound_s=BOUND_S, moves=MOVES):
    """Open, Run All, check and exercise one notebook; the kernel is shut down afterwards."""
    result = nbdriver.NotebookResult(relpath, "lab")
    t0 = time.perf_counter()
    try:
        problem = nbdriver.open_in_lab(page, lab.base_url, lab.token, relpath)
        result.timings["open_s"] = time.perf_counter() - t0
        if problem:
            result.problems.append(problem)
            return result
        t1 = time.perf_counter()
        problems = nbdriver.run_all_in_lab(page, RUN_TIMEOUT_S)
        result.timings["run_s"] = time.perf_counter() - t1
        if problems:
            result.problems += problems + nbdriver.error_outputs(page)
            return result
        driven = nbdriver.drive(page, relpath, "lab", bound_s=bound_s, moves=moves, shot_dir=shot_dir)
        result.problems += driven.problems
        result.dashboards = driven.dashboards
        result.timings.update(driven.timings)
        if not result.all_problems():        # the page ends on the kernel's pictures, pixel for pixel
            nbdriver.check_pixels(page, result, lab.connection_file(relpath),
                                  Path(shot_dir) / "pixels" / Path(relpath).stem)
        return result
    finally:
        result.timings["total_s"] = time.perf_counter() - t0
        lab.shutdown_kernels_of(relpath)


def explain(result):
    lines = result.all_problems()
    t = result.timings
    lines.append("timings: " + ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}"
                                         for k, v in t.items()))
    if result.pixels:
        lines.append(f"page frames: {result.pixels.get('dropped')} of {result.pixels.get('frames')} dropped; "
                     f"{result.pixels['canvases_compared']} live canvases compared with the kernel's pictures")
    for d in result.dashboards:
        if d.play:
            fps = f"{d.play['fps']:.1f}" if d.play.get("fps") else "-"
            lines.append(f"dashboard {d.index} played: {d.play['frames']} frames ({d.play['distinct']} distinct), "
                         f"{fps} frames/s, instants drawn {d.play['instants']} ({d.play['t_ms']} ms)")
    return "\n".join(lines)


@pytest.mark.parametrize("notebook", notebooks())
def test_dashboards_in_jupyterlab(notebook, lab, page, workspace, report_dir):
    result = run_in_lab(page, lab, workspace["serve"], notebook, report_dir)
    RESULTS.append(result)
    write_report()
    assert not result.all_problems(), explain(result)
    print(explain(result))


def voila_notebook():
    """Section 4.4 (the lecture's app) when it exists, else the first notebook."""
    names = notebooks()
    preferred = [n for n in names if Path(n).name.startswith("4.4-")]
    return (preferred or names or [None])[0]


VOILA_RACE = "model not found"


def voila_once(page, voila, relpath, report_dir, runtime_dir=None):
    result = nbdriver.NotebookResult(relpath, "voila")
    t0 = time.perf_counter()
    result.problems += nbdriver.open_in_voila(page, voila.base_url, voila.token, relpath, RUN_TIMEOUT_S)
    result.timings["render_s"] = time.perf_counter() - t0
    if not result.problems:
        driven = nbdriver.drive(page, relpath, "voila", bound_s=BOUND_S, moves=MOVES, shot_dir=report_dir)
        result.problems += driven.problems
        result.dashboards = driven.dashboards
        result.timings.update(driven.timings)
        kernels = sorted(Path(runtime_dir).glob("voila_*/kernel-*.json"), key=lambda f: f.stat().st_mtime) if runtime_dir else []
        if kernels:                                   # the newest kernel is this page's (Voila runs one a page)
            nbdriver.check_pixels(page, result, kernels[-1], Path(report_dir) / "pixels" / "voila")
    else:
        result.problems += nbdriver.error_outputs(page)
    return result


def test_a_notebook_as_a_voila_app(voila, page, workspace, report_dir):
    """Voila renders the lecture's notebook and its dashboards follow the sliders.

    Voila 0.5's page restores the kernel's widgets once, after all cells ran.  With a
    widget extension built against newer JupyterLab modules than Voila shares (the
    console says "No satisfying version ... of shared module"), that restore lost some or
    all of the models about one load in three ("Error displaying widget: model not found";
    a reload shows them; cf. voila-dashboards/voila#1483); pyproject.toml pins the
    extension to one built for Voila's modules.  Should it still happen, the page is
    loaded once more, and the first attempt, with the browser console's errors, is
    written to the report and the latency table: a retry is never silent.
    """
    relpath = voila_notebook()
    if relpath is None:
        pytest.skip("no notebook in notebooks/")
    console = []
    page.on("console", lambda m: console.append(f"{m.type}: {m.text}"[:300])
            if m.type in ("error", "warning") else None)
    runtime = workspace["runtime"]
    result = voila_once(page, voila, relpath, report_dir, runtime)
    if any(VOILA_RACE in p for p in result.all_problems()):
        first = result
        first.notebook = f"{relpath} (first load, retried)"
        RESULTS.append(first)
        (Path(report_dir) / "voila-retry.txt").write_text(
            "first load:\n" + "\n".join(first.all_problems()) + "\n\nbrowser console:\n"
            + "\n".join(console[-40:]) + "\n")
        print("Voila: first load lost a widget model; reloading once. Console:\n" + "\n".join(console[-20:]))
        result = voila_once(page, voila, relpath, report_dir, runtime)
        result.timings["retries"] = 1
    (Path(report_dir) / "voila-console.txt").write_text("\n".join(console) + "\n")
    RESULTS.append(result)
    write_report()
    assert not result.all_problems(), explain(result)
    print(explain(result))


# ----------------------------------------------------------------- the checks themselves
def notebook_json(*sources):
    cells = [{"cell_type": "code", "execution_count": None, "id": f"c{i}", "metadata": {},
              "outputs": [], "source": src} for i, src in enumerate(sources)]
    return {"cells": cells, "nbformat": 4, "nbformat_minor": 5,
            "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
                         "language_info": {"name": "python"}}}


SETUP = """\
%matplotlib inline
import warnings
import numpy as np
import ipywidgets as w
import traitlets
from IPython.display import display
from matplotlib.figure import Figure
from ctlib.course.dashboards import Dashboard

def figure():
    fig = Figure(figsize=(4, 2.5))
    ax = fig.add_subplot()
    x = np.linspace(0.0, 1.0, 50)
    line, = ax.plot(x, x)
    ax.set_ylim(-6, 6)
    return fig, x, line"""

BROKEN_DASHBOARDS = [
    SETUP,
    'warnings.warn("a harmless warning, not a failure")',
    # 1: a good dashboard
    """\
fig1, x1, line1 = figure()
def update_ok(a=1.0):
    line1.set_ydata(a * x1)
    return f"a = {a:.2f}"
Dashboard(update_ok, fig1, a=(1.0, 0.0, 5.0, 0.1))""",
    # 2: update() raises; Dashboard catches it into a '⚠ ...' status
    """\
fig2, x2, line2 = figure()
def update_raises(a=1.0):
    if a != 1.0:
        raise ValueError("deliberate failure in update()")
    line2.set_ydata(a * x2)
    return f"a = {a:.2f}"
Dashboard(update_raises, fig2, a=(1.0, 0.0, 5.0, 0.1))""",
    # 3: a plain interactive_output whose callback raises: a traceback in the Output widget
    """\
fig3, x3, line3 = figure()
b = w.FloatSlider(value=1.0, min=0.0, max=5.0, step=0.1, description="b")
text3 = w.HTML("b = 1.00")
def show(b):
    if b != 1.0:
        raise RuntimeError("deliberate failure in an interactive_output callback")
    line3.set_ydata(b * x3)
    text3.value = f"b = {b:.2f}"
    display(fig3)
w.VBox([b, w.interactive_output(show, {"b": b}), text3])""",
    # 4: the figure never changes (the text does)
    """\
fig4, x4, line4 = figure()
def update_frozen(c=1.0):
    return f"c = {c:.2f}"
Dashboard(update_frozen, fig4, c=(1.0, 0.0, 5.0, 0.1))""",
    # 5: a dashboard that plays the arm (ctlib.course.motion)
    """\
import ctlib
from ctlib.course import motion
arm5 = ctlib.arms.two_link_planar()
fig5 = Figure(figsize=(6, 2.5))
ax5e, ax5a = fig5.subplots(1, 2)
t5 = np.linspace(0.0, 2.0, 201)
line5, = ax5e.plot(t5, t5)
ax5a.set(xlim=(-2.2, 2.2), ylim=(-2.2, 2.2), aspect="equal")
view5 = motion.ArmView(ax5a, arm5)
def update_play(a=1.0):
    line5.set_ydata(a * np.sin(t5))
    view5.follow(t5, np.stack([a * t5, 0.5 * t5], 1))
    return f"a = {a:.2f}"
Dashboard(update_play, fig5, motion=motion.Motion([view5], motion.TimeMarker([ax5e])), a=(1.0, 0.0, 5.0, 0.1))""",
    # 6: a player whose arm stands still (no marker either): the pictures repeat
    """\
fig6 = Figure(figsize=(3, 2.5))
ax6 = fig6.add_subplot()
ax6.set(xlim=(-2.2, 2.2), ylim=(-2.2, 2.2))
view6 = motion.ArmView(ax6, arm5)
def update_still(a=1.0):
    view6.follow(t5, np.zeros((len(t5), 2)))
    ax6.set_title(f"a = {a:.2f}")
    return f"a = {a:.2f}"
Dashboard(update_still, fig6, motion=motion.Motion([view6]), a=(1.0, 0.0, 5.0, 0.1))""",
    # a widget whose front-end code does not exist: never renders
    """\
class Ghost(w.DOMWidget):
    _model_name = traitlets.Unicode("GhostModel").tag(sync=True)
    _model_module = traitlets.Unicode("ctlib-no-such-module").tag(sync=True)
    _model_module_version = traitlets.Unicode("0.0.1").tag(sync=True)
    _view_name = traitlets.Unicode("GhostView").tag(sync=True)
    _view_module = traitlets.Unicode("ctlib-no-such-module").tag(sync=True)
    _view_module_version = traitlets.Unicode("0.0.1").tag(sync=True)
Ghost()""",
]

CELL_RAISES = [
    "%matplotlib inline\nimport numpy as np",
    'raise ValueError("deliberate plain exception in a cell")',
    'print("never runs")',
]


def test_the_checks_catch_broken_dashboards(lab, page, workspace, report_dir):
    """Throwaway notebooks in the served copy (never in the repository) must fail the checks."""
    folder = workspace["serve"] / "_selftest"
    folder.mkdir(exist_ok=True)
    (folder / "broken-dashboards.ipynb").write_text(json.dumps(notebook_json(*BROKEN_DASHBOARDS)))
    (folder / "cell-raises.ipynb").write_text(json.dumps(notebook_json(*CELL_RAISES)))

    bound = 3.0  # enough for these small figures; keeps the frozen-figure case short
    broken = run_in_lab(page, lab, workspace["serve"], "_selftest/broken-dashboards.ipynb", None,
                        bound_s=bound, moves=3)
    raises = run_in_lab(page, lab, workspace["serve"], "_selftest/cell-raises.ipynb", None,
                        bound_s=bound, moves=3)
    print(explain(broken))
    report = ["# What the checks reported on deliberately broken notebooks", "",
              "## broken-dashboards.ipynb", "", *[f"- {p}" for p in broken.all_problems()], "",
              "## cell-raises.ipynb", "", *[f"- {p}" for p in raises.all_problems()], ""]
    (report_dir / "selftest.md").write_text("\n".join(report), encoding="utf-8")
    print("\n".join(report))

    detail = explain(broken) + "\n" + explain(raises)
    assert [d.index for d in broken.dashboards] == [1, 2, 3, 4, 5, 6], detail
    ok, raising, traceback, frozen, playing, still = broken.dashboards
    assert playing.problems == [] and playing.play["frames"] >= 5 and playing.play["fps"] > 0, detail
    assert any("play: the arm did not move" in p for p in still.problems), detail
    assert ok.problems == [] and len(ok.wall_ms) == 3, detail
    assert any("⚠ deliberate failure in update()" in p for p in raising.problems), detail
    assert any("deliberate failure in an interactive_output callback" in p for p in traceback.problems), detail
    assert any("figure did not change" in p for p in frozen.problems), detail
    assert any("never rendered" in p for p in broken.problems), detail
    assert not any("harmless" in p for p in broken.all_problems()), detail
    assert any("execution stopped" in p for p in raises.problems), detail
    assert any("ValueError: deliberate plain exception" in p for p in raises.problems), detail
