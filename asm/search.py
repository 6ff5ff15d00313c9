"""The multi-resolution ASM search.

From an initial pose (a face detector box, or given pupils), at each level
from coarse to fine, iterate:

1. resample the image into the canonical frame of the current estimate
   (:mod:`asm.frame`): the shape is upright at the level's scale;
2. for every point, suggest a position: with the gradient-histogram model
   (the default), the current position plus the displacement its regressor
   predicts from the descriptor there; with the classic profile model, the
   best candidate along its normal (or on a 2-D grid for points on no line)
   by the Mahalanobis distance of its profile to the trained one;
3. fit pose and shape parameters to the suggestions
   (:meth:`asm.shape_model.ShapeModel.fit`), with the parameters constrained;

until few points move or the level's iteration budget is spent. Then the
refining cascade (:func:`refine`), in the finest level's last frame, moves
every point off the shape model by a sequence of regressors, each
trained on what the ones before it leave. Points are ``(x, y)`` image
pixels, origin top-left.
"""

from __future__ import annotations

import math

import numpy as np

from facetex.geometry import alignment as align

from .appearance import normals, profiles_1d, profiles_2d
from .descriptors import RegressionModel, capped, orientation_channels, orientation_votes
from .frame import canonical_image, from_canonical, grey_pyramid, to_canonical


def initial_pose(model, centre: np.ndarray, width: float, angle: float = 0.0):
    """Pose (model units -> image pixels) from a detector box: centre, width and roll (radians)."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s], [s, c]])
    A = model.init_scale * width * R
    t = np.asarray(centre, dtype=np.float64) + R @ (np.asarray(model.init_offset) * width)
    return A, t


def pose_from_pupils(model, pupils: np.ndarray):
    """Pose that puts the mean shape's pupils on the given ``(2, 2)`` (x, y) pupil positions."""
    i, j = model.layout.pupils
    return align.similarity_fit(model.shape.mean[[i, j]], np.asarray(pupils, dtype=np.float64))


def suggest(model, level: int, canon: np.ndarray, points_c: np.ndarray,
            regressor=None, channels=None, keep: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Best nearby position of every point in the canonical frame, and its cost.

    The cost is the Mahalanobis distance of the chosen profile (profile
    models) or the length of the predicted move (regression models), which
    is capped at the search range (``settings.search`` pixels).
    ``regressor``: this one instead of the level's (a cascade stage).
    ``channels``: the canonical image's orientation channels, if already computed;
    ``keep`` receives the ones used.
    """
    prof = model.profiles[level] if regressor is None else regressor
    st = model.settings
    if isinstance(prof, RegressionModel):
        if channels is None:
            votes = orientation_votes(canon)
            channels = orientation_channels(None, prof.cell, votes)
            if keep is not None:
                keep["votes"] = votes
        if keep is not None:
            keep.update(channels=channels, cell=prof.cell)
        move, length = capped(prof.displacements(canon, points_c, channels), st.search)
        return points_c + move, length
    nrm, _ = normals(points_c, model.layout.lines)
    has = prof.has_normal
    out = points_c.copy()
    cost = np.zeros(len(points_c))
    if has.any():
        c1 = prof.costs_1d(profiles_1d(canon, points_c[has], nrm[has], prof.half, st.search))
        best = c1.argmin(axis=1)
        out[has] = points_c[has] + (best - st.search)[:, None] * nrm[has]
        cost[has] = c1[np.arange(len(best)), best]
    if (~has).any():
        c2 = prof.costs_2d(profiles_2d(canon, points_c[~has], prof.half, st.search_2d))
        g = c2.shape[1]
        flat = c2.reshape(len(c2), -1).argmin(axis=1)
        iy, ix = np.divmod(flat, g)
        out[~has] = points_c[~has] + np.c_[ix - st.search_2d, iy - st.search_2d]
        cost[~has] = c2.reshape(len(c2), -1)[np.arange(len(flat)), flat]
    return out, cost


def search(model, image: np.ndarray, pose, pyramid: list | None = None,
           levels: range | None = None, state: dict | None = None) -> tuple[np.ndarray, float]:
    """Fit the model from ``pose``; returns the ``(n, 2)`` points (image pixels) and the final mean cost.

    ``state``, if given, receives the final shape parameters ``b`` and ``pose``, and the last
    iteration's ``level``, canonical image ``canon``, its ``frame_pose`` and orientation ``channels``.
    """
    pyr = grey_pyramid(image) if pyramid is None else pyramid
    b = np.zeros(model.shape.n_modes)
    levels = range(model.settings.levels - 1, -1, -1) if levels is None else levels
    mean_cost = float("inf")
    for level in levels:
        scale, centre, size = model.frame(level)
        for _ in range(model.settings.iterations[model.settings.levels - 1 - level]):
            x_model = model.shape.shape(b)
            canon = canonical_image(pyr, pose, scale, size, centre)
            pts_c = to_canonical(x_model, scale, centre)
            seen: dict = {}
            sugg_c, cost = suggest(model, level, canon, pts_c, keep=seen)
            moved = np.hypot(*(sugg_c - pts_c).T)
            target = align.apply(pose, from_canonical(sugg_c, scale, centre))
            frame_pose = pose
            b, pose = model.shape.fit(target, b=b)
            mean_cost = float(cost.mean())
            if np.mean(moved <= 1.0) >= 0.9:
                break
    points = align.apply(pose, model.shape.shape(b))
    if model.cascade and level == 0 and "votes" in seen:
        points = refine(model, canon, frame_pose, points, seen)
    if state is not None:  # and the last frame, which the fit-quality score reuses
        seen.pop("votes", None)
        state.update(b=b, pose=pose, level=level, canon=canon, frame_pose=frame_pose, **seen)
    return points, mean_cost


def refine(model, canon: np.ndarray, frame_pose, points: np.ndarray, seen: dict) -> np.ndarray:
    """The refining cascade from the shape-model fit ``points`` (``(n, 2)`` x, y image pixels).

    Every stage reads the finest level's last frame (``canon``, taken at
    ``frame_pose``, a fraction of a pixel from the final pose: the stages are
    trained on frames perturbed more than that), and the stages' orientation
    channels share its ``seen["votes"]`` (and its ``seen["channels"]`` where
    the cell sizes agree).
    """
    scale, centre, _ = model.frame(0)
    pts = to_canonical(align.apply(align.invert(frame_pose), points), scale, centre)
    for stage in model.cascade:
        if stage.cell == seen.get("cell"):
            channels = seen["channels"]
        else:
            channels = orientation_channels(None, stage.cell, seen["votes"])
        pts, _ = suggest(model, 0, canon, pts, stage, channels)
    return align.apply(frame_pose, from_canonical(pts, scale, centre))
