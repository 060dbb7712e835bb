"""Drive a notebook's dashboards in a real browser, as a student does, and report problems.

The functions here take a Playwright ``page`` showing a notebook (JupyterLab or Voila) and
return what they found; the tests decide what fails.  Nothing here is specific to one
notebook: a *dashboard* is any widget output that holds a slider or a dropdown and an
``interactive_output`` figure (``.widget-output img``); see :func:`find_dashboards`.

Rules (each one is a problem reported, i.e. a failing test):

* an error output anywhere (``application/vnd.jupyter.error``), a traceback printed to
  stderr or stdout, an exception line (``SomeError: ...``) on stderr, or a widget that shows
  "Error displaying widget" - a warning on stderr (``UserWarning: ...``) is not a problem;
* a cell that did not run (Run All stopped early, or a kernel that died);
* a widget output that does not render within the bound;
* a dashboard whose figure does not change within the bound after a slider move, whose
  status text shows a caught exception (``⚠ ...``, see ``ctlib.course.dashboards.Dashboard``), or
  whose status text never changes (the new value did not reach the kernel).
"""
from __future__ import annotations

import json
import os
import re
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK_DIR = ROOT / "notebooks"

#: Results of the notebook tests, for the table printed at the end of the session.
RESULTS: list = []
REPORT_DIR: list = []  # [Path] of the session's report folder, once made


def notebooks():
    """Every notebook of notebooks/ (new ones join without edits)."""
    return sorted(p.relative_to(NOTEBOOK_DIR).as_posix() for p in NOTEBOOK_DIR.rglob("*.ipynb")
                  if ".ipynb_checkpoints" not in p.parts)


def env_float(name, default):
    try:
        return float(os.environ.get(name, default))
    except ValueError:
        return default


#: Bound for a widget to render and for a figure to change after a move (s).
BOUND_S = env_float("CTLIB_BROWSER_BOUND", 10.0)
#: Bound for Run All of one notebook (s); numba compiles on a machine's first run.
RUN_TIMEOUT_S = env_float("CTLIB_BROWSER_RUN_TIMEOUT", 900.0)




def write_report():
    if not REPORT_DIR:
        return None
    path = REPORT_DIR[0] / "latency.md"
    path.write_text("# Slider input → changed figure\n\n" + latency_table(RESULTS),
                    encoding="utf-8")
    moves = [{"notebook": d.notebook, "frontend": d.frontend, "dashboard": d.index, "control": d.label, **m}
             for nb in RESULTS for d in nb.dashboards for m in d.moves]
    (REPORT_DIR[0] / "moves.json").write_text(json.dumps(moves, indent=1), encoding="utf-8")
    return path


#: Data attribute the harness puts on each dashboard's root element (1, 2, ...).
DASH_ATTR = "data-ctlib-dashboard"

