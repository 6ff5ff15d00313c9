"""Prototypes: the average of a set of delineated faces (paper sections 2 and 5).

1. The prototype shape is the mean of the members' point sets after alignment
   (:func:`facetex.align.mean_shape`), framed at the members' mean position,
   size and orientation, so it does not depend on the order of the inputs.
2. Every member is warped into that shape (one triangulation, reused) and the
   colours are averaged per pixel in float32 (eq. 3).
3. Optionally (``texture=True``), the members' smoothed wavelet magnitudes are
   averaged in the same frame (eq. 7) and the blend's subbands rescaled to
   them (eq. 8), restoring the texture that blending washes out. Each
   member's magnitudes are analysed in its own image and carried into the
   prototype shape by the same warp (:func:`facetex.texture.magnitudes.warped_magnitudes`):
   measured after warping the pixels they would lose the fine detail that
   interpolation blurs, and the prototype would read younger than its members.
   With the face mask the texture is restored *inside* the face's hull only
   (:func:`facetex.texture.magnitudes.face_mask` with ``inside=True``): on and beyond
   the hull the members' outlines disagree (one has hair where another has
   forehead, the jaw over the neck or the backdrop), and the mean of
   magnitudes that mix two materials is a texture no member has.

Streaming: members are read, warped and added to running sums one at a time
(a few in parallel), so memory does not grow with the number of faces.
"""

from __future__ import annotations

import functools
from collections import Counter
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

from facetex.geometry import alignment as _align
from facetex.texture import regions as rg
from facetex.core.errors import FacetexError
from facetex.types.face import Face, check_compatible, resized, scale_points
from facetex.types.layout import face_scale
from facetex.texture.regions import can_segment
from facetex.types.options import ALIGNMENTS, TextureOptions, WarpOptions, from_keywords
from facetex.core.parallel import imap
from facetex.core.progress import track
from facetex.texture.magnitudes import SigmaSum, carried_magnitudes, face_box, face_mask, match_texture
from facetex.geometry.warp import Mesh, remap
from facetex.geometry.warp import densify as densify_points
from facetex.texture.wavelet import default_levels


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
            "an average needs one size", odd.path, hint="resize")
    return max(sizes, key=lambda s: (sizes[s], s[0] * s[1]))


