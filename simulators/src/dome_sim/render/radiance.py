"""Radiance images: what each camera sees of a scene under one LED.

L(x, wo) = f_r(x, wi, wo) E(x, wi), with the LED as a point source of radiant
intensity I: E = I cos(theta_i) / d^2 (inverse-square law).  The scene is
static during a sequence, so each (camera, LED) image is rendered once and
cached; the camera model then scales it by the exposure the controller
actually gave.
"""

from __future__ import annotations

import numpy as np

from dome_sim.rig import CameraSpec, LedSpec


def camera_rays(cam: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """Ray origin (3,) and unit directions (H, W, 3) through pixel centres, in world space."""
    K = cam.intrinsics()
    R = cam.rotation()
    u, v = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    ideal = cam.ideal_pixels(np.stack([u, v], -1))           # through the lens
    pix = np.concatenate([(ideal - K[:2, 2]) / cam.focal_px, np.ones(u.shape + (1,))], -1)
    dirs = pix @ R           # camera-to-world is R^T; row vectors times R
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    return np.asarray(cam.position_mm, float), dirs


def render_led(scene, cam: CameraSpec, led: LedSpec) -> np.ndarray:
    """Radiance image (H, W, 3) of ``scene`` lit by ``led`` alone, seen by ``cam``."""
    origin, dirs = camera_rays(cam)
    hit, p, n = scene.intersect(origin, dirs)
    to_led = np.asarray(led.position_mm, float) - p
    d2 = np.sum(to_led**2, axis=-1)
    wi = to_led / np.sqrt(d2)[..., None]
    wo = -dirs
    cos_i = np.clip(np.sum(n * wi, axis=-1), 0.0, None)
    E = cos_i / d2                                         # per unit radiant intensity
    f = scene.brdf(p, n, wi, wo)
    L = f * (E[..., None] * np.asarray(led.intensity))
    return np.where(hit[..., None], L, 0.0)


class RadianceCache:
    """Renders each (camera, LED) radiance image of the current scene once."""

    def __init__(self, scene, rig):
        self.scene, self.rig = scene, rig
        self._images: dict = {}

    def image(self, cam: CameraSpec, channel: int) -> np.ndarray:
        key = (cam.name, channel)
        if key not in self._images:
            self._images[key] = render_led(self.scene, cam, self.rig.led(channel))
        return self._images[key]


def radiance_source(scene, rig):
    """What the cameras read radiance images from: a mesh scene's own cache (it renders ahead,
    :mod:`dome_sim.render.face_scene`), else a :class:`RadianceCache` of the analytic scene."""
    make = getattr(scene, "radiance_cache", None)
    return make(rig) if make is not None else RadianceCache(scene, rig)
