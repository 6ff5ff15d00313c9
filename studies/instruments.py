"""Instruments that stand in for human raters: perceived age and identity.

- :class:`ModelAgeProxy`: the statistical face model's cross-validated age
  predictor (the transform issue asks for it once the model exists):
  :mod:`facetex.model` features, PCA per part and ridge on log age.
- :class:`AgeProxy`: a cross-validated ridge regression from facial texture
  and colour to age, trained on real London faces only (never on transformed
  ones). Features: each face warped into the set's mean shape at 448 px, the
  log smoothed magnitude (eq. 6) of every subband of 4 levels averaged on a
  28 x 28 grid inside the face, CIE Lab colour on a 28 x 28 grid, and the
  shape-free luminance pattern at 56 px. Kept beside the model's predictor:
  it reads texture at another scale and grid, and the figures before the
  model existed were measured with it.
- :class:`PatternAgeProxy`: a third age instrument that shares nothing with
  the transform's machinery: no mean-shape warp (the face is only rotated,
  scaled and shifted to put the pupils at fixed places of a 256 px crop), no
  wavelet magnitudes (local binary patterns at two radii and gradient
  histograms, the classic features of age estimation, with the crop's coarse
  Lab colour), ridge on log age. A transform that only moved what the other
  two read would not move it.
- :func:`identity_features` / :class:`IdentityProxy`: who a face is, as the
  correlation between population-standardised descriptors (aligned shape and
  the shape-free luminance at 64 px, the two blocks weighted equally);
  identity distance = 1 - correlation. Reported with the distance between
  different real people, and the rate at which an output's nearest real face
  is its subject.

All are instruments, not truths: they are used to compare options on the
same faces, with their own accuracy reported next to their readings.
"""

from __future__ import annotations

import numpy as np

from facetex.geometry import alignment
from facetex.types.face import Face, downscale, scale_points
from facetex.texture.magnitudes import face_mask, luminance, smoothed_magnitudes
from facetex.geometry.warp import Mesh

SIZE = 448
GRID = 28
LEVELS = 4
PATTERN = True


class Frame:
    """The common frame: the mean shape of the real faces, scaled to ``SIZE`` px."""

    def __init__(self, faces: list[Face]):
        shapes = np.stack([f.points for f in faces])
        size0 = faces[0].size
        mean = alignment.procrustes(shapes)
        self.shape = scale_points(mean, size0, (SIZE, SIZE))
        self.mesh = Mesh(self.shape, (SIZE, SIZE))
        template = faces[0].template.with_points(self.shape)
        self.mask = face_mask(template, (SIZE, SIZE), faces[0].layout, feather=0) > 0.5
        self.layout = faces[0].layout
        self.grid_mask = _cells(self.mask.astype(np.float32)) > 0.99

    def warp(self, face: Face) -> np.ndarray:
        small = downscale(face.loaded(), SIZE)
        return self.mesh.warp(small.pixels()[:, :, :3], small.points)


