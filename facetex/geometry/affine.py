"""Geometric verbs: align, crop, pad, resize, rotate. The template follows the pixels exactly.

Each verb is one affine map ``p' = A p + t`` of the image plane, applied to
the pixels (:func:`facetex.geometry.warp.warp_affine`, bilinear, pixel centres at integers) and to
the points alike, so every point stays on the same image feature. Crop and
pad are whole-pixel shifts and copy pixels exactly. Pixels brought into view
take the ``fill`` (see :mod:`facetex.fill`).

Points are ``(x, y)`` pixels, origin top-left, y down.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from facetex.geometry import alignment as _align
from facetex.core.errors import FacetexError
from facetex.types.face import Face, check_compatible, scale_points
from facetex.geometry.fill import fill_colour
from facetex.geometry.warp import warp_affine


def _size(width, height) -> tuple[int, int]:
    w, h = int(round(width)), int(round(height))
    if not (0 < w <= 30000 and 0 < h <= 30000):
        raise FacetexError(f"output size {width} x {height} is not a sensible image size", param="size")
    return h, w


def _with_alpha(image: np.ndarray) -> np.ndarray:
    if image.shape[2] == 4:
        return image
    return np.concatenate([image, np.ones(image.shape[:2] + (1,), np.float32)], axis=2)


def _border(image: np.ndarray, fill) -> tuple[np.ndarray, tuple]:
    """The image to resample (RGBA if the fill is transparent) and the border value."""
    rgb = fill_colour(fill, image)
    if rgb is None:
        return _with_alpha(image), (0.0, 0.0, 0.0, 0.0)
    if image.shape[2] == 4:
        return image, tuple(rgb) + (1.0,)
    return image, tuple(rgb)


def affine(face: Face, matrix: np.ndarray, size: tuple[int, int] | None = None, fill="white") -> Face:
    """Move ``face`` by the affine map ``matrix`` (2 x 3: ``p' = M[:, :2] p + M[:, 2]``).

    ``size`` is the output ``(height, width)`` (default: the input's).
    """
    M = np.asarray(matrix, dtype=np.float64)
    if M.shape != (2, 3) or not np.isfinite(M).all() or abs(np.linalg.det(M[:, :2])) < 1e-12:
        raise FacetexError("the transformation is degenerate (points collapse or are not finite)", face.path)
    h, w = size or face.size
    img, border = _border(face.pixels(), fill)
    out = warp_affine(np.ascontiguousarray(img, np.float32), M, (w, h), border=cv2.BORDER_CONSTANT,
                      border_value=border)
    pts = face.points @ M[:, :2].T + M[:, 2]
    return face.evolve(face.template.with_points(pts), out)


def _similarity_matrix(sim) -> np.ndarray:
    A, t = sim
    return np.c_[A, t]


def crop(face: Face, box: Sequence[int], *, fill="white") -> Face:
    """The window ``box = (x, y, width, height)`` of ``face``, its template moved with it.

    Whole pixels: the kept pixels are copied exactly, points move by ``(-x, -y)``.

    Parameters
    ----------
    face : Face
    box : (x, y, width, height) of int
        ``(x, y)``: the window's top-left pixel (it may lie outside the image); width and height in pixels.
    fill : str or colour, optional
        For the window's pixels outside the image (see :func:`facetex.geometry.fill.parse_fill`).

    Returns
    -------
    Face
        ``height x width`` pixels; points ``(x, y)`` in the new image's pixels.

    Examples
    --------
    >>> import numpy as np
    >>> from facetex.types.face import Face
    >>> from facetex.types.template import Template
    >>> face = Face(Template(np.array([[10.0, 20.0], [30.0, 40.0]])), np.zeros((50, 60, 3), np.float32))
    >>> cut = crop(face, (5, 10, 40, 30))
    >>> cut.size, cut.points.tolist()
    ((30, 40), [[5.0, 10.0], [25.0, 30.0]])
    """
    if len(box) != 4:
        raise FacetexError(f"takes 4 numbers (x, y, width, height), got {tuple(box)!r}", param="box")
    x, y, width, height = (int(v) for v in box)
    h, w = _size(width, height)
    img, border = _border(face.pixels(), fill)
    out = np.empty((h, w, img.shape[2]), np.float32)
    out[:] = np.asarray(border, np.float32)
    H, W = img.shape[:2]
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
    if x1 > x0 and y1 > y0:
        out[y0 - y:y1 - y, x0 - x:x1 - x] = img[y0:y1, x0:x1]
    return face.evolve(face.template.with_points(face.points - [x, y]), out)


def pad(face: Face, *, all: int | None = None, top: int | None = None, right: int | None = None,
        bottom: int | None = None, left: int | None = None, fill="white") -> Face:
    """Add (or, negative, remove) whole pixels on each side of ``face``.

    Parameters
    ----------
    face : Face
    all : int, optional
        Pixels on every side not given on its own (default 0).
    top, right, bottom, left : int, optional
        Pixels on that side; negative removes them.
    fill : str or colour, optional
        For the new pixels.

    Returns
    -------
    Face
        The larger (or smaller) image; points move by ``(left, top)``.

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.shipped_prototype("young")
    >>> wider = ft.pad(face, all=10, left=50, fill="black")
    >>> wider.size, (wider.points - face.points)[0].tolist()
    ((620, 660), [50.0, 10.0])
    """
    a = 0 if all is None else int(all)
    top, right, bottom, left = (a if v is None else int(v) for v in (top, right, bottom, left))
    h, w = face.size
    return crop(face, (-left, -top, w + left + right, h + top + bottom), fill=fill)


def resize(face: Face, scale=None, width: int | None = None, height: int | None = None) -> Face:
    """Scale the image and its points by ``scale`` or to ``width`` and/or ``height``.

    Points follow the pixel-centre convention: pixel centres are at whole coordinates, so a point
    on a pixel's centre stays on the same feature.

    Parameters
    ----------
    face : Face
    scale : float or (float, float), optional
        One factor, or ``(sx, sy)``.
    width, height : int, optional
        The new size in pixels; given one, the other keeps the aspect ratio.

    Returns
    -------
    Face

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.shipped_prototype("young")
    >>> ft.resize(face, 0.5).size, ft.resize(face, width=300, height=450).size
    ((300, 300), (450, 300))
    """
    h, w = face.size
    if scale is not None:
        sx, sy = (scale, scale) if np.isscalar(scale) else tuple(scale)
        if not (np.isfinite(sx) and np.isfinite(sy)) or sx <= 0 or sy <= 0:
            raise FacetexError(f"must be positive, got {scale}", param="scale")
        new = _size(w * sx, h * sy)
    elif width is not None or height is not None:
        new = _size(width if width is not None else w * height / h, height if height is not None else h * width / w)
    else:
        raise FacetexError("resize needs a scale, a width or a height", param="scale")
    img = face.pixels()
    interpolation = cv2.INTER_AREA if new[0] * new[1] < h * w else cv2.INTER_LINEAR
    out = cv2.resize(img, (new[1], new[0]), interpolation=interpolation)
    if out.ndim == 2:
        out = out[:, :, None]
    return face.evolve(face.template.with_points(scale_points(face.points, (h, w), new)), out)


def rotate(face: Face, degrees: float, about="image", expand: bool = False, fill="white") -> Face:
    """Rotate ``face`` by ``degrees`` counter-clockwise as seen on screen (negative: clockwise).

    Parameters
    ----------
    face : Face
    degrees : float
        Counter-clockwise, as seen on screen.
    about : {"image", "face"} or (x, y), optional
        The centre: the image's (default), the centroid of the points, or an ``(x, y)`` pixel.
    expand : bool, optional
        Grow the canvas so that no corner is cut off (the rotation is then about the image centre).
    fill : str or colour, optional
        For pixels brought into view.

    Returns
    -------
    Face

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.shipped_prototype("young")
    >>> turned = ft.rotate(face, 10, about="face")
    >>> bool(abs(turned.points.mean(axis=0) - face.points.mean(axis=0)).max() < 1e-6)
    True
    >>> ft.rotate(face, 45, expand=True).size
    (849, 849)
    """
    if not np.isfinite(degrees):
        raise FacetexError(f"must be a finite number of degrees, got {degrees}", param="degrees")
    h, w = face.size
    if about is None or about == "image" or expand:
        centre = ((w - 1) / 2, (h - 1) / 2)
    elif isinstance(about, str) and about == "face":
        centre = tuple(face.points.mean(axis=0))
    else:
        centre = tuple(float(v) for v in about)
    M = cv2.getRotationMatrix2D(centre, float(degrees), 1.0)
    size = (h, w)
    if expand:
        corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], float) @ M[:, :2].T + M[:, 2]
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        size = (int(np.ceil(hi[1] - lo[1])) + 1, int(np.ceil(hi[0] - lo[0])) + 1)
        M[:, 2] -= lo
    return affine(face, M, size, fill)


def align(faces, *, to=None, points: Sequence[int] | None = None, reference: Face | None = None,
          procrustes: bool = False, size: tuple[int, int] | None = None, fill="white"):
    """Move faces so chosen points land on given pixels, a reference's, or each other's (template and image
    together).

    With neither ``to`` nor ``reference``, several faces are aligned to each other: their pupils
    exactly onto the set's mean pupil positions, or with ``procrustes`` every face by the least-squares
    similarity onto the set's Procrustes mean (:func:`set_aligner`). Otherwise each face on its own, as
    :func:`align_one`.

    Parameters
    ----------
    faces : Face or sequence of Face
        One face (the result is one face) or several (the result is a list).
    to : sequence of (x, y), optional
        One target pixel (a shift) or two (the similarity that puts the two points exactly there).
    points : sequence of int, optional
        The point indices to move (default: the layout's pupils).
    reference : Face, optional
        Instead of ``to``: the same points' positions on this face (and its size as the default).
    procrustes : bool, optional
        Aligning a set to itself: every point, least squares, onto the set's Procrustes mean.
    size : (height, width), optional
        Output size (default: the reference's, else each input's).
    fill : str or colour, optional
        For pixels brought into view.

    Returns
    -------
    Face or list of Face

    Examples
    --------
    >>> import numpy as np
    >>> from facetex.types.face import Face
    >>> from facetex.types.template import Template
    >>> face = Face(Template(np.array([[10.0, 20.0], [30.0, 20.0], [20.0, 40.0]])), np.zeros((60, 60, 3), np.float32))
    >>> align(face, to=[(20, 30), (40, 30)], points=[0, 1]).points[:2].round(6).tolist()
    [[20.0, 30.0], [40.0, 30.0]]
    """
    if isinstance(faces, Face):
        if procrustes:
            raise FacetexError("aligns a set of faces to each other: give several faces", param="procrustes")
        return align_one(faces, to=to, points=points, reference=reference, size=size, fill=fill)
    faces = list(faces)
    if to is not None or reference is not None:
        if procrustes:
            raise FacetexError("give at most one of to, reference and procrustes", param="procrustes")
        return [align_one(f, to=to, points=points, reference=reference, size=size, fill=fill) for f in faces]
    aligner = set_aligner(faces, method="procrustes" if procrustes else "two-point", size=size, fill=fill)
    return [aligner(f) for f in faces]


def align_one(face: Face, *, to=None, points: Sequence[int] | None = None, reference: Face | None = None,
              size: tuple[int, int] | None = None, fill="white") -> Face:
    """Move ``face`` so chosen points land on given pixels (template and image together).

    Parameters
    ----------
    face : Face
    to : sequence of (x, y), optional
        One target ``(x, y)`` (1-point: a shift) or two (2-point: the
        similarity that puts the two points exactly there).
    points : sequence of int, optional
        The point indices to move (default: the layout's pupils; with one
        target, the first pupil).
    reference : Face, optional
        Instead of ``to``: the positions of the same points on this face,
        whose image size is also the default output size.
    size : (height, width), optional
        Output size (default: the reference's, else the input's).
    fill
        For pixels brought into view.
    """
    if (to is None) == (reference is None):
        raise FacetexError("align needs either target coordinates or a reference face", param="to")
    if reference is not None:
        check_compatible([face, reference])
    idx = list(points) if points is not None else list(face.require_layout("pupil alignment").require_pupils())
    if any(not 0 <= i < face.template.n_points for i in idx):
        raise FacetexError(f"point indices {idx} out of range (template has {face.template.n_points})", param="points")
    if reference is not None:
        target = reference.points[idx]
        size = size or reference.size
    else:
        target = np.asarray(to, dtype=np.float64).reshape(-1, 2)
        idx = idx[:len(target)]
    if len(target) not in (1, 2) or len(idx) != len(target):
        raise FacetexError("align takes one or two points and as many target positions", param="to")
    src = face.points[idx]
    if len(target) == 1:
        M = np.array([[1.0, 0.0, target[0, 0] - src[0, 0]], [0.0, 1.0, target[0, 1] - src[0, 1]]])
    else:
        if np.allclose(src[0], src[1]) or np.allclose(target[0], target[1]):
            raise FacetexError("align: the two points coincide", face.path)
        M = _similarity_matrix(_align.similarity_fit(src, target))
    return affine(face, M, size, fill)


def set_aligner(faces: Sequence[Face], *, method: str = "two-point", size: tuple[int, int] | None = None,
                fill="white"):
    """A function ``face -> aligned face`` that aligns each of ``faces`` to the set.

    ``method``: ``"two-point"``: each face's pupils moved exactly onto the
    set's mean pupil positions; ``"procrustes"``: each face moved by the
    least-squares similarity (all points) onto the set's Procrustes mean.
    Output size: ``size`` or the first face's. The targets come from the
    templates alone, so the faces' pixels are read one at a time.
    """
    faces = list(faces)
    check_compatible(faces)
    size = size or faces[0].size
    shapes = np.stack([scale_points(f.points, f.size, size) for f in faces])
    if method == "two-point":
        pupils = list(faces[0].require_layout("pupil alignment").require_pupils())
        target = shapes[:, pupils].mean(axis=0)
        return lambda f: align_one(f, to=target, points=pupils, size=size, fill=fill)
    if method == "procrustes":
        mean = _align.procrustes(shapes)
        return lambda f: affine(f, _similarity_matrix(_align.similarity_fit(f.points, mean)), size, fill)
    raise FacetexError(f"unknown alignment {method!r} (use two-point or procrustes)")



