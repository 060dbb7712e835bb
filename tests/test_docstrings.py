"""The examples in ctlib's docstrings run and print what they say."""
import doctest
import importlib
import pkgutil

import pytest

import ctlib

MODULES = sorted(m.name for m in pkgutil.walk_packages(ctlib.__path__, "ctlib."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"


def test_the_examples_are_found():
    finder = doctest.DocTestFinder()
    found = {name: sum(len(t.examples) for t in finder.find(importlib.import_module(name)))
             for name in ("ctlib.arms", "ctlib.controllers", "ctlib.cartesian")}
    assert all(k > 0 for k in found.values()), found
