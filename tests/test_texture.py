import cv2
import numpy as np

from conftest import grid_points
from facetex.types.face import Face
from facetex.types.layout import layout_for
from facetex.types.options import TextureOptions
from facetex.synthesis.prototype import average
from facetex.types.template import Template
from facetex.texture.magnitudes import face_mask, inside_face, luminance, match_texture, mean_in_mask, smoothed_magnitudes, texture_profile
from facetex.synthesis.transform import transform
from facetex.geometry.warp import Mesh



def _lines_image(rng, size=256, region=(64, 192), n=40):
    """Grey image with thin dark random lines inside a square region.

    Dense enough that lines of different members overlap: where they do not,
    smoothed magnitudes simply add up and blending loses nothing.
    """
    img = np.full((size, size), 160, np.uint8)
    lo, hi = region
    for _ in range(n):
        p, q = rng.uniform(lo, hi, 2), rng.uniform(lo, hi, 2)
        cv2.line(img, tuple(int(v) for v in p), tuple(int(v) for v in q), 60, 1, cv2.LINE_AA)
    rgb = np.repeat(img[:, :, None], 3, axis=2).astype(np.float32) / 255
    return rgb


def test_synthetic_lines_lose_texture_in_a_blend_and_eq8_restores_it():
    rng = np.random.default_rng(0)
    size, pts = 256, grid_points(256, 256)  # same points: members are already aligned
    members = [_lines_image(rng) for _ in range(16)]
    faces = [Face(Template(pts), m) for m in members]
    region = np.zeros((size, size), np.float32)
    region[72:184, 72:184] = 1
    sig = lambda img: mean_in_mask(smoothed_magnitudes(luminance(img)), region)
    members_mean = np.mean([sig(m) for m in members], axis=0)
    plain = average(faces)
    textured = average(faces, texture=True, texture_mask=None)
    r_plain = sig(plain.image) / members_mean
    r_tex = sig(textured.image) / members_mean
    assert len(r_plain) >= 3 and (r_plain[:3] <= 0.5).all(), r_plain
    assert (np.abs(r_tex - 1) <= 0.15).all(), r_tex


def test_constant_images_stay_constant_and_finite():
    pts = grid_points(64, 64)
    faces = [Face(Template(pts), np.full((64, 64, 3), v, np.float32)) for v in (0.2, 0.4)]
    for mask in ("face", None):
        out = average(faces, texture=True, texture_mask=mask)
        assert np.isfinite(out.image).all() and np.allclose(out.image, 0.3, atol=1e-5)


def test_matching_an_image_to_its_own_texture_changes_little():
    img = _lines_image(np.random.default_rng(1))
    target = smoothed_magnitudes(luminance(img))
    out = match_texture(img, target)
    assert np.abs(out - img).max() < 0.02


def test_rgb_channels_mode_rescales_each_channel():
    rng = np.random.default_rng(2)
    pts = grid_points(256, 256)
    members = [_lines_image(rng) * np.array([1.0, 0.8, 0.6], np.float32) for _ in range(8)]
    out = average([Face(Template(pts), m) for m in members], texture=True,
                  texture_mask=None, texture_channels="rgb")
    plain = average([Face(Template(pts), m) for m in members])
    for c in range(3):
        s_out = smoothed_magnitudes(out.image[:, :, c])[0][0].mean()
        s_plain = smoothed_magnitudes(plain.image[:, :, c])[0][0].mean()
        assert s_out > 1.5 * s_plain


def test_face_mask_is_feathered_and_covers_the_face():
    pts = grid_points(100, 100)
    m = face_mask(Template(pts), (100, 100), feather=3)
    assert m.max() > 0.99 and m[0, 0] < 0.01 and 0.1 < m[50, 19] < 0.9  # soft at the hull's edge


