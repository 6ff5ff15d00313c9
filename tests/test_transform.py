import numpy as np
import pytest

from conftest import grid_points, smooth_image
from facetex.geometry import alignment as align
from facetex.types.face import Face
from facetex.types.template import Template
from facetex.synthesis.transform import transform, transformed_shape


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


def test_shared_read_only_prototypes_are_analysed_once_and_give_the_same_result():
    from facetex.core.context import Context

    pts = grid_points(96, 128)
    rng = np.random.default_rng(4)
    noisy = lambda seed: np.clip(smooth_image(96, 128, seed) + rng.normal(0, 0.05, (96, 128, 1)), 0, 1).astype(
        np.float32)
    subject = _face(noisy(0), pts)
    fresh = [_face(noisy(k), pts + rng.normal(0, 2, pts.shape)) for k in (1, 2)]
    expected = transform(subject, *fresh, texture=1.0, region="all").image
    shared = []
    for f in fresh:
        img = f.image.copy()
        img.setflags(write=False)  # as a job's decoded-once prototypes are
        shared.append(_face(img, f.points))
    ctx = Context()  # a run of its own: its caches start empty
    with ctx.active():
        first = transform(subject, *shared, texture=1.0, region="all").image
        kept = len(ctx.analyses)
        again = transform(subject, *shared, texture=1.0, region="all").image
    # the two prototypes at octaves and at half octaves, not the subject
    assert kept == 4 and len(ctx.analyses) == 4
    assert np.array_equal(first, expected) and np.array_equal(again, expected)


def test_colour_is_subject_plus_amount_times_difference():
    pts = grid_points(40, 40)
    s, c1, c2 = (smooth_image(40, 40, k) for k in (0, 1, 2))
    for beta in (1.0, 0.5, 2.0, -1.0):
        out = transform(_face(s, pts), _face(c1, pts), _face(c2, pts), shape=0, colour=beta, texture=0,
                        region="all")
        assert np.abs(out.image - (s + beta * (c2 - c1))).max() < 1e-4
        head = transform(_face(s, pts), _face(c1, pts), _face(c2, pts), shape=0, colour=beta, texture=0)
        inside = _inside_hull(pts, (40, 40))
        assert np.abs(head.image - out.image)[inside].max() < 1e-4  # the head mask changes nothing inside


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
    from facetex.geometry.warp import remap
    before = remap(img, np.float32([[x0]]), np.float32([[y0]]))
    after = remap(out.image, np.float32([[x1]]), np.float32([[y1]]))
    assert np.abs(before - after).max() < 0.02


def _inside_hull(pts, size, grow=0.0):
    import cv2

    from facetex.geometry.masks import outlines_alpha

    hull = cv2.convexHull(np.asarray(pts, np.float32), returnPoints=False).ravel()
    return outlines_alpha(pts, [hull], size, smooth=False, expand=grow) > 0


def test_the_head_region_leaves_the_background_exactly_alone():
    h, w = 120, 120
    pts = grid_points(h, w, margin=0.35)
    rng = np.random.default_rng(1)
    subject = _face(smooth_image(h, w, 0), pts)
    p1 = _face(smooth_image(h, w, 1), pts + rng.normal(0, 1.5, pts.shape))
    p2 = _face(smooth_image(h, w, 2), pts * 1.04 - 2 + rng.normal(0, 1.5, pts.shape))
    out = transform(subject, p1, p2, shape=1.0, colour=1.0, texture=1.0)
    whole = transform(subject, p1, p2, shape=1.0, colour=1.0, texture=1.0, region="all")
    from facetex.types.layout import face_scale
    from facetex.synthesis.transform import HEAD_FEATHER, HEAD_GROW

    far = ~_inside_hull(np.vstack([pts, out.points]), (h, w),
                        (HEAD_GROW + HEAD_FEATHER) * face_scale(pts, None) + 1)
    assert far.mean() > 0.2
    assert np.array_equal(out.image[far], subject.image[far])
    assert np.abs(whole.image - subject.image)[far].mean() > 0.02  # the paper's form does change it
    inside = _inside_hull(out.points, (h, w), -2)
    assert np.abs(out.image - whole.image)[inside].max() < 0.02


@pytest.mark.data
def test_transforms_leave_the_background_of_every_london_face_alone(london, prototypes):
    """Outside the hull of all template points grown by 0.3 IPD: mean change <= 1 grey level."""
    from facetex.io.faces import read_face
    from facetex.io.images import to_uint8

    young, old = prototypes["young_textured"], prototypes["old_textured"]
    worst = 0.0
    faces = sorted(london.glob("*_03.jpg"))
    assert len(faces) == 102
    for path in faces:
        s = read_face(path, load=True)
        out = transform(s, young, old)  # the defaults a lab uses
        i, j = s.layout.pupils
        ipd = float(np.hypot(*(s.points[j] - s.points[i])))
        far = ~_inside_hull(s.points, s.size, 0.3 * ipd)
        change = np.abs(to_uint8(out.image).astype(int) - to_uint8(s.image))[far].mean()
        worst = max(worst, change)
    assert worst <= 1.0, worst


@pytest.mark.data
def test_the_head_mask_does_not_change_the_face(london, prototypes):
    """Confining a transform to the head's box and mask changes nothing in the face (regions aside: they
    change the face's rim by design, see the next test)."""
    from facetex.io.faces import read_face
    from facetex.texture.magnitudes import face_mask

    s = read_face(london / "001_03.jpg", load=True)
    young, old = prototypes["young_textured"], prototypes["old_textured"]
    for texture, worst, mean in ((0.0, 0.05, 0.01), (1.0, 2.0, 0.2)):
        head = transform(s, young, old, texture=texture, regions=False)
        whole = transform(s, young, old, texture=texture, region="all")
        inside = face_mask(head.template, head.size, head.layout, feather=0) > 0.5
        d = np.abs(head.image - whole.image)[inside] * 255
        assert d.max() <= worst and d.mean() <= mean, (texture, d.max(), d.mean())


@pytest.mark.data
def test_regions_leave_the_face_proper_as_eq5_has_it(london, prototypes):
    """Deep inside the face outline the colour step is eq. 5 exactly, with or without regions; the
    difference by class starts towards the outline."""
    import cv2

    from facetex.io.faces import read_face
    from facetex.types.layout import face_scale
    from facetex.synthesis.transform import INTERIOR

    s = read_face(london / "036_03.jpg", load=True)
    young, old = prototypes["young_textured"], prototypes["old_textured"]
    by_class = transform(s, young, old, texture=0)
    plain = transform(s, young, old, texture=0, regions=False)
    face = np.zeros(s.size, np.uint8)
    pts = by_class.points
    cv2.fillPoly(face, [np.rint(pts[list(o)]).astype(np.int32) for o in s.layout.masks["face"]], 1)
    depth = cv2.distanceTransform(face, cv2.DIST_L2, 3)
    unit = face_scale(pts, s.layout)
    deep = depth > (INTERIOR[0] + INTERIOR[1] / 2 + 0.05) * unit  # + the reduced grid of the ramp
    assert deep.sum() > 100_000
    assert np.abs(by_class.image - plain.image)[deep].max() < 1e-5
    rim = (depth > 0) & (depth < INTERIOR[0] * unit)
    assert np.abs(by_class.image - plain.image)[rim].mean() > 1 / 255  # and the rim does follow the classes
