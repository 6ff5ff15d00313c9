"""The examples in the docstrings run and give what they say."""

import doctest
import importlib

import pytest

MODULES = ["facetex.types.options", "facetex.geometry.fill", "facetex.geometry.masks", "facetex.io.images",
           "facetex.stats.pca"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0
