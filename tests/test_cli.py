"""The command line, end to end: outputs, and one-line errors for user mistakes."""

import numpy as np
import pytest

from conftest import grid_points, smooth_image
from facetex.cli.commands import main
from facetex.io.images import read_image, write_image
from facetex.types.template import Template
from facetex.io.tem import read_tem, write_tem


def _write_face(folder, name, seed, size=(60, 80), jitter=2.0):
    h, w = size
    img = smooth_image(h, w, seed)
    pts = grid_points(h, w) + np.random.default_rng(seed).normal(0, jitter, (25, 2))
    write_image(folder / f"{name}.png", img)
    write_tem(folder / f"{name}.tem", Template(pts))
    return folder / f"{name}.png"


@pytest.fixture
def faces(tmp_path):
    return [str(_write_face(tmp_path, f"f{i}", i)) for i in range(4)]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_average_writes_image_and_template(faces, tmp_path, capsys):
    code, out, err = run(capsys, "average", *faces, "-o", tmp_path / "out" / "proto.png")
    assert code == 0, err
    img = read_image(tmp_path / "out" / "proto.png")
    tem = read_tem(tmp_path / "out" / "proto.tem")
    assert img.shape == (60, 80, 3) and tem.n_points == 25
    members = [read_tem(f.replace(".png", ".tem")).points for f in faces]
    assert np.abs(tem.points - np.mean(members, axis=0)).max() < 2.0  # near the plain mean
    assert "averaged 4 faces" in out


def test_a_folder_stands_for_its_delineated_images(faces, tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not an image")
    write_image(tmp_path / "undelineated.png", np.zeros((60, 80, 3), np.float32))  # no .tem: left out
    code, out, err = run(capsys, "average", tmp_path, "-o", tmp_path / "out" / "p.png")
    assert code == 0, err
    assert "averaged 4 faces" in out
    (tmp_path / "empty").mkdir()
    code, _, err = run(capsys, "average", tmp_path / "empty", "-o", tmp_path / "x.png")
    _one_line_error(code, err, "empty", "folder holds no delineated images")


def test_texture_plot_writes_chart_and_numbers(tmp_path, capsys):
    # Members with fine texture of their own (noise at a few pixels), which a plain blend washes out.
    faces = []
    for i in range(4):
        path = _write_face(tmp_path, f"f{i}", i)
        img = read_image(path)
        noise = np.random.default_rng(10 + i).normal(0, 0.08, img.shape[:2]).astype(np.float32)
        write_image(path, np.clip(img + noise[:, :, None], 0, 1))
        faces.append(path)
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "p.png")
    assert code == 0, err
    code, out, err = run(capsys, "texture-plot", tmp_path / "p.png", *faces, "-o", tmp_path / "plot.png")
    assert code == 0, err
    rows = (tmp_path / "plot.csv").read_text().splitlines()
    assert rows[0] == "level,orientation,members_mean,prototype,ratio"
    ratios = [float(r.split(",")[4]) for r in rows[1:]]
    assert len(ratios) >= 2 and all(0 < r < 0.8 for r in ratios)  # a plain blend: less texture than its members
    assert read_image(tmp_path / "plot.png").shape[2] == 3


def test_transform_writes_image_and_template(faces, tmp_path, capsys):
    code, _, err = run(capsys, "transform", faces[0], "-o", tmp_path / "t.png",
                       "--from", faces[1], "--to", faces[2], "--shape", "0.5", "--colour", "0")
    assert code == 0, err
    assert read_tem(tmp_path / "t.tem").n_points == 25
    assert read_image(tmp_path / "t.png").shape == (60, 80, 3)


def _one_line_error(code, err, *fragments):
    assert code == 1
    lines = err.strip().splitlines()
    assert "Traceback" not in err
    assert lines[-1].startswith("facetex: error: ")
    for f in fragments:
        assert f in err, err


def test_missing_image(faces, tmp_path, capsys):
    code, _, err = run(capsys, "average", faces[0], tmp_path / "nope.png", "-o", tmp_path / "o.png")
    _one_line_error(code, err, "nope.png", "not found")


def test_missing_template(faces, tmp_path, capsys):
    (tmp_path / "f1.tem").unlink()
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "f1.png", "no template beside the image")


def test_malformed_template(faces, tmp_path, capsys):
    (tmp_path / "f2.tem").write_text("25\n1 2\n3 4\n")
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "f2.tem", "malformed .tem")


def test_nan_coordinates(faces, tmp_path, capsys):
    text = (tmp_path / "f2.tem").read_text().splitlines()
    text[3] = "nan\t4.0"
    (tmp_path / "f2.tem").write_text("\n".join(text) + "\n")
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "f2.tem", "NaN")


def test_point_count_mismatch(faces, tmp_path, capsys):
    write_tem(tmp_path / "f3.tem", Template(grid_points(60, 80, n=4)))
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "f3.png", "16 points", "same template layout")


def test_points_far_outside(faces, tmp_path, capsys):
    pts = grid_points(60, 80)
    pts[5] = (900, 10)
    write_tem(tmp_path / "f1.tem", Template(pts))
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "f1.tem", "far outside")


def test_mixed_sizes(faces, tmp_path, capsys):
    big = _write_face(tmp_path, "big", 9, size=(120, 160))
    code, _, err = run(capsys, "average", *faces, big, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "big.png", "--resize")
    code, _, err = run(capsys, "average", *faces, big, "-o", tmp_path / "o.png", "--resize")
    assert code == 0 and read_image(tmp_path / "o.png").shape == (60, 80, 3)


