"""The face-model verbs: ``model build``, ``project``, ``direction``, ``render``, ``modes``, ``sample``.

The library calls are :func:`facetex.stats.model.model_build` and its
siblings; the verbs run them on files (a model is an ``.npz`` file, its
tables ``.csv`` files beside it).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from facetex.core.errors import FacetexError
from facetex.io.names import tem_path_for
from facetex.types.options import PARTS
from facetex.verbs.files import Result, face, faces
from facetex.verbs.prototypes import load_face_model
from facetex.verbs.registry import (Inputs, Param, Verb, common, declare, names, number, optional, path, switch,
                                    text, whole)

MODEL = Param("model", path(), help="the face model (facetex model build)", role="file", metavar="MODEL.npz",
              positional=True)


def scores_table(model, rows: dict, extra: dict | None = None) -> str:
    """A CSV of scores in SD (``model``: a :class:`~facetex.stats.model.FaceModel`): a row per face, a column
    per part's component (and any ``extra`` columns)."""
    head = ["face"] + [f"{p}_PC{i + 1}" for p in model.parts for i in range(model.parts[p].n_components)] + \
        list(extra or {})
    out = [",".join(head)]
    for k, (name, scores) in enumerate(rows.items()):
        vals = [f"{x:.6g}" for p in model.parts for x in scores[p]]
        vals += ["" if math.isnan(v[k]) else f"{v[k]:g}" for v in (extra or {}).values()]
        out.append(",".join([name] + vals))
    return "\n".join(out) + "\n"


def _build_outputs(inputs, output, values):
    out = Path(output)
    return [out, out.with_suffix(".vars.csv"), out.with_suffix(".scores.csv")]


def _run_build(inputs, output, values, ctx) -> Result:
    from facetex.core.files import atomic_write_bytes, make_folder
    from facetex.stats.model import model_build, read_covariates

    out = Path(output)
    if out.suffix != ".npz":
        raise FacetexError("the model file's name must end in .npz", out)
    members = faces(inputs, values, ctx)
    parts = list(values["parts"])
    covariates = None
    if values["covariates"]:  # checked before the long part
        covariates, levels, missing = read_covariates(values["covariates"], [f.name for f in members],
                                                      values["id_column"])
    make_folder(out.parent if str(out.parent) else ".")
    t0 = time.perf_counter()
    model = model_build(members, parts=parts, variance=values["variance"], covariates=covariates,
                        workers=ctx.settings.workers, progress=ctx.progress)
    if values["covariates"]:
        model.levels = levels
        for name in levels:
            ctx.say(f"  {name}: {levels[name][0]} = 0, {levels[name][1]} = 1 (--along {name}={levels[name][1]} "
                    f"moves towards {levels[name][1]})")
    model.save(out)
    vars_rows = ["part,PC,variance,percent,cumulative"] + [f"{p},{i},{v:.6g},{pc:.3f},{cum:.3f}"
                                                            for p, i, v, pc, cum in model.variance_rows()]
    atomic_write_bytes(out.with_suffix(".vars.csv"), ("\n".join(vars_rows) + "\n").encode())
    rows = {n: {p: model.parts[p].to_sd(model.scores[p][k]) for p in model.parts} for k, n in enumerate(model.names)}
    atomic_write_bytes(out.with_suffix(".scores.csv"), scores_table(model, rows, model.covariates).encode())
    kept = ", ".join(f"{p} {m.n_components} PCs" for p, m in model.parts.items())
    gaps = "".join(f"; {c}: {n} faces without a value" for c, n in (missing.items() if values["covariates"]
                                                                    else ()) if n)
    ctx.say(f"modelled {len(members)} faces ({kept}) in {time.perf_counter() - t0:.1f} s; wrote {out}, "
            f"{out.with_suffix('.vars.csv').name}, {out.with_suffix('.scores.csv').name}{gaps}")
    return Result(_build_outputs(inputs, output, values))


BUILD = declare(Verb(
    "model build", "build a model of delineated faces", "all",
    Inputs("faces", metavar="FACE", help="delineated face images, or folders of them"),
    (Param("parts", names(), PARTS, "which parts (default all three)", metavar="PARTS"),
     Param("variance", number(0.0001, 1), 0.98, "fraction of each part's variance to keep"),
     Param("covariates", optional(path()), None, "a table of covariates per face (ages, ratings...)", role="file",
           metavar="CSV"),
     Param("id_column", text(False), "face_id", "the CSV column naming the faces (default face_id)"),
     *common("layout", "skip_bad", "workers", "max_pixels")),
    _run_build, _build_outputs, output=".npz",
    examples=("facetex model build london/ -o london.npz --covariates london_info.csv --id-column face_id",
              "facetex model build faces/*.jpg -o shape_only.npz --parts shape"),
    description="PCA of shape, colour and wavelet-magnitude texture in the mean-shape frame. Faces are matched to "
                "covariate rows by their stem or the part before its first '_' (001 matches 001_03.jpg); empty "
                "and NA cells are missing values.",
    output_help="the model; MODEL.vars.csv and MODEL.scores.csv are written beside it"))


