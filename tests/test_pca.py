"""The one PCA: known answers on planted low-rank data, streaming equals batch, files without pickle."""

import numpy as np
import pytest

from facetex.stats import pca as pca_module
from facetex.core.errors import FacetexError
from facetex.stats.pca import PCAModel


def _planted(n=200, d=30, seed=0, sds=(10.0, 4.0, 1.5), noise=1e-3):
    rng = np.random.default_rng(seed)
    basis, _ = np.linalg.qr(rng.normal(size=(d, len(sds))))
    scores = rng.normal(size=(n, len(sds))) * sds
    mean = rng.normal(size=d) * 5
    return mean + scores @ basis.T + rng.normal(0, noise, (n, d)), basis.T, np.array(sds) ** 2, mean


def _angle(a, b):
    """Largest principal angle between the row spaces of a and b, radians."""
    qa, _ = np.linalg.qr(a.T)
    qb, _ = np.linalg.qr(b.T)
    s = np.linalg.svd(qa.T @ qb, compute_uv=False)
    return float(np.arccos(np.clip(s.min(), -1, 1)))


def test_planted_modes_and_variances_are_recovered():
    X, basis, var, mean = _planted()
    model = PCAModel.fit(X, 3)
    assert _angle(model.components, basis) < 0.01
    assert np.allclose(model.variances, np.var(X @ model.components.T, axis=0, ddof=1))
    assert np.allclose(model.variances / var, 1, atol=0.25)  # sampling error of 200 draws
    assert np.allclose(model.mean, X.mean(axis=0))
    assert PCAModel.fit(X, 0.999).n_components == 3  # a variance target finds the planted rank


def test_project_and_reconstruct_with_all_modes_reproduce_the_samples():
    X, *_ = _planted(n=40, d=12, noise=0.5)
    model = PCAModel.fit(X)
    assert model.n_components == 12
    rel = np.abs(model.reconstruct(X) - X).max() / np.abs(X).max()
    assert rel < 1e-6
    assert np.allclose(model.instance(model.project(X)), X)
    assert np.allclose(model.component(0, 2.0), model.mean + 2 * np.sqrt(model.variances[0]) * model.components[0])
    b = model.from_sd(np.full(12, 5.0))
    assert np.allclose(model.to_sd(model.clamp(b)), 3.0)


@pytest.mark.parametrize("d, limit", [(12, 4096), (40, 10)])  # exact covariance, and the merged SVD
def test_streamed_fit_equals_a_batch_svd(monkeypatch, d, limit):
    monkeypatch.setattr(pca_module, "COVARIANCE_LIMIT", limit)
    X, *_ = _planted(n=90, d=d, noise=0.3)
    streamed = PCAModel.fit(iter(list(X[:7]) + [X[7:40], X[40:]]), 5)  # vectors and batches
    Xc = X - X.mean(axis=0)
    _, s, vt = np.linalg.svd(Xc, full_matrices=False)
    assert _angle(streamed.components, vt[:5]) < 1e-3
    assert np.allclose(streamed.variances, s[:5] ** 2 / (len(X) - 1), rtol=1e-6)
    assert np.isclose(streamed.total_variance, (s ** 2).sum() / (len(X) - 1))


def test_model_files_round_trip_without_pickle(tmp_path):
    X, *_ = _planted(n=30, d=8)
    model = PCAModel.fit(X, 3)
    model.save(tmp_path / "m.npz")
    back = PCAModel.load(tmp_path / "m.npz")
    assert np.array_equal(back.components, model.components) and back.n_samples == 30
    (tmp_path / "bad.npz").write_bytes(b"junk")
    with pytest.raises(FacetexError, match="bad.npz"):
        PCAModel.load(tmp_path / "bad.npz")
    with pytest.raises(FacetexError, match="at least 2"):
        PCAModel.fit(X[:1])


def test_variation_about_a_known_centre():
    X, *_ = _planted(n=60, d=10, noise=0.2)
    c = X.mean(axis=0) + 0.3
    model = PCAModel.fit(X, centre=c)
    _, s, vt = np.linalg.svd(X - c, full_matrices=False)  # what the old shape model computed
    assert np.array_equal(model.mean, c) and _angle(model.components[:3], vt[:3]) < 1e-6
    assert np.allclose(model.variances[:3], s[:3] ** 2 / 59)
