"""Invariant tests of the Fresnel terms and the specular lobes (Weyrich 2006, Eqs. 11-13)."""

import numpy as np
import pytest
from scipy.integrate import quad

from skin_model import blinn_phong, fresnel_reflectance, fresnel_transmittance, torrance_sparrow
from skin_model.brdf import beckmann_d, fresnel_reflectance_polarised

ETA = 1.38
Z = np.array([0.0, 0.0, 1.0])


def direction(theta, phi=0.0):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                     np.cos(theta) * np.ones_like(phi)], axis=-1)


def random_hemisphere(rng, count):
    v = rng.standard_normal((count, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v


# --- Fresnel -----------------------------------------------------------------

def test_fresnel_normal_incidence_closed_form():
    assert fresnel_reflectance(1.0, ETA) == pytest.approx(((ETA - 1) / (ETA + 1)) ** 2, rel=1e-14)
    assert fresnel_reflectance(0.0, ETA) == pytest.approx(1.0, abs=1e-14)


def test_fresnel_brewster_angle_zeroes_p_component():
    theta_b = np.arctan(ETA)
    r_s, r_p = fresnel_reflectance_polarised(np.cos(theta_b), ETA)
    assert r_p == pytest.approx(0.0, abs=1e-15)
    assert r_s > 0.05


def test_fresnel_matches_snell_form():
    # independent textbook form with the refraction angle from Snell's law
    theta_i = np.linspace(0.01, 1.5, 50)
    theta_t = np.arcsin(np.sin(theta_i) / ETA)
    r_s = (np.sin(theta_i - theta_t) / np.sin(theta_i + theta_t)) ** 2
    r_p = (np.tan(theta_i - theta_t) / np.tan(theta_i + theta_t)) ** 2
    np.testing.assert_allclose(fresnel_reflectance(np.cos(theta_i), ETA), 0.5 * (r_s + r_p), rtol=1e-12)
    np.testing.assert_allclose(fresnel_transmittance(np.cos(theta_i), ETA), 1 - 0.5 * (r_s + r_p), rtol=1e-12)


def test_fresnel_float32_and_out_of_range_inputs():
    r = fresnel_reflectance(np.array([-0.5, 0.0, 0.5, 1.0, 1.5], dtype=np.float32))
    assert r.dtype == np.float64 and np.all(np.isfinite(r))
    assert r[0] == r[1] == pytest.approx(1.0) and r[-1] == r[-2]


# --- Torrance-Sparrow ----------------------------------------------------------

def test_torrance_sparrow_reciprocity():
    rng = np.random.default_rng(0)
    wi, wo = random_hemisphere(rng, 500), random_hemisphere(rng, 500)
    m = rng.uniform(0.01, 2.0, 500)
    a = torrance_sparrow(Z, wi, wo, 0.7, m)
    np.testing.assert_allclose(a, torrance_sparrow(Z, wo, wi, 0.7, m), rtol=1e-12, atol=0)


@pytest.mark.parametrize("m", [0.05, 0.3, 1.0, 2.0])
def test_beckmann_d_over_pi_is_normalised(m):
    # int D/pi cos(delta) d omega_H = 1: the 1/pi of Eq. 12 normalises Eq. 13's D
    def f(delta):
        return beckmann_d(np.cos(delta), m) / np.pi * np.cos(delta) * np.sin(delta) * 2 * np.pi
    total, _ = quad(f, 0.0, np.pi / 2, points=[min(m, 1.0)], limit=200)
    assert total == pytest.approx(1.0, rel=1e-6)


def _directional_albedo(theta_i, m, n_theta=400, n_phi=800):
    theta = (np.arange(n_theta) + 0.5) * (np.pi / 2) / n_theta
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    wo = direction(th, ph)
    fs = torrance_sparrow(Z, direction(theta_i), wo, 1.0, m)
    d_omega = np.sin(th) * (np.pi / 2 / n_theta) * (2 * np.pi / n_phi)
    return float(np.sum(fs * np.cos(th) * d_omega))


@pytest.mark.parametrize("theta_i", [0.0, 0.6, 1.2, 1.45])
@pytest.mark.parametrize("m", [0.1, 0.4, 1.0])
def test_torrance_sparrow_white_furnace_bound(theta_i, m):
    # Eq. 12 lacks Cook-Torrance's 1/4 (absorbed in rho_s) and Fr <= 1, G <= 1:
    # a lobe with rho_s = 1 reflects at most 4 (1% margin for the quadrature).
    assert _directional_albedo(theta_i, m) <= 4.0 * 1.01


def test_torrance_sparrow_normal_incidence_energy_is_4_fr():
    # narrow lobe at normal incidence: G ~ 1 and Fr ~ Fr(1), so the directional
    # albedo is 4 rho_s Fr(1) to within the lobe's spread of omega_o.H (2%).
    assert _directional_albedo(0.0, 0.1) / (4 * fresnel_reflectance(1.0)) == pytest.approx(1.0, rel=0.02)


def test_torrance_sparrow_finite_at_extremes():
    eps = np.array([1e-300, 1e-12, 1e-6, 0.0, -1e-17])
    grazing = np.stack([np.sqrt(1 - eps**2), np.zeros_like(eps), eps], -1)
    opposite = grazing * np.array([-1, 1, 1])
    for m in (0.01, 2.0):
        for wi, wo in ((grazing, opposite), (grazing, grazing), (grazing, np.broadcast_to(Z, grazing.shape))):
            v = torrance_sparrow(Z, wi, wo, 1.0, m)
            assert np.all(np.isfinite(v)) and np.all(v >= 0)
    assert torrance_sparrow(Z, Z, Z, 1.0, 0.01) == pytest.approx(1e4 / np.pi * fresnel_reflectance(1.0))
    below = np.array([0.0, 0.6, -0.8])
    assert torrance_sparrow(Z, below, Z, 1.0, 0.3) == 0.0
    assert torrance_sparrow(Z, Z, below, 1.0, 0.3) == 0.0
    assert torrance_sparrow(Z, direction(0.5), -direction(0.5), 1.0, 0.3) == 0.0


def test_torrance_sparrow_float32_and_broadcasting():
    rng = np.random.default_rng(1)
    wi = random_hemisphere(rng, 12).reshape(3, 4, 3)
    wo = random_hemisphere(rng, 4)
    out = torrance_sparrow(Z.astype(np.float32), wi.astype(np.float32), wo.astype(np.float32),
                           np.float32(0.5), np.array([[0.2], [0.3], [0.4]], dtype=np.float32))
    assert out.shape == (3, 4) and out.dtype == np.float64
    # same values as float64 evaluation of the float32-rounded inputs
    f32 = [a.astype(np.float32).astype(np.float64) for a in (wi[1], wo)]
    np.testing.assert_allclose(out[1], torrance_sparrow(Z, *f32, 0.5, np.float32(0.3)), rtol=1e-12)


# --- Blinn-Phong -----------------------------------------------------------------

def test_blinn_phong_reciprocity():
    rng = np.random.default_rng(2)
    wi, wo = random_hemisphere(rng, 500), random_hemisphere(rng, 500)
    e = np.exp(rng.uniform(0, np.log(1e4), 500))
    np.testing.assert_allclose(blinn_phong(Z, wi, wo, 0.3, e), blinn_phong(Z, wo, wi, 0.3, e), rtol=1e-12)


@pytest.mark.parametrize("exponent", [1.0, 10.0, 300.0, 10_000.0])
def test_blinn_phong_lobe_integrates_to_one(exponent):
    # Eq. 11: "the cosine lobe always integrates to one" over half-way vectors.
    # With wi = wo = h the half-way vector is h, so the function gives the lobe.
    def f(delta):
        h = direction(delta)
        return blinn_phong(Z, h, h, 1.0, exponent) * np.cos(delta) * np.sin(delta) * 2 * np.pi
    peak = 1.0 / np.sqrt(exponent)
    total, _ = quad(f, 0.0, np.pi / 2, points=[peak], limit=200)
    assert total == pytest.approx(1.0, rel=1e-6)


def test_blinn_phong_finite_at_extremes():
    eps = np.array([1e-300, 1e-12, 0.0])
    grazing = np.stack([np.sqrt(1 - eps**2), np.zeros_like(eps), eps], -1)
    for e in (1.0, 10_000.0):
        v = blinn_phong(Z, grazing, grazing * np.array([-1, 1, 1]), 1.0, e)
        assert np.all(np.isfinite(v)) and np.all(v >= 0)
    assert blinn_phong(Z, Z, Z, 1.0, 10_000.0) == pytest.approx(10_002 / (2 * np.pi))
    assert blinn_phong(Z, direction(0.3), Z, 1.0, 10_000.0) < 1e-30
    assert blinn_phong(Z, np.array([0.0, 0.6, -0.8]), Z, 1.0, 10.0) == 0.0
    assert blinn_phong(Z, Z.astype(np.float32), Z, 1.0, 10.0).dtype == np.float64
