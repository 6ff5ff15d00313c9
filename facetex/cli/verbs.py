"""The stimulus verbs on the command line: one subcommand per verb, same names as the API.

Every verb takes FACE... (images with their .tem beside, or folders of them)
and ``-o OUT``: a folder, which receives ``OUT/<stem>.png`` and its ``.tem``
for each face, or, for a single face, an image name. Faces run on all cores
with a progress bar; a face that fails is reported and the rest go on.
"""

from __future__ import annotations

from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.types.options import TextureOptions, WarpOptions, add_arguments, from_arguments

EXAMPLES = {
    "mirror": "facetex mirror faces/ -o mirrored/",
    "symmetrise": "facetex symmetrise faces/ -o sym/                 # shape and colour\n"
                  "  facetex symmetrise faces/ -o sym_shape/ --colour 0    # shape only\n"
                  "  facetex symmetrise me.jpg -o me_asym.png --shape -1 --colour -1",
    "continuum": "facetex continuum a.jpg b.jpg -o morphs/ --steps 11 --gif morphs/a_b.gif",
    "loop": "facetex loop a.jpg b.jpg c.jpg -o frames/ --steps 8 --gif loop.gif",
    "caricature": "facetex caricature faces/ --norm average.png -o caric/ --amount 0.5\n"
                  "  facetex caricature me.jpg --norm average.png -o me_anti.png --amount -0.5",
    "mask": "facetex mask faces/ -o masked/ --regions face,neck,ears --fill white\n"
            "  facetex mask faces/ -o cutout/ --regions face --fill transparent --feather 10\n"
            "  facetex mask me.jpg -o me_eyes.png --outline 2,3,4,5,6,7,8,9 --fill patch",
    "align": "facetex align faces/ -o aligned/                        # pupils onto the set's mean\n"
             "  facetex align faces/ -o aligned/ --to 400,500,600,500 --size 1000,1200\n"
             "  facetex align faces/ -o aligned/ --reference average.png\n"
             "  facetex align faces/ -o aligned/ --procrustes",
    "crop": "facetex crop faces/ -o cropped/ --box 200,150,950,1100",
    "pad": "facetex pad faces/ -o padded/ --all 50 --fill black",
    "resize": "facetex resize faces/ -o small/ --scale 0.5\n  facetex resize faces/ -o w600/ --width 600",
    "rotate": "facetex rotate faces/ -o turned/ --degrees 10 --about face",
    "draw": "facetex draw faces/ -o overlays/ --indices",
    "label": "facetex label faces/ -o labelled/ --text '{name}' --position bottom",
    "sheet": "facetex sheet faces/ -o sheet.png --columns 10",
}


# --------------------------------------------------------------------------- parsing helpers

def numbers(text: str, count: int | tuple[int, ...], what: str, type_=float) -> list:
    """``"1,2,3"`` as a list of ``count`` numbers, or :class:`FacetexError` naming the option."""
    counts = (count,) if isinstance(count, int) else count
    try:
        vals = [type_(v) for v in str(text).replace(" ", "").split(",") if v != ""]
    except ValueError:
        vals = []
    if len(vals) not in counts:
        raise FacetexError(f"{what} takes {' or '.join(map(str, counts))} comma-separated numbers, got {text!r}")
    return vals


def _outlines(text: str | None) -> list[list[int]]:
    if not text:
        return []
    return [numbers(part, tuple(range(3, 10000)), "--outline", int) for part in text.split(";") if part.strip()]


# --------------------------------------------------------------------------- running a verb

def _run(args, make, desc: str, faces=None) -> int:
    """Read the FACEs (unless given), apply ``make(face) -> Face`` to each, write the results; report."""
    from facetex.io.faces import read_faces
    from facetex.io.faces import write_face

    if faces is None:
        faces = read_faces(args.faces, skip_bad=args.skip_bad, layout=args.layout)
    outs = _outputs(args, faces)

    def one(job):
        face, out = job
        write_face(out, make(face))

    _finish(args, one, list(zip(faces, outs)), [str(f.path) for f in faces], desc, outs)
    return 0


def _outputs(args, faces, stems=None) -> list[Path]:
    from facetex.io.faces import IMAGE_SUFFIXES
    from facetex.verbs.fanout import output_pair, outputs_in_folder

    inputs = [f.path for f in faces if f.path is not None] + list(getattr(args, "_extra_inputs", []))
    out = Path(args.output)
    stems = stems if stems is not None else [f.name for f in faces]
    if out.suffix.lower() in IMAGE_SUFFIXES:
        if len(stems) != 1:
            raise FacetexError(f"{len(stems)} results need an output folder, not an image name", out)
        return [output_pair(out, inputs)[0]]
    return outputs_in_folder(stems, out, inputs)


