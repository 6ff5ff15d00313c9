"""Hostile inputs, killed runs and concurrent writers, through real ``facetex`` processes.

Every case runs the command line as its own process on files made on the fly
(synthetic faces, and the shared London faces where a real photograph
matters) and checks what a lab relies on:

- the exit code (1 for a user mistake, 2 for bad syntax);
- exactly one ``facetex: error:`` line, naming the file or option at fault;
- no traceback;
- no output and no partial or temporary file left behind;
- the inputs unchanged (hashes of every file);
- bounded time and memory.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from conftest import grid_points, smooth_image
from facetex.io.images import write_image
from facetex.types.template import Template
from facetex.io.tem import write_tem
from test_verbs import TINY, tiny_face

ROOT = Path(__file__).resolve().parents[1]
MAX_SECONDS = 30
MAX_MB = 800


@dataclass
class Result:
    code: int
    out: str
    err: str
    seconds: float
    peak_mb: float


def facetex(*args, cwd=None, timeout=120) -> Result:
    """Run ``facetex ARGS`` as a fresh process; its exit code, output, time and peak memory."""
    import tempfile

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    argv = [sys.executable, "-m", "facetex", *map(str, args)]
    with tempfile.TemporaryDirectory() as scratch:
        mem = Path(scratch) / "mem"
        # GNU time measures the command's own peak memory; the rusage of a child forked from
        # this (large) test process would include pages it held before its exec.
        if TIME:
            argv = [TIME, "-q", "-f", "%M", "-o", str(mem)] + argv
        out_f, err_f = (open(Path(scratch) / k, "w+") for k in ("out", "err"))
        t0 = time.perf_counter()
        proc = subprocess.run(argv, stdout=out_f, stderr=err_f, stdin=subprocess.DEVNULL, cwd=cwd, env=env,
                              timeout=timeout)
        seconds = time.perf_counter() - t0
        texts = []
        for f in (out_f, err_f):
            f.seek(0)
            texts.append(f.read())
            f.close()
        peak = float(mem.read_text().split()[-1]) / 1024 if TIME and mem.exists() else 0.0
    return Result(proc.returncode, texts[0], texts[1], seconds, peak)


TIME = "/usr/bin/time" if os.access("/usr/bin/time", os.X_OK) else None


def tree(folder: Path) -> dict[str, str]:
    """Every file below ``folder`` (hidden ones too) and the hash of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _synthetic(folder: Path, name: str, seed: int, size=(120, 100), n: int = 5) -> Path:
    h, w = size
    pts = grid_points(h, w, n) + np.random.default_rng(seed).normal(0, 1.5, (n * n, 2))
    write_image(folder / f"{name}.png", smooth_image(h, w, seed))
    write_tem(folder / f"{name}.tem", Template(pts))
    return folder / f"{name}.png"


def _png_with_header(path: Path, width: int, height: int) -> None:
    """A small valid PNG whose IHDR then claims ``width`` x ``height`` (CRC recomputed)."""
    write_image(path, np.full((8, 8, 3), 0.5, np.float32))
    data = bytearray(path.read_bytes())
    ihdr = bytearray(data[12:29])
    ihdr[4:12] = struct.pack(">II", width, height)
    data[12:29] = ihdr
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(ihdr)))
    path.write_bytes(bytes(data))


