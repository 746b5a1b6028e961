"""Parallel one-pass kernels for histograms over masked maps (numba).

A texture transfer at 2048 x 2048 visits about 30 million band values per
channel and iteration, twice (to count them and to remap them); NumPy's
temporaries made those passes the bulk of its time.  These kernels do each
in one pass over the values, touching only the masked ones: in parallel for
large arrays, serially for small ones (most bands of a pyramid are small, and a
parallel region costs a thread hand-over that a loaded machine makes long).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["masked_range", "masked_counts", "masked_remap"]

PARALLEL_FROM = 1 << 20      # values; below this a serial pass is faster


def _range_py(values, mask, n_threads):
    lo = np.full(n_threads, np.inf)
    hi = np.full(n_threads, -np.inf)
    n = values.size
    chunk = (n + n_threads - 1) // n_threads
    for t in numba.prange(n_threads):
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            v = values[i]
            if mask[i] and np.isfinite(v):
                if v < lo[t]:
                    lo[t] = v
                if v > hi[t]:
                    hi[t] = v
    return lo.min(), hi.max()


def _counts_py(values, mask, lo, scale, n_bins, n_threads):
    part = np.zeros((n_threads, n_bins), dtype=np.int64)
    n = values.size
    chunk = (n + n_threads - 1) // n_threads
    for t in numba.prange(n_threads):
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            v = values[i]
            if mask[i] and np.isfinite(v):
                k = int((v - lo) * scale)
                k = min(max(k, 0), n_bins - 1)
                part[t, k] += 1
    return part.sum(axis=0)


def _remap_py(values, mask, x0, inv_step, table, out):
    last = table.size - 1
    for i in numba.prange(values.size):
        v = values[i]
        if mask[i] and np.isfinite(v):
            p = min(max((v - x0) * inv_step, 0.0), float(last))
            k = min(int(p), last - 1)
            w = p - k
            out[i] = table[k] * (1.0 - w) + table[k + 1] * w
        else:
            out[i] = v


_range = (numba.njit(cache=True)(_range_py), numba.njit(parallel=True, cache=True)(_range_py))
_counts = (numba.njit(cache=True)(_counts_py),
           numba.njit(parallel=True, cache=True)(_counts_py))
_remap = (numba.njit(cache=True)(_remap_py), numba.njit(parallel=True, cache=True)(_remap_py))


def _threads(n: int) -> tuple[int, int]:
    """(variant, thread count) for ``n`` values."""
    return (1, numba.get_num_threads()) if n >= PARALLEL_FROM else (0, 1)


def _flat(values, mask):
    v = np.ascontiguousarray(values, dtype=np.float32).ravel()
    m = (np.ones(v.size, dtype=np.bool_) if mask is None
         else np.ascontiguousarray(mask, dtype=np.bool_).ravel())
    if m.size != v.size:
        raise ValueError(f"a mask of {m.size} values for {v.size}")
    return v, m


def masked_range(values, mask=None) -> tuple[float, float]:
    """(min, max) of the finite values where ``mask``; (inf, -inf) when there are none."""
    v, m = _flat(values, mask)
    variant, threads = _threads(v.size)
    return _range[variant](v, m, threads)


def masked_counts(values, mask, lo: float, hi: float, n_bins: int) -> np.ndarray:
    """Counts of the finite values where ``mask`` in ``n_bins`` equal bins over [lo, hi]."""
    v, m = _flat(values, mask)
    variant, threads = _threads(v.size)
    return _counts[variant](v, m, lo, n_bins / (hi - lo), n_bins, threads)


def masked_remap(values, mask, x0: float, step: float, table: np.ndarray) -> np.ndarray:
    """``table`` (equally spaced from ``x0`` by ``step``) interpolated at the values where
    ``mask``; other values (and non-finite ones) are copied.  Float32 of ``values``' shape."""
    v, m = _flat(values, mask)
    out = np.empty_like(v)
    _remap[_threads(v.size)[0]](v, m, np.float32(x0), np.float32(1.0 / step), np.ascontiguousarray(table, np.float32),
           out)
    return out.reshape(np.shape(values))