#: JavaScript helpers installed once per page (idempotent).
_JS_HELPERS = r"""
() => {
  if (window.__ctlibHelpers) return;
  const OUT = '.jp-OutputArea-output';
  const CONTROL = '.widget-slider, .widget-hslider, .widget-dropdown';
  // A figure: a PNG in an Output or Image widget, or a live ipympl canvas (its lower canvas).
  const FIGURE = '.widget-output img, img.widget-image, .jupyter-matplotlib-canvas-div canvas';
  const isDashboard = (el) => !!(el.querySelector(CONTROL) && el.querySelector(FIGURE));
  // A live canvas gets a new frame when ipympl draws its image onto it: count those draws
  // (cheap), and hash the pixels only when a frame came.
  const LIVE_CANVAS = '.jupyter-matplotlib-canvas-div canvas';
  if (!CanvasRenderingContext2D.prototype.__ctlibCounted) {
    const draw = CanvasRenderingContext2D.prototype.drawImage;
    CanvasRenderingContext2D.prototype.drawImage = function (...args) {
      const out = draw.apply(this, args);
      const c = this.canvas;
      if (c && c.matches && c.matches(LIVE_CANVAS)) { c.__ctlibFrames = (c.__ctlibFrames || 0) + 1; c.__ctlibLast = performance.now(); }
      return out;
    };
    CanvasRenderingContext2D.prototype.__ctlibCounted = true;
  }
  // What a canvas shows, as a number: FNV-1a over its pixels; null while blank.
  const canvasHash = (c) => {
    if (!c.width || !c.height) return null;
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let h = 2166136261, ink = 0;
    for (let k = 0; k < d.length; k += 4) {     // every pixel: a one-pixel change counts
      h = Math.imul(h ^ (d[k] | (d[k + 1] << 8) | (d[k + 2] << 16)), 16777619); ink |= d[k + 3];
    }
    return ink ? 'canvas:' + (h >>> 0).toString(16) : null;
  };
  const text = (el) => (el.innerText || el.textContent || '');
  const first = (s, n) => s.trim().split('\n').slice(0, n).join(' | ').slice(0, 400);
  const EXC_LINE = /^\s*[A-Za-z_][\w.]*(Error|Exception|Interrupt|Exit): /m;
  const TRACEBACK = 'Traceback (most recent call last)';
  const EXC_ONE = /^\s*[A-Za-z_][\w.]*(Error|Exception|Interrupt|Exit): /;
  // 'RuntimeError: message (Cell In[3], line 2)': the exception line and where it came from.
  const summary = (t) => {
    const lines = t.split('\n');
    const exc = lines.filter(l => EXC_ONE.test(l));
    const where = lines.find(l => /^(Cell In\[|File |Input In)/.test(l.trim()));
    return (exc.length ? exc[exc.length - 1].trim() : first(t, 3)).slice(0, 300)
      + (where ? ' (' + where.trim().slice(0, 120) + ')' : '');
  };
  const WIDGET_BROKEN = /Error displaying widget|Error rendering output item|Could not render content|Failed to (create|load) (view|model)|Could not create a (model|view)/;
  window.__ctlibHelpers = {
    // Dashboard roots in page order; when dashboards nest, the innermost ones count.
    dashboards() {
      const all = [...document.querySelectorAll(OUT)].filter(isDashboard);
      return all.filter(el => !all.some(o => o !== el && el.contains(o)));
    },
    tag() {
      const roots = this.dashboards();
      document.querySelectorAll('[data-ctlib-dashboard]').forEach(e => e.removeAttribute('data-ctlib-dashboard'));
      roots.forEach((el, i) => el.setAttribute('data-ctlib-dashboard', String(i + 1)));
      return roots.length;
    },
    root(i) { return document.querySelector(`[data-ctlib-dashboard="${i}"]`); },
    figure(i) {
      const r = this.root(i); const el = r && r.querySelector(FIGURE);
      if (!el) return null;
      return el.tagName === 'CANVAS' ? canvasHash(el) : el.src;
    },
    canvas(i) { const r = this.root(i); return r ? r.querySelector(LIVE_CANVAS) : null; },
    live(i) { return !!this.canvas(i); },
    // What ctlib's Dashboard says it drew last: {n, values, update_ms, draw_ms} (hidden in its status).
    drawn(i) {
      const r = this.root(i); const el = r && r.querySelector('.ctlib-drawn');
      try { return el ? JSON.parse(el.textContent) : null; } catch (e) { return null; }
    },
    // Until the returned stop(): onStatus(d) for every status the kernel sends (what it drew),
    // onFrame(t) for every new figure (a live canvas's frame, or an image's new bytes).
    watch(i, onStatus, onFrame) {
      const r = this.root(i);
      const el = r.querySelector('.widget-html');
      const obs = new MutationObserver(() => { const d = this.drawn(i); if (d) onStatus(d); });
      if (el) obs.observe(el, { subtree: true, childList: true, characterData: true });
      const c = this.canvas(i);
      let on = true, seen = c ? (c.__ctlibFrames || 0) : 0, last = this.figure(i);
      const tick = () => {
        if (!on) return;
        if (c) {
          const frames = c.__ctlibFrames || 0;
          if (frames !== seen) { seen = frames; onFrame(c.__ctlibLast); }
        } else {
          const now = this.figure(i);
          if (now !== null && now !== last) { last = now; onFrame(performance.now()); }
        }
        requestAnimationFrame(tick);
      };
      requestAnimationFrame(tick);
      return () => { on = false; obs.disconnect(); };
    },
    // Record, while a slider is dragged, every status the kernel sends and every new frame.
    record(i) {
      const rec = { initial: this.drawn(i), drawn: [], frames: [] };
      rec.stop = this.watch(i, d => rec.drawn.push(d), t => rec.frames.push(t));
      window.__ctlibRecord = rec;
      return true;
    },
    // The dashboard's text (ctlib: the HTML status under the figure) and printed text
    // outputs of its Output widget; not the controls, whose readouts always change.
    status(i) {
      const r = this.root(i); if (!r) return null;
      const parts = [...r.querySelectorAll('.widget-html, .widget-output ' + OUT)]
        .filter(e => !e.querySelector('img') && !e.closest('.widget-slider, .widget-hslider, .widget-dropdown'))
        .map(text);
      return parts.join('\n').trim();
    },
    errorsIn(scope) {
      const found = [];
      for (const el of scope.querySelectorAll('[data-mime-type="application/vnd.jupyter.error"]'))
        found.push('error output: ' + summary(text(el)));
      for (const el of scope.querySelectorAll('[data-mime-type="application/vnd.jupyter.stderr"]')) {
        const t = text(el);
        if (t.includes(TRACEBACK) || EXC_LINE.test(t)) found.push('traceback on stderr: ' + summary(t));
      }
      for (const el of scope.querySelectorAll('[data-mime-type="application/vnd.jupyter.stdout"]')) {
        const t = text(el);
        if (t.includes(TRACEBACK)) found.push('traceback on stdout: ' + summary(t));
      }
      for (const el of scope.querySelectorAll(OUT)) {
        const t = text(el);
        if ((WIDGET_BROKEN.test(t) || el.querySelector('.jupyter-widgets-error-widget')) && !el.querySelector(OUT))
          found.push('widget failed: ' + first(t, 3));
      }
      return [...new Set(found)];
    },
    // Widget outputs not (yet) rendered. Lab's mime renderers mark their node with
    // data-mime-type; the ipywidgets renderer (a Panel) does not: it is empty until the
    // view exists, and holds .jupyter-widgets-error-widget when the view failed.
    unrendered() {
      const bad = [];
      const outs = [...document.querySelectorAll(`${OUT}:not([data-mime-type])`)].filter(el => !el.querySelector(OUT));
      outs.forEach((el, k) => {
        const empty = !el.querySelector('.jupyter-widgets');
        const broken = WIDGET_BROKEN.test(text(el)) || !!el.querySelector('.jupyter-widgets-error-widget');
        if (empty || broken) {
          const cell = el.closest('.jp-Cell');
          const editor = cell && cell.querySelector('.jp-InputArea-editor');
          const src = editor ? first(text(editor), 1) : '';
          bad.push(`widget output (cell: ${src.slice(0, 80) || '?'})`
                   + (broken ? ' failed (' + first(text(el), 2) + ') and' : ''));
        }
      });
      return bad;
    },
    // Dashboards whose Output widget has no figure yet.
    withoutFigure() {
      this.tag();
      return this.dashboards().map((el, i) => [i + 1, this.figure(i + 1) !== null]).filter(x => !x[1]).map(x => x[0]);
    },
    // The controls update() takes (not the play button, speed and time slider of a motion).
    labels(i) {
      const r = this.root(i);
      return [...r.querySelectorAll('.widget-slider, .widget-hslider, .widget-dropdown')]
        .filter(c => !c.closest('.ctlib-player')).map(c => {
        const l = c.querySelector('.widget-label');
        return { kind: c.matches('.widget-dropdown') ? 'dropdown' : 'slider', label: l ? l.textContent.trim() : '' };
      });
    },
    // Frames the live canvases have shown so far, in all.
    framesShown() {
      return [...document.querySelectorAll(LIVE_CANVAS)].reduce((n, c) => n + (c.__ctlibFrames || 0), 0);
    },
    hasPlayer(i) { const r = this.root(i); return !!(r && r.querySelector('.ctlib-player .widget-play button')); },
    // Press play and record, until stopped, every frame the canvas gets (time, pixel hash)
    // and every instant the kernel says it drew (t_ms of its hidden status).
    playRecord(i) {
      const r = this.root(i);
      const c = this.canvas(i);
      const rec = { frames: [], times: [] };
      rec.stop = this.watch(i, d => { if (d.t_ms !== undefined) rec.times.push(d.t_ms); },
                            t => rec.frames.push([t, c ? canvasHash(c) : this.figure(i)]));
      window.__ctlibPlay = rec;
      r.querySelector('.ctlib-player .widget-play button').click();
      return true;
    },
    // Arm the latency probe: input time (keydown/change, capture phase) and the time the
    // figure's image bytes first differ (a MutationObserver re-reads the <img> each time).
    arm(i) {
      const r = this.root(i);
      const before = this.figure(i);
      const probe = { before, tInput: null, tChanged: null, error: null };
      const onInput = () => { if (probe.tInput === null) probe.tInput = performance.now(); };
      document.addEventListener('keydown', onInput, true);
      document.addEventListener('change', onInput, true);
      const c = this.canvas(i);
      let seen = c ? (c.__ctlibFrames || 0) : 0;
      const check = () => {
        if (c) {            // a live canvas: look at its pixels only when a new frame came
          const frames = c.__ctlibFrames || 0;
          if (probe.tChanged === null && frames !== seen) {
            seen = frames;
            const now = canvasHash(c);
            if (now !== null && now !== before) probe.tChanged = c.__ctlibLast;
          }
        } else {
          const now = this.figure(i);
          if (probe.tChanged === null && now !== null && now !== before) probe.tChanged = performance.now();
        }
        if (probe.error === null) { const e = this.errorsIn(this.root(i) || document); if (e.length) probe.error = e.join('; '); }
      };
      const obs = new MutationObserver(check);
      obs.observe(r, { subtree: true, childList: true, attributes: true, attributeFilter: ['src'], characterData: true });
      probe.disarm = () => { obs.disconnect(); document.removeEventListener('keydown', onInput, true);
                             document.removeEventListener('change', onInput, true); };
      probe.check = check;
      window.__ctlibProbe = probe;
      return before !== null;
    },
    // Lab: execution state of the code cells, '[n]' / '[*]' / '[ ]' (from the cell models when
    // the app is exposed: a cell with a hidden input shows an empty placeholder prompt).
    cells() {
      const panel = window.jupyterapp && window.jupyterapp.shell.currentWidget;
      const cells = panel && panel.content && panel.content.widgets;
      if (cells) {
        return cells.filter(c => c.model.type === 'code').map(c => {
          const m = c.model;
          if (!m.sharedModel.getSource().trim()) return '[-]';  // empty: never run
          if (m.executionState === 'running') return '[*]';
          return m.executionCount !== null && m.executionCount !== undefined ? `[${m.executionCount}]` : '[ ]';
        });
      }
      return [...document.querySelectorAll('.jp-Notebook .jp-CodeCell')].map(c => {
        const p = c.querySelector('.jp-InputPrompt');
        return (p ? p.textContent : '').replace(/\s+/g, '');
      });
    },
    kernelStatus() {
      const items = [...document.querySelectorAll('#jp-main-statusbar .jp-StatusBar-TextItem')].map(e => e.textContent.trim());
      return items.find(t => /\|\s*\S+/.test(t) && /(Idle|Busy|Kernel|Starting|Restarting|Dead|Unknown|Connecting|Initializing)/.test(t)) || '';
    },
  };
}
"""


