"""How much of each part's variation the statistical face model captures, on faces it has not seen.

    python -m studies.model_variance [--docs]

All 102 London faces. Prints, per part (shape, colour, texture): the
components needed for 90 / 95 / 98 % of the variance and the first three
components' percentages (the model's variance table, ``MODEL.vars.csv``);
then the 5-fold held-out reconstruction error against the number of modes:
each fold's PCA is fitted on the other four, its held-out faces are
projected on the first k modes and reconstructed, and the error is the
squared residual as a fraction of the held-out faces' variance about the
training mean (1.0: the model explains nothing of a new face).
"""

from __future__ import annotations


import numpy as np


from .common import DATA, Report

from facetex.io.faces import read_face
from facetex.stats.model import PARTS, ModelFrame
from facetex.core.parallel import imap
from facetex.stats.pca import PCAModel

MODES = (1, 5, 10, 20, 40, 60, 80)


def held_out_error(X: np.ndarray, modes, folds: int = 5, seed: int = 0) -> list[float]:
    """Mean over folds of the held-out residual fraction, for each number of modes."""
    order = np.random.default_rng(seed).permutation(len(X))
    out = np.zeros(len(modes))
    for k in range(folds):
        test = order[k::folds]
        train = np.setdiff1d(order, test)
        pca = PCAModel.fit(X[train])
        total = float(((X[test] - pca.mean) ** 2).sum())
        for j, n in enumerate(modes):
            rec = pca.reconstruct(X[test], min(n, pca.n_components))
            out[j] += float(((X[test] - rec) ** 2).sum()) / total / folds
    return list(out)


def main() -> None:
    import sys

    report = Report("model_variance", "How much of each part's variation the face model captures",
                    __doc__.split("\n\n", 2)[2])
    faces = [read_face(p) for p in sorted(DATA.glob("*_03.jpg"))]
    frame = ModelFrame.from_faces(faces)
    frame.features(faces[0])
    feats = list(imap(frame.features, faces))
    F = {p: np.stack([f[p] for f in feats]) for p in PARTS}
    rows = []
    for p in PARTS:
        ratio = PCAModel.fit(F[p]).variance_ratio
        cum = np.cumsum(ratio)
        need = [int(np.searchsorted(cum, t) + 1) for t in (0.90, 0.95, 0.98)]
        rows.append((p, F[p].shape[1], *need, " / ".join(f"{100 * r:.1f}" for r in ratio[:3])))
    report.table(rows, (f"{len(faces)} London faces", "features", "modes 90 %", "95 %", "98 %",
                        "PC1 / PC2 / PC3 %"))
    rows = [(p, *(f"{e:.3f}" for e in held_out_error(F[p], MODES))) for p in PARTS]
    report.table(rows, ("held-out residual (5-fold)", *(f"k={k}" for k in MODES)))
    if "--docs" in sys.argv[1:]:
        report.write()


if __name__ == "__main__":
    main()
