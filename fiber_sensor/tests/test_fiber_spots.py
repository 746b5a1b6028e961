"""Spot finding under placement error, and spot sums against the truth."""

import numpy as np
import pytest

from fiber_sensor import capture_darks, merge_brackets, measure_spots, run_brackets


@pytest.mark.parametrize("shift", [(0.0, 0.0), (2.6, -3.4), (-1.2, 4.7)])
def test_spots_found_under_bundle_shift_and_jitter(make_head, shift):
    sim, cal = make_head(spot_shift_px=shift, spot_jitter_px=0.3, rng=5)
    br = run_brackets(sim.camera, sim.head)
    dk = capture_darks(sim.camera, sim.head, br.exposures_s)
    hdr = merge_brackets(br.frames, br.exposures_s, dk.frames, cal.camera)
    spots = measure_spots(hdr, cal)
    truth = sim.truth()
    np.testing.assert_allclose(spots.shift_px, shift, atol=0.5)
    err = np.hypot(*(spots.rc_px - truth.spot_rc_px).T)
    # Bright spots are centroided to ~0.05 px; dim ones keep the global
    # shift, off by their own jitter (0.3 px rms, < 1.2 px at 4 sigma).
    assert np.all(err[spots.refined] < 0.15) and spots.refined.sum() >= 20
    assert np.all(err < 1.2)
    # Aperture sums against the noiseless truth, where the spot is bright.
    expect = truth.response_counts_per_s * cal.core_area_mm2 * truth.profile.reflectance_mm2
    good = spots.flux_counts_per_s / spots.flux_std_counts_per_s > 100
    ratio = spots.flux_counts_per_s[good] / expect[good]
    assert good.sum() > 50 and abs(np.median(ratio) - 1) < 0.02