def _bomb(path: Path, side: int = 30000) -> None:
    """A real decompression bomb: a grey PNG of ``side`` x ``side`` zeros (about 1 MB on disk)."""
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    comp = zlib.compressobj(9)
    row = b"\x00" * (side + 1)
    parts = [comp.compress(row * 256) for _ in range(side // 256)] + [comp.compress(row * (side % 256)), comp.flush()]
    ihdr = struct.pack(">IIBBBBB", side, side, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", b"".join(parts)) + chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def lab(tmp_path_factory, london):
    """A folder of inputs of every kind; read-only use by the cases (they write elsewhere)."""
    d = tmp_path_factory.mktemp("lab")
    good = d / "good"
    good.mkdir()
    for s in range(3):
        _synthetic(good, f"g{s}", s)
    bad = d / "bad"
    bad.mkdir()

    def tem_case(name, text):
        shutil.copy(good / "g0.png", bad / f"{name}.png")
        (bad / f"{name}.tem").write_text(text)

    pts = "\n".join(f"{x} {y}" for x, y in grid_points(120, 100))
    tem_case("huge_count", "9999999999\n1 2\n3 4\n")
    tem_case("nan", "25\n" + pts.replace("20.0", "nan", 1) + "\n0\n")
    tem_case("truncated", "25\n1 2\n3 4\n")
    tem_case("letters", "25\n" + pts.replace("20.0", "abc", 1) + "\n0\n")
    tem_case("bad_line", "25\n" + pts + "\n1\n0\n3\n0 1 99\n")
    tem_case("coincide", "25\n" + "\n".join(["50 60"] * 25) + "\n0\n")
    tem_case("outside", "25\n" + pts.replace("20.0", "9000.0", 1) + "\n0\n")
    tem_case("bom_crlf_tabs", "\ufeff25\r\n" + pts.replace(" ", "\t").replace("\n", "\r\n") + "\r\n0\r\n")
    write_tem(bad / "sixteen.tem", Template(grid_points(120, 100, 4)))
    shutil.copy(good / "g0.png", bad / "sixteen.png")
    _synthetic(bad, "bigger", 7, size=(140, 100))
    _png_with_header(bad / "liar.png", 60000, 60000)
    shutil.copy(good / "g0.tem", bad / "liar.tem")
    _bomb(bad / "bomb.png")
    shutil.copy(good / "g0.tem", bad / "bomb.tem")
    write_image(bad / "undelineated.png", smooth_image(120, 100, 5))
    (bad / "garbled.png").write_text("this is not an image either\n")
    (bad / "text.png").write_text("this is not an image\n")
    shutil.copy(good / "g0.tem", bad / "text.tem")
    (bad / "empty.png").write_bytes(b"")
    shutil.copy(good / "g0.tem", bad / "empty.tem")
    write_image(bad / "tiny.png", np.zeros((1, 1, 3), np.float32))
    write_tem(bad / "tiny.tem", Template([[0, 0], [0.5, 0.5]]))
    (bad / "temdir.png").write_bytes((good / "g0.png").read_bytes())
    (bad / "temdir.tem").mkdir()
    # A real photograph cut short after a valid header.
    jpg = (london / "001_03.jpg").read_bytes()
    (bad / "cut.jpg").write_bytes(jpg[: len(jpg) // 2])
    shutil.copy(london / "001_03.tem", bad / "cut.tem")
    shutil.copy(london / "001_03.jpg", bad / "london.jpg")
    shutil.copy(london / "001_03.tem", bad / "london.tem")
    shutil.copy(london / "001_03.tem", bad / "garbled.tem")
    # Layout and model files gone wrong.
    (d / "layout_bad.json").write_text("{ not json")
    (d / "layout_range.json").write_text('{"name": "x", "n_points": 3, "lines": [{"points": [0, 7]}]}')
    model = ROOT / "training_templates" / "asm_default.npz"
    (d / "model_cut.npz").write_bytes(model.read_bytes()[:50000])
    with np.load(model) as z:
        arrays = {k: z[k] for k in z.files if k != "shape_modes"}
    np.savez(d / "model_missing.npz", **arrays)
    (d / "model_text.npz").write_text("not a model")
    (d / "is_a_file").write_text("x")
    # Faces of the tiny layout, and one 7-point face with no layout.
    tiny = d / "tiny"
    tiny.mkdir()
    from facetex.io.faces import write_face

    for s in range(2):
        write_face(tiny / f"t{s}.png", tiny_face(image=smooth_image(220, 200, s), jitter=3.0, seed=s))
    write_image(tiny / "seven.png", smooth_image(60, 60, 1))
    write_tem(tiny / "seven.tem", Template(np.random.default_rng(0).uniform(10, 50, (7, 2))))
    (d / "nothing").mkdir()
    return d


G = "good/g0.png", "good/g1.png", "good/g2.png"

# (name, argv, expected exit code, text the one error line must contain)
CASES = [
    ("missing image", ["average", *G, "good/nope.png", "-o", "{out}/p.png"], 1, "nope.png"),
    ("no template", ["average", *G, "bad/undelineated.png", "-o", "{out}/p.png"], 1,
     "undelineated.png: no template"),
    ("absurd point count", ["average", *G, "bad/huge_count.png", "-o", "{out}/p.png"], 1, "huge_count.tem"),
    ("NaN coordinate", ["average", *G, "bad/nan.png", "-o", "{out}/p.png"], 1, "nan.tem"),
    ("truncated tem", ["average", *G, "bad/truncated.png", "-o", "{out}/p.png"], 1, "truncated.tem"),
    ("letters in tem", ["average", *G, "bad/letters.png", "-o", "{out}/p.png"], 1, "letters.tem"),
    ("line index out of range", ["average", *G, "bad/bad_line.png", "-o", "{out}/p.png"], 1, "bad_line.tem"),
    ("points coincide", ["average", *G, "bad/coincide.png", "-o", "{out}/p.png"], 1, "coincide.tem"),
    ("point far outside", ["average", *G, "bad/outside.png", "-o", "{out}/p.png"], 1, "outside.tem"),
    ("tem is a folder", ["average", *G, "bad/temdir.png", "-o", "{out}/p.png"], 1, "temdir.tem"),
    ("point counts differ", ["average", *G, "bad/sixteen.png", "-o", "{out}/p.png"], 1, "sixteen.png"),
    ("mixed sizes", ["average", *G, "bad/bigger.png", "-o", "{out}/p.png"], 1, "bigger.png"),
    ("lying header", ["average", *G, "bad/liar.png", "-o", "{out}/p.png"], 1, "liar.png"),
    ("decompression bomb", ["average", *G, "bad/bomb.png", "-o", "{out}/p.png"], 1, "bomb.png"),
    ("text as image", ["average", *G, "bad/text.png", "-o", "{out}/p.png"], 1, "text.png"),
    ("empty image", ["average", *G, "bad/empty.png", "-o", "{out}/p.png"], 1, "empty.png"),
    ("1 x 1 image", ["average", *G, "bad/tiny.png", "-o", "{out}/p.png"], 1, "tiny.png"),
    ("cut-off JPEG", ["average", "bad/london.jpg", "bad/cut.jpg", "-o", "{out}/p.png"], 1, "cut.jpg"),
    ("output over an input", ["average", *G, "-o", "good/g1.png"], 1, "g1.png"),
    ("output not an image", ["average", *G, "-o", "{out}/p.gif"], 1, "p.gif"),
    ("output under a file", ["average", *G, "-o", "is_a_file/p.png"], 1, "is_a_file"),
    ("output on a read-only file system", ["average", *G, "-o", "/proc/facetex_test/p.png"], 1, "/proc"),
    ("empty folder", ["average", "nothing", "-o", "{out}/p.png"], 1, "nothing"),
    ("shape amount huge", ["transform", "good/g0.png", "--from", "good/g1.png", "--to", "good/g2.png",
                           "--shape", "1e9", "-o", "{out}/t.png"], 1, "--shape: must be a finite number"),
    ("shape amount NaN", ["transform", "good/g0.png", "--from", "good/g1.png", "--to", "good/g2.png",
                          "--shape", "nan", "-o", "{out}/t.png"], 1, "--shape: must be a finite number"),
    ("transform mixed layouts", ["transform", "good/g0.png", "--from", "good/g1.png", "--to", "bad/sixteen.png",
                                 "-o", "{out}/t.png"], 1, "sixteen.png"),
    ("prototype missing", ["transform", "good/g0.png", "--from", "good/g1.png", "--to", "good/none.png",
                           "-o", "{out}/t.png"], 1, "none.png"),
    ("texture-plot mixed counts", ["texture-plot", "good/g0.png", "good/g1.png", "bad/sixteen.png",
                                   "-o", "{out}/plot.png"], 1, "sixteen.png"),
    ("delineate into a file", ["delineate", "bad/london.jpg", "-o", "is_a_file"], 1, "is_a_file"),
    ("truncated model", ["delineate", "bad/london.jpg", "-o", "{out}", "--model", "model_cut.npz"], 1,
     "model_cut.npz"),
    ("model missing an entry", ["eval-asm", "bad/london.jpg", "--model", "model_missing.npz"], 1,
     "model_missing.npz"),
    ("text as model", ["eval-asm", "bad/london.jpg", "--model", "model_text.npz"], 1, "model_text.npz"),
    ("folder as model", ["eval-asm", "bad/london.jpg", "--model", "nothing"], 1, "nothing"),
    ("eval-asm on an unreadable image", ["eval-asm", "bad/london.jpg", "bad/garbled.png"], 1, "garbled.png"),
    ("train-asm output name", ["train-asm", *G, "-o", "{out}/model.bin"], 1, "model.bin"),
    ("train-asm too few faces", ["train-asm", "good/g0.png", "-o", "{out}/m.npz"], 1, "at least 3"),
    ("mirror without a layout", ["mirror", "tiny/seven.png", "-o", "{out}"], 1, "seven.png"),
    ("unknown mask region", ["mask", "tiny/t0.png", "-o", "{out}/m.png", "--layout", str(TINY),
                             "--regions", "hair"], 1, "no mask 'hair'"),
    ("transparent JPEG", ["mask", "tiny/t0.png", "-o", "{out}/m.jpg", "--layout", str(TINY), "--fill",
                          "transparent"], 1, "m.jpg"),
    ("unknown fill", ["mask", "tiny/t0.png", "-o", "{out}/m.png", "--layout", str(TINY), "--fill", "plaid"], 1,
     "plaid"),
    ("align --to three numbers", ["align", "tiny/t0.png", "-o", "{out}", "--layout", str(TINY),
                                  "--to", "1,2,3"], 1, "--to"),
    ("crop box of two numbers", ["crop", "good/g0.png", "-o", "{out}", "--box", "1,2"], 1, "--box"),
    ("crop to nothing", ["crop", "good/g0.png", "-o", "{out}", "--box", "0,0,0,10"], 1, "size"),
    ("rotate by infinity", ["rotate", "good/g0.png", "-o", "{out}", "--degrees", "inf"], 1, "finite"),
    ("resize by a negative scale", ["resize", "good/g0.png", "-o", "{out}", "--scale", "-1"], 1, "scale"),
    ("pad away the image", ["pad", "good/g0.png", "-o", "{out}", "--all", "-1000"], 1, "size"),
    ("continuum of different layouts", ["continuum", "good/g0.png", "bad/sixteen.png", "-o", "{out}"], 1,
     "sixteen.png"),
    ("sheet of an empty folder", ["sheet", "nothing", "-o", "{out}/s.png"], 1, "nothing"),
    ("malformed layout file", ["mirror", "tiny/t0.png", "-o", "{out}", "--layout", "layout_bad.json"], 1,
     "layout_bad.json"),
    ("layout index out of range", ["mirror", "tiny/t0.png", "-o", "{out}", "--layout", "layout_range.json"], 1,
     "layout_range.json"),
    ("layout file missing", ["mirror", "tiny/t0.png", "-o", "{out}", "--layout", "no_such.json"], 1,
     "no_such.json"),
    ("unknown option", ["average", *G, "-o", "{out}/p.png", "--texture-mask", "hair"], 2, "--texture-mask"),
]


@pytest.mark.parametrize("name, argv, code, needle", CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_one_clear_line(lab, tmp_path, name, argv, code, needle):
    out = tmp_path / "out"
    before = tree(lab)
    res = facetex(*[a.replace("{out}", str(out)) for a in argv], cwd=lab)
    assert res.code == code, (res.code, res.err)
    assert "Traceback" not in res.err and "Traceback" not in res.out
    if code == 1:
        errors = [ln for ln in res.err.splitlines() if ln.startswith("facetex: error:")]
        assert len(errors) == 1, res.err
        assert needle in errors[0], res.err
        others = [ln for ln in res.err.splitlines() if ln.strip() and not ln.startswith("facetex: ")]
        assert not others, res.err  # nothing from a library, no progress debris
    else:
        assert needle in res.err
    assert tree(lab) == before  # inputs untouched, nothing written beside them
    assert not out.exists() or not any(out.rglob("*")), list(out.rglob("*"))
    assert res.seconds < MAX_SECONDS and res.peak_mb < MAX_MB, (res.seconds, res.peak_mb)


def test_a_decompression_bomb_is_refused_quickly_and_cheaply(lab, tmp_path):
    res = facetex("average", *G, "bad/bomb.png", "-o", tmp_path / "p.png", cwd=lab)
    assert res.code == 1 and "over the limit" in res.err
    # Whole process, interpreter and imports included.
    assert res.seconds < 3.0 and res.peak_mb < 200, (res.seconds, res.peak_mb)
    assert TIME is None or res.peak_mb > 10  # the measurement measured something
    from facetex.io.images import read_image
    from facetex.core.errors import FacetexError

    t0 = time.perf_counter()
    with pytest.raises(FacetexError, match="over the limit"):
        read_image(lab / "bad" / "bomb.png")
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("bad", ["liar.png", "huge_count.png", "cut.jpg", "text.png", "coincide.png"])
def test_skip_bad_means_it(lab, tmp_path, bad):
    faces = ["bad/london.jpg", "bad/london.jpg"] if bad == "cut.jpg" else list(G)
    if bad == "cut.jpg":  # two good real faces: a copy with another name
        shutil.copy(lab / "bad" / "london.jpg", tmp_path / "again.jpg")
        shutil.copy(lab / "bad" / "london.tem", tmp_path / "again.tem")
        faces = [str(lab / "bad" / "london.jpg"), str(tmp_path / "again.jpg")]
    res = facetex("average", *faces, f"bad/{bad}", "-o", tmp_path / "p.png", "--skip-bad", cwd=lab)
    assert res.code == 0, res.err
    assert "Traceback" not in res.err
    skipped = [ln for ln in res.err.splitlines() if ln.startswith("facetex: skipped:")]
    assert len(skipped) == 1 and Path(bad).stem in skipped[0], res.err
    assert f"averaged {2 if bad == 'cut.jpg' else 3} faces" in res.out  # the faces actually used
    assert (tmp_path / "p.png").exists() and (tmp_path / "p.tem").exists()


def test_templates_from_other_editors_are_read(lab, tmp_path):
    res = facetex("average", *G, "bad/bom_crlf_tabs.png", "-o", tmp_path / "p.png", cwd=lab)
    assert res.code == 0, res.err


def test_a_face_listed_twice_is_used_once(lab, tmp_path):
    res = facetex("average", "good", "good/g1.png", "-o", tmp_path / "p.png", cwd=lab)
    assert res.code == 0, res.err
    assert "averaged 3 faces" in res.out and "listed more than once" in res.err


def test_a_long_legal_output_name_works(lab, tmp_path):
    name = "x" * 240 + ".png"  # 244 characters: legal, and the temporaries must not overflow it
    res = facetex("average", *G, "-o", tmp_path / name, cwd=lab)
    assert res.code == 0, res.err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "x" * 240 + ".tem"])


def _slow_average(lab, out: Path):
    """An average that runs for several seconds (all 102 faces, textured, 8 passes: about 5 s here), so a kill
    at 0.8 or 1.6 s lands before its output is written."""
    faces = sorted((Path(os.environ.get("FACETEX_DATA", ROOT.parent / "shared" / "data" / "london_neutral"))
                    ).glob("*_03.jpg"))
    return [sys.executable, "-m", "facetex", "average", *map(str, faces), "-o", str(out), "--texture",
            "--texture-passes", "8", "-q"]


def test_killed_runs_leave_nothing_that_a_later_run_does_not_clean(lab, tmp_path):
    out = tmp_path / "proto.png"
    # A temporary left by a writer that died (its pid no longer runs), as SIGKILL mid-write leaves it.
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / f".facetex-{dead.pid}-abcd1234.tmp").write_bytes(b"half an image")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for delay in (0.8, 1.6):  # killed while reading, then while averaging
        proc = subprocess.Popen(_slow_average(lab, out), env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert not out.exists() and not out.with_suffix(".tem").exists()  # nothing half-written
    res = facetex("average", *G, "-o", out, cwd=lab)
    assert res.code == 0, res.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["proto.png", "proto.tem"]


def test_two_concurrent_writers_never_mix_their_outputs(lab, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    sets = {"a": ["good/g0.png", "good/g1.png"], "b": ["good/g1.png", "good/g2.png"]}
    refs = {}
    for k, faces in sets.items():
        assert facetex("average", *faces, "-o", tmp_path / f"ref_{k}.png", cwd=lab).code == 0
        refs[k] = ((tmp_path / f"ref_{k}.png").read_bytes(), (tmp_path / f"ref_{k}.tem").read_bytes())
    out = tmp_path / "shared" / "p.png"
    for _ in range(4):
        procs = [subprocess.Popen([sys.executable, "-m", "facetex", "average", *faces, "-o", str(out), "-q"],
                                  cwd=lab, env=env, stderr=subprocess.PIPE) for faces in sets.values()]
        for p in procs:
            assert p.wait() == 0, p.stderr.read()
        pair = (out.read_bytes(), out.with_suffix(".tem").read_bytes())
        assert pair in refs.values()  # the image and its template come from one writer
    assert sorted(p.name for p in out.parent.iterdir()) == ["p.png", "p.tem"]
