"""Shared fixtures: the London data set and small synthetic faces.

The real-data tests read ``$FACETEX_DATA`` (default ``../shared/data/london_neutral``
next to the repository). Where it is missing they are skipped, unless
``FACETEX_REQUIRE_DATA=1`` (set by CI), which turns the skip into a failure.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("FACETEX_DATA", ROOT.parent / "shared" / "data" / "london_neutral"))


def _need_data() -> Path:
    if (DATA / "london_info.csv").exists():
        return DATA
    msg = f"shared London data not found at {DATA} (set FACETEX_DATA)"
    if os.environ.get("FACETEX_REQUIRE_DATA") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture(scope="session")
def london() -> Path:
    """The London set's folder."""
    return _need_data()


@pytest.fixture(scope="session")
def london_ages(london) -> dict[str, int]:
    ages = {}
    with open(london / "london_info.csv") as fh:
        for row in csv.DictReader(fh):
            if row["face_age"] != "NA":
                ages[row["face_id"]] = int(row["face_age"])
    return ages


@pytest.fixture(scope="session")
def young_paths(london, london_ages) -> list[Path]:
    """The 23 London faces aged <= 22, sorted by id."""
    return [london / f"{i}_03.jpg" for i in sorted(i for i, a in london_ages.items() if a <= 22)]


@pytest.fixture(scope="session")
def old_paths(london, london_ages) -> list[Path]:
    """The London faces aged >= 35, sorted by id."""
    return [london / f"{i}_03.jpg" for i in sorted(i for i, a in london_ages.items() if a >= 35)]


def smooth_image(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A float32 RGB image with smooth structure at several scales (known, reproducible)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.zeros((h, w, 3), np.float32)
    for c in range(3):
        for _ in range(6):
            fx, fy = rng.uniform(0.5, 4, 2) * 2 * np.pi / np.array([w, h])
            ph = rng.uniform(0, 2 * np.pi)
            img[:, :, c] += np.sin(fx * x + fy * y + ph)
    img = (img - img.min()) / (img.max() - img.min())
    return img.astype(np.float32)


def grid_points(h: int, w: int, n: int = 5, margin: float = 0.2) -> np.ndarray:
    """An n x n grid of (x, y) points inside the image (pupils first: points 0 and 1)."""
    xs = np.linspace(margin * w, (1 - margin) * w, n)
    ys = np.linspace(margin * h, (1 - margin) * h, n)
    return np.array([(x, y) for y in ys for x in xs], dtype=np.float64)


@pytest.fixture(scope="session")
def young_faces(young_paths):
    from facetex.io.faces import read_face

    return [read_face(p) for p in young_paths]


@pytest.fixture(scope="session")
def old_faces(old_paths):
    from facetex.io.faces import read_face

    return [read_face(p) for p in old_paths]


@pytest.fixture(scope="session")
def prototypes(young_faces, old_faces):
    """Plain and textured young/old prototypes of the London set, at full resolution (built once)."""
    from facetex.synthesis.prototype import average

    return {
        "young": average(young_faces), "young_textured": average(young_faces, texture=True),
        "old": average(old_faces), "old_textured": average(old_faces, texture=True),
    }


@pytest.fixture(scope="session")
def webmorph_samples() -> Path:
    """WebMorph's three example batch files (``$FACETEX_WEBMORPH``, default ``formats/webmorph`` beside the
    data folder's parent, ``../shared/formats/webmorph``); required where the data is."""
    default = DATA.parent.parent / "formats" / "webmorph"
    folder = Path(os.environ.get("FACETEX_WEBMORPH", default))
    if (folder / "batchEdit.txt").exists():
        return folder
    msg = f"WebMorph's example batch files not found at {folder} (set FACETEX_WEBMORPH)"
    if os.environ.get("FACETEX_REQUIRE_DATA") == "1":
        pytest.fail(msg)
    pytest.skip(msg)
