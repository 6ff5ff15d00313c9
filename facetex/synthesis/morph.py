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
    """The blend of ``a`` and ``b`` at weight ``t`` (see the module notes); ``b`` is resized to ``a``'s size."""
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
    """``steps`` faces morphing from weight ``start`` to ``stop`` (0 = ``a``, 1 = ``b``); see :func:`morph`."""
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2 or steps > 1000:
        raise FacetexError(f"a continuum needs from 2 to 1000 steps, got {steps!r}", param="steps")
    start, stop = check_amount("start", start, 10.0), check_amount("stop", stop, 10.0)
    options = dict(texture=texture, texture_mask=texture_mask, texture_channels=texture_channels,
                   texture_passes=texture_passes, densify=densify)
    a, b = a.loaded(), b.loaded()  # decoded once for every step
    return [morph(a, b, float(t), **options) for t in np.linspace(start, stop, steps)]


def loop(faces: Sequence[Face], steps: int = 5, *, texture: bool = True, texture_mask: str = "face",
         texture_channels: str = "luminance", texture_passes: int = 3, densify: int = 0) -> list[Face]:
    """Continua around ``faces`` and back to the first: each face once, ``steps - 1`` frames per pair."""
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
    (towards the norm; -1 reaches it). ``regions``: as for
    :func:`~facetex.synthesis.transform.transform` (the face's own difference from the
    norm, class by class beyond the face proper).
    """
    from facetex.synthesis.transform import transform

    amount = check_amount("amount", amount)
    parts = {n: amount if v is None else v for n, v in (("shape", shape), ("colour", colour), ("texture", texture))}
    return transform(face, norm, face, **parts, texture_mode=texture_mode, texture_mask=texture_mask,
                     texture_channels=texture_channels, texture_passes=texture_passes, texture_levels=texture_levels,
                     texture_scales=texture_scales, densify=densify, regions=regions)