def _run_project(inputs, output, values, ctx) -> Result:
    from facetex.stats.model import model_project

    from facetex.core.files import atomic_write_bytes, make_folder

    model = load_face_model(values["model"], ctx)
    out = Path(output)
    if out.suffix.lower() != ".csv":
        raise FacetexError("the scores file's name must end in .csv", out)
    members = faces(inputs, values, ctx)
    make_folder(out.parent if str(out.parent) else ".")
    rows = model_project(model, members, workers=ctx.settings.workers)
    atomic_write_bytes(out, scores_table(model, rows).encode())
    ctx.say(f"projected {len(members)} faces onto {values['model']}; wrote {out} (scores in SD units)")
    return Result([out])


PROJECT = declare(Verb(
    "model project", "scores of faces on a model (a CSV, in SD units)", "all",
    Inputs("faces", metavar="FACE"), (MODEL, *common("layout", "skip_bad", "workers", "max_pixels")),
    _run_project, lambda inputs, output, values: [Path(output)], output=".csv",
    examples=("facetex model project london.npz new_faces/ -o new_scores.csv",),
    description="project faces onto a model's shape, colour and texture components", output_help="SCORES.csv"))


def _run_direction(inputs, output, values, ctx) -> Result:
    from facetex.stats.model import FaceModel, model_direction

    model = FaceModel.load(values["model"])
    covariate = values["covariate"]
    report = model_direction(model, covariate, repeats=values["repeats"], log=values["log"])
    missing = f", {report['missing']} without (left out)" if report["missing"] else ""
    ctx.show(f"{covariate}: {report['n']} faces with a value{missing}")
    if values["log"]:
        ctx.show(f"  (cross-validated prediction of log {covariate}, reported in {covariate}'s units)")
    for combo, res in report["parts"].items():
        fig = f"AUC {res['auc']:.3f}" if "auc" in res else \
            f"r {res['r']:.2f}, MAE {res['mae']:.2f} (predicting the mean: {res['mae_mean']:.2f})"
        ctx.show(f"  {combo:26s} {fig}")
    ctx.show(f"  the predictor sees {report['sees']:.2f} of the average difference per unit {covariate} ('--along' "
          "scales to what it sees)")
    target = Path(output) if output else Path(values["model"])
    if target.suffix != ".npz":
        raise FacetexError("the model file's name must end in .npz", target)
    model.save(target)
    ctx.say(f"stored the {covariate} direction of every part in {target}")
    return Result([target])


DIRECTION = declare(Verb(
    "model direction", "predict a covariate from the model and store how faces change with it", "all",
    Inputs("none", minimum=0, maximum=0, metavar=""),
    (MODEL, Param("covariate", text(False), help="the covariate (a column of the model's covariates)"),
     Param("repeats", whole(1, 1000), 20, "repeats of the 5-fold CV (default 20)", metavar="N"),
     Param("log", switch(), False, "report the prediction of log(covariate) (positive, skewed covariates such as "
           "age; the stored predictor that scales --along steps stays linear in the covariate's units)",
           role="switch"), *common("max_pixels")),
    _run_direction, lambda inputs, output, values: [Path(output) if output else Path(values["model"])],
    output=".npz", output_optional=True,
    output_help="write the model with the new direction here (default: update MODEL.npz itself)",
    examples=("facetex model direction london.npz --covariate face_age",
              "facetex model direction london.npz --covariate face_age -o london_age.npz"),
    description="cross-validated prediction of a covariate (r, MAE; AUC for two levels) per part and combined, and "
                "the co-variation direction (Blanz & Vetter) stored in the model"))


def _pcs(part):
    return Param(f"{part}_pc", text(), None, f"{part} component K (from 1) at SD standard deviations (repeatable)",
                 metavar="K=SD", repeat=True)


def _run_render(inputs, output, values, ctx) -> Result:
    from facetex.stats.model import model_render

    from facetex.io.faces import write_face
    from facetex.verbs.fanout import output_pair

    model = load_face_model(values["model"], ctx)
    out_img, out_tem = output_pair(output, [Path(values["model"])])
    face = model_render(model, shape_pc=values["shape_pc"] or (), colour_pc=values["colour_pc"] or (),
                        texture_pc=values["texture_pc"] or (), clamp=values["clamp"])
    write_face(out_img, face)
    ctx.say(f"rendered {out_img} (+ {out_tem.name}) from {values['model']}")
    return Result([out_img, out_tem])