@dataclass
class DashboardResult:
    notebook: str
    frontend: str
    index: int
    label: str
    page_ms: list = field(default_factory=list)   # keydown -> the page shows the new figure
    wall_ms: list = field(default_factory=list)   # Python: press -> wait_for_function returned
    statuses: list = field(default_factory=list)
    problems: list = field(default_factory=list)
    screenshot: Path | None = None
    live: bool = False                            # the figure is an ipympl canvas
    kernel_ms: list = field(default_factory=list)  # update + redraw in the kernel, per move
    kernel_cpu_ms: list = field(default_factory=list)  # the same, the kernel process's CPU time
    update_ms: list = field(default_factory=list)  # of which update() (the simulation)
    redraws: str = ""                              # full drawings / axes-only drawings / blits so far
    full_reason: str = ""                          # why the last full drawing was needed
    drag: dict = field(default_factory=dict)       # steps, frames, fps, values drawn
    play: dict = field(default_factory=dict)       # a motion played: frames, fps, instants drawn
    moves: list = field(default_factory=list)      # per move: page ms, kernel ms (wall, CPU), how it was drawn

    def summary(self):
        def stat(xs, f):
            return f"{f(xs):.0f}" if xs else "-"
        def p95(xs):
            xs = sorted(xs)
            return xs[min(len(xs) - 1, round(0.95 * (len(xs) - 1)))]
        return {
            "median_page": stat(self.page_ms, statistics.median), "max_page": stat(self.page_ms, max),
            "p95_page": stat(self.page_ms, p95),
            "median_wall": stat(self.wall_ms, statistics.median), "max_wall": stat(self.wall_ms, max),
            "median_kernel": stat(self.kernel_ms, statistics.median),
            "median_kernel_cpu": stat(self.kernel_cpu_ms, statistics.median),
            "median_update": stat(self.update_ms, statistics.median),
            "fps": f"{self.drag['fps']:.1f}" if self.drag.get("fps") else "-",
        }


@dataclass
class NotebookResult:
    notebook: str
    frontend: str
    problems: list = field(default_factory=list)
    dashboards: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    pixels: dict = field(default_factory=dict)     # check_pixels: frames, dropped, canvases compared

    def all_problems(self):
        out = [f"{self.notebook} ({self.frontend}): {p}" for p in self.problems]
        for d in self.dashboards:
            out += [f"{self.notebook} ({self.frontend}) dashboard {d.index} [{d.label}]: {p}"
                    for p in d.problems]
        return out


def install_helpers(page):
    page.evaluate(_JS_HELPERS)


def _js(page, expr, *args):
    install_helpers(page)
    return page.evaluate(expr, *args) if args else page.evaluate(expr)


# ---------------------------------------------------------------------------- JupyterLab
PROMPT_DONE = re.compile(r"^\[\d+\]:?$")
PROMPT_QUEUED = re.compile(r"^\[\*\]:?$")


