"""Scattering coefficients from skin albedo (Weyrich 2006, Section 5.4).

The paper measures the translucency ``sigma_tr`` once for a population
(``sigma_tr_avg``, Table 1) and recovers ``sigma_a`` and ``sigma_s'`` of a
face from its average diffuse albedo ``alpha_avg`` alone: invert the total
diffuse reflectance of the dipole (Eq. 16) for the apparent albedo
``alpha'``, then ``sigma_t' = sigma_tr / sqrt(3 (1 - alpha'))``,
``sigma_s' = alpha' sigma_t'`` and ``sigma_a = sigma_t' - sigma_s'``.

The paper inverts Eq. 16 with a secant root finder in ``alpha'``. That is
fragile: ``dR_d / dalpha'`` is infinite at ``alpha' = 1``, and for skin
albedos secant steps leave [0, 1]. Here the unknown is
``s = sqrt(3 (1 - alpha'))`` in [0, sqrt(3)], in which

    log R_d(s) = log(1 - s^2/3) + log(1 + exp(-4/3 A s)) - s - log 2

is smooth and strictly decreasing (every term's derivative is <= 0, the
last is -1). A Newton iteration on it, safeguarded by bisection of a
bracket that always holds the root, converges in a handful of steps for
every ``R_d`` in (0, 1). ``s`` also gives the coefficients in closed form:
``sigma_a = sigma_tr s / 3`` and ``sigma_s' = sigma_tr (1/s - s/3)``.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Sec. 5.4,
   Eqs. 15, 16.
.. [2] H. W. Jensen, J. Buhler, "A Rapid Hierarchical Rendering Technique
   for Translucent Materials", SIGGRAPH 2002 (sigma_s' = alpha' sigma_t').
.. [3] H. W. Jensen et al., "A Practical Model for Subsurface Light
   Transport", SIGGRAPH 2001, Sec. 2.5.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from skin_model.subsurface.dipole import ETA_SKIN
from skin_model.subsurface.fresnel import internal_reflection_A

__all__ = ["apparent_albedo", "scattering_from_albedo"]

_SQRT3 = np.sqrt(3.0)


def _log_rd_of_s(s: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    """``log R_d`` of Eq. 16 and its derivative, as functions of s."""
    one_minus = (_SQRT3 - s) * (_SQRT3 + s)  # 3 alpha' without cancellation
    e = np.exp(-k * s)
    with np.errstate(divide="ignore"):
        log_rd = np.log(one_minus / 3.0) + np.log1p(e) - s - np.log(2.0)
        dlog_rd = -2.0 * s / one_minus - k * e / (1.0 + e) - 1.0
    return log_rd, dlog_rd


def _apparent_s(rd: ArrayLike, eta: float, max_iter: int = 100) -> np.ndarray:
    """Solve Eq. 16 for ``s = sqrt(3 (1 - alpha'))``; nan outside [0, 1]."""
    rd = np.asarray(rd, dtype=np.float64)
    k = 4.0 / 3.0 * internal_reflection_A(eta)  # Weyrich 2006, Eq. 16: 4/3 A
    inside = (rd > 0.0) & (rd < 1.0)
    log_target = np.log(np.where(inside, rd, 0.5))
    lo = np.zeros(rd.shape)  # log R_d(lo) > target, always
    hi = np.full(rd.shape, _SQRT3)  # log R_d(hi) = -inf < target
    # Start from the tangent at s = 0, R_d ~ 1 - (1 + 2A/3) s, clipped.
    s = np.clip((1.0 - np.where(inside, rd, 0.5)) / (1.0 + 0.5 * k), 0.0, 0.99 * _SQRT3)
    for _ in range(max_iter):
        f, df = _log_rd_of_s(s, k)
        h = f - log_target
        lo = np.where(h > 0.0, s, lo)
        hi = np.where(h <= 0.0, s, hi)
        with np.errstate(invalid="ignore", divide="ignore"):
            s_newton = s - h / df
        ok = np.isfinite(s_newton) & (s_newton > lo) & (s_newton < hi)
        s_next = np.where(ok, s_newton, 0.5 * (lo + hi))
        done = np.abs(s_next - s) <= 4e-16 * np.maximum(s, 1.0)
        s = s_next
        if np.all(done | ~inside):
            break
    s = np.where(rd == 0.0, _SQRT3, np.where(rd == 1.0, 0.0, s))
    return np.where(inside | (rd == 0.0) | (rd == 1.0), s, np.nan)


def apparent_albedo(rd: ArrayLike, eta: float = ETA_SKIN) -> np.ndarray:
    """Invert the dipole's total diffuse reflectance (Eq. 16) for ``alpha'``.

    Parameters
    ----------
    rd : array_like
        Total diffuse reflectance (pi times the BRDF of Eq. 16), any shape;
        the paper uses the average albedo ``alpha_avg``.
    eta : float
        Relative index of refraction (skin / air).

    Returns
    -------
    ndarray
        ``alpha'`` in [0, 1], shape of ``rd``; nan where ``rd`` is outside
        [0, 1] (Eq. 16 ranges over [0, 1] as ``alpha'`` does).
        ``jensen_diffuse_reflectance(apparent_albedo(rd)) == rd`` to ~1e-15.
    """
    s = _apparent_s(rd, eta)
    # alpha' = 1 - s^2 / 3, factored where it would cancel (alpha' -> 0)
    return np.where(s < 1.0, 1.0 - s * s / 3.0, (_SQRT3 - s) * (_SQRT3 + s) / 3.0)


def scattering_from_albedo(
    alpha_avg: ArrayLike, sigma_tr: ArrayLike, eta: float = ETA_SKIN
) -> tuple[np.ndarray, np.ndarray]:
    """``(sigma_a, sigma_s')`` from the average albedo and ``sigma_tr``.

    Parameters
    ----------
    alpha_avg : array_like
        Average total diffuse reflectance of the albedo map, per channel
        (shape (C,) or any shape broadcasting with ``sigma_tr``).
    sigma_tr : array_like
        Effective transport coefficient, mm^-1 (``sigma_tr_avg`` of
        Weyrich 2006: [0.5508, 0.9791, 1.5497] for r, g, b).
    eta : float
        Relative index of refraction (skin / air).

    Returns
    -------
    sigma_a, sigma_s_prime : ndarray
        Absorption and reduced scattering coefficients, mm^-1, of the
        broadcast shape. ``sigma_s'`` is inf where ``alpha_avg == 1``.
    """
    s = _apparent_s(alpha_avg, eta)
    sigma_tr = np.asarray(sigma_tr, dtype=np.float64)
    # Weyrich 2006, Sec. 5.4: sigma_t' = sigma_tr / sqrt(3 (1 - alpha'))
    # sigma_s' = alpha' sigma_t' and sigma_a = sigma_t' - sigma_s', i.e.
    sigma_a = sigma_tr * s / 3.0
    with np.errstate(divide="ignore"):
        sigma_s_prime = sigma_tr * (1.0 / s - s / 3.0)
    return sigma_a, sigma_s_prime
