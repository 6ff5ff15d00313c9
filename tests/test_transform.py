import numpy as np

from conftest import grid_points, smooth_image
from facetex import alignment as align
from facetex.face import Face
from facetex.template import Template
from facetex.transform import transform, transformed_shape


def _face(img, pts):
    return Face(Template(pts), img)


def _sim(points, s, a, t):
    c, si = np.cos(a), np.sin(a)
    return align.apply((s * np.array([[c, -si], [si, c]]), np.asarray(t)), points)


def test_zero_amounts_leave_the_subject_unchanged():
    img = smooth_image(60, 80)
    pts = grid_points(60, 80)
    rng = np.random.default_rng(0)
    p1 = _face(smooth_image(60, 80, 1), pts + rng.normal(0, 2, pts.shape))
    p2 = _face(smooth_image(60, 80, 2), pts + rng.normal(0, 2, pts.shape))
    out = transform(_face(img, pts), p1, p2, shape=0, colour=0, texture=0)
    assert np.abs(out.image - img).max() < 1e-4 and np.allclose(out.template.points, pts)


def test_equal_prototypes_change_nothing():
    img = smooth_image(60, 80)
    pts = grid_points(60, 80)
    p = _face(smooth_image(60, 80, 5), pts + 3)
    out = transform(_face(img, pts), p, p, shape=2.0, colour=-1.5, texture=0)
    assert np.abs(out.image - img).max() < 1e-4 and np.allclose(out.template.points, pts)


def test_colour_is_subject_plus_amount_times_difference():
    pts = grid_points(40, 40)
    s, c1, c2 = (smooth_image(40, 40, k) for k in (0, 1, 2))
    for beta in (1.0, 0.5, 2.0, -1.0):
        out = transform(_face(s, pts), _face(c1, pts), _face(c2, pts), shape=0, colour=beta, texture=0)
        assert np.abs(out.image - (s + beta * (c2 - c1))).max() < 1e-4


def test_shape_follows_eq4_after_similarity_fit():
    rng = np.random.default_rng(3)
    subject = grid_points(100, 100) + rng.normal(0, 2, (25, 2))
    p1 = grid_points(100, 100)
    delta = rng.normal(0, 3, p1.shape)
    p2 = p1 + delta
    # Move the prototypes by arbitrary similarities: the result must not care.
    p1m, p2m = _sim(p1, 1.3, 0.2, [10, 5]), _sim(p2, 0.7, -0.1, [-4, 30])
    for a in (0.0, 1.0, 2.0, -1.0):
        new = transformed_shape(subject, p1m, p2m, a)
        expect = subject + a * (align.fit_onto(p2, subject) - align.fit_onto(p1, subject))
        assert np.abs(new - expect).max() < 1e-9
    d1 = transformed_shape(subject, p1, p2, 1.0) - subject
    d2 = transformed_shape(subject, p1, p2, 2.0) - subject
    assert np.allclose(d2, 2 * d1) and np.abs(d1).max() > 1.0


def test_transform_moves_points_and_pixels_together():
    h, w = 80, 80
    pts = grid_points(h, w)
    img = smooth_image(h, w)
    p1 = pts.copy()
    p2 = pts.copy()
    p2[12] += (6, 0)  # the destination prototype has its centre point further right
    out = transform(_face(img, pts), _face(img, p1), _face(img, p2), shape=1.0, colour=0.0, texture=0)
    moved = out.template.points[12] - pts[12]
    assert moved[0] > 4  # the similarity fit absorbs a little of the 6 px
    # the pixel that was at the subject's point 12 is now at the new point 12
    x0, y0 = pts[12]
    x1, y1 = out.template.points[12]
    from facetex.warp import remap
    before = remap(img, np.float32([[x0]]), np.float32([[y0]]))
    after = remap(out.image, np.float32([[x1]]), np.float32([[y1]]))
    assert np.abs(before - after).max() < 0.02
