"""Stimulus verbs over a batch: 100 London faces at 1350 x 1350, whole commands on all cores.

    python benchmarks/bench_verbs.py [--runs 3]

Prints wall time, time per face and peak memory for ``mirror``, ``symmetrise``
(shape + colour), ``mask`` and ``align`` run over a folder-sized batch, as a
researcher would run them.
"""

from __future__ import annotations

import tempfile
from pathlib import Path


from common import all_faces, facetex, measure, runs_argument, table

N = 100


def main() -> None:
    runs = runs_argument(__doc__)
    faces = all_faces()[:N]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for verb, extra in [("mirror", []), ("symmetrise", []), ("symmetrise", ["--texture"]),
                            ("mask", ["--regions", "face,neck,ears"]), ("mask", ["--feather", "10"]),
                            ("align", [])]:
            out = Path(tmp) / f"{verb}{len(rows)}"
            wall, rss = measure(facetex(verb, *faces, "-o", str(out), "-q", *extra), runs)
            rows.append((" ".join([verb] + extra), f"{wall:.1f}", f"{1000 * wall / len(faces):.0f}", f"{rss:.0f}"))
    table(rows, (f"verb ({len(faces)} faces, 1350 x 1350)", "wall s", "ms per face", "peak MB"))


if __name__ == "__main__":
    main()
