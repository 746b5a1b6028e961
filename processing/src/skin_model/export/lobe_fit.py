"""The Torrance-Sparrow lobe of the skin model as the GGX lobe of OpenPBR and glTF, fitted over angles.

OpenPBR Surface and glTF 2.0 have one microfacet distribution, GGX
(Trowbridge-Reitz) with Smith height-correlated masking, where the skin
model has Beckmann's with the V-cavity ``G`` (Weyrich 2006, Eqs. 12-13).  No
closed form maps one onto the other, so for each Beckmann ``m`` this module
fits a GGX ``alpha`` and a scale ``s`` by least squares, comparing the two
lobes with the same Fresnel term (so only the distribution and masking
differ)::

    f_TS(m)      = (1/pi) D_m G_V Fr / (cos_i cos_o)         (Eq. 12 with rho_s = 1)
    f_GGX(alpha) = s D_GGX,alpha G_Smith,alpha Fr / (cos_i cos_o)

over pairs of directions within 70 degrees of the normal (the dome's
cameras and LEDs see a face up to about that), and reports the residual
``sqrt(sum (f_GGX - f_TS)^2 / sum f_TS^2)``: what the mapping loses.  Then
``rho_s`` maps to a specular weight ``4 s rho_s`` (Eq. 12 has no 1/4) and
``alpha`` to a roughness ``sqrt(alpha)`` (both targets square their
roughness).  GGX has longer tails than Beckmann, so at the same peak it
reflects more at large half-angles; the fit trades the peak against them.

References
----------
.. [Walter 2007] B. Walter et al., "Microfacet Models for Refraction through Rough Surfaces", EGSR 2007.
.. [OpenPBR 2024] Academy Software Foundation, OpenPBR Surface specification v1.1, Sec. "Specular".
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares

from skin_model.bench.synthetic import fibonacci_hemisphere
from skin_model.brdf.fresnel import ETA_SKIN, fresnel_reflectance
from skin_model.brdf.torrance_sparrow import torrance_sparrow

__all__ = ["LobeFit", "ggx_lobe", "fit_ggx_to_ts", "ggx_table", "ggx_of_m"]

MAX_ANGLE_DEG = 70.0


def _pairs(count: int = 160):
    d = fibonacci_hemisphere(count, z_min=np.cos(np.radians(MAX_ANGLE_DEG)))
    i, o = np.meshgrid(np.arange(count), np.arange(count), indexing="ij")
    return d[i.ravel()], d[o.ravel()]


def ggx_lobe(wi: np.ndarray, wo: np.ndarray, alpha: float, eta: float = ETA_SKIN) -> np.ndarray:
    """``D_GGX G_Smith Fr / (cos_i cos_o)`` about the normal +z for unit directions (N, 3) [Walter 2007]."""
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    c_h, c_i, c_o = h[:, 2], wi[:, 2], wo[:, 2]
    a2 = alpha * alpha
    # Walter 2007, Eq. 33: D = alpha^2 / (pi cos^4 (alpha^2 + tan^2)^2)
    t2 = (1.0 - c_h ** 2) / c_h ** 2
    d = a2 / (np.pi * c_h ** 4 * (a2 + t2) ** 2)

    def lam(c):   # Smith's Lambda for GGX, Walter 2007, Eq. 34 (height-correlated form below)
        return 0.5 * (-1.0 + np.sqrt(1.0 + a2 * (1.0 - c * c) / (c * c)))

    g = 1.0 / (1.0 + lam(c_i) + lam(c_o))
    return d * g * fresnel_reflectance(np.sum(wo * h, axis=1), eta) / (c_i * c_o)


@dataclass(frozen=True)
class LobeFit:
    """GGX ``alpha`` and scale ``s`` fitted to the Torrance-Sparrow lobe of ``m``; ``residual`` relative."""

    m: float
    alpha: float
    scale: float
    residual: float


def fit_ggx_to_ts(m: float, eta: float = ETA_SKIN) -> LobeFit:
    """The least-squares GGX lobe of Torrance-Sparrow roughness ``m`` (see the module docstring)."""
    wi, wo = _pairs()
    n = np.broadcast_to([0.0, 0.0, 1.0], wi.shape)
    target = torrance_sparrow(n, wi, wo, 1.0, float(m), eta)

    def resid(x):
        return x[1] * ggx_lobe(wi, wo, x[0], eta) - target

    fit = least_squares(resid, x0=[float(m), 1.0], bounds=([1e-3, 1e-3], [2.0, 10.0]))
    return LobeFit(float(m), float(fit.x[0]), float(fit.x[1]),
                   float(np.sqrt(np.sum(fit.fun ** 2) / np.sum(target ** 2))))


@lru_cache(maxsize=4)
def ggx_table(eta: float = ETA_SKIN, count: int = 12) -> tuple[LobeFit, ...]:
    """Fits at ``count`` roughnesses ``m`` from 0.05 to 1.0, spaced evenly in log m."""
    return tuple(fit_ggx_to_ts(m, eta) for m in np.geomspace(0.05, 1.0, count))


def ggx_of_m(m: np.ndarray, eta: float = ETA_SKIN) -> tuple[np.ndarray, np.ndarray]:
    """GGX ``alpha`` and scale ``s`` for Beckmann roughness map ``m`` (any shape), interpolated in log m."""
    table = ggx_table(float(eta))
    lm = np.log([f.m for f in table])
    x = np.log(np.clip(np.asarray(m, float), table[0].m, table[-1].m))
    return (np.interp(x, lm, [f.alpha for f in table]), np.interp(x, lm, [f.scale for f in table]))
