"""Job files end to end: a study from photographs to stimuli, validation, resume, WebMorph batches, Dask."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import training_templates
from facetex.cli.commands import main
from facetex.io.faces import read_face
from facetex.io.images import to_uint8
from facetex.jobs.runner import MANIFEST, read_provenance

ROOT = Path(__file__).resolve().parents[1]
DEMO = training_templates.path("demo")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in (MANIFEST, "report.html")}


STUDY = """
[job]
output = "out"

[[step]]
name = "delineated"
verb = "delineate"
inputs = ["photos/*.jpg"]

[[step]]
name = "average"
verb = "average"
inputs = ["@delineated"]
output = "average.png"

[[step]]
name = "older"
verb = "transform"
inputs = ["@delineated"]
from = "{demo}/young.png"
to = "{demo}/old.png"
texture = 0

[[step]]
name = "morph"
verb = "continuum"
inputs = ["@delineated/{a}", "@delineated/{b}"]
steps = 5
no_texture = true

[[step]]
name = "masked"
verb = "mask"
inputs = ["@older"]
regions = ["face", "neck", "ears"]

[[step]]
name = "aligned"
verb = "align"
inputs = ["@masked"]
to = [500, 600, 850, 600]
size = [1350, 1350]
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory, london):
    """Ten London photographs without their templates, and the job that makes a study of them."""
    d = tmp_path_factory.mktemp("study")
    (d / "photos").mkdir()
    photos = sorted(london.glob("*_03.jpg"))[:10]
    for p in photos:
        shutil.copy(p, d / "photos" / p.name)
    (d / "job.toml").write_text(STUDY.format(demo=DEMO, a=photos[0].name, b=photos[1].name))
    return d


def test_a_study_from_photographs_to_stimuli(study, capsys):
    code, out, err = run(capsys, "run", study / "job.toml", "--jobs", "2")
    assert code == 0, err
    assert "0 failed" in out
    o = study / "out"
    names = sorted(p.name for p in (study / "photos").glob("*.jpg"))
    assert sorted(p.name for p in (o / "delineated").glob("*.jpg")) == names
    assert all(read_face(o / "delineated" / n).template.n_points == 189 for n in names)
    assert len(list((o / "older").glob("*.png"))) == 10 and len(list((o / "morph").glob("*.png"))) == 5
    # The same operations through the API give the same pixels.
    from facetex.geometry.affine import align
    from facetex.geometry.masks import mask
    from facetex.synthesis.transform import transform

    young, old = read_face(DEMO / "young.png"), read_face(DEMO / "old.png")
    steps = [("delineated", "older", lambda f: transform(f, young, old, texture=0)),
             ("older", "masked", lambda f: mask(f, ["face", "neck", "ears"])),
             ("masked", "aligned", lambda f: align(f, to=[(500, 600), (850, 600)], size=(1350, 1350)))]
    for n in names[:3]:
        stem = n.replace(".jpg", "")
        for before, after, api in steps:
            src = o / before / (n if before == "delineated" else f"{stem}.png")
            expect = api(read_face(src, load=True))  # the same operation on the same input file
            got = read_face(o / after / f"{stem}.png", load=True)
            assert np.abs(to_uint8(got.image).astype(int) - to_uint8(expect.image)).max() <= 1, (after, n)
            assert np.abs(got.points - expect.points).max() < 1e-3
    avg = read_face(o / "average.png")
    assert avg.template.n_points == 189
    # Every PNG says how it was made.
    prov = read_provenance(o / "older" / names[0].replace(".jpg", ".png"))
    assert prov["verb"] == "transform" and prov["options"]["texture"] == 0 and len(prov["inputs"]) == 3
    assert "report.html" in os.listdir(o) and "older" in (o / "report.html").read_text()
    # Run again: everything is skipped, nothing changes.
    before = tree(o)
    code, out, err = run(capsys, "run", study / "job.toml")
    assert code == 0 and "0 done" in out and "skipped" in out
    assert tree(o) == before