RENDER = declare(Verb(
    "model render", "the face at a point of model space", "all", Inputs("none", minimum=0, maximum=0, metavar=""),
    (MODEL, _pcs("shape"), _pcs("colour"), _pcs("texture"),
     Param("clamp", switch(), True, "do not limit values to +-3 SD", role="switch", inverted="--no-clamp"),
     *common("max_pixels")),
    _run_render, lambda inputs, output, values: [Path(output), tem_path_for(output)], output="image",
    examples=("facetex model render london.npz -o mean.png",
              "facetex model render london.npz --shape-pc 1=2 --texture-pc 1=-1.5 -o face.png"),
    description="render a face from the model: mean shape-free image, colour change in Lab, subbands rescaled to "
                "the texture model's magnitudes (eq. 8), warped into the shape model's instance; values in SD, "
                "clamped to +-3"))


def _run_modes(inputs, output, values, ctx) -> Result:
    from facetex.stats.model import model_modes

    from facetex.io.images import write_image
    from facetex.verbs.fanout import output_pair

    model = load_face_model(values["model"], ctx)
    out, _ = output_pair(output, [Path(values["model"])])
    write_image(out, model_modes(model, n=values["n"], sd=values["sd"]))
    ctx.say(f"wrote {out}: the first {values['n']} modes of {', '.join(model.parts)} at -{values['sd']:g}, 0, "
            f"+{values['sd']:g} SD, and a scree plot")
    return Result([out])


MODES = declare(Verb(
    "model modes", "a sheet of each part's first modes at -2, 0, +2 SD and a scree plot", "all",
    Inputs("none", minimum=0, maximum=0, metavar=""),
    (MODEL, Param("n", whole(1, 50), 5, "modes per part (default 5)", metavar="N"),
     Param("sd", number(0.0001, 10), 2.0, "how far along each mode (default 2 SD)", metavar="SD"),
     *common("max_pixels")),
    _run_modes, lambda inputs, output, values: [Path(output)], output="image",
    examples=("facetex model modes london.npz -o modes.png --n 5",),
    description="a contact sheet of the first modes of every part and a scree plot"))


def _sample_outputs(inputs, output, values):
    return [q for k in range(values["n"]) for q in (Path(output) / f"sample_{k + 1:04d}.png",
                                                    Path(output) / f"sample_{k + 1:04d}.tem")]


def _run_sample(inputs, output, values, ctx) -> Result:
    from facetex.stats.model import model_sample

    from facetex.core.files import make_folder
    from facetex.io.faces import write_face

    model = load_face_model(values["model"], ctx)
    folder = make_folder(output)
    for k, sampled in enumerate(model_sample(model, values["n"], seed=values["seed"])):
        write_face(folder / f"sample_{k + 1:04d}.png", sampled)
    ctx.say(f"wrote {values['n']} sampled faces to {folder} (seed {values['seed']})")
    return Result(_sample_outputs(inputs, output, values))


SAMPLE = declare(Verb(
    "model sample", "plausible new faces drawn from the model's distribution", "all",
    Inputs("none", minimum=0, maximum=0, metavar=""),
    (MODEL, Param("n", whole(1, 100000), help="how many faces", flags=("-n",), metavar="N"),
     Param("seed", whole(), 0, "random seed (default 0): the same seed, the same faces", metavar="SEED"),
     *common("max_pixels")),
    _run_sample, _sample_outputs, output="folder",
    examples=("facetex model sample london.npz -n 20 --seed 1 -o samples/",),
    description="render N faces whose scores are drawn from the model's normal distribution (each component "
                "independent, clamped to +-3 SD)"))


# --------------------------------------------------------------------------- model compare

COMPARE_FIGURES = ("texture_effects", "shape_effects", "scale_profile", "prototype_texture")
EFFECT_COLUMNS = ("part", "feature", "effect", "p", "q", "p_fwe", "level", "orientation", "cell_row", "cell_col",
                  "channel", "point", "component")


def _compare_figures(values) -> tuple[str, ...]:
    return COMPARE_FIGURES if values["source"] is not None else COMPARE_FIGURES[:-1]


def _compare_outputs(inputs, output, values):
    return [Path(output) / "effects.csv"] + [Path(output) / f"{n}.png" for n in _compare_figures(values)]


