"""Rebuild the files that ship in ``training_templates/`` from the London set.

    python tools/build_assets.py layouts   # frl_189.json, frl_179.json
    python tools/build_assets.py demo      # demo/ prototypes
    python tools/build_assets.py asm       # asm_default.npz

Reads ``$FACETEX_DATA`` (default ``../shared/data/london_neutral``). Everything
shipped is derived by facetex's own code, so it can be checked and rebuilt.
"""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from facetex.geometry.alignment import fit_onto, procrustes
from facetex.io.tem import read_tem

OUT = ROOT / "training_templates"


def data_dir() -> Path:
    return Path(os.environ.get("FACETEX_DATA", ROOT.parent / "shared" / "data" / "london_neutral"))


def london_ids() -> list[str]:
    return sorted(p.stem.split("_")[0] for p in data_dir().glob("*_03.tem"))


def london_ages() -> dict[str, int]:
    ages = {}
    with open(data_dir() / "london_info.csv") as fh:
        for row in csv.DictReader(fh):
            if row["face_age"] != "NA":
                ages[row["face_id"]] = int(row["face_age"])
    return ages


REGIONS_189 = {
    "eyes": list(range(0, 50)),
    "nose": list(range(50, 71)) + list(range(170, 176)) + list(range(179, 183)),
    "brows": list(range(71, 87)),
    "mouth": list(range(87, 109)),
    "outline": list(range(109, 158)) + [183, 184] + list(range(185, 189)),
    "cheeks_chin": list(range(158, 170)) + [176, 177, 178],
}


# Named masks: closed outlines through template points (see the overlay of
# point numbers in the README's layout section).
MASKS_189 = {
    "face": [[109, *range(134, 145), 112, 187, 113, 188, 114, 133, *range(132, 124, -1), 111, 186, 110, 185]],
    "ears": [[109, *range(115, 120), 111, 186, 110, 185], [112, *range(120, 125), 114, 188, 113, 187]],
    "neck": [[*range(126, 133), 157, 184, 183, 145]],
    "head": [[*range(145, 158), 184, 183]],
    "eyes": [list(range(2, 10)), list(range(10, 18))],
    "brows": [[*range(71, 77), 84, 83], [*range(77, 83), 86, 85]],
    "lips": [[*range(87, 94), *range(108, 103, -1)]],
    "teeth": [[87, *range(94, 99), 93, *range(103, 98, -1)]],
}
# Points that are not on the face proper: the outer hair contour and the neck.
NOT_FACE_189 = list(range(145, 158)) + [183, 184]


def mirror_pairs(shapes: np.ndarray) -> list[list[int]]:
    """Left/right point pairs: match the mirrored mean shape to itself (Hungarian)."""
    from scipy.optimize import linear_sum_assignment

    mean = procrustes(shapes)
    mirrored = mean * [-1.0, 1.0]
    match = np.arange(len(mean))
    for _ in range(10):
        # mirrored[i] should land on mean[match[i]]
        aligned = fit_onto(mirrored, mean[match])
        cost = ((aligned[:, None, :] - mean[None, :, :]) ** 2).sum(-1)
        new = linear_sum_assignment(cost)[1]
        if (new == match).all():
            break
        match = new
    assert (match[match] == np.arange(len(match))).all(), "mirror matching is not an involution"
    return sorted({tuple(sorted((int(i), int(match[i])))) for i in range(len(match)) if match[i] != i})


def build_layouts() -> None:
    ids = london_ids()
    tems = [read_tem(data_dir() / f"{i}_03.tem") for i in ids]
    shapes = np.stack([t.points for t in tems])
    lines = [{"closed": ln.closed, "points": list(ln.indices)} for ln in tems[0].lines]
    pairs = mirror_pairs(shapes)
    layout = {
        "name": "frl_189",
        "description": "Face Research Lab 189-point template: the classic 179-point Perrett-lab "
                       "layout (points 0-178) plus 10 later points (nose, chin/neck, ears). "
                       "Points 0 and 1 are the pupils (left, right as seen in the image).",
        "n_points": 189,
        "pupils": [0, 1],
        "lines": lines,
        "mirror_pairs": pairs,
        "regions": REGIONS_189,
        "masks": MASKS_189,
        "not_face": NOT_FACE_189,
    }
    (OUT / "frl_189.json").write_text(_dumps(layout))
    keep = set(range(179))
    layout179 = dict(layout, name="frl_179", n_points=179,
                     description="Classic 179-point Perrett-lab template (points 0-178 of frl_189).")
    layout179["lines"] = [dict(ln, points=[p for p in ln["points"] if p in keep]) for ln in lines]
    layout179["lines"] = [ln for ln in layout179["lines"] if ln["points"]]
    layout179["mirror_pairs"] = [p for p in pairs if p[0] in keep and p[1] in keep]
    layout179["regions"] = {k: [p for p in v if p in keep] for k, v in REGIONS_189.items()}
    layout179["masks"] = {k: [[p for p in o if p in keep] for o in v] for k, v in MASKS_189.items()}
    layout179["not_face"] = [p for p in NOT_FACE_189 if p in keep]
    layout179["parent"], layout179["parent_points"] = "frl_189", sorted(keep)
    (OUT / "frl_179.json").write_text(_dumps(layout179))
    print(f"wrote frl_189.json ({len(pairs)} mirror pairs) and frl_179.json")


def _dumps(obj: dict) -> str:
    """JSON with one list of numbers per line: readable and diffable."""
    text = json.dumps(obj, indent=1)
    import re

    return re.sub(r"\[\s*([-\d,\s]+?)\s*\]", lambda m: "[" + ", ".join(m.group(1).split()).replace(",,", ",") + "]",
                  text) + "\n"


def build_demo(size: int = 600) -> None:
    """Young (age <= 22) and old (age >= 35) prototypes, about ``size`` px, untextured and textured."""
    from facetex.types.face import downscale
    from facetex.io.faces import read_face
    from facetex.io.images import write_image
    from facetex.synthesis.prototype import average
    from facetex.io.tem import write_tem

    ages = london_ages()
    groups = {"young": [i for i, a in ages.items() if a <= 22], "old": [i for i, a in ages.items() if a >= 35]}
    (OUT / "demo").mkdir(exist_ok=True)
    for name, ids in groups.items():
        faces = [read_face(data_dir() / f"{i}_03.jpg") for i in sorted(ids)]
        for textured in (False, True):
            kwargs = {"texture": True} if textured else {}
            proto = downscale(average(faces, **kwargs), size)
            stem = f"{name}_textured" if textured else name
            write_image(OUT / "demo" / f"{stem}.png", proto.image)
            write_tem(OUT / "demo" / f"{stem}.tem", proto.template)
            print(f"wrote demo/{stem}.png from {len(faces)} faces")


def build_asm() -> None:
    """The default Active Shape Model: all 102 London faces, mirrored, default settings."""
    import time

    import asm
    from facetex.io.faces import read_face

    faces = [read_face(data_dir() / f"{i}_03.jpg") for i in london_ids()]
    t0 = time.perf_counter()
    model = asm.train(faces)
    model.training["source"] = "Face Research Lab London Set v5 (DeBruine & Jones 2017), CC BY 4.0"
    out = OUT / "asm_default.npz"
    model.save(out)
    print(f"wrote {out.name}: {len(faces)} faces, {model.shape.n_modes} modes, "
          f"{time.perf_counter() - t0:.1f} s, {out.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    what = sys.argv[1:] or ["layouts", "demo", "asm"]
    for w in what:
        {"layouts": build_layouts, "demo": build_demo, "asm": build_asm}[w]()
