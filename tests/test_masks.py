"""Masks whose regions meet: smoothed outlines share their boundary, keep their corners, cover their polygons."""

from __future__ import annotations

import numpy as np
import pytest

from facetex.geometry.masks import outlines_alpha, smooth_outlines


def test_two_regions_sharing_a_boundary_trace_the_same_curve_along_it():
    # A disc (the face) and a region below it (the neck) that shares the disc's lower arc (points 2-6):
    # alone, the disc's outline runs smoothly through the ends of the arc and the neck's turns there,
    # so the two would bow the arc differently and leave slivers between them.
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    disc = np.c_[100 + 50 * np.cos(t), 90 + 50 * np.sin(t)]
    pts = np.vstack([disc, [[70, 190], [130, 190]]])
    face, neck = tuple(range(12)), (2, 3, 4, 5, 6, 12, 13)[::-1]
    a, b = smooth_outlines(pts, [face, neck], samples=8)
    shared = lambda x, y: int(sum(np.hypot(*(y - q).T).min() < 1e-9 for q in x))  # noqa: E731
    assert shared(a, b) >= 4 * 8  # every sample of the four shared segments, in both curves
    alone = [smooth_outlines(pts, [o], samples=8)[0] for o in (face, neck)]
    assert shared(*alone) <= 3 * 8  # smoothed apart, the arc's end segments bow differently


def test_a_corner_stays_a_corner():
    # An octagon turns 45 degrees at each point: smoothed, it bulges out to a disc; with its points named
    # as corners (as a layout names the neck's base), it stays the octagon.
    import cv2

    t = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    octagon = np.c_[50 + 35 * np.cos(t), 50 + 35 * np.sin(t)]
    polygon = np.zeros((100, 100), np.uint8)
    cv2.fillPoly(polygon, [np.rint(octagon * 16).astype(np.int32)], 1, shift=4)
    rounded = outlines_alpha(octagon, [tuple(range(8))], (100, 100)) > 0
    kept = outlines_alpha(octagon, [tuple(range(8))], (100, 100), corners=range(8)) > 0
    assert rounded.sum() > polygon.sum() + 100
    assert np.array_equal(kept, polygon > 0)


@pytest.mark.data
def test_no_fill_inside_the_named_regions_on_any_london_face(london):
    """The default face, neck and ears mask keeps every pixel of those regions' polygons, on every face."""
    import cv2

    from facetex.io.faces import read_face
    from facetex.geometry.masks import mask

    paths = sorted(london.glob("*_03.jpg"))
    assert len(paths) == 102
    worst = 0
    for p in paths:
        face = read_face(p)
        h, w = face.size
        polys = np.zeros((h, w), np.uint8)
        for o in face.layout.mask_outlines(("face", "neck", "ears")):
            cv2.fillPoly(polys, [np.rint(face.points[list(o)] * 16).astype(np.int32)], 1, shift=4)
        small = face.evolve(image=np.zeros((h, w, 3), np.float32))  # only the mask matters: black in, white fill
        out = mask(small, fill="white")
        filled = out.image.min(axis=2) > 0.5
        worst = max(worst, int((filled & (polys > 0)).sum()))
    assert worst == 0, worst
