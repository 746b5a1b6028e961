"""The face's uniform fits and the model choice per region (face_stage), against the per-region masks they replaced."""

import numpy as np
import pytest

from skin_model.bench.synthetic import make_lumitexels
from skin_model.fit import fit_brdf, fit_brdf_uniform
from skin_model.fit.brdf_fit import fit_uniform_prepared, prepare_uniform
from skin_model.fit.model_select import Candidate, choose, per_lumitexel_candidate
from skin_model.pipeline.face_stage import pool_by_region, prepare_pool, select_models, uniform_fit
from skin_model.pipeline.results import LobeFits, LobePass, SamplePool


def _pooled(n_vertices=60, n_samples=120, seed=0):
    """A face-stage result ``r``: lumitexels fitted per vertex, and their samples pooled one per row."""
    data = make_lumitexels(n_vertices, n_samples, rng=seed)
    ts = fit_brdf(data.n, data.wi, data.wo, data.fs)
    bp = fit_brdf(data.n, data.wi, data.wo, data.fs, model="blinn_phong")
    v, k = np.nonzero(np.isfinite(data.fs))                     # vertex-major, as the chunks pool them
    usable = np.ones(n_vertices, bool)
    r = LobePass(None, LobeFits.of(ts, usable), LobeFits.of(bp, usable), None, None,
                 SamplePool(v.astype(np.int64), data.n[v], data.wi[v, k], data.wo[v, k], data.fs[v, k]))
    r.ts.rms[::9] = np.nan                                      # declined fits are not scored
    return r


def _select_reference(r, labels, names, eta=1.38):
    """The model choice as it was: one np.isin mask and one masked copy of the pool per region."""
    ts_rms, ts_n, bp_rms, bp_n = r.ts.rms, r.ts.n, r.bp.rms, r.bp.n
    pool_n, pool_wi, pool_wo, pool_fs = r.pool.n, r.pool.wi, r.pool.wo, r.pool.fs
    has_bp = bool(np.isfinite(bp_rms).any())
    both = np.isfinite(ts_rms) & ((np.isfinite(bp_rms) & (ts_n == bp_n)) | (not has_bp))
    pool_v = r.pool.vertex
    in_pool = np.zeros(len(both), bool)
    in_pool[pool_v] = True
    choices = []
    for label in np.unique(labels):
        verts = np.nonzero((labels == label) & both & in_pool)[0]
        if len(verts) == 0:
            continue
        mask = np.isin(pool_v, verts)
        uni = fit_brdf_uniform(np.ascontiguousarray(pool_n[mask]), pool_wi[mask][:, None],
                               pool_wo[mask][:, None], pool_fs[mask][:, None], eta=eta)
        count = int(uni.n_samples)
        cands = [per_lumitexel_candidate("per_vertex_torrance_sparrow", ts_rms[verts], ts_n[verts])]
        if has_bp:
            cands.append(per_lumitexel_candidate("per_vertex_blinn_phong", bp_rms[verts], bp_n[verts]))
        cands.append(Candidate("uniform_torrance_sparrow", float(uni.rms) ** 2 * count, count, 2))
        choices.append((int(label), choose(names.get(int(label), str(label)), cands, len(verts)), uni))
    return choices


def _fit_fields(fit):
    return [np.asarray(getattr(fit, f)).item() for f in ("rho_s", "shape_param", "rms", "status", "n_samples")]


def test_pool_by_region_gives_the_samples_np_isin_selects():
    rng = np.random.default_rng(1)
    V = 500
    labels = rng.choice([-1, 0, 3, 7, 40000], size=V)           # any label values, a region without samples
    labels[labels == 7] = 3
    pool_vertex = np.repeat(np.arange(0, V, 3), rng.integers(1, 6, size=len(range(0, V, 3))))
    eligible = rng.random(V) > 0.2
    regions, order, bounds = pool_by_region(pool_vertex, labels, eligible)
    assert np.array_equal(regions, np.unique(labels)) and len(bounds) == len(regions) + 1
    for i, label in enumerate(regions):
        verts = np.nonzero((labels == label) & eligible)[0]
        assert np.array_equal(order[bounds[i]:bounds[i + 1]], np.nonzero(np.isin(pool_vertex, verts))[0])
    assert bounds[-1] == np.count_nonzero(eligible[pool_vertex])     # the ineligible samples are left out


def test_a_prepared_slice_fits_exactly_as_the_subset_alone():
    r = _pooled(seed=2).pool
    prepared = prepare_pool(r)
    rows = slice(1000, 4000)
    alone = fit_brdf_uniform(r.n[rows], r.wi[rows][:, None], r.wo[rows][:, None], r.fs[rows][:, None])
    # the same arrays in the same order reach the same sums: equal, not close
    assert _fit_fields(fit_uniform_prepared(prepared, rows)) == _fit_fields(alone)
    whole = fit_brdf_uniform(np.ascontiguousarray(r.n), r.wi[:, None], r.wo[:, None], r.fs[:, None])
    everything = np.ones(len(r.fs), bool)
    assert _fit_fields(uniform_fit(r, everything)) == _fit_fields(whole)
    assert _fit_fields(uniform_fit(r, everything, prepared=prepared)) == _fit_fields(whole)
    some = np.arange(len(everything)) % 3 == 0
    assert _fit_fields(uniform_fit(r, some, prepared=prepared)) == _fit_fields(uniform_fit(r, some))
    rows = np.nonzero(some)[0]                                  # an index array selects the same samples
    assert _fit_fields(uniform_fit(r, rows, prepared=prepared)) == _fit_fields(uniform_fit(r, some))
    with pytest.raises(ValueError, match="pool has"):
        uniform_fit(r, everything[:-1])
    few = fit_uniform_prepared(prepared, slice(0, 5))
    assert few.status == 1 and 0 < few.n_samples <= 5            # TOO_FEW_SAMPLES (of weight > 0)
    assert _fit_fields(few)[3:] == _fit_fields(fit_brdf_uniform(r.n[:5], r.wi[:5, None], r.wo[:5, None],
                                                                r.fs[:5, None]))[3:]


@pytest.mark.parametrize("blinn_phong", [True, False])
def test_select_models_chooses_as_the_per_region_masks_did(blinn_phong):
    r = _pooled(seed=3)
    if not blinn_phong:                                          # switched off: every bp_rms NaN
        r.bp.rms[:] = np.nan
    V = len(r.ts.rms)
    labels = np.arange(V) % 4 * 5                                # regions 0, 5, 10, 15
    labels[labels == 15] = 10
    names = {0: "forehead", 5: "nose", 10: "cheeks"}
    ref = _select_reference(r, labels, names)
    for got in (select_models(r, labels, names), select_models(r, labels, names, prepared=prepare_pool(r.pool))):
        assert [(l, c.as_dict()) for l, c, _ in got] == [(l, c.as_dict()) for l, c, _ in ref]
        assert [_fit_fields(u) for _, _, u in got] == [_fit_fields(u) for _, _, u in ref]
