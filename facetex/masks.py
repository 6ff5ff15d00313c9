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

from .errors import FacetexError
from .face import Face
from .fill import fill_colour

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
    out = []
    t = np.linspace(0, 1, samples, endpoint=False)[:, None]
    for i in range(k):
        p0, p1, p2, p3 = p[i - 1], p[i], p[(i + 1) % k], p[(i + 2) % k]
        # Centripetal parameterisation (alpha = 0.5), Barry-Goldman form.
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
        out.append((t2 - u) / (t2 - t1) * b1 + (u - t1) / (t2 - t1) * b2)
    return np.vstack(out)


def outlines_alpha(points: np.ndarray, outlines: Sequence[Sequence[int]], shape: tuple[int, int], *,
                   smooth: bool = True, expand: float = 0.0, feather: float = 0.0) -> np.ndarray:
    """The alpha map ``(h, w)`` of the union of closed ``outlines`` (point-index lists) of ``points``."""
    h, w = shape
    pts = np.asarray(points, dtype=np.float64)
    inside = np.zeros((h, w), np.uint8)
    polys = []
    for outline in outlines:
        curve = pts[list(outline)]
        if smooth:
            curve = smooth_outline(curve)
        polys.append(np.rint(curve * 16).astype(np.int32))
    if polys:
        cv2.fillPoly(inside, polys, 1, lineType=cv2.LINE_8, shift=4)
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
    return outlines_alpha(face.points, shapes, face.size, smooth=smooth, expand=expand, feather=feather)


def mask(face: Face, regions: Sequence[str] = ("face", "neck", "ears"), *, fill="white",
         outlines: Sequence[Sequence[int]] = (), feather: float = 0.0, expand: float = 0.0,
         reverse: bool = False, smooth: bool = True) -> Face:
    """Keep the named regions of ``face`` and fill the rest (``reverse``: fill the regions).

    ``fill``: a colour, ``"patch"`` or ``"transparent"`` (the result is RGBA
    with the mask as alpha; write it as PNG). See :mod:`facetex.fill`.

    Outside the mask the result equals the fill exactly, inside it equals the
    input (with ``feather = 0``).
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
