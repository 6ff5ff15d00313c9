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

Each part gets its own :class:`~facetex.stats.pca.PCAModel`, fitted in one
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

from facetex.types.options import PARTS
from facetex.geometry import alignment
from facetex.core.errors import FacetexError
from facetex.types.face import Face, downscale, scale_points
from facetex.types.layout import face_scale
from facetex.stats.pca import PCAAccumulator, PCAModel

FRAME = 448
TEXTURE_GRID = 28
COLOUR_GRID = 56
#: A grid cell counts when this much of it lies inside the face: colour cells wholly inside (0.5
#: and a 112 grid measured the same age prediction within noise); texture cells from 80 % inside,
#: which keeps the cells along the jaw and hairline where skin folds are (cross-validated age r
#: 0.62 against 0.61 at 99 % and at 50 %; 5-fold CV x 5, texture alone).
CELL_INSIDE = 0.99
TEXTURE_INSIDE = 0.8
LEVELS = 4
RIDGE_PENALTIES = np.logspace(-3, 3, 25)
#: A subject further than this many SD from the model's faces on one of a part's first components is
#: outside what the model describes (see :meth:`FaceModel.check_subject`).
OUTSIDE_SD = 5.0
OUTSIDE_COMPONENTS = 5  # the age (covariate) predictors' ridge penalties, chosen by inner CV
FORMAT = "facetex-model-2"  # 2: texture features are cell means of log sigma


def _cells(a: np.ndarray, n: int) -> np.ndarray:
    import cv2

    return cv2.resize(np.ascontiguousarray(a, np.float32), (n, n), interpolation=cv2.INTER_AREA)