def test_unreadable_image(faces, tmp_path, capsys):
    (tmp_path / "f0.png").write_bytes(b"\x89PNG garbage")
    code, _, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png")
    _one_line_error(code, err, "f0.png")


def test_refuses_to_overwrite_an_input(faces, tmp_path, capsys):
    before = (tmp_path / "f0.png").read_bytes()
    code, _, err = run(capsys, "average", *faces, "-o", faces[0])
    _one_line_error(code, err, "overwrite an input")
    assert (tmp_path / "f0.png").read_bytes() == before


def test_skip_bad_averages_the_rest(faces, tmp_path, capsys):
    (tmp_path / "f2.tem").write_text("garbage\n")
    code, out, err = run(capsys, "average", *faces, "-o", tmp_path / "o.png", "--skip-bad")
    assert code == 0 and "skipped" in err and "f2.tem" in err
    assert "averaged 3 faces" in out
    assert read_tem(tmp_path / "o.tem").n_points == 25


def test_bad_option_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["average", "x.png"])  # no -o
    assert e.value.code == 2


def test_help_has_examples(capsys):
    for cmd in ("average", "transform", "texture-plot", "train-asm", "delineate", "eval-asm", "demo"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        assert "examples:" in capsys.readouterr().out


def test_demo_runs_without_data(tmp_path, capsys):
    code, out, err = run(capsys, "demo", "-o", tmp_path / "demo")
    assert code == 0, err
    fig = read_image(tmp_path / "demo" / "demo_figure.png")
    assert fig.shape[1] > 1.4 * fig.shape[0]  # rows of panels
    from facetex.io.faces import shipped_prototype
    young, old = shipped_prototype("young"), shipped_prototype("old")
    # the photograph was delineated: a full template on the face (Eileen Collins, face ~ x 170-300, y 50-200)
    tem = read_tem(tmp_path / "demo" / "astronaut.tem")
    assert tem.n_points == 189
    lx, ly = tem.points[0]
    rx, ry = tem.points[1]
    assert 170 < lx < rx < 300 and 80 < ly < 150 and 80 < ry < 150
    # ageing moves the skin colour from the young towards the old prototype's
    orig = read_image(tmp_path / "demo" / "astronaut.png")
    older = read_image(tmp_path / "demo" / "astronaut_older_texture.png")
    younger = read_image(tmp_path / "demo" / "astronaut_younger_texture.png")
    face = (slice(int(ly), int(ly) + 60), slice(int(lx), int(rx)))
    mean = lambda im, region=face: im[region].reshape(-1, 3).mean(axis=0)
    proto_face = (slice(230, 330), slice(240, 360))
    shift = mean(old.image, proto_face) - mean(young.image, proto_face)
    assert np.dot(mean(older) - mean(orig), shift) > 0.3 * np.dot(shift, shift)
    assert np.dot(mean(younger) - mean(orig), shift) < -0.3 * np.dot(shift, shift)
    # the shipped textured prototypes carry the fine texture the plain blends lost
    from facetex.texture.magnitudes import luminance, smoothed_magnitudes
    fine = lambda im: smoothed_magnitudes(luminance(im[proto_face]), 2)[0][0].mean()
    for name in ("young", "old"):
        assert fine(shipped_prototype(f"{name}_textured").image) > 1.5 * fine(shipped_prototype(name).image)


def test_delineate_keeps_going_past_an_image_without_a_face(tmp_path, capsys):
    from skimage import data
    write_image(tmp_path / "astronaut.png", data.astronaut())
    write_image(tmp_path / "wall.png", np.full((200, 300, 3), 0.6, np.float32))
    code, out, err = run(capsys, "delineate", tmp_path / "wall.png", tmp_path / "astronaut.png",
                         "-o", tmp_path / "tems", "--show")
    assert code == 1
    assert "wall.png: no face found" in err and "1 of 2 images not delineated" in err and "Traceback" not in err
    tem = read_tem(tmp_path / "tems" / "astronaut.tem")
    assert tem.n_points == 189 and (tmp_path / "tems" / "astronaut_overlay.png").exists()
    # an existing .tem is kept unless --overwrite
    (tmp_path / "tems" / "astronaut.tem").write_text("keep me")
    code, _, err = run(capsys, "delineate", tmp_path / "astronaut.png", "-o", tmp_path / "tems")
    assert code == 1 and "--overwrite" in err and (tmp_path / "tems" / "astronaut.tem").read_text() == "keep me"
    code, _, _ = run(capsys, "delineate", tmp_path / "astronaut.png", "-o", tmp_path / "tems", "--overwrite")
    assert code == 0 and read_tem(tmp_path / "tems" / "astronaut.tem").n_points == 189


def test_train_then_evaluate_from_the_command_line(london, tmp_path, capsys):
    files = sorted(london.glob("*_03.jpg"))
    code, out, err = run(capsys, "train-asm", *files[:10], "-o", tmp_path / "m.npz", "--layout", "frl_179")
    assert code == 0, err
    import asm
    model = asm.load_model(tmp_path / "m.npz")
    assert model.layout.n_points == 179 and model.training["faces"] == 10
    code, out, err = run(capsys, "eval-asm", "--model", tmp_path / "m.npz", *files[10:13])
    assert code == 0, err
    summary = [ln for ln in out.splitlines() if ln.startswith("mean NME")]
    assert summary and float(summary[0].split()[2]) < 0.10
    assert "outline" in out and "eyes" in out
