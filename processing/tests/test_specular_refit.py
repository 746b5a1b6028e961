"""The specular pass on the corrected normals (pipeline/specular_refit.py) on the ragged store.

The store's samples are Eq. 8 divided by the irradiance of a *mesh* normal
tilted 6 degrees from the true one, as skin's micro-geometry tilts the scan's
normal; the pass, given the true normal as the corrected one, must undo that
division and recover the synthesis's albedo and lobe, where the first pass
(on the mesh normal) cannot.
"""

import numpy as np

from skin_model.brdf import fresnel_transmittance, torrance_sparrow
from skin_model.fit import FitStatus
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.scaleout import map_chunks
from skin_model.pipeline.specular_refit import refit_chunk_stage, refit_specular, write_pass_normals
from skin_model.pipeline.stages import vertex_chunk_stage

ALBEDO, RHO_S, M = 0.5, 0.5, 0.3
TILT_DEG = 6.0


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def tilted_store(path, V=300, n_leds=60, chunk=128, seed=1):
    """Returns the store (mesh normals stored) and the true normals (V, 3)."""
    rng = np.random.default_rng(seed)
    n_true = unit(rng.normal(size=(V, 3)) * [1, 1, 0.3] + [0, 0, 1])
    axis = unit(np.cross(n_true, rng.normal(size=(V, 3))))
    t = np.radians(TILT_DEG)
    n_mesh = n_true * np.cos(t) + axis * np.sin(t)                     # axis is perpendicular to n_true
    p = 80.0 * n_true
    leds = unit(rng.normal(size=(n_leds, 3)) * [1, 1, 0.5] + [0, 0, 1]) * 1000
    cams = np.array([[0, 0, 900.0], [450, 0, 780], [-400, 150, 800], [0, -420, 800]])
    wi = unit(leds[None] - p[:, None])[:, None]                          # (V, 1, L, 3)
    wo = unit(cams[None] - p[:, None])[:, :, None]                       # (V, C, 1, 3)
    ci = np.sum(n_true[:, None, None] * wi, -1)
    co = np.sum(n_true[:, None, None] * wo, -1)
    f = (ALBEDO / np.pi * fresnel_transmittance(np.clip(ci, 0, 1)) * fresnel_transmittance(np.clip(co, 0, 1))
         + torrance_sparrow(n_true[:, None, None], wi, wo, RHO_S, M))
    f = f * (1 + 0.005 * rng.normal(size=f.shape))
    cm = np.sum(n_mesh[:, None, None] * wi, -1)
    fr = f * ci / cm                                                   # Eq. 8 with the mesh normal's irradiance
    fr = np.where((ci > 0.1) & (co > 0.1) & (cm > 0.1), fr, np.nan)
    store = LumitexelStore.create(path, p, n_mesh, ["a", "b", "c", "d"], list(range(n_leds)), cams, leds,
                                  chunk_vertices=chunk)
    for s in range(0, V, chunk):
        store.write_block(s, np.repeat(fr[s:s + chunk, ..., None], 3, -1))
    return store, n_true


def _errors(r):
    ts = r.lobes.ts
    ok = r.usable & (ts.status == FitStatus.FITTED)
    return (float(np.nanmedian(np.abs(r.lobes.albedo[r.usable] / ALBEDO - 1))),
            float(np.median(np.abs(ts.rho_s[ok] / RHO_S - 1))),
            float(np.median(np.abs(ts.shape[ok] / M - 1))), float(ok.mean()))


def test_pass_on_the_mesh_normal_is_the_first_pass(tmp_path):
    """With n_d = the mesh normal Eq. 8 is unchanged, so the pass must give the first pass's arrays."""
    store, _ = tilted_store(tmp_path / "lt.zarr")
    mesh_n = np.asarray(store.group["normals"][:])
    path = write_pass_normals(tmp_path / "pn.zarr", mesh_n, store.chunk_vertices)
    settings = {"k_discard": 2, "uniform_stride": 3}
    for s, e in store.ranges():
        a = vertex_chunk_stage(str(store.path), s, e, settings)
        b = refit_chunk_stage(str(store.path), s, e, {**settings, "normals_path": path})
        a_arrays, b_arrays = a.arrays(), b.arrays()
        for key in ("samples", "usable", "lobes.albedo", "lobes.ts.rho_s", "lobes.ts.shape", "lobes.ts.status",
                    "lobes.bp.rho_s", "lobes.pool.vertex", "lobes.pool.fs"):
            np.testing.assert_array_equal(a_arrays[key], b_arrays[key], err_msg=key)


