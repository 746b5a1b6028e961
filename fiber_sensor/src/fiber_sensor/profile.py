"""Radial profile R(r) from the integrated fiber spots.

Units and absolute scale. The calibration's ``response_j,c`` is the
aperture count rate fiber ``j`` would give if its core collected all of
the source power. The core of area ``A`` at distance ``r_j`` collects
``A R_inc(r_j)`` of it, so

    R_inc(r_j) = S_j / (response_j A)       [mm^-2 per unit incident power]

is the exitance per unit area per unit power leaving the source fiber
(the Monte Carlo's ``reflectance_mm2``). The diffusion models are written
per unit power *entering* the skin (Jensen 2001's R_d(r), Weyrich 2006's
R(r)); the beam loses the normal-incidence Fresnel fraction
``F_0 = ((eta - 1)/(eta + 1))^2`` (0.0255 at eta = 1.38), so

    R(r_j) = R_inc(r_j) / (1 - F_0)          [mm^-2 per unit entering power]

which is what :func:`skin_model.fit_profile` takes. ``R`` is the core
average, not the value at the core centre (the difference is under 1%
beyond 1 mm for a 0.2 mm core).

Uncertainty: ``sigma_R = R sqrt((sigma_S / S)^2 + u_resp^2)`` with
``u_resp`` the relative response uncertainty of the calibration (default 0,
a common scale error does not change sigma_tr's slope information much
but does bias absolute fits). Fibers below ``snr_min`` are NaN and flagged
"below floor"; saturated fibers are NaN and flagged too.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 4 (R(r)) and Sec. 5.4.
.. [2] H. W. Jensen et al., "A Practical Model for Subsurface Light
   Transport", SIGGRAPH 2001, Sec. 2.4.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass

import numpy as np

from fiber_sensor.calibration import FiberCalibration
from fiber_sensor.spots import SpotMeasurement

__all__ = ["FiberProfile", "radial_profile", "write_profile_csv", "read_profile_csv"]


@dataclass(frozen=True)
class FiberProfile:
    """R(r) of one site.

    Attributes
    ----------
    r_mm : ndarray of shape (N,)
        Fiber distances from the source, mm (from the calibration).
    rd_mm2 : ndarray of shape (N, C)
        R(r) per unit power entering the skin, mm^-2 (NaN where unusable).
    rd_std_mm2 : ndarray of shape (N, C)
        One-sigma uncertainty, mm^-2.
    reflectance_mm2 : ndarray of shape (N, C)
        R per unit incident source power, mm^-2.
    below_floor, saturated : ndarray of bool, shape (N, C)
        Why a value is NaN.
    channels : tuple of str
    """

    r_mm: np.ndarray
    rd_mm2: np.ndarray
    rd_std_mm2: np.ndarray
    reflectance_mm2: np.ndarray
    below_floor: np.ndarray
    saturated: np.ndarray
    channels: tuple[str, ...]


def radial_profile(spots: SpotMeasurement, calibration: FiberCalibration, snr_min: float = 3.0,
                   response_rel_std: float = 0.0) -> FiberProfile:
    """Convert spot fluxes (counts/s) to R(r) in mm^-2; see the module docstring."""
    scale = calibration.response_counts_per_s * calibration.core_area_mm2  # counts/s per mm^-2
    f0 = ((calibration.eta - 1.0) / (calibration.eta + 1.0)) ** 2  # normal-incidence Fresnel
    s, ss = spots.flux_counts_per_s, spots.flux_std_counts_per_s
    with np.errstate(invalid="ignore", divide="ignore"):
        snr = s / ss
    below = ~spots.saturated & ~(snr >= snr_min)
    bad = below | spots.saturated
    r_inc = np.where(bad, np.nan, s / scale)
    rd = r_inc / (1.0 - f0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.sqrt((ss / s) ** 2 + response_rel_std**2)
    return FiberProfile(calibration.radius_mm.copy(), rd, np.abs(rd) * rel, r_inc, below,
                        spots.saturated.copy(), calibration.channels)


def write_profile_csv(path: str | os.PathLike, profile: FiberProfile) -> None:
    """profile.csv: r_mm, R_<ch> (mm^-2 per entering power), sigma_<ch>, flag_<ch>.

    Flags: ``ok``, ``below_floor``, ``saturated``. Values are written with
    17 significant digits (float64 round trip).
    """
    ch = profile.channels
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["r_mm", *[f"R_{c}_per_mm2" for c in ch], *[f"sigma_{c}_per_mm2" for c in ch],
                    *[f"flag_{c}" for c in ch]])
        for j, r in enumerate(profile.r_mm):
            flags = ["saturated" if profile.saturated[j, c] else
                     "below_floor" if profile.below_floor[j, c] else "ok" for c in range(len(ch))]
            w.writerow([repr(float(r)), *[repr(float(v)) for v in profile.rd_mm2[j]],
                        *[repr(float(v)) for v in profile.rd_std_mm2[j]], *flags])


def read_profile_csv(path: str | os.PathLike):
    """Read profile.csv; returns ``(r_mm (N,), R (N, C), sigma (N, C), flags (N, C))``."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    n_ch = (len(rows[0]) - 1) // 3
    data = rows[1:]
    r = np.array([float(row[0]) for row in data])
    rd = np.array([[float(v) for v in row[1:1 + n_ch]] for row in data])
    sd = np.array([[float(v) for v in row[1 + n_ch:1 + 2 * n_ch]] for row in data])
    flags = np.array([row[1 + 2 * n_ch:] for row in data])
    return r, rd, sd, flags
