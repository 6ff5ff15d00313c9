"""The layers of the package are a contract CI checks (import-linter, configured in pyproject.toml).

Each layer imports only the layers below it, a layer's modules import no
circle, and only the command line imports argparse. The contract is checked on
the real tree, and shown to fail on a copy of the tree with one violation
added.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint(cwd: Path, config: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.fail("lint-imports is not installed (pip install '.[test]')")
    env = dict(os.environ, PYTHONPATH=str(cwd))
    return subprocess.run([str(exe), "--config", str(config), "--no-cache"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_the_tree_keeps_its_layers():
    res = _lint(ROOT, ROOT / "pyproject.toml")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "broken" in res.stdout and "0 broken" in res.stdout


#: (module changed, line added, the contract that must break)
VIOLATIONS = {
    "upward import": ("facetex/io/images.py", "import facetex.synthesis.transform", "Layers"),
    "circle in a layer": ("facetex/texture/wavelet.py", "import facetex.texture.magnitudes",
                          "No import circles"),
    "argparse below the command line": ("facetex/jobs/plan.py", "import argparse", "argparse"),
}


@pytest.mark.parametrize("case", sorted(VIOLATIONS))
def test_the_contract_fails_on_a_violation(case, tmp_path):
    module, line, contract = VIOLATIONS[case]
    for pkg in ("facetex", "asm"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__", "static"))
    text = (ROOT / "pyproject.toml").read_text()
    (tmp_path / "pyproject.toml").write_text(text[text.index("[tool.importlinter]"):])
    target = tmp_path / module
    assert line not in target.read_text()  # a real change, not one the tree already has
    target.write_text(target.read_text() + f"\n{line}  # the violation\n")
    res = _lint(tmp_path, tmp_path / "pyproject.toml")
    assert res.returncode != 0, res.stdout
    assert "Broken contracts" in res.stdout, res.stdout
    assert contract in res.stdout.split("Broken contracts", 1)[1], res.stdout  # the one it should be
