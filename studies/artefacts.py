"""Artefacts at the head's edge: what a researcher sees at full size before publishing stimuli unmasked.

    python -m studies.artefacts [--subjects N] [--no-regions] [--crops DIR] [--docs]

Transforms every London member of the young (<= 22 y) and older (>= 35 y)
groups by the other group's textured prototype (shape = colour = texture = 1,
the defaults a lab uses), plus a bald (021) and a long-haired face (013) both
ways, and measures on each output:

- **backdrop**: the change on the subject's own *plain backdrop* within 0.5
  inter-pupil distances (IPD) of the template's hull, where the halo around
  the hair lies. Plain backdrop: the colour of a smooth backdrop fitted far
  from the head (a quadratic per channel) within 8 grey levels, with no edge
  (:func:`plain_backdrop`), both in the subject and in the subject warped into
  the new shape alone (so a pixel the head moves over does not count). Mean
  absolute change (grey levels, mean of R, G, B) and the share of those pixels
  moved by more than 8.
- **beyond**: the mean change beyond 0.3 IPD of the hull (every pixel).
- **edges**: colour overshoot along the ears and the neck's sides: the 99th
  percentile of the chroma change ``|(da*, db*)|`` (CIE Lab; a hue shift or a
  saturation change, each shows) in bands 0.05 IPD either side of those
  outlines, divided by the same percentile on the skin of the face proper
  (deeper than 0.2 IPD, 0.1 IPD from the eyes, brows and lips); and the share
  of the bands' pixels beyond that percentile (1 % if the edges change as the
  skin does). Measured against the subject warped into the new shape alone,
  so only the colour and texture steps count.
- **streaks**: the same ratio for the narrow part of the chroma change (the
  change minus its Gaussian mean over 0.05 IPD): a smooth change of an ear's
  colour is the prototypes' difference, a line along its edge is an artefact.

Model-driven transforms are measured the same way by :mod:`studies.model_along`, with a test for
ripples (:func:`new_structure`).

``--crops DIR``: full-size crops (hair edge, ear, neck) of the bald and the
long-haired face, before and after, for the docs.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import cv2
import numpy as np

from facetex.types.face import Face
from facetex.io.faces import read_face
from facetex.types.layout import face_scale
from facetex.geometry.masks import distance_to_zero
from facetex.synthesis.transform import transform

from .common import DATA, Report, textured_prototypes

#: Grey levels (of 255) within which a pixel has the backdrop's colour, and the edge limit (per pixel).
BACKDROP_TOLERANCE = 8
EDGE_LIMIT = 0.04
BALD, LONG_HAIR = "021", "013"


def _hull_distance(points: np.ndarray, size) -> np.ndarray:
    """Distance (px) from each pixel to the convex hull of ``points``; 0 inside."""
    hull = cv2.convexHull(np.asarray(points, np.float32)).astype(np.int32)
    inside = np.zeros(size, np.uint8)
    cv2.fillConvexPoly(inside, hull, 1)
    return distance_to_zero(1 - inside)


def backdrop_model(image: np.ndarray, points: np.ndarray, unit: float) -> np.ndarray:
    """A smooth backdrop ``(h, w, 3)``: a quadratic surface per channel, fitted robustly to the pixels
    more than 0.8 IPD from the template's hull and above the bottom of the template."""
    h, w = image.shape[:2]
    far = _hull_distance(points, (h, w)) > 0.8 * unit
    far[int(points[:, 1].max() - 0.2 * unit):] = False  # above the shoulders
    ys, xs = np.nonzero(far[::4, ::4])
    ys, xs = ys * 4, xs * 4

    def basis(x, y):
        x, y = x / w, y / h
        return np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=-1)

    X, Y = basis(xs.astype(float), ys.astype(float)), image[ys, xs].astype(np.float64)
    keep = np.ones(len(xs), bool)
    for _ in range(3):  # drop what is not backdrop (a shoulder, a stray hair) and fit again
        coef, *_ = np.linalg.lstsq(X[keep], Y[keep], rcond=None)
        r = np.abs(Y - X @ coef).max(axis=1)
        keep = r < max(3 * 1.48 * np.median(r[keep]), 0.01)
    gy, gx = np.mgrid[0:h, 0:w].astype(float)
    return (basis(gx, gy) @ coef).astype(np.float32)


def plain_backdrop(image: np.ndarray, model: np.ndarray) -> np.ndarray:
    """Pixels of the backdrop's colour (within :data:`BACKDROP_TOLERANCE`) and without an edge."""
    dev = np.abs(image[:, :, :3] - model).max(axis=2)
    lum = cv2.GaussianBlur(image[:, :, :3].mean(axis=2), (0, 0), 1.5)
    edge = np.hypot(cv2.Sobel(lum, cv2.CV_32F, 1, 0), cv2.Sobel(lum, cv2.CV_32F, 0, 1))
    return (dev < BACKDROP_TOLERANCE / 255) & (edge < EDGE_LIMIT)