def test_pass_on_the_true_normal_recovers_albedo_and_lobe(tmp_path):
    store, n_true = tilted_store(tmp_path / "lt.zarr")
    settings = {"k_discard": 2, "uniform_stride": 1}
    first = map_chunks(store, settings)
    second = refit_specular(store, tmp_path, n_true, settings)
    a1, r1, m1, fit1 = _errors(first)
    a2, r2, m2, fit2 = _errors(second)
    print(f"first pass albedo {a1:.4f} rho_s {r1:.4f} m {m1:.4f} fitted {fit1:.3f}; "
          f"refit albedo {a2:.4f} rho_s {r2:.4f} m {m2:.4f} fitted {fit2:.3f}")
    # 0.5 % noise on ~100-200 samples per lumitexel: measured refit medians 0.09 % (albedo), 0.98 %
    # (rho_s), 0.52 % (m); the bounds leave 2-20x for the seed.  The first pass on the 6-degree-tilted
    # mesh normal measured 15.6 %, 74 %, 34 %: the factor of 2 cannot pass by noise alone
    assert fit2 > 0.9
    assert a2 < 0.02 and r2 < 0.03 and m2 < 0.02
    assert a1 > 2 * a2 and r1 > 2 * r2 and m1 > 2 * m2


def test_corrected_samples_kernel_is_eq8_on_the_corrected_normal():
    """The numba pass against the formula written with NumPy: f_r cos(n_mesh, wi) / cos(n_d, wi) where
    cos(n_d, wi) > MIN_COS and NaN elsewhere, n_d per sample, the kept counts (rounding only: 1e-12)."""
    from skin_model.pipeline.specular_refit import MIN_COS, corrected_samples

    rng = np.random.default_rng(4)
    counts = np.array([0, 1, 7, 30, 12])
    off = np.concatenate([[0], np.cumsum(counts)])
    S = int(off[-1])
    n_mesh = unit(rng.normal(size=(5, 3)) + [0, 0, 2])
    n_d = unit(rng.normal(size=(5, 3)) + [0, 0, 1])
    wi = unit(rng.normal(size=(S, 3)) + [0, 0, 0.5])
    fr = rng.uniform(0.1, 1.0, (S, 3))
    vid = np.repeat(np.arange(5), counts)
    cos_m, cos_d = np.sum(n_mesh[vid] * wi, 1), np.sum(n_d[vid] * wi, 1)
    keep = cos_d > MIN_COS
    assert 0 < keep.sum() < S                                   # some samples are set aside
    fr_d, n_s, kept = corrected_samples(off, fr, wi, n_mesh, n_d)
    np.testing.assert_array_equal(kept, np.bincount(vid[keep], minlength=5))
    np.testing.assert_allclose(fr_d[keep], fr[keep] * (cos_m[keep] / cos_d[keep])[:, None], rtol=1e-12)
    assert np.all(np.isnan(fr_d[~keep]))
    np.testing.assert_array_equal(n_s, n_d[vid])
    same = corrected_samples(off, fr.copy(), wi, n_mesh, n_d)[0]
    inplace = fr.copy()
    corrected_samples(off, inplace, wi, n_mesh, n_d, out=inplace)  # the pass overwrites its own copy
    np.testing.assert_array_equal(inplace, same)


def test_first_pass_without_lobes_leaves_them_to_the_specular_pass(tmp_path):
    """With first_pass_lobes off the first pass gives the photometric normals it gives with them on, and
    no albedo or lobes; the specular pass then supplies albedo, lobes and micro-normals (face_stage)."""
    store, n_true = tilted_store(tmp_path / "lt.zarr")
    settings = {"k_discard": 2, "uniform_stride": 1}
    full = map_chunks(store, settings)
    lean = map_chunks(store, {**settings, "first_pass_lobes": False})
    lean_arrays, full_arrays = lean.arrays(), full.arrays()
    for key in ("samples", "usable", "photometric.normals", "photometric.view", "photometric.albedo",
                "photometric.rms"):
        np.testing.assert_array_equal(lean_arrays[key], full_arrays[key], err_msg=key)
    assert lean.lobes is None and not any(k.startswith("lobes.") for k in lean_arrays)
    second = refit_specular(store, tmp_path, n_true, settings)
    assert second.lobes.micro.shape == full.lobes.micro.shape and second.lobes.micro_hit.any()
