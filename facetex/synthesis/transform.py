"""Transforms: move a face along the difference between two prototypes (section 3, eq. 4-5).

Given a subject ``s`` and source/destination prototypes ``p1``, ``p2`` (say
young and old):

- both prototypes are fitted to the subject's shape by least-squares
  similarity (translation, rotation, scale), so only their *shape difference*
  remains;
- new shape (eq. 4): ``x' = x_s + shape * (fit(p2) - fit(p1))``;
- the subject, ``p1`` and ``p2`` are warped into ``x'`` (their texture
  magnitudes are measured in their own images and carried by the same warps);
- new colour (eq. 5): ``c' = c_s + colour * (c_p2 - c_p1)``;
- new texture (eq. 9): the subbands of ``c'`` rescaled towards the
  subject's smoothed magnitudes plus the prototypes' difference
  (``additive``, the default), times their ratio (``relative``), or towards
  the destination's (``absolute``), see :func:`transform`.

Amounts are independent reals: 0 = none, 1 = the full prototype difference,
2 = caricature, -1 = the reverse direction. The subject keeps its identity.
"""

from __future__ import annotations

import cv2
import numpy as np

from facetex.geometry import alignment as align
from facetex.core.errors import FacetexError
from facetex.types.face import Face, check_compatible
from facetex.types.layout import face_scale
from facetex.types.options import REGIONS, TextureOptions, WarpOptions, check_amount, from_keywords
from facetex.texture.regions import can_segment
from facetex.core.parallel import imap
from facetex.texture.magnitudes import HALF_OCTAVE, RATIO_SMOOTH, Sigmas, add_target, blend_target, carried_magnitudes, face_box, face_mask, half_octave_size, match_texture, shift_target
from facetex.texture.wavelet import default_levels
from facetex.geometry.warp import Mesh, border_anchors, densify, remap

#: A transformed shape whose points leave the image by more than this many
#: image sizes is refused (an amount far too large for these prototypes).
SHAPE_LIMIT = 1.0

#: Where a transform applies: ``"head"`` (default) confines every change to
#: the hull of all the template's points (face, ears, hair contour, neck) in
#: the subject's and the new shape, grown by ``HEAD_GROW`` and feathered over
#: ``HEAD_FEATHER`` inter-pupil distances; outside it the output is the
#: subject's own image. ``"all"``: the whole image (the paper's form).
HEAD_GROW = 0.08
HEAD_FEATHER = 0.17
#: Pixels of context kept around the head mask's support, so the wavelet
#: pyramid's borders stay away from the head (the coarsest filters span ~32 px).
HEAD_MARGIN = 48


def transformed_shape(subject: np.ndarray, source: np.ndarray, destination: np.ndarray,
                      amount: float = 1.0) -> np.ndarray:
    """The new shape of eq. 4: the subject's points moved by ``amount`` times the prototypes' difference.

    The prototypes are similarity-fitted to the subject first, so only their difference in shape
    moves it (not their position, size or rotation in their own images).

    Parameters
    ----------
    subject, source, destination : ndarray, shape (n, 2)
        Point sets, ``(x, y)`` pixels, each in its own image.
    amount : float, optional
        0 = the subject, 1 (default) = the full difference, -1 = the reverse.

    Returns
    -------
    ndarray, shape (n, 2)
        ``(x, y)`` pixels in the subject's image.

    Examples
    --------
    >>> import numpy as np
    >>> subject = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 10.0]])
    >>> source = subject * 3 + 100                             # the same shape, elsewhere and larger
    >>> transformed_shape(subject, source, source * 2).tolist() == subject.tolist()  # no change of shape
    True
    >>> destination = source + [[0, 0], [0, 0], [0, 6]]        # the third point lower
    >>> one = transformed_shape(subject, source, destination)
    >>> two = transformed_shape(subject, source, destination, amount=2)
    >>> bool(np.allclose(two - subject, 2 * (one - subject)))  # linear in the amount
    True
    """
    p1 = align.fit_onto(source, subject)
    p2 = align.fit_onto(destination, subject)
    return np.asarray(subject, dtype=np.float64) + amount * (p2 - p1)


