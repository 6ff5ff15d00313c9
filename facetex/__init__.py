"""facetex: facial prototypes and transforms with wavelet texture.

After Tiddeman, Burt & Perrett, "Prototyping and Transforming Facial Textures
for Perception Research", IEEE CG&A 21(5), 2001.

Points are ``(x, y)`` pixels, origin top-left (as in ``.tem`` files); images
are float32 RGB in [0, 1].
"""

from facetex.geometry.alignment import mean_shape, procrustes, similarity_fit
from facetex.core.errors import FacetexError
from facetex.types.face import Face
from facetex.io.faces import read_face, write_face
from facetex.io.images import read_image, write_image
from facetex.geometry.affine import align, align_faces, crop, pad, resize, rotate
from facetex.types.layout import Layout, load_layout
from facetex.geometry.masks import mask
from facetex.synthesis.mirror import mirror, symmetrise
from facetex.synthesis.morph import caricature, continuum, loop, morph
from facetex.types.options import TextureOptions, WarpOptions
from facetex.synthesis.prototype import average
from facetex.types.template import Line, Template
from facetex.io.tem import read_tem, write_tem
from facetex.synthesis.transform import transform, transformed_shape
from facetex.geometry.warp import Mesh, warp

__version__ = "0.1.0"

__all__ = [
    "Face", "FacetexError", "Layout", "Line", "Mesh", "Template", "TextureOptions", "WarpOptions", "align",
    "align_faces", "average", "caricature", "continuum", "crop", "load_layout", "loop", "mask", "mean_shape",
    "mirror", "morph", "pad", "procrustes", "read_face", "read_image", "read_tem", "resize", "rotate",
    "similarity_fit", "symmetrise", "transform", "transformed_shape", "warp", "write_face", "write_image",
    "write_tem",
]
