"""Masks from templates: named regions of the layout, or any outlines through points.

A mask is an *alpha* map, float32 ``(h, w)`` in [0, 1]: 1 inside the
region, 0 outside. Outlines are closed curves through template points
(``(x, y)`` pixels), smoothed by a centripetal Catmull-Rom spline (no
overshoot or self-loops between close points) unless ``smooth=False``.
``expand`` grows (negative: shrinks) the region by that many pixels and
``feather`` turns its edge into a linear ramp that many pixels wide, both
from the exact Euclidean distance to the outline; with neither, the mask is
binary, so outside it a masked image equals the fill exactly and inside it
equals the input.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from facetex.core.errors import FacetexError
from facetex.types.face import Face
from facetex.geometry.fill import fill_colour

SAMPLES_PER_SEGMENT = 8


def smooth_outline(points: np.ndarray, samples: int = SAMPLES_PER_SEGMENT) -> np.ndarray:
    """A closed centripetal Catmull-Rom curve through ``(k, 2)`` points, ``(k * samples, 2)``.

    >>> square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    >>> curve = smooth_outline(square, 4)
    >>> curve.shape, bool(np.allclose(curve[::4], square))
    ((16, 2), True)
    """
    p = np.asarray(points, dtype=np.float64)
    keep = np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-9]  # drop repeated points
    p = p[keep]
    k = len(p)
    if k < 3:
        return p
    t = np.linspace(0, 1, samples, endpoint=False)[:, None]
    return np.vstack([_segment(p[i - 1], p[i], p[(i + 1) % k], p[(i + 2) % k], t) for i in range(k)])


#: A point where an outline turns by more than this (degrees) is a corner: the smoothed curve keeps it.
CORNER_DEGREES = 60.0


def _chains(points: np.ndarray, outline: Sequence[int], shared: set, corners=()) -> list[tuple[int, ...]]:
    """``outline`` (a closed list of point indices) cut into open chains at its corners (the ``corners``
    given, and turns over :data:`CORNER_DEGREES`) and wherever it starts or stops running along another
    outline (``shared``: unordered pairs of neighbouring indices)."""
    corners = set(int(c) for c in corners)
    idx = [int(i) for i in outline]
    k = len(idx)
    p = np.asarray(points, np.float64)[idx]
    cuts = set()
    for j in range(k):
        a, b = p[j] - p[j - 1], p[(j + 1) % k] - p[j]
        na, nb = np.hypot(*a), np.hypot(*b)
        if na > 1e-9 and nb > 1e-9:
            turn = np.degrees(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0)))
            if turn > CORNER_DEGREES:
                cuts.add(j)
        if idx[j] in corners:
            cuts.add(j)
        before = frozenset((idx[j - 1], idx[j])) in shared
        after = frozenset((idx[j], idx[(j + 1) % k])) in shared
        if before != after:
            cuts.add(j)
    if not cuts:
        return [tuple(idx + idx[:1])]
    start = min(cuts)
    order = [(start + t) % k for t in range(k + 1)]
    chains, current = [], [idx[order[0]]]
    for j in order[1:]:
        current.append(idx[j])
        if j in cuts:
            chains.append(tuple(current))
            current = [idx[j]]
    return chains


def _smooth_chain(points: np.ndarray, chain: tuple[int, ...], samples: int) -> np.ndarray:
    """A centripetal Catmull-Rom curve through the chain's points, its ends continued straight (mirrored
    neighbours), so the curve depends on the chain alone: every outline that shares it gets it exactly."""
    p = np.asarray(points, np.float64)[list(chain)]
    if chain[0] == chain[-1] and len(chain) > 3:  # a whole closed outline without corners
        return smooth_outline(p[:-1], samples)
    if len(p) < 3:
        return p
    ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
    curve = _catmull_rom(ext, samples)
    return np.vstack([curve, p[-1:]])


def _catmull_rom(p: np.ndarray, samples: int) -> np.ndarray:
    """Centripetal Catmull-Rom through ``p[1:-1]`` (``p[0]`` and ``p[-1]`` steer the ends), ``samples`` a segment."""
    out = []
    t = np.linspace(0, 1, samples, endpoint=False)[:, None]
    for i in range(1, len(p) - 2):
        out.append(_segment(p[i - 1], p[i], p[i + 1], p[i + 2], t))
    return np.vstack(out)


def _segment(p0, p1, p2, p3, t):
    """One centripetal (alpha = 0.5) Catmull-Rom segment from ``p1`` to ``p2``, Barry-Goldman form."""
    t0 = 0.0
    t1 = t0 + max(np.hypot(*(p1 - p0)), 1e-9) ** 0.5
    t2 = t1 + max(np.hypot(*(p2 - p1)), 1e-9) ** 0.5
    t3 = t2 + max(np.hypot(*(p3 - p2)), 1e-9) ** 0.5
    u = t1 + t * (t2 - t1)
    a1 = (t1 - u) / (t1 - t0) * p0 + (u - t0) / (t1 - t0) * p1
    a2 = (t2 - u) / (t2 - t1) * p1 + (u - t1) / (t2 - t1) * p2
    a3 = (t3 - u) / (t3 - t2) * p2 + (u - t2) / (t3 - t2) * p3
    b1 = (t2 - u) / (t2 - t0) * a1 + (u - t0) / (t2 - t0) * a2
    b2 = (t3 - u) / (t3 - t1) * a2 + (u - t1) / (t3 - t1) * a3
    return (t2 - u) / (t2 - t1) * b1 + (u - t1) / (t2 - t1) * b2


def smooth_outlines(points: np.ndarray, outlines: Sequence[Sequence[int]],
                    samples: int = SAMPLES_PER_SEGMENT, corners: Sequence[int] = ()) -> list[np.ndarray]:
    """Smooth closed curves ``(m, 2)`` through each outline's points that meet where the outlines meet.

    Each outline is cut into chains at its corners (the layout's
    ``corners``, and turns over :data:`CORNER_DEGREES`) and where it starts or stops sharing points with
    another outline; every chain is smoothed on its own
    (:func:`_smooth_chain`), once, so two regions that share a boundary
    (the jaw between face and neck) get the very same curve along it, and a
    corner (the neck's base) is not rounded out into the backdrop.

    >>> pts = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [20, 0], [20, 10]], float)
    >>> left, right = smooth_outlines(pts, [(0, 1, 2, 3), (1, 4, 5, 2)])
    >>> bool(np.allclose(left.min(axis=0), [0, 0]) and np.allclose(right.max(axis=0), [20, 10]))
    True
    """
    edges: dict = {}
    for o in outlines:
        o = [int(i) for i in o]
        for a, b in zip(o, o[1:] + o[:1]):
            key = frozenset((a, b))
            edges[key] = edges.get(key, 0) + 1
    shared = {e for e, n in edges.items() if n > 1}
    done: dict = {}
    curves = []
    for o in outlines:
        parts = []
        for chain in _chains(points, o, shared, corners):
            key = min(chain, chain[::-1])
            if key not in done:
                done[key] = _smooth_chain(points, key, samples)
            c = done[key] if key == chain else done[key][::-1]
            closed = chain[0] == chain[-1] and len(chain) > 3
            parts.append(c if closed else c[:-1])  # an open chain's last point is the next one's first
        curves.append(np.vstack(parts))
    return curves


def outlines_alpha(points: np.ndarray, outlines: Sequence[Sequence[int]], shape: tuple[int, int], *,
                   smooth: bool = True, expand: float = 0.0, feather: float = 0.0,
                   corners: Sequence[int] = ()) -> np.ndarray:
    """The alpha map ``(h, w)`` of the union of closed ``outlines`` (point-index lists) of ``points``.

    ``smooth``: through smooth curves (:func:`smooth_outlines`), together with
    the outlines' own polygons, so that no pixel inside a named region's
    polygon is ever left out (a smooth curve cuts inside a concave stretch).
    """
    h, w = shape
    pts = np.asarray(points, dtype=np.float64)
    inside = np.zeros((h, w), np.uint8)
    polys = [pts[list(o)] for o in outlines]
    if smooth:
        polys += smooth_outlines(pts, outlines, corners=corners)
    polys = [np.rint(c * 16).astype(np.int32) for c in polys]
    if polys:
        for poly in polys:  # one at a time: fillPoly's even-odd rule would cut overlaps out of a union
            cv2.fillPoly(inside, [poly], 1, lineType=cv2.LINE_8, shift=4)
    if expand == 0 and feather <= 0:
        return inside.astype(np.float32)
    # Signed distance to the outline (positive inside), half a pixel from each side's pixel centres.
    d_in, d_out = distance_to_zero(inside), distance_to_zero(1 - inside)
    sd = np.where(inside > 0, d_in - 0.5, 0.5 - d_out) + np.float32(expand)
    if feather <= 0:
        return (sd > 0).astype(np.float32)
    return np.clip(sd / np.float32(feather) + 0.5, 0.0, 1.0).astype(np.float32)


def region_alpha(face: Face, regions: Sequence[str] = ("face", "neck", "ears"), *,
                 outlines: Sequence[Sequence[int]] = (), smooth: bool = True, expand: float = 0.0,
                 feather: float = 0.0) -> np.ndarray:
    """The alpha map of the layout's named ``regions`` plus any custom ``outlines`` (point-index lists)."""
    n = face.template.n_points
    shapes = list(face.require_layout("named masks").mask_outlines(regions)) if regions else []
    for o in outlines:
        if len(o) < 3 or any(not 0 <= int(i) < n for i in o):
            raise FacetexError(f"a mask outline needs 3 or more point indices from 0 to {n - 1}, got {list(o)}")
        shapes.append(tuple(int(i) for i in o))
    if not shapes:
        raise FacetexError("a mask needs at least one region or outline")
    corners = face.layout.corners if face.layout is not None else ()
    return outlines_alpha(face.points, shapes, face.size, smooth=smooth, expand=expand, feather=feather,
                          corners=corners)


