"""Job files: a whole study, from raw photographs to finished stimuli, in one TOML file.

A job is a list of named steps. Each step names a verb (any ``facetex``
command that makes images) and takes the *same options as the command line*,
written with the command line's names (``texture_mode = "absolute"``,
``regions = ["face", "neck"]``, ``from = "@young"``)::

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
average, a continuum or a sheet); each item is a command line for that verb,
checked by the verb's own parser, so a job file and the command line can
never disagree. :func:`load_job` checks everything before any work (missing
files and templates, unknown options, bad values, colliding outputs, outputs
over inputs, unknown or circular step references) and reports every problem
at once.
"""

from __future__ import annotations

import argparse
import csv
import functools
import glob
import os
from dataclasses import dataclass, field
from pathlib import Path

from facetex.io.faces import IMAGE_SUFFIXES, folder_images
from facetex.core.errors import FacetexError
from facetex.io.tem import tem_path_for

#: How each verb turns its inputs into items: "each" (one item per face),
#: "all" (one item for all inputs), "pair" (a continuum of two faces).
KINDS = {
    "delineate": "each", "mirror": "each", "symmetrise": "each", "symmetrize": "each", "caricature": "each",
    "mask": "each", "crop": "each", "pad": "each", "resize": "each", "rotate": "each", "draw": "each",
    "label": "each", "transform": "each", "align": "each",
    "average": "all", "sheet": "all", "loop": "all", "continuum": "pair", "model-build": "all",
    "model-render": "all",
}
#: Verbs whose item writes one file (the others write into a folder).
FILE_OUTPUT = {"average", "sheet", "model-build", "model-render"}
#: Job verbs that are a command's sub-command: ``model-build`` is ``facetex model build``.
SUBCOMMANDS = {"model-build": ("model", "build"), "model-render": ("model", "render")}
#: Options whose value names a face (resolved like inputs; "@step" allowed), by
#: the verb's own option destinations (``--to`` is a face for transform, pixels for align).
FACE_DESTS = {"source", "destination", "norm", "reference"}
FACE_OPTIONS = {"from", "to", "norm", "reference"}  # the job-file keys that may hold "@step"
#: Options whose value names some other file.
FILE_OPTIONS = {"model", "layout", "gif", "covariates"}
#: Step keys that are not verb options.
STEP_KEYS = {"name", "verb", "inputs", "output", "rows", "table"}
#: Row keys that name the item's face (table form).
ROW_INPUT = ("subject", "input", "image", "face")


@dataclass
class Item:
    """One unit of work: a verb's command line, its input files and the files it writes."""

    step: str
    label: str
    verb: str
    argv: list[str]
    inputs: list[Path]
    outputs: list[Path]
    options: dict
    after: set[str] = field(default_factory=set)  # steps whose outputs it reads


@dataclass
class Step:
    name: str
    verb: str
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
            lines.append(f"step {s.name}: {s.verb}, {len(s.items)} item{'s' * (len(s.items) != 1)}{after}")
            for it in s.items[:3]:
                lines.append("    facetex " + " ".join(_quote(a) for a in it.argv))
            if len(s.items) > 3:
                lines.append(f"    ... and {len(s.items) - 3} more")
        return lines


def _quote(a: str) -> str:
    return f"'{a}'" if any(c in a for c in " ;*?") else a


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


def load_job(path: str | os.PathLike, data: dict | None = None, root: str | os.PathLike | None = None) -> Plan:
    """Read and check a job file (or the already-parsed ``data``); every problem at once.

    Raises :class:`FacetexError` listing all problems, one per line, each
    naming the step and the item; nothing has been run.
    """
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

    # Names first, so any step may refer to any other.
    names: list[str] = []
    for k, raw in enumerate(raw_steps):
        name = str(raw.get("name") or f"{raw.get('verb', 'step')}{k + 1}") if isinstance(raw, dict) else f"step{k + 1}"
        if name in names:
            problems.add(f"step {name!r}", "two steps have this name")
        names.append(name)

    steps: dict[str, Step] = {}
    planned: dict[str, list[Path]] = {}  # step -> its outputs (known before anything runs)
    order = _order(raw_steps, names, problems)
    for k in order:
        raw, name = raw_steps[k], names[k]
        where = f"step {name!r}"
        if not isinstance(raw, dict):
            problems.add(where, "must be a table")
            continue
        verb = str(raw.get("verb", ""))
        if verb not in KINDS:
            problems.add(where, f"unknown verb {verb!r} (use {', '.join(sorted(KINDS))})")
            continue
        step = _expand(raw, name, verb, base, out_root, planned, problems)
        steps[name] = step
        planned[name] = step.outputs
    _check_outputs(list(steps.values()), problems)
    if problems:
        raise FacetexError(f"{len(problems)} problem{'s' * (len(problems) != 1)} in the job; nothing was run:\n  "
                           + "\n  ".join(problems), path)
    return Plan(path, out_root, [steps[names[k]] for k in order if names[k] in steps])


