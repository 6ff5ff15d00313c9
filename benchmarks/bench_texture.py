"""Texture benchmark: pyramid speed, textured average and textured transform at 1350 x 1350.

    python benchmarks/bench_texture.py [--runs 3]

Targets (2-core machine): pyramid build + collapse of a 1350 x 1350 RGB
float32 image <= 150 ms; textured average of 23 faces <= 2.5 s for the whole
command, peak memory <= 800 MB and flat in N; a textured transform <= 0.5 s.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


from common import all_faces, facetex, measure, runs_argument, table, time_transform, young_and_old


def pyramid_ms(runs: int = 7) -> tuple[float, float]:
    from facetex.texture import wavelet

    img = np.random.default_rng(0).random((1350, 1350, 3)).astype(np.float32)
    wavelet.collapse(wavelet.build(img))  # warm-up
    times, grey = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        wavelet.collapse(wavelet.build(img))
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        wavelet.collapse(wavelet.build(img[:, :, 1]))
        grey.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times), 1000 * statistics.median(grey)


def main() -> None:
    runs = runs_argument(__doc__)
    young, old = young_and_old()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, members, out, target in [
                ("textured average, 23 faces", young, "young.png", "<= 2.5 s, <= 800 MB"),
                ("textured average, 102 faces", all_faces(), "all.png", "<= 800 MB (flat in N)")]:
            wall, rss = measure(facetex("average", "--texture", *members, "-o", str(tmp / out), "-q"), runs)
            rows.append((label, f"{wall:.2f}", f"{rss:.0f}", target))
        measure(facetex("average", "--texture", *old, "-o", str(tmp / "old.png"), "-q"), 1)
        wall, rss = measure(facetex("transform", young[0], "-o", str(tmp / "t.png"), "--from", str(tmp / "young.png"),
                                    "--to", str(tmp / "old.png"), "--texture", "1", "-q"), runs)
        rows.append(("textured transform (whole command)", f"{wall:.2f}", f"{rss:.0f}", ""))
        # In-process figures last (a child forked from a big parent reports its RSS).
        rgb, grey = pyramid_ms()
        rows.append(("pyramid build + collapse, RGB float32", f"{rgb / 1000:.3f}", "", "<= 0.150 s"))
        rows.append(("pyramid build + collapse, one channel", f"{grey / 1000:.3f}", "", ""))
        rows.append(("textured transform, in-process", f"{time_transform(young[0], tmp / 'young.png', tmp / 'old.png', texture=1.0):.3f}", "", "<= 0.5 s"))
    table(rows, ("case (1350 x 1350)", "wall s", "peak MB", "target"))


if __name__ == "__main__":
    main()
