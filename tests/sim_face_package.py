"""A face model package made from the simulators' ground truth, and the photograph the simulator renders.

The package gets the simulated head's true maps (albedo texture, rho_s, m,
smooth and micro normals on the texel grid), its clean mesh with the grid as
uv, its region labels, homogeneous subsurface coefficients from its average
albedo and average sigma_tr (the package's Sec. 5.4 rule), and the rig's
camera and LED as a calibration would give them (the beam as the daily
calibration's 2nd-degree polynomial, least-squares fitted to the simulator's
beam over the directions that reach the face).  So the renderer is tested
against the simulator with the processing errors taken out.
"""

import numpy as np

from dome_sim.leds import LedModel
from dome_sim.render.face_scene import CAPTURE_EFFECTS
from dome_sim.render.mesh_renderer import MeshRenderer
from dome_sim.sim_rig import paper_sim_rig
from dome_sim.subjects import make_face
from dome_sim.subjects.maps import sample_texture
from dome_sim.subjects.regions import REGION_NAMES
from skin_model.geometry.atlas import Atlas
from skin_model.geometry.camera import PinholeCamera
from skin_model.io.calibration import BeamSpread, beam_basis, led_frame
from skin_model.maps.bake import rasterize_atlas
from skin_model.maps.pushpull import push_pull
from skin_model.model import FaceModel, average_albedo, subsurface_from_albedo
from skin_model.model.face_mesh import FaceMesh
from skin_model.render.lights import PointLight


def _bake(raster, faces, values):
    inside = raster.face_id >= 0
    w = raster.bary[inside].astype(np.float64)
    out = np.full(raster.face_id.shape + values.shape[1:], np.nan)
    out[inside] = np.einsum("tk,tk...->t...", w, values[faces[raster.face_id[inside]]])
    return push_pull(out, inside.astype(float)) if not inside.all() else out


def package_from_truth(face, map_px=256) -> FaceModel:
    s = face.mesh
    mesh = FaceMesh(s.vertices_mm, s.faces, np.clip(s.uv, 0, 1), np.arange(len(s.vertices_mm)), face.labels)
    atlas = Atlas(uv=mesh.uv[mesh.faces].astype(float), chart=np.zeros(len(s.faces), np.int64), n_charts=1,
                  texels_per_mm=0.0, size=map_px)
    raster = rasterize_atlas(atlas)
    c = (np.arange(map_px) + 0.5) / map_px
    uu, vv = np.meshgrid(c, c)
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    n = _bake(raster, s.faces, s.normals)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    tu, tv = _bake(raster, s.faces, s.tangent_u), _bake(raster, s.faces, s.tangent_v)
    micro = s.micro_normals(uv, n.reshape(-1, 3), tu.reshape(-1, 3), tv.reshape(-1, 3)).reshape(n.shape)
    albedo = (sample_texture(s.albedo_texture, uv).reshape(map_px, map_px, 3) if s.albedo_texture is not None
              else _bake(raster, s.faces, s.albedo))
    rho_s, m = _bake(raster, s.faces, s.rho_s), _bake(raster, s.faces, s.m)
    sub = subsurface_from_albedo(average_albedo(albedo), np.mean(s.sigma_tr_per_mm, axis=0), s.eta)
    return FaceModel(albedo, n, micro, {"rho_s": rho_s, "m": m}, "torrance_sparrow", sub,
                     {"source": "dome_sim truth"}, mesh=mesh,
                     uniform_brdf={"torrance_sparrow": {"rho_s": float(np.median(s.rho_s)),
                                                        "m": float(np.median(s.m))}},
                     other_brdfs={})


def calibrated_led(leds: LedModel, channel: int, face_points) -> PointLight:
    """The LED as the daily calibration models it: on-axis intensity and a fitted beam polynomial."""
    pos = leds.position_mm[channel]
    w = face_points - pos
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    aim = leds.aim[channel] / np.linalg.norm(leds.aim[channel])
    u, _ = led_frame(aim)
    v = np.cross(aim, u)
    a, b = (w @ u) / (w @ aim), (w @ v) / (w @ aim)
    rel = leds.falloff(channel, w)
    k, *_ = np.linalg.lstsq(beam_basis(a, b), rel, rcond=None)
    i0 = leds.intensity0[channel] * leds.drift(channel, 0.0) * k[0]
    beam = BeamSpread(aim, u, np.tile(k / k[0], (3, 1)))
    return PointLight(pos, i0, beam, name=f"led{channel}")


def simulated_photograph(size_px=160, seed=7, texture_px=256, led_offset_deg=25.0):
    """The head, the rig, the most frontal camera, an LED about ``led_offset_deg`` from it, and the photo."""
    face = make_face(seed, texture_px=texture_px)
    rig = paper_sim_rig(size_px=size_px)
    leds = LedModel.from_rig(rig, rig.seed)
    ci = int(np.argmax([c.position_mm[2] / np.linalg.norm(c.position_mm) for c in rig.cameras]))
    cam = rig.cameras[ci]
    cdir = np.asarray(cam.position_mm) / np.linalg.norm(cam.position_mm)
    ldir = leds.position_mm / np.linalg.norm(leds.position_mm, axis=1, keepdims=True)
    channel = int(np.argmin(np.abs(np.degrees(np.arccos(np.clip(ldir @ cdir, -1, 1))) - led_offset_deg)))
    photo = MeshRenderer(face.mesh, rig, leds, CAPTURE_EFFECTS).render(ci, channel)
    camera = PinholeCamera.from_json(cam.geometry_json())
    return face, camera, calibrated_led(leds, channel, face.mesh.vertices_mm), photo, REGION_NAMES
