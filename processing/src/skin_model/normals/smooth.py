"""Gaussian smoothing over the mesh, and blending the per-camera normal maps.

Weyrich 2006, Sec. 5.1: "For each camera, we also compute the cosine between
it and each normal and store the result as a blending weight ... To compute
the final diffuse normal map, we average all normals at each vertex weighted
by their blending weights. To avoid seams at visibility boundaries between
cameras, we slightly smooth the blending texture and the diffuse normal map
using a Gaussian filter."

The Gaussian is applied on the mesh rather than in the texture (no seams
at chart borders): ``n`` steps of ``x <- (1 - lam) x + lam mean_neighbours(x)``
are a discrete heat flow whose kernel tends to a Gaussian; on a regular
triangle mesh each step adds ``lam e^2 / 2`` to the variance per axis
(``e`` the edge length), so ``sigma`` (in edge lengths) takes
``n = 2 sigma^2 / lam`` steps.  Missing values (NaN, or weight 0) are
handled as normalised convolution: values and weights are smoothed
together and divided.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.1.
.. [Taubin 1995] G. Taubin, "A signal processing approach to fair surface
   design", SIGGRAPH 1995 (neighbour averaging as a low-pass filter).
.. [Knutsson 1993] H. Knutsson, C.-F. Westin, "Normalized and differential
   convolution", CVPR 1993.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix, diags

LAMBDA = 0.5


def vertex_adjacency(faces: np.ndarray, n_vertices: int) -> csr_matrix:
    """Row-normalised neighbour-averaging operator (V, V) of a triangle mesh."""
    f = np.asarray(faces, dtype=np.int64)
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    a = coo_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices)).tocsr()
    a.data[:] = 1.0                                      # an edge counts once however many faces
    deg = np.asarray(a.sum(axis=1)).ravel()
    return (diags(1.0 / np.maximum(deg, 1.0)) @ a).tocsr()


def smooth_steps(sigma_edges: float) -> int:
    """Number of averaging steps for a Gaussian of ``sigma_edges`` edge lengths."""
    return int(math.ceil(2.0 * sigma_edges**2 / LAMBDA)) if sigma_edges > 0 else 0


def smooth_vertex_values(avg: csr_matrix, values: np.ndarray, sigma_edges: float,
                         weights: np.ndarray | None = None) -> np.ndarray:
    """Gaussian-smooth per-vertex values over the mesh (normalised convolution).

    Parameters
    ----------
    avg : csr_matrix of shape (V, V)
        From :func:`vertex_adjacency`.
    values : ndarray of shape (V,) or (V, D)
        NaN marks a missing value.
    sigma_edges : float
        Gaussian width in mean edge lengths.
    weights : ndarray of shape (V,), optional
        Confidence of each value (default 1 where finite).

    Returns
    -------
    ndarray like ``values``; NaN only where no value lies within reach.
    """
    x = np.asarray(values, dtype=np.float64)
    flat = x.reshape(len(x), -1)
    ok = np.all(np.isfinite(flat), axis=1)
    w = (np.ones(len(x)) if weights is None else np.asarray(weights, float)) * ok
    num = np.where(ok[:, None], flat, 0.0) * w[:, None]
    den = w.copy()
    for _ in range(smooth_steps(sigma_edges)):
        num = (1.0 - LAMBDA) * num + LAMBDA * (avg @ num)
        den = (1.0 - LAMBDA) * den + LAMBDA * (avg @ den)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(den[:, None] > 1e-12, num / den[:, None], np.nan)
    return out.reshape(x.shape)


def normalize(n: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis; NaN where the length is 0 or NaN."""
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 1e-12, n / length, np.nan)


def blend_normals(normals_cam: np.ndarray, weights: np.ndarray, avg: csr_matrix,
                  sigma_weights: float = 1.0, sigma_normals: float = 0.5) -> np.ndarray:
    """The diffuse normal map: per-camera normals averaged by smoothed blending weights.

    Parameters
    ----------
    normals_cam : ndarray of shape (V, C, 3)
        Unit normals per camera, NaN where the camera gave none.
    weights : ndarray of shape (V, C)
        cos(camera, normal), 0 where no normal.
    avg : csr_matrix (V, V)
    sigma_weights, sigma_normals : float
        Gaussian widths (edge lengths) for the blending weights and for the
        blended normals ("slightly smooth", Weyrich 2006 Sec. 5.1).

    Returns
    -------
    ndarray of shape (V, 3), unit; NaN where no camera saw the vertex.
    """
    w = smooth_vertex_values(avg, weights, sigma_weights)
    w = np.where(np.isfinite(normals_cam[..., 0]), np.nan_to_num(w), 0.0)
    n = np.einsum("vc,vcj->vj", w, np.nan_to_num(normals_cam))
    n = normalize(np.where((w.sum(axis=1) > 0)[:, None], n, np.nan))
    return normalize(smooth_vertex_values(avg, n, sigma_normals))
