import numpy as np

from facetex.geometry import alignment as align


def _sim(scale, angle, t):
    c, s = np.cos(angle), np.sin(angle)
    return scale * np.array([[c, -s], [s, c]]), np.asarray(t, float)


def test_similarity_fit_recovers_known_transform():
    rng = np.random.default_rng(1)
    src = rng.uniform(0, 100, (30, 2))
    true = _sim(1.7, 0.4, [12.0, -5.0])
    A, t = align.similarity_fit(src, align.apply(true, src))
    assert np.allclose(A, true[0]) and np.allclose(t, true[1])


def test_similarity_fit_is_least_squares():
    rng = np.random.default_rng(2)
    src = rng.uniform(0, 100, (40, 2))
    dst = align.apply(_sim(0.8, -0.3, [3, 4]), src) + rng.normal(0, 2, src.shape)
    best = ((align.fit_onto(src, dst) - dst) ** 2).sum()
    A, t = align.similarity_fit(src, dst)
    for d in (1e-3, -1e-3):  # any perturbation of the parameters does worse
        for k in range(4):
            p = np.array([A[0, 0], A[1, 0], *t])
            p[k] += d
            A2 = np.array([[p[0], -p[1]], [p[1], p[0]]])
            assert ((src @ A2.T + p[2:] - dst) ** 2).sum() > best


def test_two_point_fit_is_exact_on_the_pair():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0, 100, (5, 2)), rng.uniform(0, 100, (5, 2))
    moved = align.apply(align.two_point_fit(a, b, (0, 1)), a)
    assert np.allclose(moved[:2], b[:2])


def test_procrustes_mean_of_similar_copies_is_the_shape_at_mean_frame():
    rng = np.random.default_rng(4)
    base = rng.uniform(-50, 50, (20, 2))
    sims = [_sim(s, a, t) for s, a, t in [(1.0, 0.1, [100, 100]), (2.0, -0.1, [300, 200]), (1.5, 0.0, [200, 0])]]
    shapes = np.stack([align.apply(s, base) for s in sims])
    mean = align.procrustes(shapes)
    # Same shape as base (up to similarity) ...
    assert np.abs(align.fit_onto(base, mean) - mean).max() < 1e-8
    # ... at the members' mean centroid, mean size and mean angle (0.0).
    assert np.allclose(mean.mean(axis=0), shapes.mean(axis=1).mean(axis=0))
    assert np.isclose(align.centroid_size(mean), np.mean([align.centroid_size(s) for s in shapes]))
    A, _ = align.similarity_fit(base, mean)
    assert abs(np.arctan2(A[1, 0], A[0, 0])) < 1e-8


def test_procrustes_does_not_depend_on_order():
    rng = np.random.default_rng(5)
    base = rng.uniform(-50, 50, (30, 2))
    shapes = np.stack([align.apply(_sim(rng.uniform(0.8, 1.2), rng.uniform(-0.3, 0.3), rng.uniform(0, 200, 2)),
                                   base + rng.normal(0, 3, base.shape)) for _ in range(12)])
    m1 = align.procrustes(shapes)
    m2 = align.procrustes(shapes[::-1])
    m3 = align.procrustes(shapes[rng.permutation(12)])
    assert np.abs(m1 - m2).max() < 1e-6 and np.abs(m1 - m3).max() < 1e-6


def test_mean_shape_modes():
    rng = np.random.default_rng(6)
    shapes = rng.uniform(0, 100, (5, 10, 2))
    assert np.allclose(align.mean_shape(shapes, "none"), shapes.mean(axis=0))
    tp = align.mean_shape(shapes, "two-point", (0, 1))
    assert np.allclose(tp[:2], shapes[:, :2].mean(axis=0))
