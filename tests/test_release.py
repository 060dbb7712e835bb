"""The student release (``python3 dev.py release``) and the HTML copy (``python3 dev.py html``).

Worked solutions are marked twice, by the tag ``solution`` and by nbgrader's cell metadata
(schema version 3); the release removes them and everything that would give an answer away.
"""
import ast
import base64
import doctest
import json
import re
from pathlib import Path

import pytest

import dev
from tools import release

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = release.notebooks(ROOT / "notebooks")

#: nbgrader's cell metadata, schema version 3 (nbgrader/nbgraderformat/v3.json): every key allowed.
NBGRADER_KEYS = {"schema_version", "grade", "locked", "solution", "task", "grade_id", "points",
                 "checksum", "cell_type"}
GRADE_ID = re.compile(r"^[a-zA-Z0-9_\-]+$")


def load(path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


def source(cell):
    return "".join(cell["source"])


def tagged(cell):
    return "solution" in cell["metadata"].get("tags", [])


def nbgrader_problems(cell):
    """What nbgrader 3 would refuse in a cell's nbgrader metadata (its validator's rules)."""
    meta = cell["metadata"]["nbgrader"]
    problems = [f"unknown key {k!r}" for k in sorted(set(meta) - NBGRADER_KEYS)]
    if meta.get("schema_version") != 3:
        problems.append("schema_version is not 3")
    problems += [f"{k!r} is not true/false" for k in ("grade", "locked", "solution", "task")
                 if not isinstance(meta.get(k), bool)]
    if not GRADE_ID.match(str(meta.get("grade_id", ""))):
        problems.append("grade_id missing or not made of letters, digits, '_' and '-'")
    if meta.get("grade") and not isinstance(meta.get("points"), (int, float)):
        problems.append("a grade cell needs points")
    if cell["cell_type"] == "markdown" and meta.get("solution") and not meta.get("grade"):
        problems.append("a markdown solution cell must also be a grade cell (points 0)")
    return problems


def test_docstring_examples():
    result = doctest.testmod(release)
    assert result.attempted > 0 and result.failed == 0


def test_solution_cells_carry_nbgrader_metadata():
    """Tag `solution` <=> nbgrader solution cell, hidden, valid for nbgrader 3, unique grade_id."""
    problems, ids = [], {}
    for path in NOTEBOOKS:
        for i, cell in enumerate(load(path)["cells"]):
            where = f"{path.name} cell {i}"
            meta = cell["metadata"].get("nbgrader")
            if tagged(cell) != bool(meta and meta.get("solution")):
                problems.append(f"{where}: tagged solution {tagged(cell)}, nbgrader solution "
                                f"{bool(meta and meta.get('solution'))}; add both or neither, e.g. "
                                '"nbgrader": {"grade": false, "grade_id": "solution-4_x_y-n", '
                                '"locked": false, "schema_version": 3, "solution": true, "task": false}')
            if meta is None:
                continue
            problems += [f"{where}: {p}" for p in nbgrader_problems(cell)]
            if meta.get("grade_id") in ids:
                problems.append(f"{where}: grade_id {meta['grade_id']!r} also in {ids[meta['grade_id']]}")
            ids[meta.get("grade_id")] = where
            hidden = cell["metadata"].get("jupyter", {})
            wanted = ["source_hidden"] + (["outputs_hidden"] if cell["cell_type"] == "code" else [])
            if not all(hidden.get(k) for k in wanted):
                problems.append(f"{where}: a worked solution is hidden by default ({wanted})")
    assert len(ids) >= 40, f"only {len(ids)} solution cells found"
    assert not problems, "\n".join(problems)


def test_nbgrader_rules_are_enforced():
    """The checker above refuses what nbgrader 3 refuses."""
    good = {"grade": False, "grade_id": "solution-4_2_1-1", "locked": False, "schema_version": 3,
            "solution": True, "task": False}
    assert nbgrader_problems({"cell_type": "code", "metadata": {"nbgrader": good}}) == []
    assert nbgrader_problems({"cell_type": "markdown", "metadata": {"nbgrader": good}}) == [
        "a markdown solution cell must also be a grade cell (points 0)"]
    assert nbgrader_problems({"cell_type": "markdown", "metadata": {"nbgrader": dict(good, grade=True)}}) == [
        "a grade cell needs points"]
    assert len(nbgrader_problems({"cell_type": "code", "metadata": {"nbgrader": dict(
        good, grade_id="a b", schema_version=2, extra=1)}})) == 3


def notebook(*cells, **metadata):
    return {"cells": list(cells), "metadata": dict(metadata), "nbformat": 4, "nbformat_minor": 5}


def code(src, **metadata):
    return {"cell_type": "code", "execution_count": 3, "id": src[:8], "metadata": metadata,
            "outputs": [{"output_type": "stream", "name": "stdout", "text": "42\n"}], "source": src}


def test_student_notebook_removes_solutions_and_outputs():
    nb = notebook(code("x = 1", tags=["solution", "other"]),
                  code("y = 2", nbgrader={"solution": True}),
                  code("z = 3", tags=["other", "solution"], jupyter={"source_hidden": True}),
                  code("answer = None", tags=["other"]),
                  {"cell_type": "markdown", "id": "m", "metadata": {"tags": ["solution"]}, "source": "text"},
                  {"cell_type": "markdown", "id": "k", "metadata": {}, "source": "kept"},
                  widgets={"state": {}}, kernelspec={"name": "python3"})
    before = json.dumps(nb)
    out = release.student_notebook(nb)
    assert json.dumps(nb) == before, "the instructor's notebook must not change"
    assert [source(c) for c in out["cells"]] == ["answer = None", "kept"]
    assert out["cells"][0]["outputs"] == [] and out["cells"][0]["execution_count"] is None
    assert out["cells"][0]["metadata"] == {"tags": ["other"]}
    assert out["metadata"] == {"kernelspec": {"name": "python3"}}
    keep = code("a = 1", nbgrader={"solution": False, "grade": True, "points": 1}, tags=["solution-free"])
    assert release.student_notebook(notebook(keep))["cells"][0]["metadata"] == {"tags": ["solution-free"]}


def test_bad_input_is_named(tmp_path):
    with pytest.raises(TypeError, match=r"^nb must be a notebook as a dict with a list of 'cells', got str$"):
        release.student_notebook("4.2-path-generation.ipynb")
    with pytest.raises(FileNotFoundError, match=r"^source must be a folder of notebooks; no \*\.ipynb in "):
        release.build_release(tmp_path / "out", source=tmp_path)
    with pytest.raises(ValueError, match=r"^names must be notebooks of .*; not found: \['4\.9\.ipynb'\]$"):
        release.build_html(tmp_path / "html", tmp_path / "student", names=["4.9.ipynb"])
    assert dev.main(["release", "now"]) == 2 and dev.main(["html", "-x"]) == 2


def bound_names(src):
    """(name, value node or None) for every name a code cell binds."""
    src = "\n".join(ln for ln in src.splitlines() if not ln.lstrip().startswith(("%", "!")))
    found, assigned = [], set()
    for node in ast.walk(ast.parse(src)):          # breadth first: an Assign before its targets
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            found.append((node.name, None))
        elif isinstance(node, ast.Assign):
            targets = [t for t in node.targets if isinstance(t, ast.Name)]
            found += [(t.id, node.value) for t in targets]
            assigned |= {id(t) for t in targets}
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store) and id(node) not in assigned:
            found.append((node.id, None))
        elif isinstance(node, ast.arg):
            found.append((node.arg, None))
    return found


