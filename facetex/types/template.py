"""Templates: the delineated points of one face, their contours and the text they came from.

A template is a fixed list of ``n`` points, each ``(x, y)`` in pixels with the origin at the
top-left corner of the image, x to the right and y down (as in ``.tem`` files), plus the
template's *lines*: ordered point-index lists that trace the contours (eyes, brows, mouth...),
each open or closed. Reading and writing ``.tem`` files is :mod:`facetex.io.tem`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Line:
    """One contour of a template: point indices in drawing order.

    Attributes
    ----------
    indices : tuple of int
        0-based point indices, in drawing order.
    closed : bool
        Whether the contour returns to its first point.

    Examples
    --------
    >>> Line((3, 4, 5), closed=True).indices
    (3, 4, 5)
    """

    indices: tuple[int, ...]
    closed: bool = False


@dataclass(frozen=True, eq=False)
class TemSource:
    """The text a template was read from, kept so that writing it back changes only what moved.

    ``rows`` are the file's rows with their line ends; ``point_rows`` the
    index of each point's row; ``tail_start`` the first row after the
    points; ``points`` and ``lines`` what those rows parsed to.
    """

    rows: tuple[str, ...]
    point_rows: tuple[int, ...]
    tail_start: int
    points: np.ndarray
    lines: tuple


@dataclass(frozen=True, eq=False)
class Template:
    """The delineation of one face.

    Attributes
    ----------
    points : ndarray, shape (n, 2), float64
        ``(x, y)`` pixel coordinates, origin top-left, y down.
    lines : tuple of Line
        The template's contours (may be empty).
    names : tuple of str, optional
        A name per point, when known.
    source : TemSource, optional
        The ``.tem`` text it was read from (see :func:`format_tem`).

    Examples
    --------
    >>> import numpy as np
    >>> tem = Template(np.array([[10.0, 20.0], [30.0, 20.0], [20.0, 35.0]]), (Line((0, 1, 2), closed=True),))
    >>> tem.n_points, tem.with_points(tem.points + 1).points.tolist()[0]
    (3, [11.0, 21.0])
    """

    points: np.ndarray
    lines: tuple[Line, ...] = ()
    names: tuple[str, ...] | None = None
    source: TemSource | None = None

    def __post_init__(self):
        pts = np.array(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (n, 2), got {pts.shape}")
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "lines", tuple(self.lines))

    @property
    def n_points(self) -> int:
        return len(self.points)

    def with_points(self, points: np.ndarray) -> "Template":
        """The same template (lines, names) with new ``(n, 2)`` points (x, y pixels)."""
        points = np.asarray(points, dtype=np.float64)
        if points.shape != self.points.shape:
            raise ValueError(f"expected points of shape {self.points.shape}, got {points.shape}")
        return Template(points, self.lines, self.names, self.source)

    def subset(self, keep: np.ndarray | list[int]) -> "Template":
        """The template restricted to the points ``keep`` (in that order).

        Lines keep the points that survive, renumbered; a line left with fewer
        than one point is dropped.
        """
        keep = [int(k) for k in keep]
        new_index = {old: new for new, old in enumerate(keep)}
        lines = []
        for line in self.lines:
            idx = tuple(new_index[i] for i in line.indices if i in new_index)
            if idx:
                lines.append(Line(idx, line.closed))
        names = None if self.names is None else tuple(self.names[k] for k in keep)
        return Template(self.points[keep], tuple(lines), names)


def interocular_distance(points: np.ndarray, pupils: tuple[int, int]) -> float:
    """Distance between the two ``pupils`` points (a layout's :attr:`~facetex.types.layout.Layout.pupils`), pixels."""
    p = np.asarray(points)
    i, j = pupils
    return float(math.hypot(*(p[j] - p[i])))
