"""Skin texture transfer by steerable-pyramid histogram matching (Weyrich 2006, Sec. 8).

The texture of an albedo map (moles, freckles, pores) is described by the
histograms of its values and of its steerable-pyramid bands: per channel of
a decorrelated colour space, the map itself at full resolution plus 30 bands
(high-pass, 7 levels x 4 orientations, low-pass), 256 bins each, which is the
paper's vector H of 256 x 31 x 3 = 23,808 elements.  To move one face's
texture to another's, Heeger and Bergen's synthesis is run *from the source
albedo plus a little noise* (not from noise, as in texture synthesis): match
the map's histogram to the target's, then repeatedly decompose, match every
band's histogram, reconstruct and match the map's histogram again.  The
analysis and synthesis can be restricted to face regions (a mask on each
side); texels outside the mask are returned untouched, and so is everything
that is not albedo (the translucency of the model does not change).

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 8.
.. [2] D. J. Heeger, J. R. Bergen, "Pyramid-Based Texture Analysis/Synthesis",
   SIGGRAPH 1995, Secs. 3.2-3.5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.edit import steerable_pyramid as sp
from skin_model.edit.colour_space import ColourSpace, common_colour_space
from skin_model.edit.histograms import Histogram, histogram, match, wasserstein

__all__ = ["TextureStatistics", "TextureTransfer", "texture_statistics", "transfer_texture",
           "N_LEVELS", "N_ORIENTATIONS"]

N_LEVELS = 7            # Weyrich 2006, Sec. 8: seven pyramid levels ...
N_ORIENTATIONS = 4      # ... with four oriented filters


@dataclass(frozen=True)
class TextureStatistics:
    """The histograms of one map: ``hists[channel][0]`` is the map's, then its 30 bands'.

    ``vector()`` is the paper's H (256 x 31 x 3 = 23,808 elements for 7 x 4).
    """

    hists: tuple

    def vector(self) -> np.ndarray:
        return np.concatenate([h.to_vector() for ch in self.hists for h in ch])

    def distance(self, other: "TextureStatistics") -> float:
        """Mean over all histograms of the earth mover's distance, in units of the
        wider of the two distributions' 5-95 % ranges (scale-free: 0 is identical,
        about 1 is as far apart as they are wide).  Bands whose width is below a
        thousandth of the widest map channel's carry rounding, not texture, and are
        measured in units of that floor."""
        q = np.array([0.05, 0.95])
        width = lambda h: float(np.ptp(h.quantile(q)))  # noqa: E731
        floor = 1e-3 * max(width(ch[0]) for ch in (*self.hists, *other.hists))
        d = [wasserstein(ha, hb) / max(width(ha), width(hb), floor, 1e-30)
             for ca, cb in zip(self.hists, other.hists) for ha, hb in zip(ca, cb)]
        return float(np.mean(d))


@dataclass(frozen=True)
class TextureTransfer:
    """The result of :func:`transfer_texture`.

    Attributes
    ----------
    albedo : ndarray of float32, shape (H, W, 3)
    distance_before, distance_after : float
        :meth:`TextureStatistics.distance` of the source (with its noise) and of
        the result to the target.
    iterations : int
    """

    albedo: np.ndarray
    distance_before: float
    distance_after: float
    iterations: int


def _prepare(albedo, mask, n_levels):
    """Finite float32 map padded for the pyramid, its analysis mask, and the pad."""
    a = np.asarray(albedo, np.float32)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"an albedo map must be (H, W, 3), got {a.shape}")
    valid = np.isfinite(a).all(axis=2)
    if mask is not None:
        mask = np.asarray(mask, bool)
        if mask.shape != a.shape[:2]:
            raise ValueError(f"a region mask of {mask.shape} for a map of {a.shape[:2]}")
        valid &= mask
    if valid.sum() < 64:
        raise ValueError("fewer than 64 texels to analyse: the region is empty or the map has "
                         "no finite values there")
    fill = a[valid].mean(axis=0)
    a = np.where(np.isfinite(a), a, fill)
    shape = sp.padded_shape(a.shape[:2], n_levels)
    pad = ((0, shape[0] - a.shape[0]), (0, shape[1] - a.shape[1]))
    a = np.pad(a, pad + ((0, 0),), mode="reflect")
    valid = np.pad(valid, pad, mode="constant")
    return a, valid, pad


def _masks(valid: np.ndarray, n_levels: int) -> list[np.ndarray]:
    """The mask at the resolution of each band, in ``all_bands`` order."""
    per_level = [valid[::2 ** i, ::2 ** i] for i in range(n_levels + 1)]
    inner = [per_level[i] for i in range(n_levels) for _ in range(N_ORIENTATIONS)]
    return [valid, *inner, per_level[n_levels]]


def _channel_stats(img, valid, n_levels) -> tuple[Histogram, ...]:
    pyr = sp.build(img, n_levels, N_ORIENTATIONS)
    return (histogram(img, mask=valid),
            *(histogram(b, mask=m) for b, m in zip(pyr.all_bands(), _masks(valid, n_levels))))


def texture_statistics(albedo: np.ndarray, mask=None, colour: ColourSpace | None = None,
                       n_levels: int = N_LEVELS) -> TextureStatistics:
    """The histogram vector H of ``albedo`` (shape (H, W, 3)) over ``mask``."""
    a, valid, _ = _prepare(albedo, mask, n_levels)
    colour = colour or common_colour_space(a, a, valid, valid)
    y = colour.forward(a)
    return TextureStatistics(tuple(_channel_stats(y[..., c], valid, n_levels) for c in range(3)))


def _synthesise(img, valid, target: tuple[Histogram, ...], n_levels, iterations):
    """Heeger and Bergen's loop (their Sec. 3.2) on one channel, inside ``valid``."""
    masks = _masks(valid, n_levels)
    img = match(img, target[0], valid)
    for _ in range(iterations):
        bands = sp.build(img, n_levels, N_ORIENTATIONS).all_bands()
        bands = [match(b, h, m) for b, m, h in zip(bands, masks, target[1:])]
        img = sp.reconstruct(sp.Pyramid.from_bands(bands, n_levels, N_ORIENTATIONS))
        img = match(img, target[0], valid)
    return img


