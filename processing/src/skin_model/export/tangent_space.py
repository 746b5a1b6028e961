"""The package's normal maps re-expressed in the tangent space another renderer shades in.

The face model's normal and micro-normal maps hold unit normals in the
mesh's own (object) coordinates.  Mitsuba's ``normalmap`` BSDF and glTF's
``normalTexture`` (and MaterialX's ``normalmap`` node) read a normal in the
tangent frame of the shading point instead, ``(n . s, n . t, n . N)``, where
``N`` is the interpolated vertex normal and ``s`` the tangent along
increasing u, made orthogonal to ``N``; ``t = N x s``.  The renderers differ
in where ``s`` comes from:

* ``"triangle"``: each triangle's own ``dp/du`` (Mitsuba 3 builds its shading
  frame from the hit triangle's ``dp_du``, ``SurfaceInteraction::initialize_sh_frame``);
* ``"vertex"``: per-vertex tangents, the area-weighted average of the
  adjacent triangles' ``dp/du``, interpolated (glTF 2.0's ``TANGENT``
  attribute, which a viewer interpolates like the normal).

Given the frame the renderer will build, the tangent-space map is exact at
every texel centre (up to the map's bilinear interpolation, which both sides
do on different quantities).  Texels outside the charts get ``(0, 0, 1)``.

References
----------
.. [glTF 2.0] Khronos, glTF 2.0 Specification, Sec. 3.9.3 (normalTexture) and 3.7.2.1 (TANGENT).
"""

from __future__ import annotations

import numpy as np

from skin_model.geometry.atlas import Atlas
from skin_model.geometry.mesh import Mesh
from skin_model.maps.bake import rasterize_atlas

__all__ = ["triangle_dp_du", "vertex_tangents", "tangent_space_map"]


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)


def triangle_dp_du(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``dp/du`` of each triangle (F, 3): the surface's change per unit of u at fixed v."""
    p = vertices[faces]
    t = uv[faces].astype(np.float64)
    dp1, dp2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    du1, du2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = du1[:, 0] * du2[:, 1] - du1[:, 1] * du2[:, 0]
    inv = np.where(np.abs(det) > 1e-300, 1.0 / np.where(det == 0, 1.0, det), 0.0)
    return (du2[:, 1, None] * dp1 - du1[:, 1, None] * dp2) * inv[:, None]


def vertex_tangents(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Per-vertex unit tangents (V, 4) for glTF: ``dp/du`` area-averaged, orthogonal to ``normals``, w = +-1.

    The handedness ``w`` says whether ``N x s`` points along ``+dp/dv`` (+1) or against it.
    """
    p = vertices[faces]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    dpdu = triangle_dp_du(vertices, faces, uv)
    acc = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(acc, faces[:, k], _unit(dpdu) * area[:, None])
    s = _unit(acc - normals * np.einsum("vc,vc->v", acc, normals)[:, None])
    t_uv = uv[faces].astype(np.float64)
    dp1, dp2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    du1, du2 = t_uv[:, 1] - t_uv[:, 0], t_uv[:, 2] - t_uv[:, 0]
    det = du1[:, 0] * du2[:, 1] - du1[:, 1] * du2[:, 0]
    dpdv = (du1[:, 0, None] * dp2 - du2[:, 0, None] * dp1) / np.where(det == 0, 1.0, det)[:, None]
    acc_v = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(acc_v, faces[:, k], dpdv * area[:, None])
    w = np.where(np.einsum("vc,vc->v", np.cross(normals, s), acc_v) < 0, -1.0, 1.0)
    return np.concatenate([s, w[:, None]], axis=1)


def tangent_space_map(normal_map: np.ndarray, mesh, frame: str = "triangle") -> np.ndarray:
    """``normal_map`` (H, W, 3), object space, as tangent-space normals (H, W, 3) on ``mesh``.

    Parameters
    ----------
    normal_map : ndarray of shape (H, W, 3), unit normals in the mesh's coordinates (NaN: none)
    mesh : FaceMesh, the surface the map belongs to (its uv layout)
    frame : {"triangle", "vertex"}, where the tangent comes from (see the module docstring)

    Returns
    -------
    ndarray of float32, shape (H, W, 3): ``(n . s, n . t, n . N)``, unit; ``(0, 0, 1)`` where
    no triangle covers the texel or the map has no normal.
    """
    if frame not in ("triangle", "vertex"):
        raise ValueError(f"frame must be 'triangle' or 'vertex', got {frame!r}")
    size = normal_map.shape[0]
    if normal_map.shape[1] != size:
        raise ValueError(f"the normal map must be square, got {normal_map.shape}")
    v, f, uv = mesh.vertices_mm, mesh.faces, mesh.uv
    raster = rasterize_atlas(Atlas(uv[f].astype(np.float64), np.zeros(len(f), np.int64), 1, 0.0, size))
    covered = raster.face_id >= 0
    fid = raster.face_id[covered]
    w = raster.bary[covered].astype(np.float64)
    vn = Mesh(v, f).vertex_normals()
    N = _unit(np.einsum("tk,tkc->tc", w, vn[f[fid]]))
    handed = np.ones(len(fid))
    if frame == "triangle":
        s = triangle_dp_du(v, f, uv)[fid]
    else:
        tangents = vertex_tangents(v, f, uv, vn)[f[fid]]
        s = np.einsum("tk,tkc->tc", w, tangents[..., :3])
        handed = np.where(np.einsum("tk,tk->t", w, tangents[..., 3]) < 0, -1.0, 1.0)
    s = _unit(s - N * np.einsum("tc,tc->t", s, N)[:, None])
    t = np.cross(N, s) * handed[:, None]             # glTF: bitangent = cross(normal, tangent) * w
    n = normal_map[covered].astype(np.float64)
    ok = np.all(np.isfinite(n), axis=1)
    n = np.where(ok[:, None], _unit(np.where(ok[:, None], n, N)), N)
    out = np.zeros(normal_map.shape, np.float32)
    out[..., 2] = 1.0
    out[covered] = np.stack([np.einsum("tc,tc->t", n, s), np.einsum("tc,tc->t", n, t),
                             np.einsum("tc,tc->t", n, N)], axis=1)
    return out