def transform(subject: Face, source: Face | None = None, destination: Face | None = None, *,
              model=None, along=None, along_mode: str = "perceived", allow_outside_model: bool = False,
              shape: float = 1.0, colour: float = 1.0, texture: float = 1.0, texture_mode: str = "additive",
              texture_mask: str = "face", texture_channels: str = "luminance", texture_passes: int = 3,
              texture_levels: int = 0, texture_scales: str = "half-octaves", densify: int = 0,
              region: str = "head", regions: bool = True) -> Face:
    """Transform ``subject`` by the difference ``destination - source`` (eq. 4-5, 9), or along a face model.

    Parameters
    ----------
    subject, source, destination : Face
        The face to change and the two prototypes (each with its own image and
        points, ``(x, y)`` pixels); all with the same template layout.
    model : FaceModel, optional
        Instead of two prototypes: a face model with a stored direction, and ``along``
        (see :meth:`facetex.stats.model.FaceModel.transform`).
    along : str or (str, float), optional
        With ``model``: the change, ``"face_age=+15"`` or ``("face_age", 15)``; a two-level covariate
        may name its level (``"face_gender=male"``: the whole difference towards it).
    along_mode : {"perceived", "physical"}
        With ``model``: until the model's predictor sees the amount (default), or by the average
        difference between faces that far apart.
    allow_outside_model : bool
        With ``model``: transform a face far outside the model's faces anyway.
    shape, colour : float
        The shape amount (eq. 4) and colour amount (eq. 5): 0 = none, 1 = the full prototype difference,
        2 = caricature, -1 = the reverse direction.
    texture : float
        The texture amount (default 1). After the shape and colour transform, every
        subband of the result is rescaled towards a target smoothed magnitude
        (eq. 9) that moves this far: 0 = none, 1 = full, 0.5 = half-way (in
        magnitude for ``additive``, in log magnitude for the other modes),
        2 = exaggerated, -1 = the opposite direction.
    texture_mode : {"additive", "relative", "absolute"}
        ``"additive"`` (default): the target is the subject's own magnitude
        plus ``sigma_p2 - sigma_p1``: the subject keeps its texture and
        receives the group difference, as shape and colour do. ``"relative"``:
        the subject's magnitude times ``sigma_p2 / sigma_p1``. ``"absolute"``
        (eq. 9 as printed): the destination prototype's magnitude. Every
        magnitude is measured in its own image and carried into the new shape
        by that image's warp.
    texture_mask, texture_channels, texture_passes, texture_levels, texture_scales :
        How texture is analysed and rescaled (:class:`~facetex.types.options.TextureOptions`).
    densify : int
        Extra warp correspondences per template-line segment.
    region : {"head", "all"}
        ``"head"`` (default): the changes apply to the head only (see
        :data:`REGIONS`); the background, clothing and any hair beyond the
        template's hair contour stay the subject's own, pixel for pixel.
        ``"all"``: the whole image, as in the paper (the prototypes' blurred
        hair and clothing then add ghosts around the head).
    regions : bool
        With ``region="head"`` (default True): beyond the face proper, change
        skin by the prototypes' difference of skin, hair by their difference
        of hair, and the subject's backdrop and clothes not at all
        (:func:`colour_change`); False: the prototypes' difference at every
        pixel of the head region, whatever each image has there.

    Returns
    -------
    Face
        float32 RGB image of the subject's size (not clipped; writing clips
        to [0, 1]) and the new template.

    Examples
    --------
    >>> import facetex as ft
    >>> young, old = ft.shipped_prototype("young_textured"), ft.shipped_prototype("old_textured")
    >>> older = ft.transform(young, young, old)  # the young prototype by the young -> old difference
    >>> new_shape = ft.transformed_shape(young.points, young.points, old.points)  # eq. 4
    >>> older.size == young.size, bool(abs(older.points - new_shape).max() < 1e-9)
    (True, True)
    """
    topt = from_keywords(TextureOptions, dict(texture_mode=texture_mode, texture_mask=texture_mask,
                                             texture_channels=texture_channels, texture_passes=texture_passes,
                                             texture_levels=texture_levels, texture_scales=texture_scales))
    wopt = WarpOptions(densify=densify)
    if model is not None:
        if source is not None or destination is not None:
            raise FacetexError("give either two prototypes (source and destination) or a model with along, "
                               "not both", param="model")
        return _along_model(subject, model, along, along_mode, allow_outside_model, shape=shape, colour=colour,
                            texture=texture, texture_options=topt, warp_options=wopt, region=region)
    if source is None or destination is None:
        raise FacetexError("needs two prototypes (source and destination), or a model with along",
                           param="source" if source is None else "destination")
    check_compatible([subject, source, destination])
    shape = check_amount("shape", shape)
    new = transformed_shape(subject.points, source.points, destination.points, shape)
    return transform_into(subject, source, destination, new, colour=colour, texture=texture,
                          texture_options=topt, warp_options=wopt, region=region, regions=regions)


