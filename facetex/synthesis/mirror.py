"""Mirror and symmetrise faces, using the layout's left/right point pairs.

- :func:`mirror`: the image flipped about its vertical centre line and the
  points relabelled, so the face's left eye is still the left-eye point.
  Mirroring twice gives the input back.
- :func:`symmetrise`: shape and colour moved towards the average of the face
  and its mirror image, separately (1 = symmetric, 0 = unchanged, -1 =
  anti-symmetric: the asymmetry doubled). The symmetry axis is the face's
  own: the reflection that best maps each point onto its partner (a line
  through the points' centroid), so the head keeps its position and tilt.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

import numpy as np

from facetex.types.face import Face
from facetex.types.layout import Layout
from facetex.types.options import TextureOptions, WarpOptions, check_amount, from_keywords


def mirror_points(points: np.ndarray, width: int, layout: Layout) -> np.ndarray:
    """Points ``(n, 2)`` of the left-right mirror image (``width`` px wide), relabelled by the layout's pairs."""
    pts = np.array(points, dtype=np.float64)
    pts[:, 0] = (width - 1) - pts[:, 0]
    return pts[layout.require_mirror_pairs()]


def mirror(face: Face) -> Face:
    """The left-right mirror image of ``face``, its points relabelled by the layout's pairs.

    Parameters
    ----------
    face : Face
        Needs a layout with mirror pairs.

    Returns
    -------
    Face
        Point ``i`` of the result is the mirror image of ``i``'s partner, so the image-left eye is still
        the image-left eye.

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.shipped_prototype("young")
    >>> back = ft.mirror(ft.mirror(face))
    >>> bool((back.image == face.image).all()), bool(abs(back.points - face.points).max() < 1e-9)
    (True, True)
    """
    layout = face.require_layout("mirror")
    pts = mirror_points(face.points, face.size[1], layout)
    return face.evolve(face.template.with_points(pts), np.ascontiguousarray(face.pixels()[:, ::-1]))


def symmetry_axis(points: np.ndarray, layout: Layout) -> np.ndarray:
    """The reflection that best takes every point onto its mirror partner, as a 2 x 3 matrix.

    Least squares over all points of ``|F(x_partner(i)) - x_i|^2`` among
    reflections ``F(p) = R (p - c) + c``: because the partners are the same
    points relabelled, the optimal improper rigid map passes through the
    centroid ``c`` and is an exact reflection (``F(F(p)) = p``).
    """
    x = np.asarray(points, dtype=np.float64)
    perm = layout.require_mirror_pairs()
    c = x.mean(axis=0)
    a, q = x - c, x[perm] - c
    C = a.T @ q  # sum of (x_i - c)(q_i - c)^T
    v = np.array([C[0, 0] - C[1, 1], C[0, 1] + C[1, 0]])
    n = np.hypot(*v)
    cos2, sin2 = (v / n) if n > 0 else (-1.0, 0.0)  # degenerate: the vertical axis through c
    R = np.array([[cos2, sin2], [sin2, -cos2]])
    return np.c_[R, c - R @ c]


def symmetric_shape(points: np.ndarray, layout: Layout) -> np.ndarray:
    """The exactly symmetric shape nearest ``points``: their mean with their reflected partners."""
    F = symmetry_axis(points, layout)
    x = np.asarray(points, dtype=np.float64)
    reflected = x[layout.mirror_permutation()] @ F[:, :2].T + F[:, 2]
    return 0.5 * (x + reflected)


def symmetrise(face: Face, shape: float = 1.0, colour: float = 1.0, *, texture: bool = False,
               texture_mask: str = "face", texture_channels: str = "luminance", texture_passes: int = 3,
               densify: int = 0, region: str = "head", regions: bool = True) -> Face:
    """Make ``face`` symmetric in shape and/or colour.

    Parameters
    ----------
    face : Face
        Needs a layout with mirror pairs. Points are ``(x, y)`` pixels.
    shape, colour : float
        How far to move towards the symmetric version: 1 = symmetric,
        0 = unchanged, -1 = anti-symmetric (asymmetry doubled).
    texture : bool
        Restore the fine texture that averaging with the mirror image blurs
        (the subbands rescaled towards the mean of both images' smoothed
        magnitudes, as far as ``colour`` goes).
    texture_mask, texture_channels, texture_passes, densify :
        As for :func:`facetex.synthesis.transform.transform`.
    region : {"head", "all"}
        ``"head"`` (default): only the head is symmetrised and the rest of
        the photograph (clothes, backdrop) stays the face's own, pixel for
        pixel, as in a transform; ``"all"``: the whole image is blended with
        its mirror image (doubled edges in the clothes and backdrop).
    regions : bool
        As for :func:`facetex.synthesis.transform.transform`: beyond the face proper,
        skin is averaged with the mirror image's skin and hair with its hair
        (their colours, not their outlines), the backdrop not at all.

    Returns
    -------
    Face
        At ``shape = 1`` the template is exactly symmetric under the layout's
        pairs; at ``shape = colour = 1`` so is the image inside the face.

    Notes
    -----
    The face and its mirror image are the two ends of a transform
    (:func:`facetex.synthesis.transform.transform_into`): the new shape is the exactly
    symmetric one moved ``shape`` of the way, the colour ``colour / 2`` of
    the way from the face to its mirror image.

    Examples
    --------
    >>> import facetex as ft
    >>> face = ft.resize(ft.shipped_prototype("young"), 0.5)
    >>> sym = ft.symmetrise(face, colour=0)
    >>> from facetex.synthesis.mirror import symmetric_shape
    >>> bool(abs(symmetric_shape(sym.points, sym.layout) - sym.points).max() < 1e-6)
    True
    """
    from facetex.synthesis.transform import transform_into

    layout = face.require_layout("symmetrise")
    shape, colour = check_amount("shape", shape), check_amount("colour", colour)
    x = face.points
    new = x + shape * (symmetric_shape(x, layout) - x)
    mirrored = mirror(face)
    return transform_into(face, face, mirrored, new, colour=colour / 2, texture=colour / 2 if texture else 0.0,
                          texture_options=from_keywords(TextureOptions, dict(
                              texture_mask=texture_mask, texture_channels=texture_channels,
                              texture_passes=texture_passes)),
                          warp_options=WarpOptions(densify=densify), region=region,
                          regions=regions)


#: The American spelling.
symmetrize = symmetrise
