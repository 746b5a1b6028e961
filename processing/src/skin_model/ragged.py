"""Packing dense lumitexels (V, K) into the ragged layout the per-lumitexel kernels visit.

The kernels of Eq. 9 (:mod:`skin_model.albedo`), the albedo refinement, the
Eq. 14 fits (:mod:`skin_model.fit.kernels`), photometric stereo and the
micro-normals take a face's samples as they are stored
(:mod:`skin_model.pipeline.chunks`): per-vertex ``offsets`` (V + 1,) and
sample arrays (S, ...), only the samples that exist.  The dense public
functions (``diffuse_albedo(n, wi, wo, fr)``, ``fit_brdf(n, wi, wo, fs)``, ...)
keep their (V, K) contracts by packing their finite samples here.
"""

from __future__ import annotations

import numpy as np


def dense_to_ragged(n, wi, wo, values):
    """Finite samples of dense lumitexels, in the ragged layout.

    Parameters
    ----------
    n : array_like of shape (V, 3)
        Per-lumitexel normal (broadcast to every sample).
    wi, wo : array_like of shape (V, K, 3)
    values : array_like of shape (V, K) or (V, K, C)
        A sample exists where any channel is finite (a NaN channel of an
        existing sample stays NaN, for the kernels to skip).

    Returns
    -------
    offsets : ndarray of shape (V + 1,) int64
    n_s, wi_s, wo_s : ndarray of shape (S, 3) float64
    values_s : ndarray of shape (S,) or (S, C) float64
    """
    values = np.asarray(values, dtype=np.float64)
    have = np.isfinite(values) if values.ndim == 2 else np.any(np.isfinite(values), axis=-1)
    rows, cols = np.nonzero(have)
    offsets = np.zeros(len(values) + 1, np.int64)
    np.cumsum(have.sum(axis=1), out=offsets[1:])
    n = np.broadcast_to(np.asarray(n, dtype=np.float64), (len(values), 3))
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    return (offsets, np.ascontiguousarray(n[rows]), np.ascontiguousarray(wi[rows, cols]),
            np.ascontiguousarray(wo[rows, cols]), np.ascontiguousarray(values[rows, cols]))
