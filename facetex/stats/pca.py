"""One principal component analysis for every model in facetex (shape, colour, texture, the ASM).

:class:`PCAModel` follows the conventions users know from menpo and
scikit-learn: ``fit`` on vectors (an array or any stream of batches), a
variance target or a number of components, ``project`` / ``reconstruct``,
``instance`` from weights, ``component(i, scale)`` with ``scale`` in
standard deviations, weights clamped to +-3 SD, and ``save`` / ``load`` as
plain ``.npz`` arrays (no pickle).

Fitting streams: memory does not grow with the number of samples. While the
dimension is modest (``d <= COVARIANCE_LIMIT``) the exact covariance is
accumulated, batch by batch, in float64; above it, each batch's SVD is merged
into the running one (the incremental SVD of Ross et al., as in
scikit-learn's ``IncrementalPCA``), keeping at most ``max_components``.
On the same data both equal a batch SVD.

    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(50, 3)) @ np.diag([5.0, 2.0, 0.1])
    >>> model = PCAModel.fit(X, n_components=0.99)
    >>> model.n_components   # the third axis (SD 0.1) holds under 1 % of the variance
    2
    >>> bool(np.abs(model.reconstruct(X) - X).max() < 0.5)
    True
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from facetex.core.errors import FacetexError

COVARIANCE_LIMIT = 4096
CLAMP_SD = 3.0
FORMAT = "facetex-pca-1"


@dataclass(frozen=True, eq=False)
class PCAModel:
    """A linear model of variation: ``x = mean + weights @ components``.

    Attributes
    ----------
    mean : ndarray, shape (d,)
    components : ndarray, shape (k, d)
        Orthonormal rows, by decreasing variance.
    variances : ndarray, shape (k,)
        Variance of the training samples along each component (ddof = 1).
    total_variance : float
        Variance of the training samples summed over all ``d`` dimensions.
    n_samples : int

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> samples = rng.normal(size=(200, 1)) * [3.0, 0.0, 1.0] + rng.normal(scale=0.01, size=(200, 3))
    >>> model = PCAModel.fit(samples, 0.99)
    >>> model.n_components, np.round(np.abs(model.components[0]), 2).tolist()
    (1, [0.95, 0.0, 0.32])
    >>> x = model.instance([2.0])               # the mean plus 2 along the first component
    >>> bool(np.allclose(model.project(x), [2.0]))
    True
    >>> sd = float(np.sqrt(model.variances[0]))
    >>> bool(np.allclose(model.component(0, 2.0 / sd), x))  # the same, as a scale in standard deviations
    True
    """

    mean: np.ndarray
    components: np.ndarray
    variances: np.ndarray
    total_variance: float
    n_samples: int

    # ---------------------------------------------------------------- fitting
    @classmethod
    def fit(cls, samples, n_components: int | float | None = None, *, batch: int = 256,
            max_components: int | None = None, centre: np.ndarray | None = None) -> "PCAModel":
        """Fit to ``samples``: an ``(N, d)`` array, or an iterable of ``(n_i, d)`` batches or ``(d,)`` vectors.

        ``n_components``: a whole number of components, a fraction of the
        variance to keep (0 < f <= 1: the fewest components reaching it), or
        None (all that carry variance, at most ``N - 1``). ``centre``: a known
        mean to vary about (a shape model's Procrustes mean in its tangent
        space) instead of the samples' own.
        """
        acc = PCAAccumulator(max_components, centre)
        for block in _batches(samples, batch):
            acc.add(block)
        return acc.model(n_components)

    @property
    def n_components(self) -> int:
        return len(self.variances)

    @property
    def n_features(self) -> int:
        return len(self.mean)

    @property
    def variance_ratio(self) -> np.ndarray:
        """Fraction of the total variance along each component, ``(k,)``."""
        return self.variances / max(self.total_variance, 1e-300)

    # ---------------------------------------------------------------- use
    def project(self, x: np.ndarray) -> np.ndarray:
        """Weights of ``x`` (``(d,)`` or ``(N, d)``) on the components: ``(k,)`` or ``(N, k)``."""
        return (np.asarray(x, dtype=np.float64) - self.mean) @ self.components.T

    def instance(self, weights: np.ndarray) -> np.ndarray:
        """The vector ``mean + weights @ components`` for ``(k',)`` or ``(N, k')`` weights (k' <= k)."""
        w = np.asarray(weights, dtype=np.float64)
        return self.mean + w @ self.components[: w.shape[-1]]

    def reconstruct(self, x: np.ndarray, n: int | None = None) -> np.ndarray:
        """``x`` projected on the first ``n`` components (default all) and back."""
        n = self.n_components if n is None else n
        return self.instance(self.project(x)[..., :n])

    def component(self, i: int, scale: float = 1.0) -> np.ndarray:
        """The mean moved ``scale`` standard deviations along component ``i``."""
        return self.mean + scale * np.sqrt(self.variances[i]) * self.components[i]

    def to_sd(self, weights: np.ndarray) -> np.ndarray:
        """Weights in standard deviations of each component."""
        return np.asarray(weights) / np.sqrt(np.maximum(self.variances[: np.shape(weights)[-1]], 1e-300))

    def from_sd(self, sd: np.ndarray) -> np.ndarray:
        return np.asarray(sd) * np.sqrt(self.variances[: np.shape(sd)[-1]])

    def clamp(self, weights: np.ndarray, limit: float = CLAMP_SD) -> np.ndarray:
        """Weights limited to +-``limit`` standard deviations (plausible faces)."""
        bound = limit * np.sqrt(self.variances[: np.shape(weights)[-1]])
        return np.clip(weights, -bound, bound)

    def truncated(self, n: int) -> "PCAModel":
        return PCAModel(self.mean, self.components[:n], self.variances[:n], self.total_variance, self.n_samples)

    # ---------------------------------------------------------------- files
    def to_arrays(self, prefix: str = "") -> dict:
        return {f"{prefix}format": np.array(FORMAT), f"{prefix}mean": self.mean,
                f"{prefix}components": self.components, f"{prefix}variances": self.variances,
                f"{prefix}total_variance": np.array(self.total_variance), f"{prefix}n_samples": np.array(self.n_samples)}

    @classmethod
    def from_arrays(cls, a, prefix: str = "") -> "PCAModel":
        mean = np.asarray(a[f"{prefix}mean"], dtype=np.float64)
        comp = np.asarray(a[f"{prefix}components"], dtype=np.float64)
        var = np.asarray(a[f"{prefix}variances"], dtype=np.float64)
        if comp.ndim != 2 or comp.shape[1] != mean.shape[0] or var.shape != (comp.shape[0],):
            raise ValueError("PCA arrays of inconsistent sizes")
        return cls(mean, comp, var, float(a[f"{prefix}total_variance"]), int(a[f"{prefix}n_samples"]))

    def save(self, path: str | os.PathLike) -> None:
        from facetex.io.npz import save_npz

        save_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "PCAModel":
        from facetex.io.npz import load_npz

        a = load_npz(path, "PCA model file")
        try:
            if str(a["format"]) != FORMAT:
                raise ValueError("not a facetex PCA file")
            return cls.from_arrays(a)
        except (KeyError, ValueError) as exc:
            raise FacetexError(f"malformed PCA model file ({exc})", path) from None


def _batches(samples, batch: int):
    if isinstance(samples, np.ndarray):
        X = np.atleast_2d(samples)
        for i in range(0, len(X), batch):
            yield X[i:i + batch]
        return
    pending = []
    for s in samples:
        s = np.asarray(s, dtype=np.float64)
        if s.ndim == 2:
            if pending:
                yield np.stack(pending)
                pending = []
            yield s
            continue
        pending.append(s)
        if len(pending) >= batch:
            yield np.stack(pending)
            pending = []
    if pending:
        yield np.stack(pending)


class PCAAccumulator:
    """Streaming first and second moments: exact covariance, or a merged SVD for large ``d``.

    ``add(batch)`` as samples arrive (``(n_i, d)``), then ``model(n_components)``: several models can
    be fitted from one pass over the faces.
    """

    def __init__(self, max_components: int | None = None, centre: np.ndarray | None = None):
        self.n = 0
        self.centre = None if centre is None else np.asarray(centre, dtype=np.float64).ravel()
        self.mean = None if centre is None else self.centre.copy()
        self.max_components = max_components
        self.cov = None          # d <= COVARIANCE_LIMIT: sum of (x - mean)(x - mean)^T
        self.s = self.vt = None  # otherwise: singular values and rows of the centred data so far
        self.ss = 0.0            # sum of squared deviations (total variance * (n - 1))

    def add(self, X: np.ndarray) -> None:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[0] == 0:
            return
        if not np.isfinite(X).all():
            raise FacetexError("PCA samples must be finite")
        m, d = X.shape
        if self.mean is None:
            self.mean = np.zeros(d)
        elif d != len(self.mean):
            raise FacetexError(f"PCA samples of {d} values after samples of {len(self.mean)}")
        bmean = X.mean(axis=0) if self.centre is None else self.centre
        n0, n1 = self.n, self.n + m
        delta = bmean - self.mean  # 0 about a fixed centre
        Xc = X - bmean
        correction = np.sqrt(n0 * m / n1) * delta  # the shift between the old and the batch means
        self.ss += float((Xc ** 2).sum()) + float(n0 * m / n1 * (delta ** 2).sum())
        if d <= COVARIANCE_LIMIT:
            if self.cov is None:
                self.cov = np.zeros((d, d))
            self.cov += Xc.T @ Xc + np.outer(correction, correction)
        else:  # merge: SVD of [old scaled rows; centred batch; mean correction]
            parts = [Xc, correction[None, :]]
            if self.s is not None:
                parts.insert(0, self.s[:, None] * self.vt)
            _, s, vt = np.linalg.svd(np.vstack(parts), full_matrices=False)
            keep = len(s) if self.max_components is None else min(len(s), self.max_components)
            self.s, self.vt = s[:keep], vt[:keep]
        self.mean = self.mean + delta * (m / n1)
        self.n = n1

    def model(self, n_components) -> PCAModel:
        if self.n < 2:
            raise FacetexError(f"a PCA needs at least 2 samples, got {self.n}")
        dof = self.n - 1
        if self.cov is not None:
            w, v = np.linalg.eigh(self.cov / dof)
            order = np.argsort(w)[::-1]
            variances, components = np.maximum(w[order], 0), v[:, order].T
        else:
            variances, components = self.s ** 2 / dof, self.vt
        total = self.ss / dof
        useful = int((variances > 1e-12 * max(total, 1e-300)).sum())
        useful = min(useful, dof)
        if n_components is None:
            k = useful
        elif isinstance(n_components, float) and 0 < n_components <= 1:
            frac = np.cumsum(variances[:useful]) / max(total, 1e-300)
            k = min(int(np.searchsorted(frac, n_components - 1e-12) + 1), useful)
        else:
            k = min(int(n_components), useful)
        comps = components[:k].copy()
        # A sign convention, so refits agree: each component's largest coefficient is positive.
        signs = np.sign(comps[np.arange(k), np.abs(comps).argmax(axis=1)])
        comps *= np.where(signs == 0, 1, signs)[:, None]
        return PCAModel(self.mean.copy(), comps, variances[:k].copy(), total, self.n)
