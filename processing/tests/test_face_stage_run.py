"""The one face stage (``face_stage.process_face``) that ``dome process``, the paper-scale bench and the trade
study run: its typed results, its settings, and the lobe recovered on a synthetic sphere."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from skin_model.brdf import fresnel_transmittance, torrance_sparrow
from skin_model.fit import FitStatus
from skin_model.pipeline import output_stage
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.face_stage import FaceSettings, process_face
from skin_model.pipeline.results import ChunkResult, FaceResult, LobePass
from skin_model.pipeline.scaleout import map_chunks

_spec = importlib.util.spec_from_file_location("_test_normals", Path(__file__).with_name("test_normals.py"))
sphere = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sphere)
sphere = sphere.sphere                      # the Loop-subdivided icosahedron of the normals' tests (642 vertices)
ALBEDO, RHO_S, M = 0.5, 0.5, 0.3


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def sphere_store(path, n_leds=60, seed=1):
    """A sphere lit by LEDs over its upper half, seen by four cameras: Eq. 8's samples of a known lobe."""
    rng = np.random.default_rng(seed)
    mesh = sphere(3)
    p, n = mesh.vertices, mesh.vertex_normals()
    leds = unit(rng.normal(size=(n_leds, 3)) * [1, 1, 0.5] + [0, 0, 1]) * 1000
    cams = np.array([[0, 0, 900.0], [450, 0, 780], [-400, 150, 800], [0, -420, 800]])
    wi = unit(leds[None] - p[:, None])[:, None]                          # (V, 1, L, 3)
    wo = unit(cams[None] - p[:, None])[:, :, None]                       # (V, C, 1, 3)
    ci = np.sum(n[:, None, None] * wi, -1)
    co = np.sum(n[:, None, None] * wo, -1)
    f = (ALBEDO / np.pi * fresnel_transmittance(np.clip(ci, 0, 1)) * fresnel_transmittance(np.clip(co, 0, 1))
         + torrance_sparrow(n[:, None, None], wi, wo, RHO_S, M))
    f = np.where((ci > 0.1) & (co > 0.1), f * (1 + 0.005 * rng.normal(size=f.shape)), np.nan)
    store = LumitexelStore.create(path, p, n, ["a", "b", "c", "d"], list(range(n_leds)), cams, leds,
                                  chunk_vertices=128)
    for s in range(0, len(p), 128):
        store.write_block(s, np.repeat(f[s:s + 128, ..., None], 3, -1))
    return mesh, store


def test_the_face_stage_returns_typed_results_and_recovers_the_lobe(tmp_path):
    mesh, store = sphere_store(tmp_path / "lt.zarr")
    labels = (mesh.vertices[:, 0] > 0).astype(np.int64)              # two regions
    face = process_face(mesh, store, tmp_path, labels, {0: "left", 1: "right"},
                        FaceSettings(max_uniform_lumitexels=200, refine=False), progress=lambda s: None)
    assert isinstance(face, FaceResult) and isinstance(face.vertices, ChunkResult)
    assert isinstance(face.lobes, LobePass) and face.chunks.lobes is None   # the specular pass fitted them
    assert face.first_pass is None and face.normals.refined is None
    assert face.vertices.photometric is face.chunks.photometric            # kept from the first pass
    assert face.chunk_settings["uniform_stride"] == 4 and face.chunk_settings["first_pass_lobes"] is False
    assert face.settings["max_uniform_lumitexels"] == 200 and face.settings["specular_normals"] == "diffuse"
    assert [c.region for _, c, _ in face.choices] == ["left", "right"]
    ok = face.lobes.ts.trusted(9.8)
    assert ok.sum() > 100
    # 0.5 % noise on ~100 samples a lumitexel, the true normal as the mesh's: the per-vertex lobe within
    # ~1 % (measured well under), 5 % leaves room for the sphere's grazing lumitexels
    assert abs(np.median(face.lobes.ts.rho_s[ok]) / RHO_S - 1) < 0.05
    assert abs(np.median(face.lobes.ts.shape[ok]) / M - 1) < 0.05
    assert abs(face.uniform.rho_s / RHO_S - 1) < 0.05 and abs(face.uniform.m / M - 1) < 0.05
    # the filled lobe keeps every trusted fit and fills from neighbours only
    np.testing.assert_array_equal(face.ts.rho_s[ok], face.lobes.ts.rho_s[ok])
    assert face.normals.micro.shape == face.lobes.micro.shape and face.normals.micro_blended.shape == (642, 3)
    stage = output_stage.run_settings(face, None, map_size=64)["stage"]
    assert stage["k_discard"] >= 1 and stage["brdf_grid"] == 8 and "normals_path" not in stage
    rep = output_stage.stage_report(face, {}, None)
    counts = rep["brdf"]["status_counts"]["ts"]
    assert set(counts) == {str(int(s)) for s in FitStatus}
    assert sum(counts.values()) == int(np.sum(face.lobes.ts.status >= 0))   # every fitted lumitexel counted


def test_without_the_specular_pass_the_first_pass_lobes_are_the_face_lobes(tmp_path):
    mesh, store = sphere_store(tmp_path / "lt.zarr")
    labels = np.zeros(len(mesh.vertices), np.int64)
    face = process_face(mesh, store, tmp_path, labels, {}, FaceSettings(specular_normals="mesh", refine=False,
                                                                          stage={"blinn_phong": False}),
                        progress=lambda s: None)
    assert face.vertices is face.chunks and face.first_pass is None
    assert not np.isfinite(face.lobes.bp.rms).any() and np.all(face.lobes.bp.status == -1)
    direct = map_chunks(store, face.chunk_settings).arrays()
    for key, value in face.chunks.arrays().items():
        np.testing.assert_array_equal(direct[key], value, err_msg=key)


def test_face_settings_refuse_what_they_do_not_know():
    with pytest.raises(ValueError, match="specular normals must be one of"):
        FaceSettings(specular_normals="micro")
    with pytest.raises(ValueError, match="unknown stage settings.*brdf_grd"):
        FaceSettings(stage={"brdf_grd": 4})
