"""Photon beam diffusion (PBD) with the improved boundary of d'Eon (2012).

The classic dipole puts all of the refracted beam's first scattering at a
single depth ``1 / sigma_t'``, uses the diffusion coefficient
``1 / (3 sigma_t')``, and takes the exitance as the flux ``-D dphi/dz``
alone. Near the source (the fibers 1 to 4 mm from the source fiber that
carry the translucency signal) this gets the shape of ``R(r)`` wrong, and
a fit compensates with a biased ``sigma_tr`` (Weyrich 2006, Sec. 9: the
dipole "overestimates the total fluence in the superficial areas").

Photon beam diffusion (Habel et al. 2013) instead integrates a dipole
for every depth ``t`` along the refracted beam, weighted by the density
of first scattering ``sigma_s' exp(-sigma_t' t)``, and uses

* Grosjean's diffusion coefficient ``D_G = (2 sigma_a + sigma_s') / (3 sigma_t'^2)``,
* d'Eon's extrapolation distance ``z_e = 2 D_G (1 + 3 Fbar_2) / (1 - 2 Fbar_1)``,
* the exitance ``C_phi phi(r) + C_E E_n(r)`` through the Fresnel boundary,
  with ``C_phi = (1 - 2 Fbar_1) / 4`` and ``C_E = (1 - 3 Fbar_2) / 2``,
* a factor ``kappa = 1 - exp(-2 sigma_t' (d_r + t))`` that removes the
  diffusion estimate where single scattering dominates,

plus, optionally, an exact single-scattering term for a Henyey-Greenstein
medium of asymmetry ``g``. The depth integral is done by Gauss-Legendre
quadrature in ``u = 1 - exp(-sigma_t' t)``, in which the weight
``exp(-sigma_t' t)`` is uniform.

Units: radii in mm, coefficients in mm^-1, profile in mm^-2, per unit power
entering the medium (the same normalisation as :func:`dipole_rd`).

References
----------
.. [1] R. Habel, P. H. Christensen, W. Jarosz, "Photon Beam Diffusion: A
   Hybrid Monte Carlo Method for Subsurface Scattering", EGSR 2013.
.. [2] E. d'Eon, "A Better Dipole", Technical report, 2012.
.. [3] M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering",
   3rd ed., Sec. 15.5 (BeamDiffusionMS, BeamDiffusionSS), whose
   formulation this module follows.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from skin_model.subsurface.dipole import ETA_SKIN
from skin_model.subsurface.fresnel import fresnel_dielectric, fresnel_moment

__all__ = ["beam_diffusion_rd"]

_N_DEPTH = 64
_U, _W = np.polynomial.legendre.leggauss(_N_DEPTH)
_U = 0.5 * (_U + 1.0)  # nodes on (0, 1)
_W = 0.5 * _W


def _multiple_scattering(r, sigma_a, sigma_s_prime, eta):
    """PBD multiple-scattering exitance, shape broadcast(r, coeffs)."""
    fm1, fm2 = fresnel_moment(eta, 1), fresnel_moment(eta, 2)
    sigma_t_prime = sigma_a + sigma_s_prime
    rho_prime = sigma_s_prime / sigma_t_prime
    D_g = (2.0 * sigma_a + sigma_s_prime) / (3.0 * sigma_t_prime**2)  # Grosjean
    s_tr = np.sqrt(sigma_a / D_g)  # sigma_tr with D_G (Habel 2013)
    z_e = 2.0 * D_g * (1.0 + 3.0 * fm2) / (1.0 - 2.0 * fm1)  # d'Eon 2012: extrapolation
    c_phi = 0.25 * (1.0 - 2.0 * fm1)  # d'Eon 2012: exitance from fluence
    c_E = 0.5 * (1.0 - 3.0 * fm2)  # d'Eon 2012: exitance from flux
    r, sigma_t_prime, rho_prime, D_g, s_tr, z_e = (
        x[..., None] for x in np.broadcast_arrays(r, sigma_t_prime, rho_prime, D_g, s_tr, z_e)
    )
    z_r = -np.log1p(-_U) / sigma_t_prime  # depth of the real source on the beam
    z_v = -z_r - 2.0 * z_e  # mirror image about the extrapolated boundary
    d_r = np.sqrt(r * r + z_r * z_r)
    d_v = np.sqrt(r * r + z_v * z_v)
    e_r = np.exp(-s_tr * d_r)
    e_v = np.exp(-s_tr * d_v)
    phi = (e_r / d_r - e_v / d_v) / (4.0 * np.pi * D_g)  # dipole fluence
    E_n = (
        z_r * (1.0 + s_tr * d_r) * e_r / d_r**3 - z_v * (1.0 + s_tr * d_v) * e_v / d_v**3
    ) / (4.0 * np.pi)  # dipole flux through the surface
    # Habel 2013: kappa removes the diffusion term where single scattering rules
    kappa = 1.0 - np.exp(-2.0 * sigma_t_prime * (d_r + z_r))
    integrand = kappa * rho_prime * rho_prime * (c_phi * phi + c_E * E_n)
    return np.sum(_W * integrand, axis=-1)


def _single_scattering(r, sigma_a, sigma_s_prime, eta, g):
    """Single scattering of the refracted beam, HG phase function."""
    sigma_s = sigma_s_prime / (1.0 - g)  # similarity: sigma_s' = sigma_s (1 - g)
    sigma_t = sigma_a + sigma_s
    rho = sigma_s / sigma_t
    r, sigma_t, rho = (x[..., None] for x in np.broadcast_arrays(r, sigma_t, rho))
    t_crit = r * np.sqrt(max(eta * eta - 1.0, 0.0))  # deeper than this, the exit ray leaves
    t = t_crit - np.log1p(-_U) / sigma_t  # depth of the scattering event
    d = np.sqrt(r * r + t * t)  # straight path from the event to the exit point
    cos_o = t / d
    # HG for scattering from the downward beam into the upward ray: cos(theta) = -cos_o
    p_hg = (1.0 - g * g) / (4.0 * np.pi * (1.0 + g * g + 2.0 * g * cos_o) ** 1.5)
    transmit = 1.0 - fresnel_dielectric(cos_o, eta)
    integrand = rho * np.exp(-sigma_t * (d + t_crit)) / (d * d) * p_hg * transmit * cos_o
    return np.sum(_W * integrand, axis=-1)


def beam_diffusion_rd(
    r_mm: ArrayLike,
    sigma_a: ArrayLike,
    sigma_s_prime: ArrayLike,
    eta: float = ETA_SKIN,
    g: float | None = None) -> np.ndarray:
    """Radial reflectance profile of photon beam diffusion.

    Parameters
    ----------
    r_mm : array_like
        Distance from the point of entry, mm, > 0. Accurate (quadrature
        error < 0.1%) for ``r >= 0.1 / sigma_t'``.
    sigma_a, sigma_s_prime : array_like
        Absorption and reduced scattering coefficients, mm^-1; broadcast
        with ``r_mm`` as in :func:`dipole_rd`.
    eta : float
        Relative index of refraction (skin / air).
    g : float or None
        Henyey-Greenstein asymmetry for the single-scattering term, with
        ``sigma_s = sigma_s' / (1 - g)``; None leaves single scattering
        out (the diffusion part depends on ``sigma_s'`` alone).

    Returns
    -------
    ndarray
        R(r) in mm^-2, exitance per unit entering power, broadcast shape.
    """
    r = np.asarray(r_mm, dtype=np.float64)
    sigma_a = np.asarray(sigma_a, dtype=np.float64)
    sigma_s_prime = np.asarray(sigma_s_prime, dtype=np.float64)
    rd = _multiple_scattering(r, sigma_a, sigma_s_prime, eta)
    if g is not None:
        rd = rd + _single_scattering(r, sigma_a, sigma_s_prime, eta, g)
    return rd
