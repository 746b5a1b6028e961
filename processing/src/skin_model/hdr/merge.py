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

Speed. At paper scale the merge runs 2,400 times per face, so it is one
numba pass over the raw frames (:func:`_merge_kernel`): integer codes in,
float32 out, per-channel black, saturation and (optional) response looked
up once, accumulation in float64 per pixel, rows in parallel. It reads each
raw value once and writes each output once (memory speed); ``dome bench
hdr`` measures it against OpenCV. :func:`merge_hdr_reference` is the plain
NumPy statement of the same formulas, kept as the test's reference.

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

import math

import numpy as np
from numba import njit, prange


def _per_channel(value, channels: int, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.ndim == 0:
        return np.full(channels, float(v))
    if v.shape != (channels,):
        raise ValueError(f"{name} must be a number or hold one value per channel ({channels}), got shape {v.shape}")
    return np.ascontiguousarray(v)


@njit(parallel=True, cache=True)
def _merge_kernel(frames, t_s, black_row, sat_row, lut, min_signal, full_weights, gain, read_var, out):
    """One pass over the bracket, a row of pixels at a time: ``out[h, j]`` = radiance or NaN.

    Parameters
    ----------
    frames : ndarray of shape (E, H, N), N = W C (channels interleaved), integer or float dtype
    t_s : ndarray of shape (E,) float32, exposure times
    black_row, sat_row : ndarray of shape (N,) float32, the channels' raw black level
        (through ``lut`` if one is given) and saturation, tiled along a row
    lut : ndarray of shape (L,) float32, raw code to linear signal; empty for a linear sensor
    min_signal : float, counts above black a usable exposure must exceed somewhere
    full_weights : bool, use the minimum-variance weights ``t^2 / (g L t + sigma_r^2)``
    gain, read_var : float, counts per electron and read-noise variance
    out : ndarray of shape (H, N) float32, written

    Exposure-outer loops over a row make the inner loop branch-free (selects),
    so LLVM vectorises it; sums are float32 (exact for raw counts below 2^24).
    """
    E, H, N = frames.shape
    n_lut = lut.shape[0]
    zero = np.float32(0.0)
    for h in prange(H):
        sx = np.zeros(N, np.float32)
        st = np.zeros(N, np.float32)
        good = np.zeros(N, np.bool_)
        for e in range(E):
            fe = frames[e, h]
            te = t_s[e]
            for j in range(N):
                raw = np.float32(fe[j])
                if n_lut > 0:
                    x = lut[min(max(np.int64(raw), 0), n_lut - 1)] - black_row[j]
                else:
                    x = raw - black_row[j]
                use = raw < sat_row[j]
                sx[j] += x if use else zero
                st[j] += te if use else zero
                good[j] |= use and (x > min_signal)
        row = out[h]
        for j in range(N):
            row[j] = sx[j] / st[j] if good[j] else np.float32(np.nan)   # weights t_e: sum x / sum t
        if full_weights:                                                # t^2 / (g L t + sigma_r^2)
            sx[:] = 0.0
            st[:] = 0.0
            for e in range(E):
                fe = frames[e, h]
                te = t_s[e]
                for j in range(N):
                    raw = np.float32(fe[j])
                    if n_lut > 0:
                        x = lut[min(max(np.int64(raw), 0), n_lut - 1)] - black_row[j]
                    else:
                        x = raw - black_row[j]
                    if raw < sat_row[j]:
                        wt = te * te / (gain * max(row[j], zero) * te + read_var)
                        sx[j] += wt * x / te
                        st[j] += wt
            for j in range(N):
                if good[j]:
                    row[j] = sx[j] / st[j]


def _check(frames, exposures_s):
    frames = np.asarray(frames)
    if frames.ndim not in (3, 4):
        raise ValueError(f"frames must have shape (E, H, W) or (E, H, W, C), got {frames.shape}")
    t = np.asarray(exposures_s, dtype=np.float64)
    if t.shape != (frames.shape[0],) or not np.all(t > 0.0):
        raise ValueError(f"exposures_s must hold {frames.shape[0]} positive times, got {t}")
    return frames, t


def _lookup(frames, response):
    if response is None:
        return np.zeros(0)
    lut = np.asarray(response, dtype=np.float64)
    if lut.ndim != 1 or lut.size < 2:
        raise ValueError(f"response must be a 1-D lookup table of linear values, got shape {lut.shape}")
    if not np.issubdtype(frames.dtype, np.integer):
        raise ValueError("a response curve needs integer raw codes to look up")
    return np.ascontiguousarray(lut)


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
    frames, t = _check(frames, exposures_s)
    lut = _lookup(frames, response)
    grey = frames.ndim == 3
    f4 = frames[..., None] if grey else frames
    if f4.dtype == np.bool_ or not (np.issubdtype(f4.dtype, np.integer) or np.issubdtype(f4.dtype, np.floating)):
        raise ValueError(f"frames must hold integer (or float) raw counts, got dtype {f4.dtype}")
    E, H, W, C = f4.shape
    black = _per_channel(black_level, C, "black_level")
    sat = _per_channel(saturation, C, "saturation")
    black_lin = np.interp(black, np.arange(lut.size), lut) if lut.size else black
    full = read_noise is not None and gain is not None
    out = np.empty((H, W * C), np.float32)
    _merge_kernel(np.ascontiguousarray(f4).reshape(E, H, W * C), t.astype(np.float32),
                  np.tile(black_lin, W).astype(np.float32), np.tile(sat, W).astype(np.float32),
                  lut.astype(np.float32), np.float32(min_signal), full, np.float32(gain if full else 0.0),
                  np.float32(float(read_noise) ** 2 if full else 0.0), out)
    out = out.reshape(H, W, C)
    return out[..., 0] if grey else out


def merge_hdr_reference(frames, exposures_s, black_level, saturation, *, response=None,
                        min_signal: float = 1.0, read_noise=None, gain=None) -> np.ndarray:
    """:func:`merge_hdr` as plain NumPy array formulas: the tests' reference (slow)."""
    frames, t = _check(frames, exposures_s)
    lut = _lookup(frames, response)
    if lut.size == 0:
        x = frames.astype(np.float64) - np.asarray(black_level, dtype=np.float64)
    else:
        black = np.interp(np.asarray(black_level, dtype=np.float64), np.arange(lut.size), lut)
        x = lut[np.clip(frames, 0, lut.size - 1)] - black
    t_e = t.reshape((-1,) + (1,) * (frames.ndim - 1))
    usable = frames < np.asarray(saturation)
    valid = np.any(usable & (x > min_signal), axis=0)
    x_u = np.where(usable, x, 0.0)
    t_u = np.where(usable, t_e, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        radiance = x_u.sum(axis=0) / t_u.sum(axis=0)
        if read_noise is not None and gain is not None:
            var = gain * np.maximum(radiance, 0.0) * t_e + float(read_noise) ** 2
            w = np.where(usable, t_e * t_e / var, 0.0)
            radiance = (w * x_u / t_e).sum(axis=0) / w.sum(axis=0)
    return np.where(valid, radiance, np.nan).astype(np.float32)