def wait_kernel_idle(page, timeout_s):
    """Wait until the status bar says `... | Idle` for a real kernel (not `No Kernel`)."""
    deadline = time.monotonic() + timeout_s
    last = ""
    while time.monotonic() < deadline:
        last = _js(page, "() => window.__ctlibHelpers.kernelStatus()")
        if re.search(r"\|\s*Idle\s*$", last) and not last.startswith("No Kernel"):
            return None
        _accept_kernel_dialog(page)
        page.wait_for_timeout(100)
    return f"kernel not idle after {timeout_s:.0f} s (status bar: {last!r})"


def _accept_kernel_dialog(page):
    """A 'Select Kernel' dialog (notebook without a known kernelspec): take the default."""
    dialog = page.locator(".jp-Dialog")
    if dialog.count() and "kernel" in dialog.first.inner_text().lower():
        page.locator(".jp-Dialog .jp-mod-accept").first.click()


def open_in_lab(page, base_url, token, relpath, timeout_s=120):
    page.goto(f"{base_url}/lab/tree/{relpath}?reset&token={token}")
    page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=timeout_s * 1000)
    return wait_kernel_idle(page, timeout_s)


def _click_run_all(page):
    page.locator('.lm-MenuBar-itemLabel:text-is("Run")').click()
    page.locator('.lm-Menu-itemLabel:text-is("Run All Cells")').click()


def run_all_in_lab(page, timeout_s):
    """Run All Cells and wait for every non-empty code cell to be executed.

    Returns a list of problems (a cell not run, a dead kernel, a time-out).
    """
    for attempt in range(3):
        _click_run_all(page)
        try:  # started: a prompt shows [*] or [n] (pitfall: Run All before the kernel is up)
            page.wait_for_function(
                "() => window.__ctlibHelpers.cells().some(p => /^\\[(\\*|\\d+)\\]/.test(p))",
                timeout=5000)
            break
        except Exception:
            if attempt == 2:
                return ["Run All Cells did not start execution (3 attempts)"]
    deadline = time.monotonic() + timeout_s
    stuck_since = None
    while True:
        prompts = _js(page, "() => window.__ctlibHelpers.cells()")
        status = _js(page, "() => window.__ctlibHelpers.kernelStatus()")
        todo = [i for i, p in enumerate(prompts) if p != "[-]" and not PROMPT_DONE.match(p)]
        idle = bool(re.search(r"\|\s*Idle\s*$", status))
        if re.search(r"Dead|Restarting|No Kernel", status):
            return [f"kernel lost while running (status bar: {status!r})"]
        if not todo and idle:
            return []
        queued = any(PROMPT_QUEUED.match(p) for p in prompts)
        if idle and not queued and todo:  # Run All stopped (an error aborts the rest)
            stuck_since = stuck_since or time.monotonic()
            if time.monotonic() - stuck_since > 2.0:
                return [f"execution stopped: code cell {todo[0] + 1} and {len(todo) - 1} more "
                        "were not run (an earlier cell failed?)"]
        else:
            stuck_since = None
        if time.monotonic() > deadline:
            return [f"cells still running after {timeout_s:.0f} s: code cells "
                    f"{[i + 1 for i in todo][:10]} not done (status bar: {status!r})"]
        page.wait_for_timeout(250)


# ---------------------------------------------------------------------------- Voila
def open_in_voila(page, base_url, token, relpath, timeout_s):
    """Voila runs all cells itself, then shows them (window.voila_finish)."""
    page.goto(f"{base_url}/voila/render/{relpath}?token={token}", timeout=timeout_s * 1000)
    try:
        page.wait_for_function(
            "() => { const r = document.getElementById('rendered_cells');"
            " const l = document.getElementById('loading');"
            " return r && getComputedStyle(r).display !== 'none' && (!l || getComputedStyle(l).display === 'none'); }",
            timeout=timeout_s * 1000)
    except Exception:
        return [f"Voila did not finish rendering within {timeout_s:.0f} s"]
    return []


# ---------------------------------------------------------------------------- checks
def error_outputs(page):
    return _js(page, "() => window.__ctlibHelpers.errorsIn(document)")


def wait_widgets_rendered(page, bound_s):
    """Every widget output renders and every dashboard shows its figure, within the bound."""
    deadline = time.monotonic() + bound_s
    while True:
        bad = _js(page, "() => window.__ctlibHelpers.unrendered()")
        nofig = _js(page, "() => window.__ctlibHelpers.withoutFigure()")
        if not bad and not nofig:
            return []
        if time.monotonic() > deadline:
            return ([f"{b} never rendered within {bound_s:.0f} s" for b in bad]
                    + [f"dashboard {i} (widget output with controls and an interactive output) "
                       f"shows no figure within {bound_s:.0f} s" for i in nofig])
        page.wait_for_timeout(200)


def wait_canvases_settled(page, quiet_s=0.8, bound_s=30.0):
    """Wait until the live canvases stop receiving frames (for ``quiet_s``), at most ``bound_s``.

    When a page shows its canvases, each asks the kernel for a whole frame; with several
    large figures that takes the kernel a few seconds after Run All.  A move or a play in
    that time waits behind them, so the measurements start once the canvases are quiet.
    Returns the seconds waited.
    """
    t0 = time.monotonic()
    last, since = None, time.monotonic()
    while time.monotonic() - t0 < bound_s:
        now = _js(page, "() => window.__ctlibHelpers.framesShown()")
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            break
        page.wait_for_timeout(100)
    return time.monotonic() - t0


def find_dashboards(page):
    """Tag every dashboard root with data-ctlib-dashboard=1..n; return n."""
    return _js(page, "() => window.__ctlibHelpers.tag()")


def _status(page, i):
    return _js(page, "(i) => window.__ctlibHelpers.status(i)", i)


def _value(root, control):
    """The control's value as shown: the slider's readout (aria-valuenow is rounded to one
    decimal: 0.04 shows as "0.0") and aria-valuenow; a dropdown's selected index."""
    if control["kind"] == "slider":
        slider = root.locator(".widget-slider, .widget-hslider").nth(control["nth"])
        readout = slider.locator(".widget-readout")
        shown = readout.first.inner_text() if readout.count() else ""
        return shown, slider.locator(".noUi-handle").first.get_attribute("aria-valuenow")
    return root.locator(".widget-dropdown select").nth(control["nth"]).evaluate("s => s.selectedIndex")


