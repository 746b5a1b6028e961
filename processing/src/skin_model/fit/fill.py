"""Filling ill-conditioned lumitexels from their mesh neighbours (Weyrich 2006, Sec. 5.3).

"The data for lumitexels with a badly conditioned fit is interpolated during
creation of the BRDF coefficient texture."  Here the interpolation is done
on the mesh, before any texture: vertices whose fit was declined
(:class:`~skin_model.fit.FitStatus` other than ``FITTED``) take the mean of
their accepted neighbours, ring by ring outwards, so a hole of any size is
closed from its border inwards.  Positive scale parameters (``m``, the
Blinn-Phong exponent) are averaged in log space.  What is left in the
texture (gutters) is push-pull filled when the maps are baked.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.3.
"""

from __future__ import annotations

import numpy as np


def fill_from_neighbours(avg, values: np.ndarray, ok: np.ndarray, log: bool = False,
                         max_rings: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """Replace values at ``~ok`` vertices by the mean of known neighbours, ring by ring.

    Parameters
    ----------
    avg : sparse matrix of shape (V, V)
        Neighbour averaging (:func:`skin_model.normals.smooth.vertex_adjacency`).
    values : ndarray of shape (V,) or (V, P)
    ok : ndarray of shape (V,), bool
        Vertices whose values are trusted.
    log : bool, default False
        Average ``log(values)`` (for positive parameters such as ``m``).
    max_rings : int, default 1000

    Returns
    -------
    filled : ndarray like ``values``
        Trusted values unchanged; others interpolated, NaN if unreachable.
    ring : ndarray of shape (V,), int32
        0 for trusted vertices, k for a vertex filled at ring k, -1 unfilled.
    """
    x = np.asarray(values, dtype=np.float64)
    flat = x.reshape(len(x), -1).copy()
    if log:
        with np.errstate(divide="ignore", invalid="ignore"):
            flat = np.log(flat)
    known = np.asarray(ok, bool) & np.all(np.isfinite(flat), axis=1)
    ring = np.where(known, 0, -1).astype(np.int32)
    flat[~known] = np.nan
    for k in range(1, max_rings + 1):
        if known.all():
            break
        num = avg @ np.where(known[:, None], flat, 0.0)
        cnt = avg @ known.astype(np.float64)
        new = ~known & (cnt > 0)
        if not new.any():
            break
        flat[new] = num[new] / cnt[new, None]
        known |= new
        ring[new] = k
    if log:
        flat = np.exp(flat)
    return flat.reshape(x.shape), ring
