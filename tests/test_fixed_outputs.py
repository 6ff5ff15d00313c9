"""A fixed set of commands gives byte-identical outputs from one version to the next, unless a change says so.

Every command below runs on fixed inputs (seven London faces and the shipped
demo prototypes); the SHA-256 of each file it writes is compared with
``tests/data/fixed_output_hashes.json``. A deliberate change of what a command
writes records the new hashes (``FACETEX_RECORD_HASHES=1 python -m pytest
tests/test_fixed_outputs.py``) in the same commit, with a line in the changelog.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest

HASHES = Path(__file__).parent / "data" / "fixed_output_hashes.json"
FACES = ("001", "002", "003", "004", "005", "021", "036")

#: name -> argv (run in a folder holding the faces as NNN.jpg + NNN.tem, and what earlier commands wrote)
COMMANDS = {
    "average": ["average", "001.jpg", "002.jpg", "003.jpg", "-o", "avg.png"],
    "average textured": ["average", "--texture", "001.jpg", "002.jpg", "003.jpg", "-o", "young.png"],
    "average textured 2": ["average", "--texture", "004.jpg", "005.jpg", "021.jpg", "-o", "old.png"],
    "transform": ["transform", "036.jpg", "--from", "young.png", "--to", "old.png", "-o", "t.png"],
    "transform relative": ["transform", "036.jpg", "--from", "young.png", "--to", "old.png", "--texture-mode",
                           "relative", "--shape", "0.5", "-o", "t_relative.png"],
    "transform no regions": ["transform", "021.jpg", "--from", "old.png", "--to", "young.png", "--no-regions",
                             "-o", "t_plain.png"],
    "mirror": ["mirror", "036.jpg", "-o", "mirror.png"],
    "symmetrise": ["symmetrise", "036.jpg", "-o", "sym.png"],
    "symmetrise textured": ["symmetrise", "036.jpg", "--texture", "--shape", "0.5", "-o", "sym_t.png"],
    "continuum": ["continuum", "036.jpg", "021.jpg", "-o", "morphs", "--steps", "3"],
    "loop": ["loop", "036.jpg", "021.jpg", "001.jpg", "-o", "frames", "--steps", "3"],
    "caricature": ["caricature", "036.jpg", "--norm", "young.png", "-o", "caric.png"],
    "mask": ["mask", "036.jpg", "-o", "mask.png"],
    "mask transparent": ["mask", "036.jpg", "--fill", "transparent", "--feather", "10", "-o", "mask_t.png"],
    "align": ["align", "001.jpg", "002.jpg", "036.jpg", "-o", "aligned"],
    "crop": ["crop", "036.jpg", "--box=100,50,900,1100", "-o", "crop.png"],
    "pad": ["pad", "036.jpg", "--all", "20", "--fill", "black", "-o", "pad.png"],
    "resize": ["resize", "036.jpg", "--scale", "0.5", "-o", "resize.png"],
    "rotate": ["rotate", "036.jpg", "--degrees", "10", "--about", "face", "-o", "rotate.png"],
    "draw": ["draw", "036.jpg", "--indices", "-o", "draw.png"],
    "label": ["label", "036.jpg", "--text", "{name}", "-o", "label.png"],
    "sheet": ["sheet", "001.jpg", "002.jpg", "036.jpg", "-o", "sheet.png"],
    "delineate": ["delineate", "photo/036.jpg", "-o", "delineated"],
}


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _outputs(folder: Path, before: set) -> dict:
    return {str(p.relative_to(folder)): _digest(p) for p in sorted(folder.rglob("*"))
            if p.is_file() and p not in before and p.name not in ("manifest.jsonl", "report.html")}


@pytest.fixture(scope="module")
def workdir(london, tmp_path_factory):
    import shutil

    d = tmp_path_factory.mktemp("fixed")
    for i in FACES:
        shutil.copy(london / f"{i}_03.jpg", d / f"{i}.jpg")
        shutil.copy(london / f"{i}_03.tem", d / f"{i}.tem")
    (d / "photo").mkdir()
    shutil.copy(london / "036_03.jpg", d / "photo" / "036.jpg")  # no template: for delineate
    return d


def _record() -> bool:
    return os.environ.get("FACETEX_RECORD_HASHES") == "1"


@pytest.mark.data
def test_the_fixed_commands_write_what_they_wrote_before(workdir, monkeypatch):
    from facetex.cli.commands import main

    monkeypatch.chdir(workdir)
    got = {}
    for name, argv in COMMANDS.items():
        before = {p for p in workdir.rglob("*") if p.is_file()}
        assert main(argv + ["-q"]) == 0, name
        got[name] = _outputs(workdir, before)
        assert got[name], f"{name} wrote nothing"
    _compare(got, "commands")


@pytest.mark.data
def test_the_demo_job_writes_what_it_wrote_before(tmp_path):
    from facetex.cli.commands import main

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "out"
    assert main(["run", str(root / "examples" / "demo_job.toml"), "-o", str(out), "-q"]) == 0
    _compare({"demo job": _outputs(out, set())}, "demo job")


def _compare(got: dict, section: str) -> None:
    recorded = json.loads(HASHES.read_text()) if HASHES.exists() else {}
    if _record():
        recorded[section] = got
        HASHES.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")
        return
    want = recorded.get(section)
    assert want is not None, f"no recorded hashes for {section} (record them: FACETEX_RECORD_HASHES=1)"
    changed = [f"{name}: {f}" for name in want for f in set(want[name]) | set(got.get(name, {}))
               if want[name].get(f) != got.get(name, {}).get(f)]
    assert not changed, "outputs changed:\n  " + "\n  ".join(sorted(changed))