def test_the_inside_mask_starts_two_feathers_in_from_the_hull_and_the_image_border_is_no_edge():
    # A rectangle from x = 20 to beyond the right border: inside, the mask's 0.5 contour sits
    # two feather widths in from x = 20, and nothing falls off towards the image's border.
    t = Template(np.array([[20, -40], [300, -40], [300, 140], [20, 140]], float))
    m = face_mask(t, (100, 120), feather=3, inside=True)
    row = m[50]
    crossing = np.flatnonzero(row >= 0.5)[0]
    assert row[:18].max() < 0.01 and abs(crossing - (20 + 2 * 3)) <= 1  # two feathers in, to a pixel
    assert row[60:].min() > 0.999 and m[:, 60].min() > 0.999  # the image border is not the hull's edge


def test_a_prototype_restores_texture_inside_the_hull_and_leaves_the_blend_beyond_it():
    rng = np.random.default_rng(3)
    pts = grid_points(256, 256)  # the hull: x, y from 51 to 204
    members = [_lines_image(rng, region=(8, 248), n=160) for _ in range(8)]
    faces = [Face(Template(pts), m) for m in members]
    plain, textured = average(faces), average(faces, texture=True)
    hull = face_mask(Template(pts), (256, 256), feather=0) > 0.5
    f = 0.02 * 256  # the default feather without a layout
    near = cv2.dilate(hull.astype(np.uint8), np.ones((int(3 * f) * 2 + 1,) * 2, np.uint8)).astype(bool) & ~hull
    deep = cv2.erode(hull.astype(np.uint8), np.ones((int(6 * f) * 2 + 1,) * 2, np.uint8)).astype(bool)
    level0 = lambda face, where: smoothed_magnitudes(luminance(face.image))[0][0][where].mean()  # noqa: E731
    assert level0(textured, deep) > 1.5 * level0(plain, deep)  # restored inside
    assert level0(textured, near) < 1.05 * level0(plain, near)  # the blend's own beyond the hull
    outward = face_mask(Template(pts), (256, 256))
    assert outward[near].mean() > 0.1  # where the face's own mask would have restored


# ------------------------------------------------------------------ real data

def test_textured_young_prototype_matches_its_members(young_faces, prototypes):
    members, tex = texture_profile(prototypes["young_textured"], young_faces)
    _, plain = texture_profile(prototypes["young"], young_faces)
    # the three finest levels, both orientations
    assert (np.abs(tex[:3] / members[:3] - 1) <= 0.15).all(), tex[:3] / members[:3]
    assert (plain[:3] / members[:3] < 0.70).all(), plain[:3] / members[:3]


def test_real_prototypes_restore_inside_the_hull_not_on_the_hair_beyond_it(prototypes):
    from facetex.texture.magnitudes import feather_width

    for name in ("young", "old"):
        plain, textured = prototypes[name], prototypes[name + "_textured"]
        layout, h_w = textured.layout, textured.image.shape[:2]
        hull = face_mask(textured.template, h_w, layout, feather=0) > 0.5
        f = feather_width(textured.points, layout, h_w)
        ring = lambda r: cv2.dilate(hull.astype(np.uint8), cv2.getStructuringElement(  # noqa: E731
            cv2.MORPH_ELLIPSE, (2 * int(r) + 1,) * 2)).astype(bool) & ~hull
        beyond = ring(2 * f)  # where the outer feather used to restore: hair, ears, jaw over the neck
        sig = lambda face, where: np.array([s[0][where[::2 ** k, ::2 ** k]].mean() for k, s in  # noqa: E731
                                            enumerate(smoothed_magnitudes(luminance(face.image), 3))])
        ratio_beyond = sig(textured, beyond) / sig(plain, beyond)
        ratio_inside = sig(textured, inside_face(textured.template, h_w, layout) > 0) / \
            sig(plain, inside_face(textured.template, h_w, layout) > 0)
        assert (ratio_beyond < 1.1).all(), (name, ratio_beyond)
        assert (ratio_inside > 2).all(), (name, ratio_inside)  # the blend loses most of it


