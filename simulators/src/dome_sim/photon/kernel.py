"""Numba kernel: photon random walk in a semi-infinite medium.

One function, :func:`transport`, follows photon packets (MCML style,
Wang et al. 1995) from a normally incident pencil beam at the origin into
the half-space ``z > 0`` with absorption ``sigma_a``, scattering
``sigma_s`` and a Henyey-Greenstein phase function of asymmetry ``g``:

* free paths ``-ln(xi) / sigma_t``;
* implicit capture: at each interaction the packet deposits the fraction
  ``sigma_a / sigma_t`` of its weight (the absorbed tally) and scatters;
* at the surface the packet splits deterministically: ``w (1 - F_r)``
  leaves (tallied at its exit radius), ``w F_r`` is specularly reflected
  back into the medium (``F_r = 1`` beyond the critical angle); a new free
  path is drawn after the reflection (exponential paths are memoryless);
* Russian roulette below ``w_min``: survive with probability ``1/m``
  with weight ``m w``, so energy is conserved in expectation.

Photons are split into fixed chunks, each with its own splitmix64 stream
seeded by the caller, so results do not depend on the number of threads.
Tallies are per chunk, which gives batch-means error bars for free.

References
----------
.. [1] L. Wang, S. L. Jacques, L. Zheng, "MCML - Monte Carlo modeling of
   light transport in multi-layered tissues", Comput. Methods Programs
   Biomed. 47 (1995) 131-146.
.. [2] L. G. Henyey, J. L. Greenstein, "Diffuse radiation in the galaxy",
   Astrophys. J. 93 (1941) 70-83.
.. [3] S. Vigna, "Further scramblings of Marsaglia's xorshift generators"
   (splitmix64), J. Comput. Appl. Math. 315 (2017).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV_2_53 = 1.0 / 9007199254740992.0

# Totals per chunk, columns of the `totals` array returned by `transport`.
EXIT, EXIT_FAR, ABSORBED, ROULETTE_GAIN, ROULETTE_LOSS, EVENTS = range(6)


@njit(cache=True, inline="always")
def _next(state):
    """splitmix64: returns (new state, uniform double in [0, 1))."""
    state = state + _GOLDEN
    z = state
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return state, float(z >> _S11) * _INV_2_53


@njit(cache=True, inline="always")
def fresnel_exit(cos_i, eta):
    """Unpolarised Fresnel reflectance from inside a medium of index eta."""
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)  # Snell's law
    if sin2_t >= 1.0:
        return 1.0  # total internal reflection
    cos_t = math.sqrt(1.0 - sin2_t)
    r_s = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    r_p = (eta * cos_t - cos_i) / (eta * cos_t + cos_i)
    return 0.5 * (r_s * r_s + r_p * r_p)


@njit(cache=True, inline="always")
def _sample_hg(g, xi):
    """cos(theta) of the Henyey-Greenstein phase function (inverse CDF)."""
    if abs(g) < 1e-6:
        return 2.0 * xi - 1.0
    tmp = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi)
    return (1.0 + g * g - tmp * tmp) / (2.0 * g)


@njit(cache=True, parallel=True)
def transport(sigma_a, sigma_s, g, eta, seeds, n_per_chunk, bin_mm, n_bins, w_min, m):
    """Follow ``n_per_chunk[c]`` photons in each chunk ``c``.

    Parameters
    ----------
    sigma_a, sigma_s : float
        Absorption and scattering coefficients, mm^-1.
    g : float
        Henyey-Greenstein asymmetry.
    eta : float
        Relative index of refraction (medium / outside).
    seeds : ndarray of uint64, shape (K,)
        One stream seed per chunk.
    n_per_chunk : ndarray of int64, shape (K,)
        Photons per chunk.
    bin_mm : float
        Width of the annular exit bins, mm.
    n_bins : int
        Number of annular bins; exits beyond ``n_bins * bin_mm`` go to
        ``EXIT_FAR``.
    w_min, m : float
        Russian roulette threshold and survival factor.

    Returns
    -------
    exit_weight : ndarray of shape (K, n_bins)
        Exited weight per chunk and annulus (per entering photon packet,
        not normalised).
    totals : ndarray of shape (K, 6)
        Columns EXIT, EXIT_FAR, ABSORBED, ROULETTE_GAIN, ROULETTE_LOSS,
        EVENTS (interaction count, for the cost figure).
    """
    n_chunks = seeds.shape[0]
    exit_weight = np.zeros((n_chunks, n_bins))
    totals = np.zeros((n_chunks, 6))
    sigma_t = sigma_a + sigma_s
    albedo = sigma_s / sigma_t
    for c in prange(n_chunks):
        state = seeds[c]
        for _ in range(n_per_chunk[c]):
            x = 0.0
            y = 0.0
            z = 0.0
            ux = 0.0
            uy = 0.0
            uz = 1.0  # normal incidence, refracted straight down
            w = 1.0
            while True:
                state, xi = _next(state)
                step = -math.log(1.0 - xi) / sigma_t  # free path
                if uz < 0.0 and z + step * uz <= 0.0:
                    # Reaches the surface: split into transmitted and reflected.
                    t = -z / uz
                    x += t * ux
                    y += t * uy
                    z = 0.0
                    f_r = fresnel_exit(-uz, eta)
                    out = w * (1.0 - f_r)
                    r = math.sqrt(x * x + y * y)
                    k = int(r / bin_mm)
                    if k < n_bins:
                        exit_weight[c, k] += out
                    else:
                        totals[c, EXIT_FAR] += out
                    totals[c, EXIT] += out
                    w -= out
                    uz = -uz
                else:
                    x += step * ux
                    y += step * uy
                    z += step * uz
                    totals[c, EVENTS] += 1.0
                    absorbed = w * (1.0 - albedo)  # implicit capture
                    totals[c, ABSORBED] += absorbed
                    w -= absorbed
                    state, xi = _next(state)
                    cos_t = _sample_hg(g, xi)
                    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
                    state, xi = _next(state)
                    phi = 2.0 * math.pi * xi
                    cos_p = math.cos(phi)
                    sin_p = math.sin(phi)
                    if abs(uz) > 0.99999:
                        ux = sin_t * cos_p
                        uy = sin_t * sin_p
                        uz = cos_t if uz > 0.0 else -cos_t
                    else:
                        tmp = math.sqrt(1.0 - uz * uz)
                        nx = sin_t * (ux * uz * cos_p - uy * sin_p) / tmp + ux * cos_t
                        ny = sin_t * (uy * uz * cos_p + ux * sin_p) / tmp + uy * cos_t
                        uz = -sin_t * cos_p * tmp + uz * cos_t
                        ux = nx
                        uy = ny
                if w <= 0.0:
                    break
                if w < w_min:
                    state, xi = _next(state)
                    if xi * m < 1.0:
                        totals[c, ROULETTE_GAIN] += (m - 1.0) * w
                        w *= m
                    else:
                        totals[c, ROULETTE_LOSS] += w
                        break
    return exit_weight, totals
