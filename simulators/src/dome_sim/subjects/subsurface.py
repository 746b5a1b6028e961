"""Subsurface truth: (sigma_a, sigma_s') per channel from albedo and sigma_tr.

The simulator's subjects are defined by their diffuse albedo and their
translucency sigma_tr (Table 1); the scattering coefficients follow from the
diffuse-BRDF approximation of Jensen et al. 2001 (Weyrich 2006, Eq. 16),
written here on its own, not imported from the fitter.  With
s = sqrt(3 (1 - alpha')), R_d(s) is smooth and decreasing on [0, sqrt(3)],
so a bisection in s inverts it for any albedo in (0, 1), and

    sigma_a = sigma_tr s / 3,   sigma_s' = sigma_tr (1 / s - s / 3)      (Eq. 15)

References
----------
Weyrich et al. 2006, Eqs. 15-16; Jensen et al. 2001, "A practical model for
subsurface light transport"; Egan & Hilgeman 1973 for the F_dr fit.
"""

from __future__ import annotations

import numpy as np


def diffuse_fresnel_reflectance(eta: float) -> float:
    """F_dr, the hemispherically averaged internal Fresnel reflectance (Jensen 2001, Eq. 5)."""
    return -1.440 / eta**2 + 0.710 / eta + 0.668 + 0.0636 * eta


def rd_of_s(s: np.ndarray, eta: float = 1.38) -> np.ndarray:
    """Total diffuse reflectance R_d for s = sqrt(3 (1 - alpha')) (Weyrich 2006, Eq. 16)."""
    f_dr = diffuse_fresnel_reflectance(eta)
    a = (1.0 + f_dr) / (1.0 - f_dr)
    alpha_p = 1.0 - s * s / 3.0
    return 0.5 * alpha_p * (1.0 + np.exp(-4.0 / 3.0 * a * s)) * np.exp(-s)


def scattering_from_albedo(albedo: np.ndarray, sigma_tr_per_mm: np.ndarray, eta: float = 1.38,
                           iterations: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """(sigma_a, sigma_s') per mm, each the shape of ``albedo``, for ``albedo`` in (0, 1).

    ``sigma_tr_per_mm`` broadcasts against ``albedo``.
    """
    target = np.clip(np.asarray(albedo, float), 1e-6, 1.0 - 1e-9)
    lo = np.zeros_like(target)
    hi = np.full_like(target, np.sqrt(3.0))
    for _ in range(iterations):                       # R_d decreases in s
        mid = 0.5 * (lo + hi)
        high = rd_of_s(mid, eta) > target
        lo = np.where(high, mid, lo)
        hi = np.where(high, hi, mid)
    s = np.maximum(0.5 * (lo + hi), 1e-9)
    sigma_tr = np.asarray(sigma_tr_per_mm, float)
    return sigma_tr * s / 3.0, sigma_tr * (1.0 / s - s / 3.0)


def sigma_tr_of(sigma_a: np.ndarray, sigma_s_prime: np.ndarray) -> np.ndarray:
    """sigma_tr = sqrt(3 sigma_a (sigma_a + sigma_s')) (Weyrich 2006, Eq. 15)."""
    return np.sqrt(3.0 * sigma_a * (sigma_a + sigma_s_prime))


def site_weights(face_xy_mm: np.ndarray) -> np.ndarray:
    """Blend weights (V, 3) of the three fiber-sensor sites (forehead, cheek, neck) per point.

    The subject's sigma_tr varies smoothly between the sites where Table 1
    measured it: forehead above the brows, cheeks in the middle of the face,
    neck below the chin.
    """
    y = face_xy_mm[:, 1]
    w_fore = 1.0 / (1.0 + np.exp(-(y - 30.0) / 6.0))
    w_neck = 1.0 / (1.0 + np.exp((y + 62.0) / 5.0))
    w_cheek = np.clip(1.0 - w_fore - w_neck, 0.0, 1.0)
    w = np.stack([w_fore, w_cheek, w_neck], axis=1)
    return w / w.sum(axis=1, keepdims=True)
