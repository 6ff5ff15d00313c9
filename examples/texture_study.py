"""An example study: do younger and older faces differ in their texture?

    python examples/texture_study.py [-o texture_study.png]

Builds a face model of the London set (``FACETEX_DATA`` or ../shared/data/
london_neutral) with the ages, then compares the texture scores of the
faces aged <= 22 and >= 35 component by component (Welch's t-test, in SD
units), and draws the two groups' mean scores on the first ten texture
components with the age direction's share of each. The same steps on the
command line:

    facetex model build london/ -o london.npz --covariates london/london_info.csv
    # london.scores.csv: one row per face, texture_PC1 ... in SD units, face_age
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from facetex.io.faces import read_face
from facetex.figures.draw import bar_chart
from facetex.io.images import write_image
from facetex.stats.model import build, read_covariates


def main() -> None:
    from scipy.stats import ttest_ind

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", default="texture_study.png")
    args = ap.parse_args()
    data = Path(os.environ.get("FACETEX_DATA", ROOT.parent / "shared" / "data" / "london_neutral"))
    faces = [read_face(p) for p in sorted(data.glob("*_03.jpg"))]
    model = build(faces, parts=("texture",), progress=True)
    values, _, missing = read_covariates(data / "london_info.csv", model.names, "face_id")
    age = values["face_age"]
    scores = model.parts["texture"].to_sd(model.scores["texture"])
    young, old = age <= 22, age >= 35
    print(f"{len(model.names)} faces ({missing['face_age']} without an age); young {young.sum()}, old {old.sum()}; "
          f"{scores.shape[1]} texture components")
    print("component  young mean  old mean   t      p")
    k = min(10, scores.shape[1])
    for i in range(k):
        t, p = ttest_ind(scores[young, i], scores[old, i], equal_var=False)
        print(f"texture PC{i + 1:<3d} {scores[young, i].mean():+9.2f} {scores[old, i].mean():+9.2f} {t:+6.2f} {p:8.4f}"
              + ("  *" if p < 0.05 / k else ""))
    # All components at once: how far apart the groups' mean texture is, against shuffled groups.
    gap = np.linalg.norm(scores[young].mean(axis=0) - scores[old].mean(axis=0))
    rng = np.random.default_rng(0)
    both = np.flatnonzero(young | old)
    null = []
    for _ in range(2000):
        perm = rng.permutation(both)
        a, b = perm[:young.sum()], perm[young.sum():]
        null.append(np.linalg.norm(scores[a].mean(axis=0) - scores[b].mean(axis=0)))
    print(f"distance between the groups' mean texture scores: {gap:.2f} SD "
          f"(permutation p = {(np.sum(np.array(null) >= gap) + 1) / (len(null) + 1):.4f})")
    chart = bar_chart([f"PC{i + 1}" for i in range(k)],
                      {"aged <= 22": scores[young, :k].mean(axis=0), "aged >= 35": scores[old, :k].mean(axis=0)},
                      title="Texture scores of younger and older London faces (group means)",
                      ylabel="mean score (SD)")
    write_image(args.output, chart)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
