"""Templates: the delineated points of one face, and the Psychomorph ``.tem`` format.

A template is a fixed list of ``n`` points, each ``(x, y)`` in pixels with the
origin at the top-left corner of the image, x to the right and y down (as in
``.tem`` files), plus the template's *lines*: ordered point-index lists that
trace the contours (eyes, brows, mouth...), each open or closed.

The ``.tem`` layout (Psychomorph / WebMorph)::

    189                 number of points N
    565.0<TAB>632.0     N lines "x y"
    ...
    44                  number of lines L
    0                   per line: 0 = open, 1 = closed
    2                   ...       number of points on the line
    0 0                 ...       the point indices
    ...

Readers tolerate trailing extra lines; :func:`write_tem` writes exactly the
layout above, so reading then writing an unmodified file reproduces it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FacetexError


@dataclass(frozen=True)
class Line:
    """One contour of a template: point indices in drawing order."""

    indices: tuple[int, ...]
    closed: bool = False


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
    """

    points: np.ndarray
    lines: tuple[Line, ...] = ()
    names: tuple[str, ...] | None = None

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
        return Template(points, self.lines, self.names)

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


# --------------------------------------------------------------------------- reading

def parse_tem(text: str, path: str | os.PathLike = "<tem>") -> Template:
    """Parse the text of a ``.tem`` file into a :class:`Template`.

    Raises :class:`FacetexError` naming ``path`` and the line at fault when the
    text is malformed, truncated, has non-finite coordinates or line indices out
    of range.
    """
    rows = text.splitlines()
    pos = 0

    def fail(msg: str) -> FacetexError:
        return FacetexError(f"malformed .tem ({msg})", path)

    def next_row() -> tuple[int, str]:
        nonlocal pos
        while pos < len(rows) and not rows[pos].strip():
            pos += 1
        if pos >= len(rows):
            raise fail("file ends too early")
        pos += 1
        return pos, rows[pos - 1].strip()

    def read_int(what: str) -> int:
        lineno, row = next_row()
        try:
            return int(row.split()[0])
        except ValueError:
            raise fail(f"line {lineno}: expected {what}, found {row[:40]!r}") from None

    n = read_int("the number of points")
    if n <= 0:
        raise fail(f"line 1: the number of points must be positive, found {n}")
    pts = np.empty((n, 2), dtype=np.float64)
    for i in range(n):
        lineno, row = next_row()
        parts = row.split()
        if len(parts) < 2:
            raise fail(f"line {lineno}: expected 'x y' for point {i}, found {row[:40]!r}")
        try:
            pts[i] = float(parts[0]), float(parts[1])
        except ValueError:
            raise fail(f"line {lineno}: point {i} is not numeric: {row[:40]!r}") from None
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        raise FacetexError(f"point {int(np.argmax(bad))} has a NaN or infinite coordinate", path)

    lines: list[Line] = []
    # The line section is optional (a bare point list is a valid template).
    while pos < len(rows) and not rows[pos].strip():
        pos += 1
    if pos < len(rows):
        n_lines = read_int("the number of lines")
        if n_lines < 0:
            raise fail(f"line {pos}: negative number of lines")
        for k in range(n_lines):
            closed = read_int(f"the open/closed flag of line {k}")
            count = read_int(f"the point count of line {k}")
            indices: list[int] = []
            while len(indices) < count:
                lineno, row = next_row()
                try:
                    indices.extend(int(v) for v in row.split())
                except ValueError:
                    raise fail(f"line {lineno}: point indices of line {k} are not integers") from None
            if len(indices) != count:
                raise fail(f"line {lineno}: line {k} should list {count} indices, found {len(indices)}")
            out = [i for i in indices if not 0 <= i < n]
            if out:
                raise FacetexError(
                    f"line {k} refers to point {out[0]}, but the template has {n} points (0-{n - 1})", path)
            lines.append(Line(tuple(indices), bool(closed)))
    # Anything after the lines (point counts, names, comments) is tolerated.
    return Template(pts, tuple(lines))


def read_tem(path: str | os.PathLike) -> Template:
    """Read a Psychomorph/WebMorph ``.tem`` file.

    Returns a :class:`Template` with points as ``(x, y)`` pixels, origin
    top-left. Raises :class:`FacetexError` naming the file if it is missing,
    unreadable or malformed.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise FacetexError("template not found", path) from None
    except OSError as exc:
        raise FacetexError(f"cannot read template ({exc.strerror})", path) from None
    return parse_tem(text, path)


# --------------------------------------------------------------------------- writing

def _format_number(v: float) -> str:
    # Shortest text that round-trips, never scientific: 565.0 -> "565.0",
    # 565.25 -> "565.25", as Psychomorph writes them.
    return np.format_float_positional(float(v), trim="0")


def format_tem(template: Template) -> str:
    """The ``.tem`` text of ``template`` (the exact layout :func:`parse_tem` reads)."""
    out = [str(template.n_points)]
    out += [f"{_format_number(x)}\t{_format_number(y)}" for x, y in template.points]
    out.append(str(len(template.lines)))
    for line in template.lines:
        out += [str(int(line.closed)), str(len(line.indices)), " ".join(map(str, line.indices))]
    return "\n".join(out) + "\n"


def write_tem(path: str | os.PathLike, template: Template) -> None:
    """Write ``template`` to ``path`` as a ``.tem`` file, atomically."""
    if not np.isfinite(template.points).all():
        raise FacetexError("refusing to write non-finite point coordinates", path)
    from .imageio import atomic_write_bytes

    atomic_write_bytes(path, format_tem(template).encode("utf-8"))


def tem_path_for(image_path: str | os.PathLike) -> Path:
    """Where the template of an image lives by default: same folder and stem, ``.tem``."""
    return Path(image_path).with_suffix(".tem")


def interocular_distance(points: np.ndarray, pupils: tuple[int, int]) -> float:
    """Distance between the two ``pupils`` points (a layout's :attr:`~facetex.layout.Layout.pupils`), pixels."""
    p = np.asarray(points)
    i, j = pupils
    return float(math.hypot(*(p[j] - p[i])))
