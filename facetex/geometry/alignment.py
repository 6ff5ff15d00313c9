"""Alignment of point sets: similarity fits, Procrustes means, two-point alignment.

All point arrays are ``(n, 2)`` float, ``(x, y)`` pixels, origin top-left.
A similarity is stored as ``(A, t)``: ``A`` a 2x2 matrix ``s * R(theta)``,
``t`` a translation, acting as ``p' = p @ A.T + t``.
"""

from __future__ import annotations

import numpy as np

Similarity = tuple[np.ndarray, np.ndarray]


def similarity_fit(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> Similarity:
    """Least-squares similarity (translation, rotation, uniform scale) taking ``src`` onto ``dst``.

    Parameters
    ----------
    src, dst : ndarray, shape (n, 2)
        Corresponding points, ``(x, y)`` pixels.
    weights : ndarray, shape (n,), optional
        Non-negative weight per point.

    Returns
    -------
    A : ndarray, shape (2, 2)
        ``s * [[cos, -sin], [sin, cos]]``.
    t : ndarray, shape (2,)
        Translation, so that ``src @ A.T + t`` best matches ``dst``.

    Examples
    --------
    >>> import numpy as np
    >>> src = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> A, t = similarity_fit(src, 2 * src + [5, 7])
    >>> (np.round(A, 6) + 0.0).tolist(), np.round(t, 6).tolist()
    ([[2.0, 0.0], [0.0, 2.0]], [5.0, 7.0])
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    w = np.ones(len(src)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    mu_s = w @ src
    mu_d = w @ dst
    a = src - mu_s
    b = dst - mu_d
    # Closed form (complex-number least squares): z_b ~ c * z_a, c = s e^{i theta}.
    denom = w @ (a * a).sum(axis=1)
    if denom <= 0:
        return np.eye(2), mu_d - mu_s
    p = w @ (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]) / denom
    q = w @ (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) / denom
    A = np.array([[p, -q], [q, p]])
    return A, mu_d - mu_s @ A.T


def apply(transform: Similarity, points: np.ndarray) -> np.ndarray:
    """Apply a similarity (or any 2x2 + translation) ``(A, t)`` to ``(n, 2)`` points."""
    A, t = transform
    return np.asarray(points, dtype=np.float64) @ A.T + t


def invert(transform: Similarity) -> Similarity:
    """The inverse of ``(A, t)``."""
    A, t = transform
    Ai = np.linalg.inv(A)
    return Ai, -t @ Ai.T


def fit_onto(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``src`` moved by the least-squares similarity that best takes it onto ``dst``."""
    return apply(similarity_fit(src, dst), src)


def centroid_size(points: np.ndarray) -> float:
    """Root-mean-square distance of the points from their centroid (pixels)."""
    p = np.asarray(points, dtype=np.float64)
    return float(np.sqrt(((p - p.mean(axis=0)) ** 2).sum(axis=1).mean()))


def two_point_fit(src: np.ndarray, dst: np.ndarray, pair: tuple[int, int]) -> Similarity:
    """The similarity that maps points ``pair`` of ``src`` exactly onto those of ``dst``."""
    i, j = pair
    return similarity_fit(np.asarray(src)[[i, j]], np.asarray(dst)[[i, j]])


def procrustes(shapes: np.ndarray, *, tol: float = 1e-10, max_iter: int = 100) -> np.ndarray:
    """Generalised Procrustes mean of many shapes, framed independently of their order.

    The shapes are aligned iteratively (translation, rotation, scale) to their
    evolving mean until it stops changing. The mean is then placed in the
    members' frame: its centroid is the mean of the members' centroids, its
    centroid size the mean of their sizes, and its rotation the circular mean
    of the members' rotations relative to it. Nothing depends on which shape
    comes first.

    Parameters
    ----------
    shapes : ndarray, shape (N, n, 2)
        ``N`` shapes of ``n`` points, ``(x, y)`` pixels.

    Returns
    -------
    ndarray, shape (n, 2)
        The mean shape in pixels.

    Examples
    --------
    >>> import numpy as np
    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> turned = 3 * square @ np.array([[0.0, -1.0], [1.0, 0.0]]).T + 5   # larger, turned and moved
    >>> mean = procrustes(np.stack([square, turned]))
    >>> round(float(np.linalg.norm(mean[0] - mean[2])), 6)  # a square's diagonal, at the members' mean size
    2.828427
    """
    shapes = np.asarray(shapes, dtype=np.float64)
    if shapes.ndim != 3 or shapes.shape[2] != 2:
        raise ValueError(f"shapes must be (N, n, 2), got {shapes.shape}")
    centred = shapes - shapes.mean(axis=1, keepdims=True)
    sizes = np.sqrt((centred ** 2).sum(axis=2).mean(axis=1))
    unit = centred / sizes[:, None, None]
    # Start from the plain mean of the unit shapes: symmetric in the inputs,
    # unlike the usual "align to the first shape".
    mean = unit.mean(axis=0)
    mean /= centroid_size(mean)
    aligned = unit
    for _ in range(max_iter):
        aligned = np.stack([fit_onto(u, mean) for u in unit])
        new = aligned.mean(axis=0)
        new -= new.mean(axis=0)
        new /= centroid_size(new)
        # Keep the mean's orientation fixed by fitting it back to the previous one.
        new = fit_onto(new, mean)
        new /= centroid_size(new)
        change = np.abs(new - mean).max()
        mean = new
        if change < tol:
            break
    return frame_like_members(mean, shapes)


def frame_like_members(mean: np.ndarray, shapes: np.ndarray) -> np.ndarray:
    """Place a shape at the members' mean centroid, mean size and mean orientation.

    ``mean`` is ``(n, 2)`` (any position/scale), ``shapes`` is ``(N, n, 2)``
    pixels. Orientation is the circular mean of the rotation angles of the
    least-squares similarities taking ``mean`` onto each member.
    """
    shapes = np.asarray(shapes, dtype=np.float64)
    base = mean - mean.mean(axis=0)
    base = base / centroid_size(base)
    angles = []
    for s in shapes:
        A, _ = similarity_fit(base, s)
        angles.append(np.arctan2(A[1, 0], A[0, 0]))
    angles = np.asarray(angles)
    theta = np.arctan2(np.sin(angles).mean(), np.cos(angles).mean())
    c, s_ = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s_], [s_, c]])
    size = np.mean([centroid_size(s) for s in shapes])
    centre = shapes.mean(axis=1).mean(axis=0)
    return base @ R.T * size + centre


