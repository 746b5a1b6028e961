"""Local reflection geometry shared by the analytic BRDF lobes.

For a normal ``N``, incident direction ``omega_i`` and outgoing direction
``omega_o`` (all unit vectors pointing away from the surface) the lobes of
[Weyrich 2006, Sec. 5.3] need four cosines::

    cos_i = N . omega_i        cos_o = N . omega_o
    cos_delta = N . H          cos_h = omega_o . H = omega_i . H

with the half-way vector ``H = (omega_i + omega_o) / |omega_i + omega_o|``.
For unit vectors ``omega_o . H = |omega_i + omega_o| / 2``; computing it
that way keeps it non-negative, and ``N . H = (cos_i + cos_o) / |...|`` is
positive whenever both directions are above the surface.

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Smallest cosine used in a denominator. Directions with a cosine of exactly
# zero (or below) are treated as below the surface; positive cosines smaller
# than this are floored so the lobes stay finite at extreme grazing angles.
COS_FLOOR = 1e-12


@njit(cache=True)
def local_cosines(nx, ny, nz, ix, iy, iz, ox, oy, oz):
    """Return ``(cos_i, cos_o, cos_delta, cos_h)`` for one sample (numba).

    ``cos_delta`` and ``cos_h`` are only meaningful when ``cos_i > 0`` and
    ``cos_o > 0``; callers return zero reflectance otherwise.
    """
    cos_i = nx * ix + ny * iy + nz * iz
    cos_o = nx * ox + ny * oy + nz * oz
    hx = ix + ox
    hy = iy + oy
    hz = iz + oz
    h_len = max(math.sqrt(hx * hx + hy * hy + hz * hz), 2.0 * COS_FLOOR)
    cos_delta = (cos_i + cos_o) / h_len  # N . H
    cos_h = 0.5 * h_len  # omega_o . H for unit vectors
    return cos_i, cos_o, min(cos_delta, 1.0), min(cos_h, 1.0)


def flatten_inputs(n, wi, wo, *params):
    """Broadcast directions and per-sample parameters to flat float64 arrays.

    Parameters
    ----------
    n, wi, wo : array_like of shape (..., 3)
        Unit normal, incident and outgoing directions; leading axes broadcast.
    *params : array_like of shape (...)
        Scalar parameters broadcast against the leading axes.

    Returns
    -------
    shape : tuple
        Broadcast leading shape of the result.
    flat : list of ndarray
        ``n, wi, wo`` as contiguous (P, 3) float64 arrays followed by each
        parameter as a contiguous (P,) float64 array, ``P = prod(shape)``.
    """
    vecs = [np.asarray(a, dtype=np.float64) for a in (n, wi, wo)]
    for name, v in zip(("n", "wi", "wo"), vecs):
        if v.ndim < 1 or v.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3), got {v.shape}")
    scal = [np.asarray(p, dtype=np.float64) for p in params]
    shape = np.broadcast_shapes(*(v.shape[:-1] for v in vecs), *(p.shape for p in scal))
    flat = [np.ascontiguousarray(np.broadcast_to(v, shape + (3,))).reshape(-1, 3) for v in vecs]
    flat += [np.ascontiguousarray(np.broadcast_to(p, shape)).reshape(-1) for p in scal]
    return shape, flat
