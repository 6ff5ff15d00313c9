"""What the studies share: the London data, its age groups, their prototypes, a table printer."""

from __future__ import annotations

import csv
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("FACETEX_DATA", ROOT.parent / "shared" / "data" / "london_neutral"))


def ages() -> dict[str, int]:
    """Face id (``"001"``) -> age, for the faces with a recorded age."""
    with open(DATA / "london_info.csv") as fh:
        return {r["face_id"]: int(r["face_age"]) for r in csv.DictReader(fh) if r["face_age"] != "NA"}


def faces_of(pred=lambda age: True) -> list[str]:
    """The ids of the aged faces whose age passes ``pred``, sorted."""
    a = ages()
    return sorted(i for i in a if pred(a[i]))


def groups() -> tuple[list[str], list[str]]:
    """The ids of the London faces aged <= 22 and >= 35 (the paper's kind of age groups)."""
    return faces_of(lambda age: age <= 22), faces_of(lambda age: age >= 35)


def textured_prototypes(**options):
    """``(young, old, young ids, old ids)``: the two groups' textured prototypes at full resolution."""
    from facetex.io.faces import read_face
    from facetex.synthesis.prototype import average

    young_ids, old_ids = groups()
    young = average([read_face(DATA / f"{i}_03.jpg") for i in young_ids], texture=True, **options)
    old = average([read_face(DATA / f"{i}_03.jpg") for i in old_ids], texture=True, **options)
    for p in (young, old):
        p.image.setflags(write=False)  # shared by every transform, as in a job
    return young, old, young_ids, old_ids


def table(rows: list[tuple], header: tuple) -> None:
    """Print ``rows`` under ``header`` as aligned columns."""
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    print(line.format(*header))
    print(line.format(*("-" * w for w in widths)))
    for r in rows:
        print(line.format(*r))


DOCS = ROOT / "docs" / "validation"


class Report:
    """What a study prints, also written as its validation page of the docs site (``--docs``).

    The page says where its numbers come from: the facetex version and commit, the data, the machine,
    the date and the command; the tables are the ones printed, never typed by hand.
    """

    def __init__(self, name: str, title: str, about: str):
        self.name, self.title, self.about = name, title, about
        self.parts: list[str] = []

    def text(self, line: str = "") -> None:
        print(line)
        self.parts.append(line)

    def table(self, rows: list[tuple], header: tuple) -> None:
        table(rows, header)
        print()
        md = ["| " + " | ".join(str(h) for h in header) + " |", "|" + "---|" * len(header)]
        md += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
        self.parts.append("\n".join(md))

    def write(self, folder: Path = DOCS) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        out = folder / f"{self.name}.md"
        body = [f"# {self.title}", "", self.about.strip(), "", _provenance(self.name), ""]
        body += [p + "\n" for p in self.parts]
        out.write_text("\n".join(body).rstrip() + "\n")
        print(f"wrote {out}")
        return out


def _provenance(name: str) -> str:
    import datetime
    import hashlib
    import platform
    import subprocess
    import sys

    import facetex

    def git(*args):
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return ""

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    if git("status", "--porcelain", "--untracked-files=no", "--", "facetex", "asm", "studies"):
        commit += " with uncommitted changes"
    info = DATA / "london_info.csv"
    digest = hashlib.sha256(info.read_bytes()).hexdigest()[:12] if info.exists() else "missing"
    n_faces = len(list(DATA.glob("*.tem")))
    mem = ""
    try:
        kb = int(next(line for line in open("/proc/meminfo") if line.startswith("MemTotal")).split()[1])
        mem = f", {kb / 2 ** 20:.0f} GB"
    except (OSError, StopIteration, ValueError):
        pass
    args = " ".join(sys.argv[1:])
    return "\n".join([
        "| made by | |", "|---|---|",
        f"| command | `python -m studies.{name}{' ' + args if args else ''}` |",
        f"| facetex | {facetex.__version__}, commit {commit} |",
        f"| data | `{DATA.name}`: {n_faces} delineated faces, london_info.csv sha256 {digest}... |",
        f"| machine | {platform.platform()}, {os.cpu_count()} CPUs{mem}, Python {platform.python_version()} |",
        f"| date | {datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} |",
    ])