def average(faces: Sequence[Face], *, align: str = "procrustes", resize: bool = False, texture: bool = False,
            texture_mask: str = "face", texture_channels: str = "luminance", texture_passes: int = 3,
            densify: int = 0, regions: bool = True, skip_bad: bool = False, workers: int | None = None,
            progress: bool = False, warn=None) -> Face:
    """The prototype of ``faces``: shape and colour (eq. 1-3), optionally texture (eq. 6-8).

    Parameters
    ----------
    faces : sequence of Face
        The members; all with the same template layout and, unless
        ``resize``, the same image size. Points are ``(x, y)`` pixels.
    align : {"procrustes", "two-point", "none"}
        How shapes are aligned before averaging (see :func:`facetex.geometry.alignment.mean_shape`);
        two-point aligns the layout's pupils.
    resize : bool
        Scale members of a different size to the most common size.
    texture : bool
        Texture-enhance the prototype (eq. 6-8): every subband rescaled so its
        smoothed magnitude equals the mean of the members' (each member warped
        into the prototype shape). See :mod:`facetex.texture` for the choices.
    texture_mask, texture_channels, texture_passes :
        The texture step's mask, signal and rounds
        (:class:`~facetex.types.options.TextureOptions`).
    densify : int
        Extra warp correspondences per template-line segment.
    workers : int, optional
        Threads for the per-face work (default: all CPUs).
    progress : bool
        Show a progress bar on a terminal.
    skip_bad : bool
        A member whose pixels cannot be used (unreadable or damaged image,
        changed size) is left out, reported through ``warn``, and the
        prototype is made again from the others (so its shape is not in the
        mean either). Otherwise the first such face raises :class:`FacetexError`.
    regions : bool
        Also record where the members have skin and hair and their mean
        colour there (:class:`facetex.texture.regions.RegionColours`, on the result's
        ``regions``; its PNG carries them), so that a transform can take the
        prototypes' difference class by class (default True; needs a layout
        with a ``face`` mask, otherwise nothing is recorded).

    warn : callable, optional
        ``warn(line)``: where a skipped member is reported.

    Returns
    -------
    Face
        ``image``: float32 RGB ``(height, width, 3)`` in [0, 1]; ``template``:
        the mean shape with the first member's lines.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = ft.read_faces([training_templates.path("demo/young.png"), training_templates.path("demo/old.png")])
    >>> proto = ft.average(faces, texture=True)
    >>> proto.size, proto.template.n_points, proto.regions is not None
    ((600, 600), 189, True)
    """
    faces = list(faces)
    check_compatible(faces)
    if align not in ALIGNMENTS:
        raise FacetexError(f"unknown alignment {align!r} (use {', '.join(ALIGNMENTS)})", param="align")
    topt = from_keywords(TextureOptions, dict(texture_mask=texture_mask, texture_channels=texture_channels,
                                             texture_passes=texture_passes))
    k = WarpOptions(densify=densify).densify
    size = common_size(faces, resize)
    shapes = np.stack([scale_points(f.points, f.size, size) for f in faces])
    pair = faces[0].require_layout("two-point alignment").require_pupils() if align == "two-point" else None
    mean = _align.mean_shape(shapes, align, pair)
    lines = faces[0].template.lines
    template = faces[0].template.with_points(mean)
    layout = faces[0].layout
    # With the face mask, texture is measured and restored only on the mask's box (beyond it the gain is 1).
    box = face_box(template, layout, size, default_levels(size)) if texture and topt.mask == "face" else None
    region_scale = None
    if regions and can_segment(layout):
        region_scale = rg.region_scale(mean, layout)
    frame = MemberFrame(mean, size, lines, k, texture, topt.channels, skip_bad, box, layout, region_scale)
    sums = summed_members(faces, frame, workers, progress)
    for _, problem in sums.bad:
        (warn or (lambda m: None))(f"skipped: {problem}")
    if sums.bad:
        bad = {i for i, _ in sums.bad}
        rest = [f for i, f in enumerate(faces) if i not in bad]
        if not rest:
            raise FacetexError("no usable faces left to average")
        return average(rest, align=align, resize=resize, texture=texture, texture_mask=texture_mask,
                       texture_channels=texture_channels, texture_passes=texture_passes, densify=densify,
                       workers=workers, progress=progress, skip_bad=True, warn=warn, regions=regions)
    total, member_sigma = sums.total(), sums.sigma
    total *= np.float32(1.0 / len(faces))
    if texture:
        mask = face_mask(template, size, layout, inside=True) if topt.mask == "face" else None
        if box is None:
            total = match_texture(total, member_sigma.mean(), mask=mask, channels=topt.channels, passes=topt.passes)
        else:
            x, y, w, h = box
            total[y:y + h, x:x + w] = match_texture(total[y:y + h, x:x + w], member_sigma.mean(),
                                                    mask=mask[y:y + h, x:x + w], channels=topt.channels,
                                                    passes=topt.passes)
    colours = None
    if sums.regions is not None:
        unit = face_scale((mean + 0.5) * region_scale - 0.5, layout)
        colours = sums.regions.result(region_scale, size, unit)
    return Face(template, total, layout=layout, regions=colours)


# --------------------------------------------------------------------------- the members' sums
#
# An average is a sum, so it is computed as a map-reduce: the members are cut
# into chunks of CHUNK (in input order), each chunk is summed member by member,
# and the chunks' sums are combined pairwise in a balanced tree whose shape
# depends only on the number of chunks (:func:`tree_sum`). The same grouping
# is used on one machine (streaming, a few members in flight) and on a Dask
# cluster (chunks on the workers), so the prototype is bit-identical however
# it is computed, and memory stays flat (log2(chunks) partial sums at most).

