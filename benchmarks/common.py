"""Helpers for the benchmark scripts: run a command as its own process, measure it."""

from __future__ import annotations

import csv
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("FACETEX_DATA", ROOT.parent / "shared" / "data" / "london_neutral"))


def ages() -> dict[str, int]:
    with open(DATA / "london_info.csv") as fh:
        return {r["face_id"]: int(r["face_age"]) for r in csv.DictReader(fh) if r["face_age"] != "NA"}


def faces(pred=lambda age: True) -> list[str]:
    a = ages()
    return [str(DATA / f"{i}_03.jpg") for i in sorted(a) if pred(a[i])]


def young_and_old() -> tuple[list[str], list[str]]:
    """The London faces aged <= 22 and >= 35 (the paper's kind of age groups)."""
    return faces(lambda age: age <= 22), faces(lambda age: age >= 35)


def runs_argument(doc: str | None = None) -> int:
    """The ``--runs`` option every benchmark script takes."""
    import argparse

    ap = argparse.ArgumentParser(description=doc)
    ap.add_argument("--runs", type=int, default=3, help="runs per whole-command measurement (median)")
    return ap.parse_args().runs


def all_faces() -> list[str]:
    return [str(p) for p in sorted(DATA.glob("*_03.jpg"))]


def measure(argv: list[str], runs: int = 3) -> tuple[float, float]:
    """Median wall seconds and max peak RSS (MB) of ``argv`` run as a fresh process."""
    walls, rss = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        walls.append(time.perf_counter() - t0)
        if status != 0:
            sys.exit(f"benchmark command failed: {' '.join(argv[:4])}...\n{proc.stderr.read().decode()}")
        rss.append(usage.ru_maxrss / 1024)  # KiB -> MiB on Linux
    return statistics.median(walls), max(rss)


def facetex(*args: str) -> list[str]:
    return [sys.executable, "-m", "facetex", *args]


def table(rows: list[tuple], header: tuple) -> None:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    print(line.format(*header))
    print(line.format(*("-" * w for w in widths)))
    for r in rows:
        print(line.format(*r))


def time_transform(subject: str, source: Path, destination: Path, runs: int = 5, **amounts) -> float:
    """Median seconds of ``facetex.transform`` alone (inputs decoded beforehand)."""
    from facetex.io.faces import read_face
    from facetex.synthesis.transform import transform

    s, p1, p2 = (read_face(p, load=True) for p in (subject, source, destination))
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        transform(s, p1, p2, **amounts)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
