"""The fitter's Monte Carlo correction of photon beam diffusion at skin's g and eta.

``python -m dome_sim.photon.correction_table`` traces a pencil beam into a
half-space at unit scale (``sigma_t' = 1 mm^-1``, lengths in transport mean
free paths) for each reduced albedo of a grid, at the anisotropy 0.9 and
index 1.38 of skin, and writes the ratio of the Monte Carlo profile to
photon beam diffusion, ``Q(alpha', x) = R_MC(x) / R_PBD(x)``, averaged
over log-spaced annuli and smoothed along them (a local quadratic in
``log x`` weighted by the Monte Carlo errors), to ``skin_model/subsurface/data/pbd_mc_correction_g09.npz``
(a few kB).  ``skin_model.subsurface.corrected_pbd_rd`` multiplies PBD by it.

Both profiles obey ``R_k(r) = k^2 R(k r)`` when every coefficient is
multiplied by k (exactly), so a table over alpha' at unit scale serves every
``(sigma_a, sigma_s')``.

Independence from the simulator's truth: the simulated sensor head draws
its profiles from ``dome_sim.sensor_head.profile_table`` (seed 0, 300 k
photons, three albedos) and the held-out check profiles of Jensen's skins
are ``dome_sim.photon.skin_table`` (seed 0, 200 k photons, physical
scale).  This table uses another seed (:data:`SEED`), another photon count,
other annuli and albedos on its own grid (none equal to a simulated
medium's), so the fitter shares no Monte Carlo sample with any profile it
is judged on.  It does share the Monte Carlo *code*; that code is checked
against Chandrasekhar's exact H-function result in
``simulators/tests/test_photon_transport.py``.

The command (about 10 minutes on the loaded two-core machine)::

    python3 -m uv run --frozen python -m dome_sim.photon.correction_table

References
----------
.. [1] R. Habel, P. H. Christensen, W. Jarosz, "Photon Beam Diffusion", EGSR 2013.
.. [2] A. Kienle, M. S. Patterson, "Determination of the optical properties
   of turbid media from a single Monte Carlo simulation", Phys. Med. Biol.
   41 (1996) 2221-2227 (a scaled Monte Carlo table inverted by fitting).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dome_sim.photon.transport import simulate_pencil_beam
from skin_model.subsurface.beam_diffusion import beam_diffusion_rd
from skin_model.subsurface.pbd_correction import TABLE_PATH

__all__ = ["S_NODES", "SEED", "build_correction_table"]

G, ETA = 0.9, 1.38
SEED = 20261222  # not 0: the simulator's and the held-out profiles use seed 0
N_PHOTONS = 120_000
# s = sqrt(3 (1 - alpha')): alpha' from 0.9935 down to 0.44 (skin: 0.47-0.99, red skin s = 0.19)
S_NODES = (0.14, 0.18, 0.22, 0.27, 0.33, 0.40, 0.48, 0.57, 0.67, 0.79, 0.93, 1.10, 1.30)
R_MAX, N_FINE = 64.0, 2560  # annuli of 0.025 mfp to 64 mfp, grouped into X_EDGES
X_EDGES = np.geomspace(0.2, 64.0, 49)  # 48 log-spaced groups, 12.8 % wide
REL_MAX = 0.1  # groups whose Monte Carlo error exceeds 10 % take the last good ratio
SMOOTH_GROUPS = 2.0  # Gaussian kernel of the local quadratic smoothing, in groups (25 % in x)


def _smooth(log_q, rel):
    """Local quadratic fit of log Q in log x, weighted by the Monte Carlo errors.

    Q changes over ~10 groups (a factor 3-4 in x); the kernel (sigma = 2 groups)
    leaves that shape and divides the 2-5 % noise per group by about 2.5.
    """
    n = log_q.size
    w_mc = np.where(np.isfinite(rel) & (rel > 0), 1.0 / np.where(np.isfinite(rel), rel, 1.0) ** 2, 0.0)
    out = np.full(n, np.nan)
    for i in np.flatnonzero(w_mc > 0):
        d = np.arange(n) - i
        w = w_mc * np.exp(-0.5 * (d / SMOOTH_GROUPS) ** 2)
        sel = w > 1e-6 * w.max()
        A = np.stack([np.ones(sel.sum()), d[sel], d[sel] ** 2], -1)
        coef, *_ = np.linalg.lstsq(A * np.sqrt(w[sel])[:, None], log_q[sel] * np.sqrt(w[sel]), rcond=None)
        out[i] = coef[0]
    return out


def _grouped(r_edges, values, variances):
    """Area-weighted sums over the log-spaced groups: (mean, standard error)."""
    area = np.diff(np.pi * r_edges**2)
    centre = 0.5 * (r_edges[1:] + r_edges[:-1])
    idx = np.digitize(centre, X_EDGES) - 1
    inside = (idx >= 0) & (idx < X_EDGES.size - 1)
    tot = np.bincount(idx[inside], weights=(values * area)[inside], minlength=X_EDGES.size - 1)
    var = np.bincount(idx[inside], weights=(variances * area**2)[inside], minlength=X_EDGES.size - 1)
    return tot[: X_EDGES.size - 1], np.sqrt(var[: X_EDGES.size - 1])


def correction_row(s: float, n_photons: int, seed: int, cache_dir=None) -> tuple[np.ndarray, np.ndarray]:
    """``log Q`` and its standard error over the groups for one albedo."""
    alpha = 1.0 - s * s / 3.0
    p = simulate_pencil_beam(1.0 - alpha, alpha / (1.0 - G), g=G, eta=ETA, n_photons=n_photons, rng=seed,
                             r_max_mm=R_MAX, n_bins=N_FINE, cache_dir=cache_dir)
    mc, mc_se = _grouped(p.r_edges_mm, p.rd_mm2, p.rd_std_mm2**2)
    pbd, _ = _grouped(p.r_edges_mm, beam_diffusion_rd(p.r_mm, 1.0 - alpha, alpha, ETA), np.zeros(N_FINE))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = mc_se / mc
    good = np.isfinite(rel) & (rel < REL_MAX)
    log_q = np.zeros(mc.size)
    log_q[good] = np.log(mc[good] / pbd[good])
    log_q = _smooth(log_q, np.where(good, rel, np.inf))
    last = np.flatnonzero(good)
    if last.size == 0:
        raise RuntimeError(f"alpha' = {alpha:.4f}: no annulus group with a Monte Carlo error under "
                           f"{REL_MAX:.0%}; trace more photons (--photons)")
    # beyond the last well-measured group (the tail, e^-s x), and before the first, hold the edge ratio
    log_q[: last[0]] = log_q[last[0]]
    log_q[last[-1] + 1:] = log_q[last[-1]]
    inner = np.isnan(log_q)  # an isolated noisy group inside: interpolate
    log_q[inner] = np.interp(np.flatnonzero(inner), np.flatnonzero(~inner), log_q[~inner])
    return log_q, np.where(good, rel, np.inf)


def build_correction_table(n_photons: int = N_PHOTONS, seed: int = SEED, path: Path = TABLE_PATH,
                           s_nodes=S_NODES, cache_dir=None) -> None:
    """Trace every albedo of the grid and write the table."""
    rows = []
    for s in s_nodes:
        rows.append(correction_row(s, n_photons, seed, cache_dir))
        print(f"s = {s:.2f} (alpha' = {1 - s * s / 3:.4f}): Q from {np.exp(rows[-1][0].min()):.3f} "
              f"to {np.exp(rows[-1][0].max()):.3f}", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, s=np.asarray(s_nodes, float), x_edges=X_EDGES,
                        log_q=np.array([r[0] for r in rows]), rel_std=np.array([r[1] for r in rows]),
                        g=G, eta=ETA, n_photons=int(n_photons), seed=int(seed))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=N_PHOTONS)
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--out", type=Path, default=TABLE_PATH)
    args = ap.parse_args(argv)
    build_correction_table(args.photons, args.seed, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
