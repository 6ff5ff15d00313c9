"""Faces from files and back: an image with its ``.tem`` beside it, one or many.

- :func:`read_face`: one face (the template read and checked now, the pixels when needed);
- :func:`expand_inputs`, :func:`read_faces`: paths, folders standing for their images, a
  file named twice kept once; bad faces collected, then skipped or refused all at once;
- :func:`write_face`: an image and its ``.tem`` as one unit.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from facetex.core.errors import FacetexError
from facetex.io.images import read_image, read_image_cached, read_image_native
from facetex.io.names import IMAGE_SUFFIXES, same_file_key, tem_path_for
from facetex.io.tem import read_tem
from facetex.types.face import Face, check_face_size, check_points
from facetex.types.layout import Layout, load_layout


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """``(height, width)`` of an image file from its header, without decoding.

    Also refuses, cheaply, what would fail later: an image over the size
    limit, and a truncated or damaged PNG or JPEG (about 1 ms a face).
    """
    import io

    from facetex.io.images import check_size, check_structure, header_size
    from facetex.core.files import read_bytes

    path = Path(path)
    data = read_bytes(path)
    if not data:
        raise FacetexError("image file is empty", path)
    size = header_size(io.BytesIO(data))
    if size is None:  # not a format Pillow knows: decode it
        return read_image(path).shape[:2]
    check_size(size, path)
    check_structure(data, path)
    return size


def read_face(image_path: str | os.PathLike, tem_path: str | os.PathLike | None = None,
              *, load: bool = False, layout: Layout | str | os.PathLike | None = None) -> Face:
    """A :class:`Face` from an image file and its ``.tem`` (default: beside the image).

    The template is read and checked against the image size now; the pixels
    are read now only if ``load`` is true, otherwise when first needed.
    Raises :class:`FacetexError` naming the file at fault.

    Parameters
    ----------
    image_path : str or path
        The image (JPEG, PNG, TIFF or BMP; 8-bit sRGB).
    tem_path : str or path, optional
        The template (default: beside the image, same stem, ``.tem``).
    load : bool, optional
        Decode the pixels now (a face used many times), not when first needed.
    layout : Layout, str or path, optional
        The template's layout: a :class:`~facetex.types.layout.Layout`, a shipped name (``"frl_189"``)
        or a layout file; by default the shipped one with that many points.

    Returns
    -------
    Face
        Points ``(x, y)`` pixels, origin top-left, as in the file.

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> face = ft.read_face(training_templates.path("demo/young.png"))
    >>> face.size, face.template.n_points, face.layout.name, face.image is None
    ((600, 600), 189, 'frl_189', True)
    """
    lay = None if layout is None else load_layout(layout)
    image_path = Path(image_path)
    tem_path = tem_path_for(image_path) if tem_path is None else Path(tem_path)
    if not image_path.exists():
        raise FacetexError("image not found", image_path)
    if not tem_path.exists():
        raise FacetexError(f"no template beside the image (expected {tem_path.name})", image_path)
    template = read_tem(tem_path)
    if lay is not None and lay.n_points != template.n_points:
        raise FacetexError(f"template has {template.n_points} points but the layout {lay.name} has "
                           f"{lay.n_points}", tem_path)
    if load:
        img = read_image(image_path)
        check_face_size(img.shape[:2], image_path)
        check_points(template, img.shape[:2], tem_path)
        return Face(template, img, image_path, layout=lay)
    size = image_size(image_path)
    check_face_size(size, image_path)
    check_points(template, size, tem_path)
    return Face(template, None, image_path, size, lay, reader=read_pixels)


def read_pixels(path: Path, native: bool = False) -> np.ndarray:
    """The reader of faces from files: :func:`~facetex.io.images.read_image_cached`, or with ``native``
    :func:`~facetex.io.images.read_image_native` (an 8-bit file stays uint8, uncached)."""
    return read_image_native(path) if native else read_image_cached(path)


def write_face(image_path: str | os.PathLike, face: Face) -> None:
    """Write ``face`` as an image and its ``.tem`` beside it (same stem), as one unit.

    Both files appear together or not at all (:func:`~facetex.core.files.atomic_write_files`).

    Parameters
    ----------
    image_path : str or path
        The image to write; its suffix picks the format (.png, .jpg, .tif, .bmp). A PNG also carries a
        prototype's member regions and, in a job, how it was made.
    face : Face

    Returns
    -------
    None

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import facetex as ft
    >>> out = Path(tempfile.mkdtemp()) / "young.png"
    >>> ft.write_face(out, ft.shipped_prototype("young"))
    >>> sorted(p.name for p in out.parent.iterdir())
    ['young.png', 'young.tem']
    """
    from facetex.core.files import atomic_write_files
    from facetex.io.images import check_image_name, encode_image
    from facetex.io.tem import format_tem

    image_path = Path(image_path)
    if not np.isfinite(face.template.points).all():
        raise FacetexError("refusing to write non-finite point coordinates", tem_path_for(image_path))
    try:  # what facetex writes, facetex reads: the readers' rule, applied before anything is written
        check_points(face.template, face.size, tem_path_for(image_path))
    except FacetexError as exc:
        raise FacetexError(f"refusing to write a template no reader would accept: {exc.reason}",
                           tem_path_for(image_path)) from None
    chunks = {}
    if face.regions is not None:  # a prototype's member regions travel inside its PNG
        kind, body = face.regions.png_chunk()
        chunks[kind] = body
    data = encode_image(face.pixels(), check_image_name(image_path), chunks)
    atomic_write_files({image_path: data, tem_path_for(image_path): format_tem(face.template).encode("utf-8")})




def folder_images(folder: Path, with_template: bool = False, recursive: bool = False,
                  skip: Iterable[Path] = ()) -> list[Path]:
    """The images in ``folder`` (sorted, hidden files left out; with a ``.tem`` beside them, if asked).

    With ``recursive``, those of its subfolders too (each folder's after its parent's), leaving out hidden
    folders, symbolic links to folders (they may lead back up) and the folders in ``skip`` (where the
    command writes: its outputs are not its inputs)."""
    folder = Path(folder)
    found = sorted(q for q in folder.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES and q.is_file()
                   and not q.name.startswith(".") and (not with_template or tem_path_for(q).exists()))
    if recursive:
        skip = {Path(s).resolve() for s in skip}
        for sub in sorted(q for q in folder.iterdir() if q.is_dir() and not q.name.startswith(".")
                          and not q.is_symlink() and q.resolve() not in skip):
            found += folder_images(sub, with_template, recursive=True, skip=skip)
    return found


def expand_inputs(paths: Iterable[str | os.PathLike], with_template: bool = False,
                  warn: Callable[[str], None] | None = None, repeats: str = "once",
                  recursive: bool = False, skip: Iterable[Path] = ()) -> list[Path]:
    """Paths as given, each folder replaced by its images (sorted; with a ``.tem`` beside, if asked; with
    ``recursive``, its subfolders' too, except those in ``skip``: see :func:`folder_images`).

    A file named twice is kept once (``warn`` is told), or with ``repeats="count"`` as often as it is named
    (a WebMorph batch average weights a face so).
    """
    out, seen = [], set()
    for p in map(Path, paths):
        if p.is_dir():
            found = folder_images(p, with_template, recursive, skip)
            if not found:
                subs = [q for q in p.iterdir() if q.is_dir() and not q.name.startswith(".") and not q.is_symlink()]
                raise FacetexError("folder holds no " + ("delineated " if with_template else "") + "images" + (
                    f" (its {len(subs)} subfolder{'s' * (len(subs) != 1)} "
                    f"{'are' if len(subs) != 1 else 'is'} not searched: name them, or pass --recursive)"
                    if subs and not recursive else " (nor do its subfolders)" if subs else ""), p)
        else:
            found = [p]
        for q in found:
            key = same_file_key(q)
            if key in seen and repeats != "count":
                if warn:
                    warn(f"{q}: listed more than once; used once")
                continue
            seen.add(key)
            out.append(q)
    return out


def read_faces(paths: Iterable[str | os.PathLike], *, skip_bad: bool = False, layout=None,
               warn: Callable[[str], None] | None = None, repeats: str = "once", recursive: bool = False):
    """The :class:`~facetex.types.face.Face` of every input (templates read and checked, pixels on disk).

    With ``skip_bad`` every bad face is reported through ``warn`` and left
    out. Otherwise one bad face raises its own :class:`FacetexError`; several
    are each reported, then one error says how many.

    Parameters
    ----------
    paths : iterable of str or path
        Images (each with its ``.tem`` beside it) or folders of them (their delineated images, sorted).
    skip_bad : bool, optional
        Leave out faces that cannot be read, reporting each.
    layout : Layout, str or path, optional
        As for :func:`read_face`.
    warn : callable, optional
        ``warn(line)``: where skipped faces are reported (default: the run's report, standard error).
    repeats : {"once", "count"}, optional
        A face named twice: used once with a warning (default), or each time it is named.
    recursive : bool, optional
        Also take the delineated images in a folder's subfolders (default: the folder's own only).

    Returns
    -------
    list of Face
        Pixels still on disk (read when first needed).

    Examples
    --------
    >>> import facetex as ft
    >>> import training_templates
    >>> faces = ft.read_faces([training_templates.path("demo")])
    >>> [f.name for f in faces]
    ['old', 'old_textured', 'young', 'young_textured']
    """
    from facetex.io.faces import read_face

    warn = warn or _stderr
    paths = expand_inputs(paths, with_template=True, warn=warn, repeats=repeats, recursive=recursive)
    faces, bad = [], []
    for p in paths:
        try:
            faces.append(read_face(p, layout=layout))
        except FacetexError as exc:
            bad.append(exc)
            if skip_bad:
                warn(f"skipped: {exc}")
    if bad and not skip_bad:
        if len(bad) == 1:
            raise FacetexError(bad[0].reason, bad[0].path, hint="skip_bad")
        for exc in bad:
            warn(f"error: {exc}")
        raise FacetexError(f"{len(bad)} of {len(paths)} faces are unusable", hint="skip_bad")
    return faces


def _stderr(line: str) -> None:
    print(f"facetex: {line}", file=sys.stderr)


def shipped_prototype(name: str) -> Face:
    """A prototype that ships with facetex (``"young"``, ``"old"``, ``"young_textured"``, ``"old_textured"``),
    built from the Face Research Lab London Set (see ``training_templates/NOTICE``), in memory.

    Parameters
    ----------
    name : {"young", "old", "young_textured", "old_textured"}
        The 23 faces aged 22 or less and the 17 aged 35 or more; plain blends or texture-enhanced
        (eq. 6-8).

    Returns
    -------
    Face
        600 x 600 pixels, 189 points (``frl_189``), the members' regions carried.

    Examples
    --------
    >>> young = shipped_prototype("young_textured")
    >>> young.template.n_points, young.layout.name
    (189, 'frl_189')
    """
    import training_templates

    if name not in ("young", "old", "young_textured", "old_textured"):
        raise FacetexError(f"no shipped prototype {name!r} (young, old, young_textured, old_textured)", param="name")
    return read_face(training_templates.path(f"demo/{name}.png"), load=True)
