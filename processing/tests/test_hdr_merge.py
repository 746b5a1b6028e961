"""Tests of the raw exposure-bracket merge (Weyrich 2006, Sec. 5; Debevec and Malik 1997)."""

import cv2
import numpy as np
import pytest

from skin_model import merge_hdr

BLACK, SAT = 64, 4095  # a 12-bit sensor
TIMES = np.array([0.002, 0.016])


def capture(radiance, times, rng, gain=0.5, read_noise=2.0):
    """Raw 12-bit frames of a linear sensor: Poisson electrons, Gaussian read noise."""
    electrons = rng.poisson(np.multiply.outer(times, radiance) / gain)
    raw = BLACK + gain * electrons + rng.normal(0.0, read_noise, electrons.shape)
    return np.clip(np.round(raw), 0, SAT).astype(np.uint16)


def test_saturated_and_black_everywhere_are_nan():
    frames = np.stack([np.array([[SAT, BLACK], [SAT, 2000]]), np.array([[SAT, BLACK], [SAT, SAT]])])
    out = merge_hdr(frames.astype(np.uint16), TIMES, BLACK, SAT)
    assert out.dtype == np.float32 and out.shape == (2, 2)
    assert np.isnan(out[0, 0]) and np.isnan(out[1, 0])  # saturated in all
    assert np.isnan(out[0, 1])  # black in all: marked, not filled with 0
    assert out[1, 1] == pytest.approx((2000 - BLACK) / TIMES[0])  # only the short one usable


def test_recovers_radiance_within_noise():
    rng = np.random.default_rng(0)
    radiance = np.exp(rng.uniform(np.log(3e3), np.log(1.5e6), (64, 64)))  # counts/s
    out = merge_hdr(capture(radiance, TIMES, rng), TIMES, BLACK, SAT)
    assert np.all(np.isfinite(out))
    # predicted standard deviation of sum(x) / sum(t) over the unsaturated exposures
    usable = np.multiply.outer(TIMES, radiance) < SAT - BLACK - 200
    t_sum = np.where(usable, TIMES[:, None, None], 0).sum(0)
    sigma = np.sqrt(0.5 * radiance * t_sum + usable.sum(0) * (2.0**2 + 1 / 12)) / t_sum
    z = (out - radiance) / sigma
    # z is ~N(0, 1): its mean over 4096 pixels is within 0.1 and its spread near 1
    assert abs(np.mean(z)) < 0.1 and 0.85 < np.std(z) < 1.15


def test_optimal_weights_beat_time_weights_in_the_dark():
    rng = np.random.default_rng(1)
    radiance = np.full((200, 200), 600.0)  # 1.2 counts in the short exposure: read-noise limited
    times = np.array([0.002, 0.004])
    frames = capture(radiance, times, rng, read_noise=4.0)
    plain = merge_hdr(frames, times, BLACK, SAT, min_signal=-np.inf)
    best = merge_hdr(frames, times, BLACK, SAT, min_signal=-np.inf, read_noise=4.0, gain=0.5)
    # t^2 / var weights: variance ratio 0.9 expected here; both unbiased to 2%
    assert np.var(best) < 0.95 * np.var(plain)
    assert np.mean(best) == pytest.approx(600.0, rel=0.02) and np.mean(plain) == pytest.approx(600.0, rel=0.02)


def test_colour_frames_and_per_channel_levels():
    radiance = np.array([[[1e4, 2e4, 4e4]]])
    frames = np.round(np.multiply.outer(TIMES, radiance) + np.array([60, 64, 68])).astype(np.uint16)
    out = merge_hdr(frames, TIMES, np.array([60, 64, 68]), np.array([4095, 4095, 4095]))
    assert out.shape == (1, 1, 3)
    np.testing.assert_allclose(out[0, 0], radiance[0, 0], rtol=2e-4)  # rounding to whole counts


