"""The docstring examples of the design library's modules run and give what they say.

(host.image's need a firmware ELF: tests/host/test_design_and_flash_elf.py builds one and
exercises the same calls.)
"""
import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["host.design", "host.flash", "host.family", "host.programmer", "host.dashboard.model",
                                  "host.dashboard.session", "host.dashboard.cli"])
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0
