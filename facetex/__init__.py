"""facetex: facial prototypes and transforms with wavelet texture.

After Tiddeman, Burt & Perrett, "Prototyping and Transforming Facial Textures
for Perception Research", IEEE CG&A 21(5), 2001.

Points are ``(x, y)`` pixels, origin top-left (as in ``.tem`` files); images
are float32 RGB in [0, 1].
"""

from .align import mean_shape, procrustes, similarity_fit
from .errors import FacetexError
from .face import Face, read_face, write_face
from .imageio import read_image, write_image
from .layout import Layout, load_layout
from .prototype import average
from .template import Line, Template, read_tem, write_tem
from .transform import transform, transformed_shape
from .warp import Mesh, warp

__version__ = "0.1.0"

__all__ = [
    "Face", "FacetexError", "Layout", "Line", "Mesh", "Template", "average", "load_layout", "mean_shape",
    "procrustes", "read_face", "read_image", "read_tem", "similarity_fit", "transform", "transformed_shape",
    "warp", "write_face", "write_image", "write_tem",
]
