"""A depth-map rasteriser for visibility (shadow maps), in numba.

Triangles are scan-converted with edge functions over their bounding box;
depth is interpolated as 1/z, which is linear in screen space, so the map is
exact for planar triangles under perspective projection.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def rasterize_depth(xy: np.ndarray, z: np.ndarray, faces: np.ndarray, size: int) -> np.ndarray:
    """Depth map (size, size) of the nearest surface; inf where empty.

    ``xy`` (V, 2) are vertex positions in map pixels, ``z`` (V,) their depths
    (> 0 in front of the eye); triangles with any vertex behind are skipped.
    """
    depth = np.full((size, size), np.inf)
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        if z[a] <= 0 or z[b] <= 0 or z[c] <= 0:
            continue
        x0, y0, x1, y1, x2, y2 = xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12:
            continue
        iz0, iz1, iz2 = 1.0 / z[a], 1.0 / z[b], 1.0 / z[c]
        lo_x = max(int(np.floor(min(x0, x1, x2))), 0)
        hi_x = min(int(np.ceil(max(x0, x1, x2))), size - 1)
        lo_y = max(int(np.floor(min(y0, y1, y2))), 0)
        hi_y = min(int(np.ceil(max(y0, y1, y2))), size - 1)
        for py in range(lo_y, hi_y + 1):
            for px in range(lo_x, hi_x + 1):
                w0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / area
                w1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / area
                w2 = 1.0 - w0 - w1
                if w0 < -1e-9 or w1 < -1e-9 or w2 < -1e-9:
                    continue
                d = 1.0 / (w0 * iz0 + w1 * iz1 + w2 * iz2)
                if d < depth[py, px]:
                    depth[py, px] = d
    return depth
