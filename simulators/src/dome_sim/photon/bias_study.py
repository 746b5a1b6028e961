"""sigma_tr bias of diffusion fits to Monte Carlo profiles.

``python -m dome_sim.photon.bias_study`` builds skin media at the paper's
``sigma_tr_avg`` (Weyrich 2006, Sec. 5.4) with plausible average albedos
(``skin_model.scattering_from_albedo``), traces each with
:func:`simulate_pencil_beam`, fits the classic dipole and photon beam
diffusion to the profile between ``1 / sigma_t'`` (set by the fit) and
``8 / sigma_tr`` (or from ``--r-min-mm``), weighted by the Monte Carlo error bars, and prints the
relative ``sigma_tr`` bias per channel as a Markdown table.

``python -m dome_sim.photon.bias_study --jensen`` fits instead the committed
Monte Carlo profiles of Jensen's two measured skins at g = 0.9
(:mod:`dome_sim.photon.skin_table`) over the fibers' 1-8 mm (``--r-min-mm``,
``--r-max-mm``), the table of ``docs/subsurface.md``.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4, Table 1.
.. [2] R. Habel, P. H. Christensen, W. Jarosz, "Photon Beam Diffusion",
   EGSR 2013.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from skin_model.subsurface import SIGMA_TR_AVG, fit_profile, scattering_from_albedo, sigma_tr
from dome_sim.photon.skin_table import load_skin_profiles
from dome_sim.photon.transport import simulate_pencil_beam

ALPHA_AVG = (0.60, 0.42, 0.30)  # average diffuse albedo of fair skin, r/g/b
CHANNELS = "rgb"


def study(
    g: float, n_photons: int, eta: float = 1.38, rng: int = 0, r_min_mm: float | None = None
) -> list[dict]:
    """Fit both models to the MC profile of each channel; one row each."""
    sigma_a, sigma_s_prime = scattering_from_albedo(np.array(ALPHA_AVG), SIGMA_TR_AVG, eta)
    rows = []
    for c, st in enumerate(SIGMA_TR_AVG):
        p = simulate_pencil_beam(
            sigma_a[c], sigma_s_prime[c] / (1.0 - g), g=g, eta=eta, n_photons=n_photons,
            rng=rng, r_max_mm=12.0 / st, n_bins=240,
        )
        keep = p.r_mm < 8.0 / st
        row = dict(channel=CHANNELS[c], g=g, sigma_a=sigma_a[c], sigma_s_prime=sigma_s_prime[c],
                   true=sigma_tr(sigma_a[c], sigma_s_prime[c]), mc_rd=p.rd_total)
        for model in ("dipole", "pbd"):
            f = fit_profile(p.r_mm[keep], p.rd_mm2[keep], model=model, eta=eta,
                            sigma=p.rd_std_mm2[keep], r_min_mm=r_min_mm)
            row[model] = f
        rows.append(row)
    return rows


def jensen_study(r_min_mm: float = 1.0, r_max_mm: float = 8.0, table=None) -> list[dict]:
    """Fit both models to each skin profile over [r_min, r_max]; one row each."""
    prof = load_skin_profiles() if table is None else load_skin_profiles(table)
    keep = (prof.r_mm >= r_min_mm) & (prof.r_mm <= r_max_mm)
    rows = []
    for k, name in enumerate(prof.names):
        row = dict(channel=name, g=prof.g, sigma_a=prof.sigma_a[k], sigma_s_prime=prof.sigma_s_prime[k],
                   true=sigma_tr(prof.sigma_a[k], prof.sigma_s_prime[k]))
        for model in ("dipole", "pbd"):
            row[model] = fit_profile(prof.r_mm[keep], prof.rd_mm2[k, keep], model=model, eta=prof.eta,
                                     sigma=prof.rd_std_mm2[k, keep], r_min_mm=r_min_mm)
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> None:
    """Print the bias table for g = 0 and g = 0.9 (or for Jensen's skins)."""
    ap = argparse.ArgumentParser(description="sigma_tr bias of dipole and PBD fits")
    ap.add_argument("--jensen", action="store_true",
                    help="fit the committed Monte Carlo profiles of Jensen's skins at g = 0.9")
    ap.add_argument("--r-max-mm", type=float, default=8.0, help="with --jensen: outermost radius")
    ap.add_argument("--table", type=Path, default=None,
                    help="with --jensen: profiles written by skin_table --out (default: the committed g = 0.9)")
    ap.add_argument("--photons", type=int, default=2_000_000, help="photons per medium (g = 0)")
    ap.add_argument("--photons-forward", type=int, default=500_000, help="photons (g = 0.9)")
    ap.add_argument("--r-min-mm", type=float, default=None,
                    help="leave out fibers closer than this (default: 1 / sigma_t' of each fit)")
    args = ap.parse_args(argv)
    if args.jensen:
        rows = jensen_study(1.0 if args.r_min_mm is None else args.r_min_mm, args.r_max_mm, args.table)
        print("| channel | sigma_a | sigma_s' | sigma_tr true | dipole sigma_tr (bias) | "
              "PBD sigma_tr (bias) |")
        print("|---|---|---|---|---|---|")
        for row in rows:
            d, b, t = row["dipole"], row["pbd"], row["true"]
            print(f"| {row['channel']} | {row['sigma_a']:.3f} | {row['sigma_s_prime']:.2f} | {t:.4f} "
                  f"| {d.sigma_tr:.4f} ({d.sigma_tr / t - 1:+.1%} +- {d.sigma_tr_std / t:.1%}) "
                  f"| {b.sigma_tr:.4f} ({b.sigma_tr / t - 1:+.1%} +- {b.sigma_tr_std / t:.1%}) |")
        return
    print("| ch | g | sigma_a | sigma_s' | sigma_tr true | dipole sigma_tr (bias) | "
          "PBD sigma_tr (bias) | dipole corr(sa,ss') | r_min dipole/PBD mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    for g, n in ((0.0, args.photons), (0.9, args.photons_forward)):
        for row in study(g, n, r_min_mm=args.r_min_mm):
            d, b, t = row["dipole"], row["pbd"], row["true"]
            print(
                f"| {row['channel']} | {g:.1f} | {row['sigma_a']:.4f} | {row['sigma_s_prime']:.3f} "
                f"| {t:.4f} | {d.sigma_tr:.4f} ({d.sigma_tr / t - 1:+.1%} +- {d.sigma_tr_std / t:.1%}) "
                f"| {b.sigma_tr:.4f} ({b.sigma_tr / t - 1:+.1%} +- {b.sigma_tr_std / t:.1%}) "
                f"| {d.corr_sigma_a_sigma_s_prime:+.2f} | {d.r_min_mm:.2f}/{b.r_min_mm:.2f} |"
            )


if __name__ == "__main__":
    main()
