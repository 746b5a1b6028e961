"""Push-pull interpolation: filling the empty texels of a sparsely known map.

The paper densely interpolates per-vertex data "using push-pull
interpolation into texture maps of 2048x2048 resolution" (Weyrich 2006,
Sec. 4), the pull-push algorithm of Gortler et al. 1996 (The Lumigraph,
Sec. 3.2): *pull* builds a pyramid of weighted averages, each coarser
texel the weight-normalised mean of its 2x2 children with weight
``min(1, sum w)``; *push* fills each finer level from the coarser one where
its own weight is below one, ``v = w v + (1 - w) v_coarse``.  Known texels
(weight 1) are returned unchanged; every texel ends with a value when any
texel had weight.

References
----------
.. [Gortler 1996] S. Gortler, R. Grzeszczuk, R. Szeliski, M. Cohen,
   "The Lumigraph", SIGGRAPH 1996, Sec. 3.2 (pull-push).
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 4.
"""

from __future__ import annotations

import numba
import numpy as np


# levels with fewer texels run on one thread: the pyramid's top levels are a few thousand texels,
# less work than starting a parallel region (and, on a loaded machine, waiting for its threads)
PARALLEL_MIN_TEXELS = 1 << 16


@numba.njit(cache=True)
def _pull_row(values, weights, out_v, out_w, i) -> None:
    """Row ``i`` of a pull level: 2x2 weight-normalised means, weights ``min(1, sum w)``."""
    h, w, c = values.shape
    for j in range(out_w.shape[1]):
        s_w = 0.0
        for di in range(2):
            for dj in range(2):
                y, x = 2 * i + di, 2 * j + dj
                if y < h and x < w and weights[y, x] > 0:
                    s_w += weights[y, x]
                    for k in range(c):
                        out_v[i, j, k] += weights[y, x] * values[y, x, k]
        if s_w > 0:
            for k in range(c):
                out_v[i, j, k] /= s_w
        out_w[i, j] = min(s_w, 1.0)


@numba.njit(cache=True, parallel=True)
def _pull_parallel(values, weights, out_v, out_w) -> None:
    for i in numba.prange(out_w.shape[0]):
        _pull_row(values, weights, out_v, out_w, i)


@numba.njit(cache=True)
def _pull_serial(values, weights, out_v, out_w) -> None:
    for i in range(out_w.shape[0]):
        _pull_row(values, weights, out_v, out_w, i)


def _pull(values: np.ndarray, weights: np.ndarray):
    """One pull level: 2x2 weight-normalised means (H/2, W/2, C), weights ``min(1, sum w)``."""
    h, w, c = values.shape
    out_v = np.zeros(((h + 1) // 2, (w + 1) // 2, c), values.dtype)
    out_w = np.zeros(out_v.shape[:2], weights.dtype)
    (_pull_parallel if h * w >= PARALLEL_MIN_TEXELS else _pull_serial)(values, weights, out_v, out_w)
    return out_v, out_w


@numba.njit(cache=True)
def _push_row(values, weights, coarse, out, i) -> None:
    """Row ``i`` of a push level: ``v = w v + (1 - w) v_coarse`` with the coarse parent of each texel."""
    for j in range(values.shape[1]):
        a = weights[i, j]
        for k in range(values.shape[2]):
            up = coarse[i // 2, j // 2, k]
            out[i, j, k] = up if a <= 0.0 else a * values[i, j, k] + (1.0 - a) * up


@numba.njit(cache=True, parallel=True)
def _push_parallel(values, weights, coarse, out) -> None:
    for i in numba.prange(values.shape[0]):
        _push_row(values, weights, coarse, out, i)


@numba.njit(cache=True)
def _push_serial(values, weights, coarse, out) -> None:
    for i in range(values.shape[0]):
        _push_row(values, weights, coarse, out, i)


def _push(values: np.ndarray, weights: np.ndarray, coarse: np.ndarray, out: np.ndarray) -> None:
    """One push level into ``out``: ``v = w v + (1 - w) v_coarse`` with the coarse parent of each texel.

    ``out`` may be ``values`` itself (each texel is read before it is
    written) or a float32 map (the float64 value rounded once, as ``astype``).
    """
    h, w = weights.shape
    (_push_parallel if h * w >= PARALLEL_MIN_TEXELS else _push_serial)(values, weights, coarse, out)


def push_pull(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Fill texels of weight < 1 from coarser averages of the known ones.

    Parameters
    ----------
    values : ndarray of shape (H, W) or (H, W, C)
        Map values; never read (may be NaN) where ``weights`` is 0.
    weights : ndarray of shape (H, W)
        Confidence in [0, 1]: 1 known, 0 unknown.

    Returns
    -------
    ndarray of the shape of ``values``, float64
        Known texels unchanged; the others interpolated. All NaN if no
        texel had weight.
    """
    values = np.asarray(values, dtype=np.float64)
    return push_pull_into(values, weights, np.empty(values.shape))


def push_pull_into(values: np.ndarray, weights: np.ndarray, out: np.ndarray) -> np.ndarray:
    """:func:`push_pull` written into ``out`` (C-contiguous, the shape of ``values``; float64 or float32).

    The pyramid is computed in float64 either way; a float32 ``out`` holds
    the float64 result rounded once (the same numbers as
    ``push_pull(values, weights).astype(np.float32)``) without the float64
    map.  ``values`` is not modified.  Returns ``out``.
    """
    values = np.asarray(values, dtype=np.float64)
    weights = np.clip(np.asarray(weights, dtype=np.float64), 0.0, 1.0)
    if weights.shape != values.shape[:2]:
        raise ValueError(f"weights {weights.shape} must match the map's (H, W) {values.shape[:2]}")
    if out.shape != values.shape or not out.flags.c_contiguous or out.dtype not in (np.float32, np.float64):
        raise ValueError(f"out must be a C-contiguous float32/float64 array of shape {values.shape}, got "
                         f"{out.dtype} {out.shape}")
    if not np.any(weights > 0):
        out[...] = np.nan
        return out
    v3 = values.reshape(values.shape[:2] + (-1,))          # texels of weight 0 are never read
    o3 = out.reshape(v3.shape)
    levels = [(v3, weights)]
    while max(levels[-1][1].shape) > 1:                            # Gortler 1996: pull
        levels.append(_pull(*levels[-1]))
    if len(levels) == 1:
        o3[...] = v3
        return out
    filled = levels[-1][0]
    for v, w in reversed(levels[1:-1]):                            # Gortler 1996: push, in place on
        _push(v, w, filled, v)                                     # the pulled levels this call owns
        filled = v
    _push(v3, weights, filled, o3)                                 # the finest level into ``out``
    return out