def mean_shape(shapes: np.ndarray, align: str = "procrustes", pair: tuple[int, int] | None = None) -> np.ndarray:
    """The prototype shape (eq. 1) of ``(N, n, 2)`` shapes, ``(x, y)`` pixels.

    Parameters
    ----------
    shapes : ndarray, shape (N, n, 2)
        ``(x, y)`` pixels.
    align : {"procrustes", "two-point", "none"}, optional
        ``"procrustes"`` (generalised Procrustes mean, order-free framing; :func:`procrustes`),
        ``"two-point"`` (each shape moved so its points ``pair``, the pupils
        of the layout, land on the members' mean positions of those points,
        then averaged), or ``"none"`` (plain mean of the coordinates).
    pair : (int, int), optional
        The two points of ``"two-point"``.

    Returns
    -------
    ndarray, shape (n, 2)

    Examples
    --------
    >>> import numpy as np
    >>> a = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 2.0]])
    >>> mean_shape(np.stack([a, a + [4, 0]]), align="none").tolist()
    [[2.0, 0.0], [4.0, 0.0], [3.0, 2.0]]
    """
    shapes = np.asarray(shapes, dtype=np.float64)
    if align == "procrustes":
        return procrustes(shapes)
    if align == "two-point":
        if pair is None:
            raise ValueError("two-point alignment needs the pair of points to align (the pupils)")
        target = shapes[:, list(pair)].mean(axis=0)
        ref = np.zeros_like(shapes[0])
        ref[list(pair)] = target
        moved = [apply(two_point_fit(s, ref, pair), s) for s in shapes]
        return np.mean(moved, axis=0)
    if align == "none":
        return shapes.mean(axis=0)
    raise ValueError(f"unknown alignment {align!r} (use procrustes, two-point or none)")
