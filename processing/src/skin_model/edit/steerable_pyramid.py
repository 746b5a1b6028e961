"""A real steerable pyramid, built and inverted in the frequency domain.

The texture statistics of Weyrich 2006, Sec. 8, are histograms of an albedo
map's responses to oriented filters at several scales, "organized as a
steerable pyramid" (Heeger and Bergen 1995; Simoncelli and Freeman 1995).
This is the tight-frame construction of Portilla and Simoncelli (2000):

- an initial split of the image spectrum into a high-pass residual ``H0``
  and a low-pass band ``L0`` (``H0^2 + L0^2 = 1``, raised-cosine transition
  over the octave pi/2 .. pi);
- at each level, ``n_orientations`` oriented bands
  ``B_k(r, theta) = H(r) G_k(theta)`` with ``H`` a raised-cosine high-pass
  over pi/4 .. pi/2 and the angular masks
  ``G_k = alpha_K |cos(theta - pi k / K)|^(K-1)``, whose squares sum to one;
- the remaining low-pass ``L = sqrt(1 - H^2)`` vanishes above pi/2, so the
  spectrum is cropped to its central half (the image down-sampled by two
  without aliasing) for the next level.

Every mask is real and even in the frequency, so every band is a real image,
and since the squared masks sum to one at every frequency the pyramid is a
tight frame: with orthonormal FFTs the band energies add up to the image's
(Parseval) and :func:`reconstruct` inverts :func:`build` to rounding.

With seven levels and four orientations a pyramid has 30 bands (the paper's
count): the high-pass residual, 28 oriented bands and the low-pass residual.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 8.
.. [2] D. J. Heeger, J. R. Bergen, "Pyramid-Based Texture Analysis/Synthesis",
   SIGGRAPH 1995.
.. [3] E. P. Simoncelli, W. T. Freeman, "The Steerable Pyramid: A Flexible
   Architecture for Multi-Scale Derivative Computation", ICIP 1995.
.. [4] J. Portilla, E. P. Simoncelli, "A Parametric Texture Model Based on
   Joint Statistics of Complex Wavelet Coefficients", IJCV 40(1), 2000.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import factorial, pi, sqrt

import numpy as np
import scipy.fft

__all__ = ["Pyramid", "build", "reconstruct", "angular_gain", "band_count", "padded_shape"]

_WORKERS = 2


def angular_gain(n_orientations: int) -> float:
    """alpha_K of the angular masks, so that sum_k G_k(theta)^2 = 1 (Portilla 2000, App. I)."""
    k = n_orientations - 1
    return 2.0 ** k * factorial(k) / sqrt(n_orientations * factorial(2 * k))


def band_count(n_levels: int, n_orientations: int) -> int:
    """High-pass + oriented + low-pass bands: 30 for the paper's 7 levels and 4 orientations."""
    return n_levels * n_orientations + 2