def _extend(grid: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """``grid`` with its cells outside ``inside`` filled from the nearby inside cells (normalised
    Gaussian smoothing), so interpolating it shows no step at the edge of the face."""
    import cv2

    num = cv2.GaussianBlur(grid * inside, (0, 0), 1.5)
    den = cv2.GaussianBlur(inside, (0, 0), 1.5)
    return np.where(inside > 0, grid, num / np.maximum(den, 1e-3) * (den > 1e-3)).astype(np.float32)


@dataclass
class ModelFrame:
    """The common frame: the mean shape ``(n, 2)`` (x, y px) in a ``size`` (h, w) image."""

    shape: np.ndarray
    size: tuple[int, int]
    layout: str | None = None
    lines: list = field(default_factory=list)  # the members' template lines, for rendered faces

    @classmethod
    def from_faces(cls, faces: Sequence[Face]) -> "ModelFrame":
        size0 = faces[0].size
        k = FRAME / max(size0)
        size = (round(size0[0] * k), round(size0[1] * k))
        shapes = np.stack([scale_points(f.points, f.size, size) for f in faces])
        lay = faces[0].layout
        return cls(alignment.procrustes(shapes), size, lay.name if lay else None, list(faces[0].template.lines))

    def layout_object(self):
        """The shipped :class:`~facetex.types.layout.Layout` the model was built on, or None."""
        from facetex.types.layout import load_layout

        if not self.layout:
            return None
        try:
            return load_layout(self.layout)
        except FacetexError:
            return None

    def _prepare(self, layout):
        from facetex.texture.magnitudes import face_mask
        from facetex.geometry.warp import Mesh

        if getattr(self, "_mesh", None) is None:
            self._mesh = Mesh(self.shape, self.size)
            from facetex.types.template import Template

            self._face_alpha = face_mask(Template(self.shape), self.size, layout)
            inside = face_mask(Template(self.shape), self.size, layout, feather=0) > 0.5
            self._texture_cells = _cells(inside, TEXTURE_GRID) > TEXTURE_INSIDE
            self._colour_cells = _cells(inside, COLOUR_GRID) > CELL_INSIDE

    def features(self, face: Face) -> dict[str, np.ndarray]:
        """The three parts of one face (see the module notes)."""
        return self.describe(face)[2]

    def describe(self, face: Face) -> tuple[np.ndarray, list, dict[str, np.ndarray]]:
        """One member: its shape-free image ``(h, w, 3)``, that image's smoothed magnitudes and its features."""
        from facetex.texture.magnitudes import luminance, smoothed_magnitudes

        self._prepare(face.layout)
        small = downscale(face.loaded(), max(self.size))
        img = self._mesh.warp(small.pixels()[:, :, :3], scale_points(face.points, face.size, self.size), sharp=True)
        shape = alignment.fit_onto(scale_points(face.points, face.size, self.size), self.shape).ravel()
        sigmas = smoothed_magnitudes(luminance(img), LEVELS)
        return img, sigmas, {"shape": shape, "colour": self.colour_features(img),
                             "texture": self.texture_features(sigmas)}

    def colour_features(self, img: np.ndarray) -> np.ndarray:
        """Lab / 100 of a shape-free image, averaged on the colour grid inside the face."""
        import cv2

        lab = cv2.cvtColor(np.clip(img, 0, 1), cv2.COLOR_RGB2Lab)
        return np.concatenate([_cells(lab[:, :, c], COLOUR_GRID)[self._colour_cells] / 100.0 for c in range(3)])

    def texture_features(self, sigmas: list) -> np.ndarray:
        """log(sigma + 1e-4) of every subband, averaged on the texture grid inside the face.

        The log is taken before the cell mean: a cell's few strong folds then
        weigh as much as its many smooth pixels (age r 0.61 against 0.58 for
        the log of the cell's mean sigma, cells 99 % inside).
        """
        return np.concatenate([_cells(np.log(s + 1e-4), TEXTURE_GRID)[self._texture_cells]
                               for pair in sigmas for s in pair])

    def colour_field(self, change: np.ndarray) -> np.ndarray:
        """A change of colour features as a Lab field over the frame ``(h, w, 3)`` (L*, a*, b* units).

        The grid cells outside the face hold no change; the field is
        interpolated smoothly between cell centres.
        """
        import cv2

        n = int(self._colour_cells.sum())
        inside = self._colour_cells.astype(np.float32)
        out = []
        for c in range(3):
            grid = np.zeros((COLOUR_GRID, COLOUR_GRID), np.float32)
            grid[self._colour_cells] = 100.0 * change[c * n:(c + 1) * n]
            out.append(cv2.resize(_extend(grid, inside), self.size[::-1], interpolation=cv2.INTER_CUBIC))
        return np.dstack(out) * self._face_alpha[:, :, None]

    def texture_fields(self, change: np.ndarray, shapes: list) -> list:
        """A change of texture features as log-magnitude fields, one per subband of ``shapes``
        (``[(shape_x, shape_y), ...]`` per level, finest first)."""
        import cv2

        n = int(self._texture_cells.sum())
        out, k = [], 0
        for pair in shapes:
            fields = []
            for hw in pair:
                grid = np.zeros((TEXTURE_GRID, TEXTURE_GRID), np.float32)
                grid[self._texture_cells] = change[k * n:(k + 1) * n]
                grid = _extend(grid, self._texture_cells.astype(np.float32))
                fields.append(cv2.resize(grid, (hw[-1], hw[-2]), interpolation=cv2.INTER_CUBIC))
                k += 1
            out.append(tuple(fields))
        return out


@dataclass
class FaceModel:
    """Shape, colour and texture PCAs of a set of faces, their scores and covariates.

    Made by :func:`model_build`, saved and loaded as ``.npz`` files without pickle (:meth:`save`,
    :meth:`load`); :func:`facetex.synthesis.transform.transform` moves faces along its directions.

    Attributes
    ----------
    frame : ModelFrame
        The common shape frame and resolution every face is carried into.
    parts : dict of str to PCAModel
        ``"shape"``, ``"colour"``, ``"texture"`` (those built).
    names : list of str
        The members, in order.
    scores : dict of str to ndarray, shape (n, k)
        Each member's weights per part.
    covariates : dict of str to ndarray, shape (n,)
        Per member (NaN where missing); two-level text covariates coded 0 and 1 (:attr:`levels`).
    directions, predictors : dict
        Per covariate (:func:`model_direction`): how each part changes per unit, and the ridge predictor.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> sorted(model.parts), len(model.names)
    (['colour', 'shape', 'texture'], 8)
    """

    frame: ModelFrame
    parts: dict[str, PCAModel]
    names: list[str]
    scores: dict[str, np.ndarray]
    covariates: dict[str, np.ndarray] = field(default_factory=dict)
    levels: dict[str, list[str]] = field(default_factory=dict)  # text covariates: the two levels (0, 1)
    directions: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # covariate -> part -> scores/unit
    #: covariate -> part -> ridge coefficients on that part's weights (and "intercept"): the predictor,
    #: kept apart from the direction (see :func:`covariation`).
    predictors: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: The members' mean shape-free image ``(h, w, 3)`` and mean smoothed magnitudes (eq. 7) in the
    #: frame: what :meth:`render` starts from (the set's textured prototype, at the model's resolution).
    mean_image: np.ndarray | None = None
    mean_sigmas: list | None = None

    def direction(self, covariate: str, part: str) -> np.ndarray:
        """How the part's features change per unit of ``covariate``, in feature space ``(d,)``."""
        return self.directions[covariate][part] @ self.parts[part].components[: len(self.directions[covariate][part])]

    def fit_direction(self, covariate: str) -> None:
        """Store, for ``covariate``, every part's transform direction (:func:`covariation`) and the
        predictor: a ridge regression from all parts' weights (each part scaled by its total SD,
        penalty chosen by cross-validation)."""
        import warnings

        from sklearn.linear_model import RidgeCV

        values = self.covariates[covariate]
        self.directions[covariate] = {p: covariation(self.scores[p], values) for p in self.parts}
        ok = ~np.isnan(values)
        scale = {p: np.sqrt(self.parts[p].total_variance) for p in self.parts}
        X = np.hstack([self.scores[p][ok] / scale[p] for p in self.parts])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ridge = RidgeCV(alphas=RIDGE_PENALTIES).fit(X, values[ok])
        coef, k = {}, 0
        for p in self.parts:
            n = self.scores[p].shape[1]
            coef[p] = ridge.coef_[k:k + n] / scale[p]
            k += n
        coef["intercept"] = np.array([ridge.intercept_])
        self.predictors[covariate] = coef

    def predict(self, covariate: str, weights: dict[str, np.ndarray]) -> float:
        """The stored predictor's estimate of ``covariate`` for a face with these part weights."""
        c = self.predictors[covariate]
        return float(c["intercept"][0] + sum(weights[p] @ c[p] for p in self.parts))

    def along(self, covariate: str, amount: float, mode: str = "perceived") -> dict[str, np.ndarray]:
        """Part weights, relative to the mean, for a change of ``amount`` in ``covariate``.

        Always along the co-variation pattern (how faces differ with the
        covariate). ``mode="physical"``: the pattern's own size, the average
        difference between faces ``amount`` apart. ``mode="perceived"``
        (default): scaled so the model's predictor estimates a change of
        ``amount``. A predictor regresses to the mean (it sees only part of
        the average difference between faces ``amount`` apart; out of sample
        about r^2 of it), so the perceived step is the larger one; it is the
        one that makes a face *look* ``amount`` older to the predictor.
        """
        if covariate not in self.directions:
            raise FacetexError(f"the model has no {covariate!r} direction: run 'facetex model direction "
                               f"MODEL --covariate {covariate}' first (it has: {', '.join(self.directions) or 'none'})")
        d = self.directions[covariate]
        step = float(amount)
        if mode == "perceived":
            seen = self.predictor_sees(covariate)
            if abs(seen) < 1e-12:
                raise FacetexError(f"the model's predictor does not see the {covariate} direction")
            step /= seen
        elif mode != "physical":
            raise FacetexError(f"unknown direction mode {mode!r} (use perceived or physical)")
        return {p: step * d[p] for p in self.parts}

    def predictor_sees(self, covariate: str) -> float:
        """How much of the co-variation direction (per unit of ``covariate``) the predictor reads."""
        d, c = self.directions[covariate], self.predictors[covariate]
        return float(sum(d[p] @ c[p] for p in self.parts))

    def direction_pair(self, covariate: str, amount: float, mode: str = "perceived") -> tuple[Face, Face]:
        """Two rendered faces, the mean and the mean moved by :meth:`along`: a model direction as the
        source and destination of :func:`facetex.synthesis.transform.transform`, so a model and two prototypes
        drive the same engine with the same three changes (shape, colour, texture). In ``perceived``
        mode the step is calibrated on the rendered faces, so the predictor reads ``amount`` between them."""
        step = self.along(covariate, amount, mode)
        source, destination = self.render(), self.render(step)
        if mode == "perceived":
            # Measured again, the rendered pair carries less than the step asks (about 83 % on London:
            # texture matching lands short, the shape warp resamples), and a transform can only pass on
            # what the pair carries. So the step is scaled once, to what makes the predictor read
            # ``amount`` between the two rendered faces (by at most a factor of 2).
            seen = self.measure(covariate, destination) - self.measure(covariate, source)
            if seen * amount > 0:
                k = float(np.clip(amount / seen, 0.5, 2.0))
                destination = self.render({p: k * w for p, w in step.items()})
        return source, destination

    def amount_of(self, covariate: str, value) -> float:
        """``value`` of ``covariate`` as an amount to move by: a number as it is; for a two-level
        covariate the name of a level, which is the whole difference towards it (``face_gender=male``:
        +1 if ``male`` is the level coded 1, -1 if it is the one coded 0)."""
        if not isinstance(value, str):
            return float(value)
        levels = self.levels.get(covariate)
        if not levels:
            raise FacetexError(f"{covariate} is numeric: give an amount, not {value!r}", param="along")
        if value not in levels:
            raise FacetexError(f"{covariate} has the levels {levels[0]} (0) and {levels[1]} (1), not {value!r}",
                               param="along")
        return 1.0 if value == levels[1] else -1.0

    def check_subject(self, subject: Face) -> None:
        """:class:`FacetexError` if ``subject`` lies outside what the model describes: beyond
        :data:`OUTSIDE_SD` standard deviations on one of a part's first :data:`OUTSIDE_COMPONENTS`
        components (faces of the model's own population, held out, stay within about 3)."""
        feats = self.frame.features(subject)
        for part, m in self.parts.items():
            sd = m.to_sd(m.project(feats[part]))[:OUTSIDE_COMPONENTS]
            worst = int(np.argmax(np.abs(sd)))
            if abs(sd[worst]) > OUTSIDE_SD:
                raise FacetexError(f"the face lies {abs(sd[worst]):.1f} SD from the model's faces on {part} PC"
                                   f"{worst + 1} (its own faces stay within about 3): the model was built on other "
                                   "photographs (lighting, camera, colour balance); build one from your own set",
                                   subject.path, hint="allow_outside_model")

    def transform(self, subject: Face, covariate: str, amount: float, *, mode: str = "perceived",
                  shape: float = 1.0, colour: float = 1.0, texture: float = 1.0, texture_options=None,
                  warp_options=None, region: str = "head", allow_outside: bool = False,
                  calibrate: bool = True, step: dict | None = None) -> Face:
        """``subject`` moved along the model's ``covariate`` direction by ``amount`` (its units), in shape,
        colour and texture: the model's own change, applied in the subject's frame at its resolution.

        Parameters
        ----------
        subject : Face
            A face with the model's template layout (points ``(x, y)`` pixels).
        covariate, amount, mode :
            The change, as :meth:`along` gives it (``face_age``, ``+10``; ``perceived`` or ``physical``).
        shape, colour, texture : float
            How much of each part's change (1 = all of it, 0 = none).
        texture_options, warp_options, region :
            As for :func:`facetex.synthesis.transform.transform` (``texture_options`` gives the mask, channels,
            passes and scales; the model's texture change is a change of log magnitude, so it is
            always applied as the relative mode applies a ratio).
        allow_outside : bool
            Transform a face :meth:`check_subject` refuses (far outside the model's faces) anyway.
        calibrate : bool
            In ``perceived`` mode, scale the step once so that the model's predictor reads ``amount``
            on this subject: measured on a copy of the subject at the model's own resolution, where
            the change is quick to make (a transform realises about 0.9 of a step, by subject).
        step : dict, optional
            The part weights to move by, as :meth:`step` gives them (then ``covariate``, ``amount``,
            ``mode`` and ``calibrate`` are not used): the same change for several transforms.

        Returns
        -------
        Face
            Same size as ``subject``.

        How: the shape change (the shape model's instance minus its mean) becomes the new shape by
        eq. 4, fitted to the subject as a prototype pair's difference is. The colour change (CIE Lab,
        :meth:`ModelFrame.colour_field`) and the texture change (log smoothed magnitude per subband,
        :meth:`ModelFrame.texture_fields`) are smooth fields over the model's mean shape; they are
        warped into the subject's new shape and added there, the texture change at the subject's own
        pyramid levels (each read at the model's level of the same physical scale, between its levels
        by interpolation, beyond them held). Both are zero beyond the face the model describes, so
        the backdrop, hair and clothes keep the subject's own colour. (Rendering the model's faces at
        its own resolution and transforming by their difference, as earlier versions did, printed its
        low-resolution texture at the wrong scale: ripples across cheeks and brows.)
        """
        from facetex.types.face import check_compatible
        from facetex.types.options import TextureOptions, check_amount

        n = len(self.frame.shape)
        if subject.template.n_points != n:
            raise FacetexError(f"template has {subject.template.n_points} points; the model was built on {n}",
                               subject.path)
        check_compatible([subject])
        shape, colour, texture = (check_amount(k, v) for k, v in (("shape", shape), ("colour", colour),
                                                                   ("texture", texture)))
        topt = texture_options or TextureOptions()
        if not allow_outside:
            self.check_subject(subject)
        if step is None:
            step = self.step(subject, covariate, amount, mode, calibrate=calibrate, shape=shape, colour=colour,
                             texture=texture, texture_options=topt, warp_options=warp_options, region=region)
        return self._along(subject, step, shape, colour, texture, topt, warp_options, region)

    def step(self, subject: Face, covariate: str, amount: float, mode: str = "perceived", *, calibrate: bool = True,
             shape: float = 1.0, colour: float = 1.0, texture: float = 1.0, texture_options=None,
             warp_options=None, region: str = "head") -> dict[str, np.ndarray]:
        """The part weights (relative to the mean) :meth:`transform` moves ``subject`` by: :meth:`along`,
        and in ``perceived`` mode with ``calibrate``, scaled so that the model's predictor reads ``amount``
        on the subject transformed at the model's own resolution (by at most a factor of 2)."""
        from facetex.types.options import TextureOptions, check_amount

        amount = check_amount("along", amount, 1e6)
        step = self.along(covariate, amount, mode)
        if calibrate and mode == "perceived" and amount != 0:
            topt = texture_options or TextureOptions()
            small = downscale(subject.loaded(), max(self.frame.size))
            seen = self.measure(covariate, self._along(small, step, shape, colour, texture, topt, warp_options,
                                                       region)) - self.measure(covariate, small)
            if seen * amount > 0:
                k = float(np.clip(amount / seen, 0.5, 2.0))
                step = {p: k * w for p, w in step.items()}
        return step

    def _along(self, subject: Face, step: dict, shape: float, colour: float, texture: float, topt,
               warp_options, region: str) -> Face:
        """:meth:`transform` by the part weights ``step`` (relative to the mean)."""
        import cv2

        from facetex.texture import regions as rg
        from facetex.texture.magnitudes import EPS, face_mask, match_texture
        from facetex.synthesis.transform import HeadFrame, transformed_shape

        xs = subject.points
        new = xs
        if "shape" in self.parts and shape != 0:
            m = self.parts["shape"]
            mean = m.mean.reshape(-1, 2)
            new = transformed_shape(xs, mean, m.instance(step["shape"]).reshape(-1, 2), shape)
        frame = HeadFrame(subject, new, region, warp_options)
        c_s, maps_s = frame.warp(subject, True)
        out = c_s
        want_colour = "colour" in self.parts and colour != 0
        want_texture = "texture" in self.parts and texture != 0
        if want_colour or want_texture:
            self.frame._prepare(self.frame.layout_object() or subject.layout)
            # Every pixel of the box, in the model's frame; the fields are smooth, so they are carried at a
            # reduced scale (as regions are) and interpolated back.
            maps_f = frame.maps(self.frame.shape)
            scale = rg.region_scale(frame.local_points, subject.layout)
            reduced = rg.reduced_maps(*maps_f, scale, self.frame.size, 1.0)
            fh, fw = frame.shape
        if want_colour:
            m = self.parts["colour"]
            lab_change = self.frame.colour_field((m.instance(step["colour"]) - m.mean).astype(np.float32))
            moved = cv2.resize(rg.warp_reduced(lab_change, reduced), (fw, fh), interpolation=cv2.INTER_LINEAR)
            lab = cv2.cvtColor(np.clip(c_s, 0, 1), cv2.COLOR_RGB2Lab)
            lab += np.float32(colour) * moved
            out = cv2.cvtColor(lab, cv2.COLOR_Lab2RGB)
            out += c_s - np.clip(c_s, 0, 1)  # what clipping for Lab took away (none for an 8-bit subject)
        if want_texture:
            m = self.parts["texture"]
            shapes = [(a.shape, b.shape) for a, b in self.mean_sigmas]
            fields = self.frame.texture_fields((m.instance(step["texture"]) - m.mean).astype(np.float32), shapes)
            h0, w0 = self.frame.size
            stack = np.dstack([cv2.resize(f, (w0, h0), interpolation=cv2.INTER_LINEAR) for pair in fields
                               for f in pair])
            moved = rg.warp_reduced(stack, reduced)  # (h, w, 2 * levels): level-major, x then y
            ratio = face_scale(frame.local_points, subject.layout) / max(face_scale(self.frame.shape,
                                                                                      subject.layout), 1e-9)
            box = frame.texture_box(topt)
            sigmas = frame.magnitudes([(subject, maps_s, False)], box, topt)
            own, half = sigmas[0], (sigmas[1] if len(sigmas) > 1 else None)
            a = np.float32(texture)
            e = np.float32(EPS)

            def targets(own_sigmas, offset: float):
                out_t = []
                for j, pair in enumerate(own_sigmas):
                    level = np.clip(j + offset - np.log2(ratio), 0, len(fields) - 1)  # the model's level, same scale
                    lo = int(np.floor(level))
                    hi, t = min(lo + 1, len(fields) - 1), float(level - lo)
                    tgt = []
                    for o, sig in enumerate(pair):
                        du = (1 - t) * moved[:, :, 2 * lo + o] + t * moved[:, :, 2 * hi + o]
                        du = cv2.resize(du, sig.shape[::-1], interpolation=cv2.INTER_LINEAR)
                        tgt.append(np.maximum((sig + e) * np.exp(a * du) - e, 0).astype(sig.dtype))
                    out_t.append(tuple(tgt))
                return out_t

            local = frame.box_template(box)
            mask = face_mask(local, (box[3], box[2]), subject.layout) if topt.mask == "face" else None
            tex = match_texture(frame.crop(out, box), targets(own, 0.0), mask=mask, channels=topt.channels,
                                passes=topt.passes, means=True,
                                half_target=None if half is None else targets(half, 0.5))
            out = frame.paste(out, tex, box, c_s)
        return subject.evolve(subject.template.with_points(new), frame.compose(out))

    def measure(self, covariate: str, face: Face) -> float:
        """The stored predictor's estimate of ``covariate`` for ``face`` (features measured afresh)."""
        feats = self.frame.features(face)
        return self.predict(covariate, {p: self.parts[p].project(feats[p]) for p in self.parts})

    def weights(self, sd: dict[str, dict[int, float]] | None = None, clamp: bool = True) -> dict[str, np.ndarray]:
        """Per part, PCA weights from ``{part: {component index (0-based): value in SD}}`` (others 0),
        limited to +-3 SD unless ``clamp`` is False."""
        out = {}
        for part, values in (sd or {}).items():
            if part not in self.parts:
                raise FacetexError(f"the model has no {part} part (it has {', '.join(self.parts)})")
            m = self.parts[part]
            z = np.zeros(m.n_components)
            for i, v in values.items():
                if not 0 <= i < m.n_components:
                    raise FacetexError(f"{part} has components 1 to {m.n_components}, not {i + 1}")
                z[i] = v
            w = m.from_sd(z)
            out[part] = m.clamp(w) if clamp else w
        return out

    def render(self, weights: dict[str, np.ndarray] | None = None) -> Face:
        """The face at a point of model space, in the model's frame.

        ``weights``: per part, PCA weights (see :meth:`weights`; a missing part
        is at its mean). Colour: the members' mean shape-free image with the
        colour model's change added in CIE Lab. Texture: every subband rescaled
        (eq. 8) to the members' mean smoothed magnitudes times the texture
        model's instance measured from them (in log magnitude). Shape: the
        result warped from the mean shape into the shape model's instance.
        All weights zero give the set's textured prototype at the model's
        resolution, except that its magnitudes are brought to the model's mean
        *log* magnitudes (eq. 7 averages the magnitudes, which sits above the
        mean log by Jensen's inequality: half an SD of texture PC1 on twelve
        London faces), so the face measures at the model's mean.
        """
        import cv2

        from facetex.types.template import Template
        from facetex.texture.magnitudes import EPS, face_mask, match_texture
        from facetex.geometry.warp import Mesh, remap

        if self.mean_image is None:
            raise FacetexError("this model has no mean image (built by an older facetex): build it again")
        weights = weights or {}
        layout = self.frame.layout_object()
        frame = self.frame
        frame._prepare(layout)
        points = frame.shape
        if "shape" in weights and "shape" in self.parts:
            points = self.parts["shape"].instance(weights["shape"]).reshape(-1, 2)
        # Everything is moved into the new shape first and the texture is matched there, so the
        # face's magnitudes are exact in its own shape (warping after matching would blur them).
        mesh = Mesh(points, frame.size)
        mapx, mapy = mesh.maps(mesh.source_vertices(frame.shape))

        def moved(a: np.ndarray) -> np.ndarray:
            h, w = a.shape[:2]
            if (h, w) == tuple(frame.size):
                return remap(a, mapx, mapy, sharp=True)
            full = cv2.resize(a, frame.size[::-1], interpolation=cv2.INTER_LINEAR)
            return cv2.resize(remap(full, mapx, mapy), (w, h), interpolation=cv2.INTER_AREA)

        img = moved(self.mean_image.astype(np.float32))
        if "colour" in weights and "colour" in self.parts:
            m = self.parts["colour"]
            lab = cv2.cvtColor(np.clip(img, 0, 1), cv2.COLOR_RGB2Lab)
            lab += moved(frame.colour_field((m.instance(weights["colour"]) - m.mean).astype(np.float32)))
            img = cv2.cvtColor(lab, cv2.COLOR_Lab2RGB)
        target = self.mean_sigmas
        if "texture" in self.parts:
            m = self.parts["texture"]
            w = weights.get("texture", np.zeros(m.n_components))
            change = frame.texture_fields((m.instance(w) - frame.texture_features(target)).astype(np.float32),
                                          [(a.shape, b.shape) for a, b in target])
            e = np.float32(EPS)
            target = [tuple(np.maximum((s + e) * np.exp(d) - e, 0) for s, d in zip(pair, dpair))
                      for pair, dpair in zip(target, change)]
        target = [tuple(moved(np.ascontiguousarray(t)) for t in pair) for pair in target]
        template = Template(points, frame.lines)
        img = match_texture(img, target, mask=face_mask(template, frame.size, layout))
        return Face(template, np.clip(img, 0, 1), layout=layout)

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
        from facetex.io.npz import save_npz

        arrays = {"format": np.array(FORMAT), "frame_shape": self.frame.shape,
                  "meta": np.array(json.dumps({"size": list(self.frame.size), "layout": self.frame.layout,
                                               "names": self.names, "parts": list(self.parts),
                                               "covariates": list(self.covariates), "levels": self.levels,
                                               "lines": [{"points": [int(i) for i in ln.indices],
                                                          "closed": bool(ln.closed)} for ln in self.frame.lines],
                                               "directions": {c: list(p) for c, p in self.directions.items()},
                                               "predictors": {c: list(p) for c, p in self.predictors.items()}}))}
        for part, m in self.parts.items():
            arrays.update(m.to_arrays(f"{part}_"))
            arrays[f"{part}_scores"] = self.scores[part]
        for name, v in self.covariates.items():
            arrays[f"covariate_{name}"] = v
        if self.mean_image is not None:
            arrays["mean_image"] = self.mean_image.astype(np.float16)
            for k, pair in enumerate(self.mean_sigmas):
                for o, sig in enumerate(pair):
                    arrays[f"mean_sigma_{k}_{o}"] = sig.astype(np.float16)
        for name, parts in self.directions.items():
            for part, d in parts.items():
                arrays[f"direction_{name}__{part}"] = d
        for name, parts in self.predictors.items():
            for part, c in parts.items():
                arrays[f"predictor_{name}__{part}"] = np.asarray(c, np.float64)
        save_npz(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "FaceModel":
        from facetex.io.npz import load_npz

        path = Path(path)
        a = load_npz(path, "face model")
        try:
            if str(a["format"]) == "facetex-model-1":
                raise FacetexError("face model built by an earlier facetex (its texture features have changed): "
                                   "build it again with 'facetex model build'", path)
            if str(a["format"]) != FORMAT:
                raise ValueError("not a facetex face model")
            meta = json.loads(str(a["meta"]))
            parts = {p: PCAModel.from_arrays(a, f"{p}_") for p in meta["parts"]}
            directions = {c: {p: np.asarray(a[f"direction_{c}__{p}"]) for p in ps}
                          for c, ps in meta.get("directions", {}).items()}
            predictors = {c: {p: np.asarray(a[f"predictor_{c}__{p}"]) for p in ps}
                          for c, ps in meta.get("predictors", {}).items()}
            image = np.asarray(a["mean_image"], np.float32) if "mean_image" in a else None
            sigmas = None
            if image is not None:
                sigmas = [tuple(np.asarray(a[f"mean_sigma_{k}_{o}"], np.float32) for o in range(2))
                          for k in range(LEVELS)]
            from facetex.types.template import Line

            lines = [Line(tuple(ln["points"]), bool(ln["closed"])) for ln in meta.get("lines", [])]
            frame = ModelFrame(np.asarray(a["frame_shape"]), tuple(meta["size"]), meta["layout"], lines)
            return cls(frame, parts, list(meta["names"]), {p: np.asarray(a[f"{p}_scores"]) for p in parts},
                       {c: np.asarray(a[f"covariate_{c}"], float) for c in meta["covariates"]},
                       meta.get("levels", {}), directions, predictors=predictors, mean_image=image,
                       mean_sigmas=sigmas)
        except (KeyError, ValueError, TypeError) as exc:
            raise FacetexError(f"malformed face model ({exc})", path) from None


def build(faces: Sequence[Face], parts: Sequence[str] = PARTS, variance: float = 0.98, workers: int | None = None,
          progress: bool = False) -> FaceModel:
    """The :class:`FaceModel` of ``faces``: one streaming pass for the PCAs, one for the scores."""
    from facetex.types.face import check_compatible
    from facetex.core.parallel import imap
    from facetex.core.progress import track

    faces = list(faces)
    check_compatible(faces)
    if len(faces) < 3:
        raise FacetexError(f"a face model needs at least 3 faces, got {len(faces)}")
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise FacetexError(f"unknown model part {bad[0]!r} (use {', '.join(PARTS)})")
    from facetex.synthesis.prototype import MemberSum

    frame = ModelFrame.from_faces(faces)
    frame.features(faces[0])  # prepares the mesh and masks once, before the threads share them
    accs = {p: PCAAccumulator() for p in parts}
    members = MemberSum()  # the prototype's running sums: the same warped members feed both
    for img, sigmas, feats in track(imap(frame.describe, faces, workers), len(faces), "model", progress):
        members.add(img, sigmas)
        for p in parts:
            accs[p].add(feats[p][None])
    models = {p: accs[p].model(variance) for p in parts}
    scores = {p: [] for p in parts}
    for feats in track(imap(frame.features, faces, workers), len(faces), "scores", progress):
        for p in parts:
            scores[p].append(models[p].project(feats[p]))
    mean_image = members.total()
    mean_image *= np.float32(1.0 / members.count)
    return FaceModel(frame, models, [f.name for f in faces], {p: np.array(v) for p, v in scores.items()},
                     mean_image=mean_image, mean_sigmas=members.sigma.mean())


def read_covariates(path: str | os.PathLike, names: Sequence[str], id_column: str) -> tuple[dict, dict, dict]:
    """Covariates for faces ``names`` (image stems) from a CSV: ``(values, levels, missing counts)``.

    A face matches the row whose ``id_column`` equals its stem or the part
    of its stem before the first ``_`` (``001`` matches ``001_03``); a missing
    or ambiguous match is an error. Numeric columns become floats, with empty
    and ``NA`` cells missing (NaN); a text column of two levels becomes 0/1
    (levels sorted); any other text column is left out.
    """
    from facetex.core.files import read_bytes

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


def predict_cv(model: FaceModel, covariate: str, parts: Sequence[str], folds: int = 5, repeats: int = 20,
               log: bool = False) -> dict:
    """Cross-validated prediction of a covariate from the model's scores (ridge; logistic for 0/1).

    The PCAs are the model's own (fitted on every face), so this is a little
    optimistic next to refitting them inside each fold
    (``studies/model_age.py`` does that). ``log``: regress log(value) and
    report exp of the predictions (for a positive, skewed covariate such as
    age). Returns r and MAE (or AUC), the mean-prediction MAE and how many
    faces had a value.
    """
    import warnings

    from sklearn.model_selection import KFold

    y = model.covariates[covariate]
    ok = ~np.isnan(y)
    X = np.hstack([model.scores[p][ok] / np.sqrt(model.parts[p].total_variance) for p in parts])
    y = y[ok]
    binary = covariate in model.levels
    if log and (binary or (y <= 0).any()):
        raise FacetexError(f"predicting log {covariate} needs values that are all positive ({covariate!r} has others)")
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

                    m = RidgeCV(alphas=RIDGE_PENALTIES).fit(X[train], np.log(y[train]) if log else y[train])
                    preds[r, test] = np.exp(m.predict(X[test])) if log else m.predict(X[test])
    out = {"n": int(ok.sum()), "missing": int((~ok).sum())}
    if binary:
        from sklearn.metrics import roc_auc_score

        out["auc"] = float(np.mean([roc_auc_score(y, p) for p in preds]))
    else:
        out["r"] = float(np.mean([np.corrcoef(p, y)[0, 1] for p in preds]))
        out["mae"] = float(np.mean([np.abs(p - y).mean() for p in preds]))
        out["mae_mean"] = float(np.abs(y - y.mean()).mean())
    return out


def modes_sheet(model: FaceModel, n: int = 5, sd: float = 2.0, tile_height: int = 240) -> np.ndarray:
    """A contact sheet of each part's first ``n`` modes at ``-sd, 0, +sd`` SD, and a scree plot under it.

    Float32 RGB; one row per mode (``part PCk``), three columns.
    """
    from facetex.figures.draw import bar_chart, contact_sheet

    images, captions = [], []
    mean = model.render()
    for part, m in model.parts.items():
        for i in range(min(n, m.n_components)):
            for v in (-sd, 0.0, sd):
                images.append(model.render(model.weights({part: {i: v}})).image if v else mean.image)
                captions.append(f"{part} PC{i + 1} {v:+g} SD" if v else f"{part} PC{i + 1}: mean")
    grid = contact_sheet(images, captions, columns=3, tile_height=tile_height)
    k = max(min(10, m.n_components) for m in model.parts.values())
    series = {part: [100 * float(m.variance_ratio[i]) if i < m.n_components else 0.0 for i in range(k)]
              for part, m in model.parts.items()}
    scree = bar_chart([f"PC{i + 1}" for i in range(k)], series, title="variance explained per component",
                      ylabel="% of the part's variance", size=(360, grid.shape[1]))
    return np.vstack([grid, scree])


def sample_weights(model: FaceModel, n: int, seed: int | None = None, limit: float = 3.0) -> list[dict]:
    """``n`` random points of model space: every part's weights drawn from its components' normal
    distribution (independent, in SD units) and clamped to +-``limit`` SD."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        w = {}
        for part, m in model.parts.items():
            z = np.clip(rng.standard_normal(m.n_components), -limit, limit)
            w[part] = m.from_sd(z)
        out.append(w)
    return out


def parse_pcs(values: Sequence[str] | None, part: str) -> dict[int, float]:
    """``["1=2", "3=-1.5"]`` (1-based component = SD) -> ``{0: 2.0, 2: -1.5}``."""
    out = {}
    for text in values or []:
        key, sep, val = text.partition("=")
        try:
            k, v = int(key), float(val)
        except ValueError:
            k, v = 0, math.nan
        if not sep or k < 1 or not math.isfinite(v):
            raise FacetexError(f"--{part}-pc wants COMPONENT=SD with COMPONENT from 1 (e.g. 1=2.5), not {text!r}")
        out[k - 1] = v
    return out


# --------------------------------------------------------------------------- the verbs

def model_build(faces: Sequence[Face], *, parts: Sequence[str] = PARTS, variance: float = 0.98,
                covariates=None, id_column: str = "face_id", workers: int | None = None,
                progress: bool = False) -> FaceModel:
    """A face model of ``faces``: PCA of shape, colour and wavelet-magnitude texture (see :func:`build`), with
    its covariates and, for each with three values or more, the direction faces change along with it.

    Parameters
    ----------
    faces : sequence of Face
        Points ``(x, y)`` pixels; all with one template layout.
    parts : sequence of {"shape", "colour", "texture"}
    variance : float
        The fraction of each part's variance to keep (0 to 1).
    covariates : path or dict, optional
        A CSV of covariates per face (ages, ratings...; matched by ``id_column``, see
        :func:`read_covariates`), or ``{name: values}`` in the faces' order.
    id_column : str
        The CSV's column naming the faces.

    workers : int, optional
        Threads (default: the run's setting, all cores).
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    FaceModel
        ``model.coding`` says how each two-level covariate is coded (0 and 1).

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> {part: m.n_components for part, m in model.parts.items()}
    {'shape': 3, 'colour': 3, 'texture': 3}
    """
    faces = list(faces)
    if not 0 < float(variance) <= 1:
        raise FacetexError(f"must be a fraction from 0 to 1, got {variance!r}", param="variance")
    values, levels = {}, {}
    if isinstance(covariates, dict):
        values = {k: np.asarray(v, float) for k, v in covariates.items()}
    elif covariates is not None:
        values, levels, _ = read_covariates(covariates, [f.name for f in faces], id_column)
    model = build(faces, list(parts), variance, workers=workers, progress=progress)
    model.covariates, model.levels = values, levels
    for name in values:
        if (~np.isnan(values[name])).sum() >= 3:
            model.fit_direction(name)
    return model


def model_project(model: FaceModel, faces: Sequence[Face], *, workers: int | None = None) -> dict:
    """Every face's scores on the model's components, in SD units.

    Parameters
    ----------
    model : FaceModel
    faces : sequence of Face
        Delineated with the model's layout (points ``(x, y)`` pixels).
    workers : int, optional
        Threads (default: the run's setting).

    Returns
    -------
    dict
        ``{face name: {part: scores, shape (k,)}}``.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> scores = ft.model_project(model, faces[:1])
    >>> list(scores), scores["old"]["shape"].shape
    (['old'], (3,))
    """
    from facetex.core.parallel import imap

    n = len(model.frame.shape)
    for f in faces:
        if f.template.n_points != n:
            raise FacetexError(f"template has {f.template.n_points} points; the model was built on {n}", f.path)
    out = {}
    for f, feats in zip(faces, imap(model.frame.features, list(faces), workers)):
        out[f.name] = {p: model.parts[p].to_sd(model.parts[p].project(feats[p])) for p in model.parts}
    return out


def model_direction(model: FaceModel, covariate: str, *, repeats: int = 20, log: bool = False) -> dict:
    """Store the direction faces change along with ``covariate`` (every part) and its predictor in ``model``,
    and report how well the parts predict it.

    Parameters
    ----------
    model : FaceModel
        Changed in place: ``model.directions[covariate]`` and ``model.predictors[covariate]``.
    covariate : str
        One of the model's covariates (at least 5 faces with a value, 2 distinct values).
    repeats : int, optional
        Cross-validation repeats (default 20).
    log : bool, optional
        Predict the logarithm (ages: a year matters more at 20 than at 60).

    Returns
    -------
    dict
        ``{"n", "missing", "parts": {combination: figures}, "sees"}``: cross-validated r and MAE (or AUC
        for a two-level covariate; see :func:`predict_cv`) per part and all together, and how much of a
        step along the direction the predictor sees.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> report = ft.model_direction(model, "age", repeats=2)
    >>> report["n"], sorted(model.directions["age"])
    (8, ['colour', 'shape', 'texture'])
    """
    if covariate not in model.covariates:
        raise FacetexError(f"the model has no covariate {covariate!r} (it has: "
                           f"{', '.join(model.covariates) or 'none; build it with covariates'})", param="covariate")
    values = model.covariates[covariate]
    have = int((~np.isnan(values)).sum())
    distinct = len(set(values[~np.isnan(values)].tolist()))
    if have < 5 or distinct < 2:
        raise FacetexError(f"{covariate} has {have} faces with a value and {distinct} distinct value"
                           f"{'s' * (distinct != 1)}; a direction needs at least 5 faces and 2 values",
                           param="covariate")
    if covariate in model.levels:  # a two-level covariate: every fold of the 5-fold check needs both levels
        known = values[~np.isnan(values)]
        counts = {name: int((known == code).sum()) for code, name in enumerate(model.levels[covariate])}
        if min(counts.values()) < 5:
            raise FacetexError(f"{covariate} has " + " and ".join(f"{n} face{'s' * (n != 1)} {name!r}"
                                                                   for name, n in counts.items())
                               + "; a two-level direction needs at least 5 faces of each", param="covariate")
    parts = list(model.parts)
    combos = [[p] for p in parts] + ([parts] if len(parts) > 1 else [])
    report = {"n": have, "missing": int(np.isnan(values).sum()), "parts": {}}
    for combo in combos:
        report["parts"][" + ".join(combo)] = predict_cv(model, covariate, combo, repeats=repeats, log=log)
    model.fit_direction(covariate)
    report["sees"] = model.predictor_sees(covariate)
    return report


def model_render(model: FaceModel, *, shape_pc=(), colour_pc=(), texture_pc=(), clamp: bool = True) -> Face:
    """The face at a point of model space.

    Parameters
    ----------
    model : FaceModel
    shape_pc, colour_pc, texture_pc : dict or sequence of str, optional
        Components at SD values: ``{0: 2.0}`` or ``["1=2"]`` put the first component at 2 SD; the others
        stay at the mean.
    clamp : bool, optional
        Limit every value to +-3 SD (default).

    Returns
    -------
    Face
        At the model's resolution, in its frame.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> face = ft.model_render(model, shape_pc={0: 2.0})
    >>> face.size, face.template.n_points
    ((448, 448), 189)
    """
    wanted = {}
    for part, given in (("shape", shape_pc), ("colour", colour_pc), ("texture", texture_pc)):
        values = dict(given) if isinstance(given, dict) else parse_pcs(list(given), part)
        if values:
            wanted[part] = values
    return model.render(model.weights(wanted, clamp=clamp))


def model_modes(model: FaceModel, *, n: int = 5, sd: float = 2.0) -> np.ndarray:
    """A sheet of each part's first ``n`` modes at ``-sd``, 0 and ``+sd`` SD, and a scree plot.

    Parameters
    ----------
    model : FaceModel
    n : int, optional
        Modes per part (default 5).
    sd : float, optional
        How far each mode is shown (default 2 SD).

    Returns
    -------
    ndarray, shape (h, w, 3)
        float32 RGB in [0, 1].

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> ft.model_modes(model, n=1).ndim
    3
    """
    if not (math.isfinite(sd) and 0 < sd <= 10):
        raise FacetexError(f"must be a finite number of SD from 0 to 10, got {sd!r}", param="sd")
    return modes_sheet(model, n, sd)


def model_sample(model: FaceModel, n: int, *, seed: int = 0) -> list[Face]:
    """``n`` plausible new faces: scores drawn from the model's distribution.

    Parameters
    ----------
    model : FaceModel
    n : int
        How many faces.
    seed : int, optional
        The same seed, the same faces.

    Returns
    -------
    list of Face
        Each component drawn independently, limited to +-3 SD.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]  # eight faces: old, old textured, young, young textured, mirrored
    >>> model = ft.model_build(faces, covariates={"age": [40, 40, 20, 20] * 2})
    >>> a, b = ft.model_sample(model, 2, seed=1)
    >>> bool((ft.model_sample(model, 1, seed=1)[0].image == a.image).all())
    True
    """
    if n < 1:
        raise FacetexError(f"must be at least 1, not {n}", param="n")
    return [model.render(w) for w in sample_weights(model, n, seed)]
