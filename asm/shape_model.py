"""Point distribution model: Procrustes-aligned shapes, PCA, constrained fits.

Shapes are ``(n, 2)`` arrays of ``(x, y)`` points. The model lives in *model
units*: the mean shape is centred on the origin with unit centroid size. A
shape is ``x = mean + modes.T @ b`` (flattened ``(x0, y0, x1, y1, ...)``);
an image shape is a similarity *pose* of a model shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facetex.geometry import alignment as align

#: Default fraction of the shape variance kept by the modes (asm.Settings uses these).
VARIANCE_KEPT = 0.95
#: Default bound on each parameter: |b_i| <= LIMIT * sqrt(lambda_i).
LIMIT = 2.0


@dataclass
class ShapeModel:
    """A point distribution model.

    Attributes
    ----------
    mean : ndarray, shape (n, 2)
        Mean shape, model units (centred, unit centroid size).
    modes : ndarray, shape (k, 2n)
        Orthonormal modes of variation (rows).
    variances : ndarray, shape (k,)
        Variance of the training shapes along each mode (lambda_i).
    limit : float
        Constraint ``|b_i| <= limit * sqrt(lambda_i)``.
    """

    mean: np.ndarray
    modes: np.ndarray
    variances: np.ndarray
    limit: float = LIMIT

    @property
    def n_points(self) -> int:
        return len(self.mean)

    @property
    def n_modes(self) -> int:
        return len(self.variances)

    def shape(self, b: np.ndarray | None = None) -> np.ndarray:
        """The model shape ``(n, 2)`` for parameters ``b`` (default: the mean)."""
        if b is None or len(b) == 0:
            return self.mean.copy()
        return self.mean + (b @ self.modes).reshape(-1, 2)

    def constrain(self, b: np.ndarray) -> np.ndarray:
        """Clip every ``b_i`` to ``+-limit * sqrt(lambda_i)``."""
        bound = self.limit * np.sqrt(self.variances)
        return np.clip(b, -bound, bound)

    def project(self, shape_model_units: np.ndarray) -> np.ndarray:
        """Parameters ``b`` of the closest model shape to ``(n, 2)`` points already in model units."""
        # Tangent-space projection: scale so that y . mean = mean . mean.
        y = shape_model_units.ravel()
        m = self.mean.ravel()
        y = y / max(float(y @ m), 1e-12) * float(m @ m)
        return self.modes @ (y - m)

    def fit(self, points: np.ndarray, weights: np.ndarray | None = None, iterations: int = 8,
            b: np.ndarray | None = None) -> tuple[np.ndarray, align.Similarity]:
        """Constrained pose + shape fit to image points (Cootes' iteration).

        Parameters
        ----------
        points : ndarray, shape (n, 2)
            Target ``(x, y)`` points in image pixels.
        weights : ndarray, shape (n,), optional
            Confidence per point for the pose fit.

        Returns
        -------
        b : ndarray, shape (k,)
            Constrained shape parameters.
        pose : (A, t)
            Similarity taking model units to image pixels.
        """
        b = np.zeros(self.n_modes) if b is None else b.copy()
        pose = None
        for _ in range(iterations):
            x = self.shape(b)
            pose = align.similarity_fit(x, points, weights)
            y = align.apply(align.invert(pose), points)
            new_b = self.constrain(self.project(y))
            if np.abs(new_b - b).max() < 1e-6:
                b = new_b
                break
            b = new_b
        pose = align.similarity_fit(self.shape(b), points, weights)
        return b, pose

    def to_arrays(self, prefix: str = "shape_") -> dict:
        return {f"{prefix}mean": self.mean, f"{prefix}modes": self.modes,
                f"{prefix}variances": self.variances, f"{prefix}limit": np.array(self.limit)}

    @classmethod
    def from_arrays(cls, arrays, prefix: str = "shape_") -> "ShapeModel":
        return cls(np.asarray(arrays[f"{prefix}mean"]), np.asarray(arrays[f"{prefix}modes"]),
                   np.asarray(arrays[f"{prefix}variances"]), float(arrays[f"{prefix}limit"]))


def align_shapes(shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalised Procrustes alignment into model units.

    Returns the mean ``(n, 2)`` (centred, unit centroid size) and every shape
    aligned to it ``(N, n, 2)``.
    """
    mean = align.procrustes(shapes)
    mean = mean - mean.mean(axis=0)
    mean /= align.centroid_size(mean)
    aligned = np.stack([align.fit_onto(s, mean) for s in shapes])
    return mean, aligned


def train_shape_model(shapes: np.ndarray, variance_kept: float = VARIANCE_KEPT, limit: float = LIMIT,
                      max_modes: int | None = None, mean: np.ndarray | None = None) -> ShapeModel:
    """PCA of Procrustes-aligned ``(N, n, 2)`` shapes (``(x, y)`` pixels).

    Keeps the fewest modes that explain ``variance_kept`` of the variance (at
    most ``max_modes``, and never more than ``N - 1``). ``mean``: align to
    this mean ``(n, 2)`` (model units) instead of the shapes' own Procrustes
    mean, so a model of a subset shares a larger set's frames.
    """
    from facetex.stats.pca import PCAModel

    shapes = np.asarray(shapes, dtype=np.float64)
    if mean is None:
        mean, aligned = align_shapes(shapes)
    else:
        aligned = np.stack([align.fit_onto(s, mean) for s in shapes])
    m = mean.ravel()
    # Tangent space: scale each shape so that y . mean = mean . mean
    X = np.stack([a.ravel() * float(m @ m) / float(a.ravel() @ m) for a in aligned])
    pca = PCAModel.fit(X, float(variance_kept), centre=m)  # about the Procrustes mean, in its tangent space
    k = min(pca.n_components, max_modes or pca.n_components)
    return ShapeModel(mean, pca.components[:k], pca.variances[:k], limit)