def test_ten_mistakes_are_reported_before_anything_runs(tmp_path, capsys):
    (tmp_path / "faces").mkdir()
    shutil.copy(DEMO / "young.png", tmp_path / "faces" / "a.png")
    shutil.copy(DEMO / "young.tem", tmp_path / "faces" / "a.tem")
    shutil.copy(DEMO / "old.png", tmp_path / "faces" / "notem.png")
    (tmp_path / "job.toml").write_text("""
[job]
output = "out"
[[step]]
name = "a"
verb = "frobnicate"                      # 1 unknown verb
inputs = ["faces/a.png"]
[[step]]
name = "b"
verb = "mirror"
inputs = ["faces/missing.png"]           # 2 missing image
[[step]]
name = "c"
verb = "mirror"
inputs = ["faces/notem.png"]             # 3 no template
[[step]]
name = "d"
verb = "mask"
inputs = ["faces/a.png"]
colour_of_mask = "red"                   # 4 unknown option
[[step]]
name = "e"
verb = "transform"
inputs = ["faces/a.png"]
from = "faces/a.png"
to = "faces/a.png"
shape = 1e9                              # 5 out-of-range amount
[[step]]
name = "f"
verb = "mirror"
inputs = ["faces/*.bmp"]                 # 6 a glob matching nothing
[[step]]
name = "g"
verb = "average"
inputs = ["faces/a.png"]
output = "../faces/a.png"                # 7 overwrites an input
[[step]]
name = "h"
verb = "average"
inputs = ["@i"]
output = "h.png"
[[step]]
name = "i"
verb = "average"
inputs = ["@h"]                          # 8 a cycle
output = "i.png"
[[step]]
name = "j"
verb = "mirror"
inputs = ["@nosuchstep"]                 # 9 unknown step
[[step]]
name = "k"
verb = "transform"
inputs = ["faces/a.png"]
from = "faces/a.png"
to = "faces/a.png"
texture_mode = "eq9"                     # 10 bad choice
output = "g"
""")
    code, _, err = run(capsys, "run", tmp_path / "job.toml")
    assert code == 1 and "Traceback" not in err
    for needle in ("frobnicate", "missing.png", "no template", "colour_of_mask", "shape: must be a finite number", "matches no image",
                   "overwrite an input", "circle", "nosuchstep", "eq9"):
        assert needle in err, needle
    import re

    assert int(re.search(r"(\d+) problems", err).group(1)) >= 10  # some mistakes are more than one problem
    assert not (tmp_path / "out").exists()


def _transform_job(folder: Path, london: Path, n: int, mirrored: bool = False) -> Path:
    """A job of ``n`` textured transforms of London faces (then their mirror images, if asked)."""
    faces = sorted(london.glob("*_03.jpg"))[:n]
    job = folder / "job.toml"
    mirror = '[[step]]\nname = "mirrored"\nverb = "mirror"\ninputs = ["@older"]\n' if mirrored else ""
    job.write_text(f"""
[job]
output = "out"
[[step]]
name = "older"
verb = "transform"
inputs = {[str(p) for p in faces]!r}
from = "{DEMO}/young_textured.png"
to = "{DEMO}/old_textured.png"
""".replace("'", '"') + mirror)
    return job


def _slow_job(folder: Path, london: Path) -> Path:
    return _transform_job(folder, london, 12, mirrored=True)


