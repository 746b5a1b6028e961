"""A flat textured square facing +z, a camera above it and lights: closed-form scenes for the renderer tests."""

import numpy as np

from skin_model.geometry.camera import PinholeCamera
from skin_model.model import FaceModel, subsurface_from_albedo
from skin_model.model.face_mesh import FaceMesh
from skin_model.render.lights import PointLight
from skin_model.render.scene import RenderScene

HALF_MM = 40.0


def plane_mesh(n=21, half=HALF_MM) -> FaceMesh:
    """An (n x n)-vertex grid in z = 0, x, y in [-half, half], uv = the grid (v down = -y)."""
    t = np.linspace(0.0, 1.0, n)
    u, v = np.meshgrid(t, t)
    verts = np.stack([(u.ravel() - 0.5) * 2 * half, (0.5 - v.ravel()) * 2 * half, np.zeros(n * n)], 1)
    faces = []
    for r in range(n - 1):
        for c in range(n - 1):
            a, b, d, e = r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1
            faces += [(a, d, b), (b, d, e)]          # counter-clockwise seen from +z
    return FaceMesh(verts, np.array(faces), np.stack([u.ravel(), v.ravel()], 1), np.arange(n * n),
                    np.zeros(n * n, np.int64))


def plane_model(albedo=(0.5, 0.4, 0.3), rho_s=0.0, m=0.3, exponent=50.0, size=128, sigma_tr=None,
                mesh=None) -> FaceModel:
    a = np.broadcast_to(np.asarray(albedo, float), (size, size, 3)).copy()
    n = np.zeros((size, size, 3))
    n[..., 2] = 1.0
    avg = np.maximum(np.asarray(albedo, float), 1e-3)
    sub = subsurface_from_albedo(avg) if sigma_tr is None else subsurface_from_albedo(avg, sigma_tr)
    full = lambda x: np.full((size, size), x, float)  # noqa: E731
    return FaceModel(a, n, n, {"rho_s": full(rho_s), "m": full(m)}, "torrance_sparrow", sub,
                     modulation=a / avg, mesh=mesh or plane_mesh(),
                     other_brdfs={"blinn_phong": {"rho_s": full(rho_s), "exponent": full(exponent)}},
                     uniform_brdf={"torrance_sparrow": {"rho_s": float(rho_s), "m": float(m)}})


def look_at_camera(eye, target=(0.0, 0.0, 0.0), size=64, focal=None) -> PinholeCamera:
    """A camera at ``eye`` whose principal point (a pixel centre) looks exactly at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    helper = np.array([0.0, 1.0, 0.0]) if abs(fwd[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(fwd, helper)
    right /= np.linalg.norm(right)
    R = np.stack([right, np.cross(fwd, right), fwd])
    f = focal or size * 6.0          # at 400 mm the field is +-33 mm: the square fills it
    c = (size - 1) / 2 if size % 2 else size / 2
    K = np.array([[f, 0, c], [0, f, c], [0, 0, 1.0]])
    return PinholeCamera("cam", K, R, -R @ eye, size, size)


def scene(camera, lights, **kw) -> RenderScene:
    return RenderScene(camera, tuple(lights), **kw)


def led(position, intensity=(1e6, 1e6, 1e6), beam=None) -> PointLight:
    return PointLight(np.asarray(position, float), np.asarray(intensity, float), beam)


def pixel_points(camera: PinholeCamera) -> np.ndarray:
    """Where each pixel's ray meets the plane z = 0, (H, W, 3), computed from the rays alone."""
    rays = camera.pixel_rays()
    t = -camera.center_mm[2] / rays[..., 2]
    return camera.center_mm + t[..., None] * rays
