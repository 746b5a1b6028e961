"""Eq. 14 with a normal per sample (the paper's per-view micro-normals, Weyrich 2006, Sec. 5.3)."""

import numpy as np

from skin_model import FitStatus, fit_brdf, torrance_sparrow
from skin_model.bench.synthetic import make_lumitexels
from skin_model.fit.brdf_fit import to_sample_frames


def _tilted(n, deg, rng):
    t = n + np.radians(deg) * rng.normal(size=n.shape)
    return t / np.linalg.norm(t, axis=-1, keepdims=True)


def test_sample_frames_keep_every_cosine():
    rng = np.random.default_rng(0)
    d = make_lumitexels(10, 50, rng=1, noise_floor=0.0, noise_rel=0.0)
    n_k = _tilted(np.broadcast_to(d.n[:, None], d.wi.shape), 5.0, rng)
    z, wi, wo = to_sample_frames(n_k, d.wi, d.wo)
    ok = np.isfinite(d.wi[..., 0])
    np.testing.assert_allclose(np.sum(wi * z[:, None], -1)[ok], np.sum(d.wi * n_k, -1)[ok], atol=1e-12)
    np.testing.assert_allclose(np.sum(wo * z[:, None], -1)[ok], np.sum(d.wo * n_k, -1)[ok], atol=1e-12)
    np.testing.assert_allclose(np.sum(wi * wo, -1)[ok], np.sum(d.wi * d.wo, -1)[ok], atol=1e-12)


def test_per_view_normals_recover_the_lobe_that_one_normal_cannot():
    rng = np.random.default_rng(5)
    d = make_lumitexels(40, 600, rng=3, noise_floor=0.0, noise_rel=0.0)
    V, K = d.fs.shape
    # four "views", each seeing the surface about its own micro-normal 3 degrees from the mesh's
    views = _tilted(np.repeat(d.n[:, None], 4, axis=1), 3.0, rng)
    n_k = views[:, np.arange(K) * 4 // K]
    fs = torrance_sparrow(n_k, d.wi, d.wo, d.rho_s[:, None], d.shape_param[:, None])      # Eq. 12 per sample
    fs = np.where(np.isfinite(d.fs), fs, np.nan)
    right = fit_brdf(n_k, d.wi, d.wo, fs)
    assert np.all(right.status == FitStatus.FITTED)
    # exact data: the search tolerance (1e-4 in log m) is all that limits recovery
    np.testing.assert_allclose(right.shape_param, d.shape_param, rtol=2e-4)
    np.testing.assert_allclose(right.rho_s, d.rho_s, rtol=2e-4)
    wrong = fit_brdf(d.n, d.wi, d.wo, fs)
    ok = wrong.status == FitStatus.FITTED
    # with the mesh normal the same data give lobes several percent off (what the pass buys)
    assert np.median(np.abs(wrong.rho_s[ok] / d.rho_s[ok] - 1)) > 0.03


def test_a_sample_without_a_normal_is_left_out():
    d = make_lumitexels(5, 300, rng=2, noise_floor=0.0, noise_rel=0.0)
    n_k = np.repeat(d.n[:, None], d.fs.shape[1], axis=1)
    n_k[:, ::2] = np.nan
    fit = fit_brdf(n_k, d.wi, d.wo, d.fs)
    half = fit_brdf(d.n, d.wi[:, 1::2], d.wo[:, 1::2], d.fs[:, 1::2])
    np.testing.assert_array_equal(fit.n_samples, half.n_samples)
    np.testing.assert_allclose(fit.rho_s, half.rho_s, rtol=1e-9)
