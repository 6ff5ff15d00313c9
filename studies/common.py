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
