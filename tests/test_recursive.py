"""Folders searched recursively when asked: ``--recursive`` on the command line, ``recursive = true`` in a
job step, ``recursive=True`` for :func:`facetex.read_faces`; never into hidden folders, folder links or
where the command writes."""

from __future__ import annotations

import os

import pytest

import facetex as ft
import training_templates
from test_hostile import facetex, tree


@pytest.fixture()
def study(tmp_path):
    """A study folder holding no faces itself: two sessions of two faces, a hidden folder and a link."""
    d = tmp_path / "study"
    for session, names in (("s1", ("young", "old")), ("s2", ("young_textured", "old_textured"))):
        (d / session).mkdir(parents=True)
        for n in names:
            ft.write_face(d / session / f"{n}.png", ft.resize(ft.read_face(training_templates.path(f"demo/{n}.png")),
                                                              0.25))
    (d / ".cache").mkdir()
    ft.write_face(d / ".cache" / "hidden.png", ft.read_face(d / "s1" / "young.png"))
    os.symlink(d / "s1", d / "again")  # followed, it would count s1 twice
    return d


def test_a_folder_of_folders_says_how_to_search_them(study):
    before = tree(study)
    r = facetex("average", study, "-o", study.parent / "avg.png")
    assert r.code == 1 and r.err.count("facetex: error:") == 1 and "Traceback" not in r.err
    # the hidden folder and the link are not counted among what could be searched
    assert str(study) in r.err and "2 subfolders are not searched" in r.err and "--recursive" in r.err
    assert tree(study) == before and not (study.parent / "avg.png").exists()


def test_recursive_finds_the_sessions_faces_and_nothing_else(study):
    faces = ft.read_faces([study], recursive=True)
    assert [f.path.relative_to(study).as_posix() for f in faces] == [
        "s1/old.png", "s1/young.png", "s2/old_textured.png", "s2/young_textured.png"]
    r = facetex("average", "-r", study, "-o", study.parent / "avg.png", "-q")
    assert r.code == 0, r.err
    ft.write_face(study.parent / "api.png", ft.average(faces))
    assert (study.parent / "avg.png").read_bytes() == (study.parent / "api.png").read_bytes()


def test_a_recursive_command_does_not_read_what_it_wrote(study):
    out = study / "mirrored"
    for _ in range(2):  # the second run finds the first run's outputs inside the study folder
        r = facetex("mirror", "--recursive", study, "-o", out, "-q")
        assert r.code == 0, r.err
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{n}{e}" for n in ("young", "old", "young_textured", "old_textured") for e in (".png", ".tem"))


def test_a_job_step_searches_recursively_when_it_says_so(study):
    job = study.parent / "job.toml"
    job.write_text('[job]\noutput = "out"\n\n[[step]]\nname = "avg"\nverb = "average"\ninputs = ["study"]\n'
                   'recursive = true\n\n[[step]]\nname = "mir"\nverb = "mirror"\ninputs = ["study/**/*.png"]\n'
                   'recursive = true\n')
    r = facetex("run", job, "-o", study / "out", "-q")
    assert r.code == 0, r.err
    assert len(list((study / "out" / "mir").glob("*.png"))) == 4
    ft.write_face(study.parent / "api.png", ft.average(ft.read_faces([study / "s1", study / "s2"])))
    assert ft.read_face(study / "out" / "avg.png").template.n_points == 189
    again = facetex("run", job, "-o", study / "out")  # its outputs are inside the folder it searches
    assert again.code == 0 and "0 done, 5 skipped" in again.out


def test_a_job_step_without_recursive_or_with_a_bad_value_is_one_problem_each(study):
    job = study.parent / "job.toml"
    job.write_text('[job]\noutput = "out"\n\n[[step]]\nname = "avg"\nverb = "average"\ninputs = ["study"]\n')
    r = facetex("run", job, "-o", study.parent / "out")
    assert r.code == 1 and "Traceback" not in r.err and "recursive = true" in r.err
    job.write_text(job.read_text() + 'recursive = "yes"\n')
    r = facetex("run", job, "-o", study.parent / "out")
    assert r.code == 1 and "recursive must be true or false, not 'yes'" in r.err
    assert not (study.parent / "out").exists()
