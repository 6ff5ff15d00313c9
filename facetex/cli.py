"""The ``facetex`` command: parse the arguments, call the Python API, report.

Every user mistake ends in one line ``facetex: error: <file>: <problem>`` on
stderr and a non-zero exit code (1; 2 for bad command-line syntax), never a
traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import FacetexError

EXAMPLES = {
    "average": """examples:
  facetex average faces/*.jpg -o young.png
  facetex average faces/*.jpg -o young.png --align two-point
  facetex average --texture faces/*.jpg -o young_textured.png

Each FACE is an image with its template beside it (same stem, .tem).
Writes OUT.png and OUT.tem.""",
    "transform": """examples:
  facetex transform me.jpg -o me_older.png --from young.png --to old.png
  facetex transform me.jpg -o me_older_shape.png --from young.png --to old.png --colour 0
  facetex transform me.jpg -o me_caricature.png --from young.png --to old.png --shape 2 --colour 2

Amounts: 0 = none, 1 = the full prototype difference, 2 = caricature, -1 = reverse.
Writes OUT.png and OUT.tem.""",
    "demo": """examples:
  facetex demo
  facetex demo -o demo_out

Needs no data: uses the prototypes shipped with facetex.""",
}


def _faces_from_args(paths: list[str], skip_bad: bool):
    """Read every FACE's template (pixels stay on disk); one line per bad face."""
    from .face import read_face

    faces, bad = [], []
    for p in paths:
        try:
            faces.append(read_face(p))
        except FacetexError as exc:
            bad.append(str(exc))
    for msg in bad:
        print(f"facetex: {'skipped' if skip_bad else 'error'}: {msg}", file=sys.stderr)
    if bad and not skip_bad:
        raise FacetexError(f"{len(bad)} of {len(paths)} faces are unusable (pass --skip-bad to average the rest)")
    return faces


def _output_paths(out: str, inputs: list[Path]) -> tuple[Path, Path]:
    """OUT.png and OUT.tem; refuse to overwrite an input; create the folder."""
    from .template import tem_path_for

    img = Path(out)
    if img.suffix.lower() not in {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"}:
        raise FacetexError("output must be an image file name (.png, .jpg, .tif or .bmp)", img)
    tem = tem_path_for(img)
    protected = {p.resolve() for i in inputs for p in (i, tem_path_for(i))}
    for o in (img, tem):
        if o.resolve() in protected:
            raise FacetexError("output would overwrite an input file", o)
    img.parent.mkdir(parents=True, exist_ok=True)
    return img, tem


def _save(face, img_path: Path, tem_path: Path) -> None:
    from .face import write_face

    write_face(img_path, face)


# --------------------------------------------------------------------------- commands

def cmd_average(args) -> int:
    from .prototype import average

    faces = _faces_from_args(args.faces, args.skip_bad)
    out_img, out_tem = _output_paths(args.output, [Path(f) for f in args.faces])
    t0 = time.perf_counter()
    proto = average(faces, align=args.align, resize=args.resize, densify_lines=args.densify,
                    workers=args.workers, progress=True)
    _save(proto, out_img, out_tem)
    _report(args, f"averaged {len(faces)} faces into {out_img} (+ {out_tem.name}) in {time.perf_counter() - t0:.2f} s")
    return 0


def cmd_transform(args) -> int:
    from .face import read_face
    from .transform import transform

    subject, src, dst = (read_face(p) for p in (args.subject, args.source, args.destination))
    out_img, out_tem = _output_paths(args.output, [Path(args.subject), Path(args.source), Path(args.destination)])
    t0 = time.perf_counter()
    result = transform(subject, src, dst, shape=args.shape, colour=args.colour, densify_lines=args.densify)
    _save(result, out_img, out_tem)
    _report(args, f"wrote {out_img} (+ {out_tem.name}) in {time.perf_counter() - t0:.2f} s")
    return 0


def cmd_demo(args) -> int:
    from .demo import run_demo

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    for line in run_demo(out):
        _report(args, line)
    return 0


def _report(args, line: str) -> None:
    if not getattr(args, "quiet", False):
        print(line)


# --------------------------------------------------------------------------- parser

def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="facetex",
        description="Facial prototypes and transforms with wavelet texture (Tiddeman, Burt & Perrett 2001).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run 'facetex COMMAND --help' for a command's options and examples.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(name, help_):
        p = sub.add_parser(name, help=help_, description=help_, epilog=EXAMPLES.get(name),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        _add_common(p)
        return p

    p = add("average", "build a prototype (average) of delineated faces")
    p.add_argument("faces", nargs="+", metavar="FACE", help="face images, each with its .tem beside it")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png", help="output image; OUT.tem is written beside it")
    p.add_argument("--align", choices=["procrustes", "two-point", "none"], default="procrustes",
                   help="shape alignment before averaging (default: procrustes; two-point = pupils, points 0 and 1)")
    p.add_argument("--resize", action="store_true",
                   help="scale faces of another size to the most common size (default: refuse mixed sizes)")
    p.add_argument("--skip-bad", action="store_true", help="leave out unusable faces (reported) instead of stopping")
    p.add_argument("--densify", type=int, default=0, metavar="K",
                   help="extra warp correspondences per template-line segment (default 0)")
    p.add_argument("--workers", type=int, default=None, help="threads (default: all CPUs)")
    p.set_defaults(func=cmd_average)

    p = add("transform", "transform a face by the difference between two prototypes")
    p.add_argument("subject", metavar="SUBJECT", help="face image with its .tem beside it")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png", help="output image; OUT.tem is written beside it")
    p.add_argument("--from", dest="source", required=True, metavar="SRC", help="source prototype image (.tem beside it)")
    p.add_argument("--to", dest="destination", required=True, metavar="DST", help="destination prototype image (.tem beside it)")
    p.add_argument("--shape", type=float, default=1.0, metavar="A", help="shape amount (default 1)")
    p.add_argument("--colour", "--color", type=float, default=1.0, metavar="B", help="colour amount (default 1)")
    p.add_argument("--densify", type=int, default=0, metavar="K",
                   help="extra warp correspondences per template-line segment (default 0)")
    p.set_defaults(func=cmd_transform)

    p = add("demo", "run a prototype-and-transform demo on data shipped with facetex")
    p.add_argument("-o", "--output", default="facetex_demo", metavar="DIR", help="output folder (default ./facetex_demo)")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except FacetexError as exc:
        print(f"facetex: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("facetex: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("facetex: error: out of memory (images too large? try fewer --workers)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
