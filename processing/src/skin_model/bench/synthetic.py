"""Synthetic lumitexels with known specular lobes, for benchmarks and tests.

The layout mimics the dome of Weyrich 2006, Sec. 5: 150 lights on the upper
hemisphere and 16 cameras in front of the face. Each lumitexel has a normal
tilted up to 45 degrees from the dome axis and keeps ``n_samples`` of the
light/camera pairs that see it (NaN-padded when fewer are visible). The
specular samples are those of the chosen lobe plus the noise that remains
after the diffuse subtraction of Eq. 10: a floor plus a fraction of the
*total* reflectance (diffuse + specular), and a few missing samples.

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..brdf.blinn_phong import blinn_phong
from ..brdf.fresnel import fresnel_transmittance
from ..brdf.torrance_sparrow import torrance_sparrow


@dataclass(frozen=True)
class SyntheticLumitexels:
    """Samples and ground truth; shapes as in :func:`skin_model.fit_brdf`."""

    n: np.ndarray  # (V, 3)
    wi: np.ndarray  # (V, K, 3)
    wo: np.ndarray  # (V, K, 3)
    fs: np.ndarray  # (V, K), NaN = missing
    rho_s: np.ndarray  # (V,)
    shape_param: np.ndarray  # (V,) m or exponent
    model: str


def fibonacci_hemisphere(count: int, z_min: float = 0.0) -> np.ndarray:
    """``count`` nearly uniform unit vectors with ``z > z_min``, shape (count, 3)."""
    i = np.arange(count) + 0.5
    z = 1.0 - i / count * (1.0 - z_min)
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def dome_directions(n_lights: int = 150, n_cameras: int = 16):
    """Light and camera directions of a dome around a face looking along +z."""
    lights = fibonacci_hemisphere(n_lights, z_min=-0.2)
    az = np.linspace(-0.45 * np.pi, 0.45 * np.pi, n_cameras // 2)
    cams = [np.stack([np.sin(az) * np.cos(el), np.full_like(az, np.sin(el)), np.cos(az) * np.cos(el)], -1)
            for el in (np.radians(-15.0), np.radians(20.0))]
    return lights, np.concatenate(cams)[:n_cameras]


def make_lumitexels(n_lumitexels: int = 2000, n_samples: int = 900, *, model: str = "torrance_sparrow",
                    rng=None, noise_floor: float = 0.002, noise_rel: float = 0.03,
                    albedo: float = 0.5, missing: float = 0.03, eta: float = 1.38,
                    rho_range=(0.3, 3.0), shape_range=None) -> SyntheticLumitexels:
    """Draw lumitexels with log-uniform true ``rho_s`` and ``m`` (or exponent).

    Parameters
    ----------
    n_lumitexels, n_samples : int
        V and K.
    model : {"torrance_sparrow", "blinn_phong"}
        Lobe that generates ``fs``.
    rng : numpy.random.Generator or int, optional
        Random source.
    noise_floor : float
        Additive noise standard deviation in sr^-1.
    noise_rel : float
        Noise standard deviation as a fraction of the total BRDF
        ``fs + albedo/pi Ft Ft`` (photon noise of the diffuse dominates).
    albedo : float
        Diffuse albedo whose subtraction left the noise.
    missing : float
        Fraction of samples set to NaN.
    eta : float
        Index of refraction of the lobe and the Fresnel terms.
    rho_range, shape_range : (float, float)
        Ranges of the true parameters; ``shape_range`` defaults to
        (0.15, 0.6) for ``m`` and (5, 500) for the exponent.

    Returns
    -------
    SyntheticLumitexels
    """
    rng = np.random.default_rng(rng)
    lights, cams = dome_directions()
    pairs_i = np.repeat(np.arange(len(lights)), len(cams))
    pairs_o = np.tile(np.arange(len(cams)), len(lights))
    tilt = np.radians(45.0) * np.sqrt(rng.uniform(size=n_lumitexels))
    az = rng.uniform(0.0, 2.0 * np.pi, n_lumitexels)
    n = np.stack([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)], -1)
    wi = np.full((n_lumitexels, n_samples, 3), np.nan)
    wo = np.full((n_lumitexels, n_samples, 3), np.nan)
    for v in range(n_lumitexels):
        seen = np.flatnonzero((lights[pairs_i] @ n[v] > 0.0) & (cams[pairs_o] @ n[v] > 0.0))
        pick = rng.permutation(seen)[:n_samples]
        wi[v, : pick.size] = lights[pairs_i[pick]]
        wo[v, : pick.size] = cams[pairs_o[pick]]
    if shape_range is None:
        shape_range = (0.15, 0.6) if model == "torrance_sparrow" else (5.0, 500.0)
    rho_s = np.exp(rng.uniform(*np.log(rho_range), n_lumitexels))
    shape = np.exp(rng.uniform(*np.log(shape_range), n_lumitexels))
    pad = ~np.isfinite(wi[..., 0])
    wi_f = np.where(pad[..., None], n[:, None, :], wi)
    wo_f = np.where(pad[..., None], n[:, None, :], wo)
    nn = n[:, None, :]
    lobe = torrance_sparrow if model == "torrance_sparrow" else blinn_phong
    fs_true = lobe(nn, wi_f, wo_f, rho_s[:, None], shape[:, None], eta) if lobe is torrance_sparrow \
        else lobe(nn, wi_f, wo_f, rho_s[:, None], shape[:, None])
    cos_i = np.einsum("vkc,vc->vk", wi_f, n)
    cos_o = np.einsum("vkc,vc->vk", wo_f, n)
    diffuse = albedo / np.pi * fresnel_transmittance(cos_i, eta) * fresnel_transmittance(cos_o, eta)
    sigma = noise_floor + noise_rel * (fs_true + diffuse)
    fs = fs_true + sigma * rng.standard_normal(fs_true.shape)
    fs[pad | (rng.uniform(size=fs.shape) < missing)] = np.nan
    return SyntheticLumitexels(n, wi_f, wo_f, fs, rho_s, shape, model)
