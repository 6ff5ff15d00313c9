"""A texture-distribution study from the raw folder to the figures: where and at which scale London faces
differ with age and with sex, whether a study's prototypes differ where the population does, and the same
analysis on a shuffled age as its own check.

    python -m studies.texture_study [--docs] [--permutations 10000]

The commands below are the whole study, run as a researcher runs them (each a fresh process, timed): a
face model of the 102 faces with their ages and sexes, textured prototypes of the faces aged 22 or less
and 35 or more (the stimuli of an ageing study), then ``model compare`` for age (adjusted for sex, with the
two prototypes), for sex (adjusted for age) and for a copy of the age column shuffled among the faces
(seeded). The tables are read back from each ``effects.csv``: per family, how many features reach q < 0.05
(false discovery rate) and family-wise p < 0.05 (maximum statistic), and for age where the texture effects
lie (level, sign, third of the face) and how well the prototypes' difference agrees with them.

On the shuffled check: q and family-wise p should stay above 0.05 in every family. The share of features
with an uncorrected p < 0.05 should be near 5 % in the component families, whose features are
uncorrelated by construction. The cells of a part are strongly correlated (neighbouring cells, one skin
tone), so one chance correlation of the shuffled column moves many cells' p at once, and their share
varies from one shuffle to the next.
"""

from __future__ import annotations

import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .common import DATA, DOCS, Report, ages, groups

FIGURES = DOCS / "texture_study"


def run(*args, cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "facetex", *map(str, args), "-q"], cwd=cwd, check=True)
    return time.perf_counter() - t0


def effects(folder: Path) -> list[dict]:
    with open(folder / "effects.csv") as fh:
        return list(csv.DictReader(fh))


def family_rows(rows: list[dict], with_agreement: bool = False) -> list[tuple]:
    out = []
    for part in dict.fromkeys(r["part"] for r in rows):
        fam = [r for r in rows if r["part"] == part]
        q = np.array([float(r["q"]) for r in fam])
        fwe = np.array([float(r["p_fwe"]) for r in fam])
        p = np.array([float(r["p"]) for r in fam])
        row = [part, len(fam), int((q < 0.05).sum()), int((fwe < 0.05).sum()), f"{100 * (p < 0.05).mean():.1f}"]
        if with_agreement:
            e = np.array([float(r["effect"]) for r in fam])
            d = np.array([float(r["prototypes"]) for r in fam])
            row.append(f"{np.corrcoef(e, d)[0, 1]:+.2f}" if len(fam) > 2 and e.std() > 0 and d.std() > 0 else "")
        out.append(tuple(row))
    return out


