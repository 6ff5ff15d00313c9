"""Face detection for initialising the search: OpenCV's bundled Haar cascades.

No download: the cascades ship inside the opencv wheel (``cv2.data``).
Detection runs on a copy reduced to at most ``DETECT_SIZE`` pixels on the
long side. A detection is *confirmed* when the eye cascade finds two eyes in
its upper half; the eyes also give the face's roll. If no upright detection
is confirmed (the face cascade tolerates only about +-15 degrees of roll, and
false positives have no eyes), the image is tried rotated by ``ROTATIONS``
degrees as well. Confirmed faces come first, then larger ones. Boxes are
returned in the original image's pixels.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import cv2
import numpy as np

from facetex.geometry.warp import warp_affine

DETECT_SIZE = 360
ROTATIONS = (25.0, -25.0)
_LOCAL = threading.local()  # one set of cascades per thread: detection runs in worker threads


@dataclass
class Detection:
    """A face found by the detector.

    ``centre`` is the box centre ``(x, y)`` in image pixels, ``width`` the box
    side in pixels, ``angle`` the face's in-plane roll in radians, in image
    coordinates (y down): the direction of the line from the image-left eye
    to the image-right eye (0 = level, positive = clockwise on screen).
    """

    centre: np.ndarray
    width: float
    angle: float
    confirmed: bool = False


def _cascade(name: str) -> cv2.CascadeClassifier:
    cache = _LOCAL.__dict__.setdefault("cascades", {})
    if name not in cache:
        c = cv2.CascadeClassifier(cv2.data.haarcascades + name)
        if c.empty():
            raise RuntimeError(f"OpenCV's {name} is missing from this installation")
        cache[name] = c
    return cache[name]


def _to_grey_u8(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return img


def _detect_upright(grey: np.ndarray, min_size: int):
    boxes = _cascade("haarcascade_frontalface_alt2.xml").detectMultiScale(
        grey, scaleFactor=1.1, minNeighbors=3, minSize=(min_size, min_size))
    return [tuple(map(float, b)) for b in boxes]


def _eye_roll(grey: np.ndarray, box) -> float | None:
    """Roll angle (radians, image coordinates) from two eyes found in the box's upper half."""
    x, y, w, h = (int(round(v)) for v in box)
    roi = grey[max(y, 0): max(y + h // 2 + h // 8, 0), max(x, 0): max(x + w, 0)]
    if roi.size == 0:
        return None
    eyes = _cascade("haarcascade_eye.xml").detectMultiScale(roi, 1.1, 3, minSize=(max(w // 10, 8),) * 2,
                                                            maxSize=(max(w // 3, 9),) * 2)
    if len(eyes) < 2:
        return None
    eyes = sorted(eyes, key=lambda e: -e[2])[:2]
    (ax, ay, aw, ah), (bx, by, bw, bh) = sorted(eyes, key=lambda e: e[0])
    dx = (bx + bw / 2) - (ax + aw / 2)
    dy = (by + bh / 2) - (ay + ah / 2)
    if dx < 0.2 * w:
        return None
    return math.atan2(dy, dx)


#: The smallest face looked for, as a fraction of the reduced image's short side.
MIN_FACE = 0.08


def detect_faces(image: np.ndarray, min_face: float = MIN_FACE, rotations=ROTATIONS) -> list[Detection]:
    """Faces in ``image`` (RGB float [0, 1], or uint8/grey), largest first (see :class:`Detection`).

    ``min_face``: the smallest face looked for (fraction of the short side; the
    cascade's time grows quickly as it falls: 0.25 takes 5 ms, 0.08 40 ms at
    360 px). ``rotations``: the rolls also tried when no upright face is confirmed.
    """
    img = np.asarray(image)
    k = min(1.0, DETECT_SIZE / max(img.shape[:2]))
    if k < 1:  # reduce first: converting the full-size image cost more than the detection
        img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
    small = cv2.equalizeHist(_to_grey_u8(img))
    min_size = max(24, int(min_face * min(small.shape)))
    h, w = small.shape
    found: list[Detection] = []
    for deg in (0.0,) + tuple(rotations):
        if deg == 0.0:
            rotated, R = small, None
        else:
            R = cv2.getRotationMatrix2D((w / 2, h / 2), deg, 1.0)
            rotated = warp_affine(small, R, (w, h))
        boxes = _detect_upright(rotated, min_size)
        for box in boxes:
            bx, by, bw, bh = box
            c = np.array([bx + bw / 2, by + bh / 2])
            if R is not None:  # back to the unrotated small image
                c = cv2.invertAffineTransform(R) @ np.r_[c, 1.0]
            roll = _eye_roll(rotated, box)
            # getRotationMatrix2D turns content by -deg in y-down angles; undo it.
            angle = (roll or 0.0) + math.radians(deg)
            found.append(Detection(centre=(c + 0.5) / k - 0.5, width=bw / k, angle=angle,
                                   confirmed=roll is not None))
        if any(d.confirmed for d in found):
            break
    return sorted(found, key=lambda d: (not d.confirmed, -d.width))


#: When only the largest face is wanted, faces this large (fraction of the short side) are looked for first.
QUICK_MIN_FACE = 0.25


def search_starts(image: np.ndarray, largest: bool = True) -> list[Detection]:
    """The detections a search starts from, largest (confirmed) first, none overlapping a larger one.

    ``largest``: at most one, and big confirmed faces are looked for first
    (a portrait's face is big: 8x faster than the full search). Training
    relates the true pose to these same boxes.
    """
    dets = [d for d in detect_faces(image, min_face=QUICK_MIN_FACE, rotations=()) if d.confirmed] if largest else []
    kept: list[Detection] = []
    for d in dets or detect_faces(image):
        if all(np.hypot(*(d.centre - k.centre)) > 0.5 * max(d.width, k.width) for k in kept):
            kept.append(d)
    return kept[:1] if largest else kept
