"""Morphs between faces: continua, loops, and caricatures relative to a norm.

- :func:`morph`: one blend of two faces at weight ``t`` (0 = the first, 1 =
  the second): shape ``(1 - t) x_a + t x_b``, both images warped into it and
  blended ``(1 - t) c_a + t c_b``, and (``texture``) the blend's subbands
  rescaled to the weighted mean ``(1 - t) sigma_a + t sigma_b`` of the two
  warped images' smoothed magnitudes (eq. 7-8 with weights), so mid-way
  faces keep their skin texture. (A per-pixel geometric mean of the two
  maps would be biased low where their fine texture does not line up.)
- :func:`continuum`: ``steps`` morphs evenly spaced from ``start`` to
  ``stop``; at 0 and 1 the result is the input (shape exactly).
- :func:`loop`: continua around a list of faces, back to the first.
- :func:`caricature`: a face moved away from a norm (a prototype) by
  ``amount`` times its own difference from it, in shape, colour and texture;
  negative amounts give anti-caricatures.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from facetex.core.errors import FacetexError
from facetex.types.face import Face, check_compatible, resized
from facetex.types.options import TextureOptions, WarpOptions, check_amount, from_keywords
from facetex.core.parallel import imap
from facetex.geometry.warp import Mesh, remap
from facetex.geometry.warp import densify as densify_points


def morph(a: Face, b: Face, t: float, *, texture: bool = True, texture_mask: str = "face",
          texture_channels: str = "luminance", texture_passes: int = 3, densify: int = 0) -> Face:
    """The blend of ``a`` and ``b`` at weight ``t`` in shape, colour and texture (see the module notes).

    Parameters
    ----------
    a, b : Face
        Faces of one layout; ``b`` is resized to ``a``'s size.
    t : float
        0 = ``a``, 1 = ``b`` (exactly, in shape and pixels); outside [0, 1] extrapolates.
    texture : bool, optional
        Restore the texture the blend loses (the weighted mean of both faces' smoothed magnitudes).
    texture_mask, texture_channels, texture_passes, densify : optional
        As for :func:`facetex.synthesis.transform.transform`.

    Returns
    -------
    Face
        ``a``'s size; points ``(x, y)`` pixels ``(1 - t) x_a + t x_b``.

    Examples
    --------
    >>> import facetex as ft
    >>> young = ft.resize(ft.shipped_prototype("young"), 0.5)
    >>> old = ft.resize(ft.shipped_prototype("old"), 0.5)
    >>> half = ft.morph(young, old, 0.5)
    >>> bool(abs(half.points - (young.points + old.points) / 2).max() < 1e-9)
    True
    """
    from facetex.texture.magnitudes import SigmaSum, carried_magnitudes, face_mask, match_texture
    from facetex.texture.wavelet import default_levels

    check_compatible([a, b])
    t = check_amount("t", t, limit=10.0)
    topt = from_keywords(TextureOptions, dict(texture_mask=texture_mask, texture_channels=texture_channels,
                                             texture_passes=texture_passes))
    b = resized(b, a.size)
    k = WarpOptions(densify=densify).densify
    shape = (1.0 - t) * a.points + t * b.points  # exact at t = 0 and t = 1
    lines = a.template.lines
    mesh = Mesh(densify_points(shape, lines, k), a.size)
    maps = list(imap(lambda f: mesh.maps(mesh.source_vertices(densify_points(f.points, lines, k))), [a, b]))
    ca, cb = (remap(f.pixels()[:, :, :3], *m) for f, m in zip((a, b), maps))
    out = (1.0 - np.float32(t)) * ca + np.float32(t) * cb
    template = a.template.with_points(shape)
    if texture and t not in (0.0, 1.0):  # a single image has lost nothing to restore
        levels = default_levels(a.size)
        target = SigmaSum()
        carried = imap(lambda fm: carried_magnitudes(fm[0].pixels()[:, :, :3], *fm[1], channels=topt.channels,
                                                     levels=levels), list(zip((a, b), maps)))
        for w, sig in zip((1.0 - t, t), carried):
            target.add(sig, w)
        m = face_mask(template, a.size, a.layout) if topt.mask == "face" else None
        out = match_texture(out, target.mean(), mask=m, channels=topt.channels, passes=topt.passes)
    return a.evolve(template, out)


def continuum(a: Face, b: Face, steps: int = 5, start: float = 0.0, stop: float = 1.0, *, texture: bool = True,
              texture_mask: str = "face", texture_channels: str = "luminance", texture_passes: int = 3,
              densify: int = 0) -> list[Face]:
    """``steps`` faces morphing from weight ``start`` to ``stop`` (0 = ``a``, 1 = ``b``); see :func:`morph`.

    Parameters
    ----------
    a, b : Face
    steps : int, optional
        How many faces, evenly spaced (2 to 1000; default 5).
    start, stop : float, optional
        The first and last weights (default 0 and 1).
    texture : bool, optional
        As for :func:`morph`.
    texture_mask, texture_channels, texture_passes, densify : optional
        As for :func:`facetex.synthesis.transform.transform`.

    Returns
    -------
    list of Face

    Examples
    --------
    >>> import facetex as ft
    >>> young = ft.resize(ft.shipped_prototype("young"), 0.25)
    >>> old = ft.resize(ft.shipped_prototype("old"), 0.25)
    >>> frames = ft.continuum(young, old, steps=3, texture=False)
    >>> len(frames), bool((frames[0].image == young.image).all())
    (3, True)
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2 or steps > 1000:
        raise FacetexError(f"a continuum needs from 2 to 1000 steps, got {steps!r}", param="steps")
    start, stop = check_amount("start", start, 10.0), check_amount("stop", stop, 10.0)
    options = dict(texture=texture, texture_mask=texture_mask, texture_channels=texture_channels,
                   texture_passes=texture_passes, densify=densify)
    a, b = a.loaded(), b.loaded()  # decoded once for every step
    return [morph(a, b, float(t), **options) for t in np.linspace(start, stop, steps)]


def loop(faces: Sequence[Face], steps: int = 5, *, texture: bool = True, texture_mask: str = "face",
         texture_channels: str = "luminance", texture_passes: int = 3, densify: int = 0) -> list[Face]:
    """Continua around ``faces`` and back to the first: each face once, ``steps - 1`` frames per pair.

    Parameters
    ----------
    faces : sequence of Face
        Two or more faces of one layout, in order.
    steps : int, optional
        Frames per continuum, its two ends included (default 5).
    texture : bool, optional
        As for :func:`morph`.
    texture_mask, texture_channels, texture_passes, densify : optional
        As for :func:`facetex.synthesis.transform.transform`.

    Returns
    -------
    list of Face
        ``len(faces) * (steps - 1)`` frames; the last one leads back to the first.

    Examples
    --------
    >>> import facetex as ft
    >>> faces = [ft.resize(ft.shipped_prototype(n), 0.25) for n in ("young", "old")]
    >>> len(ft.loop(faces, steps=3, texture=False))
    4
    """
    options = dict(texture=texture, texture_mask=texture_mask, texture_channels=texture_channels,
                   texture_passes=texture_passes, densify=densify)
    faces = [f.loaded() for f in faces]
    if len(faces) < 2:
        raise FacetexError("a loop needs at least two faces")
    check_compatible(faces)
    frames = []
    for a, b in zip(faces, faces[1:] + faces[:1]):
        frames += continuum(a, b, steps, **options)[:-1]
    return frames


def caricature(face: Face, norm: Face, amount: float = 0.5, *, shape: float | None = None,
               colour: float | None = None, texture: float | None = None, texture_mode: str = "additive",
               texture_mask: str = "face", texture_channels: str = "luminance", texture_passes: int = 3,
               texture_levels: int = 0, texture_scales: str = "half-octaves", densify: int = 0,
               regions: bool = True) -> Face:
    """``face`` moved away from ``norm`` by ``amount`` times its difference from it (eq. 4, 5, 9).

    The transform from ``norm`` to ``face`` applied to ``face``:
    ``x' = x + amount (x - fit(x_norm))`` and likewise for colour and (in
    log smoothed magnitude) texture. ``shape``, ``colour`` and ``texture``
    override ``amount`` for one part. Negative amounts give anti-caricatures
    (towards the norm; -1 reaches it).

    Parameters
    ----------
    face : Face
    norm : Face
        The norm, usually a prototype of the face's population.
    amount : float, optional
        How far: 0.5 (default) = half the face's difference from the norm again; -1 = the norm.
    shape, colour, texture : float, optional
        One part's amount instead of ``amount``.
    texture_mode, texture_mask, texture_channels, texture_passes, texture_levels, texture_scales, densify : optional
        As for :func:`facetex.synthesis.transform.transform`.
    regions : bool, optional
        As for :func:`~facetex.synthesis.transform.transform`: beyond the face proper, skin by skin's
        difference and hair by hair's.

    Returns
    -------
    Face

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.resize(ft.shipped_prototype("old"), 0.5)
    >>> norm = ft.resize(ft.shipped_prototype("young"), 0.5)
    >>> more = ft.caricature(face, norm, 0.5, colour=0, texture=0)
    >>> def apart(f):  # mean distance from the norm's shape fitted onto f (pixels)
    ...     A, t = ft.similarity_fit(norm.points, f.points)
    ...     return ((f.points - (norm.points @ A.T + t)) ** 2).sum(axis=1).mean() ** 0.5
    >>> round(float(apart(more) / apart(face)), 2)  # 1 + amount
    1.5
    """
    from facetex.synthesis.transform import transform

    amount = check_amount("amount", amount)
    parts = {n: amount if v is None else v for n, v in (("shape", shape), ("colour", colour), ("texture", texture))}
    return transform(face, norm, face, **parts, texture_mode=texture_mode, texture_mask=texture_mask,
                     texture_channels=texture_channels, texture_passes=texture_passes, texture_levels=texture_levels,
                     texture_scales=texture_scales, densify=densify, regions=regions)
