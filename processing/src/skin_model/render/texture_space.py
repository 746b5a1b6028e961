"""The face surface sampled on the texture grid: where each texel is, which way it faces, its area.

The subsurface term integrates the irradiance over the surface (Weyrich 2006,
Eq. 6, second line); on a textured mesh the natural quadrature is one sample
per texel of the maps' parameterisation, weighted by the texel's area on the
surface.  :func:`texel_surface` rasterises the mesh's uv triangles at
``size`` x ``size`` texels (:func:`skin_model.maps.bake.rasterize_atlas`,
texel ``(row, col)`` centred at uv ``((col + 0.5) / size, (row + 0.5) /
size)``, the convention the maps were baked with), interpolates positions,
and gives each texel the area of its triangle divided by the triangle's
texel count, ``A = area_3d / (area_uv size^2)`` in mm^2.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eq. 6 and Sec. 4 (texture maps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.geometry.atlas import Atlas
from skin_model.maps.bake import rasterize_atlas
from skin_model.model.face_mesh import FaceMesh

__all__ = ["TexelSurface", "texel_surface", "sample_map"]


@dataclass
class TexelSurface:
    """The surface at every texel of a ``size`` x ``size`` grid.

    Attributes
    ----------
    size : int
    covered : ndarray of bool, shape (S, S), texel inside a uv triangle
    position_mm : ndarray of shape (S, S, 3), NaN outside
    area_mm2 : ndarray of shape (S, S), surface area of the texel, NaN outside
    """

    size: int
    covered: np.ndarray
    position_mm: np.ndarray
    area_mm2: np.ndarray

    def uv(self) -> np.ndarray:
        """Texture coordinates (S, S, 2) of the texel centres."""
        c = (np.arange(self.size) + 0.5) / self.size
        u, v = np.meshgrid(c, c)
        return np.stack([u, v], -1)


def texel_surface(mesh: FaceMesh, size: int) -> TexelSurface:
    """Positions and areas of the texels of ``mesh``'s uv layout at ``size`` x ``size``."""
    uv = mesh.uv[mesh.faces].astype(np.float64)                    # (F, 3, 2)
    atlas = Atlas(uv=uv, chart=np.zeros(len(mesh.faces), np.int64), n_charts=1, texels_per_mm=0.0,
                  size=int(size))
    raster = rasterize_atlas(atlas)
    covered = raster.face_id >= 0
    fid = raster.face_id[covered]
    w = raster.bary[covered].astype(np.float64)
    pos = np.full((size, size, 3), np.nan)
    pos[covered] = np.einsum("tk,tkc->tc", w, mesh.vertices_mm[mesh.faces[fid]])
    v = mesh.vertices_mm[mesh.faces]
    area_3d = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    area_uv = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) * size * size
    per_texel = area_3d / np.maximum(area_uv, 1e-12)
    area = np.full((size, size), np.nan)
    area[covered] = per_texel[fid]
    return TexelSurface(int(size), covered, pos, area)


def sample_map(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear look-up of a map (H, W[, C]) at texture coordinates ``uv`` (N, 2); edges clamp."""
    img = np.asarray(image)
    H, W = img.shape[:2]
    x = np.clip(uv[:, 0] * W - 0.5, 0.0, W - 1.0)
    y = np.clip(uv[:, 1] * H - 0.5, 0.0, H - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), max(W - 2, 0))
    y0 = np.minimum(np.floor(y).astype(np.int64), max(H - 2, 0))
    x1, y1 = np.minimum(x0 + 1, W - 1), np.minimum(y0 + 1, H - 1)
    fx, fy = x - x0, y - y0
    if img.ndim == 3:
        fx, fy = fx[:, None], fy[:, None]
    return (img[y0, x0] * (1 - fx) * (1 - fy) + img[y0, x1] * fx * (1 - fy)
            + img[y1, x0] * (1 - fx) * fy + img[y1, x1] * fx * fy)
