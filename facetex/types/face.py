"""A face: an image and its template, with the checks that tie them together.

:class:`Face` is what the prototype and transform functions take and return. Its image is
either held in memory (``image``) or read when needed (:meth:`Face.pixels`) by the reader
it was made with (:func:`facetex.io.faces.read_face` gives one), so a list of a thousand
faces costs only their templates until the pixels are used, one at a time.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from facetex.core.errors import FacetexError
from facetex.types.layout import Layout, layout_for
from facetex.types.template import Template


#: A point more than this fraction of the image size outside the image is an error.
OUTSIDE_TOLERANCE = 0.25


@dataclass(frozen=True, eq=False)
class Face:
    """An image with its template.

    Attributes
    ----------
    template : Template
        Points ``(x, y)`` in pixels of this image, origin top-left.
    image : ndarray, shape (height, width, 3), float32 RGB in [0, 1], optional
        The pixels, if held in memory.
    path : Path, optional
        The image file, read on demand when ``image`` is None.
    size : (height, width)
        The image size in pixels.
    layout : Layout or None
        The template's layout: the one given, else the shipped layout with
        this many points, else None (verbs that need one say so).
    reader : callable, optional
        ``reader(path, native)`` -> the pixels of ``path`` (``native``: an 8-bit file may stay uint8):
        how a face whose image is not in memory reads it (:func:`facetex.io.faces.read_face` gives
        one that decodes once and keeps the last few images).
    regions : RegionColours or None
        For a prototype: where its members had skin and hair, and their
        colours there (:class:`facetex.texture.regions.RegionColours`), made by
        :func:`facetex.synthesis.prototype.average` and carried in its PNG. Any change
        of the image or template drops it.

    Examples
    --------
    >>> import numpy as np
    >>> from facetex.types.template import Template
    >>> face = Face(Template(np.array([[10.0, 20.0], [30.0, 20.0]])), np.zeros((40, 50, 3), np.float32))
    >>> face.size, face.name, face.points.shape
    ((40, 50), 'face', (2, 2))

    In a notebook, a face shows itself as a small preview with its points (:meth:`_repr_png_`).
    """

    template: Template
    image: np.ndarray | None = None
    path: Path | None = None
    size: tuple[int, int] | None = None
    layout: Layout | None = None
    regions: object | None = None
    reader: Callable[[Path, bool], np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.image is None and (self.path is None or self.reader is None):
            raise ValueError("a Face needs an image, or a path and a reader")
        if self.image is not None:
            object.__setattr__(self, "size", tuple(self.image.shape[:2]))
        n = self.template.n_points
        if self.layout is None:
            object.__setattr__(self, "layout", layout_for(n))
        elif self.layout.n_points != n:
            raise FacetexError(f"template has {n} points but the layout {self.layout.name} has "
                               f"{self.layout.n_points}", self.path)

    def evolve(self, template: Template | None = None, image: np.ndarray | None = None) -> "Face":
        """A new face with this one's path and layout and the given template and/or image."""
        changes = {"template": template or self.template, "regions": None}  # they describe the old pixels
        if image is not None:
            changes.update(image=image, size=None)
        return dataclasses.replace(self, **changes)

    def require_layout(self, what: str) -> Layout:
        """The face's layout, or a :class:`FacetexError` saying that ``what`` needs one."""
        if self.layout is None:
            raise FacetexError(f"{what} needs the template's layout, and no layout with "
                               f"{self.template.n_points} points is known", self.path, hint="layout")
        return self.layout

    def loaded(self) -> "Face":
        """This face with its pixels in memory (decoded once, for a face used many times)."""
        return self if self.image is not None else dataclasses.replace(self, image=self.pixels(), size=None)

    def pixels(self) -> np.ndarray:
        """The image, float32 RGB ``(height, width, 3)`` in [0, 1] (read by its ``reader`` if needed)."""
        if self.image is not None:
            return self.image
        return self._read(native=False)

    def native_pixels(self) -> np.ndarray:
        """:meth:`pixels`, except that an 8-bit file not yet in memory comes as uint8 RGB (0-255), uncached
        (see :func:`facetex.io.images.read_image_native`)."""
        if self.image is not None:
            return self.image
        return self._read(native=True)

    def _read(self, native: bool) -> np.ndarray:
        if self.reader is None:
            raise FacetexError("this face holds no pixels and no way to read them (make it with read_face)",
                               self.path)
        img = self.reader(self.path, native)
        if self.size is not None and img.shape[:2] != tuple(self.size):
            raise FacetexError("image changed size while facetex was running", self.path)
        return img

    @property
    def name(self) -> str:
        return self.path.stem if self.path is not None else "face"

    def _repr_png_(self, longest: int = 256) -> bytes:
        """A preview for Jupyter: the image at most ``longest`` pixels on its longer side, points as dots."""
        import cv2

        img = self.pixels()
        h, w = img.shape[:2]
        k = min(1.0, longest / max(h, w))
        small = cv2.resize(img, (max(1, round(w * k)), max(1, round(h * k))), interpolation=cv2.INTER_AREA)
        rgb = np.clip(small[:, :, :3] * 255 + 0.5, 0, 255).astype(np.uint8)
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        for x, y in self.points * k:
            if np.isfinite(x) and np.isfinite(y):
                cv2.circle(bgr, (int(round(x)), int(round(y))), 1, (0, 220, 255), -1, cv2.LINE_AA)
        return cv2.imencode(".png", bgr)[1].tobytes()

    @property
    def points(self) -> np.ndarray:
        return self.template.points