def _sigma_inside(image, template, levels=3):
    mask = inside_face(template, image.shape[:2], layout_for(template.n_points))
    return mean_in_mask(smoothed_magnitudes(luminance(image)), mask)[:levels]


def _carried_sigma(result, face, levels=3):
    """``face``'s own magnitudes carried into ``result``'s shape (as transforms measure them), inside the face."""
    from facetex.texture.magnitudes import warped_magnitudes
    from facetex.texture.wavelet import default_levels

    mesh = Mesh(result.template.points, result.image.shape[:2])
    mapx, mapy = mesh.maps(mesh.source_vertices(face.points))
    own = smoothed_magnitudes(luminance(face.pixels()), default_levels(face.pixels().shape[:2]))
    mask = inside_face(result.template, result.image.shape[:2], layout_for(result.template.n_points))
    return mean_in_mask(warped_magnitudes(own, mapx, mapy), mask)[:levels]


def test_absolute_texture_transform_towards_a_smooth_destination(young_faces, prototypes):
    subject = Face(young_faces[0].template, young_faces[0].pixels())
    src, dst = prototypes["young_textured"], prototypes["old"]  # old prototype: smooth
    res = transform(subject, src, dst, texture=1.0, texture_mode="absolute")
    want = _carried_sigma(res, dst)
    got = _sigma_inside(res.image, res.template)
    before = _sigma_inside(transform(subject, src, dst, texture=0).image, res.template)
    assert (np.abs(got / want - 1) <= 0.15).all(), got / want
    assert (np.abs(before / want - 1) > 0.5).any()  # it had a long way to go


def test_absolute_texture_transform_of_a_smooth_face_towards_a_textured_one(prototypes):
    subject, src, dst = prototypes["young"], prototypes["young"], prototypes["old_textured"]
    res = transform(subject, src, dst, texture=1.0, texture_mode="absolute")
    want = _carried_sigma(res, dst)
    got = _sigma_inside(res.image, res.template)
    assert (np.abs(got / want - 1) <= 0.15).all(), got / want


def test_texture_works_with_colour_amount_zero(prototypes):
    subject, src, dst = prototypes["young"], prototypes["young"], prototypes["old_textured"]
    plain = transform(subject, src, dst, colour=0, texture=0)
    tex = transform(subject, src, dst, colour=0, texture=1.0, texture_mode="absolute")
    assert (_sigma_inside(tex.image, tex.template) > 1.5 * _sigma_inside(plain.image, plain.template)).all()


def test_relative_texture_adds_the_group_difference(young_faces, prototypes):
    # young -> old_textured vs young -> young_textured: a subject becomes more
    # textured by about sigma(old) / sigma(young) in the new shape.
    subject = Face(young_faces[3].template, young_faces[3].pixels())
    src, dst = prototypes["young_textured"], prototypes["old_textured"]
    res = transform(subject, src, dst, texture=1.0, texture_mode="relative")
    s_here = _carried_sigma(res, subject)
    ratio = _carried_sigma(res, dst) / _carried_sigma(res, src)
    got = _sigma_inside(res.image, res.template)
    assert (np.abs(got / (s_here * ratio) - 1) <= 0.15).all(), got / (s_here * ratio)
    # and the amount scales it in log-magnitude: -1 goes the other way
    rev = transform(subject, src, dst, texture=-1.0, texture_mode="relative")
    assert (_sigma_inside(rev.image, rev.template) < got).all()


def test_additive_texture_adds_the_difference_of_magnitudes(young_faces, prototypes):
    # The default: the subject's magnitudes plus sigma(old) - sigma(young), in the new shape; both ways.
    subject = Face(young_faces[3].template, young_faces[3].pixels())
    src, dst = prototypes["young_textured"], prototypes["old_textured"]
    for a in (1.0, -1.0):
        res = transform(subject, src, dst, texture=a)
        want = _carried_sigma(res, subject) + a * (_carried_sigma(res, dst) - _carried_sigma(res, src))
        got = _sigma_inside(res.image, res.template)
        assert (np.abs(got / want - 1) <= 0.15).all(), (a, got / want)
    assert TextureOptions().mode == "additive"


