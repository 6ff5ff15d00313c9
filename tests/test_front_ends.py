"""One definition per verb: the command line, a job file and the Python call give the same outputs.

Every verb of the registry runs three ways on the same small faces (the
shipped prototypes at half size): ``facetex VERB ...``, a one-step job, and
the Python function under the command's name followed by the writer the verb
uses. The files are compared byte for byte; a job's PNGs carry one more
chunk (how the file was made), which is taken out first. The job layer's own
promises are checked here too: a step's settings reach its verb, and an item
is known by its typed values.
"""

from __future__ import annotations

import csv as csv_module
import hashlib
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

import facetex as ft
import training_templates
from facetex.cli import main
from facetex.io.images import write_image
from facetex.jobs.runner import MANIFEST

NAMES = ("young", "old", "young_textured", "old_textured")


def _without_provenance(data: bytes) -> bytes:
    """A PNG's bytes without the facetex text chunk a job adds (other files: as they are)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return data
    out, pos = [data[:8]], 8
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        chunk = data[pos:pos + 12 + n]
        if not (chunk[4:8] == b"tEXt" and chunk[8:16] == b"facetex\x00"):
            out.append(chunk)
        pos += 12 + n
    return b"".join(out)


def _files(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(_without_provenance(p.read_bytes())).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in (MANIFEST, "report.html")}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    for n in NAMES:
        ft.write_face(d / f"{n}.png", ft.resize(ft.read_face(training_templates.path(f"demo/{n}.png")), 0.5))
    # a photograph without its template, for delineate
    shutil.copy(training_templates.path("demo/young.png"), d / "photo.png")
    # a model of eight faces (the four and their mirror images) with an age each
    faces = [ft.read_face(d / f"{n}.png") for n in NAMES]
    for f in faces:
        ft.write_face(d / f"m_{f.name}.png", ft.mirror(f))
    ages = {"young": 20, "old": 40, "young_textured": 21, "old_textured": 41}
    (d / "ages.csv").write_text("face_id,age\n" + "".join(f"{p}{n},{a}\n" for n, a in ages.items()
                                                          for p in ("", "m_")))
    assert main(["model", "build", *[str(d / f"{p}{n}.png") for p in ("", "m_") for n in NAMES], "--covariates",
                 str(d / "ages.csv"), "-o", str(d / "model.npz"), "-q"]) == 0
    return d


def _face(d, n):
    return ft.read_face(d / f"{n}.png")


def _write(out: Path, name: str, face) -> None:
    ft.write_face(out / name, face)


#: verb -> (command-line arguments after the verb, the job step's keys, the Python call writing into ``out``).
#: ``{d}`` is the inputs folder, ``{o}`` the output folder. The command line and the job write the same names.
CASES = {
    "average": (["{d}/young.png", "{d}/old.png", "--texture", "-o", "{o}/p.png"],
                {"inputs": ["{d}/young.png", "{d}/old.png"], "texture": True, "output": "p.png"},
                lambda d, o: _write(o, "p.png", ft.average([_face(d, "young"), _face(d, "old")], texture=True))),
    "transform": (["{d}/young.png", "--from", "{d}/young_textured.png", "--to", "{d}/old_textured.png", "--shape",
                   "0.5", "-o", "{o}/t.png"],
                  {"inputs": ["{d}/young.png"], "from": "{d}/young_textured.png", "to": "{d}/old_textured.png",
                   "shape": 0.5, "output": "t.png"},
                  lambda d, o: _write(o, "t.png", ft.transform(_face(d, "young"), _face(d, "young_textured"),
                                                               _face(d, "old_textured"), shape=0.5))),
    "texture-plot": (["{d}/young.png", "{d}/young_textured.png", "{d}/old.png", "-o", "{o}/plot.png"],
                     {"inputs": ["{d}/young.png", "{d}/young_textured.png", "{d}/old.png"], "output": "plot.png"},
                     lambda d, o: write_image(o / "plot.png", ft.texture_plot(
                         _face(d, "young"), [_face(d, "young_textured"), _face(d, "old")]).figure)),
    "delineate": (["{d}/photo.png", "-o", "{o}/tems", "--overwrite"],
                  {"inputs": ["{d}/photo.png"], "output": "tems"},
                  lambda d, o: ft.write_tem(_mk(o / "tems") / "photo.tem",
                                            ft.delineate(ft.read_image(d / "photo.png"))[0].face.template)),
    "train-asm": (["{d}/young.png", "{d}/old.png", "{d}/young_textured.png", "{d}/old_textured.png", "-o",
                   "{o}/asm.npz"],
                  {"inputs": ["{d}/young.png", "{d}/old.png", "{d}/young_textured.png", "{d}/old_textured.png"],
                   "output": "asm.npz"},
                  lambda d, o: ft.train_asm([_face(d, n) for n in NAMES]).save(o / "asm.npz")),
    "eval-asm": (["{d}/young.png"], {"inputs": ["{d}/young.png"]},
                 lambda d, o: print("\n".join(ft.eval_asm([_face(d, "young")]).lines()))),
    "mirror": (["{d}/old.png", "-o", "{o}/x.png"], {"inputs": ["{d}/old.png"], "output": "x.png"},
               lambda d, o: _write(o, "x.png", ft.mirror(_face(d, "old")))),
    "symmetrise": (["{d}/old.png", "--colour", "0.5", "-o", "{o}/x.png"],
                   {"inputs": ["{d}/old.png"], "colour": 0.5, "output": "x.png"},
                   lambda d, o: _write(o, "x.png", ft.symmetrise(_face(d, "old"), colour=0.5))),
    "caricature": (["{d}/old.png", "--norm", "{d}/young.png", "--amount", "0.3", "-o", "{o}/x.png"],
                   {"inputs": ["{d}/old.png"], "norm": "{d}/young.png", "amount": 0.3, "output": "x.png"},
                   lambda d, o: _write(o, "x.png", ft.caricature(_face(d, "old"), _face(d, "young"), 0.3))),
    "mask": (["{d}/old.png", "--regions", "face,ears", "--fill", "black", "--feather", "3", "-o", "{o}/x.png"],
             {"inputs": ["{d}/old.png"], "regions": ["face", "ears"], "fill": "black", "feather": 3, "output": "x.png"},
             lambda d, o: _write(o, "x.png", ft.mask(_face(d, "old"), ["face", "ears"], fill="black", feather=3))),
    "align": (["{d}/old.png", "{d}/young.png", "-o", "{o}/al", "--procrustes"],
              {"inputs": ["{d}/old.png", "{d}/young.png"], "procrustes": True, "output": "al"},
              lambda d, o: [_write(_mk(o / "al"), f"{f.name}.png", f)
                            for f in ft.align([_face(d, "old"), _face(d, "young")], procrustes=True)]),
    "crop": (["{d}/old.png", "--box", "10,20,200,220", "-o", "{o}/x.png"],
             {"inputs": ["{d}/old.png"], "box": [10, 20, 200, 220], "output": "x.png"},
             lambda d, o: _write(o, "x.png", ft.crop(_face(d, "old"), (10, 20, 200, 220)))),
    "pad": (["{d}/old.png", "--all", "5", "--left", "20", "-o", "{o}/x.png"],
            {"inputs": ["{d}/old.png"], "all": 5, "left": 20, "output": "x.png"},
            lambda d, o: _write(o, "x.png", ft.pad(_face(d, "old"), all=5, left=20))),
    "resize": (["{d}/old.png", "--scale", "0.5", "-o", "{o}/x.png"],
               {"inputs": ["{d}/old.png"], "scale": 0.5, "output": "x.png"},
               lambda d, o: _write(o, "x.png", ft.resize(_face(d, "old"), 0.5))),
    "rotate": (["{d}/old.png", "--degrees", "7", "--about", "face", "-o", "{o}/x.png"],
               {"inputs": ["{d}/old.png"], "degrees": 7, "about": "face", "output": "x.png"},
               lambda d, o: _write(o, "x.png", ft.rotate(_face(d, "old"), 7, about="face"))),
    "draw": (["{d}/old.png", "--indices", "-o", "{o}/x.png"],
             {"inputs": ["{d}/old.png"], "indices": True, "output": "x.png"},
             lambda d, o: _write(o, "x.png", ft.draw(_face(d, "old"), indices=True))),
    "label": (["{d}/old.png", "--text", "hi", "--position", "bottom", "-o", "{o}/x.png"],
              {"inputs": ["{d}/old.png"], "text": "hi", "position": "bottom", "output": "x.png"},
              lambda d, o: _write(o, "x.png", ft.label(_face(d, "old"), "hi", position="bottom"))),
    "sheet": (["{d}/old.png", "{d}/young.png", "{d}/young_textured.png", "--columns", "2", "-o", "{o}/s.png"],
              {"inputs": ["{d}/old.png", "{d}/young.png", "{d}/young_textured.png"], "columns": 2,
               "output": "s.png"},
              lambda d, o: write_image(o / "s.png", ft.sheet([_face(d, n) for n in ("old", "young",
                                                                                      "young_textured")],
                                                             columns=2))),
    "continuum": (["{d}/young.png", "{d}/old.png", "--steps", "3", "-o", "{o}/c"],
                  {"inputs": ["{d}/young.png", "{d}/old.png"], "steps": 3, "output": "c"},
                  lambda d, o: [_write(_mk(o / "c"), f"young-old_{k}.png", f)
                                for k, f in enumerate(ft.continuum(_face(d, "young"), _face(d, "old"), 3))]),
    "loop": (["{d}/young.png", "{d}/old.png", "--steps", "3", "--no-texture", "-o", "{o}/l"],
             {"inputs": ["{d}/young.png", "{d}/old.png"], "steps": 3, "texture": False, "output": "l"},
             lambda d, o: [_write(_mk(o / "l"), f"loop_{k}.png", f)
                           for k, f in enumerate(ft.loop([_face(d, "young"), _face(d, "old")], 3, texture=False))]),
    "model build": (["{d}/young.png", "{d}/old.png", "{d}/young_textured.png", "{d}/old_textured.png", "-o",
                     "{o}/m.npz"],
                    {"inputs": ["{d}/young.png", "{d}/old.png", "{d}/young_textured.png", "{d}/old_textured.png"],
                     "output": "m.npz"},
                    lambda d, o: ft.model_build([_face(d, n) for n in NAMES]).save(o / "m.npz")),
    "model project": (["{d}/model.npz", "{d}/old.png", "-o", "{o}/scores.csv"],
                      {"model": "{d}/model.npz", "inputs": ["{d}/old.png"], "output": "scores.csv"}, None),
    "model direction": (["{o}/model.npz", "--covariate", "age", "--repeats", "2"],
                        {"model": "{d}/model.npz", "covariate": "age", "repeats": 2, "output": "model.npz"},
                        lambda d, o: _direction(o / "model.npz")),
    "model compare": (["{d}/model.npz", "--covariate", "age", "--permutations", "50", "-o", "{o}/effects"],
                      {"model": "{d}/model.npz", "covariate": "age", "permutations": 50, "output": "effects"}, None),
    "model render": (["{d}/model.npz", "--shape-pc", "1=2", "-o", "{o}/r.png"],
                     {"model": "{d}/model.npz", "shape_pc": ["1=2"], "output": "r.png"},
                     lambda d, o: _write(o, "r.png", ft.model_render(ft.FaceModel.load(d / "model.npz"),
                                                                     shape_pc={0: 2.0}))),
    "model modes": (["{d}/model.npz", "--n", "1", "-o", "{o}/modes.png"],
                    {"model": "{d}/model.npz", "n": 1, "output": "modes.png"},
                    lambda d, o: write_image(o / "modes.png", ft.model_modes(ft.FaceModel.load(d / "model.npz"),
                                                                             n=1))),
    "model sample": (["{d}/model.npz", "-n", "2", "--seed", "3", "-o", "{o}/samples"],
                     {"model": "{d}/model.npz", "n": 2, "seed": 3, "output": "samples"},
                     lambda d, o: [_write(_mk(o / "samples"), f"sample_{k + 1:04d}.png", f)
                                   for k, f in enumerate(ft.model_sample(ft.FaceModel.load(d / "model.npz"), 2,
                                                                         seed=3))]),
}


def _mk(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _direction(path: Path) -> None:
    model = ft.FaceModel.load(path)
    ft.model_direction(model, "age", repeats=2)
    model.save(path)


def _fill(v, d: Path, o: Path):
    if isinstance(v, str):
        return v.replace("{d}", str(d)).replace("{o}", str(o))
    if isinstance(v, list):
        return [_fill(x, d, o) for x in v]
    return v


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


def test_every_verb_is_compared():
    from facetex.verbs import verbs

    assert set(CASES) == set(verbs())


def _prepare(case: str, folder: Path, d: Path) -> None:
    folder.mkdir(parents=True)
    if case == "model direction" and folder.name != "job":  # without -o it updates the model it is given
        shutil.copy(d / "model.npz", folder / "model.npz")


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_command_line_a_job_and_python_give_the_same_files(case, inputs, tmp_path, capsys):
    argv, step, python = CASES[case]
    d = inputs
    cli, job, py = tmp_path / "cli", tmp_path / "job", tmp_path / "py"
    for folder in (cli, job, py):
        _prepare(case, folder, d)

    assert main([*case.split(), *_fill(argv, d, cli), "-q"]) == 0
    cli_out = capsys.readouterr().out

    keys = {k: _fill(v, d, job) for k, v in step.items()}
    lines = ["[job]", f"output = {_toml(str(job))}", "[[step]]", 'name = "s"',
             f"verb = {_toml(case.replace(' ', '-'))}"]
    lines += [f"{k} = {_toml(v)}" for k, v in keys.items()]
    (tmp_path / "job.toml").write_text("\n".join(lines) + "\n")
    assert main(["run", str(tmp_path / "job.toml"), "-q"]) == 0, capsys.readouterr().err
    job_out = capsys.readouterr().out

    got_cli, got_job = _files(cli), _files(job)
    if case == "delineate":  # a job's delineations always carry their photograph (a face later steps use)
        assert set(got_cli) == set(got_job)
    assert got_cli == got_job, case
    if case == "eval-asm":  # a report, not a file: the same lines
        assert cli_out.strip() and cli_out.strip() == job_out.strip()
    if case == "model compare":  # a table of the library's numbers, and figures of them
        rows = list(csv_module.DictReader(open(cli / "effects" / "effects.csv")))
        want = ft.model_compare(ft.FaceModel.load(d / "model.npz"), "age", permutations=50).rows()
        assert [(r["part"], r["feature"]) for r in rows] == [(w["part"], w["feature"]) for w in want]
        for key in ("effect", "p", "q", "p_fwe"):
            np.testing.assert_allclose([float(r[key]) for r in rows], [w[key] for w in want], rtol=1e-5,
                                       atol=1e-9)
        return
    if python is None:  # the verb formats a table of the library's numbers: compare the numbers
        _compare_project(cli / "scores.csv", d)
        return
    python(d, py)
    py_out = capsys.readouterr().out
    if case == "eval-asm":
        assert py_out.strip() == cli_out.strip()
        return
    got_py = _files(py)
    assert got_py, case
    # Python writes the verb's main files; the command line's extra tables (CSV) come from the same numbers
    assert {k: got_cli[k] for k in got_py} == got_py, case


def _compare_project(csv: Path, d: Path) -> None:
    rows = [r.split(",") for r in csv.read_text().splitlines()]
    scores = ft.model_project(ft.FaceModel.load(d / "model.npz"), [_face(d, "old")])["old"]
    want = np.concatenate([scores[p] for p in ("shape", "colour", "texture")])
    assert rows[1][0] == "old"
    assert np.allclose([float(x) for x in rows[1][1:]], want, rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------- the job layer's promises

def _one_step_job(tmp_path: Path, extra: str, out: str = "out") -> Path:
    src = training_templates.path("demo")
    job = tmp_path / "job.toml"
    job.write_text(f"""[job]
