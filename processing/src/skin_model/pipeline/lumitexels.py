"""Lumitexels: BRDF samples at each vertex from every (camera, LED) frame pair.

Weyrich 2006, Section 5, Eq. 8: f_r(x, wi, wo) = L(x, wo) / E(x, wi), with
L from the HDR image of the camera (in the reference camera's units: its
counts per second divided by the camera's relative gain) and E from the
calibrated LED radiance.  Samples not visible from the camera, or shadowed
from the LED, are NaN.  (The lumitexel idea: Lensch et al. 2001.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.geometry.camera import PinholeCamera, bilinear_sample
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.visibility import visible_from
from skin_model.hdr import merge_hdr
from skin_model.io.calibration import LightCalibration
from skin_model.io.session import Session

# A camera sample is kept only if the camera sees the vertex at less than this
# angle from its normal; beyond 80 degrees Eq. 14 gives it zero weight anyway.
MAX_VIEW_DEG = 85.0


@dataclass
class Lumitexels:
    normals: np.ndarray     # (V, 3)
    wi: np.ndarray          # (V, K, 3)
    wo: np.ndarray          # (V, K, 3)
    fr: np.ndarray          # (V, K, C), NaN where no sample
    slots: list             # K entries of (camera, led)
    hdr_unusable: dict      # (camera, led) -> fraction of target pixels with no usable exposure

    @property
    def samples_per_vertex(self) -> np.ndarray:
        return np.sum(np.all(np.isfinite(self.fr), axis=-1), axis=1)


def build_lumitexels(session: Session, cameras: dict[str, PinholeCamera], levels: dict,
                     lights: LightCalibration, mesh: Mesh, normals: np.ndarray | None = None,
                     progress=None) -> Lumitexels:
    """Gather every vertex's BRDF samples. ``levels[camera] = (black_level, saturation)``."""
    normals = mesh.vertex_normals() if normals is None else normals
    verts = mesh.vertices
    V = len(verts)
    leds = [l for l in session.leds if l in lights.positions_mm]
    cam_names = [c for c in session.cameras if c in cameras]
    slots = [(c, l) for c in cam_names for l in leds]
    K, C = len(slots), 3
    wi = np.full((V, K, 3), np.nan)
    wo = np.full((V, K, 3), np.nan)
    fr = np.full((V, K, C), np.nan)
    min_cos = np.cos(np.radians(MAX_VIEW_DEG))
    lit = {l: visible_from(mesh, normals, lights.positions_mm[l]) for l in leds}
    unusable = {}
    k = 0
    for c in cam_names:
        cam = cameras[c]
        seen = visible_from(mesh, normals, cam.center_mm, min_cos=min_cos)
        uv, _ = cam.project(verts)
        to_cam = cam.center_mm - verts
        wo_c = to_cam / np.linalg.norm(to_cam, axis=1, keepdims=True)
        black, sat = levels[c]
        gain = lights.camera_gain.get(c)
        if gain is None:
            k += len(leds)
            continue
        for l in leds:
            frames, exposures_s = session.exposure_stack(c, l)
            hdr = merge_hdr(frames, exposures_s, black, sat)
            unusable[(c, l)] = float(np.mean(np.isnan(hdr[..., 0])))
            L = bilinear_sample(hdr, uv) / gain
            E, wi_l, cos_i = lights.irradiance(l, verts, normals)
            use = seen & lit[l] & (cos_i > 0) & np.all(np.isfinite(L), axis=1)
            fr[use, k] = L[use] / E[use]
            wi[use, k] = wi_l[use]
            wo[use, k] = wo_c[use]
            k += 1
            if progress:
                progress(k, K)
    return Lumitexels(normals, wi, wo, fr, slots, unusable)
