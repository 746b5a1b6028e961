"""Adaptive bracketing: stops early, and the profile stays within its noise.

The subject (forehead media drawn from Table 1, seed 101) and the head
(seed 1) are those of row "10 mm / 1" of docs/fiber-sensor.md, where the
stop rule ends the sequence after 22 of 23 brackets (the last, 31 s,
is skipped: 37% of the sequence time).

Bound: the adaptive profile is the full one minus the skipped frame, so
for every fiber finite in both the difference is within 4 of the adaptive
profile's own standard deviations, and PBD sigma_tr moves by less than
twice the adaptive fit's own standard error (the skipped frame is part of
that noise; on the g = 0.9 skin the blue tail is dimmer than at g = 0, and
the shift there is 0.5%, the error ~0.5-1%).
"""

import numpy as np

from dome_sim.sensor_head import draw_site_media
from fiber_sensor import (
    WellExposedStop,
    bracket_exposures_s,
    capture_darks,
    process_brackets,
    run_brackets,
)


def _run(make_head, adaptive):
    media = draw_site_media(np.random.default_rng(101), "forehead")
    sim, cal = make_head(media=media, rng=1, n_photons=300_000)
    exp = bracket_exposures_s()
    stop = WellExposedStop(cal, exp) if adaptive else None
    br = run_brackets(sim.camera, sim.head, exp, stop=stop)
    dk = capture_darks(sim.camera, sim.head, br.exposures_s)
    _, _, prof, fits = process_brackets(br, dk, cal, models=("pbd",))
    return br, prof, fits["pbd"], stop


def test_adaptive_stops_early_within_bound(make_head):
    full, p_full, f_full, _ = _run(make_head, False)
    adap, p_adap, f_adap, stop = _run(make_head, True)
    assert adap.stopped_early and adap.exposures_s.size < 23
    saved = 1 - adap.exposures_s.sum() / full.exposures_s.sum()
    assert saved > 0.3
    assert stop.history[-1] == 0 and stop.history[0] > stop.history[-1]
    both = np.isfinite(p_full.rd_mm2) & np.isfinite(p_adap.rd_mm2)
    z = (p_adap.rd_mm2 - p_full.rd_mm2)[both] / p_adap.rd_std_mm2[both]
    assert np.all(np.abs(z) < 4)
    print("sigma_tr shift %", np.round(100 * (f_adap.sigma_tr / f_full.sigma_tr - 1), 2),
          "std %", np.round(100 * f_adap.sigma_tr_std / f_adap.sigma_tr, 2))
    assert np.all(np.abs(f_adap.sigma_tr - f_full.sigma_tr) < 2 * f_adap.sigma_tr_std)