def _run_compare(inputs, output, values, ctx) -> Result:
    import numpy as np

    from facetex.core.files import atomic_write_bytes, make_folder
    from facetex.io.images import write_image
    from facetex.stats.compare import effect_figures, model_compare
    from facetex.stats.model import read_covariates

    model = load_face_model(values["model"], ctx)
    if values["covariates"]:  # a table of the study's own, for the model's members
        table, levels, _ = read_covariates(values["covariates"], model.names, values["id_column"])
        import copy

        model = copy.copy(model)
        model.covariates = dict(model.covariates, **table)
        model.levels = dict(model.levels, **levels)
    protos = {k: face(values[k], values) if values[k] is not None else None for k in ("source", "destination")}
    result = model_compare(model, values["covariate"], adjust=values["adjust"] or (),
                           permutations=values["permutations"], seed=values["seed"], below=values["below"],
                           above=values["above"], quantile=values["quantile"], **protos)
    out = Path(output)
    make_folder(out)
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    columns = EFFECT_COLUMNS + (("prototypes",) if result.prototype_difference is not None else ())
    writer.writerow(columns)
    for row in result.rows():
        writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in (row.get(c, "") for c in columns)])
    atomic_write_bytes(out / "effects.csv", buf.getvalue().encode())
    figures = effect_figures(result, model)
    for name in _compare_figures(values):
        if name in figures:
            write_image(out / f"{name}.png", figures[name])
    ctx.say(f"{values['covariate']} ({result.contrast}; {result.n} faces, {result.permutations} permutations"
             + (f", adjusted for {', '.join(result.adjusted)}" if result.adjusted else "") + "):")
    for k, fam in enumerate(result.families):
        found, strict = int(np.sum(result.q[k] < 0.05)), int(np.sum(result.p_fwe[k] < 0.05))
        ctx.say(f"  {fam.part:18s} {len(fam.labels):5d} features, {found:5d} with q < 0.05, "
                f"{strict:5d} family-wise p < 0.05" + (f"; the prototypes' difference agrees r = "
                                                       f"{result.agreement[k]:+.2f}" if result.agreement else ""))
    ctx.say(f"wrote {out / 'effects.csv'} and {len(figures)} figures")
    return Result([out / "effects.csv"] + [out / f"{n}.png" for n in _compare_figures(values) if n in figures])


COMPARE = declare(Verb(
    "model compare", "where and at which scale the model's faces differ with a covariate, with permutation "
    "statistics", "all", Inputs("none", minimum=0, maximum=0, metavar=""),
    (MODEL, Param("covariate", text(False), help="the covariate: a column of the model's covariates, or of "
                  "--covariates"),
     Param("covariates", optional(path()), None, "a table of covariates for the model's faces (default: those the "
           "model was built with)", role="file", metavar="CSV"),
     Param("id_column", text(False), "face_id", "the CSV column naming the faces (default face_id)"),
     Param("adjust", names(), None, "covariates to adjust for (Freedman-Lane permutation; comma-separated)",
           metavar="NAMES"),
     Param("permutations", whole(1, 1_000_000), 1000, "permutations of the covariate (default 1000)", metavar="N"),
     Param("seed", whole(0), 0, "seed of the permutations (default 0)", metavar="N"),
     Param("below", optional(number()), None, "two groups of a numeric covariate: at or below this ...",
           metavar="X"),
     Param("above", optional(number()), None, "... against at or above this", metavar="Y"),
     Param("quantile", optional(number(0.0001, 0.5)), None, "two groups: the lowest and the highest Q of the faces",
           metavar="Q"),
     Param("source", optional(path()), None, "the prototypes' side: a source prototype (say young.png) ...",
           role="face", flags=("--from",), metavar="SRC", aliases=("from",)),
     Param("destination", optional(path()), None, "... and a destination (old.png): their difference is measured on "
           "the same features and set against the members' effects", role="face", flags=("--to",), metavar="DST",
           aliases=("to",)),
     *common("max_pixels")),
    _run_compare, _compare_outputs, output="folder",
    examples=("facetex model compare london.npz --covariate face_age -o age_effects/",
              "facetex model compare london.npz --covariate face_age --adjust face_gender -o age_effects/",
              "facetex model compare london.npz --covariate face_age --below 22 --above 35 -o young_old/",
              "facetex model compare london.npz --covariate face_age --from young.png --to old.png -o age_effects/"),
    description="effects per feature (shape points, colour cells in Lab, texture subbands per cell and over the "
                "face, every component): the correlation with a numeric covariate, the standardised mean "
                "difference between two levels; p by permutation, q (false discovery rate) and family-wise p "
                "(maximum statistic) per family. Writes DIR/effects.csv and its figures."))
