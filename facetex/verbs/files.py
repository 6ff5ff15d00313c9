"""What every verb does with files: read its inputs, name its outputs before it runs, write them, report.

A verb's ``run(inputs, output, values, ctx)`` works on files: ``inputs`` are
paths (folders already stand for their images), ``output`` is where the
results go (``-o``), ``values`` every parameter's typed value, ``ctx`` the
run's :class:`~facetex.core.context.Context`; it says what it did through
``ctx.say`` and returns a :class:`Result`, the files written. The names come from the same
functions a job plans with (:func:`each_outputs`...), so a job knows what a
verb will write before it runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from facetex.core.errors import FacetexError
from facetex.io.names import IMAGE_SUFFIXES, is_image_name, tem_path_for
from facetex.verbs.fanout import output_pair, outputs_in_folder, run_each

# The image and face readers are imported where they are used: declaring the verbs (for ``--help``)
# must not load NumPy or OpenCV.


@dataclass
class Result:
    """What a verb did: the files it wrote, in order (what it reports, it says through the context)."""

    outputs: list[Path] = field(default_factory=list)


def each_outputs(inputs: Sequence[Path], output: Path, stems: Sequence[str] | None = None) -> list[Path]:
    """The images (each followed by its ``.tem``) a per-face verb writes: ``output`` itself for a single
    input named as an image, else ``output/<stem>.png`` for each input. Names only: nothing is created."""
    stems = [Path(p).stem for p in inputs] if stems is None else list(stems)
    if is_image_name(output):
        if len(stems) != 1:
            raise FacetexError(f"{len(stems)} results need an output folder, not an image name", output)
        images = [Path(output)]
    else:
        images = [Path(output) / f"{s}.png" for s in stems]
    return [q for img in images for q in (img, tem_path_for(img))]


def image_outputs(outputs: Sequence[Path]) -> list[Path]:
    """The images among a verb's outputs (``.tem`` files left out)."""
    return [p for p in outputs if p.suffix.lower() in IMAGE_SUFFIXES]


def faces(inputs: Sequence[Path], values: dict, ctx, *, many: bool = True):
    """The faces of ``inputs`` (templates read and checked), with the ``layout`` and ``skip_bad`` values."""
    from facetex.io.faces import read_faces

    return read_faces(inputs, skip_bad=values.get("skip_bad", False), layout=values.get("layout"),
                      warn=ctx.report, repeats=values.get("repeats", "once"))


def face(path, values: dict):
    """One face (a face-valued parameter, a single input), with the ``layout`` value."""
    from facetex.io.faces import read_face

    return read_face(path, layout=values.get("layout"))


def cached_model(path_, ctx, kind: str, load: Callable):
    """``load(path)`` once per run for the same file (same path, size and time): a job's items all share a
    model. A file that cannot be read is ``load``'s to report, naming it."""
    p = Path(path_)
    try:
        st = p.stat()
        key = (kind, str(p.resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        return load(p)
    model = ctx.models.get(key)
    if model is None:
        model = load(p)
        ctx.models.put(key, model)
    return model


def run_per_face(inputs: Sequence[Path], output: Path, values: dict, ctx, make: Callable, desc: str,
                 extra_inputs: Sequence[Path] = ()) -> Result:
    """The per-face verb ``make(face) -> Face`` on every input, written to :func:`each_outputs` (on all cores,
    a failing face reported and the others written; the error raised at the end)."""
    from facetex.io.faces import write_face

    items = faces(inputs, values, ctx)
    if is_image_name(output):
        if len(items) != 1:
            raise FacetexError(f"{len(items)} results need an output folder, not an image name", output)
        outs = [output_pair(output, [f.path for f in items] + list(extra_inputs))[0]]
    else:
        outs = outputs_in_folder([f.name for f in items], output, [f.path for f in items] + list(extra_inputs))

    def one(job):
        f, out = job
        write_face(out, make(f))

    report = run_each(one, list(zip(items, outs)), names=[str(f.path) for f in items], progress=ctx.progress,
                      desc=desc, warn=ctx.report)
    where = outs[0] if len(outs) == 1 else outs[0].parent if outs else output
    ctx.say(f"{desc}: wrote {report.done} of {len(items)} to {where}")
    report.raise_if_failed(len(items))
    return Result([q for o in outs for q in (o, tem_path_for(o))])


def timed(t0: float) -> str:
    return f"{time.perf_counter() - t0:.2f} s"
