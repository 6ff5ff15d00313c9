"""Perceived age and identity of transforms, for every texture option (the figures behind the defaults).

    python -m studies.perceived_age [--setting NAME ...] [--subjects N] [--null] [--blocks]
        [--constant RATIO_SMOOTH=4 ...]

Textured prototypes of the London faces aged <= 22 and >= 35 (full
resolution); every young face is aged young -> old and every older face
rejuvenated, shape = colour = texture = 1. Two age instruments, each
cross-validated on the 100 aged real faces (:mod:`instruments`), read every
output with the fold model that did not see the subject:

- *model*: the statistical face model's age predictor (:mod:`facetex.model`
  features: shape, Lab colour, log smoothed-magnitude texture; PCA + ridge on
  log age, as ``studies/model_age.py`` measures it);
- *proxy*: a ridge regression from log smoothed magnitudes on a grid, Lab
  colour and the shape-free luminance pattern, in a 448 px mean-shape frame.

The figure is the predicted age change divided by the same model's reading
of the difference between the two groups' mean features, mean +- one
standard error. Both are taken in the scale the model regresses (log age for
the model, years for the proxy), so that a transform that moved every
feature by exactly the groups' difference scores exactly 1 with either (the
script checks this on the real faces first). In years, a log-age model's
change grows with the subject's starting age, and a subject's held-out
reading is pulled towards the middle of the range (young subjects read
older, old ones younger): that exact shift would read 1.08 in ageing and
0.91 in rejuvenation. Identity: the distance (1 - correlation of
standardised shape and shape-free appearance) between output and subject,
and how often the output's nearest real face is its subject.

``--blocks``: also, by the model, what each part (shape, colour, texture)
and each texture subband (level, orientation of the model's 4-level pyramid
in its 448 px frame) delivers, as a fraction of the same part's or band's
share of the groups' difference; the texture also by region (a 6 x 6 map
of the face), and each textured prototype's texture excess over its
members by region; and by the proxy, what each block of its features
(texture subbands, L*, a*, b*, luminance pattern) delivers.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


from .common import DATA, ages, table
from .instruments import (AgeProxy, Frame, IdentityProxy, ModelAgeProxy, PatternAgeProxy, age_feature_blocks,
                         age_features, identity_features, mean_features, pattern_features)

from facetex.types.face import Face
from facetex.io.faces import read_face
from facetex.stats.model import ModelFrame
from facetex.core.parallel import imap
from facetex.synthesis.prototype import average
from facetex.synthesis.transform import transform

SETTINGS = {
    "untextured prototypes, shape + colour": dict(plain=True, texture=0),
    "textured, --texture 0": dict(texture=0),
    "textured, absolute (eq. 9)": dict(mode="absolute"),
    "textured, additive": dict(mode="additive"),
    "textured, additive, octaves only": dict(mode="additive", scales="octaves"),
    "textured, additive, 6 passes": dict(mode="additive", passes=6),
    "textured, relative": dict(mode="relative"),
    "textured, relative, octaves only": dict(mode="relative", scales="octaves"),
    "textured, absolute, octaves only": dict(mode="absolute", scales="octaves"),
    "textured, relative, 6 passes": dict(mode="relative", passes=6),
    "textured, relative, rgb channels": dict(mode="relative", channels="rgb"),
    "textured, relative, --texture 1.1": dict(mode="relative", texture=1.1),
    "textured, relative, --texture 1.2": dict(mode="relative", texture=1.2),
    "textured, relative, --texture 1.3": dict(mode="relative", texture=1.3),
    "textured, relative, finest 3 levels": dict(mode="relative", levels=3),
    "textured, relative, finest 2 levels": dict(mode="relative", levels=2),
    "textured, absolute, finest 2 levels": dict(mode="absolute", levels=2),
    "textured, absolute, finest level": dict(mode="absolute", levels=1),
}


class Reader:
    """One age instrument: how it describes a face, its fold models, and the groups' gap as it reads them."""

    def __init__(self, name: str, describe, proxy, mean, feats: list, young: list[int], old: list[int],
                 frame: ModelFrame | None = None):
        self.name, self.describe, self.proxy, self.feats, self.frame = name, describe, proxy, feats, frame
        self.held = proxy.held_out()
        self.folds = range(len(proxy.models))
        # The intended change, read by the same model that reads the subject and its output: the age it
        # gives the old members' mean features minus the young members'. (The members' held-out readings
        # differ by less, because a cross-validated prediction is pulled towards the mean; dividing by that
        # gap overstated every ratio by 1.7x.)
        self.mean_young, self.mean_old = mean([feats[k] for k in young]), mean([feats[k] for k in old])
        ends = np.array([[proxy.read(f, self.mean_young), proxy.read(f, self.mean_old)] for f in self.folds])
        self.years_gap = float(np.mean(ends[:, 1] - ends[:, 0]))
        # In the model's own scale: a log-age model's change in *years* depends on where the subject
        # starts, and a held-out starting point is pulled towards the middle of the range.
        self.gaps = proxy.scale(ends[:, 1]) - proxy.scale(ends[:, 0])

    def every(self, x) -> float:
        """The mean reading of every fold's model."""
        return float(np.mean([self.proxy.read(f, x) for f in self.folds]))

    def ratio(self, k: int, out_feats, sign: int) -> float:
        """Subject ``k``'s age change, as a fraction of the groups' gap (``sign`` -1: rejuvenation)."""
        change = self.proxy.scale(self.proxy.predict(k, out_feats)) - self.proxy.scale(self.held[k])
        return float(sign * change / self.gaps[self.proxy.fold_of[k]])

    def exact_shift(self, young: list[int], old: list[int]) -> tuple[float, float]:
        """Mean ratios (ageing, rejuvenation) when every subject's features move by exactly the groups'
        difference: 1 and 1, if the ratio is read in the scale where the model is linear."""
        def moved(f, sign):
            if isinstance(f, dict):
                return {p: f[p] + sign * (self.mean_old[p] - self.mean_young[p]) for p in f}
            return f + sign * (self.mean_old - self.mean_young)

        return tuple(float(np.mean([self.ratio(k, moved(self.feats[k], sign), sign) for k in group]))
                     for group, sign in ((young, 1), (old, -1)))


