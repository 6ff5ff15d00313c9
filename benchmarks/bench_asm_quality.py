"""Fit-quality score: does ``expected_nme`` find the delineations to check by hand?

    python benchmarks/bench_asm_quality.py

A model is trained (with its quality score learned from held-out fits) on the
82 training faces of the fixed London split; the 20 test faces are fitted as
they are and as four deliberately hard versions each (rotated 30 deg,
blurred, half-occluded, a quarter size). Reported: the Spearman correlation
between the score and the true NME, and how many of the faces whose NME
exceeds 1.5x the median are among the worst-scored 10 %. Targets: >= 0.6
and >= 80 %.

A batch holds only 4 or 5 such fits, some of them barely over the line, so
one fit moves its figure by 20-25 %; the stress fits also make 20 batches
(which face in five is hard, and which hard version), and their mean is
printed too. ``--split K`` holds out the faces with index % 5 == K instead
of 4.
"""

from __future__ import annotations

import time

import numpy as np


from common import DATA, table


def cases(faces, every_hard: bool):
    """``(face, kind)``: every face as is and mirrored, plus one hard case per five faces (a batch where
    about 1 photograph in 10 is hard), or with ``every_hard`` every face in every hard version too."""
    from asm.quality import HARD_CASES

    out = []
    for k, face in enumerate(faces):
        out += [(face, "as is"), (face, "mirrored")]
        if every_hard:
            out += [(face, kind) for kind in HARD_CASES]
        elif k % 5 == 0:
            out.append((face, HARD_CASES[(k // 5) % len(HARD_CASES)]))
    return out


def quality_table(model, faces, every_hard: bool = False, seed: int = 0) -> tuple[list[tuple], dict]:
    """Fits of ``faces`` and their hard versions: per-case rows and the two acceptance figures."""
    import asm
    from asm.evaluate import nme
    from asm.quality import HARD_CASES, hard_case
    from facetex.synthesis.mirror import mirror

    rng = np.random.default_rng(seed)
    rows, scores, errors, kinds = [], [], [], []
    for face, kind in cases(faces, every_hard):
        if kind == "mirrored":
            m = mirror(face.loaded())
            img, pts = m.image, m.points
        else:
            img, pts = face.pixels(), face.points
        if kind not in ("as is", "mirrored"):
            img, pts = hard_case(img, pts, kind, rng)
        fits = asm.fit_faces(img, model)
        if not fits:
            scores.append(np.inf)
            errors.append(np.inf)
        else:
            scores.append(fits[0].expected_nme)
            errors.append(nme(fits[0].points, pts, model.layout.pupils))
        kinds.append(kind)
    scores, errors, kinds = np.array(scores), np.array(errors), np.array(kinds)

    figs = acceptance(scores, errors)
    if every_hard:
        figs["batches"] = batch_figures(scores, errors, len(faces))
    for kind in ("as is", "mirrored") + HARD_CASES:
        k = kinds == kind
        if not k.any():
            continue
        fin = np.isfinite(errors[k])
        rows.append((kind, int(k.sum()), f"{np.median(errors[k][fin]):.4f}", f"{np.median(scores[k][fin]):.4f}",
                     int((~fin).sum())))
    return rows, figs


def batch_figures(scores: np.ndarray, errors: np.ndarray, n_faces: int) -> tuple[float, float]:
    """Mean ``(Spearman, caught)`` over the 20 batches the stress fits make (fits in :func:`cases` order, every
    face as is, mirrored, then each hard version): one face in five (5 choices) also hard (4 rotations of the
    hard versions over those faces)."""
    from asm.quality import HARD_CASES

    per = 2 + len(HARD_CASES)
    out = []
    for first in range(5):
        for shift in range(len(HARD_CASES)):
            idx = []
            for k in range(n_faces):
                idx += [per * k, per * k + 1]
                if k % 5 == first:
                    idx.append(per * k + 2 + (k // 5 + shift) % len(HARD_CASES))
            figs = acceptance(scores[idx], errors[idx])
            out.append((figs["spearman"], figs["caught"]))
    return tuple(float(v) for v in np.mean(out, axis=0))


def acceptance(scores: np.ndarray, errors: np.ndarray) -> dict:
    """The issue's two figures for some fits: Spearman(score, NME), and the share of the fits with NME above
    1.5x the median that are among the worst-scored 10 % (``caught``), with the counts behind it."""
    from scipy.stats import spearmanr

    bad = errors > 1.5 * np.median(errors)
    flagged = scores >= np.quantile(scores, 0.9)
    return {"spearman": float(spearmanr(scores, errors).statistic),
            "caught": float((bad & flagged).sum() / max(bad.sum(), 1)), "bad": int(bad.sum()),
            "flagged": int(flagged.sum())}


def main() -> None:
    import argparse

    import asm
    from facetex.io.faces import read_face

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", type=int, default=4, choices=range(5), help="test faces: index %% 5 == SPLIT")
    split = ap.parse_args().split
    ids = sorted(p.stem.split("_")[0] for p in DATA.glob("*_03.tem"))
    train = [read_face(DATA / f"{i}_03.jpg") for k, i in enumerate(ids) if k % 5 != split]
    test = [read_face(DATA / f"{i}_03.jpg") for k, i in enumerate(ids) if k % 5 == split]
    t0 = time.perf_counter()
    model = asm.train(train)
    print(f"trained (quality score included) in {time.perf_counter() - t0:.1f} s")
    for every_hard, title in ((False, "a batch: every test face as is and mirrored, one in five also hard"),
                              (True, "stress: every test face in every hard version as well")):
        rows, figs = quality_table(model, test, every_hard)
        print(f"\n{title}")
        table(rows, ("case", "fits", "median NME", "median expected NME", "no face found"))
        print(f"Spearman(score, NME) = {figs['spearman']:.2f} (target >= 0.6); the worst-scored 10 % "
              f"({figs['flagged']} fits) catch {figs['caught']:.0%} of the {figs['bad']} fits with NME > 1.5x "
              f"the median (target >= 80 %)")
        if "batches" in figs:
            rho, caught = figs["batches"]
            print(f"the 20 batches these fits make: mean Spearman {rho:.2f}, mean caught {caught:.0%}")


if __name__ == "__main__":
    main()
