"""``facetex demo``: the main job on the prototypes that ship with facetex.

The prototypes in ``training_templates/demo/`` were built by facetex from the
Face Research Lab London Set (young: the 23 faces aged <= 22; old: the 17 aged
>= 35), plain and texture-enhanced; see training_templates/NOTICE.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from facetex.io.faces import shipped_prototype, write_face
from facetex.figures.draw import draw_template, strip
from facetex.io.images import write_image
from facetex.synthesis.transform import transform


def stack_rows(rows: list[np.ndarray]) -> np.ndarray:
    """Figure rows one above the other, padded with white to a common width."""
    width = max(r.shape[1] for r in rows)
    padded = [np.pad(r, ((0, 8), (0, width - r.shape[1]), (0, 0)), constant_values=1.0) for r in rows]
    return np.vstack(padded)


def demo_subject():
    """A real photograph that ships with a dependency, delineated by the default model.

    scikit-image's ``data.astronaut()``: Eileen Collins, NASA (public domain).
    """
    import asm
    from skimage import data

    from facetex.types.face import Face

    image = data.astronaut().astype(np.float32) / 255.0
    return Face(asm.delineate(image), image)


def _crop_to_face(image: np.ndarray, template, margin: float = 0.35) -> np.ndarray:
    lo, hi = template.points.min(axis=0), template.points.max(axis=0)
    pad = margin * (hi - lo)
    x0, y0 = np.maximum(lo - pad, 0).astype(int)
    x1, y1 = np.minimum(hi + pad, image.shape[1::-1]).astype(int)
    return image[y0:y1, x0:x1]


def run_demo(out: Path) -> Iterator[str]:
    """Write the demo's images and figure into ``out``; yield a line per file."""
    young, old = shipped_prototype("young"), shipped_prototype("old")
    young_t, old_t = shipped_prototype("young_textured"), shipped_prototype("old_textured")
    subject = demo_subject()
    write_face(out / "astronaut.png", subject)
    yield f"wrote {out / 'astronaut.png'} (+ .tem, delineated automatically)"
    results = {
        "older: shape + colour": transform(subject, young_t, old_t, texture=0),
        "older: + texture": transform(subject, young_t, old_t, texture=1),
        "younger: + texture": transform(subject, young_t, old_t, shape=-1, colour=-1, texture=-1),
    }
    for label, res in results.items():
        stem = "astronaut_" + label.replace(": ", "_").replace(" + ", "_").replace("+ ", "").replace(" ", "_")
        write_face(out / f"{stem}.png", res)
        yield f"wrote {out / stem}.png (+ .tem)"
    prototypes = strip([young.image, young_t.image, old.image, old_t.image],
                       ["young prototype", "young, textured", "old prototype", "old, textured"], height=360,
                       title="prototypes of the London set: plain blend vs texture-enhanced (eq. 6-8)")
    crop = lambda face: _crop_to_face(face.image, subject.template)  # noqa: E731
    transforms = strip([_crop_to_face(draw_template(subject.image, subject.template), subject.template),
                        crop(subject)] + [crop(r) for r in results.values()],
                       ["delineated automatically", "original"] + list(results), height=360,
                       title="a new photograph, delineated by the shipped ASM, transformed by the "
                             "young -> old difference")
    write_image(out / "demo_figure.png", stack_rows([prototypes, transforms]))
    yield f"wrote {out / 'demo_figure.png'} (before/after figure)"
