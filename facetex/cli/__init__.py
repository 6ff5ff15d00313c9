"""The ``facetex`` command (a front end): :func:`main` runs it; :mod:`facetex.cli.commands` builds it."""

from facetex.cli.commands import main

__all__ = ["main"]