def _finish(args, fn, jobs, names, desc, outs) -> None:
    from facetex.verbs.fanout import run_each

    report = run_each(fn, jobs, names=names, workers=args.workers, progress=True, desc=desc)
    where = outs[0] if len(outs) == 1 else outs[0].parent if outs else args.output
    if not args.quiet:
        print(f"{desc}: wrote {report.done} of {len(jobs)} to {where}")
    report.raise_if_failed(len(jobs))


def _texture(args) -> TextureOptions:
    return from_arguments(TextureOptions, args)


def _warp(args) -> WarpOptions:
    return from_arguments(WarpOptions, args)


def cmd_mirror(args) -> int:
    from facetex.synthesis.mirror import mirror

    return _run(args, mirror, "mirror")


def cmd_symmetrise(args) -> int:
    from facetex.synthesis.mirror import symmetrise

    topt, wopt = _texture(args), _warp(args)
    return _run(args, lambda f: symmetrise(f, args.shape, args.colour, texture=args.texture, texture_options=topt,
                                           warp_options=wopt), "symmetrise")


def _write_frames(args, frames, stems, desc) -> None:
    from facetex.io.faces import write_face
    from facetex.core.files import atomic_write_bytes
    from facetex.io.images import encode_gif

    outs = _outputs(args, frames, stems) if args.output else []
    _finish(args, lambda job: write_face(job[1], job[0]), list(zip(frames, outs)), stems, desc, outs)
    if args.gif:
        gif = Path(args.gif)
        if gif.suffix.lower() != ".gif":
            raise FacetexError("the animation's name must end in .gif", gif)
        from facetex.core.files import make_folder

        make_folder(gif.parent if str(gif.parent) else ".")
        atomic_write_bytes(gif, encode_gif([f.image for f in frames], args.duration))
        if not args.quiet:
            print(f"{desc}: wrote {gif} ({len(frames)} frames)")


def _morph_options(args) -> dict:
    return {"texture": not args.no_texture, "texture_options": _texture(args), "warp_options": _warp(args)}


def cmd_continuum(args) -> int:
    from facetex.io.faces import read_face
    from facetex.synthesis.morph import continuum

    a, b = (read_face(p, layout=args.layout) for p in (args.first, args.second))
    args._extra_inputs = [a.path, b.path]
    frames = continuum(a, b, args.steps, args.start, args.stop, **_morph_options(args))
    stems = [f"{a.name}-{b.name}_{k:0{len(str(len(frames)))}d}" for k in range(len(frames))]
    _write_frames(args, frames, stems, "continuum")
    return 0


def cmd_loop(args) -> int:
    from facetex.io.faces import read_faces
    from facetex.synthesis.morph import loop

    faces = read_faces(args.faces, layout=args.layout)
    args._extra_inputs = [f.path for f in faces]
    frames = loop(faces, args.steps, **_morph_options(args))
    stems = [f"loop_{k:0{len(str(len(frames)))}d}" for k in range(len(frames))]
    _write_frames(args, frames, stems, "loop")
    return 0


def cmd_caricature(args) -> int:
    from facetex.io.faces import read_face
    from facetex.synthesis.morph import caricature

    norm = read_face(args.norm, layout=args.layout, load=True)  # decoded once for every face
    args._extra_inputs = [norm.path]
    topt, wopt = _texture(args), _warp(args)
    return _run(args, lambda f: caricature(f, norm, args.amount, shape=args.shape, colour=args.colour,
                                           texture=args.texture, texture_options=topt, warp_options=wopt,
                                           regions=not args.no_regions), "caricature")


def cmd_mask(args) -> int:
    from facetex.geometry.fill import parse_fill
    from facetex.geometry.masks import mask

    regions = [r for r in args.regions.split(",") if r] if args.regions else []
    outlines = _outlines(args.outline)
    fill = parse_fill(args.fill)
    if fill == "transparent" and Path(args.output).suffix.lower() not in ("", ".png", ".tif", ".tiff"):
        raise FacetexError("a transparent fill needs a .png or .tif output", args.output)
    return _run(args, lambda f: mask(f, regions, fill=fill, outlines=outlines, feather=args.feather,
                                     expand=args.expand, reverse=args.reverse, smooth=not args.no_smooth), "mask")


def _size_arg(text):
    if text is None:
        return None
    w, h = numbers(text, 2, "--size", int)
    return h, w


