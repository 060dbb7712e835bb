"""Tests of the repository itself: environment files, notebook hygiene, no local paths."""
import ast
import json
import re
import sys
from pathlib import Path

import pytest
import yaml

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the test extra installs tomli
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted(p for p in (ROOT / "notebooks").rglob("*.ipynb")
                   if ".ipynb_checkpoints" not in p.parts)

#: The first code cell of every notebook. Notebook authors: copy it exactly.
FIRST_CELL = """\
%matplotlib inline
import numpy as np
import matplotlib.pyplot as plt
import ctlib

np.set_printoptions(precision=4, suppress=True)
rng = np.random.default_rng(0)"""

#: PyPI name -> conda-forge name, where they differ.
CONDA_NAMES = {"matplotlib": "matplotlib-base"}


def normalise(name):
    return name.strip().lower().replace("_", "-").replace(".", "-")


def requirement_name(spec):
    """'numpy>=1.24', "tomli>=1.1; python_version < '3.11'", 'control >=0.10' -> name."""
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", spec)
    assert match, f"cannot read a package name from {spec!r}"
    return normalise(match.group(1))


def pyproject_packages():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    specs = list(project["dependencies"])
    for extra in ("test", "lab"):
        specs += project["optional-dependencies"][extra]
    names = {requirement_name(s) for s in specs}
    return {CONDA_NAMES.get(n, n) for n in names}, project


def environment_packages():
    env = yaml.safe_load((ROOT / "environment.yml").read_text(encoding="utf-8"))
    conda, pip = [], []
    for dep in env["dependencies"]:
        if isinstance(dep, dict):
            pip += dep["pip"]
        else:
            conda.append(dep.split("::")[-1])  # allow channel::name
    return conda, pip, env


def test_environment_yml_matches_pyproject():
    expected, _ = pyproject_packages()
    conda, pip, env = environment_packages()
    names = {requirement_name(s) for s in conda} - {"python", "pip"}
    names |= {requirement_name(s) for s in pip if not s.startswith("-")}
    assert env["channels"] == ["conda-forge"]
    missing, extra = sorted(expected - names), sorted(names - expected)
    assert not missing and not extra, (
        f"environment.yml and pyproject.toml disagree: missing from environment.yml: "
        f"{missing}; only in environment.yml: {extra}")


def test_environment_yml_python_and_project():
    _, project = pyproject_packages()
    conda, pip, _ = environment_packages()
    pythons = [s.replace(" ", "") for s in conda if requirement_name(s) == "python"]
    assert pythons == ["python" + project["requires-python"].replace(" ", "")]
    assert "-e ." in pip, "environment.yml should install the project itself (pip: -e .)"


def code_cells(nb):
    return [(i, c) for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code"]


def load(path):
    return json.loads(path.read_text(encoding="utf-8"))


def test_notebooks_have_no_outputs():
    problems = []
    for path in NOTEBOOKS:
        nb = load(path)
        for i, cell in code_cells(nb):
            if cell.get("outputs"):
                problems.append(f"{path.relative_to(ROOT)}: cell {i} has outputs")
            if cell.get("execution_count") is not None:
                problems.append(f"{path.relative_to(ROOT)}: cell {i} has an execution count")
        if "widgets" in nb.get("metadata", {}):
            problems.append(f"{path.relative_to(ROOT)}: saved widget state in the notebook metadata")
    assert not problems, ("clear the outputs before committing (e.g. `jupyter nbconvert "
                          "--clear-output --inplace`):\n" + "\n".join(problems))


def test_notebooks_start_with_the_shared_cell():
    problems = []
    for path in NOTEBOOKS:
        cells = code_cells(load(path))
        if not cells:
            problems.append(f"{path.relative_to(ROOT)}: no code cell")
            continue
        i, cell = cells[0]
        source = cell["source"]
        source = "".join(source) if isinstance(source, list) else source
        if source.strip() != FIRST_CELL:
            problems.append(f"{path.relative_to(ROOT)}: first code cell (cell {i}) is not FIRST_CELL")
    assert not problems, ("every notebook's first code cell must be FIRST_CELL of "
                          "tests/test_repository.py:\n" + "\n".join(problems))


def test_no_machine_paths():
    forbidden = ["/work/", "/tmp/", "/root/"]
    home = Path.home()
    if len(home.parts) > 2:  # e.g. /home/alice, not / or /root
        forbidden.append(home.as_posix() + "/")
    files = [*NOTEBOOKS, *(ROOT / "notebooks").rglob("*.md"), *(ROOT / "ctlib").rglob("*.py"),
             ROOT / "README.md", ROOT / "environment.yml", ROOT / "pyproject.toml"]
    problems = []
    for path in files:
        if not path.is_file():
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            problems += [f"{path.relative_to(ROOT)}:{n}: names {word!r}"
                         for word in forbidden if word in line]
    assert not problems, "paths of one machine in the repository:\n" + "\n".join(problems)


def _bound_and_read(source):
    """Names a cell binds (anywhere, arguments included) and names it reads."""
    source = "\n".join(ln for ln in source.splitlines() if not ln.lstrip().startswith(("%", "!")))
    tree = ast.parse(source)
    bound, read = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.Name):
            (bound if isinstance(node.ctx, ast.Store) else read).add(node.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            bound |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return bound, read


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_no_cell_needs_a_worked_solution(path):
    """Worked solutions keep their own names: nothing outside them reads a name only a solution
    cell defines, so the notebook still runs with the solution cells taken out (a student release)."""
    only_in_solutions, elsewhere, problems = {}, set(), []
    for i, cell in code_cells(load(path)):
        bound, read = _bound_and_read("".join(cell["source"]))
        if "solution" in cell["metadata"].get("tags", []):
            only_in_solutions.update({n: i for n in bound - elsewhere})
            continue
        needed = sorted(n for n in read - bound if n in only_in_solutions and n not in elsewhere)
        if needed:
            problems.append(f"cell {i} reads {needed}, defined only in solution cell(s) "
                            f"{sorted({only_in_solutions[n] for n in needed})}")
        elsewhere |= bound
    assert not problems, f"{path.name}: " + "; ".join(problems)
