"""The age instruments behind ``studies/perceived_age.py``: an exact shift by the groups' difference reads 1."""

import numpy as np
import pytest



@pytest.fixture(scope="module")
def bench():
    import importlib

    return importlib.import_module("studies.perceived_age")


def _population(n=60, seed=3):
    """Faces whose log age is linear in their features (plus noise), ages 18-60."""
    rng = np.random.default_rng(seed)
    parts = {"shape": 12, "colour": 8, "texture": 16}
    feats = [{p: rng.standard_normal(d) for p, d in parts.items()} for _ in range(n)]
    w = {p: rng.standard_normal(d) / np.sqrt(d) for p, d in parts.items()}
    z = np.array([sum(f[p] @ w[p] for p in parts) for f in feats])
    z = (z - z.mean()) / z.std() + 0.5 * rng.standard_normal(n)
    ages = np.clip(np.exp(np.log(30) + 0.3 * z), 18, 60)
    order = np.argsort(ages)
    return feats, ages, [int(k) for k in order[:15]], [int(k) for k in order[-12:]]


def test_exact_shift_reads_one_for_a_log_age_model(bench):
    feats, ages, young, old = _population()
    reader = bench.Reader("model", None, bench.ModelAgeProxy(feats, ages), bench.mean_features, feats, young, old)
    ageing, rejuvenation = reader.exact_shift(young, old)
    assert ageing == pytest.approx(1.0, abs=1e-9) and rejuvenation == pytest.approx(1.0, abs=1e-9)
    # The same shift measured in years, against the gap in years, is not 1: the held-out starting points are
    # pulled towards the middle of the range, and a log-age model's change in years grows with that start.
    proxy = reader.proxy
    gap = np.array([proxy.read(f, reader.mean_old) - proxy.read(f, reader.mean_young) for f in reader.folds])
    moved = {p: feats[young[0]][p] + reader.mean_old[p] - reader.mean_young[p] for p in feats[0]}
    years = (proxy.predict(young[0], moved) - reader.held[young[0]]) / gap[proxy.fold_of[young[0]]]
    start = reader.held[young[0]] / np.exp(np.mean([np.log(proxy.read(f, reader.mean_young)) for f in reader.folds]))
    assert years == pytest.approx(start, rel=0.05) and abs(start - 1) > 0.02


def test_exact_shift_reads_one_for_a_linear_model(bench):
    feats, ages, young, old = _population(seed=5)
    x = [np.concatenate([f[p] for p in sorted(f)]) for f in feats]
    reader = bench.Reader("proxy", None, bench.AgeProxy(np.stack(x), ages), lambda v: np.mean(v, axis=0), x, young, old)
    assert reader.exact_shift(young, old) == pytest.approx((1.0, 1.0), abs=1e-9)
