"""Normals (Weyrich 2006, Sec. 5.1): photometric stereo, blending, Nehab correction and
positions, micro-normals."""

import numpy as np

from skin_model.brdf import fresnel_transmittance, torrance_sparrow
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.subdivide import loop_step
from skin_model.normals import (blend_normals, correct_normals, micro_normals, photometric_normals,
                                refine_positions, vertex_adjacency)
from skin_model.normals.nehab import rotate_onto


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def dome(rng, n_leds=60, n_cams=3):
    leds = unit(rng.normal(size=(n_leds, 3)) * [1, 1, 0.6] + [0, 0, 0.9]) * 1000
    cams = np.array([[0, 0, 900.0], [500, 0, 750], [-400, 200, 800]])[:n_cams]
    return leds, cams


def lumitexels(points, n_true, n_mesh, leds, cams, albedo=0.5, rho_s=0.5, m=0.3, noise=0.01, rng=None):
    """Samples of Eq. 8 (irradiance with the *mesh* normal), camera-major slots."""
    V, L, C = len(points), len(leds), len(cams)
    wi = unit(leds[None] - points[:, None])                                    # (V, L, 3)
    wo = unit(cams[None] - points[:, None])                                    # (V, C, 3)
    wi_k = np.broadcast_to(wi[:, None], (V, C, L, 3)).reshape(V, C * L, 3)
    wo_k = np.broadcast_to(wo[:, :, None], (V, C, L, 3)).reshape(V, C * L, 3)
    nt = n_true[:, None]
    ci, co = np.sum(nt * wi_k, -1), np.sum(nt * wo_k, -1)
    f = (albedo / np.pi * fresnel_transmittance(np.clip(ci, 0, 1)) * fresnel_transmittance(np.clip(co, 0, 1))
         + torrance_sparrow(nt, wi_k, wo_k, rho_s, m))
    radiance = f * np.clip(ci, 0, None)
    ci_mesh = np.sum(n_mesh[:, None] * wi_k, -1)
    fr = radiance / ci_mesh
    if rng is not None:
        fr = fr * (1 + noise * rng.normal(size=fr.shape))
    ok = (ci_mesh > 0.05) & (np.sum(n_mesh[:, None] * wo_k, -1) > 0.1)
    fr = np.where(ok, fr, np.nan)
    wi_k, wo_k = np.where(ok[..., None], wi_k, np.nan), np.where(ok[..., None], wo_k, np.nan)
    return wi_k, wo_k, np.repeat(fr[..., None], 3, axis=-1), np.arange(C + 1) * L


def test_photometric_stereo_recovers_tilted_normals_despite_highlights():
    rng = np.random.default_rng(0)
    leds, cams = dome(rng)
    V = 200
    points = np.c_[rng.uniform(-30, 30, (V, 2)), np.zeros(V)]
    n_mesh = np.tile([0.0, 0.0, 1.0], (V, 1))
    n_true = unit(n_mesh + rng.normal(scale=0.15, size=(V, 3)) * [1, 1, 0])  # ~8 degrees of tilt
    wi, wo, fr, cs = lumitexels(points, n_true, n_mesh, leds, cams, rng=rng)
    ps = photometric_normals(n_mesh, wi, wo, fr, cs)
    err = angle_deg(ps.normals, n_true[:, None])
    # 1 % noise on ~16 kept samples of 60: ~0.4 degrees (measured 0.36); highlights are set aside
    assert np.nanmedian(err) < 1.0 and np.nanpercentile(err, 99) < 3.0
    assert np.nanmedian(np.abs(ps.albedo / 0.5 - 1)) < 0.03
    naive = photometric_normals(n_mesh, wi, wo, fr, cs, trim_low=0, trim_high=0, n_iter=0, highlight_deg=0)
    assert np.nanmedian(angle_deg(naive.normals, n_true[:, None])) > 2 * np.nanmedian(err)
    w = ps.blend_weights()
    assert w.shape == (V, 3) and np.all((w >= 0) & (w <= 1))