def transfer_texture(source: np.ndarray, target: np.ndarray, *, source_mask=None,
                     target_mask=None, iterations: int = 5, noise: float = 0.05,
                     n_levels: int = N_LEVELS, rng=None) -> TextureTransfer:
    """Give ``source`` the texture statistics of ``target`` (Weyrich 2006, Sec. 8).

    Parameters
    ----------
    source, target : ndarray of shape (H, W, 3) and (H', W', 3)
        Albedo maps; NaN texels (outside the atlas) are ignored and stay NaN.
    source_mask, target_mask : ndarray of bool, optional
        Restrict the analysis (target) and the synthesis (source) to these texels,
        e.g. one face region each; elsewhere the source is returned unchanged.
    iterations : int
        Heeger-Bergen iterations of band matching (5 in their paper).
    noise : float
        Standard deviation of the Gaussian noise added to the source before
        matching, relative to each decorrelated channel's standard deviation.
    n_levels : int
        Pyramid levels (7 in the paper).
    rng : numpy.random.Generator, optional

    Returns
    -------
    TextureTransfer
    """
    if iterations < 1:
        raise ValueError(f"iterations must be at least 1, got {iterations}")
    rng = rng if rng is not None else np.random.default_rng(0)
    src = np.asarray(source, np.float32)
    a, valid_a, _ = _prepare(src, source_mask, n_levels)
    b, valid_b, _ = _prepare(target, target_mask, n_levels)
    colour = common_colour_space(a, b, valid_a, valid_b)
    ya, yb = colour.forward(a), colour.forward(b)
    sd = ya[valid_a].std(axis=0)
    ya = ya + (noise * sd * rng.standard_normal(ya.shape)).astype(np.float32)
    target_stats = [_channel_stats(yb[..., c], valid_b, n_levels) for c in range(3)]
    before = TextureStatistics(tuple(_channel_stats(ya[..., c], valid_a, n_levels)
                                     for c in range(3)))
    out = np.stack([_synthesise(ya[..., c], valid_a, target_stats[c], n_levels, iterations)
                    for c in range(3)], axis=-1)
    after = TextureStatistics(tuple(_channel_stats(out[..., c], valid_a, n_levels)
                                    for c in range(3)))
    target_h = TextureStatistics(tuple(target_stats))
    rgb = colour.inverse(out)[: src.shape[0], : src.shape[1]]
    keep = valid_a[: src.shape[0], : src.shape[1]]
    result = np.where(keep[..., None], rgb, src).astype(np.float32)
    return TextureTransfer(result, before.distance(target_h), after.distance(target_h),
                           iterations)
