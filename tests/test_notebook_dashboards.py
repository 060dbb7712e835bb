"""A cell that calls a dashboard's ``update`` itself puts the figure back to the sliders' values.

A dashboard draws its figure live: a later cell that checks ``update(...)`` with other values
changes the lines, legends and titles of the figure on the page.  The next slider move then
finds another figure than the one it kept and draws it whole (a slow first move), and until
then the figure and the sliders disagree.  So such a cell ends with
``update(**dash.values)`` (``dash`` being the dashboard made with that ``update``).
"""
import ast
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def code_cells(path):
    for number, cell in enumerate(json.loads(path.read_text())["cells"], 1):
        if cell["cell_type"] == "code":
            src = "".join(cell["source"])
            yield number, ast.parse("\n".join(ln for ln in src.splitlines()
                                              if not ln.lstrip().startswith(("%", "!"))))


def dashboards_made(tree):
    """{update name: dashboard name} for each ``dash = Dashboard(update, ...)`` in a cell."""
    made = {}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
                and isinstance(node.value.func, ast.Name) and node.value.func.id == "Dashboard"
                and node.value.args and isinstance(node.value.args[0], ast.Name)
                and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name)):
            made[node.value.args[0].id] = node.targets[0].id
    return made


def restores(statement, update, dash):
    """Whether a statement is ``update(**dash.values)``."""
    call = statement.value if isinstance(statement, ast.Expr) else None
    return (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == update
            and not call.args and len(call.keywords) == 1 and call.keywords[0].arg is None
            and isinstance(call.keywords[0].value, ast.Attribute)
            and call.keywords[0].value.attr == "values"
            and isinstance(call.keywords[0].value.value, ast.Name)
            and call.keywords[0].value.value.id == dash)


def cells_that_leave_a_figure_changed(path):
    live, bad = {}, []
    for number, tree in code_cells(path):
        made = dashboards_made(tree)
        for update, dash in live.items():
            if update in made:
                continue                        # the cell makes that dashboard again
            calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                     and isinstance(n.func, ast.Name) and n.func.id == update]
            if calls and not (tree.body and restores(tree.body[-1], update, dash)):
                bad.append(f"cell {number} calls {update}(...) but does not end with "
                           f"{update}(**{dash}.values)")
        live.update(made)
    return bad


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_cells_that_call_a_dashboards_update_put_its_figure_back(path):
    assert cells_that_leave_a_figure_changed(path) == []


def test_the_check_finds_a_cell_that_leaves_the_figure_changed(tmp_path):
    cells = [{"cell_type": "code", "metadata": {}, "outputs": [], "execution_count": None, "source": src}
             for src in ("dash = Dashboard(update, fig, k=(1.0, 0.0, 2.0, 0.1))",
                         "assert update(k=2.0) == ''",
                         "assert update(k=2.0) == ''\nupdate(**dash.values)")]
    path = tmp_path / "x.ipynb"
    path.write_text(json.dumps({"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}))
    assert cells_that_leave_a_figure_changed(path) == [
        "cell 2 calls update(...) but does not end with update(**dash.values)"]
