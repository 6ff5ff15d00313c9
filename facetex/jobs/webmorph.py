"""WebMorph batch files as facetex jobs: batch average, batch transform and batch edit.

WebMorph's batch files are tab-separated, with bare carriage returns (old
Mac line ends; any line end is accepted here), paths starting with ``/``
relative to the user's WebMorph project folder (``root``), and amounts in
percent with or without ``%`` (``50`` = ``50%`` = half the prototype
difference). :func:`batch_to_job` turns one into the equivalent job (a
dict in the job-file form), which :func:`job_toml` writes as TOML.

- *Batch average*: one column per average; the first row names the output,
  the rows below are its images (a repeated image weights the average).
- *Batch transform*: a header row ``trans-img from-img to-img shape color
  texture outname``, then one transform per row (the table form).
- *Batch edit*: a header ``image align resize rotate crop mask sym mirror
  order outname``; each row a chain of edits, in ``order`` if given. Cells
  are ``FALSE`` or an instruction: align ``0,1,x1,y1,x2,y2,w,h`` (or the
  presets ``FRL``: pupils at (496.98, 825.83) and (853.02, 825.83) in
  1350 x 1350, and ``DEFAULT``: the batch's mean pupil positions); resize
  ``50%``, ``50%,25%``, ``300px,null``, ``null,400px``; rotate ``deg[,colour]``;
  crop ``top,right,bottom,left[,colour]`` (pixels added, negative removed);
  mask ``(regions),blur[,colour]``; sym ``shape,color``; mirror ``TRUE``.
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


#: WebMorph mask names -> the FRL layouts' masks.
MASKS = {"face": "face", "neck": "neck", "ears": "ears", "eyes": "eyes", "brows": "brows", "mouth": "lips",
         "lips": "lips", "teeth": "teeth", "head": "head", "left_eye": "eyes", "right_eye": "eyes",
         "left_brow": "brows", "right_brow": "brows", "left_ear": "ears", "right_ear": "ears"}


def _path(cell: str, root: Path) -> str:
    return str(root / cell.strip().lstrip("/"))


def _amount(cell: str, where: str) -> float:
    t = cell.strip().rstrip("%").strip()
    try:
        return float(t) / 100.0
    except ValueError:
        raise FacetexError(f"{where}: amount {cell!r} is not a number or percentage") from None


def batch_to_job(path: str | os.PathLike, root: str | os.PathLike) -> dict:
    """The job (job-file form) equivalent to a WebMorph batch file; images under ``root``."""
    path, root = Path(path), Path(root)
    rows = read_batch(path)
    if not rows:
        raise FacetexError("batch file is empty", path)
    head = [c.strip().lower() for c in rows[0]]
    job = {"job": {"output": str(root), "source": f"WebMorph batch file {path.name}"}}
    if head[:3] == ["trans-img", "from-img", "to-img"]:
        job["step"] = [_transforms(rows[1:], root, path)]
    elif head[:2] == ["image", "align"]:
        job["step"] = _edits(rows, root, path)
    else:
        job["step"] = _averages(rows, root, path)
    return job


def _transforms(rows, root, path) -> dict:
    out = []
    for k, r in enumerate(rows, 2):
        where = f"{path.name} line {k}"
        cells = (r + [""] * 7)[:7]
        if not cells[0].strip():
            continue
        if not cells[6].strip():
            raise FacetexError(f"{where}: no output name", path)
        out.append({"subject": _path(cells[0], root), "from": _path(cells[1], root), "to": _path(cells[2], root),
                    "shape": _amount(cells[3] or "0", where), "colour": _amount(cells[4] or "0", where),
                    "texture": _amount(cells[5] or "0", where), "output": cells[6].strip().lstrip("/")})
    return {"name": "batch_transform", "verb": "transform", "rows": out}


def _averages(rows, root, path) -> list[dict]:
    steps = []
    for c in range(max(len(r) for r in rows)):
        col = [r[c].strip() if c < len(r) else "" for r in rows]
        name, images = col[0], [x for x in col[1:] if x]
        if not name:
            continue
        if not images:
            raise FacetexError(f"column {c + 1} ({name}) lists no images", path)
        steps.append({"name": f"average_{c + 1}", "verb": "average", "inputs": [_path(x, root) for x in images],
                      "output": name.lstrip("/")})
    return steps


def _edits(rows, root, path) -> list[dict]:
    head = [c.strip().lower() for c in rows[0]]
    col = {name: head.index(name) for name in head if name}
    steps = []
    for k, r in enumerate(rows[1:], 2):
        cell = lambda name: r[col[name]].strip() if name in col and col[name] < len(r) else ""  # noqa: E731
        image, outname = cell("image"), cell("outname").lstrip("/")
        if not image:
            continue
        where = f"{path.name} line {k}"
        order = [o.strip().lower() for o in cell("order").split(",") if o.strip()] or \
            [op for op in EDIT_ORDER if cell(op) and cell(op).upper() != "FALSE"]
        current = _path(image, root)
        chain = [op for op in order if cell(op) and cell(op).upper() != "FALSE"]
        for n, op in enumerate(chain):
            last = n == len(chain) - 1
            out = outname if last else f"_edit/line{k}_{n}_{op}.png"
            step = {"name": f"line{k}_{n}_{op}", "inputs": [current], "output": out}
            step.update(_edit_step(op, cell(op), where, path))
            steps.append(step)
            current = f"@{step['name']}"
    return steps


def _colour(text: str) -> str:
    return text.strip().replace(" ", "")


def _edit_step(op: str, value: str, where: str, path) -> dict:
    v = value.strip()
    if op == "align":
        if v.upper() == "FRL":
            return {"verb": "align", "to": FRL_PUPILS, "size": FRL_SIZE}
        if v.upper() == "DEFAULT":
            return {"verb": "align"}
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
        names = [MASKS.get(x.strip(), x.strip()) for x in m.group(1).split(",") if x.strip()]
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
