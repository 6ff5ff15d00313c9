"""Core engine benchmark: averaging and transforming at 1350 x 1350, whole commands.

    python benchmarks/bench_engine.py [--runs 3]

Targets (2-core machine): average of 23 faces <= 1.5 s, peak memory <= 600 MB
and no larger for 102 faces; one transform <= 0.3 s.
"""

from __future__ import annotations

import tempfile
from pathlib import Path


from common import all_faces, facetex, measure, runs_argument, table, time_transform, young_and_old


def main() -> None:
    runs = runs_argument(__doc__)
    young, old = young_and_old()
    everyone = all_faces()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, members, out, target in [("average, 23 faces", young, "young.png", "<= 1.5 s, <= 600 MB"),
                                             ("average, 102 faces", everyone, "all.png", "<= 600 MB (flat in N)")]:
            wall, rss = measure(facetex("average", *members, "-o", str(tmp / out), "-q"), runs)
            rows.append((label, f"{wall:.2f}", f"{rss:.0f}", target))
        measure(facetex("average", *old, "-o", str(tmp / "old.png"), "-q"), 1)
        wall, rss = measure(facetex("transform", young[0], "-o", str(tmp / "t.png"), "--from", str(tmp / "young.png"),
                                    "--to", str(tmp / "old.png"), "--texture", "0", "-q"), runs)
        rows.append(("transform (shape + colour)", f"{wall:.2f}", f"{rss:.0f}", "<= 0.3 s"))
        wall, rss = measure(facetex("transform", young[0], "-o", str(tmp / "t.jpg"), "--from", str(tmp / "young.png"),
                                    "--to", str(tmp / "old.png"), "--texture", "0", "-q"), runs)
        rows.append(("transform, writing .jpg", f"{wall:.2f}", f"{rss:.0f}", ""))
        wall, rss = measure(facetex("--help"), runs)
        rows.append(("start-up (facetex --help)", f"{wall:.2f}", f"{rss:.0f}", ""))
        # Last: a child forked from a big parent would report the parent's RSS.
        rows.append(("transform, in-process (images in memory)", f"{time_transform(young[0], tmp / 'young.png', tmp / 'old.png', texture=0):.3f}", "", "<= 0.3 s"))
    table(rows, ("case (1350 x 1350)", "wall s", "peak MB", "target"))


if __name__ == "__main__":
    main()
