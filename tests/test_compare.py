"""``model compare``'s statistics on inputs whose answer is known: a planted texture change, a confounder,
pure noise (the London runs are in tests/test_model.py)."""

from __future__ import annotations

import numpy as np
import pytest

from facetex.core.errors import FacetexError
from facetex.stats.compare import fdr, groups_of, model_compare, permutation_test


def test_fdr_is_benjamini_hochberg():
    p = np.array([0.001, 0.008, 0.039, 0.041, 0.042, 0.06, 0.074, 0.205, 0.212, 0.216])
    q = fdr(p)
    # by hand: p * m / rank, made monotone from the top
    want = np.minimum.accumulate((p * 10 / np.arange(1, 11))[::-1])[::-1]
    np.testing.assert_allclose(q, want)
    assert (fdr(p[::-1]) == q[::-1]).all()  # the order of the tests does not matter


def test_permutation_p_values_are_uniform_for_unrelated_features():
    rng = np.random.default_rng(7)
    X, y = rng.normal(size=(40, 400)), rng.normal(size=40)
    r, p, p_fwe = permutation_test(X, y, permutations=400, seed=1)
    assert p.min() >= 1 / 401  # never below what the permutations can resolve
    share = (p < 0.05).mean()
    assert 0.05 - 3 * np.sqrt(0.05 * 0.95 / 400) < share < 0.05 + 3 * np.sqrt(0.05 * 0.95 / 400)
    assert (p_fwe >= p).all() and (p_fwe < 0.05).sum() <= 1
    np.testing.assert_allclose(r, [np.corrcoef(X[:, j], y)[0, 1] for j in range(400)], atol=1e-12)


def test_the_same_seed_gives_the_same_p_values_and_blocks_do_not_matter(monkeypatch):
    import facetex.stats.compare as cmp

    rng = np.random.default_rng(3)
    X, y = rng.normal(size=(30, 20)), rng.normal(size=30)
    a = permutation_test(X, y, permutations=450, seed=5)
    monkeypatch.setattr(cmp, "BLOCK", 7)
    b = permutation_test(X, y, permutations=450, seed=5)
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)


def test_adjusting_for_a_confounder_removes_what_it_explains():
    rng = np.random.default_rng(11)
    n = 80
    sex = rng.integers(0, 2, n).astype(float)
    age = 30 + 8 * sex + rng.normal(0, 4, n)  # older men in this sample
    X = np.c_[sex + rng.normal(0, 0.3, n),  # a sex difference only
              0.15 * age + rng.normal(0, 0.6, n)]  # an age effect of its own
    _, p_plain, _ = permutation_test(X, age, permutations=500)
    _, p_adj, _ = permutation_test(X, age, nuisance=sex[:, None], permutations=500)
    assert p_plain[0] < 0.01 and p_adj[0] > 0.05  # the confounded feature no longer reaches significance
    assert p_plain[1] < 0.01 and p_adj[1] < 0.01  # the real one still does


def test_groups_of_a_numeric_covariate():
    v = np.array([18, 20, 22, 25, 30, 35, 40, np.nan])
    np.testing.assert_array_equal(groups_of(v, below=22, above=35), [0, 0, 0, np.nan, np.nan, 1, 1, np.nan])
    g = groups_of(v, quantile=0.25)
    assert np.nansum(g == 0) == 2 and np.nansum(g == 1) == 2
    with pytest.raises(FacetexError, match="below"):
        groups_of(v, below=35, above=22)


