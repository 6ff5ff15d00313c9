"""One declaration per verb: the command line, the job files and the Python API all come from it.

A :class:`Verb` says, once, everything the front ends need: its name and
summary, what it takes as inputs (faces, images, a model file) and how it
fans out over them (one result per face, one for all, a pair), its typed
parameters (:class:`Param`), the function that runs it on files, the names of
what it will write (known before it runs: a job plans with them) and its
examples. The command line builds its subcommands and their help from the
declarations; a job item is a verb with typed values, inputs and outputs, run
by calling the verb (never through a command line).

A parameter's name is the Python keyword and the job file's key; its flag is
derived (``texture_mode`` -> ``--texture-mode``). Its converter accepts text
(a command line) or a typed value (a TOML file, a Python call) and raises
:class:`~facetex.core.errors.FacetexError` naming the parameter otherwise,
so a value is checked the same way wherever it comes from.

    >>> p = Param("shape", amount(), 1.0, "shape amount")
    >>> p.flag, p.value("0.5"), p.value(1)
    ('--shape', 0.5, 1.0)
    >>> p.value("lots")
    Traceback (most recent call last):
    ...
    facetex.core.errors.FacetexError: shape: must be a finite number between -100 and 100, got 'lots'
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from facetex.core.errors import FacetexError

REQUIRED = object()

#: How a verb's inputs fan out into results: one per input ("each"), one for all of them ("all"), or
#: a result (a sequence) of exactly two ("pair").
FANOUTS = ("each", "all", "pair")
#: What a verb's inputs are: faces (an image with its .tem), images (a .tem beside them is optional),
#: a model file.
INPUT_KINDS = ("faces", "images", "model", "none")
#: What a parameter's value is: a plain value, a face (an image with its .tem), another file it reads, a
#: switch, or a file it writes besides its output (a GIF beside the frames).
ROLES = ("value", "face", "file", "switch", "output")


# --------------------------------------------------------------------------- converters

@dataclass(frozen=True)
class Converter:
    """Text or a typed value -> the parameter's value (``FacetexError`` naming the parameter otherwise)."""

    kind: str  # what the docs call it: "number", "whole number", "choice", "text", ...
    fn: Callable[[Any, str], Any]
    choices: tuple = ()
    metavar: str | None = None

    def __call__(self, value, name: str):
        return self.fn(value, name)


def _fail(name: str, message: str):
    raise FacetexError(message, param=name)


def number(minimum: float | None = None, maximum: float | None = None, finite: bool = True) -> Converter:
    """A real number (``"0.5"``, ``0.5``, ``1``), optionally within ``[minimum, maximum]``."""
    def convert(v, name):
        if isinstance(v, bool):
            _fail(name, f"must be a number, got {v!r}")
        try:
            x = float(v)
        except (TypeError, ValueError):
            _fail(name, f"must be a number, got {v!r}")
        if finite and not math.isfinite(x):
            _fail(name, f"must be a finite number, got {v!r}")
        if (minimum is not None and x < minimum) or (maximum is not None and x > maximum):
            lo = "" if minimum is None else f"{minimum:g}"
            hi = "" if maximum is None else f"{maximum:g}"
            bound = f"from {lo} to {hi}" if lo and hi else f"at least {lo}" if lo else f"at most {hi}"
            _fail(name, f"must be a number {bound}, got {v!r}")
        return x

    return Converter("number", convert, metavar="X")


def amount(limit: float = 100.0) -> Converter:
    """An amount of a difference: a finite number within ``[-limit, limit]`` (0 none, 1 all, -1 the reverse)."""
    def convert(v, name):
        try:
            x = float(v) if not isinstance(v, bool) else math.nan
        except (TypeError, ValueError):
            x = math.nan
        if not math.isfinite(x) or abs(x) > limit:
            _fail(name, f"must be a finite number between -{limit:g} and {limit:g}, got {v!r}")
        return x

    return Converter("amount", convert, metavar="A")


def whole(minimum: int | None = None, maximum: int | None = None) -> Converter:
    """A whole number (``"3"``, ``3``), optionally within ``[minimum, maximum]``."""
    def convert(v, name):
        if isinstance(v, bool):
            _fail(name, f"must be a whole number, got {v!r}")
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        try:
            x = int(v) if not isinstance(v, float) else None
        except (TypeError, ValueError):
            x = None
        if x is None:
            _fail(name, f"must be a whole number, got {v!r}")
        if (minimum is not None and x < minimum) or (maximum is not None and x > maximum):
            bound = f"from {minimum} to {maximum}" if minimum is not None and maximum is not None else \
                f"at least {minimum}" if minimum is not None else f"at most {maximum}"
            _fail(name, f"must be a whole number {bound}, got {v!r}")
        return x

    return Converter("whole number", convert, metavar="N")


