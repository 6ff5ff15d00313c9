"""Training an Active Shape Model from delineated faces.

1. Shapes (and, with ``mirror``, their left-right mirror images, using the
   layout's mirror pairs) -> Procrustes + PCA shape model.
2. For every training face and level: the face resampled into the canonical
   frame of its *true* pose. With the classic profile model, the profile of
   every point sampled there -> mean and inverse covariance per point and
   level; with the gradient-histogram model (the default), descriptors at
   randomly perturbed poses -> a ridge regression per point and level from
   descriptor to displacement (:mod:`asm.descriptors`).
3. With the gradient-histogram model, the refining cascade (Settings.cascade):
   stage by stage, the finest frame of every face at small random
   perturbations, moved by the stages already trained -> a ridge regression
   per point from the descriptor there to the remaining displacement.
4. The face detector run on every training image -> the average relation
   between the detector's box and the true pose (scale and offset), used to
   initialise the search.
5. The fit-quality score (:func:`asm.calibrate.calibrate`): models of half the
   faces, assembled from the same pass (its descriptors, half its cascade
   frames, its detections; only the regressions are solved again), fit the
   other half.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from facetex.geometry import alignment as align
from facetex.core.errors import FacetexError
from facetex.types.face import Face
from facetex.types.layout import Layout
from facetex.synthesis.mirror import mirror_points
from facetex.core.parallel import imap
from facetex.core.progress import track

from .appearance import fit_profile_model, normals, profiles_1d, profiles_2d
from .descriptors import RidgeSums, capped, describe, fit_regression, orientation_channels
from .detect import search_starts
from .frame import canonical_image, grey_pyramid, pose_scale, to_canonical
from .model import ASMModel, Settings
from .shape_model import train_shape_model


def _layout_for_faces(faces: Sequence[Face], layout: Layout | None) -> Layout:
    n = faces[0].template.n_points
    layout = layout or faces[0].layout
    if layout is None:
        raise FacetexError(f"training needs the template's layout, and no layout with {n} points is known",
                           faces[0].path, hint="layout")
    if layout.n_points != n:
        raise FacetexError(f"the layout {layout.name} has {layout.n_points} points but the faces have {n}")
    layout.require_pupils()
    return layout


def train(faces: Sequence[Face], layout: Layout | None = None, settings: Settings | None = None,
          workers: int | None = None, progress: bool = False) -> ASMModel:
    """Train an :class:`~asm.model.ASMModel` on delineated faces.

    Parameters
    ----------
    faces : sequence of Face
        Images with templates of one layout (``(x, y)`` pixels).
    layout : Layout, optional
        The template definition (default: the faces' own layout). It must
        name the pupils; without mirror pairs there is no mirror augmentation.
    settings : Settings, optional
    """
    faces = list(faces)
    if len(faces) < 3:
        raise FacetexError(f"training needs at least 3 delineated faces, got {len(faces)}")
    settings = settings or Settings()
    layout = _layout_for_faces(faces, layout)
    mirror = settings.mirror and bool(layout.mirror_pairs)

    def shapes(idx) -> np.ndarray:
        own = [faces[k].points for k in idx]
        return np.stack(own + ([mirror_points(faces[k].points, int(faces[k].size[1]), layout) for k in idx]
                               if mirror else []))

    shape = train_shape_model(shapes(range(len(faces))), settings.variance_kept, settings.limit)

    model = ASMModel(layout=layout, shape=shape, profiles=[], settings=settings, init_scale=1.0,
                     init_offset=np.zeros(2))
    _, has_normal = normals(shape.mean, layout.lines)
    i, j = layout.pupils
    unit = float(np.hypot(*(shape.mean[j] - shape.mean[i])))  # the pose shifts' length scale

    hog = settings.appearance == "hog"
    if settings.appearance not in ("hog", "profile"):
        raise FacetexError(f"unknown appearance model {settings.appearance!r} (use hog or profile)")
    cascade = hog and bool(settings.cascade)

    def descriptors(job):
        k, face = job
        rng = np.random.default_rng(k)
        cascade_rng = np.random.default_rng([k, 7])
        drawn = ([], [], [])  # the cascade's frames (8-bit), true points and starts, from the same pyramids
        img = face.pixels()
        samples = [(img, face.points)]
        if mirror:
            samples.append((np.ascontiguousarray(img[:, ::-1]), mirror_points(face.points, img.shape[1], layout)))
        out = []
        for image, pts in samples:
            pyr = grey_pyramid(image)
            pose = align.similarity_fit(shape.mean, pts)
            per_level = []
            for level in range(settings.levels):
                scale, centre, size = model.frame(level)
                if hog:
                    per_level.append(_regression_samples(pyr, pose, pts, shape.mean, scale, centre, size,
                                                         settings, rng, unit))
                    continue
                canon = canonical_image(pyr, pose, scale, size, centre)
                c = to_canonical(align.apply(align.invert(pose), pts), scale, centre)
                nrm, _ = normals(c, layout.lines)
                d1 = profiles_1d(canon, c[has_normal], nrm[has_normal], settings.half, 0)[:, 0]
                d2 = profiles_2d(canon, c[~has_normal], settings.half, 0)[:, 0, 0]
                per_level.append((d1[None], d2[None]))
            out.append(per_level)
            if cascade:
                for part, frames in zip(drawn, _cascade_frames(pyr, pose, pts, model, cascade_rng, unit)):
                    part.extend(frames)
        det = _init_sample(img, face.points, shape.mean)
        return out, det, tuple(np.stack(part) for part in drawn) if cascade else None

    per_face = list(track(imap(descriptors, enumerate(faces), workers), len(faces), "train", progress))
    quality = settings.quality_folds >= 2 and len(faces) >= 4 * settings.quality_folds
    if quality:
        from .calibrate import calibrate
        from .quality import fold_split
        splits = fold_split(len(faces), settings.quality_folds)
    # The cascade of the full model and those of the half-models that learn the quality score are
    # trained together: every stage's orientation channels of a frame serve them all.
    subsets = [(list(range(len(faces))), settings.cascade_perturbations)]
    if quality:
        subsets += [(rest, settings.cascade_perturbations // 2) for _, rest in splits]
    drawn = [d for _, _, d in per_face]
    cascades = _train_cascades(settings, drawn, subsets, workers, progress) if cascade else [[]] * len(subsets)
    _fit(model, per_face, cascades[0])
    if quality:
        fold_cascades = {tuple(rest): c for (rest, _), c in zip(subsets[1:], cascades[1:])}

        def fold_model(idx) -> ASMModel:
            # A model of the faces ``idx`` from what the pass above drew: their descriptors, their cascade
            # (trained on half their frames, above) and their detections, and a shape model of their
            # shapes aligned to the full mean (so the frames are the same). Only the levels' solves are repeated.
            part = ASMModel(layout=layout, settings=settings, profiles=[], init_scale=1.0, init_offset=np.zeros(2),
                            shape=train_shape_model(shapes(idx), settings.variance_kept, settings.limit,
                                                    mean=shape.mean))
            _fit(part, [per_face[k] for k in idx], fold_cascades[tuple(idx)])
            return part

        model.quality = calibrate(faces, fold_model, workers, progress, settings.quality_folds)
    # what the model was trained on (no timing: the same faces give the same file)
    model.training = {"faces": len(faces), "mirrored": mirror, "detected": sum(d is not None for _, d, _ in per_face),
                      "modes": shape.n_modes, "names": [f.name for f in faces]}
    return model


def _fit(model: ASMModel, per_face: list, cascade: list) -> None:
    """Fill ``model``'s levels and detector initialisation from the training pass's results.

    ``per_face``: per face, ``(levels' samples per view, detector sample,
    cascade frames)``. ``cascade``: its refining stages, already trained
    (:func:`_train_cascades`).
    """
    st = model.settings
    hog = st.appearance == "hog"
    _, has_normal = normals(model.shape.mean, model.layout.lines)
    profiles = []
    for level in range(st.levels):
        a = np.concatenate([lv[level][0] for sample, _, _ in per_face for lv in sample])
        b = np.concatenate([lv[level][1] for sample, _, _ in per_face for lv in sample])
        profiles.append(fit_regression(a, b, st.cell, st.ridge) if hog else
                        fit_profile_model(a, b, st.half, has_normal))
    model.profiles = profiles
    model.cascade = list(cascade)
    inits = np.array([d for _, d, _ in per_face if d is not None])
    if len(inits) == 0:
        raise FacetexError("the face detector found none of the training faces")
    model.init_scale = float(np.median(inits[:, 0]))
    model.init_offset = np.median(inits[:, 1:3], axis=0)


def _cascade_frames(pyr, pose, pts, model: ASMModel, rng, unit: float):
    """One view's training frames for the cascade: ``(frames uint8, truths, starts)`` lists.

    Finest-level frames at ``cascade_perturbations`` small random
    perturbations of the true ``pose`` (kept 8-bit: the stages read them
    again, one stage after another), the true points and a perturbed start
    in each (canonical pixels).
    """
    st = model.settings
    scale, centre, size = model.frame(0)
    frames, truths, starts = [], [], []
    for _ in range(st.cascade_perturbations):
        p_pose, truth, start = _perturbed(pose, pts, model.shape.mean, scale, centre, rng, unit,
                                          st.cascade_spread, st.cascade_jitter)
        canon = canonical_image(pyr, p_pose, scale, size, centre)
        frames.append(np.clip(canon * 255 + 0.5, 0, 255).astype(np.uint8))
        truths.append(truth)
        starts.append(start)
    return frames, truths, starts


def _train_cascades(st: Settings, drawn: list, subsets: list, workers, progress) -> list[list]:
    """Refining cascades, each stage fitted to the residuals the stages before it leave.

    ``drawn``: per face, its :func:`_cascade_frames` stacked ``(frames,
    truths, starts)``. ``subsets``: per cascade, ``(faces, frames)``: it is
    trained on those faces' first ``frames`` frames of every view. Returns
    the cascades' stages (RegressionModel lists), in the order of ``subsets``.
    A frame's orientation channels at a stage serve every cascade that uses
    it (the stages' cells are shared). The current points and the last
    stage's descriptors (float16) are kept with the frames, so a stage's
    moves are one product per frame; the regressions accumulate sums
    (:class:`RidgeSums`).
    """
    stages: list[list] = [[] for _ in subsets]
    views = {}  # (cascade, face) -> (frame indices, current points, last descriptors)
    for c, (members, frames) in enumerate(subsets):
        for k in members:
            n = len(drawn[k][0])
            views[c, k] = (np.array([f for f in range(n) if f % st.cascade_perturbations < max(1, frames)]),
                           drawn[k][2].copy(), None)
    member = [set(members) for members, _ in subsets]
    users = {k: [c for c in range(len(subsets)) if k in member[c]] for k in range(len(drawn))}  # cascades per face

    def stage_samples(k: int):
        cell, cells = st.cascade[len(stages[0])]
        canons, truth, _ = drawn[k]
        channels = {}
        out = []
        for c in users[k]:
            idx, cur, X = views[c, k]
            if X is not None:  # move by the stage just trained
                for j in range(len(idx)):
                    move = np.einsum("nd,ndk->nk", X[j].astype(np.float32), stages[c][-1].weights)
                    cur[idx[j]] = cur[idx[j]] + capped(move, st.search)[0]
            for f in idx:
                if f not in channels:
                    channels[f] = orientation_channels(canons[f].astype(np.float32) / np.float32(255), cell)
            X = np.stack([describe(channels[f], cur[f], cell, cells) for f in idx])
            views[c, k] = (idx, cur, X.astype(np.float16))
            out.append((c, X, truth[idx] - cur[idx]))
        return out

    for s, (cell, _) in enumerate(st.cascade):
        sums = [RidgeSums() for _ in subsets]
        for part in track(imap(stage_samples, range(len(drawn)), workers), len(drawn), f"cascade {s + 1}", progress):
            for c, X, Y in part:
                sums[c].add(X, Y)
        for c in range(len(subsets)):
            stages[c].append(sums[c].solve(cell, st.cascade_ridge))
    return stages


def _perturbed(pose, pts, mean, scale, centre, rng, unit: float, spread: float, jitter: float):
    """A randomly perturbed frame pose, the true points in it and a perturbed start (canonical pixels).

    The pose is perturbed (scale, rotation, shift) as the search's estimate
    would be, and the start lies a random fraction (up to ``spread``) of the
    way from the truth to the mean shape, plus ``jitter`` pixels of noise per
    point. ``unit`` is the mean shape's inter-pupil distance (model units).
    """
    ang = rng.normal(0, np.radians(4) * spread)
    k = np.exp(rng.normal(0, 0.05 * spread))
    R = k * np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    shift = rng.normal(0, 0.03 * spread, 2) * unit
    p_pose = (pose[0] @ R, pose[1] + pose[0] @ shift)
    truth = to_canonical(align.apply(align.invert(p_pose), pts), scale, centre)
    start = to_canonical(mean, scale, centre)
    alpha = rng.uniform(0, spread)
    return p_pose, truth, truth + alpha * (start - truth) + rng.normal(0, jitter, truth.shape)


def _regression_samples(pyr, pose, pts, mean, scale, centre, size, settings: Settings, rng, unit: float):
    """Training pairs (descriptor at a displaced position, displacement back to the truth).

    The frame's pose is perturbed (scale, rotation, shift) as the search's
    estimate would be, and each point starts a random fraction of the way
    from the truth to the mean shape, plus jitter: the regressors learn the
    whole range from the detector's initial guess to convergence. ``unit`` is
    the mean shape's inter-pupil distance (model units).
    """
    descs, moves = [], []
    for _ in range(settings.perturbations):
        p_pose, truth, current = _perturbed(pose, pts, mean, scale, centre, rng, unit, 1.0, 1.0)
        canon = canonical_image(pyr, p_pose, scale, size, centre)
        channels = orientation_channels(canon, settings.cell)
        descs.append(describe(channels, current, settings.cell))
        moves.append(truth - current)
    return np.stack(descs), np.stack(moves)


def _init_sample(image: np.ndarray, points: np.ndarray, mean: np.ndarray):
    """(scale per box width, offset x, offset y) of the true pose relative to the detector box.

    The box is the one a search of the image would start from (the largest
    face), or, if that is another face, the nearest of all detections.
    """
    pose = align.similarity_fit(mean, points)
    origin = pose[1]
    det = None
    for largest in (True, False):
        dets = search_starts(image, largest)
        det = min(dets, key=lambda d: np.hypot(*(d.centre - origin)), default=None)
        if det is not None and np.hypot(*(det.centre - origin)) <= det.width:
            break
        det = None  # not this face
    if det is None:
        return None
    c, s = np.cos(-det.angle), np.sin(-det.angle)
    rel = np.array([[c, -s], [s, c]]) @ (origin - det.centre) / det.width
    return np.array([pose_scale(pose) / det.width, rel[0], rel[1]])

