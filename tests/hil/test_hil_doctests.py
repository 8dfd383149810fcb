"""The docstring examples of hil's modules run and give what they say."""
import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["hil.cm3_cycles", "hil.scenarios", "hil.design", "hil.metrics",
                                  "hil.profiles", "hil.closed_loop", "hil.plots", "hil.campaign"])
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
