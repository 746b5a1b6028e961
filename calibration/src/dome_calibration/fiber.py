"""Fiber sensor calibration: dark model, per-fiber throughput and radius, phantom check.

Dark.  Lens-capped frames at exposures t and sensor temperatures T give mean
counts fitted as dark(t, T) = offset + rate(T) t with
rate(T) = rate_ref 2^((T - T_ref) / doubling_c) (dark current of silicon
roughly doubles every 6-8 degC): a linear fit per temperature, then a line in
log2(rate) against T.

Throughput.  A flat reference (the same light into every fiber) gives each
spot's flux; its centroid is the spot centre, and the flux over the median
flux is the fiber's relative throughput (per colour channel).

Radius.  A reference phantom of certified R(r) gives flux_j = k throughput_j
R(r_j); each fiber's radius is found by inverting the (monotone) certified
profile, with the one global k chosen so that the median radius equals the
median nominal radius (the bundle's layout is right on average; individual
fibers are not).  A second phantom checks the calibration: its predicted
fluxes must match the measured ones within ``PHANTOM_TOLERANCE``.

Response.  :mod:`dome_calibration.fiber_head` runs these references on the
head and adds the per-fiber response (counts/s per unit collected fraction
of the source power) from the fit phantom's computed profile;
:func:`sensor_document` / :func:`write_sensor_calibration` give the file the
fiber measurement reads (schema ``facedome.fiber-calibration/1``), kept in
``fiber.json`` under ``sensor``.

References
----------
Weyrich et al. 2006, Section 5.4 (the fiber sensor); EMVA Standard 1288
(2016), dark current and its temperature dependence.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from dome_formats.calibration import FIBER_DAILY, FIBER_SENSOR, SchemaVersionError, check_schema

FIBER_SCHEMA = FIBER_DAILY.schema
SENSOR_SCHEMA = FIBER_SENSOR.schema     # the measurement's file (fiber_sensor.calibration)
PHANTOM_TOLERANCE = 0.05   # relative rms of the check phantom against prediction (shot noise + radius error)
SPOT_WINDOW_PX = 4         # half-width of the window that sums a spot's flux and centroid


@dataclass
class DarkModel:
    """dark(t, T) = offset_dn + rate_ref_dn_per_s * 2^((T - t_ref_c) / doubling_c) * t."""

    offset_dn: float
    rate_ref_dn_per_s: float
    t_ref_c: float
    doubling_c: float
    residual_dn: float

    def __call__(self, exposure_s, temperature_c):
        rate = self.rate_ref_dn_per_s * 2.0 ** ((np.asarray(temperature_c) - self.t_ref_c) / self.doubling_c)
        return self.offset_dn + rate * np.asarray(exposure_s)


def fit_dark(mean_dn: np.ndarray, exposure_s: np.ndarray, temperature_c: np.ndarray,
             t_ref_c: float = 25.0) -> DarkModel:
    """Fit the dark model to mean dark counts.

    Parameters
    ----------
    mean_dn : ndarray of shape (N,), mean count of each dark frame
    exposure_s : ndarray of shape (N,), its exposure
    temperature_c : ndarray of shape (N,), its sensor temperature; at least two distinct values
    """
    y, t, T = (np.asarray(a, float) for a in (mean_dn, exposure_s, temperature_c))
    temps = np.unique(T)
    if len(temps) < 2:
        raise ValueError("dark frames at two or more temperatures are needed to fit rate(T)")
    offsets, rates = [], []
    for temp in temps:
        sel = T == temp
        if len(np.unique(t[sel])) < 2:
            raise ValueError(f"dark frames at {temp} degC need two or more exposures")
        slope, icpt = np.polyfit(t[sel], y[sel], 1)
        offsets.append(icpt)
        rates.append(slope)
    rates = np.asarray(rates)
    if np.any(rates <= 0):
        raise ValueError("the dark rate did not rise with exposure: the frames are not dark or too short")
    k, c = np.polyfit(temps - t_ref_c, np.log2(rates), 1)
    model = DarkModel(float(np.median(offsets)), float(2.0**c), t_ref_c, float(1.0 / k), 0.0)
    model.residual_dn = float(np.sqrt(np.mean((model(t, T) - y) ** 2)))
    return model


def spot_fluxes(image: np.ndarray, nominal_rc: np.ndarray, dark_dn: float | np.ndarray,
                window_px: int = SPOT_WINDOW_PX) -> tuple[np.ndarray, np.ndarray]:
    """Spot centres (N, 2) (row, col) and fluxes (N, C) in counts above dark, near ``nominal_rc`` (N, 2)."""
    img = np.asarray(image, float) - dark_dn
    if img.ndim == 2:
        img = img[..., None]
    rc = np.zeros((len(nominal_rc), 2))
    flux = np.zeros((len(nominal_rc), img.shape[-1]))
    for j, (r0, c0) in enumerate(np.asarray(nominal_rc, float)):
        for _ in range(2):                              # re-centre once on the measured centroid
            r, c = int(round(r0)), int(round(c0))
            rs = slice(max(r - window_px, 0), r + window_px + 1)
            cs = slice(max(c - window_px, 0), c + window_px + 1)
            patch = img[rs, cs]
            w = np.clip(patch.sum(axis=-1), 0, None)
            rr, cc = np.mgrid[rs, cs]
            total = w.sum()
            if total > 0:
                r0, c0 = (rr * w).sum() / total, (cc * w).sum() / total
        rc[j] = r0, c0
        flux[j] = patch.sum(axis=(0, 1))
    return rc, flux


def bracket_spot_fluxes(frames: np.ndarray, exposures_s: np.ndarray, dark_dn: np.ndarray,
                        nominal_rc: np.ndarray, saturation_dn: float, window_px: int = SPOT_WINDOW_PX):
    """Spot centres (N, 2), flux rates (N, C) in counts/s and counts used (N, C) from a bracket.

    Per fiber and channel the longest exposure whose window stays below 90% of
    ``saturation_dn`` is used (the fiber sensor's dynamic range needs it).

    Parameters
    ----------
    frames : ndarray of shape (E, rows, cols, C), raw DN
    exposures_s, dark_dn : ndarray of shape (E,), exposure and modelled dark level of each frame
    """
    order = np.argsort(exposures_s)
    rc = None
    rate = counts = None
    for e in order:
        img = np.asarray(frames[e], float)
        if rc is None:
            rc, _ = spot_fluxes(img, nominal_rc, dark_dn[e], window_px)
            rate = np.full((len(rc), img.shape[-1]), np.nan)
            counts = np.zeros_like(rate)
        _, flux = spot_fluxes(img, rc, dark_dn[e], window_px)
        for j, (r, c) in enumerate(np.rint(rc).astype(int)):
            win = img[max(r - window_px, 0):r + window_px + 1, max(c - window_px, 0):c + window_px + 1]
            unsat = win.reshape(-1, img.shape[-1]).max(axis=0) < 0.9 * saturation_dn
            rate[j, unsat] = flux[j, unsat] / exposures_s[e]
            counts[j, unsat] = flux[j, unsat]
    return rc, rate, counts


def throughput(flat_flux: np.ndarray) -> np.ndarray:
    """Relative throughput (N, C): each fiber's flat-reference flux over the median fiber's."""
    f = np.asarray(flat_flux, float)
    return f / np.median(f, axis=0, keepdims=True)


def fiber_radii(phantom_flux: np.ndarray, flat_flux: np.ndarray, profile, nominal_mm: np.ndarray,
                channel: int = 1) -> np.ndarray:
    """Radius (N,) of each fiber from a phantom of certified ``profile(r (N,)) -> R (N, C)``.

    The ratio phantom/flat removes each fiber's throughput; ``channel`` picks the
    colour channel whose profile is inverted (green: best signal).
    """
    ratio = np.asarray(phantom_flux, float)[:, channel] / np.asarray(flat_flux, float)[:, channel]
    nominal = np.asarray(nominal_mm, float)
    lo, hi = 0.5 * nominal.min(), 1.5 * nominal.max()

    def R(r):
        return float(profile(np.array([r]))[0, channel])

    def radii(k):
        out = np.empty(len(ratio))
        for j, x in enumerate(ratio):
            target = x / k
            if not (R(hi) < target < R(lo)):
                out[j] = np.nan
                continue
            out[j] = brentq(lambda r: R(r) - target, lo, hi, xtol=1e-6)
        return out

    # one global k such that the median radius shift is zero (radii grow with k: solve in log k)
    k0 = np.nanmedian(ratio) / R(np.median(nominal))   # NaN: fibers the phantom could not expose
    log_k = brentq(lambda lk: np.nanmedian(radii(k0 * np.exp(lk)) - nominal), -2.0, 2.0, xtol=1e-6)
    return radii(k0 * np.exp(log_k))


def phantom_check(phantom_flux: np.ndarray, flat_flux: np.ndarray, radii_mm: np.ndarray, profile,
                  counts: np.ndarray | None = None, min_counts: float = 400.0):
    """Relative residual (N, C) of measured against predicted fluxes of a check phantom (one global
    scale per channel); NaN where fewer than ``min_counts`` were measured (shot noise over 5%)."""
    pred = np.asarray(flat_flux, float) * profile(np.asarray(radii_mm, float))
    meas = np.asarray(phantom_flux, float)
    ok = np.isfinite(pred) & np.isfinite(meas) & (True if counts is None else counts >= min_counts)
    rel = np.where(ok, meas / np.where(ok, pred, 1.0), np.nan)
    scale = np.nanmedian(rel, axis=0)
    return rel / scale - 1.0


def sensor_document(*, source: str, channels, eta: float, radius_mm, core_diameter_mm: float,
                    image_shape_px, spot_rc_px, spot_sigma_px, aperture_radius_px: float,
                    response_counts_per_s, camera: dict) -> dict:
    """The measurement's calibration document, schema ``facedome.fiber-calibration/1``
    (the table in ``fiber_sensor.calibration``; this package does not import it).

    ``spot_sigma_px`` may be one value for every fiber; ``camera`` needs
    ``black_level_counts``, ``saturation_counts``, ``e_per_count``, ``read_noise_counts``,
    ``bit_depth``.
    """
    r = np.asarray(radius_mm, float)
    resp = np.asarray(response_counts_per_s, float)
    rc = np.asarray(spot_rc_px, float)
    sig = np.broadcast_to(np.asarray(spot_sigma_px, float), r.shape)
    if resp.shape != (r.size, len(channels)) or rc.shape != (r.size, 2):
        raise ValueError(f"response {resp.shape} / spots {rc.shape} do not match {r.size} fibers")
    if np.any(np.diff(r) <= 0) or not np.all(resp > 0):
        raise ValueError("radii must increase and responses be positive")
    return {"schema": SENSOR_SCHEMA, "source": str(source), "channels": list(channels), "eta": float(eta),
            "radius_mm": r.tolist(), "core_diameter_mm": float(core_diameter_mm),
            "image_shape_px": [int(v) for v in image_shape_px], "spot_rc_px": rc.tolist(),
            "spot_sigma_px": [float(v) for v in sig], "aperture_radius_px": float(aperture_radius_px),
            "response_counts_per_s": resp.tolist(),
            "camera": {"black_level_counts": float(camera["black_level_counts"]),
                       "saturation_counts": float(camera["saturation_counts"]),
                       "e_per_count": float(camera["e_per_count"]),
                       "read_noise_counts": float(camera["read_noise_counts"]),
                       "bit_depth": int(camera["bit_depth"])}}


@dataclass
class FiberCalibration:
    """The daily fiber calibration; ``sensor`` is the measurement's document (schema
    ``facedome.fiber-calibration/1``) when the step measured a response, else None."""

    dark: DarkModel
    spot_rc_px: np.ndarray        # (N, 2)
    throughput: np.ndarray        # (N, C)
    radius_mm: np.ndarray         # (N,)
    phantom_rms: float
    sensor: dict | None = None

    def to_json(self) -> dict:
        doc = {"schema": FIBER_SCHEMA, "dark": asdict(self.dark), "spot_rc_px": self.spot_rc_px.tolist(),
               "throughput": self.throughput.tolist(), "radius_mm": self.radius_mm.tolist(),
               "phantom_check_rms": self.phantom_rms}
        if self.sensor is not None:
            doc["sensor"] = self.sensor
        return doc

    def sensor_json(self) -> dict:
        """The schema-(a) document the fiber measurement reads (raises if not measured)."""
        if self.sensor is None:
            raise ValueError("this fiber calibration has no measured response (no phantom response step)")
        return self.sensor


def write_fiber_json(path: Path, calib: FiberCalibration) -> None:
    Path(path).write_text(json.dumps(calib.to_json(), indent=1))


def write_sensor_calibration(path: Path, calib: FiberCalibration | dict) -> None:
    """Write the file ``fiber_sensor.read_fiber_calibration`` reads (``fiber.json``'s
    ``sensor`` part, or a document from :func:`sensor_document`)."""
    doc = calib.sensor_json() if isinstance(calib, FiberCalibration) else calib
    Path(path).write_text(json.dumps(doc, indent=1))


def read_fiber_json(path: Path) -> FiberCalibration:
    doc = json.loads(Path(path).read_text())
    if doc.get("schema") is None:
        raise SchemaVersionError(f"{path} has no schema; this software reads {FIBER_SCHEMA!r}")
    check_schema(doc, FIBER_DAILY, path)
    return FiberCalibration(DarkModel(**doc["dark"]), np.asarray(doc["spot_rc_px"]), np.asarray(doc["throughput"]),
                            np.asarray(doc["radius_mm"]), float(doc["phantom_check_rms"]), doc.get("sensor"))
