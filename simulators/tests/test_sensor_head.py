"""The simulated sensor head: layout file, MC profiles, camera noise, pressure."""

import numpy as np
import pytest

from dome_sim.photon import simulate_pencil_beam
from dome_sim.sensor_head import (
    TABLE1,
    FiberLayout,
    SensorHeadSim,
    default_layout,
    draw_site_media,
    fiber_averaged_profile,
    nominal_media,
)
from dome_sim.sensor_head.media import SKIN_G, SkinMedia
from dome_sim.sensor_head.profile_table import UNIT_BINS, UNIT_R_MAX, reduced_albedo, unit_profile


def test_layout_is_a_realistic_line_and_its_file_is_read_by_fiber_sensor(tmp_path):
    lay = default_layout()
    r = np.asarray(lay.radius_mm)
    assert lay.n_fibers == 28 and r[0] == 0.5 and r[-1] == 10.0
    assert np.all(np.diff(np.diff(r)) > 0)  # spacing grows with radius
    with pytest.raises(ValueError):
        FiberLayout(radius_mm=tuple(np.linspace(0.5, 1.0, 28)))  # fibers would overlap
    fs = pytest.importorskip("fiber_sensor")
    sim = SensorHeadSim(noiseless=True)
    sim.write_calibration(tmp_path / "fiber.json")
    cal = fs.read_fiber_calibration(tmp_path / "fiber.json")
    np.testing.assert_array_equal(cal.radius_mm, r)
    np.testing.assert_array_equal(cal.spot_rc_px, lay.spot_rc_px)
    assert cal.response_counts_per_s.shape == (28, 3) and cal.camera.saturation_counts == 4095


def test_skin_scatters_forward_by_default():
    # Skin's anisotropy is 0.8-0.9 (Nickell 2000); at g = 0 the diffusion models look too good.
    assert SKIN_G == 0.9
    assert nominal_media().g == SKIN_G and SkinMedia(np.ones(3), np.ones(3)).g == SKIN_G
    assert draw_site_media(np.random.default_rng(0), "cheek").g == SKIN_G
    assert SensorHeadSim(noiseless=True).media.g == SKIN_G


def test_core_average_matches_the_raw_monte_carlo_bins():
    media = nominal_media()
    r = np.array([1.0, 2.0, 4.0])
    prof = fiber_averaged_profile(media, r, 0.1)
    for c in range(3):
        st_p = media.sigma_a[c] + media.sigma_s_prime[c]
        p = unit_profile(reduced_albedo(media.sigma_a[c], media.sigma_s_prime[c]), media.g, media.eta,
                         300_000)
        for i, r0 in enumerate(r):
            near = np.abs(p.r - r0 * st_p) < 0.1 * st_p
            raw = p.rd[near].mean()
            raw_rel_se = np.sqrt(np.sum(p.rd_std[near] ** 2)) / near.sum() / raw
            # Smoothed disk average against the mean of the bins within 0.1 mm: the
            # difference is those bins' MC noise (4 standard errors) and the curvature
            # the disk average sees and the bin mean does not (< 1% at 1-4 mm).
            assert prof.rd_mm2[i, c] == pytest.approx(st_p**2 * raw, rel=0.01 + 4 * raw_rel_se)
    np.testing.assert_allclose(prof.reflectance_mm2 / prof.rd_mm2, 1 - ((0.38 / 2.38) ** 2))


def test_the_tabulated_skin_is_the_monte_carlo(tmp_path):
    # The committed table against a fresh, independent run (other seed, fewer photons)
    # of the cheapest channel (blue, ~700 events per photon at g = 0.9): exitance in
    # bands of 1-2, 2-4 and 4-8 transport mean free paths agrees within 4 combined
    # standard errors (batch means; a real difference of 1% would show at 20 k photons).
    media = nominal_media()
    a = reduced_albedo(media.sigma_a[2], media.sigma_s_prime[2])
    tab = unit_profile(a, media.g, media.eta, 300_000)
    assert tab.n_photons == 300_000  # served by the table, not traced here
    fresh = simulate_pencil_beam(1.0 - a, a / (1.0 - media.g), g=media.g, eta=media.eta,
                                 n_photons=20_000, rng=7, r_max_mm=UNIT_R_MAX, n_bins=UNIT_BINS,
                                 cache_dir=tmp_path)
    area = np.diff(np.pi * fresh.r_edges_mm**2)
    for lo, hi in ((1, 2), (2, 4), (4, 8)):
        band = (tab.r >= lo) & (tab.r < hi)
        t, f = (np.sum(x[band] * area[band]) for x in (tab.rd, fresh.rd_mm2))
        se = np.hypot(np.sqrt(np.sum((tab.rd_std[band] * area[band]) ** 2)),
                      np.sqrt(np.sum((fresh.rd_std_mm2[band] * area[band]) ** 2)))
        assert abs(t - f) < 4 * se, (lo, hi, t, f, se)