def cmd_align(args) -> int:
    from facetex.io.faces import read_faces
    from facetex.io.faces import read_face
    from facetex.geometry.fill import parse_fill
    from facetex.geometry.affine import align, set_aligner

    fill = parse_fill(args.fill)
    size = _size_arg(args.size)
    points = numbers(args.points, (1, 2), "--points", int) if args.points else None
    chosen = sum(x is not None and x is not False for x in (args.to, args.reference, args.procrustes or None))
    if chosen > 1:
        raise FacetexError("give at most one of --to, --reference and --procrustes")
    faces = read_faces(args.faces, skip_bad=args.skip_bad, layout=args.layout)
    if args.to or args.reference:
        ref = read_face(args.reference, layout=args.layout) if args.reference else None
        to = None
        if args.to:
            v = numbers(args.to, (2, 4), "--to")
            to = [v[i:i + 2] for i in range(0, len(v), 2)]
        if ref is not None:
            args._extra_inputs = [ref.path]
        return _run(args, lambda f: align(f, to=to, points=points, reference=ref, size=size, fill=fill), "align",
                    faces)
    # The whole set aligned together: the targets come from every face's template.
    aligner = set_aligner(faces, method="procrustes" if args.procrustes else "two-point", size=size, fill=fill)
    return _run(args, aligner, "align", faces)


def cmd_crop(args) -> int:
    from facetex.geometry.fill import parse_fill
    from facetex.geometry.affine import crop

    x, y, w, h = numbers(args.box, 4, "--box", int)
    fill = parse_fill(args.fill)
    return _run(args, lambda f: crop(f, x, y, w, h, fill), "crop")


def cmd_pad(args) -> int:
    from facetex.geometry.fill import parse_fill
    from facetex.geometry.affine import pad

    fill = parse_fill(args.fill)
    a = args.all or 0
    sides = [a if v is None else v for v in (args.top, args.right, args.bottom, args.left)]
    return _run(args, lambda f: pad(f, *sides, fill=fill), "pad")


def cmd_resize(args) -> int:
    from facetex.geometry.affine import resize

    if sum(v is not None for v in (args.scale, args.width, args.height)) == 0:
        raise FacetexError("resize needs --scale, --width or --height")
    scale = None
    if args.scale is not None:
        v = numbers(args.scale, (1, 2), "--scale")
        scale = v[0] if len(v) == 1 else tuple(v)
    return _run(args, lambda f: resize(f, scale, args.width, args.height), "resize")


def cmd_rotate(args) -> int:
    from facetex.geometry.fill import parse_fill
    from facetex.geometry.affine import rotate

    about = None if args.about == "image" else "face" if args.about == "face" else numbers(args.about, 2, "--about")
    fill = parse_fill(args.fill)
    return _run(args, lambda f: rotate(f, args.degrees, about, args.expand, fill), "rotate")


def cmd_draw(args) -> int:
    from facetex.figures.draw import draw_template

    return _run(args, lambda f: f.evolve(image=draw_template(f.pixels(), f.template, lines=not args.no_lines,
                                                               points=not args.no_points, indices=args.indices)),
                "draw")


def _images(args):
    """The input image paths of verbs that need no template (folders expanded)."""
    from facetex.io.faces import expand_inputs

    return expand_inputs(args.images)


def cmd_label(args) -> int:
    from facetex.verbs.fanout import outputs_in_folder, output_pair
    from facetex.io.faces import IMAGE_SUFFIXES
    from facetex.io.faces import read_face, write_face
    from facetex.figures.draw import label_image
    from facetex.io.images import read_image, write_image
    from facetex.io.tem import tem_path_for

    paths = _images(args)
    colour = _colour(args.colour)
    position = args.position if args.position in _positions() else numbers(args.position, 2, "--position")
    out = Path(args.output)
    outs = [output_pair(out, paths)[0]] if out.suffix.lower() in IMAGE_SUFFIXES and len(paths) == 1 else \
        outputs_in_folder([p.stem for p in paths], out, paths)

    def one(job):
        p, o = job
        text = args.text.replace("{name}", p.stem)
        if tem_path_for(p).exists():
            face = read_face(p, load=True)
            write_face(o, face.evolve(image=label_image(face.image, text, position=position, size=args.size,
                                                        colour=colour)))
        else:
            write_image(o, label_image(read_image(p), text, position=position, size=args.size, colour=colour))

    _finish(args, one, list(zip(paths, outs)), [p.name for p in paths], "label", outs)
    return 0


def _positions():
    from facetex.figures.draw import POSITIONS

    return POSITIONS


def _colour(text):
    from facetex.geometry.fill import parse_fill

    c = parse_fill(text)
    if isinstance(c, str):
        raise FacetexError(f"{text!r} is not a colour")
    return c


