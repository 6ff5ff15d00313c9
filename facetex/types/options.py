"""One option vocabulary for the API, the command line and job files.

Options that several verbs share are small frozen dataclasses that validate
themselves when made, so a bad value raises the same one-line
:class:`~facetex.core.errors.FacetexError` whether it came from Python, a command
line or a job file. Each field's command-line flag is derived from its name:
a field ``mode`` of :class:`TextureOptions` is ``--texture-mode`` (prefix
``texture``), and a job file uses the argparse destination, ``texture_mode``.

    >>> TextureOptions(mode="absolute").mode
    'absolute'
    >>> TextureOptions(mask="none").mask is None
    True
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields

from facetex.core.errors import FacetexError


def _opt(default, help: str, choices=None, type_=None, metavar=None):
    return field(default=default, metadata={"help": help, "choices": choices, "type": type_, "metavar": metavar})


#: The transform's texture targets (see :func:`facetex.synthesis.transform.transform_texture`).
MODES = ("additive", "relative", "absolute")


@dataclass(frozen=True)
class TextureOptions:
    """How texture is analysed and rescaled (prototypes, transforms, continua, caricatures).

    Attributes
    ----------
    mode : {"additive", "relative", "absolute"}
        Transforms only. ``additive`` (default): the subject's smoothed
        magnitudes plus the prototypes' difference, as shape and colour add
        theirs; ``relative``: times the prototypes' ratio; ``absolute``
        (eq. 9): the subject takes on the destination's texture.
    mask : {"face", None}
        Confine texture processing to the face (the layout's face hull,
        feathered; a prototype restores inside the hull only, see
        :func:`facetex.synthesis.prototype.average`) or process the whole image (None;
        ``"none"`` is accepted).
    channels : {"luminance", "rgb"}
        The signal that carries texture; luminance leaves chroma untouched.
    passes : int
        Analyse -> rescale -> collapse rounds (the pyramid is redundant, so
        one round lands short).
    levels : int
        Transforms only: the texture step rescales the ``levels`` finest
        pyramid levels and leaves the coarser ones as the colour step made
        them (0 = every level).
    scales : {"half-octaves", "octaves"}
        Transforms only: ``half-octaves`` (default) also holds the texture
        between the pyramid's octaves, on the image resampled by 1/sqrt 2;
        ``octaves``: the pyramid's levels only.
    """

    PREFIX = "texture"

    mode: str = _opt("additive", "additive (default): the subject keeps its own texture and receives the "
                     "prototypes' difference of texture magnitudes, as shape and colour do; relative: their ratio; "
                     "absolute (eq. 9): it takes on the destination's texture", MODES)
    mask: str | None = _opt("face", "confine texture processing to the face (default; misaligned hair "
                            "otherwise turns into stringy ghosts) or process the whole image",
                            ("face", "none"))
    channels: str = _opt("luminance", "signal that carries texture (default luminance: chroma untouched)",
                         ("luminance", "rgb"))
    passes: int = _opt(3, "analyse-rescale-collapse rounds (default 3)", type_=int, metavar="N")
    levels: int = _opt(0, "transforms: rescale only the N finest pyramid levels, keeping the colour step's coarser "
                          "structure (default 0 = every level)", type_=int, metavar="N")
    scales: str = _opt("half-octaves", "transforms: hold the texture at the pyramid's octaves and between them "
                       "(half-octaves, default) or at the octaves only", ("half-octaves", "octaves"))

    def __post_init__(self):
        if not isinstance(self.levels, int) or isinstance(self.levels, bool) or not 0 <= self.levels <= 20:
            raise FacetexError(f"texture levels must be a whole number from 0 to 20, got {self.levels!r}")
        if self.mask == "none":
            object.__setattr__(self, "mask", None)
        _choice("texture mode", self.mode, MODES)
        _choice("texture mask", self.mask, ("face", None))
        _choice("texture channels", self.channels, ("luminance", "rgb"))
        _choice("texture scales", self.scales, ("half-octaves", "octaves"))
        if not isinstance(self.passes, int) or isinstance(self.passes, bool) or not 1 <= self.passes <= 10:
            raise FacetexError(f"texture passes must be a whole number from 1 to 10, got {self.passes!r}")

    @property
    def uses_source(self) -> bool:
        """Whether a transform's texture target reads the source prototype (every mode but ``absolute``)."""
        return self.mode != "absolute"


@dataclass(frozen=True)
class WarpOptions:
    """How faces are warped.

    Attributes
    ----------
    densify : int
        Extra correspondences per template-line segment (0 = the points only).
    """

    PREFIX = ""

    densify: int = _opt(0, "extra warp correspondences per template-line segment (default 0)", type_=int,
                        metavar="K")

    def __post_init__(self):
        if not isinstance(self.densify, int) or isinstance(self.densify, bool) or not 0 <= self.densify <= 20:
            raise FacetexError(f"densify must be a whole number from 0 to 20, got {self.densify!r}")


def _choice(what: str, value, allowed) -> None:
    if value not in allowed:
        names = ", ".join("none" if a is None else a for a in allowed)
        raise FacetexError(f"unknown {what} {value!r} (use {names})")


def check_amount(name: str, value, limit: float = 100.0) -> float:
    """``value`` as a float if it is a finite amount within ``[-limit, limit]``, else :class:`FacetexError`.

    >>> check_amount("shape", "0.5")
    0.5
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FacetexError(f"{name} amount must be a number, got {value!r}") from None
    if not math.isfinite(v) or abs(v) > limit:
        raise FacetexError(f"{name} amount must be a finite number between -{limit:g} and {limit:g}, got {value!r}")
    return v


# --------------------------------------------------------------------------- command line

def _flag(cls, name: str) -> str:
    return "--" + "-".join(p for p in (cls.PREFIX, name) if p).replace("_", "-")


def _dest(cls, name: str) -> str:
    return "_".join(p for p in (cls.PREFIX, name) if p)


def add_arguments(parser: argparse.ArgumentParser, cls, only: tuple[str, ...] | None = None,
                  aliases: dict[str, list[str]] | None = None) -> None:
    """Add ``cls``'s fields (or the ones named in ``only``) as options of ``parser``."""
    for f in fields(cls):
        if only is not None and f.name not in only:
            continue
        meta = f.metadata
        flags = [_flag(cls, f.name)] + (aliases or {}).get(f.name, [])
        kwargs = {"dest": _dest(cls, f.name), "default": "none" if f.default is None else f.default,
                  "help": meta["help"]}
        if meta.get("choices"):
            kwargs["choices"] = list(meta["choices"])
        if meta.get("type"):
            kwargs["type"] = meta["type"]
        if meta.get("metavar"):
            kwargs["metavar"] = meta["metavar"]
        parser.add_argument(*flags, **kwargs)


def from_arguments(cls, args: argparse.Namespace):
    """The ``cls`` options held by a parsed namespace (fields absent from it keep their defaults)."""
    values = {f.name: getattr(args, _dest(cls, f.name)) for f in fields(cls) if hasattr(args, _dest(cls, f.name))}
    return cls(**values)


def from_mapping(cls, values: dict):
    """The ``cls`` options from a mapping of destination names (``texture_mode``...), e.g. a job file."""
    known = {_dest(cls, f.name): f.name for f in fields(cls)}
    return cls(**{known[k]: v for k, v in values.items() if k in known})
