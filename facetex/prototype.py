"""Prototypes: the average of a set of delineated faces (paper sections 2 and 5).

1. The prototype shape is the mean of the members' point sets after alignment
   (:func:`facetex.align.mean_shape`), framed at the members' mean position,
   size and orientation, so it does not depend on the order of the inputs.
2. Every member is warped into that shape (one triangulation, reused) and the
   colours are averaged per pixel in float32 (eq. 3).
3. Optionally (``texture=True``), the members' smoothed wavelet magnitudes are
   averaged in the same frame (eq. 7) and the blend's subbands rescaled to
   them (eq. 8), restoring the texture that blending washes out.

Streaming: members are read, warped and added to running sums one at a time
(a few in parallel), so memory does not grow with the number of faces.
"""

from __future__ import annotations

from collections import Counter
from typing import Sequence

import numpy as np

from . import align as _align
from .errors import FacetexError
from .face import Face, check_compatible, resized, scale_points
from .parallel import imap
from .progress import track
from .texture import PASSES, SigmaSum, face_mask, match_texture, smoothed_magnitudes, texture_signal
from .warp import Mesh, densify
from .wavelet import default_levels


def common_size(faces: Sequence[Face], resize: bool = False) -> tuple[int, int]:
    """The members' common image size ``(height, width)``.

    Different sizes are an error unless ``resize``, in which case the most
    common size is used (ties: the largest).
    """
    sizes = Counter(tuple(f.size) for f in faces)
    if len(sizes) == 1:
        return next(iter(sizes))
    if not resize:
        (s0, _), (s1, _) = sizes.most_common(2)
        odd = next(f for f in faces if tuple(f.size) == s1)
        raise FacetexError(
            f"image is {s1[1]} x {s1[0]} but others are {s0[1]} x {s0[0]}; "
            "an average needs one size (pass --resize to scale every face to the most common size)", odd.path)
    return max(sizes, key=lambda s: (sizes[s], s[0] * s[1]))


def average(faces: Sequence[Face], *, align: str = "procrustes", resize: bool = False,
            texture: bool = False, texture_mask: str | None = "face", channels: str = "luminance",
            passes: int = PASSES, densify_lines: int = 0, workers: int | None = None,
            progress: bool = False) -> Face:
    """The prototype of ``faces``: shape and colour (eq. 1-3), optionally texture (eq. 6-8).

    Parameters
    ----------
    faces : sequence of Face
        The members; all with the same template layout and, unless
        ``resize``, the same image size. Points are ``(x, y)`` pixels.
    align : {"procrustes", "two-point", "none"}
        How shapes are aligned before averaging (see :func:`facetex.align.mean_shape`).
    resize : bool
        Scale members of a different size to the most common size.
    texture : bool
        Texture-enhance the prototype (eq. 6-8): every subband rescaled so its
        smoothed magnitude equals the mean of the members' (each member warped
        into the prototype shape). See :mod:`facetex.texture` for the choices.
    texture_mask : {"face", None}
        Confine the texture rescaling to the face (default) or not.
    channels : {"luminance", "rgb"}
        Which signal carries the texture (default luminance).
    passes : int
        Rescaling rounds (default 3).
    densify_lines : int
        Extra correspondences per template-line segment for the warp.
    workers : int, optional
        Threads for the per-face work (default: all CPUs).
    progress : bool
        Show a progress bar on a terminal.

    Returns
    -------
    Face
        ``image``: float32 RGB ``(height, width, 3)`` in [0, 1]; ``template``:
        the mean shape with the first member's lines.
    """
    faces = list(faces)
    check_compatible(faces)
    size = common_size(faces, resize)
    shapes = np.stack([scale_points(f.points, f.size, size) for f in faces])
    mean = _align.mean_shape(shapes, align)
    lines = faces[0].template.lines
    mesh = Mesh(densify(mean, lines, densify_lines), size)

    levels = default_levels(size)

    def warp_member(face: Face):
        face = resized(face, size)
        warped = mesh.warp(face.pixels(), densify(face.points, lines, densify_lines))
        sigmas = smoothed_magnitudes(texture_signal(warped, channels), levels) if texture else None
        return warped, sigmas

    total = np.zeros(size + (3,), dtype=np.float32)
    member_sigma = SigmaSum()
    for warped, sigmas in track(imap(warp_member, faces, workers), len(faces), "average", progress):
        total += warped
        if texture:
            member_sigma.add(sigmas)
    total *= np.float32(1.0 / len(faces))
    template = faces[0].template.with_points(mean)
    if texture:
        mask = face_mask(template, size) if texture_mask == "face" else None
        total = match_texture(total, member_sigma.mean(), mask=mask, channels=channels, passes=passes)
    return Face(template, total)
