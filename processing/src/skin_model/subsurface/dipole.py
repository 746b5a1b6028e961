"""The classic diffusion dipole of Jensen et al. (2001).

A pencil beam entering a semi-infinite homogeneous medium is replaced by
an isotropic point source one reduced mean free path below the surface
(depth ``z_r = 1 / sigma_t'``) and a negative image source above it at
height ``z_v = z_r (1 + 4A/3)``, so that the fluence vanishes on the
extrapolated boundary ``2 A D`` above the surface. The radiant exitance at
distance ``r`` from the point of entry, per unit power entering the
medium, is the diffuse reflectance profile ``R_d(r)`` in mm^-2.

Integrated over the plane, ``2 pi int_0^inf r R_d(r) dr`` equals the total
diffuse reflectance ``(alpha'/2)(1 + exp(-4/3 A s)) exp(-s)`` with
``s = sqrt(3 (1 - alpha'))``. Weyrich 2006 prints this as a BRDF,
``alpha'/(2 pi) (...)`` (Eq. 16): the BRDF of a Lambertian surface is its
total reflectance over pi, so :func:`jensen_diffuse_reflectance` returns
pi times the printed value.

Units: radii in mm, coefficients in mm^-1, ``R_d`` in mm^-2.

References
----------
.. [1] H. W. Jensen, S. R. Marschner, M. Levoy, P. Hanrahan, "A Practical
   Model for Subsurface Light Transport", SIGGRAPH 2001, Sec. 2.4
   (dipole) and Sec. 2.5 (the BRDF approximation).
.. [2] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Eqs. 15, 16.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from skin_model.subsurface.fresnel import internal_reflection_A

__all__ = ["sigma_tr", "dipole_rd", "jensen_diffuse_reflectance", "ETA_SKIN"]

ETA_SKIN = 1.38
"""Relative index of refraction of skin against air used by Weyrich 2006."""


def sigma_tr(sigma_a: ArrayLike, sigma_s_prime: ArrayLike) -> np.ndarray:
    """Effective transport coefficient ``sqrt(3 sigma_a (sigma_a + sigma_s'))``.

    Parameters
    ----------
    sigma_a, sigma_s_prime : array_like
        Absorption and reduced scattering coefficients, mm^-1; broadcast.

    Returns
    -------
    ndarray
        sigma_tr in mm^-1, ~ 1 / l_d with l_d the diffuse mean free path.
    """
    sigma_a = np.asarray(sigma_a, dtype=np.float64)
    sigma_s_prime = np.asarray(sigma_s_prime, dtype=np.float64)
    return np.sqrt(3.0 * sigma_a * (sigma_a + sigma_s_prime))  # Weyrich 2006, Eq. 15


def dipole_rd(
    r_mm: ArrayLike,
    sigma_a: ArrayLike,
    sigma_s_prime: ArrayLike,
    eta: float = ETA_SKIN) -> np.ndarray:
    """Diffuse reflectance profile ``R_d(r)`` of the classic dipole.

    Parameters
    ----------
    r_mm : array_like
        Distance from the point of entry, mm, >= 0.
    sigma_a, sigma_s_prime : array_like
        Absorption and reduced scattering coefficients, mm^-1. All three
        arrays broadcast: ``r_mm`` of shape (N, 1) against coefficients of
        shape (C,) gives (N, C).
    eta : float
        Relative index of refraction (skin / air).

    Returns
    -------
    ndarray
        R_d in mm^-2 (exitance per unit entering power), finite at r = 0.
    """
    r = np.asarray(r_mm, dtype=np.float64)
    sigma_a = np.asarray(sigma_a, dtype=np.float64)
    sigma_s_prime = np.asarray(sigma_s_prime, dtype=np.float64)
    A = internal_reflection_A(eta)  # Jensen 2001, Sec. 2.4: A = (1 + Fdr) / (1 - Fdr)
    sigma_t_prime = sigma_a + sigma_s_prime  # reduced extinction coefficient
    alpha_prime = sigma_s_prime / sigma_t_prime  # reduced albedo
    s_tr = np.sqrt(3.0 * sigma_a * sigma_t_prime)  # Jensen 2001, sigma_tr
    z_r = 1.0 / sigma_t_prime  # real source one reduced mean free path deep
    z_v = z_r * (1.0 + 4.0 * A / 3.0)  # image source above the extrapolated boundary
    d_r = np.sqrt(r * r + z_r * z_r)  # distance to the real source
    d_v = np.sqrt(r * r + z_v * z_v)  # distance to the virtual source
    # Jensen 2001, Sec. 2.4: R_d(r), the dipole's radiant exitance
    real = z_r * (s_tr * d_r + 1.0) * np.exp(-s_tr * d_r) / d_r**3
    virtual = z_v * (s_tr * d_v + 1.0) * np.exp(-s_tr * d_v) / d_v**3
    return alpha_prime / (4.0 * np.pi) * (real + virtual)


def jensen_diffuse_reflectance(alpha_prime: ArrayLike, eta: float = ETA_SKIN) -> np.ndarray:
    """Total diffuse reflectance of the dipole as a function of ``alpha'``.

    Parameters
    ----------
    alpha_prime : array_like
        Reduced (apparent) albedo ``sigma_s' / sigma_t'`` in [0, 1].
    eta : float
        Relative index of refraction (skin / air).

    Returns
    -------
    ndarray
        ``R_d = alpha'/2 (1 + exp(-4/3 A sqrt(3(1-alpha')))) exp(-sqrt(3(1-alpha')))``,
        in [0, 1], same shape as ``alpha_prime``. Equal to pi times the
        BRDF printed as Weyrich 2006, Eq. 16, and to the plane integral of
        :func:`dipole_rd`.
    """
    alpha_prime = np.asarray(alpha_prime, dtype=np.float64)
    A = internal_reflection_A(eta)
    s = np.sqrt(3.0 * (1.0 - alpha_prime))  # Weyrich 2006, Eq. 16: sqrt(3(1 - alpha'))
    # Weyrich 2006, Eq. 16 (times pi); Jensen 2001, Sec. 2.5
    return 0.5 * alpha_prime * (1.0 + np.exp(-4.0 / 3.0 * A * s)) * np.exp(-s)
