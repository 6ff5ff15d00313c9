"""Effect maps: a statistic drawn over a face (a diverging colour wash) and point displacements as arrows.

Plain functions on arrays: images float32 RGB ``(h, w, 3)`` in [0, 1]; points ``(x, y)`` pixels, origin
top-left.
"""

from __future__ import annotations

import numpy as np


def effect_overlay(image: np.ndarray, field: np.ndarray, limit: float, significant: np.ndarray | None = None,
                   opacity: float = 0.75) -> np.ndarray:
    """``image`` washed red where ``field`` ``(h, w)`` is positive and blue where negative, in proportion to
    ``|field| / limit`` (capped at 1); where ``significant`` ``(h, w)`` is False the wash is faint (a fifth).

    >>> img = np.full((4, 4, 3), 0.5, np.float32)
    >>> out = effect_overlay(img, np.array([[1.0] * 4] * 2 + [[-1.0] * 4] * 2), 1.0)
    >>> bool(out[0, 0, 0] > out[0, 0, 2] and out[3, 0, 2] > out[3, 0, 0])
    True
    """
    grey = np.repeat(image[:, :, :3].mean(axis=2, keepdims=True), 3, axis=2).astype(np.float32)
    strength = np.clip(np.abs(field) / max(float(limit), 1e-12), 0, 1).astype(np.float32) * opacity
    if significant is not None:
        strength = np.where(significant, strength, strength * 0.2)
    colour = np.where((field >= 0)[:, :, None], np.float32([0.85, 0.1, 0.1]), np.float32([0.1, 0.3, 0.9]))
    return grey * (1 - strength[:, :, None]) + colour * strength[:, :, None]


def displacement_arrows(image: np.ndarray, points: np.ndarray, moves: np.ndarray,
                        significant: np.ndarray | None = None, longest: float | None = None) -> np.ndarray:
    """Arrows from ``points`` ``(k, 2)`` along ``moves`` ``(k, 2)`` (both pixels), scaled so the longest is
    ``longest`` pixels (default a tenth of the image's width); red where ``significant``, grey elsewhere."""
    import cv2

    out = (np.clip(image[:, :, :3], 0, 1) * 255).astype(np.uint8).copy()
    size = np.linalg.norm(moves, axis=1)
    scale = (longest or out.shape[1] / 10) / max(float(size.max(initial=0.0)), 1e-12)
    sig = np.ones(len(points), bool) if significant is None else np.asarray(significant, bool)
    for (x, y), (dx, dy), s in sorted(zip(points, moves, sig), key=lambda t: t[2]):  # significant ones on top
        colour = (220, 30, 30) if s else (150, 150, 150)
        end = (int(round(x + dx * scale)), int(round(y + dy * scale)))
        cv2.arrowedLine(out, (int(round(x)), int(round(y))), end, colour, 1 + int(s), cv2.LINE_AA, tipLength=0.3)
    return out.astype(np.float32) / 255