def mask(face: Face, regions: Sequence[str] = ("face", "neck", "ears"), *, fill="white",
         outlines: Sequence[Sequence[int]] = (), feather: float = 0.0, expand: float = 0.0,
         reverse: bool = False, smooth: bool = True) -> Face:
    """Keep the named regions of ``face`` and fill the rest (``reverse``: fill the regions).

    Outside the mask the result equals the fill exactly, inside it equals the
    input (with ``feather = 0``).

    Parameters
    ----------
    face : Face
    regions : sequence of str, optional
        The layout's masks (default face, neck and ears; the frl layouts also have head, eyes, brows,
        lips, teeth).
    fill : str or colour, optional
        A colour, ``"patch"`` (nearby skin) or ``"transparent"`` (the result is RGBA with the mask as
        alpha; write it as PNG). See :mod:`facetex.geometry.fill`.
    outlines : sequence of sequence of int, optional
        Extra closed outlines through these point indices.
    feather : float, optional
        Soft edge width in pixels (default 0: hard).
    expand : float, optional
        Grow (negative: shrink) the regions by this many pixels.
    reverse : bool, optional
        Fill the regions instead of the rest.
    smooth : bool, optional
        Smooth curves through the points (default) or straight lines.

    Returns
    -------
    Face
        RGB, or RGBA for a transparent fill.

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.shipped_prototype("young")
    >>> cut = ft.mask(face, ["face"], fill="transparent")
    >>> cut.image.shape[2], float(cut.image[0, 0, 3]), float(cut.image[300, 300, 3])
    (4, 0.0, 1.0)
    """
    for name, v in (("feather", feather), ("expand", expand)):
        if not np.isfinite(v) or (name == "feather" and v < 0):
            raise FacetexError(f"mask {name} must be a finite number of pixels" +
                               (" (0 or more)" if name == "feather" else ""))
    alpha = region_alpha(face, regions, outlines=outlines, smooth=smooth, expand=expand, feather=feather)
    if reverse:
        alpha = 1.0 - alpha
    img = face.pixels()[:, :, :3]
    rgb = fill_colour(fill, img)
    if rgb is None:
        return face.evolve(image=np.concatenate([img, alpha[:, :, None]], axis=2))
    a = alpha[:, :, None]
    out = a * img + (1.0 - a) * np.asarray(rgb, np.float32)
    return face.evolve(image=out.astype(np.float32))


def distance_to_zero(binary: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance (px) from each pixel of a uint8 ``(h, w)`` image to its nearest 0 pixel.

    OpenCV's exact transform differs in the last float32 bit with its thread
    count; the squared distance is an integer, so rounding it makes the result
    the same on any machine and thread count (exact up to 1024 px; beyond, as
    OpenCV gives it).
    """
    d = cv2.distanceTransform(binary, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    near = d < 1024
    d[near] = np.sqrt(np.rint(np.square(d[near], dtype=np.float64))).astype(np.float32)
    return d
