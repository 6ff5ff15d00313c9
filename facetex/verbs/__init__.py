"""Verbs: one declaration per verb, below the command line, the Python API and job files (layer 7).

:func:`verbs` gives every declared :class:`~facetex.verbs.registry.Verb` by
name (its declaring modules are imported on first use); :func:`verb` one of
them by its name, a job file's name (``model-build``) or an alias
(``symmetrize``).
"""

from __future__ import annotations

import importlib

#: The modules that declare the verbs, in the order the command line lists them.
MODULES = ("facetex.verbs.prototypes", "facetex.verbs.delineation", "facetex.verbs.stimuli", "facetex.verbs.models")


def verbs() -> dict:
    """Every verb, by name (``"average"``, ``"model build"``...), in the order of :data:`MODULES` and of
    their declarations there, whichever module was imported first."""
    from facetex.verbs.registry import REGISTRY

    for m in MODULES:
        importlib.import_module(m)
    order = {m: k for k, m in enumerate(MODULES)}
    return dict(sorted(REGISTRY.items(), key=lambda item: order.get(item[1].run.__module__, len(order))))


def verb(name: str):
    """The verb called ``name`` (its command name, its job name or an alias), or :class:`FacetexError`."""
    from facetex.core.errors import FacetexError

    for v in verbs().values():
        if name in (v.name, v.job_name) or name in v.aliases:
            return v
    known = ", ".join(sorted(v.job_name for v in verbs().values()))
    raise FacetexError(f"unknown verb {name!r} (use {known})")
