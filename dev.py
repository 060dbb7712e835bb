#!/usr/bin/env python3
"""Set up the course and run it: the two commands a newcomer needs.

    python3 dev.py lab                   # open JupyterLab on notebooks/
    python3 dev.py test [pytest args]    # run every test and every notebook

For instructors (tools/release.py):

    python3 dev.py release               # release/student/: the notebooks without worked solutions
    python3 dev.py html                  # release/html/: those notebooks executed, as web pages

`lab`, `test` and `html` create (or reuse) the virtual environment ``.venv`` next to this file and
install the project into it, editable, with the extra the command needs
(``pip install -e ".[lab]"`` / ``".[test]"``; `html` uses the test extra, which has
nbconvert). `release` needs no environment (standard library only). They re-install only when
``pyproject.toml`` or the set of extras changed: a stamp file inside ``.venv``
holds a hash of both. Standard library only; Linux, macOS and Windows (there,
``py dev.py ...``).
"""
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / "ctlib-dev-stamp.json"
EXTRAS = {"lab": ["lab"], "test": ["test"], "html": ["test"]}  # extras each command needs

# The environment the tests need (conftest.py gives it to plain `pytest` too).
TEST_ENV = {
    "MPLBACKEND": "Agg",
    "CTLIB_TEST": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "PYDEVD_DISABLE_FILE_VALIDATION": "1",
}


def say(msg):
    print(f"[dev.py] {msg}", flush=True)


def venv_python():
    if os.name == "nt":
        return VENV / "Scripts" / "python.exe"
    return VENV / "bin" / "python"


def call(cmd, env=None):
    """Run a command in the foreground and return its exit code.

    Ctrl+C reaches the child as well (same console), so wait for it to shut down
    cleanly (a server stops its kernels) instead of killing it; pass SIGTERM on.
    """
    proc = subprocess.Popen([str(c) for c in cmd], cwd=ROOT, env=env)
    signal.signal(signal.SIGTERM, lambda *_: proc.terminate())
    while True:
        try:
            return proc.wait()
        except KeyboardInterrupt:
            pass


def run(cmd):
    """Run a command; exit with its code if it fails."""
    code = call(cmd)
    if code != 0:
        say(f"failed (exit code {code}): {' '.join(str(c) for c in cmd)}")
        sys.exit(code)


def venv_works():
    py = venv_python()
    if not py.exists():
        return False
    probe = subprocess.run([str(py), "-c", "import pip"], capture_output=True)
    return probe.returncode == 0


def ensure_venv():
    if venv_works():
        return
    if VENV.exists():
        say(f"{VENV.name} is broken: re-creating it")
        shutil.rmtree(VENV)
    else:
        say(f"creating {VENV.name} with Python {sys.version.split()[0]}")
    try:
        venv.EnvBuilder(with_pip=True).create(VENV)
    except Exception as exc:  # e.g. Debian/Ubuntu without python3-venv
        say(f"could not create {VENV.name}: {exc}")
        say("on Debian/Ubuntu: sudo apt install python3-venv; then run this again")
        shutil.rmtree(VENV, ignore_errors=True)
        sys.exit(1)


def read_stamp():
    try:
        return json.loads(STAMP.read_text())
    except (OSError, ValueError):
        return {}


def stamp_hash(extras):
    data = (ROOT / "pyproject.toml").read_bytes() + ",".join(extras).encode()
    return hashlib.sha256(data).hexdigest()


def ensure_installed(command):
    """Install the project with the extras of `command` (and those already there)."""
    stamp = read_stamp()
    extras = sorted(set(stamp.get("extras", [])) | set(EXTRAS[command]))
    if stamp.get("hash") == stamp_hash(extras):
        say(f"{VENV.name} is up to date (ctlib[{','.join(extras)}])")
        return
    say(f"installing ctlib[{','.join(extras)}] into {VENV.name} "
        "(the first time this takes a few minutes)")
    STAMP.unlink(missing_ok=True)
    run([venv_python(), "-m", "pip", "install", "--disable-pip-version-check",
         "-e", f".[{','.join(extras)}]"])
    STAMP.write_text(json.dumps({"extras": extras, "hash": stamp_hash(extras)}))


def warm_in_background():
    """Compile the course's loops and laws while JupyterLab starts (see ctlib/course/warm.py)."""
    log = VENV / "ctlib-warm.log"
    with open(log, "w") as out:
        subprocess.Popen([venv_python(), "-m", "ctlib.course.warm"], stdout=out, stderr=subprocess.STDOUT,
                         stdin=subprocess.DEVNULL, cwd=ROOT)
    say(f"compiling the course's simulation code in the background (the first time about 30-60 s, "
        f"then a second or two; log: {log.relative_to(ROOT)})")


def lab(args):
    warm_in_background()
    cmd = [venv_python(), "-m", "jupyter", "lab", "notebooks"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")  # e.g. in a container
    say("starting JupyterLab on notebooks/ (stop it with Ctrl+C)")
    return call(cmd + args)


def test(args):
    env = dict(os.environ, **TEST_ENV)
    say(" ".join(["running pytest", *args]))
    return call([venv_python(), "-m", "pytest", *args], env=env)


def release(args):
    """Write release/student/ with this Python (the standard library is enough)."""
    from tools.release import main as release_main
    return release_main(["student"])


def html(args):
    """Execute the student notebooks in .venv and write them as HTML pages to release/html/."""
    say("building the student release, then executing each notebook (a minute or two)")
    return call([venv_python(), "-m", "tools.release", "html"])


USAGE = """usage: python3 dev.py lab [jupyter lab args]
       python3 dev.py test [pytest args]
       python3 dev.py release
       python3 dev.py html"""


def main(argv):
    commands = {"lab": lab, "test": test, "release": release, "html": html}
    if not argv or argv[0] not in commands or (argv[0] in ("release", "html") and argv[1:]):
        print(USAGE, file=sys.stderr)
        return 2
    command, args = argv[0], argv[1:]
    if command in EXTRAS:
        ensure_venv()
        ensure_installed(command)
    return commands[command](args)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
