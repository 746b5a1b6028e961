"""A texture atlas for the face mesh: charts by normal, orthographic projection, shelf packing.

The paper maps the face to the plane with the conformal parameterisation of
Sheffer et al. 2005 (ABF++).  This module makes a simpler atlas that needs no
non-linear solve and cannot fold:

1. every face is labelled with the closest of the six axis directions
   (+-x, +-y, +-z) to its normal (a cube-map split);
2. edge-connected faces of one label form a chart; charts smaller than
   ``min_chart_faces`` join the neighbouring chart whose axis they face most,
   if they face it at all (``cos > min_cos``);
3. each chart is projected orthographically along its area-weighted mean
   normal; every face of a chart faces the projection direction, so no
   triangle flips, and the area stretch is ``1 / cos`` of the angle between
   face and chart normal (at most 1.73 for the cube split, ~1.1 typical on a
   face);
4. chart bounding boxes, padded by ``gutter_px`` texels, are shelf-packed
   into the unit square at the largest common scale (bisection).

Texture coordinates are per face corner (a vertex on a chart seam has one
``uv`` per chart).  ``u`` runs along image columns, ``v`` along rows (row 0
at ``v = 0``).

References
----------
.. [Sheffer 2005] A. Sheffer, B. Levy, M. Mogilnitsky, A. Bogomyakov,
   "ABF++: fast and robust angle based flattening", ACM TOG 24(2), 2005.
.. [Levy 2002] B. Levy et al., "Least squares conformal maps for automatic
   texture atlas generation", SIGGRAPH 2002 (charts and packing).
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from skin_model.geometry.clean import check_mesh
from skin_model.geometry.mesh import Mesh

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


@dataclass
class Atlas:
    """Per-corner texture coordinates of a mesh.

    Attributes
    ----------
    uv : ndarray of shape (F, 3, 2), float64
        Texture coordinates in [0, 1] of each face corner.
    chart : ndarray of shape (F,), int32
        Chart of each face.
    n_charts : int
    texels_per_mm : float
        Scale at ``size`` texels (same for all charts).
    size : int
        The map size the gutters were laid out for.
    """

    uv: np.ndarray
    chart: np.ndarray
    n_charts: int
    texels_per_mm: float
    size: int


def _face_adjacency(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (f1, f2) of faces sharing an interior edge (an edge of exactly two faces).

    The half-edges ``(min, max)`` of corners (0,1), (1,2), (2,0) are sorted
    (stably) by their edge key; the two half-edges of an interior edge are
    neighbours in that order, the lower half-edge index first.
    """
    f = np.asarray(faces, np.int64)
    a, b = f.ravel(), np.roll(f, -1, axis=1).ravel()
    key = np.minimum(a, b) * np.int64(n_vertices) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    k_s = key[order]
    start = np.flatnonzero(np.r_[True, k_s[1:] != k_s[:-1]])          # first half-edge of each edge
    run = np.diff(np.r_[start, len(k_s)])
    pair = start[run == 2]
    return order[pair] // 3, order[pair + 1] // 3


@numba.njit(cache=True)
def _face_normals(v, f, fn) -> None:
    """``fn = (v1 - v0) x (v2 - v0)`` per face, the products and differences of ``np.cross``."""
    for i in range(f.shape[0]):
        p, q, r = f[i, 0], f[i, 1], f[i, 2]
        a0, a1, a2 = v[q, 0] - v[p, 0], v[q, 1] - v[p, 1], v[q, 2] - v[p, 2]
        b0, b1, b2 = v[r, 0] - v[p, 0], v[r, 1] - v[p, 1], v[r, 2] - v[p, 2]
        fn[i, 0] = a1 * b2 - a2 * b1
        fn[i, 1] = a2 * b0 - a0 * b2
        fn[i, 2] = a0 * b1 - a1 * b0


@numba.njit(cache=True)
def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]                                  # path halving
        x = parent[x]
    return x


@numba.njit(cache=True)
def _components(n, f1, f2, keep) -> np.ndarray:
    """Connected components of ``n`` faces joined by the pairs ``keep``, numbered as scipy numbers them.

    ``scipy.sparse.csgraph.connected_components`` labels the components in
    the order of their lowest-numbered node; so does the scan after the
    union-find here.
    """
    parent = np.arange(n)
    for i in range(f1.shape[0]):
        if keep[i]:
            ra, rb = _find(parent, f1[i]), _find(parent, f2[i])
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    label = np.full(n, -1, np.int64)
    comp = np.empty(n, np.int32)
    count = 0
    for x in range(n):
        r = _find(parent, x)
        if label[r] < 0:
            label[r] = count
            count += 1
        comp[x] = label[r]
    return comp


