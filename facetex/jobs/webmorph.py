"""WebMorph batch files as facetex jobs: batch average, batch transform and batch edit, with WebMorph's meaning.

WebMorph's batch files are tab-separated, with bare carriage returns (old
Mac line ends; any line end is accepted here), paths starting with ``/``
relative to the user's WebMorph project folder (``root``), and amounts in
percent with or without ``%`` (``50`` = ``50%`` = half the prototype
difference). :func:`batch_to_job` turns one into the equivalent job (a
dict in the job-file form), which :func:`job_toml` writes as TOML. Every
output goes where WebMorph puts it, ``root/outname``, and nothing a batch
file names may lie outside ``root``.

- *Batch average*: one column per average; the first row names the output,
  the rows below are its images. A repeated image weights the average
  (``3male1female``: three times one face, once the other), as in WebMorph.
- *Batch transform*: a header row ``trans-img from-img to-img shape color
  texture outname``, then one transform per row (the table form).
- *Batch edit*: a header ``image align resize rotate crop mask sym mirror
  order outname``; each row a chain of edits, in ``order`` if given. Cells
  are ``FALSE`` or an instruction: align ``0,1,x1,y1,x2,y2,w,h`` (or the
  presets ``FRL``: pupils at (496.98, 825.83) and (853.02, 825.83) in
  1350 x 1350, and ``DEFAULT``: the batch's mean pupil positions); resize
  ``50%``, ``50%,25%``, ``300px,null``, ``null,400px``; rotate ``deg[,colour]``;
  crop ``top,right,bottom,left[,colour]`` (pixels added, negative removed);
  mask ``(regions),blur[,colour]`` with WebMorph's region names (:data:`MASKS`);
  sym ``shape,color``; mirror ``TRUE``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.io.webmorph import read_batch

FRL_PUPILS = "496.98,825.83,853.02,825.83"
FRL_SIZE = "1350,1350"
EDIT_ORDER = ("align", "resize", "rotate", "crop", "mask", "sym", "mirror")

#: WebMorph's mask names (webmorphR's ``mask()`` for FRL templates) -> the FRL layouts' masks. ``left``
#: is the side of point 0 (the image-left pupil), as in WebMorph's template; ``oval`` is the face outline.
MASKS = {"oval": "face", "face": "face", "neck": "neck", "ears": "ears", "left_ear": "left_ear",
         "right_ear": "right_ear", "eyes": "eyes", "left_eye": "left_eye", "right_eye": "right_eye",
         "brows": "brows", "left_brow": "left_brow", "right_brow": "right_brow", "mouth": "lips",
         "lips": "lips", "teeth": "teeth", "nose": "nose", "head": "head"}


def resolve_root(batch: str | os.PathLike, root: str | os.PathLike | None) -> Path:
    """The project folder a batch file's ``/paths`` start from: ``root`` (a relative one from the batch
    file's folder, as the file itself names its images), or the batch file's own folder."""
    batch = Path(batch).expanduser().absolute()
    if root is None or str(root) == "":
        return batch.parent
    r = Path(root).expanduser()
    return r if r.is_absolute() else batch.parent / r


class _Paths:
    """A batch file's paths, each under the root (``/../x`` is refused, naming the line)."""

    def __init__(self, root: Path, batch: Path):
        self.root, self.batch = root, batch
        self.real = Path(os.path.realpath(root))

    def __call__(self, cell: str, where: str) -> str:
        text = cell.strip()
        if any(ord(c) < 32 for c in text):
            raise FacetexError(f"{where}: {text!r} holds a control character", self.batch)
        p = self.root / text.lstrip("/")
        real = Path(os.path.realpath(p))
        if real != self.real and self.real not in real.parents:
            raise FacetexError(f"{where}: {text!r} lies outside the root folder {self.root}", self.batch)
        return str(p)

    def output(self, cell: str, where: str) -> str:
        """An output name, relative to the root (where WebMorph writes it)."""
        self(cell, where)
        return cell.strip().lstrip("/")


def _amount(cell: str, where: str, path) -> float:
    t = cell.strip().rstrip("%").strip()
    try:
        v = float(t) / 100.0
    except ValueError:
        raise FacetexError(f"{where}: amount {cell!r} is not a number or percentage", path) from None
    if v != v or abs(v) > 100:
        raise FacetexError(f"{where}: amount {cell!r} is out of range", path)
    return v


