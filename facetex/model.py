"""Statistical face model: how faces vary in shape, colour and wavelet-magnitude texture.

Every face is brought into the set's mean shape (:class:`ModelFrame`, 448 px
on its longer side) and described by three parts:

- ``shape``: its points, similarity-aligned to the mean shape (2n values, px);
- ``colour``: CIE Lab of the shape-free face averaged on a 56 x 56 grid,
  inside the face (L*, a*, b* / 100);
- ``texture``: log(sigma + 1e-4) of every subband of a 4-level pyramid of the
  luminance (eq. 6, both orientations), averaged on a 28 x 28 grid inside the
  face. The smoothed magnitudes are smooth fields, so a coarse grid keeps
  what varies between faces.

Each part gets its own :class:`~facetex.pca.PCAModel`, fitted in one
streaming pass (memory independent of the number of faces); a second pass
gives every face's scores. :func:`build` returns a :class:`FaceModel`, which
saves as plain ``.npz`` arrays plus JSON (no pickle).
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from . import alignment
from .errors import FacetexError
from .face import Face, downscale, scale_points
from .pca import PCAAccumulator, PCAModel

FRAME = 448
TEXTURE_GRID = 28
COLOUR_GRID = 56
#: A grid cell counts when this much of it lies inside the face (0.5 and a 112 grid for colour
#: measured the same age prediction within noise).
CELL_INSIDE = 0.99
LEVELS = 4
PARTS = ("shape", "colour", "texture")
FORMAT = "facetex-model-1"


def _cells(a: np.ndarray, n: int) -> np.ndarray:
    import cv2

    return cv2.resize(np.ascontiguousarray(a, np.float32), (n, n), interpolation=cv2.INTER_AREA)


@dataclass
class ModelFrame:
    """The common frame: the mean shape ``(n, 2)`` (x, y px) in a ``size`` (h, w) image."""

    shape: np.ndarray
    size: tuple[int, int]
    layout: str | None = None

    @classmethod
    def from_faces(cls, faces: Sequence[Face]) -> "ModelFrame":
        size0 = faces[0].size
        k = FRAME / max(size0)
        size = (round(size0[0] * k), round(size0[1] * k))
        shapes = np.stack([scale_points(f.points, f.size, size) for f in faces])
        lay = faces[0].layout
        return cls(alignment.procrustes(shapes), size, lay.name if lay else None)

    def _prepare(self, layout):
        from .texture import face_mask
        from .warp import Mesh

        if getattr(self, "_mesh", None) is None:
            self._mesh = Mesh(self.shape, self.size)
            from .template import Template

            inside = face_mask(Template(self.shape), self.size, layout, feather=0) > 0.5
            self._texture_cells = _cells(inside, TEXTURE_GRID) > CELL_INSIDE
            self._colour_cells = _cells(inside, COLOUR_GRID) > CELL_INSIDE

    def features(self, face: Face) -> dict[str, np.ndarray]:
        """The three parts of one face (see the module notes)."""
        import cv2

        from .texture import luminance, smoothed_magnitudes

        self._prepare(face.layout)
        small = downscale(face.loaded(), max(self.size))
        img = self._mesh.warp(small.pixels()[:, :, :3], scale_points(face.points, face.size, self.size))
        shape = alignment.fit_onto(scale_points(face.points, face.size, self.size), self.shape).ravel()
        lab = cv2.cvtColor(np.clip(img, 0, 1), cv2.COLOR_RGB2Lab)
        colour = np.concatenate([_cells(lab[:, :, c], COLOUR_GRID)[self._colour_cells] / 100.0 for c in range(3)])
        texture = np.concatenate([np.log(_cells(s, TEXTURE_GRID) + 1e-4)[self._texture_cells]
                                  for pair in smoothed_magnitudes(luminance(img), LEVELS) for s in pair])
        return {"shape": shape, "colour": colour, "texture": texture}


@dataclass
class FaceModel:
    """Shape, colour and texture PCAs of a set of faces, their scores and covariates."""

    frame: ModelFrame
    parts: dict[str, PCAModel]
    names: list[str]
    scores: dict[str, np.ndarray]
    covariates: dict[str, np.ndarray] = field(default_factory=dict)
    levels: dict[str, list[str]] = field(default_factory=dict)  # text covariates: the two levels (0, 1)
    directions: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # covariate -> part -> scores/unit

    def direction(self, covariate: str, part: str) -> np.ndarray:
        """How the part's features change per unit of ``covariate``, in feature space ``(d,)``."""
        return self.directions[covariate][part] @ self.parts[part].components[: len(self.directions[covariate][part])]

    def variance_rows(self) -> list[tuple]:
        """``(part, PC, variance, percent, cumulative percent)`` for every component."""
        rows = []
        for part, m in self.parts.items():
            cum = 0.0
            for i, (v, r) in enumerate(zip(m.variances, m.variance_ratio), 1):
                cum += r
                rows.append((part, i, float(v), 100 * float(r), 100 * cum))
        return rows

    def save(self, path: str | os.PathLike) -> None:
        from .npzfile import save_npz

        arrays = {"format": np.array(FORMAT), "frame_shape": self.frame.shape,
                  "meta": np.array(json.dumps({"size": list(self.frame.size), "layout": self.frame.layout,
                                               "names": self.names, "parts": list(self.parts),
                                               "covariates": list(self.covariates), "levels": self.levels,
                                               "directions": {c: list(p) for c, p in self.directions.items()}}))}
        for part, m in self.parts.items():
            arrays.update(m.to_arrays(f"{part}_"))
            arrays[f"{part}_scores"] = self.scores[part]
        for name, v in self.covariates.items():
            arrays[f"covariate_{name}"] = v
        for name, parts in self.directions.items():
            for part, d in parts.items():
                arrays[f"direction_{name}__{part}"] = d
        save_npz(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "FaceModel":
        from .npzfile import load_npz

        path = Path(path)
        a = load_npz(path, "face model")
        try:
            if str(a["format"]) != FORMAT:
                raise ValueError("not a facetex face model")
            meta = json.loads(str(a["meta"]))
            parts = {p: PCAModel.from_arrays(a, f"{p}_") for p in meta["parts"]}
            directions = {c: {p: np.asarray(a[f"direction_{c}__{p}"]) for p in ps}
                          for c, ps in meta.get("directions", {}).items()}
            return cls(ModelFrame(np.asarray(a["frame_shape"]), tuple(meta["size"]), meta["layout"]), parts,
                       list(meta["names"]), {p: np.asarray(a[f"{p}_scores"]) for p in parts},
                       {c: np.asarray(a[f"covariate_{c}"], float) for c in meta["covariates"]},
                       meta.get("levels", {}), directions)
        except (KeyError, ValueError, TypeError) as exc:
            raise FacetexError(f"malformed face model ({exc})", path) from None


def build(faces: Sequence[Face], parts: Sequence[str] = PARTS, variance: float = 0.98, workers: int | None = None,
          progress: bool = False) -> FaceModel:
    """The :class:`FaceModel` of ``faces``: one streaming pass for the PCAs, one for the scores."""
    from .face import check_compatible
    from .parallel import imap
    from .progress import track

    faces = list(faces)
    check_compatible(faces)
    if len(faces) < 3:
        raise FacetexError(f"a face model needs at least 3 faces, got {len(faces)}")
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise FacetexError(f"unknown model part {bad[0]!r} (use {', '.join(PARTS)})")
    frame = ModelFrame.from_faces(faces)
    frame.features(faces[0])  # prepares the mesh and masks once, before the threads share them
    accs = {p: PCAAccumulator() for p in parts}
    for feats in track(imap(frame.features, faces, workers), len(faces), "model", progress):
        for p in parts:
            accs[p].add(feats[p][None])
    models = {p: accs[p].model(variance) for p in parts}
    scores = {p: [] for p in parts}
    for feats in track(imap(frame.features, faces, workers), len(faces), "scores", progress):
        for p in parts:
            scores[p].append(models[p].project(feats[p]))
    return FaceModel(frame, models, [f.name for f in faces], {p: np.array(v) for p, v in scores.items()})


def read_covariates(path: str | os.PathLike, names: Sequence[str], id_column: str) -> tuple[dict, dict, dict]:
    """Covariates for faces ``names`` (image stems) from a CSV: ``(values, levels, missing counts)``.

    A face matches the row whose ``id_column`` equals its stem or the part
    of its stem before the first ``_`` (``001`` matches ``001_03``); a missing
    or ambiguous match is an error. Numeric columns become floats, with empty
    and ``NA`` cells missing (NaN); a text column of two levels becomes 0/1
    (levels sorted); any other text column is left out.
    """
    from .imageio import read_bytes

    path = Path(path)
    text = read_bytes(path, "covariate file").decode("utf-8-sig", errors="replace")
    rows = list(csv.DictReader(text.splitlines()))
    if not rows or id_column not in rows[0]:
        raise FacetexError(f"no column {id_column!r} (columns: {', '.join(rows[0]) if rows else 'none'})", path)
    by_id: dict[str, list[dict]] = {}
    for r in rows:
        by_id.setdefault(r[id_column].strip(), []).append(r)
    matched = []
    for n in names:
        hits = by_id.get(n) or by_id.get(n.split("_")[0])
        if not hits:
            raise FacetexError(f"no row for face {n} (column {id_column})", path)
        if len(hits) > 1:
            raise FacetexError(f"{len(hits)} rows match face {n} (column {id_column})", path)
        matched.append(hits[0])
    values, levels, missing = {}, {}, {}
    for col in rows[0]:
        if col == id_column:
            continue
        cells = [r[col].strip() for r in matched]
        present = [c for c in cells if c not in ("", "NA", "NaN", "nan")]
        try:
            nums = [float(c) for c in present]
            values[col] = np.array([float(c) if c in present else math.nan for c in cells])
            missing[col] = len(cells) - len(nums)
            continue
        except ValueError:
            pass
        kinds = sorted(set(present))
        numeric_like = sum(_is_number(c) for c in present)
        if numeric_like > len(present) / 2:
            bad = next(c for c in present if not _is_number(c))
            raise FacetexError(f"column {col!r} is numeric but has the value {bad!r}", path)
        if len(kinds) == 2:
            levels[col] = kinds
            values[col] = np.array([float(kinds.index(c)) if c in kinds else math.nan for c in cells])
            missing[col] = len(cells) - len(present)
    return values, levels, missing


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def covariation(scores: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Blanz & Vetter's attribute direction: how the scores change per unit of the covariate.

    ``sum_i (c_i - mean c)(s_i - mean s) / sum_i (c_i - mean c)^2`` over the faces
    with a value: the regression of the features on the covariate, which is
    what *making a face older* means (unlike the coefficients of a predictor).
    """
    ok = ~np.isnan(values)
    c = values[ok] - values[ok].mean()
    s = scores[ok] - scores[ok].mean(axis=0)
    return (c @ s) / max(float(c @ c), 1e-300)


def predict_cv(model: FaceModel, covariate: str, parts: Sequence[str], folds: int = 5, repeats: int = 20) -> dict:
    """Cross-validated prediction of a covariate from the model's scores (ridge; logistic for 0/1).

    The PCAs are the model's own (fitted on every face), so this is a little
    optimistic next to refitting them inside each fold
    (``benchmarks/model_age.py`` does that). Returns r and MAE (or AUC), the
    mean-prediction MAE and how many faces had a value.
    """
    import warnings

    from sklearn.model_selection import KFold

    y = model.covariates[covariate]
    ok = ~np.isnan(y)
    X = np.hstack([model.scores[p][ok] / np.sqrt(model.parts[p].total_variance) for p in parts])
    y = y[ok]
    binary = covariate in model.levels
    preds = np.zeros((repeats, len(y)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for r in range(repeats):
            for train, test in KFold(folds, shuffle=True, random_state=r).split(X):
                if binary:
                    from sklearn.linear_model import LogisticRegressionCV

                    m = LogisticRegressionCV(Cs=np.logspace(-3, 2, 11), max_iter=2000).fit(X[train], y[train])
                    preds[r, test] = m.predict_proba(X[test])[:, 1]
                else:
                    from sklearn.linear_model import RidgeCV

                    preds[r, test] = RidgeCV(alphas=np.logspace(-3, 3, 25)).fit(X[train], y[train]).predict(X[test])
    out = {"n": int(ok.sum()), "missing": int((~ok).sum())}
    if binary:
        from sklearn.metrics import roc_auc_score

        out["auc"] = float(np.mean([roc_auc_score(y, p) for p in preds]))
    else:
        out["r"] = float(np.mean([np.corrcoef(p, y)[0, 1] for p in preds]))
        out["mae"] = float(np.mean([np.abs(p - y).mean() for p in preds]))
        out["mae_mean"] = float(np.abs(y - y.mean()).mean())
    return out
