"""Which vertices a camera or an LED can see: depth maps from a point of view.

Processing knows the scene only through the scanner's mesh.  A vertex is
visible from a viewpoint when it faces it and no other part of the mesh is in
front of it.  The occlusion test rasterises the mesh's triangles into a
depth map from that viewpoint (a shadow map, as the paper
uses: Section 5, "We use shadow mapping to determine the visibility"), then
compares each vertex's own depth with the map.
"""

from __future__ import annotations

import numpy as np

from skin_model.geometry.mesh import Mesh
from skin_model.geometry.raster import rasterize_depth


def _view_frame(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    helper = np.array([0.0, 1.0, 0.0]) if abs(fwd[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(fwd, helper)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(fwd, right), fwd])


def visible_from(mesh: Mesh, normals: np.ndarray, eye_mm: np.ndarray, resolution: int = 512,
                 min_cos: float = 0.0) -> np.ndarray:
    """Boolean (V,): vertex faces ``eye_mm`` (cos > ``min_cos``) and is not occluded."""
    v = mesh.vertices
    to_eye = eye_mm - v
    dist = np.linalg.norm(to_eye, axis=1)
    facing = np.sum(normals * to_eye, axis=1) / dist > min_cos
    R = _view_frame(eye_mm, v.mean(axis=0))
    cam = (v - eye_mm) @ R.T
    z = cam[:, 2]
    if np.any(z <= 0):
        facing &= z > 0
    xy = cam[:, :2] / np.where(z > 0, z, 1.0)[:, None]
    if not facing.any():
        return facing
    lo, hi = xy[facing].min(axis=0), xy[facing].max(axis=0)
    span = max(float(np.max(hi - lo)), 1e-9)
    scale = (resolution - 1) / span
    depth = rasterize_depth((xy - lo) * scale, z, mesh.faces, resolution)
    pix = np.rint((xy - lo) * scale).astype(np.int64)
    inside = np.all((pix >= 0) & (pix < resolution), axis=1)
    pix = np.clip(pix, 0, resolution - 1)
    # depth bias: one mean edge length, so a vertex is not shadowed by its own triangles
    bias = mesh.mean_edge_mm()
    return facing & inside & (z <= depth[pix[:, 1], pix[:, 0]] + bias)
