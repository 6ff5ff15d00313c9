"""Texture: smoothed wavelet magnitudes and the subband rescaling of eq. 6-9.

Blending faces whose wrinkles and stubble do not line up shrinks the
amplitude of those edges. The paper restores it per subband ``w`` (every
level, both orientations) through the *smoothed magnitude*
``sigma_w = h_x * h_y * |w|`` (eq. 6, :func:`facetex.texture.wavelet.smoothed_magnitude`):

- prototype (eq. 7-8): ``v = w_bar * mean_i(sigma_i) / sigma_w_bar``;
- transform (eq. 9): ``w'' = w' * sigma_p2 / sigma'``. Beside eq. 9 as printed
  (:func:`blend_target`), targets that keep the subject's own magnitudes and
  add the prototypes' difference (:func:`add_target`, the default) or
  multiply by their ratio (:func:`shift_target`); ``facetex.transform``
  chooses between them.

Decisions (documented choices where the paper is silent):

- **Channel.** Texture is analysed and rescaled in *luminance*
  ``Y = 0.299 R + 0.587 G + 0.114 B``; the change in ``Y`` is added to all
  three channels, so chroma is untouched. Wrinkles and stubble are luminance
  structure; rescaling R, G, B separately (``channels="rgb"``, also offered)
  costs three times as much and can tint edges.
- **Levels.** :func:`facetex.texture.wavelet.default_levels`: every level at least
  64 px on its short side (5 levels at 1350 px, 4 at 600 px). The low-pass
  residual is never changed.
- **Guard.** ``gain = (target + EPS) / (sigma + EPS)`` with ``EPS = 1e-4``
  (images in [0, 1]; an 8-bit step is 0.0039), clipped to
  ``[1 / MAX_GAIN, MAX_GAIN]``. Where both magnitudes vanish the gain is 1
  (constant images stay constant, no NaN); where only ``sigma`` does, rounding
  noise is not amplified without bound; and the fixed point is exactly
  ``sigma = target`` (``target / (sigma + EPS)`` would stop about 8 % short of
  the London set's typical fine-scale magnitude, about 0.0012).
- **Passes.** The pyramid is redundant, so one rescaling, collapsed and
  re-analysed, lands short of the target. :func:`match_texture` repeats
  analyse -> rescale -> collapse ``PASSES`` times (3: on the prototype of the
  23 youngest London faces, the mean smoothed magnitude inside the face at
  the three finest levels is 81-104 % of the members' after one pass and
  101-104 % after three). The log gain is smoothed first
  (:data:`GAIN_SMOOTH`), which keeps the passes from drifting.
- **Half octaves** (transforms). The pyramid's levels are an octave apart,
  and holding each at its target does not hold the energy between them: a
  transform's colour step leaves some there (in rejuvenation, the old
  prototype's structure subtracted from a subject whose own lies elsewhere).
  So after its passes a transform's texture step resamples the result half
  an octave down (by 1/sqrt 2), rescales that pyramid's levels towards
  targets measured the same way, and adds the change back at full
  resolution (``match_texture(..., half_target=...)``,
  :func:`carried_magnitudes` with ``half=True``).
- **Mean step** (transforms). A transform's colour step hands the texture
  step magnitudes far above its targets (0.2-0.6 in log inside the face on
  London faces, against a group difference of about 0.2). The passes' local
  gains stall with 5-10 % of that excess left at every level, whichever way
  the transform goes: older in both directions. One more round with a
  single gain per subband (:func:`mean_gain`, ``match_texture(...,
  means=True)``) puts each subband's mean log magnitude inside the mask on
  its target's; the local pattern stays the passes'. Prototypes start near
  their targets and do not use it.
- **Mask.** By default the rescaling is confined to the face
  (:func:`face_mask`: the hull of the template without the layout's
  ``not_face`` points, the hair contour and neck, feathered). Hair is not delineated, so around the face the members'
  strands fall in different places and rescaling turns their blur into
  stringy ghosts; inside the face, where points constrain the alignment,
  the texture is what the method is for. ``mask=None`` processes everything.
"""

from __future__ import annotations

import cv2
import numpy as np

