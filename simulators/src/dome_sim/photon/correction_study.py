"""sigma_tr of dipole, PBD and Monte-Carlo-corrected PBD on held-out Monte Carlo profiles.

``python -m dome_sim.photon.correction_study`` fits the three profile models
(``skin_model.fit_profile``: ``dipole``, ``pbd``, ``pbd_mc``) over the fibers'
1-8 mm to Monte Carlo profiles at n = 1.38, g = 0.9 that neither the
fitter's table (``dome_sim.photon.correction_table``, its own seed) nor the
simulated sensor head (``dome_sim.sensor_head.profile_table``, seed 0 at three
albedos) uses:

* Jensen's six skin channels (``dome_sim.photon.skin_table``, seed 0,
  physical scale), and with ``--repeat-seeds`` the same six traced again
  with other seeds (the Monte Carlo's own noise, run to run);
* the population's extremes: per channel, the lowest and highest average
  albedo of ``dome_sim.population`` (skin types II-VI, two standard
  deviations of its per-subject spread, and the head's fair skin) crossed
  with the 2.5 % and 97.5 % quantiles of Table 1's log-normal sigma_tr over
  the three sites; each albedo traced once at unit scale (seed
  :data:`EXTREME_SEED`) and scaled (``R_k(r) = k^2 R(k r)``, exact).

Every fit reports its own standard error (the Jacobian's, from the Monte
Carlo error bars); the ``pbd_mc`` fits also get a parametric bootstrap: the
profile redrawn from its batch-means errors (``--bootstrap`` times) and
refitted, the spread of sigma_tr being the Monte Carlo noise of the figure.
The repeated seeds give the same noise run to run, for every model.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Table 1 (sigma_tr), Sec. 5.4 (Eq. 16 inversion).
.. [2] H. W. Jensen et al., SIGGRAPH 2001 (the measured skins).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from dome_sim.photon.skin_table import ETA, G_SKIN, load_skin_profiles, trace_skin_profiles
from dome_sim.photon.transport import simulate_pencil_beam
from dome_sim.population import ALBEDO_BY_SKIN_TYPE, SIGMA_TR_MEAN, SIGMA_TR_VAR
from dome_sim.photon.bias_study import ALPHA_AVG as ALPHA_AVG_FAIR  # the head's fair skin
from skin_model.subsurface import beam_diffusion_rd, fit_profile, scattering_from_albedo, sigma_tr
from skin_model.subsurface.pbd_correction import load_correction_table, log_correction

__all__ = ["HeldOut", "jensen_profiles", "extreme_profiles", "fit_row", "MODELS"]

MODELS = ("dipole", "pbd", "pbd_mc")
BOOT_MODELS = ("pbd_mc",)  # the bootstrap's refits are paid for the chosen model only
EXTREME_SEED, EXTREME_PHOTONS = 7, 100_000
R_FIBERS = (1.0, 8.0)


@dataclass(frozen=True)
class HeldOut:
    """One held-out profile: arrays of shape (B,) in mm and mm^-2."""

    name: str
    sigma_a: float
    sigma_s_prime: float
    r_mm: np.ndarray
    rd_mm2: np.ndarray
    rd_std_mm2: np.ndarray
    source: str


def jensen_profiles(prof=None, source="skin_table seed 0") -> list[HeldOut]:
    """Jensen's six channels from a :class:`~dome_sim.photon.skin_table.SkinProfiles`."""
    prof = load_skin_profiles() if prof is None else prof
    return [HeldOut(n, float(prof.sigma_a[k]), float(prof.sigma_s_prime[k]), prof.r_mm, prof.rd_mm2[k],
                    prof.rd_std_mm2[k], source) for k, n in enumerate(prof.names)]


def population_extremes() -> list[tuple[str, float, float]]:
    """(name, alpha_avg, sigma_tr) at the corners of the population, per channel."""
    types = np.array(list(ALBEDO_BY_SKIN_TYPE.values()))
    lo = types.min(0) * (1 - 2 * 0.06) * (1 - 2 * 0.03)  # population.draw_subject's spread
    hi = np.maximum(types.max(0) * (1 + 2 * 0.06) * (1 + 2 * 0.03), ALPHA_AVG_FAIR)
    s2 = np.log1p(SIGMA_TR_VAR / SIGMA_TR_MEAN**2)
    mu = np.log(SIGMA_TR_MEAN) - s2 / 2
    st_lo = np.exp(mu - 1.96 * np.sqrt(s2)).min(0)
    st_hi = np.exp(mu + 1.96 * np.sqrt(s2)).max(0)
    out = []
    for c, ch in enumerate("rgb"):
        for a_name, a in (("dark", lo[c]), ("fair", hi[c])):
            for s_name, st in (("low", st_lo[c]), ("high", st_hi[c])):
                out.append((f"{ch} {a_name} {s_name}-sigma_tr", float(a), float(st)))
    return out


def extreme_profiles(n_photons: int = EXTREME_PHOTONS, seed: int = EXTREME_SEED, cache_dir=None) -> list[HeldOut]:
    """The corners, each albedo traced at unit scale and scaled to its sigma_tr."""
    rows = []
    for name, a, st in population_extremes():
        sa, ssp = (float(np.ravel(v)[0]) for v in scattering_from_albedo(np.array([a]), np.array([st]), ETA))
        k = sa + ssp  # unit scale -> this medium: lengths / k, profile * k^2
        p = simulate_pencil_beam(sa / k, ssp / k / (1 - G_SKIN), g=G_SKIN, eta=ETA, n_photons=n_photons,
                                 rng=seed, r_max_mm=64.0, n_bins=1280, cache_dir=cache_dir)
        rows.append(HeldOut(f"{name} (alpha_avg {a:.3f})", sa, ssp, p.r_mm / k, p.rd_mm2 * k * k,
                            p.rd_std_mm2 * k * k, f"unit scale, seed {seed}"))
    return rows


