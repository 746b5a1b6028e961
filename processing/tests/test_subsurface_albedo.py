"""Inversion of Eq. 16 and the Section 5.4 scattering coefficients."""

import numpy as np
import pytest

from skin_model.subsurface import (
    SIGMA_TR_AVG,
    apparent_albedo,
    jensen_diffuse_reflectance,
    scattering_from_albedo,
    sigma_tr,
)


@pytest.mark.parametrize("eta", [1.0, 1.3, 1.38])
def test_round_trip_dense_sweep(eta):
    alpha_prime = np.concatenate(
        [[1e-6, 1e-5, 1e-3], np.linspace(0.001, 0.999, 20001), [1 - 1e-5, 1 - 1e-6]]
    )
    rd = jensen_diffuse_reflectance(alpha_prime, eta)
    back = apparent_albedo(rd, eta)
    np.testing.assert_allclose(back, alpha_prime, rtol=0, atol=1e-9)
    np.testing.assert_allclose(jensen_diffuse_reflectance(back, eta), rd, rtol=1e-9)


def test_shape_edges_and_out_of_range():
    rd = np.array([[0.0, 0.2], [1.0, 0.7]])
    assert apparent_albedo(rd).shape == (2, 2)
    assert apparent_albedo(0.0) == 0.0 and apparent_albedo(1.0) == 1.0
    assert np.all(np.isnan(apparent_albedo([-0.1, 1.1, np.nan])))


def test_scattering_from_albedo_section_5_4():
    alpha_avg = np.array([0.60, 0.42, 0.30])
    sigma_a, sigma_s_prime = scattering_from_albedo(alpha_avg, SIGMA_TR_AVG)
    # The closed forms reproduce the paper's recipe step by step ...
    alpha_prime = apparent_albedo(alpha_avg)
    sigma_t_prime = np.array(SIGMA_TR_AVG) / np.sqrt(3 * (1 - alpha_prime))
    np.testing.assert_allclose(sigma_s_prime, alpha_prime * sigma_t_prime, rtol=1e-12)
    np.testing.assert_allclose(sigma_a, sigma_t_prime - alpha_prime * sigma_t_prime, rtol=1e-9)
    # ... and give back sigma_tr (Eq. 15) and the albedo (Eq. 16).
    np.testing.assert_allclose(sigma_tr(sigma_a, sigma_s_prime), SIGMA_TR_AVG, rtol=1e-12)
    np.testing.assert_allclose(
        jensen_diffuse_reflectance(sigma_s_prime / (sigma_a + sigma_s_prime)), alpha_avg, rtol=1e-12
    )
    assert np.all(sigma_a > 0) and np.all(sigma_s_prime > sigma_a)


def test_white_medium_has_no_absorption():
    sigma_a, sigma_s_prime = scattering_from_albedo(1.0, 0.5)
    assert sigma_a == 0.0 and np.isinf(sigma_s_prime)
