"""Transforms: move a face along the difference between two prototypes (section 3, eq. 4-5).

Given a subject ``s`` and source/destination prototypes ``p1``, ``p2`` (say
young and old):

- both prototypes are fitted to the subject's shape by least-squares
  similarity (translation, rotation, scale), so only their *shape difference*
  remains;
- new shape (eq. 4): ``x' = x_s + shape * (fit(p2) - fit(p1))``;
- the subject, ``p1`` and ``p2`` are warped into ``x'``;
- new colour (eq. 5): ``c' = c_s + colour * (c_p2 - c_p1)``.

Amounts are independent reals: 0 = none, 1 = the full prototype difference,
2 = caricature, -1 = the reverse direction. The subject keeps its identity.
"""

from __future__ import annotations

import numpy as np

from . import align
from .face import Face, check_compatible
from .parallel import imap
from .warp import Mesh, densify


def transformed_shape(subject: np.ndarray, source: np.ndarray, destination: np.ndarray,
                      amount: float = 1.0) -> np.ndarray:
    """The new shape of eq. 4, ``(n, 2)`` (x, y pixels in the subject's image).

    ``subject``, ``source``, ``destination`` are ``(n, 2)`` point sets, each in
    its own image's pixels; the prototypes are similarity-fitted to the subject first.
    """
    p1 = align.fit_onto(source, subject)
    p2 = align.fit_onto(destination, subject)
    return np.asarray(subject, dtype=np.float64) + amount * (p2 - p1)


def transform(subject: Face, source: Face, destination: Face, *, shape: float = 1.0,
              colour: float = 1.0, densify_lines: int = 0) -> Face:
    """Transform ``subject`` by the difference ``destination - source`` (eq. 4-5).

    Parameters
    ----------
    subject, source, destination : Face
        The face to change and the two prototypes (each with its own image and
        points, ``(x, y)`` pixels); all with the same template layout.
    shape, colour : float
        The shape amount (eq. 4) and colour amount (eq. 5).
    densify_lines : int
        Extra correspondences per template-line segment for the warps.

    Returns
    -------
    Face
        float32 RGB image of the subject's size (not clipped; writing clips
        to [0, 1]) and the new template.
    """
    check_compatible([subject, source, destination])
    xs = subject.points
    new = transformed_shape(xs, source.points, destination.points, shape)
    lines = subject.template.lines
    mesh = Mesh(densify(new, lines, densify_lines), subject.size)

    def into_new_shape(face: Face) -> np.ndarray:
        return mesh.warp(face.pixels(), densify(face.points, lines, densify_lines))

    if colour == 0:
        out = into_new_shape(subject)
    else:  # decode and warp the three images in parallel
        out, diff, c_p1 = imap(into_new_shape, [subject, destination, source])
        diff -= c_p1
        diff *= np.float32(colour)
        out += diff
    return Face(subject.template.with_points(new), out, subject.path)