def choice(*values: str) -> Converter:
    """One of ``values`` (text)."""
    def convert(v, name):
        if not isinstance(v, str) or v not in values:
            _fail(name, f"must be one of {', '.join(values)}, got {v!r}")
        return v

    return Converter("choice", convert, choices=tuple(values))


def switch() -> Converter:
    """True or false (a command-line flag; a TOML boolean)."""
    def convert(v, name):
        if isinstance(v, bool):
            return v
        if isinstance(v, str) and v.lower() in ("true", "false"):
            return v.lower() == "true"
        _fail(name, f"must be true or false, got {v!r}")

    return Converter("switch", convert)


def text(allow_empty: bool = True) -> Converter:
    """Any text (a TOML number is taken as its text)."""
    def convert(v, name):
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            _fail(name, f"must be text, got {v!r}")
        s = str(v)
        if not allow_empty and not s:
            _fail(name, "must not be empty")
        if any(ord(c) < 32 and c not in "\t" for c in s):
            _fail(name, f"must not hold control characters, got {s!r}")
        return s

    return Converter("text", convert, metavar="TEXT")


def numbers(*counts: int, integer: bool = False) -> Converter:
    """A fixed count of numbers: ``"1,2,3"`` or a TOML list ``[1, 2, 3]`` -> a tuple."""
    def convert(v, name):
        items = v if isinstance(v, (list, tuple)) else str(v).replace(" ", "").split(",")
        try:
            vals = tuple((int(x) if integer else float(x)) for x in items if x != "")
        except (TypeError, ValueError):
            vals = ()
        if integer and any(isinstance(x, float) and not float(x).is_integer() for x in items):
            vals = ()
        if len(vals) not in counts or not all(math.isfinite(x) for x in vals):
            _fail(name, f"takes {' or '.join(map(str, counts))} comma-separated {'whole ' if integer else ''}"
                        f"numbers, got {v!r}")
        return vals

    return Converter("numbers", convert, metavar=",".join("N" * min(counts)) if counts else "N,...")


def names() -> Converter:
    """Names: ``"face,neck"`` or a TOML list ``["face", "neck"]`` -> a tuple (empty allowed)."""
    def convert(v, name):
        items = v if isinstance(v, (list, tuple)) else str(v).split(",")
        out = tuple(str(x).strip() for x in items if str(x).strip())
        if any(not isinstance(x, (str, int)) for x in (v if isinstance(v, (list, tuple)) else [])):
            _fail(name, f"must be names, got {v!r}")
        return out

    return Converter("names", convert, metavar="A,B")


def optional(inner: Converter) -> Converter:
    """``inner``, or None (a parameter with no value unless given)."""
    return Converter(inner.kind, lambda v, name: None if v is None else inner(v, name), inner.choices, inner.metavar)


def path() -> Converter:
    """A file or folder name (text), kept as text: where it lies is the caller's (a job's base folder)."""
    return text(allow_empty=False)


def custom(kind: str, fn: Callable[[Any], Any], metavar: str | None = None) -> Converter:
    """A converter from a function of the value that raises :class:`FacetexError` (its message is kept,
    the parameter named) or ValueError/TypeError (reported as not a ``kind``)."""
    def convert(v, name):
        try:
            return fn(v)
        except FacetexError as exc:
            raise FacetexError(exc.reason, exc.path, param=exc.param or name) from None
        except (ValueError, TypeError):
            _fail(name, f"is not a {kind}: {v!r}")

    return Converter(kind, convert, metavar=metavar)


# --------------------------------------------------------------------------- parameters and verbs