def batch_to_job(path: str | os.PathLike, root: str | os.PathLike | None = None) -> dict:
    """The job (job-file form) equivalent to a WebMorph batch file: images and outputs under ``root``
    (see :func:`resolve_root`), each output at ``root/outname`` as WebMorph writes it."""
    path = Path(path)
    root = resolve_root(path, root)
    if not root.is_dir():
        raise FacetexError(f"the root folder {root} does not exist (give the WebMorph project folder with "
                           "--root)", path)
    rows = read_batch(path)
    if not rows:
        raise FacetexError("batch file is empty", path)
    paths = _Paths(root, path)
    head = [c.strip().lower() for c in rows[0]]
    job = {"job": {"output": str(root), "source": f"WebMorph batch file {path.name}"}}
    if head[:3] == ["trans-img", "from-img", "to-img"]:
        job["step"] = [_transforms(rows[1:], paths, path)]
    elif head[:2] == ["image", "align"]:
        job["step"] = _edits(rows, paths, path)
    else:
        job["step"] = _averages(rows, paths, path)
    if not job["step"] or job["step"] == [{}]:
        raise FacetexError("batch file lists nothing to do", path)
    return job


def _transforms(rows, paths: _Paths, path) -> dict:
    out = []
    for k, r in enumerate(rows, 2):
        where = f"line {k}"
        cells = (r + [""] * 7)[:7]
        if not cells[0].strip():
            continue
        for c, name in ((1, "from-img"), (2, "to-img"), (6, "outname")):
            if not cells[c].strip():
                raise FacetexError(f"{where}: no {name}", path)
        out.append({"subject": paths(cells[0], where), "from": paths(cells[1], where), "to": paths(cells[2], where),
                    "shape": _amount(cells[3] or "0", where, path), "colour": _amount(cells[4] or "0", where, path),
                    "texture": _amount(cells[5] or "0", where, path), "output": paths.output(cells[6], where)})
    if not out:
        raise FacetexError("batch transform lists no transforms", path)
    # output "." : each row's outname is relative to the root, where WebMorph writes it
    return {"name": "batch_transform", "verb": "transform", "output": ".", "rows": out}


def _averages(rows, paths: _Paths, path) -> list[dict]:
    steps = []
    for c in range(max(len(r) for r in rows)):
        col = [r[c].strip() if c < len(r) else "" for r in rows]
        name, images = col[0], [x for x in col[1:] if x]
        if not name:
            continue
        where = f"column {c + 1} ({name})"
        if not images:
            raise FacetexError(f"{where} lists no images", path)
        steps.append({"name": f"average_{c + 1}", "verb": "average",
                      "inputs": [paths(x, where) for x in images], "repeats": "count",  # WebMorph's weighting
                      "output": paths.output(name, where)})
    return steps


def _edits(rows, paths: _Paths, path) -> list[dict]:
    head = [c.strip().lower() for c in rows[0]]
    col = {name: head.index(name) for name in head if name}
    if "outname" not in col:
        raise FacetexError("a batch edit needs an outname column (where each edited image goes)", path)
    steps, default = [], None
    for k, r in enumerate(rows[1:], 2):
        cell = lambda name: r[col[name]].strip() if name in col and col[name] < len(r) else ""  # noqa: E731
        image = cell("image")
        if not image:
            continue
        where = f"line {k}"
        if not cell("outname"):
            raise FacetexError(f"{where}: no outname", path)
        outname = paths.output(cell("outname"), where)
        order = [o.strip().lower() for o in cell("order").split(",") if o.strip()] or \
            [op for op in EDIT_ORDER if cell(op) and cell(op).upper() != "FALSE"]
        current = paths(image, where)
        unknown = [op for op in order if op not in EDIT_ORDER]
        if unknown:
            raise FacetexError(f"{where}: unknown edit {unknown[0]!r} in order (use {', '.join(EDIT_ORDER)})", path)
        chain = [op for op in order if cell(op) and cell(op).upper() != "FALSE"]
        if not chain:
            raise FacetexError(f"{where}: no edit to make (every column FALSE)", path)
        for n, op in enumerate(chain):
            last = n == len(chain) - 1
            out = outname if last else f"_edit/line{k}_{n}_{op}.png"
            step = {"name": f"line{k}_{n}_{op}", "inputs": [current], "output": out}
            if op == "align" and cell(op).upper() == "DEFAULT" and default is None:
                default = _default_alignment(rows, col, paths, path)
            step.update(_edit_step(op, cell(op), where, path, default))
            steps.append(step)
            current = f"@{step['name']}"
    return steps


def _default_alignment(rows, col, paths: _Paths, path) -> tuple[str, str]:
    """WebMorph's ``DEFAULT`` alignment: the batch's images' mean pupil positions, in the first image's size
    (``(to, size)`` as align takes them)."""
    from facetex.io.images import header_size
    from facetex.io.names import tem_path_for
    from facetex.io.tem import read_tem
    from facetex.types.layout import layout_for

    pupils, size = [], None
    for k, r in enumerate(rows[1:], 2):
        if col["image"] >= len(r) or not r[col["image"]].strip():
            continue
        image = Path(paths(r[col["image"]], f"line {k}"))
        tem = read_tem(tem_path_for(image))
        layout = layout_for(tem.n_points)
        if layout is None or layout.pupils is None:
            raise FacetexError(f"line {k}: DEFAULT alignment needs the layout's pupils; {tem.n_points}-point "
                               "templates have none", path)
        pupils.append(tem.points[list(layout.pupils)])
        if size is None:
            size = header_size(image)
    if not pupils or size is None:
        raise FacetexError("DEFAULT alignment: the batch's first image cannot be read", path)
    mean = sum(pupils) / len(pupils)
    return ",".join(f"{v:.4f}" for v in mean.ravel()), f"{size[1]},{size[0]}"


