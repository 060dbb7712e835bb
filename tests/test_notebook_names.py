"""Every ctlib name a notebook uses still resolves (a renamed helper fails here, not in class).

The notebooks' code cells are parsed (cells with IPython magics are skipped
line by line); every ``import`` of a ctlib module and every attribute chain
read from such a module (``s44.figure_runs``, ``ctlib.paths.circle``) must
exist.
"""
import ast
import importlib
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def code_of(path):
    cells = json.loads(path.read_text())["cells"]
    lines = []
    for cell in cells:
        if cell["cell_type"] != "code":
            continue
        src = "".join(cell["source"])
        lines += [ln for ln in src.splitlines() if not ln.lstrip().startswith(("%", "!"))]
        lines.append("")
    return "\n".join(lines)


def ctlib_names(tree):
    """(module aliases -> module name, imported names) from the notebook's imports."""
    aliases, imported = {}, []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "ctlib":
                    aliases[a.asname or a.name.split(".")[0]] = a.name if a.asname else "ctlib"
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "ctlib":
            for a in node.names:
                imported.append((node.module, a.name))
                try:
                    importlib.import_module(f"{node.module}.{a.name}")
                    aliases[a.asname or a.name] = f"{node.module}.{a.name}"
                except ImportError:
                    pass
    return aliases, imported


def chains(tree, aliases):
    """Every attribute chain rooted at a module alias, e.g. ('s44', 'figure_runs')."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            parts, cur = [], node
            while isinstance(cur, ast.Attribute):
                parts.append(cur.attr)
                cur = cur.value
            if isinstance(cur, ast.Name) and cur.id in aliases:
                found.add((cur.id, *reversed(parts)))
    return found


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 6


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_ctlib_name_resolves(path):
    tree = ast.parse(code_of(path))
    aliases, imported = ctlib_names(tree)
    missing = []
    for module, name in imported:
        if not hasattr(importlib.import_module(module), name):
            missing.append(f"from {module} import {name}")
    for alias, *attrs in sorted(chains(tree, aliases)):
        obj = importlib.import_module(aliases[alias])
        for i, attr in enumerate(attrs):
            if isinstance(obj, type(ctlib_mod := importlib.import_module("ctlib"))) and not hasattr(obj, attr):
                try:   # a submodule not imported yet: ctlib.course.figures
                    obj = importlib.import_module(f"{obj.__name__}.{attr}")
                    continue
                except ImportError:
                    pass
            if not hasattr(obj, attr):
                missing.append(".".join([alias, *attrs[: i + 1]]))
                break
            obj = getattr(obj, attr)
            if not isinstance(obj, type(ctlib_mod)):
                break      # beyond a module: an object's attributes are its own business
    assert not missing, f"{path.name} uses names that no longer exist: {missing}"
