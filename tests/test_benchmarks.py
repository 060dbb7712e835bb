"""Smoke test of `python -m benchmarks`: its smallest case, without the optional peers.

The benchmark itself takes minutes and is not part of the test command; this runs
ctlib and the numpy baseline on 0.2 s of Example 4.4-1 and 4.5-1 through the same
code (contenders, interleaved timing, agreement, the table).
"""
import importlib
import re
import sys
from pathlib import Path

import pytest

from benchmarks import contenders, harness
from benchmarks import problem as P

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the test extra installs tomli
    import tomli as tomllib

SHORT = 0.2


@pytest.fixture(scope="module")
def pair():
    loaded = contenders.load(("ctlib_ref", "numpy_rk4"))
    assert [c.error for c in loaded] == [None, None]
    return loaded


def test_numpy_baseline_agrees_with_ctlib(pair):
    ctlib_c, numpy_c = pair
    ref = ctlib_c.methods["continuous"][0][1](SHORT)
    traj = numpy_c.methods["continuous"][0][1](SHORT)
    assert traj.t[-1] == pytest.approx(SHORT) and traj.q.shape == (201, 2)
    assert harness.max_deviation(traj, ref) < 1e-12          # the same RK4, to round-off
    ref_d = ctlib_c.methods["digital"][0][1](P.TS, P.KP, P.KV, SHORT, P.BOUND)
    traj_d = numpy_c.methods["digital"][0][1](P.TS, P.KP, P.KV, SHORT, P.BOUND)
    assert harness.max_deviation(traj_d, ref_d) < 1e-12
    assert harness.max_deviation(traj_d, ref) > 1e-6           # ZOH is not continuous control


def test_timing_and_table(pair):
    rows, entries = [], []
    for c in pair:
        label, run = c.methods["continuous"][0]
        row = harness.Row("1 · smoke", c.name, label, baseline=c.key == "ctlib_ref",
                          target=10.0 if c.key == "ctlib_ref" else None)
        rows.append(row)
        entries.append(harness.Entry(row, run=lambda h, run=run: run(h), full=SHORT))
    harness.round_robin(entries, repeats=2, warm=0.1)
    ref = entries[0].result
    for e in entries:
        assert e.row.status == "ok" and len(e.row.times) == 2
        e.row.delta = harness.max_deviation(e.result, ref)
    rows.append(harness.Row("1 · smoke", "Some Toolbox", "—", status="not installed",
                            note="not installed (ModuleNotFoundError: No module named 'x')"))
    table = harness.render(rows)
    lines = table.splitlines()
    assert lines[0].startswith("| problem | contender | method | median |")
    assert len(lines) == 2 + len(rows)
    assert "| 1 · smoke | ctlib |" in lines[2] and "target ≤ 10.00 s: ok" in lines[2]
    assert "numpy RK4 loop" in lines[3] and "disagrees" not in lines[3]
    assert "| Some Toolbox | — | not installed |" in lines[4]


def test_disagreement_is_flagged():
    row = harness.Row("x", "fast", "wrong", times=[1e-3], delta=2e-5)
    assert "**disagrees" in harness.render([row]) and "**2.0e-05**" in harness.render([row])


def test_missing_peer_is_reported_not_dropped(monkeypatch):
    from benchmarks.contenders import numpy_rk4

    def build(check_against=None):
        raise ModuleNotFoundError("No module named 'numpy_is_gone'")
    monkeypatch.setattr(numpy_rk4, "build", build)
    (c,) = contenders.load(("numpy_rk4",))
    assert c.error.startswith("not installed") and "numpy_is_gone" in c.error


def test_bench_extra_lists_the_peers():
    """`pip install -e '.[bench]'` installs every peer a contender module needs."""
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    project = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]
    extras = project["optional-dependencies"]
    bench = {re.match(r"\s*([A-Za-z0-9._-]+)", spec).group(1) for spec in extras["bench"]}
    peers = {importlib.import_module(f"benchmarks.contenders.{key}").DISTRIBUTION
             for key in contenders.MODULES}
    assert bench == peers - {"ctlib", "numpy", "scipy"}
