"""Model-driven transforms on held-out faces: does ``--along face_age=+10`` make a face 10 years older, cleanly?

    python -m studies.model_along [--amount 10] [--subjects N]

The model is built on one half of the London set (every other face, with
their ages and sexes) and applied to the other half's aged faces. Each output
is read before and after by two age instruments trained on the model's half
only: the model's own predictor, re-measured on the full-resolution output,
and the independent age proxy of :mod:`studies.instruments` (ridge on its own
log-magnitude, Lab and luminance-pattern features, sharing no code path with
the transform). Both engines are run side by side:

- *rendered pair* (facetex <= 0.1): two faces rendered from the model at its
  448 px resolution, the subject transformed by their difference;
- *subject's frame* (now, :meth:`facetex.stats.model.FaceModel.transform`): the
  model's change itself, warped into the subject's new shape and applied at
  its resolution.

For each: the mean change (years) and its SD, the identity distance, the
artefact figures of :mod:`studies.artefacts` (backdrop change near the head,
edge colour, streaks) and the change's *new structure*: the share of its
energy in the pyramid's levels 1 and 2 (2-8 px) that a smooth gain on the
subject's own subbands does not explain (:func:`facetex.texture.magnitudes.new_structure`):
ripples and smears printed from elsewhere are new structure, an older skin of
the subject's own is not.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np


from .common import DATA, ages, table
from facetex.io.faces import read_face
from facetex.stats.model import build, read_covariates
from facetex.synthesis.transform import transform


def split() -> tuple[list[str], list[str]]:
    ids = sorted(p.stem.split("_")[0] for p in DATA.glob("*_03.tem"))
    return [i for k, i in enumerate(ids) if k % 5 != 4], [i for k, i in enumerate(ids) if k % 5 == 4]


def main() -> None:
    from . import instruments
    from .artefacts import measure, new_structure

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--amount", type=float, default=10.0)
    ap.add_argument("--subjects", type=int, default=0, help="only the first N held-out faces (default all)")
    args = ap.parse_args()
    age = ages()
    ids = sorted(p.stem.split("_")[0] for p in DATA.glob("*_03.tem"))
    train, test = ids[0::2], [i for i in ids[1::2] if i in age]
    if args.subjects:
        test = test[:args.subjects]
    faces = {i: read_face(DATA / f"{i}_03.jpg") for i in ids}
    model = build([faces[i] for i in train])
    model.covariates, model.levels, _ = read_covariates(DATA / "london_info.csv", model.names, "face_id")
    model.fit_direction("face_age")
    aged = [i for i in train if i in age]
    frame = instruments.Frame([faces[i] for i in aged])
    proxy = instruments.AgeProxy(np.stack([instruments.age_features(frame, faces[i]) for i in aged]),
                                 np.array([age[i] for i in aged], float))
    ident = instruments.IdentityProxy([instruments.identity_features(frame, faces[i]) for i in aged])

    def proxy_age(face) -> float:
        x = np.atleast_2d(instruments.age_features(frame, face))
        return float(np.mean([m.predict(x)[0] for m in proxy.models]))

    engines = {
        "rendered pair (before)": lambda s, amount, **kw: transform(
            s, *model.direction_pair("face_age", amount, "perceived"), **kw),
        "subject's frame (now)": lambda s, amount, **kw: model.transform(s, "face_age", amount, step=steps[
            (s.name, amount)], **kw),
    }
    steps = {}  # the calibrated step of each subject, so its shape-only reference moves the same way
    rows, clean = [], []
    for name, engine in engines.items():
        for amount in (args.amount, -args.amount):
            d_model, d_proxy, d_id, art, ripple = [], [], [], [], []
            for i in test:
                s = faces[i].loaded()
                steps[s.name, amount] = model.step(s, "face_age", amount)
                out = engine(s, amount)
                moved = engine(s, amount, colour=0, texture=0)
                d_model.append(model.measure("face_age", out) - model.measure("face_age", s))
                d_proxy.append(proxy_age(out) - proxy_age(s))
                d_id.append(ident.distance(instruments.identity_features(frame, out),
                                           instruments.identity_features(frame, s)))
                art.append(measure(s, out, moved))
                ripple.append(new_structure(s, out, moved))
            for who, d in (("model's predictor", d_model), ("independent age proxy", d_proxy)):
                rows.append((name, f"{amount:+g}", who, f"{statistics.mean(d):+.2f}", f"{statistics.stdev(d):.2f}",
                             f"{statistics.mean(d_id):.3f}"))
            pick = lambda k: [a[k] for a in art]  # noqa: E731
            clean.append((name, f"{amount:+g}", f"{statistics.mean(pick('backdrop')):.2f}",
                          f"{100 * statistics.mean(pick('over8')):.1f} %", f"{statistics.median(pick('edges')):.2f}",
                          f"{statistics.median(pick('streaks')):.2f}", f"{statistics.median(ripple):.2f}",
                          f"{max(ripple):.2f}"))
    print(f"--along face_age=AMOUNT on the {len(test)} aged faces of one half of the London set (model and "
          f"instruments: the other half, {len(train)} faces); identity distance between different people: "
          f"{ident.between_people():.2f}")
    table(rows, ("engine", "asked (y)", "age estimated by", "mean change (y)", "SD (y)", "identity distance"))
    print()
    table(clean, ("engine", "asked (y)", "backdrop (grey levels)", "> 8 levels", "edges (median)",
                  "streaks (median)", "new structure (median)", "new structure (worst)"))


if __name__ == "__main__":
    main()
