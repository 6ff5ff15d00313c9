"""Cross-validated age prediction from the statistical face model's parts (the issue's protocol).

    python -m studies.model_age [--repeats 20] [--docs]

Features of the 100 aged London faces (:mod:`facetex.model`: shape, Lab
colour, log smoothed-magnitude texture in the mean-shape frame); inside each
fold of a 5-fold CV repeated ``--repeats`` times, each part's PCA (99 % of its
variance) is refitted on the training faces, each part's scores are scaled to
unit total variance, and a ridge regression (penalty chosen by inner CV)
predicts age, or log(age) and takes exp of the prediction. Prints r and MAE
per part and for combinations, both ways, against predicting the mean; and the
cross-validated AUC of sex.

Why log(age): the London ages are skewed (18-54 y, median 25.5 y) and faces
change faster in youth than later, so a linear fit to log age matches the
features better (all parts: r 0.673 against 0.661, MAE 3.90 against 4.04 y).
"""

from __future__ import annotations

import warnings

warnings.filterwarnings("ignore", category=FutureWarning)  # scikit-learn API notices

import argparse

import numpy as np


from .common import DATA, Report, ages
from .instruments import ModelAgeProxy

from facetex.io.faces import read_face
from facetex.stats.model import PARTS, ModelFrame
from facetex.core.parallel import imap
from facetex.stats.pca import PCAModel


def cv(feats: list[dict], y: np.ndarray, parts, repeats: int, classify: bool = False, log: bool = False):
    """Mean r and MAE (or AUC, ``classify``) over ``repeats`` 5-fold splits of ``feats`` (one dict per face)."""
    from sklearn.linear_model import LogisticRegressionCV
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import KFold

    if not classify:
        preds = [ModelAgeProxy(feats, y, seed=r, parts=parts, log=log).held_out() for r in range(repeats)]
        return (float(np.mean([np.corrcoef(p, y)[0, 1] for p in preds])),
                float(np.mean([np.abs(p - y).mean() for p in preds])))
    F = {p: np.stack([f[p] for f in feats]) for p in parts}
    preds = np.zeros((repeats, len(y)))
    for r in range(repeats):
        for train, test in KFold(5, shuffle=True, random_state=r).split(y):
            tr, te = [], []
            for p in parts:
                pca = PCAModel.fit(F[p][train], 0.99)
                # Scores as they are (the leading components carry the most), each part scaled to unit
                # total variance so that no part outweighs another by its units alone.
                k = np.sqrt(pca.total_variance)
                tr.append(pca.project(F[p][train]) / k)
                te.append(pca.project(F[p][test]) / k)
            m = LogisticRegressionCV(Cs=np.logspace(-3, 2, 11), max_iter=2000, scoring="neg_log_loss").fit(
                np.hstack(tr), y[train])
            preds[r, test] = m.predict_proba(np.hstack(te))[:, 1]
    return float(np.mean([roc_auc_score(y, p) for p in preds]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--docs", action="store_true", help="also write the docs' validation page")
    args = ap.parse_args()
    report = Report("model_age", "Age and sex from the face model", __doc__.split("\n\n", 2)[2])
    a = ages()
    ids = sorted(a)
    faces = [read_face(DATA / f"{i}_03.jpg") for i in ids]
    frame = ModelFrame.from_faces(faces)
    frame.features(faces[0])
    feats = list(imap(frame.features, faces))
    y = np.array([a[i] for i in ids], float)
    rows = [("predict the mean", "", f"{np.abs(y - y.mean()).mean():.2f}", "", "")]
    for parts in (["shape"], ["colour"], ["texture"], ["colour", "texture"], ["shape", "colour", "texture"]):
        r, mae = cv(feats, y, parts, args.repeats, log=True)
        r_lin, mae_lin = cv(feats, y, parts, args.repeats)
        rows.append((" + ".join(parts), f"{r:.3f}", f"{mae:.2f}", f"{r_lin:.3f}", f"{mae_lin:.2f}"))
    report.table(rows, (f"age, {len(y)} London faces, 5-fold CV x {args.repeats}", "r (log age)", "MAE y",
                        "r (age)", "MAE y"))
    import csv

    with open(DATA / "london_info.csv") as fh:
        sex = {r["face_id"]: r["face_gender"] for r in csv.DictReader(fh)}
    s = np.array([sex[i] == "male" for i in ids], float)
    report.text(f"Sex AUC (all three parts): {cv(feats, s, PARTS, max(2, args.repeats // 4), classify=True):.3f}")
    if args.docs:
        report.write()


if __name__ == "__main__":
    main()