#: A face image needs at least this many pixels on each side.
MIN_SIDE = 16


def check_face_size(size: tuple[int, int], path: str | os.PathLike) -> None:
    """:class:`FacetexError` for an image under :data:`MIN_SIDE` pixels on a side."""
    h, w = size
    if min(h, w) < MIN_SIDE:
        raise FacetexError(f"image is {w} x {h} pixels; a face image needs at least {MIN_SIDE} on each side",
                           path)


def check_points(template: Template, size: tuple[int, int], path: str | os.PathLike) -> None:
    """Raise :class:`FacetexError` if the template does not fit an image of ``size`` (h, w).

    Refused: points that all (nearly) coincide, and a point far outside the image.
    """
    h, w = size
    p = template.points
    if len(p) > 1 and np.ptp(p, axis=0).max() < 1.0:
        raise FacetexError("the template's points all coincide (within a pixel)", path)
    mx, my = OUTSIDE_TOLERANCE * w, OUTSIDE_TOLERANCE * h
    bad = (p[:, 0] < -mx) | (p[:, 0] > w - 1 + mx) | (p[:, 1] < -my) | (p[:, 1] > h - 1 + my)
    if bad.any():
        i = int(np.argmax(bad))
        raise FacetexError(
            f"point {i} at ({p[i, 0]:.1f}, {p[i, 1]:.1f}) is far outside the {w} x {h} image "
            "(wrong template for this image?)", path)


def scale_points(points: np.ndarray, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """Points ``(n, 2)`` (x, y pixels, centres at integers) after resizing an image ``from_size`` -> ``to_size`` (h, w)."""
    if tuple(from_size) == tuple(to_size):
        return np.asarray(points, dtype=np.float64)
    s = np.array([to_size[1] / from_size[1], to_size[0] / from_size[0]])
    return (np.asarray(points, dtype=np.float64) + 0.5) * s - 0.5


def resized(face: Face, size: tuple[int, int]) -> Face:
    """The face with its image resized to ``size`` (h, w) and its points scaled to match."""
    import cv2

    img = face.pixels()
    if img.shape[:2] == tuple(size):
        return dataclasses.replace(face, image=img, size=None)
    interpolation = cv2.INTER_AREA if size[0] * size[1] < img.shape[0] * img.shape[1] else cv2.INTER_LINEAR
    small = cv2.resize(img, (size[1], size[0]), interpolation=interpolation)
    pts = scale_points(face.points, img.shape[:2], size)
    return face.evolve(face.template.with_points(pts), small)


def downscale(face: Face, longest: int) -> Face:
    """The face resized so its longer side is at most ``longest`` pixels (points scaled)."""
    h, w = face.size
    k = min(1.0, longest / max(h, w))
    return resized(face, (max(1, round(h * k)), max(1, round(w * k))))


def check_compatible(faces, what: str = "faces") -> None:
    """Raise :class:`FacetexError` unless all faces have the same number of points."""
    if not faces:
        raise FacetexError(f"no {what} given")
    n0 = faces[0].template.n_points
    for f in faces[1:]:
        if f.template.n_points != n0:
            raise FacetexError(
                f"template has {f.template.n_points} points but {faces[0].name} has {n0}; "
                "all faces must use the same template layout", f.path)
