"""The stimulus verbs: known answers on synthetic faces and on the shipped 189/179-point prototypes.

Every verb runs on three layouts: the shipped FRL-189 (the demo prototype
that ships with facetex), FRL-179 (its classic subset) and a 13-point
synthetic layout read from a user layout file (``tests/data/tiny_layout.json``).
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import training_templates
from facetex.core.errors import FacetexError
from facetex.types.face import Face
from facetex.io.faces import read_face
from facetex.geometry.affine import align, crop, pad, resize, rotate
from facetex.io.images import to_uint8
from facetex.types.layout import load_layout
from facetex.geometry.masks import mask, region_alpha, smooth_outline
from facetex.synthesis.mirror import mirror, symmetric_shape, symmetrise, symmetry_axis
from facetex.synthesis.morph import caricature, continuum, loop, morph
from facetex.types.options import TextureOptions, WarpOptions
from facetex.types.template import Template
from facetex.texture.magnitudes import face_mask, luminance, mean_in_mask, smoothed_magnitudes

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny_layout.json"
# The tiny layout's points as fractions of (width, height): pupils, nose, mouth, outline.
TINY_FRACTIONS = np.array([
    [0.36, 0.40], [0.64, 0.41], [0.50, 0.55], [0.40, 0.70], [0.60, 0.70],
    [0.50, 0.14], [0.70, 0.22], [0.80, 0.45], [0.70, 0.76], [0.50, 0.88], [0.30, 0.75], [0.20, 0.46], [0.30, 0.21]])


def dots_image(points: np.ndarray, h: int, w: int, sigma: float = 1.6) -> np.ndarray:
    """White float32 RGB with a dark Gaussian dot at every ``(x, y)`` point."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    dark = np.zeros((h, w), np.float32)
    for px, py in points:
        dark += np.exp(-((x - px) ** 2 + (y - py) ** 2) / (2 * sigma ** 2))
    grey = 1.0 - np.clip(dark, 0, 1) * 0.9
    return np.repeat(grey[:, :, None], 3, axis=2)


def dot_centre(image: np.ndarray, near: np.ndarray, r: int = 4) -> np.ndarray:
    """The darkness-weighted centroid of the dot near ``(x, y)``."""
    x0, y0 = int(round(near[0])), int(round(near[1]))
    win = 1.0 - image[y0 - r:y0 + r + 1, x0 - r:x0 + r + 1, :3].mean(axis=2)
    win = np.clip(win - 0.02, 0, None)
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return np.array([x0 + (win * xx).sum() / win.sum(), y0 + (win * yy).sum() / win.sum()])


def tiny_face(h: int = 220, w: int = 200, jitter: float = 0.0, seed: int = 0, image: np.ndarray | None = None):
    rng = np.random.default_rng(seed)
    pts = TINY_FRACTIONS * [w, h] + rng.normal(0, jitter, TINY_FRACTIONS.shape)
    layout = load_layout(TINY)
    img = dots_image(pts, h, w) if image is None else image
    return Face(layout.template(pts), img, Path(f"tiny{seed}.png"), layout=layout)


def demo_face(layout: str, name: str = "young") -> Face:
    face = read_face(training_templates.path(f"demo/{name}.png"), load=True)
    if layout == "frl_179":
        lay = load_layout("frl_179")
        return Face(face.template.subset(lay.points_from(face.layout)), face.image, face.path, layout=lay)
    return face


@pytest.fixture(params=["frl_189", "frl_179", "tiny"])
def any_face(request):
    if request.param == "tiny":
        from conftest import smooth_image

        return tiny_face(image=smooth_image(220, 200, 3), jitter=3.0, seed=4)
    return demo_face(request.param)


def test_layouts_load_and_know_their_faces(any_face):
    lay = any_face.layout
    assert lay is not None and lay.n_points == any_face.template.n_points and lay.pupils is not None
    perm = lay.mirror_permutation()
    assert (perm[perm] == np.arange(lay.n_points)).all()
    assert "face" in lay.masks


# --------------------------------------------------------------------------- mirror, symmetrise

def test_mirror_twice_is_the_identity(any_face):
    once = mirror(any_face)
    twice = mirror(once)
    assert np.array_equal(twice.image, any_face.image)
    assert np.abs(twice.points - any_face.points).max() < 1e-9
    # Once: the image-left pupil is the mirror image of the old image-right one.
    i, j = any_face.layout.pupils
    w = any_face.size[1]
    assert np.allclose(once.points[i], [w - 1 - any_face.points[j, 0], any_face.points[j, 1]])
    assert np.array_equal(once.image, any_face.image[:, ::-1])


