"""Model-driven transforms on held-out faces: does ``--along face_age=+10`` make a face 10 years older?

    python benchmarks/model_along.py [--amount 10]

The model is built on the 82 training faces of the fixed London split (every
fifth face held out, as in ``bench_asm.py``), with their ages; each of the 20
held-out faces is transformed along the age direction, and its age is
estimated before and after by two predictors trained on the 82 only:

- the model's own predictor (ridge on all parts' scores), re-measured on the
  transformed full-resolution image;
- the independent age proxy of ``instruments.py`` (ridge on its own
  log-magnitude, Lab and luminance-pattern features), which shares no code
  path with the model's rendering.

Both directions of the step are reported (``perceived``, the default, and
``physical``), with the identity distance to the subject, and the cosine
between the texture direction and the old-minus-young prototype difference.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common import DATA, ages, table  # noqa: E402
from facetex.face import read_face  # noqa: E402
from facetex.model import build  # noqa: E402
from facetex.transform import transform  # noqa: E402


def split() -> tuple[list[str], list[str]]:
    ids = sorted(p.stem.split("_")[0] for p in DATA.glob("*_03.tem"))
    return [i for k, i in enumerate(ids) if k % 5 != 4], [i for k, i in enumerate(ids) if k % 5 == 4]


def main() -> None:
    import instruments

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--amount", type=float, default=10.0)
    args = ap.parse_args()
    age = ages()
    train, test = split()
    train = [i for i in train if i in age]
    test = [i for i in test if i in age]
    faces = {i: read_face(DATA / f"{i}_03.jpg") for i in train + test}
    model = build([faces[i] for i in train])
    model.covariates = {"face_age": np.array([float(age[i]) for i in train])}
    model.fit_direction("face_age")
    frame = instruments.Frame([faces[i] for i in train])
    proxy = instruments.AgeProxy(np.stack([instruments.age_features(frame, faces[i]) for i in train]),
                                 np.array([age[i] for i in train], float))
    proxy_all = proxy.models  # trained on folds of the 82; average their predictions
    ident = instruments.IdentityProxy([instruments.identity_features(frame, faces[i]) for i in train])

    def model_age(face) -> float:
        return model.measure("face_age", face)

    def proxy_age(face) -> float:
        x = np.atleast_2d(instruments.age_features(frame, face))
        return float(np.mean([m.predict(x)[0] for m in proxy_all]))

    rows = []
    for mode in ("perceived", "physical"):
        src, dst = model.direction_pair("face_age", args.amount, mode)
        print(f"{mode}: the rendered pair reads {model_age(dst) - model_age(src):+.2f} y apart by the model's "
              f"predictor, {proxy_age(dst) - proxy_age(src):+.2f} y by the proxy")
        d_model, d_proxy, d_id = [], [], []
        for i in test:
            s = faces[i].loaded()
            out = transform(s, src, dst)
            d_model.append(model_age(out) - model_age(s))
            d_proxy.append(proxy_age(out) - proxy_age(s))
            d_id.append(ident.distance(instruments.identity_features(frame, out),
                                       instruments.identity_features(frame, s)))
        for name, d in (("model's predictor", d_model), ("independent age proxy", d_proxy)):
            rows.append((mode, name, f"{statistics.mean(d):+.2f}", f"{statistics.stdev(d):.2f}",
                         f"{statistics.mean(d_id):.3f}"))
    print(f"--along face_age={args.amount:+g} on the {len(test)} held-out London faces (model and predictors: "
          f"the other {len(train)}); identity distance between different people: {ident.between_people():.2f}")
    table(rows, ("step", "age estimated by", "mean change (y)", "SD (y)", "identity distance"))

    # The texture direction against the old-minus-young prototype difference (held-out halves would be
    # stricter; these are the 82 training faces' own prototypes).
    from facetex.prototype import average

    young = [faces[i] for i in train if age[i] <= 22]
    old = [faces[i] for i in train if age[i] >= 35]
    diff = (model.frame.features(average(old, texture=True))["texture"]
            - model.frame.features(average(young, texture=True))["texture"])
    d = model.direction("face_age", "texture")
    print(f"cosine(texture age direction, old - young textured prototypes): "
          f"{float(d @ diff / np.linalg.norm(d) / np.linalg.norm(diff)):.2f}")


if __name__ == "__main__":
    main()
