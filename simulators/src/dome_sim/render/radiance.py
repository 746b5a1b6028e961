"""Radiance images: what each camera sees of a scene under one LED.

L(x, wo) = f_r(x, wi, wo) E(x, wi), with the LED a point source of radiant
intensity I(w) in emission direction w: E = I(-wi) cos(theta_i) / d^2
(inverse-square law).  I(w) is the LED's beam as :class:`dome_sim.leds.LedModel`
models it (the one emission model of every scene, the mesh renderer's and the
calibration rig's too), so the analytic scenes are lit as the calibration
measures the LEDs.  The scene is static during a sequence, so each (camera,
LED) image is rendered once and cached; the camera model then scales it by
the exposure the controller actually gave.
"""

from __future__ import annotations

import numpy as np

from dome_sim.leds import LedModel
from dome_sim.rig import CameraSpec, Rig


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


def render_led(scene, cam: CameraSpec, leds: LedModel, channel: int, day: float = 0.0) -> np.ndarray:
    """Radiance image (H, W, 3) of ``scene`` lit by LED ``channel`` of ``leds`` alone (its beam
    and ``day``'s drift), seen by ``cam``."""
    origin, dirs = camera_rays(cam)
    hit, p, n = scene.intersect(origin, dirs)
    intensity, wi, d2 = leds.towards(channel, p[hit], day)
    wo = -dirs[hit]
    cos_i = np.clip(np.sum(n[hit] * wi, axis=-1), 0.0, None)
    L = np.zeros(hit.shape + (3,))
    L[hit] = scene.brdf(p[hit], n[hit], wi, wo) * (intensity * (cos_i / d2)[:, None])
    return L


def scene_leds(scene, rig: Rig) -> LedModel:
    """The LEDs that light ``scene`` on ``rig``: the beams of :meth:`LedModel.from_rig` (the
    calibration rig's, at the rig's seed), isotropic only for a scene whose ``effects`` leave
    out ``beam_spread``."""
    leds = LedModel.from_rig(rig, rig.seed)
    return leds if "beam_spread" in getattr(scene, "effects", ("beam_spread",)) else leds.isotropic()


class RadianceCache:
    """Renders each (camera, LED) radiance image of the current scene once, under ``leds``
    (by default :func:`scene_leds`)."""

    def __init__(self, scene, rig: Rig, leds: LedModel | None = None, day: float = 0.0):
        self.scene, self.rig, self.day = scene, rig, day
        self.leds = scene_leds(scene, rig) if leds is None else leds
        self._images: dict = {}

    def image(self, cam: CameraSpec, channel: int) -> np.ndarray:
        key = (cam.name, channel)
        if key not in self._images:
            self._images[key] = render_led(self.scene, cam, self.leds, channel, self.day)
        return self._images[key]


def radiance_source(scene, rig):
    """What the cameras read radiance images from: a mesh scene's own cache (it renders ahead,
    :mod:`dome_sim.render.face_scene`), else a :class:`RadianceCache` of the analytic scene."""
    make = getattr(scene, "radiance_cache", None)
    return make(rig) if make is not None else RadianceCache(scene, rig)