def test_mirror_keeps_points_on_their_dots():
    face = tiny_face(jitter=4.0, seed=1)
    m = mirror(face)
    for p in m.points:
        assert np.hypot(*(dot_centre(m.image, p) - p)) < 0.5


def _reflect(points, layout):
    F = symmetry_axis(points, layout)
    return points[layout.mirror_permutation()] @ F[:, :2].T + F[:, 2], F


def test_symmetric_template_equals_its_mirrored_relabelling(any_face):
    sym = symmetrise(any_face, shape=1.0, colour=0.0)
    reflected, F = _reflect(sym.points, sym.layout)
    assert np.abs(reflected - sym.points).max() < 1e-9
    assert np.allclose(F[:, :2] @ F[:, :2], np.eye(2))  # a true reflection
    # the input itself is not symmetric (or the test proves nothing)
    assert np.abs(_reflect(any_face.points, any_face.layout)[0] - any_face.points).max() > 0.5
    # shape 0 keeps the points; -1 doubles the asymmetry
    assert np.abs(symmetrise(any_face, 0.0, 0.0).points - any_face.points).max() < 1e-9
    anti = symmetrise(any_face, -1.0, 0.0)
    assert np.allclose(anti.points, 2 * any_face.points - symmetric_shape(any_face.points, any_face.layout))


