"""The examples in the docstrings run and give what they say: every module of the package, collected.

The public names' examples are required (tests/test_api.py); any other docstring's are run too.
"""

import doctest
import importlib
import pkgutil

import pytest

import asm
import facetex


def _modules():
    found = [m.name for pkg, prefix in ((facetex, "facetex."), (asm, "asm."))
             for m in pkgutil.walk_packages(pkg.__path__, prefix)]
    return sorted(n for n in found + ["facetex", "asm"] if not n.endswith("__main__"))


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False,
                             report=True)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed (see above)"


def test_the_examples_are_collected_not_listed():
    assert len(_modules()) > 40 and "facetex.synthesis.transform" in _modules()