output = "{out}"
[[step]]
name = "older"
verb = "transform"
inputs = ["{src}/young.png"]
from = "{src}/young.png"
to = "{src}/old.png"
texture = 0
{extra}
""")
    return job


def test_a_steps_pixel_limit_reaches_its_verb(tmp_path, capsys):
    job = _one_step_job(tmp_path, "max_pixels = 10")
    code = main(["run", str(job)])
    err = capsys.readouterr().err
    assert code == 1 and "young.png" in err and "pixels" in err and "Traceback" not in err
    assert not list((tmp_path / "out").glob("older/*.png"))
    # the same job without the limit makes the face
    job = _one_step_job(tmp_path, "")
    assert main(["run", str(job), "-q"]) == 0 and (tmp_path / "out" / "older" / "young.png").exists()


def test_an_item_is_known_by_its_typed_values(tmp_path, capsys):
    job = _one_step_job(tmp_path, "shape = 1.0")
    assert main(["run", str(job)]) == 0
    assert "1 done" in capsys.readouterr().out
    job = _one_step_job(tmp_path, "shape = 1")  # the same value written as a whole number
    assert main(["run", str(job)]) == 0
    assert "0 done, 1 skipped" in capsys.readouterr().out
    job = _one_step_job(tmp_path, "shape = 0.5")  # a different value: made again
    assert main(["run", str(job)]) == 0
    assert "1 done" in capsys.readouterr().out


def test_every_job_option_reaches_the_verb_or_is_refused(tmp_path, capsys):
    job = _one_step_job(tmp_path, "shpae = 0.5")
    assert main(["run", str(job)]) == 1
    err = capsys.readouterr().err
    assert "shpae" in err and "nothing was run" in err