def readers(faces, ids, a, young, old, frame: Frame) -> list[Reader]:
    y = np.array([a[i] for i in ids])
    mframe = ModelFrame.from_faces(faces)
    mframe.features(faces[0])  # prepared once, before the threads share it
    mfeats = list(imap(mframe.features, faces))
    pfeats = list(imap(lambda f: age_features(frame, f), faces))
    tfeats = list(imap(pattern_features, faces))
    mean = lambda x: np.mean(x, axis=0)  # noqa: E731
    return [Reader("model", mframe.features, ModelAgeProxy(mfeats, y), mean_features, mfeats, young, old, mframe),
            Reader("proxy", lambda f: age_features(frame, f), AgeProxy(np.stack(pfeats), y), mean, pfeats, young, old),
            Reader("pattern", pattern_features, PatternAgeProxy(np.stack(tfeats), y), mean, tfeats, young, old)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subjects", type=int, default=0, help="at most this many subjects per direction (0 = all)")
    ap.add_argument("--setting", action="append", default=[], choices=list(SETTINGS), metavar="NAME",
                    help="one setting's name (repeat for several; default: all of them)")
    ap.add_argument("--null", action="store_true",
                    help="instead: the age offset of a null transform (between two halves of the young group)")
    ap.add_argument("--blocks", action="store_true",
                    help="also what each part and texture subband delivers, by the model")
    ap.add_argument("--constant", action="append", default=[], metavar="NAME=VALUE",
                    help="run with one of facetex.texture's widths changed, e.g. RATIO_SMOOTH=4 or GAIN_SMOOTH=1 "
                         "(the figures behind those defaults)")
    args = ap.parse_args()
    for c in args.constant:
        set_constant(*c.partition("=")[::2])
    a = ages()
    ids = sorted(a)
    faces = [read_face(DATA / f"{i}_03.jpg") for i in ids]
    t0 = time.perf_counter()
    young = [k for k, i in enumerate(ids) if a[i] <= 22]
    old = [k for k, i in enumerate(ids) if a[i] >= 35]
    frame = Frame(faces)
    reads = readers(faces, ids, a, young, old, frame)
    idents = list(imap(lambda f: identity_features(frame, f), faces))
    ident = IdentityProxy(idents)
    for r in reads:
        acc, mae, mae0 = r.proxy.accuracy()
        print(f"age {r.name} on {len(ids)} real faces (5-fold CV): r = {acc:.2f}, MAE {mae:.1f} y (predicting the "
              f"mean: {mae0:.1f} y); the gap between the groups' mean features reads {r.years_gap:.1f} y "
              f"(held-out readings of the members: {r.held[old].mean() - r.held[young].mean():.1f} y); "
              "every subject moved by exactly that difference reads %.3f / %.3f" % r.exact_shift(young, old))
    print(f"groups: {len(young)} young, {len(old)} old, true gap "
          f"{np.mean([a[ids[k]] for k in old]) - np.mean([a[ids[k]] for k in young]):.1f} y; identity distance "
          f"between different people {ident.between_people():.2f}  [{time.perf_counter() - t0:.0f} s]")
    protos = {}
    for textured in (False, True):
        for name, group in (("young", young), ("old", old)):
            protos[name, textured] = average([faces[k] for k in group], texture=textured)
    # The prototypes' own age deficit: the prototype against the mean of its members' features, both read
    # by every fold's model (averaged). Held-out readings of the members would not do: the models saw most
    # of the members, so they read a perfect prototype nearer the members' true ages than their held-out
    # readings.
    for (name, textured), p in protos.items():
        parts = []
        for r in reads:
            pred, members = r.every(r.describe(p)), r.every(r.mean_young if name == "young" else r.mean_old)
            parts.append(f"{r.name} {pred:.1f} y against its members' {members:.1f} y (deficit {members - pred:+.1f} y)")
        print(f"prototype {name:5s} {'textured' if textured else 'plain   '}: " + "; ".join(parts))
    if args.blocks:  # what a relative target can hand on, band by band
        Parts(reads[0]).print_prototypes(protos["young", True], protos["old", True])

    if args.null:
        null_offset(faces, ids, a, young, reads)
        return
    rows = []
    for label in args.setting or SETTINGS:
        opt = dict(SETTINGS[label])
        plain = opt.pop("plain", False)
        texture = opt.pop("texture", 1.0)
        topt = {f"texture_{k}": v for k, v in opt.items()}  # transform's keywords
        src, dst = protos["young", not plain], protos["old", not plain]
        cells = {}
        t1 = time.perf_counter()
        dists, hits = [], 0
        parts = Parts(reads[0]) if args.blocks else None
        proxy_parts = ProxyParts(reads[1], frame) if args.blocks else None
        for direction, group, p1, p2, sign in (("ageing", young, src, dst, 1), ("rejuvenation", old, dst, src, -1)):
            subjects = group[: args.subjects or None]
            ratios = {r.name: [] for r in reads}
            for k in subjects:
                out = transform(faces[k].loaded(), p1, p2, texture=texture, **topt)
                feats = [r.describe(out) for r in reads]
                for r, f in zip(reads, feats):
                    ratios[r.name].append(r.ratio(k, f, sign))
                if parts:
                    parts.add(direction, k, feats[0], sign)
                    proxy_parts.add(direction, k, feats[1], sign)
                f_out = identity_features(frame, out)
                dists.append(ident.distance(f_out, idents[k]))
                hits += ident.nearest(f_out) == k
            for name, c in ratios.items():
                cells[name, direction] = f"{np.mean(c):.2f} ± {np.std(c, ddof=1) / np.sqrt(len(c)):.2f}"
        if parts:
            parts.print(label)
            proxy_parts.print(label)
        rows.append((label, *(cells[r.name, d] for r in reads for d in ("ageing", "rejuvenation")),
                     f"{np.mean(dists):.2f}", f"{hits / len(dists):.0%}", f"{time.perf_counter() - t1:.0f}"))
        print(f"  {label}: done", file=sys.stderr)
    table(rows, ("settings", *(f"{d} ({r.name})" for r in reads for d in ("ageing", "rejuvenation")),
                 "identity distance", "nearest = subject", "s"))


def set_constant(name: str, value: str) -> None:
    """Change a texture width for this run, wherever the engine reads it."""
    import facetex.synthesis.transform
    import facetex.texture.magnitudes

    if name not in ("RATIO_SMOOTH", "GAIN_SMOOTH"):
        sys.exit(f"--constant: {name} is not one of RATIO_SMOOTH, GAIN_SMOOTH")
    try:
        width = float(value)
    except ValueError:
        sys.exit(f"--constant: {name} needs a width in pixels (NAME=VALUE), not {value!r}")
    for module in (facetex.texture.magnitudes, facetex.synthesis.transform):
        if hasattr(module, name):
            setattr(module, name, width)


class ProxyParts:
    """By the proxy's reader (linear in years, no shape features): per direction, what each block of its
    features (texture subbands, Lab colour, luminance pattern) delivers, as :class:`Parts` does."""

    def __init__(self, reader: Reader, frame: Frame):
        self.reader, self.blocks = reader, age_feature_blocks(frame)
        self.sums: dict = {}

    def add(self, direction: str, k: int, out_feats: np.ndarray, sign: int) -> None:
        r = self.reader
        w = r.proxy.feature_weights(r.proxy.fold_of[k])
        change, diff = out_feats - r.feats[k], r.mean_old - r.mean_young
        got = np.array([w[b] @ change[b] for _, b in self.blocks])
        want = np.array([sign * w[b] @ diff[b] for _, b in self.blocks])
        g, t = self.sums.get(direction, (0.0, 0.0))
        self.sums[direction] = (g + got, t + want)

    def print(self, label: str) -> None:
        total = self.sums["ageing"][1].sum()
        rows = [(name, *(f"{self.sums[d][0][i] / self.sums[d][1][i]:.2f}" for d in self.sums),
                 f"{self.sums['ageing'][1][i] / total:.2f}") for i, (name, _) in enumerate(self.blocks)]
        print(f"{label}: what each block delivers, by the proxy")
        table(rows, ("block", *self.sums, "share of the difference"))


class Parts:
    """By the model's reader: per direction, what each part and texture subband of the outputs delivers.

    For subject ``k``, block ``b``'s delivered change is ``w_b @ (output - subject)`` and its intended
    change ``w_b @ (old members' mean - young members' mean)`` (signed by the direction), with ``w`` the
    fold's :meth:`ModelAgeProxy.feature_weights`; the figure is the ratio of their means over subjects.
    The texture is also read by region: the model's texture grid gathered into ``REGIONS`` x ``REGIONS``
    blocks over the face (every band together).
    """

    REGIONS = 6

    def __init__(self, reader: Reader):
        from facetex.stats.model import LEVELS

        self.reader = reader
        self.names = ["shape", "colour", "texture"] + [f"texture L{i // 2} {'xy'[i % 2]}" for i in range(2 * LEVELS)]
        self.sums: dict = {}
        self.region_sums: dict = {}
        self._folds: dict = {}
        cells = reader.frame._texture_cells  # (grid, grid) bool: the cells the texture features average
        rows, cols = np.nonzero(cells)
        span = lambda idx: np.minimum((idx - idx.min()) * self.REGIONS // (idx.max() - idx.min() + 1),  # noqa: E731
                                      self.REGIONS - 1)
        self._region = span(rows) * self.REGIONS + span(cols)  # each feature cell's block, row-major

    def _blocks(self, w: dict, change: dict) -> np.ndarray:
        t = (w["texture"] * change["texture"]).reshape(len(self.names) - 3, -1).sum(axis=1)
        return np.r_[w["shape"] @ change["shape"], w["colour"] @ change["colour"], t.sum(), t]

    def _regions(self, w: dict, change: dict) -> np.ndarray:
        per_cell = (w["texture"] * change["texture"]).reshape(len(self.names) - 3, -1).sum(axis=0)
        return np.bincount(self._region, per_cell, minlength=self.REGIONS ** 2)

    def _fold(self, fold: int) -> tuple[dict, np.ndarray, np.ndarray]:
        """Fold ``fold``'s feature weights and the groups' difference (old - young) by block and by region."""
        if fold not in self._folds:
            r = self.reader
            w = r.proxy.feature_weights(fold)
            diff = {p: r.mean_old[p] - r.mean_young[p] for p in w}
            self._folds[fold] = w, self._blocks(w, diff), self._regions(w, diff)
        return self._folds[fold]

    def add(self, direction: str, k: int, out_feats: dict, sign: int) -> None:
        r = self.reader
        w, diff, diff_regions = self._fold(r.proxy.fold_of[k])
        change = {p: out_feats[p] - r.feats[k][p] for p in w}
        g, t = self.sums.get(direction, (0.0, 0.0))
        self.sums[direction] = (g + self._blocks(w, change), t + sign * diff)
        g, t = self.region_sums.get(direction, (0.0, 0.0))
        self.region_sums[direction] = (g + self._regions(w, change), t + sign * diff_regions)

    def _print_map(self, title: str, values: np.ndarray, fmt: str) -> None:
        print(title)
        for row in values.reshape(self.REGIONS, self.REGIONS):
            print("  " + " ".join(" " * 6 if not np.isfinite(v) else format(v, fmt).rjust(6) for v in row))

    def print_prototypes(self, young: Face, old: Face) -> None:
        """The textured prototypes' difference, part by part and band by band, as a fraction of the members'
        (every fold's model, summed): a relative transform's targets come from it. Then each prototype's
        texture excess over its members' mean features, by region (log age x 1000, every fold's model
        averaged)."""
        py, po = self.reader.describe(young), self.reader.describe(old)
        got = want = 0.0
        for fold in self.reader.folds:
            w, diff, _ = self._fold(fold)
            got = got + self._blocks(w, {p: po[p] - py[p] for p in w})
            want = want + diff
        print("the textured prototypes' difference as a fraction of their members', by the model")
        table([(name, f"{g / t:.2f}") for name, g, t in zip(self.names, got, want)], ("part", "prototypes / members"))
        present = np.bincount(self._region, minlength=self.REGIONS ** 2) > 0
        for name, feats, members in (("young", py, self.reader.mean_young), ("old", po, self.reader.mean_old)):
            excess = np.mean([self._regions(self._fold(f)[0], {p: feats[p] - members[p] for p in feats})
                              for f in self.reader.folds], axis=0)
            self._print_map(f"textured {name} prototype's texture excess over its members, log age x 1000 by region "
                            f"(top row = forehead; total {1000 * excess.sum():+.1f})",
                            np.where(present, 1000 * excess, np.nan), "+.1f")

    def print(self, label: str) -> None:
        rows = [(name, *(f"{self.sums[d][0][i] / self.sums[d][1][i]:.2f}" for d in self.sums),
                 f"{self.sums['ageing'][1][i] / self.sums['ageing'][1][:3].sum():.2f}")
                for i, name in enumerate(self.names)]
        print(f"{label}: what each part delivers, by the model")
        table(rows, ("part", *self.sums, "share of the difference"))
        for d, (g, t) in self.region_sums.items():
            with np.errstate(invalid="ignore", divide="ignore"):
                self._print_map(f"{label}, {d}: texture delivered by region (top row = forehead)",
                                np.where(t != 0, g / t, np.nan), ".2f")
        g, t = self.region_sums["ageing"]
        with np.errstate(invalid="ignore", divide="ignore"):
            self._print_map(f"{label}: each region's share of the texture difference, %",
                            np.where(t != 0, 100 * t / t.sum(), np.nan), ".0f")


def null_offset(faces, ids, a, young, reads) -> None:
    """A transform that should change nothing on average: subjects aged 23-34 taken from one half of the
    young group's prototype to the other and back, the two results averaged. Whatever age it adds is an
    offset of the machinery itself, added to ageing and taken from rejuvenation."""
    halves = [average([faces[k] for k in young[0::2]], texture=True),
              average([faces[k] for k in young[1::2]], texture=True)]
    subjects = [k for k, i in enumerate(ids) if 23 <= a[i] <= 34]
    rows = []
    for label, kw in (("shape + colour + texture", {}), ("texture only", dict(shape=0, colour=0)),
                      ("shape + texture", dict(colour=0)), ("colour + texture", dict(shape=0)),
                      ("shape + colour (--texture 0)", dict(texture=0))):
        d = {r.name: [] for r in reads}
        for k in subjects:
            s = faces[k].loaded()
            there = transform(s, halves[0], halves[1], **kw)
            back = transform(s, halves[1], halves[0], **kw)
            for r in reads:
                d[r.name].append((r.proxy.predict(k, r.describe(there)) + r.proxy.predict(k, r.describe(back))) / 2
                                 - r.proxy.predict(k, r.feats[k]))
        rows.append((label, *(f"{np.mean(v):+.2f} ± {np.std(v, ddof=1) / np.sqrt(len(v)):.2f}" for v in d.values())))
    print(f"null transforms of {len(subjects)} subjects aged 23-34 between the halves of the young group:")
    table(rows, ("steps", *(f"age offset, {r.name} (y)" for r in reads)))


if __name__ == "__main__":
    main()
