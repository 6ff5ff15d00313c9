"""WebMorph's own example batch files do what WebMorph does.

The three example files WebMorph ships (``batchAvg.txt``, ``batchTrans.txt``, ``batchEdit.txt``, byte for
byte) run unchanged on a project folder laid out as they expect: London faces under the names they use
(``/composites/f_multi.jpg``...), at full size (the batch's pixel sizes assume it). Every output must appear at
``ROOT/outname``, as WebMorph writes it, and match the same verb called directly; a repeated image weights
an average (3:1).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import facetex as ft
from facetex.cli import main
from facetex.jobs.webmorph import FRL_PUPILS, batch_to_job, job_toml

#: The names the example files use -> London faces (women 001, 002, 006, 007, 013; men 004, 005, 008, 009, 010).
NAMES = {"f_multi": "001", "f_easian": "002", "f_african": "006", "f_white": "007", "f_wasian": "013",
         "m_multi": "004", "m_easian": "005", "m_african": "008", "m_white": "009", "m_wasian": "010"}


@pytest.fixture(scope="module")
def project(london, tmp_path_factory):
    root = tmp_path_factory.mktemp("webmorph") / "project"
    (root / "composites").mkdir(parents=True)
    for name, face_id in NAMES.items():
        for ext in (".jpg", ".tem"):
            shutil.copy(london / f"{face_id}_03{ext}", root / "composites" / f"{name}{ext}")
    return root


def _run(capsys, batch: Path, root: Path, *extra) -> None:
    code = main(["run", str(batch), "--webmorph", "--root", str(root), "-q", *extra])
    err = capsys.readouterr().err
    assert code == 0, err


def _face(root: Path, name: str):
    return ft.read_face(root / "composites" / f"{name}.jpg")


def _close(path: Path, expect, grey: float = 1.0) -> None:
    got = ft.read_face(path, load=True)
    # both as WebMorph would see them: 8-bit JPEG of the same pixels
    want = np.clip(np.rint(np.asarray(expect.image[:, :, :3]) * 255), 0, 255)
    have = np.clip(np.rint(got.image * 255), 0, 255)
    assert have.shape == want.shape, path
    assert np.abs(have - want).mean() <= grey, (path, np.abs(have - want).mean())
    assert np.abs(got.points - expect.points).max() < 1e-3, path


def _new_files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and not p.name.startswith(".")}


def test_batch_average_writes_where_webmorph_does_and_repetition_weights(project, webmorph_samples, capsys,
                                                                         tmp_path):
    root = tmp_path / "root"
    shutil.copytree(project, root)
    before = _new_files(root)
    _run(capsys, webmorph_samples / "batchAvg.txt", root)
    made = _new_files(root) - before
    assert {"avg_test/androgynous.jpg", "avg_test/3male1female.jpg"} <= made
    assert all(m.startswith("avg_test/") or m in ("manifest.jsonl", "report.html") for m in made), made
    f, m = _face(root, "f_multi"), _face(root, "m_multi")
    _close(root / "avg_test" / "3male1female.jpg", ft.average([f, m, m, m]))
    _close(root / "avg_test" / "androgynous.jpg", ft.average([m, f]))
    # and it is a weighting: three to one is not one to one
    once = ft.average([f, m]).image
    got = ft.read_face(root / "avg_test" / "3male1female.jpg", load=True).image
    assert np.abs(got - once).mean() * 255 > 2


def test_batch_transform_writes_at_the_root(project, webmorph_samples, capsys, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(project, root)
    _run(capsys, webmorph_samples / "batchTrans.txt", root)
    out = root / "trans_test"
    assert sorted(p.name for p in out.glob("*.jpg")) == sorted(
        ["female_fem50.jpg", "female_masc50.jpg", "male_fem50.jpg", "male_masc50.jpg", "f_wh_caric.jpg"])
    assert not (root / "batch_transform").exists()
    f, m, w = _face(root, "f_multi"), _face(root, "m_multi"), _face(root, "f_white")
    _close(out / "female_fem50.jpg", ft.transform(f, m, f, shape=0.5, colour=0, texture=0))
    _close(out / "male_masc50.jpg", ft.transform(m, m, f, shape=-0.5, colour=0, texture=0))
    _close(out / "f_wh_caric.jpg", ft.transform(w, f, w, shape=0.25, colour=0.25, texture=0.25))


def test_batch_edit_writes_every_output_as_the_verbs_would(project, webmorph_samples, capsys, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(project, root)
    _run(capsys, webmorph_samples / "batchEdit.txt", root)
    out = root / "edit_test"
    names = {p.name for p in out.glob("*.jpg")}
    assert len(names) == 38 and {"mask_nose.jpg", "mask_left_eye.jpg", "multi_5.jpg"} <= names
    face = lambda n: _face(root, n)  # noqa: E731
    frl = [float(v) for v in FRL_PUPILS.split(",")]
    _close(out / "align_frl.jpg", ft.align(face("f_easian"), to=[frl[:2], frl[2:]], size=(1350, 1350)))
    _close(out / "align_square.jpg", ft.align(face("f_african"), to=[(200, 300), (400, 300)], points=[0, 1],
                                             size=(600, 600)))
    _close(out / "resize_50_percent.jpg", ft.resize(face("f_white"), 0.5))
    _close(out / "resize_400px_tall.jpg", ft.resize(face("f_wasian"), height=400))
    _close(out / "rotate_90.jpg", ft.rotate(face("m_white"), -90, about="face", expand=True))  # clockwise
    _close(out / "crop_short.jpg", ft.pad(face("f_multi"), top=-300, right=0, bottom=-300, left=0))
    _close(out / "mask_nose.jpg", ft.mask(face("f_multi"), ["nose"], fill="white"))
    _close(out / "mask_left_eye.jpg", ft.mask(face("f_multi"), ["left_eye"], fill="white"))
    _close(out / "mask_red.jpg", ft.mask(face("f_multi"), ["face"], fill="rgb(255,0,0)", feather=10))
    _close(out / "sym_shape.jpg", ft.symmetrise(face("f_multi"), 1.0, 0.0))
    _close(out / "mirror.jpg", ft.mirror(face("f_multi")))
    # a chain in its order: crop twice
    twice = ft.pad(ft.pad(face("f_multi"), all=10, fill="rgb(255,0,0)"), all=10, fill="rgb(255,0,0)")
    _close(out / "multi_5.jpg", twice, grey=2.0)  # one more JPEG generation in the chain
    # DEFAULT: the pupils onto the batch's mean pupil positions (every row's image counted)
    from facetex.io.webmorph import read_batch

    rows = read_batch(webmorph_samples / "batchEdit.txt")[1:]
    got = ft.read_face(out / "align_default.jpg")
    i, j = got.layout.pupils
    pupils = [ft.read_tem((root / r[0].lstrip("/")).with_suffix(".tem")).points[[i, j]] for r in rows]
    assert np.abs(got.points[[i, j]] - np.mean(pupils, axis=0)).max() < 0.01


def test_convert_batch_writes_a_job_that_plans_the_same_items(project, webmorph_samples, tmp_path):
    from facetex.jobs.plan import load_job, read_toml

    for name in ("batchAvg.txt", "batchTrans.txt", "batchEdit.txt"):
        job = batch_to_job(webmorph_samples / name, project)
        toml = tmp_path / f"{name}.toml"
        toml.write_text(job_toml(job))
        direct = load_job(webmorph_samples / name, job)
        again = load_job(toml, read_toml(toml))
        assert [it.command_line() for it in direct.items()] == [it.command_line() for it in again.items()], name


@pytest.mark.parametrize("encoding", ["utf-8", "utf-8-sig", "utf-16", "cp1252"])
def test_batch_files_in_the_encodings_labs_save(project, tmp_path, capsys, encoding):
    text = ("trans-img\tfrom-img\tto-img\tshape\tcolor\ttexture\toutname\r"
            "/composites/f_multi.jpg\t/composites/m_multi.jpg\t/composites/f_multi.jpg\t50\t0\t0\t/t/café.jpg")
    batch = project / f"batch_{encoding}.txt"
    batch.write_bytes(text.encode(encoding))
    root = tmp_path / "root"
    shutil.copytree(project, root)
    _run(capsys, batch, root)
    assert (root / "t" / "café.jpg").exists()


def test_a_relative_or_missing_root_is_the_batch_files_folder(project, tmp_path, capsys, monkeypatch):
    root = tmp_path / "lab" / "project"
    shutil.copytree(project, root)
    batch = root / "sub" / "batchAvg.txt"
    batch.parent.mkdir()
    batch.write_text("/avg/one.jpg\r/composites/f_multi.jpg\r/composites/m_multi.jpg")
    monkeypatch.chdir(tmp_path)  # another folder: paths come from the batch file, not from here
    assert main(["run", str(batch.relative_to(tmp_path)), "--webmorph", "--root", "..", "-q"]) == 0
    assert (root / "avg" / "one.jpg").exists()
    (root / "composites" / "x").mkdir()
    local = root / "batchAvg.txt"
    local.write_text("/avg/two.jpg\r/composites/f_multi.jpg\r/composites/m_multi.jpg")
    assert main(["run", str(local), "--webmorph", "-q"]) == 0 and (root / "avg" / "two.jpg").exists()


@pytest.mark.parametrize("cell", ["/../outside.jpg", "/composites/../../outside.jpg"])
def test_nothing_a_batch_names_may_lie_outside_the_root(project, tmp_path, capsys, cell):
    root = tmp_path / "root"
    shutil.copytree(project, root)
    batch = root / "b.txt"
    batch.write_text(f"{cell}\r/composites/f_multi.jpg\r/composites/m_multi.jpg")
    code = main(["run", str(batch), "--webmorph", "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "outside the root" in err[0] and "b.txt" in err[0]
    assert not (tmp_path / "outside.jpg").exists()
