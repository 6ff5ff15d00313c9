"""The stimulus verbs labs prepare faces with (WebMorph's and webmorphR's names), declared once.

Per-face verbs write ``OUT/<stem>.png`` and its ``.tem`` for each face (or
``OUT`` itself, an image name, for a single face); the template always
follows the pixels exactly.
"""

from __future__ import annotations

from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.io.names import tem_path_for
from facetex.types.options import POSITIONS, REGIONS
from facetex.verbs import params
from facetex.verbs.files import Result, each_outputs, face, faces, run_per_face
from facetex.verbs.prototypes import library, library_values, regions_param
from facetex.verbs.registry import (Inputs, Param, Verb, amount, choice, common, custom, declare, names, number,
                                    numbers, optional, path, switch, text, whole)

FACES = Inputs("faces", metavar="FACE", help="face images (each with its .tem beside it) or folders")
OUT_HELP = "output folder (OUT/<stem>.png + .tem per face), or an image name for one face"
EACH = dict(output="image or folder", output_help=OUT_HELP)


def _each(name: str, summary: str, function: str, extra_params=(), examples=(), description="", aliases=(),
          inputs=FACES, settings=("layout", "skip_bad", "workers", "max_pixels"), check=None) -> Verb:
    """A per-face verb that is one library call ``fn(face, **values)`` (``function``: ``"module:name"``, imported
    when the verb runs); ``check(output, values)``, if given, refuses a bad request before any face is read."""
    params_ = tuple(extra_params) + tuple(common(*settings))

    def run(inputs_, output, values, ctx):
        if check is not None:
            check(output, values)
        fn = library(function)
        call = library_values(fn, values)
        return run_per_face(inputs_, output, values, ctx, lambda f: fn(f, **call), name)

    return declare(Verb(name, summary, "each", inputs, params_, run,
                        lambda inputs_, output, values: each_outputs(inputs_, output), examples=tuple(examples),
                        description=description, aliases=tuple(aliases),
                        check=None if check is None else (lambda values, output: check(output, values)), **EACH))


MIRROR = _each("mirror", "mirror faces left-right, relabelling the points by the layout's pairs",
               "facetex.synthesis.mirror:mirror",
               examples=("facetex mirror faces/ -o mirrored/",))

SYMMETRISE = _each(
    "symmetrise", "make faces symmetric in shape and/or colour (1 = symmetric, -1 = anti-symmetric)",
    "facetex.synthesis.mirror:symmetrise",
    (*params.amounts(), Param("texture", switch(), False, "restore the fine texture that averaging with the mirror "
                              "image blurs", role="switch"),
     *params.texture("texture_mask", "texture_channels", "texture_passes"), *params.warp(),
     Param("region", choice(*REGIONS), "head", "symmetrise the head only (default: the clothes and backdrop stay "
           "the photograph's own) or the whole image"),
     regions_param("beyond the face proper, blend every pixel with its mirror image, not skin with skin and hair "
                   "with hair")),
    examples=("facetex symmetrise faces/ -o sym/                 # shape and colour",
              "facetex symmetrise faces/ -o sym_shape/ --colour 0    # shape only",
              "facetex symmetrise me.jpg -o me_asym.png --shape -1 --colour -1"),
    aliases=("symmetrize",))


def _run_caricature(inputs, output, values, ctx):
    from facetex.synthesis.morph import caricature

    norm = face(values["norm"], values).loaded()  # decoded once for every face
    call = library_values(caricature, values)
    call.pop("norm", None)
    return run_per_face(inputs, output, values, ctx, lambda f: caricature(f, norm, **call), "caricature",
                        [norm.path])


CARICATURE = declare(Verb(
    "caricature", "exaggerate (or, negative, reduce) how faces differ from a norm face", "each", FACES,
    (Param("norm", path(), help="the norm: usually a prototype (.tem beside it)", role="face", metavar="NORM"),
     Param("amount", amount(), 0.5, "how far: 0.5 = half the face's difference again (default), -1 = the norm",
           metavar="K"),
     *(Param(part, optional(amount()), None, f"{part} amount (default --amount)", metavar="K",
             flags=(("--colour", "--color") if part == "colour" else ()))
       for part in ("shape", "colour", "texture")),
     *params.texture(), *params.warp(),
     regions_param("beyond the face proper, change every pixel, not skin by skin's difference and hair by hair's"),
     *common("layout", "skip_bad", "workers", "max_pixels")),
    _run_caricature, lambda inputs, output, values: each_outputs(inputs, output),
    examples=("facetex caricature faces/ --norm average.png -o caric/ --amount 0.5",
              "facetex caricature me.jpg --norm average.png -o me_anti.png --amount -0.5"), **EACH))


