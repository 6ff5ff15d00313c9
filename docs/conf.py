"""Sphinx configuration of the facetex docs: `python -m sphinx -W -b html docs docs/_build` (CI builds it so)."""

import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE / "_ext"))

import facetex  # noqa: E402

project = "facetex"
author = "the facetex developers"
release = version = facetex.__version__
copyright = "2026, the facetex developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "facetex_docs",  # option tables from the verb registry, the API reference from facetex.__all__
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

numpydoc_show_class_members = False
numpydoc_validation_checks = set()
autodoc_typehints = "none"
autodoc_member_order = "bysource"

html_theme = "alabaster"
html_theme_options = {"description": "facial prototypes and transforms with wavelet texture",
                      "fixed_sidebar": True}
html_static_path = []