def _move(root, control):
    """One step of a control: ArrowRight/Left on a slider handle, next option of a dropdown."""
    before = _value(root, control)
    if control["kind"] == "slider":
        slider = root.locator(".widget-slider, .widget-hslider").nth(control["nth"])
        handle = slider.locator(".noUi-handle").first
        now, lo, hi = (float(handle.get_attribute(a)) for a in
                       ("aria-valuenow", "aria-valuemin", "aria-valuemax"))
        handle.press("ArrowRight" if now <= (lo + hi) / 2 else "ArrowLeft")
        return before
    select = root.locator(".widget-dropdown select").nth(control["nth"])
    n_options = select.locator("option").count()
    select.select_option(index=(before + 1) % n_options)
    return before


def _one_move(page, i, root, control, bound_s, result):
    """Move once and wait for a new figure; returns (ok, status_changed)."""
    status_before = _status(page, i)
    counts_before = _draw_counts(_js(page, "(i) => window.__ctlibHelpers.drawn(i)", i))
    _js(page, "(i) => window.__ctlibHelpers.arm(i)", i)
    t0 = time.perf_counter()
    before_value = _move(root, control)
    outcome = None
    try:
        outcome = page.wait_for_function(
            "() => { const p = window.__ctlibProbe; p.check();"
            " return p.tChanged !== null ? 'changed' : (p.error !== null ? 'error' : false); }",
            timeout=bound_s * 1000, polling="raf").json_value()
    except Exception:
        outcome = "timeout"
    wall = (time.perf_counter() - t0) * 1000
    probe = page.evaluate("() => { const p = window.__ctlibProbe; p.disarm();"
                          " return {tInput: p.tInput, tChanged: p.tChanged, error: p.error}; }")
    if _value(root, control) == before_value:
        result.problems.append(f"{control['kind']} {control['label']!r} did not move "
                               "(keyboard/selection had no effect)")
        return False, False
    if outcome == "error":
        result.problems.append(f"error after moving {control['label']!r}: {probe['error']}")
        return False, False
    if outcome != "changed":
        result.problems.append(f"figure did not change within {bound_s:g} s after moving "
                               f"{control['label']!r}")
        return False, False
    result.wall_ms.append(wall)
    if probe["tInput"] is not None:
        result.page_ms.append(probe["tChanged"] - probe["tInput"])
    # the status is sent right after the figure (ctlib's Dashboard._present): wait for it
    try:
        page.wait_for_function("([i, s]) => window.__ctlibHelpers.status(i) !== s",
                               arg=[i, status_before], timeout=1000)
    except Exception:
        pass
    status = _status(page, i)
    result.statuses.append(status)
    drawn = _js(page, "(i) => window.__ctlibHelpers.drawn(i)", i)
    if drawn and drawn.get("update_ms") is not None and drawn.get("draw_ms") is not None:
        result.kernel_ms.append(drawn["update_ms"] + drawn["draw_ms"])
        result.update_ms.append(drawn["update_ms"])
        if drawn.get("update_cpu_ms") is not None and drawn.get("draw_cpu_ms") is not None:
            result.kernel_cpu_ms.append(drawn["update_cpu_ms"] + drawn["draw_cpu_ms"])
        result.redraws = (f"{drawn.get('full_draws', '?')} full / {drawn.get('axes_draws', 0)} axes / "
                          f"{drawn.get('blits', '?')} blit")
        counts = _draw_counts(drawn)
        kind = next((name for name, a, b in zip(("full", "axes", "blit"), counts, counts_before) if a > b), "?")
        if probe["tInput"] is not None:
            result.moves.append({"page_ms": round(probe["tChanged"] - probe["tInput"], 1),
                                 "kernel_ms": round(result.kernel_ms[-1], 1),
                                 "kernel_cpu_ms": (round(result.kernel_cpu_ms[-1], 1)
                                                   if len(result.kernel_cpu_ms) == len(result.kernel_ms) else None),
                                 "drawn": kind})
        if drawn.get("full_reason"):
            result.full_reason = drawn["full_reason"]
    if "⚠" in (status or ""):
        result.problems.append(f"status shows a caught error after moving {control['label']!r}: "
                               f"{status[:200]!r}")
        return False, status != status_before
    return True, status != status_before


def _draw_counts(drawn):
    """(full drawings, axes-only drawings, blits) a dashboard reported so far."""
    return tuple((drawn or {}).get(k) or 0 for k in ("full_draws", "axes_draws", "blits"))


def _readout_tolerance(text):
    """Half a unit in the last digit a slider's readout shows ("1.12" -> 0.005, "2.5e+03" -> 50)."""
    m = re.fullmatch(r"\s*[-+\u2212]?(\d*)(?:\.(\d*))?(?:[eE]([-+]?\d+))?\s*", str(text))
    if not m:
        return 0.0
    decimals = len(m.group(2) or "")
    exponent = int(m.group(3) or 0)
    return 0.5 * 10.0 ** (exponent - decimals)


def _number(text):
    try:
        return float(str(text).replace("\u2212", "-").strip())
    except ValueError:
        return None


