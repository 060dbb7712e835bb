"""The examples in ctlib's docstrings run and print what they say."""
import doctest
import importlib
import pkgutil

import pytest

import ctlib

MODULES = sorted(m.name for m in pkgutil.walk_packages(ctlib.__path__, "ctlib."))


class _Checker(doctest.OutputChecker):
    """Output as the docstring shows it, less ctlib's one-line notes that it is compiling.

    Those lines appear only when the cache is cold (the first run on a machine, or this
    test before the others), and an example should not depend on it.
    """

    def check_output(self, want, got, optionflags):
        got = "".join(line for line in got.splitlines(keepends=True) if not line.startswith("ctlib: compiling"))
        return super().check_output(want, got, optionflags)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    runner = doctest.DocTestRunner(checker=_Checker(), optionflags=flags, verbose=False)
    for test in doctest.DocTestFinder().find(module, module.__name__):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"


def test_the_examples_are_found():
    finder = doctest.DocTestFinder()
    found = {name: sum(len(t.examples) for t in finder.find(importlib.import_module(name)))
             for name in ("ctlib.arms", "ctlib.controllers", "ctlib.cartesian")}
    assert all(k > 0 for k in found.values()), found
