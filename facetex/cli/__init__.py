"""The ``facetex`` command (a front end, layer 9)."""

from facetex.cli.main import main

__all__ = ["main"]
