"""Prototype verbs: ``average`` faces, ``transform`` faces by two prototypes (or a face model), and
``texture-plot`` a prototype's texture against its members'."""

from __future__ import annotations

import inspect
import time
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.io.names import tem_path_for
from facetex.types.options import ALIGNMENTS, REGIONS
from facetex.verbs import params
from facetex.verbs.files import Result, cached_model, each_outputs, face, faces, run_per_face
from facetex.verbs.registry import (Inputs, Param, Verb, amount, choice, common, declare, optional, path, switch,
                                    text)


def library(name: str):
    """The library function ``"module:function"``, imported when a verb runs (declaring the verbs, for
    ``--help``, imports no array library)."""
    import importlib

    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)


def library_values(fn, values: dict) -> dict:
    """The entries of ``values`` that are keyword parameters of the library call ``fn``."""
    names = inspect.signature(fn).parameters
    return {k: v for k, v in values.items() if k in names}


def regions_param(help_: str) -> Param:
    return Param("regions", switch(), True, help_, role="switch", inverted="--no-regions")


# --------------------------------------------------------------------------- average

def _run_average(inputs, output, values, ctx) -> Result:
    from facetex.io.faces import write_face
    from facetex.synthesis.prototype import average
    from facetex.verbs.fanout import output_pair

    members = faces(inputs, values, ctx)
    out_img, out_tem = output_pair(output, [f.path for f in members])
    t0 = time.perf_counter()
    skipped = []

    def warn(line):
        skipped.append(line)
        ctx.report(line)

    proto = average(members, **library_values(average, values), workers=ctx.settings.workers,
                    progress=ctx.progress, warn=warn)
    write_face(out_img, proto)
    ctx.say(f"averaged {len(members) - len(skipped)} faces into {out_img} (+ {out_tem.name}) in "
            f"{time.perf_counter() - t0:.2f} s")
    return Result([out_img, out_tem])


AVERAGE = declare(Verb(
    "average", "build a prototype (average) of delineated faces", "all",
    Inputs("faces", metavar="FACE", help="face images, each with its .tem beside it"),
    (Param("align", choice(*ALIGNMENTS), "procrustes", "shape alignment before averaging (default: procrustes; "
           "two-point = the layout's pupils)"),
     Param("resize", switch(), False, "scale faces of another size to the most common size (default: refuse "
           "mixed sizes)", role="switch"),
     Param("texture", switch(), False, "texture-enhanced prototype (eq. 6-8): restore the members' wrinkles and "
           "stubble", role="switch"),
     *params.texture("texture_mask", "texture_channels", "texture_passes"), *params.warp(),
     regions_param("do not record where the members have skin and hair (transforms then estimate it from the "
                   "prototype's image)"),
     Param("repeats", choice("once", "count"), "once", "a face named more than once: used once, with a warning "
           "(default), or counted each time, weighting the average (WebMorph's batch average)"),
     *common("layout", "skip_bad", "workers", "max_pixels")),
    _run_average, lambda inputs, output, values: [Path(output), tem_path_for(output)], output="image",
    examples=("facetex average faces/*.jpg -o young.png",
              "facetex average faces/*.jpg -o young.png --align two-point",
              "facetex average --texture faces/*.jpg -o young_textured.png",
              "facetex average --texture --texture-mask none faces/*.jpg -o young_textured_everywhere.png"),
    description="Each FACE is an image with its template beside it (same stem, .tem), or a folder of them. "
                "Writes OUT.png and OUT.tem.", output_help="output image; OUT.tem is written beside it"))


# --------------------------------------------------------------------------- transform

def _check_transform(values, output=None) -> None:
    if values["model"] is not None:
        if values["source"] is not None or values["destination"] is not None:
            raise FacetexError("give either two prototypes (from and to) or a model with along, not both",
                               param="model")
        if values["along"] is None:
            raise FacetexError("a transform with a model needs a direction, COVARIATE=AMOUNT "
                               "(e.g. face_age=+15)", param="along")
    elif values["source"] is None or values["destination"] is None:
        raise FacetexError("transform needs two prototypes (from and to), or a model and along",
                           param="source" if values["source"] is None else "destination")


def _run_transform(inputs, output, values, ctx) -> Result:
    from facetex.synthesis.transform import transform

    _check_transform(values, output)
    if values["model"] is not None:
        model = load_face_model(values["model"], ctx)
        extra = [Path(values["model"])]
        call = dict(library_values(transform, values), model=model, source=None, destination=None)
    else:
        src, dst = face(values["source"], values), face(values["destination"], values)
        extra = [src.path, dst.path]
        call = dict(library_values(transform, values), source=src, destination=dst, model=None)
    return run_per_face(inputs, output, values, ctx, lambda f: transform(f, **call), "transform", extra)


def load_face_model(path_, ctx):
    """A face model file, loaded once per run for the same file (a job's items all share it)."""
    from facetex.stats.model import FaceModel

    return cached_model(path_, ctx, "face model", FaceModel.load)


