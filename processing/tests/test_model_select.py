"""Model choice by BIC on Eq. 14 residuals, and neighbour filling of declined lumitexels."""

import numpy as np
import pytest

from skin_model.fit import fit_brdf, fit_brdf_uniform
from skin_model.fit.fill import fill_from_neighbours
from skin_model.fit.model_select import Candidate, bic, choose, per_lumitexel_candidate
from skin_model.bench.synthetic import SyntheticLumitexels, make_lumitexels
from skin_model.brdf import torrance_sparrow
from skin_model.normals import vertex_adjacency


def _score(data):
    ts = fit_brdf(data.n, data.wi, data.wo, data.fs)
    bp = fit_brdf(data.n, data.wi, data.wo, data.fs, model="blinn_phong")
    uni = fit_brdf_uniform(data.n, data.wi, data.wo, data.fs)
    n_all = int(uni.n_samples)
    cands = [per_lumitexel_candidate("per_vertex_torrance_sparrow", ts.rms, ts.n_samples),
             per_lumitexel_candidate("per_vertex_blinn_phong", bp.rms, bp.n_samples),
             Candidate("uniform_torrance_sparrow", float(uni.rms) ** 2 * n_all, n_all, 2)]
    assert cands[0].n_samples == n_all                          # all scored on the same samples
    return choose("test", cands, len(data.fs))


def test_bic_prefers_the_simpler_model_on_equal_fit():
    assert bic(1.0, 100, 2) < bic(1.0, 100, 20)
    assert bic(0.3, 100, 20) < bic(1.0, 100, 2)                 # a much better fit pays for itself
    assert bic(float("nan"), 100, 2) == float("inf")


def test_varying_lobes_choose_per_vertex_torrance_sparrow():
    data = make_lumitexels(150, 400, rng=1)                   # rho_s, m drawn per lumitexel
    choice = _score(data)
    assert choice.chosen == "per_vertex_torrance_sparrow", choice.reason
    assert "lowest BIC" in choice.reason and "very strong" in choice.reason


def test_uniform_lobes_choose_the_uniform_model():
    # one lobe everywhere plus homoscedastic noise: 300 extra parameters buy only ~2/K of the RSS
    geo = make_lumitexels(150, 400, rng=2)
    rng = np.random.default_rng(3)
    fs = torrance_sparrow(geo.n[:, None], geo.wi, geo.wo, 0.5, 0.3)
    fs = np.where(np.isfinite(geo.fs), fs + 0.01 * rng.normal(size=fs.shape), np.nan)
    same = SyntheticLumitexels(geo.n, geo.wi, geo.wo, fs, geo.rho_s, geo.shape_param, geo.model)
    choice = _score(same)
    assert choice.chosen == "uniform_torrance_sparrow", choice.reason


def test_fill_from_neighbours_closes_holes_ring_by_ring():
    n = 10
    k = np.arange(n * n).reshape(n, n)
    a, b, c, d = k[:-1, :-1], k[:-1, 1:], k[1:, :-1], k[1:, 1:]
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    avg = vertex_adjacency(faces, n * n)
    m = np.full(n * n, 0.3)
    ok = np.ones(n * n, bool)
    ok[k[3:7, 3:7].ravel()] = False
    m[~ok] = 50.0                                                # ill-conditioned values are ignored
    filled, ring = fill_from_neighbours(avg, m, ok, log=True)
    assert np.allclose(filled, 0.3) and ring.max() == 2 and np.all(ring[ok] == 0)
    none, ring = fill_from_neighbours(avg, m, np.zeros(n * n, bool))
    assert np.all(np.isnan(none)) and np.all(ring == -1)
    with pytest.raises(ValueError):
        fill_from_neighbours(avg, m[:5], ok)
