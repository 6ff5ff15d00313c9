import cv2
import numpy as np
import pytest

from conftest import grid_points, smooth_image
from facetex.types.template import Line
from facetex.geometry.warp import Mesh, densify, warp


def test_warp_to_own_points_is_identity():
    img = smooth_image(90, 120)
    pts = grid_points(90, 120) + np.random.default_rng(0).normal(0, 2, (25, 2))
    out = warp(img, pts, pts)
    assert out.shape == img.shape and out.dtype == np.float32
    assert np.abs(out - img).max() < 1e-4


def test_known_affine_map_warps_back_exactly():
    h, w = 160, 200
    img = smooth_image(h, w, seed=3)
    pts = grid_points(h, w, n=6, margin=0.25)
    M = np.array([[1.1, 0.15, -8.0], [-0.1, 0.95, 6.0]])  # output -> source of cv2.warpAffine (inverse map)
    moved = cv2.warpAffine(img, M, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_REFLECT_101)
    # A point p of img appears in `moved` at q with M @ [q, 1] = p.
    Minv = cv2.invertAffineTransform(M)
    moved_pts = pts @ Minv[:, :2].T + Minv[:, 2]
    back = warp(moved, moved_pts, pts)
    inside = np.zeros((h, w), np.uint8)
    hull = cv2.convexHull(np.rint(pts).astype(np.int32))
    cv2.fillConvexPoly(inside, hull, 1)
    inside = inside.astype(bool)
    err = np.abs(back - img)[inside]
    assert err.max() < 0.01  # two bilinear resamplings of a smooth image
    # and a control: not warping back is far off
    assert np.abs(moved - img)[inside].max() > 0.1


def test_every_pixel_is_defined_whatever_the_points():
    rng = np.random.default_rng(7)
    h, w = 64, 80
    for trial in range(5):
        dst = rng.uniform(-10, 90, (30, 2))
        src = dst + rng.normal(0, 15, dst.shape)
        mesh = Mesh(dst, (h, w))
        assert (mesh.labels >= 0).all()
        out = mesh.warp(smooth_image(h, w, trial), src)
        assert np.isfinite(out).all()


def test_folded_template_gives_a_one_to_one_finite_warp():
    h, w = 100, 100
    dst = grid_points(h, w, n=5)
    src = dst.copy()
    src[[6, 8]] = src[[8, 6]]  # swap two points: neighbouring triangles fold
    src[12] += (40, 30)         # and drag one across its neighbours
    mesh = Mesh(dst, (h, w))
    raw = np.vstack([src, mesh.anchors])
    assert mesh.folded(raw).any()  # the input really folds
    fixed = mesh.source_vertices(src)
    assert not mesh.folded(fixed).any()
    out = mesh.warp(smooth_image(h, w), src)
    assert np.isfinite(out).all() and out.shape == (h, w, 3)


def test_densify_adds_points_on_lines():
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    d = densify(pts, [Line((0, 1, 2), False)], 1)
    assert d.shape == (5, 2)
    assert np.allclose(d[3:], [[5, 0], [10, 5]])
    closed = densify(pts, [Line((0, 1, 2), True)], 1)
    assert closed.shape == (6, 2) and np.allclose(closed[5], [5, 5])


def test_grey_image_warp_keeps_2d():
    img = smooth_image(40, 40)[:, :, 0]
    pts = grid_points(40, 40)
    assert warp(img, pts, pts).shape == (40, 40)


@pytest.mark.parametrize("shape", [(50, 70), (71, 33)])
def test_output_shape_can_differ_from_source(shape):
    img = smooth_image(60, 60)
    src = grid_points(60, 60)
    dst = grid_points(*shape)
    out = warp(img, src, dst, shape)
    assert out.shape == shape + (3,) and np.isfinite(out).all()