HEADING = re.compile(r"^(#{1,6}) ")


def orphan_headings(cells):
    """Markdown cells that are a heading only, followed by a heading of the same or a higher level."""
    orphans = []
    for i, cell in enumerate(cells):
        lines = [ln for ln in source(cell).splitlines() if ln.strip()]
        if cell["cell_type"] != "markdown" or len(lines) != 1 or not HEADING.match(lines[0]):
            continue
        level = len(HEADING.match(lines[0]).group(1))
        after = next((c for c in cells[i + 1:]), None)
        first = source(after).lstrip().splitlines()[0] if after and source(after).strip() else ""
        match = HEADING.match(first) if after and after["cell_type"] == "markdown" else None
        if after is None or (match and len(match.group(1)) <= level):
            orphans.append(i)
    return orphans


def test_orphan_headings_are_found():
    md = lambda s: {"cell_type": "markdown", "metadata": {}, "source": s}  # noqa: E731
    assert orphan_headings([md("### Worked solution"), md("### Next problem\ntext")]) == [0]
    assert orphan_headings([md("## Part"), md("### Sub\ntext")]) == []
    assert orphan_headings([md("text"), md("## Last")]) == [1]


@pytest.fixture(scope="module")
def student(tmp_path_factory):
    out = tmp_path_factory.mktemp("student")
    written = release.build_release(out)
    assert [p.name for p in written] == [p.name for p in NOTEBOOKS]
    return out


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_release_has_no_solution_left(student, path):
    instructor, nb = load(path), load(student / path.name)
    kept = [c for c in instructor["cells"] if not tagged(c)]
    assert [source(c) for c in nb["cells"]] == [source(c) for c in kept], "every other cell, in order"
    assert len(kept) < len(instructor["cells"]), "the notebook has worked solutions to remove"
    problems = []
    for i, cell in enumerate(nb["cells"]):
        meta = cell["metadata"]
        if "solution" in meta.get("tags", []) or "nbgrader" in meta:
            problems.append(f"cell {i}: solution tag or nbgrader metadata")
        if cell["cell_type"] == "markdown":
            if meta.get("jupyter", {}).get("source_hidden"):
                problems.append(f"cell {i}: hidden text")
            if re.search(r"worked solution \(click|click to show", source(cell), re.I):
                problems.append(f"cell {i}: announces a worked solution")
            continue
        if cell["outputs"] or cell["execution_count"] is not None:
            problems.append(f"cell {i}: outputs or an execution count")
        for name, value in bound_names(source(cell)):
            placeholder = isinstance(value, ast.Constant) and value.value is None
            if name.endswith("_solution") and not placeholder:   # riccati_solution = None is the answer asked for
                problems.append(f"cell {i}: defines {name}")
    if "widgets" in nb["metadata"]:
        problems.append("saved widget state")
    problems += [f"cell {i}: a heading with nothing under it" for i in orphan_headings(nb["cells"])]
    assert not problems, f"{path.name}: " + "; ".join(problems)