def _lab_ab(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.clip(image[:, :, :3], 0, 1).astype(np.float32), cv2.COLOR_RGB2Lab)[:, :, 1:]


def _band(points: np.ndarray, chains, size, width: float) -> np.ndarray:
    mask = np.zeros(size, np.uint8)
    for chain in chains:
        cv2.polylines(mask, [np.rint(points[list(chain)]).astype(np.int32)], False, 1, 1)
    return distance_to_zero(1 - mask) <= width


def measure(subject: Face, output: Face, shape_only: Face) -> dict:
    """The artefact figures of one transform (see the module notes)."""
    img, out, moved = subject.pixels()[:, :, :3], np.clip(output.image[:, :, :3], 0, 1), shape_only.image[:, :, :3]
    unit = face_scale(subject.points, subject.layout)
    dist = _hull_distance(subject.points, subject.size)
    model = backdrop_model(img, subject.points, unit)
    plain = plain_backdrop(img, model) & plain_backdrop(moved, model)
    plain = cv2.erode(plain.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    near = plain & (dist <= 0.5 * unit)
    change = np.abs(out - img).mean(axis=2) * 255
    # Edges: ears and the neck's sides, in the new shape; against the shape-only result.
    lay, pts = subject.layout, output.points
    chains = [o + o[:1] for o in lay.masks.get("ears", ())]
    neck = lay.masks.get("neck", ())
    face = lay.masks.get("face", ())
    if neck and face:  # the neck outline's points that are not on the face outline: its sides and base
        on_face = set(face[0])
        chains.append([i for i in neck[0] if i not in on_face])
    dab = np.hypot(*np.moveaxis(_lab_ab(out) - _lab_ab(moved), 2, 0))
    band = _band(pts, chains, subject.size, 0.05 * unit)
    skin = np.zeros(subject.size, np.uint8)  # the face proper's skin: deep inside, away from the features
    cv2.fillPoly(skin, [np.rint(pts[list(o)]).astype(np.int32) for o in face], 1)
    skin = cv2.distanceTransform(skin, cv2.DIST_L2, 3) > 0.2 * unit
    features = np.zeros(subject.size, np.uint8)
    cv2.fillPoly(features, [np.rint(pts[list(o)]).astype(np.int32)
                            for n in ("eyes", "brows", "lips") for o in lay.masks.get(n, ())], 1)
    skin &= distance_to_zero(1 - features) > 0.1 * unit
    limit = max(float(np.percentile(dab[skin], 99)), 1.0)
    # Streaks: the narrow part of the chroma change (minus its local mean over 0.05 IPD).
    ab = _lab_ab(out) - _lab_ab(moved)
    narrow = np.hypot(*np.moveaxis(ab - cv2.GaussianBlur(ab, (0, 0), 0.05 * unit), 2, 0))
    narrow_limit = max(float(np.percentile(narrow[skin], 99)), 0.5)
    return {"backdrop": float(change[near].mean()), "over8": float((change[near] > 8).mean()),
            "pixels": int(near.sum()), "beyond": float(change[dist > 0.3 * unit].mean()),
            "edges": float(np.percentile(dab[band], 99) / limit), "edge_share": float((dab[band] > limit).mean()),
            "streaks": float(np.percentile(narrow[band], 99) / narrow_limit)}


def new_structure(subject: Face, output: Face, shape_only: Face, levels=(1, 2), width: float = 8.0) -> float:
    """How much of a change inside the face is new structure rather than the reference's own, rescaled.

    Parameters
    ----------
    subject, output, shape_only : Face
        The subject, a transform's output and the same transform with colour and texture amounts 0
        (what the output was changed from, in its shape); the layout's ``face`` mask outlines the face.
    levels : sequence of int
        The pyramid levels (subbands of both orientations) measured; 1 and 2 hold 2-8 px detail.
    width : float
        Gaussian width (full-resolution pixels) over which a gain counts as smooth.

    Returns
    -------
    float
        ``sum (w_c - g w_r)^2 / sum w_c^2`` inside the face (7 px in from its outline),
        where ``w_c`` are the change's subbands, ``w_r`` the reference's and ``g`` their local
        least-squares gain smoothed over ``width``: 0 when the change is the reference's own detail
        turned up or down (a texture change as eq. 9 makes it), near 1 for detail from elsewhere
        (ripples, another face's wrinkles).
    """
    from facetex.texture import wavelet
    from facetex.texture.magnitudes import luminance

    reference, output, points = shape_only.image[:, :, :3], output.image[:, :, :3], output.points
    inside = np.zeros(reference.shape[:2], np.uint8)
    cv2.fillPoly(inside, [np.rint(points[list(o)]).astype(np.int32) for o in subject.layout.masks["face"]], 1)
    inside = cv2.erode(inside, np.ones((15, 15), np.uint8))
    x, y, w, h = cv2.boundingRect(inside)
    ref = luminance(reference)[y:y + h, x:x + w]
    change = luminance(np.clip(output, 0, 1))[y:y + h, x:x + w] - ref
    depth = max(levels) + 1
    pc, pr = wavelet.build(change, depth), wavelet.build(ref, depth)
    m = inside[y:y + h, x:x + w].astype(np.float32)
    num = den = 0.0
    for k in levels:
        mk = cv2.resize(m, pc.bands[k][0].shape[::-1], interpolation=cv2.INTER_AREA) > 0.99
        s = width / 2 ** k
        for bc, br in zip(pc.bands[k], pr.bands[k]):
            g = cv2.GaussianBlur(bc * br, (0, 0), s) / np.maximum(cv2.GaussianBlur(br * br, (0, 0), s), 1e-10)
            r = bc - g * br
            num += float((r * r)[mk].sum())
            den += float((bc * bc)[mk].sum())
    return num / max(den, 1e-12)


def run(pairs, subjects, regions: bool = True) -> list[dict]:
    rows = []
    for label, src, dst, names in pairs:
        for name in names:
            s = read_face(DATA / f"{name}_03.jpg", load=True)
            out = transform(s, src, dst, regions=regions)
            moved = transform(s, src, dst, colour=0, texture=0)
            rows.append(dict(measure(s, out, moved), direction=label, face=name))
    return rows


#: The page's introduction: what is measured (the module notes, without the usage line).
ABOUT = __doc__.split("\n\n", 2)[2].split("``--crops DIR``")[0]


def summary(rows: list[dict], title: str, report) -> None:
    report.text(title)
    out = []
    for direction in dict.fromkeys(r["direction"] for r in rows):
        rs = [r for r in rows if r["direction"] == direction]
        pick = lambda k: [r[k] for r in rs]  # noqa: E731
        out.append((direction, len(rs), f"{statistics.mean(pick('backdrop')):.2f}",
                    f"{max(pick('backdrop')):.2f}", f"{100 * statistics.mean(pick('over8')):.1f} %",
                    f"{max(pick('beyond')):.2f}", f"{statistics.median(pick('edges')):.2f}",
                    f"{max(pick('edges')):.2f}", f"{100 * statistics.mean(pick('edge_share')):.1f} %",
                    f"{statistics.median(pick('streaks')):.2f}", f"{max(pick('streaks')):.2f}"))
    report.table(out, ("transform", "faces", "backdrop mean", "worst face", "> 8 levels", "beyond 0.3 IPD (worst)",
                       "edges (median)", "edges (worst)", "edge pixels over", "streaks (median)", "streaks (worst)"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--subjects", type=int, default=0, help="only the first N of each group (default all)")
    ap.add_argument("--no-regions", action="store_true", help="also measure the transform without regions")
    ap.add_argument("--crops", type=Path, help="write before/after crops of the bald and long-haired faces here")
    ap.add_argument("--docs", action="store_true", help="also write the docs' validation page")
    args = ap.parse_args()
    report = Report("artefacts", "Artefacts at the head's edge", ABOUT)
    young, old, young_ids, old_ids = textured_prototypes()
    if args.subjects:
        young_ids, old_ids = young_ids[:args.subjects], old_ids[:args.subjects]
    pairs = [("ageing", young, old, young_ids), ("rejuvenation", old, young, old_ids),
             ("bald / long hair, ageing", young, old, [BALD, LONG_HAIR]),
             ("bald / long hair, rejuvenation", old, young, [BALD, LONG_HAIR])]
    settings = [("regions (default)", True)] + [("no regions", False)] * args.no_regions
    for title, regions in settings:
        summary(run(pairs, None, regions), f"\n{title}:", report)
    if args.crops:
        write_crops(args.crops, young, old)
    if args.docs:
        report.write()


def write_crops(folder: Path, young: Face, old: Face) -> None:
    """Full-size crops of the hair edge, an ear and the neck, before/after, with and without regions."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, src, dst, label in ((BALD, old, young, "younger"), (LONG_HAIR, young, old, "older")):
        s = read_face(DATA / f"{name}_03.jpg", load=True)
        outs = [s.pixels(), transform(s, src, dst, regions=False).image, transform(s, src, dst).image]
        unit = face_scale(s.points, s.layout)
        lay = s.layout
        ear = s.points[list(lay.masks["ears"][0])].mean(axis=0)
        top = s.points[list(lay.masks["head"][0])]
        top = top[np.argmin(top[:, 1])]
        neck = s.points[list(lay.masks["neck"][0])].mean(axis=0)
        for part, c in (("hair_edge", top + [0, 0.5 * unit]), ("ear", ear), ("neck", neck)):
            half = int(0.6 * unit)
            x0, y0 = np.clip(np.rint(c).astype(int) - half, 0, None)
            tiles = [np.clip(o[y0:y0 + 2 * half, x0:x0 + 2 * half], 0, 1) for o in outs]
            sheet = np.hstack([np.pad(t, ((0, 0), (0, 6), (0, 0)), constant_values=1.0) for t in tiles])
            cv2.imwrite(str(folder / f"{label}_{name}_{part}.png"),
                        cv2.cvtColor((sheet * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR))
    print(f"crops (original | without regions | with regions) in {folder}")


if __name__ == "__main__":
    main()
