"""Where and at which scale faces differ with a covariate: effects per feature of a face model, with
permutation p-values corrected across each family of tests.

The features are the model's own (:class:`facetex.stats.model.ModelFrame`), reconstructed from each
member's weights (so within the variance the model keeps): the shape's points, the colour grid's cells
(L*, a*, b*), the texture's subbands (level x orientation) per cell of the texture grid and over the
whole face, and every component's weight. For a numeric covariate the effect is the correlation with
it; for a two-level one (or a numeric one split into groups) the standardised mean difference, level 1
minus level 0. A shape point's effect is the length of its (x, y) pair of effects; its displacement is
the point's move per standard deviation of the covariate (or from group 0 to group 1), frame pixels.

p-values are by permutation of the covariate (seeded); with covariates to adjust for, by the
Freedman-Lane scheme: the covariate's residuals on them are permuted and added back to their fitted
values, and every statistic is a partial correlation. Each family (a part's features of one kind) is
corrected twice: the false discovery rate (Benjamini-Hochberg ``q``) and family-wise by the maximum
statistic over the family in every permutation (``p_fwe``). Permutations are drawn in blocks, so
memory does not grow with their number.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from facetex.core.errors import FacetexError

#: Permutations handled at once (memory: features x BLOCK floats).
BLOCK = 200


@dataclass
class Family:
    """One family of tests: features ``(n, d)`` (members x features), how to name and locate each, and
    which columns form one statistic (``groups``: index arrays; a shape point is its x and y)."""

    part: str
    values: np.ndarray
    labels: list[str]
    where: list[dict]
    groups: list[np.ndarray] | None = None
    scale: np.ndarray | None = None  # per column: what one unit of effect is in the feature's units


@dataclass
class Comparison:
    """The result of :func:`model_compare`: one row per feature (see :meth:`rows`) and what was compared."""

    covariate: str
    kind: str  # "correlation" or "difference"
    n: int
    permutations: int
    adjusted: tuple[str, ...]
    families: list[Family]
    effect: list[np.ndarray] = field(default_factory=list)
    p: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    p_fwe: list[np.ndarray] = field(default_factory=list)
    displacement: np.ndarray | None = None  # (n_points, 2), frame pixels
    #: With two prototypes (:func:`model_compare`'s ``source`` and ``destination``): per family, the
    #: destination's features minus the source's (a point: the length of its move), and the agreement of
    #: that difference with the members' effects (Pearson r over the family's features).
    prototype_difference: list[np.ndarray] | None = None
    agreement: list[float] | None = None
    prototype_moves: np.ndarray | None = None  # (n_points, 2), frame pixels
    contrast: str = ""  # what a positive effect means: "correlation", "male minus female", "35 and over minus..."

    def rows(self) -> list[dict]:
        """``part, feature, effect, p, q, p_fwe`` and the feature's location, per feature."""
        out = []
        for k, fam in enumerate(self.families):
            for i, (label, where) in enumerate(zip(fam.labels, fam.where)):
                row = {"part": fam.part, "feature": label, "effect": float(self.effect[k][i]),
                       "p": float(self.p[k][i]), "q": float(self.q[k][i]), "p_fwe": float(self.p_fwe[k][i]), **where}
                if self.prototype_difference is not None:
                    row["prototypes"] = float(self.prototype_difference[k][i])
                out.append(row)
        return out

    def family(self, part: str) -> int:
        return [f.part for f in self.families].index(part)


def fdr(p: np.ndarray) -> np.ndarray:
    """Benjamini-Hochberg adjusted p-values (``q``) of ``p`` ``(m,)``.

    >>> fdr(np.array([0.01, 0.04, 0.03, 0.2])).round(3).tolist()
    [0.04, 0.053, 0.053, 0.2]
    """
    p = np.asarray(p, dtype=np.float64)
    m = len(p)
    if m == 0:
        return p
    order = np.argsort(p)
    ranked = p[order] * m / np.arange(1, m + 1)
    q = np.minimum.accumulate(ranked[::-1])[::-1]
    out = np.empty(m)
    out[order] = np.minimum(q, 1.0)
    return out


def _unit(a: np.ndarray) -> np.ndarray:
    """Columns scaled to unit length (columns of zeros stay zero)."""
    norm = np.linalg.norm(a, axis=0)
    return a / np.where(norm > 0, norm, 1.0)


