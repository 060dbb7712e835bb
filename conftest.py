"""Plain `pytest` (from .venv) runs with the environment `python3 dev.py test` sets.

Loaded before any test module or notebook kernel starts, so the thread limits and the
matplotlib backend reach the kernels too. Variables already set are left alone.
"""
import os

from dev import TEST_ENV

for name, value in TEST_ENV.items():
    os.environ.setdefault(name, value)