def parse_along(along) -> tuple[str, str | float]:
    """``"face_age=+15"`` or ``("face_age", 15)`` -> ``("face_age", 15.0)``; a level's name stays text
    (``"face_gender=male"``). :class:`FacetexError` naming ``along`` otherwise."""
    if isinstance(along, (tuple, list)) and len(along) == 2:
        covariate, value = along
    elif isinstance(along, str):
        covariate, sep, value = along.partition("=")
        if not sep:
            covariate = ""
    else:
        covariate, value = "", None
    if not covariate or value is None or (isinstance(value, str) and not value.strip()):
        raise FacetexError(f"wants COVARIATE=AMOUNT (e.g. face_age=+15), not {along!r}", param="along")
    try:
        return str(covariate), float(value)
    except (TypeError, ValueError):
        return str(covariate), str(value).strip()


def _along_model(subject, model, along, mode, allow_outside, **options) -> Face:
    if along is None:
        raise FacetexError("a transform with a model needs a direction, COVARIATE=AMOUNT "
                           "(e.g. face_age=+15)", param="along")
    if not hasattr(model, "transform"):  # a FaceModel (this layer does not read model files)
        raise FacetexError(f"must be a face model (facetex.FaceModel.load(path)), got {model!r}", param="model")
    covariate, amount = parse_along(along)
    amount = model.amount_of(covariate, amount)
    return model.transform(subject, covariate, amount, mode=mode, allow_outside=allow_outside, **options)


def transform_into(subject: Face, source: Face, destination: Face, new: np.ndarray, *, colour: float = 1.0,
                   texture: float = 1.0, texture_options: TextureOptions | None = None,
                   warp_options: WarpOptions | None = None, region: str = "head", regions: bool = True) -> Face:
    """:func:`transform` into a given new shape ``new`` ``(n, 2)`` (``(x, y)`` pixels of the subject's image).

    The engine of every verb that moves a face towards or away from others:
    :func:`transform` (eq. 4 gives the new shape), caricatures
    (:func:`facetex.synthesis.morph.caricature`) and :func:`facetex.synthesis.mirror.symmetrise`
    (the face and its mirror image as the two prototypes, the exactly
    symmetric shape as the new one). ``colour`` and ``texture`` are the
    amounts of ``destination - source``; the other parameters are
    :func:`transform`'s.
    """
    check_compatible([subject, source, destination])
    colour, texture = (check_amount(n, v) for n, v in (("colour", colour), ("texture", texture)))
    topt = texture_options or TextureOptions()
    frame = HeadFrame(subject, new, region, warp_options)
    # Warp only what the amounts use (decoding and warping run in parallel).
    need_p2 = colour != 0 or texture != 0
    need_p1 = colour != 0 or (texture != 0 and topt.uses_source)
    jobs = [(subject, True)] + [(destination, False)] * need_p2 + [(source, False)] * need_p1
    (c_s, maps_s), *rest = imap(lambda job: frame.warp(*job), jobs)
    c_p2, maps_p2 = rest.pop(0) if need_p2 else (None, None)
    c_p1, maps_p1 = rest.pop(0) if need_p1 else (None, None)
    out = c_s
    if colour != 0:  # c_s + b (c_p2 - c_p1), in place on one new array
        if regions and frame.alpha is not None and can_segment(subject.layout):
            out = colour_change(c_s, c_p1, c_p2, (subject, maps_s), (source, maps_p1), (destination, maps_p2),
                                frame.local_points, subject.layout)
        else:
            out = np.subtract(c_p2, c_p1)
        out *= np.float32(colour)
        out += c_s
    if texture != 0:
        faces = [(subject, maps_s, False), (destination, maps_p2, True)] + \
            [(source, maps_p1, True)] * topt.uses_source
        box = frame.texture_box(topt)
        sigmas = frame.magnitudes(faces, box, topt)
        roles = lambda s: (s[0], s[2] if len(s) > 2 else None, s[1])  # noqa: E731  (subject, source, destination)
        n = len(faces)
        tex = transform_texture(frame.crop(out, box), *roles(sigmas[:n]), frame.box_template(box),
                                amount=texture, options=topt, layout=subject.layout,
                                half=roles(sigmas[n:]) if len(sigmas) > n else None)
        out = frame.paste(out, tex, box, c_s)
    return subject.evolve(subject.template.with_points(new), frame.compose(out))


