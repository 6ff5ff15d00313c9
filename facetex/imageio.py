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

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from .errors import FacetexError

#: Images above this many pixels are refused (a 1350 x 1350 photo is 1.8 MP).
MAX_PIXELS = 80_000_000

_WRITE_EXT = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"}


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as float32 RGB in [0, 1], shape ``(height, width, 3)``.

    Raises :class:`FacetexError` naming the file if it is missing, not an
    image, or larger than :data:`MAX_PIXELS`.
    """
    path = Path(path)
    if not path.is_file():
        raise FacetexError("image not found" if not path.exists() else "not a file", path)
    data = np.fromfile(path, dtype=np.uint8)  # fromfile + imdecode: non-ASCII paths work
    raw = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if raw is None:
        raise FacetexError("cannot read image (not an image file, or corrupt)", path)
    if raw.shape[0] * raw.shape[1] > MAX_PIXELS:
        raise FacetexError(
            f"image is too large ({raw.shape[1]} x {raw.shape[0]} pixels; limit {MAX_PIXELS:,})", path)
    return to_float_rgb(raw, path)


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
    """float RGB in [0, 1] -> uint8, rounded to nearest and clipped."""
    return np.clip(np.rint(np.asarray(image, dtype=np.float32) * 255.0), 0, 255).astype(np.uint8)


def encode_image(image: np.ndarray, ext: str) -> bytes:
    """Encode float32 RGB(A) [0, 1] (or uint8) as 8-bit sRGB bytes of format ``ext``.

    A 4-channel image keeps its alpha (PNG, TIFF only).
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
        # zlib level 1 and the "up" row filter: on a 1350 x 1350 face 85 ms and
        # 1.9 MB, against 139 ms and 1.9 MB for libpng's adaptive filters.
        params = [cv2.IMWRITE_PNG_COMPRESSION, 1]
        if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.10
            params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    elif ext in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, 95]
    ok, buf = cv2.imencode(ext, img8, params)
    if not ok:
        raise FacetexError(f"cannot encode image as {ext}")
    return buf.tobytes()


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
    """Write float32 RGB(A) [0, 1] (or uint8) to ``path`` as 8-bit sRGB, atomically.

    The format follows the extension (.png, .jpg, .tif, .bmp).
    """
    atomic_write_files({Path(path): encode_image(image, check_image_name(path))})


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename."""
    atomic_write_files({Path(path): data})


#: Temporary files are named ``.facetex-<pid>-<random>.tmp`` in the output's
#: folder: short (a long output name cannot overflow the file-name limit),
#: hidden, and tied to the writing process so later runs can clean up after a
#: killed one (:func:`remove_stale_temporaries`).
TEMP_PREFIX = ".facetex-"
TEMP_SUFFIX = ".tmp"


def atomic_write_files(files: dict) -> None:
    """Write several files as one unit: all appear, or none.

    ``files`` maps each path to its bytes. Everything is written to
    temporaries in the destination folders first; only when all are written
    are they renamed into place. If a write fails (disk full, permissions),
    nothing is renamed and the temporaries are removed; if a rename fails,
    the files already renamed are removed again.
    """
    temps: list[tuple[str, Path]] = []
    try:
        for path, data in files.items():
            path = Path(path)
            folder = path.parent if str(path.parent) else Path(".")
            if not folder.is_dir():
                raise FacetexError("output folder does not exist", folder)
            remove_stale_temporaries(folder)
            try:
                fd, tmp = tempfile.mkstemp(prefix=f"{TEMP_PREFIX}{os.getpid()}-", suffix=TEMP_SUFFIX, dir=folder)
            except OSError as exc:
                raise FacetexError(f"cannot write here ({exc.strerror})", path) from None
            temps.append((tmp, path))
            try:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600 files; give the usual permissions
            except OSError as exc:
                raise FacetexError(f"cannot write ({exc.strerror})", path) from None
        done: list[Path] = []
        try:
            for tmp, path in temps:
                os.replace(tmp, path)
                done.append(path)
        except OSError as exc:
            for p in done:
                _remove(str(p))
            raise FacetexError(f"cannot write ({exc.strerror})", path) from None
    finally:
        for tmp, _ in temps:
            _remove(tmp)


def remove_stale_temporaries(folder: str | os.PathLike) -> int:
    """Remove temporaries left in ``folder`` by facetex processes that no longer run; return how many."""
    removed = 0
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for e in entries:
        if not (e.name.startswith(TEMP_PREFIX) and e.name.endswith(TEMP_SUFFIX)):
            continue
        pid = e.name[len(TEMP_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            _remove(e.path)
            removed += 1
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()
