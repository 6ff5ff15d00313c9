"""Sphinx directives that write docs pages from the code, so that they cannot drift from it.

``.. facetex-options::`` is a table of every verb's parameters (flag, job key, default, help), read from the
verb registry; ``.. facetex-api::`` documents every public name of :mod:`facetex`, grouped by the layer that
defines it, from its docstring.
"""

from __future__ import annotations

import inspect

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective


def _default(p) -> str:
    from facetex.verbs.registry import REQUIRED

    if p.default is REQUIRED:
        return "required"
    if p.default is None:
        return ""
    if isinstance(p.default, bool):
        return "on" if p.default else "off"
    if isinstance(p.default, (list, tuple)):
        return ",".join(str(x) for x in p.default)
    return str(p.default)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


class Options(SphinxDirective):
    """Every verb's options, one table per verb."""

    def run(self):
        from facetex.verbs import verb, verbs

        lines: list[str] = []
        for name in verbs():
            v = verb(name)
            lines += [f".. rubric:: facetex {name}", "", _cell(v.summary), "",
                      ".. list-table::", "   :header-rows: 1", "   :widths: 22 18 12 48", "",
                      "   * - command line", "     - job key / Python keyword", "     - default", "     - meaning"]
            for p in v.params:
                flag = p.flag if p.cli else "(job only)"
                if p.positional:
                    flag = p.metavar or p.name.upper()
                if p.role == "switch" and p.inverted:
                    flag = p.inverted
                key = p.name if not p.setting else f"{p.name} (a setting of the run)"
                lines += [f"   * - ``{flag}``", f"     - ``{key}``", f"     - {_cell(_default(p)) or ' '}",
                          f"     - {_cell(p.help) or ' '}"]
            lines.append("")
        return _parse(self, lines)


#: The reference's sections: which public names each holds (every name of facetex.__all__ once).
SECTIONS = (
    ("Faces and files", ("Face", "Template", "Line", "Layout", "load_layout", "read_face", "read_faces",
                         "write_face", "read_image", "write_image", "read_tem", "write_tem", "shipped_prototype")),
    ("Prototypes and transforms", ("average", "transform", "transformed_shape", "caricature", "morph",
                                   "continuum", "loop", "mirror", "symmetrise", "symmetrize")),
    ("Stimulus verbs", ("mask", "align", "crop", "pad", "resize", "rotate", "draw", "label", "sheet",
                        "texture_plot")),
    ("Geometry", ("warp", "Mesh", "procrustes", "mean_shape", "similarity_fit")),
    ("Delineation", ("delineate", "train_asm", "eval_asm")),
    ("The statistical face model", ("FaceModel", "PCAModel", "model_build", "model_project", "model_direction",
                                    "model_render", "model_modes", "model_sample", "model_compare")),
    ("The run", ("Context", "Settings", "FacetexError")),
)


class Api(SphinxDirective):
    """The public names, each from its own docstring."""

    def run(self):
        import facetex

        listed = [n for _, names in SECTIONS for n in names]
        missing = sorted(set(facetex.__all__) - set(listed))
        if missing:
            raise self.error(f"public names missing from the API reference: {', '.join(missing)}")
        lines: list[str] = []
        for title, names in SECTIONS:
            lines += [title, "-" * len(title), ""]
            for n in names:
                obj = getattr(facetex, n)
                where = f"{obj.__module__}.{obj.__qualname__}"
                kind = "autoclass" if inspect.isclass(obj) else "autofunction"
                if where.rsplit(".", 1)[-1] != n:  # an alias (symmetrize)
                    lines += [f".. py:function:: facetex.{n}", "", f"   The same function as :func:`{where}`.", ""]
                    continue
                lines += [f".. {kind}:: {where}", ""]
                if kind == "autoclass":
                    lines += ["   :members:", ""]
        return _parse(self, lines)


def _parse(directive, lines):
    node = nodes.section()
    node.document = directive.state.document
    directive.state.nested_parse(StringList(lines, source="facetex_docs"), directive.content_offset, node,
                                 match_titles=True)
    return node.children


def setup(app):
    app.add_directive("facetex-options", Options)
    app.add_directive("facetex-api", Api)
    return {"parallel_read_safe": True, "version": "1"}
