"""Camera radiometry: black level, response curve, linearity, vignetting (the fits).

The model these fits parametrise, and that processing applies before Eq. 8,
is :class:`skin_model.radiometry.CameraRadiometry` (one place for both).

Response.  A flat field (a uniform diffuser over the lens) is shot at an
exposure bracket t_k.  The mean raw count above black of a small central
region is a smooth function of t, fitted per colour channel as
y_c(t) = sum_j beta_cj t^j (a linear least-squares fit, weighted by the
shot-noise variance).  Linear counts are defined by the low-signal slope:
x = beta_c1 t, so y = sum_j b_j x^j with b_1 = 1 and b_j = beta_j / beta_1^j,
averaged over channels.  Exposures at the plateau (full well or ADC limit)
are left out and set the usable maximum, which becomes the camera's
``saturation`` for HDR merging.

Vignetting.  A flat-field frame, linearised, is fitted by
s (1 + k1 r^2 + k2 r^4), r the distance from a fitted optical centre over
the half-diagonal; dividing by it makes a camera's response uniform.

References
----------
Debevec & Malik, "Recovering high dynamic range radiance maps from
photographs", SIGGRAPH 1997; EMVA Standard 1288 (2016) for the linear camera
model and the linearity figure; Goldman & Chen, "Vignette and exposure
calibration and compensation", ICCV 2005.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from skin_model.radiometry.camera import CameraRadiometry

RESPONSE_DEGREE = 4        # a cubic response is exactly representable; one degree spare
ROI_FRACTION = 0.2         # central box, as a fraction of each side, for the response means
PLATEAU_TOLERANCE = 0.003  # consecutive bracket means closer than this (relative) are a plateau
USABLE_MARGIN = 0.97       # the usable maximum sits this far below the plateau


class RadiometryError(ValueError):
    """Frames that cannot calibrate a camera's radiometry; the message says why."""


def black_level(dark_frames: np.ndarray) -> np.ndarray:
    """Black level (C,) in DN: the median of dark frames (K, H, W, C) taken with the lens capped."""
    return np.median(np.asarray(dark_frames, float).reshape(-1, dark_frames.shape[-1]), axis=0)


