"""Piecewise-linear image warping over a Delaunay triangulation.

A warp moves an image so that its template points ``src`` land on ``dst``.
It is computed backwards: for every output pixel we find the destination
triangle it lies in and map it, with that triangle's affine map, to a
position in the source image, which is then sampled bilinearly
(``cv2.remap``).

- **No holes.** Anchors on the output border (``ANCHORS_PER_SIDE`` per side)
  join the triangulation, so every output pixel lies in some triangle. The
  anchors' source positions follow the least-squares similarity that takes
  ``dst`` to ``src``: away from the face, the image moves rigidly with it.
- **No folds.** A triangle *folds* when its orientation differs between
  destination and source, which would map two output regions onto one source
  region. Folded triangles are repaired by moving the source position of their
  vertices: first (up to ``SMOOTH_ROUNDS`` rounds) each such vertex takes the
  mean displacement of its neighbours; if folds remain, their displacement from
  the border similarity is halved each round, which ends at the (fold-free)
  similarity itself. The repaired map is one-to-one; template points inside a
  repaired region are then matched approximately, not exactly.
- **One triangulation, reused.** :class:`Mesh` holds everything that depends
  on the destination only (triangles, the per-pixel triangle labels, the pixel
  grid), so warping many faces into one prototype shape pays for it once.

Coordinates: ``(x, y)`` pixels, origin top-left, pixel centres at integers.
"""

from __future__ import annotations

import cv2
import numpy as np

from facetex.geometry import alignment as align

ANCHORS_PER_SIDE = 8
SMOOTH_ROUNDS = 20
_SHRINK_ROUNDS = 40


def border_anchors(height: int, width: int, per_side: int = ANCHORS_PER_SIDE) -> np.ndarray:
    """Points spaced along a rectangle one pixel outside the image, ``(k, 2)`` (x, y)."""
    xs = np.linspace(-1.0, width, per_side + 1)
    ys = np.linspace(-1.0, height, per_side + 1)
    top = np.c_[xs, np.full_like(xs, -1.0)]
    bottom = np.c_[xs, np.full_like(xs, float(height))]
    left = np.c_[np.full_like(ys[1:-1], -1.0), ys[1:-1]]
    right = np.c_[np.full_like(ys[1:-1], float(width)), ys[1:-1]]
    return np.vstack([top, bottom, left, right])


def densify(points: np.ndarray, lines, per_segment: int) -> np.ndarray:
    """Add ``per_segment`` evenly spaced points between consecutive points of each line.

    ``points`` is ``(n, 2)`` (x, y pixels); ``lines`` a sequence of
    :class:`~facetex.types.template.Line`. The result is ``(n + m, 2)``: the original
    points first. Applying it to both shapes of a warp with the same lines gives
    extra correspondences along the contours.
    """
    points = np.asarray(points, dtype=np.float64)
    if per_segment <= 0:
        return points
    fr = (np.arange(1, per_segment + 1) / (per_segment + 1))[:, None]
    extra = []
    for line in lines:
        idx = list(line.indices) + ([line.indices[0]] if line.closed and len(line.indices) > 2 else [])
        for i, j in zip(idx[:-1], idx[1:]):
            if i != j:
                extra.append(points[i] + fr * (points[j] - points[i]))
    return np.vstack([points] + extra) if extra else points


