"""Delineation verbs: ``delineate`` new photographs, ``train-asm`` a model, ``eval-asm`` its accuracy.

The library calls (:func:`delineate`, :func:`train_asm`, :func:`eval_asm`)
take faces and images in memory; the verbs declared here run them on files.
Points are ``(x, y)`` pixels, origin top-left.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from facetex.core.errors import FacetexError
from facetex.verbs.files import Result, cached_model, faces as read_inputs

if TYPE_CHECKING:
    import numpy as np

    from facetex.types.face import Face
from facetex.verbs.registry import (Inputs, Param, Verb, choice, common, declare, number, numbers, optional, path,
                                    switch)

#: Points highlighted in ``delineate --show`` overlays (the worst-scored).
SHOW_WORST = 10
#: The table ``delineate`` keeps in its output folder, one row per delineated face.
TABLE = "delineation.csv"
TABLE_COLUMNS = ["image", "face", "template", "expected_nme", "flagged", "worst_points", "point_scores"]


# --------------------------------------------------------------------------- the library calls

@dataclass(frozen=True)
class Delineation:
    """One delineated face of a photograph.

    Attributes
    ----------
    face : Face
        The photograph with the fitted template (points ``(x, y)`` pixels).
    expected_nme : float
        The fit-quality score: the expected point error over the inter-pupil distance (NaN without a
        quality model). Check the faces where it is high.
    point_scores : ndarray, shape (n,)
        Each point's residual move (inter-pupil distances): high where the fit is least sure.
    """

    face: Face
    expected_nme: float
    point_scores: np.ndarray

    def worst(self, k: int = SHOW_WORST) -> np.ndarray:
        """The ``k`` least certain points, worst first."""
        import numpy as np

        return np.argsort(-self.point_scores)[:k]


#: A detected fit scoring above this expected NME is taken for no face: a photograph of an object scores
#: 0.18, coins 0.12, a small face in a 512 px photograph 0.08, a London face 0.02-0.05.
NOT_A_FACE = 0.15


def delineate(image, *, model=None, pupils=None, faces: str = "largest",
              keep_unlikely: bool = False) -> list[Delineation]:
    """Place a template on the faces of a photograph: the largest face, or every face found.

    Parameters
    ----------
    image : Face or ndarray
        The photograph (float32 RGB in [0, 1]; a Face's pixels).
    model : ASMModel or path, optional
        Default: the model shipped with facetex (the 189-point London layout).
    pupils : sequence of 4 numbers, optional
        ``(x1, y1, x2, y2)``: the pupils, image-left first, to start from instead of the face detector.
    faces : {"largest", "all"}
    keep_unlikely : bool, optional
        Keep a detection whose fit scores an expected NME above :data:`NOT_A_FACE` (a photograph of an
        object): by default it is left out, and when nothing is left the error gives the score.

    Returns
    -------
    list of Delineation
        Largest face first; empty when no face is found.

    Examples
    --------
    >>> from skimage import data
    >>> photo = data.astronaut().astype("float32") / 255
    >>> found = delineate(photo)
    >>> len(found), found[0].face.template.n_points
    (1, 189)
    """
    import asm

    import numpy as np

    from facetex.types.face import Face

    img = image.pixels() if hasattr(image, "pixels") else np.asarray(image, np.float32)
    m = model if isinstance(model, asm.ASMModel) else asm.load_model(model)
    start = None
    if pupils is not None:
        v = [float(x) for x in pupils]
        if len(v) != 4:
            raise FacetexError(f"takes x1,y1,x2,y2 (image-left pupil first), got {pupils!r}", param="pupils")
        start = np.array([[v[0], v[1]], [v[2], v[3]]])
    fits = asm.fit_faces(img, m, faces, start)
    if start is None and not keep_unlikely:
        likely = [f for f in fits if not f.expected_nme > NOT_A_FACE]  # a NaN score (no quality model) stays
        if fits and not likely:
            best = min(f.expected_nme for f in fits)
            raise FacetexError(f"no face found: the best fit scores expected NME {best:.2f}, above "
                               f"{NOT_A_FACE} (not a face?)", hint="keep_unlikely")
        fits = likely
    return [Delineation(Face(m.layout.template(f.points), img, layout=m.layout), float(f.expected_nme),
                        np.asarray(f.point_scores)) for f in fits]


def train_asm(faces: Sequence[Face], *, layout=None, appearance: str = "hog", mirror: bool = True,
              workers: int | None = None, progress: bool = False):
    """An Active Shape Model learned from delineated ``faces``: a shape model and local appearance models.

    80 faces take about 20 s.

    Parameters
    ----------
    faces : sequence of Face
        Delineated photographs (points ``(x, y)`` pixels).
    layout : Layout or str, optional
        The layout to train on: the faces' own by default; a subset of it (``frl_179`` of 189-point faces)
        restricts them to its points.
    appearance : {"hog", "profile"}, optional
        Gradient-histogram regressors (default) or classic grey-level profiles.
    mirror : bool, optional
        Also learn from the faces' mirror images (default).
    workers : int, optional
        Threads (default: the run's setting).
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    asm.ASMModel
        Save it with ``model.save(path)`` (an ``.npz`` file, no pickle); :func:`delineate` takes it.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> model = ft.train_asm(ft.read_faces([training_templates.path("demo")]))
    >>> model.layout.name
    'frl_189'
    """
    import asm

    from facetex.types.layout import load_layout

    lay = None if layout is None else load_layout(layout)
    faces = [restrict_to_layout(f, lay) for f in faces] if lay is not None else list(faces)
    settings = asm.Settings(appearance=appearance, mirror=mirror)
    return asm.train(faces, layout=lay, settings=settings, workers=workers, progress=progress)


def eval_asm(faces: Sequence[Face], *, model=None, progress: bool = False):
    """A model's accuracy on delineated ``faces``: each is delineated afresh and compared with its template.

    Parameters
    ----------
    faces : sequence of Face
        Delineated photographs, not used to train the model.
    model : asm.ASMModel or path, optional
        Default: the shipped model.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    asm.evaluate.Report
        NME (mean point error over the inter-pupil distance) per face and per region, and the failures
        (NME over 0.10); ``report.lines()`` prints it.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> report = ft.eval_asm(ft.read_faces([training_templates.path("demo/young.png")]))
    >>> report.names, bool(report.mean < 0.05)
    (['young'], True)
    """
    import asm
    from asm.evaluate import evaluate

    from facetex.core.progress import track

    m = model if isinstance(model, asm.ASMModel) else asm.load_model(model)
    faces = [restrict_to_layout(f, m.layout) for f in faces]
    preds, truths, failed = {}, {}, []
    for face in track(faces, len(faces), "evaluate", progress):
        image = face.pixels()  # an unreadable image is the user's problem, not a model failure
        try:
            preds[face.name] = asm.delineate(image, m).points
            truths[face.name] = face.points
        except FacetexError:
            failed.append(face.name)
    return evaluate(preds, truths, m.layout, failed)


def restrict_to_layout(face: Face, layout) -> Face:
    """``face`` with only the points of ``layout`` (its own layout or a subset of it)."""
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


# --------------------------------------------------------------------------- delineate on files

def _delineate_outputs(inputs, output, values) -> list[Path]:
    out = Path(output)
    files = []
    for p in (Path(q) for q in inputs):
        files.append(out / f"{p.stem}.tem")
        if values.get("copy_image"):
            files.append(out / f"{p.stem}{p.suffix}")
        if values.get("show"):
            files.append(out / f"{p.stem}_overlay.png")
    return files


def _run_delineate(inputs, output, values, ctx) -> Result:
    from facetex.core.files import make_folder
    from facetex.core.parallel import imap
    from facetex.core.progress import track

    if values["flag"] is not None and not values["flag"] > 0:
        raise FacetexError(f"must be a positive expected NME (e.g. 0.06), not {values['flag']}", param="flag")
    model = _model(values["model"], ctx)
    out = make_folder(output)
    images = [Path(p) for p in inputs]
    results = track(imap(lambda p: _delineate_one(p, model, out, values), images), len(images), "delineate",
                    ctx.progress)
    rows, failed, written = [], 0, []
    for image, got in zip(images, results):
        if isinstance(got, FacetexError):
            failed += 1
            if len(images) == 1:  # one image: its own error is the whole story
                single = got
            else:
                ctx.report(f"error: {ctx.explain(got)}")
            continue
        got_rows, got_files = got
        rows += got_rows
        written += got_files
        for r in got_rows:
            ctx.say(f"{image.name}: wrote {out / r['template']} (expected NME {r['expected_nme']})")
    if rows or (out / TABLE).exists():  # nothing delineated, no table yet: nothing to write
        with ctx.lock(f"table:{out.resolve()}"):  # items delineating into one folder merge their rows in turn
            _write_table(out / TABLE, rows, {p.name for p in images})
    if values["flag"] is not None:
        flagged = [r for r in rows if r["flagged"] == "yes"]
        ctx.show(f"{len(flagged)} of {len(rows)} faces to check by hand (expected NME > {values['flag']:g})"
                + "".join(f"\n  {r['template']}\t{r['expected_nme']}" for r in flagged))
    if failed == 1 and len(images) == 1:
        raise single
    if failed:
        raise FacetexError(f"{failed} of {len(images)} images not delineated")
    return Result(written)


def _model(path_, ctx):
    """A landmarker model file (or the shipped one), loaded once per run for the same file."""
    import asm

    if path_ is None:
        return asm.load_model(None)
    return cached_model(path_, ctx, "asm", asm.load_model)


def _delineate_one(path: Path, model, out: Path, values):
    """Delineate one image: ``(table rows, files written)``, or its FacetexError (a batch goes on)."""
    from facetex.core.files import atomic_write_files, read_bytes
    from facetex.figures.draw import draw_template
    from facetex.io.images import read_image, write_image
    from facetex.io.tem import format_tem

    def check(tem: Path) -> None:
        if tem.exists() and not values["overwrite"]:
            raise FacetexError(f"{tem} exists", path, hint="overwrite")
        if tem.resolve() == path.with_suffix(".tem").resolve() and not values["overwrite"]:
            raise FacetexError("would overwrite the image's own template", path, hint="overwrite")

    try:
        largest = values["faces"] == "largest"
        if largest:  # its name is known: refuse before the work, not after
            check(out / f"{path.stem}.tem")
        image = read_image(path)
        found = delineate(image, model=model, pupils=values["pupils"], faces=values["faces"],
                          keep_unlikely=values["keep_unlikely"])
        if not found:
            raise FacetexError("no face found", path, hint="pupils")
        rows, written = [], []
        for k, d in enumerate(found, 1):
            stem = path.stem if largest else f"{path.stem}_{k}"
            tem = out / f"{stem}.tem"
            check(tem)
            template = d.face.template
            files = {tem: format_tem(template).encode("utf-8")}
            if values["copy_image"]:  # the photograph beside its new template: a face later steps can use
                files[out / f"{stem}{path.suffix}"] = read_bytes(path)
            atomic_write_files(files)
            written += list(files)
            worst = d.worst(SHOW_WORST)
            if values["show"]:
                write_image(out / f"{stem}_overlay.png", draw_template(image, template, highlight=worst))
                written.append(out / f"{stem}_overlay.png")
            e, flag = d.expected_nme, values["flag"]
            rows.append({"image": path.name, "face": k, "template": tem.name,
                         "expected_nme": "" if e != e else f"{e:.4f}",
                         "flagged": "yes" if flag is not None and e == e and e > flag else "",
                         "worst_points": ";".join(str(int(i)) for i in worst),
                         # every point's uncertainty, in point order: what the editor colours points by
                         "point_scores": ";".join(f"{v:.3f}" for v in d.point_scores)})
        return rows, written
    except FacetexError as exc:
        return exc if exc.path else FacetexError(exc.reason, path, param=exc.param, hint=exc.hint)


def _write_table(path: Path, rows: list[dict], images: set[str]) -> None:
    """``DIR/delineation.csv``: one row per delineated face; rows of images not in this run are kept."""
    from facetex.core.files import atomic_write_bytes

    kept = []
    if path.exists():
        try:
            with open(path, newline="") as fh:
                kept = [r for r in csv.DictReader(fh) if r.get("image") not in images]
        except (OSError, ValueError):
            kept = []
    buf = io.StringIO()
    w = csv.DictWriter(buf, TABLE_COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(kept + rows)
    atomic_write_bytes(path, buf.getvalue().encode("utf-8"))


DELINEATE = declare(Verb(
    "delineate", "place a template on new face photographs automatically", "each",
    Inputs("images", metavar="IMAGE", help="face photographs, or folders of them"),
    (Param("model", optional(path()), None, "model file (default: the shipped model)", role="file",
           metavar="MODEL.npz"),
     Param("overwrite", switch(), False, "replace existing .tem files", role="switch"),
     Param("show", switch(), False, "also write DIR/<stem>_overlay.png for a visual check (the worst-scored "
           "points in yellow)", role="switch"),
     Param("pupils", optional(numbers(4)), None, "start from known pupil positions instead of the detector",
           metavar="X1,Y1,X2,Y2"),
     Param("keep_unlikely", switch(), False, f"keep a fit whose score says it is probably not a face (expected "
           f"NME over {NOT_A_FACE})", role="switch"),
     Param("faces", choice("largest", "all"), "largest", "the largest face (default: DIR/<stem>.tem) or every "
           "face (DIR/<stem>_<k>.tem)"),
     Param("flag", optional(number()), None, "list the faces whose expected NME (fit-quality score) exceeds "
           "this, to check by hand", metavar="NME"),
     Param("copy_image", switch(), True, "write the templates only (by default each photograph is copied "
           "beside its template, so DIR holds faces every other command, and facetex edit, can use)",
           role="switch", inverted="--no-copy-image"),
     *common("workers", "max_pixels")),
    _run_delineate, _delineate_outputs, output="folder",
    examples=("facetex delineate photos/*.jpg -o tems/",
              "facetex delineate photos/*.jpg -o tems/ --show --model my_model.npz",
              "facetex delineate photo.jpg -o tems/ --pupils 565,632,778,624"),
    description="Writes DIR/<image stem>.tem in the model's layout and DIR/delineation.csv (the fit-quality "
                "score of every face); an existing file is kept unless --overwrite. An image without a "
                "detectable face is reported and the others continue; the exit code is non-zero if any failed.",
    output_help="folder for DIR/<image stem>.tem"))


# --------------------------------------------------------------------------- train-asm and eval-asm

def _run_train(inputs, output, values, ctx) -> Result:
    from facetex.core.files import make_folder

    out = Path(output)
    if out.suffix != ".npz":
        raise FacetexError("the model file name must end in .npz", out)
    faces = read_inputs(inputs, dict(values, layout=None), ctx)
    make_folder(out.parent if str(out.parent) else ".")
    t0 = time.perf_counter()
    model = train_asm(faces, layout=values["layout"], appearance=values["appearance"], mirror=values["mirror"],
                      workers=ctx.settings.workers, progress=ctx.progress)
    model.save(out)
    ctx.say(f"trained on {len(faces)} faces ({model.shape.n_modes} shape modes, {model.training['detected']} "
            f"detected) in {time.perf_counter() - t0:.1f} s; wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return Result([out])


TRAIN_ASM = declare(Verb(
    "train-asm", "train an Active Shape Model for automatic delineation", "all",
    Inputs("faces", metavar="FACE", help="delineated face images (each with its .tem)"),
    (Param("layout", optional(path()), None, "layout to train on: the faces' own (default), a subset of it such "
           "as frl_179, or a layout .json for the faces' point count", role="file", metavar="LAYOUT"),
     Param("appearance", choice("hog", "profile"), "hog", "local appearance model: gradient-histogram "
           "regressors (default) or classic profiles"),
     Param("mirror", switch(), True, "do not augment with mirror images", role="switch", inverted="--no-mirror"),
     *common("skip_bad", "workers", "max_pixels")),
    _run_train, lambda inputs, output, values: [Path(output)], output=".npz",
    examples=("facetex train-asm london/*.jpg -o my_model.npz",
              "facetex train-asm london/*.jpg -o classic179.npz --layout frl_179 --appearance profile"),
    description="Learns a shape model and local appearance models from delineated faces (their .tem beside "
                "them); 80 faces take about 20 s.", output_help="model file to write"))


def _run_eval(inputs, output, values, ctx) -> Result:
    faces = read_inputs(inputs, dict(values, layout=None), ctx)
    report = eval_asm(faces, model=_model(values["model"], ctx), progress=ctx.progress)
    for line in report.lines():
        ctx.show(line)
    return Result([])


EVAL_ASM = declare(Verb(
    "eval-asm", "measure a model's accuracy on delineated faces (NME, per region, failures)", "all",
    Inputs("faces", metavar="FACE", help="delineated face images (each with its .tem)"),
    (Param("model", optional(path()), None, "model file (default: the shipped model)", role="file",
           metavar="MODEL.npz"),
     *common("skip_bad", "max_pixels")),
    _run_eval, lambda inputs, output, values: [], output="",
    examples=("facetex eval-asm --model my_model.npz test/*.jpg",),
    description="NME = mean point error / inter-pupil distance (the layout's pupils); a face fails when its NME "
                "exceeds 0.10."))
