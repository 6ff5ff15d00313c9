import cv2
import numpy as np
import pytest

from facetex.core.errors import FacetexError
from facetex.io.images import read_image, to_uint8, write_image


def test_grey_rgba_and_16bit_are_converted(tmp_path):
    grey = np.array([[0, 128], [255, 64]], np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    g = read_image(tmp_path / "g.png")
    assert g.shape == (2, 2, 3) and g.dtype == np.float32
    assert np.allclose(g[..., 0], grey / 255.0) and np.allclose(g[..., 2], grey / 255.0)

    bgra = np.zeros((1, 2, 4), np.uint8)
    bgra[0, 0] = (255, 0, 0, 255)   # opaque blue
    bgra[0, 1] = (0, 0, 0, 0)       # fully transparent: composited over white
    cv2.imwrite(str(tmp_path / "a.png"), bgra)
    a = read_image(tmp_path / "a.png")
    assert np.allclose(a[0, 0], [0, 0, 1]) and np.allclose(a[0, 1], [1, 1, 1])

    deep = np.array([[[0, 32768, 65535]]], np.uint16)  # BGR
    cv2.imwrite(str(tmp_path / "d.png"), deep)
    d = read_image(tmp_path / "d.png")
    assert np.allclose(d[0, 0], [1.0, 32768 / 65535, 0.0], atol=1e-6)


def test_write_rounds_not_truncates(tmp_path):
    img = np.full((2, 2, 3), 100.6 / 255, np.float32)
    write_image(tmp_path / "r.png", img)
    back = cv2.imread(str(tmp_path / "r.png"))
    assert (back == 101).all()
    assert to_uint8(np.array([-0.5, 0.4 / 255, 2.0])).tolist() == [0, 0, 255]


def test_rgb_order_survives_a_roundtrip(tmp_path):
    img = np.zeros((3, 3, 3), np.float32)
    img[..., 0] = 1.0  # red
    write_image(tmp_path / "red.png", img)
    assert np.allclose(read_image(tmp_path / "red.png"), img)
    assert (cv2.imread(str(tmp_path / "red.png"))[..., 2] == 255).all()  # OpenCV's BGR: red last


def test_unreadable_and_missing_images(tmp_path):
    (tmp_path / "junk.jpg").write_bytes(b"not an image at all")
    with pytest.raises(FacetexError, match="junk.jpg: cannot read image"):
        read_image(tmp_path / "junk.jpg")
    with pytest.raises(FacetexError, match="image not found"):
        read_image(tmp_path / "none.jpg")


def test_atomic_write_leaves_no_partial_file(tmp_path):
    with pytest.raises(FacetexError):
        write_image(tmp_path / "x.gif", np.zeros((2, 2, 3), np.float32))
    assert list(tmp_path.iterdir()) == []
