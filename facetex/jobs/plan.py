"""Job files: a whole study, from raw photographs to finished stimuli, in one TOML file.

A job is a list of named steps. Each step names a verb and takes its
parameters by their names (the Python keywords; the command line's flags with
``_`` for ``-``: ``texture_mode = "absolute"``, ``regions = ["face", "neck"]``,
``from = "@young"``)::

    [job]
    output = "out"                  # where everything goes (relative to this file)

    [[step]]
    name = "young"
    verb = "average"
    inputs = ["faces/young/*.jpg"]  # files, globs, folders, or "@step" for a step's outputs
    output = "young.png"
    texture = true

    [[step]]
    name = "older"
    verb = "transform"
    inputs = ["faces/*.jpg"]
    from = "@young"
    to = "@old"
    output = "older/"               # one result per face: older/<stem>.png

    [[step]]                        # the table form: one item per row
    verb = "transform"
    rows = [{subject = "a.jpg", from = "@young", to = "@old", shape = 0.5, output = "a_half.png"}]
    # or: table = "transforms.csv"  (a CSV with the same columns)

A step expands into *items* (one per face for per-face verbs, one for an
average, a continuum or a sheet): the verb, every parameter's typed value
(checked by the verb's own converters, so a job file and the command line
can never disagree), the input files and the files it will write (the verb's
own output names). :func:`load_job` checks everything before any work
(missing files and templates, unknown options, bad values, colliding
outputs, outputs over inputs, unknown or circular step references) and
reports every problem at once.
"""

from __future__ import annotations

import csv
import glob
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.io.faces import IMAGE_SUFFIXES, folder_images
from facetex.io.names import tem_path_for

#: Step keys that are not verb parameters.
STEP_KEYS = {"name", "verb", "inputs", "output", "rows", "table", "max_pixels", "workers", "recursive"}
#: Row keys that name the item's face (table form).
ROW_INPUT = ("subject", "input", "image", "face")
#: Settings a step (or the [job] table) may give for its items' runs.
SETTINGS = ("max_pixels", "workers")
#: What ``[job]`` may hold: the output folder, where the job came from (a converted batch file) and settings.
JOB_KEYS = {"output", "source", *SETTINGS}
#: Files of the job's own in its output folder: no step may write them.
RESERVED = ("manifest.jsonl", "report.html")


@dataclass
class Item:
    """One unit of work: a verb with its typed values, its input files and the files it writes."""

    step: str
    label: str
    verb: object  # facetex.verbs.registry.Verb
    values: dict
    inputs: list[Path]  # the positional inputs
    output: Path | None
    outputs: list[Path]
    files: list[Path] = field(default_factory=list)  # every file it reads: inputs and face/file values
    settings: dict = field(default_factory=dict)
    after: set[str] = field(default_factory=set)  # steps whose outputs it reads
    options: dict = field(default_factory=dict)  # as the job file gives them (what its PNGs record)

    def command_line(self) -> str:
        """The equivalent command (for ``--dry-run``): the values that differ from the defaults as options."""
        v = self.verb
        words = ["facetex", *v.name.split()]
        for p in v.params:
            if p.positional:
                words.append(str(self.values[p.name]))
        words += [str(x) for x in self.inputs]
        if self.output is not None and v.output:
            words += ["-o", str(self.output)]
        for p in v.params:
            if p.positional or p.setting:
                continue
            value = self.values.get(p.name)
            if value == p.default:
                continue
            if p.role == "switch" or p.convert.kind == "switch":
                words.append(p.flag)
            elif p.repeat:
                words += [f"{p.flag}={x}" for x in value]
            else:
                shown = ",".join(str(x) for x in value) if isinstance(value, (list, tuple)) else str(value)
                words.append(f"{p.flag}={shown}")
        words += [f"--{k.replace('_', '-')}={val}" for k, val in self.settings.items() if val is not None]
        return " ".join(f"'{w}'" if any(c in w for c in " ;*?") else w for w in words)


@dataclass
class Step:
    name: str
    verb: object
    items: list[Item]
    outputs: list[Path]
    after: set[str]


