"""The statistical face model: building it from London faces, its tables, and bad covariate files."""

import csv

import numpy as np
import pytest

from facetex.cli.commands import main
from facetex.stats.model import FaceModel


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def twelve(london, tmp_path_factory):
    import shutil

    d = tmp_path_factory.mktemp("twelve")
    for p in sorted(london.glob("*_03.jpg"))[:12]:
        shutil.copy(p, d)
        shutil.copy(p.with_suffix(".tem"), d)
    return d


def test_model_build_writes_the_model_and_its_tables(twelve, london, tmp_path, capsys):
    out = tmp_path / "m.npz"
    code, stdout, err = run(capsys, "model", "build", twelve, "-o", out, "--covariates",
                            london / "london_info.csv")
    assert code == 0, err
    model = FaceModel.load(out)
    assert set(model.parts) == {"shape", "colour", "texture"} and len(model.names) == 12
    rows = list(csv.DictReader(open(out.with_suffix(".vars.csv"))))
    for part in model.parts:
        cum = [float(r["cumulative"]) for r in rows if r["part"] == part]
        assert cum == sorted(cum) and 90 < cum[-1] <= 100.0001
        assert len(cum) == model.parts[part].n_components <= 11
    scores = list(csv.DictReader(open(out.with_suffix(".scores.csv"))))
    assert [r["face"] for r in scores] == model.names
    assert {"face_age", "face_gender"} <= set(scores[0])
    assert set(r["face_gender"] for r in scores) <= {"0", "1"} and model.levels["face_gender"] == ["female", "male"]
    sd = np.array([[float(r[f"texture_PC{i + 1}"]) for i in range(3)] for r in scores])
    assert np.allclose(sd, model.parts["texture"].to_sd(model.scores["texture"][:, :3]), rtol=1e-4, atol=1e-5)
    # The training faces' scores are centred and have the component variances.
    t = model.scores["texture"]
    assert np.allclose(t.mean(axis=0), 0, atol=1e-6 * np.abs(t).max())
    assert np.allclose(t.var(axis=0, ddof=1), model.parts["texture"].variances, rtol=1e-6)