def padded_shape(shape: tuple[int, int], n_levels: int) -> tuple[int, int]:
    """The smallest shape >= ``shape`` that halves ``n_levels`` times into even sides."""
    step = 2 ** (n_levels + 1)
    return tuple(int(-(-s // step) * step) for s in shape)


@dataclass
class Pyramid:
    """The bands of one image.

    Attributes
    ----------
    highpass : ndarray of float32, shape (H, W)
    bands : list of list of ndarray of float32
        ``bands[level][k]``, shape (H / 2^level, W / 2^level).
    lowpass : ndarray of float32, shape (H / 2^L, W / 2^L)
    """

    highpass: np.ndarray
    bands: list
    lowpass: np.ndarray

    def all_bands(self) -> list[np.ndarray]:
        """High-pass, then every oriented band level by level, then low-pass."""
        return [self.highpass, *(b for level in self.bands for b in level), self.lowpass]

    @classmethod
    def from_bands(cls, flat: list[np.ndarray], n_levels: int, n_orientations: int) -> "Pyramid":
        """Inverse of :meth:`all_bands`."""
        if len(flat) != band_count(n_levels, n_orientations):
            raise ValueError(f"{len(flat)} bands for {n_levels} levels x {n_orientations}")
        inner = flat[1:-1]
        bands = [list(inner[i * n_orientations:(i + 1) * n_orientations]) for i in range(n_levels)]
        return cls(flat[0], bands, flat[-1])


@lru_cache(maxsize=32)
def _polar(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """log2(r / pi) and theta on the ``rfft2`` grid of an image of ``shape`` (rad/px)."""
    fy = scipy.fft.fftfreq(shape[0]) * (2 * pi)
    fx = scipy.fft.rfftfreq(shape[1]) * (2 * pi)
    wy, wx = np.meshgrid(fy, fx, indexing="ij")
    r = np.hypot(wx, wy)
    r[0, 0] = 2.0 ** -30 * pi          # DC: any radius far below the bands
    return np.log2(r / pi), np.arctan2(wy, wx)


def _raised_cosine(log_r: np.ndarray, upper: float) -> tuple[np.ndarray, np.ndarray]:
    """(high, low) masks with high^2 + low^2 = 1, switching over [upper - 1, upper] in log2 r."""
    t = np.clip(log_r - (upper - 1.0), 0.0, 1.0)
    return np.sin(0.5 * pi * t), np.cos(0.5 * pi * t)


@lru_cache(maxsize=32)
def _level_masks(shape: tuple[int, int], n_orientations: int):
    """Band masks B_k, the level's low-pass and, for the top, H0 and L0; float32."""
    log_r, theta = _polar(shape)
    high, low = _raised_cosine(log_r, -1.0)                     # pi/4 .. pi/2
    alpha = angular_gain(n_orientations)
    order = n_orientations - 1
    bands = tuple((high * alpha * np.abs(np.cos(theta - pi * k / n_orientations)) ** order)
                  .astype(np.float32) for k in range(n_orientations))
    h0, l0 = _raised_cosine(log_r, 0.0)                          # pi/2 .. pi
    return bands, low.astype(np.float32), h0.astype(np.float32), l0.astype(np.float32)


def _spectrum(img: np.ndarray) -> np.ndarray:
    return scipy.fft.rfft2(img, norm="ortho", workers=_WORKERS)


def _image(spec: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    out = scipy.fft.irfft2(spec, s=shape, norm="ortho", workers=_WORKERS)
    return np.ascontiguousarray(out, dtype=np.float32)


def _crop(spec: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The frequencies below pi/2 of an image of ``shape``: its spectrum down-sampled by two."""
    q = shape[0] // 4
    return np.concatenate([spec[:q, : shape[1] // 4 + 1], spec[-q:, : shape[1] // 4 + 1]])


def _embed(spec: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Inverse of :func:`_crop`: zeros above pi/2."""
    out = np.zeros((shape[0], shape[1] // 2 + 1), dtype=spec.dtype)
    q = shape[0] // 4
    out[:q, : shape[1] // 4 + 1] = spec[:q]
    out[-q:, : shape[1] // 4 + 1] = spec[q:]
    return out


def _check(shape: tuple[int, int], n_levels: int) -> None:
    step = 2 ** (n_levels + 1)
    if shape[0] % step or shape[1] % step:
        raise ValueError(f"an image of {shape[0]} x {shape[1]} does not halve {n_levels} times "
                         f"into even sides: pad it to {padded_shape(shape, n_levels)} first")


def build(img: np.ndarray, n_levels: int = 7, n_orientations: int = 4) -> Pyramid:
    """Decompose ``img`` (shape (H, W), sides divisible by 2^(n_levels+1)) into its bands."""
    img = np.asarray(img, dtype=np.float32)
    _check(img.shape, n_levels)
    shape = img.shape
    spec = _spectrum(img)
    _, _, h0, l0 = _level_masks(shape, n_orientations)
    highpass = _image(spec * h0, shape)
    spec = spec * l0
    bands = []
    for _ in range(n_levels):
        masks, low, _, _ = _level_masks(shape, n_orientations)
        bands.append([_image(spec * m, shape) for m in masks])
        spec = _crop(spec * low, shape)
        shape = (shape[0] // 2, shape[1] // 2)
    return Pyramid(highpass, bands, _image(spec, shape))


def reconstruct(pyr: Pyramid, n_orientations: int | None = None) -> np.ndarray:
    """The image whose pyramid is ``pyr`` (exact inverse of :func:`build` for its output)."""
    n_orientations = n_orientations or len(pyr.bands[0])
    spec = _spectrum(pyr.lowpass)
    for level in reversed(pyr.bands):
        shape = level[0].shape
        masks, low, _, _ = _level_masks(shape, n_orientations)
        spec = _embed(spec, shape) * low
        for band, m in zip(level, masks):
            spec += _spectrum(band) * m
    shape = pyr.highpass.shape
    _, _, h0, l0 = _level_masks(shape, n_orientations)
    return _image(spec * l0 + _spectrum(pyr.highpass) * h0, shape)
