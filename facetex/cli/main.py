"""The ``facetex`` command: parse the arguments, call the Python API, report.

Every user mistake ends in one line ``facetex: error: <file>: <problem>`` on
stderr and a non-zero exit code (1; 2 for bad command-line syntax), never a
traceback.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import threading
import time
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.types.options import TextureOptions, WarpOptions, add_arguments, check_amount, from_arguments

EXAMPLES = {
    "average": """examples:
  facetex average faces/*.jpg -o young.png
  facetex average faces/*.jpg -o young.png --align two-point
  facetex average --texture faces/*.jpg -o young_textured.png
  facetex average --texture --texture-mask none faces/*.jpg -o young_textured_everywhere.png

Each FACE is an image with its template beside it (same stem, .tem), or a
folder of them. Writes OUT.png and OUT.tem.""",
    "transform": """examples:
  facetex transform me.jpg -o me_older.png --from young.png --to old.png
  facetex transform me.jpg -o me_older_shape.png --from young.png --to old.png --colour 0
  facetex transform me.jpg -o me_caricature.png --from young.png --to old.png --shape 2 --colour 2
  facetex transform me.jpg -o me_no_texture.png --from young.png --to old.png --texture 0
  facetex transform me.jpg -o me_eq9.png --from young_tex.png --to old_tex.png --texture-mode absolute

Amounts: 0 = none, 1 = the full prototype difference, 2 = caricature, -1 = reverse.
Texture works best with textured prototypes (facetex average --texture).
Writes OUT.png and OUT.tem.""",
    "texture-plot": """examples:
  facetex texture-plot young_textured.png faces/*.jpg -o young_texture.png

Warps every member into the prototype's shape and compares the mean smoothed
magnitude (eq. 6) inside the face, per level and orientation. A plain
prototype sits well below its members at the fine levels; a textured one
should match them. The numbers go to PLOT.csv beside the chart.""",
    "train-asm": """examples:
  facetex train-asm london/*.jpg -o my_model.npz
  facetex train-asm london/*.jpg -o classic179.npz --layout frl_179 --appearance profile

Learns a shape model and local appearance models from delineated faces
(their .tem beside them); 80 faces take about 20 s.""",
    "delineate": """examples:
  facetex delineate photos/*.jpg -o tems/
  facetex delineate photos/*.jpg -o tems/ --show --model my_model.npz
  facetex delineate photo.jpg -o tems/ --pupils 565,632,778,624

Writes DIR/<image stem>.tem in the model's layout; an existing file is kept
unless --overwrite. An image without a detectable face is reported and the
others continue; the exit code is non-zero if any failed.""",
    "eval-asm": """examples:
  facetex eval-asm --model my_model.npz test/*.jpg

NME = mean point error / inter-pupil distance (the layout's pupils); a face
fails when its NME exceeds 0.10.""",
    "run": """examples:
  facetex run study.toml --dry-run
  facetex run study.toml --jobs 2
  facetex run batchTrans.txt --webmorph --root ~/webmorph_project
  facetex run study.toml --scheduler tcp://10.0.0.5:8786

Runs every step of the job in order; an item already done with the same
inputs and options is skipped, so a killed run finishes when run again.
Writes OUTPUT/manifest.jsonl and OUTPUT/report.html.""",
    "convert-batch": """examples:
  facetex convert-batch batchTrans.txt -o study.toml --root ~/webmorph_project""",
    "edit": """examples:
  facetex edit tems/
  facetex edit photos/*.jpg --no-browser --port 8765

Opens the faces in your browser: drag points, undo, re-fit the rest with the
shape model, save (the previous .tem is kept as .tem~). Only this machine can
connect, and only with the token in the printed URL.""",
    "model build": """examples:
  facetex model build london/ -o london.npz --covariates london_info.csv --id-column face_id
  facetex model build faces/*.jpg -o shape_only.npz --parts shape

Faces are matched to covariate rows by their stem or the part before its
first '_' (001 matches 001_03.jpg); empty and NA cells are missing values.""",
    "demo": """examples:
  facetex demo
  facetex demo -o demo_out

Needs no data: uses the prototypes shipped with facetex.""",
}


def _faces_from_args(paths: list[str], skip_bad: bool, layout=None):
    """Read every FACE's template (pixels stay on disk); one line per bad face."""
    from facetex.io.faces import read_faces

    return read_faces(paths, skip_bad=skip_bad, layout=layout)


def _output_paths(out: str, inputs: list[Path]) -> tuple[Path, Path]:
    """OUT.png and OUT.tem; refuse to overwrite an input; create the folder."""
    from facetex.verbs.fanout import output_pair

    return output_pair(out, inputs)


# --------------------------------------------------------------------------- commands

def cmd_average(args) -> int:
    from facetex.io.faces import write_face
    from facetex.synthesis.prototype import average

    faces = _faces_from_args(args.faces, args.skip_bad, args.layout)
    out_img, out_tem = _output_paths(args.output, [f.path for f in faces])
    t0 = time.perf_counter()
    skipped = []  # faces whose pixels turned out unusable (with --skip-bad)

    def warn(line):
        skipped.append(line)
        _warn(line)

    proto = average(faces, align=args.align, resize=args.resize, texture=args.texture,
                    texture_options=from_arguments(TextureOptions, args),
                    warp_options=from_arguments(WarpOptions, args), workers=args.workers, progress=True,
                    skip_bad=args.skip_bad, warn=warn, regions=not args.no_regions)
    write_face(out_img, proto)
    _report(args, f"averaged {len(faces) - len(skipped)} faces into {out_img} (+ {out_tem.name}) in "
                  f"{time.perf_counter() - t0:.2f} s")
    return 0


def cmd_transform(args) -> int:
    from facetex.io.faces import read_face, write_face
    from facetex.synthesis.transform import transform

    for name in ("shape", "colour", "texture"):
        check_amount(name, getattr(args, name))
    topt, wopt = from_arguments(TextureOptions, args), from_arguments(WarpOptions, args)
    if args.model:
        if args.source or args.destination:
            raise FacetexError("give either --from and --to (two prototypes) or --model with --along, not both")
        if not args.along:
            raise FacetexError("--model needs --along COVARIATE=AMOUNT (e.g. --along face_age=+15)")
        covariate, sep, amount = args.along.partition("=")
        try:
            amount = float(amount)
        except ValueError:
            sep = ""
        if not sep or not covariate:
            raise FacetexError(f"--along wants COVARIATE=AMOUNT (e.g. face_age=+15), not {args.along!r}")
        subject = read_face(args.subject, layout=args.layout)
        model = _model(args.model)
        _output_paths(args.output, [Path(args.subject), Path(args.model)])
        t0 = time.perf_counter()
        result = model.transform(subject, covariate, check_amount("along", amount, 1e6), mode=args.along_mode,
                                 shape=args.shape, colour=args.colour, texture=args.texture, texture_options=topt,
                                 warp_options=wopt, region=args.region, allow_outside=args.allow_outside_model)
        write_face(args.output, result)
        _report(args, f"wrote {args.output} (+ .tem) in {time.perf_counter() - t0:.2f} s")
        return 0
    if not (args.source and args.destination):
        raise FacetexError("transform needs --from SRC and --to DST (two prototypes), or --model and --along")
    subject, src, dst = (read_face(p, layout=args.layout) for p in (args.subject, args.source, args.destination))
    inputs = [Path(args.subject), Path(args.source), Path(args.destination)]
    out_img, out_tem = _output_paths(args.output, inputs)
    t0 = time.perf_counter()
    result = transform(subject, src, dst, shape=args.shape, colour=args.colour, texture=args.texture,
                       texture_options=topt, warp_options=wopt, region=args.region, regions=not args.no_regions)
    write_face(out_img, result)
    _report(args, f"wrote {out_img} (+ {out_tem.name}) in {time.perf_counter() - t0:.2f} s")
    return 0


def _model(path):
    """The face model in ``path``, loaded once per process for the same file: a job's transform items all
    share it."""
    from facetex.stats.model import FaceModel

    p = Path(path)
    try:
        st = p.stat()
    except OSError:  # FaceModel.load says what is wrong, naming the file
        return FaceModel.load(p)
    return _model_cached(str(p.resolve()), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=2)
def _model_cached(path: str, size: int, mtime_ns: int):
    from facetex.stats.model import FaceModel

    return FaceModel.load(path)


def cmd_texture_plot(args) -> int:
    from facetex.io.faces import read_face
    from facetex.figures.draw import texture_plot
    from facetex.core.files import atomic_write_bytes
    from facetex.io.images import write_image
    from facetex.texture.magnitudes import texture_profile

    proto = read_face(args.prototype, load=True, layout=args.layout)
    members = _faces_from_args(args.faces, args.skip_bad, args.layout)
    out = Path(args.output)
    _output_paths(args.output, [Path(args.prototype)] + [f.path for f in members])
    members_mean, proto_mean = texture_profile(proto, members, channels=args.texture_channels, progress=True)
    write_image(out, texture_plot(members_mean, proto_mean))
    rows = ["level,orientation,members_mean,prototype,ratio"]
    for k in range(len(proto_mean)):
        for o, name in enumerate("xy"):
            m, p = members_mean[k, o], proto_mean[k, o]
            rows.append(f"{k + 1},{name},{m:.6g},{p:.6g},{p / max(m, 1e-12):.4f}")
    atomic_write_bytes(out.with_suffix(".csv"), ("\n".join(rows) + "\n").encode())
    _report(args, f"wrote {out} and {out.with_suffix('.csv').name}")
    return 0


def _training_faces(args):
    """The FACEs of a train/eval command and the layout to train on.

    ``--layout`` may name a subset of the faces' own layout (``frl_179`` of
    189-point faces): the faces are restricted to its points, as the
    layout's ``parent_points`` say.
    """
    from facetex.types.layout import load_layout

    faces = _faces_from_args(args.faces, getattr(args, "skip_bad", False))
    if not getattr(args, "layout", None):
        return faces, None
    layout = load_layout(args.layout)
    return [restrict_to_layout(f, layout) for f in faces], layout


def restrict_to_layout(face, layout):
    """``face`` with only the points of ``layout`` (its own layout or a subset of it)."""
    import dataclasses

    if face.template.n_points == layout.n_points and (face.layout is None or face.layout.name == layout.name):
        return dataclasses.replace(face, layout=layout)
    if face.layout is None:
        raise FacetexError(f"template has {face.template.n_points} points; the layout {layout.name} has "
                           f"{layout.n_points} and is not a known subset of it", face.path)
    try:
        keep = layout.points_from(face.layout)
    except FacetexError as exc:
        raise FacetexError(exc.reason, face.path) from None
    return dataclasses.replace(face, template=face.template.subset(keep), layout=layout, regions=None)


def cmd_train_asm(args) -> int:
    import asm

    faces, layout = _training_faces(args)
    from facetex.core.files import make_folder

    out = Path(args.output)
    if out.suffix != ".npz":
        raise FacetexError("the model file name must end in .npz", out)
    make_folder(out.parent if str(out.parent) else ".")
    settings = asm.Settings(appearance=args.appearance, mirror=not args.no_mirror)
    t0 = time.perf_counter()
    model = asm.train(faces, layout=layout, settings=settings, workers=args.workers, progress=True)
    model.save(out)
    _report(args, f"trained on {len(faces)} faces ({model.shape.n_modes} shape modes, "
                  f"{model.training['detected']} detected) in {time.perf_counter() - t0:.1f} s; wrote {out} "
                  f"({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def cmd_delineate(args) -> int:
    import asm

    from facetex.io.faces import expand_inputs
    from facetex.core.files import make_folder
    from facetex.cli.verbs import numbers
    from facetex.core.parallel import imap
    from facetex.core.progress import track

    model = asm.load_model(args.model)
    out = make_folder(args.output)
    pupils = None
    if args.pupils:
        v = numbers(args.pupils, 4, "--pupils (x1,y1,x2,y2, image-left pupil first)")
        pupils = [[v[0], v[1]], [v[2], v[3]]]
    if args.flag is not None and not args.flag > 0:
        raise FacetexError(f"--flag must be a positive expected NME (e.g. 0.06), not {args.flag}")
    images = [Path(p) for p in expand_inputs(args.images)]
    results = track(imap(lambda p: _delineate_one(p, model, out, args, pupils), images, args.workers),
                    len(images), "delineate", True)
    rows, failed = [], 0
    for path, got in zip(images, results):
        if isinstance(got, FacetexError):
            failed += 1
            print(f"facetex: error: {got}", file=sys.stderr)
            continue
        rows += got
        for r in got:
            _report(args, f"{path.name}: wrote {out / r['template']} (expected NME {r['expected_nme']})")
    _write_delineation_table(out / "delineation.csv", rows, {p.name for p in images})
    flagged = [r for r in rows if r["flagged"] == "yes"]
    if args.flag is not None:
        print(f"{len(flagged)} of {len(rows)} faces to check by hand (expected NME > {args.flag:g})"
              + "".join(f"\n  {r['template']}\t{r['expected_nme']}" for r in flagged))
    if failed:
        raise FacetexError(f"{failed} of {len(images)} images not delineated")
    return 0


#: Points highlighted in ``delineate --show`` overlays (the worst-scored).
SHOW_WORST = 10


def _delineate_one(path: Path, model, out: Path, args, pupils):
    """Delineate one image: the table rows of its faces, or the FacetexError (a batch goes on)."""
    import asm

    from facetex.figures.draw import draw_template
    from facetex.core.files import atomic_write_files, read_bytes
    from facetex.io.images import read_image, write_image
    from facetex.io.tem import format_tem

    def check(tem: Path) -> None:
        if tem.exists() and not args.overwrite:
            raise FacetexError(f"{tem} exists (pass --overwrite to replace it)", path)
        if tem.resolve() == path.with_suffix(".tem").resolve() and not args.overwrite:
            raise FacetexError("would overwrite the image's own template", path)

    try:
        if args.faces == "largest":  # its name is known: refuse before the work, not after
            check(out / f"{path.stem}.tem")
        image = read_image(path)
        fits = asm.fit_faces(image, model, args.faces, pupils)
        if not fits:
            raise FacetexError("no face found (give the pupils with --pupils X1,Y1,X2,Y2 to start there)", path)
        rows = []
        for k, fit in enumerate(fits, 1):
            stem = path.stem if args.faces == "largest" else f"{path.stem}_{k}"
            tem = out / f"{stem}.tem"
            check(tem)
            template = model.layout.template(fit.points)
            files = {tem: format_tem(template).encode("utf-8")}
            if args.copy_image:  # the photograph beside its new template: a face later steps can use
                files[out / f"{stem}{path.suffix}"] = read_bytes(path)
            atomic_write_files(files)
            worst = fit.worst(SHOW_WORST)
            if args.show:
                write_image(out / f"{stem}_overlay.png", draw_template(image, template, highlight=worst))
            e = fit.expected_nme
            rows.append({"image": path.name, "face": k, "template": tem.name,
                         "expected_nme": "" if e != e else f"{e:.4f}",
                         "flagged": "yes" if args.flag is not None and e == e and e > args.flag else "",
                         "worst_points": ";".join(str(int(i)) for i in worst)})
        return rows
    except FacetexError as exc:
        return exc if exc.path else FacetexError(exc.reason, path)


def _write_delineation_table(path: Path, rows: list[dict], images: set[str]) -> None:
    """``DIR/delineation.csv``: one row per delineated face; rows of images not in this run are kept."""
    import csv
    import io

    from facetex.core.files import atomic_write_bytes

    columns = ["image", "face", "template", "expected_nme", "flagged", "worst_points"]
    with _TABLE_LOCK:  # a job's delineate items run side by side into one folder: read, merge, write as one
        kept = []
        if path.exists():
            try:
                with open(path, newline="") as fh:
                    kept = [r for r in csv.DictReader(fh) if r.get("image") not in images]
            except (OSError, ValueError):
                kept = []
        buf = io.StringIO()
        w = csv.DictWriter(buf, columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(kept + rows)
        atomic_write_bytes(path, buf.getvalue().encode("utf-8"))


_TABLE_LOCK = threading.Lock()


def cmd_eval_asm(args) -> int:
    import asm
    from asm.evaluate import evaluate

    from facetex.core.progress import track

    model = asm.load_model(args.model)
    faces, _ = _training_faces(args)
    faces = [restrict_to_layout(f, model.layout) for f in faces]
    preds, truths, failed = {}, {}, []
    for face in track(faces, len(faces), "evaluate", True):
        image = face.pixels()  # an unreadable image is the user's problem, not a model failure
        try:
            preds[face.name] = asm.delineate(image, model).points
            truths[face.name] = face.points
        except FacetexError:
            failed.append(face.name)
    report = evaluate(preds, truths, model.layout, failed)
    for line in report.lines():
        print(line)
    return 0


def cmd_run(args) -> int:
    from facetex.jobs.plan import load_job, read_toml
    from facetex.jobs.runner import REPORT, run_plan

    path = Path(args.job)
    if args.webmorph:
        from facetex.jobs.webmorph import batch_to_job

        data = batch_to_job(path, args.root or path.parent)
    else:
        data = read_toml(path)
    plan = load_job(path, data, root=args.output)
    if args.dry_run:
        for line in plan.describe():
            print(line)
        return 0
    summary = run_plan(plan, jobs=args.jobs, scheduler=args.scheduler, progress=not args.quiet)
    _report(args, f"{summary.line()}; report: {plan.root / REPORT}")
    if summary.failed:
        raise FacetexError(f"{len(summary.failed)} item{'s' * (len(summary.failed) != 1)} failed "
                           f"(see {plan.root / REPORT})")
    return 0


def cmd_convert_batch(args) -> int:
    from facetex.core.files import atomic_write_bytes
    from facetex.jobs.webmorph import batch_to_job, job_toml

    path, out = Path(args.batch), Path(args.output)
    if out.suffix != ".toml":
        raise FacetexError("the job file's name must end in .toml", out)
    job = batch_to_job(path, args.root or path.parent)
    atomic_write_bytes(out, job_toml(job).encode("utf-8"))
    _report(args, f"wrote {out} ({len(job['step'])} steps)")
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


def cmd_model_build(args) -> int:
    import numpy as np

    from facetex.core.files import atomic_write_bytes
    from facetex.stats.model import build, read_covariates

    out = Path(args.output)
    if out.suffix != ".npz":
        raise FacetexError("the model file's name must end in .npz", out)
    faces = _faces_from_args(args.faces, args.skip_bad, args.layout)
    parts = [p for p in args.parts.split(",") if p]
    covariates = levels = missing = {}
    if args.covariates:  # checked before the long part
        covariates, levels, missing = read_covariates(args.covariates, [f.name for f in faces], args.id_column)
    from facetex.core.files import make_folder

    make_folder(out.parent if str(out.parent) else ".")
    t0 = time.perf_counter()
    model = build(faces, parts, args.variance, workers=args.workers, progress=True)
    model.covariates, model.levels = covariates, levels
    for name in covariates:  # every covariate's direction and predictor, ready for transform --along
        if (~np.isnan(covariates[name])).sum() >= 3:
            model.fit_direction(name)
    model.save(out)
    vars_rows = ["part,PC,variance,percent,cumulative"] + [f"{p},{i},{v:.6g},{pc:.3f},{cum:.3f}"
                                                            for p, i, v, pc, cum in model.variance_rows()]
    atomic_write_bytes(out.with_suffix(".vars.csv"), ("\n".join(vars_rows) + "\n").encode())
    atomic_write_bytes(out.with_suffix(".scores.csv"),
                       _scores_table(model, model.names, model.scores, covariates).encode())
    kept = ", ".join(f"{p} {m.n_components} PCs" for p, m in model.parts.items())
    gaps = "".join(f"; {c}: {n} faces without a value" for c, n in missing.items() if n)
    _report(args, f"modelled {len(faces)} faces ({kept}) in {time.perf_counter() - t0:.1f} s; wrote {out}, "
                  f"{out.with_suffix('.vars.csv').name}, {out.with_suffix('.scores.csv').name}{gaps}")
    return 0


def _scores_table(model, names, scores_by_part, extra=None) -> str:
    head = ["face"] + [f"{p}_PC{i + 1}" for p in model.parts for i in range(model.parts[p].n_components)] + \
        list(extra or {})
    rows = [",".join(head)]
    for k, name in enumerate(names):
        vals = [f"{x:.6g}" for p in model.parts for x in model.parts[p].to_sd(scores_by_part[p][k])]
        vals += ["" if math.isnan(v[k]) else f"{v[k]:g}" for v in (extra or {}).values()]
        rows.append(",".join([name] + vals))
    return "\n".join(rows) + "\n"


def cmd_model_project(args) -> int:
    from facetex.core.files import atomic_write_bytes
    from facetex.stats.model import FaceModel
    from facetex.core.parallel import imap
    from facetex.core.progress import track

    model = FaceModel.load(args.model)
    out = Path(args.output)
    if out.suffix.lower() != ".csv":
        raise FacetexError("the scores file's name must end in .csv", out)
    faces = _faces_from_args(args.faces, args.skip_bad, args.layout)
    n = len(model.frame.shape)
    for f in faces:
        if f.template.n_points != n:
            raise FacetexError(f"template has {f.template.n_points} points; the model was built on {n}", f.path)
    from facetex.core.files import make_folder

    make_folder(out.parent if str(out.parent) else ".")
    scores = {p: [] for p in model.parts}
    for feats in track(imap(model.frame.features, faces), len(faces), "project", True):
        for p in model.parts:
            scores[p].append(model.parts[p].project(feats[p]))
    atomic_write_bytes(out, _scores_table(model, [f.name for f in faces], scores).encode())
    _report(args, f"projected {len(faces)} faces onto {args.model}; wrote {out} (scores in SD units)")
    return 0


def cmd_model_direction(args) -> int:
    import numpy as np

    from facetex.stats.model import FaceModel, predict_cv

    model = FaceModel.load(args.model)
    if args.covariate not in model.covariates:
        raise FacetexError(f"the model has no covariate {args.covariate!r} (it has: "
                           f"{', '.join(model.covariates) or 'none; build it with --covariates'})", args.model)
    values = model.covariates[args.covariate]
    print(f"{args.covariate}: {int((~np.isnan(values)).sum())} faces with a value"
          f"{f', {int(np.isnan(values).sum())} without (left out)' if np.isnan(values).any() else ''}")
    parts = list(model.parts)
    combos = [[p] for p in parts] + ([parts] if len(parts) > 1 else [])
    if args.log:
        print(f"  (cross-validated prediction of log {args.covariate}, reported in {args.covariate}'s units)")
    for combo in combos:
        res = predict_cv(model, args.covariate, combo, repeats=args.repeats, log=args.log)
        fig = f"AUC {res['auc']:.3f}" if "auc" in res else \
            f"r {res['r']:.2f}, MAE {res['mae']:.2f} (predicting the mean: {res['mae_mean']:.2f})"
        print(f"  {' + '.join(combo):26s} {fig}")
    model.fit_direction(args.covariate)
    print(f"  the predictor sees {model.predictor_sees(args.covariate):.2f} "
          f"of the average difference per unit {args.covariate} ('--along' scales to what it sees)")
    model.save(args.model)
    _report(args, f"stored the {args.covariate} direction of every part in {args.model}")
    return 0


def cmd_model_render(args) -> int:
    from facetex.io.faces import write_face
    from facetex.stats.model import FaceModel, parse_pcs

    model = FaceModel.load(args.model)
    out_img, out_tem = _output_paths(args.output, [Path(args.model)])
    wanted = {p: parse_pcs(getattr(args, f"{p}_pc"), p) for p in ("shape", "colour", "texture")}
    face = model.render(model.weights({p: v for p, v in wanted.items() if v}, clamp=not args.no_clamp))
    write_face(out_img, face)
    _report(args, f"rendered {out_img} (+ {out_tem.name}) from {args.model}")
    return 0


def cmd_model_modes(args) -> int:
    from facetex.io.images import write_image
    from facetex.stats.model import FaceModel, modes_sheet

    model = FaceModel.load(args.model)
    out = Path(args.output)
    _output_paths(args.output, [Path(args.model)])
    write_image(out, modes_sheet(model, args.n, args.sd))
    _report(args, f"wrote {out}: the first {args.n} modes of {', '.join(model.parts)} at -{args.sd:g}, 0, "
                  f"+{args.sd:g} SD, and a scree plot")
    return 0


def cmd_model_sample(args) -> int:
    from facetex.core.files import make_folder
    from facetex.io.faces import write_face
    from facetex.stats.model import FaceModel, sample_weights
    from facetex.core.progress import track

    model = FaceModel.load(args.model)
    if args.n < 1:
        raise FacetexError(f"-n must be at least 1, not {args.n}")
    folder = make_folder(args.output)
    for k, w in enumerate(track(sample_weights(model, args.n, args.seed), args.n, "sample", True)):
        write_face(folder / f"sample_{k + 1:04d}.png", model.render(w))
    _report(args, f"wrote {args.n} sampled faces to {folder} (seed {args.seed})")
    return 0


def cmd_demo(args) -> int:
    from facetex.cli.demo import run_demo

    from facetex.core.files import make_folder

    out = make_folder(args.output)
    for line in run_demo(out):
        _report(args, line)
    return 0


def _add_texture_options(p: argparse.ArgumentParser, mode: bool = False) -> None:
    add_arguments(p, TextureOptions, None if mode else ("mask", "channels", "passes"),
                  aliases={"channels": ["--channels"]})
    add_arguments(p, WarpOptions)


def _add_layout(p: argparse.ArgumentParser) -> None:
    p.add_argument("--layout", default=None, metavar="LAYOUT",
                   help="template layout: frl_189, frl_179 or a layout .json (default: by point count)")


def _warn(line: str) -> None:
    print(f"facetex: {line}", file=sys.stderr)


def _report(args, line: str) -> None:
    if not getattr(args, "quiet", False):
        print(line)


# --------------------------------------------------------------------------- parser

def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.add_argument("--max-pixels", type=int, default=None, metavar="N",
                   help="refuse images larger than N pixels (default 80 million, or $FACETEX_MAX_PIXELS)")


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
                   help="shape alignment before averaging (default: procrustes; two-point = the layout's pupils)")
    p.add_argument("--resize", action="store_true",
                   help="scale faces of another size to the most common size (default: refuse mixed sizes)")
    p.add_argument("--texture", action="store_true",
                   help="texture-enhanced prototype (eq. 6-8): restore the members' wrinkles and stubble")
    p.add_argument("--no-regions", action="store_true",
                   help="do not record where the members have skin and hair (transforms then estimate it from the "
                        "prototype's image)")
    _add_texture_options(p)
    _add_layout(p)
    p.add_argument("--skip-bad", action="store_true", help="leave out unusable faces (reported) instead of stopping")
    p.add_argument("--workers", type=int, default=None, help="threads (default: all CPUs)")
    p.set_defaults(func=cmd_average)

    p = add("transform", "transform a face by the difference between two prototypes")
    p.add_argument("subject", metavar="SUBJECT", help="face image with its .tem beside it")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png", help="output image; OUT.tem is written beside it")
    p.add_argument("--from", dest="source", metavar="SRC", help="source prototype image (.tem beside it)")
    p.add_argument("--to", dest="destination", metavar="DST", help="destination prototype image (.tem beside it)")
    p.add_argument("--model", metavar="MODEL.npz", help="instead of two prototypes: a face model (facetex model build) "
                                                       "with a stored direction (facetex model direction)")
    p.add_argument("--along", metavar="COVARIATE=AMOUNT", help="with --model: the change, e.g. face_age=+15")
    p.add_argument("--along-mode", choices=["perceived", "physical"], default="perceived",
                   help="with --model: 'perceived' (default) moves until the model's predictor sees AMOUNT; "
                        "'physical' by the average difference between faces AMOUNT apart")
    p.add_argument("--allow-outside-model", action="store_true",
                   help="with --model: transform a face that lies far outside the model's faces anyway")
    p.add_argument("--shape", type=float, default=1.0, metavar="A", help="shape amount (default 1)")
    p.add_argument("--colour", "--color", type=float, default=1.0, metavar="B", help="colour amount (default 1)")
    p.add_argument("--texture", type=float, default=1.0, metavar="C",
                   help="texture amount (default 1, since both prototypes are given; 0 = shape and colour only)")
    _add_texture_options(p, mode=True)
    p.add_argument("--region", choices=["head", "all"], default="head",
                   help="where the transform applies: the head (default; the background, clothing and long hair "
                        "beyond the template stay the subject's own) or the whole image (the paper's form)")
    p.add_argument("--no-regions", action="store_true",
                   help="beyond the face proper, apply the prototypes' difference wherever it is, instead of skin's "
                        "to skin and hair's to hair, none to the backdrop and clothes (default)")
    _add_layout(p)
    p.set_defaults(func=cmd_transform)

    p = add("texture-plot", "plot a prototype's texture against its members' (per level and orientation)")
    p.add_argument("prototype", metavar="PROTOTYPE", help="prototype image (.tem beside it)")
    p.add_argument("faces", nargs="+", metavar="FACE", help="the member faces (each with its .tem)")
    p.add_argument("-o", "--output", required=True, metavar="PLOT.png", help="the chart; PLOT.csv gets the numbers")
    add_arguments(p, TextureOptions, ("channels",), aliases={"channels": ["--channels"]})
    _add_layout(p)
    p.add_argument("--skip-bad", action="store_true", help="leave out unusable faces instead of stopping")
    p.set_defaults(func=cmd_texture_plot)

    p = add("train-asm", "train an Active Shape Model for automatic delineation")
    p.add_argument("faces", nargs="+", metavar="FACE", help="delineated face images (each with its .tem)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.npz", help="model file to write")
    p.add_argument("--layout", default=None, metavar="LAYOUT",
                   help="layout to train on: the faces' own (default), a subset of it such as frl_179, "
                        "or a layout .json for the faces' point count")
    p.add_argument("--appearance", choices=["hog", "profile"], default="hog",
                   help="local appearance model: gradient-histogram regressors (default) or classic profiles")
    p.add_argument("--no-mirror", action="store_true", help="do not augment with mirror images")
    p.add_argument("--skip-bad", action="store_true", help="leave out unusable faces instead of stopping")
    p.add_argument("--workers", type=int, default=None, help="threads (default: all CPUs)")
    p.set_defaults(func=cmd_train_asm)

    p = add("delineate", "place a template on new face photographs automatically")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="face photographs")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for DIR/<image stem>.tem")
    p.add_argument("--model", default=None, metavar="MODEL.npz", help="model file (default: the shipped model)")
    p.add_argument("--overwrite", action="store_true", help="replace existing .tem files")
    p.add_argument("--show", action="store_true",
                   help="also write DIR/<stem>_overlay.png for a visual check (the worst-scored points in yellow)")
    p.add_argument("--pupils", metavar="X1,Y1,X2,Y2", help="start from known pupil positions instead of the detector")
    p.add_argument("--faces", choices=["largest", "all"], default="largest",
                   help="the largest face (default: DIR/<stem>.tem) or every face (DIR/<stem>_<k>.tem)")
    p.add_argument("--flag", type=float, metavar="NME",
                   help="list the faces whose expected NME (fit-quality score) exceeds this, to check by hand")
    p.add_argument("--workers", type=int, default=None, help="threads (default: all CPUs)")
    p.add_argument("--copy-image", action="store_true",
                   help="also copy each photograph into DIR, so DIR holds delineated faces ready for other commands")
    p.set_defaults(func=cmd_delineate)

    p = add("eval-asm", "measure a model's accuracy on delineated faces (NME, per region, failures)")
    p.add_argument("faces", nargs="+", metavar="FACE", help="delineated face images (each with its .tem)")
    p.add_argument("--model", default=None, metavar="MODEL.npz", help="model file (default: the shipped model)")
    p.add_argument("--skip-bad", action="store_true", help="leave out unusable faces instead of stopping")
    p.set_defaults(func=cmd_eval_asm)

    from facetex.cli.verbs import EXAMPLES as VERB_EXAMPLES, add_verbs

    def add_verb(name, help_):
        p = sub.add_parser(name, help=help_, description=help_, epilog="examples:\n  " + VERB_EXAMPLES[
            "symmetrise" if name == "symmetrize" else name], formatter_class=argparse.RawDescriptionHelpFormatter)
        _add_common(p)
        return p

    add_verbs(add_verb)

    p = add("run", "run a job file: a whole study in one go, resumable and parallel")
    p.add_argument("job", metavar="JOB", help="a job file (.toml), or a WebMorph batch file with --webmorph")
    p.add_argument("-o", "--output", default=None, metavar="DIR", help="output root (default: the job's [job] output)")
    p.add_argument("--dry-run", action="store_true", help="check the job and print the plan; run nothing")
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="items at once (default: all CPUs)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the items on a Dask distributed cluster")
    p.add_argument("--webmorph", action="store_true", help="JOB is a WebMorph batch file (average, transform, edit)")
    p.add_argument("--root", metavar="DIR", help="with --webmorph: the folder that WebMorph's /paths start from")
    p.set_defaults(func=cmd_run)

    p = add("convert-batch", "turn a WebMorph batch file into the equivalent facetex job file")
    p.add_argument("batch", metavar="BATCH.txt")
    p.add_argument("-o", "--output", required=True, metavar="JOB.toml")
    p.add_argument("--root", metavar="DIR", help="the folder that WebMorph's /paths start from (default: beside it)")
    p.set_defaults(func=cmd_convert_batch)

    p = add("edit", "check and correct delineations in the browser (local, offline)")
    p.add_argument("inputs", nargs="+", metavar="IMAGE-OR-FOLDER", help="delineated images, or folders of them")
    p.add_argument("--layout", default=None, metavar="LAYOUT", help="template layout (default: by point count)")
    p.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: any free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL without opening a browser")
    p.set_defaults(func=cmd_edit)

    p = add("model", "statistical face model: PCA of shape, colour and wavelet-magnitude texture")
    msub = p.add_subparsers(dest="model_command", metavar="ACTION")

    def action(name, help_, description, epilog):
        m = msub.add_parser(name, help=help_, description=description, epilog=epilog,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        _add_common(m)
        return m

    m = action("build", "build a model of delineated faces",
               "PCA of shape, colour and wavelet-magnitude texture in the mean-shape frame", EXAMPLES["model build"])
    m.add_argument("faces", nargs="+", metavar="FACE", help="delineated face images, or folders of them")
    m.add_argument("-o", "--output", required=True, metavar="MODEL.npz",
                   help="the model; MODEL.vars.csv and MODEL.scores.csv are written beside it")
    m.add_argument("--parts", default="shape,colour,texture", help="which parts (default all three)")
    m.add_argument("--variance", type=float, default=0.98, help="fraction of each part's variance to keep")
    m.add_argument("--covariates", metavar="CSV", help="a table of covariates per face (ages, ratings...)")
    m.add_argument("--id-column", default="face_id", help="the CSV column naming the faces (default face_id)")
    _add_layout(m)
    m.add_argument("--skip-bad", action="store_true", help="leave out unusable faces instead of stopping")
    m.add_argument("--workers", type=int, default=None, help="threads (default: all CPUs)")
    m.set_defaults(func=cmd_model_build)
    m = action("project", "scores of faces on a model (a CSV, in SD units)",
               "project faces onto a model's shape, colour and texture components",
               "examples:\n  facetex model project london.npz new_faces/ -o new_scores.csv")
    m.add_argument("model", metavar="MODEL.npz")
    m.add_argument("faces", nargs="+", metavar="FACE")
    m.add_argument("-o", "--output", required=True, metavar="SCORES.csv")
    _add_layout(m)
    m.add_argument("--skip-bad", action="store_true", help="leave out unusable faces instead of stopping")
    m.set_defaults(func=cmd_model_project)
    m = action("direction", "predict a covariate from the model and store how faces change with it",
               "cross-validated prediction of a covariate (r, MAE; AUC for two levels) per part and combined, and "
               "the co-variation direction (Blanz & Vetter) stored in the model",
               "examples:\n  facetex model direction london.npz --covariate face_age")
    m.add_argument("model", metavar="MODEL.npz")
    m.add_argument("--covariate", required=True)
    m.add_argument("--repeats", type=int, default=20, help="repeats of the 5-fold CV (default 20)")
    m.add_argument("--log", action="store_true",
                   help="report the prediction of log(covariate) (positive, skewed covariates such as age; the "
                        "stored predictor that scales --along steps stays linear in the covariate's units)")
    m.set_defaults(func=cmd_model_direction)
    m = action("render", "the face at a point of model space",
               "render a face from the model: mean shape-free image, colour change in Lab, subbands rescaled to "
               "the texture model's magnitudes (eq. 8), warped into the shape model's instance; values in SD, "
               "clamped to +-3",
               "examples:\n  facetex model render london.npz -o mean.png\n"
               "  facetex model render london.npz --shape-pc 1=2 --texture-pc 1=-1.5 -o face.png")
    m.add_argument("model", metavar="MODEL.npz")
    m.add_argument("-o", "--output", required=True, metavar="OUT.png")
    for part in ("shape", "colour", "texture"):
        m.add_argument(f"--{part}-pc", action="append", metavar="K=SD",
                       help=f"{part} component K (from 1) at SD standard deviations (repeatable)")
    m.add_argument("--no-clamp", action="store_true", help="do not limit values to +-3 SD")
    m.set_defaults(func=cmd_model_render)
    m = action("modes", "a sheet of each part's first modes at -2, 0, +2 SD and a scree plot",
               "a contact sheet of the first modes of every part and a scree plot",
               "examples:\n  facetex model modes london.npz -o modes.png --n 5")
    m.add_argument("model", metavar="MODEL.npz")
    m.add_argument("-o", "--output", required=True, metavar="SHEET.png")
    m.add_argument("--n", type=int, default=5, help="modes per part (default 5)")
    m.add_argument("--sd", type=float, default=2.0, help="how far along each mode (default 2 SD)")
    m.set_defaults(func=cmd_model_modes)
    m = action("sample", "plausible new faces drawn from the model's distribution",
               "render N faces whose scores are drawn from the model's normal distribution (each component "
               "independent, clamped to +-3 SD)", "examples:\n  facetex model sample london.npz -n 20 --seed 1 -o samples/")
    m.add_argument("model", metavar="MODEL.npz")
    m.add_argument("-n", type=int, required=True, help="how many faces")
    m.add_argument("--seed", type=int, default=0, help="random seed (default 0): the same seed, the same faces")
    m.add_argument("-o", "--output", required=True, metavar="DIR")
    m.set_defaults(func=cmd_model_sample)
    p.set_defaults(func=lambda a, parser=p: (parser.print_help(), 2)[1])  # `facetex model` alone: its help

    p = add("demo", "run a prototype-and-transform demo on data shipped with facetex")
    p.add_argument("-o", "--output", default="facetex_demo", metavar="DIR", help="output folder (default ./facetex_demo)")
    p.set_defaults(func=cmd_demo)
    return parser


def _reuse_freed_memory() -> None:
    """Let glibc keep freed large blocks for reuse instead of returning them to the system at once.

    facetex allocates and frees many same-sized images (22 MB each at 1350 px). By default glibc maps
    each fresh from the system and the kernel zero-fills it page by page: half of a 23-face average's
    system time (0.29 -> 0.14 s; whole command 0.98 -> 0.80 s). Elsewhere (not glibc) this does nothing.
    """
    global _ALLOCATOR_TUNED
    if _ALLOCATOR_TUNED or not sys.platform.startswith("linux"):
        return
    _ALLOCATOR_TUNED = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 256 << 20)  # M_MMAP_THRESHOLD: blocks below 256 MB come from the reusable heap
        libc.mallopt(-1, 256 << 20)  # M_TRIM_THRESHOLD: keep up to 256 MB of freed heap for reuse
    except (OSError, AttributeError):
        pass


_ALLOCATOR_TUNED = False


def main(argv: list[str] | None = None) -> int:
    _reuse_freed_memory()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if getattr(args, "max_pixels", None):
        from facetex.io import images as imageio

        imageio.MAX_PIXELS = args.max_pixels
    try:
        return int(args.func(args) or 0)
    except FacetexError as exc:
        print(f"facetex: error: {exc}", file=sys.stderr)
        return 1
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
