"""Skin media of the simulated sensor head and their fiber-averaged profiles.

Each colour channel is a homogeneous half-space (sigma_a, sigma_s', g,
eta = 1.38). Its radial profile comes only from the independent Monte Carlo
of :mod:`dome_sim.photon` (never from a diffusion model), and is averaged
over each detector fiber's core disk:

* the MC tallies uniform 0.05 mm annuli; near a fiber at ``r0`` the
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
MC run serves every pressure. ``k = 1 + c (p - p_nominal)`` with ``c`` a
few % per kPa; sigma_tr scales by ``k``.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4, Eq. 15, Table 1.
.. [2] L. Wang, S. L. Jacques, L. Zheng, "MCML", Comput. Methods Programs
   Biomed. 47 (1995).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dome_sim.photon import simulate_pencil_beam
from skin_model.subsurface import SIGMA_TR_AVG, scattering_from_albedo, sigma_tr

__all__ = ["SkinMedia", "nominal_media", "draw_site_media", "TABLE1", "FiberProfileTruth",
           "fiber_averaged_profile"]

# Weyrich 2006, Table 1: mean and variance of sigma_tr (mm^-1), r/g/b.
TABLE1 = {
    "cheek": ((0.5572, 0.9751, 1.5494), (0.1727, 0.2089, 0.1881)),
    "forehead": ((0.5443, 0.9831, 1.5499), (0.0756, 0.1696, 0.2607)),
    "neck": ((0.6911, 1.2488, 1.9159), (0.2351, 0.3686, 0.4230)),
}
R_MAX_MM, N_BINS = 16.0, 320  # one MC tally (0.05 mm annuli) serves every pressure
ALPHA_AVG_FAIR = (0.60, 0.42, 0.30)  # average diffuse albedo of fair skin, r/g/b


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
    g: float = 0.0
    eta: float = 1.38

    @property
    def sigma_tr(self) -> np.ndarray:
        """Weyrich 2006, Eq. 15: sqrt(3 sigma_a (sigma_a + sigma_s')), mm^-1."""
        return sigma_tr(self.sigma_a, self.sigma_s_prime)

    def scaled(self, k: float) -> "SkinMedia":
        """All coefficients times ``k`` (compression by 1/k)."""
        return SkinMedia(self.sigma_a * k, self.sigma_s_prime * k, self.g, self.eta)


def nominal_media(g: float = 0.0, alpha_avg=ALPHA_AVG_FAIR, sigma_tr_mm=SIGMA_TR_AVG) -> SkinMedia:
    """Skin at the paper's sigma_tr_avg and a fair-skin albedo (Sec. 5.4 inversion)."""
    sa, ssp = scattering_from_albedo(np.asarray(alpha_avg, float), np.asarray(sigma_tr_mm, float))
    return SkinMedia(np.asarray(sa), np.asarray(ssp), float(g))


def draw_site_media(rng: np.random.Generator, site: str, alpha_avg=ALPHA_AVG_FAIR,
                    g: float = 0.0) -> SkinMedia:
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
    n_photons: int = 1_000_000,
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
        Passed to :func:`dome_sim.photon.simulate_pencil_beam` (cached).

    Returns
    -------
    FiberProfileTruth
    """
    r = np.asarray(radius_mm, dtype=np.float64) * k_density  # lengths shrink by 1/k
    a = core_radius_mm * k_density
    n_ch = np.asarray(media.sigma_a).size
    rd = np.empty((r.size, n_ch))
    rel = np.empty((r.size, n_ch))
    if r.max() + a > 0.9 * R_MAX_MM:
        raise ValueError(f"fibers beyond {0.9 * R_MAX_MM} mm (after compression) are not tallied")
    for c in range(n_ch):
        p = simulate_pencil_beam(
            float(media.sigma_a[c]), float(media.sigma_s_prime[c]) / (1.0 - media.g),
            g=media.g, eta=media.eta, n_photons=n_photons, rng=rng,
            r_max_mm=R_MAX_MM, n_bins=N_BINS, cache_dir=cache_dir)
        for i, r0 in enumerate(r):
            coef, rel[i, c] = _local_log_fit(p.r_mm, p.rd_mm2, p.rd_std_mm2, r0, 0.15 * r0 + a)
            rd[i, c] = _disk_average(coef, r0, a)
        specular = p.specular
    rd *= k_density**2  # R_k(r) = k^2 R(k r)
    return FiberProfileTruth(rd, (1.0 - specular) * rd, rel)