@dataclass(frozen=True)
class Param:
    """One typed parameter of a verb.

    Attributes
    ----------
    name : str
        The Python keyword and the job file's key.
    convert : Converter
        Text or a typed value -> the value (:class:`FacetexError` naming the parameter otherwise).
    default : object
        The value when it is not given (:data:`REQUIRED`: it must be).
    help : str
        One line for ``--help`` and the docs' option tables.
    role : {"value", "face", "file", "switch"}
        A face or file parameter names a file (a job resolves it against its folder, or a step's output).
    flags : tuple of str
        Extra command-line spellings (``--color``; ``--from`` for ``source``); the first replaces the
        derived flag when the Python name is not what users type.
    metavar : str, optional
    repeat : bool
        Given several times on a command line (``--shape-pc 1=2 --shape-pc 2=-1``): a list.
    cli, job : bool
        Offered on the command line / in job files.
    inverted : str, optional
        For a switch that defaults to True: its command-line flag that sets it False (``--no-regions``).
    aliases : tuple of str
        Other names a job file may use (``from`` for ``source``: ``from`` cannot be a Python keyword).
    positional : bool
        On the command line, a positional argument before the inputs (``model render MODEL``).
    setting : bool
        Not a value of the verb's call but a setting of its run (``workers``, ``max_pixels``): it goes to
        the run context (:class:`~facetex.core.context.Settings`).
    """

    name: str
    convert: Converter
    default: Any = REQUIRED
    help: str = ""
    role: str = "value"
    flags: tuple[str, ...] = ()
    metavar: str | None = None
    repeat: bool = False
    cli: bool = True
    job: bool = True
    inverted: str | None = None
    aliases: tuple[str, ...] = ()
    positional: bool = False
    setting: bool = False

    def __post_init__(self):
        if self.role not in ROLES:
            raise ValueError(f"{self.name}: unknown role {self.role!r}")

    @property
    def flag(self) -> str:
        """The command-line flag."""
        if self.inverted:
            return self.inverted
        return self.flags[0] if self.flags else "--" + self.name.replace("_", "-")

    def value(self, v):
        """``v`` converted (None stays None for a parameter whose default is None)."""
        if v is None and self.default is None:
            return None
        if self.repeat:
            items = v if isinstance(v, (list, tuple)) else [v]
            return [self.convert(x, self.name) for x in items]
        return self.convert(v, self.name)


@dataclass(frozen=True)
class Inputs:
    """What a verb takes as its inputs (positional on the command line, ``inputs`` in a job file)."""

    kind: str = "faces"
    minimum: int = 1
    maximum: int | None = None
    metavar: str = "FACE"
    help: str = "face images (each with its .tem beside it) or folders of them"
    names: tuple[str, ...] = ()  # the command line's names for a fixed count (continuum: A B)


