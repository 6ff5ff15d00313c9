"""Image reading and writing at the edges of the pipeline.

Inside facetex an image is a float32 array of shape ``(height, width, 3)``,
RGB, values in [0, 1] (sRGB-encoded, as stored: no linearisation). Reading
converts whatever the file holds to that; writing converts back to 8-bit
sRGB with rounding (not truncation).

Conversions on reading (documented behaviour):
- grey images are replicated to three channels;
- 16-bit images are scaled by 1/65535 (full precision kept in float32);
- an alpha channel is composited over white, then dropped.

All writes are atomic: the bytes go to a temporary file in the destination
folder, which is then renamed over the target, so an interrupted run never
leaves a half-written output.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

from facetex.core.errors import FacetexError
from facetex.core.files import atomic_write_files, read_bytes
from facetex.core.context import current


def max_pixels() -> int:
    """Images above this many pixels are refused, from the header, before any decoding (a 1350 x 1350
    photo is 1.8 MP): the active run's setting (:class:`facetex.core.context.Settings`), 80 million by
    default, ``FACETEX_MAX_PIXELS`` or the command line's ``--max-pixels`` to change it."""
    return current().settings.max_pixels



_WRITE_EXT = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"}


def header_size(source) -> tuple[int, int] | None:
    """``(height, width)`` from an image's header (a path or a file object), without decoding, as the image
    is shown (a phone photo's EXIF orientation applied); None if unknown."""
    got = header_info(source)
    return None if got is None else got[0]


def _exif(im):
    """The EXIF block of an opened image, read from its header. A PNG's ``getexif()`` would decode the whole
    image to look for an eXIf chunk after the pixels (40 ms a face); one before them is in ``info``."""
    from PIL import Image

    if im.format == "PNG":
        exif = Image.Exif()
        raw = im.info.get("exif")
        if raw:
            exif.load(raw)
        return exif
    return im.getexif()


def header_info(source) -> tuple[tuple[int, int], int] | None:
    """``((height, width) as shown, EXIF orientation 1-8)`` from an image's header; None if unknown."""
    import warnings

    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Pillow's own bomb warning: we apply our own limit
            with Image.open(source) as im:
                w, h = im.size
                try:
                    orientation = int(_exif(im).get(0x0112, 1))
                except Exception:  # a damaged EXIF block: the pixels as stored
                    orientation = 1
        orientation = orientation if 1 <= orientation <= 8 else 1
        return ((w, h) if orientation >= 5 else (h, w)), orientation
    except Image.DecompressionBombError:
        return (max_pixels() + 1, 1), 1  # beyond Pillow's own hard limit: certainly beyond ours
    except Exception:  # not a format Pillow knows
        return None


def check_size(size: tuple[int, int], path) -> None:
    """:class:`FacetexError` unless an image of ``size`` (h, w) is within :func:`max_pixels`."""
    h, w = size
    if h <= 0 or w <= 0:
        raise FacetexError(f"image header gives an empty size ({w} x {h})", path)
    limit = max_pixels()
    if h * w > limit:
        raise FacetexError(f"image is {w} x {h} pixels, over the limit of {limit:,}", path, hint="max_pixels")