def drag_slider(page, i, root, control, bound_s, result, steps=20, step_ms=30):
    """Drag a slider with the mouse across its range in ``steps`` steps, as a hand does.

    Checks that the values the kernel drew came in order (never a stale one after a newer
    one) and that the last one drawn is the slider's final value; reports frames per second
    (new figures seen in the page from the press to the last frame).
    """
    slider = root.locator(".widget-slider, .widget-hslider").nth(control["nth"])
    handle = slider.locator(".noUi-handle").first
    track = slider.locator(".noUi-target").first
    hb, tb = handle.bounding_box(), track.bounding_box()
    if not hb or not tb:
        result.problems.append(f"slider {control['label']!r} has no box to drag")
        return
    now, lo, hi = (float(handle.get_attribute(a)) for a in ("aria-valuenow", "aria-valuemin", "aria-valuemax"))
    right = now <= (lo + hi) / 2
    x0, y = hb["x"] + hb["width"] / 2, hb["y"] + hb["height"] / 2
    x1 = tb["x"] + tb["width"] - 2 if right else tb["x"] + 2
    _js(page, "(i) => window.__ctlibHelpers.record(i)", i)
    page.mouse.move(x0, y)
    page.mouse.down()
    for k in range(1, steps + 1):
        page.mouse.move(x0 + (x1 - x0) * k / steps, y)
        page.wait_for_timeout(step_ms)
    page.mouse.up()
    readout = slider.locator(".widget-readout")
    final_text = readout.first.inner_text() if readout.count() else handle.get_attribute("aria-valuenow")
    final = _number(final_text)
    tol = _readout_tolerance(final_text) * (1 + 1e-9) + 1e-12
    deadline = time.monotonic() + bound_s
    key = None
    while True:
        rec = page.evaluate("() => { const r = window.__ctlibRecord; return {initial: r.initial, drawn: r.drawn}; }")
        drawn = rec["drawn"]
        if drawn and key is None:
            first = (rec["initial"] or drawn[0])["values"]
            changed = [k for k, v in drawn[-1]["values"].items() if first.get(k) != v]
            named = [k for k in changed if k.replace("_", " ") == control["label"]]
            key = (named or changed or [None])[0]
        if drawn and key is not None:
            last = drawn[-1]["values"][key]
            done = (_number(last) is not None and final is not None and abs(_number(last) - final) <= tol) \
                or str(last) == str(final_text)
            if done:
                break
        if time.monotonic() > deadline:
            result.problems.append(
                f"after dragging {control['label']!r} to {final_text}, the figure did not show the final "
                f"value within {bound_s:g} s (last drawn: {drawn[-1]['values'] if drawn else None})")
            break
        page.wait_for_timeout(100)
    page.wait_for_timeout(300)   # frames still on their way
    rec = page.evaluate("() => { const r = window.__ctlibRecord; r.stop(); return {drawn: r.drawn, frames: r.frames}; }")
    drawn, frames = rec["drawn"], rec["frames"]
    # a status per update (n counts them); an animation frame repeats the last n: one record per n
    drawn = [d for k, d in enumerate(drawn) if k == 0 or d["n"] != drawn[k - 1]["n"]]
    seq = [d["n"] for d in drawn]
    if any(b <= a for a, b in zip(seq, seq[1:])):
        result.problems.append(f"dragging {control['label']!r}: updates arrived out of order ({seq})")
    if key is not None:
        vals = [_number(d["values"][key]) for d in drawn]
        if all(v is not None for v in vals):
            bad = [(a, b) for a, b in zip(vals, vals[1:]) if (b < a if right else b > a)]
            if bad:
                result.problems.append(f"dragging {control['label']!r}: a stale value was drawn after a "
                                       f"newer one ({bad[:3]})")
    fps = None
    if len(frames) >= 2 and frames[-1] > frames[0]:
        fps = (len(frames) - 1) / ((frames[-1] - frames[0]) / 1000.0)
    result.drag = {"steps": steps, "drawn": len(drawn), "frames": len(frames), "fps": fps,
                   "key": key, "final": final_text}


def play_dashboard(page, i, result, seconds=2.0):
    """Press play on a dashboard that animates the arm; check that it moves; report fps.

    While it plays, every new canvas frame is hashed and every instant the kernel drew is
    read from its status.  Problems: fewer than 5 frames, frames whose pixels repeat (the
    arm did not move), or instants that do not increase (the time marker went back or
    stood still).  Pauses the player afterwards (its play/pause button, if it still plays).
    """
    if not _js(page, "(i) => window.__ctlibHelpers.hasPlayer(i)", i):
        return
    _js(page, "(i) => window.__ctlibHelpers.playRecord(i)", i)
    page.wait_for_timeout(int(seconds * 1000))
    rec = page.evaluate("() => { const r = window.__ctlibPlay; r.stop();"
                        " return {frames: r.frames, times: r.times}; }")
    page.evaluate("(i) => { const b = document.querySelector(`[data-ctlib-dashboard=\"${i}\"] .ctlib-player "
                  ".widget-play button`); if (b && b.querySelector('i.fa-pause')) b.click(); }", i)  # pause if playing
    page.wait_for_timeout(300)                      # the last frame in flight lands before the moves
    frames, times = rec["frames"], rec["times"]
    hashes = [h for _, h in frames]
    fps = (len(frames) - 1) / ((frames[-1][0] - frames[0][0]) / 1000.0) if len(frames) >= 2 and frames[-1][0] > frames[0][0] else None
    result.play = {"frames": len(frames), "fps": fps, "instants": len(times),
                   "distinct": len(set(hashes)), "t_ms": times[:1] + times[-1:]}
    if len(frames) < 5:
        result.problems.append(f"play: only {len(frames)} frames in {seconds:g} s")
    elif len(set(hashes)) < 0.8 * len(hashes):
        result.problems.append(f"play: the arm did not move: {len(set(hashes))} distinct pictures in {len(hashes)} frames")
    if len(times) < 5 or any(b <= a for a, b in zip(times, times[1:])):
        result.problems.append(f"play: the time drawn did not increase frame to frame ({times[:8]}...)")


def exercise_dashboard(page, notebook, frontend, i, moves=5, bound_s=10.0, screenshot=None,
                       drag=True):
    """Move the first control of dashboard ``i`` ``moves`` times; check figure and status."""
    root = page.locator(f'[{DASH_ATTR}="{i}"]')
    labels = _js(page, "(i) => window.__ctlibHelpers.labels(i)", i)
    controls, counts = [], {"slider": 0, "dropdown": 0}
    for c in labels:
        controls.append({**c, "nth": counts[c["kind"]], "label": c["label"] or f"{c['kind']} {counts[c['kind']] + 1}"})
        counts[c["kind"]] += 1
    sliders = [c for c in controls if c["kind"] == "slider"]
    main = (sliders or controls)[0]
    result = DashboardResult(notebook, frontend, i, main["label"])
    result.live = bool(_js(page, "(i) => window.__ctlibHelpers.live(i)", i))
    status0 = _status(page, i)
    result.statuses.append(status0)
    if "⚠" in (status0 or ""):
        result.problems.append(f"status shows a caught error with the default values: {status0[:200]!r}")
    root.scroll_into_view_if_needed()
    if screenshot is not None:
        root.screenshot(path=str(screenshot))
        result.screenshot = screenshot
    play_dashboard(page, i, result)   # at the default values (the drag below may end where a run stops at once)
    changed_any = False
    for _ in range(moves):
        ok, changed = _one_move(page, i, root, main, bound_s, result)
        changed_any |= changed
        if not ok:
            return result
    for other in controls:  # the first control may not show in the text: try the others
        if changed_any:
            break
        if other is main:
            continue
        ok, changed = _one_move(page, i, root, other, bound_s, result)
        changed_any |= changed
        if not ok:
            return result
    if not changed_any:
        result.problems.append("the status text never changed after moving the controls: the new "
                               f"values may not reach the kernel (text: {status0[:120]!r})")
        return result
    if drag and sliders:
        drag_slider(page, i, root, sliders[0], bound_s, result)
    return result


