"""Automatic delineation: known-answer tests of the parts, and the London split evaluation."""

import cv2
import numpy as np
import pytest

import asm
from asm.appearance import normals, profiles_1d, sample_lines
from asm.evaluate import FAILURE_NME, evaluate, nme
from asm.search import search
from asm.shape_model import train_shape_model
from facetex.synthesis.mirror import mirror_points
from facetex.geometry import alignment as align
from facetex.types.layout import load_layout

PUPILS = load_layout("frl_189").pupils
from facetex.core.errors import FacetexError
from facetex.io.faces import read_face
from facetex.types.layout import load_layout
from facetex.types.template import Line


# ------------------------------------------------------------------ shape model

def _known_mode_shapes(rng, n_shapes=60):
    base = np.c_[np.cos(np.linspace(0, 2 * np.pi, 12, endpoint=False)),
                 np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False))]
    mode1 = np.zeros_like(base)
    mode1[:, 0] = base[:, 0]          # stretch in x
    mode2 = np.zeros_like(base)
    mode2[:6, 1] = 0.3                # lift one half
    shapes = []
    for _ in range(n_shapes):
        s = base + rng.normal(0, 0.2) * mode1 + rng.normal(0, 0.1) * mode2
        c, si = np.cos(rng.uniform(-1, 1)), np.sin(rng.uniform(-1, 1))
        A = rng.uniform(50, 150) * np.array([[c, -si], [si, c]])
        shapes.append(s @ A.T + rng.uniform(0, 500, 2))
    return np.stack(shapes), mode1, mode2


def test_shape_model_finds_the_known_modes():
    shapes, mode1, mode2 = _known_mode_shapes(np.random.default_rng(0))
    model = train_shape_model(shapes, variance_kept=0.999)
    assert model.n_modes >= 2
    # The two known directions, less what alignment removes (translation,
    # rotation and scale about the mean), lie in the span of the first two modes.
    mean = model.mean
    sim = np.stack([np.tile([1.0, 0.0], len(mean)), np.tile([0.0, 1.0], len(mean)),
                    np.c_[-mean[:, 1], mean[:, 0]].ravel(), mean.ravel()])
    q, _ = np.linalg.qr(sim.T)
    span = model.modes[:2]
    for m in (mode1, mode2):
        v = m.ravel() - q @ (q.T @ m.ravel())
        v /= np.linalg.norm(v)
        assert np.linalg.norm(span @ v) > 0.95
    assert model.variances[0] > model.variances[1] > 0


def test_a_shape_built_from_known_parameters_is_recovered():
    shapes, _, _ = _known_mode_shapes(np.random.default_rng(1))
    model = train_shape_model(shapes, variance_kept=0.999)
    b_true = 1.5 * np.sqrt(model.variances) * np.r_[1, -1, np.zeros(model.n_modes - 2)]
    pose = (70 * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]]), np.array([200.0, 150.0]))
    target = align.apply(pose, model.shape(b_true))
    b, fitted = model.fit(target)
    assert np.allclose(b, b_true, atol=1e-6)
    assert np.allclose(fitted[0], pose[0], atol=1e-6) and np.allclose(fitted[1], pose[1], atol=1e-6)


def test_fit_constrains_the_parameters():
    shapes, _, _ = _known_mode_shapes(np.random.default_rng(2))
    model = train_shape_model(shapes, variance_kept=0.999, limit=2.0)
    wild = align.apply((80 * np.eye(2), np.zeros(2)), model.shape(10 * np.sqrt(model.variances)))
    b, _ = model.fit(wild)
    assert (np.abs(b) <= 2.0 * np.sqrt(model.variances) + 1e-9).all()


# ------------------------------------------------------------------ profiles

