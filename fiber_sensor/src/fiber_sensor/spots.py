"""Find the 28 detector fiber spots in the HDR image and integrate them.

Localisation, robust to a shifted bundle and to spots near the noise floor:

1. *global shift*: cross-correlate ``log(1 + white / s)`` (white = sum of
   channels, ``s`` the noise scale; the log lets dim spots count as much as
   bright ones) with a template of unit Gaussians at the calibrated spot
   centres, over integer shifts up to ``max_shift_px``, then refine by a
   parabola through the correlation peak;
2. *local refinement*: each spot with enough signal (SNR above
   ``refine_snr``) gets an intensity-weighted centroid in a window of
   ``1.5 aperture`` around its shifted position (three iterations); a
   refined centre that moves more than ``max_jitter_px`` from the shifted
   one is rejected; dim spots keep the shifted calibrated centre.

Integration: the sum of the rate over pixels whose centres lie within the
calibration's aperture radius, and its variance, the sum of the pixel
variances (pixels are independent after dark subtraction). A saturated
(NaN) pixel inside the aperture makes the spot NaN and flags it.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4, Fig. 9 (HDR image of
   the detector fibers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fiber_sensor.calibration import FiberCalibration
from fiber_sensor.hdr import HdrImage

__all__ = ["SpotMeasurement", "find_spots", "integrate_spots", "measure_spots"]


@dataclass(frozen=True)
class SpotMeasurement:
    """Spot centres and integrated signals.

    Attributes
    ----------
    rc_px : ndarray of shape (N, 2)
        Spot centres used, (row, col) px.
    shift_px : ndarray of shape (2,)
        Global shift found against the calibration, px.
    refined : ndarray of bool, shape (N,)
        Spots whose centre was refined individually.
    flux_counts_per_s : ndarray of shape (N, C)
        Aperture sum of the rate, counts/s (NaN if saturated).
    flux_std_counts_per_s : ndarray of shape (N, C)
        Its standard deviation, counts/s.
    saturated : ndarray of bool, shape (N, C)
        A pixel in the aperture was saturated in every exposure.
    """

    rc_px: np.ndarray
    shift_px: np.ndarray
    refined: np.ndarray
    flux_counts_per_s: np.ndarray
    flux_std_counts_per_s: np.ndarray
    saturated: np.ndarray


def _white(hdr: HdrImage) -> tuple[np.ndarray, float]:
    rate = hdr.rate_counts_per_s
    fill = np.nanmax(rate) if np.any(np.isfinite(rate)) else 0.0
    white = np.where(np.isfinite(rate), rate, fill).sum(-1)
    sd = np.sqrt(np.where(np.isfinite(hdr.var_counts2_per_s2), hdr.var_counts2_per_s2, 0.0).sum(-1))
    return white, float(np.median(sd)) + 1e-30


def _global_shift(white, noise, rc0, sigma, max_shift):
    img = np.log1p(np.maximum(white, 0.0) / (3.0 * noise))
    rr, cc = np.indices(img.shape)
    shifts = np.arange(-max_shift, max_shift + 1)
    score = np.zeros((shifts.size, shifts.size))
    half = int(np.ceil(3 * sigma.max()))
    for (r0, c0), s in zip(rc0, sigma):  # correlation, summed spot by spot (small windows)
        for a, dr in enumerate(shifts):
            rs = slice(max(int(round(r0)) + dr - half, 0), int(round(r0)) + dr + half + 1)
            for b, dc in enumerate(shifts):
                cs = slice(max(int(round(c0)) + dc - half, 0), int(round(c0)) + dc + half + 1)
                g = np.exp(-((rr[rs, cs] - r0 - dr) ** 2 + (cc[rs, cs] - c0 - dc) ** 2)
                           / (2 * s * s))
                score[a, b] += np.sum(g * img[rs, cs])
    a, b = np.unravel_index(np.argmax(score), score.shape)

    def vertex(f_m, f_0, f_p):  # sub-pixel peak of a parabola through three samples
        den = f_m - 2 * f_0 + f_p
        return 0.0 if den >= 0 else float(np.clip(0.5 * (f_m - f_p) / den, -0.5, 0.5))

    da = vertex(score[a - 1, b], score[a, b], score[a + 1, b]) if 0 < a < shifts.size - 1 else 0.0
    db = vertex(score[a, b - 1], score[a, b], score[a, b + 1]) if 0 < b < shifts.size - 1 else 0.0
    return np.array([shifts[a] + da, shifts[b] + db])


def find_spots(hdr: HdrImage, calibration: FiberCalibration, max_shift_px: int = 6,
               max_jitter_px: float = 1.5, refine_snr: float = 30.0):
    """Locate every spot; returns ``(rc_px (N, 2), shift_px (2,), refined (N,))``."""
    white, noise = _white(hdr)
    rc0, sig = calibration.spot_rc_px, calibration.spot_sigma_px
    shift = _global_shift(white, noise, rc0, sig, max_shift_px)
    rc = rc0 + shift
    refined = np.zeros(len(rc), bool)
    rr, cc = np.indices(white.shape)
    win = 1.5 * calibration.aperture_radius_px
    var_white = np.where(np.isfinite(hdr.var_counts2_per_s2), hdr.var_counts2_per_s2, 0).sum(-1)
    for j in range(len(rc)):
        c = rc[j].copy()
        for _ in range(3):
            m = np.hypot(rr - c[0], cc - c[1]) <= win
            v = np.maximum(white[m], 0.0)
            if v.sum() <= refine_snr * np.sqrt(var_white[m].sum()):
                break  # too dim to place by itself
            c = np.array([np.sum(v * rr[m]), np.sum(v * cc[m])]) / v.sum()
        else:
            if np.hypot(*(c - rc[j])) <= max_jitter_px:
                rc[j], refined[j] = c, True
    return rc, shift, refined


def integrate_spots(hdr: HdrImage, rc_px: np.ndarray, aperture_radius_px: float):
    """Aperture sums; returns ``(flux (N, C), flux_std (N, C), saturated (N, C))``."""
    rr, cc = np.indices(hdr.rate_counts_per_s.shape[:2])
    n, n_ch = len(rc_px), hdr.rate_counts_per_s.shape[2]
    flux, var, sat = np.empty((n, n_ch)), np.empty((n, n_ch)), np.zeros((n, n_ch), bool)
    for j, (r0, c0) in enumerate(rc_px):
        m = np.hypot(rr - r0, cc - c0) <= aperture_radius_px
        vals, vv = hdr.rate_counts_per_s[m], hdr.var_counts2_per_s2[m]
        sat[j] = ~np.all(np.isfinite(vals), axis=0)
        flux[j] = np.where(sat[j], np.nan, np.nansum(vals, axis=0))
        var[j] = np.where(sat[j], np.nan, np.sum(np.where(np.isfinite(vv), vv, 0.0), axis=0))
    return flux, np.sqrt(var), sat


def measure_spots(hdr: HdrImage, calibration: FiberCalibration, **kwargs) -> SpotMeasurement:
    """:func:`find_spots` then :func:`integrate_spots`."""
    rc, shift, refined = find_spots(hdr, calibration, **kwargs)
    flux, std, sat = integrate_spots(hdr, rc, calibration.aperture_radius_px)
    return SpotMeasurement(rc, shift, refined, flux, std, sat)
