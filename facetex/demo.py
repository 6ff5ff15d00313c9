"""``facetex demo``: the main job on the prototypes that ship with facetex.

The prototypes in ``training_templates/demo/`` were built by facetex from the
Face Research Lab London Set (young: the 23 faces aged <= 22; old: the 17 aged
>= 35; see training_templates/NOTICE).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import training_templates

from .face import read_face
from .figures import draw_template, sheet
from .imageio import write_image
from .template import write_tem
from .transform import transform


def shipped_prototype(name: str):
    """A shipped demo prototype as a :class:`~facetex.face.Face` (``"young"``, ``"old"``...)."""
    return read_face(training_templates.path(f"demo/{name}.png"), load=True)


def run_demo(out: Path) -> Iterator[str]:
    """Write the demo's images and figure into ``out``; yield a line per file."""
    young, old = shipped_prototype("young"), shipped_prototype("old")
    subject = young
    steps = {
        "shape only": dict(shape=1.0, colour=0.0),
        "colour only": dict(shape=0.0, colour=1.0),
        "shape + colour": dict(shape=1.0, colour=1.0),
    }
    results = {}
    for label, amounts in steps.items():
        res = transform(subject, young, old, **amounts)
        stem = "aged_" + label.replace(" + ", "_").replace(" ", "_")
        write_image(out / f"{stem}.png", res.image)
        write_tem(out / f"{stem}.tem", res.template)
        results[label] = res
        yield f"wrote {out / stem}.png"
    fig = sheet([draw_template(young.image, young.template), young.image, old.image]
                + [r.image for r in results.values()],
                ["young prototype (template)", "young prototype", "old prototype"]
                + [f"young, aged: {k}" for k in results], height=360,
                title="facetex demo: transforming by the young -> old prototype difference")
    write_image(out / "demo_figure.png", fig)
    yield f"wrote {out / 'demo_figure.png'} (before/after figure)"
