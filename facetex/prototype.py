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

from . import alignment as _align
from .errors import FacetexError
from .face import Face, check_compatible, resized, scale_points
from .options import TextureOptions, WarpOptions
from .parallel import imap
from .progress import track
from .texture import SigmaSum, face_mask, match_texture, smoothed_magnitudes, texture_signal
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


ALIGNMENTS = ("procrustes", "two-point", "none")


def average(faces: Sequence[Face], *, align: str = "procrustes", resize: bool = False,
            texture: bool = False, texture_options: TextureOptions | None = None,
            warp_options: WarpOptions | None = None, workers: int | None = None,
            progress: bool = False, skip_bad: bool = False, warn=None) -> Face:
    """The prototype of ``faces``: shape and colour (eq. 1-3), optionally texture (eq. 6-8).

    Parameters
    ----------
    faces : sequence of Face
        The members; all with the same template layout and, unless
        ``resize``, the same image size. Points are ``(x, y)`` pixels.
    align : {"procrustes", "two-point", "none"}
        How shapes are aligned before averaging (see :func:`facetex.align.mean_shape`);
        two-point aligns the layout's pupils.
    resize : bool
        Scale members of a different size to the most common size.
    texture : bool
        Texture-enhance the prototype (eq. 6-8): every subband rescaled so its
        smoothed magnitude equals the mean of the members' (each member warped
        into the prototype shape). See :mod:`facetex.texture` for the choices.
    texture_options : TextureOptions, optional
        Mask, channels and passes of the texture step (``mode`` is unused here).
    warp_options : WarpOptions, optional
    workers : int, optional
        Threads for the per-face work (default: all CPUs).
    progress : bool
        Show a progress bar on a terminal.
    skip_bad : bool
        A member whose pixels cannot be used (unreadable or damaged image,
        changed size) is left out, reported through ``warn``, and the
        prototype is made again from the others (so its shape is not in the
        mean either). Otherwise the first such face raises :class:`FacetexError`.

    Returns
    -------
    Face
        ``image``: float32 RGB ``(height, width, 3)`` in [0, 1]; ``template``:
        the mean shape with the first member's lines.
    """
    faces = list(faces)
    check_compatible(faces)
    if align not in ALIGNMENTS:
        raise FacetexError(f"unknown alignment {align!r} (use {', '.join(ALIGNMENTS)})")
    topt = texture_options or TextureOptions()
    k = (warp_options or WarpOptions()).densify
    size = common_size(faces, resize)
    shapes = np.stack([scale_points(f.points, f.size, size) for f in faces])
    pair = faces[0].require_layout("two-point alignment").require_pupils() if align == "two-point" else None
    mean = _align.mean_shape(shapes, align, pair)
    lines = faces[0].template.lines
    mesh = Mesh(densify(mean, lines, k), size)

    levels = default_levels(size)

    def warp_member(face: Face):
        try:
            face = resized(face, size)
            warped = mesh.warp(face.pixels()[:, :, :3], densify(face.points, lines, k))
        except FacetexError as exc:
            if not skip_bad:
                raise
            return face, exc
        sigmas = smoothed_magnitudes(texture_signal(warped, topt.channels), levels) if texture else None
        return warped, sigmas

    total = np.zeros(size + (3,), dtype=np.float32)
    member_sigma = SigmaSum()
    bad = []
    for warped, sigmas in track(imap(warp_member, faces, workers), len(faces), "average", progress):
        if isinstance(sigmas, FacetexError):
            bad.append(warped)
            (warn or (lambda m: None))(f"skipped: {sigmas}")
            continue
        total += warped
        if texture:
            member_sigma.add(sigmas)
    if bad:
        rest = [f for f in faces if all(f is not b for b in bad)]
        if not rest:
            raise FacetexError("no usable faces left to average")
        return average(rest, align=align, resize=resize, texture=texture, texture_options=topt,
                       warp_options=warp_options, workers=workers, progress=progress, skip_bad=True, warn=warn)
    total *= np.float32(1.0 / len(faces))
    template = faces[0].template.with_points(mean)
    layout = faces[0].layout
    if texture:
        mask = face_mask(template, size, layout) if topt.mask == "face" else None
        total = match_texture(total, member_sigma.mean(), mask=mask, channels=topt.channels, passes=topt.passes)
    return Face(template, total, layout=layout)