#: Members per partial sum.
CHUNK = 32


@dataclass
class MemberFrame:
    """What every chunk needs to warp and analyse its members: plain values, sent to a worker as they are."""

    shape: np.ndarray  # (n, 2) the prototype shape, (x, y) pixels
    size: tuple[int, int]  # (h, w)
    lines: list
    densify: int
    texture: bool
    channels: str
    skip_bad: bool
    box: tuple | None = None  # (x, y, w, h): where the texture is measured, see average()
    layout: object | None = None
    region_scale: float | None = None  # record the members' regions at this reduction (None: not at all)

    @functools.cached_property
    def mesh(self) -> Mesh:
        return Mesh(densify_points(self.shape, self.lines, self.densify), self.size)

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("mesh", None)  # rebuilt where it is used
        return state

    def warp(self, face: Face):
        """``(warped image, smoothed magnitudes or None, regions or None)`` of one member, or
        ``(None, its FacetexError, None)``."""
        try:
            if tuple(face.size) != tuple(self.size):
                face = resized(face, self.size)
            own = face.native_pixels()[:, :, :3]  # an 8-bit file stays uint8: resampled and summed as it is
            mapx, mapy = self.mesh.maps(self.mesh.source_vertices(densify_points(face.points, self.lines, self.densify)))
        except FacetexError as exc:
            if not self.skip_bad:
                raise
            return None, exc, None
        warped = remap(own, mapx, mapy)
        sigmas = None
        if self.texture:  # analysed in the member's own frame, then warped (see texture.warped_magnitudes)
            levels = default_levels(self.size)
            h, w = self.size
            x, y, bw, bh = self.box or (0, 0, w, h)
            # The member is analysed on its own face box: the prototype box's maps land inside it.
            own_box = face_box(face.template, face.layout, self.size, levels) if self.box else None
            sigmas = carried_magnitudes(own, mapx[y:y + bh, x:x + bw], mapy[y:y + bh, x:x + bw],
                                        channels=self.channels, levels=levels, box=own_box)
        region = None
        if self.region_scale is not None:  # its memberships and colours, carried into the prototype's frame
            probs, small, scale = rg.member_regions(own, face.points, self.layout)
            maps = rg.reduced_maps(mapx, mapy, self.region_scale, self.size, scale)
            region = (rg.warp_reduced(probs[:, :, :len(rg.CHANGED)], maps), rg.warp_reduced(small, maps))
        return warped, sigmas, region


@dataclass
class MemberSum:
    """The sum of some members' warped images (and smoothed magnitudes), and the members that failed.

    Float members (in [0, 1]) are summed in ``colour``, 8-bit members in
    ``colour8`` (float32, in 0-255 units, added without conversion);
    :meth:`total` is their sum in [0, 1] units.
    """

    colour: np.ndarray | None = None
    sigma: SigmaSum | None = None
    count: int = 0
    bad: list = field(default_factory=list)  # (index among all members, message)
    colour8: np.ndarray | None = None
    regions: rg.RegionSum | None = None

    def add(self, warped: np.ndarray, sigmas, region=None) -> None:
        if warped.dtype == np.uint8:
            if self.colour8 is None:
                self.colour8 = np.zeros(warped.shape, np.float32)
            cv2.accumulate(warped, self.colour8)
        else:
            self.colour = warped.copy() if self.colour is None else _iadd(self.colour, warped)
        if sigmas is not None:
            self.sigma = self.sigma or SigmaSum()
            self.sigma.add(sigmas)
        if region is not None:
            self.regions = self.regions or rg.RegionSum()
            self.regions.add(*region)
        self.count += 1

    def total(self) -> np.ndarray | None:
        """The members' colour sum, float32 ``(h, w, 3)`` in [0, 1] units (consumes the partial sums)."""
        if self.colour8 is None:
            return self.colour
        total = self.colour8
        total *= np.float32(1 / 255)
        if self.colour is not None:
            total += self.colour
        self.colour, self.colour8 = total, None
        return total

    def combine(self, other: "MemberSum") -> "MemberSum":
        """``self + other`` (in place on self; ``other`` is the later chunk)."""
        if other.colour8 is not None:
            self.colour8 = other.colour8 if self.colour8 is None else _iadd(self.colour8, other.colour8)
        if other.colour is not None:
            self.colour = other.colour if self.colour is None else _iadd(self.colour, other.colour)
        if other.sigma is not None:
            if self.sigma is None:
                self.sigma = other.sigma
            else:
                self.sigma.merge(other.sigma)
        if other.regions is not None:
            if self.regions is None:
                self.regions = other.regions
            else:
                self.regions.merge(other.regions)
        self.count += other.count
        self.bad += other.bad
        return self


