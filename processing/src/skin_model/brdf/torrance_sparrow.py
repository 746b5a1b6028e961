"""Torrance-Sparrow specular lobe of the skin model (Weyrich 2006, Eqs. 12-13).

The paper writes::

    fs_TS = rho_s (1/pi) D G / ((N.omega_i)(N.omega_o)) Fr(omega_o . H)   (Eq. 12)
    G = min{1, 2 (N.H)(N.omega_o) / (omega_o.H), 2 (N.H)(N.omega_i) / (omega_o.H)}
    D = 1 / (m^2 cos^4 delta) exp(-[tan(delta) / m]^2)                     (Eq. 13)

Normalisation choice. The printed ``D`` has no ``1/pi``; the normalised
Beckmann distribution is ``D / pi`` (``int D/pi cos(delta) d omega_h = 1``).
We read the ``1/pi`` of Eq. 12 as exactly that normalisation and implement
the equations as printed, so ``rho_s (1/pi) D`` is ``rho_s`` times the
normalised Beckmann distribution. Eq. 12 omits the ``1/4`` of the
Cook-Torrance form ``D G F / (4 cos_i cos_o)``; that constant is absorbed in
``rho_s``, so a lobe with ``rho_s`` reflects at most ``4 rho_s`` of the
incident energy (the V-cavity ``G`` keeps ``int D/pi G (omega_i.H) /
cos_i d omega_h <= 1``, and ``Fr <= 1``). Fitted ``rho_s`` values are
therefore comparable with the paper's, and a factor 4 smaller than a
Cook-Torrance ``k_s`` would be.

``Fr`` is evaluated at ``omega_o . H`` (equal to ``omega_i . H``), as in the
paper. The lobe is zero when either direction is at or below the surface.
For the fit kernels, the lobe is split into the factor that is independent
of ``(rho_s, m)`` and the exponent ``tan^2 delta``::

    fs_TS = rho_s * P * exp(-t / m^2) / m^2,
    P = G Fr / (pi cos_i cos_o cos^4 delta),   t = tan^2 delta.

Every step keeps a finite value: cosines below ``COS_FLOOR`` are floored in
denominators, ``G / (cos_i cos_o)`` is formed as one minimum (so it never
divides twice by a small cosine), and ``exp(-t/m^2) <= 1``.

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
.. [Torrance 1967] K. Torrance, E. Sparrow, "Theory for off-specular
   reflection from roughened surfaces", JOSA 57(9), 1967.
.. [Beckmann 1963] P. Beckmann, A. Spizzichino, "The Scattering of
   Electromagnetic Waves from Rough Surfaces", 1963.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .fresnel import ETA_SKIN, fresnel_scalar
from .geometry import COS_FLOOR, flatten_inputs, local_cosines


@njit(cache=True)
def ts_factors(cos_i, cos_o, cos_delta, cos_h, eta):
    """Return ``(P, t)`` with ``fs_TS = rho_s P exp(-t/m^2) / m^2`` (numba).

    ``P = 0`` (and ``t = 0``) when either direction is at or below the surface.
    """
    if cos_i <= 0.0 or cos_o <= 0.0:
        return 0.0, 0.0
    c_i = max(cos_i, COS_FLOOR)
    c_o = max(cos_o, COS_FLOOR)
    c_d = max(cos_delta, COS_FLOOR)
    c_h = max(cos_h, COS_FLOOR)
    # Weyrich 2006, Eq. 13 (G), divided by cos_i cos_o of Eq. 12 in one step:
    # min{1, 2 c_d c_o / c_h, 2 c_d c_i / c_h} / (c_i c_o)
    g_over = min(1.0 / (c_i * c_o), 2.0 * c_d / (c_h * max(c_i, c_o)))
    # Weyrich 2006, Eq. 12: Fresnel reflectance at omega_o . H
    f_r = fresnel_scalar(c_h, eta)
    c_d2 = c_d * c_d
    # Weyrich 2006, Eq. 13 (D): m-independent part 1/cos^4 delta, with the 1/pi of Eq. 12
    p = g_over * f_r / (math.pi * c_d2 * c_d2)
    t = (1.0 - c_d2) / c_d2  # tan^2 delta
    return p, t


@njit(cache=True)
def _ts_eval(n, wi, wo, rho_s, m, eta, out):
    for j in range(out.size):
        cos_i, cos_o, cos_d, cos_h = local_cosines(
            n[j, 0], n[j, 1], n[j, 2], wi[j, 0], wi[j, 1], wi[j, 2], wo[j, 0], wo[j, 1], wo[j, 2]
        )
        p, t = ts_factors(cos_i, cos_o, cos_d, cos_h, eta)
        if p == 0.0:
            out[j] = 0.0
        else:
            m2 = m[j] * m[j]
            # Weyrich 2006, Eqs. 12-13: rho_s (1/pi) D G Fr / (cos_i cos_o)
            out[j] = rho_s[j] * p * math.exp(-t / m2) / m2


def torrance_sparrow(n, wi, wo, rho_s, m, eta: float = ETA_SKIN) -> np.ndarray:
    """Torrance-Sparrow specular BRDF ``fs_TS`` (Weyrich 2006, Eq. 12).

    Parameters
    ----------
    n : array_like of shape (..., 3)
        Unit surface normal ``N``.
    wi, wo : array_like of shape (..., 3)
        Unit incident and outgoing directions, pointing away from the surface.
    rho_s : array_like of shape (...)
        Scaling coefficient (``>= 0``); see the module note on the factor 4.
    m : array_like of shape (...)
        Beckmann roughness, meaningful in [0.01, 2].
    eta : float, default 1.38
        Relative index of refraction of skin for ``Fr``.

    Returns
    -------
    ndarray of shape (...), float64
        BRDF value in sr^-1; 0 where ``N.wi <= 0`` or ``N.wo <= 0``. All
        leading axes of the inputs broadcast.
    """
    shape, (n_, wi_, wo_, rho_, m_) = flatten_inputs(n, wi, wo, rho_s, m)
    out = np.empty(rho_.size, dtype=np.float64)
    _ts_eval(n_, wi_, wo_, rho_, m_, float(eta), out)
    return out.reshape(shape)


def beckmann_d(cos_delta, m) -> np.ndarray:
    """Beckmann distribution ``D`` as printed in Eq. 13 (no ``1/pi``).

    Parameters
    ----------
    cos_delta : array_like of shape (...)
        ``N . H``; values ``<= 0`` give 0.
    m : array_like of shape (...)
        Roughness.

    Returns
    -------
    ndarray of shape (...), float64
        ``exp(-(tan(delta)/m)^2) / (m^2 cos^4(delta))``; ``D / pi`` integrates
        to one against ``cos(delta)`` over the hemisphere of ``H``.
    """
    c = np.asarray(cos_delta, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    c_d = np.clip(c, COS_FLOOR, 1.0)
    c_d2 = c_d * c_d
    # Weyrich 2006, Eq. 13
    d = np.exp(-(1.0 - c_d2) / (c_d2 * m * m)) / (m * m * c_d2 * c_d2)
    return np.where(c > 0.0, d, 0.0)