def _refs(value) -> set[str]:
    vals = value if isinstance(value, list) else [value]
    return {v[1:].split("/")[0] for v in vals if isinstance(v, str) and v.startswith("@")}


def _order(raw_steps, names, problems) -> list[int]:
    """Steps in an order where every step comes after those it refers to; cycles reported."""
    deps = {}
    for k, raw in enumerate(raw_steps):
        refs = set()
        if isinstance(raw, dict):
            for key, v in raw.items():
                if key in ("inputs",) or key in FACE_OPTIONS or key in FILE_OPTIONS:
                    refs |= _refs(v)
            for row in raw.get("rows", []) if isinstance(raw.get("rows", []), list) else []:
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


def _resolve(value: str, base: Path, planned: dict, where: str, problems, *, face: bool,
             many: bool) -> list[Path]:
    """Files named by one input entry: a path, a glob, a folder, or ``@step``."""
    if value.startswith("@"):
        ref = value[1:]
        outs = planned.get(ref.split("/")[0])
        if outs is None:
            return []  # reported by _order
        images = [p for p in outs if p.suffix.lower() in IMAGE_SUFFIXES]
        if "/" in ref:
            images = [p for p in images if p.name == ref.split("/", 1)[1]]
        if not many and len(images) != 1:
            problems.add(where, f"{value} names {len(images)} images; this option needs exactly one")
        return images
    found = _literal(value, base, where, problems, face)
    for q in found:
        problems.user_inputs |= {str(q.resolve()), str(tem_path_for(q).resolve())}
    return found


def _made_by(value: str, planned: dict, suffix: str) -> list[Path]:
    """The files ending in ``suffix`` that ``@step`` (or ``@step/NAME``) will write."""
    ref, _, name = value[1:].partition("/")
    return [q for q in planned.get(ref, []) if q.suffix.lower() == suffix and (not name or q.name == name)]


def _model_file(value: str, base: Path, planned: dict, where: str, problems) -> list[Path]:
    """The face model named by ``value``: a ``.npz`` path, or ``@step`` for the one a step builds."""
    if value.startswith("@"):
        return _made_by(value, planned, ".npz")
    p = Path(value).expanduser()
    p = p if p.is_absolute() else base / p
    if not p.exists():
        problems.add(where, f"model {value!r} not found")
    return [p]


def _literal(value: str, base: Path, where: str, problems, face: bool) -> list[Path]:
    p = Path(value).expanduser()
    p = p if p.is_absolute() else base / p
    if any(c in value for c in "*?["):
        found = sorted(Path(q) for q in glob.glob(str(p)) if Path(q).suffix.lower() in IMAGE_SUFFIXES)
        if not found:
            problems.add(where, f"{value!r} matches no image")
        return found
    if p.is_dir():
        found = folder_images(p, face)
        if not found:
            problems.add(where, f"folder {value!r} holds no {'delineated ' if face else ''}images")
        return found
    if not p.exists():
        problems.add(where, f"{value!r} not found")
    elif face and not tem_path_for(p).exists():
        problems.add(where, f"{value!r} has no template beside it ({tem_path_for(p).name})")
    return [p]


@functools.lru_cache(maxsize=None)
def _parser_for(verb: str) -> argparse.ArgumentParser:
    """The verb's own command-line parser (built once: a job checks every item with it)."""
    from facetex.cli.main import build_parser

    verb_parser = build_parser()
    for word in SUBCOMMANDS.get(verb, (verb,)):
        sub = next(a for a in verb_parser._actions if isinstance(a, argparse._SubParsersAction))
        verb_parser = sub.choices[word]

    def error(message):  # argparse would print the usage and exit; a job collects the complaint
        raise _ArgError(message)

    verb_parser.error = error
    return verb_parser


class _ArgError(Exception):
    pass


def _check_argv(verb: str, argv: list[str]) -> argparse.Namespace:
    """The verb's own parser on an item's command line; its complaint as :class:`_ArgError`."""
    return _parser_for(verb).parse_args(argv[len(SUBCOMMANDS.get(verb, (verb,))):])


