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
from skin_model.pipeline.head_motion import HeadMotion

# A camera sample is kept only if the camera sees the vertex at less than this
# angle from its normal; beyond 80 degrees Eq. 14 gives it zero weight anyway.
MAX_VIEW_DEG = 85.0


def _moving_bracket(to_radiance, frames, exposures_s, steps, motion: HeadMotion, cam: PinholeCamera,
                    gain, lights: LightCalibration, led: int, pts: np.ndarray, nrm: np.ndarray):
    """BRDF samples (K, 3) float32, cos(theta_i) (K,) and the bracket's unusable fraction, each
    exposure at its own pose (Eq. 8 per frame, combined with the merge's time weights)."""
    num = np.zeros((len(pts), 3))
    den = np.zeros((len(pts), 1))
    cos_sum = np.zeros(len(pts))
    nan_all = None
    for e, step in enumerate(steps):
        image = to_radiance(frames[e:e + 1], exposures_s[e:e + 1])
        nan_all = np.isnan(image[..., 0]) if nan_all is None else nan_all & np.isnan(image[..., 0])
        p_e, n_e = motion.apply(step, pts, nrm)
        E, _, cos_i = lights.irradiance(led, p_e, n_e)
        with np.errstate(divide="ignore", invalid="ignore"):
            f_e = bilinear_sample(image, cam.project(p_e)[0]) / gain / E            # Weyrich 2006, Eq. 8
        ok = np.all(np.isfinite(f_e), axis=1) & (cos_i > 0)
        t_e = float(exposures_s[e])
        num[ok] += t_e * f_e[ok]
        den[ok] += t_e
        cos_sum += t_e * cos_i
    with np.errstate(divide="ignore", invalid="ignore"):
        f = (num / den).astype(np.float32)
    return f, cos_sum / float(np.sum(exposures_s)), float(np.mean(nan_all))


def _camera_blocks(session: Session, cameras: dict[str, PinholeCamera], levels: dict,
                   lights: LightCalibration, mesh: Mesh, normals: np.ndarray, leds: list,
                   cam_names: list, unusable: dict, progress=None, radiance=None,
                   motion: HeadMotion | None = None):
    """Yield ``(camera index, offsets (V + 1,), led (S,), fr (S, 3) float32)`` for every camera, one at a time.

    Each (camera, LED) HDR image is merged once and sampled only at the
    vertices the camera sees (projected once per camera) and the LED lights:
    the per-pair work scales with the samples that exist, not with ``V``.
    The samples come out vertex-major, LEDs in order within a vertex (the
    order of :meth:`LumitexelStore.write_camera`'s dense packing).
    """
    verts = mesh.vertices
    V, L = len(verts), len(leds)
    min_cos = np.cos(np.radians(MAX_VIEW_DEG))
    lit = {l: visible_from(mesh, normals, lights.positions_mm[l]) for l in leds}
    done = 0
    for ci, c in enumerate(cam_names):
        cam = cameras[c]
        gain = lights.camera_gain.get(c)
        if gain is None:
            done += L
            yield ci, np.zeros(V + 1, np.int64), np.zeros(0, np.int64), np.zeros((0, 3), np.float32)
            continue
        seen = np.nonzero(visible_from(mesh, normals, cam.center_mm, min_cos=min_cos))[0]
        pts, nrm = verts[seen], normals[seen]
        uv, _ = cam.project(pts)
        black, sat = levels[c]

        def to_radiance(fr, t_s, c=c, black=black, sat=sat):   # raw counts to linear radiance, when calibrated
            return merge_hdr(fr, t_s, black, sat) if radiance is None else radiance.radiance(c, fr, t_s)

        parts_v, parts_l, parts_fr = [], [], []
        for li, l in enumerate(leds):
            k = np.nonzero(lit[l][seen])[0]                          # seen by the camera and lit
            if motion is None:
                hdr = to_radiance(*session.exposure_stack(c, l))
                unusable[(c, l)] = float(np.mean(np.isnan(hdr[..., 0])))
                E, _, cos_i = lights.irradiance(l, pts[k], nrm[k])
                with np.errstate(divide="ignore", invalid="ignore"):
                    f = (bilinear_sample(hdr, uv[k]) / gain / E).astype(np.float32)   # Weyrich 2006, Eq. 8
            else:
                f, cos_i, unusable[(c, l)] = _moving_bracket(to_radiance, *session.bracket(c, l), motion,
                                                             cam, gain, lights, l, pts[k], nrm[k])
            use = (cos_i > 0) & np.all(np.isfinite(f), axis=1)
            parts_v.append(seen[k[use]])
            parts_l.append(np.full(int(use.sum()), li, np.int64))
            parts_fr.append(f[use])
            done += 1
            if progress:
                progress(done, len(cam_names) * L)
        vid = np.concatenate(parts_v) if parts_v else np.zeros(0, np.int64)
        order = np.argsort(vid, kind="stable")                        # vertex-major, LEDs stay in order
        offsets = np.zeros(V + 1, np.int64)
        np.cumsum(np.bincount(vid, minlength=V), out=offsets[1:])
        led_idx = np.concatenate(parts_l)[order] if parts_l else np.zeros(0, np.int64)
        fr = np.concatenate(parts_fr)[order] if parts_fr else np.zeros((0, 3), np.float32)
        yield ci, offsets, led_idx, fr


def _selection(session: Session, cameras: dict, lights: LightCalibration):
    leds = [l for l in session.leds if l in lights.positions_mm]
    cam_names = [c for c in session.cameras if c in cameras]
    return leds, cam_names


def write_lumitexels(session: Session, cameras: dict[str, PinholeCamera], levels: dict,
                     lights: LightCalibration, mesh: Mesh, store_path, normals: np.ndarray | None = None,
                     chunk_vertices: int = 4096, progress=None, radiance=None,
                     motion: HeadMotion | None = None):
    """Gather every vertex's BRDF samples into a new ragged chunked store, one camera at a time.

    Each camera's samples are staged in the store as soon as they are
    merged, then interleaved into the vertex-major layout
    (:meth:`LumitexelStore.finish_cameras`); ``levels[camera] =
    (black_level, saturation)``.

    ``radiance`` (a :class:`skin_model.radiometry.RadianceModel`, whose ``lights``
    must be the ones passed) turns raw brackets into radiance; ``None`` merges
    them as from a linear sensor.  ``motion`` (the head's measured motion) puts the
    scan where the head was at each frame; ``None``: the head stood still.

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
    for ci, offsets, led_idx, fr_c in _camera_blocks(session, cameras, levels, lights, mesh, normals, leds,
                                                     cam_names, unusable, progress, radiance, motion):
        store.write_camera_ragged(ci, offsets, led_idx, fr_c)
    store.finish_cameras()
    store.set_hdr_unusable(unusable)
    return store