def drive(page, notebook, frontend, *, bound_s=10.0, moves=5, shot_dir=None):
    """After all cells ran: check outputs and widgets, exercise every dashboard."""
    result = NotebookResult(notebook, frontend)
    t0 = time.perf_counter()
    install_helpers(page)
    result.problems += wait_widgets_rendered(page, bound_s)
    result.timings["settle_s"] = wait_canvases_settled(page)
    n = find_dashboards(page)
    result.timings["dashboards"] = n
    for i in range(1, n + 1):
        shot = None
        if i == 1 and shot_dir is not None:
            shot = Path(shot_dir) / f"{Path(notebook).stem}-{frontend}-dashboard-1.png"
        result.dashboards.append(exercise_dashboard(page, notebook, frontend, i, moves=moves,
                                                    bound_s=bound_s, screenshot=shot))
    result.problems += error_outputs(page)  # after the moves: errors they caused count too
    result.timings["exercise_s"] = time.perf_counter() - t0
    return result


def latency_table(results, target_ms=120, p95_ms=200, kernel_ms=30):
    """Markdown table: one row per dashboard, then the medians over all of them."""
    lines = [
        f"| notebook | frontend | dashboard | first slider | figure | moves | kernel median (ms) | "
        f"kernel CPU median (ms) | of which update (ms) | redraws | "
        f"median (ms) | p95 (ms) | max (ms) | median wall (ms) | drag: frames | drag: fps | "
        f"play: frames | play: fps | median ≤ {target_ms} ms |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    page, kernel, fps, play_fps = [], [], [], []
    cpu_medians = []                              # per dashboard: the kernel process's CPU time
    wall_medians = []                             # per dashboard: the callback's wall time (the target's measure)
    checked = [nb.pixels for nb in results if nb.pixels]      # notebooks whose pixels were checked
    for nb in results:
        if not nb.dashboards:
            lines.append(f"| {nb.notebook} | {nb.frontend} | (no dashboard) |" + " |" * 16)
        for d in nb.dashboards:
            s = d.summary()
            page += d.page_ms
            kernel += d.kernel_ms
            if d.kernel_cpu_ms:
                cpu_medians.append(statistics.median(d.kernel_cpu_ms))
            if d.kernel_ms:
                wall_medians.append(statistics.median(d.kernel_ms))
            if d.drag.get("fps"):
                fps.append(d.drag["fps"])
            if d.play.get("fps"):
                play_fps.append(d.play["fps"])
            played = (f"{d.play['frames']} | {d.play['fps']:.1f}" if d.play.get("fps") else
                      f"{d.play.get('frames', '-')} | -")
            ok = ("yes" if d.page_ms and statistics.median(d.page_ms) <= target_ms else
                  "no" if d.page_ms else "-")
            why = (f" (last not a blit: {d.full_reason})" if d.full_reason and d.full_reason != "first drawing"
                   else "")
            lines.append(f"| {d.notebook} | {d.frontend} | {d.index} | {d.label} | "
                         f"{'live' if d.live else 'png'} | {len(d.wall_ms)} | {s['median_kernel']} | {s['median_kernel_cpu']} | "
                         f"{s['median_update']} | {d.redraws}{why} | "
                         f"{s['median_page']} | {s['p95_page']} | {s['max_page']} | {s['median_wall']} | "
                         f"{d.drag.get('frames', '-')} | {s['fps']} | {played} | {ok} |")
    lines.append("")
    if page:
        srt = sorted(page)
        p95 = srt[min(len(srt) - 1, round(0.95 * (len(srt) - 1)))]
        kern = (f"; kernel callback (update + redraw) median {statistics.median(kernel):.0f} ms "
                f"(target ≤ {kernel_ms})") if kernel else ""
        lines.append(f"All moves ({len(page)}): slider → changed figure median {statistics.median(page):.0f} ms "
                     f"(target ≤ {target_ms}), p95 {p95:.0f} ms (target ≤ {p95_ms}){kern}.")
        by_kind = {}
        for nb in results:
            for d in nb.dashboards:
                for m in d.moves:
                    by_kind.setdefault(m["drawn"], []).append(m)
        if by_kind:
            def part(kind, ms):
                page_ms = sorted(m["page_ms"] for m in ms)
                kern = [m["kernel_ms"] for m in ms]
                return (f"{kind} {len(ms)} (median {statistics.median(page_ms):.0f}, "
                        f"p95 {page_ms[min(len(page_ms) - 1, round(0.95 * (len(page_ms) - 1)))]:.0f} ms; "
                        f"kernel median {statistics.median(kern):.0f} ms)")
            lines.append("The moves by how the kernel drew them (moves.json has each): "
                         + ", ".join(part(k, by_kind[k]) for k in ("blit", "axes", "full", "?") if k in by_kind) + ".")
        if wall_medians:
            lines.append(f"Kernel callback per dashboard (wall time, the target's measure): "
                         f"{sum(m <= kernel_ms for m in wall_medians)} of {len(wall_medians)} dashboards at most "
                         f"{kernel_ms} ms (median of a dashboard's moves), worst {max(wall_medians):.0f} ms.")
        if checked:
            lines.append(f"Frames the page dropped (a new one came while the one before loaded; harmless, as every "
                         f"frame is whole): {sum(c.get('dropped') or 0 for c in checked)} of "
                         f"{sum(c.get('frames') or 0 for c in checked)}; live canvases equal to the kernel's picture "
                         f"after the moves: {sum(c['canvases_compared'] for c in checked)}.")
        if cpu_medians:
            lines.append(f"Kernel CPU time per move (the kernel process, all its threads; Chromium and JupyterLab share "
                         f"the cores and lengthen the wall time above): {sum(m <= kernel_ms for m in cpu_medians)} "
                         f"of {len(cpu_medians)} dashboards at most {kernel_ms} ms (median of a dashboard's moves), "
                         f"worst {max(cpu_medians):.0f} ms.")
        if fps:
            lines.append(f"Dragging a slider end to end (20 steps in about 0.6 s): median {statistics.median(fps):.1f} "
                         "new figures per second.")
        if play_fps:
            lines.append(f"Playing the arm (2 s, 40 ms a frame): median {statistics.median(play_fps):.1f} frames "
                         f"per second over {len(play_fps)} dashboards (slowest {min(play_fps):.1f}).")
        lines.append("")
    lines.append("median/p95/max: in the page, key press → the figure shows new pixels (an image's bytes "
                 "or a live canvas's pixels); kernel: the Dashboard's own timing of update + redraw (wall, and the kernel process's CPU time); "
                 "wall: Python, key press → wait_for_function returned.")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- what the page shows
#: An init script: counts the frames ipympl's page loads as images, and those it drops (a new
#: frame set while the one before was still loading).  ``window.__ctlibImages``.
IMAGE_COUNTER = r"""
(() => {
  const counts = window.__ctlibImages = {frames: 0, loaded: 0, dropped: 0};
  const src = Object.getOwnPropertyDescriptor(HTMLImageElement.prototype, 'src');
  Object.defineProperty(HTMLImageElement.prototype, 'src', {
    configurable: true,
    get() { return src.get.call(this); },
    set(v) {
      if (typeof v === 'string' && v.startsWith('blob:')) {     // ipympl's frames (object URLs)
        counts.frames++;
        if (this.__ctlibLoading) counts.dropped++;
        this.__ctlibLoading = true;
        if (!this.__ctlibCounted) {
          this.__ctlibCounted = true;
          const done = () => { this.__ctlibLoading = false; };
          this.addEventListener('load', () => { counts.loaded++; done(); });
          this.addEventListener('error', done);
        }
      }
      src.set.call(this, v);
    }});
})();
"""

_KERNEL_PICTURES = r"""
import gc as _gc, json as _json, numpy as _np
from ctlib.course.canvas import LiveFigure as _LF
from ctlib.course.png import png_bytes as _png
_out = []
for _k, _live in enumerate(o for o in _gc.get_objects() if isinstance(o, _LF)):
    _p = {folder!r} + f"/kernel-{{_k}}.png"
    open(_p, "wb").write(_png(_np.asarray(_live.canvas.buffer_rgba())))
    _out.append(_p)
print(_json.dumps(_out))
"""


def kernel_run(connection_file, code, timeout_s=60):
    """Run ``code`` in a live kernel (a second client beside the page's); its printed text."""
    import jupyter_client

    client = jupyter_client.BlockingKernelClient(connection_file=str(connection_file))
    client.load_connection_file()
    client.start_channels()
    try:
        msg_id, out = client.execute(code, store_history=False), []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = client.get_iopub_msg(timeout=max(0.1, deadline - time.monotonic()))
            if msg["parent_header"].get("msg_id") != msg_id:
                continue
            kind = msg["msg_type"]
            if kind == "stream":
                out.append(msg["content"]["text"])
            elif kind == "error":
                raise RuntimeError(f"{msg['content']['ename']}: {msg['content']['evalue']}")
            elif kind == "status" and msg["content"]["execution_state"] == "idle":
                return "".join(out)
        raise TimeoutError(f"the kernel did not answer within {timeout_s} s")
    finally:
        client.stop_channels()


def stale_pixels(page, connection_file, folder, settle_s=1.0):
    """Compare each live canvas in the page with the kernel's picture of it; (problems, counts).

    After the moves, the page must show exactly what the kernel drew last: a frame the page
    dropped must leave no pixels of an older picture.  A page canvas is matched with the
    kernel's :class:`~ctlib.course.canvas.LiveFigure` of its size that it is closest to (a
    figure that is not a dashboard's has none and is skipped); more than 2 levels of 255 off
    in any channel counts as a different pixel.
    """
    import base64
    import io

    import numpy as np
    from PIL import Image

    page.wait_for_timeout(int(1000 * settle_s))
    urls = page.evaluate("""() => Array.from(document.querySelectorAll('.jupyter-matplotlib-canvas-container'))
        .map(box => box.querySelector('canvas')).filter(c => c && c.width > 50).map(c => c.toDataURL())""")
    counts = page.evaluate("() => window.__ctlibImages || null")
    Path(folder).mkdir(parents=True, exist_ok=True)
    paths = json.loads(kernel_run(connection_file, _KERNEL_PICTURES.format(folder=str(folder))).strip().splitlines()[-1])
    kernel = [np.asarray(Image.open(p).convert("RGBA")).astype(int) for p in paths]
    problems, compared = [], 0
    for k, url in enumerate(urls):
        shown = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGBA")).astype(int)
        off = [int((np.abs(pic - shown).max(axis=2) > 2).sum()) for pic in kernel if pic.shape == shown.shape]
        if not off:
            continue
        compared += 1
        if min(off) > 0:
            problems.append(f"live canvas {k + 1} ({shown.shape[1]} x {shown.shape[0]}): {min(off)} pixels differ "
                            "from the kernel's last picture (a dropped frame left stale pixels?)")
    if compared == 0 and kernel:
        problems.append(f"none of the page's {len(urls)} canvases matched the kernel's {len(kernel)} live figures")
    return problems, dict(counts or {}, canvases_compared=compared)


def check_pixels(page, result, connection_file, folder):
    """:func:`stale_pixels` for a notebook whose moves found no problem, into ``result``."""
    if result.all_problems():
        return
    stale, result.pixels = stale_pixels(page, connection_file, folder)
    result.problems += stale
