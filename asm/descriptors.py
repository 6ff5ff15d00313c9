"""Gradient-histogram descriptors and per-point displacement regressors.

A richer local appearance model than 1-D profiles, for points whose
neighbourhood is textured or whose contour is weak (hairline, ears, cheek
lines): around each point, ``CELLS x CELLS`` cells of ``BINS`` soft-binned
gradient orientations (signed, so a dark-to-light edge differs from a
light-to-dark one), L2-normalised and clipped as in SIFT/HOG. A ridge
regression per point and level maps the descriptor at the current position
to the displacement towards the true position; the ASM loop then treats
``current + displacement`` as that point's suggestion, exactly as it treats
the best profile match.

Everything is computed in the canonical frame (:mod:`asm.frame`); points
are ``(x, y)`` pixels of that frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

BINS = 8
CELLS = 4
CLIP = 0.2


def orientation_channels(image: np.ndarray, cell: float) -> np.ndarray:
    """``(BINS, h, w)`` gradient magnitude soft-binned by orientation, box-smoothed over a cell."""
    gx = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3)
    mag, ang = cv2.cartToPolar(gx, gy)  # ang in [0, 2 pi)
    pos = (ang * np.float32(BINS / (2 * np.pi))).ravel()
    lo = pos.astype(np.intp)
    frac = pos - lo
    lo %= BINS
    mag = mag.ravel()
    n = mag.size
    out = np.zeros((BINS, n), np.float32)
    # Each pixel votes into its two nearest bins: two scatters, no collisions.
    idx = np.arange(n)
    out[lo, idx] = (1 - frac) * mag
    out[(lo + 1) % BINS, idx] = frac * mag
    out = out.reshape((BINS,) + image.shape)
    k = max(1, int(round(cell)))
    for plane in out:
        cv2.boxFilter(plane, -1, (k, k), dst=plane, normalize=True, borderType=cv2.BORDER_REFLECT_101)
    return out


def describe(channels: np.ndarray, points: np.ndarray, cell: float) -> np.ndarray:
    """Descriptors ``(n, CELLS * CELLS * BINS + 1)`` (last entry a constant 1, the bias) at ``points``."""
    off = (np.arange(CELLS) - (CELLS - 1) / 2) * cell
    gy, gx = np.meshgrid(off, off, indexing="ij")
    pos = points[:, None, :] + np.stack([gx.ravel(), gy.ravel()], axis=1)[None]  # (n, C*C, 2)
    _, h, w = channels.shape
    x = np.clip(pos[..., 0], 0, w - 1.001)
    y = np.clip(pos[..., 1], 0, h - 1.001)
    x0, y0 = np.floor(x).astype(np.intp), np.floor(y).astype(np.intp)
    fx, fy = (x - x0).astype(np.float32), (y - y0).astype(np.float32)
    flat = channels.reshape(BINS, -1)
    i00 = y0 * w + x0
    v = (flat[:, i00] * ((1 - fx) * (1 - fy)) + flat[:, i00 + 1] * (fx * (1 - fy))
         + flat[:, i00 + w] * ((1 - fx) * fy) + flat[:, i00 + w + 1] * (fx * fy))  # (BINS, n, C*C)
    d = v.transpose(1, 2, 0).reshape(len(points), -1)
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-6
    np.minimum(d, CLIP, out=d)
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-6
    return np.hstack([d, np.ones((len(d), 1), np.float32)]).astype(np.float32)


@dataclass
class RegressionModel:
    """Per-point linear maps from descriptor to displacement, at one resolution level.

    ``weights`` is ``(n, d, 2)``: the displacement of point ``i`` is
    ``describe(...)[i] @ weights[i]`` (canonical pixels). ``cell`` is the
    descriptor's cell size in canonical pixels.
    """

    weights: np.ndarray
    cell: float

    def displacements(self, canon: np.ndarray, points: np.ndarray, channels: np.ndarray | None = None) -> np.ndarray:
        """Predicted moves ``(n, 2)`` of ``points`` in the canonical image ``canon`` (or its precomputed
        :func:`orientation_channels`)."""
        channels = orientation_channels(canon, self.cell) if channels is None else channels
        return np.einsum("nd,ndk->nk", describe(channels, points, self.cell), self.weights)


def fit_regression(descriptors: np.ndarray, displacements: np.ndarray, cell: float,
                   ridge: float = 1.0) -> RegressionModel:
    """Ridge regression per point: ``descriptors`` ``(N, n, d)`` -> ``displacements`` ``(N, n, 2)``."""
    X = descriptors.transpose(1, 0, 2).astype(np.float64)  # (n, N, d)
    Y = displacements.transpose(1, 0, 2).astype(np.float64)
    d = X.shape[2]
    reg = ridge * np.eye(d)
    reg[-1, -1] = 0.0  # do not shrink the bias
    Xt = X.transpose(0, 2, 1)
    XtX = Xt @ X + reg  # batched matmul runs on BLAS (einsum here does not)
    XtY = Xt @ Y
    return RegressionModel(np.linalg.solve(XtX, XtY).astype(np.float32), float(cell))
