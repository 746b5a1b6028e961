"""Monte Carlo pencil-beam reflectance of a semi-infinite medium.

:func:`simulate_pencil_beam` is the ground truth that the diffusion
models of ``skin_model.subsurface`` are measured against: a normally
incident pencil beam, Fresnel reflection of the beam at the surface
(``((eta - 1) / (eta + 1))^2``), photon transport below it
(:mod:`dome_sim.photon.kernel`) and Fresnel refraction of every photon
that leaves. It returns the radial exit profile in mm^-2 with batch-means
error bars, the total diffuse reflectance, the absorbed fraction and the
energy balance.

Results are cached on disk (one ``.npz`` per medium, photon count and
seed) under ``cache_dir``, by default ``$FACEDOME_CACHE/photon`` or
``~/.cache/facedome/photon``, so the same profile is paid for once.

References
----------
.. [1] L. Wang, S. L. Jacques, L. Zheng, "MCML - Monte Carlo modeling of
   light transport in multi-layered tissues", Comput. Methods Programs
   Biomed. 47 (1995) 131-146.
.. [2] H. W. Jensen et al., "A Practical Model for Subsurface Light
   Transport", SIGGRAPH 2001 (R_d(r) per unit entering power).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dome_sim.photon import kernel

__all__ = ["PhotonProfile", "simulate_pencil_beam", "default_cache_dir"]

_CACHE_VERSION = 1
_N_CHUNKS = 64


@dataclass(frozen=True)
class PhotonProfile:
    """Radial exit profile of a pencil beam, with its energy balance.

    Attributes
    ----------
    r_mm : ndarray of shape (B,)
        Annulus centres, mm.
    r_edges_mm : ndarray of shape (B + 1,)
        Annulus edges, mm.
    reflectance_mm2 : ndarray of shape (B,)
        Exitance per unit area per incident photon, mm^-2 (the beam's
        specular reflection excluded).
    rd_mm2 : ndarray of shape (B,)
        The same per photon *entering* the medium, ``reflectance_mm2 /
        (1 - specular)``: the normalisation of Jensen's ``R_d(r)``.
    rd_std_mm2 : ndarray of shape (B,)
        Standard error of ``rd_mm2`` (batch means over 64 chunks).
    specular, diffuse, absorbed : float
        Fractions of the incident power: reflected by the surface, leaving
        after transport below it, absorbed.
    diffuse_std : float
        Standard error of ``diffuse`` (batch means).
    roulette_net : float
        Weight created minus weight destroyed by Russian roulette, per
        incident photon; zero in expectation.
    n_photons : int
        Number of photons traced.
    events_per_photon : float
        Mean number of scattering events per photon.
    seconds : float
        Wall time of the transport (0 when read from the cache).
    """

    r_mm: np.ndarray
    r_edges_mm: np.ndarray
    reflectance_mm2: np.ndarray
    rd_mm2: np.ndarray
    rd_std_mm2: np.ndarray
    specular: float
    diffuse: float
    absorbed: float
    diffuse_std: float
    roulette_net: float
    n_photons: int
    events_per_photon: float
    seconds: float

    @property
    def energy_balance(self) -> float:
        """``specular + diffuse + absorbed``, 1 for exact conservation."""
        return self.specular + self.diffuse + self.absorbed

    @property
    def rd_total(self) -> float:
        """Total diffuse reflectance per entering photon."""
        return self.diffuse / (1.0 - self.specular)


def default_cache_dir() -> Path:
    """``$FACEDOME_CACHE/photon``, else ``~/.cache/facedome/photon``."""
    root = os.environ.get("FACEDOME_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "facedome") / "photon"


def _chunk_seeds(rng: int | np.random.Generator) -> np.ndarray:
    gen = np.random.default_rng(rng)
    return gen.integers(0, 2**63, size=_N_CHUNKS, dtype=np.int64).astype(np.uint64)


def simulate_pencil_beam(
    sigma_a: float,
    sigma_s: float,
    g: float = 0.0,
    eta: float = 1.38,
    n_photons: int = 100_000,
    rng: int | np.random.Generator = 0,
    r_max_mm: float = 20.0,
    n_bins: int = 200,
    w_min: float = 1e-4,
    roulette_m: float = 10.0,
    cache_dir: str | os.PathLike | None = None,
    use_cache: bool = True,
) -> PhotonProfile:
    """Trace a normally incident pencil beam into a semi-infinite medium.

    Parameters
    ----------
    sigma_a, sigma_s : float
        Absorption and scattering coefficients, mm^-1 (``sigma_s`` is the
        full coefficient: ``sigma_s' = sigma_s (1 - g)``).
    g : float
        Henyey-Greenstein asymmetry, in (-1, 1).
    eta : float
        Relative index of refraction, medium / outside (1 matches it).
    n_photons : int
        Photons to trace.
    rng : int or numpy.random.Generator
        Seed (or generator) for the 64 per-chunk streams; the same seed
        gives the same result on any number of threads.
    r_max_mm : float
        Outer radius of the tallied profile, mm.
    n_bins : int
        Number of annular bins of equal width over [0, r_max_mm].
    w_min, roulette_m : float
        Russian roulette threshold and survival factor.
    cache_dir : path-like, optional
        Folder of the on-disk cache (default :func:`default_cache_dir`).
    use_cache : bool
        Read and write the cache.

    Returns
    -------
    PhotonProfile
        The radial profile, its error bars and the energy balance.
    """
    if not (sigma_a >= 0.0 and sigma_s > 0.0 and -1.0 < g < 1.0 and eta > 0.0):
        raise ValueError(
            f"medium out of range: sigma_a={sigma_a}, sigma_s={sigma_s}, g={g}, eta={eta}; "
            "need sigma_a >= 0, sigma_s > 0, -1 < g < 1, eta > 0"
        )
    seeds = _chunk_seeds(rng)
    key = dict(
        v=_CACHE_VERSION, sigma_a=float(sigma_a), sigma_s=float(sigma_s), g=float(g),
        eta=float(eta), n=int(n_photons), r_max=float(r_max_mm), bins=int(n_bins),
        w_min=float(w_min), m=float(roulette_m),
        seeds=hashlib.sha256(seeds.tobytes()).hexdigest()[:16],
    )
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:24]
    path = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = path / f"pencil_{digest}.npz"
    if use_cache and path.exists():
        with np.load(path) as f:
            exit_weight, totals, seconds = f["exit_weight"], f["totals"], 0.0
    else:
        n_per_chunk = np.full(_N_CHUNKS, n_photons // _N_CHUNKS, dtype=np.int64)
        n_per_chunk[: n_photons % _N_CHUNKS] += 1
        start = time.perf_counter()
        exit_weight, totals = kernel.transport(
            float(sigma_a), float(sigma_s), float(g), float(eta), seeds, n_per_chunk,
            r_max_mm / n_bins, int(n_bins), float(w_min), float(roulette_m),
        )
        seconds = time.perf_counter() - start
        if use_cache:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, exit_weight=exit_weight, totals=totals, key=json.dumps(key))
            os.replace(tmp, path)  # atomic: a concurrent reader never sees half a file
    return _summarise(exit_weight, totals, eta, n_photons, r_max_mm, n_bins, seconds)


def _summarise(exit_weight, totals, eta, n_photons, r_max_mm, n_bins, seconds) -> PhotonProfile:
    edges = np.linspace(0.0, r_max_mm, n_bins + 1)
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)  # annulus areas, mm^2
    n_chunk = n_photons / exit_weight.shape[0]
    per_chunk = exit_weight / (n_chunk * area)  # rd estimate of each chunk
    rd = exit_weight.sum(axis=0) / (n_photons * area)
    rd_std = per_chunk.std(axis=0, ddof=1) / np.sqrt(exit_weight.shape[0])
    specular = ((eta - 1.0) / (eta + 1.0)) ** 2  # Fresnel at normal incidence
    sums = totals.sum(axis=0) / n_photons
    entering = 1.0 - specular
    return PhotonProfile(
        r_mm=0.5 * (edges[1:] + edges[:-1]),
        r_edges_mm=edges,
        reflectance_mm2=entering * rd,
        rd_mm2=rd,
        rd_std_mm2=rd_std,
        specular=specular,
        diffuse=entering * sums[kernel.EXIT],
        absorbed=entering * sums[kernel.ABSORBED],
        diffuse_std=entering * float(
            (totals[:, kernel.EXIT] / n_chunk).std(ddof=1) / np.sqrt(totals.shape[0])
        ),
        roulette_net=entering * (sums[kernel.ROULETTE_GAIN] - sums[kernel.ROULETTE_LOSS]),
        n_photons=int(n_photons),
        events_per_photon=float(sums[kernel.EVENTS]),
        seconds=float(seconds),
    )