def _roi(shape_hw) -> tuple[slice, slice]:
    h, w = shape_hw
    dh, dw = max(2, int(h * ROI_FRACTION / 2)), max(2, int(w * ROI_FRACTION / 2))
    return slice(h // 2 - dh, h // 2 + dh), slice(w // 2 - dw, w // 2 + dw)


def fit_response(frames: np.ndarray, exposures_s: np.ndarray, black: np.ndarray,
                 bit_depth: int = 12, e_per_count: float = 4.0) -> tuple[np.ndarray, float, float, dict]:
    """Response polynomial from a flat-field bracket.

    Parameters
    ----------
    frames : ndarray of shape (K, H, W, C), raw DN, one frame per exposure
    exposures_s : ndarray of shape (K,), measured exposure times (s)
    black : ndarray of shape (C,), black level (DN)
    e_per_count : float, for the shot-noise weights (an estimate is enough)

    Returns
    -------
    response_b : ndarray of shape (RESPONSE_DEGREE,), b_1 = 1
    usable_max_dn : float
    residual : float, relative rms of the fit over the usable points
    curve : dict with ``exposure_s`` (K,), ``mean_dn`` (K, C), ``used`` (K,), for the QC plot
    """
    t = np.asarray(exposures_s, float)
    order = np.argsort(t)
    t, frames = t[order], np.asarray(frames)[order]
    rs, cs = _roi(frames.shape[1:3])
    y = frames[:, rs, cs, :].reshape(len(t), -1, frames.shape[-1]).astype(float).mean(axis=1) - black
    full = (1 << bit_depth) - 1 - float(np.max(black))
    level = y.mean(axis=1)
    plateau = np.zeros(len(t), bool)
    for k in range(1, len(t)):
        if level[k] <= level[k - 1] * (1 + PLATEAU_TOLERANCE) or level[k] >= 0.995 * full:
            plateau[k:] = True
            break
    usable_top = (level[plateau].min() if plateau.any() else level.max() / USABLE_MARGIN) * USABLE_MARGIN
    used = ~plateau & (level < usable_top) & (level > 2.0)
    if used.sum() < RESPONSE_DEGREE + 3:
        raise RadiometryError(f"only {int(used.sum())} exposures of the flat-field bracket are between "
                              "black and saturation: the bracket does not span the camera's range")
    n_pix = (rs.stop - rs.start) * (cs.stop - cs.start)
    T = np.stack([t[used] ** (j + 1) for j in range(RESPONSE_DEGREE)], axis=-1)
    bs, res = [], []
    for c in range(y.shape[1]):
        sigma = np.sqrt(np.maximum(y[used, c], 1.0) / e_per_count / n_pix + 1e-6 * y[used, c] ** 2)
        beta, *_ = np.linalg.lstsq(T / sigma[:, None], y[used, c] / sigma, rcond=None)
        bs.append(beta / beta[0] ** np.arange(1, RESPONSE_DEGREE + 1))
        res.append(T @ beta / y[used, c] - 1.0)
    usable_max_dn = float(usable_top + np.mean(black))
    curve = {"exposure_s": t.tolist(), "mean_dn": y.tolist(), "used": used.tolist()}
    return np.mean(bs, axis=0), usable_max_dn, float(np.sqrt(np.mean(np.square(res)))), curve


def linearity_error(response_b: np.ndarray, usable_dn: float) -> float:
    """max |y - x| / y over 5%..100% of the usable range: how non-linear the raw camera is."""
    x = np.linspace(0.05, 1.0, 200) * usable_dn
    y = sum(b * x ** (j + 1) for j, b in enumerate(response_b))
    return float(np.max(np.abs(y - x) / y))


def fit_vignetting(linear_flat: np.ndarray, block_px: int = 8) -> tuple[tuple, tuple, float, np.ndarray]:
    """Fit s (1 + k1 r^2 + k2 r^4) to a linearised flat field (H, W, C).

    Returns
    -------
    k : (k1, k2); centre_rc : (row, col) px; residual : relative rms;
    residual_map : ndarray of shape (H // block_px, W // block_px), relative residual per block
    """
    img = np.nanmean(np.asarray(linear_flat, float), axis=-1)
    h, w = img.shape
    hb, wb = h // block_px, w // block_px
    if hb < 4 or wb < 4:
        raise RadiometryError(f"a {h}x{w} flat field is too small to fit vignetting")
    blocks = img[:hb * block_px, :wb * block_px].reshape(hb, block_px, wb, block_px).mean(axis=(1, 3))
    rows = (np.arange(hb) + 0.5) * block_px - 0.5
    cols = (np.arange(wb) + 0.5) * block_px - 0.5
    R, C = np.meshgrid(rows, cols, indexing="ij")
    scale = 0.25 * (h * h + w * w)
    ok = np.isfinite(blocks) & (blocks > 0)
    if ok.mean() < 0.9:
        raise RadiometryError("more than a tenth of the flat field is dark or saturated: "
                              "check that the diffuser covers the lens and the exposure is mid-range")

    def model(p):
        r2 = ((R - p[3]) ** 2 + (C - p[4]) ** 2) / scale
        return p[0] * (1.0 + p[1] * r2 + p[2] * r2 * r2)

    p0 = [float(np.nanmax(blocks)), -0.3, 0.0, (h - 1) / 2, (w - 1) / 2]
    fit = least_squares(lambda p: (model(p) / blocks - 1.0)[ok], p0, x_scale=[p0[0], 0.1, 0.1, 5.0, 5.0])
    rel = model(fit.x) / blocks - 1.0
    rel[~ok] = np.nan
    return ((float(fit.x[1]), float(fit.x[2])), (float(fit.x[3]), float(fit.x[4])),
            float(np.sqrt(np.nanmean(rel**2))), -rel)


def calibrate_camera_radiometry(dark: np.ndarray, bracket: np.ndarray, exposures_s: np.ndarray,
                                flat: np.ndarray, flat_exposure_s: float, bit_depth: int = 12):
    """Black level, response and vignetting of one camera.

    Parameters
    ----------
    dark : ndarray of shape (K, H, W, C), lens-capped frames
    bracket : ndarray of shape (E, H, W, C), flat field at each of ``exposures_s`` (E,)
    flat : ndarray of shape (N, H, W, C), flat-field frames at ``flat_exposure_s``, averaged

    Returns
    -------
    CameraRadiometry, and a dict of QC arrays (response curve, vignetting residual map)
    """
    black = black_level(dark)
    b, top, res, curve = fit_response(bracket, exposures_s, black, bit_depth)
    radio = CameraRadiometry(black, b, top, shape_hw=tuple(flat.shape[1:3]), bit_depth=bit_depth,
                             response_residual=res,
                             linearity_error=linearity_error(b, top - float(np.mean(black))))
    lut = radio.inverse_lut()
    codes = np.clip(np.asarray(flat), 0, lut.size - 1)
    if np.mean(flat >= top) > 0.01:
        raise RadiometryError("the flat field for vignetting is saturated: shorten its exposure")
    linear = lut[codes].mean(axis=0) / flat_exposure_s
    k, centre, vres, vmap = fit_vignetting(linear)
    radio = replace(radio, vignetting_k=tuple(k), vignetting_centre_rc=tuple(centre), vignetting_residual=vres)
    return radio, {"response_curve": curve, "vignetting_residual_map": vmap}
