"""Numerical stability at the extremes of every public formula and fit (issue: trade study).

Each case either returns finite values or says why not through a status; none
may give NaN, infinity, or a silently wrong answer.  Where a closed form
exists at the extreme, the value is checked against it.
"""

import numpy as np
import pytest

import skin_model as sm

ETA = 1.38


def _dirs(theta_deg, phi_deg=0.0):
    t, p = np.deg2rad(theta_deg), np.deg2rad(phi_deg)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


N = np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize("theta", [0.0, 45.0, 80.0, 89.0, 89.9, 89.99])
@pytest.mark.parametrize("m", [0.01, 0.05, 0.3, 1.0, 2.0])
def test_torrance_sparrow_is_finite_and_non_negative_at_grazing_angles(theta, m):
    wi, wo = _dirs(theta, 0.0), _dirs(theta, 180.0 - 1e-3)
    for a, b in ((wi, wo), (wi, _dirs(theta, 0.0)), (_dirs(0.0), wo)):
        v = sm.torrance_sparrow(N, a, b, 0.1, m, ETA)
        assert np.all(np.isfinite(v)) and np.all(v >= 0), (theta, m, v)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_lobes_in_float32_match_float64(dtype):
    rng = np.random.default_rng(0)
    wi = _dirs(rng.uniform(0, 89.9, 2000), rng.uniform(0, 360, 2000))
    wo = _dirs(rng.uniform(0, 89.9, 2000), rng.uniform(0, 360, 2000))
    ref = sm.torrance_sparrow(N, wi, wo, 0.1, 0.2, ETA)
    got = sm.torrance_sparrow(N.astype(dtype), wi.astype(dtype), wo.astype(dtype), 0.1, 0.2, ETA)
    assert np.all(np.isfinite(got))
    # float32 carries ~7 digits; the lobe's exp(-tan^2/m^2) amplifies relative error by
    # 2 tan^2 / m^2 near grazing half-vectors, so compare where the lobe is not negligible.
    big = ref > 1e-6 * ref.max()
    np.testing.assert_allclose(got[big], ref[big], rtol=1e-3)


@pytest.mark.parametrize("exponent", [1.0, 100.0, 1000.0, 10_000.0])
def test_blinn_phong_with_huge_exponents_is_finite_and_peaks_where_it_should(exponent):
    wi = _dirs(np.linspace(0, 89.99, 500))
    wo = _dirs(np.linspace(0, 89.99, 500), 180.0)
    v = sm.blinn_phong(N, wi, wo, 0.1, exponent)
    assert np.all(np.isfinite(v)) and np.all(v >= 0)
    # At normal incidence and exit N.H = 1: the lobe's maximum, rho_s (n + 2) / (2 pi) with the
    # normalised Blinn-Phong, or at least the largest value of the sweep.
    assert v[0] == pytest.approx(v.max())


def test_blinn_phong_where_n_dot_h_is_zero_or_negative_is_zero_not_nan():
    wi, wo = _dirs(90.0), _dirs(90.0, 180.0)        # H = N x ... lies in the surface plane
    v = sm.blinn_phong(N, wi, wo, 0.1, 50.0)
    assert np.isfinite(v) and v >= 0


def test_fresnel_at_normal_and_grazing_incidence_has_its_closed_forms():
    r0 = ((ETA - 1) / (ETA + 1)) ** 2
    assert sm.fresnel_reflectance(np.array(1.0), ETA) == pytest.approx(r0, rel=1e-9)
    assert sm.fresnel_reflectance(np.array(1e-9), ETA) == pytest.approx(1.0, abs=1e-6)
    t = sm.fresnel_transmittance(np.array([1.0, 0.5, 1e-9]), ETA)
    assert np.all(np.isfinite(t)) and np.all((t >= 0) & (t <= 1))


@pytest.mark.parametrize("alpha", [1e-12, 1e-6, 0.01, 0.5, 0.99, 1 - 1e-6, 1 - 1e-12, 1.0])
def test_eq16_and_its_inverse_at_albedos_near_zero_and_one(alpha):
    rd = sm.jensen_diffuse_reflectance(np.array(alpha), ETA)
    # A medium that absorbs nothing returns every photon: Rd(1) = 1 exactly (Eq. 16).
    assert np.isfinite(rd) and 0 <= rd <= 1 and (alpha < 1 or rd == pytest.approx(1.0))
    back = sm.apparent_albedo(rd, ETA)
    assert np.isfinite(back)
    # Near 0 and 1 Eq. 16 is flat in alpha' (rd ~ alpha' and dRd/dalpha' -> inf at 1), so the
    # round trip is held in rd, the measured quantity, to a few ulps of it.
    assert sm.jensen_diffuse_reflectance(back, ETA) == pytest.approx(rd, rel=1e-9, abs=1e-15)


