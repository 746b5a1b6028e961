"""The 149-subject study: the paper's Section 7 on a synthetic population with known truth.

    uv run --frozen python bench/population_study.py --out /tmp/population [--json]

The population is the simulators' (``dome_sim.population.draw_population``:
Table 2's demographics exactly, Table 1's translucency, regional
Torrance-Sparrow parameters with a skin-type trend).  Every subject is then
*measured and processed*:

- **BRDF**: in each of the 10 regions, ``--lumitexels`` lumitexels of
  ``--samples`` samples over the paper rig's directions are synthesised from
  the subject's true (rho_s, m) with 3 % photon noise plus a floor and 3 %
  missing samples (``skin_model.bench.synthetic``), and fitted by the
  processing package's own ``fit_brdf`` (Eqs. 12-14); the region's record is
  the median of the fits, as the database keeps it.
- **Translucency**: at forehead, cheek and neck the subject's true sigma_tr
  and albedo give sigma_a and sigma_s' (Eq. 16 inverted; the reduced albedo
  rounded to a grid of ``--albedo-step`` so that the Monte Carlo traced at
  unit scale serves many subjects, sigma_tr kept exact); the simulated
  sensor head's fiber-averaged profile of that medium (Monte Carlo at
  g = 0.9, ``dome_sim.sensor_head.media``, never a diffusion model) over the
  28 fibers, with 2 % multiplicative noise, is fitted by ``fit_profile``
  with the better model (``"pbd"``) over 1-8 mm.

The records go into a real database folder, the analysis of
``skin_model.stats.analysis`` runs on it, and the recovered statistics are
compared with the generating ones: regional means (z-score against their
sampling error), sigma_tr per site, and the CCA's first correlation with its
bootstrap interval beside the same CCA on the true parameters.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from dome_sim.population import SITES, draw_population
from dome_sim.subjects.regions import REGION_NAMES
from skin_model import fit_brdf, fit_profile, scattering_from_albedo
from skin_model.bench.synthetic import make_lumitexels
from skin_model.stats.analysis import analyse, regional_matrix
from skin_model.stats.cca import bootstrap_first
from skin_model.stats.database import SubjectRecord, write_database

REGIONS = tuple(range(1, 11))
SITE_NAMES = {"forehead": "forehead", "cheek": "cheek", "neck": "neck"}


def measure_regions(subject, n_lumitexels: int, n_samples: int, rng) -> tuple[dict, dict]:
    """Per region: the fitted (rho_s, m) medians and the (rho_s, m) pairs of the fits."""
    regions, samples = {}, {}
    for r in REGIONS:
        rho, m = subject.region_ts[r]
        lt = make_lumitexels(n_lumitexels, n_samples, rng=rng, albedo=float(np.mean(subject.albedo_rgb)),
                             rho_range=(rho, rho), shape_range=(m, m))
        fit = fit_brdf(lt.n, lt.wi, lt.wo, lt.fs)
        ok = (np.asarray(fit.status) == 0) & np.isfinite(fit.rho_s) & np.isfinite(fit.m)
        if ok.sum() < 3:
            continue
        rs, ms = np.asarray(fit.rho_s)[ok], np.asarray(fit.m)[ok]
        q = lambda v: {"median": float(np.median(v)),  # noqa: E731
                       "iqr": float(np.subtract(*np.quantile(v, [0.75, 0.25]))), "n": int(v.size)}
        regions[str(r)] = {"rho_s": q(rs), "m": q(ms)}
        samples[str(r)] = np.stack([rs, ms], 1)[:200].round(6).tolist()
    return regions, samples


def site_media(albedo, sigma_tr, step: float):
    """sigma_a, sigma_s' of a site, with 1 - alpha' rounded to ``step`` and sigma_tr exact."""
    sa, ss = scattering_from_albedo(np.asarray(albedo, float), np.asarray(sigma_tr, float))
    one_minus = np.maximum(np.round((sa / (sa + ss)) / step) * step, step)
    s = np.sqrt(3.0 * one_minus)                 # DESIGN: s = sqrt(3 (1 - alpha'))
    return sigma_tr * s / 3.0, sigma_tr * (1.0 / s - s / 3.0)


def measure_sites(subject, rng, step: float, n_photons: int, cache_dir) -> dict:
    """sigma_tr per fiber site from the simulated sensor head's Monte Carlo profiles."""
    from dome_sim.sensor_head.layout import default_layout
    from dome_sim.sensor_head.media import SkinMedia, fiber_averaged_profile
    from dome_sim.sensor_head.profile_table import UNIT_R_MAX

    layout = default_layout()
    radius = np.asarray(layout.radius_mm)
    core_mm = 0.5 * layout.core_diameter_mm
    out = {}
    for i, site in enumerate(SITES):
        sigma_tr = np.asarray(subject.sigma_tr_sites_per_mm[i])
        sa, ss = site_media(subject.albedo_rgb, sigma_tr, step)
        # The Monte Carlo tallies 64 transport mean free paths: in dense skin (large
        # sigma_t') that is less than 8 mm, and the fit takes the fibers it covers.
        r_max = min(8.0, 0.9 * UNIT_R_MAX / float(np.max(sa + ss)) - core_mm)
        use = (radius >= 1.0) & (radius <= r_max)
        truth = fiber_averaged_profile(SkinMedia(sa, ss), radius[use], core_mm,
                                       n_photons=n_photons, cache_dir=cache_dir)
        refl = truth.reflectance_mm2 * (1.0 + 0.02 * rng.standard_normal(truth.reflectance_mm2.shape))
        fit = fit_profile(radius[use], refl, model="pbd")
        if np.all(np.asarray(fit.status) == 0):
            out[SITE_NAMES[site]] = [float(v) for v in np.asarray(fit.sigma_tr)]
    return out


