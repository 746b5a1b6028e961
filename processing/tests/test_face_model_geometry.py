"""The face model package's geometry and rendering parts: mesh, per-view micro-normals, other BRDFs."""

import json

import numpy as np
import pytest

from skin_model.model import FaceModel, average_albedo, read_face_model, subsurface_from_albedo, write_face_model
from skin_model.model.face_mesh import FaceMesh, face_mesh_from_atlas, read_face_mesh


def _grid_mesh(n=4):
    """A flat n x n vertex grid split into two charts along the middle column (a seam)."""
    y, x = np.mgrid[0:n, 0:n].astype(float)
    verts = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    faces, uv = [], []
    for r in range(n - 1):
        for c in range(n - 1):
            a, b, d, e = r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1
            chart = 0 if c < (n - 1) // 2 else 1
            for tri in ((a, b, e), (a, e, d)):
                faces.append(tri)
                uv.append([[0.1 + 0.4 * chart + 0.1 * (verts[v, 0] - chart), 0.1 + 0.1 * verts[v, 1]] for v in tri])
    return verts, np.array(faces), np.array(uv)


def test_atlas_seam_splits_vertices_and_keeps_geometry():
    verts, faces, uv = _grid_mesh(4)
    mesh = face_mesh_from_atlas(verts, faces, uv, region=np.arange(16))
    # the seam column (x = 1) has 4 vertices, each in both charts: 4 extra copies
    assert len(mesh.vertices_mm) == 16 + 4
    np.testing.assert_array_equal(mesh.vertices_mm[mesh.faces], verts[faces])
    np.testing.assert_array_equal(mesh.uv[mesh.faces], uv.astype(np.float32))  # atlas.npz stores float32
    np.testing.assert_array_equal(mesh.region, mesh.source_vertex)
    assert mesh.is_planar()


