"""The file names facetex reads and writes: which suffixes are images, where an image's template lives.

Plain path logic (no image or array library), so that the front ends can
name a run's files before anything heavy is imported.
"""

from __future__ import annotations

import os
from pathlib import Path

#: The image formats facetex reads and writes (8-bit sRGB).
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp")


def tem_path_for(image_path: str | os.PathLike) -> Path:
    """Where the template of an image lives by default: same folder and stem, ``.tem``.

    Parameters
    ----------
    image_path : str or path
        An image file (it need not exist).

    Returns
    -------
    Path

    Examples
    --------
    >>> tem_path_for("faces/001.jpg").as_posix()
    'faces/001.tem'
    """
    return Path(image_path).with_suffix(".tem")


def is_image_name(path: str | os.PathLike | None) -> bool:
    """Whether ``path`` names an image file by its suffix (a folder or None: False).

    Examples
    --------
    >>> is_image_name("out/older.PNG"), is_image_name("out/older")
    (True, False)
    """
    return path is not None and Path(path).suffix.lower() in IMAGE_SUFFIXES


def same_file_key(path: str | os.PathLike) -> str:
    """A key equal for two paths that name the same file (resolved; as given if it cannot be resolved).

    Examples
    --------
    >>> same_file_key("a/../b.png") == same_file_key("b.png")
    True
    """
    p = Path(path)
    try:
        return str(p.resolve())
    except OSError:
        return str(p.absolute())
