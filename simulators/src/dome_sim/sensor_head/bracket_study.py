"""Full, adaptive and sparse bracketing of the same simulated sites, and both profile models.

For one simulated site (a medium from Weyrich 2006 Table 1, a head seed),
:func:`measure_plans` runs the lit sequence three ways on fresh copies of
the same head (same throughputs, radius errors and first noise draws):

* ``full``: the 23 brackets at 2/3 stop;
* ``adaptive``: :class:`fiber_sensor.WellExposedStop` (stops early);
* ``sparse``: :class:`fiber_sensor.bracket_plan.DynamicRangePlan` (skips
  brackets the site's dynamic range does not need, within a budget);
* ``full_repeat``: the 23 brackets again with another noise seed, the
  camera-noise floor that any change against ``full`` is judged by;

and fits each profile with the dipole and with photon beam diffusion,
timing the fits.  Sequence times are the head's virtual clock (exposures
plus 50 ms readout per frame; settle and darks not counted, as in
docs/fiber-sensor.md).

``python -m dome_sim.sensor_head.bracket_study`` prints the table.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from dome_sim.sensor_head.head import SensorHeadSim
from dome_sim.sensor_head.media import draw_site_media
from fiber_sensor import (WellExposedStop, bracket_exposures_s, capture_darks, process_brackets,
                          read_fiber_calibration, run_brackets)
from fiber_sensor.bracket_plan import HALF_PAPER_BUDGET_S, DynamicRangePlan
from skin_model.subsurface import fit_profile

PLANS = ("full", "adaptive", "sparse", "full_repeat")
PROFILE_MODELS = ("dipole", "pbd", "pbd_mc")
# The simulated skin types: Table 1's forehead and cheek, three subjects each (sigma_tr drawn per subject;
# together 0.14-2.8 / mm, the most and the least translucent of the draws 0-7).  Draws whose sigma_t'
# exceeds ~5.9 / mm (forehead 2, neck 0) are not tallied by the unit-scale Monte Carlo
# table out to the 10 mm fiber (dome_sim.sensor_head.media) and are left out.
SITE_TYPES = (("forehead", 0), ("forehead", 1), ("forehead", 5), ("cheek", 0), ("cheek", 1), ("cheek", 5))


def _noise_reseed(sim: SensorHeadSim, seed: int) -> None:
    """Same head (throughputs, radii, spots), other camera noise."""
    sim.rng = np.random.default_rng(10_000 + seed)


def run_plan(plan: str, media, head_seed: int, folder: Path, n_photons: int = 300_000,
             budget_s: float = HALF_PAPER_BUDGET_S, snr_target: float = 20.0) -> dict:
    """One sequence of ``plan`` on the head of ``head_seed``: time, brackets, profile, fits, fit times."""
    sim = SensorHeadSim(media=media, rng=head_seed, n_photons=n_photons)
    if plan == "full_repeat":
        _noise_reseed(sim, head_seed)
    sim.write_calibration(folder / "fiber.json")
    cal = read_fiber_calibration(folder / "fiber.json")
    exp = bracket_exposures_s()
    kwargs = {}
    if plan == "adaptive":
        kwargs["stop"] = WellExposedStop(cal, exp)
    elif plan == "sparse":
        kwargs["next_bracket"] = DynamicRangePlan(cal, exp, snr_target=snr_target, budget_s=budget_s,
                                                  readout_s=sim.sensor.readout_s)
    c0 = sim.state.clock_s
    br = run_brackets(sim.camera, sim.head, exp, **kwargs)
    seq_s = sim.state.clock_s - c0 - sim.head.settle_s
    dk = capture_darks(sim.camera, sim.head, br.exposures_s)
    _, _, prof, _ = process_brackets(br, dk, cal, models=())
    fits, fit_s = {}, {}
    for m in PROFILE_MODELS:
        t = time.perf_counter()
        fits[m] = fit_profile(prof.r_mm, prof.rd_mm2, model=m, eta=cal.eta, sigma=prof.rd_std_mm2)
        fit_s[m] = time.perf_counter() - t
    return {"plan": plan, "sequence_s": float(seq_s), "brackets": br.exposures_s.size,
            "exposures_s": br.exposures_s.tolist(), "profile": prof,
            "sigma_tr": {m: np.asarray(f.sigma_tr) for m, f in fits.items()},
            "sigma_tr_std": {m: np.asarray(f.sigma_tr_std) for m, f in fits.items()},
            "fit_s": fit_s, "truth_sigma_tr": np.asarray(sim.truth().media.sigma_tr)}


def measure_plans(site: str, subject: int, folder: Path, plans=PLANS, **kwargs) -> dict:
    """Every plan on one simulated site; ``{plan: run_plan(...)}``."""
    media = draw_site_media(np.random.default_rng(100 + subject + 17 * ("forehead", "cheek", "neck").index(site)),
                            site)
    return {p: run_plan(p, media, subject, folder, **kwargs) for p in plans}


def change(runs: dict, plan: str, model: str = "pbd") -> np.ndarray:
    """Relative sigma_tr change of ``plan`` against ``full`` per channel."""
    return runs[plan]["sigma_tr"][model] / runs["full"]["sigma_tr"][model] - 1.0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=300_000)
    ap.add_argument("--budget-s", type=float, default=HALF_PAPER_BUDGET_S)
    args = ap.parse_args(argv)
    print("| site | subject | plan | brackets | sequence s | d sigma_tr PBD r/g/b vs full | "
          "d sigma_tr dipole r/g/b |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for site, subject in SITE_TYPES:
            runs = measure_plans(site, subject, Path(tmp), n_photons=args.photons, budget_s=args.budget_s)
            for p in PLANS:
                d = "/".join(f"{100 * v:+.2f}%" for v in change(runs, p))
                dd = "/".join(f"{100 * v:+.2f}%" for v in change(runs, p, "dipole"))
                print(f"| {site} | {subject} | {p} | {runs[p]['brackets']} | {runs[p]['sequence_s']:.1f} | "
                      f"{d} | {dd} |", flush=True)


if __name__ == "__main__":
    main()
