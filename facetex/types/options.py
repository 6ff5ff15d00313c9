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

import math
from dataclasses import dataclass, field, fields

from facetex.core.errors import FacetexError


def _opt(default, help: str, choices=None, type_=None, metavar=None):
    return field(default=default, metadata={"help": help, "choices": choices, "type": type_, "metavar": metavar})


#: The transform's texture targets (see :func:`facetex.synthesis.transform.transform_texture`).
MODES = ("additive", "relative", "absolute")
#: Where a transform applies (see :data:`facetex.synthesis.transform.HEAD_GROW`): the head or the whole image.
REGIONS = ("head", "all")
#: How an average aligns its members' shapes (see :func:`facetex.synthesis.prototype.average`).
ALIGNMENTS = ("procrustes", "two-point", "none")
#: Where a label goes (see :func:`facetex.figures.draw.label`).
POSITIONS = ("top", "bottom", "top-left", "top-right", "bottom-left", "bottom-right")
#: The parts of a face model (see :class:`facetex.stats.model.FaceModel`).
PARTS = ("shape", "colour", "texture")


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
            raise FacetexError(f"must be a whole number from 0 to 20, got {self.levels!r}", param="texture_levels")
        if self.mask == "none":
            object.__setattr__(self, "mask", None)
        _choice("texture_mode", self.mode, MODES)
        _choice("texture_mask", self.mask, ("face", None))
        _choice("texture_channels", self.channels, ("luminance", "rgb"))
        _choice("texture_scales", self.scales, ("half-octaves", "octaves"))
        if not isinstance(self.passes, int) or isinstance(self.passes, bool) or not 1 <= self.passes <= 10:
            raise FacetexError(f"must be a whole number from 1 to 10, got {self.passes!r}", param="texture_passes")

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
            raise FacetexError(f"must be a whole number from 0 to 20, got {self.densify!r}", param="densify")


def _choice(param: str, value, allowed) -> None:
    if value not in allowed:
        names = ", ".join("none" if a is None else a for a in allowed)
        raise FacetexError(f"unknown value {value!r} (use {names})", param=param)


def check_amount(name: str, value, limit: float = 100.0) -> float:
    """``value`` as a float if it is a finite amount within ``[-limit, limit]``, else :class:`FacetexError`
    naming the parameter ``name``.

    >>> check_amount("shape", "0.5")
    0.5
    """
    try:
        v = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        raise FacetexError(f"must be a number, got {value!r}", param=name) from None
    if not math.isfinite(v) or abs(v) > limit:
        raise FacetexError(f"must be a finite number between -{limit:g} and {limit:g}, got {value!r}", param=name)
    return v


# --------------------------------------------------------------------------- flat keywords

def keywords(cls) -> dict:
    """The flat keywords of an option type, with their defaults: ``texture_mode`` for the ``mode`` of
    :class:`TextureOptions` (prefix ``texture``), ``densify`` for :class:`WarpOptions` (no prefix). They are
    the parameters of every verb that takes these options, in Python, on the command line (``--texture-mode``)
    and in job files.

    >>> keywords(TextureOptions)["texture_mode"]
    'additive'
    """
    return {_key(cls, f.name): ("none" if f.default is None else f.default) for f in fields(cls)}


def from_keywords(cls, values: dict):
    """The ``cls`` options from flat keywords (see :func:`keywords`; others are ignored); errors name the keyword.

    >>> from_keywords(TextureOptions, {"texture_mode": "relative", "shape": 1}).mode
    'relative'
    """
    known = {_key(cls, f.name): f.name for f in fields(cls)}
    try:
        return cls(**{known[k]: v for k, v in values.items() if k in known})
    except FacetexError as exc:
        raise FacetexError(exc.reason, exc.path, param=exc.param) from None


def _key(cls, name: str) -> str:
    return "_".join(p for p in (cls.PREFIX, name) if p)


def field_help(cls, name: str) -> dict:
    """A field's help, choices, type and metavar (for the verbs' parameter declarations)."""
    for f in fields(cls):
        if _key(cls, f.name) == name:
            return dict(f.metadata)
    raise KeyError(name)
