"""The usage examples in the plant docstrings run and give what they show."""
import doctest
import importlib

import pytest

MODULES = ["plant", "plant.description", "plant.lagrange", "plant.profiles", "plant.multibody",
           "plant.metrics", "plant.identify", "plant.linearize", "plant.envelope", "plant.spatial", "plant.track", "plant.measure",
           "plant.batch"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
    assert result.attempted > 0
