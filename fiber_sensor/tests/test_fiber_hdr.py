"""Bracket merge: exact on noiseless data, flags on saturated and black pixels."""

import numpy as np
import pytest

from fiber_sensor.calibration import CameraNoise
from fiber_sensor.hdr import BLACK, SATURATED, merge_brackets

CAM = CameraNoise(black_level_counts=64.0, saturation_counts=4095.0, e_per_count=4.0,
                  read_noise_counts=2.0, bit_depth=12)


def _frames(rate, exposures, dark_rate=0.0):
    """Noiseless integer frames: raw = black + dark t + rate t, clipped to 12 bit."""
    t = np.asarray(exposures)[:, None, None, None]
    dark = CAM.black_level_counts + dark_rate * t * np.ones_like(rate)[None]
    raw = np.clip(dark + rate[None] * t, 0, CAM.saturation_counts)
    return raw.astype(np.uint16), dark


def test_noiseless_merge_is_exact_with_dark_subtraction():
    # Rates in counts/ms, exposures in powers of 2 ms: every count is an integer.
    exposures = 1e-3 * 2.0 ** np.arange(8)
    rate = np.array([1.0, 3.0, 17.0, 250.0, 1000.0, 3000.0]).reshape(2, 3, 1) * 1e3
    rate = np.repeat(rate, 2, axis=-1)
    frames, dark = _frames(rate, exposures, dark_rate=1000.0)
    hdr = merge_brackets(frames, exposures, dark, CAM)
    np.testing.assert_allclose(hdr.rate_counts_per_s, rate, rtol=1e-12)
    assert not hdr.flags.any()
    # The brightest pixel is used only below saturation.
    assert hdr.n_used[1, 2, 0] < exposures.size and hdr.n_used[0, 0, 0] == exposures.size
    assert np.all(np.isfinite(hdr.var_counts2_per_s2)) and np.all(hdr.var_counts2_per_s2 > 0)


def test_saturated_everywhere_is_nan_and_black_is_flagged():
    exposures = 1e-3 * 2.0 ** np.arange(4)
    rate = np.array([[5e9, 0.0, 100e3]]).reshape(1, 3, 1)
    frames, dark = _frames(rate, exposures)
    hdr = merge_brackets(frames, exposures, dark, CAM)
    assert np.isnan(hdr.rate_counts_per_s[0, 0, 0]) and hdr.flags[0, 0, 0] & SATURATED
    assert hdr.longest_unsaturated[0, 0, 0] == -1
    assert hdr.flags[0, 1, 0] & BLACK and hdr.rate_counts_per_s[0, 1, 0] == 0.0
    assert hdr.flags[0, 2, 0] == 0
    nan_black = merge_brackets(frames, exposures, dark, CAM, nan_black=True)
    assert np.isnan(nan_black.rate_counts_per_s[0, 1, 0])


def test_noise_aware_merge_is_unbiased_and_its_variance_is_right():
    rng = np.random.default_rng(0)
    exposures = 1e-3 * 2.0 ** (2 * np.arange(10) / 3)
    rate = np.full((40, 40, 1), 2e4)  # counts/s: black-dominated in short, saturated in none
    t = exposures[:, None, None, None]
    dark_e = 5.0 * t * 4.0
    e = rng.poisson(rate[None] * t * CAM.e_per_count + dark_e)
    raw = np.rint(e / 4.0 + 64 + rng.normal(0, 2.0, e.shape))
    dark = np.rint(rng.poisson(dark_e * np.ones_like(e)) / 4.0 + 64 + rng.normal(0, 2.0, e.shape))
    hdr = merge_brackets(raw.astype(np.uint16), exposures, dark, CAM)
    est = hdr.rate_counts_per_s
    assert abs(est.mean() / 2e4 - 1) < 5 * est.std() / 2e4 / 40  # unbiased to 5 standard errors
    assert 0.8 < est.var() / hdr.var_counts2_per_s2.mean() < 1.25


def test_shape_errors():
    with pytest.raises(ValueError):
        merge_brackets(np.zeros((2, 3, 3, 1)), [1.0], np.zeros((2, 3, 3, 1)), CAM)


def test_agrees_with_skin_model_merge_hdr_on_noiseless_frames():
    merge_hdr = pytest.importorskip("skin_model").merge_hdr
    exposures = 1e-3 * 2.0 ** np.arange(6)
    rate = np.repeat(np.array([2.0, 40.0, 900.0]).reshape(1, 3, 1) * 1e3, 3, axis=-1)
    frames, dark = _frames(rate, exposures)
    ours = merge_brackets(frames, exposures, dark, CAM).rate_counts_per_s
    theirs = merge_hdr(frames, exposures, CAM.black_level_counts, CAM.saturation_counts)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)
