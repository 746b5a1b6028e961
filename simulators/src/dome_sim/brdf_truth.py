"""The reflectance the simulator renders with: the ground truth, written on its own.

This is deliberately not imported from ``skin_model``: the simulator defines
what the surface *is*, the fitter estimates it, and a shared bug would hide.
The diffuse part is the paper's own parameterisation (Weyrich 2006, Eq. 10):
f_d = alpha / pi * Ft(eta, wi) * Ft(eta, wo); the specular part is the
Torrance-Sparrow lobe of Eqs. 12-13 exactly as printed (Beckmann D without a
1/pi, the 1/pi in front of the lobe).

References
----------
Weyrich et al. 2006, Eqs. 10, 12, 13.  Fresnel equations for an unpolarised
dielectric interface, e.g. Born & Wolf, Principles of Optics, 1.5.
"""

from __future__ import annotations

import numpy as np


def fresnel_dielectric(cos_i: np.ndarray, eta: float) -> np.ndarray:
    """Unpolarised reflectance from air onto a medium of index ``eta``."""
    cos_i = np.clip(cos_i, 0.0, 1.0)
    sin_t2 = (1.0 - cos_i**2) / eta**2
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin_t2))
    r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (r_s**2 + r_p**2)


def skin_brdf(n, wi, wo, albedo, rho_s, m, eta=1.38):
    """Total BRDF (diffuse RGB + white specular) for unit vectors in the last axis.

    ``albedo`` broadcasts against the leading axes with a trailing colour axis.
    Returns an array of shape (..., C); zero where either direction is below
    the surface.
    """
    cos_i = np.sum(n * wi, axis=-1)
    cos_o = np.sum(n * wo, axis=-1)
    above = (cos_i > 0) & (cos_o > 0)
    ci = np.where(above, cos_i, 1.0)
    co = np.where(above, cos_o, 1.0)
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    cos_d = np.clip(np.sum(n * h, axis=-1), 1e-6, 1.0)
    o_h = np.clip(np.sum(wo * h, axis=-1), 1e-6, 1.0)
    tan2 = (1.0 - cos_d**2) / cos_d**2
    D = np.exp(-tan2 / m**2) / (m**2 * cos_d**4)                               # Eq. 13
    G = np.minimum(1.0, np.minimum(2 * cos_d * co / o_h, 2 * cos_d * ci / o_h))  # Eq. 13
    spec = rho_s / np.pi * D * G / (ci * co) * fresnel_dielectric(o_h, eta)     # Eq. 12
    ft = (1.0 - fresnel_dielectric(ci, eta)) * (1.0 - fresnel_dielectric(co, eta))
    diffuse = np.asarray(albedo) / np.pi * ft[..., None]                        # Eq. 10
    total = diffuse + spec[..., None]
    return np.where(above[..., None], total, 0.0)
