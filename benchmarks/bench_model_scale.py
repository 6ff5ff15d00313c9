"""Face-model scale: building a model of 1000 faces, memory flat in N, time per face.

    python benchmarks/bench_model_scale.py [--faces 250 500 1000]

The faces are the 102 London faces, mirrored and jittered (rotation +-3 deg,
scale +-3 %, shift +-12 px, brightness +-4 %), written once as 1350 px JPEGs
(quality 95) with their templates into a temporary folder. Each size is
``facetex model build`` as a fresh process (GNU time's peak memory, wall
clock). Targets: peak memory <= 2 GB and flat in N; <= 0.3 s per face
(2 cores: warp + features + accumulate).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


from common import all_faces, facetex, table


def make_faces(folder: Path, n: int) -> None:
    from facetex.io.faces import read_face, write_face
    from facetex.geometry.affine import affine
    from facetex.synthesis.mirror import mirror

    rng = np.random.default_rng(0)
    sources = all_faces()
    for k in range(n):
        face = read_face(sources[k % len(sources)], load=True)
        if (k // len(sources)) % 2:
            face = mirror(face)
        a = np.deg2rad(rng.uniform(-3, 3))
        s = rng.uniform(0.97, 1.03)
        h, w = face.size
        c, sn = s * np.cos(a), s * np.sin(a)
        cx, cy = w / 2, h / 2
        m = np.array([[c, -sn, cx - c * cx + sn * cy + rng.uniform(-12, 12)],
                      [sn, c, cy - sn * cx - c * cy + rng.uniform(-12, 12)]])
        face = affine(face, m)
        face = face.evolve(image=np.clip(face.image * np.float32(rng.uniform(0.96, 1.04)), 0, 1))
        write_face(folder / f"f{k:04d}.jpg", face)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--faces", type=int, nargs="+", default=[250, 500, 1000])
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        make_faces(tmp, max(args.faces))
        print(f"made {max(args.faces)} faces in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        for n in args.faces:
            sub = tmp / f"n{n}"
            sub.mkdir()
            for k in range(n):
                for ext in (".jpg", ".tem"):
                    (sub / f"f{k:04d}{ext}").symlink_to(tmp / f"f{k:04d}{ext}")
            t0 = time.perf_counter()
            res = subprocess.run(["/usr/bin/time", "-v", *facetex("model", "build", str(sub), "-o",
                                                                    str(tmp / f"m{n}.npz"), "-q")],
                                 capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if res.returncode != 0:
                sys.exit(res.stderr[-2000:])
            rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr).group(1)) / 1024
            rows.append((n, f"{wall:.0f}", f"{wall / n:.3f}", f"{rss:.0f}"))
    table(rows, ("faces", "wall s", "s per face", "peak MB"))


if __name__ == "__main__":
    main()
