"""Many faces in, many results out: where results go (never over an input) and running a
per-face function on all cores, a failing item reported while the others go on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from facetex.core.context import current
from facetex.core.errors import FacetexError
from facetex.core.files import make_folder
from facetex.io.names import same_file_key, tem_path_for


def protected_paths(inputs: Iterable[str | os.PathLike]) -> set[str]:
    """The resolved paths of the inputs and their templates: never overwritten."""
    return {same_file_key(q) for i in inputs for q in (Path(i), tem_path_for(i))}


def output_pair(out: str | os.PathLike, inputs: Iterable[str | os.PathLike]) -> tuple[Path, Path]:
    """``OUT.png`` and ``OUT.tem``: an image name, not over an input, its folder created."""
    from facetex.io.images import check_image_name

    img = Path(out)
    check_image_name(img)
    tem = tem_path_for(img)
    protected = protected_paths(inputs)
    for o in (img, tem):
        if same_file_key(o) in protected:
            raise FacetexError("output would overwrite an input file", o)
    make_folder(img.parent if str(img.parent) else ".")
    return img, tem


def outputs_in_folder(names: Sequence[str], folder: str | os.PathLike, inputs: Iterable[str | os.PathLike],
                      ext: str = ".png") -> list[Path]:
    """``folder/<name><ext>`` for each name: distinct, not over an input; the folder created."""
    from facetex.io.images import check_image_name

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
        if same_file_key(p) in protected or same_file_key(tem_path_for(p)) in protected:
            raise FacetexError("output would overwrite an input file", p)
        out.append(p)
    return out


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
    from facetex.core.parallel import imap
    from facetex.core.progress import track

    warn = warn or current().report
    names = list(names) if names is not None else [str(i) for i in items]

    def guarded(job):
        name, item = job
        try:
            fn(item)
            return name, None
        except FacetexError as exc:
            msg = current().explain(exc)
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
