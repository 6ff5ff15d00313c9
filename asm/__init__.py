"""Automatic delineation with a self-trained Active Shape Model.

- :func:`train` learns a model from delineated faces (:mod:`asm.train`);
- :func:`delineate` places the model's template on a new photograph;
- :func:`load_model` / :meth:`ASMModel.save` read and write model files
  (``.npz``, no pickle);  ``load_model()`` gives the one shipped with
  facetex, trained on the 102 London faces.

Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

from .fit import delineate, fit_faces, load_model
from .model import ASMModel, Settings
from .train import train

__all__ = ["ASMModel", "Settings", "delineate", "fit_faces", "load_model", "train"]