def permutation_test(X: np.ndarray, y: np.ndarray, *, nuisance: np.ndarray | None = None,
                     groups: list[np.ndarray] | None = None, permutations: int = 1000,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Correlations of the columns of ``X`` ``(n, d)`` with ``y`` ``(n,)``, and their permutation p-values.

    ``nuisance`` ``(n, m)``: covariates adjusted for (Freedman-Lane; an intercept is always included), so
    the correlations are partial. ``groups``: column index arrays whose squared correlations are summed
    into one statistic (a shape point's x and y); by default each column is its own. Returns
    ``(r, p, p_fwe)``: ``r`` ``(d,)`` the (partial) correlations; ``p`` and ``p_fwe`` per statistic
    (per group), uncorrected and family-wise (maximum statistic).

    >>> rng = np.random.default_rng(0)
    >>> y = rng.normal(size=60)
    >>> X = np.c_[y + rng.normal(size=60), rng.normal(size=(60, 3))]  # only the first column is related
    >>> r, p, p_fwe = permutation_test(X, y, permutations=500)
    >>> bool(p[0] < 0.01 and (p[1:] > 0.01).all())
    True
    """
    X = np.asarray(X, np.float64)
    y = np.asarray(y, np.float64)
    n = len(y)
    Z = np.ones((n, 1)) if nuisance is None else np.c_[np.ones(n), np.asarray(nuisance, np.float64)]
    pinv = np.linalg.pinv(Z)
    resid = lambda a: a - Z @ (pinv @ a)  # noqa: E731  (the part Z does not explain)
    Xn = _unit(resid(X))
    fitted = Z @ (pinv @ y)
    e = y - fitted
    groups = [np.array([j]) for j in range(X.shape[1])] if groups is None else groups
    member = np.concatenate(groups)
    starts = np.cumsum([0] + [len(g) for g in groups[:-1]])

    def stats(Y: np.ndarray) -> np.ndarray:  # (statistics, columns of Y)
        R = Xn.T @ _unit(resid(Y))
        if all(len(g) == 1 for g in groups):
            return np.abs(R[member])
        return np.add.reduceat(R[member] ** 2, starts, axis=0)

    r = (Xn.T @ _unit(resid(y[:, None])))[:, 0]
    observed = stats(y[:, None])[:, 0]
    rng = np.random.default_rng(seed)
    exceed = np.zeros(len(groups))
    exceed_max = np.zeros(len(groups))
    tol = 1e-12 * max(1.0, float(np.abs(observed).max(initial=0.0)))
    done = 0
    while done < permutations:
        b = min(BLOCK, permutations - done)
        Y = fitted[:, None] + np.stack([e[rng.permutation(n)] for _ in range(b)], axis=1)
        S = stats(Y)
        exceed += (S >= observed[:, None] - tol).sum(axis=1)
        exceed_max += (S.max(axis=0)[None, :] >= observed[:, None] - tol).sum(axis=1)
        done += b
    return r, (1 + exceed) / (1 + permutations), (1 + exceed_max) / (1 + permutations)


def model_features(model, parts: Sequence[str] | None = None) -> list[Family]:
    """The families of features of ``model``'s members (see the module notes), reconstructed from their
    weights."""
    frame = model.frame
    layout = frame.layout_object()
    frame._prepare(layout)
    fams = []
    for part in parts or list(model.parts):
        pca = model.parts[part]
        w = model.scores[part]
        X = pca.mean + w @ pca.components[: w.shape[1]]
        if part == "shape":
            k = X.shape[1] // 2
            fams.append(Family("shape", X, [f"point {i}" for i in range(k)], [{"point": i} for i in range(k)],
                               [np.array([2 * i, 2 * i + 1]) for i in range(k)]))
        elif part == "colour":
            cells = np.argwhere(frame._colour_cells)
            labels, where = [], []
            for c, name in enumerate("Lab"):
                for row, col in cells:
                    labels.append(f"{name} cell {row},{col}")
                    where.append({"channel": name, "cell_row": int(row), "cell_col": int(col)})
            fams.append(Family("colour", X, labels, where))
        elif part == "texture":
            cells = np.argwhere(frame._texture_cells)
            m = len(cells)
            labels, where, bands, band_where = [], [], [], []
            k = 0
            for level in range(X.shape[1] // (2 * m)):
                for orient in "xy":
                    for row, col in cells:
                        labels.append(f"level {level} {orient} cell {row},{col}")
                        where.append({"level": level, "orientation": orient, "cell_row": int(row),
                                      "cell_col": int(col)})
                    bands.append(X[:, k * m:(k + 1) * m].mean(axis=1))
                    band_where.append({"level": level, "orientation": orient})
                    k += 1
            fams.append(Family("texture", X, labels, where))
            fams.append(Family("texture band", np.stack(bands, axis=1),
                               [f"level {b['level']} {b['orientation']}" for b in band_where], band_where))
        fams.append(Family(f"{part} component", pca.to_sd(w), [f"PC{i + 1}" for i in range(w.shape[1])],
                           [{"component": i + 1} for i in range(w.shape[1])]))
    return fams


def groups_of(values: np.ndarray, *, below: float | None = None, above: float | None = None,
              quantile: float | None = None) -> np.ndarray:
    """A numeric covariate as two groups: 0 at or below ``below``, 1 at or above ``above`` (NaN between);
    ``quantile`` q: the lowest q and the highest q of the faces."""
    values = np.asarray(values, np.float64)
    if quantile is not None:
        if not 0 < quantile <= 0.5:
            raise FacetexError(f"quantile must be in (0, 0.5], not {quantile}", param="quantile")
        ok = values[~np.isnan(values)]
        below, above = float(np.quantile(ok, quantile)), float(np.quantile(ok, 1 - quantile))
    if below is None or above is None:
        raise FacetexError("groups need both below and above (or a quantile)", param="below")
    if below >= above:
        raise FacetexError(f"below ({below:g}) must be less than above ({above:g})", param="below")
    out = np.full(len(values), np.nan)
    out[values <= below] = 0.0
    out[values >= above] = 1.0
    return out


def model_compare(model, covariate: str, *, adjust: Sequence[str] = (), permutations: int = 1000, seed: int = 0,
            below: float | None = None, above: float | None = None, quantile: float | None = None,
            parts: Sequence[str] | None = None, source=None, destination=None) -> Comparison:
    """How the members of ``model`` differ with ``covariate`` (see the module notes).

    Parameters
    ----------
    model : FaceModel
        With ``covariate`` (and every name in ``adjust``) among its covariates.
    covariate : str
    adjust : sequence of str, optional
        Covariates to adjust for (Freedman-Lane permutation, partial statistics).
    permutations : int, optional
        Permutations of the covariate (default 1000); ``seed`` seeds them.
    below, above, quantile : float, optional
        Compare two groups of a numeric covariate (see :func:`groups_of`).
    parts : sequence of str, optional
        The model's parts to test (default all).
    source, destination : Face, optional
        Two prototypes (say young and old, as a transform takes them): their difference, destination minus
        source, is measured on the same features (each carried into the model's frame as a member is) and
        compared with the members' effects, so a study can show that its stimuli differ where the population
        does.

    Returns
    -------
    Comparison
        ``rows()``: one dict per feature.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = [ft.resize(f, 0.25) for f in ft.read_faces([training_templates.path("demo")])]
    >>> faces += [ft.mirror(f) for f in faces]
    >>> model = ft.model_build(faces, covariates={"age": [40, 41, 20, 21] * 2})
    >>> result = ft.model_compare(model, "age", permutations=99)
    >>> row = result.rows()[0]
    >>> row["part"], sorted(k for k in row if k in ("effect", "p", "q", "p_fwe"))
    ('shape', ['effect', 'p', 'p_fwe', 'q'])
    """
    if covariate not in model.covariates:
        raise FacetexError(f"the model has no covariate {covariate!r} (it has: "
                           f"{', '.join(sorted(model.covariates)) or 'none'})", param="covariate")
    if permutations < 1:
        raise FacetexError(f"permutations must be at least 1, not {permutations}", param="permutations")
    y = np.asarray(model.covariates[covariate], np.float64)
    split = below is not None or above is not None or quantile is not None
    if split:
        y = groups_of(y, below=below, above=above, quantile=quantile)
        ok_values = np.asarray(model.covariates[covariate], np.float64)
        lo, hi = np.nanmax(ok_values[y == 0]), np.nanmin(ok_values[y == 1])
        contrast = f"{hi:g} and over minus {lo:g} and under"
    elif covariate in model.levels:
        first, second = model.levels[covariate]
        contrast = f"{second} minus {first}"
    else:
        contrast = "correlation"
    nuisance = []
    for name in adjust:
        if name not in model.covariates:
            raise FacetexError(f"the model has no covariate {name!r} to adjust for", param="adjust")
        if name == covariate:
            raise FacetexError(f"{name!r} is the covariate compared; it cannot also be adjusted for", param="adjust")
        nuisance.append(np.asarray(model.covariates[name], np.float64))
    ok = ~np.isnan(y)
    for v in nuisance:
        ok &= ~np.isnan(v)
    levels = np.unique(y[ok])
    if len(levels) < 2:
        raise FacetexError(f"{covariate} has {len(levels)} distinct value{'s' * (len(levels) != 1)} among the faces "
                           "with every value; a comparison needs two or more", param="covariate")
    two = len(levels) == 2
    counts = [int((y[ok] == v).sum()) for v in levels] if two else [int(ok.sum())]
    if min(counts) < 3 or ok.sum() < 6:
        raise FacetexError(f"{covariate}: {int(ok.sum())} faces with every value"
                           + (f" ({counts[0]} and {counts[1]} in the two groups)" if two else "")
                           + "; a comparison needs at least 6, and 3 in each group", param="covariate")
    Z = np.stack([v[ok] for v in nuisance], axis=1) if nuisance else None
    yk = y[ok]
    fams = model_features(model, parts)
    out = Comparison(covariate, "difference" if two else "correlation", int(ok.sum()), int(permutations),
                     tuple(adjust), fams, contrast=contrast if two else "correlation")
    for fam in fams:
        X = fam.values[ok]
        r, p, p_fwe = permutation_test(X, yk, nuisance=Z, groups=fam.groups, permutations=permutations, seed=seed)
        effect = _as_difference(r, yk, Z) if two else r
        if fam.groups is not None:  # a point: the length of its pair of effects
            effect = np.array([np.linalg.norm(effect[g]) for g in fam.groups])
        out.effect.append(effect)
        out.p.append(p)
        out.q.append(fdr(p))
        out.p_fwe.append(p_fwe)
        if fam.part == "shape":
            out.displacement = _displacement(X, yk, Z, two)
    if (source is None) != (destination is None):
        raise FacetexError("the prototypes' side needs both prototypes (source and destination)",
                           param="source" if source is None else "destination")
    if source is not None:
        _with_prototypes(out, model, (source, destination))
    return out


def _with_prototypes(out: Comparison, model, pair) -> None:
    """Fill ``out``'s prototype difference and agreement (see :class:`Comparison`)."""
    frame = model.frame
    feats = [frame.features(face) for face in pair]
    diffs, agreement = [], []
    for k, fam in enumerate(out.families):
        base = fam.part.removesuffix(" component")
        if fam.part.endswith(" component"):
            pca = model.parts[base]
            w = [pca.to_sd(pca.project(f[base])[None])[0] for f in feats]
            d = w[1] - w[0]
        elif fam.part == "texture band":
            m = int(frame._texture_cells.sum())
            d = (feats[1]["texture"] - feats[0]["texture"]).reshape(-1, m).mean(axis=1)
        else:
            d = feats[1][base] - feats[0][base]
        if fam.groups is not None:
            out.prototype_moves = d.reshape(-1, 2)
            d = np.linalg.norm(out.prototype_moves, axis=1)
        diffs.append(d)
        e = out.effect[k]
        ok = np.std(d) > 0 and np.std(e) > 0 and len(d) > 2
        agreement.append(float(np.corrcoef(d, e)[0, 1]) if ok else float("nan"))
    out.prototype_difference, out.agreement = diffs, agreement


def _as_difference(r: np.ndarray, y: np.ndarray, Z: np.ndarray | None) -> np.ndarray:
    """A (partial) point-biserial correlation as the standardised mean difference of the two groups."""
    n = len(y)
    p1 = float(y.mean())
    dof = n - 2 - (0 if Z is None else Z.shape[1])
    # d = t * sqrt(1/n0 + 1/n1), t = r sqrt(dof / (1 - r^2))
    t = r * np.sqrt(max(dof, 1) / np.maximum(1 - r ** 2, 1e-12))
    return t * np.sqrt(1 / (n * p1) + 1 / (n * (1 - p1)))


def _displacement(X: np.ndarray, y: np.ndarray, Z: np.ndarray | None, two: bool) -> np.ndarray:
    """Each point's move ``(k, 2)`` per SD of ``y`` (from group 0 to group 1 for two groups), from the
    (partial) regression slope."""
    n = len(y)
    Zi = np.ones((n, 1)) if Z is None else np.c_[np.ones(n), Z]
    pinv = np.linalg.pinv(Zi)
    Xr = X - Zi @ (pinv @ X)
    yr = y - Zi @ (pinv @ y)
    slope = Xr.T @ yr / max(float(yr @ yr), 1e-300)
    unit = 1.0 if two else float(np.std(y))
    return (slope * unit).reshape(-1, 2)


def effect_figures(result: Comparison, model, tile_height: int = 320) -> dict[str, np.ndarray]:
    """The comparison's figures, float32 RGB images by file stem: ``texture_effects`` (a grid of levels x
    orientations, each subband's effect per cell washed over the model's mean face, faint where q >= 0.05),
    ``shape_effects`` (each point's displacement, red where family-wise p < 0.05) and ``scale_profile`` (the
    whole-face effect of every subband, by level)."""
    import cv2

    from facetex.figures.draw import bar_chart, contact_sheet
    from facetex.figures.effects import displacement_arrows, effect_overlay

    frame = model.frame
    h, w = frame.size
    base = model.mean_image if model.mean_image is not None else np.full((h, w, 3), 0.7, np.float32)
    base = np.clip(np.asarray(base, np.float32), 0, 1)
    out = {}
    parts = [f.part for f in result.families]
    if "texture" in parts and model.mean_sigmas is not None:
        k = result.family("texture")
        effect, q = result.effect[k], result.q[k]
        shapes = [(a.shape, b.shape) for a, b in model.mean_sigmas]
        limit = float(np.abs(effect).max(initial=0.0))
        fields = frame.texture_fields(effect, shapes)
        sig = frame.texture_fields((q < 0.05).astype(np.float64), shapes)
        tiles, captions = [], []
        for level, pair in enumerate(fields):
            for orient, f, s in zip("xy", pair, sig[level]):
                f = cv2.resize(f.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
                s = cv2.resize(s.astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST) > 0.5
                tiles.append(effect_overlay(base, f * frame._face_alpha, limit, s))
                captions.append(f"level {level} {orient}")
        out["texture_effects"] = contact_sheet(tiles, captions, columns=2, tile_height=tile_height)
        kb = result.family("texture band")
        levels = sorted({wh["level"] for wh in result.families[kb].where})
        series = {o: [float(result.effect[kb][i]) for i, wh in enumerate(result.families[kb].where)
                      if wh["orientation"] == o] for o in "xy"}
        out["scale_profile"] = bar_chart([f"level {lv}" for lv in levels], series,
                                         title=f"{result.covariate}: whole-face texture effect by scale",
                                         ylabel="correlation" if result.kind == "correlation" else "d")
    if "texture" in parts and model.mean_sigmas is not None and result.prototype_difference is not None:
        k = result.family("texture")
        diff = result.prototype_difference[k]
        fields = frame.texture_fields(diff, [(a.shape, b.shape) for a, b in model.mean_sigmas])
        limit = float(np.abs(diff).max(initial=0.0))
        tiles, captions = [], []
        for level, pair in enumerate(fields):
            for orient, f in zip("xy", pair):
                f = cv2.resize(f.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
                tiles.append(effect_overlay(base, f * frame._face_alpha, limit))
                captions.append(f"level {level} {orient}")
        out["prototype_texture"] = contact_sheet(tiles, captions, columns=2, tile_height=tile_height)
    if "shape" in parts and result.displacement is not None:
        k = result.family("shape")
        out["shape_effects"] = displacement_arrows(base, frame.shape, result.displacement, result.p_fwe[k] < 0.05)
    return out
