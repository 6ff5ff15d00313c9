"""Gradient-histogram descriptors and per-point displacement regressors.

A richer local appearance model than 1-D profiles, for points whose
neighbourhood is textured or whose contour is weak (hairline, ears, cheek
lines): around each point, ``cells x cells`` cells (``CELLS`` for the
levels; the refining cascade's stages choose their own) of ``BINS`` soft-binned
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
from scipy.linalg import lapack

BINS = 8
CELLS = 4
CLIP = 0.2


def orientation_votes(image: np.ndarray) -> np.ndarray:
    """``(BINS, h, w)`` gradient magnitude soft-binned by signed orientation (no smoothing).

    Each pixel votes into its two nearest bins, linearly in angle.
    """
    gx = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3)
    mag, ang = cv2.cartToPolar(gx, gy)  # ang in [0, 2 pi)
    pos = ang * np.float32(BINS / (2 * np.pi))
    out = np.empty((BINS,) + pos.shape, np.float32)
    d = np.empty_like(pos)
    # A triangle of half-width one bin around each bin centre, dense (no scatter). OpenCV's element-wise
    # operations take half the time numpy's do here; only bin 0 wraps round the circle.
    for b in range(BINS):
        if b == 0:
            cv2.min(pos, np.float32(BINS) - pos, dst=d)
        else:
            cv2.absdiff(pos, (float(b), 0.0, 0.0, 0.0), dst=d)
        cv2.subtract((1.0, 0.0, 0.0, 0.0), d, dst=d)
        cv2.max(d, (0.0, 0.0, 0.0, 0.0), dst=d)
        cv2.multiply(d, mag, dst=out[b])
    return out


def orientation_channels(image: np.ndarray | None, cell: float, votes: np.ndarray | None = None) -> np.ndarray:
    """``(BINS, h, w)`` :func:`orientation_votes` box-smoothed over a cell.

    ``votes``: the image's votes, if already computed (stages with other cell
    sizes on the same frame share them).
    """
    votes = orientation_votes(image) if votes is None else votes
    out = np.empty_like(votes)
    k = max(1, int(round(cell)))
    for src, dst in zip(votes, out):
        cv2.boxFilter(src, -1, (k, k), dst=dst, normalize=True, borderType=cv2.BORDER_REFLECT_101)
    return out


def describe(channels: np.ndarray, points: np.ndarray, cell: float, cells: int = CELLS) -> np.ndarray:
    """Descriptors ``(n, cells * cells * BINS + 1)`` (last entry a constant 1, the bias) at ``points``.

    ``cells x cells`` cells of ``cell`` canonical pixels, centred on each point.
    """
    off = (np.arange(cells) - (cells - 1) / 2) * cell
    gy, gx = np.meshgrid(off, off, indexing="ij")
    pos = (points[:, None, :] + np.stack([gx.ravel(), gy.ravel()], axis=1)[None]).astype(np.float32)  # (n, c*c, 2)
    # Bilinear samples, the border replicated; remap is twice as fast as numpy's gathers (its weights
    # are quantised to 1/32 px, a change of 1e-6 in the smooth channels).
    v = np.stack([cv2.remap(ch, pos, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                  for ch in channels])  # (BINS, n, c*c); pos is one two-channel map, not copied per channel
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
    descriptor's cell size in canonical pixels; the descriptor has
    ``cells x cells`` cells, so ``d = cells**2 * BINS + 1``.
    """

    weights: np.ndarray
    cell: float

    @property
    def cells(self) -> int:
        return int(round(np.sqrt((self.weights.shape[1] - 1) / BINS)))

    def displacements(self, canon: np.ndarray, points: np.ndarray, channels: np.ndarray | None = None) -> np.ndarray:
        """Predicted moves ``(n, 2)`` of ``points`` in the canonical image ``canon`` (or its precomputed
        :func:`orientation_channels`)."""
        channels = orientation_channels(canon, self.cell) if channels is None else channels
        return np.einsum("nd,ndk->nk", describe(channels, points, self.cell, self.cells), self.weights)


