"""The docstring examples of the shapers package run and give what they show."""
import doctest
import importlib

import pytest

MODULES = ["shapers", "shapers.core", "shapers.closed", "shapers.multimode", "shapers.quantize",
           "shapers.sensitivity", "shapers.si", "shapers.schedule"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0
