"""Simulate-fit-recover tests of the Eq. 14 specular fit (Weyrich 2006, Sec. 5.3)."""

import numpy as np
import pytest
from scipy.optimize import minimize

from skin_model import FitStatus, blinn_phong, fit_brdf, fit_brdf_uniform, torrance_sparrow
from skin_model.bench.synthetic import make_lumitexels

COS80 = np.cos(np.radians(80.0))


def eq14(n, wi, wo, fs, model_values):
    """Eq. 14 evaluated directly with the public model, for one lumitexel."""
    cos_i, cos_o = wi @ n, wo @ n
    w = np.isfinite(fs) & (cos_i >= COS80) & (cos_o >= COS80)
    r = (fs - model_values) * cos_i
    return np.sqrt(np.sum(r[w] ** 2) / np.sum(w))


@pytest.fixture(scope="module")
def noiseless_ts():
    return make_lumitexels(40, 600, rng=3, noise_floor=0.0, noise_rel=0.0)


@pytest.mark.parametrize("model", ["torrance_sparrow", "blinn_phong"])
def test_noiseless_round_trip(model):
    d = make_lumitexels(40, 600, rng=3, model=model, noise_floor=0.0, noise_rel=0.0)
    fit = fit_brdf(d.n, d.wi, d.wo, d.fs, model=model)
    assert np.all(fit.status == FitStatus.FITTED)
    # exact data: only the search tolerance (xtol = 1e-4 in log) limits recovery
    np.testing.assert_allclose(fit.shape_param, d.shape_param, rtol=1e-4)
    np.testing.assert_allclose(fit.rho_s, d.rho_s, rtol=1e-4)
    assert np.all(fit.rms < 1e-8 * np.nanmax(np.abs(d.fs)))


@pytest.mark.parametrize("model", ["torrance_sparrow", "blinn_phong"])
def test_noisy_round_trip(model):
    d = make_lumitexels(300, 900, rng=4, model=model, noise_floor=0.01, noise_rel=0.1)
    fit = fit_brdf(d.n, d.wi, d.wo, d.fs, model=model)
    assert np.mean(fit.ok) > 0.98
    err_rho = np.abs(fit.rho_s / d.rho_s - 1)[fit.ok]
    err_shape = np.abs(fit.shape_param / d.shape_param - 1)[fit.ok]
    # 10% noise on ~870 samples, of which a few dozen carry the lobe: the
    # observed median error is ~2% for both parameters; 5% would flag a bias
    # (a wrong normalisation, a Fresnel term at the wrong angle) but not noise.
    assert np.median(err_rho) < 0.05 and np.median(err_shape) < 0.05
    # unbiased: the median signed log error is well inside the spread (0.01)
    assert abs(np.median(np.log(fit.rho_s / d.rho_s)[fit.ok])) < 0.01
    assert abs(np.median(np.log(fit.shape_param / d.shape_param)[fit.ok])) < 0.01


def test_rms_is_eq14_at_the_fitted_parameters():
    d = make_lumitexels(5, 900, rng=5)
    fit = fit_brdf(d.n, d.wi, d.wo, d.fs)
    for v in range(5):
        model = torrance_sparrow(d.n[v], d.wi[v], d.wo[v], fit.rho_s[v], fit.m[v])
        assert fit.rms[v] == pytest.approx(eq14(d.n[v], d.wi[v], d.wo[v], d.fs[v], model), rel=1e-6)


def test_no_worse_than_slsqp_peer():
    # peer check: SLSQP from several starts on Eq. 14 never finds a lower error
    d = make_lumitexels(6, 900, rng=6, noise_floor=0.01, noise_rel=0.1)
    fit = fit_brdf(d.n, d.wi, d.wo, d.fs)
    for v in range(6):
        def err(p, v=v):
            return eq14(d.n[v], d.wi[v], d.wo[v], d.fs[v],
                        torrance_sparrow(d.n[v], d.wi[v], d.wo[v], p[0], p[1]))
        best = min(minimize(err, (rho0, m0), method="SLSQP", bounds=[(0, None), (0.01, 2.0)]).fun
                   for rho0 in (0.5, 2.0) for m0 in (0.1, 0.3, 0.8))
        # 1e-7 relative: both evaluate the same sums in a different order
        assert fit.rms[v] <= best * (1 + 1e-7)