def cmd_sheet(args) -> int:
    from facetex.verbs.fanout import output_pair
    from facetex.figures.draw import contact_sheet
    from facetex.io.images import read_image, write_image
    from facetex.core.parallel import imap

    paths = _images(args)
    out, _ = output_pair(args.output, paths)
    images = list(imap(read_image, paths, args.workers))
    captions = None if args.captions == "none" else [p.stem if args.captions == "name" else p.name for p in paths]
    write_image(out, contact_sheet(images, captions, columns=args.columns, tile_height=args.tile_height))
    if not args.quiet:
        print(f"sheet: wrote {out} ({len(paths)} images)")
    return 0


# --------------------------------------------------------------------------- parser

def _faces_in(p, layout: bool = True) -> None:
    p.add_argument("faces", nargs="+", metavar="FACE", help="face images (each with its .tem beside it) or folders")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="output folder (OUT/<stem>.png + .tem per face), or an image name for one face")
    _common(p, layout)


def _common(p, layout: bool = True) -> None:
    if layout:
        p.add_argument("--layout", metavar="LAYOUT", default=None,
                       help="template layout: frl_189, frl_179 or a layout .json (default: by point count)")
    p.add_argument("--skip-bad", action="store_true", help="leave out unusable faces (reported) instead of stopping")
    p.add_argument("--workers", type=int, default=None, help="threads (default: all CPUs)")


def _fill(p, default="white") -> None:
    p.add_argument("--fill", default=default, metavar="COLOUR",
                   help=f"for new pixels: white, black, grey, #rrggbb, rgb(r,g,b), transparent or patch "
                        f"(default {default})")


def _texture_options(p, mode: bool = False) -> None:
    add_arguments(p, TextureOptions, None if mode else ("mask", "channels", "passes"),
                  aliases={"channels": ["--channels"]})
    add_arguments(p, WarpOptions)