def test_symmetrised_image_equals_its_mirror_inside_the_face():
    face = demo_face("frl_189", "old")
    sym = symmetrise(face)
    F = symmetry_axis(sym.points, sym.layout)
    h, w = sym.size
    mirrored = cv2.warpAffine(sym.image, F, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    inside = face_mask(sym.template, (h, w), sym.layout, feather=0) > 0.5
    inside = cv2.erode(inside.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    diff = np.abs(mirrored - sym.image)[inside] * 255
    assert diff.mean() <= 1.0, diff.mean()
    before = np.abs(cv2.warpAffine(face.image, symmetry_axis(face.points, face.layout), (w, h)) - face.image)
    assert before[inside].mean() * 255 > 3 * diff.mean()  # the input was far from symmetric


def test_verbs_that_need_a_layout_say_so():
    pts = np.random.default_rng(0).uniform(10, 50, (7, 2))
    face = Face(Template(pts), np.zeros((60, 60, 3), np.float32), Path("seven.png"))
    assert face.layout is None
    for verb in (mirror, symmetrise, lambda f: mask(f, ["face"]), lambda f: align(f, to=[(1, 1), (5, 1)])):
        with pytest.raises(FacetexError, match="layout"):
            verb(face)
    # ...while verbs that need none work
    assert resize(face, 0.5).size == (30, 30)
    assert mask(face, [], outlines=[[0, 1, 2]]).image.shape == (60, 60, 3)


# --------------------------------------------------------------------------- morphs

def test_continuum_endpoints_reproduce_the_inputs(any_face):
    a = any_face
    b = mirror(a)  # same layout and size, a different face
    frames = continuum(a, b, steps=5)
    assert len(frames) == 5
    assert np.array_equal(frames[0].points, a.points) and np.array_equal(frames[-1].points, b.points)
    for frame, ref in ((frames[0], a), (frames[-1], b)):
        assert np.abs(to_uint8(frame.image).astype(int) - to_uint8(ref.image)).max() <= 1
    assert np.allclose(frames[2].points, (a.points + b.points) / 2)


def test_continuum_midpoint_keeps_texture_a_plain_blend_loses():
    a, b = demo_face("frl_189", "young_textured"), demo_face("frl_189", "old_textured")
    plain = morph(a, b, 0.5, texture=False)
    textured = morph(a, b, 0.5)
    inside = face_mask(plain.template, plain.size, plain.layout) > 0.99
    sig = lambda img: mean_in_mask(smoothed_magnitudes(luminance(img)), inside.astype(np.float32))[:2].mean()
    # eq. 7: the target is the mean of the two faces' magnitudes, carried into the mid-way shape
    from facetex.texture.magnitudes import carried_magnitudes
    from facetex.geometry.warp import Mesh
    from facetex.texture.wavelet import default_levels

    mesh = Mesh(plain.points, plain.size)

    def carried(f):
        maps = mesh.maps(mesh.source_vertices(f.points))
        sigmas = carried_magnitudes(f.image, *maps, levels=default_levels(f.size))
        return mean_in_mask(sigmas, inside.astype(np.float32))[:2].mean()

    ends = 0.5 * (carried(a) + carried(b))
    assert sig(plain.image) < 0.8 * ends  # blending washes texture out
    assert abs(sig(textured.image) / ends - 1) < 0.06


def test_loop_visits_every_face_once():
    faces = [tiny_face(seed=s, jitter=2.0) for s in range(3)]
    frames = loop(faces, steps=4, texture=False)
    assert len(frames) == 3 * 3
    for k, f in enumerate(faces):
        assert np.array_equal(frames[3 * k].points, f.points)


def test_caricature_moves_away_from_the_norm(any_face):
    from facetex.geometry.alignment import fit_onto

    norm = symmetrise(any_face, 1.0, 1.0)  # a different face of the same layout
    k = 0.5
    car = caricature(any_face, norm, k, texture=0)
    expected = any_face.points + k * (any_face.points - fit_onto(norm.points, any_face.points))
    assert np.abs(car.points - expected).max() < 1e-9
    anti = caricature(any_face, norm, -1.0, texture=0)
    assert np.abs(anti.points - fit_onto(norm.points, any_face.points)).max() < 1e-9
    same = caricature(any_face, norm, 0.0)
    assert np.abs(same.points - any_face.points).max() < 1e-12


# --------------------------------------------------------------------------- masks

def test_mask_is_the_fill_outside_and_the_input_inside(any_face):
    alpha = region_alpha(any_face, ["face"])
    assert set(np.unique(alpha)) == {0.0, 1.0}
    out = mask(any_face, ["face"], fill="#ff8000")
    fill = np.array([1.0, 128 / 255, 0.0], np.float32)
    assert np.array_equal(out.image[alpha == 0], np.broadcast_to(fill, out.image[alpha == 0].shape))
    assert np.array_equal(out.image[alpha == 1], any_face.image[alpha == 1])
    rev = mask(any_face, ["face"], fill="white", reverse=True)
    assert np.array_equal(rev.image[alpha == 0], any_face.image[alpha == 0])
    assert (rev.image[alpha == 1] == 1.0).all()
    rgba = mask(any_face, ["face"], fill="transparent")
    assert rgba.image.shape[2] == 4 and np.array_equal(rgba.image[:, :, 3], alpha)
    # the mask covers the face: every face point lies inside or on its edge
    grown = region_alpha(any_face, ["face"], expand=2)
    assert grown.sum() > alpha.sum()
    feathered = region_alpha(any_face, ["face"], feather=8)
    assert ((feathered > 0) & (feathered < 1)).sum() > 0


def test_mask_regions_of_the_shipped_layout():
    face = demo_face("frl_189")
    areas = {r: region_alpha(face, [r]).sum() for r in face.layout.masks}
    assert areas["head"] > areas["face"] > areas["eyes"] > 0 and areas["lips"] > areas["teeth"] > 0
    both = region_alpha(face, ["face", "neck", "ears"]).sum()
    assert both > areas["face"]


def test_smooth_outline_passes_through_its_points():
    pts = np.array([[0, 0], [30, 2], [32, 25], [3, 28]], float)
    curve = smooth_outline(pts, 6)
    assert np.allclose(curve[::6], pts)
    assert curve.min(axis=0).min() > -3  # no wild overshoot


# --------------------------------------------------------------------------- geometry

def test_two_point_align_puts_the_pupils_on_the_requested_pixels(any_face):
    i, j = any_face.layout.pupils
    out = align(any_face, to=[(100.25, 120.5), (160.75, 118.0)], size=(240, 260))
    assert out.size == (240, 260)
    assert np.abs(out.points[[i, j]] - [(100.25, 120.5), (160.75, 118.0)]).max() < 0.01
    one = align(any_face, to=[(50, 60)])
    assert np.abs(one.points[i] - (50, 60)).max() < 1e-9
    ref = align(any_face, reference=out)
    assert np.abs(ref.points[[i, j]] - out.points[[i, j]]).max() < 0.01 and ref.size == out.size


@pytest.mark.parametrize("verb", ["crop", "pad", "resize_down", "resize_up", "rotate_image", "rotate_face",
                                  "rotate_expand", "align", "mirror"])
def test_geometric_verbs_keep_every_point_on_its_dot(verb):
    face = tiny_face(jitter=4.0, seed=2)
    out = {
        "crop": lambda f: crop(f, (13, -9, 170, 230)),
        "pad": lambda f: pad(f, top=20, right=-10, bottom=5, left=30, fill="black"),
        "resize_down": lambda f: resize(f, 0.6),
        "resize_up": lambda f: resize(f, width=330),
        "rotate_image": lambda f: rotate(f, 17.0),
        "rotate_face": lambda f: rotate(f, -33.0, about="face"),
        "rotate_expand": lambda f: rotate(f, 30.0, expand=True),
        "align": lambda f: align(f, to=[(70.3, 90.1), (140.7, 80.2)], size=(230, 210)),
        "mirror": mirror,
    }[verb](face)
    h, w = out.size
    r = 6 if verb == "resize_up" else 4
    for p in out.points:
        if r < p[0] < w - r - 1 and r < p[1] < h - r - 1:
            assert np.hypot(*(dot_centre(out.image, p, r) - p)) < 0.5, (verb, p)


def test_crop_and_pad_copy_pixels_exactly_and_fill_the_rest():
    face = tiny_face(seed=3)
    c = crop(face, (-5, 10, 50, 40), fill="black")
    assert np.array_equal(c.image[:, 5:], face.image[10:50, :45])
    assert (c.image[:, :5] == 0).all()
    p = pad(face, top=3, right=4, bottom=5, left=6, fill="white")
    assert p.size == (face.size[0] + 8, face.size[1] + 10)
    assert np.array_equal(p.image[3:-5, 6:-4], face.image)
    assert np.allclose(p.points, face.points + [6, 3])


def test_several_faces_align_to_each_other():
    faces = [tiny_face(jitter=5.0, seed=s) for s in range(4)]
    out = align(faces)
    i, j = faces[0].layout.pupils
    target = np.mean([f.points[[i, j]] for f in faces], axis=0)
    for f in out:
        assert np.abs(f.points[[i, j]] - target).max() < 1e-6
    pro = align(faces, procrustes=True)
    spread = lambda fs: np.std([f.points for f in fs], axis=0).mean()
    assert spread(pro) < spread(faces)


# --------------------------------------------------------------------------- options, layouts in code

def test_options_are_validated_by_the_api():
    with pytest.raises(FacetexError, match="texture_mask"):
        TextureOptions(mask="hair")
    with pytest.raises(FacetexError, match="texture_mode"):
        TextureOptions(mode="eq9")
    with pytest.raises(FacetexError, match="texture_scales"):
        TextureOptions(scales="thirds")
    with pytest.raises(FacetexError, match="passes"):
        TextureOptions(passes=0)
    with pytest.raises(FacetexError, match="densify"):
        WarpOptions(densify=-1)
    face = tiny_face()
    from facetex.synthesis.transform import transform

    with pytest.raises(FacetexError, match="shape: must be a finite number") as err:
        transform(face, face, face, shape=float("inf"))
    assert err.value.param == "shape"
    with pytest.raises(FacetexError, match="outside the image"):
        transform(face, tiny_face(jitter=5, seed=9), face, shape=90)


def test_no_module_names_a_point_index_of_a_specific_layout():
    """Point numbers of a layout live in its JSON only: no 179/189-point constants in code."""
    suspicious = [
        re.compile(r"range\(\s*1[0-8]\d\s*,"),            # range(145, ...) style index runs
        re.compile(r"\b(?:NOT_FACE|HAIR|NECK)_\d+"),       # layout-specific constant names
        re.compile(r"points?\[\s*\d+\s*\]"),               # points[0], point[1]...
        re.compile(r"(pupils?|pair)\b[^=]*=\s*\(\s*0\s*,\s*1\s*\)"),  # a (0, 1) pupil default
        re.compile(r"n_points\s+in\s+\(\s*179|==\s*189|==\s*179"),
    ]
    offenders = []
    for folder in ("facetex", "asm"):
        for path in (ROOT / folder).rglob("*.py"):
            if path.name == "layout.py":
                continue
            for k, line in enumerate(path.read_text().splitlines(), 1):
                code = line.split("#")[0]
                if any(p.search(code) for p in suspicious):
                    offenders.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not offenders, "\n".join(offenders)