@dataclass(frozen=True)
class Verb:
    """A verb: declared once, run by the command line, job files and the Python API (see the module notes).

    Attributes
    ----------
    name : str
        The command's name (``average``; ``model build`` for a sub-command); a job file's ``verb`` is
        :attr:`job_name`.
    summary : str
    fanout : {"each", "all", "pair"}
        How a job splits the inputs into items: one per face, one for all of them, or exactly two.
    inputs : Inputs
    params : tuple of Param
    run : callable
        ``run(inputs, output, values, ctx) -> list of Path``: the verb on files (``inputs``: paths,
        ``output``: where the results go, ``values``: every parameter's typed value). It writes
        exactly the files :attr:`outputs` names.
    outputs : callable
        ``outputs(inputs, output, values) -> list of Path``: what ``run`` will write.
    output : str
        What ``-o`` is: ``"image"`` (OUT.png, and its .tem), ``"folder"``, ``"image or folder"``
        (a folder, or an image name for a single input), or a file suffix (``".npz"``, ``".csv"``),
        or ``""`` (it writes nothing: a report).
    check : callable, optional
        ``check(values, output)``: refuses a request that no single value's converter can see is wrong
        (a transform with neither prototypes nor a model), with :class:`FacetexError`. A job runs it while it
        plans, the verb again when it runs.
    output_optional : bool
        The command line may leave ``-o`` out (``model direction`` then updates its model file); a job
        always gives one, so a step never changes another step's file.
    examples : tuple of str
    description : str
    aliases : tuple of str
    together : callable, optional
        ``together(values) -> bool`` for an ``"each"`` verb that sometimes needs the whole set at once
        (align without targets aligns the faces to each other): a job then makes one item.
    """

    name: str
    summary: str
    fanout: str
    inputs: Inputs
    params: tuple[Param, ...]
    run: Callable
    outputs: Callable
    output: str = "image or folder"
    examples: tuple[str, ...] = ()
    description: str = ""
    aliases: tuple[str, ...] = ()
    output_help: str = ""
    together: Callable | None = None
    output_optional: bool = False
    check: Callable | None = None

    def __post_init__(self):
        if self.fanout not in FANOUTS:
            raise ValueError(f"{self.name}: unknown fan-out {self.fanout!r}")
        seen = set()
        for p in self.params:
            if p.name in seen:
                raise ValueError(f"{self.name}: parameter {p.name} declared twice")
            seen.add(p.name)

    def fanout_for(self, values: dict) -> str:
        """The fan-out for these typed values (see :attr:`together`)."""
        return "all" if self.together is not None and self.together(values) else self.fanout

    @property
    def job_name(self) -> str:
        """The name a job file uses: ``model build`` -> ``model-build``."""
        return self.name.replace(" ", "-")

    @property
    def python_name(self) -> str:
        """The Python API's name: ``model build`` -> ``model_build``, ``texture-plot`` -> ``texture_plot``."""
        return self.name.replace(" ", "_").replace("-", "_")

    def alias(self, key: str) -> str:
        """A job key's parameter name (``from`` -> ``source`` for transform)."""
        for p in self.params:
            if key == p.name or key in p.aliases:
                return p.name
        return key

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def values(self, given: dict, where: str = "") -> dict:
        """Every parameter's typed value: ``given`` (a mapping of names to text or typed values) converted,
        the others at their defaults. Unknown names and missing required ones: :class:`FacetexError`."""
        known = {p.name: p for p in self.params}
        given = {self.alias(k): v for k, v in given.items()}
        unknown = [k for k in given if k not in known]
        if unknown:
            raise FacetexError(f"unknown option {unknown[0]!r} for {self.name} (it takes: "
                               f"{', '.join(sorted(known))})", where or None)
        out = {}
        for p in self.params:
            if p.setting:  # a setting of the run, not a value of the call (see Param.setting)
                if p.name in given:
                    raise FacetexError(f"{p.name} is a setting of the run, not an option of {self.name}",
                                       param=p.name)
                continue
            if p.name in given:
                out[p.name] = p.value(given[p.name])
            elif p.default is REQUIRED:
                raise FacetexError(f"{self.name} needs {p.name}", param=p.name)
            else:
                out[p.name] = p.default
        return out

    def canonical(self, values: dict) -> dict:
        """``values`` as plain JSON-able data, the same for the same meaning (``1`` and ``1.0``), for
        hashing: what makes two job items the same."""
        def plain(v):
            if isinstance(v, bool) or v is None or isinstance(v, str):
                return v
            if isinstance(v, (int, float)):
                return float(v)
            if isinstance(v, (list, tuple)):
                return [plain(x) for x in v]
            if isinstance(v, dict):
                return {str(k): plain(x) for k, x in sorted(v.items())}
            return str(v)

        return {k: plain(v) for k, v in sorted(values.items())}


#: Every verb, by name (see :func:`declare`); the front ends read it, nothing writes it after import.
REGISTRY: dict[str, Verb] = {}


def declare(verb: Verb) -> Verb:
    """Add ``verb`` to :data:`REGISTRY` (at import of its declaring module)."""
    if verb.name in REGISTRY:
        raise ValueError(f"verb {verb.name} declared twice")
    REGISTRY[verb.name] = verb
    return verb


def common(*which: str) -> list[Param]:
    """Parameters many verbs share, by name: ``layout``, ``skip_bad``, ``workers``."""
    table = {
        "layout": Param("layout", optional(path()), None, "template layout: frl_189, frl_179 or a layout .json "
                        "(default: by point count)", role="file", metavar="LAYOUT"),
        "skip_bad": Param("skip_bad", switch(), False, "leave out unusable faces (reported) instead of stopping",
                          role="switch"),
        "workers": Param("workers", optional(whole(1, 256)), None, "threads (default: all CPUs)", metavar="N",
                         setting=True),
        "max_pixels": Param("max_pixels", optional(whole(1)), None, "refuse images larger than N pixels (default "
                            "80 million, or $FACETEX_MAX_PIXELS)", metavar="N", setting=True),
    }
    return [table[w] for w in which]


def only(values: dict, params: Sequence[Param]) -> dict:
    """The entries of ``values`` that are among ``params`` (by name)."""
    names_ = {p.name for p in params}
    return {k: v for k, v in values.items() if k in names_}
