"""Perceived age and identity of transforms, for every texture option (the figures behind the defaults).

    python benchmarks/perceived_age.py [--modes relative,absolute,...] [--subjects N]

Textured prototypes of the London faces aged <= 22 and >= 35 (full
resolution); every young face is aged young -> old and every older face
rejuvenated, shape = colour = texture = 1. The age proxy (cross-validated
ridge on real faces: :mod:`instruments`) scores each output with the fold
model that did not see the subject; the figure is the predicted age change
divided by the same model's reading of the difference between the two
groups' mean features (a transform that moved every feature by exactly the
groups' difference would score 1), mean +- one standard error. Identity: the distance
(1 - correlation of standardised shape and shape-free appearance) between
output and subject, and how often the output's nearest real face is its
subject.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import DATA, ages, table  # noqa: E402
from instruments import AgeProxy, Frame, IdentityProxy, age_features, identity_features  # noqa: E402

from facetex.face import read_face  # noqa: E402
from facetex.options import TextureOptions  # noqa: E402
from facetex.parallel import imap  # noqa: E402
from facetex.prototype import average  # noqa: E402
from facetex.transform import transform  # noqa: E402

SETTINGS = {
    "untextured prototypes, shape + colour": dict(plain=True, texture=0),
    "textured, --texture 0": dict(texture=0),
    "textured, absolute (eq. 9)": dict(mode="absolute"),
    "textured, relative": dict(mode="relative"),
    "textured, relative, finest 3 levels": dict(mode="relative", levels=3),
    "textured, relative, finest 2 levels": dict(mode="relative", levels=2),
    "textured, absolute, finest 2 levels": dict(mode="absolute", levels=2),
    "textured, absolute, finest level": dict(mode="absolute", levels=1),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subjects", type=int, default=0, help="at most this many subjects per direction (0 = all)")
    ap.add_argument("--settings", default="", help="comma-separated subset of the settings' names")
    ap.add_argument("--null", action="store_true",
                    help="instead: the age offset of a null transform (between two halves of the young group)")
    args = ap.parse_args()
    a = ages()
    ids = sorted(a)
    faces = [read_face(DATA / f"{i}_03.jpg") for i in ids]
    t0 = time.perf_counter()
    frame = Frame(faces)
    feats = np.stack(list(imap(lambda f: age_features(frame, f), faces)))
    proxy = AgeProxy(feats, np.array([a[i] for i in ids]))
    r, mae, mae0 = proxy.accuracy()
    idents = list(imap(lambda f: identity_features(frame, f), faces))
    ident = IdentityProxy(idents)
    print(f"age proxy on {len(ids)} real faces (5-fold CV): r = {r:.2f}, MAE {mae:.1f} y "
          f"(predicting the mean: {mae0:.1f} y); identity distance between different people "
          f"{ident.between_people():.2f}  [{time.perf_counter() - t0:.0f} s]")

    young = [k for k, i in enumerate(ids) if a[i] <= 22]
    old = [k for k, i in enumerate(ids) if a[i] >= 35]
    held = proxy.held_out()
    # The intended change, read by the same model that reads the subject and its output: the age it gives
    # the old members' mean features minus the young members'. (The members' held-out readings differ by
    # less, 8.1 y, because a cross-validated prediction is pulled towards the mean; dividing by that gap
    # overstated every ratio by 1.7x.)
    mean_old, mean_young = feats[old].mean(axis=0), feats[young].mean(axis=0)
    gaps = np.array([proxy.predict(k, mean_old) - proxy.predict(k, mean_young) for k in range(len(ids))])
    print(f"groups: {len(young)} young, {len(old)} old; the age gap between the groups' mean features "
          f"reads {gaps.mean():.1f} y (held-out readings of the members: {held[old].mean() - held[young].mean():.1f} y; "
          f"true {np.mean([a[ids[k]] for k in old]) - np.mean([a[ids[k]] for k in young]):.1f} y)")
    protos = {}
    for textured in (False, True):
        for name, group in (("young", young), ("old", old)):
            protos[name, textured] = average([faces[k] for k in group], texture=textured)
    # The prototypes' own age deficit: the prototype against the mean of its members' features, both read
    # by every fold's model (averaged). Held-out readings of the members would not do: the models saw most
    # of the members, so they read a perfect prototype nearer the members' true ages than their held-out
    # readings (by 2.6 y for the young group, the other way for the old).
    every = lambda x: float(np.mean([m.predict(np.atleast_2d(x))[0] for m in proxy.models]))  # noqa: E731
    for (name, textured), p in protos.items():
        pred = every(age_features(frame, p))
        members = every(feats[young if name == "young" else old].mean(axis=0))
        print(f"prototype {name:5s} {'textured' if textured else 'plain   '}: predicted {pred:.1f} y, "
              f"members {members:.1f} y (deficit {members - pred:+.1f} y)")

    if args.null:
        null_offset(faces, ids, a, young, frame, feats, proxy)
        return
    chosen = [s for s in SETTINGS if not args.settings or any(k.strip() in s for k in args.settings.split(","))]
    rows = []
    for label in chosen:
        opt = dict(SETTINGS[label])
        plain = opt.pop("plain", False)
        texture = opt.pop("texture", 1.0)
        topt = TextureOptions(**opt) if opt else None
        src, dst = protos["young", not plain], protos["old", not plain]
        result = {}
        t1 = time.perf_counter()
        for direction, group, p1, p2 in (("ageing", young, src, dst), ("rejuvenation", old, dst, src)):
            subjects = group[: args.subjects or None]
            changes, dists, hits = [], [], 0
            for k in subjects:
                s = faces[k].loaded()
                out = transform(s, p1, p2, texture=texture, texture_options=topt)
                change = proxy.predict(k, age_features(frame, out)) - held[k]
                changes.append(change if direction == "ageing" else -change)
                f_out = identity_features(frame, out)
                dists.append(ident.distance(f_out, idents[k]))
                hits += ident.nearest(f_out) == k
            c = np.array(changes) / gaps[subjects]
            result[direction] = (c.mean(), c.std(ddof=1) / np.sqrt(len(c)), np.mean(dists), hits / len(subjects))
        ag, rj = result["ageing"], result["rejuvenation"]
        rows.append((label, f"{ag[0]:.2f} ± {ag[1]:.2f}", f"{rj[0]:.2f} ± {rj[1]:.2f}",
                     f"{(ag[2] + rj[2]) / 2:.2f}", f"{(ag[3] + rj[3]) / 2:.0%}",
                     f"{time.perf_counter() - t1:.0f}"))
        print(f"  {label}: done", file=sys.stderr)
    table(rows, ("settings", "ageing", "rejuvenation", "identity distance", "nearest = subject", "s"))


def null_offset(faces, ids, a, young, frame, feats, proxy) -> None:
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
        d = []
        for k in subjects:
            s = faces[k].loaded()
            there = transform(s, halves[0], halves[1], **kw)
            back = transform(s, halves[1], halves[0], **kw)
            d.append((proxy.predict(k, age_features(frame, there)) + proxy.predict(k, age_features(frame, back))) / 2
                     - proxy.predict(k, feats[k]))
        rows.append((label, f"{np.mean(d):+.2f} ± {np.std(d, ddof=1) / np.sqrt(len(d)):.2f}"))
    print(f"null transforms of {len(subjects)} subjects aged 23-34 between the halves of the young group:")
    table(rows, ("steps", "age offset (y)"))


if __name__ == "__main__":
    main()
