"""Fixtures of the browser tests: a JupyterLab (and a Voila) server on a copy of notebooks/,
headless Chromium driven by Playwright, and the latency table printed at the end.

Every server and browser is started here and stopped by its own handle (Popen / Playwright
objects) in a ``finally``, also when a test fails or the run is interrupted.
"""
from __future__ import annotations

import importlib.util
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

import nbdriver

from nbdriver import NOTEBOOK_DIR, REPORT_DIR, RESULTS, ROOT, write_report

ENABLE_HINT = ("to run them: install Chromium (Debian/Ubuntu: `apt-get install chromium`, or put "
               "`chromium` on PATH, or set CTLIB_CHROMIUM) and the test extra "
               "(`pip install -e \".[test]\"`, which `python3 dev.py test` does)")

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run",
                 "--disable-dev-shm-usage"]



def chromium_path():
    for candidate in (os.environ.get("CTLIB_CHROMIUM"), "/usr/bin/chromium",
                      shutil.which("chromium"), shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def missing_requirements():
    missing = []
    if chromium_path() is None:
        missing.append("Chromium (/usr/bin/chromium or `chromium` on PATH)")
    for module in ("playwright", "jupyterlab", "ipykernel", "ipywidgets"):
        if importlib.util.find_spec(module) is None:
            missing.append(f"the Python package {module}")
    return missing


@pytest.fixture(scope="session")
def browser_requirements():
    missing = missing_requirements()
    if missing:
        message = "missing " + ", ".join(missing) + "; " + ENABLE_HINT
        if os.environ.get("CTLIB_REQUIRE_BROWSER", "") not in ("", "0"):  # .ci/run sets it
            pytest.fail("CTLIB_REQUIRE_BROWSER is set but the browser tests cannot run: " + message,
                        pytrace=False)
        pytest.skip("browser tests skipped, " + message)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A Jupyter server process (JupyterLab or Voila) on loopback, stopped by its PID."""

    def __init__(self, name, argv, env, cwd, log_path, port, token, ready_path):
        self.env = env
        self.name, self.port, self.token = name, port, token
        self.base_url = f"http://127.0.0.1:{port}"
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(argv, env=env, cwd=cwd, stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)  # Ctrl+C reaches it only through us
        self.started = time.perf_counter()
        self.ready_s = None
        self._wait_ready(ready_path)

    def _wait_ready(self, path, timeout_s=120):
        url = f"{self.base_url}{path}{'&' if '?' in path else '?'}token={self.token}"
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"{self.name} exited with code {self.proc.returncode}:\n{self.log_tail()}")
            try:
                with urllib.request.urlopen(url, timeout=2) as r:
                    if r.status == 200:
                        self.ready_s = time.perf_counter() - self.started
                        return
            except (urllib.error.URLError, OSError):
                pass
            time.sleep(0.2)
        raise RuntimeError(f"{self.name} did not answer within {timeout_s} s:\n{self.log_tail()}")

    def api(self, method, path):
        req = urllib.request.Request(f"{self.base_url}{path}", method=method,
                                     headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(req, timeout=10) as r:
            body = r.read()
        return json.loads(body) if body else None

    def connection_file(self, path):
        """The connection file of the kernel of the notebook ``path`` (in the workspace's runtime folder)."""
        kernels = [s["kernel"]["id"] for s in self.api("GET", "/api/sessions") if s.get("path") == path]
        if not kernels:
            raise RuntimeError(f"no kernel runs {path}")
        return Path(self.env["JUPYTER_RUNTIME_DIR"]) / f"kernel-{kernels[0]}.json"

    def shutdown_kernels_of(self, path):
        """Delete the sessions (and so the kernels) opened on ``path`` (Lab keeps them otherwise)."""
        try:
            for s in self.api("GET", "/api/sessions"):
                if s.get("path") == path:
                    self.api("DELETE", f"/api/sessions/{s['id']}")
        except (urllib.error.URLError, OSError, ValueError):
            pass

    def log_tail(self, n=40):
        self._log.flush()
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""

    def stop(self):
        """SIGTERM by PID (the server shuts its kernels down), SIGKILL if it hangs."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._log.close()


@pytest.fixture(scope="session")
def sigterm_as_interrupt():
    """`python3 dev.py test` passes SIGTERM on to pytest: turn it into KeyboardInterrupt so
    the fixtures' finally blocks stop the servers and the browser."""
    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")
    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@pytest.fixture(scope="session")
def report_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("browser-report", numbered=False)
    REPORT_DIR[:] = [path]
    return path


@pytest.fixture(scope="session")
def workspace(tmp_path_factory, browser_requirements):
    """A copy of notebooks/ to serve, and private Jupyter folders (kernelspec, settings)."""
    base = tmp_path_factory.mktemp("browser-serve")
    serve = base / "notebooks"
    shutil.copytree(NOTEBOOK_DIR, serve, ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    # The kernel of this Python, whatever the user's kernelspecs say.
    kernel = base / "jupyter-path" / "kernels" / "python3"
    kernel.mkdir(parents=True)
    (kernel / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (ipykernel)", "language": "python"}))
    # No news/update toast (it covers screenshots), no saved workspace.
    settings = base / "lab-settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(
        json.dumps({"fetchNews": "false", "checkForUpdates": False}))
    env = dict(os.environ)
    env.update({
        "JUPYTER_PATH": str(base / "jupyter-path"),
        "JUPYTER_CONFIG_DIR": str(base / "jupyter-config"),
        "JUPYTERLAB_SETTINGS_DIR": str(base / "lab-settings"),
        "JUPYTERLAB_WORKSPACES_DIR": str(base / "lab-workspaces"),
        "IPYTHONDIR": str(base / "ipython"),
        # the kernels import ctlib from this working tree
        "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
        # the kernels' connection files, for a second client (nbdriver.stale_pixels)
        "JUPYTER_RUNTIME_DIR": str(base / "runtime"),
    })
    return {"base": base, "serve": serve, "env": env, "runtime": base / "runtime"}


@pytest.fixture(scope="session")
def lab(workspace, sigterm_as_interrupt):
    port, token = free_port(), secrets.token_hex(16)
    argv = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
            "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}", "--allow-root",
            f"--ServerApp.root_dir={workspace['serve']}", "--LabApp.news_url=None",
            "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
            "--LabApp.expose_app_in_browser=True"]  # window.jupyterapp: cell models (hidden inputs)
    server = None
    try:
        server = Server("JupyterLab", argv, workspace["env"], workspace["serve"], workspace["base"] / "lab.log",
                        port, token, "/api/status")
        yield server
    finally:
        if server is not None:
            server.stop()


@pytest.fixture(scope="module")
def voila(workspace, sigterm_as_interrupt):
    """A Voila server on the same copy (Voila runs all cells of a notebook it renders)."""
    if importlib.util.find_spec("voila") is None:
        pytest.skip("Voila is not installed (it is in the test extra: pip install -e \".[test]\")")
    port, token = free_port(), secrets.token_hex(16)
    runtime = workspace["runtime"]
    runtime.mkdir(exist_ok=True)
    argv = [sys.executable, "-m", "voila", "--no-browser", "--Voila.ip=127.0.0.1", f"--port={port}",
            "--Voila.port_retries=0", f"--token={token}", "--show_tracebacks=True",
            f"--Voila.connection_dir_root={runtime}",          # its kernels' connection files (stale_pixels)
            str(workspace["serve"])]
    server = None
    try:
        server = Server("Voila", argv, workspace["env"], workspace["serve"], workspace["base"] / "voila.log",
                        port, token, "/")
        yield server
    finally:
        if server is not None:
            server.stop()


@pytest.fixture(scope="session")
def browser(browser_requirements, sigterm_as_interrupt):
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    chromium = None
    try:
        chromium = pw.chromium.launch(executable_path=chromium_path(), headless=True,
                                      args=CHROMIUM_ARGS)
        yield chromium
    finally:
        if chromium is not None:
            chromium.close()
        pw.stop()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        pg = context.new_page()
        pg.add_init_script(nbdriver.IMAGE_COUNTER)     # counts the frames a page drops
        pg.set_default_timeout(30_000)
        yield pg
    finally:
        context.close()


def pytest_terminal_summary(terminalreporter):
    if not RESULTS:
        return
    path = write_report()
    terminalreporter.section("browser tests: latency slider input → changed figure")
    terminalreporter.write(nbdriver.latency_table(RESULTS))
    terminalreporter.write_line(f"table: {path}")
    terminalreporter.write_line(f"screenshots: {path.parent}/*.png")
