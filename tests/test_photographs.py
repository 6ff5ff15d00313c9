"""Photographs as people take them: a phone's EXIF orientation, and photographs with no face in them."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from PIL import Image, ImageOps

import facetex as ft
from facetex.cli import main


def _exif_rotated(upright: np.ndarray, path, orientation: int = 6) -> None:
    """Store ``upright`` turned so that EXIF ``orientation`` shows it upright again (as a phone does)."""
    stored = {6: np.rot90(upright, 1), 8: np.rot90(upright, -1), 3: upright[::-1, ::-1]}[orientation]
    exif = Image.Exif()
    exif[0x0112] = orientation
    Image.fromarray(np.ascontiguousarray(stored)).save(path, quality=95, exif=exif)


@pytest.mark.parametrize("orientation", [6, 8, 3])
def test_an_exif_rotated_photo_gets_the_upright_photos_template(london, tmp_path, orientation, capsys):
    upright = np.asarray(Image.open(london / "036_03.jpg").convert("RGB"))
    (tmp_path / "photos").mkdir()
    Image.fromarray(upright).save(tmp_path / "photos" / "upright.jpg", quality=95)
    _exif_rotated(upright, tmp_path / "photos" / "phone.jpg", orientation)
    assert main(["delineate", str(tmp_path / "photos"), "-o", str(tmp_path / "out"), "-q"]) == 0
    a = ft.read_tem(tmp_path / "out" / "upright.tem").points
    b = ft.read_tem(tmp_path / "out" / "phone.tem").points
    assert np.abs(a - b).mean() < 0.5 and np.percentile(np.abs(a - b), 95) < 1.5
    # the copy keeps the photograph's bytes: a browser shows it upright, and so does facetex
    copy = tmp_path / "out" / "phone.jpg"
    shown = ImageOps.exif_transpose(Image.open(copy))
    assert shown.size == (upright.shape[1], upright.shape[0])
    face = ft.read_face(copy, load=True)
    assert face.size == upright.shape[:2]
    assert np.abs(face.image * 255 - upright).mean() < 3  # the same pixels, as shown


def test_a_photograph_without_a_face_is_refused_with_its_score(tmp_path, capsys):
    from skimage import data

    ft.write_image(tmp_path / "coffee.png", data.coffee().astype(np.float32) / 255)
    code = main(["delineate", str(tmp_path / "coffee.png"), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and "coffee.png" in err[0] and "no face found" in err[0] and "0.1" in err[0]
    assert "--keep-unlikely" in err[0]
    assert not (tmp_path / "out" / "coffee.tem").exists()
    assert main(["delineate", str(tmp_path / "coffee.png"), "-o", str(tmp_path / "out"), "--keep-unlikely",
                 "-q"]) == 0
    assert (tmp_path / "out" / "coffee.tem").exists()


def test_the_delineated_folder_is_a_folder_of_faces(london, tmp_path, capsys):
    (tmp_path / "photos").mkdir()
    shutil.copy(london / "036_03.jpg", tmp_path / "photos" / "036.jpg")
    assert main(["delineate", str(tmp_path / "photos"), "-o", str(tmp_path / "tems"), "-q"]) == 0
    assert main(["draw", str(tmp_path / "tems"), "-o", str(tmp_path / "drawn"), "-q"]) == 0
    from facetex.editor.server import collect_faces

    assert [f.image.name for f in collect_faces([tmp_path / "tems"])] == ["036.jpg"]


def test_a_folder_of_folders_says_its_subfolders_are_not_searched(tmp_path, capsys):
    (tmp_path / "lab" / "session1").mkdir(parents=True)
    code = main(["mirror", str(tmp_path / "lab"), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and "subfolder" in err and "not searched" in err
