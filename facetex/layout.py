"""Template layouts: the definition shared by every face delineated with one template.

A layout names the point count, the contours (lines), the pupils, the
left/right point pairs (for mirroring and symmetrising) and the regions (for
per-region error reports). The shipped layouts live in ``training_templates/``
as readable JSON: ``frl_189`` (the London set's 189 points) and ``frl_179``
(the classic 179-point subset, points 0-178).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FacetexError
from .template import Line, Template


@dataclass(frozen=True)
class Layout:
    """A template definition. Point indices are 0-based."""

    name: str
    n_points: int
    lines: tuple[Line, ...]
    pupils: tuple[int, int] = (0, 1)
    mirror_pairs: tuple[tuple[int, int], ...] = ()
    regions: dict | None = None

    def mirror_permutation(self) -> np.ndarray:
        """``perm`` with ``perm[i]`` = the point that ``i`` becomes in a left-right mirror image."""
        perm = np.arange(self.n_points)
        for a, b in self.mirror_pairs:
            perm[a], perm[b] = b, a
        return perm

    def template(self, points: np.ndarray) -> Template:
        """A :class:`Template` of this layout with the given ``(n, 2)`` points (x, y pixels)."""
        return Template(points, self.lines)

    def to_dict(self) -> dict:
        return {"name": self.name, "n_points": self.n_points, "pupils": list(self.pupils),
                "lines": [{"closed": ln.closed, "points": list(ln.indices)} for ln in self.lines],
                "mirror_pairs": [list(p) for p in self.mirror_pairs], "regions": self.regions or {}}

    @classmethod
    def from_dict(cls, d: dict) -> "Layout":
        return cls(name=d["name"], n_points=int(d["n_points"]),
                   lines=tuple(Line(tuple(ln["points"]), bool(ln["closed"])) for ln in d["lines"]),
                   pupils=tuple(d.get("pupils", (0, 1))),
                   mirror_pairs=tuple(tuple(p) for p in d.get("mirror_pairs", ())),
                   regions={k: list(v) for k, v in d.get("regions", {}).items()})


def load_layout(name_or_path: str | os.PathLike) -> Layout:
    """A shipped layout by name (``"frl_189"``, ``"frl_179"``) or a layout JSON file."""
    import training_templates

    p = Path(name_or_path)
    if not p.suffix:
        p = training_templates.path(f"{name_or_path}.json")
    try:
        return Layout.from_dict(json.loads(p.read_text()))
    except FileNotFoundError:
        raise FacetexError("no such layout", p) from None
    except (ValueError, KeyError) as exc:
        raise FacetexError(f"malformed layout file ({exc})", p) from None


def layout_for(n_points: int) -> Layout | None:
    """The shipped layout with ``n_points`` points, if there is one."""
    for name in ("frl_189", "frl_179"):
        lay = load_layout(name)
        if lay.n_points == n_points:
            return lay
    return None
