"""facetex: facial prototypes and transforms with wavelet texture.

After Tiddeman, Burt & Perrett, "Prototyping and Transforming Facial Textures
for Perception Research", IEEE CG&A 21(5), 2001.

Every verb of the command line is a function here under the command's name
(``facetex average`` is :func:`average`, ``facetex model build`` is
:func:`model_build`), with the same parameters and defaults; faces are
:class:`Face` objects (:func:`read_face` reads one). Points are ``(x, y)``
pixels, origin top-left (as in ``.tem`` files); images are float32 RGB in
[0, 1].

The names are imported when first used (``import facetex`` itself loads no
image library), and the subpackages show the layers: ``core``, ``types``,
``io``, ``geometry``, ``texture``, ``synthesis``, ``stats``, ``figures``,
``verbs``, ``jobs``, ``cli``, ``editor``.

    >>> import facetex as ft
    >>> sorted(ft.__all__)[:4]
    ['Context', 'Face', 'FaceModel', 'FacetexError']
"""

from __future__ import annotations

import importlib

__version__ = "0.2.0"

#: Every public name and the module that defines it.
_API = {
    # the verbs
    "average": "facetex.synthesis.prototype",
    "transform": "facetex.synthesis.transform",
    "caricature": "facetex.synthesis.morph", "morph": "facetex.synthesis.morph",
    "continuum": "facetex.synthesis.morph", "loop": "facetex.synthesis.morph",
    "mirror": "facetex.synthesis.mirror", "symmetrise": "facetex.synthesis.mirror",
    "symmetrize": "facetex.synthesis.mirror",
    "mask": "facetex.geometry.masks",
    "align": "facetex.geometry.affine", "crop": "facetex.geometry.affine", "pad": "facetex.geometry.affine",
    "resize": "facetex.geometry.affine", "rotate": "facetex.geometry.affine",
    "draw": "facetex.figures.draw", "label": "facetex.figures.draw", "sheet": "facetex.figures.draw",
    "texture_plot": "facetex.figures.draw",
    "delineate": "facetex.verbs.delineation", "train_asm": "facetex.verbs.delineation",
    "eval_asm": "facetex.verbs.delineation",
    "model_build": "facetex.stats.model", "model_project": "facetex.stats.model",
    "model_direction": "facetex.stats.model", "model_render": "facetex.stats.model",
    "model_modes": "facetex.stats.model", "model_sample": "facetex.stats.model",
    "model_compare": "facetex.stats.compare",
    # types, files and the run
    "Face": "facetex.types.face", "Template": "facetex.types.template", "Line": "facetex.types.template",
    "Layout": "facetex.types.layout", "load_layout": "facetex.types.layout",
    "FaceModel": "facetex.stats.model", "PCAModel": "facetex.stats.pca",
    "FacetexError": "facetex.core.errors", "Context": "facetex.core.context", "Settings": "facetex.core.context",
    "read_face": "facetex.io.faces", "write_face": "facetex.io.faces", "read_faces": "facetex.io.faces",
    "shipped_prototype": "facetex.io.faces",
    "read_image": "facetex.io.images", "write_image": "facetex.io.images",
    "read_tem": "facetex.io.tem", "write_tem": "facetex.io.tem",
    # the geometry a script may want
    "warp": "facetex.geometry.warp", "Mesh": "facetex.geometry.warp",
    "procrustes": "facetex.geometry.alignment", "mean_shape": "facetex.geometry.alignment",
    "similarity_fit": "facetex.geometry.alignment", "transformed_shape": "facetex.synthesis.transform",
}
_SUBPACKAGES = ("core", "types", "io", "geometry", "texture", "synthesis", "stats", "figures", "verbs", "jobs",
                "cli", "editor")

__all__ = sorted(_API)


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value  # looked up once
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f"facetex.{name}")
    raise AttributeError(f"module 'facetex' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API) | set(_SUBPACKAGES))
