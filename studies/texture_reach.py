"""How much of a relative texture target each way of realising it delivers, in the age model's own frame.

    python -m studies.texture_reach [--subjects N] [--iterations K] [--scale F]

The texture step of a transform sets log-magnitude targets and then has to
find an image whose smoothed magnitudes meet them. This benchmark separates
the two. Every London face aged <= 22 is aged young -> old and every face
aged >= 35 rejuvenated, but entirely inside the statistical model's
shape-free frame (448 px, its 4-level pyramid): the subject's image there,
plus the two textured prototypes' difference (the colour step), then a
texture step towards ``u_subject + (u_destination - u_source)`` with all
three magnitudes measured in that frame. There is no warp, no resampling and
no second frame, so whatever falls short lies in the realisation itself.

Each result is read as ``perceived_age.py --blocks`` reads one (the fold
model's feature weights, :meth:`instruments.ModelAgeProxy.feature_weights`):
the texture part's delivered change as a fraction of the groups'
difference, overall and for the model's level 2, x (the band that
rejuvenation loses most). Realisations:

- *the target itself* (at ``--scale 1``): its magnitudes read directly;
  what an image that met it exactly would deliver;
- *rescaling*: :func:`facetex.texture.magnitudes.match_texture` (analyse -> rescale ->
  collapse), 3 and 10 passes;
- *least squares*: the luminance that minimises the squared log-magnitude
  error, every level weighted by its pixel count's inverse (4**k) and the
  low-pass residual held (:func:`fit_log_magnitudes`, L-BFGS), started from
  3 rescaling passes.

``--scale 3`` does the same in a frame three times as large (1344 px, about
the images' own resolution, with the transform's 5 levels and its
half-octave stage; the fit then holds the half octaves too), and the model
reads the result as it reads any face, at 448 px: how much of a target met
at the transform's scales a reader at another scale sees.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np


from .common import DATA, ages, table
from .instruments import ModelAgeProxy, mean_features

from facetex.texture import wavelet
from facetex.types.face import Face
from facetex.io.faces import read_face
from facetex.stats.model import LEVELS, ModelFrame
from facetex.core.parallel import imap
from facetex.synthesis.prototype import average
from facetex.types.template import Template
from facetex.texture.magnitudes import EPS, HALF_OCTAVE, RATIO_SMOOTH, half_octave, half_octave_size, luminance, match_texture, shift_target, smoothed_magnitudes
from facetex.texture.wavelet import default_levels

#: Smoothing of |w| near zero in the fit (its gradient is undefined there).
DELTA = 1e-4
#: Weight of the low-pass residual's squared change: the fit may not move the face's coarse shading.
HOLD = 100.0


def area_matrix(n: int, m: int):
    """``(m, n)`` sparse weights of area-averaging ``n`` samples down to ``m`` (as ``cv2.INTER_AREA``)."""
    import scipy.sparse as sparse

    f = n / m
    rows, cols, vals = [], [], []
    for i in range(m):
        a, b = i * f, (i + 1) * f
        for j in range(int(a), min(n, int(np.ceil(b)))):
            overlap = min(b, j + 1) - max(a, j)
            if overlap > 0:
                rows.append(i), cols.append(j), vals.append(overlap / f)
    return sparse.csr_matrix((vals, (rows, cols)), shape=(m, n), dtype=np.float32)


def _pyramid_error(x: np.ndarray, goal: list, weights: list, r0: np.ndarray | None):
    """The weighted squared log-magnitude error of ``x``'s pyramid against ``goal``, and its gradient.

    The analysis is :func:`facetex.texture.wavelet.build`'s, with every level's low-pass input kept for the
    way back."""
    sep, g, h, s = wavelet._filter, wavelet.G, wavelet.H, wavelet.SMOOTH
    lows, bands = [x], []
    for _ in goal:
        bands.append((sep(lows[-1], g, None), sep(lows[-1], None, g)))
        lows.append(np.ascontiguousarray(sep(lows[-1], h, h)[::2, ::2]))
    total, back = 0.0, np.zeros_like(lows[-1])
    if r0 is not None:
        r = lows[-1] - r0
        total, back = HOLD * float((r * r).sum()), 2 * HOLD * r
    for k in range(len(goal) - 1, -1, -1):
        up = np.zeros_like(lows[k])
        up[::2, ::2] = back
        grad = sep(up, h, h)
        for w, u, (kx, ky) in zip(bands[k], goal[k], ((g, None), (None, g))):
            mag = np.sqrt(w * w + np.float32(DELTA ** 2))
            sigma = sep(mag, s, s)
            err = np.log(sigma + np.float32(EPS)) - u
            total += float((weights[k] * err * err).sum())
            d = (2 * weights[k] * err / (sigma + np.float32(EPS))).astype(np.float32)
            grad += sep((sep(d, s, s) * (w / mag)).astype(np.float32), kx, ky)
        back = grad
    return total, back


def fit_log_magnitudes(signal: np.ndarray, target: list, mask: np.ndarray, iterations: int = 100,
                       half_target: list | None = None) -> np.ndarray:
    """The luminance nearest ``target`` in log smoothed magnitude, by L-BFGS from ``signal``.

    Minimises ``sum_k 4**k sum m (log(sigma_k + EPS) - log(t_k + EPS))**2 + HOLD |r - r0|**2`` over
    the image, where ``sigma_k`` are the smoothed magnitudes (eq. 6) of level ``k``'s two subbands,
    ``m`` the mask at that level and ``r`` the low-pass residual (``r0``: ``signal``'s). With
    ``half_target``, the same error of the image area-resampled by 1/sqrt 2
    (:func:`facetex.texture.magnitudes.half_octave`) is added, its level ``k`` weighted ``2 * 4**k``. The
    gradient is the analysis run backwards (the filters are symmetric; borders are approximate).

    Parameters
    ----------
    signal : ndarray, shape (h, w), float32
        The starting luminance.
    target : list of (sigma_x, sigma_y)
        Smoothed magnitudes to reach, per level (:func:`facetex.texture.magnitudes.smoothed_magnitudes`).
    mask : ndarray, shape (h, w)
        Where the magnitudes count (1 = fully).
    iterations : int
    half_target : list of (sigma_x, sigma_y), optional
        Targets at half octaves (level 0 of shape :func:`facetex.texture.magnitudes.half_octave_size`).

    Returns
    -------
    ndarray, shape (h, w), float32
    """
    from scipy.optimize import minimize

    def terms(target, mask, scale):
        goal = [tuple(np.log(t + np.float32(EPS)).astype(np.float32) for t in pair) for pair in target]
        weights = [np.float32(scale * 4 ** k) * cv2.resize(mask, pair[0].shape[::-1], interpolation=cv2.INTER_AREA)
                   for k, pair in enumerate(target)]
        return goal, weights

    shape = signal.shape
    mask = mask.astype(np.float32)
    goal, weights = terms(target, mask, 1.0)
    r0 = wavelet.build(signal.astype(np.float32), len(target)).residual
    if half_target is not None:
        hh, hw = half_target[0][0].shape
        ay, ax = area_matrix(shape[0], hh), area_matrix(shape[1], hw)
        down = lambda a: np.ascontiguousarray((ay @ (ax @ a.T).T).astype(np.float32))  # noqa: E731
        half_goal, half_weights = terms(half_target, down(mask), 2.0)

    def cost(v):
        x = v.reshape(shape).astype(np.float32)
        total, grad = _pyramid_error(x, goal, weights, r0)
        if half_target is not None:
            t2, g2 = _pyramid_error(down(x), half_goal, half_weights, None)
            total += t2
            grad = grad + ay.T @ (ax.T @ g2.T).T
        return total, grad.ravel().astype(np.float64)

    res = minimize(cost, signal.ravel().astype(np.float64), jac=True, method="L-BFGS-B",
                   options=dict(maxiter=iterations))
    return res.x.reshape(shape).astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subjects", type=int, default=0, help="at most this many subjects per direction (0 = all)")
    ap.add_argument("--iterations", type=int, default=100, help="L-BFGS iterations of the least-squares fit")
    ap.add_argument("--scale", type=int, default=1,
                    help="work in a frame this many times the model's (3: about the images' own 1350 px)")
    args = ap.parse_args()
    if args.scale < 1 or args.iterations < 1:
        ap.error("--scale and --iterations must be at least 1")
    a = ages()
    ids = sorted(a)
    faces = [read_face(DATA / f"{i}_03.jpg") for i in ids]
    young = [k for k, i in enumerate(ids) if a[i] <= 22]
    old = [k for k, i in enumerate(ids) if a[i] >= 35]
    frame = ModelFrame.from_faces(faces)
    frame.features(faces[0])  # prepared once, before the threads share it
    feats = list(imap(frame.features, faces))
    model = ModelAgeProxy(feats, np.array([a[i] for i in ids]))
    groups = mean_features([feats[k] for k in young]), mean_features([feats[k] for k in old])
    f = args.scale
    work = frame if f == 1 else ModelFrame(frame.shape * f, (frame.size[0] * f, frame.size[1] * f), frame.layout,
                                           frame.lines)
    levels = LEVELS if f == 1 else default_levels(work.size)
    half = f > 1  # at the transform's resolution, its texture step also holds the half octaves
    smooth = RATIO_SMOOTH * max(work.size) / max(faces[0].size)  # the transform's 8 px, in this frame
    template = Template(work.shape)

    def magnitudes(img):
        y = luminance(img)
        return (smoothed_magnitudes(y, levels),
                smoothed_magnitudes(half_octave(y), default_levels(half_octave_size(y.shape))) if half else None)

    def read(out):  # the texture features the model reads, from a target's magnitudes or an image
        if isinstance(out, list):
            return frame.texture_features(out)
        if f == 1:
            return frame.texture_features(smoothed_magnitudes(luminance(out), LEVELS))
        return frame.features(Face(template=template, image=np.clip(out, 0, 1).astype(np.float32)))["texture"]

    protos = {}
    for name, g in (("young", young), ("old", old)):
        img = work.describe(average([faces[k] for k in g], texture=True))[0]
        protos[name] = (img, *magnitudes(img))
    mask = work._face_alpha

    def rescale(start, t, th, passes):
        return match_texture(start, t, mask=mask, passes=passes, half_target=th)

    ways = {
        "rescaling, 3 passes": lambda start, t, th: rescale(start, t, th, 3),
        "rescaling, 10 passes": lambda start, t, th: rescale(start, t, th, 10),
        "least squares": lambda start, t, th: _with(start, fit_log_magnitudes(
            luminance(rescale(start, t, th, 3)), t, mask, args.iterations, th)),
    }
    if f == 1:
        ways = {"the target itself": lambda start, t, th: t, **ways}
    n = args.subjects or None
    sums = {}
    seconds = {w: [] for w in ways}
    for direction, group, src, dst, sign in (("ageing", young, "young", "old", 1),
                                             ("rejuvenation", old, "old", "young", -1)):
        for k in group[:n]:
            img = work.describe(faces[k])[0]
            sig, sig_half = magnitudes(img)
            before = read(img)
            weights = model.feature_weights(model.fold_of[k])["texture"]
            wanted = sign * (weights * (groups[1]["texture"] - groups[0]["texture"])).reshape(2 * LEVELS, -1).sum(1)
            start = (img + protos[dst][0] - protos[src][0]).astype(np.float32)  # the colour step
            t = shift_target(sig, protos[dst][1], protos[src][1], 1.0, smooth)
            th = shift_target(sig_half, protos[dst][2], protos[src][2], 1.0, smooth / HALF_OCTAVE) if half else None
            for way, fn in ways.items():
                t0 = time.perf_counter()
                out = fn(start, t, th)
                seconds[way].append(time.perf_counter() - t0)
                got = (weights * (read(out) - before)).reshape(2 * LEVELS, -1).sum(1)
                g, w = sums.get((way, direction), (0.0, 0.0))
                sums[way, direction] = (g + got, w + wanted)
    rows = []
    for way in ways:
        cells = []
        for direction in ("ageing", "rejuvenation"):
            g, w = sums[way, direction]
            cells += [f"{g.sum() / w.sum():.2f}", f"{g[4] / w[4]:.2f}"]
        rows.append((way, *cells, f"{np.median(seconds[way]):.2f}"))
    print(f"texture delivered, read by the model in its {frame.size[1]} x {frame.size[0]} frame, as a fraction of "
          f"the groups' difference; the texture step done in a {work.size[1]} x {work.size[0]} frame"
          f"{' with half octaves' if half else ''} ({len(young[:n])} young aged, {len(old[:n])} old rejuvenated; "
          "L2 x: the model's level 2, x)")
    table(rows, ("realisation", "ageing", "ageing L2 x", "rejuvenation", "rejuvenation L2 x", "s a face"))


def _with(image: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """``image`` with its luminance replaced by ``signal`` (the change added to R, G and B alike)."""
    return image + (signal - luminance(image))[..., None]


if __name__ == "__main__":
    main()