def _iadd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a += b
    return a


def sum_chunk(start: int, faces: Sequence[Face], frame: MemberFrame, settings=None) -> MemberSum:
    """The :class:`MemberSum` of members ``start, start + 1, ...`` in order (the map step; runs on a worker,
    under the run's ``settings``)."""
    if settings is not None:
        from facetex.core.context import Context

        with Context(settings).active():
            return sum_chunk(start, faces, frame)
    out = MemberSum()
    for i, face in enumerate(faces, start):
        warped, sigmas, region = frame.warp(face)
        if warped is None:
            out.bad.append((i, str(sigmas)))
        else:
            out.add(warped, sigmas, region)
    return out


def combine_sums(a: MemberSum, b: MemberSum) -> MemberSum:
    """The reduce step: ``a + b`` (runs on a worker)."""
    return a.combine(b)


def tree_sum(parts, add):
    """Combine ``parts`` (in order) pairwise in a balanced tree: ``add(left, right)`` for each node.

    The tree's shape depends only on ``len(parts)``, so any ``add`` with the
    same arithmetic (in place here, a task on a cluster) gives identical bits.
    Consumes ``parts`` lazily, holding at most log2(n) + 1 partial results.
    """
    stack: list = []  # (height, value), heights strictly decreasing
    for part in parts:
        node = (0, part)
        while stack and stack[-1][0] == node[0]:
            h, left = stack.pop()
            node = (h + 1, add(left, node[1]))
        stack.append(node)
    if not stack:
        return None
    _, value = stack.pop()
    while stack:
        _, left = stack.pop()
        value = add(left, value)
    return value


def summed_members(faces: Sequence[Face], frame: MemberFrame, workers: int | None = None,
                   progress: bool = False) -> MemberSum:
    """The members' sum, by chunks (see above): on the Dask cluster of :func:`facetex.core.parallel.cluster`
    if one is set, else streamed on this machine's cores (``workers`` threads)."""
    from facetex.core.parallel import current_cluster

    faces = list(faces)
    starts = range(0, len(faces), CHUNK)
    client = current_cluster()
    if client is not None:
        from facetex.core.context import current

        settings = current().settings  # the run's pixel limit reaches the workers
        futures = [client.submit(sum_chunk, i, faces[i:i + CHUNK], frame, settings, pure=False) for i in starts]
        return tree_sum(futures, lambda a, b: client.submit(combine_sums, a, b, pure=False)).result()

    def local_chunks():
        results = track(imap(frame.warp, faces, workers), len(faces), "average", progress)
        for start in starts:
            part = MemberSum()
            for i in range(start, min(start + CHUNK, len(faces))):
                warped, sigmas, region = next(results)
                if warped is None:
                    part.bad.append((i, str(sigmas)))
                else:
                    part.add(warped, sigmas, region)
            yield part

    return tree_sum(local_chunks(), combine_sums)
