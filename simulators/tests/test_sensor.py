"""The sensor model: response, vignetting, Bayer, noise, saturation, and its exported truth."""

import json

import numpy as np
import pytest

from dome_sim.rig import CameraSpec
from dome_sim.sensor import (SensorModel, bracket_exposures_s, demosaic_bilinear, flat_field_bracket,
                             mosaic)

CAM = CameraSpec("c", 3, (0.0, 0.0, 1000.0), (0.0, 0.0, 0.0), 400.0, 64, 48, gain=1.0e5)


def sensor(**flags):
    return SensorModel.from_camera(CAM, seed=9, **flags)


def test_response_is_monotone_slightly_nonlinear_and_fixes_the_ends():
    s = sensor()
    x = np.linspace(0, s.full_well_counts, 2001)
    y = s.response(x)
    assert np.all(np.diff(y) > 0)
    assert y[0] == 0.0 and y[-1] == pytest.approx(s.full_well_counts)
    dev = np.max(np.abs(y - x)) / s.full_well_counts
    assert 0.001 < dev < 0.05
    inv = s.inverse_response_lut()
    dn = np.arange(s.black_level, s.black_level + 3000)
    np.testing.assert_allclose(s.response(inv[dn]), dn - s.black_level, atol=1e-3)


def test_noise_free_flat_field_is_gain_times_exposure_times_vignetting():
    s = sensor(noise=False, bayer=False, nonlinear=False)
    L = np.array([1e-3, 2e-3, 3e-3])
    raw = s.expose(np.broadcast_to(L, (48, 64, 3)), 0.01)
    expect = (s.crosstalk @ L) * s.gain * 0.01 * s.vignetting_map()[..., None] + s.black_level \
        + s.dark_counts_per_s * 0.01
    np.testing.assert_allclose(raw, expect, atol=0.51)              # integer ADC rounding
    v = s.vignetting_map()
    assert v[0, 0] < 0.85 * v[24, 32]                               # corners darker


def test_shot_and_read_noise_have_the_model_variance():
    s = sensor(bayer=False, vignetting=False, nonlinear=False)
    rng = np.random.default_rng(0)
    level = 1000.0
    raw = s.expose(np.full((48, 64, 3), level / (s.gain * 0.01)), 0.01, rng).astype(float)
    # crosstalk rows sum to 1, so each channel sees ``level`` counts
    var = raw.var()
    expect = (level + s.dark_counts_per_s * 0.01) / s.electrons_per_count + s.read_noise_counts**2 + 1 / 12
    assert var == pytest.approx(expect, rel=0.08)                   # 9216 samples: sd of var ~1.5%
    assert raw.mean() == pytest.approx(level + s.black_level, abs=1.0)


def test_bayer_mosaic_is_rggb_and_demosaic_recovers_a_flat_colour():
    img = np.zeros((6, 8, 3))
    img[...] = [10.0, 20.0, 30.0]
    raw = mosaic(img)
    assert raw[0, 0] == 10 and raw[0, 1] == 20 and raw[1, 0] == 20 and raw[1, 1] == 30
    np.testing.assert_allclose(demosaic_bilinear(raw), img, atol=1e-9)
    out = sensor(noise=False, vignetting=False, nonlinear=False, demosaic=True).expose(
        np.broadcast_to([1e-3, 2e-3, 3e-3], (48, 64, 3)), 0.01)
    assert out.shape == (48, 64, 3) and out.dtype == np.uint16


def test_saturation_plateaus_at_the_full_well_and_never_exceeds_12_bits():
    s = sensor()
    raw = s.expose(np.full((48, 64, 3), 1.0), 1.0, np.random.default_rng(1))
    assert raw.dtype == np.uint16 and raw.shape == (48, 64)
    assert raw.max() <= 4095
    assert np.median(raw) == pytest.approx(s.full_well_counts + s.black_level, abs=6)


def test_noise_needs_an_rng():
    with pytest.raises(ValueError, match="pass an rng"):
        sensor().expose(np.zeros((48, 64, 3)), 0.01)


def test_flat_field_bracket_for_the_response_calibration():
    s = sensor(bayer=False)
    t = bracket_exposures_s(0.001, 8)
    np.testing.assert_allclose(t[1:] / t[:-1], 2 ** (2 / 3))
    frames = flat_field_bracket(s, (0.02, 0.02, 0.02), t, np.random.default_rng(2))
    assert frames.shape == (8, 48, 64, 3)
    means = frames.reshape(8, -1).mean(axis=1)
    assert np.all(np.diff(means) > 0) or means[-1] >= 0.99 * (s.full_well_counts + s.black_level)


def test_truth_export(tmp_path):
    s = sensor()
    s.save_truth(tmp_path / "cam03")
    meta = json.loads((tmp_path / "cam03.json").read_text())
    maps = np.load(tmp_path / "cam03.npz")
    assert meta["bayer"] == "RGGB" and meta["saturation"] == 4095
    assert maps["response_lut"].shape == (4096,) and maps["vignetting_map"].shape == (48, 64)
    np.testing.assert_allclose(maps["crosstalk"].sum(axis=1), 1.0)


@pytest.mark.parametrize("shape", [(6, 8), (7, 9), (48, 64), (1, 5)])
def test_the_compiled_demosaic_is_the_scipy_bilinear_demosaic(shape):
    """The kernel of ``sensor_kernels`` against the NumPy/SciPy reference, odd sizes and borders too."""
    from dome_sim.sensor_kernels import demosaic_rggb
    raw = np.random.default_rng(3).integers(0, 4096, shape).astype(np.uint16)
    expect = np.clip(np.rint(demosaic_bilinear(raw)), 0, 4095).astype(np.uint16)
    np.testing.assert_array_equal(demosaic_rggb(raw, 4095.0), expect)


def test_the_noise_free_chain_is_the_documented_formula():
    """Dark current, full well, response, black level and ADC rounding, pixel by pixel."""
    s = sensor(bayer=False, vignetting=False, noise=False)
    sig = np.linspace(-50.0, 1.3 * s.full_well_counts, 48 * 64 * 3).reshape(48, 64, 3)
    raw = s.expose_signal(sig, 0.01)
    lin = np.clip(sig + s.dark_counts_per_s * 0.01, 0, s.full_well_counts)
    expect = np.clip(np.rint(s.response(lin) + s.black_level), 0, s.saturation)
    np.testing.assert_array_equal(raw, expect)


@pytest.mark.parametrize("level", [5.0, 200.0, 250.0, 2000.0])
def test_shot_noise_has_poisson_mean_and_variance_either_side_of_the_gaussian_switch(level):
    """Below GAUSSIAN_SHOT_E / e_per_count = 250 counts the draw is Poisson, above a rounded Gaussian;
    both must give mean = level and variance = level / e_per_count (+ read noise and ADC)."""
    s = sensor(bayer=False, vignetting=False, nonlinear=False)
    rng = np.random.default_rng(5)
    sig = np.full((200, 200, 3), level)
    raw = np.concatenate([s.expose_signal(sig, 0.0, rng).astype(float).ravel() for _ in range(2)])
    var = (level / s.electrons_per_count + s.read_noise_counts**2 + 1 / 12)
    # 240,000 samples: the sample mean's sd is sqrt(var / n) < 0.06 counts, the variance's ~0.3 %
    assert raw.mean() - s.black_level == pytest.approx(level, abs=0.1)
    assert raw.var() == pytest.approx(var, rel=0.03)
