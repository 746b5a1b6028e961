"""Per-view micro-normals from each lumitexel's brightest sample (Weyrich 2006, Sec. 5.1).

"For each camera viewpoint, we choose the sample with maximum value in each
lumitexel. The half-way vector between the view direction and the sample's
light source direction is the micro-normal for this view."  The maximum is
taken over the specular residual ``f_s`` of Eq. 10 when it is given (the
diffuse term only adds a ``cos(theta_i)`` trend that pulls the choice towards
lights near the normal), else over ``f_r``.  A view whose brightest sample's
half-vector lies more than ``max_deg`` from the diffuse normal saw no
highlight at that vertex (the lights near the mirror direction were
shadowed or missing); its micro-normal falls back to the diffuse normal and
is flagged.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.1.
.. [Debevec 2000] P. Debevec et al., "Acquiring the reflectance field of a
   human face", SIGGRAPH 2000.
"""

from __future__ import annotations

import numpy as np

from skin_model.normals.smooth import normalize


def micro_normals(wi: np.ndarray, wo: np.ndarray, values: np.ndarray, cam_start: np.ndarray,
                  diffuse_normals: np.ndarray, max_deg: float = 35.0):
    """Micro-normal of every vertex for every camera.

    Parameters
    ----------
    wi, wo : ndarray of shape (V, K, 3)
    values : ndarray of shape (V, K) or (V, K, C)
        ``f_s`` (preferred) or ``f_r``; colour is averaged; NaN = missing.
    cam_start : ndarray of shape (C + 1,)
        Slot offsets of each camera.
    diffuse_normals : ndarray of shape (V, 3)
    max_deg : float, default 35
        Largest accepted angle between micro- and diffuse normal.

    Returns
    -------
    normals : ndarray of shape (V, C, 3)
        Unit micro-normals; the diffuse normal where flagged; NaN where the
        camera has no sample of the vertex.
    from_highlight : ndarray of shape (V, C), bool
        True where the micro-normal came from a highlight.
    """
    vals = np.asarray(values, dtype=np.float64)
    grey = vals.mean(axis=-1) if vals.ndim == 3 else vals
    V, C = len(grey), len(cam_start) - 1
    out = np.full((V, C, 3), np.nan)
    hit = np.zeros((V, C), bool)
    cos_max = np.cos(np.radians(max_deg))
    rows = np.arange(V)
    for c in range(C):
        s, e = int(cam_start[c]), int(cam_start[c + 1])
        g = np.where(np.isfinite(grey[:, s:e]), grey[:, s:e], -np.inf)
        k = s + np.argmax(g, axis=1)
        seen = np.isfinite(g.max(axis=1))
        h = normalize(wi[rows, k] + wo[rows, k])            # Weyrich 2006, Sec. 5.1: half-way vector
        ok = seen & (np.einsum("vj,vj->v", np.nan_to_num(h), np.nan_to_num(diffuse_normals)) >= cos_max)
        out[ok, c] = h[ok]
        fallback = seen & ~ok
        out[fallback, c] = diffuse_normals[fallback]
        hit[:, c] = ok
    return out, hit


def blend_micro_normals(micro: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """A single micro-normal map (V, 3) from the per-view ones and the blending weights."""
    w = np.where(np.isfinite(micro[..., 0]), weights, 0.0)
    return normalize(np.einsum("vc,vcj->vj", w, np.nan_to_num(micro)))
