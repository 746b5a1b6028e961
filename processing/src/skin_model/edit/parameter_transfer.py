"""BRDF and skin-colour transfer by per-region histogram interpolation (Weyrich 2006, Sec. 8).

"For each face region, we can match the parameter histogram of the source
face with another parameter histogram using the histogram interpolation
technique presented in [Matusik et al. 2005]", and "we can also transfer skin
color histograms from one subject to another".  A face's parameter maps
(``rho_s.R``, ``m``, ... of the BRDF; the albedo's channels in a colour space
decorrelated for both faces) are moved, region by region, a fraction ``t`` of
the way from their own distribution to the target's: each value keeps its
rank within its region, so the spatial detail of the source survives while
the distribution becomes the target's (``t = 1``) or a mixture (``0 < t < 1``).

A target is a set of histograms per region and channel: another subject's
(:func:`region_histograms` of its maps) or a population group's (pooled by
the statistics database).

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 8 and Fig. 17.
.. [2] W. Matusik, M. Zwicker, F. Durand, SIGGRAPH 2005, Sec. 4.
"""

from __future__ import annotations

import numpy as np

from skin_model.edit.colour_space import common_colour_space
from skin_model.edit.histograms import Histogram, histogram, interpolate

__all__ = ["region_histograms", "transfer_maps", "transfer_colour", "pooled", "WHOLE_FACE"]

WHOLE_FACE = 0          # the region label used when a face has no region map


def _labels(shape, regions) -> np.ndarray:
    if regions is None:
        return np.full(shape, WHOLE_FACE, dtype=np.int32)
    regions = np.asarray(regions)
    if regions.shape != tuple(shape):
        raise ValueError(f"a region map of {regions.shape} for maps of {tuple(shape)}")
    return regions.astype(np.int32)


def region_histograms(maps: dict, regions=None, only=None) -> dict:
    """Histograms of every map in every region.

    Parameters
    ----------
    maps : dict of str -> ndarray of shape (H, W)
    regions : ndarray of int, shape (H, W), optional
        Region label per texel (negative: no region); default one region, ``WHOLE_FACE``.
    only : iterable of int, optional
        The regions to describe (default: every label present).

    Returns
    -------
    dict of str -> dict of int -> Histogram
        Regions with no finite value of a map are left out of that map's entry.
    """
    out = {}
    for name, values in maps.items():
        labels = _labels(np.shape(values), regions)
        wanted = sorted(set(np.unique(labels[labels >= 0]).tolist()) if only is None else only)
        out[name] = {}
        for r in wanted:
            try:
                out[name][int(r)] = histogram(values, mask=labels == r)
            except ValueError:
                continue
    return out


def transfer_maps(maps: dict, target: dict, t: float = 1.0, regions=None, only=None) -> dict:
    """Each map moved towards ``target``'s histograms, region by region.

    Parameters
    ----------
    maps : dict of str -> ndarray of shape (H, W)
    target : dict of str -> dict of int -> Histogram
        From :func:`region_histograms` of another face, or pooled over a group.
    t : float in [0, 1]
        0 keeps the source, 1 matches the target's histograms.
    regions : ndarray of int, shape (H, W), optional
    only : iterable of int, optional
        Edit only these regions (default: every region the target describes).

    Returns
    -------
    dict of str -> ndarray of float32
        New maps; maps and regions the target does not describe are copied unchanged.
    """
    out = {}
    for name, values in maps.items():
        v = np.asarray(values, np.float32)
        labels = _labels(v.shape, regions)
        result = v.copy()
        for r, h in target.get(name, {}).items():
            if only is not None and r not in only:
                continue
            mask = labels == r
            if mask.any():
                moved = interpolate(v, h, t, mask=mask)
                result[mask] = moved[mask]
        out[name] = result
    return out


def transfer_colour(source: np.ndarray, target: np.ndarray, t: float = 1.0, source_regions=None,
                    target_regions=None, only=None) -> np.ndarray:
    """Skin colour of ``target`` given to ``source`` (albedo maps, shape (H, W, 3)).

    The channels are matched in a colour space decorrelated for both maps, per
    region (regions are paired by label), so each texel keeps its rank (the
    texture stays the source's) while the colour distribution becomes the target's.
    """
    src = np.asarray(source, np.float32)
    colour = common_colour_space(src, target)
    ys, yt = colour.forward(src), colour.forward(target)
    names = [f"c{c}" for c in range(3)]
    want = region_histograms({n: yt[..., c] for c, n in enumerate(names)}, target_regions, only)
    moved = transfer_maps({n: ys[..., c] for c, n in enumerate(names)}, want, t,
                          source_regions, only)
    out = colour.inverse(np.stack([moved[n] for n in names], axis=-1))
    return np.where(np.isfinite(src), out, src).astype(np.float32)


def pooled(histograms: list[Histogram], n_bins: int | None = None) -> Histogram:
    """One histogram of several (a population group's), on the union of their ranges."""
    if not histograms:
        raise ValueError("no histogram to pool")
    n_bins = n_bins or histograms[0].counts.size
    lo = min(h.edges[0] for h in histograms)
    hi = max(h.edges[-1] for h in histograms)
    edges = np.linspace(lo, hi, n_bins + 1)
    centres = [0.5 * (h.edges[1:] + h.edges[:-1]) for h in histograms]
    counts = sum(np.histogram(c, edges, weights=h.counts)[0] for c, h in zip(centres, histograms))
    return Histogram(edges, counts.astype(np.float64))
