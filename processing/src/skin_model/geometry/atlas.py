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

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from skin_model.geometry.clean import check_mesh, edge_topology
from skin_model.geometry.mesh import Mesh

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


@dataclass
class Atlas:
    """Per-corner texture coordinates of a mesh.

    Attributes
    ----------
    uv : ndarray of shape (F, 3, 2), float64
        Texture coordinates in [0, 1] of each face corner.
    chart : ndarray of shape (F,), int64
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
    """Pairs (f1, f2) of faces sharing an interior edge."""
    _, fe, count = edge_topology(faces, n_vertices)
    e = fe.ravel()
    order = np.argsort(e, kind="stable")
    e_s = e[order]
    same = np.nonzero((e_s[1:] == e_s[:-1]) & (count[e_s[1:]] == 2))[0]
    return order[same] // 3, order[same + 1] // 3


def _charts(normals: np.ndarray, f1, f2, min_faces: int, min_cos: float) -> np.ndarray:
    label = np.argmax(normals @ AXES.T, axis=1)
    n = len(normals)
    for _ in range(8):
        same = label[f1] == label[f2]
        g = coo_matrix((np.ones(int(same.sum())), (f1[same], f2[same])), shape=(n, n))
        _, comp = connected_components(g, directed=False)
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
    same = label[f1] == label[f2]
    g = coo_matrix((np.ones(int(same.sum())), (f1[same], f2[same])), shape=(n, n))
    return connected_components(g, directed=False)[1]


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
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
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
    corner = v[f]                                                     # (F, 3, 3)
    a, b = t1[chart][:, None, :], t2[chart][:, None, :]
    # v grows downwards: (t1, -t2) keeps the face's orientation counter-clockwise in the image
    uv_mm = np.stack([np.sum(corner * a, -1), -np.sum(corner * b, -1)], axis=-1)
    lo = np.stack([np.full(n_charts, np.inf)] * 2, axis=1)
    hi = -lo
    np.minimum.at(lo, chart, uv_mm.min(axis=1))
    np.maximum.at(hi, chart, uv_mm.max(axis=1))
    extent = hi - lo
    pad = (gutter_px + 0.5) / size
    s_lo, s_hi = 0.0, 1.0 / max(float(extent.max()), 1e-12)
    for _ in range(40):                                               # bisection on the scale
        s = 0.5 * (s_lo + s_hi)
        _, height = _shelf_pack(extent * s, pad)
        s_lo, s_hi = (s, s_hi) if height <= 1.0 else (s_lo, s)
    off, _ = _shelf_pack(extent * s_lo, pad)
    uv = (uv_mm - lo[chart][:, None, :]) * s_lo + off[chart][:, None, :]
    return Atlas(np.clip(uv, 0.0, 1.0), chart, n_charts, s_lo * size, size)
