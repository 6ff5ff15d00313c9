"""Every code block of the README and the user guide runs as written.

Each page runs in a folder of its own holding what the guide says its examples find there
(docs/guide/start.md): ``faces/`` (six delineated London faces), ``photos/`` (two photographs without
templates), ``me.jpg`` with ``me.tem``, ``young.png`` and ``old.png`` (the shipped textured prototypes)
and ``london_info.csv``. The page's blocks run in order: ``bash`` lines as commands (each must succeed),
``python`` blocks in one namespace per page, ``toml`` job files with ``facetex run`` and ``json`` files
written under the name the sentence before them gives. ``text`` blocks (a synopsis, a listing) are not
code. The README's set-up block is what CI itself runs (``.ci/run``), so it is only checked to be there.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import training_templates

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs" / "guide").glob("*.md"))
RUN = ("bash", "python", "toml", "json")
FACES = ("001", "002", "003", "004", "005", "006")
PHOTOS = ("007", "008")
ME = "036"


def blocks(page: Path) -> list[tuple[str, str, str]]:
    """``(language, code, the text before it)`` for every fenced block of ``page``."""
    text = page.read_text()
    out = []
    for m in re.finditer(r"^```(\S*)\n(.*?)^```", text, flags=re.S | re.M):
        out.append((m.group(1), m.group(2), text[max(0, m.start() - 400):m.start()]))
    return out


SETUP = ('pip install . && facetex demo', 'pip install ".[test]" && python -m pytest')


def test_every_block_is_one_the_test_knows():
    for page in PAGES:
        for lang, _, _ in blocks(page):
            assert lang in RUN + ("text", "{toctree}", "{eval-rst}"), f"{page.name}: a ```{lang} block"


def test_the_readme_is_a_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    setup = [c for lang, c, before in blocks(ROOT / "README.md") if "set-up" in before[-200:]]
    assert setup == ["\n".join(SETUP) + "\n"]
    ci = (ROOT / ".ci" / "run").read_text()
    assert "set-up" in ci and "README.md" in ci  # CI checks the README's block ...
    assert all(line in ci.splitlines() for line in SETUP)  # ... and runs the same two lines as they are


@pytest.fixture(scope="module")
def sandbox(london, tmp_path_factory):
    d = tmp_path_factory.mktemp("sandbox")
    (d / "faces").mkdir()
    (d / "photos").mkdir()
    for i in FACES:
        for ext in (".jpg", ".tem"):
            shutil.copy(london / f"{i}_03{ext}", d / "faces" / f"{i}_03{ext}")
    for i in PHOTOS:
        shutil.copy(london / f"{i}_03.jpg", d / "photos" / f"{i}_03.jpg")
    shutil.copy(london / f"{ME}_03.jpg", d / "me.jpg")
    shutil.copy(london / f"{ME}_03.tem", d / "me.tem")
    for name, src in (("young", "young_textured"), ("old", "old_textured")):
        for ext in (".png", ".tem"):
            shutil.copy(training_templates.path(f"demo/{src}{ext}"), d / f"{name}{ext}")
    shutil.copy(london / "london_info.csv", d / "london_info.csv")
    return d


def _named(before: str, suffix: str, k: int) -> str:
    names = re.findall(r"`([\w.-]+\%s)`" % suffix, before)
    return names[-1] if names else f"block{k}{suffix}"


def _bash(line: str, cwd: Path) -> None:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    if line.startswith("facetex edit"):  # a server: it must start and say where, then it is stopped
        proc = subprocess.Popen(shlex.split(line), cwd=cwd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            first = proc.stdout.readline()
        finally:
            proc.terminate()
            proc.wait(10)
        assert "http://127.0.0.1:" in first, (line, first, proc.stderr.read())
        return
    res = subprocess.run(["bash", "-e", "-c", line], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, f"{line}\n{res.stdout}\n{res.stderr}"


@pytest.mark.data
@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_code_block_runs_as_written(page, sandbox, tmp_path, monkeypatch):
    work = tmp_path / "work"
    shutil.copytree(sandbox, work)
    monkeypatch.chdir(work)
    namespace: dict = {}
    ran = 0
    for k, (lang, code, before) in enumerate(blocks(page)):
        if lang not in RUN or (page.name == "README.md" and "set-up" in before[-200:]):
            continue
        if page.name == "README.md" and "pip install \".[docs]\"" in code:  # the docs build: CI runs it
            continue
        ran += 1
        if lang == "bash":
            for line in code.splitlines():
                if line.startswith("pip install"):  # installing is what CI's set-up does (the README's lines)
                    assert line in SETUP, f"{page.name}: an install command that is not the README's: {line}"
                    continue
                if line.strip() and not line.startswith("#"):
                    _bash(line.strip(), work)
        elif lang == "python":
            exec(compile(code, f"{page.name} block {k}", "exec"), namespace)
        elif lang == "json":
            (work / _named(before, ".json", k)).write_text(code)
        elif lang == "toml":
            job = work / _named(before, ".toml", k)
            job.write_text(code)
            _bash(f"facetex run {job.name} -q", work)
    assert ran or page.name in ("start.md", "errors.md"), f"{page.name}: no example ran"
