"""Hostile inputs, round 3: job files, WebMorph batch files, the face model's commands and photographs.

As in ``tests/test_hostile.py``, every case is a real ``facetex`` process on files made on the fly, and
asserts the exit code, exactly one ``facetex: error:`` line (naming the file, step, line or key at fault),
no traceback, the inputs unchanged, nothing written, and bounded time and memory. A job's problems are
listed under its one error line, each naming its step.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import facetex as ft
import training_templates
from test_hostile import MAX_MB, MAX_SECONDS, facetex, tree

NAMES = ("young", "old", "young_textured", "old_textured")


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """Inputs of every kind, read-only for the cases: small faces, a model, tables, a WebMorph project."""
    d = tmp_path_factory.mktemp("lab3")
    faces = d / "faces"
    faces.mkdir()
    for n in NAMES:
        f = ft.resize(ft.read_face(training_templates.path(f"demo/{n}.png")), 0.25)
        ft.write_face(faces / f"{n}.png", f)
        ft.write_face(faces / f"m_{n}.png", ft.mirror(f))
    ages = {"young": 20, "old": 40, "young_textured": 21, "old_textured": 41}
    (d / "cov.csv").write_text("face_id,age,sex,const\n" + "".join(
        f"{p}{n},{a},{'f' if n == 'old' and p == '' else 'm'},7\n" for n, a in ages.items() for p in ("", "m_")))
    from facetex.cli import main

    assert main(["model", "build", str(faces), "--covariates", str(d / "cov.csv"), "-o", str(d / "model.npz"),
                 "-q"]) == 0
    assert main(["model", "direction", str(d / "model.npz"), "--covariate", "age", "--repeats", "2", "-q"]) == 0
    (d / "model_cut.npz").write_bytes((d / "model.npz").read_bytes()[:4000])
    (d / "cov_noid.csv").write_text("name,age\nyoung,20\n")
    # tables for job steps
    young, old = faces / "young.png", faces / "old.png"
    (d / "table_no_to.csv").write_text(f"subject,from\n{young},{young}\n")
    (d / "table_header_only.csv").write_text("subject,from,to\n")
    (d / "table_nul.csv").write_bytes(f"subject,from,to\n{young},{young},{old}\n".encode("utf-16-le"))
    (d / "table_big_cell.csv").write_text("subject,from,to\n" + "x" * 200_000 + f",{young},{old}\n")
    # a WebMorph project
    comp = d / "project" / "composites"
    comp.mkdir(parents=True)
    for n in NAMES:
        for ext in (".png", ".tem"):
            shutil.copy(faces / f"{n}{ext}", comp / f"{n}{ext}")
    (d / "sub").mkdir()
    (d / "sub" / "inner").mkdir()
    from skimage import data

    ft.write_image(d / "coffee.png", data.coffee().astype(np.float32) / 255)
    return d


def _job(lab: Path, out: Path, body: str, job: str = "") -> str:
    f = lab / "faces"
    return (f"[job]\noutput = \"{out}\"\n{job}\n" + body).replace("{f}", str(f)).replace("{lab}", str(lab))


STEP = '[[step]]\nname = "s"\nverb = "mirror"\ninputs = ["{f}/young.png"]\n'
TRANSFORM = '[[step]]\nname = "t"\nverb = "transform"\ninputs = ["{f}/young.png"]\nfrom = "{f}/young.png"\n'

#: (name, job file text (a callable of lab, out), extra argv, text the errors must contain)
JOBS = [
    ("unknown [job] key", lambda lab, out: _job(lab, out, STEP, "outptu = 'x'"), [], "outptu"),
    ("unknown section", lambda lab, out: _job(lab, out, STEP) + "[jobs]\nx = 1\n", [], "[jobs]"),
    ("nested too deeply", lambda lab, out: _job(lab, out, STEP) + "deep = " + "[" * 3000 + "]" * 3000 + "\n",
     [], "job.toml"),
    ("@step/NAME names nothing", lambda lab, out: _job(lab, out, STEP + '[[step]]\nname = "u"\nverb = "mirror"\n'
                                                       'inputs = ["@s/nobody.png"]\n'), [], "nobody.png"),
    ("output outside the output folder", lambda lab, out: _job(lab, out, STEP.replace(
        'inputs', 'output = "../escaped"\ninputs')), [], "outside the job's output folder"),
    ("output over the manifest", lambda lab, out: _job(lab, out, '[[step]]\nname = "a"\nverb = "average"\n'
                                                       'inputs = ["{f}/young.png", "{f}/old.png"]\n'
                                                       'output = "manifest.jsonl"\n'), [], "manifest.jsonl"),
    ("output over the report", lambda lab, out: _job(lab, out, '[[step]]\nname = "a"\nverb = "average"\n'
                                                     'inputs = ["{f}/young.png", "{f}/old.png"]\n'
                                                     'output = "report.html"\n'), [], "report.html"),
    ("a table row without to", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\n'
                                                     'table = "{lab}/table_no_to.csv"\n'), [], "destination"),
    ("a header-only table", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\n'
                                                  'table = "{lab}/table_header_only.csv"\n'), [], "no rows"),
    ("a table with NUL bytes", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\n'
                                                     'table = "{lab}/table_nul.csv"\n'), [], "NUL"),
    ("a table cell over 128 KB", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\n'
                                                       'table = "{lab}/table_big_cell.csv"\n'), [], "128 KB"),
    ("a missing table", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\n'
                                              'table = "{lab}/nope.csv"\n'), [], "nope.csv"),
    ("rows and table", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\nrows = []\n'
                                             'table = "{lab}/table_no_to.csv"\n'), [], "not both"),
    ("rows not tables", lambda lab, out: _job(lab, out, '[[step]]\nname = "t"\nverb = "transform"\n'
                                              'rows = [1, 2]\n'), [], "rows must be a list of tables"),
    ("inputs not a list", lambda lab, out: _job(lab, out, STEP.replace('inputs = ["{f}/young.png"]', 'inputs = 5')),
     [], "needs inputs"),
    ("unknown verb", lambda lab, out: _job(lab, out, STEP.replace('"mirror"', '"frobnicate"')), [], "frobnicate"),
    ("no inputs", lambda lab, out: _job(lab, out, '[[step]]\nname = "s"\nverb = "mirror"\n'), [], "needs inputs"),
    ("unknown option", lambda lab, out: _job(lab, out, STEP + 'colour_of_mask = "red"\n'), [], "colour_of_mask"),
    ("amount of the wrong type", lambda lab, out: _job(lab, out, TRANSFORM + 'to = "{f}/old.png"\n'
                                                      'shape = "lots"\n'), [], "shape"),
    ("amount out of range", lambda lab, out: _job(lab, out, TRANSFORM + 'to = "{f}/old.png"\nshape = 1e9\n'),
     [], "shape"),
    ("two steps of one name", lambda lab, out: _job(lab, out, STEP + STEP), [], "two steps have this name"),
    ("a pixel limit of 0", lambda lab, out: _job(lab, out, STEP, "max_pixels = 0"), [], "max_pixels"),
    ("negative workers", lambda lab, out: _job(lab, out, STEP + "workers = -3\n"), [], "workers"),
    ("a circle", lambda lab, out: _job(lab, out, '[[step]]\nname = "a"\nverb = "mirror"\ninputs = ["@b"]\n'
                                       '[[step]]\nname = "b"\nverb = "mirror"\ninputs = ["@a"]\n'), [], "circle"),
    ("a step that is not a table", lambda lab, out: "step = [1]\n" + _job(lab, out, ""), [], "must be a table"),
    ("no steps", lambda lab, out: _job(lab, out, ""), [], "at least one [[step]]"),
    ("many faces to one image name", lambda lab, out: _job(lab, out, STEP.replace(
        '["{f}/young.png"]', '["{f}/young.png", "{f}/old.png"]').replace("inputs", 'output = "x.png"\ninputs')),
     [], "x.png"),
    ("two steps write one file", lambda lab, out: _job(lab, out, STEP.replace('inputs', 'output = "same"\ninputs')
                                                       + STEP.replace('"s"', '"s2"').replace(
                                                           'inputs', 'output = "same"\ninputs')), [], "writes"),
    ("the job file is not UTF-8", None, [], "UTF-8"),
    ("a NUL byte in the job file", None, [], "job.toml"),
    ("--jobs -1", lambda lab, out: _job(lab, out, STEP), ["--jobs", "-1"], "--jobs"),
    ("--jobs abc", lambda lab, out: _job(lab, out, STEP), ["--jobs", "abc"], "--jobs"),
]


@pytest.mark.parametrize("name, text, extra, needle", JOBS, ids=[c[0] for c in JOBS])
def test_a_bad_job_is_one_error_and_runs_nothing(lab, tmp_path, name, text, extra, needle):
    out = tmp_path / "out"
    job = tmp_path / "job.toml"
    if name == "the job file is not UTF-8":
        job.write_bytes(_job(lab, out, STEP).encode("utf-16"))
    elif name == "a NUL byte in the job file":
        job.write_bytes(_job(lab, out, STEP).encode() + b"\x00x = 1\n")
    else:
        job.write_text(text(lab, out))
    _check(lab, tmp_path, facetex("run", job, *extra, cwd=lab), needle, out)


def _check(lab: Path, tmp_path: Path, res, needle: str, out: Path, code: int = 1, before=None) -> None:
    assert res.code == code, (res.code, res.err)
    assert "Traceback" not in res.err and "Traceback" not in res.out, res.err
    errors = [ln for ln in res.err.splitlines() if ln.startswith("facetex: error:")]
    assert len(errors) == 1, res.err
    assert needle in res.err, res.err
    others = [ln for ln in res.err.splitlines() if ln.strip() and not ln.startswith(("facetex: ", "  "))]
    assert not others, res.err
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()], list(out.rglob("*"))
    assert res.seconds < MAX_SECONDS and res.peak_mb < MAX_MB, (res.seconds, res.peak_mb)


# --------------------------------------------------------------------------- WebMorph batch files

TRANS_HEAD = "trans-img\tfrom-img\tto-img\tshape\tcolor\ttexture\toutname\r"
ROW = "/composites/young.png\t/composites/young.png\t/composites/old.png\t50\t50\t0\t/t/a.png"
EDIT_HEAD = "image\talign\tresize\trotate\tcrop\tmask\tsym\tmirror\torder\toutname\r"
EDIT = "/composites/young.png\tFALSE\tFALSE\tFALSE\tFALSE\tFALSE\tFALSE\tTRUE\t\t/e/m.png"

BATCHES = [
    ("a path outside the root", (TRANS_HEAD + ROW.replace("/composites/old.png", "/../../etc/passwd")).encode(),
     "outside the root"),
    ("a transform row without outname", (TRANS_HEAD + ROW.replace("/t/a.png", "")).encode(), "no outname"),
    ("an amount that is no number", (TRANS_HEAD + ROW.replace("\t50\t50", "\tabc\t50")).encode(), "'abc'"),
    ("an absurd amount", (TRANS_HEAD + ROW.replace("\t50\t50", "\t1e9\t50")).encode(), "out of range"),
    ("an edit without an outname column", (EDIT_HEAD.replace("\toutname", "") + EDIT.rsplit("\t", 1)[0]).encode(),
     "outname column"),
    ("an unknown mask", (EDIT_HEAD + EDIT.replace("FALSE\tFALSE\tTRUE", "(snout),0\tFALSE\tFALSE")).encode(),
     "snout"),
    ("an unknown edit in order", (EDIT_HEAD + EDIT.replace("TRUE\t\t", "TRUE\tmirror,twirl\t")).encode(), "twirl"),
    ("an align of five numbers", (EDIT_HEAD + EDIT.replace("/composites/young.png\tFALSE",
                                                           "/composites/young.png\t0,1,2,3,4")).encode(),
     "8 numbers"),
    ("a resize mixing percent and pixels",
     (EDIT_HEAD + EDIT.replace("/composites/young.png\tFALSE\tFALSE", "/composites/young.png\tFALSE\t50%,30px")
      ).encode(), "mixes"),
    ("an edit row with nothing to do", (EDIT_HEAD + EDIT.replace("TRUE", "FALSE")).encode(), "no edit"),
    ("an average column without images", b"/avg/a.png\t/avg/b.png\r/composites/young.png\t", "lists no images"),
    ("an empty batch file", b"", "empty"),
    ("a binary file", b"\x00\x01\x02\x03" * 40, "NUL"),
    ("an image that is not there", (TRANS_HEAD + ROW.replace("young.png\t/composites/old", "nobody.png\t"
                                                             "/composites/old")).encode(), "nobody.png"),
    ("a control character in a name", (TRANS_HEAD + ROW.replace("/t/a.png", "/t/a\x07.png")).encode(),
     "control character"),
]


@pytest.mark.parametrize("name, data, needle", BATCHES, ids=[c[0] for c in BATCHES])
def test_a_bad_batch_file_is_one_error_and_runs_nothing(lab, tmp_path, name, data, needle):
    root = tmp_path / "root"
    shutil.copytree(lab / "project", root)
    batch = tmp_path / "batch.txt"
    batch.write_bytes(data)
    before = tree(root)
    res = facetex("run", batch, "--webmorph", "--root", root, cwd=tmp_path)
    _check(lab, tmp_path, res, needle, tmp_path / "none")
    assert tree(root) == before


def test_a_missing_root_and_a_toml_name_are_one_error(lab, tmp_path):
    batch = tmp_path / "batch.txt"
    batch.write_bytes((TRANS_HEAD + ROW).encode())
    res = facetex("run", batch, "--webmorph", "--root", tmp_path / "no_project", cwd=tmp_path)
    _check(lab, tmp_path, res, "no_project", tmp_path / "none")
    res = facetex("convert-batch", batch, "-o", tmp_path / "job.txt", "--root", lab / "project", cwd=tmp_path)
    _check(lab, tmp_path, res, ".toml", tmp_path / "none")
    assert not (tmp_path / "job.txt").exists()


# --------------------------------------------------------------------------- the face model's commands

MODEL_CASES = [
    ("direction: a level with too few faces", ["model", "direction", "{m}", "--covariate", "sex"],
     "at least 5 faces of each"),
    ("direction: an unknown covariate", ["model", "direction", "{m}", "--covariate", "height"], "height"),
    ("direction: a constant covariate", ["model", "direction", "{m}", "--covariate", "const"], "1 distinct"),
    ("render: values too far to draw", ["model", "render", "{m}", "--shape-pc", "1=1000", "--no-clamp", "-o",
                                        "{out}/r.png"], "r.tem"),
    ("render: a component that is no number", ["model", "render", "{m}", "--shape-pc", "abc", "-o",
                                               "{out}/r.png"], "--shape-pc"),
    ("render: a component the model lacks", ["model", "render", "{m}", "--shape-pc", "99=1", "-o", "{out}/r.png"],
     "99"),
    ("modes: sd NaN", ["model", "modes", "{m}", "--sd", "nan", "-o", "{out}/x.png"], "--sd"),
    ("modes: sd infinite", ["model", "modes", "{m}", "--sd", "inf", "-o", "{out}/x.png"], "--sd"),
    ("sample: none", ["model", "sample", "{m}", "-n", "0", "-o", "{out}/s"], "-n"),
    ("build: two faces", ["model", "build", "faces/young.png", "faces/old.png", "-o", "{out}/m.npz"], "3 faces"),
    ("build: covariates without the id column", ["model", "build", "faces", "--covariates", "cov_noid.csv", "-o",
                                                 "{out}/m.npz"], "face_id"),
    ("build: not an .npz name", ["model", "build", "faces", "-o", "{out}/m.txt"], "m.txt"),
    ("a cut-off model file", ["model", "render", "model_cut.npz", "-o", "{out}/r.png"], "model_cut.npz"),
    ("transform along an unknown covariate", ["transform", "faces/young.png", "--model", "{m}", "--along",
                                              "height=+3", "-o", "{out}/t.png"], "height"),
    ("transform along a covariate without amount", ["transform", "faces/young.png", "--model", "{m}", "--along",
                                                    "age", "-o", "{out}/t.png"], "COVARIATE=AMOUNT"),
    ("transform along an absurd amount", ["transform", "faces/young.png", "--model", "{m}", "--along",
                                          "age=+1e12", "-o", "{out}/t.png"], "--along"),
]


@pytest.mark.parametrize("name, argv, needle", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_a_bad_model_command_is_one_error(lab, tmp_path, name, argv, needle):
    out = tmp_path / "out"
    model = tmp_path / "model.npz"  # a copy: direction would store into the file it is given
    shutil.copy(lab / "model.npz", model)
    before = tree(lab)
    saved = model.read_bytes()
    res = facetex(*[a.replace("{out}", str(out)).replace("{m}", str(model)) for a in argv], cwd=lab)
    _check(lab, tmp_path, res, needle, out)
    assert tree(lab) == before and model.read_bytes() == saved


# --------------------------------------------------------------------------- photographs

PHOTO_CASES = [
    ("a photograph of no face", ["delineate", "coffee.png", "-o", "{out}"], "no face found"),
    ("pupils of three numbers", ["delineate", "coffee.png", "--pupils", "1,2,3", "-o", "{out}"], "--pupils"),
    ("a folder of folders", ["delineate", "sub", "-o", "{out}"], "not searched"),
    ("a verb on a folder of folders", ["mirror", "sub", "-o", "{out}"], "not searched"),
]


@pytest.mark.parametrize("name, argv, needle", PHOTO_CASES, ids=[c[0] for c in PHOTO_CASES])
def test_a_bad_photograph_is_one_error(lab, tmp_path, name, argv, needle):
    out = tmp_path / "out"
    before = tree(lab)
    res = facetex(*[a.replace("{out}", str(out)) for a in argv], cwd=lab)
    _check(lab, tmp_path, res, needle, out)
    assert tree(lab) == before


def test_the_round_has_sixty_cases():
    assert len(JOBS) + len(BATCHES) + 2 + len(MODEL_CASES) + len(PHOTO_CASES) >= 60


def test_a_damaged_manifest_is_survived(lab, tmp_path):
    out = tmp_path / "out"
    job = tmp_path / "job.toml"
    job.write_text(_job(lab, out, STEP))
    assert facetex("run", job, "-q", cwd=lab).code == 0
    manifest = out / "manifest.jsonl"
    good = manifest.read_text()
    manifest.write_text('42\nnull\n{"key": 1}\n{"key": "x", "status": "done", "outputs": '
                        '[{"file": "/dev/zero", "sha256": "0"}]}\n' + good + '{"cut": ')
    res = facetex("run", job, cwd=lab, timeout=60)
    assert res.code == 0 and "Traceback" not in res.err, res.err
    assert "damaged line" in res.err and "0 done, 1 skipped" in res.out
    # the next append starts on a line of its own: the cut line does not swallow it
    (out / "s" / "young.png").unlink()
    assert facetex("run", job, "-q", cwd=lab).code == 0
    last = manifest.read_text().splitlines()[-1]
    import json

    assert json.loads(last)["status"] == "done"