def sphere(levels=3, radius=80.0):
    t = (1 + 5**0.5) / 2
    v = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
                  (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
         (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    m = Mesh(v, np.array(f, np.int64))
    for _ in range(levels):
        m = loop_step(m)
    return Mesh(radius * unit(m.vertices), m.faces)


def test_blending_is_a_weighted_mean_of_the_cameras():
    mesh = sphere(2)
    avg = vertex_adjacency(mesh.faces, len(mesh.vertices))
    n = unit(mesh.vertices)
    cams = np.stack([n, np.full_like(n, np.nan)], axis=1)
    w = np.stack([np.ones(len(n)), np.zeros(len(n))], axis=1)
    out = blend_normals(cams, w, avg, sigma_weights=1.0, sigma_normals=0.0)
    assert np.allclose(out, n)                                   # a camera without normals is ignored


def test_nehab_correction_keeps_low_frequencies_of_mesh_and_high_of_photometric():
    rng = np.random.default_rng(2)
    mesh = sphere(4)
    avg = vertex_adjacency(mesh.faces, len(mesh.vertices))
    n_mesh = unit(mesh.vertices)
    detail = unit(n_mesh + 0.05 * rng.normal(size=n_mesh.shape))             # true fine detail
    tilt = np.radians(6.0)                                                    # low-frequency bias
    biased = rotate_onto(np.tile([0, 0, 1.0], (len(n_mesh), 1)),
                         np.tile([0, -np.sin(tilt), np.cos(tilt)], (len(n_mesh), 1)), detail)
    assert np.median(angle_deg(biased, detail)) > 4.5              # a rotation by 6 degrees about x
    corrected = correct_normals(avg, n_mesh, biased, sigma_edges=4.0)
    # the bias is gone and the detail is kept: median error well below the 6 degree bias
    assert np.median(angle_deg(corrected, detail)) < 1.0
    assert np.median(angle_deg(corrected, n_mesh)) > 1.5                     # not just the mesh normals


def test_refined_positions_follow_the_normals():
    rng = np.random.default_rng(3)
    mesh = sphere(4)
    truth = unit(mesh.vertices)
    noisy = Mesh(mesh.vertices + truth * rng.normal(scale=0.3, size=(len(truth), 1)), mesh.faces)
    ref = refine_positions(noisy, truth, lam=0.05, mesh_normals=truth)
    before = np.linalg.norm(noisy.vertices, axis=1) - 80.0
    after = np.linalg.norm(ref.mesh.vertices, axis=1) - 80.0
    assert ref.converged and ref.normal_error_after < 0.5 * ref.normal_error_before
    assert np.std(after) < 0.5 * np.std(before)                  # 0.3 mm noise removed to < 0.15 mm


def test_micro_normal_is_the_half_vector_of_the_brightest_sample():
    n = np.array([[0.0, 0.0, 1.0]])
    wi = unit(np.array([[[0.3, 0, 1.0], [-0.5, 0, 1], [0, 0.4, 1]]]))
    wo = unit(np.array([[[-0.25, 0, 1.0]] * 3]))
    fs = np.array([[5.0, 1.0, 0.5]])
    micro, hit = micro_normals(wi, wo, fs, np.array([0, 3]), n)
    assert hit[0, 0] and np.allclose(micro[0, 0], unit(wi[0, 0] + wo[0, 0]))
    micro, hit = micro_normals(wi, wo, np.array([[0.1, 3.0, 0.2]]), np.array([0, 3]), n, max_deg=5.0)
    assert not hit[0, 0] and np.allclose(micro[0, 0], n[0])       # no highlight: diffuse normal


def test_photometric_kernel_equals_the_reference_kernel():
    """The product kernel (scratch buffers, selection for the median, Ft(wo) once per camera) against the
    kernel it replaced (tests/reference_photometric.py), on noisy lumitexels with highlights and holes.

    The two do the same arithmetic in the same order, so they agree to rounding (1e-12); the sample counts
    agree exactly."""
    import importlib.util
    from pathlib import Path

    from skin_model.brdf.fresnel import ETA_SKIN
    from skin_model.pipeline.chunks import ragged_from_dense
    from skin_model.normals.photometric import photometric_normals_ragged

    spec = importlib.util.spec_from_file_location("reference_photometric",
                                                  Path(__file__).with_name("reference_photometric.py"))
    ref = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ref)
    rng = np.random.default_rng(5)
    leds, cams = dome(rng, n_leds=60, n_cams=3)
    V = 400
    points = np.c_[rng.uniform(-30, 30, (V, 2)), np.zeros(V)]
    n_mesh = np.tile([0.0, 0.0, 1.0], (V, 1))
    n_true = unit(n_mesh + rng.normal(scale=0.15, size=(V, 3)) * [1, 1, 0])
    wi, wo, fr, cs = lumitexels(points, n_true, n_mesh, leds, cams, noise=0.03, rng=rng)
    fr[rng.random(fr.shape[:2]) < 0.3] = np.nan                      # holes
    fr[:5, :75] = np.nan                                             # a camera with almost nothing
    off, slot, fr_s = ragged_from_dense(fr)
    rows = np.repeat(np.arange(V), np.diff(off))
    wi_s, wo_s = wi[rows, slot], wo[rows, slot]
    camera = np.searchsorted(cs, slot, side="right") - 1
    grey = fr_s.mean(axis=1)
    new = photometric_normals_ragged(off, camera, 3, n_mesh, wi_s, wo_s, fr_s)
    out = [np.full((V, 3, 3), np.nan), np.full((V, 3), np.nan), np.full((V, 3, 3), np.nan),
           np.full((V, 3), np.nan), np.zeros((V, 3), np.int32)]
    ref.ps_kernel(off, camera, 3, n_mesh, wi_s, wo_s, grey, ETA_SKIN, 0.1, 0.2, 3, 6,
                  np.cos(np.radians(30.0)), np.cos(np.radians(80.0)), 3, *out)
    assert np.isfinite(new.normals[..., 0]).mean() > 0.9
    for got, want in zip((new.normals, new.albedo, new.view, new.rms), out[:4]):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(new.used, out[4])
