"""Automatic delineation benchmark: accuracy on the fixed London split, speed, model size.

    python benchmarks/bench_asm.py

Split: sorted face ids, index % 5 == 4 -> test (20 faces), the rest train
(82). Targets (2-core machine): mean NME <= 0.056 (stretch 0.045), no face
above 0.10; delineating one 1350 x 1350 face, detection included, <= 300 ms
(stretch 150 ms); training on 82 faces <= 60 s; model file <= 5 MB.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np


from common import DATA, table

import asm
from asm.evaluate import FAILURE_NME, evaluate, nme
from facetex.io.faces import read_face


def main() -> None:
    ids = sorted(p.stem.split("_")[0] for p in DATA.glob("*_03.tem"))
    test = [i for k, i in enumerate(ids) if k % 5 == 4]
    train = [i for k, i in enumerate(ids) if k % 5 != 4]
    faces = {i: read_face(DATA / f"{i}_03.jpg") for i in ids}
    rows = []
    for appearance in ("hog", "profile"):
        t0 = time.perf_counter()
        model = asm.train([faces[i] for i in train], settings=asm.Settings(appearance=appearance))
        train_s = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            model.save(Path(tmp) / "m.npz")
            size_mb = (Path(tmp) / "m.npz").stat().st_size / 1e6
        preds, times = {}, []
        for i in test:
            img = faces[i].pixels()
            t0 = time.perf_counter()
            preds[i] = asm.delineate(img, model).points
            times.append(time.perf_counter() - t0)
        rep = evaluate(preds, {i: faces[i].points for i in test}, model.layout)
        rows.append((appearance, f"{rep.mean:.4f}", f"{rep.per_face.max():.4f}", f"{rep.failure_rate:.0%}",
                     f"{1000 * statistics.median(times):.0f}", f"{train_s:.1f}", f"{size_mb:.2f}"))
        regions = "  ".join(f"{k} {v:.4f}" for k, v in rep.per_region.items())
        print(f"{appearance}: per region {regions}")
        lay = model.layout
        inner = sorted({i for k, v in lay.regions.items() if k != "outline" for i in v})
        key = []
        for i in test:  # the pupils and the mouth's leftmost and rightmost points (its corners)
            mouth = np.asarray(lay.regions["mouth"])
            xs = faces[i].points[mouth, 0]
            key.append([*lay.pupils, int(mouth[xs.argmin()]), int(mouth[xs.argmax()])])
        sub = {"all points": None, f"{len(inner)} inner-face points (not the outline)": inner}
        for name, idx in sub.items():
            e = [nme(preds[i], faces[i].points, lay.pupils, idx) for i in test]
            print(f"  {appearance}: {name}: NME {np.mean(e):.4f}")
        e = [nme(preds[i], faces[i].points, lay.pupils, k) for i, k in zip(test, key)]
        print(f"  {appearance}: pupils + mouth corners: NME {np.mean(e):.4f}")
        if appearance == "hog":
            robust = robustness(model, [faces[i] for i in test])
    print()
    table(rows, ("appearance", "mean NME", "max NME", "NME > 0.10", "ms / face", "train s (82)", "model MB"))
    print("\ntargets: all-point NME <= 0.036, inner-face NME <= 0.021, none > 0.10, <= 70 ms a face, "
          "train <= 60 s, model <= 5 MB")
    print("\nrobustness of the hog model on transformed test faces:")
    table(robust, ("variant", "mean NME", "max NME", "NME > 0.10", "ms / face"))


def robustness(model, test_faces) -> list[tuple]:
    rng = np.random.default_rng(0)
    out = []
    for kind in ("rotated +20", "rotated -20", "small (160 px face, 640 px frame)", "large (face fills frame)"):
        errors, times = [], []
        for face in test_faces:
            img, pts = face.pixels(), face.points
            h, w = img.shape[:2]
            if kind.startswith("rotated"):
                angle = 20.0 if "+" in kind else -20.0
                M = cv2.getRotationMatrix2D((w / 2 + rng.uniform(-100, 100), h / 2 + rng.uniform(-100, 100)), angle, 1)
                size = (w, h)
            elif kind.startswith("small"):
                M = np.array([[0.33, 0, rng.uniform(20, 200)], [0, 0.33, rng.uniform(20, 150)]])
                size = (640, 640)
            else:
                c = pts.mean(axis=0)
                M = np.array([[1.6, 0, w / 2 - 1.6 * c[0]], [0, 1.6, h / 2 - 1.6 * c[1]]])
                size = (w, h)
            moved = cv2.warpAffine(img, M, size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
            t0 = time.perf_counter()
            found = asm.delineate(moved, model).points
            times.append(time.perf_counter() - t0)
            errors.append(nme(found, pts @ M[:, :2].T + M[:, 2], model.layout.pupils))
        e = np.array(errors)
        out.append((kind, f"{e.mean():.4f}", f"{e.max():.4f}", f"{(e > FAILURE_NME).mean():.0%}",
                    f"{1000 * statistics.median(times):.0f}"))
    return out


if __name__ == "__main__":
    main()