@dataclass
class Plan:
    path: Path
    root: Path
    steps: list[Step]

    def items(self) -> list[Item]:
        return [it for s in self.steps for it in s.items]

    def describe(self) -> list[str]:
        lines = [f"job {self.path} -> {self.root}"]
        for s in self.steps:
            after = f" (after {', '.join(sorted(s.after))})" if s.after else ""
            lines.append(f"step {s.name}: {s.verb.job_name}, {len(s.items)} item{'s' * (len(s.items) != 1)}{after}")
            for it in s.items[:3]:
                lines.append("    " + it.command_line())
            if len(s.items) > 3:
                lines.append(f"    ... and {len(s.items) - 3} more")
        return lines


class _Problems(list):
    """The problems found so far, and the files the job names itself (its user's inputs)."""

    def __init__(self):
        super().__init__()
        self.user_inputs: set[str] = set()

    def add(self, where: str, message: str) -> None:
        self.append(f"{where}: {message}")


def read_toml(path: Path) -> dict:
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    from facetex.core.files import read_bytes

    try:
        return tomllib.loads(read_bytes(path, "job file").decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise FacetexError("job file is not UTF-8 text", path) from None
    except tomllib.TOMLDecodeError as exc:
        raise FacetexError(f"not a valid TOML job file ({exc})", path) from None
    except RecursionError:
        raise FacetexError("a value of the job file is nested too deeply to be a job's", path) from None


def load_job(path: str | os.PathLike, data: dict | None = None, root: str | os.PathLike | None = None) -> Plan:
    """Read and check a job file (or the already-parsed ``data``); every problem at once.

    Raises :class:`FacetexError` listing all problems, one per line, each
    naming the step and the item; nothing has been run.
    """
    from facetex.verbs import verb as find_verb

    path = Path(path)
    data = read_toml(path) if data is None else data
    base = path.parent
    problems = _Problems()
    job = data.get("job", {})
    if not isinstance(job, dict):
        raise FacetexError("[job] must be a table", path)
    out_root = Path(root) if root is not None else base / str(job.get("output", "out"))
    raw_steps = data.get("step", [])
    if not isinstance(raw_steps, list) or not raw_steps:
        raise FacetexError("a job needs at least one [[step]]", path)
    for key in data:
        if key not in ("job", "step"):
            problems.add(str(path), f"unknown section [{key}] (use [job] and [[step]])")
    for key in job:
        if key not in JOB_KEYS:
            problems.add("[job]", f"unknown key {key!r} (use {', '.join(sorted(JOB_KEYS))})")
    job_settings = {k: job[k] for k in SETTINGS if k in job}

    names: list[str] = []
    for k, raw in enumerate(raw_steps):
        name = str(raw.get("name") or f"{raw.get('verb', 'step')}{k + 1}") if isinstance(raw, dict) else f"step{k + 1}"
        if name in names:
            problems.add(f"step {name!r}", "two steps have this name")
        names.append(name)

    steps: dict[str, Step] = {}
    planned: dict[str, list[Path]] = {}  # step -> its outputs (known before anything runs)
    order = _order(raw_steps, names, problems, base)
    for k in order:
        raw, name = raw_steps[k], names[k]
        where = f"step {name!r}"
        if not isinstance(raw, dict):
            problems.add(where, "must be a table")
            continue
        try:
            verb = find_verb(str(raw.get("verb", "")))
        except FacetexError as exc:
            problems.add(where, str(exc))
            continue
        step = _expand(raw, name, verb, base, out_root, planned, problems, job_settings)
        steps[name] = step
        planned[name] = step.outputs
    _check_outputs(list(steps.values()), problems, out_root)
    if problems:
        raise FacetexError(f"{len(problems)} problem{'s' * (len(problems) != 1)} in the job; nothing was run:\n  "
                           + "\n  ".join(problems), path)
    return Plan(path, out_root, [steps[names[k]] for k in order if names[k] in steps])


def _refs(value) -> set[str]:
    vals = value if isinstance(value, list) else [value]
    return {v[1:].split("/")[0] for v in vals if isinstance(v, str) and v.startswith("@")}


def _order(raw_steps, names, problems, base: Path) -> list[int]:
    """Steps in an order where every step comes after those it refers to; cycles reported."""
    deps = {}
    for k, raw in enumerate(raw_steps):
        refs = set()
        if isinstance(raw, dict):
            for key, v in raw.items():
                if key not in ("name", "verb", "output", "rows", "table"):
                    refs |= _refs(v)
            rows = raw.get("rows", [])
            if "table" in raw:  # a table file's @refs order the steps too (its problems are reported later)
                rows = _rows({"table": raw["table"]}, base, "", _Problems()) or []
            for row in rows if isinstance(rows, list) else []:
                if isinstance(row, dict):
                    for v in row.values():
                        refs |= _refs(v)
        for r in refs - set(names):
            problems.add(f"step {names[k]!r}", f"refers to @{r}, but no step has that name")
        deps[k] = {names.index(r) for r in refs if r in names}
    order, state = [], {}

    def visit(k, chain):
        if state.get(k) == "done":
            return
        if state.get(k) == "active":
            cycle = " -> ".join(names[c] for c in chain[chain.index(k):] + [k])
            problems.add(f"step {names[k]!r}", f"steps refer to each other in a circle ({cycle})")
            return
        state[k] = "active"
        for d in sorted(deps[k]):
            visit(d, chain + [k])
        state[k] = "done"
        order.append(k)

    for k in range(len(raw_steps)):
        visit(k, [])
    return order


def _resolve(value: str, base: Path, planned: dict, where: str, problems, *, face: bool, many: bool,
             suffixes=IMAGE_SUFFIXES, recursive: bool = False, skip=()) -> list[Path]:
    """Files named by one input entry: a path, a glob, a folder, or ``@step`` (``@step/NAME``: one of them)."""
    if value.startswith("@"):
        ref, _, name = value[1:].partition("/")
        outs = planned.get(ref)
        if outs is None:
            return []  # reported by _order
        found = [p for p in outs if p.suffix.lower() in suffixes and (not name or p.name == name)]
        if not found:
            problems.add(where, f"{value} names no file step {ref!r} writes" + (
                f" (it writes {', '.join(sorted({p.name for p in outs})[:5])}...)" if outs else ""))
        elif not many and len(found) != 1:
            problems.add(where, f"{value} names {len(found)} files; this needs exactly one")
        return found
    found = _literal(value, base, where, problems, face, recursive, skip)
    for q in found:
        problems.user_inputs |= {str(q.resolve()), str(tem_path_for(q).resolve())}
    return found


def _through_link(path: Path, start: Path) -> bool:
    """Whether ``path`` was reached through a folder link below ``start`` (as a recursive search is not)."""
    return any(q.is_symlink() for q in path.parents if q != start and q.is_relative_to(start))


def _literal(value: str, base: Path, where: str, problems, face: bool, recursive: bool = False,
             skip=()) -> list[Path]:
    p = Path(value).expanduser()
    p = p if p.is_absolute() else base / p
    if any(c in value for c in "*?["):  # with recursive, ** matches any depth of folders
        fixed = Path(re.split(r"[*?[]", str(p), maxsplit=1)[0]).parent  # the folder the pattern starts from
        found = sorted(Path(q) for q in glob.glob(str(p), recursive=recursive)
                       if Path(q).suffix.lower() in IMAGE_SUFFIXES and not _through_link(Path(q), fixed)
                       and not any(Path(q).resolve().is_relative_to(Path(s).resolve()) for s in skip))
        if not found:
            problems.add(where, f"{value!r} matches no image")
        return found
    if p.is_dir():
        found = folder_images(p, face, recursive, skip)
        if not found:
            subs = any(q.is_dir() and not q.name.startswith(".") for q in p.iterdir())
            problems.add(where, f"folder {value!r} holds no {'delineated ' if face else ''}images" + (
                " (its subfolders are not searched: name them, or set recursive = true)" if subs and not recursive
                else ""))
        return found
    if not p.exists():
        problems.add(where, f"{value!r} not found")
    elif face and not tem_path_for(p).exists():
        problems.add(where, f"{value!r} has no template beside it ({tem_path_for(p).name})")
    return [p]


#: A table cell (or line) longer than this is not a cell of a study's table.
MAX_CELL = 128 * 1024


def _rows(raw: dict, base: Path, where: str, problems) -> list[dict] | None:
    if "rows" in raw and "table" in raw:
        problems.add(where, "give rows or table, not both")
    if "rows" in raw:
        rows = raw["rows"]
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            problems.add(where, "rows must be a list of tables")
            return []
        return rows
    if "table" in raw:
        p = Path(str(raw["table"]))
        p = p if p.is_absolute() else base / p
        from io import StringIO

        from facetex.io.text import read_text

        try:
            text = read_text(p, "table")
            if max((len(line) for line in text.splitlines()), default=0) > MAX_CELL:
                problems.add(where, f"table {raw['table']!r} has a line over {MAX_CELL // 1024} KB")
                return []
            rows = list(csv.DictReader(StringIO(text, newline="")))
        except FacetexError as exc:
            problems.add(where, f"table {raw['table']!r}: {exc.reason}")
            return []
        except csv.Error as exc:
            problems.add(where, f"table {raw['table']!r} is not a CSV table ({exc})")
            return []
        if not rows:
            problems.add(where, f"table {raw['table']!r} has no rows under its header")
            return []
        return [{k.strip(): _number(v) for k, v in r.items() if k and v not in (None, "")} for r in rows]
    return None


def _number(text: str):
    t = text.strip()
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(t.lower(), t)


def _negated(verb, key: str):
    """The switch a job's ``no_texture = true`` turns off (the command line's ``--no-texture``), or None."""
    for p in verb.params:
        if p.inverted and p.inverted.lstrip("-").replace("-", "_") == key:
            return p
    return None


def _values(verb, options: dict, base: Path, planned: dict, where: str, problems, item_out: Path | None):
    """The typed values of one item: face and file parameters resolved (``@step`` too), outputs placed in the
    item's folder; ``(values, files read)`` or None after reporting the problem."""
    given, files = {}, []
    for key, value in options.items():
        name = verb.alias(key)
        try:
            p = verb.param(name)
        except KeyError:
            p = _negated(verb, key)
            if p is None:
                problems.add(where, f"unknown option {key!r} for {verb.job_name}")
                return None
            if not isinstance(value, bool):
                problems.add(where, f"{key}: must be true or false, got {value!r}")
                return None
            name, value = p.name, not value
        if p.role in ("face", "file") and isinstance(value, str) and value not in ("frl_189", "frl_179"):
            face = p.role == "face"
            suffixes = IMAGE_SUFFIXES if face else (Path(value).suffix.lower() or ".npz",)
            found = _resolve(value, base, planned, where, problems, face=face, many=False, suffixes=suffixes)
            if not found:
                return None
            files.append(found[0])
            value = str(found[0])
        elif p.role == "output" and isinstance(value, str):
            folder = item_out if item_out is not None and not Path(item_out).suffix else \
                (item_out.parent if item_out is not None else base)
            value = str(Path(folder) / Path(value).name)
        given[name] = value
    try:
        return verb.values(given), files
    except FacetexError as exc:
        key = exc.param
        problems.add(where, f"{key}: {exc.reason}" if key and exc.path is None else str(exc))
        return None


def _expand(raw: dict, name: str, verb, base: Path, root: Path, planned: dict, problems, job_settings) -> Step:
    where = f"step {name!r}"
    options = {k: v for k, v in raw.items() if k not in STEP_KEYS}
    settings = dict(job_settings, **{k: raw[k] for k in SETTINGS if k in raw})
    for k, v in settings.items():
        from facetex.verbs.registry import optional, whole

        try:
            settings[k] = optional(whole(1))(v, k)
        except FacetexError as exc:
            problems.add(where, str(exc))
    default = f"{name}{verb.output}" if verb.output.startswith(".") else f"{name}.png" if verb.output == "image" \
        else name
    out = root / str(raw.get("output") or default)
    rows = _rows(raw, base, where, problems)
    items: list[Item] = []
    after = set()
    for key, v in raw.items():
        if key not in ("name", "verb", "output", "rows", "table"):
            after |= _refs(v)
    face_inputs = verb.inputs.kind == "faces"
    recursive = raw.get("recursive", False)
    if not isinstance(recursive, bool):
        problems.add(where, f"recursive must be true or false, not {recursive!r}")
        recursive = False
    if verb.job_name == "delineate":  # a job's delineations are faces later steps use: the photograph copied beside
        options = dict(options, copy_image=True, overwrite=True)
    if rows is not None:  # the table form: every row is an item
        if verb.fanout != "each":
            problems.add(where, f"the table form is for per-face verbs, not {verb.job_name}")
            return Step(name, verb, [], [], after)
        for r, row in enumerate(rows, 1):
            row_where = f"{where} row {r}"
            subject = next((row[k] for k in ROW_INPUT if k in row), None)
            if subject is None:
                problems.add(row_where, f"no {ROW_INPUT[0]!r} column")
                continue
            row_opts = {**options, **{k: v for k, v in row.items() if k not in ROW_INPUT and k != "output"}}
            for v in row.values():
                after |= _refs(v)
            found = _resolve(str(subject), base, planned, row_where, problems, face=face_inputs, many=False,
                             recursive=recursive, skip=[root])
            dest = Path(str(row["output"])) if "output" in row else None
            target = (out / dest if not dest.is_absolute() else dest) if dest is not None else None
            for f in found:
                item = _item(verb, name, f"row {r}", [f], target or out / f"{f.stem}.png", row_opts, base, planned,
                             row_where, problems, settings)
                if item:
                    items.append(item)
    else:
        inputs = raw.get("inputs", [])
        inputs = [inputs] if isinstance(inputs, str) else inputs
        need = verb.inputs.kind != "none"
        positional = [p for p in verb.params if p.positional]
        if not need and positional and inputs and positional[0].name not in options:
            options = dict(options, **{positional[0].name: inputs[0]})  # model-render: inputs = ["@build"]
        if need and (not isinstance(inputs, list) or not inputs):
            problems.add(where, "needs inputs (files, globs, folders or @step)")
            return Step(name, verb, [], [], after)
        files = []
        for v in inputs if need else []:
            files += _resolve(str(v), base, planned, where, problems, face=face_inputs, many=True,
                              recursive=recursive, skip=[root])
        fanout = verb.fanout
        if verb.together is not None:  # align without targets: the set is aligned together, one item
            scratch = type(problems)()
            got = _values(verb, options, base, planned, where, scratch, out)
            fanout = verb.fanout_for(got[0]) if got is not None else fanout
        if fanout == "each":
            single = Path(out).suffix.lower() in IMAGE_SUFFIXES and verb.output != "folder"
            if single and len(files) > 1:
                problems.add(where, f"{len(files)} faces need an output folder, not the image name {out.name}")
            for f in files:
                dest = out if single or verb.output == "folder" else out / f"{f.stem}.png"
                item = _item(verb, name, f.name, [f], dest, options, base, planned, where, problems, settings)
                if item:
                    items.append(item)
        else:
            if fanout == "pair" and len(files) != 2:
                problems.add(where, f"{verb.job_name} takes exactly two faces, got {len(files)}")
            else:
                item = _item(verb, name, "all", files, out, options, base, planned, where, problems, settings)
                if item:
                    items.append(item)
    for it in items:
        it.after |= after
    return Step(name, verb, items, [o for it in items for o in it.outputs], after)


def _item(verb, step, label, inputs, out: Path, options, base, planned, where, problems, settings) -> Item | None:
    where = f"{where} item {label}"
    got = _values(verb, options, base, planned, where, problems, out)
    if got is None:
        return None
    values, files = got
    try:
        if verb.check is not None:
            verb.check(values, out)
        outputs = list(verb.outputs(inputs, out, values))
    except FacetexError as exc:
        problems.add(where, f"{exc.param}: {exc.reason}" if exc.param and exc.path is None else str(exc))
        return None
    shown = {k: v for k, v in options.items() if not (verb.job_name == "delineate" and k in ("copy_image", "overwrite"))}
    return Item(step, label, verb, values, list(inputs), out, outputs, list(inputs) + files, settings, options=shown)


def _check_outputs(steps: list[Step], problems, root: Path) -> None:
    """Every output written by one item only, inside the job's output folder (not over its own manifest or
    report), and never over a user's input (one no step produces)."""
    user = problems.user_inputs
    seen: dict[str, str] = {}
    real_root = Path(os.path.realpath(root))
    for s in steps:
        for it in s.items:
            here = f"step {s.name!r} item {it.label}"
            outside = False
            for o in it.outputs:
                real = Path(os.path.realpath(o))
                if real_root not in real.parents:
                    if not outside:  # one line for the item, not one per file
                        problems.add(here, f"writes {o}, outside the job's output folder {root}")
                    outside = True
                elif real.parent == real_root and real.name in RESERVED:
                    problems.add(here, f"writes {real.name}, the job's own record")
                key = str(o.resolve())
                if key in seen and seen[key] != here:
                    problems.add(here, f"writes {o.name}, which {seen[key]} writes too")
                seen.setdefault(key, here)
                if key in user:
                    problems.add(here, f"would overwrite an input ({o})")
