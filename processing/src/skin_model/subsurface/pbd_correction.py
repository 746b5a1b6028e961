"""Photon beam diffusion corrected by a Monte Carlo table at skin's g and eta.

PBD (:func:`~skin_model.subsurface.beam_diffusion.beam_diffusion_rd`) starts
the diffusion at ``sigma_s' exp(-sigma_t' t)`` along the beam: exact only for
a delta-isotropic phase function.  Skin scatters forward (g = 0.9), and at
low absorption the fibers' 1-8 mm (0.2-1.7 diffusion lengths) see the shape
this similarity source gets wrong: PBD fits are 7-9 % low on sigma_tr there
(``docs/subsurface.md``).

:func:`corrected_pbd_rd` is ``R_PBD(r) Q(alpha', sigma_t' r)``, with
``Q = R_MC / R_PBD`` tabulated from a Monte Carlo of a pencil beam at
g = 0.9, eta = 1.38, at unit scale (``sigma_t' = 1``) over a grid of
``s = sqrt(3 (1 - alpha'))`` and log-spaced radii in transport mean free
paths.  Both profiles scale as ``R_k(r) = k^2 R(k r)``, so the table holds
for every ``(sigma_a, sigma_s')``; the model still has PBD's two unknowns
and fits with :func:`~skin_model.subsurface.fit.fit_profile`
(``model="pbd_mc"``).  ``log Q`` is interpolated bilinearly in
``(s, log x)``; outside the grid it is held at the edge (PBD's own shape
with the nearest correction).

The table is ``data/pbd_mc_correction_g09.npz``, written by
``python -m dome_sim.photon.correction_table`` (another seed and photon
count than any Monte Carlo profile the simulator produces; see there).

References
----------
.. [1] R. Habel, P. H. Christensen, W. Jarosz, "Photon Beam Diffusion", EGSR 2013.
.. [2] A. Kienle, M. S. Patterson, Phys. Med. Biol. 41 (1996) 2221-2227
   (scaled Monte Carlo tables for the inverse problem).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from skin_model.subsurface.beam_diffusion import beam_diffusion_rd
from skin_model.subsurface.dipole import ETA_SKIN

__all__ = ["corrected_pbd_rd", "correction_holds", "CorrectionTable", "load_correction_table", "TABLE_PATH"]

TABLE_PATH = Path(__file__).with_name("data") / "pbd_mc_correction_g09.npz"


@dataclass(frozen=True)
class CorrectionTable:
    """``log Q`` over ``(s, log x)``.

    Attributes
    ----------
    s : ndarray of shape (S,)
        Nodes of ``sqrt(3 (1 - alpha'))``, increasing.
    log_x : ndarray of shape (X,)
        Log of the groups' geometric centres, transport mean free paths.
    log_q : ndarray of shape (S, X)
        ``log(R_MC / R_PBD)``.
    rel_std : ndarray of shape (S, X)
        Relative Monte Carlo error of each group (inf: held from a neighbour).
    g, eta : float
        The medium's anisotropy and index the table holds for.
    n_photons, seed : int
    """

    s: np.ndarray
    log_x: np.ndarray
    log_q: np.ndarray
    rel_std: np.ndarray
    g: float
    eta: float
    n_photons: int
    seed: int


@lru_cache(maxsize=2)
def load_correction_table(path: Path = TABLE_PATH) -> CorrectionTable:
    """The committed table (see the module docstring for its command)."""
    if not Path(path).exists():
        raise FileNotFoundError(f"no PBD correction table at {path}; write it with "
                                "'python -m dome_sim.photon.correction_table --out {path}'")
    with np.load(path) as f:
        edges = f["x_edges"]
        return CorrectionTable(f["s"], 0.5 * (np.log(edges[1:]) + np.log(edges[:-1])), f["log_q"],
                               f["rel_std"], float(f["g"]), float(f["eta"]), int(f["n_photons"]),
                               int(f["seed"]))


def correction_holds(eta: float, path: Path = TABLE_PATH) -> bool:
    """Whether the table was traced at this relative index (to 1e-6)."""
    return abs(eta - load_correction_table(Path(path)).eta) <= 1e-6


def _bracket(nodes: np.ndarray, v: np.ndarray):
    """Lower node index and weight of ``v`` in ``nodes``, clamped to the ends."""
    v = np.clip(v, nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, v, side="right") - 1, 0, nodes.size - 2)
    return i, (v - nodes[i]) / (nodes[i + 1] - nodes[i])


def log_correction(alpha_prime: ArrayLike, x: ArrayLike, table: CorrectionTable) -> np.ndarray:
    """Bilinear ``log Q(alpha', x)`` (x in transport mean free paths), broadcast."""
    a, x = np.broadcast_arrays(np.asarray(alpha_prime, float), np.asarray(x, float))
    i, wi = _bracket(table.s, np.sqrt(3.0 * np.clip(1.0 - a, 0.0, 1.0)))
    with np.errstate(divide="ignore"):
        j, wj = _bracket(table.log_x, np.log(np.maximum(x, 1e-300)))
    q = table.log_q
    return ((1 - wi) * ((1 - wj) * q[i, j] + wj * q[i, j + 1])
            + wi * ((1 - wj) * q[i + 1, j] + wj * q[i + 1, j + 1]))


def corrected_pbd_rd(
    r_mm: ArrayLike,
    sigma_a: ArrayLike,
    sigma_s_prime: ArrayLike,
    eta: float = ETA_SKIN,
    table: Path = TABLE_PATH) -> np.ndarray:
    """PBD times the Monte Carlo correction: R(r) in mm^-2 per unit entering power.

    Parameters
    ----------
    r_mm : array_like
        Distance from the point of entry, mm, > 0.
    sigma_a, sigma_s_prime : array_like
        Absorption and reduced scattering coefficients, mm^-1, broadcast with ``r_mm``.
    eta : float
        Relative index; must be the table's (1.38), since the correction
        is traced at one index.
    table : Path
        The correction table.

    Returns
    -------
    ndarray
        R(r), broadcast shape.
    """
    t = load_correction_table(Path(table))
    if not correction_holds(eta, table):
        raise ValueError(f"the PBD correction table {table} holds for eta = {t.eta}, not {eta}; "
                         "fit with model='pbd' or write a table at this index "
                         "(python -m dome_sim.photon.correction_table)")
    r, sa, ssp = np.broadcast_arrays(*(np.asarray(v, float) for v in (r_mm, sigma_a, sigma_s_prime)))
    st = sa + ssp
    return beam_diffusion_rd(r, sa, ssp, eta) * np.exp(log_correction(ssp / st, r * st, t))
