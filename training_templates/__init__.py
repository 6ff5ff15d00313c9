"""Template definitions and the models and prototypes that ship with facetex.

- ``frl_189.json`` / ``frl_179.json``: the 189-point Face Research Lab layout
  and its classic 179-point subset (points 0-178): lines, left/right pairs
  for mirroring, regions.
- ``demo/``: prototypes built by facetex from the London set (see NOTICE).
- ``asm_default.npz``: the default Active Shape Model (see NOTICE).
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent


def path(name: str) -> Path:
    """The path of a shipped file, e.g. ``path("demo/young.png")``."""
    return HERE / name
