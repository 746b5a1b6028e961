"""Refining Eq. 9's albedo with the fitted lobe removes the specular-tail bias."""

import numpy as np

from skin_model import diffuse_albedo, fit_brdf, fresnel_transmittance, torrance_sparrow
from skin_model.albedo_refine import refine_albedo


def _lumitexels(V=300, K=40, alpha=(0.6, 0.45, 0.35), rho_s=0.6, m=0.4, seed=0):
    rng = np.random.default_rng(seed)
    n = np.tile([0.0, 0.0, 1.0], (V, 1))

    def hemi(shape):
        v = rng.normal(size=shape + (3,))
        v[..., 2] = np.abs(v[..., 2]) + 0.3
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    wi, wo = hemi((V, K)), hemi((V, K))
    ft = fresnel_transmittance(wi[..., 2]) * fresnel_transmittance(wo[..., 2])
    spec = torrance_sparrow(n[:, None, :], wi, wo, rho_s, m)
    fr = np.asarray(alpha) / np.pi * ft[..., None] + spec[..., None]
    return n, wi, wo, fr, np.asarray(alpha)


def test_the_lobe_tail_biases_eq9_high_and_the_refinement_removes_it():
    n, wi, wo, fr, alpha = _lumitexels()
    a9 = diffuse_albedo(n, wi, wo, fr, k_discard=1)
    # with m = 0.4 every one of 40 directions carries some specular light
    assert np.all(np.median(a9, axis=0) > alpha * 1.002)
    fs = np.mean(fr - a9[:, None, :] / np.pi * (fresnel_transmittance(wi[..., 2])
                                                 * fresnel_transmittance(wo[..., 2]))[..., None], axis=-1)
    fit = fit_brdf(n, wi, wo, fs)
    refined = refine_albedo(n, wi, wo, fr, a9, fit.rho_s, fit.m, fit.status == 0)
    # noise free, Eq. 9 is ~1.1 % high here; one refinement leaves the error of a lobe fitted
    # to a residual that was itself 1 % off, second order: measured ~0.1 %, bound 0.2 %
    np.testing.assert_allclose(np.median(refined, axis=0), alpha, rtol=2e-3)
    assert np.all(np.abs(np.median(refined, axis=0) / alpha - 1) < 0.2 * (np.median(a9, axis=0) / alpha - 1))


def test_lumitexels_without_a_fitted_lobe_keep_their_eq9_albedo():
    n, wi, wo, fr, alpha = _lumitexels(V=10)
    a9 = diffuse_albedo(n, wi, wo, fr, k_discard=1)
    out = refine_albedo(n, wi, wo, fr, a9, np.zeros(10), np.full(10, 0.3), np.zeros(10, bool))
    np.testing.assert_array_equal(out, a9)
