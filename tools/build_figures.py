"""Rebuild the README's figures from material that ships with facetex (no shared data needed).

    python tools/build_figures.py        # docs/verbs.png, docs/edges.png

The subject is scikit-image's ``data.astronaut()`` (Eileen Collins, NASA,
public domain), delineated by the shipped model; the norm and the continuum's
second face are the shipped young prototype (see training_templates/NOTICE).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from facetex.cli.demo import demo_subject
from facetex.io.faces import shipped_prototype
from facetex.figures.draw import contact_sheet, draw_template, label_image
from facetex.geometry.affine import align, crop, rotate
from facetex.io.images import write_image
from facetex.geometry.masks import mask
from facetex.synthesis.mirror import mirror, symmetrise
from facetex.synthesis.morph import caricature, continuum


def build_verbs() -> Path:
    face = demo_subject()
    young = shipped_prototype("young_textured")
    # A head-and-shoulders frame around the face, as the verbs below see it.
    lo, hi = face.points.min(axis=0), face.points.max(axis=0)
    pad = 0.35 * (hi - lo)
    x0, y0 = np.maximum(lo - pad, 0).astype(int)
    x1, y1 = np.minimum(hi + pad, np.array(face.size[::-1]) - 1).astype(int)
    face = crop(face, (x0, y0, x1 - x0, y1 - y0))
    i, j = face.layout.pupils
    h, w = face.size
    frames = continuum(face, young, steps=3)
    tiles = [
        ("original", face),
        ("mirror", mirror(face)),
        ("symmetrise", symmetrise(face)),
        ("symmetrise --colour 0", symmetrise(face, 1.0, 0.0)),
        ("caricature --amount 0.5", caricature(face, young, 0.5)),
        ("continuum, mid-way", frames[1]),
        ("mask face,neck,ears", mask(face, ["face", "neck", "ears"])),
        ("mask --fill patch --feather 8", mask(face, ["face"], fill="patch", feather=8)),
        ("align --to (pupils level)", align(face, to=[(0.38 * w, 0.45 * h), (0.62 * w, 0.45 * h)])),
        ("rotate --degrees 15", rotate(face, 15.0, about="face")),
        ("draw", face.evolve(image=draw_template(face.image, face.template))),
        ("label", face.evolve(image=label_image(face.image, "stimulus 01", position="bottom", colour=(1, 1, 1)))),
    ]
    out = ROOT / "docs" / "verbs.png"
    out.parent.mkdir(exist_ok=True)
    sheet = contact_sheet([t.pixels() for _, t in tiles], [n for n, _ in tiles], columns=6, tile_height=240)
    write_image(out, sheet)
    return out


def build_edges() -> Path:
    """The head's edge at full size: the photograph, made older by the prototypes' plain difference
    (``--no-regions``, as facetex 0.1 did) and by skin's and hair's own differences (the default)."""
    import numpy as np

    from facetex.synthesis.transform import transform
    from facetex.types.layout import face_scale

    face = demo_subject()
    young, old = shipped_prototype("young_textured"), shipped_prototype("old_textured")
    outs = [("photograph", face.image), ("older, --no-regions", transform(face, young, old, regions=False).image),
            ("older (default)", transform(face, young, old).image)]
    unit = face_scale(face.points, face.layout)
    lay = face.layout
    top = face.points[list(lay.masks["head"][0])]
    top = top[np.argmin(top[:, 1])]
    ear = face.points[list(lay.masks["ears"][0])].mean(axis=0)
    neck = face.points[list(lay.masks["neck"][0])].mean(axis=0)
    tiles, names = [], []
    for part, c in (("hair edge", top), ("ear", ear), ("neck", neck)):
        half = int(0.55 * unit)
        x0, y0 = np.clip(np.rint(c).astype(int) - half, 0, None)
        for label, img in outs:
            tiles.append(np.clip(img[y0:y0 + 2 * half, x0:x0 + 2 * half], 0, 1))
            names.append(f"{part}: {label}")
    out = ROOT / "docs" / "edges.png"
    write_image(out, contact_sheet(tiles, names, columns=3, tile_height=300))
    return out


if __name__ == "__main__":
    print(f"wrote {build_verbs()}")
    print(f"wrote {build_edges()}")