def _outlines(v):
    """``"2,3,4;5,6,7"`` or a list of index lists -> a list of outlines."""
    if v is None or v == "":
        return []
    parts = v if isinstance(v, (list, tuple)) else [p for p in str(v).split(";") if p.strip()]
    out = []
    for part in parts:
        idx = numbers(*range(3, 10000), integer=True)(part, "outlines")
        out.append([int(i) for i in idx])
    return out


def _check_mask(output, values) -> None:
    if values["fill"] == "transparent" and Path(output).suffix.lower() not in ("", ".png", ".tif", ".tiff"):
        raise FacetexError("a transparent fill needs a .png or .tif output", output)


MASK = _each(
    "mask", "keep named regions of the face (face, neck, ears...) and fill the rest", "facetex.geometry.masks:mask",
    (Param("regions", names(), ("face", "neck", "ears"), "the layout's masks, comma-separated (default "
           "face,neck,ears; frl layouts also have head, eyes, brows, lips, teeth); empty with --outline",
           metavar="NAMES"),
     Param("outlines", custom("outline list", _outlines, "I,J,K;..."), (), "custom closed outlines through these "
           "points", flags=("--outline",), aliases=("outline",)),
     params.fill(),
     Param("feather", number(0), 0.0, "soft edge width (default 0: hard)", metavar="PX"),
     Param("expand", number(), 0.0, "grow (negative: shrink) the region", metavar="PX"),
     Param("reverse", switch(), False, "fill the regions instead of the rest", role="switch"),
     Param("smooth", switch(), True, "straight lines between points (default: smooth curves)", role="switch",
           inverted="--no-smooth")),
    examples=("facetex mask faces/ -o masked/ --regions face,neck,ears --fill white",
              "facetex mask faces/ -o cutout/ --regions face --fill transparent --feather 10",
              "facetex mask me.jpg -o me_eyes.png --outline 2,3,4,5,6,7,8,9 --fill patch"), check=_check_mask)


def _size(v):
    w, h = numbers(2, integer=True)(v, "size")
    return int(h), int(w)


def _pairs(v):
    vals = numbers(2, 4)(v, "to")
    return [vals[i:i + 2] for i in range(0, len(vals), 2)]


def _run_align(inputs, output, values, ctx):
    from facetex.geometry.affine import align
    from facetex.io.faces import write_face
    from facetex.verbs.fanout import outputs_in_folder, run_each

    chosen = sum(x is not None and x is not False for x in (values["to"], values["reference"],
                                                              values["procrustes"] or None))
    if chosen > 1:
        raise FacetexError("give at most one of --to, --reference and --procrustes", param="to")
    items = faces(inputs, values, ctx)
    ref = face(values["reference"], values) if values["reference"] else None
    extra = [ref.path] if ref is not None else []
    if ref is not None or values["to"] is not None:
        return run_per_face(inputs, output, values, ctx, lambda f: align(
            f, to=values["to"], points=values["points"], reference=ref, size=values["size"], fill=values["fill"]),
            "align", extra)
    from facetex.geometry.affine import set_aligner  # the whole set aligned together

    aligner = set_aligner(items, method="procrustes" if values["procrustes"] else "two-point", size=values["size"],
                          fill=values["fill"])
    from facetex.verbs.files import is_image_name
    from facetex.verbs.fanout import output_pair

    outs = [output_pair(output, [f.path for f in items])[0]] if is_image_name(output) and len(items) == 1 else \
        outputs_in_folder([f.name for f in items], output, [f.path for f in items])

    def one(job):
        f, out = job
        write_face(out, aligner(f))

    report = run_each(one, list(zip(items, outs)), names=[str(f.path) for f in items], progress=ctx.progress,
                      desc="align", warn=ctx.report)
    where = outs[0] if len(outs) == 1 else outs[0].parent if outs else output
    ctx.say(f"align: wrote {report.done} of {len(items)} to {where}")
    report.raise_if_failed(len(items))
    return Result([q for o in outs for q in (o, tem_path_for(o))])


