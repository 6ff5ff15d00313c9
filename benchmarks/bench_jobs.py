"""Job throughput: 100 textured transforms of 1350 x 1350 London faces in one job, 2 cores.

    python benchmarks/bench_jobs.py [--runs 1] [--faces 100]

Builds full-resolution textured young/old prototypes once, then times
``facetex run`` on a job of one transform per face (whole command, PNG out),
for several ``--jobs`` values, and the resumed run (everything skipped).
Target: <= 0.25 s per item (the original Java implementation: 2.5 s).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path


from common import all_faces, facetex, measure, table, young_and_old


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--faces", type=int, default=100)
    args = ap.parse_args()
    young, old = young_and_old()
    faces = all_faces()[: args.faces]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, members in (("young", young), ("old", old)):
            measure(facetex("average", *members, "-o", str(tmp / f"{name}.png"), "--texture", "-q"), 1)
        job = tmp / "job.toml"
        job.write_text("[job]\noutput = \"out\"\n\n[[step]]\nname = \"older\"\nverb = \"transform\"\n"
                       f"inputs = {json.dumps(faces)}\nfrom = \"{tmp / 'young.png'}\"\nto = \"{tmp / 'old.png'}\"\n")
        for jobs in (1, 2, 3):
            walls = []
            for r in range(args.runs):
                out = tmp / f"out{jobs}_{r}"
                wall, rss = measure(facetex("run", str(job), "-o", str(out), "--jobs", str(jobs), "-q"), 1)
                walls.append(wall)
            wall = sorted(walls)[len(walls) // 2]
            rows.append((f"{len(faces)} textured transforms, --jobs {jobs}", f"{wall:.1f}",
                         f"{wall / len(faces):.3f}", f"{rss:.0f}"))
        wall, rss = measure(facetex("run", str(job), "-o", str(tmp / "out2_0"), "-q"), 1)
        rows.append(("the same job again (all skipped)", f"{wall:.1f}", f"{wall / len(faces):.3f}", f"{rss:.0f}"))
    table(rows, ("case (1350 x 1350, 2 cores)", "wall s", "s per item", "peak MB"))


if __name__ == "__main__":
    main()
