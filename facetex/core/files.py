"""Files as one unit: atomic writes of several files, folder locks, stale temporaries.

All writes go to temporaries in the destination folder first, renamed into place only when
every file is complete, so an interrupted run never leaves a half-written output.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from facetex.core.errors import FacetexError


def read_bytes(path: str | os.PathLike, what: str = "image") -> bytes:
    """The bytes of a file, or one :class:`FacetexError` naming it (missing, a folder, unreadable)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        raise FacetexError(f"{what} not found", path) from None
    except IsADirectoryError:
        raise FacetexError(f"{what} is a folder, not a file", path) from None
    except OSError as exc:
        raise FacetexError(f"cannot read {what} ({exc.strerror})", path) from None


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
                os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes 0600 files; give the usual permissions
            except OSError as exc:
                raise FacetexError(f"cannot write ({exc.strerror})", path) from None
        done: list[Path] = []
        # Another facetex process writing the same outputs waits here, so a
        # pair always comes from one writer (never its image and our .tem).
        with _folder_locks({p.parent for _, p in temps}):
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


class _folder_locks:
    """Exclusive ``flock`` on each folder (a directory descriptor: no lock files to leave behind)."""

    def __init__(self, folders):
        self.folders = sorted({str(Path(f) if str(f) else Path(".")) for f in folders})
        self.fds: list[int] = []

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # not POSIX: renames are still atomic one by one
            return self
        for f in self.folders:
            try:
                fd = os.open(f, os.O_RDONLY)
            except OSError:
                continue
            self.fds.append(fd)
            fcntl.flock(fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        for fd in self.fds:
            os.close(fd)  # closing releases the lock
        self.fds = []
        return False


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


def umask() -> int:
    """The process's file-creation mask, read without changing it where the system says it (Linux), else
    by setting and restoring it (at the first write, never at import)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def make_folder(folder: str | os.PathLike) -> Path:
    """Create ``folder`` (and its parents) or raise one clear :class:`FacetexError`."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FacetexError("output folder is a file", folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise FacetexError("cannot create the output folder: part of its path is a file", folder) from None
    except OSError as exc:
        raise FacetexError(f"cannot create the output folder ({exc.strerror})", folder) from None
    return folder
