"""Accuracy of a delineation: normalised mean error, per region, failure rate.

NME of a face = mean Euclidean point error / inter-pupil distance of the true
template (pupils = the layout's pupil points, 0 and 1 in the London layouts).
A face *fails* when its NME exceeds ``FAILURE_NME``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FAILURE_NME = 0.10


def nme(predicted: np.ndarray, truth: np.ndarray, pupils: tuple[int, int],
        points: np.ndarray | list | None = None) -> float:
    """Mean point error over ``points`` (default all) divided by the true inter-pupil distance."""
    p, t = np.asarray(predicted, float), np.asarray(truth, float)
    ipd = float(np.hypot(*(t[pupils[1]] - t[pupils[0]])))
    err = np.hypot(*(p - t).T)
    if points is not None:
        err = err[np.asarray(points)]
    return float(err.mean() / ipd)


@dataclass
class Report:
    """Evaluation over a set of faces."""

    names: list
    per_face: np.ndarray                      # (N,) NME
    per_region: dict = field(default_factory=dict)  # region -> mean NME over faces
    failed: list = field(default_factory=list)       # names of faces that were not found

    @property
    def mean(self) -> float:
        return float(np.mean(self.per_face)) if len(self.per_face) else float("nan")

    @property
    def failure_rate(self) -> float:
        n = len(self.per_face) + len(self.failed)
        return (int((self.per_face > FAILURE_NME).sum()) + len(self.failed)) / max(n, 1)

    def lines(self) -> list[str]:
        """A plain-text report, one line per face, then the summary."""
        out = [f"{n}\tNME {e:.4f}{'  FAIL' if e > FAILURE_NME else ''}" for n, e in zip(self.names, self.per_face)]
        out += [f"{n}\tno face found  FAIL" for n in self.failed]
        out.append(f"mean NME {self.mean:.4f} over {len(self.per_face)} faces; "
                   f"failure rate (NME > {FAILURE_NME}) {self.failure_rate:.1%}")
        out += [f"  {region:12s} {v:.4f}" for region, v in self.per_region.items()]
        return out


def evaluate(predictions: dict, truths: dict, layout, failed: list | None = None) -> Report:
    """Compare ``{name: (n, 2) points}`` predictions with the truths, per face and per layout region."""
    names = [n for n in truths if n in predictions]
    per_face = np.array([nme(predictions[n], truths[n], layout.pupils) for n in names])
    regions = {}
    for region, idx in (layout.regions or {}).items():
        if idx:
            regions[region] = float(np.mean([nme(predictions[n], truths[n], layout.pupils, idx) for n in names]))
    return Report(names, per_face, regions, list(failed or []))
