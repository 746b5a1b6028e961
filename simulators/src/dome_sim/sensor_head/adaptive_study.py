"""Adaptive against full bracketing on the simulated sensor head.

``python -m dome_sim.sensor_head.adaptive_study`` measures, for simulated
subjects (forehead media drawn from Weyrich 2006 Table 1, seeds 0..n-1)
and two fiber layouts (to 10 mm and to 6 mm), the sequence time (virtual
clock: exposures plus 50 ms readout per frame, darks not counted), the
bracket at which :class:`fiber_sensor.adaptive.WellExposedStop` ends the
sequence, the fibers lost (finite in the full profile, NaN adaptively),
the median and largest relative profile change and the change of the
fitted PBD sigma_tr, and prints a Markdown table (docs/fiber-sensor.md).

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4, Table 1.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from dome_sim.sensor_head.head import SensorHeadSim
from dome_sim.sensor_head.layout import FiberLayout
from dome_sim.sensor_head.media import draw_site_media
from fiber_sensor import (WellExposedStop, bracket_exposures_s, capture_darks, process_brackets,
                          read_fiber_calibration, run_brackets)


def short_layout(r_max_mm: float = 6.0) -> FiberLayout:
    """28 fibers from 0.5 mm to ``r_max_mm`` with the default quadratic spacing."""
    j = np.arange(28)
    a = 0.175 * (r_max_mm - 0.5) / 9.5
    b = (r_max_mm - 0.5 - a * 27) / 27**2
    return FiberLayout(radius_mm=tuple(np.round(0.5 + a * j + b * j**2, 4).tolist()),
                       core_diameter_mm=0.1)


def compare(sim_kwargs: dict, stop_kwargs: dict, folder: Path) -> dict:
    """Full and adaptive run of the same simulated head; one result row."""
    out = {}
    for mode in ("full", "adaptive"):
        sim = SensorHeadSim(**sim_kwargs)
        sim.write_calibration(folder / "fiber.json")
        cal = read_fiber_calibration(folder / "fiber.json")
        exp = bracket_exposures_s()
        stop = WellExposedStop(cal, exp, **stop_kwargs) if mode == "adaptive" else None
        c0 = sim.state.clock_s
        br = run_brackets(sim.camera, sim.head, exp, stop=stop)
        t = sim.state.clock_s - c0 - sim.head.settle_s
        dk = capture_darks(sim.camera, sim.head, br.exposures_s)
        _, _, prof, fits = process_brackets(br, dk, cal, models=("pbd",))
        out[mode] = (t, br.exposures_s.size, prof, fits["pbd"], sim.truth().media.sigma_tr)
    (tf, nf, pf, ff, st), (ta, na, pa, fa, _) = out["full"], out["adaptive"]
    rel = pa.rd_mm2 / pf.rd_mm2 - 1.0
    ok = np.isfinite(rel)
    return dict(time_full_s=tf, time_adaptive_s=ta, n_adaptive=na,
                lost=int((np.isfinite(pf.rd_mm2) & ~np.isfinite(pa.rd_mm2)).sum()),
                med_rel=float(np.median(np.abs(rel[ok]))), max_rel=float(np.max(np.abs(rel[ok]))),
                d_sigma_tr=fa.sigma_tr / ff.sigma_tr - 1.0, bias_full=ff.sigma_tr / st - 1.0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=4)
    ap.add_argument("--photons", type=int, default=300_000)
    ap.add_argument("--snr-target", type=float, default=20.0)
    args = ap.parse_args(argv)
    print("| layout | subject | full s | adaptive s | brackets | saved | fibers lost | median / max "
          "|dR/R| | d sigma_tr PBD r/g/b |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, layout in (("10 mm", None), ("6 mm", short_layout())):
            for s in range(args.subjects):
                media = draw_site_media(np.random.default_rng(100 + s), "forehead")
                row = compare(dict(media=media, layout=layout, rng=s, n_photons=args.photons),
                              dict(snr_target=args.snr_target), Path(tmp))
                saved = 1.0 - row["time_adaptive_s"] / row["time_full_s"]
                ds = "/".join(f"{100 * v:+.2f}%" for v in row["d_sigma_tr"])
                print(f"| {name} | {s} | {row['time_full_s']:.1f} | {row['time_adaptive_s']:.1f} | "
                      f"{row['n_adaptive']} | {100 * saved:.0f}% | {row['lost']} | "
                      f"{100 * row['med_rel']:.2f}% / {100 * row['max_rel']:.1f}% | {ds} |")


if __name__ == "__main__":
    main()