def test_ridge_sums_pooled_in_batches_recover_planted_weights():
    from asm.descriptors import RidgeSums

    rng = np.random.default_rng(3)
    n, d = 5, 9
    W = rng.normal(size=(n, d, 2))
    sums = RidgeSums()
    for size in (7, 300, 1, 50):  # batches below and above the pool size
        X = rng.normal(size=(size, n, d)).astype(np.float32)
        X[..., -1] = 1.0  # the bias entry, which the ridge does not shrink
        sums.add(X, np.einsum("Nnd,ndk->Nnk", X, W))
    fit = sums.solve(cell=4.0, ridge=1e-6)
    assert fit.cell == 4.0
    assert np.abs(fit.weights - W).max() < 1e-3
    # A degenerate set (a descriptor entry that is always 0, no ridge) still gets the weights that fit it.
    X = rng.normal(size=(40, n, d)).astype(np.float32)
    X[..., 0] = 0.0
    X[..., -1] = 1.0
    flat = RidgeSums()
    flat.add(X, np.einsum("Nnd,ndk->Nnk", X, W))
    got = flat.solve(cell=4.0, ridge=0.0).weights
    assert np.abs(got[:, 1:] - W[:, 1:]).max() < 1e-3 and np.abs(got[:, 0]).max() < 1e-3


