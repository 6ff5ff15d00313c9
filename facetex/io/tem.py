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

Readers tolerate a UTF-8 byte-order mark, CRLF or bare-CR line ends, tabs or
spaces, and anything after the line definitions. A template read from a file
remembers that file's text (:class:`TemSource`), so writing it back
reproduces the file byte for byte when nothing changed, and otherwise keeps
every unmoved point's original number text, the separators, the line ends
and any trailing content; new templates are written in the layout above.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from facetex.core.errors import FacetexError
from facetex.types.template import Line, Template, TemSource


def parse_tem(text: str, path: str | os.PathLike = "<tem>") -> Template:
    """Parse the text of a ``.tem`` file into a :class:`Template`.

    Raises :class:`FacetexError` naming ``path`` and the line at fault when the
    text is malformed, truncated, has non-finite coordinates or line indices out
    of range.
    """
    raw = text.splitlines(keepends=True)
    rows = [r.lstrip("\ufeff") if k == 0 else r for k, r in enumerate(raw)]
    rows = [r.rstrip("\r\n") for r in rows]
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
    if n > len(rows) - pos:  # checked before allocating: an absurd header costs nothing
        raise fail(f"file ends too early: the header says {n} points but only {len(rows) - pos} lines follow")
    pts = _point_block(rows[pos:pos + n], n)
    if pts is not None:  # the usual file: n rows of "x y", parsed at once
        point_rows = list(range(pos, pos + n))
        pos += n
    else:
        pts = np.empty((n, 2), dtype=np.float64)
        point_rows = []
    for i in range(n if not point_rows else 0):
        lineno, row = next_row()
        point_rows.append(lineno - 1)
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
    tail_start = pos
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
    lines_t = tuple(lines)
    source = TemSource(tuple(raw), tuple(point_rows), tail_start, pts.copy(), lines_t)
    return Template(pts, lines_t, source=source)


def _point_block(block: list[str], n: int) -> np.ndarray | None:
    """The ``(n, 2)`` points of ``n`` rows of exactly ``x y``, or None (blank rows, extra fields, bad numbers:
    the row-by-row parse then says which line is at fault)."""
    if len(block) < n:
        return None
    values = " ".join(block).split()
    if len(values) != 2 * n or any(len(r.split()) != 2 for r in block):
        return None
    try:
        return np.array(values, dtype=np.float64).reshape(n, 2)
    except ValueError:
        return None


def read_tem(path: str | os.PathLike) -> Template:
    """Read a Psychomorph/WebMorph ``.tem`` file.

    Raises :class:`FacetexError` naming the file if it is missing,
    unreadable or malformed.

    Parameters
    ----------
    path : str or path

    Returns
    -------
    Template
        Points ``(x, y)`` pixels, origin top-left, and the file's lines.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> tem = ft.read_tem(training_templates.path("demo/young.tem"))
    >>> tem.n_points, tem.points.shape
    (189, (189, 2))
    """
    from facetex.core.files import read_bytes

    path = Path(path)
    if path.is_file() and path.stat().st_size > MAX_TEM_BYTES:
        raise FacetexError(f"template file is {path.stat().st_size / 1e6:.0f} MB; a .tem is a few kB "
                           "(not a template?)", path)
    # Decoded from bytes: \r\n and bare \r stay as they are, so writing back reproduces them.
    return parse_tem(read_bytes(path, "template").decode("utf-8", errors="replace"), path)


def _format_number(v: float) -> str:
    # Shortest text that round-trips, never scientific: 565.0 -> "565.0",
    # 565.25 -> "565.25", as Psychomorph writes them.
    return np.format_float_positional(float(v), trim="0")


_POINT_ROW = re.compile(r"(\ufeff?\s*)(\S+)(\s+)(\S+)(.*)$", re.S)


def _line_section(lines, nl: str) -> list[str]:
    out = [str(len(lines))]
    for line in lines:
        out += [str(int(line.closed)), str(len(line.indices)), " ".join(map(str, line.indices))]
    return [r + nl for r in out]


def format_tem(template: Template) -> str:
    """The ``.tem`` text of ``template``.

    A template read from a file (``template.source``) keeps that file's text
    wherever it still holds: every point that did not move keeps its row
    exactly (number text, separators, line end), and the line section and
    anything after it are kept while the lines are unchanged. Otherwise the
    layout :func:`parse_tem` reads is written, with tab-separated shortest
    round-trip numbers.
    """
    src = template.source
    if src is None or len(src.point_rows) != template.n_points:
        out = [str(template.n_points) + "\n"]
        out += [f"{_format_number(x)}\t{_format_number(y)}\n" for x, y in template.points]
        return "".join(out + _line_section(template.lines, "\n"))
    rows = list(src.rows)
    nl = next((r[len(r.rstrip("\r\n")):] for r in rows if r.endswith(("\n", "\r"))), "\n")
    moved = np.flatnonzero((template.points != src.points).any(axis=1))
    for i in moved:
        k = src.point_rows[i]
        body = rows[k].rstrip("\r\n")
        ending = rows[k][len(body):]
        lead, _, sep, _, rest = _POINT_ROW.match(body).groups()
        x, y = template.points[i]
        rows[k] = f"{lead}{_format_number(x)}{sep}{_format_number(y)}{rest}{ending}"
    if template.lines != src.lines:
        head = rows[:src.tail_start]
        if head and not head[-1].endswith(("\n", "\r")):
            head[-1] += nl
        rows = head + _line_section(template.lines, nl)
    return "".join(rows)


#: A ``.tem`` is a few kilobytes; a file far larger than this is not one.
MAX_TEM_BYTES = 50_000_000


def write_tem(path: str | os.PathLike, template: Template) -> None:
    """Write ``template`` to ``path`` as a ``.tem`` file, atomically.

    Parameters
    ----------
    path : str or path
    template : Template
        Points ``(x, y)`` pixels (finite), origin top-left.

    Returns
    -------
    None

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import facetex as ft
    >>> out = Path(tempfile.mkdtemp()) / "two.tem"
    >>> ft.write_tem(out, ft.Template(np.array([[1.5, 2.0], [3.0, 4.25]])))
    >>> ft.read_tem(out).points.tolist()
    [[1.5, 2.0], [3.0, 4.25]]
    """
    if not np.isfinite(template.points).all():
        raise FacetexError("refusing to write non-finite point coordinates", path)
    from facetex.core.files import atomic_write_bytes

    atomic_write_bytes(path, format_tem(template).encode("utf-8"))
