"""Soft regions of a delineated face: skin, hair, backdrop and clothes.

A transform should change only what the prototypes' difference is about:
skin on skin, hair on hair, nothing on the subject's backdrop or clothes
(the colour difference of two prototypes beside the head is the difference
between one prototype's hair and the other's backdrop: a halo). This module
gives every pixel a soft membership in :data:`CLASSES`, seeded by the
template (the layout's named masks say where the face, ears, neck and hair
contour are) and decided by colour:

1. The image is reduced so that the inter-pupil distance is
   :data:`LOW_IPD` pixels (the memberships are smooth at that scale; only
   the subject's own edges need full resolution, see step 5).
2. A Gaussian colour model (CIE Lab) per class from pixels the template
   vouches for: skin from the face above the mouth (no beard) and the neck;
   backdrop from beyond the head and above the jaw; clothes from below the
   neck line; hair from the band between the face and the hair contour,
   among the colours neither skin nor backdrop explains (if they cover too
   little of the band, the face has no hair model: bald, or hair the colour
   of skin, which then counts as skin).
3. Priors from the template's geometry (signed distances to the masks, in
   inter-pupil units), times each model's likelihood, normalised: the
   posterior memberships. Deep inside the face outline every pixel is skin
   (eyes, brows and lips included: there the template itself aligns faces).
4. :class:`Regions` holds the memberships at the reduced scale, with the
   coefficients of a guided filter (He, Sun & Tang) that carries them to
   full resolution along the image's own edges (hair strands stay sharp).
5. :meth:`Regions.full` applies those coefficients to any full-resolution
   image in the same frame, e.g. the subject warped into a new shape.

Points are ``(x, y)`` pixels, origin top-left. Images are float32 RGB in
[0, 1].

Examples
--------
>>> import numpy as np
>>> probs = np.zeros((4, 4, 4), np.float32); probs[..., 2] = 1
>>> float(Regions(probs, 0.25, (16, 16)).membership("backdrop").mean())
1.0
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from facetex.core.context import current
from facetex.types.layout import Layout, face_scale

#: The classes, in the order of the membership channels.
CLASSES = ("skin", "hair", "backdrop", "clothes")
#: The classes whose colour a transform changes (each by its own difference).
CHANGED = ("skin", "hair")
#: The PNG chunk in which a prototype carries its :class:`RegionColours` (ancillary, private, not safe
#: to copy: an editor that changes the pixels must drop it).
REGIONS_CHUNK = b"fxRG"
#: The inter-pupil distance at which regions are estimated, pixels.
LOW_IPD = 32.0
#: Log density of a colour no class model explains (a Gaussian's at 5.5 SD with Lab SDs of 10): hair
#: in the head band, whether or not the face has a hair model (then no other colour fits it).
UNEXPLAINED = -0.5 * 5.5 ** 2 - 0.5 * 3 * np.log(100.0)
#: Pixels (at the reduced scale) of the guided filter's window, and its regulariser (RGB in [0, 1]).
GUIDE_RADIUS = 2
GUIDE_EPS = 4e-3


@dataclass(frozen=True)
class Regions:
    """Soft class memberships of an image, at a reduced scale.

    Attributes
    ----------
    probs : ndarray, shape (h, w, 4), float32
        Memberships in :data:`CLASSES`, summing to 1 at every pixel.
    scale : float
        Reduced pixels per full-resolution pixel (``h ~ scale * H``).
    size : (H, W)
        The full-resolution image's size.
    coef : ndarray, shape (h, w, k, 4), float32, optional
        Guided-filter coefficients for the first ``k`` classes: membership
        ``= a . rgb + b`` with ``(a_r, a_g, a_b, b)`` (see :meth:`full`).
    """

    probs: np.ndarray
    scale: float
    size: tuple[int, int]
    coef: np.ndarray | None = None

    def membership(self, name: str) -> np.ndarray:
        """The reduced-scale membership map ``(h, w)`` of class ``name``."""
        return self.probs[:, :, CLASSES.index(name)]

    def full(self, image: np.ndarray, coef: np.ndarray | None = None) -> np.ndarray:
        """Full-resolution memberships ``(H, W, k)`` of the first ``k`` classes, along ``image``'s edges.

        ``image`` is float32 RGB ``(H, W, 3)`` in the frame of ``coef``
        (default: this image's own :attr:`coef`, reduced ``(h, w)``); a warped
        copy of the coefficients (:func:`warp_reduced`) serves a warped image.
        """
        coef = self.coef if coef is None else coef
        H, W = image.shape[:2]
        k = coef.shape[2]
        rgb = cv2.split(np.ascontiguousarray(image[:, :, :3], np.float32))
        planes = []
        for c in range(k):  # a . rgb + b, plane by plane (contiguous planes: no broadcasting)
            a_r, a_g, a_b, b = (cv2.resize(np.ascontiguousarray(coef[:, :, c, j]), (W, H),
                                           interpolation=cv2.INTER_LINEAR) for j in range(4))
            q = cv2.multiply(a_r, rgb[0])
            q += cv2.multiply(a_g, rgb[1])
            q += cv2.multiply(a_b, rgb[2])
            q += b
            planes.append(np.clip(q, 0.0, 1.0, out=q))
        rest = None
        for q in planes:  # together never more than the whole pixel: each class at most what is left
            if rest is None:
                rest = 1.0 - q
            else:
                np.minimum(q, rest, out=q)
                rest -= q
        return cv2.merge(planes) if k > 1 else planes[0][:, :, None]


# --------------------------------------------------------------------------- colour models

class _Gaussian:
    """A Gaussian colour model in Lab, fitted robustly (trimmed twice) to seed pixels ``(n, 3)``.

    :meth:`mahalanobis2` is computed once per image (``lab``) and kept: every
    model is asked several times (seeds of the other classes, likelihoods).
    """

    def __init__(self, x: np.ndarray, keep: float = 0.9, floor: float = 3.0, inflate: float = 1.3):
        if len(x) > 1500:  # plenty for a 3-d Gaussian; the same subsample every time
            x = x[np.linspace(0, len(x) - 1, 1500).astype(int)]
        x = x.astype(np.float64)
        ridge = np.eye(3) * floor ** 2
        mu, cov = _moments(x, ridge)
        for _ in range(2):
            d = x - mu
            m = ((d @ np.linalg.inv(cov)) * d).sum(axis=1)  # squared Mahalanobis distances
            mu, cov = _moments(x[m <= _quantile(m, keep)], ridge)
        self.mu = mu
        self.cov = cov * inflate  # a trimmed fit understates the spread
        white = np.linalg.cholesky(np.linalg.inv(self.cov)).T  # |W (x - mu)|^2 = Mahalanobis^2
        self._affine = np.c_[white, -white @ mu].astype(np.float32)
        self.logdet = float(np.log(np.linalg.det(self.cov)))
        self._seen: tuple | None = None

    def mahalanobis2(self, lab: np.ndarray) -> np.ndarray:
        if self._seen is not None and self._seen[0] is lab:
            return self._seen[1]
        d = cv2.transform(lab, self._affine)
        m = cv2.transform(cv2.multiply(d, d), np.ones((1, 3), np.float32))
        m = m if m.ndim == 2 else m[:, :, 0]
        self._seen = (lab, m)
        return m

    def loglik(self, lab: np.ndarray) -> np.ndarray:
        return np.float32(-0.5) * self.mahalanobis2(lab) - np.float32(0.5 * self.logdet)


def _moments(x: np.ndarray, ridge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``(3,)`` and unbiased covariance ``(3, 3)`` (plus ``ridge``) of ``x`` ``(n, 3)``: ``np.cov`` without
    its generality, which costs more than the arithmetic at these sizes."""
    mu = x.mean(axis=0)
    d = x - mu
    return mu, (d.T @ d) / (len(x) - 1) + ridge


def _quantile(m: np.ndarray, q: float) -> float:
    """``np.quantile(m, q)`` (linear interpolation) of a 1-d array, by partial sort."""
    pos = (len(m) - 1) * q
    lo = int(pos)
    hi = min(lo + 1, len(m) - 1)
    part = np.partition(m, (lo, hi))
    return float(part[lo] + (part[hi] - part[lo]) * (pos - lo))


def _fit(lab: np.ndarray, seed: np.ndarray, minimum: int = 40, **kw) -> _Gaussian | None:
    idx = np.flatnonzero(seed)
    if len(idx) < minimum:
        return None
    if len(idx) > 1500:  # the Gaussian's own subsample, taken before the pixels are gathered
        idx = idx[np.linspace(0, len(idx) - 1, 1500).astype(int)]
    return _Gaussian(lab.reshape(-1, 3)[idx], **kw)


def _near(models, lab: np.ndarray, limit: float) -> np.ndarray:
    out = np.zeros(lab.shape[:2], bool)
    for m in models:
        out |= m.mahalanobis2(lab) < limit
    return out


# --------------------------------------------------------------------------- geometry

def _polygons(points: np.ndarray, outlines, shape) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    polys = [np.rint(points[list(o)] * 16).astype(np.int32) for o in outlines]
    if polys:
        cv2.fillPoly(mask, polys, 1, lineType=cv2.LINE_8, shift=4)
    return mask


def _signed_distance(mask: np.ndarray) -> np.ndarray:
    """Distance to the mask's edge, pixels: positive inside, negative outside."""
    inside = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    outside = cv2.distanceTransform(1 - mask, cv2.DIST_L2, 3)
    return inside - outside


def _ramp(d: np.ndarray, width: float) -> np.ndarray:
    """0 below ``-width / 2``, 1 above ``width / 2``, linear between."""
    return np.clip(0.5 + d / np.float32(width), 0.0, 1.0)


def reduced_size(size: tuple[int, int], scale: float) -> tuple[int, int]:
    """``(h, w)`` of an image of ``size`` (H, W) reduced by ``scale``."""
    return max(1, round(size[0] * scale)), max(1, round(size[1] * scale))


def region_scale(points: np.ndarray, layout: Layout | None) -> float:
    """The reduction at which regions are estimated: one over the whole factor that brings the
    inter-pupil distance nearest :data:`LOW_IPD` (whole factors reduce fastest, by block means)."""
    unit = face_scale(points, layout)
    return 1.0 / max(1, round(unit / LOW_IPD)) if unit > 0 else 1.0


def can_segment(layout: Layout | None) -> bool:
    """Whether ``layout`` names the masks :func:`segment` needs (at least ``face``)."""
    return layout is not None and "face" in layout.masks


def segment(image: np.ndarray, points: np.ndarray, layout: Layout, scale: float | None = None) -> Regions:
    """The soft regions of a delineated image (see the module notes).

    Parameters
    ----------
    image : ndarray, shape (H, W, 3)
        float32 RGB in [0, 1] (uint8 0-255 is accepted).
    points : ndarray, shape (n, 2)
        The template's points, ``(x, y)`` pixels.
    layout : Layout
        Must name a ``face`` mask; ``head`` (the hair contour), ``ears``,
        ``neck``, ``eyes``, ``brows`` and ``lips`` are used when present.
    scale : float, optional
        The reduction (default :func:`region_scale`).

    Returns
    -------
    Regions
        With guided-filter coefficients for ``skin`` and ``hair``.
    """
    small, pts, s = _reduced(image, points, layout, scale)
    probs = _posteriors(small, pts, layout, face_scale(pts, layout))
    coef = guided_coefficients(small, probs[:, :, :len(CHANGED)])
    return Regions(probs, s, tuple(image.shape[:2]), coef)


def member_regions(image: np.ndarray, points: np.ndarray, layout: Layout,
                   scale: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """What a prototype needs of one member: its memberships ``(h, w, 4)``, its reduced RGB ``(h, w, 3)``
    (float32) and the reduction (see :func:`segment`)."""
    small, pts, s = _reduced(image, points, layout, scale)
    return _posteriors(small, pts, layout, face_scale(pts, layout)), small, s


def _reduced(image: np.ndarray, points: np.ndarray, layout: Layout, scale: float | None):
    img = image[:, :, :3]
    H, W = img.shape[:2]
    s = region_scale(points, layout) if scale is None else float(scale)
    h, w = reduced_size((H, W), s)
    if (h, w) != (H, W):
        small = cv2.resize(np.ascontiguousarray(img), (w, h), interpolation=cv2.INTER_AREA)
    else:
        small = np.ascontiguousarray(img)
    if small.dtype == np.uint8:
        small = np.multiply(small, np.float32(1 / 255), dtype=np.float32)
    pts = (np.asarray(points, np.float64) + 0.5) * np.array([w / W, h / H]) - 0.5
    return small.astype(np.float32, copy=False), pts, s


def _posteriors(small: np.ndarray, p: np.ndarray, layout: Layout, u: float) -> np.ndarray:
    """Class memberships ``(h, w, 4)`` of a reduced image whose points are ``p`` and unit ``u`` px."""
    h, w = small.shape[:2]
    lab = cv2.cvtColor(np.clip(small, 0, 1), cv2.COLOR_RGB2Lab)
    masks = layout.masks
    get = lambda name: _polygons(p, masks.get(name, ()), (h, w))  # noqa: E731
    face, ears, neck = get("face"), get("ears"), get("neck")
    feats = _polygons(p, [o for n in ("eyes", "brows", "lips") for o in masks.get(n, ())], (h, w))
    hull = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(hull, np.rint(cv2.convexHull(p.astype(np.float32)) * 16).astype(np.int32), 1, shift=4)
    head = (get("head") | face | ears) if "head" in masks else hull
    d_face, d_ears, d_neck = _signed_distance(face), _signed_distance(ears), _signed_distance(neck)
    d_head, d_hull, d_feat = _signed_distance(head), _signed_distance(hull), _signed_distance(feats)
    if not neck.any():
        d_neck[:] = -1e4
    if not ears.any():
        d_ears[:] = -1e4
    face_y = p[list(masks["face"][0])][:, 1]
    jaw_y = float(face_y.max())
    mouth_y = float(p[list(masks["lips"][0])][:, 1].min()) if "lips" in masks else float(face_y.mean())
    neck_y = float(p[list(masks["neck"][0])][:, 1].max()) if "neck" in masks else jaw_y + 0.5 * u
    yy = np.repeat(np.arange(h, dtype=np.float32)[:, None], w, axis=1)

    # Colour models from the pixels the template vouches for.
    skin = [m for m in [_fit(lab, (d_face > 0.12 * u) & (d_feat < -0.08 * u) & (yy < mouth_y))] if m is not None]
    backdrop = _fit(lab, (d_hull < -0.5 * u) & (yy < jaw_y), keep=0.95, floor=1.5)
    if backdrop is None:  # the head fills the picture: the border stands for the backdrop
        border = np.zeros((h, w), bool)
        border[:2], border[:, :2], border[:, -2:] = True, True, True
        backdrop = _fit(lab, border & (yy < jaw_y) & (d_hull < 0), minimum=10, keep=0.95, floor=1.5)
    others = [backdrop] if backdrop is not None else []
    neck_model = _fit(lab, (d_neck > 0.12 * u) & (yy < neck_y - 0.1 * u))
    if neck_model is not None and skin and (backdrop is None or np.sum((neck_model.mu - backdrop.mu) ** 2) > 25) \
            and skin[0].mahalanobis2(neck_model.mu[None, None].astype(np.float32))[0, 0] < 60:
        skin.append(neck_model)  # the neck in the jaw's shadow: still skin, a darker one
    clothes = _fit(lab, (yy > neck_y + 0.15 * u) & (d_neck < -0.3 * u) & ~_near(skin, lab, 16)
                   & ~_near(others, lab, 16), minimum=200)
    band = (d_head > -0.4 * u) & (d_face < -0.03 * u) & (d_ears < -0.03 * u) & (d_neck < 0) & (yy < jaw_y)
    unexplained = band & ~_near(skin, lab, 12) & ~_near(others + ([clothes] if clothes else []), lab, 12)
    hair = _fit(lab, unexplained, keep=0.95, inflate=1.5) if unexplained.sum() >= 0.12 * max(band.sum(), 1) \
        else None

    # Priors from the geometry (unit u: the inter-pupil distance).
    tissue = np.maximum(np.maximum(_ramp(d_face, 0.1 * u), _ramp(d_ears, 0.1 * u)), _ramp(d_neck, 0.1 * u))
    in_face = _ramp(d_face - 0.06 * u, 0.06 * u)
    below_neck = _ramp(yy - neck_y, 0.4 * u)
    prior = {
        "skin": 0.05 + 0.9 * tissue + 0.1 * _ramp(d_head, 0.3 * u),
        "hair": (1 - in_face) * (0.03 + 0.5 * _ramp(d_head + 0.4 * u, 0.8 * u))
        * (1 - 0.9 * _ramp(d_neck - 0.1 * u, 0.1 * u)),
        "backdrop": (1 - tissue) * (0.05 + 0.9 * _ramp(-d_hull, 0.3 * u)) * (1 - 0.7 * _ramp(d_head, 0.2 * u)),
        "clothes": (1 - tissue) * below_neck
        + 0.5 * _ramp(yy - neck_y, 0.2 * u) * (1 - _ramp(d_neck - 0.15 * u, 0.1 * u)),
    }
    # Where a class cannot be, whatever its colour: clothes above the neck line (long hair over the
    # shoulders may have lent them its colour).
    impossible = {"clothes": yy < neck_y - 0.3 * u}
    models = {"skin": skin, "hair": [hair] if hair else [], "backdrop": others, "clothes": [clothes] if clothes else []}
    logp = np.full((h, w, len(CLASSES)), -1e4, np.float32)
    for i, name in enumerate(CLASSES):
        if name == "hair":  # colours nothing else explains, in the head band: hair, or what the head wears
            ll = np.full((h, w), np.float32(UNEXPLAINED), np.float32)
        elif not models[name]:
            continue
        else:
            ll = np.full((h, w), -np.inf, np.float32)
        for m in models[name]:
            np.maximum(ll, m.loglik(lab), out=ll)
        logp[:, :, i] = ll + np.log(np.maximum(prior[name], 1e-6))
        if name in impossible:
            logp[:, :, i][impossible[name]] = -1e4
    top = np.maximum.reduce([logp[:, :, i] for i in range(len(CLASSES))])
    logp -= top[:, :, None]
    np.maximum(logp, np.float32(-60.0), out=logp)
    probs = cv2.exp(logp.reshape(h, -1)).reshape(h, w, -1)
    probs /= np.add.reduce([probs[:, :, i] for i in range(len(CLASSES))])[:, :, None]
    probs[d_face > 0.1 * u] = (1, 0, 0, 0)  # the face proper: the template aligns it, whatever its colour
    return probs


# --------------------------------------------------------------------------- edge-aware upsampling

def guided_coefficients(guide: np.ndarray, maps: np.ndarray, radius: int = GUIDE_RADIUS,
                        eps: float = GUIDE_EPS) -> np.ndarray:
    """Guided-filter coefficients of ``maps`` ``(h, w, k)`` on the colour ``guide`` ``(h, w, 3)``.

    Returns ``(h, w, k, 4)``: per pixel and map, ``a`` (3) and ``b`` such that
    ``a . guide + b`` is the filtered map (He, Sun & Tang 2013), averaged over
    the window, so it can be applied to a finer copy of the guide (the "fast"
    guided filter: computed reduced, applied at full resolution).
    """
    r = 2 * radius + 1
    box = lambda x: cv2.boxFilter(x, -1, (r, r), borderType=cv2.BORDER_REFLECT)  # noqa: E731
    I = np.ascontiguousarray(guide, np.float32)
    h, w = I.shape[:2]
    k = maps.shape[2]
    mean_I = box(I)
    e = np.float32(eps)
    var = {}
    for i in range(3):
        for j in range(i, 3):
            var[i, j] = box(I[:, :, i] * I[:, :, j]) - mean_I[:, :, i] * mean_I[:, :, j] + (e if i == j else 0)
    # The inverse of each pixel's symmetric 3 x 3 covariance, by cofactors (np.linalg.inv per pixel is slow).
    a, b, c, d, f, g = var[0, 0], var[0, 1], var[0, 2], var[1, 1], var[1, 2], var[2, 2]
    inv = {(0, 0): d * g - f * f, (0, 1): c * f - b * g, (0, 2): b * f - c * d,
           (1, 1): a * g - c * c, (1, 2): b * c - a * f, (2, 2): a * d - b * b}
    det = a * inv[0, 0] + b * inv[0, 1] + c * inv[0, 2]
    for key in inv:
        inv[key] /= det
    sym = lambda i, j: inv[min(i, j), max(i, j)]  # noqa: E731
    out = np.empty((h, w, k, 4), np.float32)
    for n in range(k):
        p = np.ascontiguousarray(maps[:, :, n], np.float32)
        mean_p = box(p)
        cross = [box(I[:, :, i] * p) - mean_I[:, :, i] * mean_p for i in range(3)]
        coef = [sym(i, 0) * cross[0] + sym(i, 1) * cross[1] + sym(i, 2) * cross[2] for i in range(3)]
        offset = mean_p - coef[0] * mean_I[:, :, 0] - coef[1] * mean_I[:, :, 1] - coef[2] * mean_I[:, :, 2]
        for i in range(3):
            out[:, :, n, i] = box(coef[i])
        out[:, :, n, 3] = box(offset)
    return out


def reduced_maps(mapx: np.ndarray, mapy: np.ndarray, scale: float, source_size: tuple[int, int],
                 source_scale: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A warp's full-resolution maps (source ``(x, y)`` pixels of each output pixel) at reduced scales.

    The output grid ``mapx.shape`` becomes :func:`reduced_size` of it by
    ``scale``; the source positions are in the source image ``source_size``
    (H, W) reduced by ``source_scale`` (default ``scale``), pixel centres kept.
    """
    source_scale = scale if source_scale is None else source_scale
    h, w = reduced_size(mapx.shape, scale)
    sh, sw = reduced_size(source_size, source_scale)
    H, W = source_size
    # Bilinear at each reduced pixel's centre: the maps are linear within a triangle, so this is their
    # block mean, 20x faster than averaging the blocks.
    mx = cv2.resize(mapx, (w, h), interpolation=cv2.INTER_LINEAR)
    my = cv2.resize(mapy, (w, h), interpolation=cv2.INTER_LINEAR)
    mx = (mx + np.float32(0.5)) * np.float32(sw / W) - np.float32(0.5)
    my = (my + np.float32(0.5)) * np.float32(sh / H) - np.float32(0.5)
    return mx, my


def warp_reduced(field: np.ndarray, maps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """A reduced-scale field ``(h, w, ...)`` resampled at reduced maps (:func:`reduced_maps`); edges repeated."""
    h, w = field.shape[:2]
    flat = np.ascontiguousarray(field.reshape(h, w, -1), np.float32)
    chans = flat.shape[2]
    parts = [cv2.remap(flat[:, :, i:i + 4], maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
             for i in range(0, chans, 4)]
    parts = [p if p.ndim == 3 else p[:, :, None] for p in parts]
    out = np.concatenate(parts, axis=2)
    return out.reshape(maps[0].shape + field.shape[2:])


# --------------------------------------------------------------------------- a prototype's regions

@dataclass(frozen=True)
class RegionColours:
    """Where a prototype's members have each changed class, and their mean colour there.

    For a prototype, a pixel's colour is the mean of its members', who may
    have hair, skin or backdrop there; what a transform needs is the colour
    *of each class*: the mean over the members that have that class at that
    pixel. Reduced scale, in the prototype's own frame.

    Attributes
    ----------
    weight : ndarray, shape (h, w, 2), float32
        Mean membership of the members in ``skin`` and ``hair`` (:data:`CHANGED`).
    colour : ndarray, shape (h, w, 2, 3), float32
        The members' mean RGB within each class, weighted by membership
        (where no member has the class, filled from the nearest that do).
    scale : float
        Reduced pixels per full-resolution pixel.
    size : (H, W)
        The prototype's full-resolution size.
    """

    weight: np.ndarray
    colour: np.ndarray
    scale: float
    size: tuple[int, int]

    #: Version of the stored form (:meth:`to_arrays`).
    FORMAT = 1

    def to_arrays(self) -> dict:
        """Plain arrays, for storing with the prototype (loadable without pickle)."""
        # 8 bits are enough for memberships and for colours of 8-bit images
        as8 = lambda a: np.rint(np.clip(a, 0, 1) * 255).astype(np.uint8)  # noqa: E731
        return {"format": np.array(self.FORMAT), "weight": as8(self.weight), "colour": as8(self.colour),
                "scale": np.array(self.scale), "size": np.array(self.size)}

    def png_chunk(self) -> tuple[bytes, bytes]:
        """``(kind, body)``: the PNG chunk a prototype's image carries these in (:data:`REGIONS_CHUNK`)."""
        return REGIONS_CHUNK, self.to_bytes()

    def to_bytes(self) -> bytes:
        """The stored form as ``.npz`` bytes (what a prototype's PNG carries, :data:`REGIONS_CHUNK`)."""
        import io

        buf = io.BytesIO()
        np.savez_compressed(buf, **self.to_arrays())
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> "RegionColours":
        """:meth:`to_bytes` read back (no pickle); ValueError if damaged."""
        import io
        import zipfile

        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                return cls.from_arrays({k: z[k] for k in z.files})
        except (OSError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise ValueError(f"damaged region colours ({type(exc).__name__})") from None

    @classmethod
    def from_arrays(cls, a: dict) -> "RegionColours":
        if int(a["format"]) != cls.FORMAT:
            raise ValueError(f"region colours of format {int(a['format'])}, not {cls.FORMAT}")
        weight = np.asarray(a["weight"], np.float32) / np.float32(255)
        colour = np.asarray(a["colour"], np.float32) / np.float32(255)
        if weight.ndim != 3 or weight.shape[2] != len(CHANGED) or colour.shape != weight.shape + (3,):
            raise ValueError("region colours of the wrong shape")
        return cls(weight, colour, float(a["scale"]), tuple(int(v) for v in a["size"]))


class RegionSum:
    """Running sums of members' memberships and colours: a prototype's :class:`RegionColours`.

    Colours are summed weighted by membership *squared*, so that the pixels
    a member clearly has of a class speak for that class's colour, and the
    half-and-half pixels along its edges (a hairline's blend of hair and
    skin) hardly do.
    """

    def __init__(self):
        self.weight: np.ndarray | None = None
        self.colour: np.ndarray | None = None
        self.colour_weight: np.ndarray | None = None
        self.count = 0

    def add(self, probs: np.ndarray, rgb: np.ndarray) -> None:
        """One member: its memberships ``(h, w, >=2)`` and its reduced RGB ``(h, w, 3)``, in the prototype's frame."""
        m = np.ascontiguousarray(probs[:, :, :len(CHANGED)], np.float32)
        m2 = m * m
        c = m2[:, :, :, None] * rgb[:, :, None, :].astype(np.float32)
        if self.weight is None:
            self.weight, self.colour, self.colour_weight = m.copy(), c, m2
        else:
            self.weight += m
            self.colour += c
            self.colour_weight += m2
        self.count += 1

    def merge(self, other: "RegionSum") -> None:
        if other.weight is None:
            return
        if self.weight is None:
            self.weight, self.colour, self.colour_weight = other.weight, other.colour, other.colour_weight
            self.count = other.count
            return
        self.weight += other.weight
        self.colour += other.colour
        self.colour_weight += other.colour_weight
        self.count += other.count

    def result(self, scale: float, size: tuple[int, int], unit: float) -> RegionColours:
        """The :class:`RegionColours` of the members summed; ``unit`` is the inter-pupil distance (reduced px)."""
        n = max(self.count, 1)
        weight = self.weight / np.float32(n)
        colour = fill_colours(self.colour / np.float32(n), self.colour_weight / np.float32(n), unit)
        return RegionColours(weight.astype(np.float32), colour, scale, tuple(size))


def fill_colours(weighted: np.ndarray, weight: np.ndarray, unit: float) -> np.ndarray:
    """Mean colours ``weighted / weight`` per class, ``(h, w, k, 3)``, filled where the weight is small.

    ``weight`` is the colour weight per member (``(h, w, k)``, from 0 to 1) and ``weighted`` the
    colours summed with it, divided by the same member count.

    Where the members hardly have a class, its colour is taken from where
    they do: normalised Gaussian smoothing (width half the inter-pupil
    distance ``unit``) of the weighted colours, blended in as the weight
    falls. Where no member has the class anywhere near, the class's mean
    colour over the image.
    """
    h, w, k = weight.shape
    out = np.empty((h, w, k, 3), np.float32)
    sigma = max(0.5 * unit, 1.0)
    for c in range(k):
        wt = np.ascontiguousarray(weight[:, :, c], np.float32)
        num = np.ascontiguousarray(weighted[:, :, c], np.float32)
        total = float(wt.sum())
        if total <= 1e-6:
            out[:, :, c] = 0.5  # nobody has the class: any colour; its weight is 0 wherever it is used
            continue
        glob = num.reshape(-1, 3).sum(axis=0) / total
        sw = cv2.GaussianBlur(wt, (0, 0), sigma)
        sn = cv2.GaussianBlur(num, (0, 0), sigma)
        smooth = np.where(sw[:, :, None] > 1e-4, sn / np.maximum(sw, 1e-4)[:, :, None], glob)
        own = num / np.maximum(wt, 1e-6)[:, :, None]
        t = np.clip(wt * 4.0, 0.0, 1.0)[:, :, None]  # a quarter of the members is enough to speak for the class
        out[:, :, c] = t * own + (1 - t) * smooth
    return out


def own_region_colours(image: np.ndarray, points: np.ndarray, layout: Layout) -> RegionColours:
    """:class:`RegionColours` of a single image (a prototype that carries none, or one face) from its own regions."""
    reg = segment(image, points, layout)
    h, w = reg.probs.shape[:2]
    img = image[:, :, :3]
    if img.dtype == np.uint8:
        img = np.multiply(img, np.float32(1 / 255), dtype=np.float32)
    small = cv2.resize(np.ascontiguousarray(img, np.float32), (w, h), interpolation=cv2.INTER_AREA)
    acc = RegionSum()
    acc.add(reg.probs, small)
    unit = face_scale((np.asarray(points) + 0.5) * reg.scale - 0.5, layout)
    return acc.result(reg.scale, reg.size, unit)


def prototype_colours(face, layout: Layout | None = None) -> RegionColours:
    """A prototype's :class:`RegionColours`: its own (``face.regions``), else those its PNG carries, else
    estimated from its image (:func:`own_region_colours` with ``layout``, default the face's own; kept
    for a shared read-only image)."""
    if face.regions is not None:
        return face.regions
    key = _cache_key(face)
    cache = current().regions
    if key is not None:
        hit = cache.get(key)
        if hit is not None and (hit[0] is None or hit[0]() is face.image):
            return hit[1]
    found = None
    if face.path is not None and face.path.suffix.lower() == ".png":
        from facetex.io.images import read_png_chunk

        try:
            body = read_png_chunk(face.path.read_bytes(), REGIONS_CHUNK)
            found = None if body is None else RegionColours.from_bytes(body)
        except (OSError, ValueError):
            found = None  # unreadable regions: estimated from the image instead, as for any prototype
        if found is not None and tuple(found.size) != tuple(face.size):
            found = None
    if found is None:
        found = own_region_colours(face.pixels(), face.points, layout or face.layout)
    if key is not None:
        import weakref

        cache.put(key, (None if face.image is None else weakref.ref(face.image), found))
    return found


def _cache_key(face) -> tuple | None:
    """Prototypes that are shared (a file not yet decoded, or a read-only image) are worth keeping."""
    pts = np.ascontiguousarray(face.points).tobytes()
    if face.image is not None:
        return None if face.image.flags.writeable else ("image", id(face.image), pts)
    try:
        st = face.path.stat()
    except OSError:
        return None
    return ("file", str(face.path.resolve()), st.st_size, st.st_mtime_ns, pts)
