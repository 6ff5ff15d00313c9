"""Fill colours for masks and for the pixels that geometric verbs bring into view.

A fill is written as a colour name (``white``, ``black``, ``grey``), ``#rrggbb``
or ``#rgb``, ``rgb(r, g, b)`` with 0-255 values, ``transparent`` (the output
gets an alpha channel: PNG or TIFF), or ``patch``: the median colour of the
image's top-left 10 x 10 corner (usually the backdrop).

    >>> parse_fill("#ff8000")
    (1.0, 0.5019607843137255, 0.0)
    >>> parse_fill("transparent")
    'transparent'
"""

from __future__ import annotations

import re

import numpy as np

from facetex.core.errors import FacetexError

NAMES = {"white": (255, 255, 255), "black": (0, 0, 0), "grey": (128, 128, 128), "gray": (128, 128, 128)}
PATCH = 10

Fill = "tuple[float, float, float] | str"


def parse_fill(text) -> tuple[float, float, float] | str:
    """An RGB triple in [0, 1], ``"transparent"`` or ``"patch"`` from a fill's text (or a triple)."""
    if isinstance(text, (tuple, list, np.ndarray)):
        rgb = tuple(float(v) for v in text)
        if len(rgb) != 3 or not all(0 <= v <= 1 for v in rgb):
            raise FacetexError(f"a fill colour needs three values in [0, 1], got {text!r}")
        return rgb
    t = str(text).strip().lower()
    if t in ("transparent", "patch"):
        return t
    if t in NAMES:
        return tuple(v / 255 for v in NAMES[t])
    m = re.fullmatch(r"#([0-9a-f]{6}|[0-9a-f]{3})", t)
    if m:
        h = m.group(1)
        if len(h) == 3:
            h = "".join(c * 2 for c in h)
        return tuple(int(h[i:i + 2], 16) / 255 for i in (0, 2, 4))
    m = re.fullmatch(r"rgb\(\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*\)", t)
    if m and all(int(v) <= 255 for v in m.groups()):
        return tuple(int(v) / 255 for v in m.groups())
    raise FacetexError(f"unknown fill {text!r} (use white, black, grey, #rrggbb, rgb(r,g,b), transparent "
                       "or patch)")


def fill_colour(fill, image: np.ndarray) -> tuple[float, float, float] | None:
    """The RGB triple a fill stands for on ``image`` (None for transparent)."""
    fill = parse_fill(fill)
    if fill == "transparent":
        return None
    if fill == "patch":
        corner = np.asarray(image[:PATCH, :PATCH, :3], dtype=np.float32).reshape(-1, 3)
        return tuple(float(v) for v in np.median(corner, axis=0))
    return fill
