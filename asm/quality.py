"""Fit quality: how far off a delineation probably is, per face and per point, without the truth.

After a search converges, the finest level's regressors are asked once more
where every point should go. A point they would still move is one they do
not recognise: its *residual move* (in inter-pupil distances) is the
per-point score. The face's *expected NME* comes from a small ridge
regression, learned during training from held-out fits (:func:`calibrate`):
faces fitted by models that did not see them, including deliberately hard
versions (rotated, blurred, half-occluded, small), so the score is honest
about the cases that go wrong. Its inputs (:data:`FEATURES`):

- the median and 90th percentile of the per-point residual moves (log);
- the shape's distance from the mean shape, mean ``b_i^2 / lambda_i`` (log);
- the face's inter-pupil distance in image pixels (log): small faces are harder;
- the finest canonical image's gradient energy relative to its contrast (blur);
- whether the detector's box was confirmed by two eyes;
- the 90th percentile of how far the final points lie off the shape model
  (the refining cascade moves points off it; far off, it was unsure) (log);
- the 90th percentile of the residual moves in the mirror image of the
  same frame (log): a model trained on mirrored faces should agree with
  itself, and where it does not the fit is unreliable.

Model files store the coefficients of the features they were trained with;
:data:`FEATURES` only grows at its end, so older files keep working.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .descriptors import BINS, describe

FEATURES = ("log_move_median", "log_move_p90", "log_shape_distance", "log_ipd_px", "sharpness", "unconfirmed",
            "log_off_model_p90", "log_mirror_move_p90")


@dataclass
class Fit:
    """One delineated face: its points, per-point scores and the expected NME of the whole fit."""

    points: np.ndarray          # (n, 2) x, y pixels
    point_scores: np.ndarray    # (n,) residual move per point, in inter-pupil distances
    features: np.ndarray        # (len(FEATURES),)
    expected_nme: float = math.nan
    detection: object = None

    def worst(self, k: int = 10) -> np.ndarray:
        """Indices of the ``k`` points with the highest scores, worst first."""
        return np.argsort(-self.point_scores)[:k]


def diagnose(model, pyramid, state: dict, points: np.ndarray, confirmed: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(point scores (n,), face features (len(FEATURES),))`` of a converged search.

    ``state`` is what :func:`asm.search.search` recorded (the final shape
    parameters and pose, the last frame); the finest level's regressors are
    asked once more, at the final ``points`` (``(n, 2)`` x, y pixels), where
    each point should go.
    """
    from facetex.geometry import alignment as align

    from .frame import canonical_image, to_canonical
    from .search import suggest

    b, pose = state["b"], state["pose"]
    scale, centre, size = model.frame(0)
    if state.get("level") == 0 and "channels" in state:
        # The last frame, a fraction of a pixel from the final pose (or at it): reuse its channels.
        canon, channels = state["canon"], state["channels"]
        pts_c = to_canonical(align.apply(align.invert(state["frame_pose"]), points), scale, centre)
    else:
        canon, channels = canonical_image(pyramid, pose, scale, size, centre), None
        pts_c = to_canonical(align.apply(align.invert(pose), points), scale, centre)
    keep: dict = {}
    sugg, _ = suggest(model, 0, canon, pts_c, channels=channels, keep=keep)
    per_point = np.hypot(*(sugg - pts_c).T) / model.settings.ipd
    # (a profile model, or a layout without mirror pairs, has no mirror check: its own moves stand in)
    mirror_moves = (_mirror_moves(model, keep["channels"], pts_c) if model.layout.mirror_pairs and "channels" in keep
                    else per_point)
    i, j = model.layout.pupils
    ipd_px = float(np.hypot(*(points[j] - points[i])))
    b_off, pose_off = model.shape.fit(points)
    off_model = np.hypot(*(align.apply(pose_off, model.shape.shape(b_off)) - points).T) / max(ipd_px, 1.0)
    var = np.maximum(model.shape.variances, 1e-12)
    distance = float(np.mean(b ** 2 / var)) if len(b) else 0.0
    g = np.asarray(canon, np.float32)
    gx, gy = cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1)
    sharp = float(np.mean(np.hypot(gx, gy)) / (g.std() + 1e-6))
    feats = np.array([math.log(np.median(per_point) + 1e-4), math.log(np.percentile(per_point, 90) + 1e-4),
                      math.log(distance + 1e-3), math.log(max(ipd_px, 1.0)), sharp, 0.0 if confirmed else 1.0,
                      math.log(np.percentile(off_model, 90) + 1e-4),
                      math.log(np.percentile(mirror_moves, 90) + 1e-4)])
    return per_point, feats


