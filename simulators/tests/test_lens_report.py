"""The report's lens table: calibrated against true corner displacement per camera."""

from dataclasses import asdict

import numpy as np

from dome_sim.demo.lens_report import lens_html, lens_rows
from dome_sim.geodesic import paper_rig


def test_rows_compare_the_calibrated_lens_with_the_simulated_one():
    rig = paper_rig(seed=3, size_px=320, n_leds=4, lens=True)
    true = [asdict(c) for c in rig.cameras]
    calibrated = {c.name: c.geometry_json() for c in rig.cameras}          # a perfect calibration
    off = dict(calibrated["cam01"])
    off["dist"] = [0.0] * 5                                                 # and one that found no lens
    calibrated["cam01"] = off
    rows = {r["camera"]: r for r in lens_rows(calibrated, true)}
    assert len(rows) == 16
    assert rows["cam00"]["error_px"] < 1e-9 and 0.9 < rows["cam00"]["true_px"] < 1.3
    # no lens calibrated: the error is the whole displacement of the true lens
    assert rows["cam01"]["calibrated_px"] < 1e-9
    assert np.isclose(rows["cam01"]["error_px"], rows["cam01"]["true_px"])
    page = lens_html(list(rows.values()))
    assert "cam01" in page and f"{rows['cam01']['error_px'] * 1300 / 320:.2f} px" in page
