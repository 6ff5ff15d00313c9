"""Many faces in, many results out: inputs, bad-face policy, output safety, parallel runs.

Shared by the command line and the job runner, so both expand folders, skip
bad faces and protect inputs the same way.

- :func:`expand_inputs`: paths as given, a folder standing for its images;
  a file listed twice (directly, or also through its folder) is kept once.
- :func:`read_faces`: every face's template read and checked (pixels stay
  on disk); bad faces are collected, then skipped (``skip_bad``) or refused
  all at once.
- :func:`output_pair`, :func:`outputs_in_folder`: where results go, refusing
  any output that would overwrite an input; folders created with one clear
  line on failure.
- :func:`run_each`: a per-face function on all cores with a progress bar; a
  failing item is reported and the others go on.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from .errors import FacetexError
from .parallel import imap
from .progress import track
from .template import tem_path_for

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp")


def folder_images(folder: Path, with_template: bool = False) -> list[Path]:
    """The images in ``folder`` (sorted, hidden files left out; with a ``.tem`` beside them, if asked)."""
    return sorted(q for q in Path(folder).iterdir() if q.suffix.lower() in IMAGE_SUFFIXES
                  and not q.name.startswith(".") and (not with_template or tem_path_for(q).exists()))


def expand_inputs(paths: Iterable[str | os.PathLike], with_template: bool = False,
                  warn: Callable[[str], None] | None = None) -> list[Path]:
    """Paths as given, each folder replaced by its images (sorted; with a ``.tem`` beside, if asked).

    A file named twice is kept once (``warn`` is told).
    """
    out, seen = [], set()
    for p in map(Path, paths):
        if p.is_dir():
            found = folder_images(p, with_template)
            if not found:
                raise FacetexError("folder holds no " + ("delineated " if with_template else "") + "images", p)
        else:
            found = [p]
        for q in found:
            key = _key(q)
            if key in seen:
                if warn:
                    warn(f"{q}: listed more than once; used once")
                continue
            seen.add(key)
            out.append(q)
    return out


def _key(p: Path) -> str:
    try:
        return str(p.resolve())
    except OSError:
        return str(p.absolute())


def read_faces(paths: Iterable[str | os.PathLike], *, skip_bad: bool = False, layout=None,
               warn: Callable[[str], None] | None = None):
    """The :class:`~facetex.face.Face` of every input (templates read and checked, pixels on disk).

    With ``skip_bad`` every bad face is reported through ``warn`` and left
    out. Otherwise one bad face raises its own :class:`FacetexError`; several
    are each reported, then one error says how many.
    """
    from .face import read_face

    warn = warn or _stderr
    paths = expand_inputs(paths, with_template=True, warn=warn)
    faces, bad = [], []
    for p in paths:
        try:
            faces.append(read_face(p, layout=layout))
        except FacetexError as exc:
            bad.append(exc)
            if skip_bad:
                warn(f"skipped: {exc}")
    if bad and not skip_bad:
        if len(bad) == 1:
            raise FacetexError(f"{bad[0].reason} (pass --skip-bad to go on without it)", bad[0].path)
        for exc in bad:
            warn(f"error: {exc}")
        raise FacetexError(f"{len(bad)} of {len(paths)} faces are unusable (pass --skip-bad to go on without them)")
    return faces


def _stderr(line: str) -> None:
    print(f"facetex: {line}", file=sys.stderr)


# --------------------------------------------------------------------------- outputs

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


def protected_paths(inputs: Iterable[str | os.PathLike]) -> set[str]:
    """The resolved paths of the inputs and their templates: never overwritten."""
    return {_key(q) for i in inputs for q in (Path(i), tem_path_for(i))}


def output_pair(out: str | os.PathLike, inputs: Iterable[str | os.PathLike]) -> tuple[Path, Path]:
    """``OUT.png`` and ``OUT.tem``: an image name, not over an input, its folder created."""
    from .imageio import check_image_name

    img = Path(out)
    check_image_name(img)
    tem = tem_path_for(img)
    protected = protected_paths(inputs)
    for o in (img, tem):
        if _key(o) in protected:
            raise FacetexError("output would overwrite an input file", o)
    make_folder(img.parent if str(img.parent) else ".")
    return img, tem


def outputs_in_folder(names: Sequence[str], folder: str | os.PathLike, inputs: Iterable[str | os.PathLike],
                      ext: str = ".png") -> list[Path]:
    """``folder/<name><ext>`` for each name: distinct, not over an input; the folder created."""
    from .imageio import check_image_name

    folder = make_folder(folder)
    protected = protected_paths(inputs)
    out, seen = [], {}
    for name in names:
        p = folder / f"{name}{ext}"
        check_image_name(p)
        if p.name in seen:
            raise FacetexError(f"two inputs would both be written to {p.name} ({seen[p.name]} and {name}); "
                               "give them different names", p)
        seen[p.name] = name
        if _key(p) in protected or _key(tem_path_for(p)) in protected:
            raise FacetexError("output would overwrite an input file", p)
        out.append(p)
    return out


# --------------------------------------------------------------------------- running

@dataclass
class Report:
    """What a batch did: items done, and ``(item name, message)`` for each failure."""

    done: int = 0
    failed: list = field(default_factory=list)

    def raise_if_failed(self, total: int) -> None:
        if self.failed and total == 1:  # one item: its own message is the whole story
            raise FacetexError(self.failed[0][1])
        if self.failed:
            raise FacetexError(f"{len(self.failed)} of {total} items failed")


def run_each(fn: Callable, items: Sequence, *, names: Sequence[str] | None = None, workers: int | None = None,
             progress: bool = False, desc: str = "", warn: Callable[[str], None] | None = None) -> Report:
    """Call ``fn(item)`` for every item on all cores; a :class:`FacetexError` fails that item only.

    Failures are reported through ``warn`` as they happen (one line each,
    naming the item; not for a batch of one, whose error is raised by
    :meth:`Report.raise_if_failed`) and listed in the returned :class:`Report`.
    """
    warn = warn or _stderr
    names = list(names) if names is not None else [str(i) for i in items]

    def guarded(job):
        name, item = job
        try:
            fn(item)
            return name, None
        except FacetexError as exc:
            msg = str(exc)
            return name, msg if exc.path is not None else f"{name}: {msg}"
        except MemoryError:
            return name, f"{name}: out of memory"

    report = Report()
    for name, problem in track(imap(guarded, list(zip(names, items)), workers), len(items), desc,
                               progress and len(items) > 1):
        if problem is None:
            report.done += 1
        else:
            report.failed.append((name, problem))
            if len(items) > 1:
                warn(f"error: {problem}")
    return report