# Signed orientation bins of a left-right mirror image: angle theta becomes pi - theta.
_MIRROR_BINS = [(BINS // 2 - b) % BINS for b in range(BINS)]


def _mirror_moves(model, channels: np.ndarray, points_c: np.ndarray) -> np.ndarray:
    """Lengths ``(n,)`` (inter-pupil distances) of the finest level's moves in the mirror image of the frame.

    ``channels``: the frame's level-0 :func:`~asm.descriptors.orientation_channels`;
    ``points_c``: ``(n, 2)`` x, y canonical pixels. Point ``i`` here is point
    ``perm[i]`` of the mirror image, and its descriptor there is this frame's,
    read with the cells' columns reversed and the bins mirrored; it lies one
    pixel to the right where the cell's box is even (its anchor is right of
    centre). No mirrored frame is made: copying the channels took 2 ms.
    """
    prof = model.profiles[0]
    cells = prof.cells
    lag = 1 - int(round(prof.cell)) % 2
    d = describe(channels, points_c + [lag, 0], prof.cell, cells)
    perm = model.layout.mirror_permutation()
    mirrored = d[:, :-1].reshape(len(d), cells, cells, BINS)[:, :, ::-1, _MIRROR_BINS].reshape(len(d), -1)
    move = np.einsum("nd,ndk->nk", np.hstack([mirrored, d[:, -1:]]), prof.weights[perm])
    return np.minimum(np.hypot(*move.T), model.settings.search) / model.settings.ipd  # capped as a search caps it


@dataclass
class QualityModel:
    """``log(expected NME) = intercept + coef @ standardised features``."""

    mean: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    intercept: float

    def expected_nme(self, features: np.ndarray) -> float:
        """From a fit's :data:`FEATURES` (those beyond the ones this model was learned with are unused)."""
        z = (np.asarray(features, float)[:len(self.coef)] - self.mean) / self.scale
        return float(math.exp(self.intercept + z @ self.coef))

    def to_arrays(self) -> dict:
        return {"quality_mean": self.mean, "quality_scale": self.scale, "quality_coef": self.coef,
                "quality_intercept": np.array(self.intercept)}

    @classmethod
    def from_arrays(cls, a) -> "QualityModel | None":
        if "quality_coef" not in a:
            return None
        q = cls(np.asarray(a["quality_mean"], float), np.asarray(a["quality_scale"], float),
                np.asarray(a["quality_coef"], float), float(a["quality_intercept"]))
        if not (q.mean.shape == q.scale.shape == q.coef.shape) or not 1 <= len(q.coef) <= len(FEATURES):
            raise ValueError("quality model sizes do not match")
        return q

    @classmethod
    def fit(cls, features: np.ndarray, nmes: np.ndarray, ridge: float = 1.0) -> "QualityModel":
        X = np.asarray(features, float)
        y = np.log(np.maximum(np.asarray(nmes, float), 1e-4))
        mean, scale = X.mean(axis=0), X.std(axis=0) + 1e-9
        Z = (X - mean) / scale
        coef = np.linalg.solve(Z.T @ Z + ridge * np.eye(Z.shape[1]), Z.T @ (y - y.mean()))
        return cls(mean, scale, coef, float(y.mean()))


# ---------------------------------------------------------------- hard cases

HARD_CASES = ("rotated", "blurred", "occluded", "small")


def hard_case(image: np.ndarray, points: np.ndarray, kind: str, rng=None) -> tuple[np.ndarray, np.ndarray]:
    """A deliberately hard version of a delineated face: ``(image, points)``, points moved to match.

    ``rotated``: 30 degrees about the face's centre; ``blurred``: a Gaussian
    of 4 % of the face box's diagonal; ``occluded``: a grey block over one half of the face (left, right or
    lower, by ``rng``); ``small``: scaled to a quarter of its size.
    """
    rng = rng or np.random.default_rng(0)
    img = np.asarray(image, np.float32)
    pts = np.asarray(points, float)
    h, w = img.shape[:2]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c = (lo + hi) / 2
    if kind == "rotated":
        angle = 30.0 * (1 if rng.uniform() < 0.5 else -1)
        M = cv2.getRotationMatrix2D((float(c[0]), float(c[1])), angle, 1.0)
        from facetex.geometry.warp import warp_affine

        out = warp_affine(img, M, (w, h))
        return out, pts @ M[:, :2].T + M[:, 2]
    if kind == "blurred":
        return _wide_blur(img, 0.04 * float(np.hypot(*(hi - lo)))), pts
    if kind == "occluded":
        out = img.copy()
        side = rng.integers(3)
        x0, y0, x1, y1 = (int(v) for v in (lo[0], lo[1], hi[0], hi[1]))
        xm, ym = int(c[0]), int(c[1])
        box = [(x0, y0, xm, y1), (xm, y0, x1, y1), (x0, ym, x1, y1)][side]
        out[max(box[1], 0):max(box[3], 0), max(box[0], 0):max(box[2], 0)] = 0.5
        return out, pts
    if kind == "small":
        out = cv2.resize(img, (max(1, w // 4), max(1, h // 4)), interpolation=cv2.INTER_AREA)
        return out, (pts + 0.5) / 4 - 0.5
    raise ValueError(f"unknown hard case {kind!r} (use {', '.join(HARD_CASES)})")


def _wide_blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian blur of ``sigma`` pixels, applied to a copy reduced by up to ``sigma / 3``.

    A wide kernel at full resolution took a second a face; what it leaves
    varies over far more than the reduction's pixels.
    """
    h, w = image.shape[:2]
    f = 2 ** max(0, int(np.log2(max(sigma / 3, 1.0))))
    if f == 1:
        return cv2.GaussianBlur(image, (0, 0), sigma)
    small = cv2.resize(image, (max(1, round(w / f)), max(1, round(h / f))), interpolation=cv2.INTER_AREA)
    return cv2.resize(cv2.GaussianBlur(small, (0, 0), sigma / f), (w, h), interpolation=cv2.INTER_LINEAR)


def fold_split(n: int, folds: int) -> list[tuple[list[int], list[int]]]:
    """``(held, rest)`` face indices of each of ``folds`` folds of ``n`` faces (every ``folds``-th face
    held out); folds that would leave fewer than 3 faces to train on, or none to fit, are left out."""
    out = []
    for k in range(folds):
        held = [i for i in range(n) if i % folds == k]
        rest = [i for i in range(n) if i % folds != k]
        if len(rest) >= 3 and held:
            out.append((held, rest))
    return out
