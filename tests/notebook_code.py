"""Run the cells of a course notebook that define what a test needs (the code a student reads).

``namespace("4.2-path-generation.ipynb", ("def circle_dashboard", ...), {"np": np, ...})``
finds, for each prefix, the one code cell whose source starts with it, and executes those
cells in order in the given namespace; a prefix found in no cell or in two fails the test.
"""
from __future__ import annotations

import pathlib

import nbformat

NOTEBOOKS = pathlib.Path(__file__).resolve().parents[1] / "notebooks"


def namespace(notebook, defines, ns):
    path = NOTEBOOKS / notebook
    cells = [c.source for c in nbformat.read(path, 4).cells if c.cell_type == "code"]
    for start in defines:
        found = [src for src in cells if src.startswith(start)]
        assert len(found) == 1, f"{notebook}: {len(found)} code cells start with {start!r} (want 1)"
        exec(compile(found[0], str(path), "exec"), ns)
    return ns
