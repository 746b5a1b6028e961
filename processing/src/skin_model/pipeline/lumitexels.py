"""Lumitexels: BRDF samples at each vertex from every (camera, LED) frame pair.

Weyrich 2006, Section 5, Eq. 8: f_r(x, wi, wo) = L(x, wo) / E(x, wi), with
L from the HDR image of the camera (in the reference camera's units: its
counts per second divided by the camera's relative gain) and E from the
calibrated LED radiance.  Samples not visible from the camera, or shadowed
from the LED, are NaN.  (The lumitexel idea: Lensch et al. 2001.)
"""

from __future__ import annotations

import numpy as np

from skin_model.geometry.camera import PinholeCamera, bilinear_sample
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.visibility import visible_from
from skin_model.hdr import merge_hdr
from skin_model.io.calibration import LightCalibration
from skin_model.io.session import Session
from skin_model.pipeline.chunks import LumitexelStore

# A camera sample is kept only if the camera sees the vertex at less than this
# angle from its normal; beyond 80 degrees Eq. 14 gives it zero weight anyway.
MAX_VIEW_DEG = 85.0


def _camera_blocks(session: Session, cameras: dict[str, PinholeCamera], levels: dict,
                   lights: LightCalibration, mesh: Mesh, normals: np.ndarray, leds: list,
                   cam_names: list, unusable: dict, progress=None, radiance=None):
    """Yield ``(camera index, fr (V, L, C), wo (V, 3))`` for every camera, one at a time.

    Each (camera, LED) HDR image is merged once and sampled at every vertex;
    only one camera's samples are held in memory.
    """
    verts = mesh.vertices
    V, L, C = len(verts), len(leds), 3
    min_cos = np.cos(np.radians(MAX_VIEW_DEG))
    lit = {l: visible_from(mesh, normals, lights.positions_mm[l]) for l in leds}
    done = 0
    for ci, c in enumerate(cam_names):
        cam = cameras[c]
        fr = np.full((V, L, C), np.nan, np.float32)
        to_cam = cam.center_mm - verts
        wo_c = to_cam / np.linalg.norm(to_cam, axis=1, keepdims=True)
        gain = lights.camera_gain.get(c)
        if gain is None:
            done += L
            yield ci, fr, wo_c
            continue
        seen = visible_from(mesh, normals, cam.center_mm, min_cos=min_cos)
        uv, _ = cam.project(verts)
        black, sat = levels[c]
        for li, l in enumerate(leds):
            frames, exposures_s = session.exposure_stack(c, l)
            # raw counts to linear radiance (skin_model.radiometry) before Eq. 8, when calibrated
            hdr = (merge_hdr(frames, exposures_s, black, sat) if radiance is None
                   else radiance.radiance(c, frames, exposures_s))
            unusable[(c, l)] = float(np.mean(np.isnan(hdr[..., 0])))
            L_cam = bilinear_sample(hdr, uv) / gain
            E, _, cos_i = lights.irradiance(l, verts, normals)
            use = seen & lit[l] & (cos_i > 0) & np.all(np.isfinite(L_cam), axis=1)
            fr[use, li] = L_cam[use] / E[use]                       # Weyrich 2006, Eq. 8
            done += 1
            if progress:
                progress(done, len(cam_names) * L)
        yield ci, fr, wo_c


def _selection(session: Session, cameras: dict, lights: LightCalibration):
    leds = [l for l in session.leds if l in lights.positions_mm]
    cam_names = [c for c in session.cameras if c in cameras]
    return leds, cam_names


def write_lumitexels(session: Session, cameras: dict[str, PinholeCamera], levels: dict,
                     lights: LightCalibration, mesh: Mesh, store_path, normals: np.ndarray | None = None,
                     chunk_vertices: int = 4096, progress=None, radiance=None):
    """Gather every vertex's BRDF samples into a new ragged chunked store, one camera at a time.

    Each camera's samples are staged in the store as soon as they are
    merged, then interleaved into the vertex-major layout
    (:meth:`LumitexelStore.finish_cameras`); ``levels[camera] =
    (black_level, saturation)``.

    ``radiance`` (a :class:`skin_model.radiometry.RadianceModel`, whose ``lights``
    must be the ones passed) turns raw brackets into radiance; ``None`` merges
    them as from a linear sensor.

    Returns
    -------
    skin_model.pipeline.chunks.LumitexelStore
    """
    normals = mesh.vertex_normals() if normals is None else normals
    leds, cam_names = _selection(session, cameras, lights)
    store = LumitexelStore.create(store_path, mesh.vertices, normals, cam_names, leds,
                                  np.array([cameras[c].center_mm for c in cam_names]).reshape(-1, 3),
                                  np.array([lights.positions_mm[l] for l in leds]).reshape(-1, 3),
                                  chunk_vertices=chunk_vertices)
    unusable: dict = {}
    for ci, fr_c, _ in _camera_blocks(session, cameras, levels, lights, mesh, normals, leds,
                                      cam_names, unusable, progress, radiance):
        store.write_camera(ci, fr_c)
    store.finish_cameras()
    store.set_hdr_unusable(unusable)
    return store