ALIGN = declare(Verb(
    "align", "align faces: pupils (or chosen points) onto given pixels, a reference, or each other", "each", FACES,
    (Param("to", custom("pixels", _pairs, "X1,Y1[,X2,Y2]"), None, "target pixel(s) for the point(s)"),
     Param("points", optional(numbers(1, 2, integer=True)), None, "point indices to move (default: the layout's "
           "pupils)", metavar="I[,J]"),
     Param("reference", optional(path()), None, "a face (.tem beside it) whose points give the targets",
           role="face", metavar="REF"),
     Param("procrustes", switch(), False, "all points, least squares onto the set's mean", role="switch"),
     Param("size", custom("size", _size, "W,H"), None, "output size (default: the reference's or the input's)"),
     params.fill(), *common("layout", "skip_bad", "workers", "max_pixels")),
    _run_align, lambda inputs, output, values: each_outputs(inputs, output),
    examples=("facetex align faces/ -o aligned/                        # pupils onto the set's mean",
              "facetex align faces/ -o aligned/ --to 400,500,600,500 --size 1000,1200",
              "facetex align faces/ -o aligned/ --reference average.png",
              "facetex align faces/ -o aligned/ --procrustes"),
    together=lambda values: values["to"] is None and values["reference"] is None, **EACH))

CROP = _each("crop", "cut a window out of faces (template follows)", "facetex.geometry.affine:crop",
             (Param("box", numbers(4, integer=True), help="top-left pixel and size of the window",
                    metavar="X,Y,W,H"), params.fill()),
             examples=("facetex crop faces/ -o cropped/ --box 200,150,950,1100",))

PAD = _each("pad", "add (or, negative, remove) pixels on each side", "facetex.geometry.affine:pad",
            (*(Param(side, optional(whole()), None, f"pixels added on the {side} (default --all)", metavar="PX")
               for side in ("top", "right", "bottom", "left")),
             Param("all", optional(whole()), None, "every side not given on its own", metavar="PX"), params.fill()),
            examples=("facetex pad faces/ -o padded/ --all 50 --fill black",))


def _scale(v):
    vals = numbers(1, 2)(v, "scale")
    return vals[0] if len(vals) == 1 else tuple(vals)


RESIZE = _each("resize", "scale faces (template follows)", "facetex.geometry.affine:resize",
               (Param("scale", custom("scale", _scale, "S[,SY]"), None, "one factor, or separate x and y factors"),
                Param("width", optional(whole(1, 30000)), None, "width (height keeps the aspect unless given)",
                      metavar="PX"),
                Param("height", optional(whole(1, 30000)), None, "height", metavar="PX")),
               examples=("facetex resize faces/ -o small/ --scale 0.5", "facetex resize faces/ -o w600/ --width 600"))


def _about(v):
    if isinstance(v, str) and v in ("image", "face"):
        return v
    return tuple(numbers(2)(v, "about"))


ROTATE = _each("rotate", "rotate faces (template follows); positive = counter-clockwise",
               "facetex.geometry.affine:rotate",
               (Param("degrees", number(), help="counter-clockwise, as seen on screen", metavar="D"),
                Param("about", custom("centre", _about, "image|face|X,Y"), "image", "centre of rotation "
                      "(default image)"),
                Param("expand", switch(), False, "grow the canvas so no corner is cut off", role="switch"),
                params.fill()),
               examples=("facetex rotate faces/ -o turned/ --degrees 10 --about face",))

DRAW = _each("draw", "draw the template (lines, points, numbers) over faces", "facetex.figures.draw:draw",
             (Param("lines", switch(), True, "no template lines", role="switch", inverted="--no-lines"),
              Param("points", switch(), True, "no points", role="switch", inverted="--no-points"),
              Param("indices", switch(), False, "write each point's number", role="switch")),
             examples=("facetex draw faces/ -o overlays/ --indices",))


# --------------------------------------------------------------------------- images, with or without a template

IMAGES = Inputs("images", metavar="IMAGE", help="images or folders")


def _position(v):
    if isinstance(v, str) and v in POSITIONS:
        return v
    return tuple(numbers(2)(v, "position"))


def _colour(v):
    from facetex.geometry.fill import parse_fill

    c = parse_fill(v)
    if isinstance(c, str):
        raise FacetexError(f"{v!r} is not a colour")
    return v