def true_matrix(subjects) -> tuple[np.ndarray, np.ndarray]:
    x = np.array([[v for r in REGIONS for v in s.region_ts[r]] for s in subjects])
    y = np.array([[s.skin_type, float(s.gender == "F"), s.age_years] for s in subjects])
    return x, y


def compare_regions(subjects, records) -> dict:
    """Per region and parameter: recovered and true population means and the z of their difference."""
    out = {}
    for r in REGIONS:
        for j, name in enumerate(("rho_s", "m")):
            got = np.array([rec.parameter(r, name) for rec in records])
            want = np.array([s.region_ts[r][j] for s in subjects])
            ok = np.isfinite(got)
            diff = got[ok] - want[ok]
            se = np.std(got[ok], ddof=1) / np.sqrt(ok.sum())
            out[f"{REGION_NAMES[r]}.{name}"] = {
                "recovered_mean": float(got[ok].mean()), "true_mean": float(want.mean()),
                "sampling_se": float(se), "z": float((got[ok].mean() - want.mean()) / se),
                "median_fit_error_rel": float(np.median(np.abs(diff) / want[ok]))}
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--subjects", type=int, default=149)
    ap.add_argument("--lumitexels", type=int, default=60, help="lumitexels per region and subject")
    ap.add_argument("--samples", type=int, default=300, help="samples per lumitexel")
    ap.add_argument("--bootstrap", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--albedo-step", type=float, default=0.002,
                    help="grid of 1 - alpha' shared by subjects' Monte Carlo runs (default 0.002)")
    ap.add_argument("--photons", type=int, default=100_000, help="Monte Carlo photons per medium")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    say = (lambda *a: print(*a, file=sys.stderr, flush=True)) if args.json else print
    cache = args.out / "mc-cache"

    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    subjects = draw_population(args.seed, args.subjects)
    records = []
    for i, s in enumerate(subjects):
        regions, samples = measure_regions(s, args.lumitexels, args.samples, rng)
        sites = measure_sites(s, rng, args.albedo_step, args.photons, cache)
        sa, ss = scattering_from_albedo(np.asarray(s.albedo_rgb),
                                        np.mean([sites[k] for k in ("forehead", "cheek") if k in sites],
                                                axis=0) if sites else np.full(3, np.nan))
        records.append(SubjectRecord(
            subject=f"P{i:04d}", age_years=s.age_years, gender=s.gender, skin_type=s.skin_type,
            regions=regions, samples=samples, sigma_a=[float(v) for v in sa],
            sigma_s_prime=[float(v) for v in ss],
            sigma_tr=[float(v) for v in np.mean(list(sites.values()), axis=0)] if sites else None,
            sigma_tr_sites=sites))
        if (i + 1) % 10 == 0 or i + 1 == len(subjects):
            say(f"  {i + 1}/{len(subjects)} subjects measured ({time.perf_counter() - t0:.0f} s)")
    db = args.out / f"db-{int(time.time())}"
    write_database(db, records)
    result = analyse(records, n_boot=args.bootstrap, rng=np.random.default_rng(args.seed + 1))
    x_true, y_true = true_matrix(subjects)
    est, lo, hi = bootstrap_first(x_true, y_true, args.bootstrap, rng=np.random.default_rng(args.seed + 2))
    x_rec, y_rec, who, _ = regional_matrix(records)
    regions = compare_regions(subjects, records)
    z = np.array([v["z"] for v in regions.values()])
    true_sites = {site: np.array([s.sigma_tr_sites_per_mm[i] for s in subjects]).mean(axis=0).tolist()
                  for i, site in enumerate(SITES)}
    summary = {
        "subjects": len(records), "database": str(db), "wall_s": time.perf_counter() - t0,
        "cca_recovered": {k: result["fig16_cca"].get(k) for k in ("principal", "first_interval_95",
                                                                   "direct", "subjects")},
        "cca_true": {"first": est, "first_interval_95": [lo, hi]},
        "regions": regions, "regions_abs_z_max": float(np.max(np.abs(z))),
        "regions_within_2se": int(np.sum(np.abs(z) < 2)), "regions_total": int(z.size),
        "sigma_tr_sites_recovered": {k: v["mean"] for k, v in result["table1_sigma_tr"].items()},
        "sigma_tr_sites_true": true_sites, "table2": result["table2_skin_types"]}
    say(f"{len(records)} subjects in {summary['wall_s']:.0f} s; regional means within 2 sampling se: "
        f"{summary['regions_within_2se']}/{summary['regions_total']} (max |z| "
        f"{summary['regions_abs_z_max']:.2f}); CCA first {result['fig16_cca'].get('principal', [None])[0]} "
        f"recovered, {est:.3f} [{lo:.3f}, {hi:.3f}] true")
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