def test_too_few_samples_and_empty_lumitexels(noiseless_ts):
    d = noiseless_ts
    fs = d.fs[:3].copy()
    fs[0, 10:] = np.nan  # 10 samples left
    fs[1] = np.nan  # nothing at all
    fit = fit_brdf(d.n[:3], d.wi[:3], d.wo[:3], fs)
    assert list(fit.status) == [FitStatus.TOO_FEW_SAMPLES, FitStatus.TOO_FEW_SAMPLES, FitStatus.FITTED]
    assert np.isnan(fit.rho_s[:2]).all() and np.isnan(fit.m[:2]).all()
    assert list(fit.status_names[:2]) == ["too_few_samples"] * 2


def test_no_highlight(noiseless_ts):
    d = noiseless_ts
    rng = np.random.default_rng(7)
    fs = np.stack([np.zeros(d.fs.shape[1]),  # nothing left after the diffuse subtraction
                   -np.abs(rng.normal(0, 0.01, d.fs.shape[1])),  # over-subtracted diffuse
                   rng.normal(0, 0.01, d.fs.shape[1])])  # zero-mean noise only
    fit = fit_brdf(d.n[:3], d.wi[:3], d.wo[:3], fs)
    assert np.all(fit.status == FitStatus.NO_HIGHLIGHT)
    assert fit.rho_s[0] == 0.0 and fit.rho_s[1] == 0.0 and np.isnan(fit.m[:2]).all()


def test_lobe_outside_bounds_is_ill_conditioned(noiseless_ts):
    d = noiseless_ts
    wide = torrance_sparrow(d.n[:4, None], d.wi[:4], d.wo[:4], 1.0, 6.0)  # m beyond the bound 2
    fit = fit_brdf(d.n[:4], d.wi[:4], d.wo[:4], wide)
    assert np.all(fit.status == FitStatus.ILL_CONDITIONED)
    np.testing.assert_allclose(fit.m, 2.0, rtol=1e-3)
    flat = blinn_phong(d.n[:4, None], d.wi[:4], d.wo[:4], 1.0, 0.1)  # exponent below 1
    fit = fit_brdf(d.n[:4], d.wi[:4], d.wo[:4], flat, model="blinn_phong")
    assert np.all(fit.status == FitStatus.ILL_CONDITIONED)


def test_grazing_samples_have_weight_zero(noiseless_ts):
    d = noiseless_ts
    fs = d.fs.copy()
    cos_i = np.einsum("vkc,vc->vk", d.wi, d.n)
    cos_o = np.einsum("vkc,vc->vk", d.wo, d.n)
    grazing = (cos_i < COS80) | (cos_o < COS80)
    assert grazing.any()
    fs[grazing] = 1e3  # garbage where Eq. 14's weight is 0
    fit = fit_brdf(d.n, d.wi, d.wo, fs)
    np.testing.assert_allclose(fit.m, d.shape_param, rtol=1e-4)


def test_extreme_parameters_and_float32():
    d = make_lumitexels(20, 900, rng=8, noise_floor=0.0, noise_rel=0.0, shape_range=(0.03, 0.05))
    fit = fit_brdf(d.n.astype(np.float32), d.wi.astype(np.float32), d.wo.astype(np.float32),
                   d.fs.astype(np.float32))
    assert fit.rho_s.dtype == np.float64
    ok = fit.ok
    assert ok.mean() > 0.9 and np.all(np.isfinite(fit.rho_s[ok]))
    # float32 directions shift tan(delta) by ~1e-7 rad, which at m = 0.03
    # moves a deep-tail sample's value by up to ~1e-3 relative: 1% on m
    np.testing.assert_allclose(fit.m[ok], d.shape_param[ok], rtol=1e-2)
    d = make_lumitexels(20, 900, rng=9, model="blinn_phong", noise_floor=0.0, noise_rel=0.0,
                        shape_range=(3000.0, 9000.0))
    fit = fit_brdf(d.n, d.wi, d.wo, d.fs, model="blinn_phong")
    assert np.all(np.isfinite(fit.rho_s)) and np.all(np.isfinite(fit.rms))
    np.testing.assert_allclose(fit.exponent[fit.ok], d.shape_param[fit.ok], rtol=1e-3)


