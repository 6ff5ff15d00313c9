"""The verbs on the command line: same results as the API, batches that go on past a bad face."""

from __future__ import annotations

import numpy as np
import pytest

from facetex.cli.commands import main
from facetex.io.faces import read_face, write_face
from facetex.geometry.affine import align, crop, rotate
from facetex.io.images import read_image, to_uint8
from facetex.geometry.masks import mask
from facetex.synthesis.mirror import mirror, symmetrise
from facetex.synthesis.morph import caricature, continuum
from test_verbs import TINY, tiny_face

VERBS = ["mirror", "symmetrise", "symmetrize", "continuum", "loop", "caricature", "mask", "align", "crop", "pad",
         "resize", "rotate", "draw", "label", "sheet"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def folder(tmp_path):
    from conftest import smooth_image

    d = tmp_path / "faces"
    d.mkdir()
    for s in range(3):
        write_face(d / f"f{s}.png", tiny_face(image=smooth_image(220, 200, s), jitter=3.0, seed=s))
    return d


def _same(path, expected):
    got = read_face(path, layout=TINY, load=True)
    assert np.abs(got.points - expected.points).max() < 1e-6
    diff = np.abs(to_uint8(got.image).astype(int) - to_uint8(expected.image[:, :, :3]))
    assert diff.max() <= 1


def _inputs(folder):
    return [read_face(folder / f"f{s}.png", layout=TINY, load=True) for s in range(3)]


@pytest.mark.parametrize("argv, api", [
    (["mirror"], mirror),
    (["symmetrise", "--shape", "1", "--colour", "0.5"], lambda f: symmetrise(f, 1.0, 0.5)),
    (["mask", "--regions", "face", "--fill", "black"], lambda f: mask(f, ["face"], fill="black")),
    (["crop", "--box=-10,5,150,160"], lambda f: crop(f, (-10, 5, 150, 160))),
    (["rotate", "--degrees", "12", "--about", "face"], lambda f: rotate(f, 12, "face")),
    (["align", "--to", "60,80,140,80", "--size", "200,240"],
     lambda f: align(f, to=[(60, 80), (140, 80)], size=(240, 200))),
])
def test_verb_on_a_folder_matches_the_api(folder, tmp_path, capsys, argv, api):
    out = tmp_path / "out"
    code, stdout, err = run(capsys, argv[0], folder, "-o", out, "--layout", TINY, *argv[1:])
    assert code == 0, err
    assert "wrote 3 of 3" in stdout
    for face in _inputs(folder):
        _same(out / f"{face.name}.png", api(face))


def test_caricature_and_continuum_from_the_command_line(folder, tmp_path, capsys):
    a, b, c = _inputs(folder)
    code, _, err = run(capsys, "caricature", folder / "f0.png", "--norm", folder / "f1.png", "-o",
                       tmp_path / "car.png", "--amount", "0.5", "--layout", TINY)
    assert code == 0, err
    _same(tmp_path / "car.png", caricature(a, b, 0.5))
    code, out, err = run(capsys, "continuum", folder / "f0.png", folder / "f2.png", "-o", tmp_path / "cont",
                         "--steps", "3", "--gif", tmp_path / "cont.gif", "--layout", TINY, "--no-texture")
    assert code == 0, err
    frames = sorted((tmp_path / "cont").glob("*.png"))
    assert len(frames) == 3
    ref = continuum(a, c, 3, texture=False)
    for p, f in zip(frames, ref):
        _same(p, f)
    from PIL import Image

    with Image.open(tmp_path / "cont.gif") as gif:
        assert gif.n_frames == 3 and gif.size == (200, 220)


def test_transparent_mask_writes_rgba(folder, tmp_path, capsys):
    code, _, err = run(capsys, "mask", folder / "f0.png", "-o", tmp_path / "m.png", "--regions", "face",
                       "--fill", "transparent", "--layout", TINY)
    assert code == 0, err
    import cv2

    raw = cv2.imread(str(tmp_path / "m.png"), cv2.IMREAD_UNCHANGED)
    assert raw.shape[2] == 4 and {0, 255} <= set(np.unique(raw[:, :, 3]))
    code, _, err = run(capsys, "mask", folder / "f0.png", "-o", tmp_path / "m.jpg", "--fill", "transparent",
                       "--layout", TINY)
    assert code == 1 and "transparent" in err and "Traceback" not in err


def test_a_batch_goes_on_past_a_bad_face(folder, tmp_path, capsys):
    (folder / "f1.tem").write_text("13\n1 2\n")  # truncated
    code, out, err = run(capsys, "mirror", folder, "-o", tmp_path / "m", "--layout", TINY, "--skip-bad")
    assert code == 0, err
    assert "skipped" in err and "f1.tem" in err and "wrote 2 of 2" in out
    assert sorted(p.name for p in (tmp_path / "m").glob("*.png")) == ["f0.png", "f2.png"]
    code, _, err = run(capsys, "mirror", folder, "-o", tmp_path / "m2", "--layout", TINY)
    assert code == 1 and "--skip-bad" in err and not (tmp_path / "m2").exists()


def test_a_face_that_fails_in_the_verb_is_reported_and_the_rest_written(folder, tmp_path, capsys):
    # Failures inside the verb (not in reading) are reported per face, one line each, and counted.
    code, out, err = run(capsys, "mask", folder, "-o", tmp_path / "m", "--layout", TINY, "--regions", "nose")
    assert code == 1 and err.count("no mask 'nose'") == 3 and "3 of 3 items failed" in err
    code, out, err = run(capsys, "align", folder, "-o", tmp_path / "a", "--layout", TINY, "--points", "0,99",
                         "--to", "1,2,3,4")
    assert code == 1 and "out of range" in err and "Traceback" not in err


def test_outputs_never_overwrite_inputs(folder, tmp_path, capsys):
    before = (folder / "f0.png").read_bytes()
    code, _, err = run(capsys, "mirror", folder, "-o", folder, "--layout", TINY)
    assert code == 1 and "overwrite an input" in err
    assert (folder / "f0.png").read_bytes() == before


def test_align_set_and_sheet_and_label(folder, tmp_path, capsys):
    code, _, err = run(capsys, "align", folder, "-o", tmp_path / "al", "--layout", TINY)
    assert code == 0, err
    pupils = [read_face(tmp_path / "al" / f"f{s}.png", layout=TINY).points[[0, 1]] for s in range(3)]
    assert np.abs(np.array(pupils) - pupils[0]).max() < 1e-3
    code, _, err = run(capsys, "sheet", folder, "-o", tmp_path / "sheet.png", "--columns", "2",
                       "--tile-height", "100")
    assert code == 0, err
    sheet = read_image(tmp_path / "sheet.png")
    assert sheet.shape[0] > 2 * 100 and sheet.shape[1] > 2 * 90
    code, _, err = run(capsys, "label", folder / "f0.png", "-o", tmp_path / "l.png", "--text", "{name}",
                       "--position", "bottom")
    assert code == 0, err
    lab, orig = read_image(tmp_path / "l.png"), read_image(folder / "f0.png")
    changed = np.abs(lab - orig).max(axis=2) > 0.1
    assert changed.any() and not changed[: lab.shape[0] // 2].any()  # text only in the bottom half
    assert (tmp_path / "l.tem").read_text() == (folder / "f0.tem").read_text()


def test_every_verb_has_help_with_examples(capsys):
    for verb in VERBS:
        with pytest.raises(SystemExit):
            main([verb, "--help"])
        assert "examples:" in capsys.readouterr().out
