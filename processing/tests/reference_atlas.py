"""The texture atlas as NumPy and scipy built it: the reference ``build_atlas`` is tested against.

This was ``skin_model.geometry.atlas`` before the numba kernels (issue 12,
facewide12); it stays here, in the tests, so that the atlas the product
builds can be held to it to the last bit (same charts, same uv).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from skin_model.geometry.clean import check_mesh, edge_topology
from skin_model.geometry.mesh import Mesh

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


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


def build_atlas_reference(mesh: Mesh, size: int = 2048, gutter_px: int = 4, min_chart_faces: int = 50,
                min_cos: float = 0.2) -> tuple:
    """``(uv, chart, n_charts, texels_per_mm)`` of the atlas, as the product computed them.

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
    return np.clip(uv, 0.0, 1.0), chart, n_charts, s_lo * size
