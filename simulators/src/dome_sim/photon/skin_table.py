"""Monte Carlo profiles of Jensen's measured skin at g = 0.9: the held-out truth.

``python -m dome_sim.photon.skin_table --photons 200000`` traces each colour
channel of the two skins of Jensen et al. 2001 (their table of measured
coefficients, "Skin1" and "Skin2", which also feeds pbrt's named media) with
:func:`~dome_sim.photon.simulate_pencil_beam`, at the refractive index
1.38 of this project and the Henyey-Greenstein anisotropy 0.9 of skin
(Nickell et al. 2000 measure 0.8-0.9), and writes the radial profiles with
their batch-means errors to ``data/jensen_skin_g09.npz`` (about 40 kB),
committed so that the tests and ``docs/subsurface.md`` fit diffusion models
to the same profiles without paying ~10 minutes of Monte Carlo.  Nothing of
a diffusion model enters these profiles.

References
----------
.. [1] H. W. Jensen, S. R. Marschner, M. Levoy, P. Hanrahan, "A Practical
   Model for Subsurface Light Transport", SIGGRAPH 2001, Sec. 4 (measured
   sigma_s' and sigma_a of skin, mm^-1).
.. [2] S. Nickell et al., "Anisotropy of light propagation in human skin",
   Phys. Med. Biol. 45 (2000) 2873-2886.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dome_sim.photon.transport import simulate_pencil_beam

__all__ = ["JENSEN_SKIN", "SkinProfiles", "load_skin_profiles", "TABLE_PATH", "G_SKIN", "ETA"]

# Jensen 2001, measured coefficients, mm^-1: (sigma_s' r/g/b, sigma_a r/g/b).
JENSEN_SKIN = {
    "skin1": ((0.74, 0.88, 1.01), (0.032, 0.17, 0.48)),
    "skin2": ((1.09, 1.59, 1.79), (0.013, 0.070, 0.145)),
}
G_SKIN, ETA = 0.9, 1.38
R_MAX_MM, N_BINS = 12.0, 240  # 0.05 mm annuli; the fibers of interest lie in 1-8 mm
TABLE_PATH = Path(__file__).with_name("data") / "jensen_skin_g09.npz"


@dataclass(frozen=True)
class SkinProfiles:
    """Monte Carlo profiles of each skin channel, arrays of shape (K,) or (K, B).

    Attributes
    ----------
    names : list of str, length K
        ``"skin1-r"`` ... ``"skin2-b"``.
    sigma_a, sigma_s_prime : ndarray of shape (K,)
        The media, mm^-1 (``sigma_s = sigma_s' / (1 - g)`` in the Monte Carlo).
    r_mm : ndarray of shape (B,)
        Annulus centres, mm.
    rd_mm2, rd_std_mm2 : ndarray of shape (K, B)
        Exitance per unit entering power and its standard error, mm^-2.
    g, eta : float
    n_photons, seed : int
    """

    names: list
    sigma_a: np.ndarray
    sigma_s_prime: np.ndarray
    r_mm: np.ndarray
    rd_mm2: np.ndarray
    rd_std_mm2: np.ndarray
    g: float
    eta: float
    n_photons: int
    seed: int


def trace_skin_profiles(n_photons: int, seed: int = 0, cache_dir=None, g: float = G_SKIN) -> SkinProfiles:
    """Run the Monte Carlo for the six channels (cached like any profile)."""
    names, sa, ssp, rd, std = [], [], [], [], []
    for skin, (s_prime, s_a) in JENSEN_SKIN.items():
        for c, ch in enumerate("rgb"):
            p = simulate_pencil_beam(s_a[c], s_prime[c] / (1.0 - g), g=g, eta=ETA,
                                     n_photons=n_photons, rng=seed, r_max_mm=R_MAX_MM,
                                     n_bins=N_BINS, cache_dir=cache_dir)
            names.append(f"{skin}-{ch}")
            sa.append(s_a[c])
            ssp.append(s_prime[c])
            rd.append(p.rd_mm2)
            std.append(p.rd_std_mm2)
            print(f"{names[-1]}: {p.events_per_photon:.0f} events/photon, {p.seconds:.0f} s", flush=True)
    return SkinProfiles(names, np.array(sa), np.array(ssp), p.r_mm, np.array(rd), np.array(std),
                        float(g), ETA, int(n_photons), int(seed))


def save_skin_profiles(prof: SkinProfiles, path: Path = TABLE_PATH) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, names=np.array(prof.names), sigma_a=prof.sigma_a,
                        sigma_s_prime=prof.sigma_s_prime, r_mm=prof.r_mm, rd_mm2=prof.rd_mm2,
                        rd_std_mm2=prof.rd_std_mm2, g=prof.g, eta=prof.eta,
                        n_photons=prof.n_photons, seed=prof.seed)


def load_skin_profiles(path: Path = TABLE_PATH) -> SkinProfiles:
    """The committed profiles (see the module docstring for the command)."""
    with np.load(path) as f:
        return SkinProfiles([str(n) for n in f["names"]], f["sigma_a"], f["sigma_s_prime"],
                            f["r_mm"], f["rd_mm2"], f["rd_std_mm2"], float(f["g"]), float(f["eta"]),
                            int(f["n_photons"]), int(f["seed"]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--g", type=float, default=G_SKIN, help="anisotropy (another g: another --out)")
    ap.add_argument("--out", type=Path, default=TABLE_PATH)
    args = ap.parse_args(argv)
    save_skin_profiles(trace_skin_profiles(args.photons, args.seed, g=args.g), args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