def add_verbs(add) -> None:
    """Register the verb subcommands; ``add(name, help)`` returns a new subparser."""
    p = add("mirror", "mirror faces left-right, relabelling the points by the layout's pairs")
    _faces_in(p)
    p.set_defaults(func=cmd_mirror)

    for name in ("symmetrise", "symmetrize"):
        p = add(name, "make faces symmetric in shape and/or colour (1 = symmetric, -1 = anti-symmetric)")
        _faces_in(p)
        p.add_argument("--shape", type=float, default=1.0, metavar="S", help="shape amount (default 1)")
        p.add_argument("--colour", "--color", type=float, default=1.0, metavar="C", help="colour amount (default 1)")
        p.add_argument("--texture", action="store_true",
                       help="restore the fine texture that averaging with the mirror image blurs")
        _texture_options(p)
        p.set_defaults(func=cmd_symmetrise)

    def morph_opts(p):
        p.add_argument("--steps", type=int, default=5, metavar="N", help="frames per continuum (default 5)")
        p.add_argument("--gif", metavar="OUT.gif", help="also write an animated GIF")
        p.add_argument("--duration", type=int, default=100, metavar="MS", help="GIF frame duration (default 100 ms)")
        p.add_argument("--no-texture", action="store_true", help="plain blends (no texture restoration)")
        _texture_options(p)
        _common(p)

    p = add("continuum", "morph sequence between two faces (shape, colour and texture)")
    p.add_argument("first", metavar="A", help="first face (weight 0)")
    p.add_argument("second", metavar="B", help="second face (weight 1)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the frames")
    p.add_argument("--from", dest="start", type=float, default=0.0, metavar="T0", help="first weight (default 0)")
    p.add_argument("--to", dest="stop", type=float, default=1.0, metavar="T1", help="last weight (default 1)")
    morph_opts(p)
    p.set_defaults(func=cmd_continuum)

    p = add("loop", "morph around a list of faces and back to the first")
    p.add_argument("faces", nargs="+", metavar="FACE", help="faces in order (two or more)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the frames")
    morph_opts(p)
    p.set_defaults(func=cmd_loop)

    p = add("caricature", "exaggerate (or, negative, reduce) how faces differ from a norm face")
    _faces_in(p)
    p.add_argument("--norm", required=True, metavar="NORM", help="the norm: usually a prototype (.tem beside it)")
    p.add_argument("--amount", type=float, default=0.5, metavar="K",
                   help="how far: 0.5 = half the face's difference again (default), -1 = the norm")
    for part in ("shape", "colour", "texture"):
        p.add_argument(f"--{part}", type=float, default=None, metavar="K", help=f"{part} amount (default --amount)")
    p.add_argument("--no-regions", action="store_true",
                   help="beyond the face proper, change every pixel, not skin by skin's difference and hair by hair's")
    _texture_options(p, mode=True)
    p.set_defaults(func=cmd_caricature)

    p = add("mask", "keep named regions of the face (face, neck, ears...) and fill the rest")
    _faces_in(p)
    p.add_argument("--regions", default="face,neck,ears", metavar="NAMES",
                   help="the layout's masks, comma-separated (default face,neck,ears; frl layouts also have "
                        "head, eyes, brows, lips, teeth); empty with --outline")
    p.add_argument("--outline", metavar="I,J,K;...", help="custom closed outlines through these points")
    _fill(p)
    p.add_argument("--feather", type=float, default=0.0, metavar="PX", help="soft edge width (default 0: hard)")
    p.add_argument("--expand", type=float, default=0.0, metavar="PX", help="grow (negative: shrink) the region")
    p.add_argument("--reverse", action="store_true", help="fill the regions instead of the rest")
    p.add_argument("--no-smooth", action="store_true", help="straight lines between points (default: smooth curves)")
    p.set_defaults(func=cmd_mask)

    p = add("align", "align faces: pupils (or chosen points) onto given pixels, a reference, or each other")
    _faces_in(p)
    p.add_argument("--to", metavar="X1,Y1[,X2,Y2]", help="target pixel(s) for the point(s)")
    p.add_argument("--points", metavar="I[,J]", help="point indices to move (default: the layout's pupils)")
    p.add_argument("--reference", metavar="REF", help="a face (.tem beside it) whose points give the targets")
    p.add_argument("--procrustes", action="store_true", help="all points, least squares onto the set's mean")
    p.add_argument("--size", metavar="W,H", help="output size (default: the reference's or the input's)")
    _fill(p)
    p.set_defaults(func=cmd_align)

    p = add("crop", "cut a window out of faces (template follows)")
    _faces_in(p)
    p.add_argument("--box", required=True, metavar="X,Y,W,H", help="top-left pixel and size of the window")
    _fill(p)
    p.set_defaults(func=cmd_crop)

    p = add("pad", "add (or, negative, remove) pixels on each side")
    _faces_in(p)
    for side in ("top", "right", "bottom", "left"):
        p.add_argument(f"--{side}", type=int, default=None, metavar="PX")
    p.add_argument("--all", type=int, default=None, metavar="PX", help="every side not given on its own")
    _fill(p)
    p.set_defaults(func=cmd_pad)

    p = add("resize", "scale faces (template follows)")
    _faces_in(p)
    p.add_argument("--scale", metavar="S[,SY]", help="one factor, or separate x and y factors")
    p.add_argument("--width", type=int, metavar="PX", help="width (height keeps the aspect unless given)")
    p.add_argument("--height", type=int, metavar="PX")
    p.set_defaults(func=cmd_resize)

    p = add("rotate", "rotate faces (template follows); positive = counter-clockwise")
    _faces_in(p)
    p.add_argument("--degrees", type=float, required=True, metavar="D")
    p.add_argument("--about", default="image", metavar="image|face|X,Y", help="centre of rotation (default image)")
    p.add_argument("--expand", action="store_true", help="grow the canvas so no corner is cut off")
    _fill(p)
    p.set_defaults(func=cmd_rotate)

    p = add("draw", "draw the template (lines, points, numbers) over faces")
    _faces_in(p)
    p.add_argument("--no-lines", action="store_true")
    p.add_argument("--no-points", action="store_true")
    p.add_argument("--indices", action="store_true", help="write each point's number")
    p.set_defaults(func=cmd_draw)

    p = add("label", "write text on images ({name} = the image's stem)")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="images or folders (a .tem beside is carried along)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder, or an image for one input")
    p.add_argument("--text", required=True)
    p.add_argument("--position", default="top", metavar="WHERE",
                   help="top, bottom, top-left, top-right, bottom-left, bottom-right or X,Y (default top)")
    p.add_argument("--size", type=float, default=1.0, help="text size (1 = about 4 %% of the image height)")
    p.add_argument("--colour", "--color", default="black", metavar="COLOUR")
    _common(p, layout=False)
    p.set_defaults(func=cmd_label)

    p = add("sheet", "contact sheet: images in a grid with captions")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="images or folders")
    p.add_argument("-o", "--output", required=True, metavar="SHEET.png")
    p.add_argument("--columns", type=int, default=None, metavar="N", help="default: about square")
    p.add_argument("--captions", choices=["name", "file", "none"], default="name")
    p.add_argument("--tile-height", type=int, default=300, metavar="PX")
    _common(p, layout=False)
    p.set_defaults(func=cmd_sheet)