def check_structure(data: bytes, path) -> None:
    """Refuse truncated or damaged PNG and JPEG files before the decoder sees (and prints about) them."""
    import zlib

    if data[:8] == b"\x89PNG\r\n\x1a\n":
        pos, n = 8, len(data)
        while True:
            if pos + 12 > n:
                raise FacetexError("image file is truncated (PNG ends early)", path)
            length = int.from_bytes(data[pos:pos + 4], "big")
            kind = data[pos + 4:pos + 8]
            end = pos + 12 + length
            if end > n:
                raise FacetexError("image file is truncated (PNG ends early)", path)
            crc = int.from_bytes(data[end - 4:end], "big")
            if zlib.crc32(data[pos + 4:end - 4]) != crc:
                raise FacetexError(f"image file is damaged (PNG chunk {kind.decode('latin-1')!r} fails its "
                                   "checksum)", path)
            if kind == b"IEND":
                return
            pos = end
    if data[:2] == b"\xff\xd8" and b"\xff\xd9" not in data[-65536:]:
        raise FacetexError("image file is truncated (JPEG has no end marker)", path)


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as float32 RGB in [0, 1], shape ``(height, width, 3)``.

    The size is read from the header first: an image over :func:`max_pixels`
    (a decompression bomb, a lying header) is refused before any decoding,
    and truncated or damaged PNG and JPEG files before the decoder runs.
    Raises :class:`FacetexError` naming the file if it is missing,
    unreadable, not an image, damaged or too large.

    Parameters
    ----------
    path : str or path
        JPEG, PNG, TIFF or BMP, 8-bit (or 16-bit) sRGB; grey and RGBA images come as RGB.

    Returns
    -------
    ndarray, shape (height, width, 3)
        float32 RGB in [0, 1], full resolution.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> img = ft.read_image(training_templates.path("demo/young.png"))
    >>> img.shape, img.dtype, bool(0 <= img.min() and img.max() <= 1)
    ((600, 600, 3), dtype('float32'), True)
    """
    return to_float_rgb(_decode(path), path)


def read_image_native(path: str | os.PathLike) -> np.ndarray:
    """:func:`read_image`, except that an 8-bit colour or grey file stays uint8 RGB ``(h, w, 3)`` (0-255).

    For code that only resamples and sums the pixels (the members of an
    average): it skips a float conversion and handles a third of the bytes.
    """
    raw = _decode(path)
    if raw.dtype == np.uint8 and raw.ndim == 3 and raw.shape[2] == 3:
        return cv2.cvtColor(raw, cv2.COLOR_BGR2RGB)
    if raw.dtype == np.uint8 and (raw.ndim == 2 or raw.shape[2] == 1):
        return cv2.cvtColor(raw.reshape(raw.shape[:2]), cv2.COLOR_GRAY2RGB)
    return to_float_rgb(raw, path)


def _decode(path: str | os.PathLike) -> np.ndarray:
    """The checked, decoded array of an image file, as OpenCV gives it (BGR, any depth)."""
    import io

    path = Path(path)
    data = read_bytes(path)
    if not data:
        raise FacetexError("image file is empty", path)
    info = header_info(io.BytesIO(data))
    size, orientation = info if info is not None else (None, 1)
    if size is not None:
        check_size(size, path)
    check_structure(data, path)
    raw = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise FacetexError("cannot read image (not an image file, or corrupt)", path)
    raw = oriented(raw, orientation)  # as every browser shows it, so a template drawn on it matches
    check_size(raw.shape[:2], path)
    if size is not None and tuple(raw.shape[:2]) != tuple(size):
        raise FacetexError(f"image decodes to {raw.shape[1]} x {raw.shape[0]} pixels but its header says "
                           f"{size[1]} x {size[0]} (damaged file?)", path)
    return raw


def oriented(raw: np.ndarray, orientation: int) -> np.ndarray:
    """The stored pixels turned as EXIF ``orientation`` (1-8) says the image is shown.

    Examples
    --------
    >>> a = np.arange(6).reshape(2, 3)
    >>> oriented(a, 6).tolist()  # stored turned left: shown turned a quarter clockwise
    [[3, 0], [4, 1], [5, 2]]
    """
    turn = {1: lambda a: a, 2: lambda a: a[:, ::-1], 3: lambda a: a[::-1, ::-1], 4: lambda a: a[::-1],
            5: lambda a: np.swapaxes(a, 0, 1), 6: lambda a: np.rot90(a, -1), 7: lambda a: np.rot90(a, -1)[::-1],
            8: lambda a: np.rot90(a, 1)}
    return np.ascontiguousarray(turn.get(orientation, turn[1])(raw))


def read_image_cached(path: str | os.PathLike) -> np.ndarray:
    """:func:`read_image`, reusing the run's last few decoded images (:attr:`Context.images
    <facetex.core.context.Context>`; a prototype used by every item of a job is decoded once).

    Keyed by path, size and modification time, so a changed file is read again; the arrays are
    returned read-only, so no caller can alter a shared one.
    """
    p = Path(path)
    try:
        st = p.stat()
        key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        return read_image(p)
    cache = current().images
    hit = cache.get(key)
    if hit is not None:
        return hit
    img = read_image(p)
    img.setflags(write=False)
    cache.put(key, img)
    return img


def to_float_rgb(raw: np.ndarray, path: str | os.PathLike = "<array>") -> np.ndarray:
    """Convert an OpenCV-decoded array (BGR/BGRA/grey, 8- or 16-bit) to float32 RGB in [0, 1]."""
    if raw.dtype == np.uint8:
        scale = 1.0 / 255.0
    elif raw.dtype == np.uint16:
        scale = 1.0 / 65535.0
    elif raw.dtype in (np.float32, np.float64):
        scale = 1.0
    else:
        raise FacetexError(f"unsupported pixel type {raw.dtype}", path)
    if raw.ndim == 3 and raw.shape[2] == 3:
        return np.multiply(cv2.cvtColor(raw, cv2.COLOR_BGR2RGB), np.float32(scale), dtype=np.float32)
    img = raw.astype(np.float32) * np.float32(scale)
    if img.ndim == 2:
        return np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))
    if img.shape[2] == 1:
        return np.ascontiguousarray(np.repeat(img, 3, axis=2))
    if img.shape[2] == 4:
        alpha = img[:, :, 3:4]
        img = img[:, :, :3] * alpha + (1.0 - alpha)
    elif img.shape[2] != 3:
        raise FacetexError(f"unsupported number of channels ({img.shape[2]})", path)
    return np.ascontiguousarray(img[:, :, ::-1])  # BGR -> RGB


def to_uint8(image: np.ndarray) -> np.ndarray:
    """float RGB in [0, 1] -> uint8, rounded to nearest (half to even, as ``np.rint``) and clipped.

    >>> to_uint8(np.array([[-0.1, 0.5 / 255, 1.5 / 255, 1.2]], np.float32)).tolist()
    [[0, 0, 2, 255]]
    """
    # Negatives to 0 first (convertScaleAbs takes |x|), then one pass: scale, round, saturate at 255.
    return cv2.convertScaleAbs(np.maximum(np.asarray(image, dtype=np.float32), np.float32(0)), alpha=255.0)


def encode_image(image: np.ndarray, ext: str, chunks: dict | None = None) -> bytes:
    """Encode float32 RGB(A) [0, 1] (or uint8) as 8-bit sRGB bytes of format ``ext``.

    A 4-channel image keeps its alpha (PNG, TIFF only). ``chunks``: extra PNG
    chunks (4-byte kind -> body) that a PNG carries (other formats ignore them).
    """
    img8 = image if image.dtype == np.uint8 else to_uint8(image)
    if img8.ndim == 3 and img8.shape[2] == 4:
        if ext not in (".png", ".tif", ".tiff"):
            raise FacetexError(f"a transparent image needs a .png or .tif output, not {ext}")
        img8 = cv2.cvtColor(img8, cv2.COLOR_RGBA2BGRA)
    elif img8.ndim == 3:
        img8 = np.ascontiguousarray(img8[:, :, ::-1])
    params: list[int] = []
    if ext == ".png":
        # zlib level 1, run-length matching and the "up" row filter: on a 1350 x 1350
        # face 46 ms and 1.10 MB, against 53 ms / 1.16 MB without run-length
        # matching and 139 ms for libpng's adaptive filters.
        params = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
        if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.10
            params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    elif ext in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, 95]
    ok, buf = cv2.imencode(ext, img8, params)
    if not ok:
        raise FacetexError(f"cannot encode image as {ext}")
    data = buf.tobytes()
    if ext == ".png":
        for kind, body in (chunks or {}).items():
            data = with_png_chunk(data, kind, body)
        info = current().provenance
        if info is not None:
            data = _with_text_chunk(data, PROVENANCE_KEY, json.dumps(info, sort_keys=True, separators=(",", ":")))
    return data


#: The PNG text-chunk keyword under which a job records how a stimulus was made.
PROVENANCE_KEY = "facetex"


def provenance(info: dict):
    """Within the block, every PNG encoded (in this thread and the tasks it hands to a pool) carries ``info``
    (JSON) as a ``facetex`` text chunk: the active run context with that provenance."""
    return current().derive(provenance=info).active()


def with_png_chunk(png: bytes, kind: bytes, body: bytes) -> bytes:
    """``png`` with a chunk ``kind`` (4 bytes) holding ``body``, right after its header chunk."""
    chunk = struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    end_of_header = 8 + 25  # signature + IHDR chunk
    return png[:end_of_header] + chunk + png[end_of_header:]


def _with_text_chunk(png: bytes, key: str, text: str) -> bytes:
    """``png`` with a ``tEXt`` chunk ``key``/``text`` right after its header chunk."""
    return with_png_chunk(png, b"tEXt", key.encode("latin-1") + b"\x00" + text.encode("latin-1", "replace"))


def read_png_chunk(data: bytes, kind: bytes, prefix: bytes = b"") -> bytes | None:
    """The body (after ``prefix``) of the first chunk ``kind`` of PNG bytes ``data`` whose body starts
    with ``prefix``, or None (also for data that is not a PNG)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return None
    pos = 8
    while pos + 8 <= len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        here = data[pos + 4:pos + 8]
        if here == kind and data[pos + 8:pos + 8 + len(prefix)] == prefix:
            return data[pos + 8 + len(prefix):pos + 8 + n]
        if here == b"IEND":
            return None
        pos += 12 + n
    return None


def read_png_text(data: bytes, key: str) -> str | None:
    """The text of ``data``'s (PNG bytes) ``tEXt`` chunk ``key``, or None."""
    body = read_png_chunk(data, b"tEXt", key.encode("latin-1") + b"\x00")
    return None if body is None else body.decode("latin-1")


def encode_gif(frames, duration_ms: int = 100, loop: bool = True) -> bytes:
    """An animated GIF of float32 RGB frames (same size), ``duration_ms`` per frame."""
    import io

    from PIL import Image

    if not frames:
        raise FacetexError("an animation needs at least one frame")
    pil = [Image.fromarray(to_uint8(f[:, :, :3])) for f in frames]
    buf = io.BytesIO()
    extra = {"loop": 0} if loop else {}  # loop=0: repeat for ever
    pil[0].save(buf, format="GIF", save_all=True, append_images=pil[1:], duration=int(duration_ms), **extra)
    return buf.getvalue()


def check_image_name(path: str | os.PathLike) -> str:
    """The lower-case extension of an output image name, or :class:`FacetexError` if it is not one we write."""
    ext = Path(path).suffix.lower()
    if ext not in _WRITE_EXT:
        raise FacetexError(f"unsupported output format {ext or '(none)'!r} (use .png, .jpg, .tif or .bmp)", path)
    return ext


def write_image(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write an image to ``path`` as 8-bit sRGB, atomically (the file appears whole or not at all).

    Parameters
    ----------
    path : str or path
        The format follows the suffix (.png, .jpg, .tif, .bmp); a transparent image needs .png or .tif.
    image : ndarray, shape (height, width, 3 or 4)
        float32 RGB(A) in [0, 1], or uint8.

    Returns
    -------
    None

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import facetex as ft
    >>> out = Path(tempfile.mkdtemp()) / "grey.png"
    >>> ft.write_image(out, np.full((4, 6, 3), 0.5, np.float32))
    >>> ft.read_image(out).shape, round(float(ft.read_image(out)[0, 0, 0]), 3)
    ((4, 6, 3), 0.502)
    """
    atomic_write_files({Path(path): encode_image(image, check_image_name(path))})
