"""Merge the fiber camera's exposure brackets into one HDR image.

For exposure ``k`` with mean dark frame ``D_k`` (black level and dark
current at that exposure and temperature, from ``n_d`` frames), the
dark-subtracted signal ``x_k = raw_k - D_k`` has mean ``L t_k`` (``L`` in
counts/s) and, for a linear sensor (EMVA 1288),

    Var(x_k) = L t_k / K + d_k / K (1 + 1/n_d) + sigma_r^2 (1 + 1/n_d)

with ``K`` electrons per count, ``d_k = D_k - black`` the dark signal and
``sigma_r`` the read noise in counts. Each unsaturated exposure is an
unbiased estimate ``x_k / t_k``; the minimum-variance merge weights them
by ``w_k = t_k^2 / Var(x_k)`` [Granados 2010], evaluated at the current
estimate of ``L`` (two passes from the Poisson ML start
``sum x_k / sum t_k``), and the merged variance is ``1 / sum w_k``. The
weights use a 3 x 3 mean of the estimate and the frame-median dark level,
so that they do not correlate with a pixel's own noise (which would bias
the merge upward near the noise floor).

A pixel is saturated in exposure k when its raw code or its dark frame
reaches the saturation code. Flags, per pixel and channel:

* ``SATURATED`` -- saturated in every exposure: value NaN (no information);
* ``BLACK`` -- no unsaturated exposure has ``x_k`` above ``min_signal``
  counts: the value is kept (an unbiased, possibly negative, estimate that
  spot sums need near the noise floor), or NaN with ``nan_black=True``.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4 (HDR of the detector
   fibers from 23 brackets).
.. [2] M. Granados, B. Ajdin, M. Wand, C. Theobalt, H.-P. Seidel,
   H. P. A. Lensch, "Optimal HDR reconstruction with linear digital
   cameras", CVPR 2010.
.. [3] EMVA Standard 1288, release 4.0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fiber_sensor.calibration import CameraNoise

__all__ = ["HdrImage", "merge_brackets", "SATURATED", "BLACK"]

SATURATED, BLACK = np.uint8(1), np.uint8(2)


@dataclass(frozen=True)
class HdrImage:
    """Merged fiber image.

    Attributes
    ----------
    rate_counts_per_s : ndarray of shape (H, W, C)
        Signal rate, counts/s (NaN where saturated in every exposure).
    var_counts2_per_s2 : ndarray of shape (H, W, C)
        Variance of the rate, (counts/s)^2.
    flags : ndarray of uint8, shape (H, W, C)
        ``SATURATED`` and/or ``BLACK`` bits.
    n_used : ndarray of int, shape (H, W, C)
        Exposures that entered the merge.
    longest_unsaturated : ndarray of int, shape (H, W, C)
        Index of the longest unsaturated exposure, -1 if none.
    """

    rate_counts_per_s: np.ndarray
    var_counts2_per_s2: np.ndarray
    flags: np.ndarray
    n_used: np.ndarray
    longest_unsaturated: np.ndarray


def _box3(img: np.ndarray) -> np.ndarray:
    """3 x 3 mean over rows and columns (edge-replicated), shape kept."""
    p = np.pad(img, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = img.shape[:2]
    return sum(p[i:i + h, j:j + w] for i in range(3) for j in range(3)) / 9.0


def merge_brackets(
    frames: np.ndarray,
    exposures_s,
    darks: np.ndarray,
    camera: CameraNoise,
    n_dark: int = 1,
    min_signal: float = 1.0,
    nan_black: bool = False,
    passes: int = 2,
) -> HdrImage:
    """Dark-subtract and merge brackets with noise-aware weights.

    Parameters
    ----------
    frames : ndarray of shape (E, H, W, C)
        Raw lit frames (integer codes).
    exposures_s : array_like of shape (E,)
        Exposure times, s, any order.
    darks : ndarray of shape (E, H, W, C)
        Mean dark frame (source off) at the same exposures and sensor
        temperature, raw codes including the black level.
    camera : CameraNoise
        Black level, saturation code, electrons per count, read noise.
    n_dark : int
        Frames averaged into each dark frame.
    min_signal : float
        Counts above dark an exposure needs for the pixel not to be BLACK.
    nan_black : bool
        Set BLACK pixels to NaN instead of keeping their estimate.
    passes : int
        Re-weighting passes after the Poisson start.

    Returns
    -------
    HdrImage
    """
    raw = np.asarray(frames)
    t = np.asarray(exposures_s, dtype=np.float64)
    dk = np.asarray(darks, dtype=np.float64)
    if raw.ndim != 4 or dk.shape != raw.shape or t.shape != (raw.shape[0],):
        raise ValueError(f"frames {raw.shape}, darks {dk.shape} and exposures {t.shape} must be "
                         "(E, H, W, C), (E, H, W, C) and (E,)")
    tb = t[:, None, None, None]
    valid = (raw < camera.saturation_counts) & (dk < camera.saturation_counts)
    x = raw.astype(np.float64) - dk
    tv = np.where(valid, tb, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(valid, x, 0.0).sum(0) / tv.sum(0)  # Poisson ML start
        inv_n = 1.0 + 1.0 / max(n_dark, 1)
        # Weights must not correlate with the noise of the pixel they weigh: the
        # dark signal is taken per exposure and channel (median over the frame),
        # the signal term from a 3 x 3 mean of the current estimate.
        dark_level = np.median(dk.reshape(dk.shape[0], -1, dk.shape[-1]), axis=1)
        dark_var = (np.maximum(dark_level - camera.black_level_counts, 0.0)
                    / camera.e_per_count * inv_n)[:, None, None, :]
        read_var = camera.read_noise_counts**2 * inv_n
        for _ in range(passes):
            smooth = _box3(np.where(np.isfinite(rate), rate, 0.0))
            var_x = np.maximum(smooth, 0.0)[None] * tb / camera.e_per_count + dark_var + read_var
            w = np.where(valid, tb**2 / var_x, 0.0)
            wsum = w.sum(0)
            rate = (w * np.where(valid, x / tb, 0.0)).sum(0) / wsum
        var = 1.0 / wsum
    n_used = valid.sum(0)
    flags = np.zeros(rate.shape, np.uint8)
    none = n_used == 0
    flags[none] |= SATURATED
    black = ~none & ~np.any(valid & (x > min_signal), axis=0)
    flags[black] |= BLACK
    rate = np.where(none | (black & nan_black), np.nan, rate)
    var = np.where(none, np.inf, var)
    longest = np.where(none, -1, np.argmax(np.where(valid, tb, -np.inf), axis=0))
    return HdrImage(rate, var, flags, n_used, longest)
