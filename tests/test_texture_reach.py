"""The least-squares fit behind ``studies/texture_reach.py``: its gradient and a target it must reach."""

import cv2
import numpy as np
import pytest

from facetex.texture import wavelet
from facetex.texture.magnitudes import half_octave, smoothed_magnitudes


@pytest.fixture(scope="module")
def reach():
    import importlib

    return importlib.import_module("studies.texture_reach")


def _texture(shape, seed):
    """Noise with skin-like structure at every scale (magnitudes well above the guards, 1e-4)."""
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(shape).astype(np.float32)
    return (0.5 + 0.1 * noise + 0.2 * cv2.GaussianBlur(noise, (0, 0), 2.0)).astype(np.float32)


def _log_error(signal, target, inner):
    got = smoothed_magnitudes(signal, len(target))
    return np.mean([np.abs(np.log(g + 1e-4) - np.log(t + 1e-4))[inner(g.shape)].mean()
                    for pg, pt in zip(got, target) for g, t in zip(pg, pt)])


def test_gradient_matches_finite_differences(reach):
    x = _texture((40, 48), 0)
    target = smoothed_magnitudes(_texture((40, 48), 1), 2)
    goal = [tuple(np.log(t + np.float32(1e-4)) for t in pair) for pair in target]
    weights = [np.ones(pair[0].shape, np.float32) for pair in target]
    r0 = wavelet.build(x, 2).residual + np.float32(0.01)
    _, grad = reach._pyramid_error(x, goal, weights, r0)
    for i, j in ((20, 24), (12, 30), (28, 10)):  # inside: the borders' adjoint is approximate
        e = np.zeros_like(x)
        e[i, j] = 1e-3
        up = reach._pyramid_error((x + e).astype(np.float32), goal, weights, r0)[0]
        down = reach._pyramid_error((x - e).astype(np.float32), goal, weights, r0)[0]
        assert (up - down) / 2e-3 == pytest.approx(grad[i, j], rel=0.05)


def test_fit_lowers_every_band_to_a_halved_target(reach):
    """Halving every subband is what the rescaling finds hardest (lowering); the fit must get there."""
    x = _texture((96, 96), 2)
    pyr = wavelet.build(x, 3)
    for gx, gy in pyr.bands:
        gx *= 0.5
        gy *= 0.5
    target = smoothed_magnitudes(wavelet.collapse(pyr), 3)
    inner = lambda shape: (slice(8 * shape[0] // 96, -8 * shape[0] // 96 or None),  # noqa: E731
                           slice(8 * shape[1] // 96, -8 * shape[1] // 96 or None))
    before = _log_error(x, target, inner)
    fitted = reach.fit_log_magnitudes(x, target, np.ones_like(x), iterations=200)
    assert before > 0.5  # log 2 = 0.69 away to start with
    assert _log_error(fitted, target, inner) < 0.1 * before
    # the low-pass residual is held
    assert np.abs(wavelet.build(fitted, 3).residual - pyr.residual).max() < 0.02


def test_fit_with_half_octaves_reaches_both(reach):
    x = _texture((90, 90), 3)
    half = half_octave(x * 0.5 + 0.25)
    target, half_target = smoothed_magnitudes(x * 0.5 + 0.25, 2), smoothed_magnitudes(half, 2)
    everything = lambda shape: (slice(None), slice(None))  # noqa: E731
    fitted = reach.fit_log_magnitudes(x, target, np.ones_like(x), iterations=200, half_target=half_target)
    assert _log_error(fitted, target, everything) < 0.2 * _log_error(x, target, everything)
    assert _log_error(half_octave(fitted), half_target, everything) < 0.2 * _log_error(half_octave(x), half_target,
                                                                                       everything)
