"""The examples in the public docstrings run and print what they say."""

import doctest
import importlib

import pytest

# By name: the package re-exports functions that shadow some module names (ii_manip.simulate).
MODULES = ["ii_manip.controllers", "ii_manip.params", "ii_manip.pointwise", "ii_manip.simulate"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{module.__name__} has no examples"
    assert result.failed == 0
