"""The faster paths compute what the plain ones did: each against the straightforward version, on inputs
where the two could differ. (That whole commands still write the same bytes is tests/test_fixed_outputs.py.)"""

from __future__ import annotations

import sys

import numpy as np
import pytest


@pytest.mark.parametrize("n", [2, 3, 40, 1500])
@pytest.mark.parametrize("q", [0.0, 0.9, 0.95, 1.0])
def test_quantile_is_numpys(n, q):
    from facetex.texture.regions import _quantile

    m = np.random.default_rng(n).gamma(2.0, size=n)
    assert _quantile(m, q) == pytest.approx(float(np.quantile(m, q)), rel=1e-12, abs=1e-12)


def test_colour_model_moments_are_numpys_covariance():
    from facetex.texture.regions import _moments

    x = np.random.default_rng(1).normal(size=(500, 3)) @ np.array([[3, 1, 0], [0, 2, 1], [0, 0, 1.0]])
    mu, cov = _moments(x, np.eye(3) * 9.0)
    np.testing.assert_allclose(mu, x.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(cov, np.cov(x.T) + np.eye(3) * 9.0, rtol=1e-10)


def test_neighbour_means_and_rings_are_the_loops():
    from facetex.geometry.warp import Mesh

    rng = np.random.default_rng(2)
    pts = rng.uniform(10, 90, size=(60, 2))
    mesh = Mesh(pts, (100, 100))
    adj = mesh._adjacency
    values = rng.normal(size=(len(mesh.vertices), 2))
    used = np.unique(mesh.triangles)
    verts = rng.choice(used, size=25, replace=False)
    # the plain version: every vertex sharing an edge with v, from the triangles themselves
    plain = []
    for v in verts:
        nb = np.unique(mesh.triangles[(mesh.triangles == v).any(axis=1)])
        plain.append(nb[nb != v])
    # in the same order; NumPy's mean sums 8 or more terms pairwise, hence a last-bit difference there
    np.testing.assert_allclose(adj.mean(values, verts), np.array([values[nb].mean(axis=0) for nb in plain]),
                               rtol=1e-13, atol=1e-15)
    flat, lens = adj.of(verts)
    np.testing.assert_array_equal(flat, np.concatenate(plain))
    np.testing.assert_array_equal(lens, [len(nb) for nb in plain])


def test_triangles_are_numpys_unique_rows():
    from facetex.geometry.warp import _signed_area, delaunay

    pts = np.random.default_rng(3).uniform(0, 500, size=(200, 2))
    tris = delaunay(pts)
    assert len(tris) > 300
    assert (np.diff(tris, axis=1) > 0).all()  # each row sorted
    np.testing.assert_array_equal(tris, np.unique(tris, axis=0))  # in np.unique's order, no repeats
    assert (_signed_area(pts, tris) != 0).all()


@pytest.mark.parametrize("rows", [
    ["1 2", "3 4", "5 6"],  # the usual block
    ["1 2", "", "3 4", "5 6"],  # a blank line among the points
    ["1 2 7", "3 4", "5 6"],  # an extra field (tolerated)
    ["1e2 2.5", "-3 4", "5 +6"],
])
def test_point_block_reads_as_the_row_by_row_parse(rows):
    import facetex.io.tem as tem

    text = "3\n" + "\n".join(rows) + "\n0\n"
    fast = tem.parse_tem(text)
    original = tem._point_block
    try:
        tem._point_block = lambda block, n: None
        plain = tem.parse_tem(text)
    finally:
        tem._point_block = original
    np.testing.assert_array_equal(fast.points, plain.points)
    assert fast.source.point_rows == plain.source.point_rows and fast.lines == plain.lines


def test_a_bad_point_row_is_still_named_by_its_line():
    from facetex.core.errors import FacetexError
    from facetex.io.tem import parse_tem

    with pytest.raises(FacetexError, match="line 3: point 1 is not numeric"):
        parse_tem("3\n1 2\nx 4\n5 6\n")


def test_a_png_header_is_read_without_decoding_its_pixels(tmp_path, monkeypatch):
    from PIL import Image, ImageFile

    from facetex.io.images import header_info

    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(np.zeros((40, 60, 3), np.uint8)).save(tmp_path / "turned.png", exif=exif)
    Image.fromarray(np.zeros((40, 60, 3), np.uint8)).save(tmp_path / "plain.png")

    def refuse(self, *a, **k):
        raise AssertionError("the pixels were decoded")

    monkeypatch.setattr(ImageFile.ImageFile, "load", refuse)
    assert header_info(tmp_path / "turned.png") == ((60, 40), 6)  # the orientation before the pixels is seen
    assert header_info(tmp_path / "plain.png") == ((40, 60), 1)


def test_no_progress_bar_and_no_tqdm_import_off_a_terminal(monkeypatch):
    from facetex.core.progress import track

    monkeypatch.delitem(sys.modules, "tqdm", raising=False)
    assert list(track(range(3), 3, "x", enabled=True)) == [0, 1, 2]  # pytest's stderr is not a terminal
    assert "tqdm" not in sys.modules


def test_a_pool_gives_opencv_its_threads_back():
    import cv2

    from facetex.core.parallel import imap

    before = cv2.getNumThreads()
    seen = list(imap(lambda i: cv2.getNumThreads(), range(6), workers=2))
    assert seen == [1] * 6  # inside: our threads fill the cores
    assert cv2.getNumThreads() == before
    with pytest.raises(ZeroDivisionError):
        list(imap(lambda i: 1 // (i - 3), range(6), workers=2))
    assert cv2.getNumThreads() == before  # also after a failure
