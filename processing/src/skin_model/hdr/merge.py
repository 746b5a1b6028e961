"""Merge bracketed raw exposures into relative radiance (Weyrich 2006, Sec. 5).

The dome captures every light/camera image twice, at two exposure settings,
and merges them into high-dynamic-range images [Debevec and Malik 1997]. For
the dome's linear machine-vision sensors the raw count of exposure ``e`` is::

    x_e = raw_e - black = L t_e + noise,   Var(x_e) = g L t_e + sigma_r^2

(``L`` in counts per second, ``g`` counts per photo-electron, ``sigma_r`` the
read noise in counts). A saturated exposure carries only a lower bound and is
dropped; every other exposure is an unbiased measurement of ``L``.

Weights. The minimum-variance combination of the ``x_e / t_e`` weights each
by ``t_e^2 / Var(x_e)`` [Granados et al. 2010]. When photon (shot) noise
dominates, ``Var(x_e) ~ g L t_e`` and the weights are proportional to
``t_e``: the estimate is ``sum x_e / sum t_e``, the maximum-likelihood
estimate for Poisson counts, and it needs no noise calibration. That is the
default. Where read noise matters (dark pixels), pass ``read_noise`` and
``gain`` for the full weights, evaluated at the time-weighted estimate.

Marking, never filling. A pixel for which no exposure is unsaturated and
clearly above black (more than ``min_signal`` counts) is NaN: it was
saturated in all, black in all, or the bracket did not cover it. The caller
decides what to do with it (the lumitexel simply lacks that sample).

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
.. [Debevec and Malik 1997] P. Debevec, J. Malik, "Recovering high dynamic
   range radiance maps from photographs", SIGGRAPH 1997.
.. [Granados et al. 2010] M. Granados et al., "Optimal HDR reconstruction
   with linear digital cameras", CVPR 2010.
"""

from __future__ import annotations

import numpy as np


def _linearise(frames: np.ndarray, black_level, response):
    """Black-subtracted linear signal of each exposure, float64."""
    if response is None:
        return frames.astype(np.float64) - np.asarray(black_level, dtype=np.float64)
    lut = np.asarray(response, dtype=np.float64)
    if lut.ndim != 1 or lut.size < 2:
        raise ValueError(f"response must be a 1-D lookup table of linear values, got shape {lut.shape}")
    if not np.issubdtype(frames.dtype, np.integer):
        raise ValueError("a response curve needs integer raw codes to look up")
    codes = np.clip(frames, 0, lut.size - 1)
    black = np.interp(np.asarray(black_level, dtype=np.float64), np.arange(lut.size), lut)
    return lut[codes] - black


def merge_hdr(frames, exposures_s, black_level, saturation, *, response=None,
              min_signal: float = 1.0, read_noise=None, gain=None) -> np.ndarray:
    """Merge an exposure bracket of raw frames into radiance in counts per second.

    Parameters
    ----------
    frames : array_like of shape (E, H, W) or (E, H, W, C)
        Raw integer counts (row, column, optional channel), one frame per
        exposure, all of the same scene.
    exposures_s : array_like of shape (E,)
        Exposure time of each frame in seconds, positive.
    black_level : float or array_like of shape (C,)
        Raw count of zero light (per channel if given as an array).
    saturation : float or array_like of shape (C,)
        Raw count at or above which a pixel is saturated; that exposure is
        not used for the pixel.
    response : array_like of shape (L,), optional
        Lookup table from raw code to a linear signal for non-linear cameras
        (e.g. from a response calibration). ``black_level`` and
        ``saturation`` stay in raw codes; the black level is looked up too.
        ``None`` (default) means the sensor is linear.
    min_signal : float, default 1.0
        A pixel needs at least one unsaturated exposure with more than this
        many counts above black; otherwise it is NaN ("too dark in all").
    read_noise : float, optional
        Read noise standard deviation in counts. With ``gain``, switches from
        time weights to the minimum-variance weights ``t^2 / Var(x)``.
    gain : float, optional
        Counts per photo-electron (shot-noise variance is ``gain * counts``).

    Returns
    -------
    ndarray of shape (H, W) or (H, W, C), float32
        Radiance in counts per second (relative to the camera's sensitivity);
        NaN where no exposure is usable.
    """
    frames = np.asarray(frames)
    if frames.ndim not in (3, 4):
        raise ValueError(f"frames must have shape (E, H, W) or (E, H, W, C), got {frames.shape}")
    t = np.asarray(exposures_s, dtype=np.float64)
    if t.shape != (frames.shape[0],) or not np.all(t > 0.0):
        raise ValueError(f"exposures_s must hold {frames.shape[0]} positive times, got {t}")
    t_e = t.reshape((-1,) + (1,) * (frames.ndim - 1))
    x = _linearise(frames, black_level, response)
    usable = frames < np.asarray(saturation)
    valid = np.any(usable & (x > min_signal), axis=0)
    x_u = np.where(usable, x, 0.0)
    t_u = np.where(usable, t_e, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        # weights proportional to t_e: sum x_e / sum t_e (shot-noise optimal)
        radiance = x_u.sum(axis=0) / t_u.sum(axis=0)
        if read_noise is not None and gain is not None:
            # minimum-variance weights t^2 / (g L t + sigma_r^2) at the first estimate
            var = gain * np.maximum(radiance, 0.0) * t_e + float(read_noise) ** 2
            w = np.where(usable, t_e * t_e / var, 0.0)
            radiance = (w * x_u / t_e).sum(axis=0) / w.sum(axis=0)
    return np.where(valid, radiance, np.nan).astype(np.float32)
