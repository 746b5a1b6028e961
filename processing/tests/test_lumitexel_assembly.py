"""Lumitexel assembly from frames (pipeline/lumitexels.py) against the dense per-pair formula it replaced.

The product samples each (camera, LED) HDR image only at the vertices the
camera sees and the LED lights; the reference below is the earlier code:
Eq. 8 at every vertex into a dense (V, L, 3) array per camera, masked
afterwards.  Both must give the same store, sample for sample.  The frames
are random raw counts (with saturated and dark pixels): the comparison is
about which samples exist and their values, not about a physical scene.
"""

import numpy as np

from skin_model.geometry.camera import PinholeCamera, bilinear_sample
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.subdivide import subdivide_to
from skin_model.geometry.visibility import visible_from
from skin_model.hdr import merge_hdr
from skin_model.io.calibration import LightCalibration
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.lumitexels import MAX_VIEW_DEG, write_lumitexels

EXPOSURES_S = np.array([0.002, 0.016])


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def octahedron_sphere(radius=80.0, vertices=600):
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    m = subdivide_to(Mesh(v, f), vertices)
    return Mesh(radius * unit(m.vertices), m.faces)


def look_at(name, centre, size=48):
    fwd = unit(-centre)
    right = unit(np.cross(fwd, [0.0, 1.0, 0.0]))
    R = np.stack([right, np.cross(fwd, right), fwd])
    K = np.array([[60.0, 0, size / 2], [0, 60.0, size / 2], [0, 0, 1]])
    return PinholeCamera(name, K, R, -R @ centre, size, size)


class Frames:
    """The reading interface of ``skin_model.io.Session`` over frames in memory."""

    def __init__(self, frames, cameras, leds):
        self.frames, self.cameras, self.leds = frames, cameras, leds

    def exposure_stack(self, camera, led):
        return self.frames[(camera, led)], EXPOSURES_S


def dense_reference(session, cameras, levels, lights, mesh, normals, leds, names, path):
    """The assembly before issue 12: Eq. 8 at every vertex per (camera, LED), dense per camera."""
    verts = mesh.vertices
    store = LumitexelStore.create(path, verts, normals, names, leds,
                                  np.array([cameras[c].center_mm for c in names]),
                                  np.array([lights.positions_mm[l] for l in leds]), chunk_vertices=128)
    lit = {l: visible_from(mesh, normals, lights.positions_mm[l]) for l in leds}
    for ci, c in enumerate(names):
        fr = np.full((len(verts), len(leds), 3), np.nan, np.float32)
        gain = lights.camera_gain.get(c)
        if gain is not None:
            seen = visible_from(mesh, normals, cameras[c].center_mm, min_cos=np.cos(np.radians(MAX_VIEW_DEG)))
            uv, _ = cameras[c].project(verts)
            for li, l in enumerate(leds):
                frames, t = session.exposure_stack(c, l)
                L_cam = bilinear_sample(merge_hdr(frames, t, *levels[c]), uv) / gain
                E, _, cos_i = lights.irradiance(l, verts, normals)
                use = seen & lit[l] & (cos_i > 0) & np.all(np.isfinite(L_cam), axis=1)
                fr[use, li] = L_cam[use] / E[use]
        store.write_camera(ci, fr)
    store.finish_cameras()
    return store


def test_assembly_on_seen_vertices_equals_the_dense_formula(tmp_path):
    rng = np.random.default_rng(2)
    mesh = octahedron_sphere()
    normals = mesh.vertex_normals()
    cams = {n: look_at(n, c) for n, c in (("a", np.array([0, 0, 400.0])), ("b", np.array([300, 50, 250.0])),
                                          ("c", np.array([-250, 0, 300.0])))}
    leds = [3, 7, 11, 12]
    pos = {l: unit(rng.normal(size=3) + [0, 0, 1.5]) * 500 for l in leds}
    lights = LightCalibration(pos, {l: rng.uniform(0.5, 2.0, 3) for l in leds}, {"a": 1.0, "b": 0.8}, {})
    levels = {n: (64, 4000) for n in cams}                  # camera "c" has no gain: no samples at all
    frames = {(n, l): rng.integers(0, 4096, (2, 48, 48, 3)).astype(np.uint16) for n in cams for l in leds}
    names = list(cams)
    session = Frames(frames, names, leds)
    got = write_lumitexels(session, cams, levels, lights, mesh, tmp_path / "new.zarr", normals, chunk_vertices=128)
    want = dense_reference(session, cams, levels, lights, mesh, normals, leds, names, tmp_path / "old.zarr")
    a, b = got.read(0, len(mesh.vertices)), want.read(0, len(mesh.vertices))
    assert len(a.fr) > 500 and set(np.unique(a.camera)) == {0, 1}      # a real comparison, camera c empty
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_array_equal(a.camera, b.camera)
    np.testing.assert_array_equal(a.led, b.led)
    # float32 samples; only the projection's matrix product may round differently on a subset
    np.testing.assert_allclose(a.fr, b.fr, rtol=1e-6)
