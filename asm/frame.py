"""Canonical frames: the image resampled around the current shape estimate.

A *pose* is a similarity ``(A, t)`` taking model units to image pixels. At
resolution level ``l`` the canonical frame shows the image as if the face
were upright with ``scale_l`` pixels per model unit, the model origin at
``centre``: the current model shape ``x`` sits at ``scale_l * x + centre``.
Sampling comes from a Gaussian pyramid of the image, the level just finer
than needed, so large faces are not aliased.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from facetex.geometry.warp import warp_affine


def grey_pyramid(image: np.ndarray, levels: int = 6) -> list[np.ndarray]:
    """float32 grey Gaussian pyramid (``cv2.pyrDown``) of an RGB ``[0, 1]`` or grey image."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    pyr = [img]
    while len(pyr) < levels and min(pyr[-1].shape) >= 64:
        pyr.append(cv2.pyrDown(pyr[-1]))
    return pyr


def pose_scale(pose) -> float:
    """Pixels per model unit of a pose."""
    A = pose[0]
    return float(math.hypot(A[0, 0], A[1, 0]))


def canonical_image(pyr: list[np.ndarray], pose, scale: float, size: tuple[int, int],
                    centre: np.ndarray) -> np.ndarray:
    """The canonical frame ``(h, w)`` float32 for ``pose`` at ``scale`` px per model unit."""
    A, t = pose
    ratio = pose_scale(pose) / scale  # image pixels per canonical pixel
    p = int(np.clip(math.floor(math.log2(max(ratio, 1.0))), 0, len(pyr) - 1))
    f = float(2 ** p)
    # canonical c -> model (c - centre) / scale -> image A m + t -> pyramid level (x + .5) / f - .5
    M = A / (scale * f)
    b = (t - A @ centre / scale + 0.5) / f - 0.5
    return warp_affine(pyr[p], np.hstack([M, b[:, None]]), size, inverse=True)


def to_canonical(points_model: np.ndarray, scale: float, centre: np.ndarray) -> np.ndarray:
    return points_model * scale + centre


def from_canonical(points_canonical: np.ndarray, scale: float, centre: np.ndarray) -> np.ndarray:
    return (points_canonical - centre) / scale