from facetex.texture import wavelet
from facetex.types.layout import Layout, face_scale
from facetex.geometry.masks import distance_to_zero
from facetex.core.context import current
from facetex.core.parallel import imap
from facetex.types.template import Template
from facetex.geometry.warp import remap

EPS = 1e-4
MAX_GAIN = 8.0
PASSES = 3
#: The resampling factor of the half-octave stage, and its analyse -> rescale -> collapse rounds.
HALF_OCTAVE = float(np.sqrt(2.0))
HALF_PASSES = 2
LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)

Sigmas = list  # list of (sigma_x, sigma_y) per level, finest first


def luminance(image: np.ndarray) -> np.ndarray:
    """``Y = 0.299 R + 0.587 G + 0.114 B`` of float RGB ``(h, w, 3)`` -> ``(h, w)`` float32."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        return img
    y = cv2.transform(img, LUMA[None, :])  # one output channel: OpenCV drops the axis
    return y if y.ndim == 2 else y[:, :, 0]


def texture_signal(image: np.ndarray, channels: str = "luminance") -> np.ndarray:
    """The array whose texture is analysed: luminance ``(h, w)`` or the RGB image itself."""
    if channels == "luminance":
        return luminance(image)
    if channels == "rgb":
        return np.asarray(image, dtype=np.float32)
    raise ValueError(f"unknown texture channels {channels!r} (use luminance or rgb)")


def _with_signal(image: np.ndarray, before: np.ndarray, after: np.ndarray, channels: str) -> np.ndarray:
    """Put a processed texture signal back into the RGB image."""
    if channels == "rgb":
        return after
    change = np.subtract(after, before, out=after if after is not before else None)
    return cv2.add(image, cv2.merge([change, change, change]))  # no broadcasting (7x faster, same sums)


def smoothed_magnitudes(signal: np.ndarray, levels: int | None = None) -> Sigmas:
    """Eq. 6 for every subband of the pyramid of ``signal``: ``[(sigma_x, sigma_y), ...]``."""
    return wavelet.smoothed_magnitudes(wavelet.build(signal, levels))


def half_octave_size(shape: tuple[int, ...]) -> tuple[int, int]:
    """``(h, w)`` of an image of ``shape`` resampled half an octave down (by 1/sqrt 2)."""
    return max(1, round(shape[0] / HALF_OCTAVE)), max(1, round(shape[1] / HALF_OCTAVE))


def half_octave(image: np.ndarray) -> np.ndarray:
    """``image`` (``(h, w)`` or ``(h, w, c)``) resampled half an octave down, by area averaging.

    Examples
    --------
    >>> half_octave(np.ones((100, 60), np.float32)).shape
    (71, 42)
    """
    h, w = half_octave_size(image.shape)
    return cv2.resize(np.ascontiguousarray(image), (w, h), interpolation=cv2.INTER_AREA)


def warped_magnitudes(sigmas: Sigmas, mapx: np.ndarray, mapy: np.ndarray) -> Sigmas:
    """Smoothed magnitudes analysed in an image's own frame, carried through a warp.

    Parameters
    ----------
    sigmas : list of (sigma_x, sigma_y)
        :func:`smoothed_magnitudes` of the unwarped image, finest level first
        (each ``(h_k, w_k)`` or planar ``(c, h_k, w_k)``).
    mapx, mapy : ndarray, shape (H, W), float32
        The warp's full-resolution maps (:meth:`facetex.geometry.warp.Mesh.maps`): the
        source position, ``(x, y)`` pixels, of every output pixel.

    Returns
    -------
    list of (sigma_x, sigma_y)
        The magnitudes in the warp's frame. Sample ``i`` of level ``k`` sits at
        full-resolution pixel ``2**k * i`` (only the low-pass is subsampled, at
        even indices), so level ``k`` is resampled at ``map[::2**k, ::2**k] / 2**k``.

    Why: interpolating the *image* blurs its finest subbands by an amount that
    depends on the sub-pixel offset (bilinear at half a pixel removes a third
    of the finest level's magnitude), so magnitudes measured after a warp are
    biased low, and differently for every warp. The magnitude fields are
    smooth, so interpolating them instead loses nothing. The warp's local
    stretch is not undone: a face drawn 10 % larger keeps its own level of
    detail per level (a small effect for faces of similar size). Orientations
    are not rotated either (faces are upright within a few degrees).

    Examples
    --------
    >>> import numpy as np
    >>> sig = smoothed_magnitudes(np.random.default_rng(0).random((64, 64), dtype=np.float32), 2)
    >>> gy, gx = np.mgrid[0:64, 0:64].astype(np.float32)
    >>> moved = warped_magnitudes(sig, gx, gy)  # the identity warp
    >>> bool(np.allclose(moved[1][0], sig[1][0]))
    True
    """
    out = []
    for k, pair in enumerate(sigmas):
        f = 2 ** k
        mx = np.ascontiguousarray(mapx[::f, ::f]) * np.float32(1 / f) if f > 1 else np.ascontiguousarray(mapx)
        my = np.ascontiguousarray(mapy[::f, ::f]) * np.float32(1 / f) if f > 1 else np.ascontiguousarray(mapy)
        out.append(tuple(_remap_field(s, mx, my) for s in pair))
    return out


def carried_magnitudes(image: np.ndarray, mapx: np.ndarray, mapy: np.ndarray, *, channels: str = "luminance",
                       levels: int, box: tuple[int, int, int, int] | None = None, reuse: bool = False,
                       half: bool = False) -> Sigmas:
    """The smoothed magnitudes of ``image`` (its own frame) carried through the warp ``(mapx, mapy)``
    (source ``(x, y)`` pixels of ``image``): what every texture target uses in place of the magnitudes
    of the warped image (see :func:`warped_magnitudes`).

    ``box`` ``(x, y, w, h)``: analyse only that part of ``image`` (where the maps land; beyond it
    they see its edge); ``reuse``: see :func:`own_magnitudes`. ``half``: the half-octave magnitudes
    instead: the box resampled by 1/sqrt 2 (:func:`half_octave`) is analysed with ``levels``
    levels, and carried onto the warp's output grid resampled the same way
    (:func:`half_octave_size` of the maps' shape).
    """
    x, y = (0, 0) if box is None else box[:2]
    box = (0, 0, image.shape[1], image.shape[0]) if box is None else box
    own = own_magnitudes(image, box, channels=channels, levels=levels, reuse=reuse, half=half)
    if x or y:
        mapx, mapy = mapx - np.float32(x), mapy - np.float32(y)
    if half:
        # The maps taken at the centres of the output's half-octave pixels, in the own box's
        # half-octave pixels (each side resampled by its own exact factor).
        h, w = half_octave_size(mapx.shape)
        bw, bh = box[2:]
        sh, sw = half_octave_size((bh, bw))
        mapx, mapy = (cv2.resize(m, (w, h), interpolation=cv2.INTER_LINEAR) for m in (mapx, mapy))
        mapx = (mapx + np.float32(0.5)) * np.float32(sw / bw) - np.float32(0.5)
        mapy = (mapy + np.float32(0.5)) * np.float32(sh / bh) - np.float32(0.5)
    return warped_magnitudes(own, mapx, mapy)


def own_magnitudes(image: np.ndarray, box: tuple[int, int, int, int], *, channels: str = "luminance",
                   levels: int, reuse: bool = False, half: bool = False) -> Sigmas:
    """:func:`smoothed_magnitudes` of ``image[y:y + h, x:x + w]`` for ``box = (x, y, w, h)``.

    ``image`` is float32 RGB ``(H, W, 3)`` in [0, 1], or uint8 (0-255, as an
    average's members are read); ``x`` and ``y`` should be multiples of
    ``2**levels``, so every level keeps the whole image's samples. With
    ``reuse``, a read-only image (a prototype decoded once and shared by
    every item of a job, see :func:`facetex.io.images.read_image_cached`) is
    analysed once: the run keeps the last few (:attr:`Context.analyses
    <facetex.core.context.Context>`). ``half``: of that part resampled half an octave
    down (:func:`half_octave`).
    """
    key = (id(image), tuple(int(v) for v in box), channels, int(levels), bool(half))
    shared = reuse and not image.flags.writeable
    cache = current().analyses
    if shared:
        hit = cache.get(key)
        if hit is not None and hit[0]() is image:
            return hit[1]
    x, y, w, h = box
    part = image[y:y + h, x:x + w, :3]
    if part.dtype == np.uint8:
        part = np.multiply(part, np.float32(1 / 255), dtype=np.float32)
    if half:
        part = half_octave(part)
    sigmas = smoothed_magnitudes(texture_signal(part, channels), levels)
    if shared:
        import weakref

        cache.put(key, (weakref.ref(image), sigmas))
    return sigmas


def _remap_field(s: np.ndarray, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    if s.ndim == 3:  # planar channels
        return np.stack([_remap_field(p, mx, my) for p in s])
    return remap(s, mx, my)


def face_mask(template: Template, shape: tuple[int, int], layout: Layout | None = None,
              feather: float | None = None, inside: bool = False) -> np.ndarray:
    """A feathered mask of the face, float32 ``(h, w)`` in [0, 1].

    The filled convex hull of the template's points (``(x, y)`` pixels),
    leaving out the ``layout``'s ``not_face`` points (hair contour, neck),
    blurred with a Gaussian of ``feather`` pixels (default
    :func:`feather_width`): 0.5 on the hull, reaching two feather widths
    beyond it. ``inside``: the hull is first moved in by two feather widths,
    so the mask is a few per cent on the hull and falls away beyond it (what
    a prototype restores, see :func:`facetex.synthesis.prototype.average`).

    Examples
    --------
    >>> import numpy as np
    >>> from facetex.types.template import Template
    >>> square = Template(np.array([[20, 20], [80, 20], [80, 80], [20, 80]], float))
    >>> outer, inner = face_mask(square, (100, 100), feather=5), face_mask(square, (100, 100), feather=5, inside=True)
    >>> round(float(outer[50, 20]), 1), float(inner[50, 20]) < 0.05, round(float(inner[50, 50]), 2)
    (0.5, True, 1.0)
    """
    pts = template.points
    keep = layout.face_points() if layout is not None else np.arange(len(pts))
    hull = cv2.convexHull(np.rint(pts[keep] * 16).astype(np.int32))
    mask = np.zeros(shape, np.float32)
    cv2.fillConvexPoly(mask, hull, 1.0, lineType=cv2.LINE_AA, shift=4)
    if feather is None:
        feather = feather_width(pts, layout, shape)
    if inside and feather > 0:
        # The distance from the hull's edge, inwards, on the hull's box only (its margin is outside
        # the hull; where the box meets the image border, as over the whole image, that is no edge):
        # 2 sigma in, a Gaussian edge has fallen to 2 %.
        x, y, w, h = cv2.boundingRect(hull >> 4)
        x0, y0 = max(x - 2, 0), max(y - 2, 0)
        part = (mask[y0:max(y + h + 3, 0), x0:max(x + w + 3, 0)] > 0.5).astype(np.uint8)
        mask = np.zeros_like(mask)
        if part.size:
            depth = distance_to_zero(part)  # the same on any thread count, so prototypes are reproducible
            mask[y0:y0 + part.shape[0], x0:x0 + part.shape[1]] = np.clip(depth - np.float32(2 * feather - 0.5), 0, 1)
    if feather > 0:
        mask = np.clip(_smooth(mask, feather), 0.0, 1.0)
    return mask


#: Pixels beyond the face mask's reach that texture work keeps, so the pyramid's borders stay away
#: from the face (the coarsest filters span ~32 px).
BOX_MARGIN = 48


def face_box(template: Template, layout: Layout | None, size: tuple[int, int],
             levels: int) -> tuple[int, int, int, int]:
    """The box ``(x, y, w, h)`` outside which :func:`face_mask` is 0: the face points' extent (``(x, y)``
    pixels) grown by three feather widths and :data:`BOX_MARGIN`, starting on multiples of ``2**levels`` (so
    the box's pyramid keeps the whole image's samples), clipped to ``size`` (h, w).

    Texture work with the face mask is done on this box only: beyond it the gain is 1.
    """
    h, w = size
    pts = template.points[layout.face_points()] if layout is not None else template.points
    reach = 3 * feather_width(template.points, layout, size) + BOX_MARGIN
    step = 2 ** levels
    x0, y0 = (np.maximum(np.floor(pts.min(axis=0) - reach), 0).astype(int) // step) * step
    x1, y1 = np.minimum(np.ceil(pts.max(axis=0) + reach) + 1, [w, h]).astype(int)
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)


def feather_width(points: np.ndarray, layout: Layout | None, shape: tuple[int, int]) -> float:
    """Default feather of the face mask, pixels: a tenth of :func:`~facetex.types.layout.face_scale`
    (the inter-pupil distance), or 2 % of the image for a single point."""
    unit = face_scale(points, layout)
    return 0.1 * unit if unit > 0 else 0.02 * max(shape)


def _mask_at(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``mask`` resampled (area average) to a subband's ``(h, w)``."""
    h, w = shape[-2:]
    return mask if (h, w) == mask.shape else cv2.resize(mask, (w, h), interpolation=cv2.INTER_AREA)


#: Width (Gaussian sigma, pixels of each level) over which the log gain is smoothed before it is
#: applied. A gain that changes from pixel to pixel modulates the subband with detail the redundant
#: pyramid cannot hold, so re-analysis lands off target, and repeated passes drift upwards (a matched
#: transform read older than asked whichever way it went). Smoothed over 2 px, a null transform (two
#: halves of one group, there and back) reads +0.8 y older instead of +1.5 y, and rejuvenation
#: reaches 0.79 of the age difference instead of 0.71, ageing 0.94 (octaves only, read by the ridge
#: proxy of ``studies/perceived_age.py``). 1, 3 or 4 px did no better.
GAIN_SMOOTH = 2.0


def gain(sigma: np.ndarray, target: np.ndarray, mask: np.ndarray | None = None,
         smooth: float | None = None) -> np.ndarray:
    """The guarded rescaling factor ``target / sigma`` (see the module notes), its log smoothed over
    ``smooth`` pixels (default :data:`GAIN_SMOOTH`), masked. Where ``sigma == target`` the gain is exactly 1."""
    if smooth is None:  # read at call time, so a benchmark can vary the module's width
        smooth = GAIN_SMOOTH
    e = sigma.dtype.type(EPS)
    g = target + e
    g /= sigma + e
    np.clip(g, sigma.dtype.type(1 / MAX_GAIN), sigma.dtype.type(MAX_GAIN), out=g)
    if smooth > 0:
        for plane in (g if g.ndim == 3 else [g]):  # planar channels: each on its own
            cv2.log(plane, dst=plane)
            cv2.GaussianBlur(plane, (0, 0), smooth, dst=plane, borderType=cv2.BORDER_REFLECT_101)
            cv2.exp(plane, dst=plane)
    if mask is not None:  # 1 + m (g - 1)
        g -= 1
        g *= mask
        g += 1
    return g


def mean_gain(sigma: np.ndarray, target: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """One gain per subband plane that puts its mean log magnitude on the target's (see :func:`match_texture`).

    The mean of ``log((sigma + EPS) / (target + EPS))`` is taken where ``mask > 0.5`` (everywhere without a
    mask), per channel for planar ``(c, h, w)`` bands; the gain ``exp(-mean)`` is clipped to
    ``[1 / MAX_GAIN, MAX_GAIN]`` and applied as ``1 + mask (gain - 1)``, like :func:`gain`. Shape: ``sigma``'s,
    or ``(c, 1, 1)`` / ``(1, 1)`` without a mask.

    >>> s = np.full((4, 4), 0.02, np.float32)
    >>> float(mean_gain(s, s / 2).max())  # doctest: +ELLIPSIS
    0.50...
    """
    e = sigma.dtype.type(EPS)
    err = np.log(sigma + e) - np.log(target + e)
    inside = np.ones(sigma.shape[-2:], bool) if mask is None else mask > 0.5
    n = max(int(inside.sum()), 1)
    mean = (err * inside).sum(axis=(-2, -1), keepdims=True) / n
    g = np.clip(np.exp(-mean), 1 / MAX_GAIN, MAX_GAIN).astype(sigma.dtype)
    return g if mask is None else 1 + mask * (g - 1)


def match_texture(image: np.ndarray, target: Sigmas, *, mask: np.ndarray | None = None,
                  channels: str = "luminance", passes: int = PASSES,
                  half_target: Sigmas | None = None, means: bool = False) -> np.ndarray:
    """Rescale the subbands of ``image`` until their smoothed magnitudes reach ``target``.

    Parameters
    ----------
    image : ndarray, shape (h, w, 3), float32 RGB
        The image to change (a blended prototype, a transformed face).
    target : list of (sigma_x, sigma_y)
        The smoothed magnitudes to reach, per level, as
        :func:`smoothed_magnitudes` returns them (its level count is used);
        a level given as None is left as it is.
    mask : ndarray, shape (h, w), optional
        Where to apply the change (1 = fully, 0 = not); see :func:`face_mask`.
    channels : {"luminance", "rgb"}
    passes : int
        Analyse -> rescale -> collapse rounds.
    half_target : list of (sigma_x, sigma_y), optional
        Targets for the image resampled half an octave down
        (:func:`half_octave`, level 0 of shape :func:`half_octave_size`):
        after the passes, the resampled result is matched to them
        (``HALF_PASSES`` rounds) and the change, resampled back, is added.
        This holds the energy between the octaves (see the module notes).
    means : bool
        After the passes, one more round with a single gain per subband
        (:func:`mean_gain`): its mean log magnitude inside the mask lands on
        the target's. The passes' local gains stall above the target when
        they start far above it (a transform's colour step: see the module
        notes); a uniform gain does not. Also applied at the half octaves.

    Returns
    -------
    ndarray, shape (h, w, 3), float32
    """
    signal = texture_signal(image, channels)
    start = signal
    levels = len(target)
    def rescale(job) -> None:
        band, t, m = job
        band *= gain(wavelet.smoothed_magnitude(band), t, m if band.ndim == 2 or m is None else m[None])

    def level_mean(job) -> None:
        band, t, m = job
        band *= mean_gain(wavelet.smoothed_magnitude(band), t, m if band.ndim == 2 or m is None else m[None])

    masks = [None if mask is None or t is None else _mask_at(mask, t[0].shape) for t in target]  # same every pass
    for _ in range(passes):
        pyr = wavelet.build(signal, levels)
        jobs = [(band, t, m) for (gx, gy), pair, m in zip(pyr.bands, target, masks) if pair is not None
                for band, t in zip((gx, gy), pair)]
        for _ in imap(rescale, jobs):  # the subbands are independent
            pass
        signal = wavelet.collapse(pyr)
    if means:
        pyr = wavelet.build(signal, levels)
        jobs = [(band, t, m) for (gx, gy), pair, m in zip(pyr.bands, target, masks) if pair is not None
                for band, t in zip((gx, gy), pair)]
        for _ in imap(level_mean, jobs):
            pass
        signal = wavelet.collapse(pyr)
    out = _with_signal(np.asarray(image, np.float32), start, signal, channels)
    if half_target is not None:
        small = half_octave(out)
        moved = match_texture(small, half_target, mask=None if mask is None else half_octave(mask),
                              channels=channels, passes=HALF_PASSES, means=means)
        moved -= small
        out += cv2.resize(moved, (out.shape[1], out.shape[0]), interpolation=cv2.INTER_CUBIC)
    return out


#: Width (Gaussian sigma, in full-resolution pixels: ``RATIO_SMOOTH / 2**k``
#: at level ``k``) over which a transform smooths the prototypes' magnitudes
#: before their ratio (relative) or difference (additive). A pixel-by-pixel
#: ratio of two noisy magnitude maps is biased upwards (the mean of a ratio
#: exceeds the ratio of the means): on London faces it overshot its target
#: by 20 %; smoothed over 8 px it lands within 2 %. The width is fixed in
#: the image, not per level: at 8 pixels *of each level* the coarse levels'
#: ratios were blurred over 64-128 px, which lost where the prototypes
#: differ, and the transform delivered 0.72 of the age difference in ageing
#: and 0.52 in rejuvenation (0.96 and 0.77 at 8 image pixels;
#: ``studies/perceived_age.py``). A difference is not biased so; for
#: ``additive`` 8 px measured closest to the full difference (README).
RATIO_SMOOTH = 8.0


def _smooth(s: np.ndarray, width: float) -> np.ndarray:
    """Gaussian smoothing of ``width`` pixels, computed at a quarter of the resolution.

    The result only feeds a slowly varying ratio; blurring the reduced map
    and interpolating back is 6x faster and within 0.1 % on average (3 % at
    worst) of the full-resolution blur.
    """
    if width <= 0:
        return s
    h, w = s.shape[-2:]
    f = max(1, int(width // 2))
    if s.ndim == 3:
        return np.stack([_smooth(p, width) for p in s])
    small = cv2.resize(s, (-(-w // f), -(-h // f)), interpolation=cv2.INTER_AREA) if f > 1 else s
    small = cv2.GaussianBlur(small, (0, 0), width / f, borderType=cv2.BORDER_REFLECT_101)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR) if f > 1 else small


def _log(s: np.ndarray) -> np.ndarray:
    return np.log(s + np.float32(EPS))


def _unlog(u: np.ndarray, dtype) -> np.ndarray:
    return np.maximum(np.exp(u) - np.float32(EPS), 0).astype(dtype, copy=False)


def blend_target(current: Sigmas, toward: Sigmas, amount: float) -> Sigmas:
    """Absolute target (eq. 9): ``log`` magnitude moved ``amount`` of the way to ``toward``.

    With ``u = log(sigma + EPS)``: ``u_t = (1 - a) u_current + a u_toward``,
    so ``a = 1`` gives ``toward`` exactly, ``a = 0`` ``current``.
    """
    if amount == 1:
        return [tuple(t.astype(c.dtype, copy=True) for c, t in zip(cur, tw)) for cur, tw in zip(current, toward)]
    a = np.float32(amount)
    return [tuple(_unlog((1 - a) * _log(c) + a * _log(t), c.dtype) for c, t in zip(cur, tw))
            for cur, tw in zip(current, toward)]


def _with_prototypes(current: Sigmas, plus: Sigmas, minus: Sigmas, smooth: float, combine) -> Sigmas:
    """``combine(sigma, plus, minus)`` per subband, the two prototypes' magnitudes smoothed first.

    The smoothing is ``smooth / 2**k`` pixels at level ``k`` (``smooth``
    full-resolution pixels at every level, the finest being level 0).
    ``combine`` must not write into its ``plus`` and ``minus`` arguments.
    """
    return [tuple(combine(c, _smooth(p, smooth / 2 ** k), _smooth(m, smooth / 2 ** k)) for c, p, m in zip(*pairs))
            for k, pairs in enumerate(zip(current, plus, minus))]


def shift_target(current: Sigmas, numerator: Sigmas, denominator: Sigmas, amount: float,
                 smooth: float = RATIO_SMOOTH) -> Sigmas:
    """Relative target: ``log`` magnitude shifted by ``amount`` times a log ratio, as eq. 4-5 shift.

    ``u_t = u_current + a (u_num - u_den)``, ``u = log(sigma + EPS)``, with
    ``numerator`` and ``denominator`` smoothed over ``smooth`` full-resolution
    pixels first (``smooth / 2**k`` at level ``k``, the finest being level 0)
    and the ratio clipped to ``[1 / MAX_GAIN, MAX_GAIN]``.
    """
    e = np.float32(EPS)

    def combine(c, n, d):
        ratio = n + e
        ratio /= d + e
        np.clip(ratio, np.float32(1 / MAX_GAIN), np.float32(MAX_GAIN), out=ratio)
        if amount != 1:  # ratio ** a == exp(a (u_num - u_den))
            ratio = cv2.pow(ratio, float(amount))
        t = c + e
        t *= ratio
        t -= e
        return np.maximum(t, 0, out=t)

    return _with_prototypes(current, numerator, denominator, smooth, combine)


def add_target(current: Sigmas, plus: Sigmas, minus: Sigmas, amount: float,
               smooth: float = RATIO_SMOOTH) -> Sigmas:
    """Additive target: magnitude plus ``amount`` times a difference of magnitudes, as eq. 4-5 add.

    ``sigma_t = max(sigma_current + a (sigma_plus - sigma_minus), 0)``, with
    ``plus`` and ``minus`` smoothed over ``smooth`` full-resolution pixels
    first (``smooth / 2**k`` at level ``k``), as :func:`shift_target` does.
    Where the difference would take a magnitude below zero it stops at zero
    (the gain's guard, ``1 / MAX_GAIN``, then bounds the change). Arrays in,
    arrays out: one ``(sigma_x, sigma_y)`` pair per level.

    >>> s = [(np.full((8, 8), 0.02, np.float32),) * 2]
    >>> t = add_target(s, [(np.full((8, 8), 0.05, np.float32),) * 2], [(np.full((8, 8), 0.03, np.float32),) * 2], 1.0)
    >>> round(float(t[0][0].mean()), 4)
    0.04
    """
    a = np.float32(amount)

    def combine(c, p, m):
        t = p - m
        t *= a
        t += c
        return np.maximum(t, 0, out=t).astype(c.dtype, copy=False)

    return _with_prototypes(current, plus, minus, smooth, combine)


def mean_in_mask(sigmas: Sigmas, mask: np.ndarray | None) -> np.ndarray:
    """Mean smoothed magnitude per level and orientation, weighted by ``mask``: ``(levels, 2)``."""
    out = np.zeros((len(sigmas), 2))
    for k, pair in enumerate(sigmas):
        for o, s in enumerate(pair):
            s2 = s if s.ndim == 2 else s.mean(axis=0)
            if mask is None:
                out[k, o] = float(s2.mean())
            else:
                m = _mask_at(mask, s2.shape)
                out[k, o] = float((s2 * m).sum() / max(m.sum(), 1e-12))
    return out


class SigmaSum:
    """A running (weighted) sum of smoothed magnitudes (eq. 7), memory independent of the count."""

    def __init__(self):
        self.total: Sigmas | None = None
        self.count = 0.0

    def add(self, sigmas: Sigmas, weight: float = 1.0) -> None:
        w = np.float32(weight)
        if self.total is None:
            self.total = [(sx * w, sy * w) if weight != 1 else (sx.copy(), sy.copy()) for sx, sy in sigmas]
        else:
            for (tx, ty), (sx, sy) in zip(self.total, sigmas):
                if weight == 1:
                    tx += sx
                    ty += sy
                else:
                    tx += w * sx
                    ty += w * sy
        self.count += weight

    def merge(self, other: "SigmaSum") -> None:
        """Add another running sum into this one (in place)."""
        if other.total is not None:
            if self.total is None:
                self.total = other.total
            else:
                for (tx, ty), (ox, oy) in zip(self.total, other.total):
                    tx += ox
                    ty += oy
        self.count += other.count

    def mean(self) -> Sigmas:
        k = np.float32(1.0 / max(self.count, 1e-12))
        return [(tx * k, ty * k) for tx, ty in self.total]


def inside_face(template: Template, shape: tuple[int, int], layout: Layout | None = None) -> np.ndarray:
    """Where texture is measured: the part of :func:`face_mask` at full strength (> 0.99), float32 0/1."""
    return (face_mask(template, shape, layout) > 0.99).astype(np.float32)


def texture_profile(prototype, members, channels: str = "luminance",
                    progress: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Mean smoothed magnitude inside the face per level and orientation, prototype vs members.

    ``prototype`` and ``members`` are :class:`~facetex.types.face.Face` objects; each
    member's magnitudes are measured in its own image and carried into the
    prototype's shape (:func:`warped_magnitudes`), as the prototype's texture
    target is. Returns two
    ``(levels, 2)`` arrays (columns: G along x, G along y): the members' mean
    and the prototype's.
    """
    from facetex.types.face import check_compatible, resized
    from facetex.geometry.warp import Mesh

    prototype = prototype.loaded()
    shape = prototype.size
    check_compatible([prototype] + list(members), "faces")
    levels = wavelet.default_levels(shape)
    mask = inside_face(prototype.template, shape, prototype.layout)
    mesh = Mesh(prototype.points, shape)

    def member(face):  # measured as the prototype's target is: in its own frame, carried by the warp
        face = resized(face, shape)
        mapx, mapy = mesh.maps(mesh.source_vertices(face.points))
        return mean_in_mask(carried_magnitudes(face.pixels()[:, :, :3], mapx, mapy, channels=channels,
                                               levels=levels), mask)

    from facetex.core.progress import track

    members_mean = np.mean(list(track(imap(member, members), len(members), "texture", progress)), axis=0)
    proto = mean_in_mask(smoothed_magnitudes(texture_signal(prototype.pixels(), channels), levels), mask)
    return members_mean, proto

