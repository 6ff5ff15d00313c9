"""The public API: names, modules, lazy imports, docstrings, and a Face shown inline in Jupyter."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import subprocess
import sys

import numpy as np
import pytest

import facetex


def _modules():
    # facetex.__main__ is `python -m facetex` itself: importing it runs the command
    return sorted(m.name for m in pkgutil.walk_packages(facetex.__path__, "facetex.") if m.name != "facetex.__main__")


@pytest.mark.parametrize("name", _modules())
def test_every_module_is_a_module_under_its_own_name(name):
    # The check the issue names: `import facetex.geometry.warp as m` gives the module, and no function of
    # the parent package shadows it, whatever was imported first.
    module = importlib.import_module(name)
    assert inspect.ismodule(module)
    parent, _, leaf = name.rpartition(".")
    assert getattr(importlib.import_module(parent), leaf) is module


def test_no_public_name_shadows_a_subpackage():
    assert not set(facetex.__all__) & set(facetex._SUBPACKAGES)
    for name in facetex.__all__:
        assert not inspect.ismodule(getattr(facetex, name)), name
    assert inspect.isfunction(facetex.warp) and inspect.isfunction(facetex.transform)
    assert inspect.ismodule(facetex.geometry) and inspect.isclass(facetex.Face)


def test_every_verb_is_in_the_python_api_under_the_commands_name():
    from facetex.verbs import verb, verbs

    for name in verbs():
        v = verb(name)
        assert v.python_name in facetex.__all__, name
        fn = getattr(facetex, v.python_name)
        accepted = set(inspect.signature(fn).parameters)
        # every value the command takes is a keyword of the call, with the same default; what is left is how
        # files are read (layout, skip_bad) and written (an animation, an overlay...), and the run's settings
        files = _FILES.get(name, set()) | {"layout", "skip_bad"}
        missing = {p.name for p in v.params if not p.setting and p.name not in accepted and p.name not in files}
        assert not missing, (name, missing)
        sig = inspect.signature(fn).parameters
        for p in v.params:
            if p.name in sig and sig[p.name].default is not inspect.Parameter.empty and p.default is not None:
                want = tuple(p.default) if isinstance(p.default, list) else p.default
                got = sig[p.name].default
                got = tuple(got) if isinstance(got, list) else got
                assert got == want, (name, p.name, got, want)


#: A verb's parameters about the files it reads or writes, not the faces it makes.
_FILES = {"delineate": {"copy_image", "overwrite", "show", "flag"}, "continuum": {"gif", "duration"},
          "loop": {"gif", "duration"},
          # a file named twice counts twice (WebMorph's weighting); in Python, a face listed twice does
          "average": {"repeats"},
          # the covariates may come from a table of the study's own, read for the model's members
          "model compare": {"covariates", "id_column"}}


def _imported(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_import_facetex_loads_no_image_or_array_library():
    loaded = _imported("import facetex")
    assert not {"cv2", "numpy", "scipy", "skimage", "sklearn"} & loaded
    later = _imported("import facetex; facetex.transform")
    assert "numpy" in later  # the function is there when asked for


def test_the_command_lines_help_needs_no_array_library():
    # `facetex --help` builds the parser from every verb's declaration: declaring a verb imports nothing
    # heavy, so the help starts at once (benchmarks/bench_startup.py times it).
    loaded = _imported("from facetex.cli.commands import build_parser; build_parser().format_help()")
    assert not {"cv2", "numpy", "scipy", "skimage", "sklearn", "tqdm"} & loaded


def _sections(doc: str) -> set[str]:
    lines = inspect.cleandoc(doc).splitlines()
    return {lines[i].strip() for i in range(len(lines) - 1) if set(lines[i + 1].strip()) == {"-"}}


@pytest.mark.parametrize("name", facetex.__all__)
def test_every_public_name_has_parameters_returns_and_examples(name):
    obj = getattr(facetex, name)
    doc = obj.__doc__ or ""
    got = _sections(doc)
    if inspect.isclass(obj):
        want = {"Examples"} | ({"Attributes"} if "Attributes" in got else {"Parameters"})
    else:
        want = {"Parameters", "Returns", "Examples"}
    assert want <= got, f"{name}: missing {sorted(want - got)}"
    assert ">>> " in doc, name


def test_a_face_shows_itself_in_a_notebook():
    face = facetex.shipped_prototype("young")
    png = face._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import cv2

    preview = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1] / 255.0
    assert max(preview.shape[:2]) <= 256 and preview.shape[2] == 3
    # a preview of the face (its template drawn): not blank, and its mean colour is the face's
    small = np.asarray(preview, np.float32)
    assert small.std() > 0.05
    assert np.abs(small.mean(axis=(0, 1)) - face.image.mean(axis=(0, 1))).max() < 0.08


def test_version_is_the_packages():
    from importlib.metadata import version

    assert facetex.__version__ == version("facetex")
    out = subprocess.run([sys.executable, "-m", "facetex", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"facetex {facetex.__version__}"