class Mesh:
    """The destination side of a warp: triangulation and per-pixel triangle labels.

    Parameters
    ----------
    dst_points : ndarray, shape (n, 2)
        Destination template points, ``(x, y)`` pixels.
    shape : (height, width)
        Output image size.
    anchors : ndarray, shape (k, 2), optional
        The border anchors (default: :func:`border_anchors` of ``shape``). A
        window of a larger output passes that output's anchors (in window
        coordinates), so its triangles are the larger output's.

    Examples
    --------
    >>> import numpy as np
    >>> dst = np.array([[20.0, 20.0], [60.0, 20.0], [40.0, 60.0]])
    >>> mesh = Mesh(dst, (80, 80))
    >>> mesh.labels.shape, bool((mesh.labels >= 0).all())  # every pixel in a triangle
    ((80, 80), True)
    """

    def __init__(self, dst_points: np.ndarray, shape: tuple[int, int], anchors: np.ndarray | None = None):
        self.shape = (int(shape[0]), int(shape[1]))
        h, w = self.shape
        self.n_points = len(dst_points)
        self.anchors = border_anchors(h, w) if anchors is None else np.asarray(anchors, dtype=np.float64)
        self.vertices = np.vstack([np.asarray(dst_points, dtype=np.float64), self.anchors])
        self.triangles = _orient_ccw(self.vertices, delaunay(self.vertices))
        self.labels = _rasterise(self.vertices, self.triangles, self.shape)
        # Inverse of each destination triangle's homogeneous vertex matrix,
        # so a source triangle gives its affine map by one product.
        D = np.concatenate([self.vertices[self.triangles], np.ones((len(self.triangles), 3, 1))], axis=2)
        self._dst_inv = np.linalg.pinv(D)  # (T, 3, 3); pinv copes with slivers
        self._adjacency = _Adjacency(self.triangles, len(self.vertices))
        self._collapsed = 1e-9 * _signed_area(self.vertices, self.triangles).clip(min=1.0)  # see folded()
        # Each row is a few dozen runs of one triangle; within a run the map is
        # linear in x, so maps are built run by run (np.repeat), not pixel by pixel.
        flat = self.labels.ravel()
        new_run = np.ones(flat.size, dtype=bool)
        new_run[1:] = flat[1:] != flat[:-1]
        new_run[::w] = True
        starts = np.flatnonzero(new_run)
        self._run_tri = flat[starts]
        self._run_len = np.diff(np.append(starts, flat.size))
        self._run_y = (starts // w).astype(np.float32)
        self._x = np.tile(np.arange(w, dtype=np.float32), h)

    # ---------------------------------------------------------------- source side
    def source_vertices(self, src_points: np.ndarray) -> np.ndarray:
        """Source positions of all mesh vertices (points then anchors), folds repaired.

        ``src_points`` is ``(n, 2)`` (x, y pixels in the source image),
        corresponding to the mesh's destination points.
        """
        src_points = np.asarray(src_points, dtype=np.float64)
        if src_points.shape != (self.n_points, 2):
            raise ValueError(f"expected {self.n_points} source points, got {src_points.shape}")
        sim = align.similarity_fit(self.vertices[: self.n_points], src_points)
        src = np.vstack([src_points, align.apply(sim, self.anchors)])
        return self._unfold(src, sim)

    def folded(self, src_vertices: np.ndarray) -> np.ndarray:
        """Boolean ``(T,)``: triangles whose orientation flips (or collapses) in the source."""
        return _signed_area(src_vertices, self.triangles) <= self._collapsed

    def _unfold(self, src: np.ndarray, sim) -> np.ndarray:
        bad = self.folded(src)
        if not bad.any():
            return src
        movable = np.zeros(len(src), dtype=bool)
        movable[: self.n_points] = True
        rigid = align.apply(sim, self.vertices)  # the fold-free similarity map
        disp = src - rigid
        for round_ in range(SMOOTH_ROUNDS + _SHRINK_ROUNDS):
            verts = np.unique(self.triangles[bad])
            verts = verts[movable[verts]]
            if round_ < SMOOTH_ROUNDS:
                disp[verts] = self._adjacency.mean(disp, verts)
            else:
                # Shrink fold vertices and their neighbours toward the similarity.
                ring = np.unique(np.concatenate([verts, self._adjacency.of(verts)[0]]))
                ring = ring[movable[ring]]
                disp[ring] *= 0.5
            src = rigid + disp
            bad = self.folded(src)
            if not bad.any():
                return src
        disp[movable] = 0.0  # last resort: the pure similarity, fold-free by construction
        return rigid + disp

    def maps(self, src_vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``cv2.remap`` maps (two float32 ``(h, w)`` arrays) for the given source vertices."""
        S = src_vertices[self.triangles]  # (T, 3, 2)
        M = np.einsum("tij,tik->tjk", self._dst_inv.transpose(0, 2, 1), S)  # (T, 3, 2): [x y 1] @ M
        coef = np.ascontiguousarray(M.transpose(2, 1, 0).reshape(6, -1), dtype=np.float32)
        ax, bx, cx, ay, by, cy = coef[:, self._run_tri]  # per run: x_src = ax x + (bx y + cx)
        y, n = self._run_y, self._run_len
        mapx = np.repeat(ax, n)
        mapx *= self._x
        mapx += np.repeat(bx * y + cx, n)
        mapy = np.repeat(ay, n)
        mapy *= self._x
        mapy += np.repeat(by * y + cy, n)
        h, w = self.shape
        return mapx.reshape(h, w), mapy.reshape(h, w)

    def warp(self, image: np.ndarray, src_points: np.ndarray, sharp: bool = False) -> np.ndarray:
        """Warp ``image`` (float32 ``(H, W, C)``) whose points are ``src_points`` onto this mesh
        (``sharp``: see :func:`remap`)."""
        mapx, mapy = self.maps(self.source_vertices(src_points))
        return remap(image, mapx, mapy, sharp)


def remap(image: np.ndarray, mapx: np.ndarray, mapy: np.ndarray, sharp: bool = False) -> np.ndarray:
    """Resampling of ``image`` (float32, or uint8 kept as uint8) at ``(mapx, mapy)``; outside, the edge is repeated.

    Bilinear by default. ``sharp=True``: Lanczos (8 x 8), for where the finest
    wavelet level is measured: bilinear interpolation at a half-pixel offset
    removes a third of that level's smoothed magnitude (measured in the face
    model's 448 px frame: log sigma -0.40 to -0.48 after a shape change, -0.07
    to -0.11 with Lanczos), and by an amount that depends on the offset.
    """
    kind = cv2.INTER_LANCZOS4 if sharp else cv2.INTER_LINEAR
    dtype = np.uint8 if image.dtype == np.uint8 else np.float32  # uint8 stays uint8 (rounded)
    out = cv2.remap(np.ascontiguousarray(image, dtype=dtype), mapx, mapy,
                    interpolation=kind, borderMode=cv2.BORDER_REPLICATE)
    return out if out.ndim == image.ndim else out[:, :, None]


def warp_affine(image: np.ndarray, matrix: np.ndarray, size: tuple[int, int], *, inverse: bool = False,
                border: int = cv2.BORDER_REPLICATE, border_value=None) -> np.ndarray:
    """``image`` (float32 ``(H, W[, C])``) under the affine map ``matrix`` (2 x 3), into ``size`` ``(w, h)``.

    ``matrix`` takes source pixels to output pixels (``p' = M[:, :2] p + M[:, 2]``; ``(x, y)`` pixels,
    centres at integers), or output to source with ``inverse``, as ``cv2.warpAffine``'s
    ``WARP_INVERSE_MAP``. Bilinear; ``border`` and ``border_value`` as OpenCV's.

    The same as ``cv2.warpAffine`` to within its own rounding (7e-6 on [0, 1] images), but through
    explicit maps and ``cv2.remap``, which resample every pixel on its own: ``cv2.warpAffine`` steps
    the coordinates block by block, and its float results change with the number of threads.

    >>> import numpy as np
    >>> img = np.arange(12, dtype=np.float32).reshape(3, 4)
    >>> shifted = warp_affine(img, np.array([[1.0, 0, 1], [0, 1, 0]]), (4, 3))  # one pixel to the right
    >>> shifted[0].tolist()
    [0.0, 0.0, 1.0, 2.0]
    """
    M = np.asarray(matrix, np.float64)
    if not inverse:
        M = cv2.invertAffineTransform(M)
    w, h = int(size[0]), int(size[1])
    gx = np.arange(w, dtype=np.float64)[None, :]
    gy = np.arange(h, dtype=np.float64)[:, None]
    mapx = (M[0, 0] * gx + M[0, 1] * gy + M[0, 2]).astype(np.float32)
    mapy = (M[1, 0] * gx + M[1, 1] * gy + M[1, 2]).astype(np.float32)
    kwargs = {} if border_value is None else {"borderValue": border_value}
    return cv2.remap(np.ascontiguousarray(image), mapx, mapy, cv2.INTER_LINEAR, borderMode=border, **kwargs)


def warp(image: np.ndarray, src_points: np.ndarray, dst_points: np.ndarray,
         output_shape: tuple[int, int] | None = None, *, lines=(), densify_lines: int = 0) -> np.ndarray:
    """Warp ``image`` so that its points ``src_points`` move to ``dst_points``.

    Parameters
    ----------
    image : ndarray, shape (H, W, C) or (H, W), float32
        The source image.
    src_points, dst_points : ndarray, shape (n, 2)
        Corresponding points, ``(x, y)`` pixels, origin top-left: in the source
        image and in the output.
    output_shape : (height, width), optional
        Output size; default the source size.
    lines, densify_lines :
        With a template's ``lines`` and ``densify_lines > 0``, that many extra
        correspondences are added per contour segment (see :func:`densify`).

    Returns
    -------
    ndarray, shape (height, width, C), float32
        Every pixel defined (no holes, no NaN), the map one-to-one.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((60, 60, 3), np.float32); img[28:33, 18:23] = 1.0   # a dot at (20, 30)
    >>> src = np.array([[20.0, 30.0], [40.0, 30.0], [30.0, 45.0]])
    >>> out = warp(img, src, src + [10, 0])                             # every point 10 px right
    >>> ys, xs = np.nonzero(out[:, :, 0] > 0.5)
    >>> float(xs.mean()), float(ys.mean())
    (30.0, 30.0)
    """
    if output_shape is None:
        output_shape = image.shape[:2]
    src = densify(src_points, lines, densify_lines)
    dst = densify(dst_points, lines, densify_lines)
    squeeze = image.ndim == 2
    out = Mesh(dst, output_shape).warp(image if not squeeze else image[:, :, None], src)
    return out[:, :, 0] if squeeze else out


# --------------------------------------------------------------------------- helpers

def delaunay(points: np.ndarray) -> np.ndarray:
    """Delaunay triangles ``(T, 3)`` of vertex indices into ``points`` ``(n, 2)``.

    OpenCV's incremental Subdiv2D (SciPy's qhull would cost 0.4 s to import).
    A point that coincides with an earlier one is left out of the triangles.
    """
    pts = np.asarray(points, dtype=np.float64)
    lo = pts.min(axis=0) - 10.0
    hi = pts.max(axis=0) + 10.0
    sub = cv2.Subdiv2D((float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])))
    # Subdiv2D numbers its own 4 outer vertices first; map its ids to ours.
    ids = np.array([sub.insert((float(x), float(y))) for x, y in pts])
    to_ours = np.full(ids.max() + 1, -1, dtype=np.int64)
    to_ours[ids[::-1]] = np.arange(len(pts))[::-1]  # duplicates: the first index wins
    tris = []
    for e in sub.getLeadingEdgeList():
        a = sub.edgeOrg(e)[0]
        e2 = sub.getEdge(e, cv2.SUBDIV2D_NEXT_AROUND_LEFT)
        b = sub.edgeOrg(e2)[0]
        c = sub.edgeOrg(sub.getEdge(e2, cv2.SUBDIV2D_NEXT_AROUND_LEFT))[0]
        tris.append((a, b, c))
    tris = np.array(tris, dtype=np.int64)
    inside = (tris >= 4).all(axis=1) & (tris < len(to_ours)).all(axis=1)
    tris = to_ours[tris[inside]]
    tris = tris[(tris >= 0).all(axis=1)]
    tris = np.sort(tris, axis=1)
    n = len(pts)  # each row as one number, in the same (lexicographic) order: np.unique(axis=0), 5x faster
    keys = np.unique((tris[:, 0] * n + tris[:, 1]) * n + tris[:, 2])
    tris = np.c_[keys // (n * n), keys // n % n, keys % n]
    return tris[_signed_area(pts, tris) != 0]

def _signed_area(v: np.ndarray, tris: np.ndarray) -> np.ndarray:
    t = v[tris]  # (T, 3, 2)
    ab, ac = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])


def _orient_ccw(v: np.ndarray, tris: np.ndarray) -> np.ndarray:
    flip = _signed_area(v, tris) < 0
    tris = tris.copy()
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return tris


class _Adjacency:
    """The vertices next to each vertex of a triangulation, as one flat index array (for vectorised rounds)."""

    def __init__(self, tris: np.ndarray, n: int):
        edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        edges = np.unique(np.concatenate([edges, edges[:, ::-1]]), axis=0)  # sorted by first vertex
        self.flat = edges[:, 1]
        self.start = np.searchsorted(edges[:, 0], np.arange(n))
        self.count = np.diff(np.append(self.start, len(edges)))

    def of(self, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The neighbours of ``verts``, concatenated in order, and how many each has."""
        lens = self.count[verts]
        first = np.cumsum(lens) - lens  # where each vertex's run begins in the result
        pos = np.repeat(self.start[verts] - first, lens) + np.arange(lens.sum())
        return self.flat[pos], lens

    def mean(self, values: np.ndarray, verts: np.ndarray) -> np.ndarray:
        """The mean of ``values`` ``(n, 2)`` over each of ``verts``' neighbours (each has at least one)."""
        nbrs, lens = self.of(verts)
        return np.add.reduceat(values[nbrs], np.cumsum(lens) - lens) / lens[:, None]