def _colour(text: str) -> str:
    return text.strip().replace(" ", "")


def _edit_step(op: str, value: str, where: str, path, default=None) -> dict:
    v = value.strip()
    if op == "align":
        if v.upper() == "FRL":
            return {"verb": "align", "to": FRL_PUPILS, "size": FRL_SIZE}
        if v.upper() == "DEFAULT":
            if default is None:
                raise FacetexError(f"{where}: DEFAULT alignment needs the batch's templates", path)
            return {"verb": "align", "to": default[0], "size": default[1]}
        n = v.split(",")
        if len(n) != 8:
            raise FacetexError(f"{where}: align takes 8 numbers (p1,p2,x1,y1,x2,y2,width,height), got {v!r}", path)
        return {"verb": "align", "points": f"{n[0]},{n[1]}", "to": ",".join(n[2:6]), "size": f"{n[6]},{n[7]}"}
    if op == "resize":
        parts = [p.strip().lower() for p in v.split(",")]
        if len(parts) == 1 and parts[0].endswith("%"):
            return {"verb": "resize", "scale": str(float(parts[0][:-1]) / 100)}
        w, h = (parts + ["null"])[:2]
        if w.endswith("%") or h.endswith("%"):
            if not (w.endswith("%") and h.endswith("%")):
                raise FacetexError(f"{where}: resize {v!r} mixes percent and pixels", path)
            return {"verb": "resize", "scale": f"{float(w[:-1]) / 100},{float(h[:-1]) / 100}"}
        step = {"verb": "resize"}
        if w != "null":
            step["width"] = int(float(w.rstrip("px")))
        if h != "null":
            step["height"] = int(float(h.rstrip("px")))
        return step
    if op == "rotate":
        deg, *fill = v.split(",", 1)
        step = {"verb": "rotate", "degrees": -float(deg), "about": "face", "expand": True}  # WebMorph: clockwise
        if fill:
            step["fill"] = _colour(fill[0])
        return step
    if op == "crop":
        parts = v.split(",", 4)
        if len(parts) < 4:
            raise FacetexError(f"{where}: crop takes top,right,bottom,left[,colour], got {v!r}", path)
        step = {"verb": "pad", "top": int(parts[0]), "right": int(parts[1]), "bottom": int(parts[2]),
                "left": int(parts[3])}
        if len(parts) == 5:
            step["fill"] = _colour(parts[4])
        return step
    if op == "mask":
        m = re.fullmatch(r"\(([^)]*)\)\s*(?:,\s*([\d.]+))?\s*(?:,\s*(.+))?", v)
        if not m:
            raise FacetexError(f"{where}: mask {v!r} is not (regions),blur[,colour]", path)
        given = [x.strip().lower() for x in m.group(1).split(",") if x.strip()]
        unknown = [x for x in given if x not in MASKS]
        if unknown:
            raise FacetexError(f"{where}: unknown mask {unknown[0]!r} (WebMorph's: {', '.join(MASKS)})", path)
        names = [MASKS[x] for x in given]
        step = {"verb": "mask", "regions": ",".join(dict.fromkeys(names)), "feather": float(m.group(2) or 0)}
        step["fill"] = _colour(m.group(3)) if m.group(3) else "white"
        return step
    if op == "sym":
        parts = {p.strip().lower() for p in v.split(",")}
        return {"verb": "symmetrise", "shape": 1.0 if "shape" in parts else 0.0,
                "colour": 1.0 if parts & {"color", "colour"} else 0.0}
    if op == "mirror":
        return {"verb": "mirror"}
    raise FacetexError(f"{where}: unknown edit {op!r}", path)


def job_toml(job: dict) -> str:
    """A job (job-file form) as TOML text."""
    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items()) + "}"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'

    lines = ["[job]"] + [f"{_key(k)} = {value(v)}" for k, v in job.get("job", {}).items()]
    for step in job.get("step", []):
        lines += ["", "[[step]]"]
        for k, v in step.items():
            if k == "rows":
                lines.append("rows = [")
                lines += [f"  {value(r)}," for r in v]
                lines.append("]")
            else:
                lines.append(f"{_key(k)} = {value(v)}")
    return "\n".join(lines) + "\n"


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else f'"{k}"'