def test_texture_amount_zero_is_shape_and_colour_only(prototypes):
    s, p1, p2 = prototypes["young"], prototypes["young_textured"], prototypes["old_textured"]
    a = transform(s, p1, p2, texture=0)
    b = transform(s, p1, p2, texture=0, colour=1, shape=1)
    assert np.array_equal(a.image, b.image)
    c = transform(s, p1, p2, texture=1)
    assert np.abs(c.image - a.image).max() > 0.02


# Known answers for the texture targets of transforms (synthetic magnitude fields).

def _fields(seed, shapes=((32, 32), (16, 16))):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(0.0005, 0.02, s).astype(np.float32) for _ in range(2)) for s in shapes]


def test_texture_targets_known_answers():
    from facetex.texture.magnitudes import add_target, blend_target, shift_target

    cur, src, dst = _fields(0), _fields(1), _fields(2)
    close = lambda a, b, tol: all(np.allclose(x, y, rtol=tol, atol=1e-7) for pa, pb in zip(a, b) for x, y in zip(pa, pb))
    assert close(blend_target(cur, dst, 0.0), cur, 1e-5)          # amount 0: the current magnitudes
    assert close(shift_target(cur, dst, src, 0.0), cur, 1e-5)
    assert close(blend_target(cur, dst, 1.0), dst, 1e-6)          # absolute at 1: the destination's
    assert close(shift_target(cur, src, src, 1.0), cur, 1e-5)     # equal prototypes: no change
    up = shift_target(cur, dst, src, 0.7)                          # +a then -a: the start
    assert close(shift_target(up, dst, src, -0.7), cur, 1e-4)
    assert not close(up, cur, 0.05)
    # additive (the default): the same four answers, and a subject equal to the source gets the destination
    assert close(add_target(cur, dst, src, 0.0), cur, 1e-6)
    assert close(add_target(cur, src, src, 1.0), cur, 1e-6)
    big = [tuple(c + 0.02 for c in pair) for pair in cur]             # far enough above 0 that -a stays positive
    there = add_target(big, dst, src, 0.7)
    assert close(add_target(there, dst, src, -0.7), big, 1e-4) and not close(there, big, 0.05)
    flat = [tuple(np.full_like(c, 0.01) for c in pair) for pair in cur]  # uniform fields: smoothing keeps them
    assert close(add_target(flat, [tuple(f * 3 for f in p) for p in flat], flat, 1.0),
                 [tuple(f * 3 for f in p) for p in flat], 1e-5)
    assert all((t >= 0).all() for p in add_target(cur, src, dst, 5.0) for t in p)  # never below zero
    half = blend_target(cur, dst, 0.5)                             # half-way in log magnitude
    assert close(half, [tuple(np.sqrt((c + 1e-4) * (d + 1e-4)) - 1e-4 for c, d in zip(pc, pd))
                        for pc, pd in zip(cur, dst)], 1e-4)


def test_equal_prototypes_and_opposite_amounts_on_images():
    h = w = 96
    pts = grid_points(h, w)
    rng = np.random.default_rng(3)
    subject = Face(Template(pts), _lines_image(rng, 96, (16, 80), 30))
    proto = Face(Template(pts), _lines_image(rng, 96, (16, 80), 60))
    other = Face(Template(pts), _lines_image(rng, 96, (16, 80), 10))
    same = transform(subject, proto, proto, shape=0, colour=0, texture=1.0, region="all")
    assert np.abs(same.image - subject.image).max() < 2e-3  # equal source and destination: unchanged
    # +a then -a returns near the start. Relative undoes itself to within the passes' tolerance. Additive
    # less well (0.28 of the move here): where its target cannot be reached (texture asked for where the
    # subject has none for a gain to amplify, or a magnitude taken to zero) the way back does not retrace it.
    for mode, tolerance in (("relative", 0.25), ("additive", 0.4)):
        up = transform(subject, other, proto, shape=0, colour=0, texture=0.8, region="all", texture_mode=mode)
        back = transform(up, other, proto, shape=0, colour=0, texture=-0.8, region="all", texture_mode=mode)
        moved = np.abs(up.image - subject.image).mean()
        assert moved > 5e-3 and np.abs(back.image - subject.image).mean() < tolerance * moved, mode


