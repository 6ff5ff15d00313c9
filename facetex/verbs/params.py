"""Parameters several verbs share, declared once: the texture and warp options, fills, amounts."""

from __future__ import annotations

from facetex.types.options import TextureOptions, WarpOptions, field_help, keywords
from facetex.verbs.registry import Param, amount, choice, custom, whole


def _option(cls, key: str, flags=()) -> Param:
    meta = field_help(cls, key)
    default = keywords(cls)[key]
    if meta.get("choices"):
        values = tuple("none" if c is None else c for c in meta["choices"])
        convert = choice(*values)
    else:
        lo, hi = {"texture_passes": (1, 10), "texture_levels": (0, 20), "densify": (0, 20)}[key]
        convert = whole(lo, hi)
    return Param(key, convert, default, meta["help"], flags=flags, metavar=meta.get("metavar"))


def texture(*keys: str) -> list[Param]:
    """The texture options (all, or the named ones: ``texture_mask``...), as :class:`TextureOptions` has them."""
    names = list(keys or keywords(TextureOptions))
    return [_option(TextureOptions, k, ("--texture-channels", "--channels") if k == "texture_channels" else ())
            for k in names]


def warp() -> list[Param]:
    """The warp options (:class:`WarpOptions`)."""
    return [_option(WarpOptions, k) for k in keywords(WarpOptions)]


def _fill(v):
    from facetex.geometry.fill import parse_fill  # checks it; the verb parses it again where it draws

    parse_fill(v)
    return v


def fill(default: str = "white") -> Param:
    return Param("fill", custom("colour", _fill, "COLOUR"), default,
                 f"for new pixels: white, black, grey, #rrggbb, rgb(r,g,b), transparent or patch (default {default})")


def amounts(help_shape: str = "shape amount (default 1)",
            help_colour: str = "colour amount (default 1)") -> list[Param]:
    return [Param("shape", amount(), 1.0, help_shape, metavar="A"),
            Param("colour", amount(), 1.0, help_colour, flags=("--colour", "--color"), metavar="B",
                  aliases=("color",))]
