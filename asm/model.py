"""The trained Active Shape Model and its file format (``.npz``, no pickle).

A model file holds plain arrays plus two JSON strings (the template layout and
the training settings), so it loads with ``numpy.load(allow_pickle=False)``
and can be inspected with any npz reader.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from facetex.core.errors import FacetexError
from facetex.types.layout import Layout

from .appearance import ProfileModel
from .descriptors import RegressionModel
from .shape_model import LIMIT, VARIANCE_KEPT, ShapeModel

FORMAT = "facetex-asm-1"


@dataclass
class Settings:
    """Search and training settings, recorded in the model file.

    ``ipd`` is the inter-pupil distance (canonical pixels) at the finest level;
    each coarser level halves it. ``half`` is the profile half-length,
    ``search`` the number of candidate offsets each side of a point along its
    normal, ``search_2d`` the same for points searched on a 2-D grid.
    ``appearance`` picks the local model: ``"profile"`` (classic normal
    profiles + Mahalanobis) or ``"hog"`` (gradient-histogram descriptors +
    per-point displacement regression, :mod:`asm.descriptors`); ``cell`` is
    the hog cell size and ``perturbations`` the training samples per face and
    level for the regressors.

    ``cascade`` lists the refining stages that follow the levels, each
    ``(cell, cells)``: a regressor in the finest frame with ``cells x cells``
    cells of ``cell`` pixels, trained on the residuals the stages before it
    leave (``cascade_perturbations`` frames per face, perturbed by
    ``cascade_spread`` of the levels' pose and shape perturbations plus
    ``cascade_jitter`` pixels per point; ridge ``cascade_ridge``). They move
    every point freely, off the shape model: its modes cannot hold a face's
    fine detail (London split: the best 95 %-variance fit of the true shape
    is already 0.019 inner-face NME).
    """

    appearance: str = "hog"
    levels: int = 3
    ipd: float = 96.0
    half: int = 4
    search: int = 6
    search_2d: int = 3
    iterations: tuple = (2, 1, 1)  # per level, coarsest first
    variance_kept: float = VARIANCE_KEPT
    limit: float = LIMIT
    mirror: bool = True
    cell: float = 8.0
    perturbations: int = 6
    ridge: float = 1.0
    quality_folds: int = 2  # held-out folds for learning the fit-quality score (0: none)
    cascade: tuple = ((8.0, 6), (4.0, 8), (2.0, 8))  # refining stages (cell, cells), hog only; () for none
    cascade_perturbations: int = 6
    cascade_spread: float = 0.2
    cascade_jitter: float = 3.0
    cascade_ridge: float = 5.0

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["iterations"] = list(self.iterations)
        d["cascade"] = [list(c) for c in self.cascade]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Settings":
        d = dict(d)
        d["iterations"] = tuple(d.get("iterations", cls.iterations))
        # A model from before the cascade has none here (its one refining stage is stored as rf_*).
        d["cascade"] = tuple((float(c), int(n)) for c, n in d.get("cascade", ()))
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})


@dataclass
class ASMModel:
    """Everything needed to delineate a face.

    Attributes
    ----------
    layout : Layout
        The template definition the model places (points, lines, pairs).
    shape : ShapeModel
        The point distribution model (model units).
    profiles : list of ProfileModel or RegressionModel
        The local appearance model, one per resolution level, finest first.
    settings : Settings
    init_scale : float
        Pose scale (pixels per model unit) per pixel of detector box width.
    init_offset : ndarray, shape (2,)
        Model origin relative to the box centre, in box widths (upright frame).
    training : dict
        What the model was trained on (counts, ids, timings), for the record.
    """

    layout: Layout
    shape: ShapeModel
    profiles: list
    settings: Settings
    init_scale: float
    init_offset: np.ndarray
    training: dict = field(default_factory=dict)
    quality: object = None  # asm.quality.QualityModel: the expected NME of a fit, or None
    cascade: list = field(default_factory=list)  # RegressionModel per refining stage (finest frame)

    def level_scale(self, level: int) -> float:
        """Canonical pixels per model unit at ``level`` (0 = finest)."""
        p0, p1 = self.layout.pupils
        ipd_model = float(np.hypot(*(self.shape.mean[p1] - self.shape.mean[p0])))
        return self.settings.ipd / ipd_model / (2 ** level)

    def frame(self, level: int) -> tuple[float, np.ndarray, tuple[int, int]]:
        """``(scale, centre, (width, height))`` of the canonical frame at ``level``."""
        scale = self.level_scale(level)
        margin = self.settings.search + self.settings.half + 4
        lo = self.shape.mean.min(axis=0) * scale
        hi = self.shape.mean.max(axis=0) * scale
        # room for shape variation: 10 % of the extent on each side
        ext = hi - lo
        lo, hi = lo - 0.1 * ext - margin, hi + 0.1 * ext + margin
        size = (int(np.ceil(hi[0] - lo[0])), int(np.ceil(hi[1] - lo[1])))
        return scale, -lo, size

    # ---------------------------------------------------------------- file I/O
    def save(self, path: str | os.PathLike) -> None:
        """Write the model as compressed ``.npz`` (atomically)."""
        from facetex.io.npz import save_npz

        arrays = {"format": np.array(FORMAT), "layout": np.array(json.dumps(self.layout.to_dict())),
                  "settings": np.array(json.dumps(self.settings.to_dict())),
                  "training": np.array(json.dumps(self.training)),
                  "init_scale": np.array(self.init_scale), "init_offset": np.asarray(self.init_offset)}
        arrays.update(self.shape.to_arrays())
        if self.quality is not None:
            arrays.update(self.quality.to_arrays())
        for k, stage in enumerate(self.cascade):
            arrays.update({f"c{k}_weights": stage.weights.astype(np.float16), f"c{k}_cell": np.array(stage.cell)})
        for k, p in enumerate(self.profiles):
            if isinstance(p, RegressionModel):
                arrays.update({f"r{k}_weights": p.weights.astype(np.float16), f"r{k}_cell": np.array(p.cell)})
            else:
                arrays.update({f"p{k}_mean1": p.mean1, f"p{k}_icov1": p.icov1.astype(np.float16),
                               f"p{k}_mean2": p.mean2, f"p{k}_icov2": p.icov2.astype(np.float16),
                               f"p{k}_half": np.array(p.half), f"p{k}_has_normal": p.has_normal})
        save_npz(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ASMModel":
        """Read a model file written by :meth:`save` (no pickle).

        Any problem (missing, truncated, not a model, a missing or malformed
        entry, inconsistent sizes) is one :class:`FacetexError` naming the file.
        """
        from facetex.io.npz import load_npz

        path = Path(path)
        a = load_npz(path, "model file")
        if str(a.get("format", "")) != FORMAT:
            raise FacetexError(f"not a {FORMAT} model file", path)
        try:
            model = cls._from_arrays(a)
        except KeyError as exc:
            raise FacetexError(f"malformed model file (entry {exc.args[0]!r} is missing)", path) from None
        except (ValueError, TypeError, IndexError, AttributeError, FacetexError) as exc:
            reason = exc.reason if isinstance(exc, FacetexError) else str(exc) or type(exc).__name__
            raise FacetexError(f"malformed model file ({reason})", path) from None
        return model

    @classmethod
    def _from_arrays(cls, a: dict) -> "ASMModel":
        settings = Settings.from_dict(json.loads(str(a["settings"])))
        layout = Layout.from_dict(json.loads(str(a["layout"])))
        shape = ShapeModel.from_arrays(a)
        n, k = layout.n_points, shape.n_modes
        if shape.mean.shape != (n, 2) or shape.modes.shape != (k, 2 * n) or shape.variances.shape != (k,):
            raise ValueError(f"shape model sizes do not match the layout's {n} points")
        layout.require_pupils()
        profiles = []
        for level in range(settings.levels):
            if f"r{level}_weights" in a:
                w = a[f"r{level}_weights"].astype(np.float32)
                if w.ndim != 3 or w.shape[0] != n:
                    raise ValueError(f"regressor of level {level} does not match the layout's {n} points")
                profiles.append(RegressionModel(w, float(a[f"r{level}_cell"])))
                continue
            profiles.append(ProfileModel(a[f"p{level}_mean1"], a[f"p{level}_icov1"].astype(np.float32),
                                         a[f"p{level}_mean2"], a[f"p{level}_icov2"].astype(np.float32),
                                         int(a[f"p{level}_half"]), a[f"p{level}_has_normal"].astype(bool)))
        offset = np.asarray(a["init_offset"], dtype=np.float64)
        if offset.shape != (2,) or not np.isfinite(offset).all() or not np.isfinite(float(a["init_scale"])):
            raise ValueError("initial pose entries are malformed")
        from .quality import QualityModel

        cascade = []
        for k in range(len(settings.cascade)):
            w = a[f"c{k}_weights"].astype(np.float32)
            if w.ndim != 3 or w.shape[0] != n:
                raise ValueError(f"cascade stage {k} does not match the layout's {n} points")
            cascade.append(RegressionModel(w, float(a[f"c{k}_cell"])))
        if "rf_weights" in a and not cascade:  # an older model's single refining stage
            cascade.append(RegressionModel(a["rf_weights"].astype(np.float32), float(a["rf_cell"])))
        return cls(layout=layout, shape=shape, profiles=profiles, settings=settings,
                   init_scale=float(a["init_scale"]), init_offset=offset, training=json.loads(str(a["training"])),
                   quality=QualityModel.from_arrays(a), cascade=cascade)
