"""The synthetic face: mesh, scan defects, material maps, subsurface truth, motion, export."""

import json
from collections import Counter

import numpy as np
import pytest

from dome_sim.subjects import HeadMotion, make_face
from dome_sim.subjects.regions import REGION_NAMES
from dome_sim.subjects.subsurface import rd_of_s, scattering_from_albedo, sigma_tr_of


@pytest.fixture(scope="module")
def face():
    return make_face(seed=3, texture_px=256)


def _edge_use(faces):
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return Counter(map(tuple, e))


def _areas(v, f):
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


def test_clean_mesh_is_a_40k_triangle_manifold_face(face):
    m = face.mesh
    assert m.n_triangles == 40000
    assert max(_edge_use(m.faces).values()) <= 2
    assert _areas(m.vertices_mm, m.faces).min() > 0.05
    assert np.all((m.uv >= 0) & (m.uv <= 1))
    assert np.all(np.sum(m.normals * m.vertices_mm, axis=1) > 0)      # outward
    tip = m.vertices_mm[np.argmax(m.vertices_mm[:, 2])]
    assert face.labels[np.argmax(m.vertices_mm[:, 2])] == 6             # the nose sticks out most
    assert abs(tip[0]) < 1.0 and tip[2] > 110.0


def test_scan_carries_each_planted_defect(face):
    s = face.scan
    d = s.defects
    assert d["hole"]["faces_removed"] > 0
    assert np.all(_areas(s.vertices_mm, s.faces[d["degenerate_faces"]]) == 0.0)
    for a, b in d["coincident_vertices"]:
        np.testing.assert_array_equal(s.vertices_mm[a], s.vertices_mm[b])
    use = _edge_use(s.faces)
    for fin in d["non_manifold_fins"]:
        assert use[tuple(sorted(fin["edge"]))] == 3
    noise = np.linalg.norm(s.vertices_mm[: len(face.mesh.vertices_mm)] - face.mesh.vertices_mm, axis=1)
    assert 0.05 < np.median(noise) < 0.3


def test_all_ten_regions_exist_and_keep_the_papers_orderings(face):
    assert set(np.unique(face.labels)) == set(REGION_NAMES)
    rho = {k: face.mesh.rho_s[face.labels == k].mean() for k in range(1, 11)}
    m = {k: face.mesh.m[face.labels == k].mean() for k in range(1, 11)}
    assert max(rho, key=rho.get) == 6 and min(m, key=m.get) == 6      # nose: most specular, smoothest
    assert rho[2] > rho[7]                                              # forehead beats cheeks


def test_albedo_has_freckles_and_moles_and_micro_normals_tilt(face):
    alb = face.mesh.albedo_texture
    base = np.asarray(face.params.albedo_rgb)
    assert alb.shape == (256, 256, 3)
    assert np.percentile(alb[..., 2], 0.5) < 0.8 * base[2]
    m = face.mesh
    nm = m.micro_normals(m.uv, m.normals, m.tangent_u, m.tangent_v)
    np.testing.assert_allclose(np.linalg.norm(nm, axis=1), 1.0)
    tilt = np.degrees(np.arccos(np.clip(np.sum(nm * m.normals, axis=1), -1, 1)))
    assert 0.5 < np.sqrt(np.mean(tilt**2)) < 10.0


def test_subsurface_coefficients_reproduce_sigma_tr_and_the_albedo(face):
    m = face.mesh
    np.testing.assert_allclose(sigma_tr_of(face.sigma_a_per_mm, face.sigma_s_prime_per_mm),
                               m.sigma_tr_per_mm, rtol=1e-6)
    alb = np.array([0.05, 0.3, 0.6, 0.95])
    sa, ss = scattering_from_albedo(alb, 1.0)
    s = np.sqrt(3 * sa / (sa + ss))                                    # s = sqrt(3 (1 - alpha'))
    np.testing.assert_allclose(rd_of_s(s), alb, rtol=1e-6)
    assert np.all(face.sigma_a_per_mm[:, 2] > face.sigma_a_per_mm[:, 0])   # blue absorbs most


def test_head_motion_is_small_smooth_and_identity_at_zero():
    mo = HeadMotion(seed=4)
    R, t = mo.pose(0.0)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(t, 0.0, atol=1e-12)
    for ts in np.linspace(0, 25, 26):
        R, t = mo.pose(ts)
        assert np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))) < 1.5
        assert np.linalg.norm(t) < 2.0
    assert mo.truth_json(np.array([0.0, 1.0]))["times_s"] == [0.0, 1.0]


def test_truth_export_is_complete_and_reloads(face, tmp_path):
    face.save_truth(tmp_path)
    meta = json.loads((tmp_path / "subject.json").read_text())
    assert meta["regions"]["6"] == "nose" and len(meta["region_ts_rho_s_m"]) == 11
    mesh = np.load(tmp_path / "mesh.npz")
    vt = np.load(tmp_path / "vertex_truth.npz")
    maps = np.load(tmp_path / "maps.npz")
    assert mesh["faces"].shape == (40000, 3) and mesh["scan_faces"].shape[0] != 40000
    assert vt["sigma_a_per_mm"].shape == (len(mesh["vertices_mm"]), 3)
    assert maps["normal_map"].shape == (256, 256, 3) and maps["labels"].max() == 10
    assert meta["averages"]["sigma_tr_avg_per_mm"] == pytest.approx([0.5508, 0.9791, 1.5497], abs=1e-3)


def test_faces_are_seeded():
    a, b = make_face(seed=5, texture_px=64), make_face(seed=5, texture_px=64)
    np.testing.assert_array_equal(a.mesh.albedo_texture, b.mesh.albedo_texture)
    np.testing.assert_array_equal(a.scan.vertices_mm, b.scan.vertices_mm)