def where_age_lives(rows: list[dict]) -> list[tuple]:
    tex = [r for r in rows if r["part"] == "texture" and float(r["q"]) < 0.05]
    if not tex:
        return []
    top = max(int(r["cell_row"]) for r in rows if r["part"] == "texture")
    bottom = min(int(r["cell_row"]) for r in rows if r["part"] == "texture")
    third = lambda r: min(2, 3 * (int(r["cell_row"]) - bottom) // max(1, top - bottom + 1))  # noqa: E731
    out = []
    for level in sorted({int(r["level"]) for r in tex}):
        at = [r for r in tex if int(r["level"]) == level]
        share = [sum(third(r) == k for r in at) / len(at) for k in range(3)]
        out.append((level, len(at), f"{100 * np.mean([float(r['effect']) > 0 for r in at]):.0f}",
                    *(f"{100 * s:.0f}" for s in share)))
    return out


def keep_figure(src: Path, name: str) -> str:
    """A figure for the page, at half size."""
    import cv2

    img = cv2.imread(str(src))
    img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    FIGURES.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(FIGURES / name), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return f"texture_study/{name}"


def main() -> None:
    docs = "--docs" in sys.argv[1:]
    perms = int(sys.argv[sys.argv.index("--permutations") + 1]) if "--permutations" in sys.argv else 10000
    report = Report("texture_study", "A texture-distribution study: age and sex on the London set",
                    __doc__.split("\n\n", 2)[2])
    young, old = ([DATA / f"{i}_03.jpg" for i in ids] for ids in groups())
    with tempfile.TemporaryDirectory() as tmp:
        w = Path(tmp)
        info = DATA / "london_info.csv"
        times = {"model build (102 faces)": run("model", "build", DATA, "-o", w / "london.npz", "--covariates", info,
                                                cwd=w)}
        times["average --texture (young)"] = run("average", "--texture", *young, "-o", w / "young.png", cwd=w)
        times["average --texture (older)"] = run("average", "--texture", *old, "-o", w / "old.png", cwd=w)
        common = ["--permutations", perms]
        times["model compare face_age"] = run("model", "compare", w / "london.npz", "--covariate", "face_age",
                                              "--adjust", "face_gender", "--from", w / "young.png", "--to",
                                              w / "old.png", *common, "-o", w / "age", cwd=w)
        times["model compare face_gender"] = run("model", "compare", w / "london.npz", "--covariate",
                                                 "face_gender", "--adjust", "face_age", *common, "-o", w / "sex", cwd=w)
        with open(info) as fh:
            table = list(csv.DictReader(fh))
        a = ages()
        known = [r for r in table if r["face_id"] in a]
        shuffled = np.random.default_rng(2001).permutation([r["face_age"] for r in known])
        for r, v in zip(known, shuffled):
            r["face_age"] = v
        with open(w / "shuffled.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)
        times["model compare shuffled age"] = run("model", "compare", w / "london.npz", "--covariates",
                                                  w / "shuffled.csv", "--covariate", "face_age", "--adjust",
                                                  "face_gender", *common, "-o", w / "shuffled", cwd=w)
        report.text("## The commands and what they cost")
        report.text()
        report.text("```bash\nfacetex model build london_neutral/ -o london.npz --covariates london_info.csv\n"
                    "facetex average --texture YOUNG... -o young.png\nfacetex average --texture OLDER... -o old.png\n"
                    f"facetex model compare london.npz --covariate face_age --adjust face_gender --from young.png "
                    f"--to old.png --permutations {perms} -o age/\n"
                    f"facetex model compare london.npz --covariate face_gender --adjust face_age --permutations "
                    f"{perms} -o sex/\n```")
        report.text()
        report.table([(k, f"{v:.1f}") for k, v in times.items()], ("command (this machine)", "wall s"))
        head = ("family", "features", "q < 0.05", "family-wise p < 0.05", "% with p < 0.05")
        age, sex, null = effects(w / "age"), effects(w / "sex"), effects(w / "shuffled")
        report.text(f"## Age (correlation, adjusted for sex; {perms} permutations)")
        report.text()
        report.table(family_rows(age, True), head + ("prototypes agree (r)",))
        report.text("Where the texture effects with q < 0.05 lie: per level (0 finest), the share that are "
                    "positive (more detail with age) and the share in each third of the face, top to bottom.")
        report.text()
        lives = where_age_lives(age)
        report.table(lives, ("level", "cells", "% positive", "% upper", "% middle", "% lower"))
        if lives:
            n = sum(r[1] for r in lives)
            fine = sum(r[1] for r in lives if r[0] <= 1)
            tex = [r for r in age if r["part"] == "texture" and float(r["q"]) < 0.05]
            positive = np.mean([float(r["effect"]) > 0 for r in tex])
            thirds = [sum(float(r[3 + k]) * r[1] for r in lives) / n for k in range(3)]
            report.text(f"Of the {n} texture cells that differ with age (q < 0.05), {fine} are at the two finest "
                        f"levels and {100 * positive:.0f} % have more detail in older faces; {thirds[1]:.0f} % lie "
                        f"in the middle third of the face (eyes to nose: the cheeks) and {thirds[2]:.0f} % in the "
                        f"lower third (mouth and jaw), {thirds[0]:.0f} % in the upper (forehead).")
            report.text()
        report.text("## Sex (male minus female, standardised, adjusted for age)")
        report.text()
        report.table(family_rows(sex), head)
        report.text("## The check: the same analysis on a shuffled age")
        report.text()
        report.table(family_rows(null), head)
        if docs:
            for folder, name, caption in ((w / "age", "texture_effects.png", "Age: texture effects per subband"),
                                          (w / "age", "prototype_texture.png",
                                           "The older minus the young prototype, the same features"),
                                          (w / "age", "scale_profile.png", "Age: whole-face effect by scale"),
                                          (w / "sex", "shape_effects.png", "Sex: shape displacement, male minus "
                                                                           "female")):
                rel = keep_figure(folder / name, f"{folder.name}_{name}")
                report.text(f"![{caption}]({rel})")
                report.text()
    report.text("The figures show the model's mean face of the Face Research Lab London Set (DeBruine & Jones "
                "2017, CC BY 4.0).")
    if docs:
        report.write()


if __name__ == "__main__":
    main()
