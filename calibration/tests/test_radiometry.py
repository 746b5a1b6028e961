"""Response, linearity and vignetting from synthetic flat fields (no simulator: an independent cubic)."""

import numpy as np
import pytest

from dome_calibration.radiometry import RadiometryError, calibrate_camera_radiometry

H, W, FULL, BLACK = 60, 80, 3900.0, 64.0


def _sensor(x):
    """Raw DN above black of linear counts x: a cubic the fit does not know, with a full well."""
    x = np.minimum(x, FULL) / FULL
    return FULL * (x + 0.03 * x * (1 - x) - 0.02 * x * (1 - x) * (x - 0.5))


def _vignette():
    r, c = np.mgrid[0:H, 0:W].astype(float)
    r2 = ((r - 31.0) ** 2 + (c - 38.5) ** 2) / (0.25 * (H * H + W * W))
    return 1 - 0.3 * r2 + 0.05 * r2 * r2


def _frames(t_s, rate=1.2e5, rng=None):
    lin = rate * np.asarray(t_s)[:, None, None, None] * _vignette()[None, :, :, None] * np.ones(3)
    if rng is not None:
        lin = rng.poisson(lin * 4.0) / 4.0
    return np.clip(np.rint(_sensor(lin) + BLACK), 0, 4095).astype(np.uint16)


def test_response_and_vignetting_are_recovered_within_a_few_tenths_of_a_percent():
    rng = np.random.default_rng(0)
    t = 0.05e-3 * 2.0 ** (np.arange(33) / 3)         # the daily plan's 1/3-stop bracket
    dark = np.full((2, H, W, 3), BLACK, np.uint16)
    radio, qc = calibrate_camera_radiometry(dark, _frames(t, rng=rng), t, _frames([12e-3] * 4, rng=rng), 12e-3)
    assert radio.black_level == pytest.approx([BLACK] * 3)
    x = np.linspace(0.02, 0.95, 50) * FULL
    y = _sensor(x)
    back = np.interp(y + BLACK, np.arange(4096), radio.inverse_lut())
    ratio = back / x
    # the fit defines linear counts by the low-signal slope: compare up to one scale;
    # the bracket means average ~800 pixels, so shot noise leaves < 0.1%
    assert np.abs(ratio / np.median(ratio) - 1).max() < 3e-3
    assert radio.usable_max_dn < FULL + BLACK                     # the plateau, not the ADC limit
    assert radio.linearity_error > 0.005                          # the raw camera is not linear
    v = radio.vignetting_map() / _vignette()
    assert np.abs(v / v.mean() - 1).max() < 3e-3
    assert len(qc["response_curve"]["exposure_s"]) == len(t)


def test_a_bracket_that_never_leaves_black_is_refused_with_a_reason():
    t = 1e-6 * np.arange(1, 8)
    dark = np.full((2, H, W, 3), BLACK, np.uint16)
    with pytest.raises(RadiometryError, match="does not span"):
        calibrate_camera_radiometry(dark, _frames(t), t, _frames([12e-3]), 12e-3)