def _synthetic_model(n: int = 40, effect: float = 2.0, seed: int = 0):
    """A face model whose texture features are noise, plus ``effect`` SD in one subband (level 1, x) and one
    region (the upper half of the face) for the second group; and the shape and colour of pure noise."""
    from facetex.stats.model import LEVELS, FaceModel, ModelFrame
    from facetex.stats.pca import PCAModel

    g = np.linspace(120, 330, 8)
    shape = np.array([(x, y) for y in g for x in g])
    frame = ModelFrame(shape, (448, 448))
    frame._prepare(None)
    cells = np.argwhere(frame._texture_cells)
    m = len(cells)
    rng = np.random.default_rng(seed)
    group = np.repeat([0.0, 1.0], n // 2)
    texture = rng.normal(size=(n, LEVELS * 2 * m))
    upper = cells[:, 0] < np.median(cells[:, 0])
    band = 1 * 2 + 0  # level 1, orientation x: the third block of m features
    planted = np.zeros(LEVELS * 2 * m, bool)
    planted[band * m:(band + 1) * m] = upper
    texture[:, planted] += effect * group[:, None]
    parts, scores = {}, {}
    for name, X in (("texture", texture), ("shape", shape.ravel() + rng.normal(0, 2, (n, shape.size))),
                    ("colour", rng.normal(size=(n, 3 * int(frame._colour_cells.sum()))))):
        pca = PCAModel.fit(X, n - 1)
        parts[name], scores[name] = pca, pca.project(X)
    model = FaceModel(frame, parts, [f"f{i}" for i in range(n)], scores, {"group": group}, {"group": ["a", "b"]})
    return model, planted


def test_a_planted_texture_change_is_the_only_effect_found_and_where_it_was_planted():
    model, planted = _synthetic_model()
    result = model_compare(model, "group", permutations=2000, seed=0)  # p resolves 1 in 2000: q can be small
    assert result.kind == "difference"
    k = result.family("texture")
    found = result.q[k] < 0.05
    assert found[planted].mean() > 0.9  # nearly every planted cell
    assert found[~planted].sum() <= 0.1 * found.sum()  # false discoveries: the few the FDR allows (5 % expected)
    strict = result.p_fwe[k] < 0.05  # family-wise: the planted band and region, and nothing else
    assert strict[planted].mean() > 0.85 and not strict[~planted].any()
    rows = [r for r in result.rows() if r["part"] == "texture" and r["p_fwe"] < 0.05]
    assert {(r["level"], r["orientation"]) for r in rows} == {(1, "x")}
    band = result.family("texture band")
    assert [r for r in np.flatnonzero(result.q[band] < 0.05)] == [2]  # the whole-face band: level 1 x alone
    d = result.effect[k][planted].mean()
    assert 1.4 < d < 2.6  # the planted 2 SD, as a standardised difference
    for part in ("shape", "colour"):
        assert (result.q[result.family(part)] >= 0.05).all()


def test_bad_requests_are_one_line_errors():
    model, _ = _synthetic_model(n=12)
    with pytest.raises(FacetexError, match="no covariate 'age'"):
        model_compare(model, "age")
    with pytest.raises(FacetexError, match="cannot also be adjusted"):
        model_compare(model, "group", adjust=["group"])
    model.covariates["constant"] = np.ones(12)
    with pytest.raises(FacetexError, match="1 distinct value"):
        model_compare(model, "constant")
    model.covariates["few"] = np.array([0.0, 1, 1] + [np.nan] * 9)
    with pytest.raises(FacetexError, match="at least 6"):
        model_compare(model, "few")


def test_a_reader_that_stops_early_is_not_an_error(tmp_path):
    """``facetex model compare ... | head -1``: the summary's later lines meet a closed pipe; the command
    ends quietly (141, as a shell reports SIGPIPE), with its files written and nothing on stderr."""
    import subprocess
    import sys

    import facetex as ft
    import training_templates

    faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    faces += [ft.mirror(f) for f in faces]
    ft.model_build(faces, covariates={"age": [40, 41, 20, 21] * 2}).save(tmp_path / "m.npz")
    proc = subprocess.Popen([sys.executable, "-m", "facetex", "model", "compare", str(tmp_path / "m.npz"),
                             "--covariate", "age", "--permutations", "20", "-o", str(tmp_path / "out")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # before the command prints anything
    err = proc.stderr.read().decode()
    assert proc.wait() == 141 and err == "", err
    assert (tmp_path / "out" / "effects.csv").exists()