def _charts(normals: np.ndarray, f1, f2, min_faces: int, min_cos: float) -> np.ndarray:
    n = len(normals)
    # normals @ AXES.T without the matrix product: the axes are unit vectors, so the dot
    # products are exactly +-n_k (the same numbers, hence the same argmax, ties included)
    dots = np.empty((n, 6))
    dots[:, 0::2] = normals
    dots[:, 1::2] = -normals
    label = np.argmax(dots, axis=1)
    for _ in range(8):
        comp = _components(n, f1, f2, label[f1] == label[f2])
        small = np.bincount(comp)[comp] < min_faces
        if not small.any():
            break
        # a face of a small chart takes the label of a neighbour in a larger chart it faces
        changed = False
        for a, b in ((f1, f2), (f2, f1)):
            mv = small[a] & ~small[b] & (label[a] != label[b])
            cand = label[b[mv]]
            ok = np.einsum("ij,ij->i", normals[a[mv]], AXES[cand]) > min_cos
            if ok.any():
                label[a[mv][ok]] = cand[ok]
                changed = True
        if not changed:
            break
    return _components(n, f1, f2, label[f1] == label[f2])


@numba.njit(cache=True)
def _project(v, f, chart, t1, t2, uv_mm, lo, hi) -> None:
    """Corners onto their chart's plane, ``(p . t1, -(p . t2))`` mm, and each chart's bounding box."""
    for i in range(f.shape[0]):
        c = chart[i]
        for k in range(3):
            p = f[i, k]
            x = v[p, 0] * t1[c, 0] + v[p, 1] * t1[c, 1] + v[p, 2] * t1[c, 2]
            y = -(v[p, 0] * t2[c, 0] + v[p, 1] * t2[c, 1] + v[p, 2] * t2[c, 2])
            uv_mm[i, k, 0] = x
            uv_mm[i, k, 1] = y
            lo[c, 0] = min(lo[c, 0], x)
            lo[c, 1] = min(lo[c, 1], y)
            hi[c, 0] = max(hi[c, 0], x)
            hi[c, 1] = max(hi[c, 1], y)


@numba.njit(cache=True)
def _place(uv_mm, chart, lo, scale, off, uv) -> None:
    """``uv = clip((uv_mm - lo) scale + off, 0, 1)`` with each face's chart's box and offset."""
    for i in range(uv_mm.shape[0]):
        c = chart[i]
        for k in range(3):
            for j in range(2):
                t = (uv_mm[i, k, j] - lo[c, j]) * scale + off[c, j]
                uv[i, k, j] = min(max(t, 0.0), 1.0)


def _shelf_pack(sizes: np.ndarray, pad: float):
    """Shelf-pack boxes (N, 2) (+ ``2 pad``) in a unit-wide strip; offsets (N, 2) and height."""
    order = np.argsort(-sizes[:, 1], kind="stable")
    off = np.zeros_like(sizes)
    x = y = shelf = 0.0
    for i in order:
        w, h = sizes[i] + 2 * pad
        if x + w > 1.0 and x > 0:
            x, y, shelf = 0.0, y + shelf, 0.0
        off[i] = (x + pad, y + pad)
        x += w
        shelf = max(shelf, h)
    return off, y + shelf


def build_atlas(mesh: Mesh, size: int = 2048, gutter_px: int = 4, min_chart_faces: int = 50,
                min_cos: float = 0.2) -> Atlas:
    """Charts, orthographic projection and packing of ``mesh`` into the unit square.

    Parameters
    ----------
    mesh : Mesh
    size : int, default 2048
        Map size in texels (the paper's maps are 2048 x 2048).
    gutter_px : int, default 4
        Empty texels around each chart, filled later by push-pull so that
        bilinear lookups and mip-maps do not bleed between charts.
    min_chart_faces, min_cos : see the module docstring.
    """
    check_mesh(mesh, "the mesh to parameterise")
    v, f = np.ascontiguousarray(mesh.vertices, float), np.ascontiguousarray(mesh.faces, np.int64)
    fn = np.empty((len(f), 3))
    _face_normals(v, f, fn)
    area2 = np.linalg.norm(fn, axis=1)
    unit = fn / np.where(area2 > 0, area2, 1.0)[:, None]
    f1, f2 = _face_adjacency(f, len(v))
    chart = _charts(unit, f1, f2, min_chart_faces, min_cos)
    n_charts = int(chart.max()) + 1
    axis = np.stack([np.bincount(chart, fn[:, k], minlength=n_charts) for k in range(3)], axis=1)
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-30)
    helper = np.where(np.abs(axis[:, 1:2]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t1 = np.cross(helper, axis)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(axis, t1)
    # v grows downwards: (t1, -t2) keeps the face's orientation counter-clockwise in the image
    uv_mm = np.empty((len(f), 3, 2))
    lo = np.full((n_charts, 2), np.inf)
    hi = -lo
    _project(v, f, chart, t1, t2, uv_mm, lo, hi)
    extent = hi - lo
    pad = (gutter_px + 0.5) / size
    s_lo, s_hi = 0.0, 1.0 / max(float(extent.max()), 1e-12)
    for _ in range(40):                                               # bisection on the scale
        s = 0.5 * (s_lo + s_hi)
        _, height = _shelf_pack(extent * s, pad)
        s_lo, s_hi = (s, s_hi) if height <= 1.0 else (s_lo, s)
    off, _ = _shelf_pack(extent * s_lo, pad)
    uv = np.empty_like(uv_mm)
    _place(uv_mm, chart, lo, s_lo, off, uv)
    return Atlas(uv, chart, n_charts, s_lo * size, size)