def pbd_deficit(sigma_a: float, sigma_s_prime: float) -> tuple[float, float, float]:
    """PBD's error at the true coefficients over the fibers' r, from the table.

    Returns the mean of ``Q = R_MC / R_PBD`` over 1-8 mm, and the
    sensitivities ``d ln R / d ln sigma_tr`` of PBD (at fixed albedo,
    numerically) at 1 and 8 mm: an absolute fit that must make up a
    deficit of ``ln Q`` lowers ``ln sigma_tr`` by about ``ln Q`` over that
    sensitivity, which is small where ``sigma_tr r`` is.
    """
    r = np.linspace(*R_FIBERS, 29)
    st = sigma_a + sigma_s_prime
    q = np.exp(log_correction(sigma_s_prime / st, r * st, load_correction_table()))
    h = 1e-3  # every coefficient times (1 + h): sigma_tr times (1 + h) at the same albedo
    sens = (np.log(beam_diffusion_rd(r, sigma_a * (1 + h), sigma_s_prime * (1 + h), ETA))
            - np.log(beam_diffusion_rd(r, sigma_a, sigma_s_prime, ETA))) / np.log1p(h)
    return float(np.mean(q)), float(sens[0]), float(sens[-1])


def fit_row(h: HeldOut, n_boot: int, rng: np.random.Generator) -> dict:
    """Bias of each model over the fibers' range, and its bootstrap spread."""
    keep = (h.r_mm >= R_FIBERS[0]) & (h.r_mm <= R_FIBERS[1]) & (h.rd_mm2 > 0)
    r, rd, sd = h.r_mm[keep], h.rd_mm2[keep], h.rd_std_mm2[keep]
    true = float(sigma_tr(h.sigma_a, h.sigma_s_prime))
    row = dict(name=h.name, source=h.source, sigma_a=h.sigma_a, sigma_s_prime=h.sigma_s_prime, true=true,
               n_bins=int(keep.sum()), deficit=pbd_deficit(h.sigma_a, h.sigma_s_prime))
    for model in MODELS:
        f = fit_profile(r, rd, model=model, eta=ETA, sigma=sd, r_min_mm=R_FIBERS[0])
        boots = [fit_profile(r, np.maximum(rd + sd * rng.standard_normal(rd.size), 1e-3 * rd), model=model,
                             eta=ETA, sigma=sd, r_min_mm=R_FIBERS[0]).sigma_tr
                 for _ in range(n_boot if model in BOOT_MODELS else 0)]
        row[model] = dict(bias=float(f.sigma_tr) / true - 1, ok=bool(f), fit_std=float(f.sigma_tr_std) / true,
                          boot_std=float(np.std(boots) / true) if len(boots) > 1 else float("nan"))
    return row


def _print_seeds(rows: list[dict]) -> None:
    """Run-to-run spread of the bias over the Monte Carlo seeds, per Jensen channel."""
    names = sorted({r["name"] for r in rows if r["name"].startswith("skin")})
    print("\n| channel | runs | " + " | ".join(f"{m} mean +- sd" for m in MODELS) + " |")
    print("|---|---|" + "---|" * len(MODELS))
    for n in names:
        b = {m: np.array([r[m]["bias"] for r in rows if r["name"] == n]) for m in MODELS}
        print(f"| {n} | {b[MODELS[0]].size} | "
              + " | ".join(f"{b[m].mean():+.1%} +- {b[m].std(ddof=1):.1%}" for m in MODELS) + " |")


def _print(rows: list[dict]) -> None:
    print("| profile | Monte Carlo | sigma_a | sigma_s' | sigma_tr true | " + " | ".join(MODELS)
          + " | mean R_MC/R_PBD, 1-8 mm | d ln R_PBD / d ln sigma_tr at 1, 8 mm |")
    print("|---|---|---|---|---|" + "---|" * (len(MODELS) + 2))
    for row in rows:
        cells = [f"{row[m]['bias']:+.1%} +- {row[m]['fit_std']:.1%}"
                 + (f" (boot {row[m]['boot_std']:.1%})" if np.isfinite(row[m]["boot_std"]) else "")
                 + ("" if row[m]["ok"] else " (!)") for m in MODELS]
        print(f"| {row['name']} | {row['source']} | {row['sigma_a']:.4f} | {row['sigma_s_prime']:.3f} "
              f"| {row['true']:.4f} | " + " | ".join(cells)
              + " | {:.3f} | {:+.2f}, {:+.2f} |".format(*row["deficit"]), flush=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bootstrap", type=int, default=20, help="parametric bootstrap refits per profile")
    ap.add_argument("--repeat-seeds", type=int, nargs="*", default=[],
                    help="also trace Jensen's skins with these seeds (--repeat-photons each)")
    ap.add_argument("--repeat-photons", type=int, default=100_000)
    ap.add_argument("--no-extremes", action="store_true", help="skip the population's extremes")
    ap.add_argument("--no-jensen", action="store_true", help="skip Jensen's six committed profiles")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    rows = [] if args.no_jensen else [fit_row(h, args.bootstrap, rng) for h in jensen_profiles()]
    if not args.no_extremes:
        rows += [fit_row(h, args.bootstrap, rng) for h in extreme_profiles()]
    _print(rows)
    if args.repeat_seeds:  # their noise is the spread between runs: no bootstrap
        repeats = [fit_row(h, 0, rng) for s in args.repeat_seeds
                   for h in jensen_profiles(trace_skin_profiles(args.repeat_photons, s), f"seed {s}")]
        _print(repeats)
        _print_seeds(rows + repeats)


if __name__ == "__main__":
    main()