def stdout(cell):
    return "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_student_notebook_runs(student, path):
    """Every cell of the student notebook runs (as nbval runs the instructor's), and every
    exercise's check says "not done yet" instead of failing."""
    import nbformat
    from nbconvert.preprocessors import ExecutePreprocessor

    nb = nbformat.read(student / path.name, as_version=4)
    ExecutePreprocessor(timeout=300, kernel_name="python3", store_widget_state=False).preprocess(
        nb, {"metadata": {"path": str(student)}})        # raises CellExecutionError on any error
    checks = [c for c in nb.cells if c.cell_type == "code" and "ctlib.exercises.check_" in c.source]
    assert checks, "no exercise in this notebook?"
    for cell in checks:
        calls = len(re.findall(r"ctlib\.exercises\.check_\w+\(", cell.source))
        lines = stdout(cell).splitlines()
        assert len(lines) >= calls and all("not done yet" in ln for ln in lines), (cell.source, lines)


def test_build_html_writes_pages_and_index(tmp_path, monkeypatch):
    """The command's plumbing, with the execution replaced (the slow test below executes)."""
    nb = {"cells": [{"cell_type": "markdown", "source": "intro\n# 4.6 Optimal <Outer-Loop>\n"}]}
    monkeypatch.setattr(release, "html_page", lambda path: (f"<html>{path.name}</html>", nb))
    lines = []
    written = release.build_html(tmp_path / "html", tmp_path / "student", say=lines.append,
                                 names=["4.6-optimal-outer-loop.ipynb", "4.2-path-generation.ipynb"])
    assert [p.name for p in written] == ["4.2-path-generation.html", "4.6-optimal-outer-loop.html",
                                         "index.html"]
    assert written[1].read_text() == "<html>4.6-optimal-outer-loop.ipynb</html>"
    assert [ln.split(":")[0] for ln in lines] == ["4.2-path-generation", "4.6-optimal-outer-loop"]
    assert all(re.search(r"in \d+\.\d s$", ln) for ln in lines)
    index = (tmp_path / "html" / "index.html").read_text()
    assert index.count('<a href="4.6-optimal-outer-loop.html">4.6 Optimal &lt;Outer-Loop&gt;</a>') == 1
    assert '<a href="4.2-path-generation.html">' in index
    assert len(release.notebooks(tmp_path / "student")) == len(NOTEBOOKS)


@pytest.mark.slow
def test_html_page_shows_the_dashboards(student):
    """The page of 4.6 embeds, as <img> PNGs, the picture each dashboard's output carries."""
    body, nb = release.html_page(student / "4.6-optimal-outer-loop.ipynb")
    dashboards = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
                  if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert len(dashboards) == 2
    images = re.findall(r'<img [^>]*src="data:image/png;base64,([^"]+)"', body)
    for output in dashboards:
        png = output["data"]["image/png"]
        assert base64.b64decode(png)[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.replace("\n", "") in images, "a dashboard's picture is not on the page"
    assert "not done yet" in body and "Worked solution" not in body
