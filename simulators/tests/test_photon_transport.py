"""Invariant tests of the Monte Carlo photon transport."""

import numpy as np
import pytest

from dome_sim.photon import kernel, simulate_pencil_beam


def chandrasekhar_h1(omega, n=128):
    """H(mu = 1) of isotropic scattering, from the iteration
    1/H(mu) = sqrt(1 - omega) + omega/2 int_0^1 mu' H(mu') / (mu + mu') dmu'
    (Chandrasekhar 1960, Radiative Transfer, Ch. V), with Gauss-Legendre nodes."""
    x, w = np.polynomial.legendre.leggauss(n)
    mu, w = 0.5 * (x + 1), 0.5 * w
    h = np.ones(n)
    for _ in range(1000):
        h_new = 1 / (np.sqrt(1 - omega) + 0.5 * omega * (w * mu * h / (mu[:, None] + mu)).sum(1))
        if np.max(np.abs(h_new - h)) < 1e-15:
            break
        h = h_new
    # Self-check: the zeroth moment identity omega/2 int H = 1 - sqrt(1 - omega).
    assert 0.5 * omega * np.sum(w * h) == pytest.approx(1 - np.sqrt(1 - omega), rel=1e-12)
    return 1 / (np.sqrt(1 - omega) + 0.5 * omega * np.sum(w * mu * h / (1 + mu)))


@pytest.mark.parametrize("omega", [0.5, 0.9, 0.99])
def test_total_reflectance_matches_h_function(omega, tmp_path):
    # Plane albedo of an isotropic half-space under a normal beam, matched
    # boundary: R = 1 - sqrt(1 - omega) H(1) (van de Hulst 1980, Chandrasekhar 1960).
    exact = 1 - np.sqrt(1 - omega) * chandrasekhar_h1(omega)
    p = simulate_pencil_beam(
        1 - omega, omega, eta=1.0, n_photons=200_000, rng=3, cache_dir=tmp_path
    )
    assert p.specular == 0.0
    # 4 standard errors (batch means): fails by chance once in ~16000 runs.
    assert abs(p.diffuse - exact) < 4 * p.diffuse_std
    assert p.diffuse_std / p.diffuse < 0.01


@pytest.mark.parametrize("g, eta", [(0.0, 1.38), (0.8, 1.38), (0.0, 1.0)])
def test_energy_conservation(g, eta, tmp_path):
    p = simulate_pencil_beam(0.2, 2.0 / (1 - g), g=g, eta=eta, n_photons=20_000, cache_dir=tmp_path)
    # Implicit capture conserves weight exactly; only Russian roulette
    # trades weight at random, with zero mean.
    assert p.energy_balance == pytest.approx(1.0, abs=5e-3)
    assert p.energy_balance - p.roulette_net == pytest.approx(1.0, abs=1e-9)
    assert p.specular == pytest.approx(((eta - 1) / (eta + 1)) ** 2)
    # The profile integrates to the tallied diffuse reflectance (minus far exits).
    area = np.pi * np.diff(p.r_edges_mm**2)
    assert np.sum(p.reflectance_mm2 * area) <= p.diffuse + 1e-12


def test_profile_scales_with_mean_free_path(tmp_path):
    # Scaling every coefficient by k shrinks every path by 1/k; with the same
    # random numbers the walk is the same, so R_k(r / k) = k^2 R(r) exactly.
    k = 2.5
    a = simulate_pencil_beam(0.1, 1.5, g=0.5, n_photons=20_000, r_max_mm=10.0, n_bins=50,
                             rng=11, cache_dir=tmp_path)
    b = simulate_pencil_beam(0.1 * k, 1.5 * k, g=0.5, n_photons=20_000, r_max_mm=10.0 / k,
                             n_bins=50, rng=11, cache_dir=tmp_path)
    np.testing.assert_allclose(b.rd_mm2, k * k * a.rd_mm2, rtol=1e-9, atol=0)
    assert b.diffuse == pytest.approx(a.diffuse, rel=1e-12)


def test_seed_determinism_and_cache(tmp_path):
    kw = dict(sigma_a=0.1, sigma_s=1.0, n_photons=5_000, cache_dir=tmp_path)
    a = simulate_pencil_beam(rng=5, **kw)
    assert a.seconds > 0 and len(list(tmp_path.glob("*.npz"))) == 1
    b = simulate_pencil_beam(rng=5, **kw)
    assert b.seconds == 0.0  # read back from the cache
    np.testing.assert_array_equal(a.rd_mm2, b.rd_mm2)
    c = simulate_pencil_beam(rng=5, use_cache=False, **kw)
    np.testing.assert_array_equal(a.rd_mm2, c.rd_mm2)
    d = simulate_pencil_beam(rng=6, **kw)
    assert not np.array_equal(a.rd_mm2, d.rd_mm2)
    with pytest.raises(ValueError, match="medium out of range"):
        simulate_pencil_beam(-1.0, 1.0, use_cache=False)


@pytest.mark.parametrize("g", [0.0, 0.5, 0.9, -0.3])
def test_henyey_greenstein_sampling_moments(g):
    xi = (np.arange(200_000) + 0.5) / 200_000
    mu = np.array([kernel._sample_hg(g, x) for x in xi])
    # HG: <mu> = g and <P2(mu)> = g^2, i.e. <mu^2> = (1 + 2 g^2) / 3.
    assert mu.mean() == pytest.approx(g, abs=1e-4)
    assert (mu**2).mean() == pytest.approx((1 + 2 * g * g) / 3, abs=1e-4)


def test_kernel_fresnel_matches_closed_forms():
    eta = 1.38
    assert kernel.fresnel_exit(1.0, eta) == pytest.approx(((eta - 1) / (eta + 1)) ** 2)
    assert kernel.fresnel_exit(0.5, eta) == 1.0  # beyond the critical angle
    assert kernel.fresnel_exit(0.3, 1.0) == pytest.approx(0.0, abs=1e-15)
