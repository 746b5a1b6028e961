"""256-bin histograms: matching, interpolation and distance.

Weyrich 2006, Sec. 8, edits a face by matching histograms: texture by
matching the histograms of an albedo map's pyramid bands (Heeger and Bergen
1995), BRDF parameters per face region by *histogram interpolation*
(Matusik et al. 2005), which moves a distribution part of the way towards
another.  Both work on the inverse cumulative distribution: matching maps a
value x of the source to ``F_t^-1(F_s(x))``; interpolating with weight t maps
it to ``(1 - t) x + t F_t^-1(F_s(x))``, whose distribution is the displacement
interpolation of the two (its inverse CDF is the weighted mean of theirs).

A :class:`Histogram` keeps its bin edges, so that two of them describe
distributions on any ranges; the CDF is taken piecewise linear within a bin
(the values of a bin spread uniformly over it), which keeps the maps
monotone and continuous.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 8.
.. [2] D. J. Heeger, J. R. Bergen, SIGGRAPH 1995, Sec. 3.2 (match-histogram).
.. [3] W. Matusik, M. Zwicker, F. Durand, "Texture Design Using a Simplicial
   Complex of Morphable Textures", SIGGRAPH 2005, Sec. 4 (histogram
   interpolation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.edit._kernels import masked_counts, masked_range, masked_remap

__all__ = ["Histogram", "N_BINS", "histogram", "match", "interpolate", "transfer_map",
           "wasserstein", "barycentre"]

N_BINS = 256        # Weyrich 2006, Sec. 8: "Each histogram has 256 bins."


@dataclass(frozen=True)
class Histogram:
    """Counts over equal bins.

    Attributes
    ----------
    edges : ndarray of float64, shape (B + 1,)
    counts : ndarray of float64, shape (B,)
    """

    edges: np.ndarray
    counts: np.ndarray

    @property
    def total(self) -> float:
        return float(self.counts.sum())

    def cdf(self) -> np.ndarray:
        """F at each edge, from 0 to 1, shape (B + 1,)."""
        c = np.concatenate([[0.0], np.cumsum(self.counts)])
        return c / c[-1] if c[-1] > 0 else c

    def quantile(self, u: np.ndarray) -> np.ndarray:
        """F^-1(u), piecewise linear; empty bins are skipped, so it is monotone."""
        cdf = self.cdf()
        keep = np.concatenate([[True], np.diff(cdf) > 0])
        return np.interp(u, cdf[keep], self.edges[keep])

    def to_vector(self) -> np.ndarray:
        """The counts normalised to sum to one (one block of the paper's vector H)."""
        t = self.total
        return self.counts / t if t > 0 else self.counts.copy()


def histogram(values: np.ndarray, n_bins: int = N_BINS, value_range=None,
              mask=None) -> Histogram:
    """The histogram of the finite entries of ``values`` (where ``mask``, if given).

    Parameters
    ----------
    values : ndarray of any shape
    n_bins : int
    value_range : (float, float), optional
        Defaults to the counted values' range (widened a hair when all are equal).
    mask : ndarray of bool of ``values``' shape, optional

    Raises
    ------
    ValueError
        When there is no finite value to count.
    """
    lo, hi = masked_range(values, mask)
    if not lo <= hi:
        raise ValueError("no finite value to make a histogram of")
    if value_range is not None:
        lo, hi = value_range
    if not hi > lo:
        pad = max(abs(lo), 1.0) * 1e-6
        lo, hi = lo - pad, hi + pad
    counts = masked_counts(values, mask, lo, hi, n_bins).astype(np.float64)
    return Histogram(np.linspace(lo, hi, n_bins + 1), counts)


_TABLE = 4096      # points of the tabulated transfer map (16 per bin of 256)


def transfer_map(source: Histogram, target: Histogram, n_points: int = _TABLE):
    """x -> F_t^-1(F_s(x)) tabulated on ``n_points`` equal steps over the source's range.

    Both CDFs are piecewise linear, so the map is piecewise linear and monotone; 16
    points a source bin follow its kinks to a small fraction of a target bin.

    Returns
    -------
    x0, step : float
    table : ndarray of float64, shape (n_points,)
    """
    x = np.linspace(source.edges[0], source.edges[-1], n_points)
    table = target.quantile(np.interp(x, source.edges, source.cdf()))
    return float(x[0]), float(x[1] - x[0]), table


def match(values: np.ndarray, target: Histogram, mask=None) -> np.ndarray:
    """``values`` remapped so that their histogram is ``target``'s (Heeger 1995, Sec. 3.2).

    Only finite values where ``mask`` (default: all) are remapped, the rest are copied.
    Returns float32 of ``values``' shape.
    """
    return interpolate(values, target, 1.0, mask=mask)


def interpolate(values: np.ndarray, target: Histogram, t: float, mask=None,
                source: Histogram | None = None) -> np.ndarray:
    """Move ``values`` a fraction ``t`` of the way to ``target``'s distribution (Matusik 2005).

    ``t = 0`` returns the values, ``t = 1`` matches the histogram.  ``source`` is the
    histogram of the values where ``mask``, computed when not given.
    """
    if not 0.0 <= t <= 1.0:
        raise ValueError(f"an interpolation weight must be in [0, 1], got {t}")
    if t == 0.0:
        return np.array(values, dtype=np.float32)
    try:
        source = source or histogram(values, target.counts.size, mask=mask)
    except ValueError:                       # nothing finite to move
        return np.array(values, dtype=np.float32)
    x0, step, table = transfer_map(source, target)
    identity = x0 + step * np.arange(table.size)
    return masked_remap(values, mask, x0, step, (1.0 - t) * identity + t * table)


def wasserstein(a: Histogram, b: Histogram, n_points: int = 1024) -> float:
    """The earth mover's distance between two histograms: the integral of |F_a^-1 - F_b^-1|."""
    u = (np.arange(n_points) + 0.5) / n_points
    return float(np.mean(np.abs(a.quantile(u) - b.quantile(u))))


def barycentre(histograms: list[Histogram], weights=None, n_bins: int = N_BINS,
               n_points: int = 4096) -> Histogram:
    """The histogram whose inverse CDF is the weighted mean of ``histograms``' (Matusik 2005).

    Histogram interpolation among several textures takes their barycentric
    combination in inverse-CDF space; with equal weights it is a group's
    typical distribution (in 1-D, the Wasserstein barycentre): its median is
    the mean of the members' medians and its spread the mean of their spreads,
    where pooling the counts would add the spread between members.

    Parameters
    ----------
    histograms : list of Histogram, on any ranges
    weights : sequence of float, optional
        Non-negative, not all zero (default equal); normalised to sum to one.
    n_bins : int
        Bins of the result, over the range the mean inverse CDF spans.
    n_points : int
        Equal-probability points the inverse CDFs are averaged at.

    Raises
    ------
    ValueError
        No histogram, an empty one, or weights that do not fit.
    """
    if not histograms:
        raise ValueError("no histogram to average")
    if any(h.total <= 0 for h in histograms):
        raise ValueError("an empty histogram has no inverse CDF to average")
    w = np.ones(len(histograms)) if weights is None else np.asarray(weights, np.float64)
    if w.shape != (len(histograms),) or np.any(w < 0) or not w.sum() > 0:
        raise ValueError(f"{w.size} weights for {len(histograms)} histograms, or some negative")
    w = w / w.sum()
    u = (np.arange(n_points) + 0.5) / n_points
    q = sum(wi * h.quantile(u) for wi, h in zip(w, histograms))
    return histogram(q, n_bins)