def _containing_triangle(v: np.ndarray, tris: np.ndarray, q: np.ndarray) -> np.ndarray:
    """For each query point ``(m, 2)``, the triangle whose smallest barycentric coordinate is largest."""
    a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    out = np.empty(len(q), dtype=np.int32)
    for k in range(0, len(q), 256):
        p = q[k:k + 256, None, :]
        l1 = ((p[..., 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (p[..., 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) / det
        l2 = ((b[:, 0] - a[:, 0]) * (p[..., 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[..., 0] - a[:, 0])) / det
        out[k:k + 256] = np.minimum(np.minimum(l1, l2), 1 - l1 - l2).argmax(axis=1)
    return out


def _rasterise(vertices: np.ndarray, tris: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Triangle index of every pixel centre, ``(h, w)`` int32."""
    h, w = shape
    labels = np.full((h, w), -1, dtype=np.int32)
    shift = 4
    pts = np.rint(vertices * (1 << shift)).astype(np.int32)
    for t, (a, b, c) in enumerate(tris):
        cv2.fillConvexPoly(labels, pts[[a, b, c]], int(t), lineType=cv2.LINE_8, shift=shift)
    missing = labels < 0
    if missing.any():  # rasterisation gaps along edges: the triangle nearest by barycentric test
        ys, xs = np.nonzero(missing)
        labels[ys, xs] = _containing_triangle(vertices, tris, np.c_[xs, ys].astype(np.float64))
    return labels
