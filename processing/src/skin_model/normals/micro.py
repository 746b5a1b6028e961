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
is flagged.  The kernel (:func:`micro_kernel`) visits the ragged layout's
existing samples only.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.1.
.. [Debevec 2000] P. Debevec et al., "Acquiring the reflectance field of a
   human face", SIGGRAPH 2000.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from skin_model.normals.smooth import normalize


@njit(parallel=True, cache=True, nogil=True)
def micro_kernel(offsets, camera, n_cameras, wi, wo, values, diffuse_normals, cos_max, out, hit):
    """Brightest sample's half-vector per ragged lumitexel and camera (Sec. 5.1).

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,) int64
    camera : ndarray of shape (S,) int64, non-decreasing within a vertex
    n_cameras : int
    wi, wo : ndarray of shape (S, 3)
    values : ndarray of shape (S,), grey ``f_s`` (or ``f_r``); non-finite ones are skipped
    diffuse_normals : ndarray of shape (V, 3)
    cos_max : float, cosine of the largest accepted micro/diffuse angle
    out : ndarray of shape (V, C, 3), written where the camera has a finite sample (NaN left elsewhere)
    hit : ndarray of shape (V, C) bool, written
    """
    V = offsets.shape[0] - 1
    for v in prange(V):
        j = offsets[v]
        e_v = offsets[v + 1]
        for c in range(n_cameras):
            best = -1
            b_val = -np.inf
            while j < e_v and camera[j] == c:
                if math.isfinite(values[j]) and (best < 0 or values[j] > b_val):
                    best = j
                    b_val = values[j]
                j += 1
            if best < 0:
                continue
            h0 = wi[best, 0] + wo[best, 0]                # Weyrich 2006, Sec. 5.1: half-way vector
            h1 = wi[best, 1] + wo[best, 1]
            h2 = wi[best, 2] + wo[best, 2]
            hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
            if hn > 0.0:
                h0, h1, h2 = h0 / hn, h1 / hn, h2 / hn
            d = diffuse_normals[v]
            if hn > 0.0 and h0 * d[0] + h1 * d[1] + h2 * d[2] >= cos_max:
                out[v, c, 0], out[v, c, 1], out[v, c, 2] = h0, h1, h2
                hit[v, c] = True
            else:
                out[v, c, :] = d
                hit[v, c] = False


def micro_normals_ragged(offsets, camera, n_cameras: int, wi, wo, values, diffuse_normals, max_deg: float = 35.0):
    """:func:`micro_normals` on ragged lumitexels (``camera`` (S,) per sample, ``values`` (S,) or (S, C))."""
    vals = np.asarray(values, dtype=np.float64)
    grey = vals.mean(axis=-1) if vals.ndim == 2 else vals
    V, C = len(offsets) - 1, int(n_cameras)
    out = np.full((V, C, 3), np.nan)
    hit = np.zeros((V, C), bool)
    micro_kernel(np.ascontiguousarray(offsets, np.int64), np.ascontiguousarray(camera, np.int64), C,
                 np.ascontiguousarray(wi, np.float64), np.ascontiguousarray(wo, np.float64),
                 np.ascontiguousarray(grey), np.ascontiguousarray(diffuse_normals, np.float64),
                 float(np.cos(np.radians(max_deg))), out, hit)
    return out, hit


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
    have = np.isfinite(grey)
    rows, cols = np.nonzero(have)
    offsets = np.zeros(len(grey) + 1, np.int64)
    np.cumsum(have.sum(axis=1), out=offsets[1:])
    cam_start = np.asarray(cam_start, dtype=np.int64)
    camera = np.searchsorted(cam_start, cols, side="right") - 1
    wi, wo = np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64)
    return micro_normals_ragged(offsets, camera, len(cam_start) - 1, wi[rows, cols], wo[rows, cols],
                                grey[rows, cols], diffuse_normals, max_deg)


def blend_micro_normals(micro: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """A single micro-normal map (V, 3) from the per-view ones and the blending weights."""
    w = np.where(np.isfinite(micro[..., 0]), weights, 0.0)
    return normalize(np.einsum("vc,vcj->vj", w, np.nan_to_num(micro)))