def _option_flags(verb: str) -> dict[str, tuple[str, argparse.Action]]:
    """Job-file name -> (command-line flag, action) for a verb's options."""
    out = {}
    for action in _parser_for(verb)._actions:
        if not action.option_strings or action.dest in ("help", "output"):
            continue
        for flag in action.option_strings:
            if flag.startswith("--"):
                out.setdefault(flag[2:].replace("-", "_"), (flag, action))
        out.setdefault(action.dest, (action.option_strings[-1], action))
    return out


def _option_argv(verb: str, options: dict, base: Path, planned: dict, where: str, problems,
                 inputs: list[Path]) -> list[str]:
    flags = _option_flags(verb)
    argv = []
    for key, value in options.items():
        if key not in flags:
            problems.add(where, f"unknown option {key!r} for {verb}")
            continue
        flag, action = flags[key]
        if action.dest in FACE_DESTS:
            files = _resolve(str(value), base, planned, where, problems, face=True, many=False)
            inputs += files
            argv += [flag, str(files[0]) if files else str(value)]
            continue
        if key in FILE_OPTIONS and isinstance(value, str) and value.startswith("@"):
            ref = value[1:].split("/")[0]
            made = _made_by(value, planned, {"model": ".npz", "layout": ".json", "covariates": ".csv"}.get(key, ""))
            if ref in planned and len(made) != 1:
                problems.add(where, f"{value} names {len(made)} files; {key} needs exactly one")
            if made:
                inputs.append(made[0])
                argv += [flag, str(made[0])]
            continue
        if key in FILE_OPTIONS and isinstance(value, str):
            p = Path(value)
            if key == "gif":
                continue  # the runner places it in the output root
            if key == "layout" and value in ("frl_189", "frl_179"):
                argv += [flag, value]
                continue
            p = p if p.is_absolute() else base / p
            if not p.exists():
                problems.add(where, f"{key} file {value!r} not found")
            inputs.append(p)
            argv += [flag, str(p)]
            continue
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
            if not isinstance(value, bool):
                problems.add(where, f"{key} must be true or false, got {value!r}")
            elif value == isinstance(action, argparse._StoreTrueAction):
                argv.append(flag)
            continue
        if isinstance(action, argparse._AppendAction):  # a repeatable option: one flag per value
            argv += [f"{flag}={v}" for v in (value if isinstance(value, list) else [value])]
            continue
        if isinstance(value, list):
            value = ",".join(str(v) for v in value)
        if isinstance(value, bool):
            value = str(value).lower()
        argv.append(f"{flag}={value}")  # '=' so a negative number is not read as an option
    return argv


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
        try:
            with open(p, newline="", encoding="utf-8-sig") as fh:
                rows = list(csv.DictReader(fh))
        except OSError as exc:
            problems.add(where, f"cannot read table {raw['table']!r} ({exc.strerror})")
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


def _expand(raw: dict, name: str, verb: str, base: Path, root: Path, planned: dict, problems) -> Step:
    where = f"step {name!r}"
    kind = KINDS[verb]
    options = {k: v for k, v in raw.items() if k not in STEP_KEYS}
    default = f"{name}.npz" if verb == "model-build" else f"{name}.png" if verb in FILE_OUTPUT else name
    out = root / str(raw.get("output") or default)
    rows = _rows(raw, base, where, problems)
    items: list[Item] = []
    after = set()
    for key in ("inputs", *FACE_OPTIONS, *FILE_OPTIONS):
        after |= _refs(raw.get(key))
    face_inputs = verb not in ("sheet", "label", "delineate")
    if rows is not None:  # the table form: every row is an item
        if kind != "each":
            problems.add(where, f"the table form is for per-face verbs, not {verb}")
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
            files = _resolve(str(subject), base, planned, row_where, problems, face=face_inputs, many=False)
            dest = Path(str(row["output"])) if "output" in row else None
            target = (out / dest if dest is not None and not dest.is_absolute() else dest) if dest else None
            for f in files:
                items.append(_item(verb, name, f"row {r}", [f], target or out / f"{f.stem}.png", row_opts, base,
                                   planned, row_where, problems))
    else:
        inputs = raw.get("inputs", [])
        inputs = [inputs] if isinstance(inputs, str) else inputs
        if not isinstance(inputs, list) or not inputs:
            problems.add(where, "needs inputs (files, globs, folders or @step)")
            return Step(name, verb, [], [], after)
        files = []
        for v in inputs:
            if verb == "model-render":  # its input is a model file (or the step that builds it)
                files += _model_file(str(v), base, planned, where, problems)
                continue
            files += _resolve(str(v), base, planned, where, problems, face=face_inputs, many=True)
        if verb == "align" and not any(k in options for k in ("to", "reference")):
            kind = "all"  # aligned to each other: one item sees every face
        if kind == "each":
            single_file = out.suffix.lower() in IMAGE_SUFFIXES and verb != "delineate"
            if single_file and len(files) > 1:
                problems.add(where, f"{len(files)} faces need an output folder, not the image name {out.name}")
            for f in files:
                dest = out if single_file else out / (f.name if verb == "delineate" else f"{f.stem}.png")
                items.append(_item(verb, name, f.name, [f], dest, options, base, planned, where, problems))
        elif kind == "pair":
            if len(files) != 2:
                problems.add(where, f"{verb} takes exactly two faces, got {len(files)}")
            else:
                items.append(_item(verb, name, "all", files, out, options, base, planned, where, problems))
        else:
            items.append(_item(verb, name, "all", files, out, options, base, planned, where, problems))
    for it in items:
        it.after |= after
    return Step(name, verb, items, [o for it in items for o in it.outputs], after)


