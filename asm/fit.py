"""Delineating photographs: the shipped or a given model fitted to every face found (or one).

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

import os

import numpy as np

from .model import ASMModel

DEFAULT_MODEL = "asm_default.npz"
def load_model(path: str | os.PathLike | None = None) -> ASMModel:
    """A model file, or the shipped default model when ``path`` is None (loaded once per run context)."""
    from facetex.core.context import current

    if path is not None:
        return ASMModel.load(path)
    cache = current().models
    model = cache.get(("asm", DEFAULT_MODEL))
    if model is None:
        import training_templates

        model = ASMModel.load(training_templates.path(DEFAULT_MODEL))
        cache.put(("asm", DEFAULT_MODEL), model)
    return model


def delineate(image: np.ndarray, model: ASMModel | None = None, pupils: np.ndarray | None = None):
    """Delineate the largest face in ``image`` and return its :class:`~facetex.types.template.Template`.

    Parameters
    ----------
    image : ndarray, shape (h, w, 3) float RGB in [0, 1] (or grey)
    model : ASMModel, optional
        Default: the shipped model.
    pupils : ndarray, shape (2, 2), optional
        Known ``(x, y)`` pupil positions (image-left first) to start from
        instead of the face detector.

    Raises :class:`~facetex.core.errors.FacetexError` when no face is found.
    See :func:`fit_faces` for every face and the fit-quality scores.
    """
    from facetex.core.errors import FacetexError

    model = model or load_model()
    fits = fit_faces(image, model, "largest", pupils)
    if not fits:
        raise FacetexError("no face found")
    return model.layout.template(fits[0].points)


FACES = ("largest", "all")


def fit_faces(image: np.ndarray, model: ASMModel | None = None, faces: str = "largest",
              pupils: np.ndarray | None = None) -> list:
    """Delineate the faces of ``image``: a list of :class:`asm.quality.Fit`, largest face first.

    ``faces``: ``"largest"`` (at most one fit) or ``"all"`` (one per detected
    face; detections overlapping a larger one are dropped). ``pupils``
    (``(2, 2)`` x, y, image-left first) start one fit there instead of the
    detector. Each fit carries per-point scores and, if the model has a
    quality model, the expected NME. An empty list: no face found.
    """
    from .detect import search_starts
    from .frame import grey_pyramid
    from .quality import Fit, diagnose
    from .search import initial_pose, pose_from_pupils, search

    if faces not in FACES:
        from facetex.core.errors import FacetexError

        raise FacetexError(f"unknown value {faces!r} (use largest or all)", param="faces")
    model = model or load_model()
    pyr = grey_pyramid(image)
    if pupils is not None:
        starts = [(pose_from_pupils(model, pupils), True, None)]
    else:
        starts = [(initial_pose(model, d.centre, d.width, d.angle), d.confirmed, d)
                  for d in search_starts(image, faces == "largest")]
    fits = []
    for pose, confirmed, det in starts:
        state: dict = {}
        points, _ = search(model, image, pose, pyramid=pyr, state=state)
        scores, feats = diagnose(model, pyr, state, points, confirmed)
        fit = Fit(points, scores, feats, detection=det)
        if model.quality is not None:
            fit.expected_nme = model.quality.expected_nme(feats)
        fits.append(fit)
    return fits