def test_magnitudes_carried_by_a_warp_match_the_moved_image_and_lose_no_detail():
    from facetex.texture.magnitudes import warped_magnitudes
    from facetex.geometry.warp import remap

    rng = np.random.default_rng(5)
    img = cv2.GaussianBlur(rng.random((128, 128)).astype(np.float32), (0, 0), 0.7)
    sig = smoothed_magnitudes(img, 3)
    gy, gx = np.mgrid[0:128, 0:128].astype(np.float32)
    # An integer shift of 4 px is exact at levels 0-2 (1, 2 and 4 samples per 4 px): away from the
    # borders, the carried magnitudes are those of the shifted image itself.
    moved = warped_magnitudes(sig, gx + 4, gy)
    direct = smoothed_magnitudes(np.ascontiguousarray(np.roll(img, -4, axis=1)), 3)
    for k in range(3):
        inner = slice(32 >> k, 96 >> k)
        for o in range(2):
            assert np.allclose(moved[k][o][inner, inner], direct[k][o][inner, inner], rtol=1e-4, atol=1e-6)
    # Half a pixel: interpolating the pixels blurs the finest level away; carrying the magnitudes does not.
    half_pixels = smoothed_magnitudes(remap(img, gx + 0.5, gy + 0.5), 3)
    half_carried = warped_magnitudes(sig, gx + 0.5, gy + 0.5)
    inner = slice(16, 112)
    own = sig[0][0][inner, inner].mean()
    assert half_pixels[0][0][inner, inner].mean() < 0.75 * own
    assert abs(half_carried[0][0][inner, inner].mean() / own - 1) < 0.02


def test_gains_are_smoothed_in_log_and_exact_where_nothing_changes():
    from facetex.texture.magnitudes import EPS, gain

    rng = np.random.default_rng(2)
    sigma = rng.uniform(0.001, 0.01, (40, 40)).astype(np.float32)
    assert np.array_equal(gain(sigma, sigma.copy()), np.ones_like(sigma))  # the fixed point stays exact
    ratio = (3 * sigma + EPS) / (sigma + EPS)  # varies with sigma: smoothing evens it out in log
    g = gain(sigma, 3 * sigma)
    assert np.log(g).std() < 0.5 * np.log(ratio).std()
    assert abs(np.log(g).mean() - np.log(ratio).mean()) < 0.01  # the log mean is kept
    raw = gain(sigma, 3 * sigma, smooth=0)
    assert np.allclose(raw, np.clip(ratio, 1 / 8, 8), rtol=1e-5)


