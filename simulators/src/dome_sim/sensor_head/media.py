"""Skin media of the simulated sensor head and their fiber-averaged profiles.

Each colour channel is a homogeneous half-space (sigma_a, sigma_s', g,
eta = 1.38).  Skin scatters forward: g = 0.9 by default (Nickell et al.
2000 measure 0.8-0.9; at g = 0 the diffusion models look 3-5 % better than
on skin).  Its radial profile comes only from the independent Monte Carlo
of :mod:`dome_sim.photon` (never from a diffusion model), traced once per
reduced albedo at unit scale and tabulated for the default skin
(:mod:`dome_sim.sensor_head.profile_table`), and is averaged over each
detector fiber's core disk:

* the MC tallies uniform annuli of 0.125 transport mean free paths (0.04 mm
  in fair red skin); near a fiber at ``r0`` the
  profile is smoothed by a weighted quadratic fit of ``log R`` over the
  annuli within ``0.15 r0 + core radius`` (the far tail has few photons
  per annulus); the fit's curvature term keeps the smoothing bias under
  ~0.3%, while the MC error falls by the square root of the annuli used;
* the smoothed profile is averaged over the core disk on an 8 x 16 polar
  midpoint grid.

Contact pressure. The membrane's suction compresses the skin under the
head; compression by a factor ``1/k`` multiplies the density of absorbers
and scatterers, i.e. every coefficient, by ``k``. A medium with all
coefficients times ``k`` has exactly ``R_k(r) = k^2 R(k r)`` (the
photon-transport scaling tested in ``test_photon_transport.py``), so one
MC run serves every pressure (and every sigma_tr at one albedo: the run is
at sigma_t' = 1 mm^-1). ``k = 1 + c (p - p_nominal)`` with ``c`` a few % per
kPa; sigma_tr scales by ``k``.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4, Eq. 15, Table 1.
.. [2] L. Wang, S. L. Jacques, L. Zheng, "MCML", Comput. Methods Programs
   Biomed. 47 (1995).
.. [3] S. Nickell et al., "Anisotropy of light propagation in human skin",
   Phys. Med. Biol. 45 (2000) 2873-2886.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dome_sim.sensor_head.profile_table import UNIT_R_MAX, reduced_albedo, unit_profile
from skin_model.subsurface import SIGMA_TR_AVG, scattering_from_albedo, sigma_tr

__all__ = ["SkinMedia", "nominal_media", "draw_site_media", "TABLE1", "FiberProfileTruth",
           "fiber_averaged_profile", "SKIN_G"]

# Weyrich 2006, Table 1: mean and variance of sigma_tr (mm^-1), r/g/b.
TABLE1 = {
    "cheek": ((0.5572, 0.9751, 1.5494), (0.1727, 0.2089, 0.1881)),
    "forehead": ((0.5443, 0.9831, 1.5499), (0.0756, 0.1696, 0.2607)),
    "neck": ((0.6911, 1.2488, 1.9159), (0.2351, 0.3686, 0.4230)),
}
ALPHA_AVG_FAIR = (0.60, 0.42, 0.30)  # average diffuse albedo of fair skin, r/g/b
SKIN_G = 0.9  # Henyey-Greenstein anisotropy of skin (Nickell 2000: 0.8-0.9)


@dataclass(frozen=True)
class SkinMedia:
    """Optical coefficients per colour channel, arrays of shape (C,).

    Attributes
    ----------
    sigma_a, sigma_s_prime : ndarray of shape (C,)
        Absorption and reduced scattering coefficients, mm^-1.
    g : float
        Henyey-Greenstein anisotropy (``sigma_s = sigma_s' / (1 - g)``).
    eta : float
        Relative refractive index skin / outside.
    """

    sigma_a: np.ndarray
    sigma_s_prime: np.ndarray
    g: float = SKIN_G
    eta: float = 1.38

    @property
    def sigma_tr(self) -> np.ndarray:
        """Weyrich 2006, Eq. 15: sqrt(3 sigma_a (sigma_a + sigma_s')), mm^-1."""
        return sigma_tr(self.sigma_a, self.sigma_s_prime)

    def scaled(self, k: float) -> "SkinMedia":
        """All coefficients times ``k`` (compression by 1/k)."""
        return SkinMedia(self.sigma_a * k, self.sigma_s_prime * k, self.g, self.eta)


def nominal_media(g: float = SKIN_G, alpha_avg=ALPHA_AVG_FAIR, sigma_tr_mm=SIGMA_TR_AVG) -> SkinMedia:
    """Skin at the paper's sigma_tr_avg and a fair-skin albedo (Sec. 5.4 inversion)."""
    sa, ssp = scattering_from_albedo(np.asarray(alpha_avg, float), np.asarray(sigma_tr_mm, float))
    return SkinMedia(np.asarray(sa), np.asarray(ssp), float(g))


def draw_site_media(rng: np.random.Generator, site: str, alpha_avg=ALPHA_AVG_FAIR,
                    g: float = SKIN_G) -> SkinMedia:
    """One subject's media at a site, sigma_tr drawn to match Table 1.

    sigma_tr per channel is log-normal with the mean and variance of
    Weyrich 2006, Table 1 for ``site`` ("forehead", "cheek", "neck");
    sigma_a and sigma_s' follow from ``alpha_avg`` by the Sec. 5.4 inversion.
    """
    mean, var = (np.asarray(v, float) for v in TABLE1[site])
    s2 = np.log1p(var / mean**2)  # log-normal with the given mean and variance
    st = np.exp(np.log(mean) - 0.5 * s2 + np.sqrt(s2) * rng.standard_normal(mean.size))
    return nominal_media(g, alpha_avg, st)


@dataclass(frozen=True)
class FiberProfileTruth:
    """MC profile of each fiber core, arrays of shape (N, C).

    Attributes
    ----------
    rd_mm2 : ndarray of shape (N, C)
        Core-averaged exitance per unit power entering the skin, mm^-2.
    reflectance_mm2 : ndarray of shape (N, C)
        The same per unit incident power, ``(1 - F_0) rd_mm2``.
    rel_std : ndarray of shape (N, C)
        Relative MC standard error of ``rd_mm2`` after smoothing.
    """

    rd_mm2: np.ndarray
    reflectance_mm2: np.ndarray
    rel_std: np.ndarray


def _local_log_fit(r_bins, rd, rd_std, r0, half_width_mm):
    """Weighted quadratic fit of log R about r0; returns (coef, rel_std at r0)."""
    for _ in range(4):
        sel = (np.abs(r_bins - r0) <= half_width_mm) & (rd > 0)
        if sel.sum() >= 5:
            break
        half_width_mm *= 2.0
    x = r_bins[sel] - r0
    rel = np.clip(rd_std[sel] / rd[sel], 1e-3, 1.0)
    w = 1.0 / rel
    A = np.stack([np.ones_like(x), x, x * x], -1)
    coef, *_ = np.linalg.lstsq(A * w[:, None], np.log(rd[sel]) * w, rcond=None)
    cov = np.linalg.pinv((A * w[:, None] ** 2).T @ A)
    return coef, float(np.sqrt(max(cov[0, 0], 0.0)))


def _disk_average(coef, r0, core_radius_mm):
    """Mean of exp(quadratic(|p| - r0)) over the core disk centred at r0."""
    n_rho, n_phi = 8, 16
    rho = core_radius_mm * np.sqrt((np.arange(n_rho) + 0.5) / n_rho)  # equal-area rings
    phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    px = r0 + rho[:, None] * np.cos(phi)
    py = rho[:, None] * np.sin(phi)
    x = np.hypot(px, py) - r0
    return float(np.mean(np.exp(coef[0] + coef[1] * x + coef[2] * x * x)))


def fiber_averaged_profile(
    media: SkinMedia,
    radius_mm: np.ndarray,
    core_radius_mm: float,
    k_density: float = 1.0,
    n_photons: int = 300_000,
    rng: int = 0,
    cache_dir=None,
) -> FiberProfileTruth:
    """Core-averaged Monte Carlo profile of every fiber and channel.

    Parameters
    ----------
    media : SkinMedia
        Coefficients of the uncompressed skin.
    radius_mm : ndarray of shape (N,)
        True fiber centre distances from the source, mm.
    core_radius_mm : float
        Detector core radius, mm.
    k_density : float
        Compression factor: coefficients times ``k`` (``R_k(r) = k^2 R(k r)``).
    n_photons, rng, cache_dir
        Passed to :func:`~dome_sim.sensor_head.profile_table.unit_profile`
        (the table, else the Monte Carlo, cached).

    Returns
    -------
    FiberProfileTruth
    """
    sa = np.atleast_1d(np.asarray(media.sigma_a, dtype=np.float64))
    ssp = np.atleast_1d(np.asarray(media.sigma_s_prime, dtype=np.float64))
    radius = np.asarray(radius_mm, dtype=np.float64)
    rd = np.empty((radius.size, sa.size))
    rel = np.empty((radius.size, sa.size))
    for c in range(sa.size):
        # To unit scale: lengths times k sigma_t' (compression shrinks them by 1/k).
        scale = k_density * (sa[c] + ssp[c])
        x, a = radius * scale, core_radius_mm * scale
        if x.max() + a > 0.9 * UNIT_R_MAX:
            raise ValueError(f"fibers beyond {0.9 * UNIT_R_MAX / scale:.1f} mm are not tallied for "
                             f"sigma_t' = {sa[c] + ssp[c]:.3g} / mm at compression {k_density}")
        p = unit_profile(reduced_albedo(sa[c], ssp[c]), media.g, media.eta, n_photons, rng, cache_dir)
        for i, x0 in enumerate(x):
            coef, rel[i, c] = _local_log_fit(p.r, p.rd, p.rd_std, x0, 0.15 * x0 + a)
            rd[i, c] = _disk_average(coef, x0, a) * scale**2  # R_k(r) = k^2 R(k r)
        specular = p.specular
    return FiberProfileTruth(rd, (1.0 - specular) * rd, rel)