def test_bad_covariate_files_are_one_line_and_write_nothing(twelve, london, tmp_path, capsys):
    rows = list(csv.DictReader(open(london / "london_info.csv")))
    cases = {
        "missing.csv": ([r for r in rows if r["face_id"] != "003"], "no row for face 003"),
        "twice.csv": (rows + [rows[0]], "2 rows match face 001"),
        "letters.csv": ([dict(r, face_age="old" if r["face_id"] == "005" else r["face_age"]) for r in rows],
                        "column 'face_age' is numeric but has the value 'old'"),
    }
    for name, (table, needle) in cases.items():
        with open(tmp_path / name, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(table)
        out = tmp_path / f"{name}.npz"
        code, _, err = run(capsys, "model", "build", twelve, "-o", out, "--covariates", tmp_path / name)
        assert code == 1 and needle in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
    code, _, err = run(capsys, "model", "build", twelve, "-o", tmp_path / "x.npz", "--covariates",
                       london / "london_info.csv", "--id-column", "nope")
    assert code == 1 and "no column 'nope'" in err
    (tmp_path / "junk.npz").write_bytes(b"junk")
    from facetex.core.errors import FacetexError

    with pytest.raises(FacetexError, match="junk.npz"):
        FaceModel.load(tmp_path / "junk.npz")


@pytest.mark.data
def test_the_age_direction_agrees_with_the_prototypes_texture_difference(london, prototypes, tmp_path, capsys):
    """How texture co-varies with age (Blanz & Vetter) points the way old minus young prototypes differ."""
    from facetex.io.faces import read_face
    from facetex.stats.model import build, covariation, read_covariates

    faces = [read_face(p) for p in sorted(london.glob("*_03.jpg"))]
    model = build(faces)
    values, _, missing = read_covariates(london / "london_info.csv", model.names, "face_id")
    assert missing["face_age"] == 2  # the shared table's two NA ages are missing values, not errors
    d = model.parts["texture"].components.T @ covariation(model.scores["texture"], values["face_age"])
    frame = model.frame
    diff = frame.features(prototypes["old_textured"])["texture"] - frame.features(prototypes["young_textured"])["texture"]
    cosine = float(d @ diff / np.linalg.norm(d) / np.linalg.norm(diff))
    assert cosine >= 0.5, cosine
    # The command line stores it, and reports the cross-validated predictor.
    model.covariates = values
    model.save(tmp_path / "m.npz")
    code, out, err = run(capsys, "model", "direction", tmp_path / "m.npz", "--covariate", "face_age",
                         "--repeats", "2")
    assert code == 0, err
    assert "2 without (left out)" in out and "texture" in out
    from facetex.stats.model import FaceModel

    stored = FaceModel.load(tmp_path / "m.npz").direction("face_age", "texture")
    assert np.allclose(stored, d)
    # Predicting log age is reported in years; a two-level covariate cannot be logged.
    code, out, err = run(capsys, "model", "direction", tmp_path / "m.npz", "--covariate", "face_age",
                         "--repeats", "1", "--log")
    assert code == 0 and "log face_age" in out, err
    mae = [float(line.split("MAE ")[1].split()[0]) for line in out.splitlines() if "MAE" in line]
    assert len(mae) == 4 and all(2.0 < m < 6.0 for m in mae), out  # years, not log-years
    code, _, err = run(capsys, "model", "direction", tmp_path / "m.npz", "--covariate", "face_gender", "--log")
    assert code == 1 and "all positive" in err and len(err.strip().splitlines()) == 1


def test_projecting_the_training_faces_gives_their_stored_scores(twelve, tmp_path, capsys):
    out = tmp_path / "m.npz"
    assert run(capsys, "model", "build", twelve, "-o", out)[0] == 0
    code, _, err = run(capsys, "model", "project", out, twelve, "-o", tmp_path / "again.csv")
    assert code == 0, err
    built = list(csv.DictReader(open(out.with_suffix(".scores.csv"))))
    again = list(csv.DictReader(open(tmp_path / "again.csv")))
    assert [r["face"] for r in again] == [r["face"] for r in built]
    for a, b in zip(again, built):
        assert all(abs(float(a[k]) - float(b[k])) < 1e-4 * max(1, abs(float(b[k]))) for k in a if k != "face")
    # A face of another layout is refused with one line, and nothing is written.
    from facetex.types.template import Template
    from facetex.io.tem import write_tem
    from facetex.io.images import write_image

    write_image(tmp_path / "odd.png", np.zeros((60, 60, 3), np.float32))
    write_tem(tmp_path / "odd.tem", Template(np.random.default_rng(0).uniform(10, 50, (7, 2))))
    code, _, err = run(capsys, "model", "project", out, tmp_path / "odd.png", "-o", tmp_path / "odd.csv")
    assert code == 1 and "7 points" in err and not (tmp_path / "odd.csv").exists()


def test_a_truncated_face_model_is_one_clear_line(twelve, tmp_path, capsys):
    out = tmp_path / "m.npz"
    assert run(capsys, "model", "build", twelve, "-o", out, "--parts", "shape")[0] == 0
    (tmp_path / "cut.npz").write_bytes(out.read_bytes()[:4000])
    code, _, err = run(capsys, "model", "direction", tmp_path / "cut.npz", "--covariate", "x")
    assert code == 1 and "cut.npz" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    # A model of the earlier format (other texture features) is refused, with what to do.
    with np.load(out) as a:
        arrays = {k: a[k] for k in a.files}
    arrays["format"] = np.array("facetex-model-1")
    np.savez(tmp_path / "old.npz", **arrays)
    code, _, err = run(capsys, "model", "render", tmp_path / "old.npz", "-o", tmp_path / "r.png")
    assert code == 1 and "earlier facetex" in err and "model build" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.png").exists()


@pytest.fixture(scope="module")
def aged_model(twelve, london, tmp_path_factory):
    """A model of twelve London faces with their ages and the age direction stored."""
    out = tmp_path_factory.mktemp("aged") / "m.npz"
    assert main([str(a) for a in ("model", "build", twelve, "-o", out, "--covariates",
                                  london / "london_info.csv", "-q")]) == 0
    assert main(["model", "direction", str(out), "--covariate", "face_age", "--repeats", "1", "-q"]) == 0
    return out


def _weights_of(model, face):
    feats = model.frame.features(face)
    return {p: model.parts[p].to_sd(model.parts[p].project(feats[p])) for p in model.parts}


def test_a_rendered_face_lands_where_it_was_asked_in_model_space(aged_model):
    """Render a point of model space, measure the rendered face again: its scores are the ones asked for."""
    model = FaceModel.load(aged_model)
    mean = _weights_of(model, model.render())
    # The mean face sits at the mean (texture: brought from the members' mean magnitudes to their
    # mean log magnitudes, which were half an SD apart on these twelve faces).
    for part, tol in (("shape", 0.02), ("colour", 0.1), ("texture", 0.15)):
        assert np.abs(mean[part][:3]).max() < tol, (part, mean[part][:3])
    for part, tol in (("shape", 0.05), ("colour", 0.25), ("texture", 0.4)):
        got = _weights_of(model, model.render(model.weights({part: {0: 2.0}})))[part] - mean[part]
        assert abs(got[0] - 2.0) < tol, (part, got[:3])
        assert np.abs(got[1:3]).max() < 0.3, (part, got[:3])  # and nowhere else


def test_model_render_modes_and_sample_on_the_command_line(aged_model, tmp_path, capsys):
    from facetex.io.faces import read_face
    from facetex.io.images import read_image

    code, _, err = run(capsys, "model", "render", aged_model, "--shape-pc", "1=2", "--texture-pc", "2=-1", "-o",
                       tmp_path / "r.png")
    assert code == 0, err
    face = read_face(tmp_path / "r.png")
    model = FaceModel.load(aged_model)
    assert face.size == tuple(model.frame.size)
    assert np.allclose(face.points, model.render(model.weights({"shape": {0: 2.0}})).points, atol=1e-3)
    code, _, err = run(capsys, "model", "render", aged_model, "--colour-pc", "99=1", "-o", tmp_path / "x.png")
    assert code == 1 and "colour has components 1 to" in err and not (tmp_path / "x.png").exists()
    code, _, err = run(capsys, "model", "render", aged_model, "--shape-pc", "one=1", "-o", tmp_path / "x.png")
    assert code == 1 and "COMPONENT=SD" in err
    # modes: one row of three tiles per mode and part, then the scree plot
    assert run(capsys, "model", "modes", aged_model, "--n", "1", "-o", tmp_path / "m1.png")[0] == 0
    assert run(capsys, "model", "modes", aged_model, "--n", "2", "-o", tmp_path / "m2.png")[0] == 0
    h1, h2 = read_image(tmp_path / "m1.png").shape[0], read_image(tmp_path / "m2.png").shape[0]
    assert h2 - h1 > 3 * 200  # three more rows (one per part)
    # sample: the same seed gives the same faces, another seed others
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        assert run(capsys, "model", "sample", aged_model, "-n", "2", "--seed", seed, "-o", tmp_path / name)[0] == 0
    a, b, c = ((tmp_path / n / "sample_0002.png").read_bytes() for n in "abc")
    assert a == b and a != c


def test_a_perceived_direction_pair_reads_the_asked_change(aged_model):
    """The rendered pair, measured again, is the asked amount apart by the model's predictor (calibrated)."""
    model = FaceModel.load(aged_model)
    for amount in (10.0, -6.0):
        src, dst = model.direction_pair("face_age", amount, "perceived")
        got = model.measure("face_age", dst) - model.measure("face_age", src)
        assert abs(got - amount) < 0.15 * abs(amount), (amount, got)
    src, dst = model.direction_pair("face_age", 10.0, "physical")  # the average difference, not calibrated
    assert model.measure("face_age", dst) - model.measure("face_age", src) < 9.0


def test_transform_along_a_model_direction_makes_faces_older(aged_model, london, tmp_path, capsys):
    from facetex.io.faces import read_face

    model = FaceModel.load(aged_model)
    subject = sorted(london.glob("*_03.jpg"))[20]  # not one of the twelve
    before = model.measure("face_age", read_face(subject))
    ages = {}
    for amount in ("+10", "-10"):
        out = tmp_path / f"along{amount}.png"
        code, _, err = run(capsys, "transform", subject, "--model", aged_model, "--along", f"face_age={amount}",
                           "-o", out)
        assert code == 0, err
        ages[amount] = model.measure("face_age", read_face(out))
    assert ages["+10"] - before > 2 and before - ages["-10"] > 2, (before, ages)
    for argv, needle in ((["--model", aged_model], "--along: a transform with a model needs a direction"),
                         (["--model", aged_model, "--along", "height=+3"], "no 'height' direction"),
                         (["--model", aged_model, "--along", "face_age"], "COVARIATE=AMOUNT"),
                         (["--model", aged_model, "--along", "face_age=1", "--from", subject], "not both"),
                         ([], "transform needs two prototypes")):
        code, _, err = run(capsys, "transform", subject, *argv, "-o", tmp_path / "bad.png")
        assert code == 1 and needle in err and len(err.strip().splitlines()) == 1, (argv, err)
        assert not (tmp_path / "bad.png").exists()


@pytest.fixture(scope="module")
def half_model(london):
    """A model of one half of the London set (every other face) with ages and sexes; the other half is new."""
    from facetex.io.faces import read_face
    from facetex.stats.model import build, read_covariates

    paths = sorted(london.glob("*_03.jpg"))
    model = build([read_face(p) for p in paths[0::2]])
    model.covariates, model.levels, _ = read_covariates(london / "london_info.csv", model.names, "face_id")
    model.fit_direction("face_age")
    return model, paths[1::2]


@pytest.mark.data
def test_a_model_transform_is_as_clean_as_a_prototype_transform(half_model):
    """On a face of the other half: no halo, no ripples or smears (the change is the subject's own detail
    rescaled, not new structure), and the model's predictor reads the asked change. The engine of earlier
    versions (two faces rendered at the model's resolution) fails the ripple test: the negative control."""
    from facetex.io.faces import read_face
    from facetex.synthesis.transform import transform
    from studies.artefacts import measure, new_structure

    model, others = half_model
    s = read_face(others[4], load=True)
    for amount in (10.0, -10.0):
        step = model.step(s, "face_age", amount)
        out = model.transform(s, "face_age", amount, step=step)
        moved = model.transform(s, "face_age", amount, step=step, colour=0, texture=0)
        figures = measure(s, out, moved)
        assert figures["backdrop"] <= 1.5 and figures["over8"] <= 0.03, figures
        assert new_structure(s, out, moved) < 0.5  # 0.22-0.46 on 16 faces both ways; the old engine 0.55-0.77
        got = model.measure("face_age", out) - model.measure("face_age", s)
        assert abs(got - amount) <= 2.0, (amount, got)
    src, dst = model.direction_pair("face_age", 10.0)
    old = transform(s, src, dst)
    assert new_structure(s, old, transform(s, src, dst, colour=0, texture=0)) > 0.55


@pytest.mark.data
def test_a_face_far_outside_the_model_is_refused_with_the_reason(half_model, tmp_path):
    from facetex.core.errors import FacetexError
    from facetex.io.faces import read_face

    model, others = half_model
    s = read_face(others[0], load=True)
    negative = s.evolve(image=1.0 - s.pixels())  # a photographic negative: no face the model has seen
    with pytest.raises(FacetexError, match=r"SD from the model's faces on colour PC\d"):
        model.transform(negative, "face_age", 10.0)
    assert model.transform(negative, "face_age", 10.0, allow_outside=True).size == s.size
    model.check_subject(s)  # a face of the model's own population passes


@pytest.mark.data
def test_model_compare_finds_where_age_lives_and_nothing_in_a_shuffled_age(half_model, tmp_path):
    """On London (half the set) with ages: texture effects with q < 0.05, positive (older faces: more fine
    detail) and at the fine levels; with the ages shuffled among the faces no effect reaches q < 0.05, and
    the components (uncorrelated by construction) reach p < 0.05 about as often as chance allows."""
    import copy

    from facetex.stats.compare import model_compare

    model, _ = half_model
    result = model_compare(model, "face_age", permutations=1000, seed=0)
    k = result.family("texture")
    found = [r for r in result.rows() if r["part"] == "texture" and r["q"] < 0.05]
    assert len(found) >= 20
    assert np.mean([r["effect"] > 0 for r in found]) > 0.9
    assert np.mean([r["level"] <= 1 for r in found]) > 0.6  # the wrinkles' and pores' scales
    assert (result.p_fwe[k] < 0.05).any()
    shuffled = copy.copy(model)
    ages = model.covariates["face_age"]
    shuffled.covariates = dict(model.covariates, face_age=np.random.default_rng(1).permutation(ages))
    null = model_compare(shuffled, "face_age", permutations=1000, seed=0)
    assert all((q >= 0.05).all() for q in null.q)
    comp = np.concatenate([p for f, p in zip(null.families, null.p) if f.part.endswith("component")])
    m = len(comp)
    lo, hi = 0.05 * m - 2.6 * np.sqrt(m * 0.05 * 0.95), 0.05 * m + 2.6 * np.sqrt(m * 0.05 * 0.95)  # 99 %
    assert lo <= (comp < 0.05).sum() <= hi


@pytest.mark.data
def test_model_compare_writes_its_table_and_figures(half_model, tmp_path):
    from facetex.io.images import read_image

    model, _ = half_model
    path = tmp_path / "half.npz"
    model.save(path)
    out = tmp_path / "age"
    assert main(["model", "compare", str(path), "--covariate", "face_gender", "--adjust", "face_age",
                 "--permutations", "200", "-o", str(out), "-q"]) == 0
    rows = list(csv.DictReader(open(out / "effects.csv")))
    assert {"part", "feature", "effect", "p", "q", "p_fwe", "level", "orientation", "cell_row", "point",
            "component"} <= set(rows[0])
    parts = {r["part"] for r in rows}
    assert {"shape", "colour", "texture", "texture band", "texture component"} <= parts
    assert all(0 < float(r["p"]) <= 1 and float(r["q"]) >= float(r["p"]) - 1e-12 for r in rows)
    for name in ("texture_effects", "shape_effects", "scale_profile"):
        img = read_image(out / f"{name}.png")
        assert img.shape[0] > 100 and float(img.std()) > 0.02  # a picture, not a blank
    assert main(["model", "compare", str(path), "--covariate", "height", "-o", str(tmp_path / "x"), "-q"]) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.data
def test_model_compare_sets_the_prototypes_difference_against_the_members(half_model, london_ages, tmp_path):
    """Prototypes of the other half's young and older faces (8 each) differ in texture where the model's
    members differ with age (positive agreement), and swapped they disagree. (Their colour and shape agree
    less with groups this small: 0.1-0.2 here, 0.7-0.8 for prototypes of all the set's young and older.)"""
    from facetex.io.faces import read_face
    from facetex.stats.compare import model_compare
    from facetex.synthesis.prototype import average

    model, others = half_model
    young = [read_face(p) for p in others if london_ages.get(p.stem.split("_")[0], 30) <= 22][:8]
    old = [read_face(p) for p in others if london_ages.get(p.stem.split("_")[0], 0) >= 35][:8]
    y, o = average(young, texture=True), average(old, texture=True)
    result = model_compare(model, "face_age", permutations=200, source=y, destination=o)
    for part in ("texture", "texture band"):
        assert result.agreement[result.family(part)] > 0.3, (part, result.agreement)
    swapped = model_compare(model, "face_age", permutations=200, source=o, destination=y)
    assert swapped.agreement[swapped.family("texture")] == pytest.approx(-result.agreement[result.family("texture")])
    rows = result.rows()
    assert all("prototypes" in r for r in rows)
    with pytest.raises(Exception, match="both prototypes"):
        model_compare(model, "face_age", permutations=10, source=y)
