"""WebMorph batch files: tab-separated cells, any line end (the reader; :mod:`facetex.jobs.webmorph`
turns them into jobs).
"""

from __future__ import annotations

import os
import re


def read_batch(path: str | os.PathLike) -> list[list[str]]:
    """The cells of a WebMorph batch file (tab-separated; any line end; trailing empty cells kept)."""
    from facetex.core.files import read_bytes

    text = read_bytes(path, "batch file").decode("utf-8-sig", errors="replace")
    rows = [r.split("\t") for r in re.split(r"\r\n|\r|\n", text)]
    return [r for r in rows if any(c.strip() for c in r)]
