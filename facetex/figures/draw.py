"""Figures a researcher looks at: template overlays and labelled side-by-side sheets.

Images are float32 RGB ``(h, w, 3)`` in [0, 1]; points ``(x, y)`` pixels,
origin top-left.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from facetex.types.options import POSITIONS
from facetex.types.template import Template


def draw_template(image: np.ndarray, template: Template, *, colour=(0.1, 0.9, 0.2),
                  point_colour=(1.0, 0.2, 0.2), lines: bool = True, points: bool = True,
                  indices: bool = False, highlight: Sequence[int] = ()) -> np.ndarray:
    """A copy of ``image`` with the template's lines, points and (optionally) point numbers drawn on it.

    ``highlight``: point indices drawn larger, in yellow (e.g. the worst-fitting points).
    """
    out = np.ascontiguousarray(np.clip(image[:, :, :3], 0, 1), dtype=np.float32).copy()
    scale = max(out.shape[:2]) / 600.0
    thick = max(1, int(round(scale)))
    pts = template.points
    if lines:
        for line in template.lines:
            idx = list(line.indices)
            if len(idx) < 2:
                continue
            poly = np.rint(pts[idx] * 16).astype(np.int32)
            cv2.polylines(out, [poly], bool(line.closed), colour, thick, cv2.LINE_AA, shift=4)
    r = max(2, int(round(2 * scale)))
    if points:
        for x, y in pts:
            cv2.circle(out, (int(round(x * 16)), int(round(y * 16))), r * 16, point_colour, -1, cv2.LINE_AA, shift=4)
    for i in highlight:
        x, y = pts[int(i)]
        cv2.circle(out, (int(round(x * 16)), int(round(y * 16))), 2 * r * 16, (1.0, 0.9, 0.0), thick,
                   cv2.LINE_AA, shift=4)
    if indices:
        img8 = (out * 255).round().astype(np.uint8)
        fs = 0.32 * scale
        for i, (x, y) in enumerate(pts):
            cv2.putText(img8, str(i), (int(x) + r + 1, int(y) - r - 1), cv2.FONT_HERSHEY_SIMPLEX, fs,
                        (20, 40, 200), max(1, thick // 2 + 1), cv2.LINE_AA)
        out = img8.astype(np.float32) / 255
    return out


def label_image(image: np.ndarray, text: str, *, position="top", size: float = 1.0,
                colour=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A copy of ``image`` with ``text`` written on it.

    ``position``: one of :data:`POSITIONS` or an ``(x, y)`` pixel (the text's
    bottom-left corner); ``size`` scales the text (1 = about 4 % of the
    image height).
    """
    img = image[:, :, :3]
    h, w = img.shape[:2]
    img8 = (np.clip(img, 0, 1) * 255).round().astype(np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    fs = size * h / 750.0
    thick = max(1, int(round(2 * fs)))
    (tw, th), base = cv2.getTextSize(text, font, fs, thick)
    m = int(0.02 * h) + thick
    if isinstance(position, str):
        if position not in POSITIONS:
            from facetex.core.errors import FacetexError

            raise FacetexError(f"unknown position {position!r} (use {', '.join(POSITIONS)} or x,y)", param="position")
        x = m if position.endswith("left") else w - tw - m if position.endswith("right") else (w - tw) // 2
        y = m + th if position.startswith("top") else h - m - base
    else:
        x, y = (int(round(v)) for v in position)
    rgb = tuple(int(round(255 * c)) for c in colour)
    cv2.putText(img8, text, (x, y), font, fs, rgb, thick, cv2.LINE_AA)
    out = img8.astype(np.float32) / 255
    if image.shape[2] == 4:
        out = np.concatenate([out, image[:, :, 3:]], axis=2)
    return out


def contact_sheet(images: Sequence[np.ndarray], captions: Sequence[str] | None = None, *, columns: int | None = None,
                  tile_height: int = 300, gap: int = 8, background=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Images in a grid (``columns``, default about square), each scaled to ``tile_height``, captions under them."""
    n = len(images)
    if n == 0:
        from facetex.core.errors import FacetexError

        raise FacetexError("a sheet needs at least one image")
    columns = columns or int(np.ceil(np.sqrt(n)))
    caption_h = 36 if captions else 0
    tiles = []
    for k, img in enumerate(images):
        img = np.clip(np.asarray(img[:, :, :3], np.float32), 0, 1)
        tw = max(1, int(round(img.shape[1] * tile_height / img.shape[0])))
        tile = cv2.resize(img, (tw, tile_height), interpolation=cv2.INTER_AREA)
        if captions:
            tile = np.vstack([tile, _text_band(str(captions[k]), tw, caption_h, 25, scale=0.6)])
        tiles.append(tile)
    cell_w = max(t.shape[1] for t in tiles)
    cell_h = tile_height + caption_h
    rows = int(np.ceil(n / columns))
    sheet_img = np.empty((rows * cell_h + (rows + 1) * gap, columns * cell_w + (columns + 1) * gap, 3), np.float32)
    sheet_img[:] = np.asarray(background, np.float32)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        y = gap + r * (cell_h + gap)
        x = gap + c * (cell_w + gap) + (cell_w - tile.shape[1]) // 2
        sheet_img[y:y + tile.shape[0], x:x + tile.shape[1]] = tile
    return sheet_img


def strip(images: Sequence[np.ndarray], labels: Sequence[str], *, height: int = 480,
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


def bar_chart(groups: Sequence[str], series: dict[str, Sequence[float]], *, title: str = "",
              ylabel: str = "", size: tuple[int, int] = (560, 900)) -> np.ndarray:
    """A grouped bar chart as a float32 RGB image: one group per label, one bar per series.

    Negative values hang below a zero line.
    """
    h, w = size
    img = np.full((h, w, 3), 255, np.uint8)
    colours = [(70, 110, 200), (220, 120, 50), (90, 170, 90), (150, 80, 160)]
    left, right, top, bottom = 80, 20, 50, 90
    values = np.array([list(v) for v in series.values()], dtype=float)
    vmax = max(float(values.max()), 0.0) * 1.1
    vmin = min(float(values.min()), 0.0) * 1.1
    if vmax - vmin < 1e-12:
        vmax = 1e-12
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, title, (left, 32), font, 0.65, (20, 20, 20), 2, cv2.LINE_AA)
    y_bottom, y_top = h - bottom, top

    def y_of(v: float) -> int:
        return int(round(y_bottom - (y_bottom - y_top) * (v - vmin) / (vmax - vmin)))

    y0 = y_of(0.0)
    cv2.line(img, (left, y0), (w - right, y0), (0, 0, 0), 1)
    cv2.line(img, (left, y_bottom), (left, y_top), (0, 0, 0), 1)
    for k in range(5):  # y ticks
        v = vmin + (vmax - vmin) * k / 4
        y = y_of(v)
        cv2.line(img, (left - 4, y), (left, y), (0, 0, 0), 1)
        cv2.putText(img, f"{v:.4f}", (4, y + 4), font, 0.38, (40, 40, 40), 1, cv2.LINE_AA)
    n_groups, n_series = len(groups), len(series)
    gw = (w - left - right) / n_groups
    bw = gw * 0.8 / n_series
    for g, label in enumerate(groups):
        for s in range(n_series):
            x = int(left + g * gw + gw * 0.1 + s * bw)
            cv2.rectangle(img, (x, y_of(values[s, g])), (int(x + bw) - 2, y0), colours[s % len(colours)], -1)
        (tw, _), _ = cv2.getTextSize(label, font, 0.4, 1)
        cv2.putText(img, label, (int(left + g * gw + (gw - tw) / 2), y_bottom + 18), font, 0.4, (20, 20, 20), 1,
                    cv2.LINE_AA)
    for s, name in enumerate(series):  # legend
        x = left + 10 + s * 260
        cv2.rectangle(img, (x, h - 40), (x + 18, h - 24), colours[s % len(colours)], -1)
        cv2.putText(img, name, (x + 26, h - 27), font, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    if ylabel:
        cv2.putText(img, ylabel, (left + 6, top + 14), font, 0.42, (60, 60, 60), 1, cv2.LINE_AA)
    return img.astype(np.float32) / 255.0


def _texture_chart(members_mean: np.ndarray, prototype: np.ndarray, title: str = "") -> np.ndarray:
    """Bar chart of mean smoothed magnitude per level and orientation: members vs prototype.

    Both arrays are ``(levels, 2)`` as :func:`facetex.texture.magnitudes.texture_profile` returns.
    """
    groups = [f"L{k + 1} {o}" for k in range(len(prototype)) for o in ("x", "y")]
    ratio = prototype.ravel() / np.maximum(members_mean.ravel(), 1e-12)
    subtitle = title or f"texture inside the face (prototype / members: {ratio.min():.0%} - {ratio.max():.0%})"
    return bar_chart(groups, {"members (mean)": members_mean.ravel(), "prototype": prototype.ravel()},
                     title=subtitle, ylabel="mean smoothed magnitude (eq. 6)")


# --------------------------------------------------------------------------- the verbs

def draw(face, *, lines: bool = True, points: bool = True, indices: bool = False):
    """``face`` with its template drawn over the image.

    Parameters
    ----------
    face : Face
    lines, points : bool, optional
        Draw the template's lines and its points (default both).
    indices : bool, optional
        Write each point's number beside it.

    Returns
    -------
    Face
        The same template over the drawn image.

    Examples
    --------
    >>> import numpy as np
    >>> from facetex.types.face import Face
    >>> from facetex.types.template import Line, Template
    >>> face = Face(Template(np.array([[10.0, 10.0], [50.0, 40.0]]), (Line((0, 1)),)), np.ones((64, 64, 3), np.float32))
    >>> drawn = draw(face)
    >>> bool((drawn.image != face.image).any()), drawn.points.tolist() == face.points.tolist()
    (True, True)
    """
    return face.evolve(image=draw_template(face.pixels(), face.template, lines=lines, points=points,
                                           indices=indices))


def label(image, text: str, *, position="top", size: float = 1.0, colour="black"):
    """``text`` written on ``image``.

    Parameters
    ----------
    image : Face or ndarray, shape (h, w, 3)
        A face (its template kept) or an image, float32 RGB in [0, 1].
    text : str
    position : str or (x, y), optional
        One of :data:`~facetex.types.options.POSITIONS` (default ``"top"``) or an ``(x, y)`` pixel.
    size : float, optional
        1 (default) is about 4 % of the image height.
    colour : str, optional
        A colour name, ``#rrggbb`` or ``rgb(r,g,b)`` (see :mod:`facetex.geometry.fill`).

    Returns
    -------
    Face or ndarray
        Whatever ``image`` was, with the text on it.

    Examples
    --------
    >>> import numpy as np
    >>> out = label(np.ones((100, 200, 3), np.float32), "A")
    >>> out.shape, bool(out.min() < 0.5)
    ((100, 200, 3), True)
    """
    from facetex.core.errors import FacetexError
    from facetex.geometry.fill import parse_fill

    rgb = parse_fill(colour)
    if isinstance(rgb, str):
        raise FacetexError(f"{colour!r} is not a colour", param="colour")
    if hasattr(image, "template"):
        return image.evolve(image=label_image(image.pixels(), text, position=position, size=size, colour=rgb))
    return label_image(np.asarray(image, np.float32), text, position=position, size=size, colour=rgb)


def sheet(images: Sequence, *, columns: int | None = None, captions="name", tile_height: int = 300) -> np.ndarray:
    """A contact sheet: ``images`` in a grid, each scaled to ``tile_height`` pixels, captions under them.

    Parameters
    ----------
    images : sequence of Face or ndarray
        Faces or float32 RGB images (read files first, with :func:`facetex.io.images.read_image`).
    columns : int, optional
        Default: about square.
    captions : {"name", "file", "none"} or sequence of str, optional
        A face's stem (default; arrays are numbered), its file name, none, or one text per image.
    tile_height : int, optional
        Pixels (default 300).

    Returns
    -------
    ndarray, shape (h, w, 3)
        float32 RGB in [0, 1].

    Examples
    --------
    >>> import numpy as np
    >>> grid = sheet([np.zeros((50, 40, 3), np.float32)] * 3, captions=["a", "b", "c"], tile_height=50)
    >>> grid.shape
    (196, 104, 3)
    """
    from pathlib import Path

    from facetex.core.errors import FacetexError

    arrays, names = [], []
    for im in images:
        if hasattr(im, "template"):
            arrays.append(im.pixels())
            names.append((im.name, im.path.name if im.path is not None else im.name))
        elif isinstance(im, (str, Path)):
            raise FacetexError("takes faces or arrays; read files first (facetex.read_image)", param="images")
        else:
            arrays.append(np.asarray(im, np.float32))
            names.append((str(len(names) + 1), str(len(names) + 1)))
    if isinstance(captions, str):
        if captions not in ("name", "file", "none"):
            raise FacetexError(f"must be name, file, none or one caption per image, got {captions!r}",
                               param="captions")
        text = None if captions == "none" else [n[0] if captions == "name" else n[1] for n in names]
    else:
        text = [str(c) for c in captions]
        if len(text) != len(arrays):
            raise FacetexError(f"{len(text)} captions for {len(arrays)} images", param="captions")
    return contact_sheet(arrays, text, columns=columns, tile_height=tile_height)


@dataclass(frozen=True)
class TextureComparison:
    """A prototype's texture against its members' (:func:`texture_plot`).

    Attributes
    ----------
    members, prototype : ndarray, shape (levels, 2)
        Mean smoothed magnitude inside the face per level (finest first) and orientation (x, y).
    figure : ndarray, shape (h, w, 3)
        The chart, float32 RGB.
    """

    members: np.ndarray
    prototype: np.ndarray
    figure: np.ndarray

    def rows(self) -> list[tuple]:
        """``(level, orientation, members' mean, prototype, ratio)`` per subband (level from 1)."""
        return [(k + 1, o, float(self.members[k, j]), float(self.prototype[k, j]),
                 float(self.prototype[k, j]) / max(float(self.members[k, j]), 1e-12))
                for k in range(len(self.prototype)) for j, o in enumerate("xy")]


def texture_plot(prototype, faces, *, texture_channels: str = "luminance") -> TextureComparison:
    """How a prototype's texture compares with its members': the mean smoothed magnitude (eq. 6) inside the
    face, per level and orientation, of the prototype and of its members carried into its shape, and a chart.

    A plain blend sits well below its members at the fine levels; a textured prototype should match them.

    Parameters
    ----------
    prototype : Face
    faces : sequence of Face
        Its members (any size; they are carried into the prototype's shape).
    texture_channels : {"luminance", "rgb"}, optional
        The signal compared (default luminance).

    Returns
    -------
    TextureComparison
        The numbers (:meth:`TextureComparison.rows`) and the chart.

    Examples
    --------
    >>> import facetex as ft
    >>> plain, textured = ft.shipped_prototype("young"), ft.shipped_prototype("young_textured")
    >>> cmp = ft.texture_plot(plain, [textured])  # the textured one standing in for a member
    >>> level, orientation, members, prototype, ratio = cmp.rows()[0]
    >>> (level, orientation), bool(ratio < 0.9)  # the blend lost fine texture
    ((1, 'x'), True)
    """
    from facetex.texture.magnitudes import texture_profile

    members, proto = texture_profile(prototype, faces, channels=texture_channels)
    return TextureComparison(members, proto, _texture_chart(members, proto))
