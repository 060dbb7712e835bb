"""The student release and the static copy for reading (``python3 dev.py release`` / ``html``).

A worked solution is a notebook cell tagged ``solution`` that also carries nbgrader's cell
metadata (schema version 3) with ``"solution": true``, so that an instructor can run nbgrader on
the course as well. :func:`student_notebook` removes those cells and everything else that would
give an answer away: outputs, execution counts, the nbgrader metadata and saved widget state.

``python -m tools.release student`` writes ``release/student/``; ``python -m tools.release html``
writes it, executes each student notebook and converts it to ``release/html/`` (one page per
notebook, its figures embedded, and ``index.html``). The release needs the standard library
only; the HTML needs nbconvert and a Python kernel with ctlib (the test extra).
"""
from __future__ import annotations

import copy
import html
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
STUDENT = ROOT / "release" / "student"
HTML = ROOT / "release" / "html"

#: The tag of a worked-solution cell.
SOLUTION_TAG = "solution"


def notebooks(folder=NOTEBOOKS):
    """The course notebooks in `folder`, sorted by name (checkpoints left out)."""
    return sorted(p for p in Path(folder).glob("*.ipynb"))


def is_solution(cell):
    """True for a worked-solution cell: tagged ``solution`` or marked so in nbgrader's metadata.

    >>> is_solution({"metadata": {"tags": ["solution"]}})
    True
    >>> is_solution({"metadata": {"nbgrader": {"solution": True}}})
    True
    >>> is_solution({"metadata": {}})
    False
    """
    metadata = cell.get("metadata", {})
    return (SOLUTION_TAG in metadata.get("tags", [])
            or bool(metadata.get("nbgrader", {}).get("solution", False)))


def student_notebook(nb):
    """A copy of the notebook `nb` (a dict, as read by ``json``) for students.

    Parameters
    ----------
    nb : dict
        An instructor's notebook (nbformat 4).

    Returns
    -------
    dict
        The notebook without its worked-solution cells, and without outputs, execution
        counts, nbgrader metadata or saved widget state in the cells that are left.
    """
    if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
        raise TypeError(f"nb must be a notebook as a dict with a list of 'cells', got {type(nb).__name__}")
    out = copy.deepcopy(nb)
    out["cells"] = [cell for cell in out["cells"] if not is_solution(cell)]
    for cell in out["cells"]:
        metadata = cell.setdefault("metadata", {})
        metadata.pop("nbgrader", None)
        if "tags" in metadata:
            metadata["tags"] = [t for t in metadata["tags"] if t != SOLUTION_TAG]
            if not metadata["tags"]:
                del metadata["tags"]
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
    out.get("metadata", {}).pop("widgets", None)
    return out


def write_notebook(nb, path):
    """Write `nb` as nbformat does (sorted keys, one-space indent, a final newline)."""
    Path(path).write_text(json.dumps(nb, indent=1, ensure_ascii=False, sort_keys=True) + "\n",
                          encoding="utf-8")


def build_release(out=STUDENT, source=NOTEBOOKS):
    """Write the student version of every notebook of `source` into `out`.

    Parameters
    ----------
    out : path-like
        The folder to write (created; notebooks already in it are replaced).
    source : path-like
        The folder of the instructor's notebooks.

    Returns
    -------
    list of pathlib.Path
        The student notebooks written, sorted by name.
    """
    out, source = Path(out), Path(source)
    paths = notebooks(source)
    if not paths:
        raise FileNotFoundError(f"source must be a folder of notebooks; no *.ipynb in {source}")
    out.mkdir(parents=True, exist_ok=True)
    for old in notebooks(out):
        old.unlink()
    written = []
    for path in paths:
        nb = json.loads(path.read_text(encoding="utf-8"))
        write_notebook(student_notebook(nb), out / path.name)
        written.append(out / path.name)
    return written


def title(nb):
    """The text of the notebook's first ``#`` heading (or an empty string)."""
    for cell in nb["cells"]:
        if cell["cell_type"] == "markdown":
            for line in "".join(cell["source"]).splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    return ""


def html_page(path, timeout=600):
    """Execute the notebook at `path` (in its folder) and convert it to one HTML page.

    Parameters
    ----------
    path : path-like
        A notebook.
    timeout : float
        Seconds one cell may take.

    Returns
    -------
    body : str
        The page, its figures embedded as PNG images. A dashboard's output carries a PNG of its
        figure beside the live canvas (``Dashboard._repr_mimebundle_``); no widget state is
        saved, so the page shows that picture.
    nb : nbformat.NotebookNode
        The executed notebook.
    """
    import nbformat
    from nbconvert import HTMLExporter
    from nbconvert.preprocessors import ExecutePreprocessor

    nb = nbformat.read(path, as_version=4)
    ExecutePreprocessor(timeout=timeout, kernel_name="python3", store_widget_state=False).preprocess(
        nb, {"metadata": {"path": str(Path(path).parent)}})
    body, _ = HTMLExporter(template_name="lab").from_notebook_node(nb)
    return body, nb


def index_page(pages):
    """The HTML of an index linking `pages`, a list of ``(file name, title)``."""
    items = "\n".join(f'  <li><a href="{html.escape(name)}">{html.escape(text or name)}</a></li>'
                      for name, text in pages)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\">"
            "<title>Computed-torque control: the notebooks</title></head>\n<body>\n"
            "<h1>Computed-torque control (Lewis, Dawson &amp; Abdallah, Chapter 4)</h1>\n"
            "<p>The course notebooks, executed (the student release: no worked solutions).</p>\n"
            f"<ul>\n{items}\n</ul>\n</body>\n</html>\n")


def build_html(out=HTML, student=STUDENT, source=NOTEBOOKS, names=None, say=print):
    """Build the student release and write each notebook, executed, as an HTML page in `out`.

    Parameters
    ----------
    out : path-like
        The folder of the pages (created); ``index.html`` links them.
    student, source : path-like
        Where the student release is written, and the instructor's notebooks it comes from.
    names : list of str, optional
        Only these notebooks (file names, e.g. ``["4.6-optimal-outer-loop.ipynb"]``).
    say : callable
        Called with one line per notebook (its name and how long it took).

    Returns
    -------
    list of pathlib.Path
        The pages written, then the index.
    """
    out = Path(out)
    paths = build_release(student, source)
    if names is not None:
        unknown = sorted(set(names) - {p.name for p in paths})
        if unknown:
            raise ValueError(f"names must be notebooks of {source}; not found: {unknown}")
        paths = [p for p in paths if p.name in names]
    out.mkdir(parents=True, exist_ok=True)
    pages, written = [], []
    for path in paths:
        start = time.perf_counter()
        body, nb = html_page(path)
        page = out / (path.stem + ".html")
        page.write_text(body, encoding="utf-8")
        pages.append((page.name, title(nb)))
        written.append(page)
        say(f"{path.stem}: executed and converted in {time.perf_counter() - start:.1f} s")
    index = out / "index.html"
    index.write_text(index_page(pages), encoding="utf-8")
    return written + [index]


def main(argv):
    """``python -m tools.release student|html``: build the release or the HTML pages."""
    if argv not in (["student"], ["html"]):
        print("usage: python -m tools.release student|html", file=sys.stderr)
        return 2
    if argv == ["student"]:
        written = build_release()
        print(f"wrote {len(written)} student notebooks to {STUDENT.relative_to(ROOT)}/")
    else:
        start = time.perf_counter()
        written = build_html(say=lambda line: print(line, flush=True))
        print(f"wrote {len(written) - 1} pages and index.html to {HTML.relative_to(ROOT)}/ "
              f"in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
