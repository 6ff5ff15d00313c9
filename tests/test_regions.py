"""Soft regions and the transform's difference by class, on synthetic heads whose matte is known exactly.

A synthetic head is a flat backdrop, a skin disc (the face, radius R_FACE) and,
if it has hair, a ring of hair around it out to R_HAIR; a bald head has skin
out to R_HAIR instead. Its template: the pupils, the face outline and the hair
contour as circles, in a layout whose masks say which is which.
"""

from __future__ import annotations

import numpy as np
import pytest

from facetex.types.face import Face
from facetex.types.layout import Layout
from facetex.types.template import Line, Template

SIZE = 240
CENTRE = np.array([120.0, 116.0])
R_FACE, R_HAIR = 46.0, 70.0
N_RING = 24
SKIN, HAIR, BACKDROP = (0.78, 0.58, 0.48), (0.16, 0.12, 0.10), (0.82, 0.82, 0.84)


def _layout() -> Layout:
    face = tuple(range(2, 2 + N_RING))
    head = tuple(range(2 + N_RING, 2 + 2 * N_RING))
    return Layout("synthetic_head", 2 + 2 * N_RING, lines=(Line(face, True), Line(head, True)), pupils=(0, 1),
                  masks={"face": (face,), "head": (head,)}, not_face=head)


LAYOUT = _layout()


def _points(scale: float = 1.0, shift=(0.0, 0.0)) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, N_RING, endpoint=False)
    ring = np.c_[np.cos(t), np.sin(t)]
    c = CENTRE + np.asarray(shift)
    pupils = c + scale * np.array([[-18.0, -8.0], [18.0, -8.0]])
    return np.vstack([pupils, c + scale * R_FACE * ring, c + scale * R_HAIR * ring])


def head(skin=SKIN, hair=HAIR, backdrop=BACKDROP, bald: bool = False, hair_radius: float = R_HAIR,
         seed: int = 0) -> Face:
    """A synthetic head (a little noise, so the colour models have a spread to fit)."""
    yy, xx = np.mgrid[0:SIZE, 0:SIZE].astype(np.float32)
    r = np.hypot(xx - CENTRE[0], yy - CENTRE[1])
    img = np.empty((SIZE, SIZE, 3), np.float32)
    img[:] = backdrop
    img[r <= hair_radius] = skin if bald else hair
    img[r <= R_FACE] = skin
    img += np.random.default_rng(seed).normal(0, 0.01, img.shape).astype(np.float32)
    return Face(Template(_points(), LAYOUT.lines), img, layout=LAYOUT)


def _zones():
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    r = np.hypot(xx - CENTRE[0], yy - CENTRE[1])
    return r < R_FACE - 4, (r > R_FACE + 4) & (r < R_HAIR - 4), r > R_HAIR + 4


def test_segment_finds_the_known_matte():
    from facetex.texture.regions import segment

    face = head()
    reg = segment(face.image, face.points, LAYOUT)
    m = reg.full(face.image)  # skin, hair at full resolution
    skin, ring, outside = _zones()
    assert m[skin, 0].min() > 0.95
    assert m[ring, 1].mean() > 0.95 and m[ring, 0].mean() < 0.05
    assert m[outside].sum(axis=1).max() < 0.05  # the backdrop is neither skin nor hair
    bald = segment(head(bald=True).image, face.points, LAYOUT).full(head(bald=True).image)
    assert bald[ring, 0].mean() > 0.95 and bald[ring, 1].mean() < 0.05  # a bald scalp is skin


def _delta(out, subject, zone):
    return (out.image - subject.image)[zone].mean(axis=0)


@pytest.mark.parametrize("bald", [False, True], ids=["haired subject", "bald subject"])
def test_each_region_changes_by_its_own_difference_and_the_backdrop_not_at_all(bald):
    from facetex.synthesis.transform import transform

    # The prototypes differ in skin, in hair and in backdrop (which must not reach the subject).
    p1 = head(skin=(0.75, 0.56, 0.46), hair=(0.20, 0.15, 0.12), backdrop=(0.70, 0.70, 0.72), seed=1)
    p2 = head(skin=(0.70, 0.50, 0.44), hair=(0.45, 0.43, 0.42), backdrop=(0.90, 0.90, 0.90), seed=2)
    subject = head(bald=bald, seed=3)
    out = transform(subject, p1, p2, shape=0, texture=0)
    skin, ring, outside = _zones()
    d_skin = np.subtract((0.70, 0.50, 0.44), (0.75, 0.56, 0.46))
    d_hair = np.subtract((0.45, 0.43, 0.42), (0.20, 0.15, 0.12))
    assert np.abs(_delta(out, subject, skin) - d_skin).max() < 0.004
    assert np.abs(_delta(out, subject, ring) - (d_skin if bald else d_hair)).max() < 0.01
    assert np.abs(out.image - subject.image)[outside].max() < 1 / 255  # no halo
    # Without regions the backdrop takes the prototypes' backdrop difference around the head (a halo).
    plain = transform(subject, p1, p2, shape=0, texture=0, regions=False)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    near = outside & (np.hypot(xx - CENTRE[0], yy - CENTRE[1]) < R_HAIR + 10)
    assert np.abs(plain.image - subject.image)[near].mean() > 0.05


def test_a_prototype_carries_its_members_regions_in_its_png(tmp_path):
    from facetex.io.faces import read_face, write_face
    from facetex.synthesis.prototype import average
    from facetex.texture.regions import CHANGED, prototype_colours

    # Members with hair out to different radii: the hair's extent in the prototype is a fraction.
    members = [head(hair_radius=r, seed=k) for k, r in enumerate((R_HAIR - 12, R_HAIR, R_HAIR + 6, R_HAIR))]
    proto = average(members)
    rc = proto.regions
    assert rc is not None and rc.weight.shape[2] == len(CHANGED)
    write_face(tmp_path / "p.png", proto)
    back = prototype_colours(read_face(tmp_path / "p.png", layout=LAYOUT))
    assert np.abs(back.weight - rc.weight).max() <= 0.5 / 255 + 1e-6
    assert np.abs(back.colour - rc.colour).max() <= 0.5 / 255 + 1e-6
    # Where most members have hair, the class colour is the hair's, though the pixel is a blend.
    k = rc.scale
    x, y = np.rint((CENTRE + [R_HAIR - 9, 0] + 0.5) * k - 0.5).astype(int)
    assert rc.weight[y, x, 1] == pytest.approx(0.75, abs=0.1)
    assert np.abs(rc.colour[y, x, 1] - HAIR).max() < 0.03
    # A crop (any change of the pixels) drops what described the old ones.
    from facetex.geometry.affine import crop

    assert crop(proto, (10, 10, 200, 200)).regions is None


def test_damaged_regions_in_a_png_are_estimated_again(tmp_path):
    from facetex.io.faces import read_face, write_face
    from facetex.io.images import with_png_chunk
    from facetex.texture.regions import REGIONS_CHUNK, prototype_colours

    face = head()
    write_face(tmp_path / "p.png", face)
    data = (tmp_path / "p.png").read_bytes()
    (tmp_path / "p.png").write_bytes(with_png_chunk(data, REGIONS_CHUNK, b"not an npz"))
    rc = prototype_colours(read_face(tmp_path / "p.png", layout=LAYOUT))
    _, ring, _ = _zones()
    k = rc.scale
    x, y = np.rint((CENTRE + [R_HAIR - 10, 0] + 0.5) * k - 0.5).astype(int)
    assert rc.weight[y, x, 1] > 0.9  # estimated from the image itself: the ring is hair
