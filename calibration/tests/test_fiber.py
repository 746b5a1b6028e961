"""Fiber calibration on synthetic data: dark model, throughput, radii, phantom check, fiber.json."""

import numpy as np
import pytest

from dome_calibration.fiber import (FiberCalibration, fiber_radii, fit_dark, phantom_check, read_fiber_json,
                                    spot_fluxes, throughput, write_fiber_json)


def test_dark_offset_rate_and_doubling_are_recovered():
    t = np.tile([0.5, 2.0, 8.0], 3)
    T = np.repeat([15.0, 25.0, 35.0], 3)
    truth = 64.0 + 1.25 * 2.0 ** ((T - 25.0) / 6.5) * t
    m = fit_dark(truth + np.random.default_rng(0).normal(0, 0.01, t.size), t, T)
    assert m.offset_dn == pytest.approx(64.0, abs=0.05)
    assert m.rate_ref_dn_per_s == pytest.approx(1.25, rel=0.01)
    assert m.doubling_c == pytest.approx(6.5, rel=0.01)
    with pytest.raises(ValueError, match="two or more temperatures"):
        fit_dark(truth[:3], t[:3], T[:3])


def _spots(rc, flux, shape=(32, 200), sigma=1.2):
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    img = np.zeros(shape + (flux.shape[1],))
    for (r0, c0), f in zip(rc, flux):
        g = np.exp(-((rr - r0) ** 2 + (cc - c0) ** 2) / (2 * sigma**2)) / (2 * np.pi * sigma**2)
        img += g[..., None] * f
    return img


def test_throughput_radii_and_phantom_check_from_references():
    rng = np.random.default_rng(2)
    n = 14
    nominal = 0.5 + 0.4 * np.arange(n) + 0.02 * np.arange(n) ** 2
    true_r = nominal + rng.normal(0, 0.03, n)
    thr = np.exp(rng.normal(0, 0.1, (n, 1))) * np.ones((1, 3))
    rc = np.column_stack([np.full(n, 15.6), 10.0 + 13.0 * np.arange(n)])
    profile = lambda r: 0.01 * np.exp(-np.array([0.3, 0.5, 0.7]) * np.asarray(r)[:, None]) / np.asarray(r)[:, None]
    check = lambda r: 0.01 * np.exp(-np.array([0.25, 0.4, 0.6]) * np.asarray(r)[:, None]) / np.asarray(r)[:, None]
    flat_img = _spots(rc + 0.3, 1e4 * thr)
    got_rc, flat = spot_fluxes(flat_img, rc, 0.0)
    assert np.abs(got_rc - (rc + 0.3)).max() < 0.1         # centroid of a well-sampled Gaussian
    np.testing.assert_allclose(throughput(flat), thr / np.median(thr, axis=0), rtol=0.02)
    _, ph = spot_fluxes(_spots(rc + 0.3, 1e6 * thr * profile(true_r)), got_rc, 0.0)
    radii = fiber_radii(ph, flat, profile, nominal)
    # noiseless, so only the global-scale convention (median shift zero) separates radii from truth;
    # a scale error moves each radius by -dln(k) / (dln R / dr), and dlnR/dr = -(s + 1/r) varies
    # along the line, so the convention leaves ~10 um of spread on 30 um placement errors
    shift = np.median(true_r - nominal)
    assert np.abs(radii - (true_r - shift)).max() < 1e-2
    assert np.abs(radii - true_r).max() < np.abs(nominal - true_r).max()
    _, chk = spot_fluxes(_spots(rc + 0.3, 1e6 * thr * check(true_r)), got_rc, 0.0)
    rel = phantom_check(chk, flat, radii, check)
    assert np.nanmax(np.abs(rel)) < 0.02


def test_fiber_json_round_trip(tmp_path):
    m = fit_dark(np.array([64.0, 66.0, 64.0, 68.0]), np.array([1.0, 2.0, 1.0, 2.0]), np.array([20.0, 20.0, 30.0, 30.0]))
    c = FiberCalibration(m, np.zeros((2, 2)), np.ones((2, 3)), np.array([0.5, 0.7]), 0.01)
    write_fiber_json(tmp_path / "fiber.json", c)
    back = read_fiber_json(tmp_path / "fiber.json")
    assert back.dark.doubling_c == pytest.approx(m.doubling_c)
    np.testing.assert_allclose(back.radius_mm, [0.5, 0.7])