def _run_label(inputs, output, values, ctx):
    from facetex.figures.draw import label
    from facetex.io.faces import read_face, write_face
    from facetex.io.images import read_image, write_image
    from facetex.verbs.fanout import output_pair, outputs_in_folder, run_each
    from facetex.verbs.files import is_image_name

    paths = [Path(p) for p in inputs]
    outs = [output_pair(output, paths)[0]] if is_image_name(output) and len(paths) == 1 else \
        outputs_in_folder([p.stem for p in paths], output, paths)
    opts = dict(position=values["position"], size=values["size"], colour=values["colour"])

    def one(job):
        p, o = job
        text_ = values["text"].replace("{name}", p.stem)
        if tem_path_for(p).exists():  # a template beside it is carried along
            write_face(o, label(read_face(p, load=True), text_, **opts))
        else:
            write_image(o, label(read_image(p), text_, **opts))

    report = run_each(one, list(zip(paths, outs)), names=[p.name for p in paths], progress=ctx.progress,
                      desc="label", warn=ctx.report)
    where = outs[0] if len(outs) == 1 else outs[0].parent if outs else output
    ctx.say(f"label: wrote {report.done} of {len(paths)} to {where}")
    report.raise_if_failed(len(paths))
    return Result([q for p, o in zip(paths, outs) for q in ((o, tem_path_for(o)) if tem_path_for(p).exists()
                                                           else (o,))])


def _label_outputs(inputs, output, values):
    out = each_outputs(inputs, output)
    return [q for p, pair in zip(inputs, zip(out[::2], out[1::2])) for q in
            (pair if tem_path_for(p).exists() else pair[:1])]


LABEL = declare(Verb(
    "label", "write text on images ({name} = the image's stem)", "each",
    Inputs("images", metavar="IMAGE", help="images or folders (a .tem beside is carried along)"),
    (Param("text", text(), help="the text; {name} is the image's stem"),
     Param("position", custom("position", _position, "WHERE"), "top", "top, bottom, top-left, top-right, "
           "bottom-left, bottom-right or X,Y (default top)"),
     Param("size", number(0.01, 100), 1.0, "text size (1 = about 4 %% of the image height)"),
     Param("colour", custom("colour", _colour, "COLOUR"), "black", "text colour", flags=("--colour", "--color"),
           aliases=("color",)),
     *common("workers", "max_pixels")),
    _run_label, _label_outputs, examples=("facetex label faces/ -o labelled/ --text '{name}' --position bottom",),
    output="image or folder", output_help="output folder, or an image for one input"))


def _run_sheet(inputs, output, values, ctx):
    from facetex.core.parallel import imap
    from facetex.figures.draw import sheet
    from facetex.io.images import read_image, write_image
    from facetex.verbs.fanout import output_pair

    paths = [Path(p) for p in inputs]
    out, _ = output_pair(output, paths)
    images = list(imap(read_image, paths))
    captions = "none" if values["captions"] == "none" else [p.stem if values["captions"] == "name" else p.name
                                                          for p in paths]
    write_image(out, sheet(images, columns=values["columns"], captions=captions, tile_height=values["tile_height"]))
    ctx.say(f"sheet: wrote {out} ({len(paths)} images)")
    return Result([out])


SHEET = declare(Verb(
    "sheet", "contact sheet: images in a grid with captions", "all", IMAGES,
    (Param("columns", optional(whole(1, 1000)), None, "default: about square", metavar="N"),
     Param("captions", choice("name", "file", "none"), "name", "each image's stem (default), file name, or none"),
     Param("tile_height", whole(8, 4000), 300, "height of each image in the sheet", metavar="PX"),
     *common("workers", "max_pixels")),
    _run_sheet, lambda inputs, output, values: [Path(output)], output="image",
    examples=("facetex sheet faces/ -o sheet.png --columns 10",), output_help="the sheet (an image)"))


# --------------------------------------------------------------------------- continua and loops

def continuum_stems(a: Path, b: Path, steps: int) -> list[str]:
    """The frames' names of a continuum from ``a`` to ``b``: ``a-b_0`` ... (zero-padded)."""
    width = len(str(steps))
    return [f"{Path(a).stem}-{Path(b).stem}_{k:0{width}d}" for k in range(steps)]


def loop_stems(n_faces: int, steps: int) -> list[str]:
    n = n_faces * (steps - 1)
    width = len(str(n))
    return [f"loop_{k:0{width}d}" for k in range(n)]


