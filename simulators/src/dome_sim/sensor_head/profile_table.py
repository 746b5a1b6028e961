"""The head's skin profiles at unit scale, tabulated from the Monte Carlo.

The radial profile R(r) of a homogeneous half-space depends on its
coefficients only through the reduced albedo ``alpha' = sigma_s' / sigma_t'``,
the anisotropy ``g``, the index ``eta`` and the length ``1 / sigma_t'``:
with every coefficient times k, ``R_k(r) = k^2 R(k r)`` (the photon-transport
scaling, tested in ``test_photon_transport.py``).  So one Monte Carlo run
at ``sigma_t' = 1 mm^-1`` ("unit scale", lengths in transport mean free
paths) serves every medium of the same ``(alpha', g, eta)``: every site's
sigma_tr drawn at a fixed albedo (``nominal_media``), every contact pressure.

Skin scatters forward (g = 0.9), which costs about ten times the events of
isotropic scattering (46 s per million photons in green, three times that
in red, on two idle cores).  The three media of the head's default skin
(``ALPHA_AVG_FAIR``, g = 0.9, eta = 1.38, seed 0) are therefore tabulated in
``data/skin_unit_g09.npz`` (about 20 kB), made by::

    python3 -m uv run --frozen python -m dome_sim.sensor_head.make_profile_table --photons 300000

A request for at most the table's photons with the same seed gets the
table: a more exact truth, not a kinder one (the Monte Carlo error is no
physical noise; the fiber camera's noise is modelled apart).  Any other
medium runs :func:`~dome_sim.photon.simulate_pencil_beam` at unit scale
(cached on disk).  Nothing here comes from a diffusion model.

References
----------
.. [1] L. Wang, S. L. Jacques, L. Zheng, "MCML", Comput. Methods Programs
   Biomed. 47 (1995) (the scaling of a homogeneous medium).
.. [2] S. Nickell et al., "Anisotropy of light propagation in human skin",
   Phys. Med. Biol. 45 (2000) 2873-2886 (g of skin, 0.8-0.9).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from dome_sim.photon import simulate_pencil_beam

__all__ = ["UnitProfile", "unit_profile", "UNIT_R_MAX", "UNIT_BINS", "TABLE_PATH", "reduced_albedo"]

UNIT_R_MAX, UNIT_BINS = 64.0, 512  # transport mean free paths; 0.125 per annulus
TABLE_PATH = Path(__file__).with_name("data") / "skin_unit_g09.npz"


@dataclass(frozen=True)
class UnitProfile:
    """A profile at ``sigma_t' = 1 mm^-1``, arrays of shape (B,).

    Attributes
    ----------
    r : ndarray of shape (B,)
        Annulus centres, transport mean free paths.
    rd, rd_std : ndarray of shape (B,)
        Exitance per unit entering power and its standard error, per mfp^2.
    specular : float
        Fresnel reflection of the normal beam.
    n_photons : int
        Photons behind it.
    """

    r: np.ndarray
    rd: np.ndarray
    rd_std: np.ndarray
    specular: float
    n_photons: int


def reduced_albedo(sigma_a: float, sigma_s_prime: float) -> float:
    """``alpha'``, rounded to 9 digits so that media at one albedo share one run."""
    return float(f"{sigma_s_prime / (sigma_a + sigma_s_prime):.9g}")


def _key(alpha_prime: float, g: float, eta: float, seed: int) -> tuple:
    return (f"{alpha_prime:.9g}", f"{g:.6g}", f"{eta:.6g}", int(seed))


@lru_cache(maxsize=4)
def _table(path: Path) -> dict:
    if not path.exists():
        return {}
    with np.load(path) as f:
        return {_key(a, g, e, s): UnitProfile(f["r"], f["rd"][i], f["rd_std"][i], float(f["specular"][i]),
                                              int(n))
                for i, (a, g, e, s, n) in enumerate(zip(f["alpha_prime"], f["g"], f["eta"], f["seed"],
                                                        f["n_photons"]))}


def unit_profile(alpha_prime: float, g: float, eta: float, n_photons: int, seed: int = 0,
                 cache_dir=None, table: Path | None = TABLE_PATH) -> UnitProfile:
    """The Monte Carlo profile of ``(alpha', g, eta)`` at unit scale.

    Parameters
    ----------
    alpha_prime : float
        Reduced albedo, in (0, 1).
    g, eta : float
        Henyey-Greenstein anisotropy and relative index.
    n_photons, seed : int
        Photons (at least) and the Monte Carlo seed.
    cache_dir : path-like, optional
        Cache of :func:`simulate_pencil_beam` for media not in the table.
    table : Path or None
        The tabulated profiles (None: always trace).

    Returns
    -------
    UnitProfile
    """
    hit = _table(table).get(_key(alpha_prime, g, eta, seed)) if table is not None else None
    if hit is not None and hit.n_photons >= n_photons:
        return hit
    sigma_s_prime = alpha_prime
    p = simulate_pencil_beam(1.0 - alpha_prime, sigma_s_prime / (1.0 - g), g=g, eta=eta,
                             n_photons=n_photons, rng=seed, r_max_mm=UNIT_R_MAX, n_bins=UNIT_BINS,
                             cache_dir=cache_dir)
    return UnitProfile(p.r_mm, p.rd_mm2, p.rd_std_mm2, p.specular, int(n_photons))


def build_table(alpha_primes, g: float, eta: float, n_photons: int, seed: int, path: Path) -> None:
    """Trace each ``alpha'`` and write the table (the command in the module docstring)."""
    rows = [unit_profile(a, g, eta, n_photons, seed, table=None) for a in alpha_primes]
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path, r=rows[0].r, rd=np.array([p.rd for p in rows]), rd_std=np.array([p.rd_std for p in rows]),
        specular=np.array([p.specular for p in rows]), alpha_prime=np.asarray(alpha_primes, float),
        g=np.full(len(rows), g), eta=np.full(len(rows), eta), seed=np.full(len(rows), seed),
        n_photons=np.full(len(rows), n_photons))
    _table.cache_clear()
