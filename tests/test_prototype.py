import numpy as np
import pytest

from conftest import grid_points, smooth_image
from facetex.geometry import alignment as align
from facetex.types.face import Face
from facetex.io.faces import read_face
from facetex.synthesis.prototype import average
from facetex.types.template import Template, interocular_distance
from facetex.core.errors import FacetexError


def _face(img, pts):
    return Face(Template(pts), img)


def test_average_of_copies_is_the_face():
    img = smooth_image(80, 100, seed=2)
    pts = grid_points(80, 100) + np.random.default_rng(0).normal(0, 1.5, (25, 2))
    proto = average([_face(img, pts)] * 5, workers=2)
    assert np.abs(proto.image - img).max() < 1e-4
    assert np.abs(proto.template.points - pts).max() < 1e-6


def test_average_of_shifted_copies_lands_at_the_mean_position():
    img = smooth_image(80, 100, seed=4)
    pts = grid_points(80, 100)
    faces = []
    for dx in (-4, 0, 4):  # the same face moved by whole pixels (edges repeated)
        M = np.float32([[1, 0, dx], [0, 1, 0]])
        import cv2
        moved = cv2.warpAffine(img, M, (100, 80), borderMode=cv2.BORDER_REPLICATE)
        faces.append(_face(moved, pts + [dx, 0]))
    proto = average(faces)
    assert np.abs(proto.template.points - pts).max() < 1e-6
    assert np.abs(proto.image - img)[10:-10, 10:-10].max() < 1e-4


def test_average_colours_are_the_mean():
    pts = grid_points(30, 30)
    a = np.full((30, 30, 3), 0.2, np.float32)
    b = np.full((30, 30, 3), 0.6, np.float32)
    proto = average([_face(a, pts), _face(b, pts), _face(b, pts)])
    assert np.allclose(proto.image, (0.2 + 1.2) / 3, atol=1e-6)


def test_mixed_sizes_are_refused_unless_resize():
    f1 = _face(smooth_image(40, 40), grid_points(40, 40))
    f2 = _face(smooth_image(80, 80), grid_points(80, 80))
    with pytest.raises(FacetexError, match="an average needs one size"):
        average([f1, f2])
    proto = average([f1, f2, f2], resize=True)
    assert proto.image.shape == (80, 80, 3)


def test_point_count_mismatch_is_refused():
    f1 = _face(smooth_image(40, 40), grid_points(40, 40, n=5))
    f2 = _face(smooth_image(40, 40), grid_points(40, 40, n=4))
    with pytest.raises(FacetexError, match="16 points but face has 25"):
        average([f1, f2])


def _independent_gpa(shapes: np.ndarray, iters: int = 50) -> np.ndarray:
    """Textbook GPA with complex numbers: align all to the first, iterate on the mean."""
    z = shapes[..., 0] + 1j * shapes[..., 1]
    z = z - z.mean(axis=1, keepdims=True)
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    ref = z[0]
    for _ in range(iters):
        # optimal c for each: c = <ref, z> / <z, z>
        c = (np.conj(z) * ref).sum(axis=1) / (np.abs(z) ** 2).sum(axis=1)
        aligned = z * c[:, None]
        new = aligned.mean(axis=0)
        new = new / np.linalg.norm(new)
        if np.abs(new - ref).max() < 1e-12:
            break
        ref = new
    return np.c_[ref.real, ref.imag]


def test_young_prototype_shape_matches_independent_gpa_and_ignores_order(young_paths):
    assert len(young_paths) == 23
    faces = [read_face(p) for p in young_paths]
    proto = average(faces)
    rev = average(faces[::-1])
    shapes = np.stack([f.points for f in faces])
    ref = _independent_gpa(shapes)
    ours = proto.template.points
    ipd = interocular_distance(ours, faces[0].layout.pupils)
    assert np.abs(align.fit_onto(ref, ours) - ours).max() < 0.01 * ipd
    assert np.abs(rev.template.points - ours).max() <= 0.5
    # framing: members' mean centroid and size
    assert np.allclose(ours.mean(axis=0), shapes.mean(axis=1).mean(axis=0), atol=1e-6)
    assert np.isclose(align.centroid_size(ours), np.mean([align.centroid_size(s) for s in shapes]))
    # the image does not depend on the order either (float summation order only)
    assert np.abs(rev.image - proto.image).max() < 1e-4
    # and the mean has real structure: far from any single member
    assert np.abs(proto.image - faces[0].pixels()).mean() > 0.02


def test_tree_sum_keeps_order_and_a_balanced_shape():
    from facetex.synthesis.prototype import tree_sum

    assert tree_sum([], lambda a, b: a + b) is None
    for n in range(1, 40):
        parts = [chr(65 + i % 26) + str(i) for i in range(n)]
        depth = {}

        def join(a, b):
            out = f"({a}+{b})"
            depth[out] = max(depth.get(a, 0), depth.get(b, 0)) + 1
            return out

        result = tree_sum(iter(parts), join)
        assert result.replace("(", "").replace(")", "").split("+") == parts  # every part once, in order
        assert depth.get(result, 0) <= int(np.ceil(np.log2(n))) + 1


def test_an_average_in_chunks_is_the_same_whatever_the_threads_and_close_to_one_sum(monkeypatch):
    import facetex.synthesis.prototype as prototype

    rng = np.random.default_rng(3)
    pts = grid_points(60, 70)
    faces = [_face(smooth_image(60, 70, seed=s), pts + rng.normal(0, 1.0, pts.shape)) for s in range(7)]
    one_sum = average(faces, texture=True).image
    monkeypatch.setattr(prototype, "CHUNK", 2)  # 4 chunks, combined in a tree
    a = average(faces, texture=True, workers=1).image
    b = average(faces, texture=True, workers=3).image
    assert np.array_equal(a, b)
    assert np.abs(a - one_sum).max() < 1e-5  # only the order of float32 additions differs


def test_eight_bit_members_are_summed_as_they_are_and_agree_with_the_float_path(tmp_path):
    from facetex.io.faces import write_face

    pts = grid_points(60, 80)
    rng = np.random.default_rng(7)
    paths = []
    for i in range(3):
        face = Face(Template(pts + rng.normal(0, 1.5, pts.shape)), smooth_image(60, 80, i))
        write_face(tmp_path / f"m{i}.png", face)
        paths.append(tmp_path / f"m{i}.png")
    from_files = [read_face(p) for p in paths]
    assert from_files[0].native_pixels().dtype == np.uint8  # decoded as 8 bits, never converted
    in_memory = [f.loaded() for f in from_files]  # float32 pixels: the float path
    a, b = average(from_files).image, average(in_memory).image
    assert np.abs(a - b).max() < 1.5 / 255 and np.abs(a - b).mean() < 0.2 / 255


def test_texture_work_on_the_face_box_gives_the_whole_image_result_inside_the_face(young_faces, monkeypatch):
    from facetex.synthesis import prototype
    from facetex.texture.magnitudes import inside_face

    members = young_faces[:4]
    boxed = average(members, texture=True)
    monkeypatch.setattr(prototype, "face_box", lambda template, layout, size, levels: (0, 0, size[1], size[0]))
    whole = average(members, texture=True)
    inside = inside_face(boxed.template, boxed.image.shape[:2], boxed.layout) > 0
    d = np.abs(boxed.image - whole.image)[inside]
    assert d.mean() < 0.5 / 255 and np.percentile(d, 99.9) < 2 / 255, (d.mean() * 255, d.max() * 255)
