"""facetex: facial prototypes and transforms with wavelet texture.

After Tiddeman, Burt & Perrett, "Prototyping and Transforming Facial Textures
for Perception Research", IEEE CG&A 21(5), 2001.

Points are ``(x, y)`` pixels, origin top-left (as in ``.tem`` files); images
are float32 RGB in [0, 1].
"""

from .alignment import mean_shape, procrustes, similarity_fit
from .errors import FacetexError
from .face import Face, read_face, write_face
from .imageio import read_image, write_image
from .geometry import align, align_faces, crop, pad, resize, rotate
from .layout import Layout, load_layout
from .masks import mask
from .mirror import mirror, symmetrise
from .morph import caricature, continuum, loop, morph
from .options import TextureOptions, WarpOptions
from .prototype import average
from .template import Line, Template, read_tem, write_tem
from .transform import transform, transformed_shape
from .warp import Mesh, warp

__version__ = "0.1.0"

__all__ = [
    "Face", "FacetexError", "Layout", "Line", "Mesh", "Template", "TextureOptions", "WarpOptions", "align",
    "align_faces", "average", "caricature", "continuum", "crop", "load_layout", "loop", "mask", "mean_shape",
    "mirror", "morph", "pad", "procrustes", "read_face", "read_image", "read_tem", "resize", "rotate",
    "similarity_fit", "symmetrise", "transform", "transformed_shape", "warp", "write_face", "write_image",
    "write_tem",
]
