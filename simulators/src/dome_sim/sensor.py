"""A camera sensor richer than the fitters assume: colour crosstalk, vignetting,
pixel non-uniformity, an RGGB mosaic, shot/read/dark noise, a full well, a
slightly non-linear response and a 12-bit ADC.

Signal chain of :meth:`SensorModel.expose` (counts are ADC units above black)::

    s = gain * t * (C @ L)                  linear counts per colour, C = crosstalk (3, 3)
    s *= V(r) * PRNU                        vignetting V(r) = 1 + k1 r^2 + k2 r^4, r to the half-diagonal
    s = s[bayer]                            RGGB: R at (0, 0), G at (0, 1) and (1, 0), B at (1, 1)
    e = Poisson((s + dark * t) * e_per_count), clipped at the full well
    y = full * g(e / e_per_count / full)    g(x) = x + c1 x(1 - x) + c2 x(1 - x)(x - 1/2), monotone
    DN = clip(round(y + black + N(0, read^2)), 0, 2^bits - 1)

Every stage but the ADC is an effect that can be switched off.  The truth
(response LUT and its inverse, vignetting and PRNU maps, gain, crosstalk) is
exported so that the calibration's response, colour and flat-field fits can
be checked.

References
----------
EMVA Standard 1288 (2016), the linear camera model with shot, read and dark
noise; Debevec & Malik 1997 (response curves); Malvar et al. 2004 for the
bilinear demosaic that is the baseline here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.ndimage import convolve

from dome_sim.rig import CameraSpec
from dome_sim.sensor_kernels import demosaic_rggb, expose_pixels

_NO_RNG = np.random.default_rng(0)      # a typed placeholder for the kernel when there is no noise


@lru_cache(maxsize=8)
def _float_masks(height: int, width: int) -> np.ndarray:
    masks = bayer_masks(height, width).astype(float)
    masks.flags.writeable = False
    return masks


def bayer_masks(height: int, width: int) -> np.ndarray:
    """Boolean masks (3, H, W) of the R, G and B sites of an RGGB mosaic."""
    r = np.zeros((height, width), bool)
    b = np.zeros((height, width), bool)
    r[0::2, 0::2] = True
    b[1::2, 1::2] = True
    return np.stack([r, ~(r | b), b])


def mosaic(image: np.ndarray) -> np.ndarray:
    """RGGB mosaic (H, W) of an image (H, W, 3)."""
    out = np.empty(image.shape[:2], dtype=np.result_type(image.dtype, np.float64))
    out[0::2, 0::2] = image[0::2, 0::2, 0]
    out[0::2, 1::2] = image[0::2, 1::2, 1]
    out[1::2, 0::2] = image[1::2, 0::2, 1]
    out[1::2, 1::2] = image[1::2, 1::2, 2]
    return out


def demosaic_bilinear(raw: np.ndarray) -> np.ndarray:
    """Bilinear demosaic of an RGGB mosaic (H, W) into float (H, W, 3)."""
    masks = _float_masks(*raw.shape)
    k_g = np.array([[0, 1, 0], [1, 4, 1], [0, 1, 0]], float) / 4.0
    k_rb = np.array([[1, 2, 1], [2, 4, 2], [1, 2, 1]], float) / 4.0
    raw = raw.astype(float)
    out = [convolve(raw * masks[c], k, mode="mirror") for c, k in ((0, k_rb), (1, k_g), (2, k_rb))]
    return np.stack(out, axis=-1)


@dataclass
class SensorModel:
    """One camera's sensor; shapes are (H, W) = (``height``, ``width``)."""

    width: int
    height: int
    gain: float                          # counts per (radiance unit x second)
    black_level: int = 64
    bit_depth: int = 12
    read_noise_counts: float = 1.5
    electrons_per_count: float = 4.0
    full_well_counts: float = 3900.0     # linear counts above black at which the well is full
    dark_counts_per_s: float = 3.0
    response_c: tuple[float, float] = (0.0, 0.0)
    vignetting_k: tuple[float, float] = (0.0, 0.0)
    optical_centre_px: tuple[float, float] = (0.0, 0.0)     # (row, col)
    crosstalk: np.ndarray = field(default_factory=lambda: np.eye(3))
    prnu_sigma: float = 0.0
    seed: int = 0
    bayer: bool = True
    demosaic: bool = False
    noise: bool = True
    vignetting: bool = True
    nonlinear: bool = True

    @classmethod
    def from_camera(cls, cam: CameraSpec, seed: int = 0, **effects) -> "SensorModel":
        """A seeded sensor for ``cam``: its gain, black level, noise and bit depth, and drawn defects."""
        rng = np.random.default_rng([seed, cam.trigger_line, 0x5E5])
        cross = np.eye(3) + rng.uniform(0.01, 0.06, (3, 3)) * (1 - np.eye(3))
        cross /= cross.sum(axis=1, keepdims=True)             # rows sum to 1: white stays white
        return cls(width=cam.width, height=cam.height, gain=cam.gain, black_level=cam.black_level,
                   bit_depth=cam.bit_depth, read_noise_counts=cam.read_noise_counts,
                   electrons_per_count=cam.electrons_per_count,
                   response_c=(float(rng.uniform(-0.04, 0.04)), float(rng.uniform(-0.03, 0.03))),
                   vignetting_k=(float(rng.uniform(-0.35, -0.20)), float(rng.uniform(0.02, 0.08))),
                   optical_centre_px=(float((cam.height - 1) / 2 + rng.normal(0, 0.01 * cam.height)),
                                      float((cam.width - 1) / 2 + rng.normal(0, 0.01 * cam.width))),
                   crosstalk=cross, prnu_sigma=0.004, seed=seed, **effects)

    def with_effects(self, **flags) -> "SensorModel":
        """A copy with effects switched (``bayer``, ``demosaic``, ``noise``, ``vignetting``, ``nonlinear``)."""
        return replace(self, **flags)

    @property
    def saturation(self) -> int:
        return (1 << self.bit_depth) - 1

    def response(self, linear_counts: np.ndarray) -> np.ndarray:
        """Output counts above black for linear counts above black (monotone, fixes 0 and full)."""
        if not self.nonlinear:
            return np.asarray(linear_counts, float)
        c1, c2 = self.response_c
        x = np.asarray(linear_counts, float) / self.full_well_counts
        return self.full_well_counts * (x + c1 * x * (1 - x) + c2 * x * (1 - x) * (x - 0.5))

    def vignetting_map(self) -> np.ndarray:
        """Relative flat-field response (H, W) from the lens, times the pixel non-uniformity."""
        if not self.vignetting:
            return np.ones((self.height, self.width))
        rows, cols = np.mgrid[0:self.height, 0:self.width].astype(float)
        half_diag = 0.5 * np.hypot(self.height, self.width)
        r2 = ((rows - self.optical_centre_px[0]) ** 2 + (cols - self.optical_centre_px[1]) ** 2) / half_diag**2
        k1, k2 = self.vignetting_k
        v = 1.0 + k1 * r2 + k2 * r2**2
        if self.prnu_sigma:
            v = v * np.random.default_rng([self.seed, 0x9A0]).normal(1.0, self.prnu_sigma, v.shape)
        return v

    def expose(self, radiance_rgb: np.ndarray, exposure_s: float,
               rng: np.random.Generator | None = None, vignette: np.ndarray | None = None) -> np.ndarray:
        """Raw frame of a radiance image.

        Parameters
        ----------
        radiance_rgb : ndarray of shape (H, W, 3), scene radiance at each pixel
        exposure_s : float, exposure time in seconds
        rng : numpy Generator for the noise (required when ``noise`` is on)
        vignette : ndarray of shape (H, W), optional cached :meth:`vignetting_map`

        Returns
        -------
        ndarray of uint16, shape (H, W) for a Bayer mosaic, (H, W, 3) otherwise or when demosaiced
        """
        return self.expose_signal(self.signal_rate(radiance_rgb, vignette) * exposure_s, exposure_s, rng)

    def signal_rate(self, radiance_rgb: np.ndarray, vignette: np.ndarray | None = None) -> np.ndarray:
        """Linear counts per second above black (H, W) for a Bayer mosaic, (H, W, 3) otherwise:
        ``gain * (C @ L)`` times the vignetting, sampled by the mosaic (the noise-free front end)."""
        s = np.asarray(radiance_rgb, float) @ (self.crosstalk.T * self.gain)
        if self.vignetting:
            s *= (self.vignetting_map() if vignette is None else vignette)[..., None]
        if self.bayer:
            s = mosaic(s)
        return s

    def expose_signal(self, signal_counts: np.ndarray, exposure_s: float,
                      rng: np.random.Generator | None = None) -> np.ndarray:
        """Raw frame from the light's linear counts above black (``signal_rate`` x seconds of light):
        dark current, shot noise, full well, response, read noise, ADC and the optional demosaic."""
        if self.noise and rng is None:
            raise ValueError("noise is on: pass an rng (numpy Generator) to expose()")
        c1, c2 = self.response_c
        raw = expose_pixels(np.ascontiguousarray(signal_counts, dtype=float), self.dark_counts_per_s * exposure_s,
                            float(self.electrons_per_count), float(self.full_well_counts), float(c1), float(c2),
                            bool(self.nonlinear), float(self.black_level), float(self.read_noise_counts),
                            float(self.saturation), bool(self.noise), rng if rng is not None else _NO_RNG)
        if self.bayer and self.demosaic:
            return demosaic_rggb(raw, float(self.saturation))
        return raw

    def response_lut(self) -> np.ndarray:
        """Output DN (2^bits,) for each integer linear count above black (no noise, no black)."""
        x = np.arange(1 << self.bit_depth, dtype=float)
        return self.response(np.minimum(x, self.full_well_counts))

    def inverse_response_lut(self) -> np.ndarray:
        """Linear counts above black (2^bits,) for each raw DN (black subtracted; NaN past the well)."""
        dn = np.arange(1 << self.bit_depth, dtype=float) - self.black_level
        x = np.linspace(0.0, self.full_well_counts, 8192)
        inv = np.interp(dn, self.response(x), x)
        return np.where(dn > self.response(self.full_well_counts), np.nan, np.maximum(inv, 0.0))

    def truth_json(self) -> dict:
        """Scalar truth and coefficients; maps are in :meth:`save_truth`'s npz."""
        return {"width": self.width, "height": self.height, "gain": self.gain,
                "black_level": self.black_level, "bit_depth": self.bit_depth,
                "saturation": self.saturation, "read_noise_counts": self.read_noise_counts,
                "electrons_per_count": self.electrons_per_count,
                "full_well_counts": self.full_well_counts, "dark_counts_per_s": self.dark_counts_per_s,
                "response": {"model": "y = F (x + c1 x(1-x) + c2 x(1-x)(x-1/2)), x = s/F, F = full_well_counts",
                             "c": list(self.response_c)},
                "vignetting": {"model": "1 + k1 r^2 + k2 r^4, r = distance to centre / half-diagonal",
                               "k": list(self.vignetting_k), "centre_px_rc": list(self.optical_centre_px),
                               "prnu_sigma": self.prnu_sigma},
                "crosstalk": np.asarray(self.crosstalk).tolist(), "bayer": "RGGB" if self.bayer else None,
                "effects": {k: getattr(self, k) for k in ("bayer", "demosaic", "noise", "vignetting", "nonlinear")},
                "seed": self.seed}

    def save_truth(self, stem: str | Path) -> None:
        """Write ``<stem>.json`` and ``<stem>.npz`` (response_lut, inverse_response_lut, vignetting_map)."""
        stem = Path(stem)
        with open(stem.with_suffix(".json"), "w") as fh:
            json.dump(self.truth_json(), fh, indent=2)
        np.savez_compressed(stem.with_suffix(".npz"), response_lut=self.response_lut(),
                            inverse_response_lut=self.inverse_response_lut(),
                            vignetting_map=self.vignetting_map().astype(np.float32),
                            crosstalk=np.asarray(self.crosstalk), gain=np.array(self.gain))


def flat_field_bracket(sensor: SensorModel, radiance_rgb: tuple[float, float, float],
                       exposures_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Raw frames (K, H, W) or (K, H, W, 3) of a uniform radiance at each of ``exposures_s`` (K,)."""
    flat = np.broadcast_to(np.asarray(radiance_rgb, float), (sensor.height, sensor.width, 3))
    vig = sensor.vignetting_map()
    return np.stack([sensor.expose(flat, float(t), rng, vignette=vig) for t in exposures_s])


def bracket_exposures_s(base_s: float, n: int, stop_fraction: float = 2.0 / 3.0) -> np.ndarray:
    """``n`` exposures (n,) from ``base_s`` upward, ``stop_fraction`` f-stop apart."""
    return base_s * 2.0 ** (stop_fraction * np.arange(n))