def _item(verb, step, label, faces, out: Path, options, base, planned, where, problems) -> Item:
    where = f"{where} item {label}"
    inputs = list(faces)
    opt_argv = _option_argv(verb, options, base, planned, where, problems, inputs)
    outputs = _outputs_of(verb, faces, out, options)
    dest = out.parent if verb == "delineate" else out
    argv = [*SUBCOMMANDS.get(verb, (verb,)), *map(str, faces), "-o", str(dest)] + opt_argv
    if verb == "delineate":
        argv += ["--copy-image", "--overwrite"]
    if verb in ("continuum", "loop") and options.get("gif"):
        gif = out / Path(str(options["gif"])).name
        argv += ["--gif", str(gif)]
        outputs.append(gif)
    argv.append("-q")
    try:
        ns = _check_argv(verb, argv)
        _check_values(verb, ns)
    except _ArgError as exc:
        problems.add(where, str(exc))
    except FacetexError as exc:
        problems.add(where, str(exc))
    return Item(step, label, verb, argv, inputs, outputs, dict(options))


def _check_values(verb: str, ns: argparse.Namespace) -> None:
    """The checks the verbs make when they run, made before anything runs."""
    from facetex.types.options import TextureOptions, WarpOptions, check_amount, from_arguments

    for name in ("shape", "colour", "texture", "amount"):
        v = getattr(ns, name, None)
        if isinstance(v, float):
            check_amount(name, v)
    if hasattr(ns, "texture_mode") or hasattr(ns, "texture_mask"):
        from_arguments(TextureOptions, ns)
    if hasattr(ns, "densify"):
        from_arguments(WarpOptions, ns)
    if getattr(ns, "fill", None) is not None:
        from facetex.geometry.fill import parse_fill

        parse_fill(ns.fill)
    if getattr(ns, "steps", None) is not None and not 2 <= ns.steps <= 1000:
        raise FacetexError(f"steps must be from 2 to 1000, got {ns.steps}")


def _outputs_of(verb: str, faces: list[Path], out: Path, options: dict) -> list[Path]:
    """The files an item will write (known before it runs: later steps may use them)."""
    if verb == "delineate":
        return [out, tem_path_for(out)]
    if verb == "model-build":
        return [out, out.with_suffix(".vars.csv"), out.with_suffix(".scores.csv")]
    if verb in FILE_OUTPUT:
        return [out] + ([tem_path_for(out)] if verb in ("average", "model-render") else [])
    if verb == "continuum":
        steps = int(options.get("steps", 5))
        a, b = faces
        width = len(str(steps))
        return [p for k in range(steps) for p in (out / f"{a.stem}-{b.stem}_{k:0{width}d}.png",
                                                  out / f"{a.stem}-{b.stem}_{k:0{width}d}.tem")]
    if verb == "loop":
        steps = int(options.get("steps", 5))
        n = len(faces) * (steps - 1)
        width = len(str(n))
        return [p for k in range(n) for p in (out / f"loop_{k:0{width}d}.png", out / f"loop_{k:0{width}d}.tem")]
    if verb == "align" and out.suffix == "":
        return [p for f in faces for p in (out / f"{f.stem}.png", out / f"{f.stem}.tem")]
    return [out, tem_path_for(out)] if verb != "label" else [out]


def _check_outputs(steps: list[Step], problems) -> None:
    """Every output written by one item only, and never over a user's input (one no step produces)."""
    user = problems.user_inputs
    seen: dict[str, str] = {}
    for s in steps:
        for it in s.items:
            here = f"step {s.name!r} item {it.label}"
            for o in it.outputs:
                key = str(o.resolve())
                if key in seen and seen[key] != here:
                    problems.add(here, f"writes {o.name}, which {seen[key]} writes too")
                seen.setdefault(key, here)
                if key in user:
                    problems.add(here, f"would overwrite an input ({o})")
