"""Figures a researcher looks at: template overlays and labelled side-by-side sheets.

Images are float32 RGB ``(h, w, 3)`` in [0, 1]; points ``(x, y)`` pixels,
origin top-left.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from .template import Template


def draw_template(image: np.ndarray, template: Template, *, colour=(0.1, 0.9, 0.2),
                  point_colour=(1.0, 0.2, 0.2)) -> np.ndarray:
    """A copy of ``image`` with the template's lines and points drawn on it."""
    out = np.ascontiguousarray(np.clip(image, 0, 1), dtype=np.float32).copy()
    scale = max(out.shape[:2]) / 600.0
    thick = max(1, int(round(scale)))
    pts = template.points
    for line in template.lines:
        idx = list(line.indices)
        if len(idx) < 2:
            continue
        poly = np.rint(pts[idx] * 16).astype(np.int32)
        cv2.polylines(out, [poly], bool(line.closed), colour, thick, cv2.LINE_AA, shift=4)
    r = max(2, int(round(2 * scale)))
    for x, y in pts:
        cv2.circle(out, (int(round(x * 16)), int(round(y * 16))), r * 16, point_colour, -1, cv2.LINE_AA, shift=4)
    return out


def sheet(images: Sequence[np.ndarray], labels: Sequence[str], *, height: int = 480,
          title: str | None = None) -> np.ndarray:
    """Images side by side, each scaled to ``height`` pixels, with a label under each."""
    tiles = []
    for img, label in zip(images, labels):
        img = np.clip(np.asarray(img, dtype=np.float32), 0, 1)
        w = int(round(img.shape[1] * height / img.shape[0]))
        tile = cv2.resize(img, (w, height), interpolation=cv2.INTER_AREA)
        band = _text_band(label, w, 44, 30)
        tiles.append(np.vstack([tile, band]))
    gap = np.ones((height + 44, 8, 3), np.float32)
    row = np.hstack([t for tile in tiles for t in (tile, gap)][:-1])
    if title:
        band = _text_band(title, row.shape[1], 48, 33, scale=0.9)
        row = np.vstack([band, row])
    return row


def _text_band(text: str, width: int, height: int, baseline: int, scale: float = 0.7) -> np.ndarray:
    """A white float32 band with ``text`` centred on it (OpenCV draws text on 8-bit only)."""
    band = np.full((height, width, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    (tw, _), _ = cv2.getTextSize(text, font, scale, 2)
    while tw > band.shape[1] - 8 and scale > 0.3:
        scale *= 0.9
        (tw, _), _ = cv2.getTextSize(text, font, scale, 2)
    x = max(4, (band.shape[1] - tw) // 2)
    cv2.putText(band, text, (x, baseline), font, scale, (25, 25, 25), 2, cv2.LINE_AA)
    return band.astype(np.float32) / 255.0
