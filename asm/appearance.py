"""Local appearance: grey-level derivative profiles at each point, and matching them.

All sampling happens in a *canonical frame* (see :mod:`asm.search`): an image
resampled so that the current shape estimate is upright at a fixed scale, so
the profiles need no pose normalisation. Points are ``(x, y)`` pixels of
that frame.

- A point on a template line is searched along the line's normal: its
  descriptor is the normalised derivative profile along the normal (the
  classic ASM profile of Cootes et al.).
- A point on no line (the pupils, in the London layouts) has no normal: it
  is searched on a 2-D grid, with the concatenated profiles along x and y.

A descriptor ``g`` is matched by its Mahalanobis distance
``(g - mean)^T S^-1 (g - mean)`` to the training profiles of that point and
resolution level.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def normals(points: np.ndarray, lines) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(n, 2)`` of the contours through each point, and which points have one.

    The tangent at a point is the direction from its previous to its next
    point on each line through it (summed over lines, sign-aligned); the
    normal is the tangent turned by 90 degrees. Points on no line (or only on
    degenerate lines such as ``0 0``) get no normal: ``has_normal`` is False.
    """
    pts = np.asarray(points, dtype=np.float64)
    tangent = np.zeros_like(pts)
    for line in lines:
        idx = list(line.indices)
        if line.closed and len(idx) > 2:
            idx = [idx[-1]] + idx + [idx[0]]
        for k, i in enumerate(idx):
            if line.closed and (k == 0 or k == len(idx) - 1):
                continue
            prev = idx[max(k - 1, 0)]
            nxt = idx[min(k + 1, len(idx) - 1)]
            t = pts[nxt] - pts[prev]
            norm = np.hypot(*t)
            if norm < 1e-9:
                continue
            t = t / norm
            if tangent[i] @ t < 0:
                t = -t
            tangent[i] += t
    length = np.hypot(tangent[:, 0], tangent[:, 1])
    has = length > 1e-9
    tangent[has] /= length[has, None]
    normal = np.c_[-tangent[:, 1], tangent[:, 0]]
    normal[~has] = (1.0, 0.0)
    return normal, has


def _normalise(g: np.ndarray) -> np.ndarray:
    """Classic profile normalisation: divide by the sum of absolute values (last axis)."""
    return g / (np.abs(g).sum(axis=-1, keepdims=True) + 1e-6)


def sample_lines(image: np.ndarray, starts: np.ndarray, directions: np.ndarray, length: int) -> np.ndarray:
    """Bilinear samples along rays: ``image`` at ``starts + t * directions``, ``t = 0..length-1``.

    ``starts`` and ``directions`` broadcast to ``(..., 2)``; returns ``(..., length)``.
    """
    t = np.arange(length, dtype=np.float32)
    pos = starts[..., None, :] + t[:, None] * directions[..., None, :]
    flat = pos.reshape(-1, 1, 2).astype(np.float32)
    out = cv2.remap(image, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(pos.shape[:-1])


def profiles_1d(image: np.ndarray, points: np.ndarray, normal: np.ndarray, half: int, search: int) -> np.ndarray:
    """Normal-profile descriptors at offsets ``-search..search`` along each normal.

    Returns ``(n, 2 * search + 1, 2 * half + 1)``: for every point and every
    candidate offset, the normalised central-difference profile of length
    ``2 * half + 1`` centred there.
    """
    reach = search + half + 1
    start = points - reach * normal
    s = sample_lines(image, start, normal, 2 * reach + 1)  # t = -reach .. reach
    d = s[:, 2:] - s[:, :-2]  # central differences at t = -reach+1 .. reach-1
    win = np.lib.stride_tricks.sliding_window_view(d, 2 * half + 1, axis=1)  # (n, 2*search+1, 2*half+1)
    return _normalise(win)


def profiles_2d(image: np.ndarray, points: np.ndarray, half: int, search: int) -> np.ndarray:
    """Cross descriptors (x profile then y profile) on a ``(2 search + 1)^2`` grid around each point.

    Returns ``(n, G, G, 2 * (2 * half + 1))`` with ``G = 2 * search + 1``;
    grid index ``[i, j]`` is the offset ``(dx, dy) = (j - search, i - search)``.
    """
    off = np.arange(-search, search + 1, dtype=np.float64)
    gy, gx = np.meshgrid(off, off, indexing="ij")
    centres = points[:, None, None, :] + np.stack([gx, gy], axis=-1)[None]
    out = []
    for direction in ((1.0, 0.0), (0.0, 1.0)):
        d = np.asarray(direction)
        s = sample_lines(image, centres - (half + 1) * d, np.broadcast_to(d, centres.shape), 2 * half + 3)
        out.append(_normalise(s[..., 2:] - s[..., :-2]))
    return np.concatenate(out, axis=-1)


@dataclass
class ProfileModel:
    """Mean and inverse covariance of every point's descriptor, at one resolution level.

    Attributes
    ----------
    mean : ndarray, shape (n, d)
    icov : ndarray, shape (n, d, d)
        Inverse of the (regularised) covariance.
    half : int
        Profile half-length (1-D descriptors have ``2 half + 1`` samples, 2-D twice that).
    has_normal : ndarray, shape (n,), bool
        Which points use 1-D (normal) descriptors; the others use 2-D ones.
    """

    mean1: np.ndarray
    icov1: np.ndarray
    mean2: np.ndarray
    icov2: np.ndarray
    half: int
    has_normal: np.ndarray

    def costs_1d(self, desc: np.ndarray) -> np.ndarray:
        """Mahalanobis costs ``(n1, offsets)`` of 1-D descriptors ``(n1, offsets, d)``."""
        z = desc - self.mean1[:, None, :]
        return np.einsum("nod,nde,noe->no", z, self.icov1, z, optimize=True)

    def costs_2d(self, desc: np.ndarray) -> np.ndarray:
        """Mahalanobis costs ``(n2, G, G)`` of 2-D descriptors ``(n2, G, G, d)``."""
        z = desc - self.mean2[:, None, None, :]
        return np.einsum("nijd,nde,nije->nij", z, self.icov2, z, optimize=True)


def fit_profile_model(desc1: np.ndarray, desc2: np.ndarray, half: int, has_normal: np.ndarray,
                      ridge: float = 0.05) -> ProfileModel:
    """Estimate a :class:`ProfileModel` from training descriptors.

    ``desc1`` is ``(N, n1, d1)`` for the points with a normal, ``desc2``
    ``(N, n2, d2)`` for the others. Covariances get a ridge of ``ridge`` times
    their mean variance, so few training faces still give a stable inverse.
    """
    def stats(d):
        if d.shape[1] == 0:
            return np.zeros((0, d.shape[2])), np.zeros((0, d.shape[2], d.shape[2]))
        mean = d.mean(axis=0)
        z = d - mean
        zt = z.transpose(1, 0, 2)
        cov = zt.transpose(0, 2, 1) @ zt / max(len(d) - 1, 1)
        dim = cov.shape[-1]
        reg = ridge * np.trace(cov, axis1=1, axis2=2)[:, None, None] / dim * np.eye(dim)
        return mean, np.linalg.inv(cov + reg + 1e-12 * np.eye(dim))

    m1, i1 = stats(desc1)
    m2, i2 = stats(desc2)
    return ProfileModel(m1.astype(np.float32), i1.astype(np.float32), m2.astype(np.float32),
                        i2.astype(np.float32), half, has_normal)
