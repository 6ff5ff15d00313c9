"""Template layouts: the definition shared by every face delineated with one template.

A layout is the only place that knows what a point *is*. It gives the point
count, the contours (lines), the pupils, the left/right point pairs (for
mirroring and symmetrising), the regions (for per-region error reports), the
named masks (closed outlines made of points: ``face``, ``ears``, ``neck``...),
the points that are not on the face proper (hair contour, neck: left out of
the face hull that texture processing uses), and, for a subset layout, which
points of its parent layout it keeps.

The shipped layouts live in ``training_templates/`` as readable JSON:
``frl_189`` (the London set's 189 points) and ``frl_179`` (the classic
179-point subset). A lab's own template is a JSON file of the same form
(``--layout my.json``); only ``name``, ``n_points`` and ``lines`` are required.

Every :class:`~facetex.types.face.Face` carries its layout (``face.layout``): the
one given when it was read, else the shipped layout with its point count,
else None. Verbs that need one (mirror, symmetrise, masks, two-point
alignment) say so clearly when it is missing.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from facetex.core.errors import FacetexError
from facetex.types.template import Line, Template

SHIPPED = ("frl_189", "frl_179")


@dataclass(frozen=True)
class Layout:
    """A template definition. Point indices are 0-based.

    Attributes
    ----------
    name : str
    n_points : int
    lines : tuple of Line
    pupils : (int, int) or None
        The image-left and image-right pupil points, if the layout has them.
    mirror_pairs : tuple of (int, int)
        Points that swap in a left-right mirror image; the others map to themselves.
    regions : dict of str -> list of int
        Named point groups for error reports.
    masks : dict of str -> tuple of tuple of int
        Named masks: each a tuple of closed outlines, each outline point
        indices in drawing order.
    not_face : tuple of int
        Points outside the face proper (hair contour, neck), left out of the
        face hull.
    corners : tuple of int
        Points where the masks' outlines turn sharply (the neck's base, where
        an ear meets the face): smoothed outlines keep them as corners.
    parent : (str, tuple of int) or None
        For a subset layout: the parent layout's name and, for each of this
        layout's points, its index in the parent.

    Examples
    --------
    >>> lay = load_layout("frl_189")
    >>> lay.n_points, lay.pupils, sorted(lay.masks)[:3]
    (189, (0, 1), ['brows', 'ears', 'eyes'])
    """

    name: str
    n_points: int
    lines: tuple[Line, ...] = ()
    pupils: tuple[int, int] | None = None
    mirror_pairs: tuple[tuple[int, int], ...] = ()
    regions: dict = field(default_factory=dict)
    masks: dict = field(default_factory=dict)
    not_face: tuple[int, ...] = ()
    corners: tuple[int, ...] = ()
    parent: tuple[str, tuple[int, ...]] | None = None
    description: str = ""

    def __post_init__(self):
        self._check()

    def _check(self) -> None:
        n = self.n_points
        if n <= 0:
            raise ValueError(f"layout {self.name}: n_points must be positive")

        def in_range(idx, what):
            bad = [i for i in idx if not 0 <= int(i) < n]
            if bad:
                raise ValueError(f"layout {self.name}: {what} refers to point {bad[0]}, but there are {n} points")

        for k, line in enumerate(self.lines):
            in_range(line.indices, f"line {k}")
        if self.pupils is not None:
            in_range(self.pupils, "pupils")
            if len(self.pupils) != 2 or self.pupils[0] == self.pupils[1]:
                raise ValueError(f"layout {self.name}: pupils must be two different points")
        seen: set[int] = set()
        for a, b in self.mirror_pairs:
            in_range((a, b), "mirror_pairs")
            if a == b or a in seen or b in seen:
                raise ValueError(f"layout {self.name}: point {a if a in seen or a == b else b} is in more than one "
                                 "mirror pair")
            seen |= {a, b}
        for name, outlines in self.masks.items():
            for outline in outlines:
                in_range(outline, f"mask {name!r}")
                if len(outline) < 3:
                    raise ValueError(f"layout {self.name}: mask {name!r} has an outline of fewer than 3 points")
        in_range(self.not_face, "not_face")
        in_range(self.corners, "corners")
        for name, idx in self.regions.items():
            in_range(idx, f"region {name!r}")
        if self.parent is not None and len(self.parent[1]) != n:
            raise ValueError(f"layout {self.name}: parent_points must list {n} points")

    # ---------------------------------------------------------------- lookups
    def mirror_permutation(self) -> np.ndarray:
        """``perm`` with ``perm[i]`` = the point that ``i`` becomes in a left-right mirror image."""
        perm = np.arange(self.n_points)
        for a, b in self.mirror_pairs:
            perm[a], perm[b] = b, a
        return perm

    def require_pupils(self) -> tuple[int, int]:
        """The pupil points, or :class:`FacetexError` if the layout defines none."""
        if self.pupils is None:
            raise FacetexError(f"layout {self.name} defines no pupils (add \"pupils\": [i, j] to its file)")
        return int(self.pupils[0]), int(self.pupils[1])

    def require_mirror_pairs(self) -> np.ndarray:
        """:meth:`mirror_permutation`, or :class:`FacetexError` if the layout defines no pairs."""
        if not self.mirror_pairs:
            raise FacetexError(f"layout {self.name} defines no left/right mirror pairs "
                               "(add \"mirror_pairs\" to its file)")
        return self.mirror_permutation()

    def mask_outlines(self, names) -> list[tuple[int, ...]]:
        """The closed outlines of the named masks, in order (unknown names: :class:`FacetexError`)."""
        out = []
        for name in names:
            if name not in self.masks:
                known = ", ".join(sorted(self.masks)) or "none"
                raise FacetexError(f"layout {self.name} has no mask {name!r} (it has: {known})")
            out += [tuple(o) for o in self.masks[name]]
        return out

    def face_points(self) -> np.ndarray:
        """Indices of the points on the face proper (all but :attr:`not_face`)."""
        return np.setdiff1d(np.arange(self.n_points), np.asarray(self.not_face, dtype=int))

    def points_from(self, other: "Layout") -> np.ndarray:
        """Indices into ``other``'s points that give this layout's points.

        The identity for the same layout; the parent mapping when ``other`` is
        this layout's parent; :class:`FacetexError` otherwise.
        """
        if other.name == self.name and other.n_points == self.n_points:
            return np.arange(self.n_points)
        if self.parent is not None and self.parent[0] == other.name:
            return np.asarray(self.parent[1], dtype=int)
        raise FacetexError(f"layout {self.name} is not a subset of {other.name} "
                           f"({other.n_points} points)")

    def template(self, points: np.ndarray) -> Template:
        """A :class:`Template` of this layout with the given ``(n, 2)`` points (x, y pixels)."""
        return Template(points, self.lines)

    # ---------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict:
        d = {"name": self.name, "description": self.description, "n_points": self.n_points,
             "pupils": None if self.pupils is None else list(self.pupils),
             "lines": [{"closed": ln.closed, "points": list(ln.indices)} for ln in self.lines],
             "mirror_pairs": [list(p) for p in self.mirror_pairs], "regions": self.regions,
             "masks": {k: [list(o) for o in v] for k, v in self.masks.items()},
             "not_face": list(self.not_face), "corners": list(self.corners)}
        if self.parent is not None:
            d["parent"], d["parent_points"] = self.parent[0], list(self.parent[1])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Layout":
        pupils = d.get("pupils")
        parent = (str(d["parent"]), tuple(int(i) for i in d["parent_points"])) if d.get("parent") else None
        return cls(name=str(d["name"]), n_points=int(d["n_points"]),
                   lines=tuple(Line(tuple(int(i) for i in ln["points"]), bool(ln.get("closed", False)))
                               for ln in d.get("lines", ())),
                   pupils=None if pupils is None else (int(pupils[0]), int(pupils[1])),
                   mirror_pairs=tuple((int(a), int(b)) for a, b in d.get("mirror_pairs", ())),
                   regions={str(k): [int(i) for i in v] for k, v in d.get("regions", {}).items()},
                   masks={str(k): tuple(tuple(int(i) for i in o) for o in v) for k, v in d.get("masks", {}).items()},
                   not_face=tuple(int(i) for i in d.get("not_face", ())),
                   corners=tuple(int(i) for i in d.get("corners", ())),
                   parent=parent, description=str(d.get("description", "")))


@functools.lru_cache(maxsize=None)
def _shipped(name: str) -> Layout:
    import training_templates

    return _read(training_templates.path(f"{name}.json"))


def _read(p: Path) -> Layout:
    try:
        return Layout.from_dict(json.loads(p.read_text(encoding="utf-8-sig")))
    except FileNotFoundError:
        raise FacetexError("no such layout file", p) from None
    except OSError as exc:
        raise FacetexError(f"cannot read layout ({exc.strerror})", p) from None
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        msg = str(exc) if isinstance(exc, ValueError) and not isinstance(exc, json.JSONDecodeError) else \
            f"{type(exc).__name__}: {exc}"
        raise FacetexError(f"malformed layout file ({msg})", p) from None


def load_layout(name_or_path: str | os.PathLike) -> Layout:
    """A shipped layout by name or a layout JSON file.

    Parameters
    ----------
    name_or_path : str, path or Layout
        ``"frl_189"`` (the Face Research Lab's 189 points), ``"frl_179"`` (its classic 179), a layout
        ``.json`` file (the format of ``training_templates/frl_189.json``), or a Layout (returned as is).

    Returns
    -------
    Layout

    Examples
    --------
    >>> load_layout("frl_179").n_points
    179
    """
    if isinstance(name_or_path, Layout):
        return name_or_path
    if str(name_or_path) in SHIPPED:
        return _shipped(str(name_or_path))
    p = Path(name_or_path)
    if not p.suffix:
        raise FacetexError(f"unknown layout {str(name_or_path)!r} (shipped: {', '.join(SHIPPED)}; "
                           "or give a layout .json file)")
    return _read(p)


def face_scale(points: np.ndarray, layout: Layout | None) -> float:
    """A face's length unit, pixels: the inter-pupil distance, or without pupils 0.4 x the points'
    bounding-box diagonal (about the same on a full template)."""
    pts = np.asarray(points, dtype=np.float64)
    if layout is not None and layout.pupils is not None:
        i, j = layout.pupils
        return float(np.hypot(*(pts[j] - pts[i])))
    return 0.4 * float(np.hypot(*np.ptp(pts, axis=0))) if len(pts) > 1 else 0.0


def layout_for(n_points: int) -> Layout | None:
    """The shipped layout with ``n_points`` points, if there is one."""
    for name in SHIPPED:
        lay = _shipped(name)
        if lay.n_points == n_points:
            return lay
    return None
