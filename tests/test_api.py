import inspect

import facetex
import facetex.synthesis.prototype  # noqa: F401  (imports the submodules named like functions)
import facetex.synthesis.transform  # noqa: F401


def test_public_names_are_the_documented_functions_and_types():
    # facetex.warp and facetex.transform are also submodule names: the package
    # must expose the functions, whatever was imported first.
    assert inspect.isfunction(facetex.warp) and inspect.isfunction(facetex.transform)
    assert inspect.isfunction(facetex.average) and inspect.isclass(facetex.Template)
    for name in facetex.__all__:
        obj = getattr(facetex, name)
        assert obj.__doc__, f"{name} has no docstring"
