"""Simulate-fit-recover round trips of the profile fits."""

import numpy as np
import pytest
from scipy.integrate import quad

from skin_model.subsurface import beam_diffusion_rd, dipole_rd, fit_dipole, fit_profile, sigma_tr

# 28 fibers as on the sensor head, 0.5 to 10 mm from the source fiber.
R_MM = np.linspace(0.5, 10.0, 28)
SIGMA_A = np.array([0.034, 0.113, 0.270])  # skin at sigma_tr_avg, alpha_avg = 0.6/0.42/0.3
SIGMA_S_PRIME = np.array([2.93, 2.71, 2.69])
MODELS = {"dipole": dipole_rd, "pbd": beam_diffusion_rd}


@pytest.mark.parametrize("model", sorted(MODELS))
def test_exact_recovery_on_model_data(model):
    rd = MODELS[model](R_MM[:, None], SIGMA_A, SIGMA_S_PRIME)
    fit = fit_profile(R_MM, rd, model=model)
    assert fit and fit.sigma_a.shape == (3,) and fit.excluded.shape == (28, 3)
    np.testing.assert_allclose(fit.sigma_a, SIGMA_A, rtol=1e-6)
    np.testing.assert_allclose(fit.sigma_s_prime, SIGMA_S_PRIME, rtol=1e-6)
    np.testing.assert_allclose(fit.sigma_tr, sigma_tr(SIGMA_A, SIGMA_S_PRIME), rtol=1e-6)
    assert np.all(fit.rms < 1e-8)


def test_single_channel_shapes_and_exclusion():
    r = np.linspace(0.1, 8.0, 28)
    rd = dipole_rd(r, 0.2, 0.8)  # 1 / sigma_t' = 1 mm: fibers inside it are left out
    fit = fit_dipole(r, rd)
    assert fit.sigma_a.shape == () and fit.excluded.shape == (28,)
    np.testing.assert_array_equal(fit.excluded, r < 1.0 - 1e-9)
    assert fit.r_min_mm == pytest.approx(1.0, rel=1e-6)
    fixed = fit_dipole(r, rd, r_min_mm=2.0)
    np.testing.assert_array_equal(fixed.excluded, r < 2.0)


def test_noisy_recovery_sigma_tr_robust_components_not():
    rng = np.random.default_rng(7)
    rd = dipole_rd(R_MM[:, None], SIGMA_A, SIGMA_S_PRIME)
    noisy = rd * np.exp(rng.normal(0.0, 0.05, rd.shape))  # 5% multiplicative noise
    fit = fit_dipole(R_MM, noisy, sigma=0.05 * noisy)
    true_tr = sigma_tr(SIGMA_A, SIGMA_S_PRIME)
    # The fit's own error bar is right (|z| < 4 at 3 channels) and small:
    # 28 fibers at 5% pin the decay rate to ~1%, so 3% is a generous bound.
    assert np.all(np.abs(fit.sigma_tr - true_tr) < 4 * fit.sigma_tr_std)
    np.testing.assert_allclose(fit.sigma_tr, true_tr, rtol=0.03)
    # sigma_a and sigma_s' trade against each other along the sigma_tr
    # valley: strongly anti-correlated and several times less certain.
    assert np.all(fit.corr_sigma_a_sigma_s_prime < -0.8)
    assert np.all(fit.sigma_a_std / fit.sigma_a > 2 * fit.sigma_tr_std / fit.sigma_tr)


def test_outlier_fiber_is_tolerated():
    rd = dipole_rd(R_MM, SIGMA_A[1], SIGMA_S_PRIME[1])
    rd[10] *= 5.0  # a fiber with a speck of dust on it
    fit = fit_dipole(R_MM, rd, sigma=0.02 * rd)
    assert fit.sigma_tr == pytest.approx(sigma_tr(SIGMA_A[1], SIGMA_S_PRIME[1]), rel=0.01)


def test_bad_channel_is_declined_not_raised():
    rd = dipole_rd(R_MM[:, None], SIGMA_A, SIGMA_S_PRIME)
    rd[3:, 1] = np.nan  # a channel with only three readings
    fit = fit_dipole(R_MM, rd)
    assert not fit
    assert list(fit.status) == [0, 1, 0] and np.isnan(fit.sigma_tr[1])
    assert "fewer than" in fit.messages[1]
    with pytest.raises(ValueError):
        fit_profile(R_MM, rd, model="gaussians")


@pytest.mark.parametrize("r", [0.1, 0.5, 2.0, 6.0])
def test_beam_diffusion_quadrature(r):
    # The 64-point Gauss-Legendre depth integral against adaptive quadrature
    # of the same integrand (in the depth variable u = 1 - exp(-sigma_t' t)).
    sigma_a, sigma_s_prime = 0.113, 2.71
    from skin_model.subsurface import beam_diffusion as bd

    def integrand(u):
        bd_u, bd_w = bd._U, bd._W
        bd._U, bd._W = np.array([u]), np.array([1.0])
        try:
            return float(bd._multiple_scattering(np.float64(r), sigma_a, sigma_s_prime, 1.38))
        finally:
            bd._U, bd._W = bd_u, bd_w

    ref, _ = quad(integrand, 0.0, 1.0, limit=200, epsrel=1e-10, points=[1e-4, 1e-2])
    assert beam_diffusion_rd(r, sigma_a, sigma_s_prime) == pytest.approx(ref, rel=1e-3)
