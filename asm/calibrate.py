"""Learning the fit-quality score from held-out fits (:class:`asm.quality.QualityModel`)."""

from __future__ import annotations

import numpy as np

from .quality import HARD_CASES, QualityModel, fold_split, hard_case

def calibrate(faces, fold_model, workers=None, progress=False, folds: int = 2) -> QualityModel:
    """Learn the :class:`QualityModel` from held-out fits.

    The faces are split into ``folds``; ``fold_model(indices)`` gives a model
    of the faces at ``indices`` (the others), and it fits every face of the
    fold: two in three as they are, one in three as a hard case (cycling
    through :data:`HARD_CASES`); the features of those fits and their true
    NME train the regression.
    """
    from facetex.core.parallel import imap
    from facetex.core.progress import track

    from .fit import fit_faces
    from .evaluate import nme

    faces = list(faces)
    jobs = []
    for held, rest in fold_split(len(faces), folds):
        part = fold_model(rest)
        for f in (faces[i] for i in held):
            n = len(jobs)
            jobs.append((part, f, HARD_CASES[(n // 3) % len(HARD_CASES)] if n % 3 == 2 else None, n))

    def one(job):
        part, face, kind, seed = job
        img, pts = face.pixels(), face.points
        if kind:
            img, pts = hard_case(img, pts, kind, np.random.default_rng(seed))
        fits = fit_faces(img, part, "largest")
        return (fits[0].features, nme(fits[0].points, pts, part.layout.pupils)) if fits else None

    rows = [r for r in track(imap(one, jobs, workers), len(jobs), "quality", progress) if r]
    if len(rows) < 8:
        raise ValueError("too few held-out fits to learn the fit-quality score")
    X = np.array([r[0] for r in rows])
    y = np.array([r[1] for r in rows])
    return QualityModel.fit(X, y)