def test_scattering_from_albedo_at_the_extremes_is_finite_and_non_negative():
    for a in (1e-9, 0.5, 1 - 1e-9):
        sa, ss = sm.scattering_from_albedo(np.array([a] * 3), np.array(sm.SIGMA_TR_AVG))
        assert np.all(np.isfinite(sa)) and np.all(np.isfinite(ss))
        assert np.all(sa >= 0) and np.all(ss >= 0)


def test_the_dipole_at_r_to_zero_and_sigma_a_to_zero_stays_finite():
    r = np.array([0.0, 1e-9, 1e-3, 1.0, 50.0])
    for sa in (1e-9, 1e-4, 0.03, 5.0):
        v = sm.dipole_rd(r, sa, 1.0, ETA)
        assert np.all(np.isfinite(v)) and np.all(v >= 0), (sa, v)
        assert np.all(np.diff(v[1:]) <= 0)             # a point source's profile falls with r
        w = sm.beam_diffusion_rd(r[1:], sa, 1.0, ETA)
        assert np.all(np.isfinite(w)) and np.all(w >= 0), (sa, w)


@pytest.mark.parametrize("kind", ["zero", "nan", "negative"])
def test_a_profile_fit_declines_a_profile_with_no_positive_reflectance(kind):
    # R(r) of zero, NaN or below zero has no logarithm: not one fiber is usable, so the fit must decline
    # (too few points) with NaN coefficients, never fit the absolute value or return numbers
    r = np.linspace(1, 8, 28)
    refl = {"zero": np.zeros(28), "nan": np.full(28, np.nan), "negative": -np.ones(28)}[kind]
    fit = sm.fit_dipole(r, refl, ETA)
    assert int(fit.status) == int(sm.FitStatus.TOO_FEW_SAMPLES), fit.messages
    for name in ("sigma_a", "sigma_s_prime", "sigma_tr"):
        assert np.isnan(getattr(fit, name)), name


def test_a_profile_fit_of_a_flat_profile_is_not_called_fitted():
    # a dipole's R(r) falls with r at any sigma_a, sigma_s' (a point source's profile): a flat R(r) is
    # no dipole, so the fit may end at a bound or not converge, but may not report success
    fit = sm.fit_dipole(np.linspace(1, 8, 28), np.ones(28), ETA)
    assert int(fit.status) != int(sm.FitStatus.FITTED), fit.messages


def _lumitexel(n_samples, rho_s=0.1, m=0.2, rng=None):
    rng = rng or np.random.default_rng(1)
    wi = _dirs(rng.uniform(0, 75, n_samples), rng.uniform(0, 360, n_samples))
    wo = _dirs(rng.uniform(0, 75, n_samples), rng.uniform(0, 360, n_samples))
    fs = sm.torrance_sparrow(N, wi, wo, rho_s, m, ETA)
    return wi[None], wo[None], fs[None]


@pytest.mark.parametrize("n_samples", [0, 1, 2, 5])
def test_a_lumitexel_with_fewer_samples_than_it_needs_gets_a_status(n_samples):
    wi, wo, fs = _lumitexel(max(n_samples, 1))
    if n_samples == 0:
        fs = np.full_like(fs, np.nan)
    fit = sm.fit_brdf(N[None], wi, wo, fs)
    assert int(fit.status[0]) == int(sm.FitStatus.TOO_FEW_SAMPLES)
    assert not (np.isfinite(fit.rho_s[0]) and int(fit.status[0]) == 0)


@pytest.mark.parametrize("m", [0.02, 1.5])
def test_fits_at_the_ends_of_the_roughness_range_recover_the_lobe(m):
    # noiseless samples of the exact Eq. 12 lobe, m inside the bounds (0.01, 2) but near their ends: the
    # optimum of Eq. 14 is the truth, found to the search's tolerance (xtol 1e-4 in log m, so 1e-4
    # relative in m; rho_s follows it through the closed form), and the fit must say FITTED
    wi, wo, fs = _lumitexel(900, 0.1, m)
    fit = sm.fit_brdf(N[None], wi, wo, fs)
    assert int(fit.status[0]) == int(sm.FitStatus.FITTED)
    np.testing.assert_allclose(fit.m[0], m, rtol=1e-3)
    np.testing.assert_allclose(fit.rho_s[0], 0.1, rtol=1e-3)
    assert fit.rms[0] < 1e-6 * np.sqrt(np.nanmean(fs**2))   # exact model: nothing left unexplained


@pytest.mark.parametrize("kind", ["black", "saturated"])
def test_hdr_merge_of_all_black_or_all_saturated_pixels_says_so(kind):
    level = 64 if kind == "black" else 4095
    frames = np.full((2, 16, 16), level, np.uint16)
    out = sm.merge_hdr(frames, np.array([0.004, 0.024]), 64, 4095)
    if kind == "black":
        # No light: zero radiance (or NaN = no usable exposure), never negative or infinite.
        assert np.all(np.isnan(out) | ((out >= 0) & np.isfinite(out)))
    else:
        # Saturated in every exposure: no usable measurement, which is NaN by contract (a finite value
        # would be a radiance the pixel never measured)
        assert np.all(np.isnan(out))