def test_orientation_votes_of_a_ramp_fall_in_one_bin_and_keep_the_magnitude():
    from asm.descriptors import BINS, orientation_votes

    x = np.arange(40, dtype=np.float32)
    ramp = np.tile(0.01 * x, (30, 1))  # brightness rises to the right: gradient angle 0
    v = orientation_votes(ramp)[:, 5:-5, 5:-5]
    assert v.shape[0] == BINS
    assert np.allclose(v[0], 0.08, atol=1e-5)  # Sobel: 8 x the per-pixel step
    assert np.abs(v[1:]).max() < 1e-6
    falling = orientation_votes(ramp[:, ::-1].copy())[:, 5:-5, 5:-5]  # the opposite (signed) direction
    assert np.allclose(falling[BINS // 2], 0.08, atol=1e-5) and np.abs(falling[0]).max() < 1e-6


def test_sample_lines_is_bilinear_on_a_ramp():
    ramp = np.tile(np.arange(100, dtype=np.float32), (50, 1))  # value = x
    s = sample_lines(ramp, np.array([[10.25, 20.0]]), np.array([[0.5, 0.0]]), 5)
    assert np.allclose(s, [[10.25, 10.75, 11.25, 11.75, 12.25]], atol=1e-3)


def test_profile_along_normal_peaks_at_the_edge():
    img = np.zeros((60, 100), np.float32)
    img[:, 50:] = 1.0
    d = profiles_1d(img, np.array([[47.0, 30.0]]), np.array([[1.0, 0.0]]), half=3, search=5)
    # descriptor at offset k is centred at x = 47 + k: the symmetric edge profile sits at k = +2.5 -> 2 or 3
    centre = d[0, :, 3]
    assert np.argmax(centre) in (7, 8)
    assert np.allclose(np.abs(d[0]).sum(axis=-1)[centre > 0], 1.0, atol=1e-3)  # normalised to unit L1


def test_normals_of_lines_and_isolated_points():
    pts = np.array([[0, 0], [10, 0], [20, 0], [5, 30.0]])
    nrm, has = normals(pts, [Line((0, 1, 2)), Line((3, 3))])
    assert has.tolist() == [True, True, True, False]
    assert np.allclose(np.abs(nrm[:3]), [[0, 1]] * 3)


def test_mirror_points_swaps_pairs_and_is_an_involution():
    layout = load_layout("frl_189")
    pts = np.random.default_rng(0).uniform(0, 1000, (189, 2))
    m = mirror_points(pts, 1350, layout)
    assert np.allclose(m[0], [1349 - pts[1, 0], pts[1, 1]])  # left pupil <- mirrored right pupil
    assert np.allclose(mirror_points(m, 1350, layout), pts)


# ------------------------------------------------------------------ real data

def _split(london):
    ids = sorted(p.stem.split("_")[0] for p in london.glob("*_03.tem"))
    test = [i for k, i in enumerate(ids) if k % 5 == 4]
    train = [i for k, i in enumerate(ids) if k % 5 != 4]
    return train, test


@pytest.fixture(scope="session")
def split_model(london):
    train, _ = _split(london)
    return asm.train([read_face(london / f"{i}_03.jpg") for i in train])


@pytest.fixture(scope="session")
def test_faces(london):
    _, test = _split(london)
    return [read_face(london / f"{i}_03.jpg", load=True) for i in test]


def test_model_file_roundtrip_without_pickle(split_model, test_faces, tmp_path):
    path = tmp_path / "m.npz"
    split_model.save(path)
    with np.load(path, allow_pickle=False) as z:  # plain arrays only
        assert "format" in z.files
    again = asm.load_model(path)
    img = test_faces[0].pixels()
    a, b = asm.delineate(img, split_model).points, asm.delineate(img, again).points
    assert np.abs(a - b).max() < 0.05  # float16 storage of the regressors
    assert path.stat().st_size < 5e6
    # the refining cascade and the fit-quality score travel with the model
    assert len(again.cascade) == len(split_model.settings.cascade) > 0
    assert [(c.cell, c.cells) for c in again.cascade] == [tuple(c) for c in split_model.settings.cascade]
    fa, fb = asm.fit_faces(img, split_model)[0], asm.fit_faces(img, again)[0]
    assert np.isfinite(fa.expected_nme) and abs(fa.expected_nme - fb.expected_nme) < 0.02 * fa.expected_nme


def test_a_model_file_from_before_the_cascade_loads_its_single_refining_stage(split_model, test_faces, tmp_path):
    import json

    split_model.save(tmp_path / "new.npz")
    with np.load(tmp_path / "new.npz", allow_pickle=False) as z:
        a = {k: z[k] for k in z.files if not k.startswith("c")}
    settings = json.loads(str(a["settings"]))
    del settings["cascade"]
    a["settings"] = np.array(json.dumps(settings))
    a["rf_weights"], a["rf_cell"] = split_model.cascade[-1].weights.astype(np.float16), np.array(4.0)
    np.savez(tmp_path / "old.npz", **a)
    old = asm.load_model(tmp_path / "old.npz")
    assert len(old.cascade) == 1 and old.cascade[0].cells == 8 and old.cascade[0].cell == 4.0
    face = test_faces[2]
    assert nme(asm.delineate(face.pixels(), old).points, face.points, PUPILS) < 0.06


def test_search_converges_from_a_displaced_start(split_model, test_faces):
    face = test_faces[1]
    truth = face.points
    true_pose = align.similarity_fit(split_model.shape.mean, truth)
    ipd = np.hypot(*(truth[1] - truth[0]))
    c, s = np.cos(0.15), np.sin(0.15)
    start = (true_pose[0] @ (1.1 * np.array([[c, -s], [s, c]])), true_pose[1] + [0.15 * ipd, -0.1 * ipd])
    start_nme = nme(align.apply(start, split_model.shape.mean), truth, PUPILS)
    found, _ = search(split_model, face.pixels(), start)
    assert start_nme > 0.12
    assert nme(found, truth, PUPILS) < 0.06


def test_london_split_accuracy(split_model, test_faces):
    preds = {f.name: asm.delineate(f.pixels(), split_model).points for f in test_faces}
    report = evaluate(preds, {f.name: f.points for f in test_faces}, split_model.layout)
    print("\n".join(report.lines()))
    assert len(report.per_face) == 20
    assert report.mean <= 0.037  # reached 0.0352 (0.0398 before the refining cascade)
    assert report.per_face.max() <= 0.065  # reached 0.053
    assert set(report.per_region) >= {"eyes", "brows", "nose", "mouth", "outline"}
    lay = split_model.layout
    inner = sorted({i for k, v in lay.regions.items() if k != "outline" for i in v})
    inner_nme = np.mean([nme(preds[f.name], f.points, lay.pupils, inner) for f in test_faces])
    assert inner_nme <= 0.022, inner_nme  # reached 0.0210 on the 134 inner-face points (0.0253 before)


@pytest.mark.parametrize("kind", ["rotated", "small"])
def test_robust_to_rotation_and_size(split_model, test_faces, kind):
    errors = []
    for face in test_faces[:8]:
        img, pts = face.pixels(), face.points
        if kind == "rotated":  # 20 degrees about an off-centre point
            M = cv2.getRotationMatrix2D((640.0, 700.0), 20.0, 1.0)
            size = img.shape[1::-1]
        else:                  # a face about 160 px wide, off centre in a 640 px frame
            M = np.array([[0.33, 0, 150.0], [0, 0.33, 60.0]])
            size = (640, 640)
        moved = cv2.warpAffine(img, M, size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
        errors.append(nme(asm.delineate(moved, split_model).points, pts @ M[:, :2].T + M[:, 2], PUPILS))
    assert np.mean(errors) <= 0.056 and max(errors) <= FAILURE_NME


def test_no_face_is_a_clear_error(split_model):
    with pytest.raises(FacetexError, match="no face found"):
        asm.delineate(np.full((300, 400, 3), 0.7, np.float32), split_model)


def test_known_pupils_start(split_model, test_faces):
    face = test_faces[2]
    found = asm.delineate(face.pixels(), split_model, pupils=face.points[:2]).points
    assert nme(found, face.points, PUPILS) < 0.06


def test_shipped_default_model_loads_and_delineates(test_faces):
    model = asm.load_model()
    assert model.layout.n_points == 189 and model.training["faces"] == 102
    found = asm.delineate(test_faces[0].pixels(), model).points
    assert nme(found, test_faces[0].points, PUPILS) < 0.06  # (it has seen this face: a sanity check only)


# ------------------------------------------------------------------ fit quality, several faces, any layout

def test_the_fit_quality_score_finds_the_fits_to_check_on_the_london_split(split_model, test_faces):
    """Held-out faces, a batch where one photograph in ten is hard: the score ranks fits by their error."""
    from scipy.stats import spearmanr

    from asm.evaluate import nme
    from asm.quality import HARD_CASES, hard_case
    from facetex.synthesis.mirror import mirror

    assert split_model.quality is not None  # learned during training, from held-out fits
    rng = np.random.default_rng(1)
    scores, errors = [], []
    for k, face in enumerate(test_faces):
        cases = [(face.image, face.points), (mirror(face).image, mirror(face).points)]
        if k % 5 == 0:
            cases.append(hard_case(face.image, face.points, HARD_CASES[(k // 5) % len(HARD_CASES)], rng))
        for img, pts in cases:
            fits = asm.fit_faces(img, split_model)
            scores.append(fits[0].expected_nme if fits else np.inf)
            errors.append(nme(fits[0].points, pts, split_model.layout.pupils) if fits else np.inf)
    scores, errors = np.array(scores), np.array(errors)
    assert spearmanr(scores, errors).statistic >= 0.7  # reached 0.82 (0.83 without the mirror and off-model features)
    flagged = scores >= np.quantile(scores, 0.9)
    # Every clearly bad fit (NME > 2x the median) is among the worst-scored 10 %, and the issue's
    # 80 % of those above 1.5x (reached 5 of 5; 3 of 4 before the refining cascade).
    worse, bad = errors > 2 * np.median(errors), errors > 1.5 * np.median(errors)
    assert worse.sum() >= 1 and (worse & flagged).sum() == worse.sum(), (errors[worse], scores[worse])
    assert (bad & flagged).sum() >= 0.8 * bad.sum(), (errors[bad], scores[bad])


def test_delineate_writes_a_quality_table_flags_and_highlights(london, tmp_path, capsys):
    import csv
    import shutil

    import cv2

    from facetex.cli.commands import main
    from facetex.io.images import read_image, write_image

    photos = tmp_path / "photos"
    photos.mkdir()
    for p in sorted(london.glob("*_03.jpg"))[:3]:
        shutil.copy(p, photos)  # photographs only: no templates
    blurred = cv2.GaussianBlur(read_image(sorted(london.glob("*_03.jpg"))[3]), (0, 0), 20)
    write_image(photos / "blurred.png", blurred)
    out = tmp_path / "tems"
    code = main(["delineate", str(photos), "-o", str(out), "--show", "--flag", "0.06", "-q"])
    printed = capsys.readouterr().out
    assert code == 0
    rows = {r["image"]: r for r in csv.DictReader(open(out / "delineation.csv"))}
    assert set(rows) == {p.name for p in photos.iterdir()}
    worst = max(rows, key=lambda n: float(rows[n]["expected_nme"]))
    assert worst == "blurred.png" and rows[worst]["flagged"] == "yes"
    assert "blurred.tem" in printed and "faces to check by hand" in printed
    # the overlay marks the worst-scored points in yellow
    overlay = read_image(out / "blurred_overlay.png")
    i = int(rows["blurred.png"]["worst_points"].split(";")[0])
    from facetex.io.tem import read_tem

    x, y = np.rint(read_tem(out / "blurred.tem").points[i]).astype(int)
    patch = overlay[y - 12:y + 13, x - 12:x + 13]  # a yellow ring around the point
    assert ((patch[..., 0] > 0.8) & (patch[..., 1] > 0.8) & (patch[..., 2] < 0.4)).any()
    # a second run on one image keeps the other rows
    assert main(["delineate", str(photos / "blurred.png"), "-o", str(out), "--overwrite", "-q"]) == 0
    assert len(list(csv.DictReader(open(out / "delineation.csv")))) == 4


def test_several_faces_in_one_photograph_and_none(london, tmp_path, capsys):
    from facetex.cli.commands import main
    from facetex.io.faces import read_face
    from facetex.geometry.affine import resize
    from facetex.io.images import write_image
    from facetex.io.tem import read_tem

    a, b = (resize(read_face(p, load=True), 0.5) for p in sorted(london.glob("*_03.jpg"))[:2])
    pair = np.concatenate([a.image, b.image], axis=1)
    write_image(tmp_path / "two.jpg", pair)
    code = main(["delineate", str(tmp_path / "two.jpg"), "-o", str(tmp_path / "all"), "--faces", "all", "-q"])
    assert code == 0
    tems = sorted((tmp_path / "all").glob("two_*.tem"))
    assert [t.name for t in tems] == ["two_1.tem", "two_2.tem"]
    w = a.size[1]
    found = sorted(read_tem(t).points.mean(axis=0)[0] for t in tems)
    assert found[0] < w < found[1]  # one on each face
    for t, truth in zip(sorted(tems, key=lambda t: read_tem(t).points.mean(axis=0)[0]),
                        (a.points, b.points + [w, 0])):
        err = np.hypot(*(read_tem(t).points - truth).T).mean()
        ipd = np.hypot(*(truth[1] - truth[0]))
        assert err / ipd < 0.12
    assert main(["delineate", str(tmp_path / "two.jpg"), "-o", str(tmp_path / "one"), "-q"]) == 0
    assert [p.name for p in (tmp_path / "one").glob("*.tem")] == ["two.tem"]
    # no face: one clear line, exit 1
    write_image(tmp_path / "wall.png", np.full((300, 400, 3), 0.7, np.float32))
    capsys.readouterr()
    code = main(["delineate", str(tmp_path / "wall.png"), "-o", str(tmp_path / "none")])
    err = capsys.readouterr().err
    assert code == 1 and "wall.png: no face found" in err and "Traceback" not in err
    # a face cut by the image border does not crash
    half = read_face(sorted(london.glob("*_03.jpg"))[4], load=True)
    x_cut = int(np.percentile(half.points[:, 0], 30))
    write_image(tmp_path / "cut.jpg", half.image[:, x_cut:])
    code = main(["delineate", str(tmp_path / "cut.jpg"), "-o", str(tmp_path / "cut"), "-q"])
    assert code in (0, 1)
    if code == 0:
        assert read_tem(tmp_path / "cut" / "cut.tem").n_points == 189


def test_training_and_delineating_with_a_forty_point_user_layout(london, tmp_path, capsys):
    """A layout file with its own point count (a subset of FRL-189): train on it, delineate with it."""
    import json

    from asm.evaluate import nme
    from facetex.cli.commands import main
    from facetex.types.layout import load_layout
    from facetex.io.tem import read_tem

    full = load_layout("frl_189")
    rng = np.random.default_rng(0)
    # as a lab would choose them: the pupils' pair, 18 more left/right pairs and 2 midline points
    pairs = [tuple(p) for p in full.mirror_pairs if set(p) != set(full.pupils)]
    paired = {i for p in full.mirror_pairs for i in p}
    chosen = [pairs[i] for i in rng.choice(len(pairs), 18, replace=False)]
    midline = [i for i in range(full.n_points) if i not in paired][:2]
    keep = sorted(set(full.pupils) | {i for p in chosen for i in p} | set(midline))
    assert len(keep) == 40
    index = {p: k for k, p in enumerate(keep)}
    lines = [{"closed": False, "points": [index[i] for i in ln.indices if i in index]} for ln in full.lines]
    layout = {"name": "lab40", "n_points": len(keep), "parent": "frl_189", "parent_points": keep,
              "pupils": [index[full.pupils[0]], index[full.pupils[1]]],
              "lines": [ln for ln in lines if len(ln["points"]) >= 2],
              "mirror_pairs": [[index[a], index[b]] for a, b in full.mirror_pairs if a in index and b in index],
              "regions": {}, "masks": {}, "not_face": []}
    (tmp_path / "lab40.json").write_text(json.dumps(layout))
    faces = sorted(london.glob("*_03.jpg"))
    train, test = faces[:16], faces[16:18]
    code = main(["train-asm", *map(str, train), "--layout", str(tmp_path / "lab40.json"), "-o",
                 str(tmp_path / "lab40.npz"), "-q"])
    assert code == 0, capsys.readouterr().err
    code = main(["delineate", *map(str, test), "--model", str(tmp_path / "lab40.npz"), "-o", str(tmp_path / "out"),
                 "-q"])
    assert code == 0
    for p in test:
        got = read_tem(tmp_path / "out" / f"{p.stem}.tem")
        assert got.n_points == len(keep)
        truth = read_tem(p.with_suffix(".tem")).points[keep]
        assert nme(got.points, truth, tuple(layout["pupils"])) < 0.08


@pytest.mark.parametrize("cell", [8.0, 5.0])
def test_the_mirror_check_equals_the_regressors_moves_on_the_mirrored_frame(cell):
    # The shortcut (the frame's own descriptors with the cells' columns reversed, the bins mirrored, read a pixel
    # over for an even box) must give the moves the regressor makes on the mirror image itself, point for point
    # (pairs swapped).
    from types import SimpleNamespace

    from asm.descriptors import RegressionModel, capped, orientation_channels
    from asm.quality import _mirror_moves

    rng = np.random.default_rng(3)
    canon = cv2.GaussianBlur(rng.uniform(0, 1, (90, 70)).astype(np.float32), (0, 0), 2.0)
    n = 5
    reg = RegressionModel(rng.normal(0, 2.0, (n, 4 * 4 * 8 + 1, 2)).astype(np.float32), cell)
    perm = np.array([1, 0, 2, 4, 3])
    model = SimpleNamespace(profiles=[reg], settings=SimpleNamespace(search=50, ipd=20.0),
                            layout=SimpleNamespace(mirror_permutation=lambda: perm))
    pts = rng.uniform(20, 50, (n, 2))
    got = _mirror_moves(model, orientation_channels(canon, cell), pts)
    mirrored = np.empty_like(pts)
    mirrored[perm] = np.c_[canon.shape[1] - 1 - pts[:, 0], pts[:, 1]]
    move, _ = capped(reg.displacements(np.ascontiguousarray(canon[:, ::-1]), mirrored), 50)
    want = np.hypot(*move.T)[perm] / 20.0
    assert np.abs(got - want).max() < 1e-4 * want.mean()
    assert np.abs(got - np.hypot(*capped(reg.displacements(canon, pts), 50)[0].T) / 20.0).max() > 0.1 * want.mean()


def test_the_quality_regression_recovers_a_known_relation_and_hard_cases_move_points_consistently():
    from asm.quality import FEATURES, HARD_CASES, QualityModel, hard_case

    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, len(FEATURES)))
    true = np.linspace(-0.3, 0.5, len(FEATURES))
    nmes = np.exp(-3.0 + X @ true)
    q = QualityModel.fit(X, nmes, ridge=1e-6)
    assert abs(q.expected_nme(X[0]) - nmes[0]) < 1e-6 * nmes[0] * 1e3
    again = QualityModel.from_arrays(q.to_arrays())
    assert again.expected_nme(X[1]) == pytest.approx(q.expected_nme(X[1]))
    # a model file learned with the first six features (an earlier release) scores today's fits with those six
    old = QualityModel.from_arrays(QualityModel.fit(X[:, :6], np.exp(-3.0 + X[:, :6] @ true[:6]), 1e-6).to_arrays())
    assert old.expected_nme(X[2]) == pytest.approx(np.exp(-3.0 + X[2, :6] @ true[:6]), rel=1e-3)
    # each hard case keeps its points on the same image content (a dot stays under its point)
    img = np.zeros((200, 240, 3), np.float32)
    pts = np.array([[80.0, 90.0], [150.0, 120.0], [120.0, 60.0]])
    for x, y in pts:
        img[int(y) - 2:int(y) + 3, int(x) - 2:int(x) + 3] = 1.0
    for kind in HARD_CASES:
        out, moved = hard_case(img, pts, kind, np.random.default_rng(1))
        if kind == "occluded":
            continue  # the block may cover a dot; the points do not move
        for x, y in moved:
            assert out[int(round(y)), int(round(x))].mean() > (0.05 if kind == "blurred" else 0.4), kind