def test_uniform_fit_recovers_shared_lobe():
    d = make_lumitexels(200, 300, rng=10, noise_floor=0.01, noise_rel=0.1,
                        rho_range=(1.2, 1.2 + 1e-12), shape_range=(0.35, 0.35 + 1e-12))
    fit = fit_brdf_uniform(d.n, d.wi, d.wo, d.fs)
    assert fit.rho_s.shape == () and fit.status == FitStatus.FITTED
    # 60k noisy samples: the shared parameters come out to well under 1%
    assert float(fit.m) == pytest.approx(0.35, rel=0.01)
    assert float(fit.rho_s) == pytest.approx(1.2, rel=0.01)
    assert 0 < int(fit.n_samples) <= np.isfinite(d.fs).sum()  # the 80-degree cut drops some


def test_result_is_dict_like(noiseless_ts):
    fit = fit_brdf(noiseless_ts.n, noiseless_ts.wi, noiseless_ts.wo, noiseless_ts.fs)
    assert set(fit.keys()) == {"rho_s", "m", "rms", "status", "n_samples"}
    assert fit["m"] is fit.m and fit.counts()["fitted"] == 40
    with pytest.raises(AttributeError):
        _ = fit.exponent
    with pytest.raises(ValueError):
        fit_brdf(noiseless_ts.n, noiseless_ts.wi, noiseless_ts.wo, noiseless_ts.fs, model="lafortune")


def test_fast_exp_accuracy():
    from skin_model.fit.fast_exp import exp_neg

    z = np.concatenate([np.linspace(0.0, 64.0, 2001), [1e-300, 1e-9]])
    got = np.array([exp_neg(float(v)) for v in z])
    # degree-12 Taylor on [-0.5, 0] then 7 squarings: < 1e-11 relative (module docstring)
    np.testing.assert_allclose(got, np.exp(-z), rtol=1e-11)
    assert exp_neg(1e6) == pytest.approx(np.exp(-64.0), rel=1e-10) and exp_neg(-3.0) == 1.0


def test_uniform_sums_are_the_plain_sums_and_do_not_depend_on_threads():
    import numba

    from skin_model.fit import kernels

    rng = np.random.default_rng(12)
    S = 3 * kernels.SUM_BLOCK + 17                             # several blocks and a partial one
    u, v, q = rng.normal(size=S), rng.random(S), 3.0 * rng.random(S)
    v[::5] = 0.0                                               # unused samples: u = v = 0
    u[::5] = 0.0
    q_min, x = 0.25, np.log(0.4)
    e = np.exp(-np.exp(-2.0 * x) * np.clip(q - q_min, 0.0, 64.0))   # lam = 1/m^2, exp(-64) floor
    s_ya, s_aa = kernels.sums_all(kernels.MODEL_TS, u, v, q, q_min, x)
    # exp_neg is exact to 1e-11 relative; the two summation orders differ by ~S eps
    assert s_ya == pytest.approx(np.sum(u * e), rel=1e-10) and s_aa == pytest.approx(np.sum(v * e * e), rel=1e-10)
    lam = kernels.lam_of(kernels.MODEL_TS, x)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one_thread = kernels._sums_parallel(u, v, q, q_min, lam)
    finally:
        numba.set_num_threads(before)
    # fixed blocks, summed in order: bit-equal on one thread, on all, and in the serial kernel
    assert one_thread == kernels._sums_parallel(u, v, q, q_min, lam) == (s_ya, s_aa)
    assert kernels._sums_serial(u, v, q, q_min, lam) == (s_ya, s_aa)
