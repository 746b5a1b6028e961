"""Tests of the stable-minimum diffuse albedo (Weyrich 2006, Sec. 5.2, Eq. 9)."""

import numpy as np
import pytest

from skin_model import diffuse_albedo, fresnel_transmittance, torrance_sparrow
from skin_model.bench.synthetic import make_lumitexels


@pytest.fixture(scope="module")
def lumitexels():
    return make_lumitexels(50, 900, rng=11, noise_floor=0.0, noise_rel=0.0)


def diffuse_part(d, alpha):
    cos_i = np.einsum("vkc,vc->vk", d.wi, d.n)
    cos_o = np.einsum("vkc,vc->vk", d.wo, d.n)
    return alpha / np.pi * fresnel_transmittance(cos_i) * fresnel_transmittance(cos_o)  # Eq. 10


def test_pure_diffuse_gives_alpha_exactly(lumitexels):
    d = lumitexels
    alpha = np.linspace(0.05, 0.95, 50)[:, None]
    np.testing.assert_allclose(diffuse_albedo(d.n, d.wi, d.wo, diffuse_part(d, alpha)), alpha[:, 0], rtol=1e-12)


def test_specular_on_top_is_an_upper_bound_and_rgb_shape(lumitexels):
    d = lumitexels
    alpha = np.array([0.6, 0.4, 0.25])
    spec = torrance_sparrow(d.n[:, None], d.wi, d.wo, 1.0, 0.3)
    fr = np.stack([diffuse_part(d, a) for a in alpha], -1) + spec[..., None]
    out = diffuse_albedo(d.n, d.wi, d.wo, fr)
    assert out.shape == (50, 3)
    # Eq. 9 assumes the lobe vanishes somewhere; a lobe of m = 0.3 leaves a
    # tail of pi fs / (Ft Ft) <= 0.015 at the least specular samples here,
    # so alpha comes out high by at most that, never low.
    excess = out - alpha
    assert np.all(excess >= 0) and np.all(excess < 0.015) and np.median(excess) < 0.002


def test_noise_bias_of_the_minimum_is_as_documented():
    d = make_lumitexels(200, 900, rng=12, noise_floor=0.0, noise_rel=0.0)
    rng = np.random.default_rng(13)
    s = 0.02  # relative noise of each sample
    fr = diffuse_part(d, 0.5) * (1 + s * rng.standard_normal(d.fs.shape))
    # ~700 usable samples: the 6th smallest of 700 normal draws is 2.4 sigma
    # low (module docstring); +-0.4 is the spread of that median over 200 lumitexels
    z_plain = np.median(diffuse_albedo(d.n, d.wi, d.wo, fr, grazing_penalty=0.0) / 0.5 - 1) / s
    assert -2.8 < z_plain < -2.0
    # the default grazing penalty also re-ranks noisy samples: ~1.4 sigma low
    z = np.median(diffuse_albedo(d.n, d.wi, d.wo, fr) / 0.5 - 1) / s
    assert -1.8 < z < -1.0


def test_k_smallest_outliers_are_discarded(lumitexels):
    d = lumitexels
    fr = diffuse_part(d, 0.5)
    cos_i = np.einsum("vkc,vc->vk", d.wi, d.n)
    cos_o = np.einsum("vkc,vc->vk", d.wo, d.n)
    usable = np.isfinite(fr) & (np.minimum(cos_i, cos_o) > np.cos(np.radians(80)))
    for v in range(len(fr)):  # five dark outliers (motion, misregistration) per lumitexel
        fr[v, np.flatnonzero(usable[v])[:5]] *= 0.1
    np.testing.assert_allclose(diffuse_albedo(d.n, d.wi, d.wo, fr, k_discard=5), 0.5, rtol=1e-12)
    assert np.all(diffuse_albedo(d.n, d.wi, d.wo, fr, k_discard=4) < 0.06)


def test_grazing_samples_are_penalised():
    n = np.array([[0.0, 0.0, 1.0]])
    theta = np.radians([0, 10, 20, 30, 75])
    dirs = np.stack([np.sin(theta), 0 * theta, np.cos(theta)], -1)[None]
    ft = fresnel_transmittance(dirs[0, :, 2]) ** 2
    fr = (0.5 / np.pi * ft)[None].copy()
    fr[0, -1] *= 0.9  # the 75-degree sample reads 10% low
    assert diffuse_albedo(n, dirs, dirs, fr, k_discard=0)[0] == pytest.approx(0.5)  # penalty 1.29 > 1/0.9
    assert diffuse_albedo(n, dirs, dirs, fr, k_discard=0, grazing_penalty=0)[0] == pytest.approx(0.45)


def test_missing_grazing_and_too_few_samples(lumitexels):
    d = lumitexels
    fr = diffuse_part(d, 0.3)
    fr[0, :] = np.nan
    fr[1, 6:] = np.nan  # 6 samples, k_discard = 5: one left
    fr[2, 3:] = np.nan  # 3 samples: too few
    cos_i = np.einsum("vkc,vc->vk", d.wi, d.n)
    fr[3, cos_i[3] < np.cos(np.radians(80))] = 0.0  # zeros beyond 80 degrees are not used
    out = diffuse_albedo(d.n, d.wi, d.wo, fr)
    assert np.isnan(out[0]) and np.isnan(out[2])
    assert out[1] == pytest.approx(0.3) and out[3] == pytest.approx(0.3)
