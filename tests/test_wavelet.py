import cv2
import numpy as np
import pytest

from facetex.texture import wavelet as W

SIZES = [(64, 64), (65, 47), (47, 65), (256, 256), (1350, 1350)]


def _roundtrip_error(img, levels):
    return float(np.abs(W.collapse(W.build(img, levels)) - img).max())


@pytest.mark.parametrize("shape", SIZES)
@pytest.mark.parametrize("levels", [1, 5])
def test_exact_reconstruction(shape, levels):
    rng = np.random.default_rng(sum(shape) + levels)
    img = rng.random(shape)
    assert _roundtrip_error(img, levels) <= 1e-12
    assert _roundtrip_error(img.astype(np.float32), levels) <= 1e-5


def test_exact_reconstruction_rgb_and_dtype():
    img = np.random.default_rng(0).random((65, 47, 3)).astype(np.float32)
    pyr = W.build(img, 3)
    assert pyr.bands[0][0].shape == (3, 65, 47) and pyr.bands[0][0].dtype == np.float32
    out = W.collapse(pyr)
    assert out.shape == img.shape and out.dtype == np.float32
    assert np.abs(out - img).max() <= 1e-5


def test_pyramid_layout_matches_the_paper():
    # 1350 px: levels 1350, 675, 338, 169, 85 and a 43 x 43 residual, 4,858,159 coefficients.
    pyr = W.build(np.zeros((1350, 1350), np.float32))
    assert W.default_levels((1350, 1350)) == 5
    assert [gx.shape[0] for gx, _ in pyr.bands] == [1350, 675, 338, 169, 85]
    assert pyr.residual.shape == (43, 43) and pyr.size() == 4_858_159


def test_subbands_are_the_g_filter_along_each_axis():
    # A vertical edge only has x-structure: gy is zero away from the borders.
    img = np.zeros((32, 32))
    img[:, 16:] = 1.0
    gx, gy = W.build(img, 1).bands[0]
    assert np.abs(gy).max() < 1e-12 and np.abs(gx).max() > 0.1
    # Constant images: every subband is zero, the residual is the constant.
    pyr = W.build(np.full((40, 40), 0.3), 3)
    assert all(np.abs(b).max() < 1e-12 for pair in pyr.bands for b in pair)
    assert np.allclose(pyr.residual, 0.3)


def test_smoothed_magnitude_is_eq6():
    band = np.random.default_rng(1).normal(size=(20, 30))
    expect = np.abs(band)
    for axis in (0, 1):  # h along x and along y, mirrored borders
        pad = [(2, 2) if a == axis else (0, 0) for a in range(2)]
        p = np.pad(expect, pad, mode="reflect")
        expect = sum(w * np.take(p, range(k, k + band.shape[axis]), axis=axis) for k, w in enumerate(W.H))
    assert np.allclose(W.smoothed_magnitude(band), expect)


# ----------------------------------------------------------------- negative controls
# Each deliberate mistake must break reconstruction by at least 0.1, so the
# exactness tests above would catch it.

def _broken_error(monkeypatch, **changes):
    for name, value in changes.items():
        monkeypatch.setattr(W, name, value)
    img = np.random.default_rng(5).random((64, 64))
    return max(_roundtrip_error(img, 1), _roundtrip_error(img, 3))


def test_control_flipped_sample_phase(monkeypatch):
    assert _broken_error(monkeypatch, PHASE=1) >= 0.1


def test_control_mixed_filter_scalings(monkeypatch):
    # L at half Table A's values is exact only together with K at twice them.
    L1, L2, K1, K2 = W.L1, W.L2, W.K1, W.K2
    assert _broken_error(monkeypatch, L1=L1 / 2, L2=L2 / 2) >= 0.1
    # (the reference Java scaling, consistent, is exact: the control is real)
    assert _broken_error(monkeypatch, L1=L1 / 2, L2=L2 / 2, K1=K1 * 2, K2=K2 * 2) < 1e-9


def test_control_swapped_l_and_k(monkeypatch):
    assert _broken_error(monkeypatch, L1=W.K1, L2=W.K2, K1=W.L1, K2=W.L2) >= 0.1


def test_control_edge_repeating_border(monkeypatch):
    assert _broken_error(monkeypatch, BORDER=cv2.BORDER_REFLECT) >= 0.1


def test_control_swapped_even_odd_filters(monkeypatch):
    assert _broken_error(monkeypatch, L1=W.L2, L2=W.L1, K1=W.K2, K2=W.K1) >= 0.1