def test_sites_at_one_albedo_share_one_monte_carlo_run():
    # Every sigma_tr at one albedo is a scaling of one unit-scale run: two sites'
    # fiber profiles come from the same table entry, scaled exactly.
    rng = np.random.default_rng(1)
    m1, m2 = draw_site_media(rng, "cheek"), draw_site_media(rng, "neck")
    for c in range(3):
        assert reduced_albedo(m1.sigma_a[c], m1.sigma_s_prime[c]) == \
            reduced_albedo(m2.sigma_a[c], m2.sigma_s_prime[c])
    k = (m2.sigma_a + m2.sigma_s_prime) / (m1.sigma_a + m1.sigma_s_prime)
    r = np.array([1.0, 2.0, 5.0])
    p1 = fiber_averaged_profile(m1, r, 0.1)
    for c in range(3):
        p2 = fiber_averaged_profile(SkinMedia(m2.sigma_a[c:c + 1], m2.sigma_s_prime[c:c + 1]),
                                    r / k[c], 0.1 / k[c])
        np.testing.assert_allclose(p2.rd_mm2[:, 0], k[c] ** 2 * p1.rd_mm2[:, c], rtol=1e-6)


def test_pressure_scaling_is_exact_similarity():
    # Coefficients times k: R_k(r) = k^2 R(k r), so the core average at r under
    # compression k equals k^2 times the uncompressed one at k r (core k a).
    media, r = nominal_media(), np.array([1.0, 3.0])
    a = fiber_averaged_profile(media, r, 0.1, k_density=1.05)
    b = fiber_averaged_profile(media, r * 1.05, 0.105)
    np.testing.assert_allclose(a.rd_mm2, 1.05**2 * b.rd_mm2, rtol=1e-12)


def test_camera_dark_current_saturation_and_noise():
    sim = SensorHeadSim(rng=0)
    cold = sim.camera.capture(10.0, 15.0).astype(float)
    warm = sim.camera.capture(10.0, 27.0).astype(float)
    p = sim.sensor
    # Dark current doubles every 6 degC: 2^2 = 4 times more at +12 degC.
    d_cold = (cold.mean() - p.black_level_counts) * p.e_per_count
    d_warm = (warm.mean() - p.black_level_counts) * p.e_per_count
    assert d_warm / d_cold == pytest.approx(4.0, rel=0.05)
    assert cold.std() == pytest.approx(np.sqrt(p.read_noise_counts**2 + d_cold / p.e_per_count**2),
                                       rel=0.1)
    sim.head.source_on()
    lit = sim.camera.capture(30.0, 20.0)
    assert lit.dtype == np.uint16 and lit.max() == 4095  # the near fibers saturate
    assert sim.state.clock_s == pytest.approx(10.0 + 10.0 + 30.0 + 3 * 0.05)


def test_table1_draws_have_the_papers_moments():
    rng = np.random.default_rng(0)
    st = np.array([draw_site_media(rng, "cheek").sigma_tr for _ in range(4000)])
    mean, var = (np.asarray(v) for v in TABLE1["cheek"])
    np.testing.assert_allclose(st.mean(0), mean, rtol=0.03)
    np.testing.assert_allclose(st.var(0), var, rtol=0.15)


def test_truth_exposes_media_layout_and_throughput():
    sim = SensorHeadSim(rng=3, radius_error_mm=0.01, spot_shift_px=(1.0, 2.0))
    t = sim.truth()
    np.testing.assert_allclose(t.media.sigma_tr, [0.5508, 0.9791, 1.5497], rtol=1e-9)
    assert t.throughput.shape == (28,) and 0.6 < t.throughput.min() < t.throughput.max() < 1.6
    assert np.abs(t.radius_true_mm - np.asarray(t.layout.radius_mm)).max() < 0.05
    np.testing.assert_allclose(t.spot_rc_px - t.layout.spot_rc_px, [[1.0, 2.0]] * 28)
