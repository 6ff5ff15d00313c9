"""The oversampled wavelet pyramid of the paper and its exact reconstruction.

Analysis (paper sidebar "Choice of wavelet analysis"), per level of size
``(h, w)``:

- two high-pass *subbands* at full resolution of the level: ``G`` along x
  (``gx``) and ``G`` along y (``gy``), with ``G = (1, -4, 6, -4, 1) / 16``;
- a low-pass ``H ⊗ H`` with ``H = (1, 4, 6, 4, 1) / 16``, subsampled by two
  (samples at even indices, so a level of size N has a low-pass of
  ``ceil(N / 2)``), which is decomposed again.

Only the low-pass is subsampled, so a pyramid holds about 8/3 of the image's
samples (critically sampled pyramids give star artefacts).

Synthesis (sidebar "Exact reconstruction", Table A): the low-pass is
expanded by inserting zeros (into an array of the level's stored size, so odd
sizes work) and filtered by ``F`` in x and y; each subband is filtered by the
pair ``(L1, L2)`` along its own direction and ``(K1, K2)`` across it, ``L1``
/``K1`` at even output indices and ``L2``/``K2`` at odd ones; the three
results are added. Borders are whole-sample mirrors (``dcb|abcd``,
OpenCV ``BORDER_REFLECT_101``). The result is exact to rounding: about 1e-15
in float64 and 1e-6 in float32.

All functions take float32 or float64 images ``(h, w)`` or ``(h, w, c)``
and keep the dtype. Channels are processed independently (and in parallel);
a multichannel pyramid stores its subbands *planar*, ``(c, h_k, w_k)``, so
every channel is one contiguous plane for the filters.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from facetex.core.parallel import imap

# Table A, as printed: full symmetric taps.
H = np.array([1, 4, 6, 4, 1]) / 16.0
G = np.array([1, -4, 6, -4, 1]) / 16.0
F = np.array([-1, -1, 5, 10, 5, -1, -1]) / 8.0
L1 = np.array([1, 8, 22, 8, 1]) / 8.0
L2 = np.array([1, 8, 27, 48, 27, 8, 1]) / 8.0
K1 = np.array([-1, -4, 4, 36, 186, 36, 4, -4, -1]) / 256.0
K2 = np.array([-1, -4, -1, 16, 34, 168, 34, 16, -1, -4, -1]) / 256.0

#: The smoothing of eq. 6 (the cubic B-spline, as H).
SMOOTH = H

BORDER = cv2.BORDER_REFLECT_101

#: Sample phase: the low-pass keeps (and the synthesis re-inserts) samples at
#: indices ``PHASE::2``; 0 is the one that reconstructs exactly with L1/K1 at
#: even outputs. Only the tests change it (a negative control, on even sizes).
PHASE = 0

#: Default pyramid depth: every level at least this many pixels on its short side.
MIN_LEVEL_SIZE = 64


@dataclass
class Pyramid:
    """An oversampled wavelet pyramid.

    Attributes
    ----------
    bands : list of (gx, gy)
        Per level, finest first: the two high-pass subbands, each of that
        level's full size: ``(h_k, w_k)``, or ``(c, h_k, w_k)`` for a
        ``c``-channel image.
    residual : ndarray
        The low-pass left after the last level, ``([c,] ceil(h_L / 2), ceil(w_L / 2))``.
    """

    bands: list[tuple[np.ndarray, np.ndarray]]
    residual: np.ndarray

    @property
    def levels(self) -> int:
        return len(self.bands)

    def size(self) -> int:
        """Total number of coefficients."""
        return sum(gx.size + gy.size for gx, gy in self.bands) + self.residual.size


def default_levels(shape: tuple[int, ...], min_size: int = MIN_LEVEL_SIZE) -> int:
    """How many levels for an image of ``shape``: while the level's short side >= ``min_size``.

    1350 x 1350 gives 5 (levels 1350, 675, 338, 169, 85; residual 43 x 43).
    """
    n, levels = min(shape[:2]), 0
    while n >= min_size:
        levels += 1
        n = (n + 1) // 2
    return max(1, levels)


def _filter(img: np.ndarray, kx: np.ndarray | None, ky: np.ndarray | None, dst: np.ndarray | None = None) -> np.ndarray:
    """Separable correlation (the kernels are symmetric, so convolution) with mirrored borders."""
    one = np.ones(1)
    return cv2.sepFilter2D(img, -1, (one if kx is None else kx).astype(img.dtype),
                           (one if ky is None else ky).astype(img.dtype), dst=dst, borderType=BORDER)


def _interleaved(img: np.ndarray, even: np.ndarray, odd: np.ndarray, axis: int) -> np.ndarray:
    """Filter along ``axis`` (1 = x, 0 = y) with ``even`` at even output indices, ``odd`` at odd ones."""
    kx = (even, odd) if axis == 1 else (None, None)
    ky = (None, None) if axis == 1 else (even, odd)
    out = _filter(img, kx[0], ky[0])
    odd_part = _filter(img, kx[1], ky[1])
    if axis == 1:
        out[:, 1::2] = odd_part[:, 1::2]
    else:
        out[1::2] = odd_part[1::2]
    return out


def build(image: np.ndarray, levels: int | None = None) -> Pyramid:
    """Analyse ``image`` (``(h, w)`` or ``(h, w, c)``) into a :class:`Pyramid`.

    ``levels`` defaults to :func:`default_levels` of the image size.
    """
    img = np.asarray(image)
    if img.dtype not in (np.float32, np.float64):
        img = img.astype(np.float32)
    levels = default_levels(img.shape) if levels is None else int(levels)
    if levels < 1:
        raise ValueError("a pyramid needs at least one level")
    size = img.shape[:2]
    for _ in range(levels):
        if min(size) < 3:
            raise ValueError(f"too many levels ({levels}) for an image of {img.shape[:2]}")
        size = ((size[0] + 1) // 2, (size[1] + 1) // 2)
    if img.ndim == 2:
        return _build_planes(img[None], levels, squeeze=True)
    return _build_planes(np.moveaxis(img, 2, 0), levels, squeeze=False)


def _build_planes(planes: np.ndarray, levels: int, squeeze: bool) -> Pyramid:
    """Build every plane of ``(c, h, w)`` into preallocated planar subbands, in parallel."""
    c, h, w = planes.shape
    bands = []
    for _ in range(levels):
        bands.append((np.empty((c, h, w), planes.dtype), np.empty((c, h, w), planes.dtype)))
        h, w = (h + 1) // 2, (w + 1) // 2
    residual = np.empty((c, h, w), planes.dtype)

    def one(k: int) -> None:
        low = np.ascontiguousarray(planes[k])
        for gx, gy in bands:
            _filter(low, G, None, dst=gx[k])
            _filter(low, None, G, dst=gy[k])
            low = np.ascontiguousarray(_filter(low, H, H)[PHASE::2, PHASE::2])
        residual[k] = low

    for _ in imap(one, range(c)):
        pass
    if squeeze:
        return Pyramid([(gx[0], gy[0]) for gx, gy in bands], residual[0])
    return Pyramid(bands, residual)


def collapse(pyramid: Pyramid) -> np.ndarray:
    """Reconstruct the image from a :class:`Pyramid` (exact inverse of :func:`build`)."""
    if pyramid.residual.ndim == 2:  # one plane: use the cores within each level instead
        return _collapse_plane(pyramid.bands, pyramid.residual, threads=True)
    c = pyramid.residual.shape[0]
    h, w = pyramid.bands[0][0].shape[1:]
    out = np.empty((h, w, c), pyramid.residual.dtype)

    def one(k: int) -> None:
        out[:, :, k] = _collapse_plane([(gx[k], gy[k]) for gx, gy in pyramid.bands], pyramid.residual[k])

    for _ in imap(one, range(c)):
        pass
    return out


def _collapse_plane(bands, low: np.ndarray, threads: bool = False) -> np.ndarray:
    for gx, gy in reversed(bands):
        gx, gy = np.ascontiguousarray(gx), np.ascontiguousarray(gy)

        def expand(low=low, gx=gx):
            up = np.zeros_like(gx)
            up[PHASE::2, PHASE::2] = low[: (up.shape[0] - PHASE + 1) // 2, : (up.shape[1] - PHASE + 1) // 2]
            return _filter(up, F, F)

        along_x = lambda gx=gx: _interleaved(_interleaved(gx, L1, L2, axis=1), K1, K2, axis=0)  # noqa: E731
        along_y = lambda gy=gy: _interleaved(_interleaved(gy, L1, L2, axis=0), K1, K2, axis=1)  # noqa: E731
        if threads and gx.size > 65536:  # the three terms of a level are independent
            out, rx, ry = imap(lambda f: f(), [expand, along_x, along_y])
            out += rx
            out += ry
        else:  # accumulate as we go: fewer full-size temporaries alive at once
            out = expand()
            out += along_x()
            out += along_y()
        low = out
    return low


def smoothed_magnitude(band: np.ndarray) -> np.ndarray:
    """Eq. 6: ``sigma = h_x * h_y * |w|``, the locally smoothed magnitude of a subband.

    ``band`` is ``(h, w)`` or planar ``(c, h, w)`` (as :class:`Pyramid` stores it).
    """
    mag = np.abs(band)
    if mag.ndim == 2:
        return _filter(mag, SMOOTH, SMOOTH)
    for plane in mag:  # planar: each channel is a contiguous plane
        _filter(plane, SMOOTH, SMOOTH, dst=plane)
    return mag


def smoothed_magnitudes(pyramid: Pyramid) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`smoothed_magnitude` of every subband, in the pyramid's layout."""
    return [(smoothed_magnitude(gx), smoothed_magnitude(gy)) for gx, gy in pyramid.bands]
