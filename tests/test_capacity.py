"""benchmarks/capacity.py's smoke run: two kernels with a drawn dashboard, sliders moved, numbers out."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_capacity_smoke_run_measures_two_kernels():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "benchmarks.capacity", "--smoke"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    rows = [ln for ln in done.stdout.splitlines() if re.match(r"\| \d+ \|", ln)]
    assert len(rows) == 1, done.stdout
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    k, moves, median, p95 = cells[0], int(cells[1]), float(cells[2].split()[0]), float(cells[3].split()[0])
    assert k == "2" and moves == 12                      # 2 kernels x 2 moves/s x 3 s, every reply came
    assert 0 < median <= p95
    rss = float(cells[7].split()[0])
    assert 100 < rss < 2000                              # MB: a kernel with ctlib and a dashboard
    assert "Memory after the dashboard is drawn" in done.stdout


def test_the_moves_change_the_value_every_time():
    from benchmarks import capacity

    assert all(a != b for a, b in zip(capacity.VALUES, capacity.VALUES[1:] + capacity.VALUES[:1]))
    assert "dash.widget()" in capacity.SETUP