def test_half_octave_magnitudes_carried_by_the_identity_are_those_of_the_resampled_image():
    from facetex.texture.magnitudes import carried_magnitudes, half_octave

    img = _lines_image(np.random.default_rng(8), 128, (8, 120), 60)[:, :96]
    gy, gx = np.mgrid[0:128, 0:96].astype(np.float32)
    carried = carried_magnitudes(img, gx, gy, levels=2, half=True)
    direct = smoothed_magnitudes(luminance(half_octave(img)), 2)
    for k in range(2):
        for o in range(2):
            assert carried[k][o].shape == direct[k][o].shape == ((91 + 1) // 2 if k else 91, 34 if k else 68)
            assert np.allclose(carried[k][o], direct[k][o], atol=1e-6)


def test_the_half_octave_stage_holds_the_texture_between_the_octaves():
    from facetex.texture.magnitudes import half_octave

    rng = np.random.default_rng(7)
    subject = _lines_image(rng, 128, (8, 120), 60)
    white = rng.normal(0, 0.3, (128, 128)).astype(np.float32)
    between = cv2.GaussianBlur(white, (0, 0), 1.2) - cv2.GaussianBlur(white, (0, 0), 1.7)  # a band between octaves
    noisy = subject + between[:, :, None]
    octaves = smoothed_magnitudes(luminance(subject), 3)
    halves = smoothed_magnitudes(luminance(half_octave(subject)), 2)

    def error(image, half):  # mean |log sigma - log target| in the middle, over every subband
        target = halves if half else octaves
        got = smoothed_magnitudes(luminance(half_octave(image) if half else image), len(target))
        inner = lambda a: a[a.shape[0] // 4:3 * a.shape[0] // 4, a.shape[1] // 4:3 * a.shape[1] // 4]  # noqa: E731
        return np.mean([np.abs(np.log(inner(g) + 1e-4) - np.log(inner(t) + 1e-4)).mean()
                        for gp, tp in zip(got, target) for g, t in zip(gp, tp)])

    plain = match_texture(noisy, octaves)
    held = match_texture(noisy, octaves, half_target=halves)
    assert error(held, True) < 0.9 * error(plain, True) < 0.9 * error(noisy, True)
    assert error(held, False) <= 1.05 * error(plain, False)  # the octaves stay held
    same = match_texture(subject, octaves, half_target=halves)  # already on both targets: unchanged
    assert np.abs(same - subject).max() < 1e-4


def test_the_mean_step_brings_each_subbands_mean_log_magnitude_to_its_target():
    from facetex.texture.magnitudes import EPS, mean_gain

    rng = np.random.default_rng(11)
    subject = _lines_image(rng, 128, (8, 120), 60)
    # Unaligned structure on top (as a transform's colour step adds), far above a lowered target.
    start = subject + _lines_image(rng, 128, (8, 120), 60) - _lines_image(rng, 128, (8, 120), 60)
    target = [tuple(0.8 * s for s in pair) for pair in smoothed_magnitudes(luminance(subject), 3)]
    mask = np.zeros((128, 128), np.float32)
    mask[24:104, 24:104] = 1
    mask = cv2.GaussianBlur(mask, (0, 0), 4)

    def mean_error(image):  # mean over subbands of |mean log(sigma / target)| where the mask is > 0.5
        got = smoothed_magnitudes(luminance(image), 3)
        inside = [cv2.resize(mask, pair[0].shape[::-1], interpolation=cv2.INTER_AREA) > 0.5 for pair in got]
        return np.mean([abs(np.mean(np.log(g[m] + 1e-4) - np.log(t[m] + 1e-4)))
                        for gp, tp, m in zip(got, target, inside) for g, t in zip(gp, tp)])

    local = match_texture(start, target, mask=mask)
    both = match_texture(start, target, mask=mask, means=True)
    assert mean_error(both) < 0.6 * mean_error(local) and mean_error(local) > 0.03
    sigma = rng.uniform(0.001, 0.01, (2, 16, 16)).astype(np.float32)
    assert np.array_equal(mean_gain(sigma, sigma.copy(), np.ones((1, 16, 16), np.float32)), np.ones_like(sigma))
    g = mean_gain(sigma, sigma / 4)  # planar channels: one gain each, exp(-mean log ratio) of its own plane
    want = np.exp(-np.mean(np.log((sigma + EPS) / (sigma / 4 + EPS)), axis=(1, 2)))
    assert g.shape == (2, 1, 1) and np.allclose(g.ravel(), want, rtol=1e-5) and not np.isclose(want[0], want[1])
    same = match_texture(subject, smoothed_magnitudes(luminance(subject), 3), means=True)  # on target: unchanged
    assert np.abs(same - subject).max() < 1e-4
