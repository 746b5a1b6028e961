"""The per-lumitexel kernels on the ragged layout (only the samples that exist) against plain references.

The references are the dense NumPy formulas the product used before the
ragged layout (``reference_dense.py`` beside this file: every slot of a
(V, K) lumitexel, filled or not) and, for Eq. 10, the formula written out
with NumPy.  Random lumitexels have holes (missing samples), and the edge
cases are a lumitexel with no sample and one with a single sample.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from skin_model import fit_brdf, fresnel_transmittance, torrance_sparrow
from skin_model.albedo import diffuse_albedo_ragged
from skin_model.albedo_refine import refine_albedo_ragged
from skin_model.bench.synthetic import make_lumitexels
from skin_model.fit import FitStatus, fit_brdf_ragged
from skin_model.normals.micro import micro_normals_ragged
from skin_model.normals.photometric import photometric_normals_ragged
from skin_model.pipeline.chunks import ragged_from_dense
from skin_model.pipeline.stages import specular_grey
from skin_model.ragged import dense_to_ragged

_spec = importlib.util.spec_from_file_location("reference_dense", Path(__file__).with_name("reference_dense.py"))
reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference)


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@pytest.fixture(scope="module")
def lumitexels():
    """60 lumitexels of 300 slots, diffuse + TS, 3 channels, ~40 % holes; lumitexel 0 empty, 1 one sample."""
    rng = np.random.default_rng(3)
    d = make_lumitexels(60, 300, rng=rng)
    alpha = rng.uniform(0.3, 0.7, (60, 3))
    ci = np.einsum("vkc,vc->vk", d.wi, d.n)
    co = np.einsum("vkc,vc->vk", d.wo, d.n)
    ft = fresnel_transmittance(ci) * fresnel_transmittance(co)
    spec = torrance_sparrow(d.n[:, None], d.wi, d.wo, 0.4, 0.35)
    fr = alpha[:, None] / np.pi * ft[..., None] + spec[..., None]
    fr = fr * (1 + 0.02 * rng.standard_normal(fr.shape))
    fr[rng.random(fr.shape[:2]) < 0.4] = np.nan
    fr[0] = np.nan
    fr[1, 1:] = np.nan
    fr[1, 0] = 0.1
    fr[2, 5, 1] = np.nan                      # one channel missing from an existing sample
    return d.n, d.wi, d.wo, fr, alpha


def test_ragged_packing_keeps_exactly_the_finite_samples(lumitexels):
    n, wi, wo, fr, _ = lumitexels
    off, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr)
    have = np.any(np.isfinite(fr), -1)
    assert off[0] == 0 and np.array_equal(np.diff(off), have.sum(1)) and off[1] == 0 and off[2] == 1
    np.testing.assert_array_equal(wi_s, wi[have])
    np.testing.assert_array_equal(n_s, np.repeat(n, have.sum(1), 0))
    off2, slot, fr2 = ragged_from_dense(fr)     # the store's packing: all channels finite
    assert len(fr2) == np.all(np.isfinite(fr), -1).sum() and np.all(np.isfinite(fr2))


@pytest.mark.parametrize("k_discard,penalty", [(0, 0.1), (3, 0.1), (7, 0.0)])
def test_albedo_kernel_equals_dense_reference(lumitexels, k_discard, penalty):
    n, wi, wo, fr, _ = lumitexels
    ref = reference.diffuse_albedo_dense(n, wi, wo, fr, k_discard=k_discard, grazing_penalty=penalty)
    off, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr)
    ours = diffuse_albedo_ragged(off, n_s, wi_s, wo_s, fr_s, k_discard=k_discard, grazing_penalty=penalty)
    # the same sample is selected, so the values are the same floating-point ratio: exact
    # up to the order of operations of the Fresnel product (a few ulps; 1e-12 relative)
    assert np.array_equal(np.isnan(ours), np.isnan(ref))
    assert np.isnan(ours[0]).all()                                # no sample
    assert np.isnan(ours[1]).all() == (k_discard > 0)             # one sample: enough only for k = 0
    np.testing.assert_allclose(ours, ref, rtol=1e-12)


def test_albedo_on_no_lumitexels_at_all():
    out = diffuse_albedo_ragged(np.zeros(1, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                                np.zeros((0, 3)))
    assert out.shape == (0, 3)


def test_refine_kernel_equals_dense_reference(lumitexels):
    n, wi, wo, fr, alpha = lumitexels
    fitted = np.ones(len(n), bool)
    fitted[7] = False
    rho, m = np.full(len(n), 0.4), np.full(len(n), 0.35)
    a9 = alpha * 1.01
    a9[3] = np.nan
    ref = reference.refine_albedo_dense(n, wi, wo, fr, a9, rho, m, fitted)
    off, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr)
    ours = refine_albedo_ragged(off, n_s, wi_s, wo_s, fr_s, a9, rho, m, fitted)
    # medians of the same voters' values: equal to rounding (1e-12 relative)
    np.testing.assert_allclose(ours, ref, rtol=1e-12)
    np.testing.assert_array_equal(ours[7], a9[7])                 # not fitted: kept
    assert np.all(np.abs(ours[10:] / alpha[10:] - 1) < 0.03)      # and it recovers the truth (2 % noise)


def test_specular_residual_is_eq10_grey(lumitexels):
    n, wi, wo, fr, alpha = lumitexels
    off, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr)
    ours = specular_grey(off, n_s, wi_s, wo_s, fr_s, alpha)
    vid = np.repeat(np.arange(len(n)), np.diff(off))
    ft = fresnel_transmittance(np.sum(n_s * wi_s, -1)) * fresnel_transmittance(np.sum(n_s * wo_s, -1))
    ref = np.mean(fr_s - alpha[vid] / np.pi * ft[:, None], axis=-1)          # Weyrich 2006, Eq. 10
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-15)             # same formula, rounding only


def test_fit_kernel_with_per_sample_normals_recovers_the_lobe():
    """Micro-normals: each sample has its own normal; noiseless samples of that geometry give the lobe back."""
    rng = np.random.default_rng(5)
    d = make_lumitexels(40, 400, rng=rng, noise_floor=0.0, noise_rel=0.0)
    have = np.isfinite(d.fs)
    off = np.concatenate([[0], np.cumsum(have.sum(1))])
    wi, wo = d.wi[have], d.wo[have]
    tilt = unit(np.repeat(d.n, have.sum(1), 0) + np.radians(2.0) * rng.normal(size=(len(wi), 3)))
    vid = np.repeat(np.arange(40), have.sum(1))
    fs = torrance_sparrow(tilt, wi, wo, d.rho_s[vid], d.shape_param[vid])
    fit = fit_brdf_ragged(off, tilt, wi, wo, fs)
    ok = fit.status == FitStatus.FITTED
    assert ok.mean() > 0.9
    # noiseless, exact model: the optimum is the truth to the search tolerance (xtol 1e-4 in log m)
    np.testing.assert_allclose(fit.m[ok], d.shape_param[ok], rtol=1e-3)
    np.testing.assert_allclose(fit.rho_s[ok], d.rho_s[ok], rtol=1e-3)
    per_vertex = fit_brdf_ragged(off, np.repeat(d.n, have.sum(1), 0), wi, wo, fs)
    assert np.median(np.abs(per_vertex.m[ok] / d.shape_param[ok] - 1)) > 1e-2   # the mesh normal misfits


def test_fit_kernel_equals_dense_fit_and_handles_empty_and_single(lumitexels):
    n, wi, wo, fr, alpha = lumitexels
    off, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr)
    fs = specular_grey(off, n_s, wi_s, wo_s, fr_s, alpha)
    fit = fit_brdf_ragged(off, n_s, wi_s, wo_s, fs, min_samples=1)
    dense_fs = np.full(fr.shape[:2], np.nan)
    dense_fs[np.any(np.isfinite(fr), -1)] = fs
    dense = fit_brdf(n, wi, wo, dense_fs, min_samples=1)
    for name in ("rho_s", "m", "rms", "status", "n_samples"):
        np.testing.assert_array_equal(getattr(fit, name), getattr(dense, name), err_msg=name)
    assert fit.status[0] == FitStatus.TOO_FEW_SAMPLES and fit.n_samples[0] == 0
    assert fit.n_samples[1] <= 1


def test_photometric_and_micro_kernels_on_ragged_cameras():
    """Two cameras; vertex 0 has no sample, vertex 1 one sample, vertex 2 a Lambertian lumitexel."""
    rng = np.random.default_rng(1)
    n = np.array([[0, 0, 1.0]] * 3)
    lights = unit(rng.normal(size=(40, 3)) * [1, 1, 0.3] + [0, 0, 1])
    wo_cam = unit(np.array([[0.2, 0, 1.0], [-0.3, 0.1, 1.0]]))
    true_n = unit(np.array([0.1, -0.05, 1.0]))
    wi = np.concatenate([lights[:1], lights, lights])
    cam = np.concatenate([[1], np.zeros(40, int), np.ones(40, int)])
    wo = wo_cam[cam]
    ft = fresnel_transmittance(wi @ true_n) * fresnel_transmittance(wo @ true_n)
    fr = 0.5 / np.pi * ft * np.clip(wi @ true_n, 0, None) / np.clip(wi @ n[0], 1e-9, None)   # Eq. 8, mesh normal
    off = np.array([0, 0, 1, 81])
    ps = photometric_normals_ragged(off, cam, 2, n, wi, wo, fr[:, None].repeat(3, 1), n_outer=3)
    assert np.isnan(ps.normals[:2]).all()                         # no sample, one sample: no normal
    assert np.isnan(ps.view[0]).all() and np.allclose(ps.view[1, 1], wo_cam[1]) and np.isnan(ps.view[1, 0]).all()
    # noiseless Lambertian with Ft retaken at the estimate: within 0.5 degrees after 3 rounds
    ang = np.degrees(np.arccos(np.clip(ps.normals[2] @ true_n, -1, 1)))
    assert np.all(ang < 0.5)
    micro, hit = micro_normals_ragged(off, cam, 2, wi, wo, fr, n, max_deg=35.0)
    assert np.isnan(micro[0]).all() and np.isnan(micro[1, 0]).all() and np.isfinite(micro[1, 1]).all()
    k = 41 + np.argmax(fr[41:81])
    np.testing.assert_allclose(micro[2, 1], unit(wi[k] + wo[k])) if hit[2, 1] else None
    np.testing.assert_allclose(np.linalg.norm(micro[2], axis=-1), 1.0)


def test_a_pass_shared_geometry_gives_each_kernel_its_own_result_to_the_bit():
    """Eq. 9, Eq. 10, the refinement and the lobe terms read the pass's SampleGeometry with the arithmetic
    they used to do themselves: the same arrays, bit for bit, as computing it inside each call."""
    from skin_model.albedo_refine import refine_albedo_ragged
    from skin_model.fit.brdf_fit import lobe_terms
    from skin_model.pipeline.stages import specular_grey
    from skin_model.sample_geometry import sample_geometry

    rng = np.random.default_rng(11)
    counts = rng.integers(0, 60, 40)
    off = np.concatenate([[0], np.cumsum(counts)])
    S = int(off[-1])
    n = np.repeat(unit(rng.normal(size=(40, 3)) + [0, 0, 2]), counts, axis=0)
    wi, wo = unit(rng.normal(size=(S, 3)) + [0, 0, 0.7]), unit(rng.normal(size=(S, 3)) + [0, 0, 0.7])
    fr = rng.uniform(0.05, 0.4, (S, 3))
    fr[rng.random(S) < 0.05] = np.nan
    geo = sample_geometry(n, wi, wo, 1.38)
    a1 = diffuse_albedo_ragged(off, n, wi, wo, fr, eta=1.38, k_discard=2)
    a2 = diffuse_albedo_ragged(off, None, None, None, fr, eta=1.38, k_discard=2, geometry=geo)
    np.testing.assert_array_equal(a1, a2)
    f1 = specular_grey(off, n, wi, wo, fr, np.nan_to_num(a1), 1.38)
    np.testing.assert_array_equal(f1, specular_grey(off, None, None, None, fr, np.nan_to_num(a1), 1.38, geometry=geo))
    t1 = lobe_terms(n, wi, wo, "torrance_sparrow", 1.38)
    t2 = lobe_terms(None, None, None, "torrance_sparrow", 1.38, geometry=geo)
    for x, y in zip(t1[3:], t2[3:]):
        np.testing.assert_array_equal(x, y)
    rho, m, fitted = rng.uniform(0.1, 1, 40), rng.uniform(0.2, 0.6, 40), rng.random(40) > 0.2
    r1 = refine_albedo_ragged(off, n, wi, wo, fr, a1, rho, m, fitted, 1.38)
    np.testing.assert_array_equal(r1, refine_albedo_ragged(off, None, None, None, fr, a1, rho, m, fitted, 1.38,
                                                           geometry=geo))
    with pytest.raises(ValueError, match="eta"):
        diffuse_albedo_ragged(off, None, None, None, fr, eta=1.4, geometry=geo)