def _cells(a: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.resize(np.ascontiguousarray(a, np.float32), (GRID, GRID), interpolation=cv2.INTER_AREA)


def age_features(frame: Frame, face: Face) -> np.ndarray:
    """Texture (log smoothed magnitudes on a grid, per subband) and Lab colour on a grid, inside the face."""
    import cv2

    img = frame.warp(face)
    feats = []
    for sx, sy in smoothed_magnitudes(luminance(img), LEVELS):
        for s in (sx, sy):
            feats.append(np.log(_cells(s) + 1e-4)[frame.grid_mask])
    lab = cv2.cvtColor(np.clip(img, 0, 1), cv2.COLOR_RGB2Lab)
    for c in range(3):
        feats.append(_cells(lab[:, :, c])[frame.grid_mask] / 100.0)
    if PATTERN:
        # The signed luminance pattern at 56 px: where folds and shadows are, not only how strong.
        small = cv2.resize(luminance(img), (2 * GRID, 2 * GRID), interpolation=cv2.INTER_AREA)
        m = cv2.resize(frame.mask.astype(np.float32), (2 * GRID, 2 * GRID), interpolation=cv2.INTER_AREA) > 0.99
        feats.append(small[m])
    return np.concatenate(feats)


def identity_features(frame: Frame, face: Face) -> tuple[np.ndarray, np.ndarray]:
    """(aligned shape, shape-free luminance at 64 px inside the face) of one face."""
    import cv2

    shape = alignment.fit_onto(scale_points(face.points, face.size, (SIZE, SIZE)), frame.shape)
    img = luminance(frame.warp(face))
    small = cv2.resize(img, (64, 64), interpolation=cv2.INTER_AREA)
    m = cv2.resize(frame.mask.astype(np.float32), (64, 64), interpolation=cv2.INTER_AREA) > 0.99
    return shape.ravel(), small[m]


class IdentityProxy:
    """Identity distance between faces, standardised on a population of real faces."""

    def __init__(self, population: list[tuple[np.ndarray, np.ndarray]]):
        self.blocks = []
        for k in range(2):
            x = np.stack([p[k] for p in population])
            self.blocks.append((x.mean(axis=0), x.std(axis=0) + 1e-6))
        self.population = [self._z(p) for p in population]

    def _z(self, feats) -> np.ndarray:
        parts = []
        for (mu, sd), x in zip(self.blocks, feats):
            z = (x - mu) / sd
            parts.append(z / np.sqrt(len(z)))  # each block weighs the same
        return np.concatenate(parts)

    def distance(self, a, b) -> float:
        za, zb = self._z(a), self._z(b)
        return 1.0 - float(np.corrcoef(za, zb)[0, 1])

    def nearest(self, feats) -> int:
        z = self._z(feats)
        return int(np.argmax([np.corrcoef(z, p)[0, 1] for p in self.population]))

    def between_people(self) -> float:
        d = [1 - np.corrcoef(a, b)[0, 1] for i, a in enumerate(self.population) for b in self.population[i + 1:]]
        return float(np.mean(d))


class _CrossValidated:
    """What both age instruments share: fold models (``read``), each real face read by the one that did
    not see it. Subclasses set ``features`` (one per real face), ``y`` (their ages) and ``fold_of``."""

    def read(self, fold: int, features) -> float:
        raise NotImplementedError

    def predict(self, index: int, features) -> float:
        """Age of ``features`` by the model that did not see real face ``index`` (its held-out fold)."""
        return self.read(self.fold_of[index], features)

    def scale(self, age):
        """An age (years) in the scale the model regresses, where its reading is linear in the features:
        years here, log years for a log-age model. Changes are compared in this scale."""
        return np.asarray(age, float)

    def held_out(self) -> np.ndarray:
        """Cross-validated predictions of every training face."""
        return np.array([self.predict(i, x) for i, x in enumerate(self.features)])

    def accuracy(self) -> tuple[float, float, float]:
        """(r, MAE, MAE of predicting the mean) of the cross-validated predictions."""
        p = self.held_out()
        return float(np.corrcoef(p, self.y)[0, 1]), float(np.abs(p - self.y).mean()), \
            float(np.abs(self.y - self.y.mean()).mean())


class AgeProxy(_CrossValidated):
    """Ridge regression from :func:`age_features` to age, with cross-validated predictions."""

    def __init__(self, features: np.ndarray, ages: np.ndarray, folds: int = 5, seed: int = 0):
        from sklearn.model_selection import KFold

        self.X, self.y = np.asarray(features), np.asarray(ages, float)
        self.features = self.X
        self.fold_of = np.empty(len(self.y), int)
        for k, (_, test) in enumerate(KFold(folds, shuffle=True, random_state=seed).split(self.X)):
            self.fold_of[test] = k
        self.models = [self._fit(self.fold_of != k) for k in range(folds)]

    def _fit(self, train: np.ndarray):
        from sklearn.linear_model import RidgeCV
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        model = make_pipeline(StandardScaler(), RidgeCV(alphas=np.logspace(0, 5, 21)))
        return model.fit(self.X[train], self.y[train])

    def read(self, fold: int, features: np.ndarray) -> float:
        """Age of ``features`` by fold ``fold``'s model."""
        return float(self.models[fold].predict(np.atleast_2d(features))[0])

    def feature_weights(self, fold: int) -> np.ndarray:
        """Fold ``fold``'s regression as weights on the features themselves ``(d,)``: the predicted age
        (years) changes by ``weights @ change``."""
        scaler, ridge = self.models[fold].steps[0][1], self.models[fold].steps[1][1]
        return ridge.coef_ / scaler.scale_


#: The pattern instrument's crop: its size and where the pupils are put (left, right; y), pixels; the
#: face's window in it (x0, y0, x1, y1: brows to chin, cheek to cheek) and the side of a pattern cell.
#: Chosen on the 100 aged London faces (5-fold CV, three seeds): r 0.56 with 256 px crops and 32 px
#: cells at radii 1-2, 0.61 with 24 px cells, 0.63 as here; without the gradient histograms 0.50.
CROP, PUPILS_X, PUPILS_Y = 384, (132.0, 252.0), 156.0
WINDOW, CELL, RADII = (48, 72, 336, 360), 36, ((8, 1), (16, 2), (24, 3))


def pattern_features(face: Face) -> np.ndarray:
    """Local binary patterns (uniform, radii 1 to 3), gradient histograms and Lab on a grid of the face,
    in a crop where only the pupils are aligned (see :class:`PatternAgeProxy`)."""
    import cv2
    from skimage.feature import hog, local_binary_pattern

    i, j = face.layout.pupils
    dst = np.array([[PUPILS_X[0], PUPILS_Y], [PUPILS_X[1], PUPILS_Y]])
    A, t = alignment.similarity_fit(face.points[[i, j]], dst)  # the pupils exactly onto their places
    img = cv2.warpAffine(np.ascontiguousarray(face.pixels()[:, :, :3], np.float32), np.c_[A, t], (CROP, CROP),
                         flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
    x0, y0, x1, y1 = WINDOW
    region = (luminance(img[y0:y1, x0:x1]) * 255).astype(np.uint8)
    feats = []
    for points, radius in RADII:
        codes = local_binary_pattern(region, points, radius, method="uniform").astype(int)
        for y in range(0, region.shape[0] - CELL + 1, CELL):
            for x in range(0, region.shape[1] - CELL + 1, CELL):
                h = np.bincount(codes[y:y + CELL, x:x + CELL].ravel(), minlength=points + 2)
                feats.append(np.sqrt(h / h.sum()))  # Hellinger: histograms become comparable by ridge
    feats.append(hog(region, orientations=9, pixels_per_cell=(CELL, CELL), cells_per_block=(2, 2)))
    lab = cv2.cvtColor(np.clip(img[y0:y1, x0:x1], 0, 1), cv2.COLOR_RGB2Lab)
    feats.append(cv2.resize(lab, (6, 6), interpolation=cv2.INTER_AREA).ravel() / 100.0)
    return np.concatenate([np.ravel(f) for f in feats]).astype(np.float64)


class PatternAgeProxy(AgeProxy):
    """Ridge regression from :func:`pattern_features` to log age, cross-validated (see the module notes)."""

    def _fit(self, train: np.ndarray):
        from sklearn.linear_model import RidgeCV
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        model = make_pipeline(StandardScaler(), RidgeCV(alphas=np.logspace(0, 6, 25)))
        return model.fit(self.X[train], np.log(self.y[train]))

    def scale(self, age):
        return np.log(age)

    def read(self, fold: int, features: np.ndarray) -> float:
        return float(np.exp(self.models[fold].predict(np.atleast_2d(features))[0]))


def age_feature_blocks(frame: Frame) -> list[tuple[str, slice]]:
    """The named blocks of :func:`age_features`, in order: each texture subband, L*, a*, b*, the pattern."""
    n = int(frame.grid_mask.sum())
    names = [f"texture L{k} {o}" for k in range(LEVELS) for o in "xy"] + ["colour L*", "colour a*", "colour b*"]
    blocks = [(name, slice(i * n, (i + 1) * n)) for i, name in enumerate(names)]
    if PATTERN:
        blocks.append(("luminance pattern", slice(len(names) * n, None)))
    return blocks


class ModelAgeProxy(_CrossValidated):
    """The statistical face model's cross-validated age predictor (:mod:`facetex.model`, as
    ``studies/model_age.py`` measures it): per fold, each part's PCA (99 % of its variance) is fitted
    on the training faces and scaled to unit total variance, and a ridge regression predicts log age
    (``log=False``: age itself). ``features``: one dict of part features per real face."""

    PARTS = ("shape", "colour", "texture")

    def __init__(self, features: list[dict], ages: np.ndarray, folds: int = 5, seed: int = 0,
                 parts=PARTS, log: bool = True):
        from sklearn.linear_model import RidgeCV
        from sklearn.model_selection import KFold

        from facetex.stats.pca import PCAModel

        self.y = np.asarray(ages, float)
        self.features, self.parts, self.log = features, tuple(parts), log
        self.fold_of = np.empty(len(self.y), int)
        self.models = []
        for k, (train, test) in enumerate(KFold(folds, shuffle=True, random_state=seed).split(self.y)):
            self.fold_of[test] = k
            X = {p: np.stack([features[i][p] for i in train]) for p in self.parts}
            pcas = {p: PCAModel.fit(X[p], 0.99) for p in self.parts}
            y = np.log(self.y[train]) if log else self.y[train]
            self.models.append((pcas, RidgeCV(alphas=np.logspace(-3, 4, 29)).fit(self._scores(pcas, X), y)))

    def _scores(self, pcas: dict, X: dict) -> np.ndarray:
        """``(n, k)`` the parts' PCA scores of ``X`` (part -> ``(n, d)``), each part at unit total variance."""
        return np.hstack([pcas[p].project(X[p]) / np.sqrt(pcas[p].total_variance) for p in self.parts])

    def scale(self, age):
        return np.log(age) if self.log else np.asarray(age, float)

    def read(self, fold: int, feats: dict) -> float:
        """Age of one face's features by fold ``fold``'s model."""
        pcas, ridge = self.models[fold]
        pred = float(ridge.predict(self._scores(pcas, {p: np.atleast_2d(feats[p]) for p in self.parts}))[0])
        return float(np.exp(pred)) if self.log else pred

    def feature_weights(self, fold: int) -> dict:
        """Fold ``fold``'s predictor as weights on the features themselves, part -> ``(d,)``: the predicted
        log age (age with ``log=False``) changes by ``weights[p] @ change[p]`` summed over the parts, so a
        change can be read part by part, or block by block within a part (the model is linear)."""
        pcas, ridge = self.models[fold]
        out, start = {}, 0
        for p in self.parts:
            k = pcas[p].n_components
            out[p] = pcas[p].components.T @ ridge.coef_[start:start + k] / np.sqrt(pcas[p].total_variance)
            start += k
        return out

    def held_out(self) -> np.ndarray:
        """Cross-validated predictions of every training face (each fold's faces in one batch)."""
        out = np.empty(len(self.y))
        for k, (pcas, ridge) in enumerate(self.models):
            test = np.flatnonzero(self.fold_of == k)
            pred = ridge.predict(self._scores(pcas, {p: np.stack([self.features[i][p] for i in test])
                                                     for p in self.parts}))
            out[test] = np.exp(pred) if self.log else pred
        return out


def mean_features(feats: list[dict]) -> dict:
    """The mean of several faces' model features, part by part."""
    return {p: np.mean([f[p] for f in feats], axis=0) for p in feats[0]}