def _model(rng, h=6, w=8, with_parts=True):
    albedo = rng.uniform(0.2, 0.7, (h, w, 3))
    n = rng.normal(size=(h, w, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    sub = subsurface_from_albedo(average_albedo(albedo))
    parts = {}
    if with_parts:
        verts, faces, uv = _grid_mesh(4)
        parts = dict(mesh=face_mesh_from_atlas(verts, faces, uv),
                     micro_normal_views={"cam00": n, "cam01": n[::-1].copy()},
                     other_brdfs={"blinn_phong": {"rho_s": rng.uniform(0, 1, (h, w)),
                                                  "exponent": rng.uniform(10, 90, (h, w))}},
                     uniform_brdf={"torrance_sparrow": {"rho_s": 0.1, "m": 0.3}})
    return FaceModel(albedo, n, n, {"rho_s": rng.uniform(0, 1, (h, w)), "m": rng.uniform(0.1, 0.5, (h, w))},
                     "torrance_sparrow", sub, {"session": "ses-1"}, **parts)


def test_package_round_trip_of_the_rendering_parts_is_exact(tmp_path):
    model = _model(np.random.default_rng(1))
    back = read_face_model(write_face_model(tmp_path / "face", model))
    for k in ("vertices_mm", "faces", "uv", "source_vertex", "region"):
        np.testing.assert_array_equal(getattr(back.mesh, k), getattr(model.mesh, k))
    assert sorted(back.micro_normal_views) == ["cam00", "cam01"]
    np.testing.assert_array_equal(back.micro_normal_views["cam01"], model.micro_normal_views["cam01"])
    np.testing.assert_array_equal(back.other_brdfs["blinn_phong"]["exponent"],
                                  model.other_brdfs["blinn_phong"]["exponent"])
    assert back.uniform_brdf == {"torrance_sparrow": {"rho_s": 0.1, "m": 0.3}}


def test_package_without_parts_still_round_trips(tmp_path):
    model = _model(np.random.default_rng(2), with_parts=False)
    back = read_face_model(write_face_model(tmp_path / "face", model))
    assert back.mesh is None and back.micro_normal_views == {} and back.other_brdfs == {}


def test_version_1_package_is_read(tmp_path):
    folder = write_face_model(tmp_path / "face", _model(np.random.default_rng(3), with_parts=False))
    doc = json.loads((folder / "model.json").read_text())
    for k in ("mesh", "micro_normal_views", "other_brdfs", "uniform_brdf"):
        del doc[k]
    doc["schema"] = "facedome.face-model/1"
    (folder / "model.json").write_text(json.dumps(doc))
    assert read_face_model(folder).mesh is None


def test_reader_refuses_undeclared_or_damaged_mesh(tmp_path):
    model = _model(np.random.default_rng(4))
    folder = write_face_model(tmp_path / "face", model)
    doc = json.loads((folder / "model.json").read_text())
    (folder / "model.json").write_text(json.dumps({**doc, "mesh": None}))
    with pytest.raises(ValueError, match="declares no mesh"):
        read_face_model(folder)
    (folder / "model.json").write_text(json.dumps(doc))
    m = model.mesh
    np.savez_compressed(folder / "mesh.npz", vertices_mm=m.vertices_mm, faces=m.faces + 100, uv=m.uv,
                        source_vertex=m.source_vertex, region=m.region)
    with pytest.raises(ValueError, match="faces must be"):
        read_face_mesh(folder)
    np.savez_compressed(folder / "mesh.npz", vertices_mm=m.vertices_mm, faces=m.faces, uv=m.uv)
    with pytest.raises(ValueError, match="arrays"):
        read_face_model(folder)


def test_mesh_rejects_uv_outside_the_maps():
    with pytest.raises(ValueError, match="uv must be"):
        FaceMesh(np.zeros((3, 3)), np.array([[0, 1, 2]]), np.full((3, 2), 1.5), np.arange(3), np.zeros(3))


def test_a_processing_run_becomes_a_package_with_mesh_views_and_both_brdfs(tmp_path):
    """The derivatives folder as output_stage writes it (write_face_maps, vertex_params.npz, summary.json)."""
    from skin_model.geometry.mesh import Mesh
    from skin_model.maps.face_maps import write_face_maps
    from skin_model.model.assemble import face_model_from_run

    n = 9
    y, x = np.mgrid[0:n, 0:n].astype(float) * 10.0
    verts = np.stack([x.ravel(), y.ravel(), 0.02 * (x.ravel() - 40) ** 2], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    mesh = Mesh(verts, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]))
    V = len(verts)
    up = np.tile([0.0, 0.0, 1.0], (V, 1))
    groups = {"albedo": {f"albedo.{ch}": np.full(V, 0.5) for ch in "RGB"},
              "specular": {"ts.rho_s": np.full(V, 0.1), "ts.m": np.full(V, 0.3),
                           "bp.rho_s": np.full(V, 0.2), "bp.exponent": np.full(V, 40.0)},
              "normals": {f"normal.{ax}": up[:, k] for k, ax in enumerate("XYZ")},
              "micro_normals": {**{f"micro.{ax}": up[:, k] for k, ax in enumerate("XYZ")},
                                **{f"cam03.{ax}": up[:, k] for k, ax in enumerate("XYZ")}}}
    write_face_maps(tmp_path, mesh, groups, size=64)
    np.savez_compressed(tmp_path / "vertex_params.npz", vertices=verts, faces=mesh.faces,
                        regions=np.arange(V) % 3)
    (tmp_path / "summary.json").write_text(json.dumps({"pipeline": "t", "session": "s",
                                                       "uniform_torrance_sparrow": {"rho_s": 0.12, "m": 0.31}}))
    sub = {"sigma_a": [0.03, 0.1, 0.2], "sigma_s_prime": [1.1, 1.0, 0.9], "sigma_tr": [0.55, 0.98, 1.55],
           "alpha_avg": [0.5, 0.5, 0.5], "model": "dipole", "sigma_tr_source": "avg", "sites": {}}
    model = face_model_from_run(tmp_path, sub)
    assert model.mesh is not None and len(model.mesh.vertices_mm) >= V
    np.testing.assert_array_equal(model.mesh.region, (np.arange(V) % 3)[model.mesh.source_vertex])
    np.testing.assert_array_equal(model.mesh.vertices_mm, verts[model.mesh.source_vertex])
    assert sorted(model.micro_normal_views) == ["cam03"]
    assert sorted(model.other_brdfs["blinn_phong"]) == ["exponent", "rho_s"]
    assert model.uniform_brdf == {"torrance_sparrow": {"rho_s": 0.12, "m": 0.31}}
    back = read_face_model(write_face_model(tmp_path / "face_model", model))
    np.testing.assert_array_equal(back.mesh.uv, model.mesh.uv)