def test_response_curve_for_a_nonlinear_camera():
    codes = np.arange(256)
    lut = 4000.0 * (codes / 255.0) ** 2.2  # linear signal of each 8-bit code
    radiance = np.linspace(2e4, 9e5, 50).reshape(5, 10)
    times = np.array([0.001, 0.004])
    signal = np.multiply.outer(times, radiance)
    frames = np.clip(np.round(255 * (signal / 4000.0) ** (1 / 2.2)), 0, 255).astype(np.uint8)
    out = merge_hdr(frames, times, 0, 255, response=lut)
    # 8-bit quantisation of a gamma curve: ~1.5% relative at mid codes
    np.testing.assert_allclose(out, radiance, rtol=0.03)


def test_agrees_with_opencv_debevec_peer():
    # a case both handle: 8-bit, linear response, noise-free, inside every exposure's range
    rng = np.random.default_rng(2)
    radiance = rng.uniform(2000.0, 6000.0, (32, 32, 3))
    times = np.array([1 / 60, 1 / 30], dtype=np.float32)
    frames = np.round(np.multiply.outer(times, radiance)).astype(np.uint8)
    assert frames.min() >= 30 and frames.max() <= 200
    ours = merge_hdr(frames, times, 0, 255)
    response = np.repeat(np.maximum(np.arange(256, dtype=np.float32), 0.5)[:, None, None], 3, axis=2)
    theirs = cv2.createMergeDebevec().process([f for f in frames], times, response)
    # OpenCV averages log(z / t) with hat weights, ours sums z over t: equal to
    # within the 8-bit rounding (<= 1/60 relative at code 30), here ~0.5%
    np.testing.assert_allclose(theirs, ours, rtol=0.02)
    assert abs(np.median(theirs / ours) - 1) < 0.003


def test_rejects_bad_exposure_lists():
    with pytest.raises(ValueError):
        merge_hdr(np.zeros((2, 4, 4), np.uint16), [0.01], BLACK, SAT)
    with pytest.raises(ValueError):
        merge_hdr(np.zeros((2, 4, 4), np.uint16), [0.01, 0.0], BLACK, SAT)


@pytest.mark.parametrize("case", ["linear", "per_channel", "grey_three_exposures", "response", "min_variance"])
def test_kernel_equals_reference_formula(case):
    """The one-pass numba kernel gives the plain NumPy formulas' result on random brackets.

    Tolerance: the kernel sums in float32, the reference in float64 and rounds
    to float32 at the end; a sum of <= 3 exact integer counts and of <= 3
    times loses at most a few float32 ulps (2^-23 ~ 1.2e-7 each), so 1e-6
    relative is a bound with margin (plus 1e-3 counts/s absolute where
    positive and negative black-subtracted counts cancel to ~0); the NaN
    pattern must be identical.
    """
    from skin_model.hdr.merge import merge_hdr_reference

    rng = np.random.default_rng(7)
    times, black, sat, kw = TIMES, BLACK, SAT, {}
    shape = (2, 37, 53, 3)
    if case == "per_channel":
        black, sat = np.array([60, 64, 70]), np.array([4000, 4095, 3900])
    elif case == "grey_three_exposures":
        times, shape = np.array([0.001, 0.004, 0.02]), (3, 41, 29)
    elif case == "response":
        kw = {"response": np.cumsum(rng.uniform(0.5, 2.0, SAT + 1))}
    elif case == "min_variance":
        kw = {"read_noise": 3.0, "gain": 0.5}
    frames = rng.integers(0, SAT + 1, shape).astype(np.uint16)
    frames[0, :3] = SAT                         # saturated in the short exposure
    frames[:, 3, :5] = BLACK                    # black in all
    ours = merge_hdr(frames, times, black, sat, **kw)
    ref = merge_hdr_reference(frames, times, black, sat, **kw)
    assert ours.dtype == np.float32 and ours.shape == ref.shape
    assert np.array_equal(np.isnan(ours), np.isnan(ref))
    ok = np.isfinite(ref)
    assert ok.mean() > 0.5
    np.testing.assert_allclose(ours[ok], ref[ok], rtol=1e-6, atol=1e-3)


def test_empty_frames_and_bad_per_channel_levels():
    assert merge_hdr(np.zeros((2, 0, 4, 3), np.uint16), TIMES, BLACK, SAT).shape == (0, 4, 3)
    with pytest.raises(ValueError, match="per channel"):
        merge_hdr(np.zeros((2, 4, 4, 3), np.uint16), TIMES, np.array([1, 2]), SAT)