class HeadFrame:
    """Where a change of ``subject`` into the shape ``new`` (``(n, 2)``, ``(x, y)`` pixels) is worked out.

    With ``region="head"`` the work is done on the head's box only (nothing
    outside the head mask :func:`head_alpha` can change, so it is neither
    warped nor analysed) and the result is blended into the subject's own
    image by that mask; with ``"all"``, the whole image. One triangulation of
    the new shape, on the whole image's border anchors (so the box's
    triangles are exactly those of a whole-image transform), warps every
    image that takes part.
    """

    def __init__(self, subject: Face, new: np.ndarray, region: str = "head",
                 warp_options: WarpOptions | None = None):
        if region not in REGIONS:
            raise FacetexError(f"unknown transform region {region!r} (use {' or '.join(REGIONS)})")
        self.subject = subject
        self.new = np.asarray(new, np.float64)
        check_shape_in_image(self.new, subject.size, subject.path)
        self.k = (warp_options or WarpOptions()).densify
        self.lines = subject.template.lines
        size = subject.size
        x0, y0, (fh, fw) = 0, 0, size
        self.alpha = None
        if region == "head":
            xs = subject.points
            unit = face_scale(xs, subject.layout)  # the head region's length unit
            self.alpha, (x0, y0, fw, fh) = head_alpha(np.vstack([xs, self.new]), size, HEAD_GROW * unit,
                                                      HEAD_FEATHER * unit, margin=HEAD_MARGIN)
        self.x0, self.y0, self.shape = x0, y0, (fh, fw)
        self.offset = np.array([x0, y0], dtype=np.float64)
        self.local_points = self.new - self.offset
        self.mesh = Mesh(densify(self.local_points, self.lines, self.k), (fh, fw),
                         anchors=border_anchors(*size) - self.offset)

    def maps(self, points: np.ndarray, fade: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The maps (source ``(x, y)`` pixels of each pixel of the box) of the image whose points are
        ``points`` into the new shape; ``fade``: the subject's, whose displacement fades out with the head
        mask (the identity where it is 0)."""
        mapx, mapy = self.mesh.maps(self.mesh.source_vertices(densify(points, self.lines, self.k)))
        if fade and self.alpha is not None:
            fh, fw = self.shape
            gx, gy = np.meshgrid(np.arange(self.x0, self.x0 + fw, dtype=np.float32),
                                 np.arange(self.y0, self.y0 + fh, dtype=np.float32))
            mapx = gx + self.alpha * (mapx - gx)
            mapy = gy + self.alpha * (mapy - gy)
        return mapx, mapy

    def warp(self, face: Face, is_subject: bool) -> tuple[np.ndarray, tuple]:
        """``face`` warped into the new shape (the box), and its maps. ``is_subject`` by position, not
        identity: the subject may also be one of the faces it is moved towards."""
        maps = self.maps(face.points, fade=is_subject)
        return remap(face.pixels()[:, :, :3], *maps), maps

    def texture_box(self, options: TextureOptions) -> tuple[int, int, int, int]:
        """The part of the box ``(x, y, w, h)`` the texture step works on: with the face mask, the face's own
        (phase-aligned, with margin) box; elsewhere nothing changes."""
        fh, fw = self.shape
        if options.mask != "face":
            return 0, 0, fw, fh
        levels = default_levels(self.subject.size)
        return face_box(self.subject.template.with_points(self.local_points), self.subject.layout, (fh, fw), levels)

    @staticmethod
    def crop(a: np.ndarray | None, box) -> np.ndarray | None:
        x, y, w, h = box
        return None if a is None else a[y:y + h, x:x + w]

    def box_template(self, box):
        """The new shape in the texture box's pixels."""
        return self.subject.template.with_points(self.local_points - np.array(box[:2], np.float64))

    def magnitudes(self, faces, box, options: TextureOptions) -> list:
        """Each face's own smoothed magnitudes carried into the texture box (``faces``: ``(Face, maps,
        shared)``; a shared face is analysed once for every subject), then the same at half octaves if
        ``options`` holds them."""
        levels = default_levels(self.subject.size)
        half_levels = default_levels(half_octave_size(self.subject.size))

        def one(job):
            face, maps, shared, at_half = job
            # Analysed on the face's own box; the new shape's face mask maps into it, and beyond it the gain is 1.
            return carried_magnitudes(face.pixels(), self.crop(maps[0], box), self.crop(maps[1], box),
                                      channels=options.channels, levels=half_levels if at_half else levels,
                                      box=face_box(face.template, face.layout, face.size, levels),
                                      reuse=shared, half=at_half)

        jobs = [f + (False,) for f in faces] + [f + (True,) for f in faces] * (options.scales == "half-octaves")
        return list(imap(one, jobs))

    @staticmethod
    def paste(out: np.ndarray, part: np.ndarray, box, original: np.ndarray) -> np.ndarray:
        """``out`` with ``part`` in its ``box`` (a copy first if ``out`` is still ``original``)."""
        x, y, w, h = box
        out = out.copy() if out is original else out
        out[y:y + h, x:x + w] = part
        return out

    def compose(self, out: np.ndarray) -> np.ndarray:
        """The whole image: ``out`` (the box) blended into the subject's own image by the head mask."""
        if self.alpha is None:
            return out
        own = self.subject.pixels()[:, :, :3]
        whole = own.copy()
        fh, fw = self.shape
        box = own[self.y0:self.y0 + fh, self.x0:self.x0 + fw]
        blend = np.subtract(out, box)  # box + alpha (out - box): the subject where alpha is 0
        blend = cv2.multiply(blend, cv2.merge([self.alpha] * 3))  # no broadcasting: 7x faster, same bits
        blend += box
        whole[self.y0:self.y0 + fh, self.x0:self.x0 + fw] = blend
        return whole


#: Where the face proper ends for the colour step, inter-pupil distances inside the face outline:
#: deeper than ``INTERIOR[0] + INTERIOR[1] / 2`` the prototypes' pixel difference applies as it is
#: (the template aligns every image there), towards the outline their difference by class.
INTERIOR = (0.12, 0.1)


def colour_change(c_s: np.ndarray, c_p1: np.ndarray, c_p2: np.ndarray, subject, source, destination,
                  points: np.ndarray, layout) -> np.ndarray:
    """The colour step's change in the new shape, class by class (a new array ``(h, w, 3)``).

    ``c_s``, ``c_p1``, ``c_p2``: the subject and the two prototypes warped
    into the new shape (float32 RGB, the transform's frame); ``subject``,
    ``source`` and ``destination``: ``(Face, (mapx, mapy))``, each face with
    the full-resolution maps that warped it; ``points``: the new shape,
    ``(x, y)`` pixels of the frame.

    Inside the face proper (:data:`INTERIOR`), the prototypes' difference
    ``c_p2 - c_p1`` as eq. 5 has it. Beyond it, at each pixel,
    ``sum_r m_r (C_p2,r - C_p1,r)`` over the classes ``r`` a transform changes
    (skin, hair): ``m_r`` the subject's own membership there
    (:func:`facetex.texture.regions.segment`, at full resolution along its edges)
    and ``C_p,r`` the prototype's colour *of that class* there (its members'
    mean colour where they have it, :func:`facetex.texture.regions.prototype_colours`).
    So the backdrop and clothes do not change, a bald head gets the
    difference of skin (no hair), and hair the difference of hair.
    """
    from facetex.texture import regions as rg

    (sf, smaps), (p1, maps1), (p2, maps2) = subject, source, destination
    h_full, w_full = c_s.shape[:2]
    scale = rg.region_scale(points, layout)
    own = rg.segment(sf.pixels(), sf.points, layout)
    coef = rg.warp_reduced(own.coef, rg.reduced_maps(*smaps, scale, sf.size, own.scale))
    member = own.full(c_s, coef)  # (h, w, 2): the subject's skin and hair, along its own edges
    colours = []
    for face, maps in ((p1, maps1), (p2, maps2)):
        rc = rg.prototype_colours(face, layout)
        present = rc.weight.reshape(-1, len(rg.CHANGED)).max(axis=0) > 0.05
        colours.append((rg.warp_reduced(rc.colour, rg.reduced_maps(*maps, scale, face.size, rc.scale)), present))
    (col1, has1), (col2, has2) = colours
    diff = col2 - col1
    diff[:, :, ~(has1 & has2)] = 0  # a class one prototype lacks has no difference
    h, w = diff.shape[:2]
    full = lambda a: cv2.resize(np.ascontiguousarray(a), (w_full, h_full), interpolation=cv2.INTER_LINEAR)  # noqa
    small = np.zeros((h, w), np.uint8)
    p = (np.asarray(points, np.float64) + 0.5) * np.array([w / w_full, h / h_full]) - 0.5
    cv2.fillPoly(small, [np.rint(p[list(o)] * 16).astype(np.int32) for o in layout.masks["face"]], 1, shift=4)
    unit = face_scale(p, layout)
    depth = cv2.distanceTransform(small, cv2.DIST_L2, 3)
    interior = full(np.clip((depth - INTERIOR[0] * unit) / (INTERIOR[1] * unit) + 0.5, 0, 1).astype(np.float32))
    rim = 1 - interior
    three = lambda plane: cv2.merge([plane, plane, plane])  # noqa: E731  (OpenCV: no slow broadcasting)
    change = cv2.multiply(three(interior), np.subtract(c_p2, c_p1))
    for r in range(len(rg.CHANGED)):
        change += cv2.multiply(three(cv2.multiply(rim, np.ascontiguousarray(member[:, :, r]))), full(diff[:, :, r]))
    return change


def head_alpha(points: np.ndarray, size: tuple[int, int], grow: float, feather: float,
               margin: int = 0) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The head mask within its box: 1 within ``grow`` px of the hull of ``points``, 0 beyond ``grow + feather``.

    Returns the mask, float32 ``(bh, bw)``, and its box ``(x, y, bw, bh)`` in
    the image of ``size`` (h, w): the mask's support plus ``margin`` pixels,
    clipped to the image. Outside the box the mask is 0.
    """
    from facetex.geometry.masks import outlines_alpha

    from facetex.texture.wavelet import default_levels

    h, w = size
    pts = np.asarray(points, np.float64)
    reach = grow + feather + margin
    # The box starts on a multiple of 2^levels, so every pyramid level of the box keeps the
    # same samples as the whole image's would (its low-passes are subsampled at even indices).
    step = 2 ** default_levels(size)
    x0, y0 = (np.maximum(np.floor(pts.min(axis=0) - reach), 0).astype(int) // step) * step
    x1, y1 = np.minimum(np.ceil(pts.max(axis=0) + reach) + 1, [w, h]).astype(int)
    hull = cv2.convexHull(np.asarray(pts, np.float32), returnPoints=False).ravel()
    bw, bh = int(x1 - x0), int(y1 - y0)
    # A smooth ramp over `feather` px: computed at a quarter of the resolution, then interpolated.
    f = 4 if feather >= 16 else 1
    small = outlines_alpha((pts - [x0, y0] + 0.5) / f - 0.5, [hull], (-(-bh // f), -(-bw // f)), smooth=False,
                           expand=(grow + feather / 2) / f, feather=feather / f)
    alpha = small if f == 1 else np.clip(cv2.resize(small, (bw, bh), interpolation=cv2.INTER_LINEAR), 0, 1)
    if f > 1:  # exactly 0 and 1 where the low-resolution ramp is (interpolation leaves crumbs)
        alpha[alpha < 1e-3] = 0.0
        alpha[alpha > 1 - 1e-3] = 1.0
    return alpha, (int(x0), int(y0), bw, bh)


def check_shape_in_image(points: np.ndarray, size: tuple[int, int], path=None) -> None:
    """:class:`FacetexError` if a transformed shape ``(n, 2)`` leaves an image of ``size`` (h, w) far behind."""
    h, w = size
    lo, hi = points.min(axis=0), points.max(axis=0)
    if not np.isfinite(points).all() or lo[0] < -SHAPE_LIMIT * w or lo[1] < -SHAPE_LIMIT * h or \
            hi[0] > (1 + SHAPE_LIMIT) * w or hi[1] > (1 + SHAPE_LIMIT) * h:
        raise FacetexError("the transformed shape falls far outside the image (amount too large for "
                           "these prototypes?)", path)


def transform_texture(image: np.ndarray, subject: Sigmas, source: Sigmas | None, destination: Sigmas,
                      template, *, amount: float = 1.0, options: TextureOptions | None = None,
                      layout=None, half: tuple | None = None) -> np.ndarray:
    """The texture step of a transform (eq. 9), on an image already in the new shape.

    ``image`` is the shape-and-colour result (float32 RGB ``(h, w, 3)``);
    ``subject``, ``source`` and ``destination`` are the smoothed magnitudes
    (per level, ``(sigma_x, sigma_y)`` of ``image``'s size) of the subject and
    the two prototypes in the same shape (``source`` is unused, and may be
    None, in absolute mode): each analysed in its own image and carried by
    its warp (:func:`facetex.texture.magnitudes.warped_magnitudes`), so interpolation
    blur does not bias them. ``template`` is the new shape (``(x, y)``
    pixels) and ``layout`` its layout, used for the face mask.

    The targets start from the *subject's own* smoothed magnitudes
    ``sigma_s``, not from ``image``'s: with textured prototypes the colour
    step ``c_s + b (c_p2 - c_p1)`` also adds the two prototypes' unaligned
    fine texture (on the London set it raises the finest-level magnitude
    inside the face by ~80 %), which the texture step must not compound.

    - additive (default): ``sigma_t = max(sigma_s + a (sigma_p2 - sigma_p1), 0)``,
      the analogue of eq. 4 and 5 in the magnitudes themselves
      (:func:`facetex.texture.magnitudes.add_target`);
    - relative, in log magnitude ``u = log(sigma + EPS)``:
      ``u_t = u_s + a (u_p2 - u_p1)``, the same in log magnitude;
    - absolute: ``u_t = (1 - a) u_s + a u_p2`` (``a = 1``: eq. 9, the target
      is the destination's magnitude exactly).

    In additive and relative mode the two prototypes' magnitudes are smoothed
    over ``RATIO_SMOOTH`` pixels first (see :mod:`facetex.texture`).

    The rescaling ends with the mean step (:func:`facetex.texture.magnitudes.match_texture`
    with ``means=True``): each subband's mean log magnitude inside the face
    lands on its target's.

    ``half``: the same three magnitudes at half octaves (``(subject, source,
    destination)``, :func:`facetex.texture.magnitudes.carried_magnitudes` with
    ``half=True``); their targets, set the same way, hold the texture between
    the octaves too.
    """
    opt = options or TextureOptions()

    def targets(subject, source, destination, smooth):
        levels = len(subject)
        sigmas = [subject, destination] + ([source] if opt.uses_source else [])
        if opt.levels:  # only the finest levels: the coarser ones keep the colour step's structure
            sigmas = [s[:opt.levels] for s in sigmas]
        if opt.mode == "absolute":
            target = blend_target(sigmas[0], sigmas[1], amount)
        elif opt.mode == "relative":
            target = shift_target(sigmas[0], sigmas[1], sigmas[2], amount, smooth)
        else:
            target = add_target(sigmas[0], sigmas[1], sigmas[2], amount, smooth)
        return target + [None] * (levels - len(target))

    m = face_mask(template, image.shape[:2], layout) if opt.mask == "face" else None
    return match_texture(image, targets(subject, source, destination, RATIO_SMOOTH), mask=m, channels=opt.channels,
                         passes=opt.passes, means=True,
                         half_target=None if half is None else targets(*half, RATIO_SMOOTH / HALF_OCTAVE))