def capped(move: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 2)`` moves shortened to at most ``limit`` pixels each (no wild jumps), and their
    original lengths ``(n,)``."""
    length = np.hypot(move[:, 0], move[:, 1])
    return move * np.minimum(1.0, limit / np.maximum(length, 1e-9))[:, None], length


class RidgeSums:
    """Per-point sufficient statistics of a ridge regression, accumulated a batch at a time.

    Memory is ``n d^2`` (float32) whatever the number of samples.
    Batches are pooled to :attr:`POOL` samples before the products: BLAS is an
    order of magnitude faster on ``(d, 256) @ (256, d)`` than on 16 samples.
    """

    POOL = 256
    CHUNK = 16

    def __init__(self):
        self.xtx = self.xty = None
        self._pending: list = []

    def add(self, descriptors: np.ndarray, displacements: np.ndarray) -> None:
        """Add a batch: ``descriptors`` ``(N, n, d)``, ``displacements`` ``(N, n, 2)``."""
        self._pending.append((np.asarray(descriptors, np.float32), np.asarray(displacements, np.float32)))
        if sum(len(x) for x, _ in self._pending) >= self.POOL:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        X = np.concatenate([x for x, _ in self._pending]).transpose(1, 0, 2)  # (n, N, d)
        Y = np.concatenate([y for _, y in self._pending]).transpose(1, 0, 2)
        self._pending = []
        n, _, d = X.shape
        if self.xtx is None:
            self.xtx, self.xty = np.zeros((n, d, d), np.float32), np.zeros((n, d, Y.shape[2]), np.float32)
        for i in range(0, n, self.CHUNK):  # a few points at a time: the products' temporaries stay small
            Xi = np.ascontiguousarray(X[i:i + self.CHUNK])
            Xt = Xi.transpose(0, 2, 1)
            self.xtx[i:i + self.CHUNK] += Xt @ Xi
            self.xty[i:i + self.CHUNK] += Xt @ Y[i:i + self.CHUNK]

    def solve(self, cell: float, ridge: float = 1.0) -> RegressionModel:
        """The per-point ridge solution (the bias, the descriptor's last entry, is not shrunk).

        Solved in float32, as the sums are held, in half the time of float64:
        in the shipped model (its weights stored as float16) 2.5 % of the
        weights come out one float16 step away from a float64 solve's, and
        no NME changes.
        """
        self._flush()
        d = self.xtx.shape[-1]
        shrink = np.full(d, float(ridge), np.float32)
        shrink[-1] = 0.0  # not the bias, the descriptor's last entry
        diag = np.diag_indices(d)
        w = np.empty(self.xty.shape, np.float32)
        for i, (xtx, xty) in enumerate(zip(self.xtx, self.xty)):  # point by point
            a = xtx.copy()
            a[diag] += shrink
            # a is symmetric, so its transpose is the Fortran-ordered array LAPACK factors in place
            factor, info = lapack.spotrf(a.T, lower=True, clean=False, overwrite_a=True)
            if info == 0:  # positive definite: Cholesky is twice as fast as LU
                w[i] = lapack.spotrs(factor, xty, lower=True)[0]
            else:  # not numerically so (a degenerate training set)
                a = xtx.astype(np.float64)
                a[diag] += shrink
                w[i] = np.linalg.lstsq(a, xty.astype(np.float64), rcond=None)[0]
        return RegressionModel(w, float(cell))


def fit_regression(descriptors: np.ndarray, displacements: np.ndarray, cell: float,
                   ridge: float = 1.0) -> RegressionModel:
    """Ridge regression per point: ``descriptors`` ``(N, n, d)`` -> ``displacements`` ``(N, n, 2)``."""
    sums = RidgeSums()
    sums.add(descriptors, displacements)
    return sums.solve(cell, ridge)
