"""WebMorph batch files: tab-separated cells, any line end, any of the encodings labs save them in (the
reader; :mod:`facetex.jobs.webmorph` turns them into jobs).
"""

from __future__ import annotations

import os
import re

from facetex.io.text import read_text


def read_batch(path: str | os.PathLike) -> list[list[str]]:
    """The cells of a WebMorph batch file (tab-separated; any line end; trailing empty cells kept)."""
    text = read_text(path, "batch file")
    rows = [r.split("\t") for r in re.split(r"\r\n|\r|\n", text)]
    return [r for r in rows if any(c.strip() for c in r)]
