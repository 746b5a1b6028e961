"""The trade study's machinery at tiny scale: the LED subsets, the lobe error, one setting end to end.

The full study (``dome bench tradeoff``) takes minutes; here a 16 x 21 head
grid (about 300 vertices) runs the default setting and the one-short-exposure
setting through the real HDR merge and fit stages.
"""

import numpy as np
import pytest

from dome_sim.tradeoff.process_run import led_subset, lobe_error, run_setting
from dome_sim.tradeoff.subject import make_subject, unit
from skin_model.pipeline.presets import DEFAULT, PRESETS
from dataclasses import replace


def test_led_subsets_are_the_documented_counts():
    assert [len(led_subset(n)) for n in (150, 75, 38)] == [150, 75, 38]
    assert np.array_equal(led_subset(38), np.arange(0, 150, 4))


def test_lobe_error_against_independent_values():
    rng = np.random.default_rng(0)
    n = unit(rng.normal(size=(5, 3)) * [0.3, 0.3, 1] + [0, 0, 1])
    rho, m = np.full(5, 0.3), np.full(5, 0.4)
    assert np.allclose(lobe_error(n, rho, m, rho, m, "torrance_sparrow"), 0.0, atol=1e-12)
    # the lobe is linear in rho_s: twice rho_s is exactly 100 % error, whatever the directions
    assert np.allclose(lobe_error(n, rho, m, 2 * rho, m, "torrance_sparrow"), 1.0, rtol=1e-12)
    assert np.all(lobe_error(n, rho, m, rho, np.full(5, 0.2), "torrance_sparrow") > 0.1)


def test_one_setting_end_to_end_and_a_worse_knob_is_seen(tmp_path):
    sub = make_subject(16, 21)
    good = run_setting(sub, sub, DEFAULT, tmp_path / "a")
    short = run_setting(sub, sub, replace(DEFAULT, exposures_us=(4000,)), tmp_path / "b")
    fast = run_setting(sub, sub, PRESETS["fast"], tmp_path / "c")
    for r in (good, short, fast):
        assert r["process_s"] > 0 and all(np.isfinite(v) for v in r["errors"].values())
        assert r["evaluated_fraction"] > 0.5
    # albedo within 10 %: the +-8 % texture is sampled at its own vertices, the noise is ~1 % per sample
    assert good["errors"]["albedo"] < 0.10
    # one 4 ms exposure leaves grazing samples at ~20 counts (shot + read noise ~10 %): the lobe
    # fits degrade by far more than run-to-run noise (0.14 against 0.65 for rho_s at 1,300 vertices)
    assert short["errors"]["rho_s"] > 2 * good["errors"]["rho_s"]
    assert fast["capture_s"] == pytest.approx(38 / 12.0) and good["capture_s"] == pytest.approx(300 / 12.0)
    assert "lobe_bp" in good["errors"] and "lobe_bp" not in fast["errors"]