TRANSFORM = declare(Verb(
    "transform", "transform faces by the difference between two prototypes (or along a face model)", "each",
    Inputs("faces", metavar="SUBJECT", help="face images with their .tem beside them, or folders of them"),
    (Param("source", optional(path()), None, "source prototype image (.tem beside it)", role="face",
           flags=("--from",), metavar="SRC", aliases=("from",)),
     Param("destination", optional(path()), None, "destination prototype image (.tem beside it)", role="face",
           flags=("--to",), metavar="DST", aliases=("to",)),
     Param("model", optional(path()), None, "instead of two prototypes: a face model (facetex model build) with a "
           "stored direction (facetex model direction)", role="file", metavar="MODEL.npz"),
     Param("along", optional(text()), None, "with --model: the change, e.g. face_age=+15 (a two-level covariate: "
           "its level, e.g. face_gender=male)", metavar="COVARIATE=AMOUNT"),
     Param("along_mode", choice("perceived", "physical"), "perceived", "with --model: 'perceived' (default) moves "
           "until the model's predictor sees AMOUNT; 'physical' by the average difference between faces AMOUNT "
           "apart"),
     Param("allow_outside_model", switch(), False, "with --model: transform a face that lies far outside the "
           "model's faces anyway", role="switch"),
     *params.amounts(),
     Param("texture", amount(), 1.0, "texture amount (default 1, since both prototypes are given; 0 = shape and "
           "colour only)", metavar="C"),
     *params.texture(), *params.warp(),
     Param("region", choice(*REGIONS), "head", "where the transform applies: the head (default; the background, "
           "clothing and long hair beyond the template stay the subject's own) or the whole image (the paper's "
           "form)"),
     regions_param("beyond the face proper, apply the prototypes' difference wherever it is, instead of skin's "
                   "to skin and hair's to hair, none to the backdrop and clothes (default)"),
     *common("layout", "skip_bad", "workers", "max_pixels")),
    _run_transform, lambda inputs, output, values: each_outputs(inputs, output), check=_check_transform,
    examples=("facetex transform me.jpg -o me_older.png --from young.png --to old.png",
              "facetex transform me.jpg -o me_older_shape.png --from young.png --to old.png --colour 0",
              "facetex transform me.jpg -o me_caricature.png --from young.png --to old.png --shape 2 --colour 2",
              "facetex transform me.jpg -o me_no_texture.png --from young.png --to old.png --texture 0",
              "facetex transform faces/ -o older/ --from young_tex.png --to old_tex.png --texture-mode absolute",
              "facetex transform me.jpg -o me_plus10.png --model london.npz --along face_age=+10"),
    description="Amounts: 0 = none, 1 = the full prototype difference, 2 = caricature, -1 = reverse. Texture works "
                "best with textured prototypes (facetex average --texture). Writes OUT.png and OUT.tem (one "
                "subject) or OUT/<stem>.png and .tem for each.",
    output_help="output image (OUT.tem beside it), or a folder for several subjects"))


# --------------------------------------------------------------------------- texture-plot

def _run_texture_plot(inputs, output, values, ctx) -> Result:
    from facetex.core.files import atomic_write_bytes
    from facetex.figures.draw import texture_plot
    from facetex.io.faces import read_face
    from facetex.io.images import write_image
    from facetex.verbs.fanout import output_pair

    if len(inputs) < 2:
        raise FacetexError("texture-plot needs the prototype and at least one member face")
    out = Path(output)
    proto = read_face(inputs[0], load=True, layout=values["layout"])
    members = faces(inputs[1:], values, ctx)
    output_pair(out, [Path(inputs[0])] + [f.path for f in members])
    result = texture_plot(proto, members, texture_channels=values["texture_channels"])
    write_image(out, result.figure)
    rows = ["level,orientation,members_mean,prototype,ratio"] + [
        f"{k},{o},{m:.6g},{p:.6g},{r:.4f}" for k, o, m, p, r in result.rows()]
    atomic_write_bytes(out.with_suffix(".csv"), ("\n".join(rows) + "\n").encode())
    ctx.say(f"wrote {out} and {out.with_suffix('.csv').name}")
    return Result([out, out.with_suffix(".csv")])


TEXTURE_PLOT = declare(Verb(
    "texture-plot", "plot a prototype's texture against its members' (per level and orientation)", "all",
    Inputs("faces", minimum=2, metavar="PROTOTYPE FACE", help="the prototype image, then its member faces (each "
           "with its .tem)"),
    (*params.texture("texture_channels"), *common("layout", "skip_bad", "max_pixels")),
    _run_texture_plot, lambda inputs, output, values: [Path(output), Path(output).with_suffix(".csv")],
    output="image",
    examples=("facetex texture-plot young_textured.png faces/*.jpg -o young_texture.png",),
    description="Warps every member into the prototype's shape and compares the mean smoothed magnitude (eq. 6) "
                "inside the face, per level and orientation. A plain prototype sits well below its members at the "
                "fine levels; a textured one should match them. The numbers go to PLOT.csv beside the chart.",
    output_help="the chart; PLOT.csv gets the numbers"))