def test_a_killed_run_finishes_when_run_again_with_identical_outputs(tmp_path, london):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    clean = _slow_job(tmp_path / "clean", london) if (tmp_path / "clean").mkdir() is None else None
    assert subprocess.run([sys.executable, "-m", "facetex", "run", str(clean), "-q"], env=env).returncode == 0
    (tmp_path / "killed").mkdir()
    job = _slow_job(tmp_path / "killed", london)
    proc = subprocess.Popen([sys.executable, "-m", "facetex", "run", str(job), "-q", "--jobs", "1"], env=env,
                            stderr=subprocess.DEVNULL)
    manifest = tmp_path / "killed" / "out" / MANIFEST
    deadline = time.time() + 60
    while time.time() < deadline and (not manifest.exists() or len(manifest.read_text().splitlines()) < 3):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = len(manifest.read_text().splitlines())
    assert 3 <= done_before < 24
    res = subprocess.run([sys.executable, "-m", "facetex", "run", str(job)], env=env, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    n_skipped = int(res.stdout.split(" skipped")[0].split(", ")[-1])
    assert n_skipped >= done_before - 1  # what was recorded is not done again
    assert tree(tmp_path / "killed" / "out") == tree(tmp_path / "clean" / "out")
    assert not [p for p in (tmp_path / "killed" / "out").rglob(".facetex-*")]


def _thirty_transforms(folder: Path, london: Path) -> Path:
    return _transform_job(folder, london, 30)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_stops_at_once_and_records_what_it_finished(tmp_path, london, sig):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    (tmp_path / "clean").mkdir()
    clean = _thirty_transforms(tmp_path / "clean", london)
    assert subprocess.run([sys.executable, "-m", "facetex", "run", str(clean), "-q"], env=env).returncode == 0
    (tmp_path / "stopped").mkdir()
    job = _thirty_transforms(tmp_path / "stopped", london)
    proc = subprocess.Popen([sys.executable, "-m", "facetex", "run", str(job), "-q"], env=env,
                            stderr=subprocess.PIPE, text=True)
    manifest = tmp_path / "stopped" / "out" / MANIFEST
    deadline = time.time() + 120
    while time.time() < deadline and (not manifest.exists() or len(manifest.read_text().splitlines()) < 3):
        time.sleep(0.02)
    t0 = time.perf_counter()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    took = time.perf_counter() - t0
    assert took < 2.0, took  # the items in flight finish, nothing else starts
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    recorded = {json.loads(line)["outputs"][0]["file"] for line in manifest.read_text().splitlines()}
    written = {str(p.relative_to(manifest.parent)) for p in manifest.parent.rglob("*.png")}
    assert written == recorded and 3 <= len(recorded) < 30  # every written item is in the manifest
    res = subprocess.run([sys.executable, "-m", "facetex", "run", str(job)], env=env, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    assert f"{30 - len(recorded)} done, {len(recorded)} skipped" in res.stdout
    assert tree(tmp_path / "stopped" / "out") == tree(tmp_path / "clean" / "out")


def test_a_webmorph_batch_transform_runs_as_its_toml_job(tmp_path, capsys):
    root = tmp_path / "project"
    (root / "composites").mkdir(parents=True)
    for name in ("young", "old"):
        for ext in ("png", "tem"):
            shutil.copy(DEMO / f"{name}.{ext}", root / "composites" / f"{name}.{ext}")
    batch = tmp_path / "batchTrans.txt"
    batch.write_bytes(b"trans-img\tfrom-img\tto-img\tshape\tcolor\ttexture\toutname\r"
                      b"/composites/young.png\t/composites/young.png\t/composites/old.png\t50\t50%\t0\t/trans/a.png\r"
                      b"/composites/old.png\t/composites/old.png\t/composites/young.png\t100%\t100\t0\t/trans/b.png")
    code, _, err = run(capsys, "run", batch, "--webmorph", "--root", root, "-o", tmp_path / "wm")
    assert code == 0, err
    code, _, err = run(capsys, "convert-batch", batch, "-o", tmp_path / "job.toml", "--root", root)
    assert code == 0, err
    code, _, err = run(capsys, "run", tmp_path / "job.toml", "-o", tmp_path / "toml")
    assert code == 0, err
    for name in ("a.png", "b.png"):  # at ROOT/outname, where WebMorph writes them
        wm = tmp_path / "wm" / "trans" / name
        assert wm.read_bytes() == (tmp_path / "toml" / "trans" / name).read_bytes()
    from facetex.synthesis.transform import transform

    young, old = read_face(DEMO / "young.png"), read_face(DEMO / "old.png")
    expect = transform(young, young, old, shape=0.5, colour=0.5, texture=0)
    got = read_face(tmp_path / "wm" / "trans" / "a.png", load=True)
    assert np.abs(to_uint8(got.image).astype(int) - to_uint8(expect.image)).max() <= 1


def test_a_dask_cluster_gives_byte_identical_outputs(tmp_path, capsys, london, monkeypatch):
    distributed = pytest.importorskip("distributed", reason="Dask is an optional extra")
    import facetex.synthesis.prototype as prototype

    # Chunks of 2 members: the 5-face average is 3 partial sums on the workers, combined in a tree.
    monkeypatch.setattr(prototype, "CHUNK", 2)
    members = [str(p) for p in sorted(london.glob("*_03.jpg"))[:5]]
    job = tmp_path / "job.toml"
    job.write_text(f"""
[job]
output = "out"
[[step]]
name = "older"
verb = "transform"
inputs = ["{DEMO}/young.png", "{DEMO}/young_textured.png"]
from = "{DEMO}/young.png"
to = "{DEMO}/old.png"
[[step]]
name = "sym"
verb = "symmetrise"
inputs = ["@older"]
[[step]]
name = "avg"
verb = "average"
inputs = {members!r}
output = "avg.png"
texture = true
""".replace("'", '"'))
    code, _, err = run(capsys, "run", job, "-o", tmp_path / "local")
    assert code == 0, err
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        code, _, err = run(capsys, "run", job, "-o", tmp_path / "dask", "--scheduler", cluster.scheduler_address)
        ran = set(cluster.scheduler.task_prefixes)
    assert code == 0, err
    assert {"sum_chunk", "combine_sums", "run_remote"} <= ran, ran  # the average was a map-reduce on the workers
    assert tree(tmp_path / "dask") == tree(tmp_path / "local") and len(tree(tmp_path / "local")) == 10
    # and the job's average is the API's, summed the same way
    from facetex.io.images import read_image
    from facetex.synthesis.prototype import average

    api = average([read_face(p) for p in members], texture=True)
    assert np.array_equal(to_uint8(read_image(tmp_path / "dask" / "avg.png")), to_uint8(api.image))


def test_a_single_face_step_may_name_its_output_file(tmp_path, capsys):
    (tmp_path / "job.toml").write_text(f"""
[[step]]
name = "m"
verb = "mirror"
inputs = ["{DEMO}/young.png"]
output = "young_mirrored.png"
[[step]]
name = "two"
verb = "mirror"
inputs = ["{DEMO}/young.png", "{DEMO}/old.png"]
output = "both.png"
""")
    code, _, err = run(capsys, "run", tmp_path / "job.toml", "--dry-run")
    assert code == 1 and "need an output folder" in err
    text = (tmp_path / "job.toml").read_text()
    (tmp_path / "job.toml").write_text(text[: text.index('[[step]]\nname = "two"')])
    code, _, err = run(capsys, "run", tmp_path / "job.toml")
    assert code == 0, err
    assert (tmp_path / "out" / "young_mirrored.png").exists() and (tmp_path / "out" / "young_mirrored.tem").exists()


def test_a_job_builds_a_face_model_and_transforms_along_it(tmp_path, capsys, london):
    """model-build is a job verb; its model (and covariates) feed a later transform step by @step."""
    faces = [str(p) for p in sorted(london.glob("*_03.jpg"))[:12]]
    job = tmp_path / "job.toml"
    job.write_text(f"""
[[step]]
name = "agemodel"
verb = "model-build"
inputs = {faces!r}
covariates = "{london / 'london_info.csv'}"
parts = "shape,colour,texture"
[[step]]
name = "older"
verb = "transform"
inputs = ["{DEMO}/young.png"]
model = "@agemodel"
along = "face_age=+10"
[[step]]
name = "pc1"
verb = "model-render"
inputs = ["@agemodel"]
shape_pc = ["1=2", "2=-1"]
""".replace("'", '"'))
    code, out, err = run(capsys, "run", job, "--dry-run")
    assert code == 0, err
    assert "facetex model build" in out and "--model" in out
    code, out, err = run(capsys, "run", job, "-q")
    assert code == 0, err
    root = tmp_path / "out"
    assert {p.name for p in root.iterdir()} >= {"agemodel.npz", "agemodel.vars.csv", "agemodel.scores.csv"}
    from facetex.stats.model import FaceModel

    model = FaceModel.load(root / "agemodel.npz")
    rendered = read_face(root / "pc1.png")
    assert np.allclose(rendered.points, model.render(model.weights({"shape": {0: 2.0, 1: -1.0}})).points, atol=1e-3)
    assert "face_age" in model.directions and "face_gender" in model.covariates
    before, after = (model.frame.features(read_face(p)) for p in (DEMO / "young.png", root / "older" / "young.png"))
    age = [model.predict("face_age", {k: model.parts[k].project(f[k]) for k in model.parts}) for f in (before, after)]
    assert age[1] - age[0] > 2, age
    prov = read_provenance(root / "older" / "young.png")
    # the stimulus says which model made it, by content
    import hashlib

    digest = hashlib.sha256((root / "agemodel.npz").read_bytes()).hexdigest()
    assert {"file": "agemodel.npz", "sha256": digest} in prov["inputs"]
