"""Model files as plain ``.npz`` arrays: written atomically, read without pickle, one line on any damage."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from facetex.core.errors import FacetexError


def save_npz(path: str | os.PathLike, arrays: dict) -> None:
    """Write ``arrays`` as a compressed ``.npz``, atomically."""
    from facetex.core.files import atomic_write_bytes

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_npz(path: str | os.PathLike, what: str = "model file") -> dict:
    """Every array of an ``.npz`` (``allow_pickle=False``); missing, a folder, truncated or damaged:
    one :class:`FacetexError` naming the file."""
    import zipfile
    import zlib

    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise FacetexError(f"{what} not found", path) from None
    except IsADirectoryError:
        raise FacetexError(f"{what} is a folder", path) from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise FacetexError(f"not a facetex {what}, or damaged ({type(exc).__name__})", path) from None
