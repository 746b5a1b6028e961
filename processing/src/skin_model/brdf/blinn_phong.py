"""Normalised Blinn-Phong specular lobe of the skin model (Weyrich 2006, Eq. 11).

The paper writes::

    fs_BP = rho_s (n + 2) / (2 pi) cos^n delta                 (Eq. 11)

with ``delta`` the angle between the normal ``N`` and the half-way vector
``H``, ``rho_s`` the scaling coefficient and ``n`` the specular exponent.
The factor ``(n + 2) / (2 pi)`` normalises the cosine lobe:
``int (n+2)/(2 pi) cos^n(delta) cos(delta) d omega_H = 1`` over the
hemisphere of half-way vectors (the paper's "integrates to one").

``cos^n`` is evaluated as ``exp(n log cos delta)``, which is finite and
correctly underflows to zero for exponents up to 10,000 and beyond. The lobe
is zero when either direction is at or below the surface. For the fit
kernels the value is split as ``rho_s * (n + 2) / (2 pi) * exp(-n q)`` with
the exponent-free ``q = -log cos(delta) >= 0``.

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
.. [Blinn 1977] J. Blinn, "Models of light reflection for computer
   synthesized pictures", SIGGRAPH 1977.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geometry import COS_FLOOR, flatten_inputs, local_cosines


@njit(cache=True)
def bp_exponent_base(cos_i, cos_o, cos_delta):
    """Return ``q = -log cos(delta)`` or ``-1.0`` when below the surface (numba)."""
    if cos_i <= 0.0 or cos_o <= 0.0:
        return -1.0
    return -math.log(max(cos_delta, COS_FLOOR))


@njit(cache=True)
def _bp_eval(n, wi, wo, rho_s, exponent, out):
    for j in range(out.size):
        cos_i, cos_o, cos_d, _ = local_cosines(
            n[j, 0], n[j, 1], n[j, 2], wi[j, 0], wi[j, 1], wi[j, 2], wo[j, 0], wo[j, 1], wo[j, 2]
        )
        q = bp_exponent_base(cos_i, cos_o, cos_d)
        if q < 0.0:
            out[j] = 0.0
        else:
            e = exponent[j]
            # Weyrich 2006, Eq. 11: rho_s (n+2)/(2 pi) cos^n delta, cos^n = exp(-n q)
            out[j] = rho_s[j] * (e + 2.0) / (2.0 * math.pi) * math.exp(-e * q)


def blinn_phong(n, wi, wo, rho_s, exponent) -> np.ndarray:
    """Normalised Blinn-Phong specular BRDF ``fs_BP`` (Weyrich 2006, Eq. 11).

    Parameters
    ----------
    n : array_like of shape (..., 3)
        Unit surface normal ``N``.
    wi, wo : array_like of shape (..., 3)
        Unit incident and outgoing directions, pointing away from the surface.
    rho_s : array_like of shape (...)
        Scaling coefficient (``>= 0``); ``rho_s = 1`` reflects a lobe of unit
        cosine-weighted integral over half-way vectors.
    exponent : array_like of shape (...)
        Specular exponent ``n``, meaningful in [1, 10000].

    Returns
    -------
    ndarray of shape (...), float64
        BRDF value in sr^-1; 0 where ``N.wi <= 0`` or ``N.wo <= 0``. All
        leading axes of the inputs broadcast.
    """
    shape, (n_, wi_, wo_, rho_, e_) = flatten_inputs(n, wi, wo, rho_s, exponent)
    out = np.empty(rho_.size, dtype=np.float64)
    _bp_eval(n_, wi_, wo_, rho_, e_, out)
    return out.reshape(shape)