def _frame_outputs(stems, output, values) -> list[Path]:
    out = [q for s in stems for q in (Path(output) / f"{s}.png", Path(output) / f"{s}.tem")]
    return out + ([Path(values["gif"])] if values.get("gif") else [])


def _write_frames(frames, stems, inputs, output, values, ctx, desc) -> Result:
    from facetex.core.files import atomic_write_bytes, make_folder
    from facetex.io.faces import write_face
    from facetex.io.images import encode_gif
    from facetex.verbs.fanout import outputs_in_folder, run_each

    outs = outputs_in_folder(stems, output, inputs)
    report = run_each(lambda job: write_face(job[1], job[0]), list(zip(frames, outs)), names=stems,
                      progress=ctx.progress, desc=desc, warn=ctx.report)
    ctx.say(f"{desc}: wrote {report.done} of {len(frames)} to {outs[0].parent if outs else output}")
    report.raise_if_failed(len(frames))
    written = [q for o in outs for q in (o, tem_path_for(o))]
    if values["gif"]:
        gif = Path(values["gif"])
        if gif.suffix.lower() != ".gif":
            raise FacetexError("the animation's name must end in .gif", gif)
        make_folder(gif.parent if str(gif.parent) else ".")
        atomic_write_bytes(gif, encode_gif([f.image for f in frames], values["duration"]))
        ctx.say(f"{desc}: wrote {gif} ({len(frames)} frames)")
        written.append(gif)
    return Result(written)


def _morph_params() -> tuple:
    return (Param("steps", whole(2, 1000), 5, "frames per continuum (default 5)", metavar="N"),
            Param("gif", optional(path()), None, "also write an animated GIF", role="output", metavar="OUT.gif"),
            Param("duration", whole(1, 60000), 100, "GIF frame duration (default 100 ms)", metavar="MS"),
            Param("texture", switch(), True, "plain blends (no texture restoration)", role="switch",
                  inverted="--no-texture"),
            *params.texture("texture_mask", "texture_channels", "texture_passes"), *params.warp(),
            *common("layout", "workers", "max_pixels"))


def _run_continuum(inputs, output, values, ctx):
    from facetex.synthesis.morph import continuum

    if len(inputs) != 2:
        raise FacetexError(f"a continuum takes exactly two faces, got {len(inputs)}")
    a, b = face(inputs[0], values), face(inputs[1], values)
    frames = continuum(a, b, **library_values(continuum, values))
    return _write_frames(frames, continuum_stems(a.path, b.path, len(frames)), [a.path, b.path], output, values,
                         ctx, "continuum")


CONTINUUM = declare(Verb(
    "continuum", "morph sequence between two faces (shape, colour and texture)", "pair",
    Inputs("faces", minimum=2, maximum=2, metavar="FACE", names=("A", "B"),
           help="the first face (weight 0) and the second (weight 1)"),
    (Param("start", number(-10, 10), 0.0, "first weight (default 0)", flags=("--from",), metavar="T0",
           aliases=("from",)),
     Param("stop", number(-10, 10), 1.0, "last weight (default 1)", flags=("--to",), metavar="T1", aliases=("to",)),
     *_morph_params()),
    _run_continuum, lambda inputs, output, values: _frame_outputs(
        continuum_stems(inputs[0], inputs[1], values["steps"]), output, values),
    output="folder", examples=("facetex continuum a.jpg b.jpg -o morphs/ --steps 11 --gif morphs/a_b.gif",),
    output_help="folder for the frames"))


def _run_loop(inputs, output, values, ctx):
    from facetex.synthesis.morph import loop

    items = faces(inputs, dict(values, skip_bad=False), ctx)
    frames = loop(items, **library_values(loop, values))
    return _write_frames(frames, loop_stems(len(items), values["steps"]), [f.path for f in items], output, values,
                         ctx, "loop")


LOOP = declare(Verb(
    "loop", "morph around a list of faces and back to the first", "all",
    Inputs("faces", minimum=2, metavar="FACE", help="faces in order (two or more)"), _morph_params(),
    _run_loop, lambda inputs, output, values: _frame_outputs(loop_stems(len(inputs), values["steps"]), output,
                                                              values),
    output="folder", examples=("facetex loop a.jpg b.jpg c.jpg -o frames/ --steps 8 --gif loop.gif",),
    output_help="folder for the frames"))
