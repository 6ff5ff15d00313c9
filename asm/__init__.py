"""Automatic delineation with a self-trained Active Shape Model.

- :func:`train` learns a model from delineated faces (:mod:`asm.train`);
- :func:`delineate` places the model's template on a new photograph;
- :func:`load_model` / :meth:`ASMModel.save` read and write model files
  (``.npz``, no pickle); :func:`default_model` is the one shipped with
  facetex, trained on the 102 London faces.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

import os

import numpy as np

from .model import ASMModel, Settings
from .train import train

DEFAULT_MODEL = "asm_default.npz"
_default = None


def load_model(path: str | os.PathLike | None = None) -> ASMModel:
    """A model file, or the shipped default model when ``path`` is None."""
    global _default
    if path is not None:
        return ASMModel.load(path)
    if _default is None:
        import training_templates

        _default = ASMModel.load(training_templates.path(DEFAULT_MODEL))
    return _default


def delineate(image: np.ndarray, model: ASMModel | None = None, pupils: np.ndarray | None = None):
    """Delineate the largest face in ``image`` and return its :class:`~facetex.template.Template`.

    Parameters
    ----------
    image : ndarray, shape (h, w, 3) float RGB in [0, 1] (or grey)
    model : ASMModel, optional
        Default: the shipped model.
    pupils : ndarray, shape (2, 2), optional
        Known ``(x, y)`` pupil positions (image-left first) to start from
        instead of the face detector.

    Raises :class:`~facetex.errors.FacetexError` when no face is found.
    """
    from facetex.errors import FacetexError

    from .detect import detect_faces
    from .frame import grey_pyramid
    from .search import initial_pose, pose_from_pupils, search

    model = model or load_model()
    pyr = grey_pyramid(image)
    if pupils is not None:
        pose = pose_from_pupils(model, pupils)
    else:
        dets = detect_faces(image)
        if not dets:
            raise FacetexError("no face found")
        pose = initial_pose(model, dets[0].centre, dets[0].width, dets[0].angle)
    points, _ = search(model, image, pose, pyramid=pyr)
    return model.layout.template(points)


__all__ = ["ASMModel", "Settings", "delineate", "load_model", "train"]
