"""The ``facetex`` command: its subcommands generated from the verbs' declarations, and the front-end commands.

Every verb of :mod:`facetex.verbs` becomes a subcommand (``model build`` a
sub-subcommand) with its parameters as options (``texture_mode`` is
``--texture-mode``), its help and examples; ``run``, ``convert-batch``,
``edit`` and ``demo`` are the front end's own. Every user mistake ends in one
line ``facetex: error: <file or --option>: <problem>`` on standard error and
exit code 1 (2 for bad command-line syntax), never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: What the command line says after an error that a parameter would get past (the library names only the
#: parameter: ``FacetexError.hint``).
HINTS = {
    "skip_bad": "pass --skip-bad to go on without it",
    "layout": "give one with --layout FILE.json",
    "resize": "pass --resize to scale every face to the most common size",
    "keep_unlikely": "pass --keep-unlikely to keep it",
    "overwrite": "pass --overwrite to replace it",
    "max_pixels": "raise it with --max-pixels or FACETEX_MAX_PIXELS",
    "pupils": "give the pupils with --pupils X1,Y1,X2,Y2 to start there",
    "allow_outside_model": "pass --allow-outside-model to transform it anyway",
}

FRONT_END_EXAMPLES = {
    "run": ("facetex run study.toml --dry-run", "facetex run study.toml --jobs 2",
            "facetex run batchTrans.txt --webmorph --root ~/webmorph_project",
            "facetex run study.toml --scheduler tcp://10.0.0.5:8786"),
    "convert-batch": ("facetex convert-batch batchTrans.txt -o study.toml --root ~/webmorph_project",),
    "edit": ("facetex edit tems/", "facetex edit photos/*.jpg --no-browser --port 8765"),
    "demo": ("facetex demo", "facetex demo -o demo_out"),
}


# --------------------------------------------------------------------------- the parser

def _epilog(examples, description: str = "") -> str:
    text = "examples:\n" + "\n".join(f"  {e}" for e in examples)
    return text + ("\n\n" + description if description else "")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")


def add_verb(sub, verb, name: str) -> argparse.ArgumentParser:
    """The subcommand of ``verb``: its inputs, ``-o``, and an option per parameter (values kept as text: the
    verb's converters check them, and a bad one is a one-line error naming the option)."""
    p = sub.add_parser(name, aliases=list(verb.aliases), help=verb.summary, description=verb.summary,
                       epilog=_epilog(verb.examples, verb.description),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    from facetex.verbs.registry import REQUIRED

    _add_common(p)
    for prm in verb.params:
        if prm.positional:
            p.add_argument(prm.name, metavar=prm.metavar or prm.name.upper(), help=prm.help)
    inputs = verb.inputs
    if inputs.kind != "none":
        if inputs.names:  # a fixed count, each named (continuum A B)
            for i, label in enumerate(inputs.names):  # one positional each: argparse cannot show a tuple metavar
                p.add_argument(f"_input_{i}", metavar=label, help=inputs.help if i == 0 else "")
        else:
            p.add_argument("inputs", nargs="+", metavar=inputs.metavar.split()[-1] if " " not in inputs.metavar
                           else inputs.metavar, help=inputs.help)
        if inputs.kind in ("faces", "images"):  # how inputs are found, not what the verb does with them
            p.add_argument("-r", "--recursive", action="store_true",
                           help="a folder's subfolders too (default: the folder's own images only)")
    if verb.output:
        metavar = {"image": "OUT.png", "folder": "DIR", "image or folder": "OUT"}.get(verb.output,
                                                                                    f"OUT{verb.output}")
        p.add_argument("-o", "--output", required=not verb.output_optional, metavar=metavar,
                       help=verb.output_help or "where to write")
    for prm in verb.params:
        if not prm.cli or prm.positional:
            continue
        flags = [prm.flag] + [f for f in prm.flags[1:]]
        kw = dict(dest=prm.name, default=argparse.SUPPRESS, help=prm.help)
        if prm.role == "switch" or prm.convert.kind == "switch":
            p.add_argument(*flags, action="store_false" if prm.inverted else "store_true", **kw)
            continue
        if prm.repeat:
            kw["action"] = "append"
        if prm.default is REQUIRED:  # shown as required; argparse's error is the usual one-line usage error
            kw["required"] = True
        if prm.convert.choices:
            kw["choices"] = list(prm.convert.choices)
        else:
            kw["metavar"] = prm.metavar or prm.convert.metavar or prm.name.upper()
        p.add_argument(*flags, **kw)
    p.set_defaults(handler=lambda args, v=verb: run_verb(v, args), verb=verb)
    return p


def build_parser() -> argparse.ArgumentParser:
    from facetex import __version__
    from facetex.verbs import verbs

    parser = argparse.ArgumentParser(
        prog="facetex",
        description="Facial prototypes and transforms with wavelet texture (Tiddeman, Burt & Perrett 2001).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run 'facetex COMMAND --help' for a command's options and examples.")
    parser.add_argument("--version", action="version", version=f"facetex {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    groups: dict = {}
    for verb in verbs().values():
        words = verb.name.split()
        if len(words) == 1:
            add_verb(sub, verb, verb.name)
            continue
        group, name = words
        if group not in groups:
            g = sub.add_parser(group, help="statistical face model: PCA of shape, colour and wavelet-magnitude "
                               "texture", description="the statistical face model's commands")
            _add_common(g)
            groups[group] = g.add_subparsers(dest=f"{group}_command", metavar="ACTION")
            g.set_defaults(handler=lambda args, g=g: (g.print_help(), 2)[1])
        add_verb(groups[group], verb, name)
    _front_ends(sub)
    return parser


def _front_ends(sub) -> None:
    def add(name, help_):
        p = sub.add_parser(name, help=help_, description=help_, epilog=_epilog(FRONT_END_EXAMPLES[name]),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        _add_common(p)
        return p

    p = add("run", "run a job file: a whole study in one go, resumable and parallel")
    p.add_argument("job", metavar="JOB", help="a job file (.toml), or a WebMorph batch file with --webmorph")
    p.add_argument("-o", "--output", default=None, metavar="DIR", help="output root (default: the job's [job] output)")
    p.add_argument("--dry-run", action="store_true", help="check the job and print the plan; run nothing")
    p.add_argument("--jobs", default=None, metavar="N", help="items at once (default: all CPUs)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the items on a Dask distributed cluster")
    p.add_argument("--webmorph", action="store_true", help="JOB is a WebMorph batch file (average, transform, edit)")
    p.add_argument("--root", metavar="DIR", help="with --webmorph: the folder that WebMorph's /paths start from")
    p.add_argument("--max-pixels", dest="max_pixels", default=None, metavar="N",
                   help="refuse images larger than N pixels (default 80 million, or $FACETEX_MAX_PIXELS)")
    p.set_defaults(handler=cmd_run)

    p = add("convert-batch", "turn a WebMorph batch file into the equivalent facetex job file")
    p.add_argument("batch", metavar="BATCH.txt")
    p.add_argument("-o", "--output", required=True, metavar="JOB.toml")
    p.add_argument("--root", metavar="DIR", help="the folder that WebMorph's /paths start from (default: beside it)")
    p.set_defaults(handler=cmd_convert_batch)

    p = add("edit", "check and correct delineations in the browser (local, offline)")
    p.add_argument("inputs", nargs="+", metavar="IMAGE-OR-FOLDER", help="delineated images, or folders of them")
    p.add_argument("--layout", default=None, metavar="LAYOUT", help="template layout (default: by point count)")
    p.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: any free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL without opening a browser")
    p.set_defaults(handler=cmd_edit)

    p = add("demo", "run a prototype-and-transform demo on data shipped with facetex")
    p.add_argument("-o", "--output", default="facetex_demo", metavar="DIR", help="output folder (default ./facetex_demo)")
    p.set_defaults(handler=cmd_demo)


# --------------------------------------------------------------------------- running

def context(args, verb=None, **changes):
    """The run context of a command: its settings (``--workers``, ``--max-pixels``), progress bars on a
    terminal, its report lines unless ``-q``."""
    from facetex.core.context import Context, Settings

    settings = {}
    for name in ("workers", "max_pixels"):
        value = getattr(args, name, None)
        if value is not None:
            from facetex.verbs.registry import optional, whole

            settings[name] = optional(whole(1))(value, name)
    quiet = bool(getattr(args, "quiet", False))
    return Context(Settings.from_environment().with_(**settings), progress=not quiet, quiet=quiet,
                   describe=lambda exc: render(exc, verb), **changes)


def run_verb(verb, args) -> int:
    """A verb from its parsed command line: the values converted (errors name the option), folders of inputs
    expanded, run in the command's context."""
    from facetex.io.faces import expand_inputs

    given = {p.name: getattr(args, p.name) for p in verb.params if hasattr(args, p.name) and not p.setting}
    values = verb.values(given)
    ctx = context(args, verb)
    with ctx.active():
        raw = getattr(args, "inputs", None)
        if raw is None:
            raw = [getattr(args, f"_input_{i}") for i in range(len(verb.inputs.names))]
        out = getattr(args, "output", None)
        found = dict(recursive=getattr(args, "recursive", False), skip=[out] if out else [])
        if verb.inputs.kind == "faces":
            # folders expanded; a face named twice is the verb's to judge (once with a warning, or counted)
            inputs = expand_inputs(raw, with_template=True, warn=ctx.report, repeats="count", **found)
        elif verb.inputs.kind == "images":
            inputs = expand_inputs(raw, warn=ctx.report, **found)
        else:
            inputs = []
        verb.run(inputs, getattr(args, "output", None), values, ctx)
    return 0


def render(exc, verb=None) -> str:
    """The one line of a :class:`FacetexError`: a parameter shown as its flag, a hint as what to pass."""
    text = str(exc)
    if exc.param and exc.path is None:
        flag = "--" + exc.param.replace("_", "-")
        if verb is not None:
            try:
                flag = verb.param(exc.param).flag
            except KeyError:
                pass
        text = f"{flag}: {exc.reason}"
    if exc.hint in HINTS:
        text += f" ({HINTS[exc.hint]})"
    return text


def cmd_run(args) -> int:
    from facetex.core.errors import FacetexError
    from facetex.jobs.plan import load_job, read_toml
    from facetex.jobs.runner import REPORT, run_plan
    from facetex.verbs.registry import optional, whole

    jobs = optional(whole(1, 1024))(args.jobs, "jobs")
    path = Path(args.job)
    ctx = context(args)
    with ctx.active():
        if args.webmorph:
            from facetex.jobs.webmorph import batch_to_job

            data = batch_to_job(path, args.root)
        else:
            data = read_toml(path)
        plan = load_job(path, data, root=args.output)
        if args.dry_run:
            for line in plan.describe():
                print(line)
            return 0
        summary = run_plan(plan, jobs=jobs, scheduler=args.scheduler, progress=not args.quiet, context=ctx)
    ctx.say(f"{summary.line()}; report: {plan.root / REPORT}")
    if summary.interrupted:
        raise KeyboardInterrupt
    if summary.failed:
        raise FacetexError(f"{len(summary.failed)} item{'s' * (len(summary.failed) != 1)} failed "
                           f"(see {plan.root / REPORT})")
    return 0


def cmd_convert_batch(args) -> int:
    from facetex.core.errors import FacetexError
    from facetex.core.files import atomic_write_bytes
    from facetex.jobs.webmorph import batch_to_job, job_toml

    path, out = Path(args.batch), Path(args.output)
    if out.suffix != ".toml":
        raise FacetexError("the job file's name must end in .toml", out)
    job = batch_to_job(path, args.root)
    atomic_write_bytes(out, job_toml(job).encode("utf-8"))
    if not args.quiet:
        print(f"wrote {out} ({len(job['step'])} steps)")
    return 0


def cmd_edit(args) -> int:
    import time as _time

    from facetex.editor.server import serve

    server = serve(args.inputs, layout=args.layout, port=args.port, open_browser=not args.no_browser, warn=_warn)
    print(f"facetex edit: {len(server.faces)} faces at {server.url}", flush=True)
    print("(only this machine can connect; Ctrl+C to stop)", flush=True)
    try:
        while True:
            _time.sleep(3600)
    except KeyboardInterrupt:
        server.shutdown()
        print("facetex edit: stopped")
    return 0


def cmd_demo(args) -> int:
    from facetex.cli.demo import run_demo
    from facetex.core.files import make_folder

    out = make_folder(args.output)
    with context(args).active():
        for line in run_demo(out):
            if not args.quiet:
                print(line)
    return 0


def _warn(line: str) -> None:
    print(f"facetex: {line}", file=sys.stderr)


def _reuse_freed_memory() -> None:
    """Let glibc keep freed large blocks for reuse instead of returning them to the system at once.

    facetex allocates and frees many same-sized images (22 MB each at 1350 px). By default glibc maps
    each fresh from the system and the kernel zero-fills it page by page: half of a 23-face average's
    system time (0.29 -> 0.14 s; whole command 0.98 -> 0.80 s). Elsewhere (not glibc) this does nothing.
    Called by :func:`main` (a process's entry), never at import.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 256 << 20)  # M_MMAP_THRESHOLD: blocks below 256 MB come from the reusable heap
        libc.mallopt(-1, 256 << 20)  # M_TRIM_THRESHOLD: keep up to 256 MB of freed heap for reuse
    except (OSError, AttributeError):
        pass


def main(argv: list[str] | None = None) -> int:
    """The ``facetex`` command; returns its exit code."""
    from facetex.core.errors import FacetexError

    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    _reuse_freed_memory()
    verb = getattr(args, "verb", None)
    try:
        return int(handler(args) or 0)
    except FacetexError as exc:
        print(f"facetex: error: {render(exc, verb)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader stopped (| head): what it did not read is nobody's error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 141
    except OSError as exc:  # the last line of defence: any file-system error is one line, never a traceback
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"facetex: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("facetex: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("facetex: error: out of memory (images too large? try fewer --workers)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
