"""The steerable pyramid and the histogram tools of face editing, against closed forms."""

import numpy as np
import pytest

from skin_model.edit import steerable_pyramid as sp
from skin_model.edit.histograms import histogram, interpolate, match, wasserstein


def test_the_paper_pyramid_has_thirty_bands_and_inverts_to_rounding():
    img = np.random.default_rng(1).standard_normal((256, 256)).astype(np.float32)
    pyr = sp.build(img, n_levels=7, n_orientations=4)
    bands = pyr.all_bands()
    assert len(bands) == 30 == sp.band_count(7, 4)          # Weyrich 2006, Sec. 8: 30 filters
    assert pyr.lowpass.shape == (2, 2)
    # float32 FFTs: rounding of ~1e-6 of the signal per transform, a few dozen transforms.
    assert np.abs(sp.reconstruct(pyr) - img).max() < 1e-4
    # Tight frame (the squared masks sum to one): Parseval holds to float32 rounding.
    energy = sum(float((b.astype(np.float64) ** 2).sum()) for b in bands)
    assert energy == pytest.approx(float((img.astype(np.float64) ** 2).sum()), rel=1e-5)


def test_the_angular_masks_square_to_one_for_any_orientation_count():
    theta = np.random.default_rng(2).uniform(-np.pi, np.pi, 1000)
    for k in (2, 3, 4, 6):
        a = sp.angular_gain(k)
        total = sum((a * np.abs(np.cos(theta - np.pi * i / k)) ** (k - 1)) ** 2 for i in range(k))
        np.testing.assert_allclose(total, 1.0, atol=1e-12)


def test_an_oriented_wave_lands_in_its_level_and_orientation_by_the_closed_form():
    # A horizontal wave at pi/8 rad/px sits at the centre of level 2's radial passband;
    # the angular masks give alpha^2 cos^6 of the angle to each orientation: 0.8 at 0 deg,
    # 0.1 at +-45 deg, 0 at 90 deg (alpha^2 = 0.8 for four orientations).
    n = 256
    x = np.arange(n)
    img = np.tile(np.cos(np.pi / 8 * x), (n, 1)).astype(np.float32)
    pyr = sp.build(img, n_levels=5, n_orientations=4)
    total = float((img.astype(np.float64) ** 2).sum())
    share = [float((b.astype(np.float64) ** 2).sum()) / total for b in pyr.bands[2]]
    np.testing.assert_allclose(share, [0.8, 0.1, 0.0, 0.1], atol=0.01)


def test_a_size_that_does_not_halve_is_refused_with_the_size_to_pad_to():
    with pytest.raises(ValueError, match="pad it to"):
        sp.build(np.zeros((100, 128), np.float32), n_levels=7)


def test_matching_gives_the_target_distribution_and_keeps_ranks():
    rng = np.random.default_rng(3)
    src = rng.standard_normal(200_000)
    target = histogram(rng.uniform(2.0, 5.0, 200_000))
    out = match(src, target)
    # 256 bins over a range of 3: quantiles within a bin width (0.012) plus sampling noise.
    np.testing.assert_allclose(np.quantile(out, [0.1, 0.5, 0.9]), [2.3, 3.5, 4.7], atol=0.02)
    assert np.all(np.diff(out[np.argsort(src)]) >= 0)        # monotone: ranks kept


def test_interpolation_is_displacement_interpolation_of_the_quantiles():
    # For Gaussians the inverse CDFs interpolate linearly, so halfway between N(0, 1) and
    # N(4, 2^2) lies N(2, 1.5^2) (Matusik 2005, Sec. 4).
    rng = np.random.default_rng(4)
    src = rng.standard_normal(400_000)
    tgt = histogram(4.0 + 2.0 * rng.standard_normal(400_000))
    half = interpolate(src, tgt, 0.5)
    # Sampling error of the mean and sd at 4e5 samples is ~0.003; bins of 256 over ~18 sd.
    assert half.mean() == pytest.approx(2.0, abs=0.01)
    assert half.std() == pytest.approx(1.5, abs=0.01)
    np.testing.assert_array_equal(interpolate(src, tgt, 0.0), src.astype(np.float32))


def test_non_finite_and_unmasked_values_pass_through():
    v = np.array([np.nan, 1.0, 2.0, 3.0, np.inf, 4.0], np.float32)
    mask = np.array([True, True, True, False, True, True])
    out = match(v, histogram(np.array([10.0, 20.0])), mask=mask)
    assert np.isnan(out[0]) and np.isinf(out[4]) and out[3] == 3.0
    assert np.all((out[[1, 2, 5]] >= 10.0) & (out[[1, 2, 5]] <= 20.0))
    with pytest.raises(ValueError, match="no finite value"):
        histogram(np.array([np.nan, np.nan]))


def test_wasserstein_of_two_shifted_distributions_is_the_shift():
    rng = np.random.default_rng(5)
    a = rng.standard_normal(100_000)
    # Bin discretisation of 256 bins over ~9 sd: ~0.01.
    assert wasserstein(histogram(a), histogram(a + 0.7)) == pytest.approx(0.7, abs=0.02)
