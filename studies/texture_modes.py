"""Measure the texture-transform modes on London faces, side by side.

    python -m studies.texture_modes [--subjects 12]

Textured prototypes: young (age <= 22) and old (age >= 35). Subjects: faces
aged 23-34, in neither prototype. Each is aged young -> old with shape = colour
= 1 and texture = 1, in every mode. Per mode, inside the face at the three
finest levels (luminance):

- progress: log(sigma_result / sigma_subject) / log(sigma_old / sigma_young),
  sigma_subject being the subject's own (measured in its image and carried
  into the new shape by its warp), the two prototypes' likewise: 1 = exactly
  the group difference;
- to old: sigma_result / sigma of the old prototype in the same shape;
- identity: correlation of the result's smoothed-magnitude map with the
  subject's own (carried into the new shape): how much of its own texture
  pattern (pores, freckles, moles) survives;
- reached / target: the result's mean magnitude over the mode's own target
  (additive: subject + old - young; relative: subject x old / young;
  absolute: old), how far the passes get.

Progress is a log ratio, the scale ``relative`` moves in: ``additive`` adds
the same difference in magnitude, which is less in log for a subject whose
magnitudes exceed the young prototype's.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np


from .common import ages, DATA, table
from facetex.io.faces import read_face
from facetex.types.options import MODES
from facetex.synthesis.prototype import average
from facetex.texture.magnitudes import face_mask, luminance, mean_in_mask, smoothed_magnitudes, warped_magnitudes
from facetex.synthesis.transform import transform
from facetex.geometry.warp import Mesh


def carried(base, face):
    """``face``'s own smoothed magnitudes carried into ``base``'s shape, as transforms measure them."""
    mesh = Mesh(base.template.points, base.image.shape[:2])
    mapx, mapy = mesh.maps(mesh.source_vertices(face.points))
    return warped_magnitudes(smoothed_magnitudes(luminance(face.pixels()), 5), mapx, mapy)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=12)
    args = ap.parse_args()
    a = ages()
    pick = lambda f: [read_face(DATA / f"{i}_03.jpg") for i in sorted(a) if f(a[i])]
    young = average(pick(lambda x: x <= 22), texture=True)
    old = average(pick(lambda x: x >= 35), texture=True)
    subjects = pick(lambda x: 23 <= x <= 34)[: args.subjects]
    rows = {m: [] for m in MODES}
    for s in subjects:
        base = transform(s, young, old, texture=0)
        mask = (face_mask(base.template, base.image.shape[:2], base.layout) > 0.99).astype(np.float32)
        sig = lambda img: smoothed_magnitudes(luminance(img), 5)
        before = carried(base, s)
        inside = [cv2.resize(mask, before[k][0].shape[::-1], interpolation=cv2.INTER_AREA) > 0.99 for k in range(3)]
        m_before = mean_in_mask(before, mask)[:3]
        m_old, m_young = mean_in_mask(carried(base, old), mask)[:3], mean_in_mask(carried(base, young), mask)[:3]
        for mode in rows:
            res = transform(s, young, old, texture=1.0, texture_mode=mode)
            after = sig(res.image)
            m_after = mean_in_mask(after, mask)[:3]
            progress = np.log(m_after / m_before) / np.log(m_old / m_young)
            corr = np.mean([np.corrcoef(after[k][o][inside[k]], before[k][o][inside[k]])[0, 1]
                            for k in range(3) for o in range(2)])
            target = {"absolute": m_old, "relative": m_before * m_old / m_young,
                      "additive": m_before + m_old - m_young}[mode]
            rows[mode].append((progress.mean(), (m_after / m_old).mean(), corr, (m_after / target).mean()))
    out = []
    for mode, r in rows.items():
        r = np.array(r)
        out.append((mode, f"{r[:, 0].mean():.2f} ± {r[:, 0].std():.2f}", f"{r[:, 1].mean():.2f} ± {r[:, 1].std():.2f}",
                    f"{r[:, 2].mean():.2f}", f"{r[:, 3].mean():.3f}"))
    print(f"{len(subjects)} subjects aged 23-34, young (<=22) -> old (>=35), texture amount 1, 3 finest levels:")
    table(out, ("mode", "progress (1 = group diff.)", "sigma / old prototype", "identity corr.", "reached / target"))


if __name__ == "__main__":
    main()
