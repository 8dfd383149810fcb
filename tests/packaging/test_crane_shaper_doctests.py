"""The docstring examples of crane_shaper's modules run and give what they say."""
import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["crane_shaper", "crane_shaper.paths", "crane_shaper.build"])
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
